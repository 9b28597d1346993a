#!/usr/bin/env python3
"""Peer-renderer benchmark: renders a volcast peer spec with pygfx and times it.

    python3 benches/peers/pygfx_bench.py SPEC.json --out DIR [--composite-as mip|iso]

Reads the peer spec that volcast writes (benches/peers/README.md gives the format), loads the
NRRD volume itself (numpy + gzip), and renders the same volume, transfer function, camera path
and image size with pygfx (WGSL ray casting on wgpu-py / wgpu-native).

What pygfx computes
-------------------
pygfx 0.17 ray casts volumes in a fragment shader over the volume box's back faces and has
exactly three ray-cast modes: MIP, MinIP and a lit isosurface. It has NO front-to-back
emission-absorption compositing, so:

* spec mode "mip": pygfx's MIP (``VolumeMipMaterial``). Same model as volcast's MIP:
  m = max of the samples, (r, g, b, a) = TF(m), pixel = a rgb + (1 - a) background. Differences:
  pygfx marches its own step (below), samples from the box face (volcast: segment midpoints)
  and refines the maximum with 4 bisection steps (8 more samples) around the best sample.
* spec mode "iso": pygfx's lit isosurface (``VolumeIsoMaterial``) at the spec's first surface
  value, in its colour: the same first crossing, refined and lit by pygfx's own rules (its own
  light and Phong terms), so the hit silhouette matches and the shading does not.
* spec mode "composite" (or "xray"): pygfx cannot render it. The bench renders pygfx's closest
  mode instead, MIP by default (``--composite-as mip``): the same TF-coloured ray cast blended
  over the background, marching every ray through the whole box (no early termination); or
  ``--composite-as iso``: an opaque Phong-lit isosurface, coloured by the TF's rgb, at the first
  TF control point with non-zero opacity (``--iso-threshold`` overrides), which stops at the
  first hit (closest to an opaque composite in work, not in colour). Neither
  is the emission-absorption integral, so the image differences against volcast's composite
  reference are large by construction; the summary says ``"model_matches": false``.

Other differences from volcast's model (docs: the peer README):
* Step: pygfx's step is fixed by its shader, not configurable: clamp(sqrt(max(dims))/20, 0.1,
  0.8) voxels along the ray in voxel-index space (0.8 for a 256-voxel side); volcast's
  ``step_voxels`` (default 0.5) in voxels of the finest axis. Both are reported.
* The TF is a 4096-entry float32 RGBA colormap texture sampled with linear filtering and clamp
  to edge at s = clamp((v - lo) / (hi - lo), 0, 1) (pygfx's ``clim`` = the window); texel i
  holds TF((i + 0.5) / 4096), so the lookup is the piecewise-linear TF to within 1/4096 in s.
  u8 volumes are an r8unorm texture with hardware trilinear filtering; other types are
  converted to float32 (r32float, pygfx needs float32-filterable).
* pygfx keeps its internal colour buffer as rgba8unorm-srgb (blending in linear light, stored
  sRGB-encoded); the final pass copies it 1:1 (pixel_scale 1, no filter, no PPAA) into an
  rgba8unorm texture, so the PNG is 8-bit linear like volcast's, quantised twice (<= ~1/255).

Camera: pygfx's ``fov`` is the mean of the vertical and horizontal extent at aspect != 1; the
bench converts volcast's vertical fov so the vertical extent matches exactly, sets the eye,
``reference_up`` and looks at the target (right = f x up, up = right x f, as volcast), then
checks the resulting camera matrix against that basis. The volume sits in volcast's box: pygfx
puts voxel centres at integer data coordinates (box -0.5 .. n-0.5), so the world transform is
scale (box_max - box_min) / dims per axis and translation box_min + scale / 2.

What is timed
-------------
Each timed frame is wall-clock (time.perf_counter) around: setting the camera for the frame,
``renderer.render(scene, camera)`` (pygfx's per-frame CPU work: scene flattening and sorting,
uniform updates and uploads, command recording, then the submit of the scene pass and of the
output pass that copies the internal buffer into the target texture), and then a blocking wait
until the GPU has finished all submitted work (``device._poll_wait()``: wgpuDevicePoll with
wait=true; ``queue.on_submitted_work_done_sync()`` where that is missing). So it is
"GPU-complete" wall time that includes pygfx's CPU overhead; the image read-back is not timed
(frame 0's read-back happens after its timing stops). ``warmup`` untimed frames come first
(the camera path cycled; at least one), so shader compilation and the volume upload are not in
the numbers (the first warm-up render's time is reported as first_render_ms).

Where the adapter offers "timestamp-query", GPU timestamps are written too, by empty compute
passes put at the start and end of each of pygfx's two submits (the queue's submit is wrapped):
``gpu_ms`` is the scene submit (clear, background and the volume ray cast), ``gpu_total_ms``
runs from its start to the end of the output-pass submit (so it includes any GPU idle gap
while the CPU records the second submit). Wall-with-sync is the primary number.

Outputs in DIR: pygfx_frames.csv (frame, wall_ms[, gpu_ms, gpu_total_ms]), pygfx_summary.json,
pygfx_frame0.png (8-bit RGB of frames[0]), and, when the spec names a reference_png,
pygfx_diff0.png (|pygfx - reference| x 4) with mean / max / p99 of |difference| in the summary.
"""

from __future__ import annotations

import argparse
import gzip
import json
import math
import os
import platform
import struct
import sys
import time
import zlib
from pathlib import Path

import numpy as np

TF_TEXELS = 4096

# ---------------------------------------------------------------------------------------------
# NRRD (detached or attached header) reader


NRRD_TYPES = {
    "uchar": "u1", "unsigned char": "u1", "uint8": "u1", "uint8_t": "u1",
    "signed char": "i1", "int8": "i1", "int8_t": "i1",
    "short": "i2", "short int": "i2", "signed short": "i2", "signed short int": "i2",
    "int16": "i2", "int16_t": "i2",
    "ushort": "u2", "unsigned short": "u2", "unsigned short int": "u2", "uint16": "u2",
    "uint16_t": "u2",
    "int": "i4", "signed int": "i4", "int32": "i4", "int32_t": "i4",
    "uint": "u4", "unsigned int": "u4", "uint32": "u4", "uint32_t": "u4",
    "float": "f4", "double": "f8",
}


def read_nrrd(path: Path):
    """Returns (data as a (nz, ny, nx) array, dims [nx, ny, nz], spacing [sx, sy, sz])."""
    raw = path.read_bytes()
    if not raw.startswith(b"NRRD"):
        raise ValueError(f"{path}: not an NRRD file")
    end = raw.find(b"\n\n")
    header = raw[: end if end >= 0 else len(raw)].decode("latin-1")
    fields = {}
    for line in header.splitlines()[1:]:
        if not line or line.startswith("#") or ":=" in line:
            continue
        if ":" in line:
            k, v = line.split(":", 1)
            fields[k.strip().lower()] = v.strip()
    dims = [int(x) for x in fields["sizes"].split()]
    if len(dims) != 3 or int(fields.get("dimension", 3)) != 3:
        raise ValueError(f"{path}: need a 3-D scalar volume, sizes {dims}")
    t = fields["type"].lower()
    if t not in NRRD_TYPES:
        raise ValueError(f"{path}: unsupported type {t!r}")
    dt = np.dtype(NRRD_TYPES[t])
    if dt.itemsize > 1:
        dt = dt.newbyteorder("<" if fields.get("endian", "little") == "little" else ">")
    spacing = [1.0, 1.0, 1.0]
    if "spacings" in fields:
        spacing = [float(x) for x in fields["spacings"].split()]
    elif "space directions" in fields:
        vecs = fields["space directions"].replace("(", " ").replace(")", " ").split()
        comps = [float(c) for v in vecs for c in v.split(",") if c]
        spacing = [float(np.linalg.norm(comps[3 * i: 3 * i + 3])) for i in range(3)]
    enc = fields.get("encoding", "raw").lower()
    if "data file" in fields or "datafile" in fields:
        df = fields.get("data file", fields.get("datafile"))
        if df.upper().startswith("LIST") or "%" in df:
            raise ValueError(f"{path}: multi-file data ({df!r}) is not supported")
        payload = (path.parent / df).read_bytes()
    else:
        payload = raw[end + 2:]
    if enc in ("gzip", "gz"):
        payload = gzip.decompress(payload)
    elif enc != "raw":
        raise ValueError(f"{path}: unsupported encoding {enc!r}")
    skip = int(fields.get("byte skip", 0))
    n = dims[0] * dims[1] * dims[2]
    if skip == -1:
        payload = payload[len(payload) - n * dt.itemsize:]
    else:
        payload = payload[skip:]
    data = np.frombuffer(payload, dtype=dt, count=n)
    # volcast: voxel (i, j, k) at i + nx * (j + ny * k), x fastest -> numpy (nz, ny, nx).
    return data.reshape(dims[2], dims[1], dims[0]), dims, spacing


# ---------------------------------------------------------------------------------------------
# Minimal PNG I/O (8-bit, non-interlaced), so the bench needs no pillow


def write_png(path: Path, rgb: np.ndarray):
    rgb = np.ascontiguousarray(rgb, dtype=np.uint8)
    h, w, c = rgb.shape
    ctype = {1: 0, 3: 2, 4: 6}[c]
    rows = np.concatenate([np.zeros((h, 1), np.uint8), rgb.reshape(h, w * c)], axis=1)

    def chunk(tag, body):
        return struct.pack(">I", len(body)) + tag + body + struct.pack(">I", zlib.crc32(tag + body))

    png = b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, ctype, 0, 0, 0))
    png += chunk(b"IDAT", zlib.compress(rows.tobytes(), 6)) + chunk(b"IEND", b"")
    path.write_bytes(png)


def read_png(path: Path) -> np.ndarray:
    """Returns an (h, w, 3) uint8 array (alpha dropped, grey expanded)."""
    try:
        from PIL import Image  # fast path where pillow is installed

        with Image.open(path) as im:
            return np.asarray(im.convert("RGB"))
    except ImportError:
        pass
    b = path.read_bytes()
    if not b.startswith(b"\x89PNG\r\n\x1a\n"):
        raise ValueError(f"{path}: not a PNG")
    pos, idat, hdr = 8, [], None
    while pos < len(b):
        (n,) = struct.unpack(">I", b[pos: pos + 4])
        tag, body = b[pos + 4: pos + 8], b[pos + 8: pos + 8 + n]
        pos += 12 + n
        if tag == b"IHDR":
            hdr = struct.unpack(">IIBBBBB", body)
        elif tag == b"IDAT":
            idat.append(body)
        elif tag == b"IEND":
            break
    w, h, depth, ctype, _, _, interlace = hdr
    if depth != 8 or interlace != 0 or ctype not in (0, 2, 4, 6):
        raise ValueError(f"{path}: only 8-bit non-interlaced grey/RGB(A) PNGs are supported")
    c = {0: 1, 2: 3, 4: 2, 6: 4}[ctype]
    stride = w * c
    data = np.frombuffer(zlib.decompress(b"".join(idat)), np.uint8).reshape(h, stride + 1)
    out = np.zeros((h, stride), np.int32)
    prev = np.zeros(stride, np.int32)
    for y in range(h):
        f, row = data[y, 0], data[y, 1:].astype(np.int32)
        if f == 0:
            cur = row
        elif f == 2:
            cur = (row + prev) & 255
        elif f == 1:  # Sub: running sum per channel
            cur = np.cumsum(row.reshape(w, c), axis=0).reshape(stride) & 255
        else:  # Average / Paeth depend on the left neighbour: per pixel
            cur = row.copy()
            for x in range(stride):
                a = cur[x - c] if x >= c else 0
                up = prev[x]
                if f == 3:
                    cur[x] = (row[x] + ((a + up) >> 1)) & 255
                else:
                    ul = prev[x - c] if x >= c else 0
                    p = a + up - ul
                    pa, pb, pc = abs(p - a), abs(p - up), abs(p - ul)
                    pr = a if (pa <= pb and pa <= pc) else (up if pb <= pc else ul)
                    cur[x] = (row[x] + pr) & 255
        out[y] = cur
        prev = cur
    img = out.astype(np.uint8).reshape(h, w, c)
    if c in (1, 2):
        return np.repeat(img[:, :, :1], 3, axis=2)
    return img[:, :, :3]


# ---------------------------------------------------------------------------------------------
# Spec helpers


def resolve(p: str, spec_dir: Path, extra_dirs) -> Path:
    """A spec path: absolute, or relative to the spec; else its basename in extra_dirs."""
    cand = Path(p)
    if not cand.is_absolute():
        cand = spec_dir / cand
    if cand.exists():
        return cand
    for d in extra_dirs:
        c = Path(d) / Path(p).name
        if c.exists():
            return c
    raise FileNotFoundError(f"{p} (looked in {spec_dir} and {', '.join(map(str, extra_dirs))})")


def tf_table(points, n=TF_TEXELS) -> np.ndarray:
    """TF sampled at texel centres (i + 0.5) / n: piecewise linear, constant beyond the ends."""
    pts = np.array(sorted(points, key=lambda p: p[0]), dtype=np.float64)
    s = (np.arange(n) + 0.5) / n
    table = np.stack([np.interp(s, pts[:, 0], pts[:, 1 + c]) for c in range(4)], axis=1)
    return table.astype(np.float32)


def first_visible_s(points) -> float:
    """s of the first TF control point with non-zero opacity (the iso stand-in's threshold)."""
    pts = sorted(points, key=lambda p: p[0])
    for p in pts:
        if p[4] > 0:
            return float(p[0])
    return float(pts[-1][0])


def pygfx_fov(vfov_deg: float, aspect: float) -> float:
    # pygfx: size = 2 near tan(fov/2); height = 2 size / (1 + aspect) when the camera's aspect
    # equals the view's. We want height = 2 near tan(vfov/2).
    return math.degrees(2.0 * math.atan(math.tan(math.radians(vfov_deg) / 2.0) * (1.0 + aspect) / 2.0))


def stats(ms):
    a = np.asarray(ms, dtype=np.float64)
    if a.size == 0:
        return {}
    return {
        "median_ms": float(np.median(a)),
        "p90_ms": float(np.percentile(a, 90)),
        "mean_ms": float(a.mean()),
        "min_ms": float(a.min()),
        "max_ms": float(a.max()),
    }


# ---------------------------------------------------------------------------------------------
# GPU timestamps around pygfx's submits


class SubmitTimestamps:
    """Wraps the queue's submit so each submit gets an empty compute pass writing a timestamp
    before and after pygfx's command buffers (same submit, so no CPU gap inside)."""

    def __init__(self, wgpu, device, max_submits=4):
        self.wgpu, self.device, self.n = wgpu, device, 2 * max_submits
        self.qs = device.create_query_set(type="timestamp", count=self.n)
        self.resolve_buf = device.create_buffer(
            size=8 * self.n, usage=wgpu.BufferUsage.QUERY_RESOLVE | wgpu.BufferUsage.COPY_SRC
        )
        self.queue = device.queue
        self.cls = type(self.queue)
        self.orig = self.cls.submit
        self.k = 0
        self.active = False
        self.period = 1.0
        try:
            from wgpu.backends.wgpu_native._ffi import lib

            self.period = float(lib.wgpuQueueGetTimestampPeriod(self.queue._internal))
        except Exception:  # noqa: BLE001 - older/newer wgpu-py: assume nanoseconds
            pass
        me = self

        def submit(q, command_buffers):
            if not me.active or q is not me.queue or me.k >= me.n // 2:
                return me.orig(q, command_buffers)
            i = me.k
            me.k += 1
            return me.orig(q, [me._stamp(begin=2 * i), *command_buffers, me._stamp(end=2 * i + 1)])

        self.cls.submit = submit

    def _stamp(self, begin=None, end=None):
        enc = self.device.create_command_encoder()
        tw = {"query_set": self.qs}
        if begin is not None:
            tw["beginning_of_pass_write_index"] = begin
        if end is not None:
            tw["end_of_pass_write_index"] = end
        enc.begin_compute_pass(timestamp_writes=tw).end()
        return enc.finish()

    def start(self):
        self.k, self.active = 0, True

    def stop(self):
        self.active = False

    def read(self):
        """(gpu_ms of submit 0, gpu_ms from submit 0's start to the last submit's end)."""
        used = self.k
        if used == 0:
            return None, None
        enc = self.device.create_command_encoder()
        enc.resolve_query_set(self.qs, 0, 2 * used, self.resolve_buf, 0)
        self.orig(self.queue, [enc.finish()])
        t = np.frombuffer(self.queue.read_buffer(self.resolve_buf, 0, 16 * used), np.uint64)
        t = t.astype(np.float64) * self.period * 1e-6
        return float(t[1] - t[0]), float(t[2 * used - 1] - t[0])

    def uninstall(self):
        self.cls.submit = self.orig


# ---------------------------------------------------------------------------------------------


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("spec", type=Path)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--composite-as", choices=["mip", "iso"], default="mip",
                    help="pygfx mode that stands in for composite/xray (pygfx has neither)")
    ap.add_argument("--iso-threshold", type=float, default=None,
                    help="iso stand-in: threshold in s (default: first TF point with opacity > 0)")
    ap.add_argument("--data-dir", action="append", default=[],
                    help="extra folder to find the volume / reference by basename (repeatable)")
    ap.add_argument("--adapter", default=None,
                    help="pick the adapter whose summary contains this text (default: high-performance)")
    ap.add_argument("--no-timestamps", action="store_true", help="skip GPU timestamp queries")
    args = ap.parse_args(argv)

    spec = json.loads(args.spec.read_text())
    spec_dir = args.spec.resolve().parent
    here = Path(__file__).resolve().parent
    extra = args.data_dir + [str(here.parent.parent / ".device/data/volumes"),
                             str(here.parent.parent.parent / "shared/data/volumes"),
                             "/work/shared/data/volumes"]
    extra = list(dict.fromkeys(str(Path(d).resolve()) for d in extra))
    args.out.mkdir(parents=True, exist_ok=True)

    print(f"python {platform.python_version()} ({sys.executable})", flush=True)

    import wgpu
    import pygfx as gfx

    # --- volume
    vs = spec["volume"]
    vpath = resolve(vs["path"], spec_dir, extra)
    data, dims, file_spacing = read_nrrd(vpath)
    if list(vs.get("dims", dims)) != dims:
        raise SystemExit(f"spec dims {vs['dims']} != file dims {dims} ({vpath})")
    spacing = [float(x) for x in vs.get("spacing", file_spacing)]
    e = np.array(dims, float) * np.array(spacing)
    box_min = np.array(vs.get("box_min", -0.5 * e / e.max()), float)
    box_max = np.array(vs.get("box_max", 0.5 * e / e.max()), float)
    lo, hi = [float(x) for x in vs.get("window", [0, 255] if data.dtype == np.uint8 else
                                        [float(data.min()), float(data.max())])]
    if data.dtype == np.uint8:
        tex_data, tex_units = data, 255.0  # r8unorm: the shader sees v / 255
    else:
        tex_data, tex_units = data.astype(np.float32), 1.0  # r32float, raw values

    # --- adapter / device (timestamps if offered)
    if args.adapter:
        found = [a for a in wgpu.gpu.enumerate_adapters_sync() if args.adapter in a.summary]
        if not found:
            raise SystemExit(f"no adapter matches {args.adapter!r}: "
                             + "; ".join(a.summary for a in wgpu.gpu.enumerate_adapters_sync()))
        adapter = found[0]
    else:
        adapter = wgpu.gpu.request_adapter_sync(power_preference="high-performance")
    gfx.renderers.wgpu.select_adapter(adapter)
    use_ts = (not args.no_timestamps) and ("timestamp-query" in adapter.features)
    if use_ts:
        gfx.renderers.wgpu.enable_wgpu_features("timestamp-query")
    info = dict(adapter.info)
    print(f"adapter: {info.get('device')} | {info.get('description')} | backend "
          f"{info.get('backend_type')} | type {info.get('adapter_type')}", flush=True)

    # --- render target: an rgba8unorm texture (linear), 1:1 with pygfx's internal buffer
    W, H = [int(x) for x in spec["image"]]
    target = gfx.Texture(dim=2, size=(W, H, 1), format="rgba8unorm",
                         usage=wgpu.TextureUsage.COPY_SRC)
    renderer = gfx.renderers.WgpuRenderer(target, pixel_scale=1, pixel_filter="nearest",
                                          ppaa="none", show_fps=False)
    device = renderer.device

    # --- scene
    scene = gfx.Scene()
    bg = [float(x) for x in spec.get("background", [0, 0, 0])]
    scene.add(gfx.Background(None, gfx.BackgroundMaterial(gfx.Color.from_physical(*bg))))

    requested = spec.get("mode", "composite")
    used = requested if requested in ("mip", "iso") else args.composite_as
    table = tf_table(spec["transfer"])
    spec_iso = spec.get("iso") or []
    if requested == "iso" and spec_iso:
        # volcast iso mode: the first surface's value and colour (pygfx has one threshold).
        table[:, :3] = np.array(spec_iso[0]["color"], dtype=table.dtype)
    if used == "iso":
        table[:, 3] = 1.0  # an opaque surface coloured by the TF's rgb
    cmap = gfx.TextureMap(gfx.Texture(table, dim=1, colorspace="physical"),
                          filter="linear", wrap="clamp")
    common = dict(clim=(lo, hi), map=cmap, interpolation="linear")
    iso_threshold_s = None
    if used == "mip":
        material = gfx.VolumeMipMaterial(alpha_mode="blend", **common)
    else:
        if args.iso_threshold is not None:
            iso_threshold_s = args.iso_threshold
        elif requested == "iso" and spec_iso:
            iso_threshold_s = float(spec_iso[0]["value"])
        else:
            iso_threshold_s = first_visible_s(spec["transfer"])
        thr_raw = lo + iso_threshold_s * (hi - lo)
        # The iso shader compares the raw texture sample (v / 255 for r8unorm) to the threshold.
        material = gfx.VolumeIsoMaterial(threshold=thr_raw / tex_units, alpha_mode="solid", **common)
    vol = gfx.Volume(gfx.Geometry(grid=gfx.Texture(tex_data, dim=3)), material)
    vscale = (box_max - box_min) / np.array(dims, float)
    vol.local.scale = tuple(vscale)
    vol.local.position = tuple(box_min + 0.5 * vscale)
    scene.add(vol)

    aspect = W / H
    frames = spec["frames"]
    cam = gfx.PerspectiveCamera(pygfx_fov(float(frames[0].get("fov_deg", 40.0)), aspect), aspect)
    cam.maintain_aspect = True

    max_dist = 1e-6
    corners = np.array([[x, y, z] for x in (box_min[0], box_max[0]) for y in (box_min[1], box_max[1])
                        for z in (box_min[2], box_max[2])])
    for fr in frames:
        max_dist = max(max_dist, float(np.max(np.linalg.norm(corners - np.array(fr["eye"]), axis=1))))
    cam.depth_range = (max_dist * 1e-4, max_dist * 4.0)

    orient_err = []

    def set_camera(fr):
        eye, tgt = np.array(fr["eye"], float), np.array(fr.get("target", [0, 0, 0]), float)
        up = np.array(fr.get("up", [0, 1, 0]), float)
        cam.fov = pygfx_fov(float(fr.get("fov_deg", 40.0)), aspect)
        cam.local.position = tuple(eye)
        cam.world.reference_up = tuple(up)
        cam.look_at(tuple(tgt))
        f = (tgt - eye) / np.linalg.norm(tgt - eye)
        r = np.cross(f, up)
        r /= np.linalg.norm(r)
        u = np.cross(r, f)
        m = np.asarray(cam.world.matrix)  # columns: camera x (right), y (up), z (backwards)
        return float(max(np.abs(m[:3, 0] - r).max(), np.abs(m[:3, 1] - u).max(),
                         np.abs(m[:3, 2] + f).max()))

    def wait_idle():
        if hasattr(device, "_poll_wait"):
            device._poll_wait()
        else:
            device.queue.on_submitted_work_done_sync()

    sync_method = ("device._poll_wait() (wgpuDevicePoll wait=true)" if hasattr(device, "_poll_wait")
                   else "queue.on_submitted_work_done_sync()")

    # --- warm-up (first render compiles the shaders and uploads the volume)
    n_warm = max(int(spec.get("warmup", 5)), 1)  # at least one: it compiles and uploads
    t_first = time.perf_counter()
    for i in range(n_warm):
        set_camera(frames[i % len(frames)])
        renderer.render(scene, cam)
        wait_idle()
        if i == 0:
            t_first = (time.perf_counter() - t_first) * 1e3

    ts = SubmitTimestamps(wgpu, device) if use_ts else None

    # --- timed frames
    wall, gpu, gpu_tot = [], [], []
    frame0 = None
    for i, fr in enumerate(frames):
        if ts:
            ts.start()
        t0 = time.perf_counter()
        orient_err.append(set_camera(fr))
        renderer.render(scene, cam)
        wait_idle()
        t1 = time.perf_counter()
        wall.append((t1 - t0) * 1e3)
        if ts:
            ts.stop()
            g, gt = ts.read()
            gpu.append(g)
            gpu_tot.append(gt)
        if i == 0:
            tex = target._wgpu_object
            buf = device.queue.read_texture(
                {"texture": tex, "mip_level": 0, "origin": (0, 0, 0)},
                {"offset": 0, "bytes_per_row": 4 * W, "rows_per_image": H}, (W, H, 1))
            frame0 = np.frombuffer(buf, np.uint8).reshape(H, W, 4)[:, :, :3].copy()
    if ts:
        ts.uninstall()

    # --- outputs
    with open(args.out / "pygfx_frames.csv", "w") as fh:
        fh.write("frame,wall_ms" + (",gpu_ms,gpu_total_ms" if ts else "") + "\n")
        for i, w in enumerate(wall):
            fh.write(f"{i},{w:.4f}" + (f",{gpu[i]:.4f},{gpu_tot[i]:.4f}" if ts else "") + "\n")
    write_png(args.out / "pygfx_frame0.png", frame0)

    summary = {
        "renderer": "pygfx",
        "pygfx_version": gfx.__version__,
        "wgpu_py_version": wgpu.__version__,
        "wgpu_native_version": ".".join(map(str, getattr(
            __import__("wgpu.backends.wgpu_native", fromlist=["lib_version_info"]),
            "lib_version_info", ()))),
        "python_version": platform.python_version(),
        "adapter": {k: info.get(k) for k in ("vendor", "architecture", "device", "description",
                                              "backend_type", "adapter_type")},
        "adapter_name": info.get("device"),
        "backend": info.get("backend_type"),
        "mode_requested": requested,
        "mode_used": used,
        "model_matches": requested == "mip",
        "mode_note": (
            "pygfx VolumeMipMaterial: pixel = a rgb + (1-a) bg with (rgb, a) = TF(max sample), as volcast's mip"
            if requested == "mip" else
            (f"pygfx VolumeIsoMaterial at volcast's first surface s = {iso_threshold_s:.4f}: the same first "
             "crossing, refined by pygfx's own search and lit by pygfx's own light and Phong terms (not "
             "volcast's [shading] / [[light]]), so colours differ by construction; compare the silhouette")
            if requested == "iso" else
            f"pygfx has no front-to-back composite; rendered its '{used}' mode instead "
            + ("(TF(max sample) over the background, full-length rays, no early termination)"
               if used == "mip" else
               f"(opaque Phong-lit isosurface at s = {iso_threshold_s:.4f}, coloured by the TF's rgb there)")),
        "pygfx_step_voxels": float(min(max(math.sqrt(max(dims)) / 20.0, 0.1), 0.8)),
        "volcast_step_voxels": spec.get("step_voxels"),
        "spec_fields_unused": ["step_voxels", "termination", "reference_length"],
        "volume": str(vpath),
        "dims": dims,
        "texture_format": "r8unorm" if data.dtype == np.uint8 else "r32float",
        "window": [lo, hi],
        "image": [W, H],
        "background": bg,
        "frames": len(frames),
        "warmup": n_warm,
        "first_render_ms": float(t_first),
        "timing": ("wall: perf_counter around camera update + renderer.render() (CPU work, scene and "
                   "output-pass submits) + wait for GPU idle via " + sync_method + "; read-back not timed"),
        "camera_basis_max_error": float(max(orient_err)) if orient_err else None,
        **stats(wall),
    }
    if ts:
        summary["gpu_timestamps"] = {"gpu_ms": stats(gpu), "gpu_total_ms": stats(gpu_tot),
                                     "timestamp_period_ns": ts.period,
                                     "what": "gpu_ms: pygfx's scene submit (clear, background, volume); "
                                             "gpu_total_ms: its start to the end of the output-pass submit"}
    else:
        summary["gpu_timestamps"] = None

    ref = spec.get("reference_png")
    rpath = refimg = None
    if ref:
        try:
            rpath = resolve(ref, spec_dir, extra)
            refimg = read_png(rpath)
        except (OSError, ValueError) as exc:  # a missing reference costs the figure, not the run
            summary["reference"] = {"path": ref, "error": str(exc)}
            print(f"warning: reference_png: {exc}", file=sys.stderr)
    if refimg is not None:
        if refimg.shape != frame0.shape:
            summary["reference"] = {"path": str(rpath), "error": f"size {refimg.shape} != {frame0.shape}"}
        else:
            d = np.abs(frame0.astype(np.float64) - refimg.astype(np.float64)) / 255.0
            bgc = np.round(np.array(bg) * 255.0)
            m_p = np.any(np.abs(frame0.astype(float) - bgc) > 2, axis=2)
            m_r = np.any(np.abs(refimg.astype(float) - bgc) > 2, axis=2)
            union = np.logical_or(m_p, m_r).sum()
            summary["reference"] = {
                "path": str(rpath),
                "mean_abs_diff": float(d.mean()),
                "max_abs_diff": float(d.max()),
                "p99_abs_diff": float(np.percentile(d, 99)),
                "coverage_iou": float(np.logical_and(m_p, m_r).sum() / union) if union else 1.0,
                "note": "over RGB in 0..1 units; coverage = pixels > 2/255 off the background",
            }
            write_png(args.out / "pygfx_diff0.png", np.clip(d * 4.0 * 255.0, 0, 255).astype(np.uint8))

    (args.out / "pygfx_summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    print(json.dumps({k: summary[k] for k in ("adapter_name", "backend", "mode_used", "image",
                                              "frames", "median_ms", "p90_ms")}), flush=True)
    if "reference" in summary:
        print("reference:", json.dumps(summary["reference"]), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
