#!/usr/bin/env bash
# A vkmlt render split over a Slurm array job, one shard per array task (each on its own GPU),
# and a merge job that runs once every shard has finished.
#
#   bench/slurm/render-array.sh SHARDS OUT_DIR SCENE [vkmlt render options...]
#
# submits `sbatch --array=0-(SHARDS-1)`; task I runs
#   vkmlt render SCENE OPTIONS --shard I/SHARDS -o OUT_DIR/part-I-of-SHARDS.exr
# (I and SHARDS from SLURM_ARRAY_TASK_ID and SLURM_ARRAY_TASK_COUNT), logging to
# OUT_DIR/shard-I.log, then a job that depends on the whole array (afterok) runs
#   vkmlt merge OUT_DIR/part-*-of-SHARDS.exr -o OUT_DIR/merged.exr
# logging to OUT_DIR/merge.log. The two job ids are printed and written to OUT_DIR/jobs.
# The options need a fixed count (--spp or --mutations-per-pixel), as `--shard` does.
#
# Environment:
#   VKMLT                 the vkmlt binary [default: vkmlt on PATH]
#   VKMLT_GPUS_PER_TASK   GPUs each shard asks for (sbatch --gpus-per-task) [default: 1; 0 asks
#                         for none and renders on whatever device the node has, e.g. lavapipe]
#   VKMLT_SBATCH_OPTIONS  more sbatch options for every job (e.g. "--partition=gpu --time=2:00:00")
#   SBATCH_*              sbatch's own input variables (SBATCH_PARTITION, SBATCH_ACCOUNT, ...)
set -euo pipefail

vkmlt="${VKMLT:-vkmlt}"
script="$(readlink -f "${BASH_SOURCE[0]}")"

case "${1:-}" in
--task)
    # One array task: this shard's part of the render.
    shift
    out="$1" scene="$2"
    shift 2
    index="${SLURM_ARRAY_TASK_ID:?not run as a Slurm array task}"
    count="${SLURM_ARRAY_TASK_COUNT:?not run as a Slurm array task}"
    exec "$vkmlt" render "$scene" "$@" --shard "$index/$count" -o "$out/part-$index-of-$count.exr"
    ;;
--merge)
    shift
    shards="$1" out="$2"
    parts=()
    for ((i = 0; i < shards; i++)); do parts+=("$out/part-$i-of-$shards.exr"); done
    exec "$vkmlt" merge "${parts[@]}" -o "$out/merged.exr"
    ;;
esac

source "$(dirname "$script")/submit.sh"
[ $# -ge 3 ] || usage
shards="$1" out="$2" scene="$3"
shift 3
if ! [[ "$shards" =~ ^[1-9][0-9]*$ ]]; then
    echo "error: SHARDS must be a positive whole number, not '$shards'" >&2
    exit 2
fi
mkdir -p "$out"
out="$(readlink -f "$out")"
scene="$(readlink -f "$scene")"
task_args=("$out" "$scene" "$@")
merge_args=("$shards" "$out")
submit_array shards "$shards" shard
echo "submitted shards as array job $array and the merge as job $merge; the image will be $out/merged.exr"
