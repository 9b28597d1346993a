#!/usr/bin/env bash
# Device side of a GPU run (the device tool runs it from the repo root with .gl and .device
# carried): installs the Vulkan loader, points it at NVIDIA's ICD, records the driver, runs
# the criterion bench and the CLI on the staged data, and leaves logs in $OUT.
set -uo pipefail
for f in .gl/*.deb; do dpkg -x "$f" /; done
ldconfig
export VK_DRIVER_FILES=/usr/local/nvidia/share/vulkan/icd.d/nvidia_icd.json
export VOLCAST_DATA=$PWD/.device/data
out=${OUT:-/tmp/out}
mkdir -p "$out"
nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv | tee "$out/gpu.txt"
date -u +%Y-%m-%dT%H:%MZ | tee -a "$out/gpu.txt"
.device/bin/volcast render .device/scenes/engine.toml -o "$out/engine.png" --size 1024x1024 --stats "$out/engine.json"
cat "$out/engine.json"
.device/bin/render-bench --bench 2>&1 | grep -v "Warming\|Collecting\|Analyzing" | tee "$out/bench.txt"
.device/bin/skip-bench --bench 2>&1 | grep -v "Warming\|Collecting\|Analyzing" | tee "$out/skip_bench.txt"
# Counts do not depend on the device (docs/COUNTS.md); run them too when time allows.
if [ -n "${VOLCAST_FULL:-}" ]; then
    .device/bin/volcast counts .device/scenes/counts/engine.toml .device/scenes/counts/vispy_mri_head.toml \
        .device/scenes/counts/neghip.toml --csv "$out/counts.csv" 2>&1 | tee "$out/counts.txt"
    .device/bin/volcast crosscheck .device/scenes/engine.toml --backends cpu,wgpu --size 512x512 2>&1 | tee "$out/crosscheck.txt"
fi
