#!/usr/bin/env bash
# Device side of a GPU run (the device tool runs it from the repo root with .gl, .device and
# .whl carried; benches/device/prepare.sh made them here). Installs the Vulkan loader, points
# it at NVIDIA's ICD, then runs one part of the protocol and packs every CSV, plot, image and
# log into $OUT/results.tgz (the tool returns few files). Each section has its own time limit,
# so a slow one cannot eat the rest.
#   bash benches/device/run.sh protocol   # stats, compare, bench (modes, tiles), pygfx peer
#   bash benches/device/run.sh criterion  # the criterion benches (render, skip_modes, tiles)
#   bash benches/device/run.sh geometry   # the embedded-geometry scene (compute and raster peel)
#   bash benches/device/run.sh update     # after a change to the multi-pass schedule: stats,
#                                         # skip_modes, bench modes, compare without counters
#   bash benches/device/run.sh lighting   # iso mode (deferred shading), lit composite per gradient
#                                         # variant against unlit, compaction of the shading pass,
#                                         # the pygfx iso peer (docs/BENCHMARKS.md section 9)
#   bash benches/device/run.sh lighting_peer  # only the iso peer sections of `lighting`
#   bash benches/device/run.sh study      # volcast study of five scenes at 512x512 (docs/ACCURACY.md)
set -uo pipefail
part=${1:-protocol}
for f in .gl/*.deb; do dpkg -x "$f" /; done
ldconfig
export VK_DRIVER_FILES=/usr/local/nvidia/share/vulkan/icd.d/nvidia_icd.json
export VOLCAST_DATA=$PWD/.device/data
out=${OUT:-/tmp/out}
res=$out/res
mkdir -p "$res"
V=.device/bin/volcast
S=.device/scenes/counts
SIZE=${VOLCAST_SIZE:-1024x1024}
FRAMES=${VOLCAST_FRAMES:-20}
section() {
    local name=$1 limit=$2
    shift 2
    echo "=== $name (limit ${limit} s): $*"
    local t0=$SECONDS
    timeout "$limit" "$@" > "$res/$name.txt" 2>&1
    echo "--- $name: exit $? after $((SECONDS - t0)) s"
    tail -n 40 "$res/$name.txt"
    # Packed after every section: a run stopped at the tool's limit still returns what it has.
    tar czf "$out/results.tgz" -C "$res" .
}
{
    nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv
    date -u +%Y-%m-%dT%H:%MZ
    echo "commit $(cat .device/commit.txt 2>/dev/null)"
} | tee "$res/gpu.txt"
if [ "$part" = protocol ]; then
    section stats 40 $V render .device/scenes/engine.toml -o "$res/engine.png" --size 1024x1024 --stats "$res/engine.json"
    section compare_engine 60 $V compare $S/engine.toml --size "$SIZE" --frames 5 --csv "$res/compare_engine.csv" --plot "$res/compare_engine.png"
    section compare_vispy 70 $V compare $S/vispy_mri_head.toml --size "$SIZE" --frames 5 --csv "$res/compare_vispy.csv" --plot "$res/compare_vispy.png"
    section bench_modes 110 $V bench $S/engine.toml $S/vispy_mri_head.toml --size "$SIZE" --frames "$FRAMES" --warmup 3 \
        --skip none,ert,block,nn-omni,nn-octant --passes single,multi --paths compute,fragment \
        --csv "$res/bench_modes.csv" --plot "$res/bench_modes.png"
    section bench_tiles 70 $V bench $S/engine.toml $S/vispy_mri_head.toml --size "$SIZE" --frames "$FRAMES" --warmup 3 \
        --tiles --skip ert,nn-octant --csv "$res/bench_tiles.csv" --plot "$res/bench_tiles.png"
    section bench_mip 80 $V bench $S/engine.toml $S/vispy_mri_head.toml --size "$SIZE" --frames "$FRAMES" --warmup 3 --mode mip \
        --skip none,ert,block,nn-octant --passes single --paths compute,fragment --error --peer-spec "$res/peer" \
        --csv "$res/bench_mip.csv"
    section pygfx_engine 45 bash benches/peers/run_device.sh "$res/peer/engine.peer.json" "$res/pygfx_engine"
    section pygfx_vispy 45 bash benches/peers/run_device.sh "$res/peer/vispy_mri_head.peer.json" "$res/pygfx_vispy"
elif [ "$part" = geometry ]; then
    G=.device/scenes/geometry_engine.toml
    sed 's/^layers = 6/layers = 6\npeel = "raster"/' $G > .device/scenes/geometry_engine_raster.toml
    section geometry_stats 40 $V render $G -o "$res/geometry.png" --size 1024x1024 --stats "$res/geometry.json"
    section geometry_bench 150 $V bench $G .device/scenes/geometry_engine_raster.toml .device/scenes/engine.toml \
        --size "$SIZE" --frames "$FRAMES" --warmup 3 --passes single,multi --skip ert,block,nn-omni,nn-octant \
        --csv "$res/geometry_bench.csv"
    # The per-layer count tables (docs/COUNTS.md): the counts setting with and without geometry.
    section geometry_counts 120 $V counts $S/engine.toml $S/engine_geometry.toml --csv "$res/counts_geometry.csv"
elif [ "$part" = lighting ] || [ "$part" = lighting_peer ]; then
    I=.device/scenes
    # lighting_peer: only the peer sections, for a second call when the first ran out of time.
    [ "$part" = lighting ] && {
        section iso_stats 60 $V render $I/engine_iso.toml -o "$res/engine_iso.png" --size 1024x1024 --stats "$res/engine_iso.json"
        section iso_bench 200 $V bench $I/engine_iso.toml $I/head_iso.toml --size "$SIZE" --frames "$FRAMES" --warmup 3 \
            --skip ert,block,nn-omni,nn-octant --passes single,multi --paths compute,fragment \
            --csv "$res/iso_bench.csv" --plot "$res/iso_bench.png"
        section iso_compaction 90 $V bench $I/engine_iso.toml $I/head_iso.toml --size "$SIZE" --frames "$FRAMES" --warmup 3 \
            --skip nn-octant --passes single --compaction true,false --csv "$res/iso_compaction.csv"
        section lit_bench 200 $V bench $S/engine.toml $S/vispy_mri_head.toml --size "$SIZE" --frames "$FRAMES" --warmup 3 \
            --skip ert,nn-octant --passes single --lighting unlit,central,precomputed --error --csv "$res/lit_bench.csv"
    }
    section iso_peer_spec 120 $V bench $I/engine_iso.toml --size "$SIZE" --frames "$FRAMES" --warmup 3 --skip nn-octant \
        --passes single --error --peer-spec "$res/peer" --csv "$res/iso_peer_volcast.csv"
    section pygfx_iso 60 bash benches/peers/run_device.sh "$res/peer/engine_iso.peer.json" "$res/pygfx_iso"
elif [ "$part" = update ]; then
    section stats 40 $V render .device/scenes/engine.toml -o "$res/engine.png" --size 1024x1024 --stats "$res/engine.json"
    section compare_nocount_engine 60 $V compare $S/engine.toml --size "$SIZE" --frames 5 --skip ert,nn-octant \
        --no-fragment-counters --csv "$res/compare_nocount_engine.csv"
    section compare_nocount_vispy 60 $V compare $S/vispy_mri_head.toml --size "$SIZE" --frames 5 --skip ert,nn-octant \
        --no-fragment-counters --csv "$res/compare_nocount_vispy.csv"
    section bench_modes 110 $V bench $S/engine.toml $S/vispy_mri_head.toml --size "$SIZE" --frames "$FRAMES" --warmup 3 \
        --skip none,ert,block,nn-omni,nn-octant --passes single,multi --paths compute,fragment \
        --csv "$res/bench_modes.csv" --plot "$res/bench_modes.png"
    section skip_bench 240 .device/bin/skip-bench --bench
elif [ "$part" = study ]; then
    # docs/ACCURACY.md section 6: engine, vispy_mri_head, hydrogen orbital, headsq and an iso
    # scene at 512x512. The CPU references are cached in .device/study-cache, kept between
    # calls while the machine stays warm; a second call reuses them ("reference cache hit").
    I=.device/scenes
    section study 540 $V study $I/engine.toml $S/vispy_mri_head.toml $I/hydrogen_orbital.toml $I/headsq.toml \
        $I/engine_iso.toml --size 512x512 --frames "$FRAMES" --cache-dir .device/study-cache \
        --csv "$res/study.csv" --plot "$res/study.png"
else
    section skip_bench 300 .device/bin/skip-bench --bench
    section render_bench 120 .device/bin/render-bench --bench
    section tiles_bench 120 .device/bin/tiles-bench --bench
fi
ls -la "$out"
