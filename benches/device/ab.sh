#!/usr/bin/env bash
# Device side of an A/B timing run (prepare_ab.sh made .device/ here): the base and head
# binaries time the same scenes in the same run, interleaved round by round (base, head, base,
# head, ...) so clock and thermal drift fall on both alike. Every CSV goes into
# $OUT/results.tgz; `ab_summary.py` (run here or there) prints the per-config medians.
#   bash benches/device/ab.sh [ROUNDS]
set -uo pipefail
rounds=${1:-3}
for f in .gl/*.deb; do dpkg -x "$f" /; done
ldconfig
export VK_DRIVER_FILES=/usr/local/nvidia/share/vulkan/icd.d/nvidia_icd.json
out=${OUT:-/tmp/out}
res=$out/res
mkdir -p "$res"
S=.device/scenes/counts
G=.device/scenes/geometry_engine.toml
SIZE=${VOLCAST_SIZE:-1024x1024}
FRAMES=${VOLCAST_FRAMES:-40}
{
    nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv
    date -u +%Y-%m-%dT%H:%MZ
    cat .device/commit.txt
} | tee "$res/gpu.txt"
# A machine whose Vulkan does not start (docs/BENCHMARKS.md) fails every run: say so once.
if ! .device/bin/volcast-base render .device/scenes/engine.toml --size 16x16 -o /tmp/preflight.png > "$res/preflight.txt" 2>&1; then
    echo "no adapter: $(tail -1 "$res/preflight.txt")"
    exit 2
fi
for r in $(seq 1 "$rounds"); do
    for b in base head; do
        V=.device/bin/volcast-$b
        echo "=== round $r $b"
        timeout 150 $V bench $S/engine.toml $S/vispy_mri_head.toml --size "$SIZE" --frames "$FRAMES" --warmup 5 \
            --skip ert,nn-octant --passes single --csv "$res/plain.$b.$r.csv" > "$res/plain.$b.$r.txt" 2>&1
        echo "plain exit $?"
        timeout 120 $V bench $G --size "$SIZE" --frames "$FRAMES" --warmup 5 \
            --skip ert,nn-octant --passes single,multi --csv "$res/geometry.$b.$r.csv" > "$res/geometry.$b.$r.txt" 2>&1
        echo "geometry exit $?"
        tar czf "$out/results.tgz" -C "$res" .
    done
done
python3 benches/device/ab_summary.py "$res" | tee "$res/summary.txt"
tar czf "$out/results.tgz" -C "$res" .
