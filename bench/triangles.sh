#!/usr/bin/env bash
# Cost against triangle count: BVH build time, GPU bytes per triangle and path-traced samples/s
# and rays/s for make_mesh's lit torus of 10k to 10M triangles (the 10M scene is generated here,
# not stored: 240 MB). Run from a release build:
#     bench/triangles.sh OUT.csv [COUNTS] [SPP] [SIZE]
# Rates count the render loop only (not the load, BVH build or compile).
set -euo pipefail
out=${1:?usage: bench/triangles.sh OUT.csv [COUNTS] [SPP] [SIZE]}
counts=${2:-10000 100000 1000000 10000000}
spp=${3:-4}
size=${4:-256}
cd "$(dirname "$0")/.."
bin=target/release/vkmlt
dir=$(mktemp -d)
trap 'rm -rf "$dir"' EXIT
echo "triangles,bvh_build_s,gpu_bytes_per_triangle,samples_per_s,rays_per_s,process_s" >"$out"
for n in $counts; do
    mesh=$dir/torus-$n.glb
    cargo run --release -q --example make_mesh -- "$n" "$mesh" >/dev/null
    info=$("$bin" info "$mesh")
    triangles=$(sed -n 's/^  triangles: \([0-9]*\).*/\1/p' <<<"$info")
    build=$(sed -n 's/.*built in \([0-9.]*\) s.*/\1/p' <<<"$info")
    bytes=$(sed -n 's/^  GPU scene: .*(\([0-9.]*\) bytes\/drawn triangle.*/\1/p' <<<"$info")
    start=$(date +%s.%N)
    log=$("$bin" render "$mesh" --width "$size" --height "$size" --spp "$spp" -o "$dir/out.exr" 2>/dev/null)
    end=$(date +%s.%N)
    line=$(grep "samples/s" <<<"$log" | tail -1)
    samples=$(sed -n 's/.*: \([0-9.]*[kMG]\?\) samples\/s.*/\1/p' <<<"$line")
    rays=$(sed -n 's/.*, \([0-9.]*[kMG]\?\) rays\/s.*/\1/p' <<<"$line")
    echo "$triangles,$build,$bytes,$samples,$rays,$(awk "BEGIN { printf \"%.1f\", $end - $start }")" | tee -a "$out"
    rm -f "$mesh"
done
