//! Data fields and material labels as stored in files: checks on fields before writing, and the
//! conversion of the arrays a reader found (labels, indices, other arrays) into [`MeshData`].

use super::{Field, IoError, MeshData};
use crate::core::{Label, OUTSIDE_IMAGE};
use crate::mesh::{MeshError, MultiMaterialMesh};

/// Names of the two label arrays this crate writes.
pub const LABEL_A: &str = "label_a";
/// See [`LABEL_A`].
pub const LABEL_B: &str = "label_b";
/// meshio's names for the same two arrays (the peers write these).
pub const MESHIO_LABELS: [&str; 2] = ["label1", "label2"];
/// The per-triangle flag of crop faces in files (1 = crop face, 0 = not; the peers' meshio
/// writer uses the same name): a crop face is stored as the pair `(0, cell)` with the normal
/// into the cell, and read back as `[cell, OUTSIDE_IMAGE]`
/// ([`MultiMaterialMesh::with_crop_faces`]).
pub const CROP_FACE: &str = "crop_face";

/// The form of `data` that files store: unchanged without crop faces; otherwise every crop face
/// written back as `(0, cell)` ([`MultiMaterialMesh::crop_faces_as_exterior`]) and the
/// [`CROP_FACE`] flag added to the triangle fields. Fails when a triangle field already has that
/// name.
pub(crate) fn file_form(data: &MeshData) -> Result<std::borrow::Cow<'_, MeshData>, IoError> {
    if !data.mesh.has_crop_faces() {
        return Ok(std::borrow::Cow::Borrowed(data));
    }
    if data.triangle_fields.iter().any(|f| f.name == CROP_FACE) {
        return Err(IoError::InvalidField {
            name: CROP_FACE.into(),
            message: "this name is reserved for the crop-face flag of a mesh that has crop faces".into(),
        });
    }
    let (mesh, flags) = data.mesh.crop_faces_as_exterior();
    let mut triangle_fields = data.triangle_fields.clone();
    triangle_fields.push(Field::flags(CROP_FACE, flags));
    Ok(std::borrow::Cow::Owned(MeshData { mesh, point_fields: data.point_fields.clone(), triangle_fields, metadata: data.metadata.clone() }))
}

/// Checks that every field has a non-empty unique name different from the label arrays, at least
/// one component, `count × components` values (`what` names the elements: "point", "triangle"),
/// and, for an integer [`FieldType`](super::FieldType), only values that type holds.
pub(crate) fn check_fields(fields: &[Field], count: usize, what: &str) -> Result<(), IoError> {
    for (i, f) in fields.iter().enumerate() {
        let bad = |message: String| Err(IoError::InvalidField { name: f.name.clone(), message });
        if f.name.is_empty() {
            return bad(format!("{what} field {i} has an empty name"));
        }
        if f.name == LABEL_A || f.name == LABEL_B {
            return bad(format!("`{}` is reserved for the material labels", f.name));
        }
        if fields[..i].iter().any(|g| g.name == f.name) {
            return bad(format!("two {what} fields share this name"));
        }
        if f.components == 0 {
            return bad("a field needs at least one component".into());
        }
        if Some(f.values.len()) != count.checked_mul(f.components) {
            return bad(format!(
                "{} values for {count} {what}s × {} components (expected {})",
                f.values.len(),
                f.components,
                count.saturating_mul(f.components)
            ));
        }
        if let Some(x) = f.values.iter().find(|&&x| !f.value_type.holds(x)) {
            return bad(format!("value {x} cannot be stored as {:?}", f.value_type));
        }
    }
    Ok(())
}

/// Checks the metadata records before writing: unique non-empty keys of ASCII letters, digits
/// and `_`; values of one line without `;` or control characters (so that every format, the
/// VTK legacy title line included, stores them unambiguously).
pub(crate) fn check_metadata(metadata: &[(String, String)]) -> Result<(), IoError> {
    for (i, (key, value)) in metadata.iter().enumerate() {
        let bad = |message: &str| Err(IoError::InvalidMetadata { key: key.clone(), message: message.into() });
        if key.is_empty() || !key.chars().all(|c| c.is_ascii_alphanumeric() || c == '_') {
            return bad("keys are non-empty words of ASCII letters, digits and `_`");
        }
        if metadata[..i].iter().any(|(k, _)| k == key) {
            return bad("two records share this key");
        }
        if value.chars().any(|c| c.is_control() || c == ';') {
            return bad("values are one line of text without `;` or control characters");
        }
    }
    Ok(())
}

/// The `key=value` records of a text line written as `key=value; key=value` (VTK legacy title,
/// PLY comments); items that are not `key=value` with a valid key are not records.
pub(crate) fn parse_metadata_items(text: &str) -> Vec<(String, String)> {
    text.split(';')
        .filter_map(|item| {
            let (k, v) = item.split_once('=')?;
            let k = k.trim();
            (!k.is_empty() && k.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')).then(|| (k.to_string(), v.trim().to_string()))
        })
        .collect()
}

/// Rejects names that a whitespace-separated header cannot hold (PLY).
pub(crate) fn check_token_names(fields: &[Field], format: &str) -> Result<(), IoError> {
    for f in fields {
        if f.name.chars().any(|c| c.is_whitespace() || c.is_control()) {
            return Err(IoError::InvalidField {
                name: f.name.clone(),
                message: format!("{format} property names cannot contain whitespace"),
            });
        }
    }
    Ok(())
}

/// True when every label fits a signed 32-bit integer (written as `int`/`Int32`; otherwise the
/// writers fall back to unsigned 32-bit).
pub(crate) fn labels_fit_i32(materials: &[[Label; 2]]) -> bool {
    materials.iter().all(|m| m[0] <= i32::MAX as u32 && m[1] <= i32::MAX as u32)
}

/// A label read as a number: a non-negative integer below 2^32.
pub(crate) fn label_from_f64(x: f64, triangle: usize, format: &'static str) -> Result<Label, IoError> {
    if x.is_finite() && x.fract() == 0.0 && (0.0..=u32::MAX as f64).contains(&x) {
        Ok(x as Label)
    } else {
        Err(IoError::malformed(
            format,
            format!("triangle {triangle} has label {x}; labels must be integers in 0..=4294967295"),
        ))
    }
}

/// A vertex index read from a file, checked against the number of vertices.
pub(crate) fn index_from_i64(v: i64, triangle: usize, vertices: usize, format: &'static str) -> Result<u32, IoError> {
    if v < 0 {
        return Err(IoError::malformed(
            format,
            format!("triangle {triangle} has a negative (or non-integral) vertex index {v}"),
        ));
    }
    if v as u64 >= vertices as u64 {
        return Err(MeshError::IndexOutOfRange { triangle, index: v as u64, vertices }.into());
    }
    Ok(v as u32)
}

/// Splits the cell arrays a reader found into material pairs and the remaining triangle fields.
///
/// Accepted, in order of preference: `label_a` + `label_b`; meshio's `label1` + `label2`; one
/// 2-component array (named `labels`, `materials` or `material` if there are several).
pub(crate) fn split_labels(
    mut arrays: Vec<Field>,
    triangles: usize,
    format: &'static str,
) -> Result<(Vec<[Label; 2]>, Vec<Field>), IoError> {
    let find = |arrays: &[Field], name: &str| arrays.iter().position(|f| f.name == name && f.components == 1);
    for [na, nb] in [[LABEL_A, LABEL_B], MESHIO_LABELS] {
        if let (Some(ia), Some(ib)) = (find(&arrays, na), find(&arrays, nb)) {
            let a = &arrays[ia].values;
            let b = &arrays[ib].values;
            if a.len() != triangles || b.len() != triangles {
                return Err(IoError::malformed(
                    format,
                    format!("label arrays `{na}`/`{nb}` have {}/{} values for {triangles} triangles", a.len(), b.len()),
                ));
            }
            let mut labels = Vec::with_capacity(triangles);
            for t in 0..triangles {
                labels.push([label_from_f64(a[t], t, format)?, label_from_f64(b[t], t, format)?]);
            }
            let (first, second) = if ia > ib { (ia, ib) } else { (ib, ia) };
            arrays.remove(first);
            arrays.remove(second);
            return Ok((labels, arrays));
        }
    }
    let pairs: Vec<usize> = (0..arrays.len()).filter(|&i| arrays[i].components == 2).collect();
    let chosen = match pairs.as_slice() {
        [i] => Some(*i),
        _ => pairs.iter().copied().find(|&i| ["labels", "materials", "material"].contains(&arrays[i].name.as_str())),
    };
    if let Some(i) = chosen {
        let f = arrays.remove(i);
        if f.values.len() != 2 * triangles {
            return Err(IoError::malformed(
                format,
                format!("label array `{}` has {} values for {triangles} triangles × 2", f.name, f.values.len()),
            ));
        }
        let mut labels = Vec::with_capacity(triangles);
        for t in 0..triangles {
            labels.push([label_from_f64(f.values[2 * t], t, format)?, label_from_f64(f.values[2 * t + 1], t, format)?]);
        }
        return Ok((labels, arrays));
    }
    if triangles == 0 {
        return Ok((Vec::new(), arrays));
    }
    let names: Vec<&str> = arrays.iter().map(|f| f.name.as_str()).collect();
    Err(IoError::malformed(
        format,
        format!(
            "no material labels: expected triangle data `label_a` and `label_b` (or `label1`/`label2`, or one 2-component label array); found {names:?}"
        ),
    ))
}

/// Builds the mesh (normalising label order and winding) and attaches the fields, checking
/// their lengths. A one-component triangle field [`CROP_FACE`] is not kept as a field: the
/// triangles it flags (non-zero) become crop faces, and must be `(0, cell)` triangles.
pub(crate) fn assemble(
    vertices: Vec<[f64; 3]>,
    triangles: Vec<[u32; 3]>,
    materials: Vec<[Label; 2]>,
    point_fields: Vec<Field>,
    mut triangle_fields: Vec<Field>,
    metadata: Vec<(String, String)>,
    format: &'static str,
) -> Result<MeshData, IoError> {
    let (nv, nt) = (vertices.len(), triangles.len());
    for (fields, n, what) in [(&point_fields, nv, "point"), (&triangle_fields, nt, "triangle")] {
        for f in fields.iter() {
            if f.components == 0 || Some(f.values.len()) != n.checked_mul(f.components) {
                return Err(IoError::malformed(
                    format,
                    format!("{what} array `{}` has {} values for {n} {what}s × {} components", f.name, f.values.len(), f.components),
                ));
            }
        }
    }
    if materials.iter().flatten().any(|&l| l == OUTSIDE_IMAGE) {
        return Err(IoError::malformed(
            format,
            format!("label {OUTSIDE_IMAGE} is reserved for the outside of the image; files mark crop faces as (0, cell) triangles with a `{CROP_FACE}` flag"),
        ));
    }
    let crop = triangle_fields.iter().position(|f| f.name == CROP_FACE && f.components == 1).map(|i| triangle_fields.remove(i));
    let mut mesh = MultiMaterialMesh::new(vertices, triangles, materials)?;
    if let Some(flags) = crop {
        let flags: Vec<bool> = flags.values.iter().map(|&v| v != 0.0).collect();
        if flags.contains(&true) {
            mesh = mesh.with_crop_faces(&flags).map_err(|e| IoError::malformed(format, format!("`{CROP_FACE}`: {e}")))?;
        }
    }
    Ok(MeshData { mesh, point_fields, triangle_fields, metadata })
}
