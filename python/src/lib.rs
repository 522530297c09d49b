//! Python bindings of mechatlas (module `mechatlas._native`, re-exported by the `mechatlas`
//! package): numpy label arrays or files in; meshes, inference results and pictures out. Every
//! computation is the library's run ([`mechatlas::run`]), the one the command line makes, so the
//! numbers, the JSON document and the error messages are the CLI's. Work runs with the GIL
//! released.
//!
//! Axes: label arrays and spacings are `(z, y, x)` (numpy's C order, x fastest, as the files
//! store them); vertices are `(x, y, z)` in physical units (`x = i_x · s_x`, …), as in the mesh
//! files. Label arrays are copied once into the library's storage (16-bit when every label fits),
//! so the caller may change them while the work runs; the mesh arrays handed back are read-only
//! views of the mesh's own memory (no copy).

use mechatlas::atlas::Atlas;
use mechatlas::core::provenance::InputRecord;
use mechatlas::core::{OUTSIDE_IMAGE, Warning};
use mechatlas::image::{ImageError, LabelData, LabelFile, LabelImage, UNSPECIFIED_UNIT, VOXEL_UNIT, read_labels_with_unit};
use mechatlas::inference::{PressureMethod, StdErrorMethod};
use mechatlas::inference::tables::{pressures_csv, stress_csv, tensions_csv};
use mechatlas::io::{Field, IoError, MeshData, MeshFormat};
use mechatlas::mesher::{BorderMode, MesherKind};
use mechatlas::render::{AtlasScene, Quantity, RenderOptions, View, render};
use mechatlas::run::{self, AngleChoice, InferOptions, InferOutcome, MeshOptions, Meshed, MeshedLabels, RunError};
use numpy::ndarray::{Array1, Array2, Array3, ArrayView2};
use numpy::{IntoPyArray, PyArray2, PyReadonlyArrayDyn, PyUntypedArrayMethods};
use pyo3::exceptions::{PyImportError, PyOSError, PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict, PyTuple};
use std::path::{Path, PathBuf};

/// What an array is called in messages and in the document's `"input"`, where the CLI names the
/// file.
const ARRAY_NAME: &str = "labels array";

/// The error and its causes on one line, leaving out a cause whose text the message already
/// contains — as the command line prints them.
fn one_line(e: &dyn std::error::Error) -> String {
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

fn value_error(e: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(e.to_string())
}

/// An I/O failure is an `OSError`; anything about the content or the options a `ValueError`.
fn run_error(e: RunError) -> PyErr {
    let os = matches!(&e, RunError::ReadLabels { source: ImageError::Io { .. } | ImageError::Write { .. }, .. });
    if os { PyOSError::new_err(one_line(&e)) } else { PyValueError::new_err(one_line(&e)) }
}

fn io_error(context: String, e: IoError) -> PyErr {
    let text = format!("{context}: {}", one_line(&e));
    match e {
        IoError::Access { .. } => PyOSError::new_err(text),
        _ => PyValueError::new_err(text),
    }
}

/// Labels of a numpy array, C order, with the readers' checks and messages: integers only
/// (a float array is a `TypeError`), values in `0..=u32::MAX`.
fn labels_from_array(array: &Bound<'_, PyAny>) -> PyResult<(Vec<u32>, Vec<usize>)> {
    let negative = |value: i64, index: usize| value_error(ImageError::NegativeLabel { path: ARRAY_NAME.into(), value, index });
    let too_large = |value: u64, index: usize| value_error(ImageError::LabelTooLarge { path: ARRAY_NAME.into(), value, index });
    macro_rules! convert {
        ($t:ty, $f:expr) => {
            if let Ok(a) = array.extract::<PyReadonlyArrayDyn<'_, $t>>() {
                let shape = a.shape().to_vec();
                let view = a.as_array();
                let mut out = Vec::with_capacity(view.len());
                for (index, &v) in view.iter().enumerate() {
                    out.push($f(v, index)?);
                }
                return Ok((out, shape));
            }
        };
    }
    convert!(u32, |v: u32, _| Ok::<u32, PyErr>(v));
    convert!(u16, |v: u16, _| Ok::<u32, PyErr>(u32::from(v)));
    convert!(u8, |v: u8, _| Ok::<u32, PyErr>(u32::from(v)));
    convert!(u64, |v: u64, i| u32::try_from(v).map_err(|_| too_large(v, i)));
    convert!(i8, |v: i8, i| u32::try_from(v).map_err(|_| negative(i64::from(v), i)));
    convert!(i16, |v: i16, i| u32::try_from(v).map_err(|_| negative(i64::from(v), i)));
    convert!(i32, |v: i32, i| u32::try_from(v).map_err(|_| negative(i64::from(v), i)));
    convert!(i64, |v: i64, i| if v < 0 { Err(negative(v, i)) } else { u32::try_from(v).map_err(|_| too_large(v as u64, i)) });
    let dtype = array.getattr("dtype").and_then(|d| d.str().map(|s| s.to_string()));
    Err(match dtype {
        Ok(d) if d.starts_with("float") => PyTypeError::new_err(ImageError::FloatPixels { path: ARRAY_NAME.into(), found: d }.to_string()),
        Ok(d) => PyTypeError::new_err(ImageError::UnsupportedPixelType { path: ARRAY_NAME.into(), found: d }.to_string()),
        Err(_) => PyTypeError::new_err(format!("expected a numpy array of integer labels with axes (z, y, x); got {}", type_name(array))),
    })
}

fn type_name(object: &Bound<'_, PyAny>) -> String {
    object.get_type().name().map(|n| n.to_string()).unwrap_or_default()
}

/// `spacing` `(z, y, x)` as three numbers; a wrong length is a `ValueError`.
fn spacing_of(spacing: Option<Vec<f64>>) -> PyResult<Option<[f64; 3]>> {
    match spacing {
        None => Ok(None),
        Some(s) => match s[..] {
            [z, y, x] => Ok(Some([z, y, x])),
            _ => Err(value_error(format!("spacing must be three numbers (z, y, x); got {} number(s): {s:?}", s.len()))),
        },
    }
}

/// The label file of an array: spacing `(z, y, x)` as given (1 when not), and the unit by the
/// readers' rules for a file without metadata — `unit` when given, else "voxel" with spacing 1
/// and "unspecified" with a spacing, each with the reader's warning.
fn label_file_of_array(array: &Bound<'_, PyAny>, options: &MeshOptions) -> PyResult<LabelFile> {
    let (data, shape) = labels_from_array(array)?;
    let shape3 = match shape[..] {
        [y, x] => [1, y, x],
        [z, y, x] => [z, y, x],
        _ => return Err(value_error(ImageError::WrongDimensionality { path: ARRAY_NAME.into(), dims: shape.len(), shape })),
    };
    let image = LabelImage::new(data, shape3, options.spacing.unwrap_or([1.0; 3])).map_err(|e| value_error(format!("{ARRAY_NAME}: {e}")))?;
    let mut warnings = Vec::new();
    let unit = match (&options.unit, options.spacing) {
        (Some(u), _) => u.clone(),
        (None, Some(_)) => {
            warnings.push(Warning::warning(
                "spacing_without_unit",
                format!("{ARRAY_NAME}: the spacing given has no unit: lengths are in an unspecified unit; give unit="),
            ));
            UNSPECIFIED_UNIT.to_string()
        }
        (None, None) => {
            warnings.push(Warning::warning(
                "no_voxel_size",
                format!("{ARRAY_NAME}: no voxel size given: spacing 1 and the unit \"{VOXEL_UNIT}\" are used (give spacing=(z, y, x) and unit=)"),
            ));
            VOXEL_UNIT.to_string()
        }
    };
    Ok(LabelFile { image, unit, warnings })
}

/// A path given as `str` or `os.PathLike`.
fn path_of(object: &Bound<'_, PyAny>) -> Option<PathBuf> {
    if object.hasattr("dtype").unwrap_or(false) {
        return None;
    }
    object.extract::<PathBuf>().ok()
}

/// Keyword options, taken one by one; what is left is an error naming the accepted ones.
struct Options<'py>(Vec<(String, Bound<'py, PyAny>)>);

impl<'py> Options<'py> {
    fn of(kwargs: Option<&Bound<'py, PyDict>>) -> PyResult<Self> {
        let mut out = Vec::new();
        if let Some(k) = kwargs {
            for (key, value) in k.iter() {
                out.push((key.extract::<String>()?, value));
            }
        }
        Ok(Options(out))
    }

    fn take<T: for<'a> FromPyObject<'a, 'py>>(&mut self, key: &str) -> PyResult<Option<T>> {
        let Some(i) = self.0.iter().position(|(k, _)| k == key) else { return Ok(None) };
        let (_, value) = self.0.remove(i);
        if value.is_none() {
            return Ok(None);
        }
        value.extract::<T>().map(Some).map_err(|_| PyTypeError::new_err(format!("option {key}={}: wrong type ({})", value, type_name(&value))))
    }

    fn finish(self, what: &str, accepted: &str) -> PyResult<()> {
        match self.0.first() {
            None => Ok(()),
            Some((k, _)) => Err(PyTypeError::new_err(format!("unknown option `{k}` for {what}; accepted: {accepted}"))),
        }
    }
}

const MESH_OPTIONS: &str = "border, unit, min_distance, subvoxel, facet_size, facet_distance, facet_angle, features, seed, max_triangles";
const INFER_OPTIONS: &str = "length_weighting, area_weighting, std_errors, angles, annulus, voxel_size, length_unit";

/// The mesher options of `mesh` and `infer` (the CLI's flags without dashes, lengths in voxels).
fn mesh_options(mesher: &str, spacing: Option<[f64; 3]>, options: &mut Options<'_>) -> PyResult<MeshOptions> {
    let d = MeshOptions::default();
    let kind: MesherKind = mesher.parse().map_err(value_error)?;
    let border = match options.take::<String>("border")?.as_deref() {
        None => d.border,
        Some(name) => BorderMode::ALL.into_iter().find(|b| b.as_str() == name).ok_or_else(|| value_error(format!("unknown border `{name}`; accepted: crop, medium")))?,
    };
    Ok(MeshOptions {
        mesher: kind,
        border,
        spacing,
        unit: options.take("unit")?,
        min_distance: options.take("min_distance")?.unwrap_or(d.min_distance),
        subvoxel: options.take("subvoxel")?.unwrap_or(d.subvoxel),
        facet_size: options.take("facet_size")?,
        facet_distance: options.take("facet_distance")?,
        facet_angle: options.take("facet_angle")?.unwrap_or(d.facet_angle),
        features: options.take("features")?.unwrap_or(d.features),
        seed: options.take("seed")?.unwrap_or(d.seed),
        max_triangles: options.take("max_triangles")?.unwrap_or(d.max_triangles),
    })
}

/// Reads or takes a label image and meshes it, the GIL released.
fn mesh_input(py: Python<'_>, labels: &Bound<'_, PyAny>, options: &MeshOptions) -> PyResult<(MeshedLabels, String, Vec<InputRecord>)> {
    match path_of(labels) {
        Some(path) => {
            let name = path.display().to_string();
            let (meshed, record) = py
                .detach(|| -> std::result::Result<_, RunError> {
                    let (file, t_read) = run::read_label_file(&path, options)?;
                    let meshed = run::mesh_labels(file, t_read, &name, options)?;
                    Ok((meshed, InputRecord::of_file(&path)))
                })
                .map_err(run_error)?;
            let record = record.map_err(|e| PyOSError::new_err(format!("cannot read {name} to hash it: {e}")))?;
            Ok((meshed, name, vec![record]))
        }
        None => {
            let file = label_file_of_array(labels, options)?;
            let meshed = py.detach(|| run::mesh_labels(file, 0.0, ARRAY_NAME, options)).map_err(run_error)?;
            Ok((meshed, ARRAY_NAME.to_string(), Vec::new()))
        }
    }
}

/// Where a mesh came from: a label image meshed with these options (so that `infer` on it is
/// `infer` on the image), or a mesh file.
#[derive(Clone)]
struct MeshOrigin {
    meshed: MeshedLabels,
    options: MeshOptions,
    input: String,
    records: Vec<InputRecord>,
}

/// A multimaterial surface mesh, possibly with per-triangle result fields (an atlas).
///
/// `vertices` (n, 3) float64, physical (x, y, z); `triangles` (m, 3) uint32, wound so that the
/// normal points from `materials[t, 0]` into `materials[t, 1]`; `materials` (m, 2) uint32, the
/// two labels each triangle separates, a < b, 0 the exterior medium, and `OUTSIDE_IMAGE`
/// (4294967295) on the far side of a crop face (a cell cut by the image border; files store it
/// as (0, cell) with a `crop_face` flag). The arrays are read-only views of the mesh's memory.
#[pyclass(frozen, module = "mechatlas._native")]
pub struct Mesh {
    atlas: Atlas,
    origin: Option<MeshOrigin>,
    warnings: Vec<Warning>,
}

fn borrowed_rows<'py, T: numpy::Element, const N: usize>(owner: &Bound<'py, Mesh>, rows: &[[T; N]]) -> PyResult<Bound<'py, PyArray2<T>>> {
    let view = ArrayView2::from_shape((rows.len(), N), rows.as_flattened()).map_err(value_error)?;
    // Safety: the view borrows memory owned by the frozen `Mesh`, which the array keeps alive as
    // its base object; a frozen class is never mutated, and the array is made read-only.
    let array = unsafe { PyArray2::borrow_from_array(&view, owner.clone().into_any()) };
    array.call_method1("setflags", (false,))?;
    Ok(array)
}

fn field_array<'py>(py: Python<'py>, f: &Field) -> PyResult<Bound<'py, PyAny>> {
    if f.components <= 1 {
        return Ok(Array1::from(f.values.clone()).into_pyarray(py).into_any());
    }
    let rows = f.values.len() / f.components;
    Ok(Array2::from_shape_vec((rows, f.components), f.values.clone()).map_err(value_error)?.into_pyarray(py).into_any())
}

#[pymethods]
impl Mesh {
    /// (n, 3) float64 vertex positions (x, y, z) in physical units.
    #[getter]
    fn vertices<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        borrowed_rows(slf, slf.get().atlas.mesh.mesh.vertices())
    }
    /// (m, 3) uint32 vertex indices of each triangle.
    #[getter]
    fn triangles<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyArray2<u32>>> {
        borrowed_rows(slf, slf.get().atlas.mesh.mesh.triangles())
    }
    /// (m, 2) uint32 labels (a, b), a < b, on either side of each triangle.
    #[getter]
    fn materials<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyArray2<u32>>> {
        borrowed_rows(slf, slf.get().atlas.mesh.mesh.materials())
    }
    /// Per-triangle fields by name: (m,) float64 arrays, or (m, k) for k components
    /// (an atlas's `tension`, `pressure_a`, `pressure_b`, and their `_determined` flags).
    #[getter]
    fn fields<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let out = PyDict::new(py);
        for f in &self.atlas.mesh.triangle_fields {
            out.set_item(&f.name, field_array(py, f)?)?;
        }
        Ok(out)
    }
    /// Cell labels, ascending (the exterior 0 and OUTSIDE_IMAGE excluded).
    #[getter]
    fn cells(&self) -> Vec<u32> {
        self.atlas.mesh.mesh.topology().cells.iter().map(|c| c.label).collect()
    }
    /// Voxel spacing (z, y, x) of the label image the mesh was made from; None for a mesh file.
    #[getter]
    fn spacing(&self) -> Option<(f64, f64, f64)> {
        self.origin.as_ref().map(|o| (o.meshed.spacing[0], o.meshed.spacing[1], o.meshed.spacing[2]))
    }
    /// The reader's, mesher's and mesh report's warnings, one line each ("stage: message").
    #[getter]
    fn warnings(&self) -> Vec<String> {
        self.warnings.iter().map(|w| w.to_string()).collect()
    }
    /// Writes the mesh with its fields (.vtp, .vtk, .ply, or .rec without fields, by extension);
    /// an atlas's stress points go to `<stem>_stress.vtp` beside it.
    fn save(&self, py: Python<'_>, path: PathBuf) -> PyResult<()> {
        MeshFormat::from_path(&path).map_err(|e| io_error(format!("cannot write {}", path.display()), e))?;
        py.detach(|| self.atlas.write(&path)).map_err(|e| io_error(format!("cannot write {}", path.display()), e))
    }
    /// A `pyvista.PolyData` as `pyvista.read` gives of the saved .vtp: cell data `label_a`,
    /// `label_b`, every field, and `crop_face` (crop faces stored as (0, cell)) when there are
    /// crop faces.
    fn to_pyvista<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let pv = py.import("pyvista").map_err(|_| PyImportError::new_err("Mesh.to_pyvista needs pyvista: pip install pyvista"))?;
        let (mesh, flags) = self.atlas.mesh.mesh.crop_faces_as_exterior();
        let mut faces = Vec::with_capacity(4 * mesh.num_triangles());
        for t in mesh.triangles() {
            faces.extend([3i64, i64::from(t[0]), i64::from(t[1]), i64::from(t[2])]);
        }
        let points = Array2::from_shape_vec((mesh.num_vertices(), 3), mesh.vertices().as_flattened().to_vec()).map_err(value_error)?;
        let poly = pv.call_method1("PolyData", (points.into_pyarray(py), Array1::from(faces).into_pyarray(py)))?;
        let cell_data = poly.getattr("cell_data")?;
        let materials = mesh.materials();
        cell_data.set_item("label_a", Array1::from_iter(materials.iter().map(|m| m[0])).into_pyarray(py))?;
        cell_data.set_item("label_b", Array1::from_iter(materials.iter().map(|m| m[1])).into_pyarray(py))?;
        for f in &self.atlas.mesh.triangle_fields {
            cell_data.set_item(&f.name, field_array(py, f)?)?;
        }
        if flags.iter().any(|&f| f) {
            cell_data.set_item("crop_face", Array1::from_iter(flags.iter().map(|&f| f64::from(u8::from(f)))).into_pyarray(py))?;
        }
        Ok(poly)
    }
    fn __repr__(&self) -> String {
        let m = &self.atlas.mesh.mesh;
        format!("<mechatlas.Mesh: {} vertices, {} triangles, {} cells>", m.num_vertices(), m.num_triangles(), m.topology().cells.len())
    }
}

/// Reads a label image (.tif/.tiff stack or .npy): `(labels, spacing)` with labels an array
/// `(z, y, x)` (`(y, x)` for a 2D image) of uint16 (every label ≤ 65535) or uint32, and spacing
/// `(sz, sy, sx)` from the file's metadata (1 where absent).
#[pyfunction]
fn read_labels<'py>(py: Python<'py>, path: PathBuf) -> PyResult<(Bound<'py, PyAny>, (f64, f64, f64))> {
    let file = py
        .detach(|| read_labels_with_unit(&path, None, None))
        .map_err(|source| run_error(RunError::ReadLabels { path: path.clone(), source }))?;
    let image = file.image;
    let [nz, ny, nx] = image.shape();
    let [sz, sy, sx] = image.spacing();
    let shape: Vec<usize> = if image.dims() == 2 { vec![ny, nx] } else { vec![nz, ny, nx] };
    let labels = match image.labels() {
        LabelData::Narrow(v) => Array3::from_shape_vec([nz, ny, nx], v.clone()).map_err(value_error)?.into_pyarray(py).into_any(),
        LabelData::Wide(v) => Array3::from_shape_vec([nz, ny, nx], v.clone()).map_err(value_error)?.into_pyarray(py).into_any(),
    };
    Ok((labels.call_method1("reshape", (PyTuple::new(py, shape)?,))?, (sz, sy, sx)))
}

/// Reads a mesh or an atlas (.vtp, .vtk, .ply, .rec) with its fields (and an atlas's stress
/// points from `<stem>_stress.vtp` beside it).
#[pyfunction]
fn read_mesh(py: Python<'_>, path: PathBuf) -> PyResult<Mesh> {
    let atlas = py.detach(|| Atlas::read(&path)).map_err(|e| io_error(format!("cannot read mesh {}", path.display()), e))?;
    Ok(Mesh { atlas, origin: None, warnings: Vec::new() })
}

/// Meshes a label image — a numpy array (z, y, x) or a .tif/.tiff/.npy path — with voxel
/// spacing (sz, sy, sx) (default: the file's metadata, 1 for an array): `mechatlas mesh`.
/// `mesher="dw"` (options `min_distance=3`, `subvoxel=True`) or `"cgal"` (`facet_size`,
/// `facet_distance` in voxels, `facet_angle=30`, `features=True`, `seed=0`); `border="crop"` or
/// `"medium"`; `unit` names the spacing's unit.
#[pyfunction]
#[pyo3(signature = (labels, spacing=None, mesher="dw", **options))]
fn mesh(py: Python<'_>, labels: &Bound<'_, PyAny>, spacing: Option<Vec<f64>>, mesher: &str, options: Option<&Bound<'_, PyDict>>) -> PyResult<Mesh> {
    let mut kwargs = Options::of(options)?;
    let options = mesh_options(mesher, spacing_of(spacing)?, &mut kwargs)?;
    kwargs.finish("mesh", MESH_OPTIONS)?;
    let (meshed, input, records) = mesh_input(py, labels, &options)?;
    let warnings = meshed.meshed.warnings.clone();
    let data = MeshData::from_mesh(meshed.meshed.mesh.clone());
    Ok(Mesh { atlas: Atlas { mesh: data, stress: None }, origin: Some(MeshOrigin { meshed, options, input, records }), warnings })
}

fn pair_of(name: &str) -> PyResult<(u32, u32)> {
    let bad = || value_error(format!("interface key `{name}` is not `a-b`"));
    let (a, b) = name.split_once('-').ok_or_else(bad)?;
    Ok((a.parse().map_err(|_| bad())?, b.parse().map_err(|_| bad())?))
}

fn label_of(name: &str) -> PyResult<u32> {
    name.parse().map_err(|_| value_error(format!("cell key `{name}` is not a label")))
}

/// The result of `infer`: tensions, pressures, stress, warnings, the atlas, its JSON document,
/// tables and picture.
#[pyclass(frozen, module = "mechatlas._native")]
pub struct Result {
    outcome: InferOutcome,
    atlas: Py<Mesh>,
}

impl Result {
    /// `{(a, b): tension}` of the first tension method, or `{(a, b): standard error or None}`.
    fn interfaces<'py>(&self, py: Python<'py>, errors: bool) -> PyResult<Bound<'py, PyDict>> {
        let out = PyDict::new(py);
        if let Some(t) = self.outcome.report.tensions.as_ref().and_then(|t| t.first()) {
            if errors {
                for (name, v) in t.std_errors.iter() {
                    out.set_item(pair_of(name)?, v)?;
                }
            } else {
                for (name, v) in t.values.iter() {
                    out.set_item(pair_of(name)?, v)?;
                }
            }
        }
        Ok(out)
    }

    /// `{cell: pressure}`, or `{cell: standard error or None}`; None without pressures.
    fn cells<'py>(&self, py: Python<'py>, errors: bool) -> PyResult<Option<Bound<'py, PyDict>>> {
        let Some(p) = &self.outcome.report.pressures else { return Ok(None) };
        let out = PyDict::new(py);
        if errors {
            for (name, v) in p.std_errors.iter() {
                out.set_item(label_of(name)?, v)?;
            }
        } else {
            for (name, v) in p.values.iter() {
                out.set_item(label_of(name)?, v)?;
            }
        }
        Ok(Some(out))
    }
}

#[pymethods]
impl Result {
    /// `{(a, b): tension}` of the first tension method that succeeded (determined interfaces
    /// only; the gauge and units as in the JSON's `tensions`).
    #[getter]
    fn tensions<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        self.interfaces(py, false)
    }
    /// `{(a, b): standard error}` of those tensions, None where not estimable (the JSON's null;
    /// `std_errors=` chooses the estimate: "model", "jackknife" or "none").
    #[getter]
    fn std_errors<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        self.interfaces(py, true)
    }
    /// `{method: {(a, b): tension}}` for every tension method that succeeded, in request order.
    #[getter]
    fn tensions_by_method<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let out = PyDict::new(py);
        for t in self.outcome.report.tensions.iter().flat_map(|t| t.iter()) {
            let d = PyDict::new(py);
            for (name, v) in t.values.iter() {
                d.set_item(pair_of(name)?, v)?;
            }
            out.set_item(t.method.name(), d)?;
        }
        Ok(out)
    }
    /// `{cell: pressure}` (exterior 0, cut cells absent), or None when no pressure was asked for.
    #[getter]
    fn pressures<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        self.cells(py, false)
    }
    /// `{cell: standard error of its pressure, or None where not estimable}`, or None.
    #[getter]
    fn pressure_std_errors<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        self.cells(py, true)
    }
    /// `{cell: {"tensor": (3, 3), "eigenvalues": (3,) descending, "axes": (3, 3), row i the unit
    /// principal axis (x, y, z) of eigenvalue i}}` (SN eq. 53), or None without `stress=True`.
    #[getter]
    fn stress<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        let Some(cells) = &self.outcome.report.stress else { return Ok(None) };
        let out = PyDict::new(py);
        let matrix = |rows: [[f64; 3]; 3]| Array2::from_shape_fn((3, 3), |(i, j)| rows[i][j]).into_pyarray(py);
        for (cell, s) in cells {
            let d = PyDict::new(py);
            d.set_item("tensor", matrix(s.tensor))?;
            d.set_item("eigenvalues", Array1::from(s.eigenvalues.to_vec()).into_pyarray(py))?;
            d.set_item("axes", matrix(s.eigenvectors))?;
            out.set_item(cell, d)?;
        }
        Ok(Some(out))
    }
    /// Every warning of the run, one line each ("stage: message"), the mesher's first.
    #[getter]
    fn warnings(&self) -> Vec<String> {
        self.outcome.warnings.iter().map(|w| w.to_string()).collect()
    }
    /// The mesh with per-triangle `tension`, `pressure_a`, `pressure_b` (and `_determined`
    /// flags), and the cells' stress when asked for.
    #[getter]
    fn atlas(&self, py: Python<'_>) -> Py<Mesh> {
        self.atlas.clone_ref(py)
    }
    /// The JSON document of `mechatlas infer` (schema mechatlas/infer/1), pretty-printed as the
    /// CLI prints it; the same for the same input and options, but for the provenance's
    /// command line and the timings.
    fn to_json(&self) -> PyResult<String> {
        serde_json::to_string_pretty(&self.outcome.json).map_err(value_error)
    }
    /// A pandas DataFrame of one of the CLI's CSV tables: "tensions" (default), "pressures" or
    /// "stress" (the columns of `infer --csv`).
    #[pyo3(signature = (table="tensions"))]
    fn to_pandas<'py>(&self, py: Python<'py>, table: &str) -> PyResult<Bound<'py, PyAny>> {
        let pd = py.import("pandas").map_err(|_| PyImportError::new_err("Result.to_pandas needs pandas: pip install pandas"))?;
        let report = &self.outcome.report;
        let body = match table {
            "tensions" => Some(tensions_csv(report).map_err(value_error)?),
            "pressures" => pressures_csv(report).map_err(value_error)?,
            "stress" => stress_csv(report).map_err(value_error)?,
            other => return Err(value_error(format!("unknown table `{other}`; accepted: tensions, pressures, stress"))),
        };
        let Some(body) = body else {
            return Err(value_error(format!("no {table} in this result (infer with pressure=… / stress=True)")));
        };
        let text = String::from_utf8(body).map_err(value_error)?;
        let buffer = py.import("io")?.call_method1("StringIO", (text,))?;
        pd.call_method1("read_csv", (buffer,))
    }
    /// Draws the atlas and returns the PNG bytes, writing them to `path` when given.
    /// `backend="mechatlas"` (default): the Rust renderer, as `mechatlas render` draws an atlas —
    /// `field` "tension" (interfaces coloured by tension, cell–medium interfaces translucent),
    /// "pressure" (cells) or "stress" (principal axes); `view` "iso", "x", "y" or "z"; `size`
    /// (width, height) in pixels. `backend="pyvista"`: the same views drawn off screen by
    /// pyvista (tension or pressure).
    #[pyo3(signature = (path=None, field="tension", view="iso", size=(1200, 800), backend="mechatlas"))]
    fn plot<'py>(
        &self,
        py: Python<'py>,
        path: Option<PathBuf>,
        field: &str,
        view: &str,
        size: (u32, u32),
        backend: &str,
    ) -> PyResult<Bound<'py, PyAny>> {
        match backend {
            "mechatlas" => {}
            "pyvista" => {
                let module = py.import("mechatlas._pyvista")?;
                return module.call_method1("png", (self.atlas.clone_ref(py), path, field, view, size));
            }
            other => return Err(value_error(format!("unknown backend `{other}`; accepted: mechatlas, pyvista"))),
        }
        let quantity = Quantity::from_name(field).ok_or_else(|| value_error(format!("unknown field `{field}`; accepted: tension, pressure, stress")))?;
        let view = View::from_name(view).ok_or_else(|| value_error(format!("unknown view `{view}`; accepted: iso, x, y, z")))?;
        let options = RenderOptions { quantity, view, width: size.0, height: size.1 };
        let atlas = &self.atlas.get().atlas;
        let unit = self.outcome.json["unit"].as_str().unwrap_or("µm").to_string();
        let png = py.detach(|| -> std::result::Result<Vec<u8>, String> {
            let scene = AtlasScene::from_atlas(atlas, &unit).map_err(|e| one_line(&e))?;
            let rendering = render(&scene, &options).map_err(|e| one_line(&e))?;
            rendering.picture.to_png().map_err(|e| one_line(&e))
        });
        let png = png.map_err(|e| value_error(format!("cannot draw the atlas: {e}")))?;
        if let Some(path) = path {
            write_file(&path, &png)?;
        }
        Ok(PyBytes::new(py, &png).into_any())
    }
    fn __repr__(&self) -> String {
        let methods = self.outcome.report.tensions.as_ref().map_or(0, |t| t.iter().count());
        format!("<mechatlas.Result: {methods} tension method(s), {} warning(s)>", self.outcome.warnings.len())
    }
}

fn write_file(path: &Path, bytes: &[u8]) -> PyResult<()> {
    std::fs::write(path, bytes).map_err(|e| PyOSError::new_err(format!("cannot write {}: {e}", path.display())))
}

/// The inference options of `infer`'s arguments and keyword options.
fn infer_options(tension: Option<&Bound<'_, PyAny>>, pressure: Option<&str>, stress: bool, options: &mut Options<'_>) -> PyResult<InferOptions> {
    let d = InferOptions::default();
    let tension = match tension {
        None => d.tension,
        Some(t) => match t.extract::<String>() {
            Ok(s) => s.split(',').map(|x| x.trim().to_string()).collect(),
            Err(_) => t.extract::<Vec<String>>().map_err(|_| PyTypeError::new_err("tension must be a method name or a list of names"))?,
        },
    };
    let pressure = match pressure {
        None | Some("none") => None,
        Some("laplace") => Some(PressureMethod::Laplace),
        Some("variational") => Some(PressureMethod::Variational),
        Some(other) => return Err(value_error(format!("unknown pressure method `{other}`; accepted: variational, laplace, none (or None)"))),
    };
    let std_errors = match options.take::<String>("std_errors")?.as_deref() {
        None => d.std_errors,
        Some(name) => StdErrorMethod::ALL
            .into_iter()
            .find(|m| m.name() == name)
            .ok_or_else(|| value_error(format!("unknown std_errors `{name}`; accepted: model, jackknife, none")))?,
    };
    let angles = match options.take::<String>("angles")?.as_deref() {
        None => d.angles,
        Some(name) => AngleChoice::from_name(name)
            .ok_or_else(|| value_error(format!("unknown angles `{name}`; accepted: auto, annulus, extrapolated, first-ring")))?,
    };
    Ok(InferOptions {
        tension,
        length_weighting: options.take("length_weighting")?.unwrap_or(d.length_weighting),
        pressure,
        area_weighting: options.take("area_weighting")?.unwrap_or(d.area_weighting),
        stress,
        std_errors,
        angles,
        annulus: options.take("annulus")?.unwrap_or(d.annulus),
        voxel_size: options.take("voxel_size")?,
        length_unit: options.take("length_unit")?,
    })
}

/// Tensions, pressures and stress — `mechatlas infer` — of a label image (a numpy array
/// (z, y, x), or a .tif/.tiff/.npy path), meshed first with `mesher` and the options of `mesh`,
/// or of a mesh (a `Mesh`, or a .vtp/.vtk/.ply/.rec path). A `Mesh` made by `mesh` is inferred
/// on as its label image would be (annulus angles at its voxel scale). `tension`: a method name,
/// a comma-separated list or a list (yd, pyd, lami, ilami, loglami, variational, all; default
/// yd); `pressure`: "variational" (default), "laplace" or None; `stress`: per-cell stress
/// tensors. Options: `std_errors` ("model", "jackknife", "none"), `angles` ("auto", "annulus",
/// "extrapolated", "first-ring"),
/// `annulus=(inner, outer, slab)` in voxels, `voxel_size`, `length_weighting=True`,
/// `area_weighting=True`, `length_unit`.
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
    let mut kwargs = Options::of(options)?;
    let infer_opts = infer_options(tension, pressure, stress, &mut kwargs)?;
    infer_opts.request().map_err(run_error)?;
    let spacing = spacing_of(spacing)?;
    let given_mesh = labels_or_mesh.cast::<Mesh>().ok();
    let mesh_file = path_of(labels_or_mesh).filter(|p| MeshFormat::from_path(p).is_ok());
    let is_mesh = given_mesh.is_some() || mesh_file.is_some();
    let mesh_opts = if is_mesh { MeshOptions::default() } else { mesh_options(mesher, spacing, &mut kwargs)? };
    let accepted = if is_mesh { INFER_OPTIONS.to_string() } else { format!("{MESH_OPTIONS}, {INFER_OPTIONS}") };
    kwargs.finish("infer", &accepted)?;
    if is_mesh && spacing.is_some() {
        return Err(value_error("spacing applies to a label image; a mesh has its coordinates (give voxel_size= for annulus angles)"));
    }
    let (input, records, meshed, mesh_opts) = if let Some(m) = given_mesh {
        let m = m.get();
        match &m.origin {
            Some(o) => (o.input.clone(), o.records.clone(), Meshed::Labels(o.meshed.clone()), o.options.clone()),
            None => (String::from("mesh"), Vec::new(), Meshed::Mesh { mesh: m.atlas.mesh.mesh.clone(), t_read: 0.0 }, mesh_opts),
        }
    } else if let Some(path) = mesh_file {
        let name = path.display().to_string();
        let (data, t_read, record) = py
            .detach(|| -> std::result::Result<_, IoError> {
                let clock = std::time::Instant::now();
                let data = mechatlas::io::read_mesh(&path)?;
                Ok((data, clock.elapsed().as_secs_f64(), InputRecord::of_file(&path)))
            })
            .map_err(|e| io_error(format!("cannot read mesh {name}"), e))?;
        let record = record.map_err(|e| PyOSError::new_err(format!("cannot read {name} to hash it: {e}")))?;
        (name, vec![record], Meshed::Mesh { mesh: data.mesh, t_read }, mesh_opts)
    } else if labels_or_mesh.hasattr("dtype")? || path_of(labels_or_mesh).is_some() {
        let (meshed, input, records) = mesh_input(py, labels_or_mesh, &mesh_opts)?;
        (input, records, Meshed::Labels(meshed), mesh_opts)
    } else {
        return Err(PyTypeError::new_err(format!(
            "infer takes a numpy label array (z, y, x), a mechatlas.Mesh, or the path of a label image or mesh file; got {}",
            type_name(labels_or_mesh)
        )));
    };
    let outcome = py.detach(|| run::infer_meshed(&input, records, meshed, &mesh_opts, &infer_opts)).map_err(run_error)?;
    let atlas = Py::new(py, Mesh { atlas: outcome.atlas(), origin: None, warnings: outcome.warnings.clone() })?;
    Ok(Result { outcome, atlas })
}

#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(read_labels, m)?)?;
    m.add_function(wrap_pyfunction!(read_mesh, m)?)?;
    m.add_function(wrap_pyfunction!(mesh, m)?)?;
    m.add_function(wrap_pyfunction!(infer, m)?)?;
    m.add_class::<Mesh>()?;
    m.add_class::<Result>()?;
    m.add("OUTSIDE_IMAGE", OUTSIDE_IMAGE)?;
    m.add("SCHEMA", run::SCHEMA_ID)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
