"""Render a NIfTI volume read by nibabel (the anatomical scan nibabel ships for its tests).

    python examples/python/nibabel_volume.py [OUT.png]

nibabel gives the voxels as ``a[x, y, z]`` (its index order, F-ordered in memory), which
volcast takes with ``axes="xyz"``: x-fastest already, so the buffer is read with one memcpy.
The same file through volcast's own NIfTI loader renders the same image, which ``main``
checks (run as a test by python/tests/test_examples.py).
"""

import os
import sys

import numpy as np

import volcast


def settings():
    return dict(
        transfer=[[0, 0, 0, 0, 0], [0.25, 0.3, 0.2, 0.1, 0.0], [0.5, 0.9, 0.7, 0.6, 0.15], [1, 1, 1, 1, 0.6]],
        camera=dict(eye=[0.4, -1.9, 0.9], up=[0, 0, 1], fov=35),
        size=(160, 128),
        shading=dict(ambient=0.3),
    )


def main(out=None, backend="cpu"):
    import nibabel
    from nibabel.testing import data_path

    path = os.path.join(data_path, "anatomical.nii")
    img = nibabel.load(path)
    data = np.asanyarray(img.dataobj)  # the stored values (scl_slope applied where set)
    spacing = [float(z) for z in img.header.get_zooms()[:3]]
    scene = volcast.Scene(data, axes="xyz", spacing=spacing, **settings())
    assert scene.volume.contiguous, "an F-ordered a[x, y, z] is read with one memcpy"
    image, stats = scene.render(backend=backend)
    # volcast's own reader of the same file: the same voxels, so the same image.
    reference, _ = volcast.Scene(path, **settings()).render(backend=backend)
    assert np.array_equal(image, reference), "nibabel's array and volcast's loader disagree"
    assert len(np.unique(image[..., :3])) > 20, "the image is (nearly) empty"
    if out:
        image.save(out)
    print(f"{path}: {data.shape} {data.dtype}, spacing {spacing}: {stats['samples']} samples on {stats['adapter']}")
    return image, stats


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else None)
