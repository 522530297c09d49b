//! Data fields and material labels as stored in files: checks on fields before writing, and the
//! conversion of the arrays a reader found (labels, indices, other arrays) into [`MeshData`].

use super::{Field, IoError, MeshData};
use crate::core::Label;
use crate::mesh::{MeshError, MultiMaterialMesh};

/// Names of the two label arrays this crate writes.
pub const LABEL_A: &str = "label_a";
/// See [`LABEL_A`].
pub const LABEL_B: &str = "label_b";
/// meshio's names for the same two arrays (the peers write these).
pub const MESHIO_LABELS: [&str; 2] = ["label1", "label2"];

/// Checks that every field has a non-empty unique name different from the label arrays, at least
/// one component, and `count × components` values (`what` names the elements: "point", "triangle").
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
    }
    Ok(())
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
/// their lengths.
pub(crate) fn assemble(
    vertices: Vec<[f64; 3]>,
    triangles: Vec<[u32; 3]>,
    materials: Vec<[Label; 2]>,
    point_fields: Vec<Field>,
    triangle_fields: Vec<Field>,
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
    let mesh = MultiMaterialMesh::new(vertices, triangles, materials)?;
    Ok(MeshData { mesh, point_fields, triangle_fields })
}
