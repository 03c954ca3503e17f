#!/usr/bin/env bash
# The chain-count study (`vkmlt scale`) over a Slurm array job, one chain count per array task
# (each on its own GPU), and a job that merges the tables and plots them once every task is done.
#
#   bench/slurm/scale-array.sh OUT_DIR SCENE COUNTS [vkmlt scale options...]
#
# COUNTS is a comma-separated list as `vkmlt scale --chains` takes it (e.g. 1k,4k,16k,64k,256k).
# Task I runs `vkmlt scale SCENE --chains COUNT_I --csv OUT_DIR/scale-I.csv OPTIONS`, logging to
# OUT_DIR/scale-I.log; then `vkmlt scale-merge` writes OUT_DIR/scale.csv and OUT_DIR/scale.png
# (log OUT_DIR/merge.log). With --reference, give --equal-time too: each task then runs the
# same seconds (alone, a task would take its own run's length). Job ids go to OUT_DIR/jobs.
#
# Environment: VKMLT, VKMLT_GPUS_PER_TASK, VKMLT_SBATCH_OPTIONS and SBATCH_* as for
# render-array.sh.
set -euo pipefail

vkmlt="${VKMLT:-vkmlt}"
script="$(readlink -f "${BASH_SOURCE[0]}")"

case "${1:-}" in
--task)
    shift
    out="$1" scene="$2" counts="$3"
    shift 3
    IFS=, read -r -a list <<< "$counts"
    index="${SLURM_ARRAY_TASK_ID:?not run as a Slurm array task}"
    echo "chain count ${list[$index]} (task $index of ${SLURM_ARRAY_TASK_COUNT:-?})"
    exec "$vkmlt" scale "$scene" "$@" --chains "${list[$index]}" --csv "$out/scale-$index.csv"
    ;;
--merge)
    shift
    tasks="$1" out="$2"
    tables=()
    for ((i = 0; i < tasks; i++)); do tables+=("$out/scale-$i.csv"); done
    exec "$vkmlt" scale-merge "${tables[@]}" --csv "$out/scale.csv" --plot "$out/scale.png"
    ;;
esac

source "$(dirname "$script")/submit.sh"
[ $# -ge 3 ] || usage
out="$1" scene="$2" counts="$3"
shift 3
if [[ " $* " == *" --reference "* && " $* " != *" --equal-time "* ]]; then
    echo "error: with --reference, give --equal-time SECONDS so that every task runs the same time" >&2
    exit 2
fi
IFS=, read -r -a list <<< "$counts"
tasks=${#list[@]}
mkdir -p "$out"
out="$(readlink -f "$out")"
scene="$(readlink -f "$scene")"
task_args=("$out" "$scene" "$counts" "$@")
merge_args=("$tasks" "$out")
submit_array scale "$tasks" scale
echo "submitted $tasks chain counts as array job $array and the merge as job $merge; the table will be $out/scale.csv"
