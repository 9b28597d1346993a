"""A Renderer keeps its device, pipelines, uploads and skip structures across frames: a loop
of 20 frames over cameras (and one over TFs) creates no buffer, texture or pipeline after
its first frame (stats' ``resources_created``, counted by the wgpu backend's creation calls);
the CPU reference reports 0; the GIL is released while a frame renders."""

import threading

import numpy as np
import pytest

import volcast
from conftest import backend_available, blob


def needs(name):
    if not backend_available(name):
        pytest.skip(f"no {name} device here")


@pytest.mark.parametrize("skip", ["ert", "nn-octant", "block"])
def test_camera_loop_creates_nothing_after_the_first_frame(skip):
    needs("wgpu")
    renderer = volcast.Renderer("wgpu")
    scene = volcast.Scene(blob(), size=(32, 24), skip=skip, transfer=[[0, 0, 0, 0, 0], [0.5, 0, 0, 0, 0], [1, 1, 1, 1, 0.8]])
    created, images = [], []
    for i in range(20):
        view = scene.replace(camera=scene._core.orbit_camera(18.0 * i, 0.0))
        image, stats = renderer.render(view)
        created.append(stats["resources_created"])
        images.append(image)
    # The first frame uploads the volume and TF, builds the skip structures and compiles.
    assert created[0] > 0, created
    assert created[1:] == [0] * 19, created
    # The cameras did move: the loop rendered different views.
    assert not np.array_equal(images[0], images[5])


def test_tf_loop_rewrites_the_table_in_place():
    needs("wgpu")
    renderer = volcast.Renderer("wgpu")
    scene = volcast.Scene(blob(), size=(32, 24))
    created = []
    for i in range(20):
        a = 0.1 + 0.04 * i
        _, stats = renderer.render(scene.replace(transfer=[[0, 0, 0, 0, 0], [1, 1, 0.8, 0.5, a]]))
        created.append(stats["resources_created"])
    assert created[0] > 0 and created[1:] == [0] * 19, created


def test_a_new_renderer_pays_setup_again():
    """The counter can fail: a fresh Renderer's first frame of the same scene creates again."""
    needs("wgpu")
    scene = volcast.Scene(blob(), size=(32, 24))
    for _ in range(2):
        _, stats = volcast.Renderer("wgpu").render(scene)
        assert stats["resources_created"] > 0
    # A new image size needs new frame buffers.
    r = volcast.Renderer("wgpu")
    r.render(scene)
    _, stats = r.render(scene, size=(33, 24))
    assert stats["resources_created"] > 0


def test_cpu_reports_zero():
    _, stats = volcast.Renderer("cpu").render(volcast.Scene(blob(shape=(4, 5, 6)), size=(8, 8)))
    assert stats["resources_created"] == 0


def test_gil_is_released_during_a_render():
    scene = volcast.Scene(blob(shape=(48, 48, 48)), size=(160, 160), step=0.25)
    renderer = volcast.Renderer("cpu")
    renderer.render(scene, size=(8, 8))
    done = []
    t = threading.Thread(target=lambda: done.append(renderer.render(scene)))
    spins = 0
    t.start()
    while t.is_alive():
        spins += 1
    t.join()
    assert done and done[0][0].shape == (160, 160, 4)
    # With the GIL held by the render this loop could not run while the thread lived.
    assert spins > 1000, spins
