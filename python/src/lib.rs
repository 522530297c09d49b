//! Python bindings of mechatlas (module `mechatlas._native`, re-exported by the `mechatlas`
//! package): numpy label arrays in; meshes, inference results and pictures out. Every
//! computation is the library's, called as the command line calls it, so the numbers and the
//! error messages are the CLI's. Work runs with the GIL released.
//!
//! Arrays: labels `(z, y, x)` of any integer dtype (read without a copy when C-contiguous and
//! 32-bit); vertices `(n, 3)` float64 `(x, y, z)`, triangles `(m, 3)` uint32, materials `(m, 2)`
//! uint32 — read-only views of the mesh's own memory.

use mechatlas::{
    AngleEstimator, Atlas, AtlasScene, DwOptions, Field, ImageError, InferenceReport, InferenceRequest, IoError, Label,
    LabelData, LabelImage, TensionResult, MeshData, MeshGeometry, Mesher, MultiMaterialMesh, PressureMethod, Quantity, RenderOptions, TensionMethod,
    TensionsReport, View, infer as infer_forces, LabelPair, mesh_image, read_labels as read_label_file, render,
};
use numpy::ndarray::{Array1, Array2, Array3, ArrayView2};
use numpy::{IntoPyArray, PyArray2, PyArrayMethods, PyReadonlyArrayDyn, PyUntypedArrayMethods};
use pyo3::exceptions::{PyImportError, PyOSError, PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict, PyList, PyTuple};
use std::path::PathBuf;

/// What an array is called in messages, where the CLI names the file.
const ARRAY_NAME: &str = "labels array";

fn value_error(e: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(e.to_string())
}

fn image_error(e: ImageError) -> PyErr {
    match e {
        ImageError::Io { .. } | ImageError::Write { .. } => PyOSError::new_err(e.to_string()),
        e => value_error(e),
    }
}

fn io_error(e: IoError) -> PyErr {
    match e {
        IoError::Access { .. } => PyOSError::new_err(e.to_string()),
        e => value_error(e),
    }
}

/// An error and its causes in one line, as the CLI prints them.
fn chain(e: &dyn std::error::Error) -> String {
    let mut out = e.to_string();
    let mut source = e.source();
    while let Some(s) = source {
        let text = s.to_string();
        if !out.contains(&text) {
            out.push_str(": ");
            out.push_str(&text);
        }
        source = s.source();
    }
    out
}

/// Labels of a numpy array as `u32` in C order, with the CLI's checks and messages.
fn labels_from_array(array: &Bound<'_, PyAny>) -> PyResult<(Vec<Label>, Vec<usize>)> {
    macro_rules! try_dtype {
        ($t:ty, $convert:expr) => {
            if let Ok(a) = array.extract::<PyReadonlyArrayDyn<'_, $t>>() {
                let shape = a.shape().to_vec();
                let view = a.as_array();
                let mut out = Vec::with_capacity(view.len());
                for (index, &v) in view.iter().enumerate() {
                    out.push($convert(v, index)?);
                }
                return Ok((out, shape));
            }
        };
    }
    let negative = |value: i64, index: usize| value_error(ImageError::NegativeLabel { path: ARRAY_NAME.into(), value, index });
    let too_large = |value: u64, index: usize| value_error(ImageError::LabelTooLarge { path: ARRAY_NAME.into(), value, index });
    if let Ok(a) = array.extract::<PyReadonlyArrayDyn<'_, u32>>() {
        let shape = a.shape().to_vec();
        let data = match a.as_slice() {
            Ok(s) => s.to_vec(),
            Err(_) => a.as_array().iter().copied().collect(),
        };
        return Ok((data, shape));
    }
    try_dtype!(u8, |v: u8, _| Ok::<Label, PyErr>(v as Label));
    try_dtype!(u16, |v: u16, _| Ok::<Label, PyErr>(v as Label));
    try_dtype!(u64, |v: u64, i| if v > u32::MAX as u64 { Err(too_large(v, i)) } else { Ok(v as Label) });
    try_dtype!(i8, |v: i8, i| if v < 0 { Err(negative(v as i64, i)) } else { Ok(v as Label) });
    try_dtype!(i16, |v: i16, i| if v < 0 { Err(negative(v as i64, i)) } else { Ok(v as Label) });
    try_dtype!(i32, |v: i32, i| if v < 0 { Err(negative(v as i64, i)) } else { Ok(v as Label) });
    try_dtype!(i64, |v: i64, i| if v < 0 {
        Err(negative(v, i))
    } else if v > u32::MAX as i64 {
        Err(too_large(v as u64, i))
    } else {
        Ok(v as Label)
    });
    let dtype = array.getattr("dtype").and_then(|d| d.str().map(|s| s.to_string()));
    match dtype {
        Ok(d) if d.starts_with("float") || d.starts_with("complex") => {
            Err(PyTypeError::new_err(ImageError::FloatPixels { path: ARRAY_NAME.into(), found: d }.to_string()))
        }
        Ok(d) => Err(PyTypeError::new_err(ImageError::UnsupportedPixelType { path: ARRAY_NAME.into(), found: d }.to_string())),
        Err(_) => Err(PyTypeError::new_err(format!(
            "expected a numpy array of integer labels with axes (z, y, x); got {}",
            array.get_type().name().map(|n| n.to_string()).unwrap_or_default()
        ))),
    }
}

/// The label image of an array and a spacing `(z, y, x)`.
fn label_image(array: &Bound<'_, PyAny>, spacing: Option<Vec<f64>>) -> PyResult<LabelImage> {
    let spacing = match spacing {
        None => [1.0; 3],
        Some(s) if s.len() == 3 => [s[0], s[1], s[2]],
        Some(s) => return Err(value_error(format!("spacing must be three numbers (z, y, x); got {} ({s:?})", s.len()))),
    };
    let (data, shape) = labels_from_array(array)?;
    let shape3 = match shape.as_slice() {
        [y, x] => [1, *y, *x],
        [z, y, x] => [*z, *y, *x],
        _ => return Err(value_error(ImageError::WrongDimensionality { path: ARRAY_NAME.into(), dims: shape.len(), shape })),
    };
    LabelImage::new(data, shape3, spacing).map_err(image_error)
}

/// The mesher named `name` with the options of `options` (the CLI's flags without dashes; lengths
/// in voxels). Unknown options are an error naming the accepted ones.
fn mesher_from(name: &str, spacing: [f64; 3], options: &mut Vec<(String, Bound<'_, PyAny>)>) -> PyResult<Mesher> {
    let mut take = |key: &str| options.iter().position(|(k, _)| k == key).map(|i| options.remove(i).1);
    let mesher = match name {
        "dw" => {
            let subvoxel = take("subvoxel").map(|v| v.extract::<bool>()).transpose()?.unwrap_or(true);
            let mut o = if subvoxel { DwOptions::default() } else { DwOptions::lattice() };
            if let Some(d) = take("min_distance") {
                let d: usize = d.extract()?;
                if d == 0 {
                    return Err(value_error("min_distance must be at least 1 voxel"));
                }
                o.min_distance = d;
            }
            Mesher::Dw(o)
        }
        "cgal" => cgal_mesher(spacing, &mut take)?,
        other => return Err(value_error(format!("unknown mesher `{other}`; accepted: dw, cgal"))),
    };
    if let Some((k, _)) = options.first() {
        let accepted = if name == "dw" { "min_distance, subvoxel" } else { "facet_size, facet_distance, facet_angle, features, seed" };
        return Err(PyTypeError::new_err(format!("unknown option `{k}` for mesher {name}; accepted: {accepted}")));
    }
    Ok(mesher)
}

#[cfg(feature = "cgal")]
fn cgal_mesher(spacing: [f64; 3], take: &mut impl FnMut(&str) -> Option<Bound<'_, PyAny>>) -> PyResult<Mesher> {
    use mechatlas::CgalParams;
    let size = take("facet_size").map(|v| v.extract::<f64>()).transpose()?;
    let distance = take("facet_distance").map(|v| v.extract::<f64>()).transpose()?;
    let p = CgalParams {
        facet_angle: take("facet_angle").map(|v| v.extract::<f64>()).transpose()?.unwrap_or(30.0),
        features: take("features").map(|v| v.extract::<bool>()).transpose()?.unwrap_or(true),
        seed: take("seed").map(|v| v.extract::<u32>()).transpose()?.unwrap_or(0),
        ..CgalParams::default()
    };
    Ok(Mesher::Cgal(p.with_voxel_lengths(spacing, size, distance, None)))
}

#[cfg(not(feature = "cgal"))]
fn cgal_mesher(_: [f64; 3], _: &mut impl FnMut(&str) -> Option<Bound<'_, PyAny>>) -> PyResult<Mesher> {
    Err(value_error("this build of mechatlas has no CGAL mesher (feature `cgal`); use mesher=\"dw\""))
}

fn kwargs_list<'py>(kwargs: Option<&Bound<'py, PyDict>>) -> PyResult<Vec<(String, Bound<'py, PyAny>)>> {
    let mut out = Vec::new();
    if let Some(k) = kwargs {
        for (key, value) in k.iter() {
            out.push((key.extract::<String>()?, value));
        }
    }
    Ok(out)
}

/// Meshes a label image with the GIL released; the mesh and the mesher's warnings.
fn mesh_labels(py: Python<'_>, image: &LabelImage, mesher: &Mesher) -> PyResult<(MultiMaterialMesh, Vec<String>)> {
    let meshed = py.detach(|| mesh_image(image, mesher)).map_err(|e| value_error(format!("cannot mesh {ARRAY_NAME}: {}", chain(&e))))?;
    Ok((meshed.mesh, meshed.warnings))
}

/// A multimaterial surface mesh, possibly with per-triangle result fields (an atlas).
///
/// `vertices` (n, 3) float64 physical (x, y, z); `triangles` (m, 3) uint32, wound so the normal
/// points from `materials[t, 0]` into `materials[t, 1]`; `materials` (m, 2) uint32, a < b, 0 the
/// exterior. The arrays are read-only views of the mesh's memory.
#[pyclass(frozen, module = "mechatlas._native")]
pub struct Mesh {
    atlas: Atlas,
}

fn borrowed_rows<'py, T: numpy::Element, const N: usize>(owner: &Bound<'py, Mesh>, rows: &[[T; N]]) -> PyResult<Bound<'py, PyArray2<T>>> {
    let view = ArrayView2::from_shape((rows.len(), N), rows.as_flattened()).map_err(value_error)?;
    // Safety: the view borrows memory owned by the frozen `Mesh`, which the array keeps alive as
    // its base object; the mesh is never mutated, and the array is made read-only.
    let array = unsafe { PyArray2::borrow_from_array(&view, owner.clone().into_any()) };
    array.call_method1("setflags", (false,))?;
    Ok(array)
}

#[pymethods]
impl Mesh {
    #[getter]
    fn vertices<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        borrowed_rows(slf, slf.get().atlas.mesh.mesh.vertices())
    }
    #[getter]
    fn triangles<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyArray2<u32>>> {
        borrowed_rows(slf, slf.get().atlas.mesh.mesh.triangles())
    }
    #[getter]
    fn materials<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyArray2<u32>>> {
        borrowed_rows(slf, slf.get().atlas.mesh.mesh.materials())
    }
    /// Per-triangle data fields by name: (m,) arrays, or (m, k) for k components.
    #[getter]
    fn fields<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let out = PyDict::new(py);
        for f in &self.atlas.mesh.triangle_fields {
            out.set_item(&f.name, field_array(py, f)?)?;
        }
        Ok(out)
    }
    /// Cell labels, ascending (the exterior 0 excluded).
    #[getter]
    fn cells(&self) -> Vec<Label> {
        self.atlas.mesh.mesh.topology().cells.iter().map(|c| c.label).collect()
    }
    /// Writes the mesh with its fields (.vtp, .vtk, .ply, .rec by extension), and an atlas's
    /// stress points to `<stem>_stress.vtp` beside it.
    fn save(&self, py: Python<'_>, path: PathBuf) -> PyResult<()> {
        py.detach(|| self.atlas.write(&path)).map_err(io_error)
    }
    /// A `pyvista.PolyData` with `label_a`, `label_b` and every field as cell data.
    fn to_pyvista<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyAny>> {
        let py = slf.py();
        let pv = py.import("pyvista").map_err(|_| PyImportError::new_err("Mesh.to_pyvista needs pyvista: pip install pyvista"))?;
        let mesh = &slf.get().atlas.mesh.mesh;
        let mut faces = Vec::with_capacity(4 * mesh.num_triangles());
        for t in mesh.triangles() {
            faces.extend([3i64, t[0] as i64, t[1] as i64, t[2] as i64]);
        }
        let poly = pv.call_method1("PolyData", (Mesh::vertices(slf)?, Array1::from(faces).into_pyarray(py)))?;
        let cell_data = poly.getattr("cell_data")?;
        let mats = mesh.materials();
        cell_data.set_item("label_a", Array1::from_iter(mats.iter().map(|m| m[0])).into_pyarray(py))?;
        cell_data.set_item("label_b", Array1::from_iter(mats.iter().map(|m| m[1])).into_pyarray(py))?;
        for f in &slf.get().atlas.mesh.triangle_fields {
            cell_data.set_item(&f.name, field_array(py, f)?)?;
        }
        Ok(poly)
    }
    fn __repr__(&self) -> String {
        let m = &self.atlas.mesh.mesh;
        format!("<mechatlas.Mesh: {} vertices, {} triangles, {} cells>", m.num_vertices(), m.num_triangles(), m.topology().cells.len())
    }
}

fn field_array<'py>(py: Python<'py>, f: &Field) -> PyResult<Bound<'py, PyAny>> {
    let n = f.values.len() / f.components.max(1);
    if f.components == 1 {
        Ok(Array1::from(f.values.clone()).into_pyarray(py).into_any())
    } else {
        Ok(Array2::from_shape_vec((n, f.components), f.values.clone()).map_err(value_error)?.into_pyarray(py).into_any())
    }
}

/// Reads a label image (.tif/.tiff stack or .npy): `(labels, spacing)` with labels an array
/// `(z, y, x)` (`(y, x)` for a 2D image) of uint16 or uint32, spacing `(sz, sy, sx)` from the
/// file's metadata (1 where absent).
#[pyfunction]
fn read_labels<'py>(py: Python<'py>, path: PathBuf) -> PyResult<(Bound<'py, PyAny>, (f64, f64, f64))> {
    let image = py.detach(|| read_label_file(&path, None)).map_err(image_error)?;
    let [nz, ny, nx] = image.shape;
    let [sz, sy, sx] = image.spacing;
    let dims = image.dims;
    fn shaped<'py, T: numpy::Element>(py: Python<'py>, v: Vec<T>, dims: usize, s: [usize; 3]) -> PyResult<Bound<'py, PyAny>> {
        let a = Array3::from_shape_vec(s, v).map_err(value_error)?;
        Ok(if dims == 2 { a.index_axis_move(numpy::ndarray::Axis(0), 0).into_pyarray(py).into_any() } else { a.into_pyarray(py).into_any() })
    }
    let labels = match image.labels {
        LabelData::Narrow(v) => shaped(py, v, dims, [nz, ny, nx])?,
        LabelData::Wide(v) => shaped(py, v, dims, [nz, ny, nx])?,
    };
    Ok((labels, (sz, sy, sx)))
}

/// Reads a mesh or an atlas file (.vtp, .vtk, .ply, .rec; its triangle fields, and an atlas's
/// `<stem>_stress.vtp` when present beside it).
#[pyfunction]
fn read_mesh(py: Python<'_>, path: PathBuf) -> PyResult<Mesh> {
    let atlas = py.detach(|| Atlas::read(&path)).map_err(io_error)?;
    Ok(Mesh { atlas })
}

/// Meshes a label array `(z, y, x)` with spacing `(sz, sy, sx)`: `mesher="dw"` (options
/// `min_distance=3`, `subvoxel=True`) or `"cgal"` (`facet_size`, `facet_distance` in voxels,
/// `facet_angle=30`, `features=True`, `seed=0`) — the options of `mechatlas mesh`.
#[pyfunction]
#[pyo3(signature = (labels, spacing=None, mesher="dw", **options))]
fn mesh(py: Python<'_>, labels: &Bound<'_, PyAny>, spacing: Option<Vec<f64>>, mesher: &str, options: Option<&Bound<'_, PyDict>>) -> PyResult<Mesh> {
    let image = label_image(labels, spacing)?;
    let mut options = kwargs_list(options)?;
    let mesher = mesher_from(mesher, image.spacing, &mut options)?;
    let (mesh, _) = mesh_labels(py, &image, &mesher)?;
    Ok(Mesh { atlas: Atlas { mesh: MeshData::from_mesh(mesh), stress: None } })
}

/// The result of `infer`: tensions, pressures, stress, warnings, the atlas and its picture.
#[pyclass(frozen, module = "mechatlas._native")]
pub struct Result {
    report: InferenceReport,
    json: serde_json::Value,
    atlas: Py<Mesh>,
    length_unit: String,
}

fn pair_key(py: Python<'_>, pair: [Label; 2]) -> PyResult<Bound<'_, PyTuple>> {
    PyTuple::new(py, pair)
}

fn tension_dicts<'py>(py: Python<'py>, t: &TensionResult) -> PyResult<(Bound<'py, PyDict>, Bound<'py, PyDict>)> {
    let (values, errors) = (PyDict::new(py), PyDict::new(py));
    for (pair, v) in t.estimate.interfaces.iter().zip(&t.estimate.values) {
        if let Some(v) = v {
            values.set_item(pair_key(py, *pair)?, v)?;
        }
        if let Some(se) = t.std_errors.get(&LabelPair::key_of(*pair)) {
            errors.set_item(pair_key(py, *pair)?, se)?;
        }
    }
    Ok((values, errors))
}

fn tension_results(report: &InferenceReport) -> Vec<&TensionResult> {
    match &report.tensions {
        Some(t) => t.iter().collect(),
        None => Vec::new(),
    }
}

#[pymethods]
impl Result {
    /// `{(a, b): tension}` of the first tension method (determined interfaces only).
    #[getter]
    fn tensions<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        match tension_results(&self.report).first() {
            Some(t) => Ok(tension_dicts(py, t)?.0),
            None => Ok(PyDict::new(py)),
        }
    }
    /// `{(a, b): standard error}` of the first tension method, where estimable.
    #[getter]
    fn std_errors<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        match tension_results(&self.report).first() {
            Some(t) => Ok(tension_dicts(py, t)?.1),
            None => Ok(PyDict::new(py)),
        }
    }
    /// `{method: {(a, b): tension}}` for every tension method that succeeded.
    #[getter]
    fn tensions_by_method<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let out = PyDict::new(py);
        for t in tension_results(&self.report) {
            out.set_item(t.method.name(), tension_dicts(py, t)?.0)?;
        }
        Ok(out)
    }
    /// `{cell: pressure}` (exterior 0 excluded), or None when no pressure was asked for.
    #[getter]
    fn pressures<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        let Some(p) = &self.report.pressures else { return Ok(None) };
        let out = PyDict::new(py);
        for (cell, v) in p.estimate.cells.iter().zip(&p.estimate.values) {
            if let Some(v) = v {
                out.set_item(cell, v)?;
            }
        }
        Ok(Some(out))
    }
    /// `{cell: {"tensor": (3, 3), "principal": (3,) ascending, "axes": (3, 3) rows}}`, or None.
    #[getter]
    fn stress<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        let Some(s) = &self.report.stress else { return Ok(None) };
        let out = PyDict::new(py);
        for (cell, c) in s {
            let d = PyDict::new(py);
            let m = |rows: [[f64; 3]; 3]| Array2::from_shape_fn((3, 3), |(i, j)| rows[i][j]).into_pyarray(py);
            d.set_item("tensor", m(c.tensor))?;
            d.set_item("principal", Array1::from(c.eigenvalues.to_vec()).into_pyarray(py))?;
            d.set_item("axes", m(c.eigenvectors))?;
            out.set_item(cell, d)?;
        }
        Ok(Some(out))
    }
    #[getter]
    fn warnings<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        PyList::new(py, self.json["warnings"].as_array().into_iter().flatten().filter_map(|w| w.as_str()))
    }
    /// The mesh with per-triangle `tension`, `pressure_a`, `pressure_b` (and `_determined` flags).
    #[getter]
    fn atlas(&self, py: Python<'_>) -> Py<Mesh> {
        self.atlas.clone_ref(py)
    }
    /// The JSON of `mechatlas infer` (without the input path and timings).
    fn to_json(&self) -> PyResult<String> {
        serde_json::to_string_pretty(&self.json).map_err(value_error)
    }
    /// A pandas DataFrame of the tensions: one row per method and interface.
    fn to_pandas<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let pd = py.import("pandas").map_err(|_| PyImportError::new_err("Result.to_pandas needs pandas: pip install pandas"))?;
        let (mut method, mut a, mut b, mut tension, mut se) = (Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new());
        for t in tension_results(&self.report) {
            for (pair, v) in t.estimate.interfaces.iter().zip(&t.estimate.values) {
                method.push(t.method.name());
                a.push(pair[0]);
                b.push(pair[1]);
                tension.push(v.unwrap_or(f64::NAN));
                se.push(t.std_errors.get(&LabelPair::key_of(*pair)).unwrap_or(f64::NAN));
            }
        }
        let columns = PyDict::new(py);
        columns.set_item("method", method)?;
        columns.set_item("a", a)?;
        columns.set_item("b", b)?;
        columns.set_item("tension", tension)?;
        columns.set_item("std_error", se)?;
        pd.call_method1("DataFrame", (columns,))
    }
    /// Draws the atlas with the Rust renderer (as `mechatlas render`): `field` tension,
    /// pressure or stress; `view` iso, x, y or z; `size` (width, height). Writes a PNG to `path`
    /// when given; returns the PNG bytes.
    #[pyo3(signature = (path=None, field="tension", view="iso", size=(1200, 800)))]
    fn plot<'py>(&self, py: Python<'py>, path: Option<PathBuf>, field: &str, view: &str, size: (u32, u32)) -> PyResult<Bound<'py, PyBytes>> {
        let quantity = Quantity::from_name(field).ok_or_else(|| value_error(format!("unknown field `{field}`; accepted: tension, pressure, stress")))?;
        let view = View::from_name(view).ok_or_else(|| value_error(format!("unknown view `{view}`; accepted: iso, x, y, z")))?;
        let options = RenderOptions { quantity, view, width: size.0, height: size.1 };
        let atlas = &self.atlas.get().atlas;
        let bytes = py.detach(|| -> std::result::Result<Vec<u8>, String> {
            let scene = AtlasScene::from_atlas(atlas, &self.length_unit).map_err(|e| e.to_string())?;
            let picture = render(&scene, &options).map_err(|e| e.to_string())?.picture;
            picture.to_png().map_err(|e| e.to_string())
        });
        let bytes = bytes.map_err(value_error)?;
        if let Some(path) = path {
            std::fs::write(&path, &bytes).map_err(|e| PyOSError::new_err(format!("cannot write {}: {e}", path.display())))?;
        }
        Ok(PyBytes::new(py, &bytes))
    }
    fn __repr__(&self) -> String {
        format!("<mechatlas.Result: {} tension method(s), {} warning(s)>", tension_results(&self.report).len(), self.json["warnings"].as_array().map_or(0, |w| w.len()))
    }
}

fn request_from(tension: Vec<String>, pressure: Option<&str>, stress: bool, options: &mut Vec<(String, Bound<'_, PyAny>)>) -> PyResult<InferenceRequest> {
    let mut take = |key: &str| options.iter().position(|(k, _)| k == key).map(|i| options.remove(i).1);
    let mut tensions = Vec::new();
    for name in &tension {
        if name == "all" {
            tensions.extend(TensionMethod::ALL);
        } else {
            tensions.push(TensionMethod::from_name(name).ok_or_else(|| {
                value_error(format!("unknown tension method `{name}`; accepted: yd, pyd, lami, ilami, loglami, variational, all"))
            })?);
        }
    }
    let mut seen = Vec::new();
    tensions.retain(|m| if seen.contains(m) { false } else { seen.push(*m); true });
    let pressure = match pressure {
        None | Some("none") => None,
        Some("laplace") => Some(PressureMethod::Laplace),
        Some("variational") => Some(PressureMethod::Variational),
        Some(other) => return Err(value_error(format!("unknown pressure method `{other}`; accepted: laplace, variational, none"))),
    };
    if stress && pressure.is_none() {
        return Err(value_error("stress needs pressures: choose pressure=\"laplace\" or \"variational\""));
    }
    let angles = take("angles").map(|v| v.extract::<String>()).transpose()?;
    let angle_estimator = match angles.as_deref() {
        None | Some("first-ring") => AngleEstimator::FirstRing,
        Some("extrapolated") => AngleEstimator::Extrapolated,
        Some(other) => return Err(value_error(format!("unknown angle estimator `{other}`; accepted: first-ring, extrapolated"))),
    };
    Ok(InferenceRequest {
        tensions,
        length_weighting: take("weights").map(|v| v.extract::<bool>()).transpose()?.unwrap_or(true),
        angle_estimator,
        pressure,
        area_weighting: take("area_weights").map(|v| v.extract::<bool>()).transpose()?.unwrap_or(true),
        stress,
        length_unit: take("length_unit").map(|v| v.extract::<String>()).transpose()?.unwrap_or_else(|| "µm".into()),
    })
}

/// Tensions, pressures and stress of a label array (meshed first, with `mesher` and its
/// options as in `mesh`) or of a `Mesh` — `mechatlas infer`. `tension`: a method name or a list
/// (yd, pyd, lami, ilami, loglami, variational, all); `pressure`: "variational", "laplace" or
/// None; options `weights=True`, `area_weights=True`, `angles="first-ring"|"extrapolated"`,
/// `length_unit="µm"`.
#[pyfunction]
#[pyo3(signature = (labels_or_mesh, spacing=None, tension=None, pressure=Some("variational"), stress=false, mesher="dw", **options))]
#[allow(clippy::too_many_arguments)]
fn infer<'py>(
    py: Python<'py>,
    labels_or_mesh: &Bound<'py, PyAny>,
    spacing: Option<Vec<f64>>,
    tension: Option<&Bound<'py, PyAny>>,
    pressure: Option<&str>,
    stress: bool,
    mesher: &str,
    options: Option<&Bound<'py, PyDict>>,
) -> PyResult<Result> {
    let tension: Vec<String> = match tension {
        None => vec!["yd".into()],
        Some(t) => match t.extract::<String>() {
            Ok(s) => s.split(',').map(|x| x.trim().to_string()).collect(),
            Err(_) => t.extract::<Vec<String>>().map_err(|_| PyTypeError::new_err("tension must be a method name or a list of names"))?,
        },
    };
    let mut options = kwargs_list(options)?;
    let request = request_from(tension, pressure, stress, &mut options)?;
    let mut mesh_warnings = Vec::new();
    let (mesh, input, mesher_name, spacing_json) = if let Ok(m) = labels_or_mesh.cast::<Mesh>() {
        if let Some((k, _)) = options.first() {
            return Err(PyTypeError::new_err(format!("unknown option `{k}` for infer on a mesh; accepted: weights, area_weights, angles, length_unit")));
        }
        (m.get().atlas.mesh.mesh.clone(), "mesh", serde_json::Value::Null, serde_json::Value::Null)
    } else if labels_or_mesh.hasattr("dtype")? && labels_or_mesh.hasattr("shape")? {
        let image = label_image(labels_or_mesh, spacing)?;
        let mesher = mesher_from(mesher, image.spacing, &mut options)?;
        let (mesh, warnings) = mesh_labels(py, &image, &mesher)?;
        mesh_warnings = warnings;
        (mesh, ARRAY_NAME, mesher.name().into(), serde_json::json!(image.spacing))
    } else {
        let name = labels_or_mesh.get_type().name().map(|n| n.to_string()).unwrap_or_default();
        return Err(PyTypeError::new_err(format!("infer takes a numpy label array (z, y, x) or a mechatlas.Mesh; got {name}")));
    };
    let length_unit = request.length_unit.clone();
    let angles = if request.angle_estimator == AngleEstimator::FirstRing { "first-ring" } else { "extrapolated" };
    let (report, atlas) = py.detach(|| -> std::result::Result<_, String> {
        let validation = mesh.validate();
        if !validation.is_valid() {
            let first = validation.errors().next().map(|v| v.to_string()).unwrap_or_default();
            return Err(format!("{input}: the mesh is not a valid multimaterial mesh ({first}); inference needs closed, consistently oriented cells"));
        }
        let geometry = MeshGeometry::new(&mesh);
        let (report, _) = infer_forces(&geometry, &request).map_err(|e| format!("cannot infer forces on {input}: {e}"))?;
        let atlas = Atlas::from_report(&mesh, &report);
        Ok((report, atlas))
    });
    let (report, atlas) = report.map_err(value_error)?;
    let json = result_json(&report, &mesh, mesh_warnings, mesher_name, spacing_json, angles)?;
    Ok(Result { report, json, atlas: Py::new(py, Mesh { atlas })?, length_unit })
}

/// The JSON of `mechatlas infer` without its input path and timings: mesher, spacing, mesh
/// counts, angle estimator, the report's fields, and one warnings list (mesher's first).
fn result_json(
    report: &InferenceReport,
    mesh: &MultiMaterialMesh,
    mesh_warnings: Vec<String>,
    mesher: serde_json::Value,
    spacing: serde_json::Value,
    angles: &str,
) -> PyResult<serde_json::Value> {
    let topo = mesh.topology();
    let mut value = serde_json::json!({
        "mesher": mesher,
        "spacing": spacing,
        "mesh": {
            "vertices": mesh.num_vertices(), "triangles": mesh.num_triangles(), "cells": topo.cells.len(),
            "interfaces": topo.interfaces.len(), "triple_lines": topo.lines.iter().filter(|l| l.is_triple()).count(),
        },
        "angles": angles,
    });
    let mut inference = serde_json::to_value(report).map_err(value_error)?;
    if let (Some(obj), Some(inf)) = (value.as_object_mut(), inference.as_object_mut()) {
        let mut warnings: Vec<serde_json::Value> = mesh_warnings.into_iter().map(|w| format!("mesh: {w}").into()).collect();
        if let Some(serde_json::Value::Array(w)) = inf.remove("warnings") {
            warnings.extend(w);
        }
        for (k, v) in std::mem::take(inf) {
            obj.insert(k, v);
        }
        obj.insert("warnings".into(), warnings.into());
    }
    Ok(value)
}

#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(read_labels, m)?)?;
    m.add_function(wrap_pyfunction!(mesh, m)?)?;
    m.add_function(wrap_pyfunction!(read_mesh, m)?)?;
    m.add_function(wrap_pyfunction!(infer, m)?)?;
    m.add_class::<Mesh>()?;
    m.add_class::<Result>()?;
    Ok(())
}
