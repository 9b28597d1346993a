#!/usr/bin/env bash
# Device side of the pygfx peer benchmark: installs the carried wheels (.whl), sets up Vulkan
# (the loader .debs from .gl, NVIDIA's ICD), prints the Python version and the adapter, and runs
# benches/peers/pygfx_bench.py. Run from anywhere; paths are taken from the repo root.
#
#   bash benches/peers/run_device.sh SPEC.json OUTDIR [extra pygfx_bench.py args...]
#
# It never aborts its caller: no `set -e`, every failure prints "pygfx peer bench FAILED: ..."
# and returns a non-zero code (2 usage, 3 wheel install, 4 imports, 5 bench), so a device command
# can go on with `bash benches/peers/run_device.sh ... || true; next step`.
# Environment: PEER_WHEELS (default .whl), PEER_SITE (default /tmp/site), PYTHON (default python3).
set -uo pipefail

fail() { echo "pygfx peer bench FAILED: $2" >&2; exit "$1"; }

[ $# -ge 2 ] || fail 2 "usage: run_device.sh SPEC.json OUTDIR [pygfx_bench.py args]"
spec=$(readlink -f "$1"); out=$2; shift 2
mkdir -p "$out" || fail 2 "cannot create $out"
out=$(readlink -f "$out")
cd "$(dirname "$0")/../.." || fail 2 "no repo root"
py=${PYTHON:-python3}
wheels=${PEER_WHEELS:-.whl}
site=${PEER_SITE:-/tmp/site}

# Vulkan: the device image may lack the loader; unpack the carried .debs (benches/device/run.sh
# does the same) and point the loader at NVIDIA's ICD where it exists.
if ! ldconfig -p 2>/dev/null | grep -q 'libvulkan\.so\.1'; then
    if ls .gl/*.deb >/dev/null 2>&1; then
        for f in .gl/*.deb; do dpkg -x "$f" / || echo "warning: dpkg -x $f failed" >&2; done
        ldconfig
    else
        echo "warning: no libvulkan.so.1 and no .gl/*.deb to unpack (carry .gl)" >&2
    fi
fi
icd=/usr/local/nvidia/share/vulkan/icd.d/nvidia_icd.json
if [ -z "${VK_DRIVER_FILES:-}" ] && [ -f "$icd" ]; then export VK_DRIVER_FILES=$icd; fi
export XDG_RUNTIME_DIR=${XDG_RUNTIME_DIR:-/tmp}
export PYTHONUNBUFFERED=1

ls "$wheels"/*.whl >/dev/null 2>&1 || fail 3 "no wheels in $wheels (run benches/peers/fetch_wheels.sh here, carry .whl)"
"$py" -m pip install -q --no-index --no-deps --no-compile --no-cache-dir --upgrade --target "$site" \
    "$wheels"/*.whl || fail 3 "pip install of $wheels/*.whl into $site failed (Python $("$py" -c 'import platform; print(platform.python_version())'); the wheels are cp312)"
export PYTHONPATH=$site${PYTHONPATH:+:$PYTHONPATH}

"$py" - <<'EOF' || fail 4 "python imports / adapter query failed (see above)"
import platform, sys
print(f"python {platform.python_version()} at {sys.executable}")
import numpy, wgpu, pygfx
print(f"numpy {numpy.__version__}, wgpu-py {wgpu.__version__}, pygfx {pygfx.__version__}")
a = wgpu.gpu.request_adapter_sync(power_preference="high-performance")
i = a.info
print(f"adapter: {i.get('device')} | {i.get('description')} | backend {i.get('backend_type')} | type {i.get('adapter_type')}")
EOF

"$py" benches/peers/pygfx_bench.py "$spec" --out "$out" "$@" 2>&1 | tee "$out/pygfx_log.txt"
rc=${PIPESTATUS[0]}
[ "$rc" = 0 ] || fail 5 "pygfx_bench.py exited $rc (log: $out/pygfx_log.txt)"
echo "pygfx peer bench done: $out"
