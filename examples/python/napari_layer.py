"""Render the data of a napari image layer.

    python examples/python/napari_layer.py [OUT.png]

A napari Image layer holds its data as ``(z, y, x)`` with ``scale`` in the same order, which
is volcast's default axis order; the spacing is the scale reversed into (x, y, z). Needs
napari (``pip install napari``); the test (python/tests/test_examples.py) skips with a message
where it is missing, as in CI, which does not install it (its Qt stack is far larger than the
rest of the test environment).
"""

import sys

import numpy as np

import volcast


def main(out=None, backend="cpu"):
    import napari

    z, y, x = np.mgrid[-1:1:40j, -1:1:48j, -1:1:56j]
    data = (np.sin(6 * x) * np.cos(5 * y) * np.exp(-2 * z**2) > 0.3).astype(np.uint8) * 200
    layer = napari.layers.Image(data, scale=(2.0, 1.0, 1.0), name="bands")
    spacing = [float(s) for s in layer.scale[::-1]]
    transfer = [[0, 0, 0, 0, 0], [1, 0.9, 0.6, 0.3, 0.3]]
    camera = dict(eye=[1.3, 1.1, 0.8], up=[0, 0, 1])
    scene = volcast.Scene(np.asarray(layer.data), spacing=spacing, transfer=transfer, camera=camera, size=(96, 80))
    image, stats = scene.render(backend=backend)
    # The layer's data is the array given: the same image as the array rendered directly.
    direct, _ = volcast.Scene(data, spacing=[1, 1, 2], transfer=transfer, camera=camera, size=(96, 80)).render(backend=backend)
    assert np.array_equal(image, direct)
    assert len(np.unique(image[..., :3])) > 5
    if out:
        image.save(out)
    return image, stats


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else None)
