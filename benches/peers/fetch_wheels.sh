#!/usr/bin/env bash
# Downloads into <repo>/.whl (git-ignored) the pinned wheels that the device machine needs to run
# benches/peers/pygfx_bench.py: pygfx and every dependency that its image lacks, for CPython 3.12
# on manylinux x86-64. The device has no internet, so these wheels travel with the working tree
# (name `.whl` in the device tool's `carry`); keep the folder small: the tool carries at most
# 64 MiB in all, the staged .device/ included.
#
#   bash benches/peers/fetch_wheels.sh          # the default set: 11 wheels, 8.1 MiB
#   bash benches/peers/fetch_wheels.sh --all    # also numpy and pillow: 13 wheels, 30 MiB
#
# The device image already holds numpy (2.5.2 seen there), pillow, jinja2 and markupsafe; the
# default set omits numpy and pillow (22 MiB) and keeps the two small jinja ones so a newer image
# without them still works. Use --all for a machine without numpy. The bench needs pillow nowhere
# (it has its own PNG reader and writer).
#
# Idempotent: a wheel already there is not fetched again; other versions of the managed names
# (and numpy/pillow without --all) are removed, so the folder holds one version of each.
set -euo pipefail
cd "$(dirname "$0")/../.."
dest=.whl
mkdir -p "$dest"

all=0
for a in "$@"; do
    case "$a" in
        --all) all=1 ;;
        -h|--help) sed -n 2,18p "$0"; exit 0 ;;
        *) echo "fetch_wheels.sh: unknown argument $a" >&2; exit 2 ;;
    esac
done

# name==version; pygfx 0.17.0's Requires-Dist: rendercanvas>=2.6.1, wgpu>=0.30.1,
# pylinalg>=0.6.8,<0.7, numpy>=2.1, freetype-py, uharfbuzz, jinja2, hsluv>=5;
# wgpu: cffi>=1.15, rendercanvas>=2.7; cffi: pycparser; jinja2: MarkupSafe>=2.0;
# pylinalg, rendercanvas: numpy.
pins=(
    pygfx==0.17.0
    wgpu==0.32.0
    rendercanvas==2.7.2
    pylinalg==0.6.8
    freetype-py==2.5.1
    uharfbuzz==0.57.0
    hsluv==5.0.5
    cffi==2.1.1
    pycparser==3.12
    jinja2==3.1.6
    markupsafe==3.0.4
)
optional=(numpy==2.5.5 pillow==13.0.0)
if [ "$all" = 1 ]; then pins+=("${optional[@]}"); fi

# A wheel's file name starts with the project name normalised to lower case with '_' for '-'.
norm() { echo "$1" | tr 'A-Z-' 'a-z_'; }

# Drop other versions of every managed name (and the optional ones when not asked for).
for p in "${pins[@]}" "${optional[@]}"; do
    n=$(norm "${p%%==*}"); v=${p##*==}
    keep=0
    for q in "${pins[@]}"; do [ "$q" = "$p" ] && keep=1; done
    for f in "$dest"/*.whl; do
        [ -e "$f" ] || continue
        b=$(basename "$f"); bl=$(echo "$b" | tr 'A-Z' 'a-z')
        case "$bl" in
            "$n"-*)
                if [ "$keep" = 0 ] || [[ "$bl" != "$n-$v-"* ]]; then echo "removing $b"; rm -f "$f"; fi ;;
        esac
    done
done

plat=(--platform manylinux_2_28_x86_64 --platform manylinux_2_27_x86_64
      --platform manylinux_2_17_x86_64 --platform manylinux2014_x86_64 --platform manylinux1_x86_64)
for p in "${pins[@]}"; do
    n=$(norm "${p%%==*}"); v=${p##*==}
    if ls "$dest"/* 2>/dev/null | tr 'A-Z' 'a-z' | grep -q "/$n-$v-.*\.whl$"; then
        continue
    fi
    echo "fetching $p"
    python3 -m pip download -q --no-deps --only-binary=:all: --python-version 3.12 \
        --implementation cp "${plat[@]}" -d "$dest" "$p"
done

for f in "$dest"/*.whl; do
    b=$(basename "$f"); bl=$(echo "$b" | tr 'A-Z' 'a-z'); known=0
    for p in "${pins[@]}"; do n=$(norm "${p%%==*}"); [[ "$bl" == "$n-"* ]] && known=1; done
    [ "$known" = 1 ] || echo "note: $b is not one of this script's pins (left in place)"
done
ls -l "$dest"
echo "total: $(du -cb "$dest"/*.whl | tail -1 | cut -f1) bytes ($(du -sh "$dest" | cut -f1)) in $(ls "$dest"/*.whl | wc -l) wheels"
