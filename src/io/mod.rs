//! Mesh I/O for [`MultiMaterialMesh`]: VTK legacy `.vtk`, VTK XML `.vtp`, PLY and the Python
//! peers' `.rec` (binary and text), each readable and writable, with per-point and per-triangle
//! data fields.
//!
//! Every format stores the material pair of a triangle as two integer cell properties named
//! `label_a` and `label_b` (the pair is `[label_a, label_b]`, normal from `label_a` into
//! `label_b`; [`MultiMaterialMesh::new`] normalises a reversed pair by swapping the winding).
//! Readers also accept meshio's `label1`/`label2` and, for VTK, one 2-component label array.
//!
//! | format | write | read |
//! |---|---|---|
//! | `.vtk` ([`vtk_legacy`]) | POLYDATA, `BINARY` (big-endian), version 4.2 layout | POLYDATA / UNSTRUCTURED_GRID of triangles, ASCII or BINARY, layouts of versions 2–4 and 5.1 |
//! | `.vtp` ([`vtp`]) | inline `format="binary"` base64 with a UInt64 header | ascii, inline binary (UInt32/UInt64 headers), appended raw or base64; uncompressed or zlib (`vtkZLibDataCompressor`, pyvista's default) |
//! | `.ply` ([`ply`]) | `binary_little_endian`, double coordinates | ascii, binary little/big endian |
//! | `.rec` / `.arec` ([`rec`]) | binary for `.rec`, text for `.arec` or `.txt.rec` | binary or text, told apart by content |
//!
//! Readers never panic on malformed input and never allocate from a count before checking it
//! against the bytes left in the file; every problem is an [`IoError`] naming it, and the
//! path-level functions ([`read_mesh`], [`write_mesh`]) add the file's name.

pub(crate) mod base64;
pub(crate) mod bytes;
pub mod fields;
pub mod ply;
pub mod rec;
pub mod vtk_legacy;
pub mod vtp;
pub(crate) mod xml;

pub use ply::{read_ply, write_ply};
pub use rec::{RecAxes, read_rec, swap_x_and_z, write_rec_binary, write_rec_text};
pub use vtk_legacy::{read_vtk_legacy, write_vtk_legacy};
pub use vtp::{read_vtp, write_points_vtp_to, write_vtp};

use std::path::{Path, PathBuf};

use crate::mesh::{MeshError, MultiMaterialMesh};

/// How a field's values are stored in a file. Values are held as `f64` in memory whatever the
/// type; an integer type stores each value as that integer, so its values must be integers in
/// the type's range (checked before writing).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum FieldType {
    /// 64-bit floats (`Float64`, `double`): every value, NaN included.
    #[default]
    Float64,
    /// Signed 32-bit integers (`Int32`, `int`).
    Int32,
    /// Unsigned bytes (`UInt8`, `unsigned_char`, `uchar`): 0/1 flags.
    UInt8,
}

impl FieldType {
    /// The stored type of values read as `scalar`: `UInt8` for unsigned bytes, `Int32` for the
    /// integer types whose every value fits it (8/16/32-bit signed, 16-bit unsigned), `Float64`
    /// for the rest (floats, and 32/64-bit unsigned and 64-bit integers, exact below 2^53).
    pub(crate) fn of_scalar(scalar: bytes::Scalar) -> Self {
        use bytes::Scalar as S;
        match scalar {
            S::U8 => FieldType::UInt8,
            S::I8 | S::I16 | S::U16 | S::I32 => FieldType::Int32,
            _ => FieldType::Float64,
        }
    }

    /// True when `x` is representable in this type.
    pub fn holds(self, x: f64) -> bool {
        match self {
            FieldType::Float64 => true,
            FieldType::Int32 => x.fract() == 0.0 && (i32::MIN as f64..=i32::MAX as f64).contains(&x),
            FieldType::UInt8 => x.fract() == 0.0 && (0.0..=255.0).contains(&x),
        }
    }
}

/// Per-point or per-triangle data attached to a mesh file: `components` values per element,
/// flat (element-major: the values of element `i` are `values[i*components..(i+1)*components]`),
/// stored as `value_type`.
///
/// A field attached to `n` elements has `values.len() == n * components` and `components ≥ 1`.
/// A 9-component field is a 3×3 tensor stored row by row (VTK's `TENSORS` convention).
#[derive(Debug, Clone, PartialEq)]
pub struct Field {
    /// The field's name in the file, e.g. `"tension"`.
    pub name: String,
    /// Values per element, ≥ 1 (1 scalar, 3 vector, 9 tensor).
    pub components: usize,
    /// Flat values, element-major: `n · components` of them for `n` elements.
    pub values: Vec<f64>,
    /// How the values are stored in files ([`FieldType::Float64`] unless made integer).
    pub value_type: FieldType,
}

impl Field {
    /// A `Float64` field from its name, number of components and flat values.
    pub fn new(name: impl Into<String>, components: usize, values: Vec<f64>) -> Self {
        Self { name: name.into(), components, values, value_type: FieldType::Float64 }
    }

    /// A one-component `UInt8` field of 0/1 flags.
    pub fn flags(name: impl Into<String>, flags: impl IntoIterator<Item = bool>) -> Self {
        let values = flags.into_iter().map(|f| f64::from(u8::from(f))).collect();
        Self { name: name.into(), components: 1, values, value_type: FieldType::UInt8 }
    }

    /// The same field stored as `value_type`.
    pub fn stored_as(self, value_type: FieldType) -> Self {
        Self { value_type, ..self }
    }
}

/// A mesh with the data fields stored next to it in a file.
///
/// `point_fields` have one tuple per vertex, `triangle_fields` one tuple per triangle (in the
/// mesh's triangle order). The labels are not fields: they are the mesh's material pairs.
/// `metadata` are text records about the whole file, `(key, value)` in order (an atlas's method
/// and units): VTK XML `FieldData` string arrays, `key=value` items of the VTK legacy title
/// line, `comment mechatlas key=value` lines of PLY; `.rec` carries none. Keys are non-empty
/// words of ASCII letters, digits and `_`; values are one line of text without `;`.
#[derive(Debug, Clone, PartialEq)]
pub struct MeshData {
    /// The multimaterial mesh.
    pub mesh: MultiMaterialMesh,
    /// Fields with one entry per vertex.
    pub point_fields: Vec<Field>,
    /// Fields with one entry per triangle.
    pub triangle_fields: Vec<Field>,
    /// Text records about the whole mesh, `(key, value)`.
    pub metadata: Vec<(String, String)>,
}

impl MeshData {
    /// A mesh without data fields.
    pub fn from_mesh(mesh: MultiMaterialMesh) -> Self {
        Self { mesh, point_fields: Vec::new(), triangle_fields: Vec::new(), metadata: Vec::new() }
    }

    /// The value of metadata record `key`, if present.
    pub fn metadata_value(&self, key: &str) -> Option<&str> {
        self.metadata.iter().find(|(k, _)| k == key).map(|(_, v)| v.as_str())
    }
}

/// The supported mesh file formats.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MeshFormat {
    /// VTK legacy `.vtk`.
    VtkLegacy,
    /// VTK XML PolyData `.vtp`.
    Vtp,
    /// Stanford `.ply`.
    Ply,
    /// The peers' binary `.rec`: u64 N, N×3 f64, u64 M, M × {i64\[3\], i32\[2\]}, little-endian.
    RecBinary,
    /// The peers' text `.rec`/`.arec`: a line N, N lines `x y z`, a line M, M lines `i j k l1 l2`.
    RecText,
}

impl MeshFormat {
    /// The format named by a file's extension (case-insensitive): `.vtk`, `.vtp`, `.ply`,
    /// `.rec` (binary), and `.arec` or `.txt.rec` (text; `.arec` is the peers' name for text
    /// `.rec` files). On reading, a `.rec`/`.arec` file is binary or text by its content
    /// (see [`rec::is_text_rec`]), whatever the extension says.
    pub fn from_path(p: &Path) -> Result<Self, IoError> {
        let name = p.file_name().map(|n| n.to_string_lossy().to_ascii_lowercase()).unwrap_or_default();
        let format = if name.ends_with(".vtk") {
            MeshFormat::VtkLegacy
        } else if name.ends_with(".vtp") {
            MeshFormat::Vtp
        } else if name.ends_with(".ply") {
            MeshFormat::Ply
        } else if name.ends_with(".txt.rec") || name.ends_with(".arec") {
            MeshFormat::RecText
        } else if name.ends_with(".rec") {
            MeshFormat::RecBinary
        } else {
            return Err(IoError::UnknownFormat { path: p.to_path_buf() });
        };
        Ok(format)
    }
}

/// Errors of mesh reading and writing.
#[derive(Debug, thiserror::Error)]
pub enum IoError {
    /// The file could not be opened, read, created or written.
    #[error("cannot {action} {path}: {source}")]
    Access {
        /// What was attempted, e.g. `"read"` or `"write"`.
        action: &'static str,
        /// The file that could not be opened, read, created or written.
        path: PathBuf,
        /// The operating system's error.
        source: std::io::Error,
    },
    /// A read from or write to a stream failed.
    #[error("stream error: {0}")]
    Stream(#[from] std::io::Error),
    /// The content does not follow the format.
    #[error("malformed {format} data: {message}")]
    Malformed {
        /// The format being read, e.g. `"VTP"`.
        format: &'static str,
        /// What does not follow the format, and where.
        message: String,
    },
    /// The content is valid for the format but uses a feature this reader does not support.
    #[error("unsupported {format} content: {message}")]
    Unsupported {
        /// The format being read, e.g. `"VTP"`.
        format: &'static str,
        /// The feature met that this reader does not support.
        message: String,
    },
    /// The arrays read do not make a valid multimaterial mesh.
    #[error("invalid mesh: {0}")]
    Mesh(#[from] MeshError),
    /// A data field cannot be written or does not match the mesh.
    #[error("invalid field `{name}`: {message}")]
    InvalidField {
        /// The field's name.
        name: String,
        /// What is wrong with it (size, components, name).
        message: String,
    },
    /// A metadata record cannot be written in the format.
    #[error("invalid metadata `{key}`: {message}")]
    InvalidMetadata {
        /// The record's key.
        key: String,
        /// What is wrong with it.
        message: String,
    },
    /// The extension names no supported format.
    #[error("cannot tell the mesh format of {path} from its extension; accepted: .vtk, .vtp, .ply, .rec (binary), .arec or .txt.rec (text)")]
    UnknownFormat {
        /// The path with the unknown extension.
        path: PathBuf,
    },
    /// Any of the above, in a named file.
    #[error("{path}: {source}")]
    InFile {
        /// The file being read or written when the error occurred.
        path: PathBuf,
        /// The error met in it.
        source: Box<IoError>,
    },
}

impl IoError {
    pub(crate) fn malformed(format: &'static str, message: impl Into<String>) -> Self {
        IoError::Malformed { format, message: message.into() }
    }
    pub(crate) fn unsupported(format: &'static str, message: impl Into<String>) -> Self {
        IoError::Unsupported { format, message: message.into() }
    }
    fn in_file(self, path: &Path) -> Self {
        match self {
            e @ (IoError::Access { .. } | IoError::UnknownFormat { .. } | IoError::InFile { .. }) => e,
            e => IoError::InFile { path: path.to_path_buf(), source: Box::new(e) },
        }
    }
    /// The innermost error (without the file name wrapper).
    pub fn kind(&self) -> &IoError {
        match self {
            IoError::InFile { source, .. } => source.kind(),
            e => e,
        }
    }
}

/// Reads a mesh file, choosing the format by [`MeshFormat::from_path`] (and, for `.rec`, by
/// content). Errors name the file.
pub fn read_mesh(path: &Path) -> Result<MeshData, IoError> {
    let format = MeshFormat::from_path(path)?;
    let bytes = crate::core::input_file::read_regular(path).map_err(|source| IoError::Access { action: "read", path: path.to_path_buf(), source })?;
    let result = match format {
        MeshFormat::VtkLegacy => vtk_legacy::parse(&bytes),
        MeshFormat::Vtp => vtp::parse(&bytes),
        MeshFormat::Ply => ply::parse(&bytes),
        MeshFormat::RecBinary | MeshFormat::RecText => rec::parse(&bytes),
    };
    result.map_err(|e| e.in_file(path))
}

/// [`read_mesh`], a `.rec` file's coordinate columns taken in the order `rec_axes` (other
/// formats have named axes and ignore it).
pub fn read_mesh_with(path: &Path, rec_axes: RecAxes) -> Result<MeshData, IoError> {
    let data = read_mesh(path)?;
    match (MeshFormat::from_path(path)?, rec_axes) {
        (MeshFormat::RecBinary | MeshFormat::RecText, RecAxes::Zyx) => swap_x_and_z(&data).map_err(|e| e.in_file(path)),
        _ => Ok(data),
    }
}

/// [`write_mesh`], a `.rec` file's coordinate columns written in the order `rec_axes` (other
/// formats ignore it).
pub fn write_mesh_with(path: &Path, data: &MeshData, rec_axes: RecAxes) -> Result<(), IoError> {
    match (MeshFormat::from_path(path)?, rec_axes) {
        (MeshFormat::RecBinary | MeshFormat::RecText, RecAxes::Zyx) => write_mesh(path, &swap_x_and_z(data).map_err(|e| e.in_file(path))?),
        _ => write_mesh(path, data),
    }
}

/// Writes a mesh file in the format named by its extension ([`MeshFormat::from_path`]).
pub fn write_mesh(path: &Path, data: &MeshData) -> Result<(), IoError> {
    write_mesh_as(path, data, MeshFormat::from_path(path)?)
}

/// Writes a mesh file in an explicitly chosen format, whatever the extension. The file is
/// assembled in memory first, so a refused mesh or field leaves no partial file behind.
pub fn write_mesh_as(path: &Path, data: &MeshData, format: MeshFormat) -> Result<(), IoError> {
    let mut buf = Vec::new();
    match format {
        MeshFormat::VtkLegacy => vtk_legacy::write_vtk_legacy(&mut buf, data),
        MeshFormat::Vtp => vtp::write_vtp(&mut buf, data),
        MeshFormat::Ply => ply::write_ply(&mut buf, data),
        MeshFormat::RecBinary => rec::write_rec_binary(&mut buf, data),
        MeshFormat::RecText => rec::write_rec_text(&mut buf, data),
    }
    .map_err(|e| e.in_file(path))?;
    write_file(path, &buf)
}

fn write_file(path: &Path, bytes: &[u8]) -> Result<(), IoError> {
    crate::core::atomic_file::write_bytes_atomically(path, bytes)
        .map_err(|source| IoError::Access { action: "write", path: path.to_path_buf(), source })
}

/// Writes a point cloud with per-point data as VTK XML PolyData (one vertex cell per point, so
/// viewers draw it), e.g. cell centroids carrying 9-component stress tensors and 3-component
/// principal axes, with `metadata` records as in [`MeshData`]. Field lengths must be
/// `points.len() * components`.
pub fn write_points_vtp(path: &Path, points: &[[f64; 3]], point_fields: &[Field], metadata: &[(String, String)]) -> Result<(), IoError> {
    let mut buf = Vec::new();
    vtp::write_points_vtp_to(&mut buf, points, point_fields, metadata).map_err(|e| e.in_file(path))?;
    write_file(path, &buf)
}
