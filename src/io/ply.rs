//! Stanford PLY files.
//!
//! **Writing**: `format binary_little_endian 1.0`; `element vertex N` with `double x, y, z`
//! and one `double` property per point-field component; `element face M` with
//! `list uchar int vertex_indices` (`uint` indices beyond 2^31 − 1 vertices), `int label_a`,
//! `int label_b` (`uint` for labels beyond 2^31 − 1) and one property per triangle-field
//! component, typed by the field's [`FieldType`] (`double`, `int`, `uchar`). Each metadata
//! record is a header line `comment mechatlas key=value`. A field with one component is the property of its name; a field
//! with `k ≥ 2` components is the properties `name_0 … name_{k−1}`, which the reader groups
//! back (any run of properties `p_0, p_1, …` is one field `p`). Field names must not contain
//! whitespace. The round trip is exact.
//!
//! **Reading**: `ascii`, `binary_little_endian`, `binary_big_endian`; every PLY scalar type
//! (either spelling: `uchar`/`uint8`, …); vertex coordinates of any type; the face list
//! `vertex_indices` (or `vertex_index`) with any integer count and index type; labels
//! `label_a`/`label_b` or `label1`/`label2`; other scalar vertex and face properties become
//! fields; list properties other than the face indices and elements other than `vertex` and
//! `face` are skipped. Every face must be a triangle. A field keeps the [`FieldType`] of its
//! properties' type when they all share it (else `Float64`); `comment mechatlas key=value` lines
//! are metadata records.

use std::io::{Read, Write};

use super::bytes::{Cursor, Endian, Scalar, truncate};
use super::fields::{LABEL_A, LABEL_B, MESHIO_LABELS, assemble, check_fields, check_metadata, check_token_names, index_from_i64, label_from_f64, labels_fit_i32, parse_metadata_items};
use super::{Field, FieldType, IoError, MeshData};

/// The word after `comment` that marks a metadata line.
const METADATA_COMMENT: &str = "mechatlas";

const FORMAT: &str = "PLY";

/// Reads a PLY mesh from a stream (see the module documentation).
pub fn read_ply(mut reader: impl Read) -> Result<MeshData, IoError> {
    let mut bytes = Vec::new();
    reader.read_to_end(&mut bytes)?;
    parse(&bytes)
}

fn scalar_type(name: &str) -> Result<Scalar, IoError> {
    Ok(match name {
        "char" | "int8" => Scalar::I8,
        "uchar" | "uint8" => Scalar::U8,
        "short" | "int16" => Scalar::I16,
        "ushort" | "uint16" => Scalar::U16,
        "int" | "int32" => Scalar::I32,
        "uint" | "uint32" => Scalar::U32,
        "float" | "float32" => Scalar::F32,
        "double" | "float64" => Scalar::F64,
        other => {
            return Err(IoError::malformed(FORMAT, format!("unknown property type `{}` (accepted: char, uchar, short, ushort, int, uint, float, double and their int8…float64 spellings)", truncate(other))));
        }
    })
}

#[derive(Debug)]
enum Property {
    Scalar { name: String, ty: Scalar },
    List { name: String, count: Scalar, item: Scalar },
}

impl Property {
    fn name(&self) -> &str {
        match self {
            Property::Scalar { name, .. } | Property::List { name, .. } => name,
        }
    }
    /// The value type of a scalar property (a list's items for a list).
    fn scalar_type(&self) -> Scalar {
        match self {
            Property::Scalar { ty, .. } => *ty,
            Property::List { item, .. } => *item,
        }
    }
    /// The fewest bytes one instance takes (binary: a list may be empty; ascii: a token of at
    /// least one character — the separators are not counted, so the last value of a file
    /// without a final newline still fits).
    fn min_bytes(&self, ascii: bool) -> usize {
        match (self, ascii) {
            (_, true) => 1,
            (Property::Scalar { ty, .. }, false) => ty.size(),
            (Property::List { count, .. }, false) => count.size(),
        }
    }
}

#[derive(Debug)]
struct ElementDef {
    name: String,
    count: u64,
    props: Vec<Property>,
}

enum Encoding {
    Ascii,
    Binary(Endian),
}

struct Body<'a> {
    c: Cursor<'a>,
    enc: Encoding,
}

impl Body<'_> {
    fn f64(&mut self, ty: Scalar, what: &str) -> Result<f64, IoError> {
        match self.enc {
            Encoding::Binary(e) => self.c.scalar_f64(ty, e, what),
            Encoding::Ascii => {
                if ty.is_float() {
                    self.c.parse_token::<f64>(what)
                } else {
                    Ok(self.c.int_token(what)? as f64)
                }
            }
        }
    }
    fn i64(&mut self, ty: Scalar, what: &str) -> Result<i64, IoError> {
        match self.enc {
            Encoding::Binary(e) => self.c.scalar_i64(ty, e, what),
            Encoding::Ascii => self.c.int_token(what),
        }
    }
    /// Skips one instance of a property.
    fn skip(&mut self, p: &Property) -> Result<(), IoError> {
        match p {
            Property::Scalar { ty, .. } => {
                self.f64(*ty, "a property value")?;
            }
            Property::List { count, item, name } => {
                let n = self.i64(*count, "a list count")?;
                let n = u64::try_from(n).map_err(|_| self.c.error(format!("list `{name}` has negative count {n}")))?;
                match self.enc {
                    Encoding::Binary(_) => {
                        let n = self.c.check_count(n, item.size(), "list items")?;
                        self.c.take(n * item.size(), "list items")?;
                    }
                    Encoding::Ascii => {
                        for _ in 0..n {
                            self.c.expect_token("a list item")?;
                        }
                    }
                }
            }
        }
        Ok(())
    }
}

/// Groups property names into fields: `p` alone, or a run `p_0, p_1, …, p_{k-1}` (k ≥ 2).
fn group_fields(names: &[String]) -> Vec<(String, usize, usize)> {
    let mut out = Vec::new(); // (name, first column, components)
    let mut i = 0;
    while i < names.len() {
        if let Some(base) = names[i].strip_suffix("_0") {
            let mut k = 1;
            while i + k < names.len() && names[i + k] == format!("{base}_{k}") {
                k += 1;
            }
            if k >= 2 {
                out.push((base.to_string(), i, k));
                i += k;
                continue;
            }
        }
        out.push((names[i].clone(), i, 1));
        i += 1;
    }
    out
}

/// Parses a PLY mesh held in memory.
pub fn parse(bytes: &[u8]) -> Result<MeshData, IoError> {
    let mut c = Cursor::new(bytes, FORMAT);
    if c.line()?.trim() != "ply" {
        return Err(c.error("the file does not start with the line `ply`"));
    }
    let mut enc = None;
    let mut elements: Vec<ElementDef> = Vec::new();
    let mut metadata = Vec::new();
    loop {
        if c.remaining() == 0 {
            return Err(c.error("truncated header: no `end_header` line"));
        }
        let line = c.line()?;
        let words: Vec<&str> = line.split_whitespace().collect();
        match words.as_slice() {
            [] => {}
            ["end_header"] => break,
            ["comment", first, ..] if *first == METADATA_COMMENT => {
                let text = line.trim_start().strip_prefix("comment").unwrap_or("").trim_start();
                metadata.extend(parse_metadata_items(text.strip_prefix(METADATA_COMMENT).unwrap_or("")));
            }
            ["comment", ..] | ["obj_info", ..] => {}
            ["format", f, _version] => {
                enc = Some(match *f {
                    "ascii" => Encoding::Ascii,
                    "binary_little_endian" => Encoding::Binary(Endian::Little),
                    "binary_big_endian" => Encoding::Binary(Endian::Big),
                    other => return Err(c.error(format!("unknown format `{}`", truncate(other)))),
                })
            }
            ["element", name, count] => {
                let count = count.parse::<u64>().map_err(|_| c.error(format!("element `{name}` has an invalid count `{}`", truncate(count))))?;
                elements.push(ElementDef { name: name.to_string(), count, props: Vec::new() });
            }
            ["property", "list", count, item, name] => {
                let el = elements.last_mut().ok_or_else(|| c.error("a property before any element"))?;
                let (count, item) = (scalar_type(count)?, scalar_type(item)?);
                if count.is_float() {
                    return Err(c.error(format!("list `{name}` has a floating-point count type")));
                }
                el.props.push(Property::List { name: name.to_string(), count, item });
            }
            ["property", ty, name] => {
                let el = elements.last_mut().ok_or_else(|| c.error("a property before any element"))?;
                el.props.push(Property::Scalar { name: name.to_string(), ty: scalar_type(ty)? });
            }
            _ => return Err(c.error(format!("unrecognised header line `{}`", truncate(line)))),
        }
    }
    let enc = enc.ok_or_else(|| c.error("no `format` line in the header"))?;
    let ascii = matches!(enc, Encoding::Ascii);
    let mut body = Body { c, enc };

    let mut vertices: Vec<[f64; 3]> = Vec::new();
    let mut point_fields = Vec::new();
    let mut triangles: Vec<[u32; 3]> = Vec::new();
    let mut labels: Vec<[u32; 2]> = Vec::new();
    let mut triangle_fields = Vec::new();
    let mut seen_vertex = false;
    for el in &elements {
        let min: usize = el.props.iter().map(|p| p.min_bytes(ascii)).sum();
        let count = if min > 0 { body.c.check_count(el.count, min, &format!("element `{}`", el.name))? } else { el.count as usize };
        match el.name.as_str() {
            "vertex" => {
                seen_vertex = true;
                let col = |n: &str| el.props.iter().position(|p| matches!(p, Property::Scalar { name, .. } if name == n));
                let xyz = [col("x"), col("y"), col("z")];
                let [Some(x), Some(y), Some(z)] = xyz else {
                    return Err(body.c.error("the vertex element lacks scalar properties x, y and z"));
                };
                let extra: Vec<usize> = (0..el.props.len()).filter(|&i| ![x, y, z].contains(&i) && matches!(el.props[i], Property::Scalar { .. })).collect();
                let names: Vec<String> = extra.iter().map(|&i| el.props[i].name().to_string()).collect();
                let types: Vec<Scalar> = extra.iter().map(|&i| el.props[i].scalar_type()).collect();
                let mut columns = vec![Vec::with_capacity(count); extra.len()];
                vertices.reserve(count);
                let mut row = vec![0.0; el.props.len()];
                for _ in 0..count {
                    for (i, p) in el.props.iter().enumerate() {
                        match p {
                            Property::Scalar { ty, .. } => row[i] = body.f64(*ty, "a vertex property")?,
                            list => body.skip(list)?,
                        }
                    }
                    vertices.push([row[x], row[y], row[z]]);
                    for (k, &i) in extra.iter().enumerate() {
                        columns[k].push(row[i]);
                    }
                }
                point_fields = to_fields(&names, &types, &columns, count);
            }
            "face" => {
                if !seen_vertex {
                    return Err(body.c.error("the face element comes before the vertex element"));
                }
                let list = el.props.iter().position(|p| matches!(p, Property::List { name, .. } if name == "vertex_indices" || name == "vertex_index"));
                let Some(list) = list else {
                    return Err(body.c.error("the face element lacks the list property vertex_indices"));
                };
                let col = |n: &str| el.props.iter().position(|p| matches!(p, Property::Scalar { name, .. } if name == n));
                let label_cols = match ([col(LABEL_A), col(LABEL_B)], [col(MESHIO_LABELS[0]), col(MESHIO_LABELS[1])]) {
                    ([Some(a), Some(b)], _) | (_, [Some(a), Some(b)]) => [a, b],
                    _ => {
                        if count > 0 {
                            return Err(body.c.error("no material labels: the face element needs properties label_a and label_b (or label1 and label2)"));
                        }
                        [usize::MAX, usize::MAX]
                    }
                };
                let extra: Vec<usize> = (0..el.props.len()).filter(|&i| !label_cols.contains(&i) && matches!(el.props[i], Property::Scalar { .. })).collect();
                let names: Vec<String> = extra.iter().map(|&i| el.props[i].name().to_string()).collect();
                let types: Vec<Scalar> = extra.iter().map(|&i| el.props[i].scalar_type()).collect();
                let mut columns = vec![Vec::with_capacity(count); extra.len()];
                let mut row = vec![0.0; el.props.len()];
                triangles.reserve(count);
                labels.reserve(count);
                let nv = vertices.len();
                for t in 0..count {
                    let mut tri = [0u32; 3];
                    for (i, p) in el.props.iter().enumerate() {
                        match p {
                            Property::Scalar { ty, .. } => row[i] = body.f64(*ty, "a face property")?,
                            Property::List { count: cty, item, .. } if i == list => {
                                let n = body.i64(*cty, "the vertex count of a face")?;
                                if n != 3 {
                                    return Err(IoError::unsupported(FORMAT, format!("face {t} has {n} vertices; only triangle meshes are accepted")));
                                }
                                for k in &mut tri {
                                    *k = index_from_i64(body.i64(*item, "a vertex index of a face")?, t, nv, FORMAT)?;
                                }
                            }
                            other => body.skip(other)?,
                        }
                    }
                    triangles.push(tri);
                    labels.push([label_from_f64(row[label_cols[0]], t, FORMAT)?, label_from_f64(row[label_cols[1]], t, FORMAT)?]);
                    for (k, &i) in extra.iter().enumerate() {
                        columns[k].push(row[i]);
                    }
                }
                triangle_fields = to_fields(&names, &types, &columns, count);
            }
            _ if el.props.is_empty() => {}
            _ => {
                for _ in 0..count {
                    for p in &el.props {
                        body.skip(p)?;
                    }
                }
            }
        }
    }
    if !seen_vertex {
        return Err(body.c.error("no vertex element"));
    }
    assemble(vertices, triangles, labels, point_fields, triangle_fields, metadata, FORMAT)
}

/// The fields of grouped property columns; a field's type is its properties' when they share it.
fn to_fields(names: &[String], types: &[Scalar], columns: &[Vec<f64>], count: usize) -> Vec<Field> {
    group_fields(names)
        .into_iter()
        .map(|(name, first, k)| {
            let mut values = Vec::with_capacity(count * k);
            for e in 0..count {
                for j in 0..k {
                    values.push(columns[first + j][e]);
                }
            }
            let shared = types[first..first + k].iter().all(|&t| t == types[first]);
            let value_type = if shared { FieldType::of_scalar(types[first]) } else { FieldType::Float64 };
            Field { name, components: k, values, value_type }
        })
        .collect()
}

/// The PLY type name of a field's storage.
fn type_name(f: &Field) -> &'static str {
    match f.value_type {
        FieldType::Float64 => "double",
        FieldType::Int32 => "int",
        FieldType::UInt8 => "uchar",
    }
}

/// Appends value `x` of field `f` in its storage type, little-endian.
fn put_value(out: &mut Vec<u8>, f: &Field, x: f64) {
    match f.value_type {
        FieldType::Float64 => out.extend_from_slice(&x.to_le_bytes()),
        FieldType::Int32 => out.extend_from_slice(&(x as i32).to_le_bytes()),
        FieldType::UInt8 => out.push(x as u8),
    }
}

fn property_names(f: &Field) -> Vec<String> {
    if f.components == 1 { vec![f.name.clone()] } else { (0..f.components).map(|k| format!("{}_{k}", f.name)).collect() }
}

/// Writes a `binary_little_endian` PLY mesh (see the module documentation for the layout).
pub fn write_ply(mut w: impl Write, data: &MeshData) -> Result<(), IoError> {
    // Crop faces are stored as (0, cell) triangles flagged by the `crop_face` field.
    let data = &*super::fields::file_form(data)?;
    let mesh = &data.mesh;
    let (nv, nt) = (mesh.num_vertices(), mesh.num_triangles());
    check_fields(&data.point_fields, nv, "point")?;
    check_fields(&data.triangle_fields, nt, "triangle")?;
    check_token_names(&data.point_fields, FORMAT)?;
    check_token_names(&data.triangle_fields, FORMAT)?;
    check_metadata(&data.metadata)?;
    let mut h = String::from("ply\nformat binary_little_endian 1.0\ncomment mechatlas multimaterial mesh: normal (v1-v0)x(v2-v0) points from label_a into label_b\n");
    for (key, value) in &data.metadata {
        h.push_str(&format!("comment {METADATA_COMMENT} {key}={value}\n"));
    }
    h.push_str(&format!("element vertex {nv}\nproperty double x\nproperty double y\nproperty double z\n"));
    for f in &data.point_fields {
        for n in property_names(f) {
            h.push_str(&format!("property {} {n}\n", type_name(f)));
        }
    }
    let index_ty = if nv <= i32::MAX as usize { "int" } else { "uint" };
    let label_ty = if labels_fit_i32(mesh.materials()) { "int" } else { "uint" };
    h.push_str(&format!("element face {nt}\nproperty list uchar {index_ty} vertex_indices\nproperty {label_ty} {LABEL_A}\nproperty {label_ty} {LABEL_B}\n"));
    for f in &data.triangle_fields {
        for n in property_names(f) {
            h.push_str(&format!("property {} {n}\n", type_name(f)));
        }
    }
    h.push_str("end_header\n");
    let pw: usize = data.point_fields.iter().map(|f| f.components).sum();
    let tw: usize = data.triangle_fields.iter().map(|f| f.components).sum();
    let mut out = Vec::with_capacity(h.len() + nv * 8 * (3 + pw) + nt * (21 + 8 * tw));
    out.extend_from_slice(h.as_bytes());
    for (v, p) in mesh.vertices().iter().enumerate() {
        for x in p {
            out.extend_from_slice(&x.to_le_bytes());
        }
        for f in &data.point_fields {
            for &x in &f.values[v * f.components..(v + 1) * f.components] {
                put_value(&mut out, f, x);
            }
        }
    }
    for (t, (tri, m)) in mesh.triangles().iter().zip(mesh.materials()).enumerate() {
        out.push(3);
        for &i in tri {
            out.extend_from_slice(&i.to_le_bytes());
        }
        out.extend_from_slice(&m[0].to_le_bytes());
        out.extend_from_slice(&m[1].to_le_bytes());
        for f in &data.triangle_fields {
            for &x in &f.values[t * f.components..(t + 1) * f.components] {
                put_value(&mut out, f, x);
            }
        }
    }
    w.write_all(&out)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::group_fields;

    #[test]
    fn component_runs_group_into_fields() {
        let names: Vec<String> = ["a", "v_0", "v_1", "v_2", "w_0", "t_1", "s_0", "s_1"].iter().map(|s| s.to_string()).collect();
        let g = group_fields(&names);
        assert_eq!(g, vec![("a".into(), 0, 1), ("v".into(), 1, 3), ("w_0".into(), 4, 1), ("t_1".into(), 5, 1), ("s".into(), 6, 2)]);
    }
}
