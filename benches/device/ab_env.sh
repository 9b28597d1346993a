#!/usr/bin/env bash
# ab_env.sh: what every A/B script on the device does first (sourced by ab.sh and mip.sh with
# `res` set): install the Vulkan loader, point it at NVIDIA's ICD, record the card, driver,
# date and commits in $res/gpu.txt, and stop at once, naming the error, when the base binary
# finds no adapter (a machine whose Vulkan does not start fails every run: docs/BENCHMARKS.md).
for f in .gl/*.deb; do dpkg -x "$f" /; done
ldconfig
export VK_DRIVER_FILES=/usr/local/nvidia/share/vulkan/icd.d/nvidia_icd.json
mkdir -p "$res"
{
    nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv
    date -u +%Y-%m-%dT%H:%MZ
    cat .device/commit.txt
} | tee "$res/gpu.txt"
if ! .device/bin/volcast-base render .device/scenes/engine.toml --size 16x16 -o /tmp/preflight.png > "$res/preflight.txt" 2>&1; then
    echo "no adapter: $(tail -1 "$res/preflight.txt")"
    exit 2
fi
