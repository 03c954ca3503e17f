#!/usr/bin/env bash
# The chain-count scaling study on a machine with a real GPU, in one call.
#
# Build on a machine with Rust (`cargo build --release`), carry target/release/vkmlt to the GPU
# machine with this repository, and run there:
#     bench/gpu-scaling.sh OUT_DIR [SCENE] [CHAIN_COUNTS]
# It renders a path-traced reference, then `vkmlt scale` over the chain counts, and leaves
# reference.exr, scale.csv, scale.png and the logs in OUT_DIR. Vulkan loader packages (.deb)
# found in .gl/ are unpacked first, for machines that have a driver but no loader.
set -euo pipefail
out=${1:?usage: bench/gpu-scaling.sh OUT_DIR [SCENE] [CHAIN_COUNTS]}
scene=${2:-scenes/cornell-box.gltf}
counts=${3:-64k,256k,1M,4M}
cd "$(dirname "$0")/.."
mkdir -p "$out"
if compgen -G ".gl/*.deb" >/dev/null; then
    for f in .gl/*.deb; do dpkg -x "$f" /; done
    ldconfig
fi
bin=target/release/vkmlt
"$bin" info "$scene" | tee "$out/info.txt"
"$bin" render "$scene" -o "$out/reference.exr" --spp 1024 | tee "$out/reference.log"
# The CSV is written before the plot, so a machine without fonts still gives the numbers.
"$bin" scale "$scene" --chains "$counts" --mutations-per-pixel 64 --reference "$out/reference.exr" \
    --csv "$out/scale.csv" --plot "$out/scale.png" 2>&1 | tee "$out/scale.log" || true
