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
#   bash benches/device/run.sh limit study skip_build  # several parts in one call (with
#                                         # VOLCAST_DEADLINE=S: all within S seconds)
#   bash benches/device/run.sh limit      # bench --limit (issue 19): the fetch-rate roofline per
#                                         # format and fetch, the loop's stages, the copy bandwidth,
#                                         # and every skip mode's samples/s against it, 1024^2
#   bash benches/device/run.sh skip_build # GPU-built skip structures (issue 15): build times per
#                                         # mode at 256^3 (engine, vispy), GPU against CPU build,
#                                         # --tf-sweep against ert (docs/BENCHMARKS.md section 10)
#   bash benches/device/run.sh skip_build_large  # the same for vispy upsampled to 512^3, 1024^3
set -uo pipefail
parts=("${@:-protocol}")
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
# VOLCAST_DEADLINE (seconds from the start): every section's limit is cut to what is left, and
# a section that would start with less than 10 s left is skipped, so a batch of parts fits the
# device tool's per-command limit and still packs what it measured.
deadline=${VOLCAST_DEADLINE:-100000}
section() {
    local name=$1 limit=$2
    shift 2
    local left=$((deadline - SECONDS))
    if [ "$left" -lt 10 ]; then
        echo "=== $name: skipped, ${left} s left of VOLCAST_DEADLINE"
        return
    fi
    [ "$limit" -gt "$left" ] && limit=$left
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
for part in "${parts[@]}"; do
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
    # scene at 512x512, one study each (a cut-off run keeps the scenes it finished). The CPU
    # references are cached in .device/study-cache, kept between calls while the machine stays
    # warm; a second call reuses them ("reference cache hit").
    I=.device/scenes
    for sc in $I/engine.toml $S/vispy_mri_head.toml $I/hydrogen_orbital.toml $I/headsq.toml $I/engine_iso.toml; do
        n=$(basename "$sc" .toml)
        section "study_$n" 240 $V study "$sc" --size 512x512 --frames "$FRAMES" --cache-dir .device/study-cache \
            --csv "$res/study_$n.csv" --plot "$res/study_$n.png"
    done
elif [ "$part" = limit ]; then
    # docs/BENCHMARKS.md section 11. The limit kernels run first, then the configurations.
    section limit 150 $V bench $S/engine.toml $S/vispy_mri_head.toml --size "$SIZE" --frames "$FRAMES" --warmup 3 --limit \
        --skip none,ert,block,nn-omni,nn-octant --passes single,multi --limit-csv "$res/limit.csv" --csv "$res/limit_bench.csv"
    # Item 3: the compacted multi-pass schedule against launching every ray, same run.
    # With .device/bin/volcast-base (an earlier commit's binary, staged by hand), the same
    # protocol on it first, in the same run: the before and after of a schedule change.
    for b in base ""; do
        bin=$V${b:+-$b}
        [ -x "$bin" ] || continue
        section compaction${b:+_$b} 90 $bin bench $S/engine.toml $S/vispy_mri_head.toml --size "$SIZE" --frames "$FRAMES" \
            --warmup 3 --skip ert,block,nn-omni,nn-octant --passes multi --compaction true,false --csv "$res/compaction${b:+_$b}.csv"
    done
    # nn-octant's map lookups in the same run: the atlas (default), the frame's map bound once
    # (where every ray shares its octant, else per probe), one of 8 per probe.
    K=.device/scenes/octant
    mkdir -p $K
    for s in engine vispy_mri_head; do
        for m in atlas frame ray; do
            sed "s/^passes = \"multi\"/passes = \"multi\"\nnn_octant_bind = \"$m\"/" $S/$s.toml > $K/${s}_$m.toml
            # A view whose rays all point to -x, -y, -z, where `frame` binds one map (the
            # protocol's own view spans two y octants, so `frame` falls back to per probe).
            sed 's/^eye = .*/eye = [1.6, 1.3, 1.2]/' $K/${s}_$m.toml > $K/${s}_oneoctant_$m.toml
        done
    done
    sed 's/^passes = "multi"/passes = "single"\nskip = "nn-octant"/' $S/engine.toml > $K/engine_octant.toml
    section octant_stats 40 $V render $K/engine_octant.toml -o "$res/octant.png" --size "$SIZE" --stats "$res/octant.json"
    section octant_bind 120 $V bench $K/engine_atlas.toml $K/engine_frame.toml $K/engine_ray.toml \
        $K/vispy_mri_head_atlas.toml $K/vispy_mri_head_frame.toml $K/vispy_mri_head_ray.toml \
        $K/engine_oneoctant_atlas.toml $K/engine_oneoctant_frame.toml $K/engine_oneoctant_ray.toml \
        $K/vispy_mri_head_oneoctant_atlas.toml $K/vispy_mri_head_oneoctant_frame.toml $K/vispy_mri_head_oneoctant_ray.toml \
        --size "$SIZE" --frames "$FRAMES" --warmup 3 --skip none,nn-octant --passes single,multi --csv "$res/octant_bind.csv"
elif [ "$part" = skip_build ]; then
    K=.device/scenes/skipbuild
    mkdir -p $K
    # Build times: every GPU-built mode and nn-view, GPU build (the default) and CPU build, with
    # the TF moving every frame (each frame rebuilds; "build ms" is the build alone: GPU
    # timestamps for gpu, host time for fast) and the camera turning; single pass, 1024^2.
    for s in engine vispy_mri_head; do
        sed 's/^passes = "multi"/passes = "single"/' $S/$s.toml > $K/$s.toml
        sed 's/^passes = "multi"/passes = "single"\nnn_build = "fast"/' $S/$s.toml > $K/${s}_cpu.toml
    done
    section tf_sweep_256 240 $V bench $K/engine.toml $K/vispy_mri_head.toml --size "$SIZE" --frames "$FRAMES" --warmup 3 \
        --tf-sweep --skip ert,block,nn-omni,nn-octant,nn-view --passes single --csv "$res/tf_sweep_256.csv"
    section tf_sweep_256_cpu 240 $V bench $K/engine_cpu.toml $K/vispy_mri_head_cpu.toml --size "$SIZE" --frames 5 --warmup 1 \
        --tf-sweep --skip ert,block,nn-omni,nn-octant --passes single --csv "$res/tf_sweep_256_cpu.csv"
    # Static TF, rotating camera: nn-view builds on the GPU inside the frame when the view's cone
    # leaves the map's (3 degrees wider than the view's): every third frame at this turn rate.
    section rotate_256 120 $V bench $K/engine.toml $K/vispy_mri_head.toml --size "$SIZE" --frames "$FRAMES" --warmup 3 \
        --skip ert,nn-octant,nn-view --passes single --csv "$res/rotate_256.csv"
elif [ "$part" = skip_build_large ]; then
    K=.device/scenes/skipbuild
    mkdir -p $K
    sed 's/^passes = "multi"/passes = "single"/' $S/vispy_mri_head.toml > $K/vispy_mri_head.toml
    for f in 2 4; do
        scene=$(python3 benches/device/upsample.py .device/data/volumes/vispy_mri_head_256x256x256_uint8.nhdr $f /tmp $K/vispy_mri_head.toml)
        section tf_sweep_up$f 300 $V bench "$scene" --size "$SIZE" --frames 10 --warmup 2 \
            --tf-sweep --skip ert,block,nn-omni,nn-octant,nn-view --passes single --csv "$res/tf_sweep_up$f.csv"
        sed 's/^passes = "single"/passes = "single"\nskip = "nn-octant"/' "$scene" > "${scene%.toml}_octant.toml"
        section stats_up$f 120 $V render "${scene%.toml}_octant.toml" -o "$res/up$f.png" --size 512x512 --stats "$res/stats_up$f.json"
        rm -f /tmp/upsampled_*.raw
    done
else
    section skip_bench 300 .device/bin/skip-bench --bench
    section render_bench 120 .device/bin/render-bench --bench
    section tiles_bench 120 .device/bin/tiles-bench --bench
fi
done
ls -la "$out"
