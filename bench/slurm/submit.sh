# What render-array.sh and scale-array.sh share when they submit. Sourced from the checkout in
# submit mode only: the array tasks and the merge job run the calling script without it.

# The calling script's header comment (its usage), on stderr; exits 2.
usage() {
    sed -n '2,/^set -euo/p' "$script" | sed '$d' | sed 's/^# \{0,1\}//' >&2
    exit 2
}

# submit_array NAME TASKS LOG: submits `$script --task "${task_args[@]}"` as an array job of
# TASKS tasks named vkmlt-NAME (logs $out/LOG-I.log), then `$script --merge "${merge_args[@]}"`
# as a job that runs once every task has succeeded (afterok; log $out/merge.log). Sets $array
# and $merge to their job ids and writes them to $out/jobs.
submit_array() {
    local name="$1" tasks="$2" log="$3" extra gpus=()
    read -r -a extra <<< "${VKMLT_SBATCH_OPTIONS:-}"
    if [ "${VKMLT_GPUS_PER_TASK:-1}" != 0 ]; then gpus=(--gpus-per-task="${VKMLT_GPUS_PER_TASK:-1}"); fi
    array=$(sbatch --parsable "${extra[@]}" "${gpus[@]}" --job-name="vkmlt-$name" --array="0-$((tasks - 1))" \
        --ntasks=1 --output="$out/$log-%a.log" "$script" --task "${task_args[@]}")
    array="${array%%;*}"
    merge=$(sbatch --parsable "${extra[@]}" --job-name="vkmlt-$name-merge" --dependency="afterok:$array" \
        --ntasks=1 --output="$out/merge.log" "$script" --merge "${merge_args[@]}")
    merge="${merge%%;*}"
    printf '%s %s\nmerge %s\n' "$name" "$array" "$merge" > "$out/jobs"
}
