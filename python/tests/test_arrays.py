"""Arrays in: axis order, C and F order, strided slices (the same image as a contiguous
copy), what is read with one memcpy and what is gathered, and bad arrays refused with a
clear error."""

import numpy as np
import pytest

import volcast
from conftest import blob

SETTINGS = dict(size=(24, 20), camera=dict(eye=[1.2, 0.5, 0.9], up=[0, 0, 1]), transfer=[[0, 0, 0, 0, 0], [1, 1, 0.7, 0.4, 0.6]])


def render(volume, **kw):
    scene = volcast.Scene(volume, **SETTINGS, **kw)
    image, _ = scene.render(backend="cpu")
    return scene, image


def test_axis_order_is_zyx_and_x_fastest():
    arr = blob(shape=(5, 6, 7))
    vol = volcast.Scene(arr).volume
    assert vol.dims == (7, 6, 5) and vol.contiguous
    # x is the last axis of a[z, y, x]: the stored order is the C order's.
    assert np.array_equal(vol.to_array(), arr)
    xyz = volcast.Scene(arr.T, axes="xyz").volume
    assert xyz.dims == (7, 6, 5) and xyz.contiguous
    assert np.array_equal(xyz.to_array(), arr)


def test_c_f_and_strided_layouts_render_the_same_image():
    arr = blob()
    _, ref = render(arr)
    fortran = np.asfortranarray(arr)
    s, img = render(fortran)
    assert not s.volume.contiguous and np.array_equal(img, ref)
    # nibabel's order: a[x, y, z], F-ordered, is x-fastest: one memcpy.
    s, img = render(np.asfortranarray(arr.T), axes="xyz")
    assert s.volume.contiguous and np.array_equal(img, ref)
    s, img = render(np.ascontiguousarray(arr.T), axes="xyz")
    assert not s.volume.contiguous and np.array_equal(img, ref)
    # A misread axis order shows: the same voxels as (nx, ny, nz) make another image.
    _, wrong = render(np.ascontiguousarray(arr.transpose(2, 1, 0)))
    assert not np.array_equal(wrong, ref)


def test_non_contiguous_slice_equals_its_copy():
    big = blob(shape=(41, 30, 60))
    view = big[::2, 3:-3, ::-2]
    assert not view.flags.c_contiguous and not view.flags.f_contiguous
    s_view, img_view = render(view)
    s_copy, img_copy = render(np.ascontiguousarray(view))
    assert not s_view.volume.contiguous and s_copy.volume.contiguous
    assert np.array_equal(s_view.volume.to_array(), view)
    assert np.array_equal(img_view, img_copy)


def test_array_likes_are_converted():
    arr = blob(shape=(4, 5, 6), dtype=np.uint8)
    _, ref = render(arr)

    class LayerData:
        """An object with __array__, as napari's and dask's arrays are."""

        def __array__(self, dtype=None, copy=None):
            return arr

    _, img = render(LayerData())
    assert np.array_equal(img, ref)
    # A nested list becomes int64, which volcast does not store: the error says so.
    with pytest.raises(ValueError, match="int64|<i8"):
        volcast.Scene(arr.tolist())


@pytest.mark.parametrize(
    "bad, match",
    [
        (np.zeros((2, 3, 4, 5), np.float32), r"3-D array of shape \(nz, ny, nx\); got a 4-D array of shape \[2, 3, 4, 5\]"),
        (np.zeros((4, 5), np.float32), r"got a 2-D array"),
        (np.zeros((0, 4, 4), np.float32), r"zero axis"),
        (np.array([[[1, None]]], dtype=object), r"dtype object \(\|O\) is not one volcast stores"),
        (np.zeros((2, 2, 2), np.int64), r"dtype int64 \(<i8\) is not one volcast stores.*astype"),
        (np.zeros((2, 2, 2), np.float16), r"dtype float16 \(<f2\) is not one volcast stores"),
        (np.zeros((2, 2, 2), bool), r"dtype bool \(\|b1\) is not one volcast stores"),
    ],
)
def test_bad_arrays_raise_value_errors(bad, match):
    with pytest.raises(ValueError, match=match):
        volcast.Scene(bad)


def test_a_non_native_byte_order_renders_the_native_image():
    arr = blob(shape=(6, 5, 4), dtype=np.int16)
    swapped = arr.astype(arr.dtype.newbyteorder(">" if arr.dtype.byteorder in ("=", "<") else "<"))
    assert swapped.dtype.byteorder not in ("=", "|")
    a, _ = volcast.Scene(arr, size=(12, 10)).render(backend="cpu")
    b, _ = volcast.Scene(swapped, size=(12, 10)).render(backend="cpu")
    assert np.array_equal(a, b)


def test_nan_voxels_are_refused_or_replaced():
    arr = blob(shape=(4, 5, 6))
    arr[2, 3, 1] = np.nan
    with pytest.raises(ValueError, match=r"voxel \(1, 3, 2\) is NaN; give `nan = <value>`"):
        volcast.Scene(arr)
    arr[0, 0, 0] = -np.inf
    with pytest.raises(ValueError, match=r"voxel \(0, 0, 0\) is -inf"):
        volcast.Scene(arr)
    scene = volcast.Scene(arr, nan=0.0)
    stored = scene.volume.to_array()
    assert stored[2, 3, 1] == 0 and stored[0, 0, 0] == 0
    with pytest.raises(ValueError, match=r"nan replacement 300 is outside the range of u8"):
        volcast.Scene(np.zeros((2, 2, 2), np.uint8), nan=300)


def test_not_an_array():
    with pytest.raises(TypeError, match="must be a numpy.ndarray"):
        volcast._volcast.VolumeData(object())
    with pytest.raises(ValueError, match=r"axes 'zxy'|axes \"zxy\""):
        volcast.Scene(blob(shape=(2, 2, 2)), axes="zxy")
