"""Each script of examples/python/ run as a test (its ``main`` checks its own result); an
example whose package is not installed skips with a message saying which (README "Python")."""

import importlib.util
import os

import pytest

from conftest import REPO, backend_available

EXAMPLES = REPO / "examples" / "python"


def load(name):
    spec = importlib.util.spec_from_file_location(name, EXAMPLES / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_nibabel_volume(tmp_path):
    # nibabel is in the CI venv (.ci/run): under CI its absence is a failure.
    if not os.environ.get("CI"):
        pytest.importorskip("nibabel", reason="nibabel is not installed (pip install nibabel)")
    image, stats = load("nibabel_volume").main(tmp_path / "nibabel.png")
    assert (tmp_path / "nibabel.png").is_file() and stats["rays"] == 160 * 128


def test_napari_layer(tmp_path):
    pytest.importorskip("napari", reason="napari is not installed (pip install napari); CI does not install it")
    load("napari_layer").main(tmp_path / "napari.png")


def test_pygfx_compare(tmp_path):
    pytest.importorskip("pygfx", reason="pygfx is not installed (pip install pygfx); the comparison runs on device machines")
    if not backend_available("wgpu"):
        pytest.skip("no wgpu adapter")
    results = load("pygfx_compare").main(tmp_path)
    assert set(results) == {"mip_mean_abs", "iso_iou"}
