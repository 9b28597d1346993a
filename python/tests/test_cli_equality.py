"""The Python module's images equal ``volcast render``'s of the same scene, bit for bit, on
the CPU reference, wgpu and OpenCL: the scene is saved with ``Scene.save`` (the viewer's
writer), rendered by the CLI binary, and compared with the module's own render (PNG bytes
and pixels), and the stats carry the same keys and counters."""

import json

import numpy as np
import pytest

import volcast
from conftest import blob, read_png, run_cli

SCENES = {
    # Lit composite through nn-octant's maps, a float volume, a perspective camera.
    "composite_lit": dict(
        dtype=np.float32,
        settings=dict(
            transfer=[[0, 0, 0, 0, 0], [0.3, 0.9, 0.5, 0.2, 0.05], [1, 1, 1, 0.9, 0.6]],
            camera=dict(eye=[1.1, 0.7, 1.4], up=[0, 0, 1], fov=35),
            skip="nn-octant",
            shading=dict(ambient=0.25),
            lights=[dict(direction=[-1, 1, 1], color=[1, 0.9, 0.8])],
            spacing=[1.0, 1.2, 0.9],
        ),
    ),
    # Two iso-surfaces of a 16-bit volume with a window.
    "iso_u16": dict(
        dtype=np.uint16,
        settings=dict(
            mode="iso",
            iso=[dict(value=0.35, color=[0.9, 0.8, 0.7], opacity=0.5), dict(value=0.7)],
            window=[0, 60000],
            camera=dict(eye=[-1.2, 1.0, 0.9]),
        ),
    ),
    # MIP of an int16 volume, orthographic.
    "mip_ortho": dict(
        dtype=np.int16,
        settings=dict(mode="mip", camera=dict(eye=[0, -2, 0.3], up=[0, 0, 1], projection="orthographic", half_height=0.6)),
    ),
}


@pytest.mark.parametrize("name", sorted(SCENES))
def test_image_equals_cli(name, backend, tmp_path, volcast_bin):
    spec = SCENES[name]
    scene = volcast.Scene(blob(dtype=spec["dtype"]), size=(40, 32), **spec["settings"])
    toml = tmp_path / "scene.toml"
    raw = scene.save(toml)
    assert raw and (tmp_path / "scene.raw").is_file()
    code, err = run_cli(volcast_bin, "render", toml, "-o", tmp_path / "cli.png", "--backend", backend, "--stats", tmp_path / "cli.json")
    assert code == 0, err
    image, stats = scene.render(backend=backend)
    assert image.shape == (32, 40, 4) and image.dtype == np.uint8
    image.save(tmp_path / "py.png")
    cli_pixels = read_png(tmp_path / "cli.png")
    diff = np.abs(cli_pixels.astype(int) - image.astype(int))
    assert diff.max() == 0, f"{name} on {backend}: {np.count_nonzero(diff.any(axis=2))} pixels differ (max {diff.max()})"
    assert (tmp_path / "py.png").read_bytes() == (tmp_path / "cli.png").read_bytes()
    # The image is not trivially empty: the comparison could fail.
    assert len(np.unique(image[..., :3])) > 5
    cli_stats = json.loads((tmp_path / "cli.json").read_text())
    assert set(stats) == set(cli_stats)
    for key in ("backend", "mode", "width", "height", "rays", "hits", "samples", "terminated", "iso", "lit", "skip"):
        assert stats[key] == cli_stats[key], key
    # The saved file, loaded back, is the same scene.
    again, _ = volcast.Scene.load(toml).render(backend=backend)
    assert np.array_equal(again, image)


def test_loaded_scene_file_equals_cli(tmp_path, volcast_bin):
    """A scene file the module did not write (a phantom): Scene.load renders the CLI's image."""
    toml = tmp_path / "phantom.toml"
    toml.write_text(
        '[volume]\nphantom = "marschner-lobb"\nsize = 24\n\n[transfer]\npoints = [[0, 0, 0, 0, 0], [1, 1, 0.6, 0.3, 0.4]]\n\n'
        '[camera]\neye = [1.0, 1.2, 0.8]\n\n[image]\nsize = [36, 30]\n\n[render]\nmode = "xray"\n'
    )
    code, err = run_cli(volcast_bin, "render", toml, "-o", tmp_path / "cli.png", "--backend", "cpu")
    assert code == 0, err
    image, stats = volcast.Scene.load(toml).render(backend="cpu")
    assert np.array_equal(read_png(tmp_path / "cli.png"), image)
    assert stats["mode"] == "xray" and stats["rays"] == 36 * 30


@pytest.mark.parametrize("dtype", volcast.DTYPES)
def test_every_dtype_equals_cli(dtype, tmp_path, volcast_bin):
    arr = blob(dtype=dtype)
    scene = volcast.Scene(arr, size=(24, 20), camera=dict(eye=[1.0, 0.9, 1.3]), transfer=[[0, 0, 0, 0, 0], [1, 0.9, 0.7, 0.5, 0.7]])
    assert scene.volume.dtype == np.dtype(dtype).name.replace("uint", "u").replace("int", "i").replace("float", "f")
    assert np.array_equal(scene.volume.to_array(), arr)
    scene.save(tmp_path / "s.toml")
    code, err = run_cli(volcast_bin, "render", tmp_path / "s.toml", "-o", tmp_path / "cli.png", "--backend", "cpu")
    assert code == 0, err
    image, _ = scene.render(backend="cpu")
    assert np.array_equal(read_png(tmp_path / "cli.png"), image)
