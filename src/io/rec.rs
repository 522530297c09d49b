//! The `.rec` mesh format of the Python peers (delaunay-watershed-3d `dw3d`, foambryo), binary
//! and text.
//!
//! Layouts, as the peers' public `iorec` reader/writer (`load_rec` / `save_rec`) define them:
//! - **binary** (little-endian, no padding): `u64 N`, `N × [f64; 3]` points, `u64 M`,
//!   `M × {[i64; 3] triangle, [i32; 2] labels}` (32-byte records).
//! - **text** (`save_rec(..., binary_mode=False)`, the peers' default; their readers accept the
//!   extensions `.rec` and `.arec`): a line `N`; `N` lines `x y z` (Python `str(float)`, i.e.
//!   shortest round-trip decimal); a line `M`; `M` lines `i j k l1 l2`. The peers parse the
//!   numbers whitespace-separated (`numpy.fromfile(sep=...)`), so this reader does too.
//! - Both may be followed by the peers' optional metadata appendix: ASCII lines `# key = value`
//!   headed `# rec-appendix 1` (in the binary layout directly after the last record). Its
//!   `crop_faces = FIRST COUNT` line says that the last COUNT triangles (rows FIRST.., FIRST =
//!   M − COUNT) are **crop faces**, stored `(0, cell)`: they are read back as crop faces
//!   ([`MultiMaterialMesh::with_crop_faces`](crate::mesh::MultiMaterialMesh::with_crop_faces)),
//!   and the writers put a mesh's crop faces last (each block in its order) with that line, as
//!   dw3d 0.7.0 does. Other keys are ignored; anything after the last triangle that is not the
//!   appendix is an error (it means the counts are wrong).
//!
//! The peers tell binary from text by trying to decode the whole file as UTF-8. This reader
//! decides on the first 8 bytes ([`is_text_rec`]): a binary file starts with the little-endian
//! u64 `N`, whose high bytes are zero for any real mesh, while a text file's first bytes are
//! digits and whitespace. The label pair is stored as written: the peers do not sort it, and
//! [`MultiMaterialMesh::new`](crate::mesh::MultiMaterialMesh::new) normalises it, swapping the
//! winding where `l1 > l2`. Fields are not stored in `.rec`; writing a mesh that has some
//! drops them (the writers do not fail).
//!
//! **Axis order.** The three coordinate columns are read as `(x, y, z)` by default
//! ([`RecAxes::Xyz`]: the files this crate writes, foambryo's meshes such as the 6-cell benchmark
//! of the shared fixtures, a simulation with no image axes). dw3d writes its points in the label
//! mask's array order, `(z, y, x)` for a `(z, y, x)` stack ([`RecAxes::Zyx`]); reading or writing
//! in that order exchanges the first and third columns ([`swap_x_and_z`]).

use std::io::{Read, Write};

use super::bytes::{Cursor, Endian, Scalar};
use super::fields::{CROP_FACE, assemble, index_from_i64};
use super::{Field, IoError, MeshData};
use crate::core::Label;

const FORMAT: &str = ".rec";

/// The order of a `.rec` file's three coordinate columns (see the module documentation).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum RecAxes {
    /// `x y z`, the default: the columns are the mesh's coordinates as they are.
    #[default]
    Xyz,
    /// `z y x`, dw3d's order (the mask's array axes of a `(z, y, x)` stack).
    Zyx,
}

/// `data` with the first and third coordinate of every vertex exchanged and every triangle's
/// winding reversed (`[i, j, k] → [i, k, j]`): exchanging two axes is a reflection, so the
/// reversal keeps each normal pointing from the triangle's first label into its second and the
/// cell volumes positive. It converts between [`RecAxes::Xyz`] and [`RecAxes::Zyx`] either way
/// (applying it twice gives `data` back). Fields are kept as they are (`.rec` carries none).
pub fn swap_x_and_z(data: &MeshData) -> Result<MeshData, IoError> {
    let (vertices, triangles, materials) = data.mesh.clone().into_parts();
    let vertices = vertices.into_iter().map(|[x, y, z]| [z, y, x]).collect();
    let triangles = triangles.into_iter().map(|[i, j, k]| [i, k, j]).collect();
    let mesh = crate::mesh::MultiMaterialMesh::new(vertices, triangles, materials)?;
    Ok(MeshData { mesh, ..data.clone() })
}

/// True when the content is a text `.rec`: the first (up to) 8 bytes are ASCII digits, signs,
/// decimal points, exponents, whitespace or letters of `nan`/`inf`. See the module documentation.
pub fn is_text_rec(bytes: &[u8]) -> bool {
    !bytes.is_empty()
        && bytes.iter().take(8).all(|&b| b.is_ascii_digit() || b.is_ascii_whitespace() || matches!(b, b'+' | b'-' | b'.' | b'e' | b'E' | b'n' | b'a' | b'i' | b'f' | b'N' | b'A' | b'I' | b'F'))
}

/// Reads a `.rec` mesh, binary or text (told apart by [`is_text_rec`]).
pub fn read_rec(mut reader: impl Read) -> Result<MeshData, IoError> {
    let mut bytes = Vec::new();
    reader.read_to_end(&mut bytes)?;
    parse(&bytes)
}

/// Parses a `.rec` mesh held in memory, binary or text.
pub fn parse(bytes: &[u8]) -> Result<MeshData, IoError> {
    if bytes.is_empty() {
        return Err(IoError::malformed(FORMAT, "the file is empty"));
    }
    if is_text_rec(bytes) { parse_text(bytes) } else { parse_binary(bytes) }
}

/// Anything after the mesh must be the peers' `#` appendix (or whitespace). Returns the
/// [`CROP_FACE`] flags of its `crop_faces = FIRST COUNT` line, if any, for `m` triangles.
fn read_trailer(c: &Cursor, text: bool, m: usize) -> Result<Option<Field>, IoError> {
    let rest = c.rest();
    let first = rest.iter().position(|b| !b.is_ascii_whitespace() || !text);
    match first {
        None => Ok(None),
        Some(i) if rest[i] == b'#' => crop_range(&rest[i..], m).map_err(|message| c.error(message)),
        Some(i) => Err(c.error(format!(
            "{} unexpected bytes after the last triangle at offset {} (expected the end of the file or a `#` appendix): the vertex or triangle count is wrong",
            rest.len() - i,
            c.pos() + i
        ))),
    }
}

/// The crop-face flags of an appendix's `# crop_faces = FIRST COUNT` line (`None` without one);
/// FIRST + COUNT must be the triangle count `m`.
fn crop_range(appendix: &[u8], m: usize) -> Result<Option<Field>, String> {
    let text = String::from_utf8_lossy(appendix);
    let Some(value) = text
        .lines()
        .filter_map(|l| l.trim().strip_prefix('#'))
        .filter_map(|l| l.split_once('='))
        .find(|(key, _)| key.trim() == "crop_faces")
        .map(|(_, value)| value.trim().to_string())
    else {
        return Ok(None);
    };
    let numbers: Vec<usize> = value.split_whitespace().filter_map(|t| t.parse().ok()).collect();
    match numbers[..] {
        [first, count] if value.split_whitespace().count() == 2 && first.checked_add(count) == Some(m) => {
            let values = (0..m).map(|t| if t >= first { 1.0 } else { 0.0 }).collect();
            Ok(Some(Field::new(CROP_FACE, 1, values)))
        }
        _ => Err(format!(
            "appendix line `crop_faces = {value}`: expected two integers FIRST COUNT with FIRST + COUNT = {m} (the crop faces are the last COUNT triangles)"
        )),
    }
}

/// The triangles and pairs as a `.rec` stores them: crop faces as `(0, cell)` (normal into the
/// cell) after all other triangles, each block in mesh order, and the `(FIRST, COUNT)` of the
/// crop block when there is one.
fn rec_rows(data: &MeshData) -> (Vec<[u32; 3]>, Vec<[Label; 2]>, Option<(usize, usize)>) {
    if !data.mesh.has_crop_faces() {
        return (data.mesh.triangles().to_vec(), data.mesh.materials().to_vec(), None);
    }
    let (mesh, flags) = data.mesh.crop_faces_as_exterior();
    let order: Vec<usize> = (0..flags.len()).filter(|&t| !flags[t]).chain((0..flags.len()).filter(|&t| flags[t])).collect();
    let count = flags.iter().filter(|&&f| f).count();
    let triangles = order.iter().map(|&t| mesh.triangles()[t]).collect();
    let materials = order.iter().map(|&t| mesh.materials()[t]).collect();
    (triangles, materials, Some((flags.len() - count, count)))
}

/// The appendix this crate writes after a mesh with crop faces (`None` without).
fn appendix(crop: Option<(usize, usize)>) -> Option<String> {
    let (first, count) = crop?;
    Some(format!(
        "# rec-appendix 1\n# written_by = mechatlas {}\n# crop_faces = {first} {count}\n",
        env!("CARGO_PKG_VERSION")
    ))
}

fn parse_binary(bytes: &[u8]) -> Result<MeshData, IoError> {
    let mut c = Cursor::new(bytes, "binary .rec");
    let n = c.scalar_i64(Scalar::U64, Endian::Little, "the vertex count")? as u64;
    let n = c.check_count(n, 24, "vertex count")?;
    let mut vertices = Vec::with_capacity(n);
    for _ in 0..n {
        let b = c.take(24, "a vertex")?;
        let f = |k: usize| Scalar::F64.decode_f64(&b[8 * k..8 * k + 8], Endian::Little);
        vertices.push([f(0), f(1), f(2)]);
    }
    let m = c.scalar_i64(Scalar::U64, Endian::Little, "the triangle count (after the vertices)")? as u64;
    let m = c.check_count(m, 32, "triangle count")?;
    let mut triangles = Vec::with_capacity(m);
    let mut labels = Vec::with_capacity(m);
    for t in 0..m {
        let b = c.take(32, "a triangle")?;
        let i = |k: usize| Scalar::I64.decode_i64(&b[8 * k..8 * k + 8], Endian::Little);
        let l = |k: usize| Scalar::I32.decode_i64(&b[24 + 4 * k..28 + 4 * k], Endian::Little);
        let mut tri = [0u32; 3];
        for k in 0..3 {
            tri[k] = index_from_i64(i(k), t, n, "binary .rec")?;
        }
        triangles.push(tri);
        labels.push([label(l(0), t)?, label(l(1), t)?]);
    }
    let crop = read_trailer(&c, false, m)?;
    assemble(vertices, triangles, labels, Vec::new(), crop.into_iter().collect(), Vec::new(), "binary .rec")
}

fn label(v: i64, t: usize) -> Result<Label, IoError> {
    Label::try_from(v).map_err(|_| {
        IoError::malformed(FORMAT, format!("triangle {t} has label {v}; labels must be integers in 0..=4294967295"))
    })
}

fn parse_text(bytes: &[u8]) -> Result<MeshData, IoError> {
    let mut c = Cursor::new(bytes, "text .rec");
    let n = c.int_token("the vertex count")?;
    // "x y z" and a separator take at least 6 bytes (the triangle count follows)
    let n = c.check_count(u64::try_from(n).unwrap_or(u64::MAX), 6, "vertex count")?;
    let mut vertices = Vec::with_capacity(n);
    for _ in 0..n {
        let what = "a vertex coordinate";
        vertices.push([c.parse_token::<f64>(what)?, c.parse_token::<f64>(what)?, c.parse_token::<f64>(what)?]);
    }
    let m = c.int_token("the triangle count (after the vertices)")?;
    // "i j k a b" takes at least 9 bytes (the last line may lack its newline)
    let m = c.check_count(u64::try_from(m).unwrap_or(u64::MAX), 9, "triangle count")?;
    let mut triangles = Vec::with_capacity(m);
    let mut labels = Vec::with_capacity(m);
    for t in 0..m {
        let what = "a vertex index of a triangle";
        let mut tri = [0u32; 3];
        for k in &mut tri {
            *k = index_from_i64(c.int_token(what)?, t, n, "text .rec")?;
        }
        triangles.push(tri);
        let what = "a triangle label";
        labels.push([label(c.int_token(what)?, t)?, label(c.int_token(what)?, t)?]);
    }
    let crop = read_trailer(&c, true, m)?;
    assemble(vertices, triangles, labels, Vec::new(), crop.into_iter().collect(), Vec::new(), "text .rec")
}

/// Writes the binary `.rec` layout (fields are not stored; crop faces last, with the appendix
/// line `crop_faces = FIRST COUNT`).
pub fn write_rec_binary(mut w: impl Write, data: &MeshData) -> Result<(), IoError> {
    let mesh = &data.mesh;
    let (triangles, materials, crop) = rec_rows(data);
    let mut buf = Vec::with_capacity(16 + 24 * mesh.num_vertices() + 32 * mesh.num_triangles());
    buf.extend_from_slice(&(mesh.num_vertices() as u64).to_le_bytes());
    for p in mesh.vertices() {
        for x in p {
            buf.extend_from_slice(&x.to_le_bytes());
        }
    }
    buf.extend_from_slice(&(mesh.num_triangles() as u64).to_le_bytes());
    for (t, m) in triangles.iter().zip(&materials) {
        for &i in t {
            buf.extend_from_slice(&(i as i64).to_le_bytes());
        }
        for &l in m {
            let l = i32::try_from(l).map_err(|_| IoError::unsupported(FORMAT, format!("label {l} does not fit the format's i32 labels")))?;
            buf.extend_from_slice(&l.to_le_bytes());
        }
    }
    if let Some(a) = appendix(crop) {
        buf.extend_from_slice(a.as_bytes());
    }
    w.write_all(&buf)?;
    Ok(())
}

/// Writes the text `.rec` layout (fields are not stored; crop faces last, with the appendix
/// line `crop_faces = FIRST COUNT`). Coordinates are printed as the shortest decimal that reads
/// back to the same f64, so the round trip is exact.
pub fn write_rec_text(mut w: impl Write, data: &MeshData) -> Result<(), IoError> {
    let mesh = &data.mesh;
    let (triangles, materials, crop) = rec_rows(data);
    let mut s = String::with_capacity(64 * mesh.num_vertices() + 32 * mesh.num_triangles() + 32);
    use std::fmt::Write as _;
    let _ = writeln!(s, "{}", mesh.num_vertices());
    for p in mesh.vertices() {
        // `{:?}` is Rust's shortest round-trip form, with an exponent for very large/small
        // magnitudes (`1e-7`), which Python and numpy parse.
        let _ = writeln!(s, "{:?} {:?} {:?}", p[0], p[1], p[2]);
    }
    let _ = writeln!(s, "{}", mesh.num_triangles());
    for (t, m) in triangles.iter().zip(&materials) {
        let _ = writeln!(s, "{} {} {} {} {}", t[0], t[1], t[2], m[0], m[1]);
    }
    if let Some(a) = appendix(crop) {
        s.push_str(&a);
    }
    w.write_all(s.as_bytes())?;
    Ok(())
}
