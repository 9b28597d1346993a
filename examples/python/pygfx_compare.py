"""Compare volcast's image of an array with pygfx's of the same array: MIP and iso.

    python examples/python/pygfx_compare.py [OUT_DIR]

pygfx (WGSL ray casting on wgpu-py) renders the same volume, window, TF, camera and image
size, set up as benches/peers/pygfx_bench.py sets it (that file explains each conversion:
the fov, the voxel-centre transform, the TF texture). The two renderers share the model of
MIP but not its sampling (pygfx marches its own fixed step and refines the maximum), and
pygfx's iso-surface is shaded by its own light, so the bounds are:

* MIP: mean absolute difference of the RGB (0-255) at most MIP_MEAN_TOL, as both see the same
  maxima up to their steps;
* iso: the surfaces' silhouettes (pixels off the background) overlap with an intersection
  over union of at least ISO_IOU_TOL; the shading is not compared.

Needs a GPU adapter pygfx can use and pygfx (``pip install pygfx``); the test
(python/tests/test_examples.py) skips with a message where either is missing. CI installs no
pygfx: this comparison is run on device machines.
"""

import math
import pathlib
import sys

import numpy as np

import volcast

MIP_MEAN_TOL = 6.0
ISO_IOU_TOL = 0.9


def volume():
    z, y, x = np.mgrid[-1:1:48j, -1:1:56j, -1:1:64j]
    v = np.exp(-3 * ((x - 0.2) ** 2 + 2 * y**2 + z**2)) + 0.6 * np.exp(-20 * ((x + 0.5) ** 2 + (y - 0.4) ** 2 + (z + 0.3) ** 2))
    return (v / v.max()).astype(np.float32)


def pygfx_render(data, mode, transfer, eye, size, iso_value=None):
    import pygfx as gfx
    import wgpu

    w, h = size
    nz, ny, nx = data.shape
    dims = np.array([nx, ny, nz], float)
    box_max = 0.5 * dims / dims.max()
    box_min = -box_max
    target = gfx.Texture(dim=2, size=(w, h, 1), format="rgba8unorm", usage=wgpu.TextureUsage.COPY_SRC)
    renderer = gfx.renderers.WgpuRenderer(target, pixel_scale=1, pixel_filter="nearest", ppaa="none", show_fps=False)
    scene = gfx.Scene()
    scene.add(gfx.Background(None, gfx.BackgroundMaterial(gfx.Color.from_physical(0, 0, 0))))
    pts = np.array(transfer, float)
    s = (np.arange(4096) + 0.5) / 4096
    table = np.stack([np.interp(s, pts[:, 0], pts[:, 1 + c]) for c in range(4)], axis=1).astype(np.float32)
    lo, hi = float(data.min()), float(data.max())
    if mode == "iso":
        table[:, 3] = 1.0
    cmap = gfx.TextureMap(gfx.Texture(table, dim=1, colorspace="physical"), filter="linear", wrap="clamp")
    common = dict(clim=(lo, hi), map=cmap, interpolation="linear")
    if mode == "mip":
        material = gfx.VolumeMipMaterial(alpha_mode="blend", **common)
    else:
        material = gfx.VolumeIsoMaterial(threshold=lo + iso_value * (hi - lo), alpha_mode="solid", **common)
    vol = gfx.Volume(gfx.Geometry(grid=gfx.Texture(data, dim=3)), material)
    scale = (box_max - box_min) / dims
    vol.local.scale = tuple(scale)
    vol.local.position = tuple(box_min + 0.5 * scale)
    scene.add(vol)
    aspect = w / h
    fov = math.degrees(2 * math.atan(math.tan(math.radians(40.0) / 2) * (1 + aspect) / 2))
    cam = gfx.PerspectiveCamera(fov, aspect)
    cam.maintain_aspect = True
    cam.depth_range = (1e-3, 20.0)
    cam.local.position = tuple(eye)
    cam.world.reference_up = (0, 0, 1)
    cam.look_at((0, 0, 0))
    renderer.render(scene, cam)
    buf = renderer.device.queue.read_texture(
        {"texture": target._wgpu_object, "mip_level": 0, "origin": (0, 0, 0)},
        {"offset": 0, "bytes_per_row": 4 * w, "rows_per_image": h},
        (w, h, 1),
    )
    return np.frombuffer(buf, np.uint8).reshape(h, w, 4)[:, :, :3].copy()


def main(out=None, backend="wgpu"):
    data = volume()
    eye, size = [1.4, -1.1, 0.9], (128, 96)
    transfer = [[0, 0, 0, 0, 0], [0.2, 0.1, 0.2, 0.6, 0.2], [1, 1, 0.9, 0.5, 1]]
    common = dict(transfer=transfer, camera=dict(eye=eye, up=[0, 0, 1], fov=40), size=size)
    results = {}
    mip, _ = volcast.Scene(data, mode="mip", **common).render(backend=backend)
    peer = pygfx_render(data, "mip", transfer, eye, size)
    mean = float(np.abs(mip[..., :3].astype(float) - peer.astype(float)).mean())
    assert mean <= MIP_MEAN_TOL, f"MIP: mean |volcast - pygfx| = {mean:.2f} > {MIP_MEAN_TOL}"
    results["mip_mean_abs"] = mean
    iso_value = 0.4
    iso, _ = volcast.Scene(data, mode="iso", iso=[dict(value=iso_value)], **common).render(backend=backend)
    peer_iso = pygfx_render(data, "iso", transfer, eye, size, iso_value=iso_value)
    a, b = iso[..., :3].max(axis=2) > 0, peer_iso.max(axis=2) > 0
    iou = float((a & b).sum() / max((a | b).sum(), 1))
    assert iou >= ISO_IOU_TOL, f"iso: silhouette IoU {iou:.3f} < {ISO_IOU_TOL}"
    results["iso_iou"] = iou
    if out:
        d = pathlib.Path(out)
        d.mkdir(parents=True, exist_ok=True)
        mip.save(d / "volcast_mip.png")
        iso.save(d / "volcast_iso.png")
        volcast.Image.save(peer.view(volcast.Image), d / "pygfx_mip.png")
        volcast.Image.save(peer_iso.view(volcast.Image), d / "pygfx_iso.png")
    print(results)
    return results


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else None)
