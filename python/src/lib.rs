//! `volcast._volcast`: the Python extension module (PyO3). Every rendering, loading, checking and
//! encoding step is the volcast library's own: this file converts NumPy arrays and Python values
//! to the library's types and back, and maps its errors to Python exceptions. The `volcast`
//! package (python/volcast/__init__.py) is the documented API on top.
//!
//! * Arrays: a volume array is read through rust-numpy from the array's own buffer; volcast's
//!   `Volume` owns its voxels (a render releases the GIL, and the backends read the voxels then,
//!   so they must not be memory Python may change or free), so they are copied once into it: one
//!   memcpy where the layout is already x-fastest, else a strided gather in that order.
//! * Scenes: a Python dict shaped like the scene file (`[volume]`, `[render]`, `[[light]]`...) is
//!   converted to TOML values and deserialized as a `SceneFile`, then resolved by
//!   `SceneFile::resolve_onto`, so names, defaults and error messages are the file's.
//! * No panic reaches Python: every entry point runs under `catch_unwind`, and a panic (a bug)
//!   becomes a RuntimeError with its message.

use numpy::ndarray::{ArrayViewD, IxDyn};
use numpy::{Element, IntoPyArray, PyArrayDescrMethods, PyArrayDyn, PyArrayMethods, PyUntypedArray, PyUntypedArrayMethods};
use pyo3::exceptions::{PyFileNotFoundError, PyOSError, PyRuntimeError, PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyBytes, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use volcast::backend::{self, Backend, BackendKind, Frame};
use volcast::scene::{Scene, SceneFile};
use volcast::volume::{ScalarType, Volume, VoxelData};

// ---------------------------------------------------------------------------------------------
// Errors and panics

/// A library error as the Python exception of its kind, with the CLI's message: files that
/// cannot be read are OSError (FileNotFoundError when missing); bad contents, bad scene values
/// and work past a device's limits are ValueError; no device is RuntimeError.
fn to_py(e: volcast::Error) -> PyErr {
    use volcast::Error as E;
    let msg = volcast::error::chain(&e);
    let mut inner = &e;
    while let E::InScene { source, .. } = inner {
        inner = source;
    }
    match inner {
        E::Io { source, .. } if source.kind() == std::io::ErrorKind::NotFound => PyFileNotFoundError::new_err(msg),
        E::Io { .. } => PyOSError::new_err(msg),
        E::Format { .. } | E::Scene(_) | E::DeviceLimit(_) => PyValueError::new_err(msg),
        E::Device(_) | E::InScene { .. } => PyRuntimeError::new_err(msg),
    }
}

/// Runs `f`, turning a panic into a RuntimeError that says what panicked (the library refuses
/// bad input with errors; a panic is a bug, and must not abort the interpreter or surface as
/// pyo3's BaseException-derived PanicException, which `except Exception` would not catch).
fn guarded<T>(f: impl FnOnce() -> PyResult<T>) -> PyResult<T> {
    match catch_unwind(AssertUnwindSafe(f)) {
        Ok(r) => r,
        Err(payload) => {
            let what = payload
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| payload.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "(no message)".into());
            Err(PyRuntimeError::new_err(format!("volcast: internal error (a bug, please report it): {what}")))
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Python values <-> TOML values

/// A Python value of a scene dict as TOML: bool, int, float, str, list / tuple / ndarray, dict.
/// None entries of a dict are left out (the key's default applies).
fn to_toml(v: &Bound<'_, PyAny>, key: &str) -> PyResult<Option<toml::Value>> {
    if v.is_none() {
        return Ok(None);
    }
    if v.is_instance_of::<PyBool>() {
        return Ok(Some(toml::Value::Boolean(v.extract()?)));
    }
    if v.is_instance_of::<PyString>() {
        return Ok(Some(toml::Value::String(v.extract()?)));
    }
    if v.is_instance_of::<PyInt>() {
        let i: i64 = v.extract().map_err(|_| PyValueError::new_err(format!("scene: {key} = {v}: out of the 64-bit range")))?;
        return Ok(Some(toml::Value::Integer(i)));
    }
    if v.is_instance_of::<PyFloat>() {
        return Ok(Some(toml::Value::Float(v.extract()?)));
    }
    if let Ok(d) = v.cast::<PyDict>() {
        let mut t = toml::Table::new();
        for (k, item) in d.iter() {
            let k: String =
                k.extract().map_err(|_| PyTypeError::new_err(format!("scene: {key}: keys must be strings, not {k}")))?;
            if let Some(x) = to_toml(&item, &format!("{key}.{k}"))? {
                t.insert(k, x);
            }
        }
        return Ok(Some(toml::Value::Table(t)));
    }
    // NumPy scalars and arrays (eye=np.array([...]), a float32 step) through their Python
    // values; bool before int, as above.
    if v.hasattr("tolist")? && !v.is_instance_of::<PyList>() {
        return to_toml(&v.call_method0("tolist")?, key);
    }
    if v.is_instance_of::<PyList>() || v.is_instance_of::<PyTuple>() {
        let mut out = Vec::new();
        for (i, item) in v.try_iter()?.enumerate() {
            match to_toml(&item?, &format!("{key}[{i}]"))? {
                Some(x) => out.push(x),
                None => return Err(PyValueError::new_err(format!("scene: {key}[{i}] is None"))),
            }
        }
        return Ok(Some(toml::Value::Array(out)));
    }
    Err(PyTypeError::new_err(format!(
        "scene: {key} = {}: expected a bool, number, string, list or dict (a {})",
        v.repr()?,
        v.get_type().name()?
    )))
}

/// A TOML value as a Python value (tables as dicts, arrays as lists).
fn from_toml<'py>(py: Python<'py>, v: &toml::Value) -> PyResult<Bound<'py, PyAny>> {
    Ok(match v {
        toml::Value::String(s) => s.into_pyobject(py)?.into_any(),
        toml::Value::Integer(i) => i.into_pyobject(py)?.into_any(),
        toml::Value::Float(f) => f.into_pyobject(py)?.into_any(),
        toml::Value::Boolean(b) => b.into_pyobject(py)?.to_owned().into_any(),
        toml::Value::Datetime(d) => d.to_string().into_pyobject(py)?.into_any(),
        toml::Value::Array(a) => {
            let l = PyList::empty(py);
            for x in a {
                l.append(from_toml(py, x)?)?;
            }
            l.into_any()
        }
        toml::Value::Table(t) => {
            let d = PyDict::new(py);
            for (k, x) in t {
                d.set_item(k, from_toml(py, x)?)?;
            }
            d.into_any()
        }
    })
}

/// The scene dict as a `SceneFile`: unknown keys and wrong types refused with serde's message,
/// as a scene file's are.
fn scene_file_of(doc: &Bound<'_, PyDict>) -> PyResult<SceneFile> {
    let value = to_toml(doc.as_any(), "scene")?.unwrap_or(toml::Value::Table(toml::Table::new()));
    value.try_into::<SceneFile>().map_err(|e| PyValueError::new_err(format!("scene: {}", e.to_string().trim_end())))
}

fn file_to_dict<'py>(py: Python<'py>, file: &SceneFile) -> PyResult<Bound<'py, PyAny>> {
    let v = toml::Value::try_from(file).map_err(|e| PyValueError::new_err(format!("scene: {e}")))?;
    from_toml(py, &v)
}

// ---------------------------------------------------------------------------------------------
// Volumes

/// A volume in volcast's layout, held as the default `Scene` around it (`Scene::new`): scenes
/// of it are resolved onto a clone, which shares the voxels (`Arc`).
#[pyclass(frozen, module = "volcast._volcast")]
struct VolumeData {
    base: Scene,
    /// Whether the array was read with one memcpy (its layout already x-fastest) rather than
    /// gathered element by element; None for volumes loaded from files.
    contiguous: Option<bool>,
}

/// The voxels of `view` in x-fastest order (`view` indexed [z, y, x]); whether one memcpy did.
fn x_fastest<T: Element + Copy>(view: ArrayViewD<'_, T>) -> (Vec<T>, bool) {
    match view.as_slice() {
        // Standard (C) layout of [z, y, x] is x-fastest.
        Some(s) => (s.to_vec(), true),
        // Logical order of the view: x fastest, whatever the strides.
        None => (view.iter().copied().collect(), false),
    }
}

fn read_array<T: Element + Copy>(arr: &Bound<'_, PyUntypedArray>, xyz: bool) -> PyResult<(Vec<T>, bool)> {
    let typed = arr.cast::<PyArrayDyn<T>>()?;
    let ro = typed.try_readonly().map_err(|e| PyValueError::new_err(format!("volume: {e}")))?;
    let view = ro.as_array();
    let view = if xyz { view.reversed_axes() } else { view };
    Ok(x_fastest(view))
}

#[pymethods]
impl VolumeData {
    /// `array` indexed [z, y, x] (axes = "zyx", NumPy's image order) or [x, y, z] ("xyz",
    /// nibabel's); x is volcast's fastest axis.
    #[new]
    #[pyo3(signature = (array, spacing = None, nan = None, axes = "zyx", name = None))]
    fn new(
        array: &Bound<'_, PyAny>,
        spacing: Option<[f64; 3]>,
        nan: Option<f64>,
        axes: &str,
        name: Option<String>,
    ) -> PyResult<VolumeData> {
        guarded(|| {
            let xyz = match axes {
                "zyx" => false,
                "xyz" => true,
                other => {
                    return Err(PyValueError::new_err(format!(
                        "axes {other:?}: use \"zyx\" (a[z, y, x]) or \"xyz\" (a[x, y, z])"
                    )))
                }
            };
            let arr = array.cast::<PyUntypedArray>().map_err(|_| {
                let t = array.get_type().name().map(|n| n.to_string()).unwrap_or_default();
                PyTypeError::new_err(format!("volume must be a numpy.ndarray (3-D, shape (nz, ny, nx)), not {t}"))
            })?;
            let shape = arr.shape().to_vec();
            // NumPy's name and its type code (`int64 (<i8)`), which names the byte order too.
            let descr = arr.dtype();
            let dtype = format!("{} ({})", descr.str()?, descr.getattr("str")?.extract::<String>()?);
            let order = if xyz { "(nx, ny, nz) with axes=\"xyz\"" } else { "(nz, ny, nx)" };
            if shape.len() != 3 {
                return Err(PyValueError::new_err(format!(
                    "volume must be a 3-D array of shape {order}; got a {}-D array of shape {shape:?}",
                    shape.len()
                )));
            }
            let [a, b, c] = [shape[0], shape[1], shape[2]];
            let (nx, ny, nz) = if xyz { (a, b, c) } else { (c, b, a) };
            let dims = [nx, ny, nz].map(|d| u32::try_from(d).unwrap_or(u32::MAX));
            let ty = dtype_of(arr).ok_or_else(|| {
                PyValueError::new_err(format!(
                    "volume dtype {dtype} is not one volcast stores: use uint8, int8, uint16, int16, uint32, int32, \
                         float32 or float64 (e.g. array.astype(numpy.float32))"
                ))
            })?;
            let (data, contiguous) = match ty {
                ScalarType::U8 => read_array::<u8>(arr, xyz).map(|(v, c)| (VoxelData::U8(v), c))?,
                ScalarType::I8 => read_array::<i8>(arr, xyz).map(|(v, c)| (VoxelData::I8(v), c))?,
                ScalarType::U16 => read_array::<u16>(arr, xyz).map(|(v, c)| (VoxelData::U16(v), c))?,
                ScalarType::I16 => read_array::<i16>(arr, xyz).map(|(v, c)| (VoxelData::I16(v), c))?,
                ScalarType::U32 => read_array::<u32>(arr, xyz).map(|(v, c)| (VoxelData::U32(v), c))?,
                ScalarType::I32 => read_array::<i32>(arr, xyz).map(|(v, c)| (VoxelData::I32(v), c))?,
                ScalarType::F32 => read_array::<f32>(arr, xyz).map(|(v, c)| (VoxelData::F32(v), c))?,
                ScalarType::F64 => read_array::<f64>(arr, xyz).map(|(v, c)| (VoxelData::F64(v), c))?,
            };
            let name = name.unwrap_or_else(|| format!("array {} {order}", ty.name()));
            // The library's own checks: zero axes, spacing, size, NaN / inf voxels, `nan`.
            let vol = Volume::new_with_nan(Path::new(&name), dims, spacing.unwrap_or([1.0; 3]), data, nan).map_err(to_py)?;
            Ok(VolumeData { base: Scene::new(vol), contiguous: Some(contiguous) })
        })
    }

    /// (nx, ny, nz).
    #[getter]
    fn dims(&self) -> (u32, u32, u32) {
        let [x, y, z] = self.base.volume.dims;
        (x, y, z)
    }
    #[getter]
    fn spacing(&self) -> (f64, f64, f64) {
        let [x, y, z] = self.base.volume.spacing;
        (x, y, z)
    }
    #[getter]
    fn name(&self) -> String {
        self.base.volume.name.clone()
    }
    #[getter]
    fn dtype(&self) -> &'static str {
        self.base.volume.data.scalar_type().name()
    }
    #[getter]
    fn contiguous(&self) -> Option<bool> {
        self.contiguous
    }
    /// (min, max) of the voxels.
    #[getter]
    fn range(&self) -> (f64, f64) {
        let [lo, hi] = self.base.volume.range;
        (lo, hi)
    }

    /// The voxels as a new array of shape (nz, ny, nx) (C order: x fastest, as stored).
    fn to_array<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        guarded(|| voxels_to_array(py, &self.base.volume))
    }

    /// The same voxels with another spacing (checked as a scene's `[volume] spacing` is).
    fn with_spacing(&self, spacing: [f64; 3]) -> PyResult<VolumeData> {
        guarded(|| {
            let v = &self.base.volume;
            let vol = Volume::new(Path::new(&v.name), v.dims, spacing, v.data.clone()).map_err(to_py)?;
            Ok(VolumeData { base: Scene::new(vol), contiguous: self.contiguous })
        })
    }
}

fn dtype_of(arr: &Bound<'_, PyUntypedArray>) -> Option<ScalarType> {
    let d = arr.dtype();
    let py = arr.py();
    let is = |t: Bound<'_, numpy::PyArrayDescr>| d.is_equiv_to(&t);
    // The first numpy dtype `d` is equivalent to, of the types volcast reads.
    macro_rules! first {
        ($($t:ty => $s:ident),*) => {
            $(if is(<$t>::get_dtype(py)) {
                return Some(ScalarType::$s);
            })*
        };
    }
    first!(u8 => U8, i8 => I8, u16 => U16, i16 => I16, u32 => U32, i32 => I32, f32 => F32, f64 => F64);
    None
}

fn array_of<'py, T: Element>(py: Python<'py>, v: Vec<T>, shape: [usize; 3]) -> PyResult<Bound<'py, PyAny>> {
    Ok(v.into_pyarray(py).reshape(IxDyn(&shape))?.into_any())
}

fn voxels_to_array<'py>(py: Python<'py>, v: &Volume) -> PyResult<Bound<'py, PyAny>> {
    let [nx, ny, nz] = v.dims.map(|d| d as usize);
    let shape = [nz, ny, nx];
    match &v.data {
        VoxelData::U8(d) => array_of(py, d.clone(), shape),
        VoxelData::I8(d) => array_of(py, d.clone(), shape),
        VoxelData::U16(d) => array_of(py, d.clone(), shape),
        VoxelData::I16(d) => array_of(py, d.clone(), shape),
        VoxelData::U32(d) => array_of(py, d.clone(), shape),
        VoxelData::I32(d) => array_of(py, d.clone(), shape),
        VoxelData::F32(d) => array_of(py, d.clone(), shape),
        VoxelData::F64(d) => array_of(py, d.clone(), shape),
    }
}

/// Loads the volume a `[volume]` section names (`path` and the keys of its format), through the
/// scene file's own loader: every format the CLI reads. `dir`: what relative paths are
/// relative to.
#[pyfunction]
fn load_volume(section: &Bound<'_, PyDict>, dir: &str) -> PyResult<VolumeData> {
    guarded(|| {
        let value = to_toml(section.as_any(), "volume")?.unwrap_or(toml::Value::Table(toml::Table::new()));
        let sec: volcast::scene::VolumeSection =
            value.try_into().map_err(|e| PyValueError::new_err(format!("[volume]: {}", e.to_string().trim_end())))?;
        let vol = sec.load(Path::new(dir)).map_err(to_py)?;
        Ok(VolumeData { base: Scene::new(vol), contiguous: None })
    })
}

// ---------------------------------------------------------------------------------------------
// Scenes

/// A resolved scene: the scene file it came from (or is the equivalent of), the folder its
/// relative paths are relative to, and the `Scene` every backend takes.
#[pyclass(frozen, module = "volcast._volcast")]
struct ResolvedScene {
    file: SceneFile,
    dir: PathBuf,
    scene: Scene,
    /// The volume as given (before `[render] precision` rounds what `scene` holds): what `save`
    /// writes for an array, whose `precision` rounds it again on loading.
    volume: Arc<Volume>,
    /// The volume is an array's (saved as a raw file beside the scene by `save`).
    from_array: bool,
}

/// Resolves `doc` (the scene file as a dict) onto `volume`, as `SceneFile::resolve` would with
/// the volume its `[volume]` names; `label` prefixes scene errors as a file name would.
#[pyfunction]
#[pyo3(signature = (doc, dir, volume, from_array, label = None))]
fn resolve(
    doc: &Bound<'_, PyDict>,
    dir: &str,
    volume: &VolumeData,
    from_array: bool,
    label: Option<String>,
) -> PyResult<ResolvedScene> {
    guarded(|| {
        let file = scene_file_of(doc)?;
        let dir = PathBuf::from(dir);
        // With a label (a scene file's path), errors read as `Scene::from_file` words them.
        let scene = file.resolve_onto(&dir, volume.base.clone()).map_err(|e| match (&label, e) {
            (Some(l), volcast::Error::Scene(msg)) => to_py(volcast::Error::format(l, msg)),
            (Some(l), other) => to_py(volcast::Error::InScene { scene: PathBuf::from(l), source: Box::new(other) }),
            (None, e) => to_py(e),
        })?;
        Ok(ResolvedScene { file, dir, scene, volume: volume.base.volume.clone(), from_array })
    })
}

/// A scene file read as `Scene::from_file` reads it (errors name the file): its dict, its
/// folder, and its volume, loaded.
#[pyfunction]
fn read_scene_file<'py>(py: Python<'py>, path: &str) -> PyResult<(Bound<'py, PyAny>, String, VolumeData)> {
    guarded(|| {
        let p = Path::new(path);
        let text = std::fs::read_to_string(p).map_err(|e| to_py(volcast::Error::io(p, e)))?;
        let file: SceneFile = toml::from_str(&text).map_err(|e| to_py(volcast::Error::format(p, format!("scene file: {e}"))))?;
        let dir = p.parent().unwrap_or(Path::new(".")).to_path_buf();
        let vol = file.volume.load(&dir).map_err(|e| match e {
            volcast::Error::Scene(msg) => to_py(volcast::Error::format(p, msg)),
            other => to_py(volcast::Error::InScene { scene: p.to_path_buf(), source: Box::new(other) }),
        })?;
        let doc = file_to_dict(py, &file)?;
        Ok((doc, dir.to_string_lossy().into_owned(), VolumeData { base: Scene::new(vol), contiguous: None }))
    })
}

fn voxel_bytes(d: &VoxelData) -> Vec<u8> {
    macro_rules! le {
        ($v:expr) => {
            $v.iter().flat_map(|x| x.to_le_bytes()).collect()
        };
    }
    match d {
        VoxelData::U8(v) => v.clone(),
        VoxelData::I8(v) => le!(v),
        VoxelData::U16(v) => le!(v),
        VoxelData::I16(v) => le!(v),
        VoxelData::U32(v) => le!(v),
        VoxelData::I32(v) => le!(v),
        VoxelData::F32(v) => le!(v),
        VoxelData::F64(v) => le!(v),
    }
}

#[pymethods]
impl ResolvedScene {
    /// The scene as resolved, as a scene-file dict with every setting explicit (what `save`
    /// writes).
    fn resolved_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        guarded(|| file_to_dict(py, &volcast::scene::save::scene_file(&self.file, &self.dir, &self.dir, &self.scene)))
    }

    /// Writes the scene file at `path` through `volcast view`'s scene writer (Ctrl+S), so
    /// `volcast render PATH` renders this scene's image. An array's voxels go beside it as
    /// `<stem>.raw` (little-endian, its dtype), named in `[volume]` with `dims` and `type`.
    fn save(&self, path: &str) -> PyResult<Option<String>> {
        guarded(|| {
            let path = Path::new(path);
            let to_dir = path.parent().filter(|d| !d.as_os_str().is_empty()).unwrap_or(Path::new(".")).to_path_buf();
            let mut file = self.file.clone();
            let mut from_dir = self.dir.clone();
            let mut raw_written = None;
            if self.from_array {
                let stem = path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "volume".into());
                let raw_name = format!("{stem}.raw");
                let raw = to_dir.join(&raw_name);
                let v = &self.volume;
                let bytes = voxel_bytes(&self.volume.data);
                volcast::output::write_atomic(&raw, |w| std::io::Write::write_all(w, &bytes)).map_err(to_py)?;
                // Mesh and clip paths relative to the scene's folder become absolute: the file's
                // own paths are then relative to where it is written.
                for m in &mut file.meshes {
                    m.path = self.dir.join(&m.path);
                }
                for c in &mut file.clips {
                    c.path = c.path.as_ref().map(|p| self.dir.join(p));
                }
                from_dir = to_dir.clone();
                file.volume.path = Some(PathBuf::from(&raw_name));
                file.volume.dims = Some(v.dims);
                file.volume.scalar = Some(v.data.scalar_type().name().into());
                file.volume.endian = Some(volcast::volume::Endian::Little);
                file.volume.spacing = Some(v.spacing);
                raw_written = Some(raw.to_string_lossy().into_owned());
            }
            volcast::scene::save::write_scene(
                path,
                &file,
                &from_dir,
                &self.scene,
                &["Written by the volcast Python module (Scene.save): `volcast render` of this file renders its image."
                    .to_string()],
            )
            .map_err(to_py)?;
            Ok(raw_written)
        })
    }

    /// The camera turned `azimuth` degrees about its up vector and `elevation` about its right
    /// vector, around the target (`Camera::orbit`, the benchmark path's turn), as a `[camera]`
    /// dict.
    fn orbit_camera<'py>(&self, py: Python<'py>, azimuth: f64, elevation: f64) -> PyResult<Bound<'py, PyAny>> {
        guarded(|| {
            let cam = self.scene.camera.orbit(azimuth, elevation);
            let v = toml::Value::try_from(volcast::scene::save::camera_section(&cam))
                .map_err(|e| PyValueError::new_err(format!("camera: {e}")))?;
            from_toml(py, &v)
        })
    }

    #[getter]
    fn size(&self) -> (u32, u32) {
        (self.scene.width, self.scene.height)
    }
}

// ---------------------------------------------------------------------------------------------
// Rendering

/// A backend kept alive across frames: its device, pipelines, uploaded volume and skip
/// structures are reused by every frame that does not change them.
#[pyclass(frozen, module = "volcast._volcast")]
struct RenderBackend {
    inner: Mutex<Box<dyn Backend + Send>>,
    name: &'static str,
}

fn parse_backend(name: &str) -> PyResult<BackendKind> {
    match name {
        "cpu" => Ok(BackendKind::Cpu),
        "wgpu" => Ok(BackendKind::Wgpu),
        "fragment" => Ok(BackendKind::Fragment),
        "opencl" => Ok(BackendKind::Opencl),
        other => Err(PyValueError::new_err(format!("backend {other:?}: use \"cpu\", \"wgpu\", \"fragment\" or \"opencl\""))),
    }
}

fn frame_rgba8(f: &Frame) -> Vec<u8> {
    f.to_rgba8().into_raw()
}

#[pymethods]
impl RenderBackend {
    #[new]
    #[pyo3(signature = (backend = "wgpu", cl_device = None))]
    fn new(py: Python<'_>, backend: &str, cl_device: Option<String>) -> PyResult<RenderBackend> {
        guarded(|| {
            let kind = parse_backend(backend)?;
            // Device creation can take a while (lavapipe, PoCL): without the GIL.
            let b = py
                .detach(|| -> volcast::Result<Box<dyn Backend + Send>> {
                    Ok(match kind {
                        BackendKind::Cpu => Box::new(backend::cpu::CpuBackend::new()),
                        BackendKind::Wgpu => Box::new(backend::wgpu::WgpuBackend::new()?),
                        BackendKind::Fragment => Box::new(backend::wgpu::fragment::FragmentBackend::new()?),
                        BackendKind::Opencl => Box::new(backend::opencl::OpenClBackend::new(cl_device.as_deref())?),
                    })
                })
                .map_err(to_py)?;
            Ok(RenderBackend { inner: Mutex::new(b), name: kind.name() })
        })
    }

    #[getter]
    fn name(&self) -> &'static str {
        self.name
    }

    #[getter]
    fn device(&self) -> PyResult<String> {
        Ok(self.lock()?.device_name())
    }

    /// Renders `scene` (at `size` when given): the image as (h, w, 4) uint8 (model section 6's
    /// rounding, as `volcast render` writes it) or, with `float32`, the linear RGB the backend
    /// computed with alpha 1; and the stats as JSON text (`render --stats`' keys).
    #[pyo3(signature = (scene, size = None, float32 = false))]
    fn render<'py>(
        &self,
        py: Python<'py>,
        scene: &ResolvedScene,
        size: Option<(u32, u32)>,
        float32: bool,
    ) -> PyResult<(Bound<'py, PyAny>, String)> {
        guarded(|| {
            let mut sc = scene.scene.clone();
            if let Some((w, h)) = size {
                sc.width = w;
                sc.height = h;
            }
            let mut b = self.lock()?;
            let backend: &mut (dyn Backend + Send) = &mut **b;
            // The GIL is released for the frame: other Python threads run meanwhile.
            let frame = py.detach(|| catch_unwind(AssertUnwindSafe(|| backend.render(&sc))));
            let frame = match frame {
                Ok(r) => r.map_err(to_py)?,
                Err(p) => std::panic::resume_unwind(p),
            };
            let stats = volcast::stats::frame_stats(&sc, &**b, &frame);
            let (w, h) = (frame.width as usize, frame.height as usize);
            let image = if float32 {
                let px: Vec<f32> = frame.rgb.iter().flat_map(|p| [p[0], p[1], p[2], 1.0]).collect();
                px.into_pyarray(py).reshape(IxDyn(&[h, w, 4]))?.into_any()
            } else {
                frame_rgba8(&frame).into_pyarray(py).reshape(IxDyn(&[h, w, 4]))?.into_any()
            };
            Ok((image, stats.to_string()))
        })
    }
}

impl RenderBackend {
    fn lock(&self) -> PyResult<std::sync::MutexGuard<'_, Box<dyn Backend + Send>>> {
        self.inner.lock().map_err(|_| {
            PyRuntimeError::new_err("this renderer stopped at an internal error in an earlier frame; create a new Renderer")
        })
    }
}

// ---------------------------------------------------------------------------------------------
// PNG

/// An (h, w, 4) or (h, w, 3) image as 8 bits a channel: uint8 as it is, float32 / float64 by
/// model section 6's rounding, round(255 * clamp(c, 0, 1)) (`Frame::to_rgba8`'s).
fn image_bytes(img: &Bound<'_, PyAny>) -> PyResult<(Vec<u8>, u32, u32, usize)> {
    let arr = img
        .cast::<PyUntypedArray>()
        .map_err(|_| PyTypeError::new_err("image must be a numpy.ndarray of shape (h, w, 4) or (h, w, 3)"))?;
    let shape = arr.shape().to_vec();
    if shape.len() != 3 || !(shape[2] == 3 || shape[2] == 4) || shape[0] == 0 || shape[1] == 0 {
        return Err(PyValueError::new_err(format!("image must have shape (h, w, 4) or (h, w, 3); got {shape:?}")));
    }
    let (h, w, c) = (shape[0], shape[1], shape[2]);
    let (Ok(w32), Ok(h32)) = (u32::try_from(w), u32::try_from(h)) else {
        return Err(PyValueError::new_err(format!("image {w}x{h} is too large for a PNG")));
    };
    let q = |x: f64| (255.0 * x.clamp(0.0, 1.0)).round() as u8;
    let bytes: Vec<u8> = if let Ok(a) = arr.cast::<PyArrayDyn<u8>>() {
        a.try_readonly().map_err(|e| PyValueError::new_err(format!("image: {e}")))?.as_array().iter().copied().collect()
    } else if let Ok(a) = arr.cast::<PyArrayDyn<f32>>() {
        a.try_readonly()
            .map_err(|e| PyValueError::new_err(format!("image: {e}")))?
            .as_array()
            .iter()
            .map(|&x| q(x as f64))
            .collect()
    } else if let Ok(a) = arr.cast::<PyArrayDyn<f64>>() {
        a.try_readonly().map_err(|e| PyValueError::new_err(format!("image: {e}")))?.as_array().iter().map(|&x| q(x)).collect()
    } else {
        return Err(PyValueError::new_err(format!("image dtype {}: use uint8, float32 or float64", arr.dtype().str()?)));
    };
    Ok((bytes, w32, h32, c))
}

fn color_type(c: usize) -> image::ExtendedColorType {
    if c == 4 {
        image::ExtendedColorType::Rgba8
    } else {
        image::ExtendedColorType::Rgb8
    }
}

/// The image as PNG bytes, encoded as `volcast render` encodes its output (`output::write_png`).
#[pyfunction]
fn encode_png<'py>(py: Python<'py>, image: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyBytes>> {
    guarded(|| {
        use image::ImageEncoder as _;
        let (bytes, w, h, c) = image_bytes(image)?;
        let mut out = Vec::new();
        image::codecs::png::PngEncoder::new(&mut out)
            .write_image(&bytes, w, h, color_type(c))
            .map_err(|e| PyValueError::new_err(format!("cannot encode PNG: {e}")))?;
        Ok(PyBytes::new(py, &out))
    })
}

/// Writes the image as PNG at `path` through volcast's atomic writer (`output::write_png`, the
/// one `volcast render -o` uses: the same bytes).
#[pyfunction]
fn write_png(image: &Bound<'_, PyAny>, path: &str) -> PyResult<()> {
    guarded(|| {
        let (bytes, w, h, c) = image_bytes(image)?;
        let p = Path::new(path);
        if c == 4 {
            let img = image::RgbaImage::from_raw(w, h, bytes).ok_or_else(|| PyValueError::new_err("image size"))?;
            volcast::output::write_png(p, &img).map_err(to_py)
        } else {
            let img = image::RgbImage::from_raw(w, h, bytes).ok_or_else(|| PyValueError::new_err("image size"))?;
            volcast::output::write_png(p, &img).map_err(to_py)
        }
    })
}

/// Frames of one size as an animated PNG (APNG: browsers and Jupyter play it), `delay_ms` a
/// frame, looping.
#[pyfunction]
fn encode_apng<'py>(py: Python<'py>, frames: &Bound<'py, PyList>, delay_ms: u16) -> PyResult<Bound<'py, PyBytes>> {
    guarded(|| {
        if frames.is_empty() {
            return Err(PyValueError::new_err("an animation needs at least one frame"));
        }
        let mut images = Vec::new();
        for f in frames.iter() {
            images.push(image_bytes(&f)?);
        }
        let (_, w, h, c) = images[0];
        if images.iter().any(|(_, fw, fh, fc)| (*fw, *fh, *fc) != (w, h, c)) {
            return Err(PyValueError::new_err("every frame of an animation must have the first one's shape"));
        }
        let err = |e: png::EncodingError| PyValueError::new_err(format!("cannot encode APNG: {e}"));
        let mut out = Vec::new();
        {
            let mut enc = png::Encoder::new(&mut out, w, h);
            enc.set_color(if c == 4 { png::ColorType::Rgba } else { png::ColorType::Rgb });
            enc.set_depth(png::BitDepth::Eight);
            enc.set_animated(images.len() as u32, 0).map_err(err)?;
            enc.set_frame_delay(delay_ms, 1000).map_err(err)?;
            let mut writer = enc.write_header().map_err(err)?;
            for (bytes, ..) in &images {
                writer.write_image_data(bytes).map_err(err)?;
            }
            writer.finish().map_err(err)?;
        }
        Ok(PyBytes::new(py, &out))
    })
}

/// The dtypes a volume may have, as NumPy names (in volcast's order: u8 i8 u16 i16 u32 i32 f32 f64).
const DTYPES: [&str; 8] = ["uint8", "int8", "uint16", "int16", "uint32", "int32", "float32", "float64"];

#[pymodule]
fn _volcast(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<VolumeData>()?;
    m.add_class::<ResolvedScene>()?;
    m.add_class::<RenderBackend>()?;
    m.add_function(wrap_pyfunction!(load_volume, m)?)?;
    m.add_function(wrap_pyfunction!(resolve, m)?)?;
    m.add_function(wrap_pyfunction!(read_scene_file, m)?)?;
    m.add_function(wrap_pyfunction!(encode_png, m)?)?;
    m.add_function(wrap_pyfunction!(write_png, m)?)?;
    m.add_function(wrap_pyfunction!(encode_apng, m)?)?;
    m.add("DTYPES", DTYPES.to_vec())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
