#!/usr/bin/env bash
# Cost as the work grows, path-traced, beside Mitsuba 3 where it is installed: samples/s and
# rays/s against image size (64^2 to 2048^2) and against max depth (2 to 64), on one scene.
# Each run traces about 2M samples (more samples per pixel on small images); rates count the
# render loop only (vkmlt's summary line; Mitsuba's warm render). Run from a release build:
#     bench/growth.sh OUT_DIR [SCENE]
# writes OUT_DIR/size.csv and OUT_DIR/depth.csv. Mitsuba: bench/mitsuba_render.py, run by
# $MITSUBA_PYTHON (default python3) with DRJIT_LIBLLVM_PATH set as its header says; without
# Mitsuba its columns stay empty.
set -euo pipefail
out=${1:?usage: bench/growth.sh OUT_DIR [SCENE]}
scene=${2:-scenes/cornell-box.gltf}
cd "$(dirname "$0")/.."
bin=target/release/vkmlt
python=${MITSUBA_PYTHON:-python3}
mkdir -p "$out"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
have_mitsuba=0
"$python" -c "import mitsuba" 2>/dev/null && have_mitsuba=1

# vkmlt's samples/s and rays/s for SIZE SPP DEPTH.
ours() {
    local line
    line=$("$bin" render "$scene" --width "$1" --height "$1" --spp "$2" --max-depth "$3" -o "$tmp/out.exr" 2>/dev/null | grep "samples/s")
    echo "$(sed -n 's/.*: \([0-9.]*[kMG]\?\) samples\/s.*/\1/p' <<<"$line"),$(sed -n 's/.*, \([0-9.]*[kMG]\?\) rays\/s.*/\1/p' <<<"$line")"
}

# Mitsuba's samples/s for SIZE SPP DEPTH (empty without Mitsuba).
theirs() {
    [ "$have_mitsuba" = 1 ] || return 0
    "$python" bench/mitsuba_render.py "$scene" "$1" "$2" "$3" 2>/dev/null | sed -n 's/.*: \([0-9.]*k\) samples\/s.*/\1/p'
}

spp_for() { local s=$((2097152 / ($1 * $1))); echo $((s < 1 ? 1 : s)); }

echo "size,spp,vkmlt_samples_per_s,vkmlt_rays_per_s,mitsuba_samples_per_s" >"$out/size.csv"
for size in 64 128 256 512 1024 2048; do
    spp=$(spp_for "$size")
    echo "$size,$spp,$(ours "$size" "$spp" 8),$(theirs "$size" "$spp" 8)" | tee -a "$out/size.csv"
done
echo "max_depth,vkmlt_samples_per_s,vkmlt_rays_per_s,mitsuba_samples_per_s" >"$out/depth.csv"
for depth in 2 4 8 16 32 64; do
    echo "$depth,$(ours 256 32 "$depth"),$(theirs 256 32 "$depth")" | tee -a "$out/depth.csv"
done
