//! Topological transitions by resampling: the labelling of a relaxed mesh sampled back onto a
//! Kuhn lattice, changed around a vanishing junction line, and meshed again by
//! [`super::lattice`] — the fallback of the local T1 surgery of [`super::transition`].
//!
//! **Why.** The surgery needs a clean, generic neighbourhood. It cannot apply when both ends of
//! the vanishing line have the same fourth cell (`d = e`: a two-sided face, or the last side of
//! a face that is vanishing as a whole — measured as the commonest failure in 8–11-cell
//! clusters, where a small face loses its sides one after another) or when the triangles next to
//! the line are turned over. A lattice labelling has no such cases: whatever the labels, the
//! lattice surface is a valid multimaterial mesh with only triple lines and quadruple points.
//!
//! **How.** (1) Every lattice vertex gets the label of the cell containing it, by a scanline
//! along `z` per lattice column: each triangle crossed by the column sets the label after the
//! crossing to the material its normal points into (`m₁` when `n_z > 0`, else `m₀`; the normal
//! points from `m₀` into `m₁`), so a missed or doubled crossing cannot corrupt the rest of the
//! column. (2) Inside the ball of radius `ρ = max(1.5 h, ℓ)` around the line's centroid (`h` the
//! lattice spacing, `ℓ` the line length) the vertices of the line's cells `a, b, c` are given to
//! the fourth cells: with two different fourth cells `d` (at the line's first end) and `e`,
//! to `d` on the first end's side of the plane through the centroid normal to the line and to
//! `e` on the other (the T1 result: `d` and `e` in contact across that plane); with one fourth
//! cell `d` (or ends of more than four materials: the other cell with the most lattice
//! vertices within `2ρ`), all to `d`. (3) The lattice surface is rebuilt and smoothed like an initial
//! cluster ([`super::scene::cluster_mesh`]) and, by [`super::scene`], remeshed to the target
//! edge length (the finer lattice gives about 4× the triangles; measured on a random 10-cell
//! cluster at 20 k triangles: 146 s → 42 s to equilibrium, minimum triangle quality 0.21 →
//! 0.56, both at load 4–6). The relaxation continues from it with the same tensions and target
//! volumes; the volume change of the rebuild (a few per cent, measured) is
//! undone by the first volume restoration of the descent.

use super::SimError;
use super::lattice::{Lattice, lattice_mesh};
use super::remesh::{line_length, smooth_laplacian};
use super::transition::{TransitionRecord, fourth_material};
use crate::core::vector::*;
use crate::core::{EXTERIOR, Label};
use crate::mesh::MultiMaterialMesh;
use rayon::prelude::*;

/// The label of every vertex of `lattice`: the cell of `mesh` containing it, `0` (the
/// exterior) outside every cell (module docs, step 1).
pub fn label_lattice(mesh: &MultiMaterialMesh, lattice: &Lattice) -> Vec<Label> {
    let [nx, ny, nz] = lattice.dims;
    let (o, h) = (lattice.origin, lattice.spacing);
    let x = mesh.vertices();
    // Triangles per lattice column (i, j) whose xy bounding box covers the column.
    let mut columns: Vec<Vec<u32>> = vec![Vec::new(); nx * ny];
    for (t, tri) in mesh.triangles().iter().enumerate() {
        let p = tri.map(|v| x[v as usize]);
        let range = |d: usize, n: usize| {
            let lo = p.iter().map(|q| q[d]).fold(f64::INFINITY, f64::min);
            let hi = p.iter().map(|q| q[d]).fold(f64::NEG_INFINITY, f64::max);
            let a = ((lo - o[d]) / h).ceil().max(0.0) as usize;
            let b = (((hi - o[d]) / h).floor().max(-1.0) as isize).min(n as isize - 1);
            (a, b)
        };
        let (i0, i1) = range(0, nx);
        let (j0, j1) = range(1, ny);
        for i in i0 as isize..=i1 {
            for j in j0 as isize..=j1 {
                columns[i as usize * ny + j as usize].push(t as u32);
            }
        }
    }
    let tris = mesh.triangles();
    let mats = mesh.materials();
    let column_labels: Vec<Vec<Label>> = (0..nx * ny)
        .into_par_iter()
        .map(|c| {
            let (i, j) = (c / ny, c % ny);
            let (px, py) = (o[0] + i as f64 * h, o[1] + j as f64 * h);
            let mut crossings: Vec<(f64, u32, Label)> = Vec::new();
            for &t in &columns[c] {
                let [p0, p1, p2] = tris[t as usize].map(|v| x[v as usize]);
                // Signed areas of the projected sub-triangles (barycentric coordinates in xy).
                let area = |a: [f64; 3], b: [f64; 3], qx: f64, qy: f64| (b[0] - a[0]) * (qy - a[1]) - (b[1] - a[1]) * (qx - a[0]);
                let total = area(p0, p1, p2[0], p2[1]);
                if total.abs() < 1e-300 {
                    continue;
                }
                let (w0, w1, w2) = (area(p1, p2, px, py) / total, area(p2, p0, px, py) / total, area(p0, p1, px, py) / total);
                if w0 < 0.0 || w1 < 0.0 || w2 < 0.0 {
                    continue;
                }
                let z = w0 * p0[2] + w1 * p1[2] + w2 * p2[2];
                let [m0, m1] = mats[t as usize];
                // n_z has the sign of the projected area.
                crossings.push((z, t, if total > 0.0 { m1 } else { m0 }));
            }
            crossings.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
            let mut labels = Vec::with_capacity(nz);
            let (mut next, mut current) = (0usize, EXTERIOR);
            for k in 0..nz {
                let z = o[2] + k as f64 * h;
                while next < crossings.len() && crossings[next].0 < z {
                    current = crossings[next].2;
                    next += 1;
                }
                labels.push(current);
            }
            labels
        })
        .collect();
    column_labels.into_iter().flatten().collect()
}

/// The transition of the module docs on junction line `line` (an index into
/// `mesh.topology().lines`), with the mesh rebuilt on a lattice of spacing `spacing`.
///
/// Fails with [`SimError::Transition`] when no other cell is near the line, when the rebuilt
/// mesh lost a cell, or when it is invalid.
pub fn resampled_transition(
    mesh: &MultiMaterialMesh,
    line: usize,
    spacing: f64,
) -> Result<(MultiMaterialMesh, TransitionRecord), SimError> {
    let topo = mesh.topology();
    let Some(l) = topo.lines.get(line) else {
        return Err(SimError::Transition(format!("no junction line {line} (the mesh has {})", topo.lines.len())));
    };
    let lm = l.materials.clone();
    let fail = |why: String| SimError::Transition(format!("resampling around junction line {lm:?}: {why}"));
    if !l.is_simple() || l.vertices.len() < 2 {
        return Err(fail("not a simple line".into()));
    }
    let x = mesh.vertices();
    let (first, last) = (l.vertices[0], l.vertices[l.vertices.len() - 1]);
    let ends = (fourth_material(mesh, &lm, first), fourth_material(mesh, &lm, last));
    let length = line_length(mesh, line);
    let centre = scale(l.vertices.iter().fold([0.0; 3], |s, &w| add(s, x[w as usize])), 1.0 / l.vertices.len() as f64);
    let axis = sub(x[last as usize], x[first as usize]);

    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for p in x {
        for k in 0..3 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    }
    let lattice = Lattice::covering(lo, hi, spacing)?;
    let mut labels = label_lattice(mesh, &lattice);
    let radius = (1.5 * spacing).max(length);
    let (d, e) = match ends {
        (Some(d), Some(e)) => (d, e),
        (Some(d), None) | (None, Some(d)) => (d, d),
        // Ends of more than four materials: the cell other than the line's holding the most
        // lattice vertices within 2ρ.
        (None, None) => {
            let mut count: std::collections::BTreeMap<Label, usize> = std::collections::BTreeMap::new();
            for (g, &label) in labels.iter().enumerate() {
                let q = sub(lattice.position(g), centre);
                if !lm.contains(&label) && dot(q, q) < 4.0 * radius * radius {
                    *count.entry(label).or_default() += 1;
                }
            }
            match count.into_iter().max_by(|a, b| a.1.cmp(&b.1).then(b.0.cmp(&a.0))) {
                Some((d, _)) => (d, d),
                None => return Err(fail("no other cell near the line".into())),
            }
        }
    };
    for (g, label) in labels.iter_mut().enumerate() {
        if !lm.contains(label) {
            continue;
        }
        let q = sub(lattice.position(g), centre);
        if dot(q, q) < radius * radius {
            *label = if d == e || dot(q, axis) < 0.0 { d } else { e };
        }
    }
    let rebuilt = smooth_laplacian(&lattice_mesh(&lattice, labels)?, 10, 0.5)?;
    let before: Vec<Label> = topo.cells.iter().map(|c| c.label).collect();
    let after: Vec<Label> = rebuilt.topology().cells.iter().map(|c| c.label).collect();
    if before != after {
        let lost: Vec<Label> = before.iter().copied().filter(|c| !after.contains(c)).collect();
        return Err(fail(format!("the rebuilt mesh lost the cells {lost:?}")));
    }
    let report = rebuilt.validate();
    if !report.is_valid() {
        let first = report.violations.iter().find(|v| !v.is_warning()).map(|v| v.to_string()).unwrap_or_default();
        return Err(fail(format!("the rebuilt mesh is invalid: {first}")));
    }
    let record = TransitionRecord {
        removed_line: lm.clone(),
        new_contact: [d.min(e), d.max(e)],
        line_length: length,
        iteration: 0,
        resampled: true,
    };
    Ok((rebuilt, record))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::scene::cluster_mesh;

    /// Solid angle of triangle `(a, b, c)` seen from the origin (Van Oosterom & Strackee 1983),
    /// signed by the triangle's orientation.
    fn solid_angle(a: [f64; 3], b: [f64; 3], c: [f64; 3]) -> f64 {
        let (la, lb, lc) = (norm(a), norm(b), norm(c));
        let numerator = dot(a, cross(b, c));
        let denominator = la * lb * lc + dot(a, b) * lc + dot(a, c) * lb + dot(b, c) * la;
        2.0 * numerator.atan2(denominator)
    }

    /// The scanline labelling agrees with an independent point-in-cell test, the winding number
    /// of each closed cell surface (`Σ Ω / 4π`: 1 inside, 0 outside), at every lattice vertex
    /// whose winding numbers are unambiguous (all within 0.1 of 0 or 1).
    #[test]
    fn lattice_labels_match_winding_numbers() {
        let centres = [[0.0, 0.0, 0.0], [1.3, 0.0, 0.0], [0.6, 1.1, 0.2]];
        let mesh = cluster_mesh(&centres, 1.0, 3000).expect("cluster");
        let lattice = Lattice::covering([-1.4; 3], [2.7, 2.5, 1.4], 0.17).expect("lattice");
        let labels = label_lattice(&mesh, &lattice);
        let x = mesh.vertices();
        let (mut checked, mut wrong) = (0usize, 0usize);
        for (g, &label) in labels.iter().enumerate() {
            let p = lattice.position(g);
            // Normals point from m0 into m1: outward for m0, inward for m1.
            let mut winding = [0.0f64; 4];
            for (tri, &[m0, m1]) in mesh.triangles().iter().zip(mesh.materials()) {
                let [a, b, c] = tri.map(|v| sub(x[v as usize], p));
                let omega = solid_angle(a, b, c) / (4.0 * std::f64::consts::PI);
                winding[m0 as usize] += omega;
                winding[m1 as usize] -= omega;
            }
            let cells = &winding[1..];
            if cells.iter().any(|w| (w - w.round()).abs() > 0.1) {
                continue;
            }
            let inside: Vec<Label> = (0..3).filter(|&k| cells[k].round() == 1.0).map(|k| k as Label + 1).collect();
            let truth = match inside.as_slice() {
                [] => 0,
                [c] => *c,
                _ => panic!("lattice vertex {p:?} inside several cells {inside:?}"),
            };
            checked += 1;
            if label != truth {
                wrong += 1;
            }
        }
        let inside = labels.iter().filter(|&&l| l != 0).count();
        assert!(checked > 8_000 && inside > 1_500, "{checked} checked, {inside} inside a cell");
        assert_eq!(wrong, 0, "{wrong} of {checked} lattice vertices mislabelled");
    }

    /// A short triple line of cells 1, 2, 3 around the z axis between cells 5 (below) and 4
    /// (above): resampling removes it and brings 4 and 5 into contact, keeping every cell and a
    /// valid mesh, and moves volume only from the line's cells to 4 and 5.
    #[test]
    fn resampling_replaces_a_short_line_by_the_contact_of_its_end_cells() {
        let s = 0.75;
        let centres = [
            [s, 0.0, 0.0],
            [-0.5 * s, 0.866 * s, 0.0],
            [-0.5 * s, -0.866 * s, 0.0],
            [0.0, 0.0, 0.9],
            [0.0, 0.0, -0.9],
        ];
        let mesh = cluster_mesh(&centres, 1.0, 6000).expect("cluster");
        let topo = mesh.topology();
        let line = topo.lines.iter().position(|l| l.materials == vec![1, 2, 3]).expect("the line 1-2-3 exists");
        assert!(topo.interface_index(4, 5).is_none(), "4 and 5 must not touch before");
        let length = line_length(&mesh, line);
        // On the axis the line runs where 1, 2, 3 are nearer than 4, 5: |z| < 0.1375.
        assert!(length < 0.4, "the line must be short for this test: {length}");
        let spacing = 0.1;
        let (after, record) = resampled_transition(&mesh, line, spacing).expect("resampled");
        assert!(after.validate().is_valid());
        let at = after.topology();
        assert_eq!(at.cells.len(), 5);
        assert!(at.interface_index(4, 5).is_some(), "4 and 5 touch after");
        assert!(!at.lines.iter().any(|l| l.materials == vec![1, 2, 3]), "the line 1-2-3 is gone");
        assert_eq!(record.new_contact, [4, 5]);
        assert!(record.resampled);
        let volumes = |m: &MultiMaterialMesh| crate::geometry::MeshGeometry::new(m).cell_volumes().to_vec();
        let (v0, v1) = (volumes(&mesh), volumes(&after));
        for k in 0..3 {
            assert!(v1[k] < v0[k] * 1.02, "cell {} grew: {} → {}", k + 1, v0[k], v1[k]);
        }
        for k in 3..5 {
            assert!(v1[k] > v0[k] * 0.98, "cell {} shrank: {} → {}", k + 1, v0[k], v1[k]);
        }
    }
}
