"""Shared fixtures of the Python module's tests: the CLI binary they compare against, a PNG
reader (NumPy and zlib only: the tests need no imaging package), test volumes, and the
backends this machine has.

The CLI binary is ``target/debug/volcast`` (the test build ``.ci/run`` makes; VOLCAST_BIN
names another). Missing, the comparisons fail under CI and skip otherwise, as the Rust
tests treat missing data.
"""

import os
import pathlib
import struct
import subprocess
import zlib

import numpy as np
import pytest

import volcast

REPO = pathlib.Path(__file__).resolve().parents[2]


def _binary():
    env = os.environ.get("VOLCAST_BIN")
    return pathlib.Path(env) if env else REPO / "target" / "debug" / "volcast"


@pytest.fixture(scope="session")
def volcast_bin():
    path = _binary()
    if not path.is_file():
        message = f"the CLI binary {path} is missing: build it with `cargo build` (or set VOLCAST_BIN)"
        if os.environ.get("CI"):
            pytest.fail(message)
        pytest.skip(message)
    return path


def run_cli(binary, *args):
    """Runs the CLI; (exit status, stderr)."""
    p = subprocess.run([str(binary), *map(str, args)], capture_output=True, text=True, timeout=300)
    return p.returncode, p.stderr


def read_png(path):
    """An 8-bit RGB or RGBA, non-interlaced PNG (what volcast writes) as an (h, w, c) array."""
    data = pathlib.Path(path).read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n", f"{path} is not a PNG"
    pos, idat, header = 8, b"", None
    while pos < len(data):
        (n,) = struct.unpack(">I", data[pos : pos + 4])
        kind, body = data[pos + 4 : pos + 8], data[pos + 8 : pos + 8 + n]
        pos += 12 + n
        if kind == b"IHDR":
            header = struct.unpack(">IIBBBBB", body)
        elif kind == b"IDAT":
            idat += body
    w, h, depth, color, _, _, interlace = header
    assert depth == 8 and color in (2, 6) and interlace == 0, header
    c = 3 if color == 2 else 4
    raw = np.frombuffer(zlib.decompress(idat), np.uint8).reshape(h, 1 + w * c)
    out = np.zeros((h, w * c), np.int32)
    prev = np.zeros(w * c, np.int32)
    for y in range(h):
        f, line = raw[y, 0], raw[y, 1:].astype(np.int32)
        row = np.zeros(w * c, np.int32)
        if f == 0:
            row = line
        elif f == 2:
            row = (line + prev) & 255
        else:
            for i in range(w * c):
                a = row[i - c] if i >= c else 0
                b = prev[i]
                cc = prev[i - c] if i >= c else 0
                if f == 1:
                    pred = a
                elif f == 3:
                    pred = (a + b) // 2
                else:
                    p = a + b - cc
                    pa, pb, pc = abs(p - a), abs(p - b), abs(p - cc)
                    pred = a if pa <= pb and pa <= pc else (b if pb <= pc else cc)
                row[i] = (line[i] + pred) & 255
        out[y] = row
        prev = row
    return out.astype(np.uint8).reshape(h, w, c)


def blob(shape=(20, 24, 28), dtype=np.float32, seed=0):
    """A smooth, asymmetric volume of shape (nz, ny, nx) (so a transposition shows) with
    noise, scaled into ``dtype``'s range."""
    nz, ny, nx = shape
    z, y, x = np.meshgrid(np.linspace(-1, 1, nz), np.linspace(-1, 1, ny), np.linspace(-1, 1, nx), indexing="ij")
    v = np.exp(-3 * ((x - 0.3) ** 2 + (y + 0.1) ** 2 * 2 + z**2)) + 0.3 * (x > 0.5) * (z < 0)
    v += 0.05 * np.random.default_rng(seed).random(shape)
    v /= v.max()
    dt = np.dtype(dtype)
    if dt.kind == "f":
        return (v * 100 - 20).astype(dt)
    info = np.iinfo(dt)
    lo, hi = max(info.min, -1000), min(info.max, 60000)
    return (lo + v * (hi - lo)).astype(dt)


def backend_available(name):
    """Whether a Renderer of ``name`` can be made here (no adapter or platform: False)."""
    try:
        volcast.Renderer(name)
        return True
    except RuntimeError:
        return False


@pytest.fixture(params=["cpu", "wgpu", "opencl"])
def backend(request):
    """Each backend the issue names; a missing device fails under CI (whose machine has
    lavapipe and PoCL) and skips elsewhere."""
    if not backend_available(request.param):
        message = f"no {request.param} device here"
        if os.environ.get("CI"):
            pytest.fail(message)
        pytest.skip(message)
    return request.param
