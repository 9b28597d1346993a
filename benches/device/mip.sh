#!/usr/bin/env bash
# Device side of MIP skipping's A/B (issue 27 item 4): MIP of both counts scenes, every skip
# mode, single and multi-pass, timed by the base binary and by the new one in the same run,
# interleaved round by round as ab.sh does. The binaries come as .device/bin/volcast-base and
# volcast-mip, or packed in .devz/bin.tar.xz (xz, so that three binaries fit the device tool's
# carry limit: `tar cJf .devz/bin.tar.xz -C .device bin`), unpacked here when .device/bin is
# missing. Every CSV goes into $OUT/results.tgz under mip/; ab_summary.py prints the medians.
#   bash benches/device/mip.sh [ROUNDS]
set -uo pipefail
rounds=${1:-2}
if [ ! -d .device/bin ] && [ -f .devz/bin.tar.xz ]; then
    tar xJf .devz/bin.tar.xz -C .device || { echo "mip.sh: cannot unpack .devz/bin.tar.xz"; exit 1; }
fi
out=${OUT:-/tmp/out}
res=$out/res/mip
S=.device/scenes/counts
SIZE=${VOLCAST_SIZE:-1024x1024}
FRAMES=${VOLCAST_FRAMES:-30}
source benches/device/ab_env.sh
for r in $(seq 1 "$rounds"); do
    # ab_summary.py compares the binaries it finds as "base" and "head": the new one is head.
    for b in base head; do
        V=.device/bin/volcast-$b
        [ "$b" = head ] && V=.device/bin/volcast-mip
        echo "=== round $r $b"
        timeout 200 $V bench $S/engine.toml $S/vispy_mri_head.toml --mode mip --size "$SIZE" --frames "$FRAMES" --warmup 5 \
            --skip none,ert,block,nn-omni,nn-octant,nn-view --passes single,multi \
            --csv "$res/mip.$b.$r.csv" > "$res/mip.$b.$r.txt" 2>&1
        echo "mip exit $?"
        tar czf "$out/results.tgz" -C "$out/res" .
    done
done
python3 benches/device/ab_summary.py "$res" | tee "$res/summary.txt"
tar czf "$out/results.tgz" -C "$out/res" .
