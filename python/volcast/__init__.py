"""volcast: GPU volume ray casting of NumPy arrays; images and statistics out.

The renderer is the volcast Rust library (wgpu compute shaders, the fragment path, OpenCL,
and the float64 CPU reference), reached through the extension module ``volcast._volcast``;
nothing here renders. A scene is the scene file's content as keyword arguments, with the
file's names and defaults (README "Scene files"), checked by the file's own code, so an
error names the key and says what the CLI says.

Axis order: a volume array is indexed ``a[z, y, x]`` (shape ``(nz, ny, nx)``, NumPy's and
scikit-image's order), or ``a[x, y, z]`` with ``axes="xyz"`` (nibabel's). x is volcast's
fastest axis: a C-ordered ``(nz, ny, nx)`` array or an F-ordered ``(nx, ny, nz)`` one with
``axes="xyz"`` is read from its buffer with one memcpy; any other layout (F-ordered zyx,
C-ordered xyz, a strided or reversed slice) is gathered element by element into x-fastest
order: the same voxels, the same image. Either way the volume holds its own copy of the
voxels (a render runs without the GIL and must not read memory Python may change meanwhile).

    >>> import numpy as np, volcast
    >>> z, y, x = np.mgrid[-1:1:64j, -1:1:64j, -1:1:64j]
    >>> blob = np.exp(-4 * (x**2 + y**2 + z**2)).astype(np.float32)
    >>> scene = volcast.Scene(blob, camera=dict(eye=[1.2, 0.8, 1.5], up=[0, 0, 1]),
    ...                       transfer=[[0, 0, 0, 0, 0], [1, 1, 0.8, 0.6, 0.5]])
    >>> image, stats = scene.render(size=(128, 96), backend="cpu")
    >>> image.shape, image.dtype, stats["rays"]
    ((96, 128, 4), dtype('uint8'), 12288)
"""

import json as _json
import os as _os

import numpy as _np

from . import _volcast

__all__ = ["Scene", "Renderer", "Image", "Animation", "open", "orbit", "DTYPES", "BACKENDS"]
__version__ = _volcast.__version__

#: The volume dtypes volcast stores (anything else raises ValueError; convert with astype).
DTYPES = tuple(_volcast.DTYPES)
#: Backend names, as `volcast render --backend` takes them.
BACKENDS = ("cpu", "wgpu", "fragment", "opencl")

# Keyword arguments by the scene-file section they belong to (README "Scene files"). Keys of
# [volume] that shape the voxels (path, dims, type...) come with `volume=` as a path or dict.
_RENDER_KEYS = (
    "mode", "step", "termination", "filter", "skip", "passes", "samples_per_pass", "compaction",
    "nn_build", "nn_octant_bind", "tile", "pixel_order", "layers", "peel", "tf_table",
    "integration", "jitter", "jitter_seed", "precision", "iso_refine",
)
_IMAGE_KEYS = ("size", "background")
_VOLUME_KEYS = ("spacing", "window", "nan")
# Python names of the array-of-tables sections: [[light]] is `lights=`, and so on.
_LIST_SECTIONS = {"lights": "light", "iso": "iso", "meshes": "mesh", "clips": "clip"}
_TABLE_SECTIONS = ("camera", "shading")


def _set(table, key, value):
    """``table[key] = value``; None removes the key (its default applies)."""
    if value is None:
        table.pop(key, None)
    else:
        table[key] = value


def _apply(doc, settings):
    """Writes keyword settings into the scene-file dict ``doc``; unknown names are errors."""
    for key, value in settings.items():
        if key in _RENDER_KEYS:
            _set(doc.setdefault("render", {}), key, value)
        elif key in _IMAGE_KEYS:
            _set(doc.setdefault("image", {}), key, value)
        elif key in _VOLUME_KEYS:
            _set(doc.setdefault("volume", {}), key, value)
        elif key == "transfer":
            # A list of [s, r, g, b, a] points, as [transfer] points.
            _set(doc, "transfer", None if value is None else {"points": value})
        elif key in _TABLE_SECTIONS:
            _set(doc, key, None if value is None else dict(value))
        elif key in _LIST_SECTIONS:
            _set(doc, _LIST_SECTIONS[key], None if value is None else [dict(v) for v in value])
        else:
            known = sorted(_RENDER_KEYS + _IMAGE_KEYS + _VOLUME_KEYS + _TABLE_SECTIONS + tuple(_LIST_SECTIONS) + ("transfer",))
            raise TypeError(f"Scene: unknown setting {key!r}; settings are {', '.join(known)}")
    for section in ("render", "image"):
        if doc.get(section) == {}:
            del doc[section]


def _copy(doc):
    """A deep copy of a scene dict (dicts and lists; values are immutable)."""
    if isinstance(doc, dict):
        return {k: _copy(v) for k, v in doc.items()}
    if isinstance(doc, (list, tuple)):
        return [_copy(v) for v in doc]
    return doc


def _size(size):
    if size is None:
        return None
    try:
        w, h = size
        w, h = _int(w), _int(h)
    except (TypeError, ValueError):
        raise ValueError(f"size {size!r}: give (width, height), two positive integers") from None
    if w < 0 or h < 0 or w >= 2**32 or h >= 2**32:
        raise ValueError(f"size {size!r}: give (width, height), two positive integers")
    return (w, h)


def _int(v):
    if isinstance(v, bool) or not hasattr(v, "__index__"):
        raise TypeError
    return v.__index__()


class Scene:
    """A volume and everything the scene file says about rendering it.

    ``volume`` is a 3-D NumPy array (see the module doc for axis order and copying), a path
    to a volume file or DICOM directory (every format ``volcast render`` reads), or a dict
    that is a whole ``[volume]`` section (``dict(phantom="shepp-logan", size=64)``,
    ``dict(path="a.raw", dims=[...], type="u16")``). The keyword settings are the scene
    file's keys with its defaults:

    * ``spacing``, ``window=(lo, hi)``, ``nan``: ``[volume]``;
    * ``transfer=[[s, r, g, b, a], ...]``: ``[transfer] points``;
    * ``camera=dict(eye=..., target=..., up=..., fov=...)`` (or ``projection=
      "orthographic"``, ``half_height``): ``[camera]``;
    * ``size=(w, h)``, ``background=(r, g, b)``: ``[image]``;
    * ``mode``, ``step``, ``termination``, ``filter``, ``skip``, ``passes``, ``samples_per_pass``,
      ``compaction``, ``nn_build``, ``nn_octant_bind``, ``tile``, ``pixel_order``, ``layers``,
      ``peel``, ``tf_table``, ``integration``, ``jitter``, ``jitter_seed``, ``precision``,
      ``iso_refine``: ``[render]``;
    * ``shading=dict(...)``: ``[shading]``; ``lights=[dict(...), ...]``: ``[[light]]``;
      ``iso=[dict(value=..., color=..., opacity=...), ...]``: ``[[iso]]``;
      ``meshes=[...]`` / ``clips=[...]``: ``[[mesh]]`` / ``[[clip]]`` (paths relative to the
      working directory).

    A bad value raises ValueError (TypeError for a wrong kind of argument) with the message
    the CLI prints for the same scene file. Scenes are values: ``replace(**settings)`` gives a
    new one sharing the volume (no copy), ``update(**settings)`` changes this one.
    """

    def __init__(self, volume, *, axes="zyx", **settings):
        self._doc = {"volume": {}}
        vol_settings = {k: settings.pop(k) for k in _VOLUME_KEYS if k in settings}
        _apply(self._doc, vol_settings)
        self._dir = _os.getcwd()
        self._label = None
        if isinstance(volume, (str, _os.PathLike)):
            self._doc["volume"]["path"] = _os.fspath(volume)
            volume = None
        elif isinstance(volume, dict):
            self._doc["volume"].update(_copy(volume))
            volume = None
        if volume is None:
            self._from_array = False
            self._volume = _volcast.load_volume(self._doc["volume"], self._dir)
        else:
            self._from_array = True
            if not isinstance(volume, _np.ndarray):
                # Array-likes (a dask or napari layer's data, nested lists): converted first.
                volume = _np.asarray(volume)
            if volume.dtype.byteorder not in ("=", "|") and volume.dtype.kind in "uif":
                # Big-endian data (nibabel's arrays of a big-endian file, `>i2`): copied into
                # native order first, as volcast's own readers swap such files when they load.
                volume = volume.astype(volume.dtype.newbyteorder("="))
            v = self._doc["volume"]
            self._volume = _volcast.VolumeData(volume, v.get("spacing"), v.get("nan"), axes)
        self._axes = axes
        _apply(self._doc, settings)
        self._core = self._resolve(self._doc)

    def _resolve(self, doc):
        return _volcast.resolve(doc, self._dir, self._volume, self._from_array, self._label)

    @classmethod
    def load(cls, path):
        """The scene file at ``path``, as ``volcast render`` reads it (relative paths from
        the file's folder; errors name the file)."""
        path = _os.fspath(path)
        doc, folder, volume = _volcast.read_scene_file(path)
        scene = cls.__new__(cls)
        scene._doc, scene._dir, scene._volume = doc, _os.path.abspath(folder or "."), volume
        scene._from_array, scene._axes, scene._label = False, "zyx", path
        scene._core = scene._resolve(doc)
        return scene

    def save(self, path):
        """Writes the scene file ``path`` with every setting explicit (``volcast view``'s
        writer), so ``volcast render path`` renders this scene's image bit for bit. An array
        volume is written beside it as ``<stem>.raw`` (little-endian, its dtype), which the
        file's ``[volume]`` names with ``dims`` and ``type``. Returns the raw file's path, or
        None."""
        return self._core.save(_os.fspath(path))

    def replace(self, **settings):
        """A new scene with ``settings`` changed (None restores a key's default); the
        volume is shared, not copied, unless ``volume``, ``spacing`` or ``nan`` change."""
        new = Scene.__new__(Scene)
        new.__dict__.update(self.__dict__)
        new._update(settings)
        return new

    def update(self, **settings):
        """Changes ``settings`` in place; on an error the scene stays as it was."""
        self._update(settings)

    def _update(self, settings):
        doc = _copy(self._doc)
        volume, from_array = self._volume, self._from_array
        settings = dict(settings)
        axes = settings.pop("axes", self._axes)
        new_volume = settings.pop("volume", None)
        _apply(doc, settings)
        if new_volume is not None:
            fresh = Scene(new_volume, axes=axes, **{k: doc["volume"].get(k) for k in _VOLUME_KEYS})
            volume, from_array = fresh._volume, fresh._from_array
            doc["volume"] = fresh._doc["volume"]
        elif any(k in settings for k in ("spacing", "nan")):
            if from_array:
                if "nan" in settings:
                    raise ValueError("nan applies when an array is read: pass volume= again with nan=")
                spacing = doc["volume"].get("spacing") or [1.0, 1.0, 1.0]
                volume = volume.with_spacing(spacing)
            else:
                volume = _volcast.load_volume(doc["volume"], self._dir)
        core = _volcast.resolve(doc, self._dir, volume, from_array, self._label)
        self._doc, self._volume, self._from_array, self._axes, self._core = doc, volume, from_array, axes, core

    def to_dict(self, resolved=False):
        """The scene as a scene-file dict: as given, or (``resolved``) with every setting
        explicit, defaults included (what ``save`` writes)."""
        return _copy(self._doc) if not resolved else self._core.resolved_dict()

    # The settings loops change most, readable and settable.
    @property
    def camera(self):
        """The ``[camera]`` in force, as a dict (eye, target, up, fov or half_height)."""
        return self._core.resolved_dict()["camera"]

    @camera.setter
    def camera(self, value):
        self.update(camera=value)

    @property
    def transfer(self):
        """The TF points ``[[s, r, g, b, a], ...]`` in force."""
        return self._core.resolved_dict()["transfer"]["points"]

    @transfer.setter
    def transfer(self, value):
        self.update(transfer=value)

    @property
    def size(self):
        """``(width, height)`` of the image."""
        return tuple(self._core.size)

    @size.setter
    def size(self, value):
        self.update(size=list(_size(value)))

    @property
    def volume(self):
        """The volume's facts: ``dims`` (nx, ny, nz), ``spacing``, ``dtype``, ``range``,
        ``contiguous`` (read with one memcpy; None for files), ``name``; ``to_array()``."""
        return self._volume

    def render(self, size=None, backend="wgpu", *, dtype="uint8", renderer=None, cl_device=None):
        """Renders the scene: ``(image, stats)``, ``image`` an ``Image`` (a NumPy array of
        shape (h, w, 4)) and ``stats`` the dict ``volcast render --stats`` writes. Without
        ``renderer`` the module keeps one Renderer per backend, so repeated calls reuse its
        device, pipelines and uploads. See ``Renderer.render``."""
        if renderer is None:
            renderer = _default_renderer(backend, cl_device)
        return renderer.render(self, size=size, dtype=dtype)

    def __repr__(self):
        w, h = self.size
        v = self._volume
        return f"volcast.Scene(volume={v.name!r} {v.dims}, size=({w}, {h}))"


class Image(_np.ndarray):
    """A rendered image: a NumPy array of shape (h, w, 4), RGBA, uint8 (or float32 linear
    RGB with alpha 1), that Jupyter shows inline (``_repr_png_``). Rows run from the top."""

    def _repr_png_(self):
        if self.ndim == 3 and self.shape[2] in (3, 4) and self.dtype in (_np.uint8, _np.float32, _np.float64):
            return self.to_png()
        return None

    def to_png(self):
        """PNG bytes, encoded as ``volcast render -o`` encodes (floats rounded as it rounds)."""
        return _volcast.encode_png(_np.ascontiguousarray(self.view(_np.ndarray)))

    def save(self, path):
        """Writes a PNG through volcast's writer: the bytes ``volcast render -o`` writes."""
        _volcast.write_png(_np.ascontiguousarray(self.view(_np.ndarray)), _os.fspath(path))


class Renderer:
    """A backend kept alive: its device, compiled pipelines, uploaded volume and TF, skip
    structures and frame buffers stay across ``render`` calls, and a frame re-creates only
    what its scene changed (a camera or a TF of the same table size change none: stats'
    ``resources_created`` is 0). ``backend``: ``"wgpu"`` (compute), ``"fragment"``,
    ``"opencl"`` (``cl_device``: ``platform:device`` or a name substring) or ``"cpu"``."""

    def __init__(self, backend="wgpu", *, cl_device=None):
        if backend not in BACKENDS:
            raise ValueError(f"backend {backend!r}: use one of {', '.join(BACKENDS)}")
        self._b = _volcast.RenderBackend(backend, cl_device)

    @property
    def backend(self):
        return self._b.name

    @property
    def device(self):
        """The adapter or device frames run on."""
        return self._b.device

    def render(self, scene, size=None, *, dtype="uint8"):
        """``(image, stats)`` of ``scene`` at ``size=(w, h)`` (default: the scene's). The
        GIL is released while the frame renders. ``dtype="float32"``: the linear RGB the
        backend computed (alpha 1), unrounded; ``"uint8"``: model section 6's 8 bits, the
        PNG's pixels."""
        if not isinstance(scene, Scene):
            raise TypeError(f"render takes a volcast.Scene, not {type(scene).__name__}")
        if dtype not in ("uint8", "float32"):
            raise ValueError(f"dtype {dtype!r}: use 'uint8' or 'float32'")
        array, stats = self._b.render(scene._core, _size(size), dtype == "float32")
        return array.view(Image), _json.loads(stats)

    def __repr__(self):
        return f"volcast.Renderer({self.backend!r}, device={self.device!r})"


_renderers = {}


def _default_renderer(backend, cl_device):
    key = (backend, cl_device)
    if key not in _renderers:
        _renderers[key] = Renderer(backend, cl_device=cl_device)
    return _renderers[key]


def open(path, **options):  # noqa: A001 (volcast.open, as the issue names it)
    """Reads a volume file or DICOM directory with the CLI's loaders (NRRD, NIfTI, DICOM,
    MetaImage, TIFF, raw): ``(array, spacing)``, the array of shape (nz, ny, nx) (C order,
    x fastest: it can go straight back into ``Scene``) in the file's stored type, spacing
    as (sx, sy, sz). ``options`` are the ``[volume]`` keys of the format: ``dims``, ``type``,
    ``endian``, ``header_bytes`` (raw), ``frame`` (4-D NIfTI), ``series`` (DICOM), ``nan``."""
    section = dict(options, path=_os.fspath(path))
    volume = _volcast.load_volume(section, _os.getcwd())
    return volume.to_array(), volume.spacing


class Animation:
    """Frames of one size that Jupyter plays inline as an animated PNG (``_repr_png_``);
    ``save(path)`` writes the APNG, ``widget()`` an ipywidgets player where installed."""

    def __init__(self, frames, delay_ms=50):
        self.frames = list(frames)
        self.delay_ms = int(delay_ms)

    def to_png(self):
        return _volcast.encode_apng([_np.ascontiguousarray(f.view(_np.ndarray)) for f in self.frames], self.delay_ms)

    def _repr_png_(self):
        return self.to_png()

    def save(self, path):
        data = self.to_png()
        with _os.fdopen(_os.open(_os.fspath(path), _os.O_WRONLY | _os.O_CREAT | _os.O_TRUNC, 0o644), "wb") as f:
            f.write(data)

    def widget(self):
        """An ipywidgets ``Play`` slider over the frames (ImportError without ipywidgets)."""
        try:
            import ipywidgets
        except ImportError as e:
            raise ImportError("Animation.widget() needs ipywidgets (pip install ipywidgets); the APNG display needs nothing") from e
        pngs = [f.to_png() for f in self.frames]
        image = ipywidgets.Image(value=pngs[0], format="png")
        play = ipywidgets.Play(min=0, max=len(pngs) - 1, interval=self.delay_ms)
        slider = ipywidgets.IntSlider(min=0, max=len(pngs) - 1)
        ipywidgets.jslink((play, "value"), (slider, "value"))
        slider.observe(lambda change: setattr(image, "value", pngs[change["new"]]), names="value")
        return ipywidgets.VBox([image, ipywidgets.HBox([play, slider])])

    def __len__(self):
        return len(self.frames)


def orbit(scene, frames=36, *, size=None, backend="wgpu", renderer=None, elevation=0.0, delay_ms=50):
    """An orbit of ``scene``'s camera: ``frames`` views turned 360 / frames degrees apart
    about its up vector around the target (``elevation`` degrees above the start's), rendered
    by one Renderer, as an ``Animation`` (Jupyter plays it inline). Returns
    ``(animation, stats)``, stats a list of each frame's dict."""
    frames = _int(frames)
    if frames < 1:
        raise ValueError(f"frames {frames}: at least 1")
    if renderer is None:
        renderer = _default_renderer(backend, None)
    images, stats = [], []
    for i in range(frames):
        view = scene.replace(camera=scene._core.orbit_camera(360.0 * i / frames, float(elevation)))
        image, s = renderer.render(view, size=size)
        images.append(image)
        stats.append(s)
    return Animation(images, delay_ms=delay_ms), stats
