"""The API around a render: defaults and names shared with the scene file, load / save
round trips, replace / update, errors with the CLI's messages, volcast.open on the CLI's
formats, Jupyter display (PNG and animated PNG), and no panic reaching Python."""

import json
import pathlib
import subprocess
import sys

import numpy as np
import pytest

import volcast
from conftest import REPO, blob, read_png, run_cli


def test_defaults_are_the_scene_files(tmp_path):
    scene = volcast.Scene(blob(shape=(4, 5, 6)))
    d = scene.to_dict(resolved=True)
    assert d["image"]["size"] == [256, 256]
    assert d["render"]["mode"] == "composite" and d["render"]["step"] == 0.5 and d["render"]["skip"] == "ert"
    assert d["camera"]["eye"] == [0.0, 0.0, 2.0] and d["camera"]["fov"] == 40.0
    assert scene.size == (256, 256)


def test_save_load_round_trip(tmp_path):
    scene = volcast.Scene(blob(dtype=np.uint8), size=(20, 16), mode="mip", window=[10, 200], spacing=[1, 1, 2])
    scene.save(tmp_path / "a.toml")
    text = (tmp_path / "a.toml").read_text()
    assert text.startswith("# Written by the volcast Python module") and 'path = "a.raw"' in text
    loaded = volcast.Scene.load(tmp_path / "a.toml")
    assert loaded.to_dict(resolved=True)["render"] == scene.to_dict(resolved=True)["render"]
    assert loaded.volume.spacing == (1.0, 1.0, 2.0)
    a, _ = scene.render(backend="cpu")
    b, _ = loaded.render(backend="cpu")
    assert np.array_equal(a, b)
    # Saved again elsewhere, the volume path is rebased onto the new folder.
    (tmp_path / "sub").mkdir()
    loaded.save(tmp_path / "sub" / "b.toml")
    c, _ = volcast.Scene.load(tmp_path / "sub" / "b.toml").render(backend="cpu")
    assert np.array_equal(a, c)


def test_replace_shares_the_volume_and_update_is_atomic():
    scene = volcast.Scene(blob(), size=(16, 16))
    other = scene.replace(mode="mip", camera=dict(eye=[0, 0, 2]))
    assert other.volume is scene.volume
    assert scene.to_dict(resolved=True)["render"]["mode"] == "composite"
    assert other.camera["eye"] == [0.0, 0.0, 2.0]
    with pytest.raises(ValueError, match=r"\[render\] step 0.0001 must be >= 0.001 voxels"):
        scene.update(step=0.0001)
    assert scene.to_dict(resolved=True)["render"]["step"] == 0.5
    scene.camera = dict(eye=[2, 0, 0])
    assert scene.camera["eye"] == [2.0, 0.0, 0.0]
    spaced = scene.replace(spacing=[1, 1, 3])
    assert spaced.volume.spacing == (1.0, 1.0, 3.0) and scene.volume.spacing == (1.0, 1.0, 1.0)


def test_scene_errors_are_the_clis(tmp_path, volcast_bin):
    """The same bad scene through the CLI and through Scene.load: the same message."""
    base = '[volume]\nphantom = "sphere"\nsize = 8\n'
    cases = {
        "step": base + "[render]\nstep = 0.0001\n",
        "unknown": base + "[render]\nstepp = 1\n",
        "iso": base + '[render]\nmode = "iso"\n',
        "light": base + "[[light]]\ndirection = [0, 0, 1]\n",
        "missing": '[volume]\npath = "nowhere.nrrd"\n',
    }
    for name, text in cases.items():
        path = tmp_path / f"{name}.toml"
        path.write_text(text)
        code, err = run_cli(volcast_bin, "render", path, "-o", tmp_path / "x.png", "--backend", "cpu")
        assert code == 1, (name, err)
        assert err.startswith("volcast: error: "), err
        cli = err.strip().removeprefix("volcast: error: ")
        kind = FileNotFoundError if name == "missing" else ValueError
        with pytest.raises(kind) as e:
            volcast.Scene.load(path)
        assert str(e.value).strip() == cli, name


def test_keyword_errors_name_the_key():
    arr = blob(shape=(4, 4, 4))
    with pytest.raises(ValueError, match=r"\[render\] mode = \"iso\" needs at least one \[\[iso\]\]"):
        volcast.Scene(arr, mode="iso")
    with pytest.raises(ValueError, match="unknown variant `fast-please`"):
        volcast.Scene(arr, skip="fast-please")
    with pytest.raises(ValueError, match="unknown field `colour`"):
        volcast.Scene(arr, mode="iso", iso=[dict(value=0.5, colour=[1, 0, 0])])
    with pytest.raises(TypeError, match="unknown setting 'stepsize'"):
        volcast.Scene(arr, stepsize=1)
    with pytest.raises(ValueError, match=r"\[volume\] window \[5.0, 1.0\] needs finite lo < hi"):
        volcast.Scene(arr, window=[5, 1])
    with pytest.raises(ValueError, match="size"):
        volcast.Scene(arr).render(size=(-1, 4), backend="cpu")
    with pytest.raises(ValueError, match="backend 'vulkan'"):
        volcast.Renderer("vulkan")
    with pytest.raises(FileNotFoundError, match="nowhere.nrrd"):
        volcast.Scene("nowhere.nrrd")


def test_open_reads_the_clis_formats(tmp_path):
    # raw, with the raw keys
    arr = blob(shape=(3, 4, 5), dtype=np.int16)
    (tmp_path / "v.raw").write_bytes(arr.astype("<i2").tobytes())
    got, spacing = volcast.open(tmp_path / "v.raw", dims=[5, 4, 3], type="i16", spacing=[1, 2, 3])
    assert np.array_equal(got, arr) and spacing == (1.0, 2.0, 3.0) and got.dtype == np.int16
    # MetaImage fixtures of the Rust tests (SimpleITK-written)
    got, spacing = volcast.open(REPO / "tests" / "fixtures" / "metaimage" / "u16.mhd")
    assert got.ndim == 3 and got.dtype == np.uint16
    with pytest.raises(ValueError, match="truncated|bytes"):
        volcast.open(REPO / "tests" / "fixtures" / "metaimage" / "truncated.mhd")
    # What open returns goes straight back into a Scene: the same image as the file's scene.
    a, _ = volcast.Scene(got, spacing=spacing, size=(16, 16)).render(backend="cpu")
    b, _ = volcast.Scene(REPO / "tests" / "fixtures" / "metaimage" / "u16.mhd", size=(16, 16)).render(backend="cpu")
    assert np.array_equal(a, b)


def test_images_display_inline_as_png(tmp_path):
    image, _ = volcast.Scene(blob(), size=(20, 12)).render(backend="cpu")
    assert isinstance(image, volcast.Image) and isinstance(image, np.ndarray)
    png = image._repr_png_()
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    (tmp_path / "r.png").write_bytes(png)
    assert np.array_equal(read_png(tmp_path / "r.png"), image)
    image.save(tmp_path / "s.png")
    assert (tmp_path / "s.png").read_bytes() == png
    # A float render rounds to the same 8 bits.
    fimage, _ = volcast.Scene(blob(), size=(20, 12)).render(backend="cpu", dtype="float32")
    assert fimage.dtype == np.float32 and fimage._repr_png_() == png
    # A slice that is no image shows as an array.
    assert image[0, 0]._repr_png_() is None


def test_orbit_animation(tmp_path):
    scene = volcast.Scene(blob(), size=(16, 12), camera=dict(eye=[1.5, 0, 0.5], up=[0, 0, 1]))
    anim, stats = volcast.orbit(scene, frames=6, backend="cpu")
    assert len(anim) == 6 and len(stats) == 6
    assert not np.array_equal(anim.frames[0], anim.frames[3])
    # A full turn comes back: the frame after the last would be the first.
    again, _ = volcast.orbit(scene, frames=1, backend="cpu")
    assert np.array_equal(again.frames[0], anim.frames[0])
    data = anim._repr_png_()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and b"acTL" in data and data.count(b"fcTL") == 6
    anim.save(tmp_path / "orbit.png")
    assert (tmp_path / "orbit.png").read_bytes() == data


def test_no_panic_reaches_python():
    """Values past every limit come back as exceptions (never pyo3's PanicException, which
    `except Exception` would miss)."""
    arr = blob(shape=(4, 4, 4))
    for kw in [
        dict(size=(0, 10)),
        dict(size=(70000, 10)),
        dict(tile=[3, 5]),
        dict(tf_table=10**9),
        dict(camera=dict(eye=[1e300, 0, 0])),
        dict(camera=dict(eye=[0, 0, 0])),
        dict(samples_per_pass=0),
        dict(transfer=[]),
        dict(transfer=[[2, 0, 0, 0, 0]]),
        dict(spacing=[1, 1, 0]),
        dict(background=[2, 0, 0]),
        dict(step=float("nan")),
        dict(jitter_seed=3),
    ]:
        with pytest.raises(Exception) as e:
            volcast.Scene(arr, **kw).render(backend="cpu")
        assert isinstance(e.value, (ValueError, TypeError, OverflowError)), (kw, type(e.value), e.value)


def test_stats_have_the_clis_keys(tmp_path, volcast_bin):
    scene = volcast.Scene(blob(), size=(8, 8))
    scene.save(tmp_path / "s.toml")
    code, err = run_cli(volcast_bin, "render", tmp_path / "s.toml", "-o", tmp_path / "o.png", "--backend", "cpu", "--stats", tmp_path / "o.json")
    assert code == 0, err
    _, stats = scene.render(backend="cpu")
    assert list(stats) == list(json.loads((tmp_path / "o.json").read_text()))
    assert stats["resources_created"] == 0


def test_module_imports_in_a_fresh_venv_with_only_numpy(tmp_path):
    """The wheel .ci/run built (VOLCAST_WHEEL) installs into a new venv holding numpy alone
    and renders there."""
    import os

    wheel = os.environ.get("VOLCAST_WHEEL")
    if not wheel:
        message = "VOLCAST_WHEEL (the built wheel) is not set; .ci/run sets it"
        if os.environ.get("CI"):
            pytest.fail(message)
        pytest.skip(message)
    venv = tmp_path / "fresh"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
    py = venv / "bin" / "python"
    subprocess.run([str(py), "-m", "pip", "install", "-q", "numpy", wheel], check=True, timeout=600)
    listed = subprocess.run([str(py), "-m", "pip", "list", "--format=freeze"], capture_output=True, text=True, check=True).stdout
    names = sorted(line.split("==")[0].lower() for line in listed.split())
    assert [n for n in names if n not in ("pip", "setuptools", "wheel")] == ["numpy", "volcast"], names
    code = (
        "import numpy as np, volcast\n"
        "img, st = volcast.Scene(np.ones((4, 4, 4), np.float32), size=(8, 6), window=[0, 2]).render(backend='cpu')\n"
        "assert img.shape == (6, 8, 4) and st['rays'] == 48, st\n"
        "print(volcast.__file__)\n"
    )
    out = subprocess.run([str(py), "-c", code], capture_output=True, text=True, cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    assert str(venv) in out.stdout
