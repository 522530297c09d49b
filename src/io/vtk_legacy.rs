//! VTK legacy `.vtk` files (the "simple legacy format" of the VTK file-format document).
//!
//! **Writing**: `# vtk DataFile Version 4.2`, `BINARY` (big-endian, as the legacy format
//! requires), `DATASET POLYDATA` with `POINTS n double`, `POLYGONS m 4m` (old cell layout, read
//! by every VTK version including VTK 9), then `CELL_DATA m` holding `SCALARS label_a int` and
//! `SCALARS label_b int` (`unsigned_int` if a label exceeds 2^31 − 1), then each triangle field:
//! 1 component as `SCALARS`, 3 as `VECTORS`, and all other component counts together in one
//! `FIELD FieldData k` block at the end, each of its [`FieldType`] (`double`, `int` or
//! `unsigned_char`); `POINT_DATA n` likewise for point fields. The metadata records follow the
//! fixed text of the title line as `; key=value` items; the line must stay within the format's
//! 256 bytes (else an error suggests `.vtp`). Binary data is exact, so the round trip is bit-identical. Array names are encoded
//! as VTK does: bytes outside printable ASCII, spaces and `%` become `%XX`. Because of the
//! `FIELD` block, fields of other component counts come back after the 1- and 3-component ones.
//!
//! **Reading**: `POLYDATA` (only `POLYGONS`; non-empty `VERTICES`, `LINES` or `TRIANGLE_STRIPS`
//! are refused) and `UNSTRUCTURED_GRID` whose cells are all triangles (`CELL_TYPES` 5); `ASCII`
//! or `BINARY`; both the old cell layout (`n size` then `3 i j k` records) and the 5.1 layout
//! (`OFFSETS` and `CONNECTIVITY` blocks, e.g. `vtktypeint64`, as meshio writes); every legacy
//! scalar type; attributes `SCALARS`, `VECTORS`, `NORMALS`, `TENSORS`, `TEXTURE_COORDINATES`,
//! `COLOR_SCALARS`, `LOOKUP_TABLE` (skipped), `FIELD` arrays and `METADATA` blocks (skipped).
//! Labels come from the cell arrays named `label_a`/`label_b`, `label1`/`label2` (meshio) or one
//! 2-component array (in that order of preference); all other cell and point arrays become
//! fields. The `key=value` items of the title line (separated by `;`) are read as metadata
//! records, and arrays keep the [`FieldType`] that holds their type.

use std::io::{Read, Write};

use super::bytes::{Cursor, Endian, Scalar, truncate};
use super::fields::{LABEL_A, LABEL_B, assemble, check_fields, check_metadata, index_from_i64, labels_fit_i32, parse_metadata_items, split_labels};
use super::{Field, FieldType, IoError, MeshData};

const FORMAT: &str = "VTK legacy";

/// Reads a legacy `.vtk` mesh from a stream (see the module documentation for what is accepted).
pub fn read_vtk_legacy(mut reader: impl Read) -> Result<MeshData, IoError> {
    let mut bytes = Vec::new();
    reader.read_to_end(&mut bytes)?;
    parse(&bytes)
}

fn scalar_type(name: &str) -> Result<Scalar, IoError> {
    Ok(match name.to_ascii_lowercase().as_str() {
        "unsigned_char" => Scalar::U8,
        "char" => Scalar::I8,
        "unsigned_short" => Scalar::U16,
        "short" => Scalar::I16,
        "unsigned_int" => Scalar::U32,
        "int" => Scalar::I32,
        "unsigned_long" | "vtktypeuint64" => Scalar::U64,
        "long" | "vtktypeint64" | "vtkidtype" => Scalar::I64,
        "float" => Scalar::F32,
        "double" => Scalar::F64,
        other => {
            return Err(IoError::unsupported(
                FORMAT,
                format!("data type `{}` (accepted: unsigned_char, char, (unsigned_)short, (unsigned_)int, (unsigned_)long, vtktype(u)int64, float, double)", truncate(other)),
            ));
        }
    })
}

/// Decodes VTK's `%XX` escapes in array names.
fn decode_name(name: &str) -> String {
    let b = name.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        if b[i] == b'%' && i + 2 < b.len() {
            let hex = |c: u8| (c as char).to_digit(16);
            if let (Some(h), Some(l)) = (hex(b[i + 1]), hex(b[i + 2])) {
                out.push((h * 16 + l) as u8);
                i += 3;
                continue;
            }
        }
        out.push(b[i]);
        i += 1;
    }
    String::from_utf8_lossy(&out).into_owned()
}

fn encode_name(name: &str) -> String {
    let mut s = String::with_capacity(name.len());
    for &b in name.as_bytes() {
        if b <= b' ' || b >= 127 || b == b'%' {
            s.push_str(&format!("%{b:02X}"));
        } else {
            s.push(b as char);
        }
    }
    s
}

struct Reader<'a> {
    c: Cursor<'a>,
    binary: bool,
}

impl<'a> Reader<'a> {
    /// The header line after a keyword, split into words.
    fn args(&mut self, keyword: &str, count: usize) -> Result<Vec<&'a str>, IoError> {
        let line = self.c.line()?;
        let words: Vec<&str> = line.split_whitespace().collect();
        if words.len() < count {
            return Err(self.c.error(format!("`{keyword}` needs {count} arguments on its line, found `{}`", truncate(line))));
        }
        Ok(words)
    }

    fn count(&self, word: &str, what: &str) -> Result<u64, IoError> {
        word.parse::<u64>().map_err(|_| self.c.error(format!("expected {what} (a non-negative integer), found `{}`", truncate(word))))
    }

    /// `n` values of type `ty` as f64 (binary: big-endian).
    fn values(&mut self, ty: Scalar, n: u64, what: &str) -> Result<Vec<f64>, IoError> {
        if self.binary {
            let n = self.c.check_count(n, ty.size(), what)?;
            let bytes = self.c.take(n * ty.size(), what)?;
            Ok(bytes.chunks_exact(ty.size()).map(|b| ty.decode_f64(b, Endian::Big)).collect())
        } else {
            let n = self.c.check_count(n, 1, what)?;
            let mut v = Vec::with_capacity(n);
            for _ in 0..n {
                v.push(if ty.is_float() { self.c.parse_token::<f64>(what)? } else { self.c.int_token(what)? as f64 });
            }
            Ok(v)
        }
    }

    /// `n` integers of type `ty` (connectivity and offsets).
    fn ints(&mut self, ty: Scalar, n: u64, what: &str) -> Result<Vec<i64>, IoError> {
        if self.binary {
            let n = self.c.check_count(n, ty.size(), what)?;
            let bytes = self.c.take(n * ty.size(), what)?;
            Ok(bytes.chunks_exact(ty.size()).map(|b| ty.decode_i64(b, Endian::Big)).collect())
        } else {
            let n = self.c.check_count(n, 1, what)?;
            let mut v = Vec::with_capacity(n);
            for _ in 0..n {
                v.push(self.c.int_token(what)?);
            }
            Ok(v)
        }
    }

    /// A cell block after `POLYGONS`/`CELLS`/`VERTICES`/…: returns each cell's vertex list
    /// length check as triangles, or the first non-triangle cell.
    fn cells(&mut self, keyword: &str) -> Result<Result<Vec<[i64; 3]>, (usize, i64)>, IoError> {
        let args = self.args(keyword, 2)?;
        let n = self.count(args[0], "a cell count")?;
        let size = self.count(args[1], "a cell list size")?;
        if self.c.peek_token().is_some_and(|t| t.eq_ignore_ascii_case("OFFSETS")) {
            // 5.1 layout: n = number of offsets = cells + 1
            self.c.token()?;
            let ty = scalar_type(self.args("OFFSETS", 1)?[0])?;
            let offsets = self.ints(ty, n, "cell offsets")?;
            match self.c.token()? {
                Some(t) if t.eq_ignore_ascii_case("CONNECTIVITY") => {}
                other => {
                    return Err(self.c.error(format!("expected `CONNECTIVITY` after `OFFSETS`, found `{}`", truncate(other.unwrap_or("end of file")))));
                }
            }
            let ty = scalar_type(self.args("CONNECTIVITY", 1)?[0])?;
            let conn = self.ints(ty, size, "cell connectivity")?;
            if offsets.is_empty() {
                return Ok(Ok(Vec::new()));
            }
            if offsets[0] != 0 || *offsets.last().unwrap_or(&0) != conn.len() as i64 {
                return Err(self.c.error(format!(
                    "cell offsets must start at 0 and end at the connectivity size {}; found {} … {}",
                    conn.len(),
                    offsets[0],
                    offsets[offsets.len() - 1]
                )));
            }
            let mut tris = Vec::with_capacity(offsets.len() - 1);
            for (k, w) in offsets.windows(2).enumerate() {
                if w[1].wrapping_sub(w[0]) != 3 {
                    return Ok(Err((k, w[1].wrapping_sub(w[0]))));
                }
                let s = w[0] as usize;
                tris.push([conn[s], conn[s + 1], conn[s + 2]]);
            }
            Ok(Ok(tris))
        } else {
            let list = self.ints(Scalar::I32, size, "cell list")?;
            let n = self.c.check_count(n, 0, "cell count")?;
            let mut tris = Vec::with_capacity(n.min(list.len() / 4));
            let mut i = 0usize;
            for k in 0..n {
                let Some(&cnt) = list.get(i) else {
                    return Err(self.c.error(format!("cell list ends before cell {k} of {n} (its size {size} is too small)")));
                };
                if cnt != 3 {
                    return Ok(Err((k, cnt)));
                }
                let Some(t) = list.get(i + 1..i + 4) else {
                    return Err(self.c.error(format!("cell list ends inside cell {k} of {n}")));
                };
                tris.push([t[0], t[1], t[2]]);
                i += 4;
            }
            if i != list.len() {
                return Err(self.c.error(format!("cell list size {size} does not match the {n} cells it holds ({i} values)")));
            }
            Ok(Ok(tris))
        }
    }

    /// Skips a `METADATA` block: lines up to the first empty one.
    fn skip_metadata(&mut self) -> Result<(), IoError> {
        self.c.line()?;
        while self.c.remaining() > 0 {
            if self.c.line()?.trim().is_empty() {
                break;
            }
        }
        Ok(())
    }

    /// The arrays of a `FIELD name k` block, `elements` tuples each if known.
    fn field_block(&mut self, elements: Option<u64>) -> Result<Vec<Field>, IoError> {
        let args = self.args("FIELD", 2)?;
        let k = self.count(args[1], "the number of FIELD arrays")?;
        let k = self.c.check_count(k, 4, "FIELD array count")?;
        let mut out = Vec::new();
        for _ in 0..k {
            let name = self.c.expect_token("a FIELD array name")?;
            if name == "NULL_ARRAY" {
                self.c.line()?;
                continue;
            }
            let a = self.args("a FIELD array", 3)?;
            let comps = self.count(a[0], "a number of components")?;
            let tuples = self.count(a[1], "a number of tuples")?;
            let ty = scalar_type(a[2])?;
            if let Some(n) = elements
                && n != tuples
            {
                return Err(self.c.error(format!("FIELD array `{name}` has {tuples} tuples, but the section has {n} elements")));
            }
            if comps == 0 {
                return Err(self.c.error(format!("FIELD array `{name}` has 0 components")));
            }
            let total = comps.checked_mul(tuples).ok_or_else(|| self.c.error("FIELD array size overflows"))?;
            let values = self.values(ty, total, &format!("FIELD array `{name}`"))?;
            out.push(Field { name: decode_name(name), components: comps as usize, values, value_type: FieldType::of_scalar(ty) });
            if self.c.peek_token().is_some_and(|t| t.eq_ignore_ascii_case("METADATA")) {
                self.c.token()?;
                self.skip_metadata()?;
            }
        }
        Ok(out)
    }
}

#[derive(Clone, Copy, PartialEq)]
enum Section {
    None,
    Cell(u64),
    Point(u64),
}

/// Parses a legacy `.vtk` mesh held in memory.
pub fn parse(bytes: &[u8]) -> Result<MeshData, IoError> {
    let mut c = Cursor::new(bytes, FORMAT);
    let first = c.line()?;
    if !first.trim_start().starts_with("# vtk DataFile") {
        return Err(c.error(format!("the first line must be `# vtk DataFile Version x.y`, found `{}`", truncate(first))));
    }
    let metadata = parse_metadata_items(c.line()?);
    let mode = c.line()?.trim().to_ascii_uppercase();
    let binary = match mode.as_str() {
        "ASCII" => false,
        "BINARY" => true,
        _ => return Err(c.error(format!("the third line must be ASCII or BINARY, found `{}`", truncate(&mode)))),
    };
    let mut r = Reader { c, binary };
    match r.c.token()? {
        Some(t) if t.eq_ignore_ascii_case("DATASET") => {}
        other => return Err(r.c.error(format!("expected `DATASET`, found `{}`", truncate(other.unwrap_or("end of file"))))),
    }
    let dataset = r.args("DATASET", 1)?[0].to_ascii_uppercase();
    let unstructured = match dataset.as_str() {
        "POLYDATA" => false,
        "UNSTRUCTURED_GRID" => true,
        other => {
            return Err(IoError::unsupported(FORMAT, format!("dataset `{}` (accepted: POLYDATA, UNSTRUCTURED_GRID of triangles)", truncate(other))));
        }
    };

    let mut points: Option<Vec<[f64; 3]>> = None;
    let mut triangles: Option<Vec<[i64; 3]>> = None;
    let mut cell_types: Option<Vec<i64>> = None;
    let mut cell_arrays = Vec::new();
    let mut point_arrays = Vec::new();
    let mut section = Section::None;

    while let Some(tok) = r.c.token()? {
        let kw = tok.to_ascii_uppercase();
        let elements = match section {
            Section::Cell(n) | Section::Point(n) => Some(n),
            Section::None => None,
        };
        let mut attribute = |r: &mut Reader, name: &str, comps: u64, values: Vec<f64>, ty: Scalar| -> Result<(), IoError> {
            let field = Field { name: decode_name(name), components: comps as usize, values, value_type: FieldType::of_scalar(ty) };
            match section {
                Section::Cell(_) => cell_arrays.push(field),
                Section::Point(_) => point_arrays.push(field),
                Section::None => return Err(r.c.error(format!("attribute `{kw}` outside CELL_DATA/POINT_DATA"))),
            }
            Ok(())
        };
        let need = |r: &Reader, comps: u64| -> Result<u64, IoError> {
            let n = elements.ok_or_else(|| r.c.error(format!("attribute `{kw}` before CELL_DATA/POINT_DATA")))?;
            n.checked_mul(comps).ok_or_else(|| r.c.error("attribute size overflows"))
        };
        match kw.as_str() {
            "POINTS" => {
                let a = r.args("POINTS", 2)?;
                let n = r.count(a[0], "a point count")?;
                let ty = scalar_type(a[1])?;
                let flat = r.values(ty, n.saturating_mul(3), "point coordinates")?;
                points = Some(flat.chunks_exact(3).map(|p| [p[0], p[1], p[2]]).collect());
            }
            "POLYGONS" | "CELLS" => {
                if triangles.is_some() {
                    return Err(IoError::unsupported(FORMAT, "more than one POLYGONS/CELLS block"));
                }
                match r.cells(&kw)? {
                    Ok(t) => triangles = Some(t),
                    Err((k, n)) => {
                        return Err(IoError::unsupported(FORMAT, format!("cell {k} has {n} vertices; only triangle meshes are accepted")));
                    }
                }
            }
            "VERTICES" | "LINES" | "TRIANGLE_STRIPS" => {
                let count = match r.cells(&kw)? {
                    Ok(t) => t.len(),
                    Err((k, _)) => k + 1,
                };
                if count > 0 {
                    return Err(IoError::unsupported(FORMAT, format!("{kw} cells; only POLYGONS that are triangles are accepted")));
                }
            }
            "CELL_TYPES" => {
                let a = r.args("CELL_TYPES", 1)?;
                let n = r.count(a[0], "a cell type count")?;
                cell_types = Some(r.ints(Scalar::I32, n, "cell types")?);
            }
            "CELL_DATA" => {
                let a = r.args("CELL_DATA", 1)?;
                section = Section::Cell(r.count(a[0], "a cell data count")?);
            }
            "POINT_DATA" => {
                let a = r.args("POINT_DATA", 1)?;
                section = Section::Point(r.count(a[0], "a point data count")?);
            }
            "SCALARS" => {
                let a = r.args("SCALARS", 2)?;
                let (name, ty) = (a[0], scalar_type(a[1])?);
                let comps = match a.get(2) {
                    Some(w) => r.count(w, "a number of components")?,
                    None => 1,
                };
                if comps == 0 {
                    return Err(r.c.error(format!("SCALARS `{name}` has 0 components")));
                }
                if r.c.peek_token().is_some_and(|t| t.eq_ignore_ascii_case("LOOKUP_TABLE")) {
                    r.c.token()?;
                    r.c.line()?;
                }
                let n = need(&r, comps)?;
                let v = r.values(ty, n, &format!("SCALARS `{name}`"))?;
                attribute(&mut r, name, comps, v, ty)?;
            }
            "VECTORS" | "NORMALS" | "TENSORS" | "TENSORS6" => {
                let a = r.args(&kw, 2)?;
                let (name, ty) = (a[0], scalar_type(a[1])?);
                let comps = match kw.as_str() {
                    "TENSORS" => 9,
                    "TENSORS6" => 6,
                    _ => 3,
                };
                let n = need(&r, comps)?;
                let v = r.values(ty, n, &format!("{kw} `{name}`"))?;
                attribute(&mut r, name, comps, v, ty)?;
            }
            "TEXTURE_COORDINATES" => {
                let a = r.args(&kw, 3)?;
                let comps = r.count(a[1], "a texture dimension")?.max(1);
                let ty = scalar_type(a[2])?;
                let n = need(&r, comps)?;
                let v = r.values(ty, n, "TEXTURE_COORDINATES")?;
                attribute(&mut r, a[0], comps, v, ty)?;
            }
            "COLOR_SCALARS" => {
                let a = r.args(&kw, 2)?;
                let comps = r.count(a[1], "a number of colour components")?.max(1);
                let ty = if r.binary { Scalar::U8 } else { Scalar::F32 };
                let n = need(&r, comps)?;
                let v = r.values(ty, n, "COLOR_SCALARS")?;
                // colours are fractions in [0, 1] whatever their storage
                attribute(&mut r, a[0], comps, v, Scalar::F64)?;
            }
            "LOOKUP_TABLE" => {
                let a = r.args(&kw, 2)?;
                let size = r.count(a[1], "a lookup table size")?;
                let ty = if r.binary { Scalar::U8 } else { Scalar::F32 };
                r.values(ty, size.saturating_mul(4), "LOOKUP_TABLE")?;
            }
            "FIELD" => {
                let arrays = r.field_block(elements)?;
                match section {
                    Section::Cell(_) => cell_arrays.extend(arrays),
                    Section::Point(_) => point_arrays.extend(arrays),
                    Section::None => {} // dataset-level field data (e.g. TIME): not mesh data
                }
            }
            "METADATA" => r.skip_metadata()?,
            "DATASET" => return Err(IoError::unsupported(FORMAT, "more than one DATASET")),
            other => {
                return Err(IoError::unsupported(FORMAT, format!("keyword `{}`", truncate(other))));
            }
        }
    }

    let vertices = points.ok_or_else(|| IoError::malformed(FORMAT, "no POINTS section"))?;
    let raw = triangles.unwrap_or_default();
    if unstructured {
        let types = cell_types.ok_or_else(|| IoError::malformed(FORMAT, "UNSTRUCTURED_GRID without CELL_TYPES"))?;
        if types.len() != raw.len() {
            return Err(IoError::malformed(FORMAT, format!("{} cell types for {} cells", types.len(), raw.len())));
        }
        if let Some((k, t)) = types.iter().enumerate().find(|(_, t)| **t != 5) {
            return Err(IoError::unsupported(FORMAT, format!("cell {k} has VTK cell type {t}; only triangles (type 5) are accepted")));
        }
    }
    let nt = raw.len();
    for (arrays, n, what) in [(&cell_arrays, nt, "cell"), (&point_arrays, vertices.len(), "point")] {
        if let Some(f) = arrays.iter().find(|f| Some(f.values.len()) != n.checked_mul(f.components)) {
            return Err(IoError::malformed(
                FORMAT,
                format!("{what} array `{}` has {} tuples, but the mesh has {n} {what}s", f.name, f.values.len() / f.components),
            ));
        }
    }
    let mut tris = Vec::with_capacity(nt);
    for (t, tri) in raw.iter().enumerate() {
        tris.push([
            index_from_i64(tri[0], t, vertices.len(), FORMAT)?,
            index_from_i64(tri[1], t, vertices.len(), FORMAT)?,
            index_from_i64(tri[2], t, vertices.len(), FORMAT)?,
        ]);
    }
    let (labels, triangle_fields) = split_labels(cell_arrays, nt, FORMAT)?;
    assemble(vertices, tris, labels, point_arrays, triangle_fields, metadata, FORMAT)
}

fn put_f64s(out: &mut Vec<u8>, values: &[f64]) {
    for v in values {
        out.extend_from_slice(&v.to_be_bytes());
    }
    out.push(b'\n');
}

/// The legacy type name of a field's storage, and its values in big-endian binary.
fn typed_values(f: &Field) -> (&'static str, Vec<u8>) {
    match f.value_type {
        FieldType::Float64 => {
            let mut out = Vec::with_capacity(8 * f.values.len() + 1);
            put_f64s(&mut out, &f.values);
            ("double", out)
        }
        FieldType::Int32 => ("int", f.values.iter().flat_map(|&v| (v as i32).to_be_bytes()).chain([b'\n']).collect()),
        FieldType::UInt8 => ("unsigned_char", f.values.iter().map(|&v| v as u8).chain([b'\n']).collect()),
    }
}

fn put_attributes(out: &mut Vec<u8>, fields: &[Field]) {
    let mut rest = Vec::new();
    for f in fields {
        let name = encode_name(&f.name);
        let (ty, values) = typed_values(f);
        match f.components {
            1 => out.extend_from_slice(format!("SCALARS {name} {ty} 1\nLOOKUP_TABLE default\n").as_bytes()),
            3 => out.extend_from_slice(format!("VECTORS {name} {ty}\n").as_bytes()),
            _ => {
                rest.push(f);
                continue;
            }
        }
        out.extend_from_slice(&values);
    }
    if !rest.is_empty() {
        out.extend_from_slice(format!("FIELD FieldData {}\n", rest.len()).as_bytes());
        for f in rest {
            let tuples = f.values.len() / f.components;
            let (ty, values) = typed_values(f);
            out.extend_from_slice(format!("{} {} {tuples} {ty}\n", encode_name(&f.name), f.components).as_bytes());
            out.extend_from_slice(&values);
        }
    }
}

/// The fixed text of the title line this writer puts before the metadata items.
const TITLE: &str = "mechatlas multimaterial mesh (normal from label_a into label_b)";

/// The title line's longest content: VTK's reader takes 256 bytes, the newline included.
const MAX_TITLE: usize = 255;

/// Writes a legacy `.vtk` POLYDATA file, BINARY (see the module documentation for the layout).
pub fn write_vtk_legacy(mut w: impl Write, data: &MeshData) -> Result<(), IoError> {
    // Crop faces are stored as (0, cell) triangles flagged by the `crop_face` field.
    let data = &*super::fields::file_form(data)?;
    let mesh = &data.mesh;
    let (nv, nt) = (mesh.num_vertices(), mesh.num_triangles());
    check_fields(&data.point_fields, nv, "point")?;
    check_fields(&data.triangle_fields, nt, "triangle")?;
    check_metadata(&data.metadata)?;
    let mut title = TITLE.to_string();
    for (key, value) in &data.metadata {
        title.push_str(&format!("; {key}={value}"));
    }
    if title.len() > MAX_TITLE {
        let key = data.metadata.last().map(|(k, _)| k.clone()).unwrap_or_default();
        return Err(IoError::InvalidMetadata {
            key,
            message: format!("the records make a title line of {} bytes; the VTK legacy format holds {MAX_TITLE} (write .vtp, which has no limit)", title.len()),
        });
    }
    if nv > i32::MAX as usize {
        return Err(IoError::unsupported(FORMAT, format!("{nv} vertices exceed the legacy format's int indices")));
    }
    let mut out = Vec::with_capacity(64 + 24 * nv + 24 * nt);
    out.extend_from_slice(format!("# vtk DataFile Version 4.2\n{title}\nBINARY\nDATASET POLYDATA\n").as_bytes());
    out.extend_from_slice(format!("POINTS {nv} double\n").as_bytes());
    let flat: Vec<f64> = mesh.vertices().iter().flatten().copied().collect();
    put_f64s(&mut out, &flat);
    out.extend_from_slice(format!("POLYGONS {nt} {}\n", 4 * nt).as_bytes());
    for t in mesh.triangles() {
        for v in [3, t[0] as i32, t[1] as i32, t[2] as i32] {
            out.extend_from_slice(&v.to_be_bytes());
        }
    }
    out.push(b'\n');
    if nt > 0 {
        out.extend_from_slice(format!("CELL_DATA {nt}\n").as_bytes());
        let ty = if labels_fit_i32(mesh.materials()) { "int" } else { "unsigned_int" };
        for (k, name) in [LABEL_A, LABEL_B].iter().enumerate() {
            out.extend_from_slice(format!("SCALARS {name} {ty} 1\nLOOKUP_TABLE default\n").as_bytes());
            for m in mesh.materials() {
                out.extend_from_slice(&m[k].to_be_bytes());
            }
            out.push(b'\n');
        }
        put_attributes(&mut out, &data.triangle_fields);
    }
    if !data.point_fields.is_empty() {
        out.extend_from_slice(format!("POINT_DATA {nv}\n").as_bytes());
        put_attributes(&mut out, &data.point_fields);
    }
    w.write_all(&out)?;
    Ok(())
}
