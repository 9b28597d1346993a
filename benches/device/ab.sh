#!/usr/bin/env bash
# Device side of an A/B timing run (prepare_ab.sh made .device/ here): the base and head
# binaries time the same scenes in the same run, interleaved round by round (base, head, base,
# head, ...) so clock and thermal drift fall on both alike. Every CSV goes into
# $OUT/results.tgz; `ab_summary.py` (run here or there) prints the per-config medians.
#   bash benches/device/ab.sh [ROUNDS]
set -uo pipefail
rounds=${1:-3}
out=${OUT:-/tmp/out}
res=$out/res
S=.device/scenes/counts
G=.device/scenes/geometry_engine.toml
SIZE=${VOLCAST_SIZE:-1024x1024}
FRAMES=${VOLCAST_FRAMES:-40}
source benches/device/ab_env.sh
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
