//! Topological transitions of a relaxing foam: the T1 (edge-to-face) transition performed when a
//! triple junction line shrinks towards zero length: the case a fixed-topology relaxation cannot finish.
//!
//! **When.** A random initial packing rarely has the topology of the equilibrium: the descent of
//! [`super::minimise`] then drives some junction line — shared by cells `a, b, c` and ending at
//! the quadruple points `abcd` and `abce` — towards zero length, and stops with
//! [`super::RelaxOutcome::LineCollapse`] when it is shorter than `min_line_length · L`.
//!
//! **What.** In a foam the vanishing line `abc` is replaced by a small face between `d` and `e`,
//! bounded by three new triple lines `ade`, `bde`, `cde` that meet the old lines at three new
//! quadruple points `abde`, `bcde`, `cade` (the 3D analogue of the 2D T1, the only generic way
//! for `E = Σ γ 𝒜` to keep decreasing once the line has length 0).
//!
//! **How (local surgery; the rest of the mesh is untouched).**
//! 1. *Merge*: every vertex of the line is replaced by one vertex `V` at their centroid; the
//!    triangles that had two line vertices vanish. Around `V` the triangles then form nine fans,
//!    one per interface: `ab`, `bc`, `ca` (each running from a `d`-side line to an `e`-side line)
//!    and `ad`, `bd`, `cd`, `ae`, `be`, `ce` (each between two lines of its side).
//! 2. *Split*: `V` becomes three vertices `W_ab`, `W_bc`, `W_ca`. The `xy` fan takes `W_xy`.
//!    The `xd` fan, running from line `xyd` to line `xzd`, gives its first half to `W_xy` and its
//!    second half to `W_xz`, and a filler triangle `(W_xy, r, W_xz)` (`r` the rim vertex between
//!    the halves) closes the gap, its edge `W_xy W_xz` being the new line `xde`; likewise on the
//!    `e` side. The new face `de` is the triangle `W_ab W_bc W_ca`, oriented to close cell `d`.
//! 3. *Place*: `W_xy = V + δ u_xy`, `u_xy` the unit direction from `V` to the rim centroid of
//!    the `xy` fan, made orthogonal to the axis `d → e` (from the `d`-fans' rim centroid to the
//!    `e`-fans'), so the new face lies across the axis; `δ = 0.4 L` (the new lines are then
//!    ≈ 0.7 L, above the collapse limit), halved until no triangle of the neighbourhood turns
//!    over.
//!
//! The result must pass [`MultiMaterialMesh::validate`] with no more warnings than before and
//! show the three new quadruple points, or the transition fails with [`SimError::Transition`]
//! (a neighbourhood that is not the generic one above, e.g. `d = e`); [`super::scene`] then
//! falls back on the transition by resampling of [`super::resample`]. The relaxation then
//! continues from it towards the *same* target volumes (the next descent restores them first)
//! with the *same* tensions, so the final state is an honest equilibrium of `E = Σ γ 𝒜` at fixed
//! volumes (SN eq. 12–14), of another topology than the initial packing's. The new contact's
//! tension is drawn by the caller ([`super::scene`]).

use super::SimError;
use super::remesh::{line_length, smooth_laplacian_where, split_edges, triangle_quality};
use crate::core::vector::*;
use crate::core::Label;
use crate::mesh::MultiMaterialMesh;
use serde::Serialize;
use std::collections::BTreeMap;

/// One performed transition.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TransitionRecord {
    /// Materials of the removed junction line (ascending).
    pub removed_line: Vec<Label>,
    /// The two materials brought into contact (`d`, `e` of the module docs), ascending; both
    /// the same cell when a resampling gave the line's neighbourhood to the one fourth cell
    /// of both its ends.
    pub new_contact: [Label; 2],
    /// Length of the line when it was removed.
    pub line_length: f64,
    /// Descent iterations of the attempt before the transition.
    pub iteration: usize,
    /// Whether it was performed by resampling the labelling on a lattice
    /// ([`super::resample`]) rather than by the local surgery of this module.
    pub resampled: bool,
}

/// The fourth material of the quadruple point at vertex `v` whose other three are the triple
/// line's `line_materials`; `None` when `v` is no such point.
pub(crate) fn fourth_material(mesh: &MultiMaterialMesh, line_materials: &[Label], v: u32) -> Option<Label> {
    let point = mesh.topology().points.iter().find(|p| p.vertex == v)?;
    let extra: Vec<Label> = point.materials.iter().copied().filter(|m| !line_materials.contains(m)).collect();
    (point.materials.len() == line_materials.len() + 1 && extra.len() == 1).then(|| extra[0])
}

fn fail(line: &[Label], why: impl std::fmt::Display) -> SimError {
    SimError::Transition(format!("T1 on junction line {line:?}: {why}"))
}

/// One interface's fan of triangles around the merged vertex: triangle indices in rim order,
/// each with its rim edge `(p, q)` (the triangle is `(V, p, q)` in its own winding), and the
/// rim vertices `r_0 … r_k`.
struct Fan {
    triangles: Vec<usize>,
    rim: Vec<u32>,
}

/// Chains the triangles `tris` (all containing `v`) by their rim edges; `None` unless they form
/// one open chain.
fn chain_fan(triangles: &[[u32; 3]], tris: &[usize], v: u32) -> Option<Fan> {
    let rim_edge = |t: usize| -> Option<(u32, u32)> {
        let tri = triangles[t];
        let k = tri.iter().position(|&w| w == v)?;
        Some((tri[(k + 1) % 3], tri[(k + 2) % 3]))
    };
    let edges: Vec<(u32, u32)> = tris.iter().map(|&t| rim_edge(t)).collect::<Option<_>>()?;
    let by_start: BTreeMap<u32, usize> = edges.iter().enumerate().map(|(i, e)| (e.0, i)).collect();
    if by_start.len() != edges.len() {
        return None;
    }
    let ends: Vec<u32> = edges.iter().map(|e| e.1).collect();
    let starts: Vec<usize> = (0..edges.len()).filter(|&i| !ends.contains(&edges[i].0)).collect();
    let &[first] = starts.as_slice() else { return None };
    let mut order = vec![first];
    let mut rim = vec![edges[first].0, edges[first].1];
    while let Some(&next) = by_start.get(rim.last()?) {
        if order.contains(&next) {
            return None;
        }
        order.push(next);
        rim.push(edges[next].1);
    }
    if order.len() != edges.len() {
        return None;
    }
    Some(Fan { triangles: order.into_iter().map(|i| tris[i]).collect(), rim })
}

/// Performs the T1 transition of the module docs on junction line `line` (an index into
/// `mesh.topology().lines`); `edge_length` is the target edge length `L` of the relaxation.
///
/// Fails with [`SimError::Transition`] when the line is not an open simple triple line between
/// two quadruple points with different fourth materials, or when its neighbourhood is not the
/// generic one of the module docs.
pub fn t1_transition(
    mesh: &MultiMaterialMesh,
    line: usize,
    edge_length: f64,
) -> Result<(MultiMaterialMesh, TransitionRecord), SimError> {
    let (prepared, line) = separate_shortcuts(mesh, line)?;
    t1_surgery(&prepared, line, edge_length)
}

/// Makes the merge of step 1 safe (the link condition): a vertex off the line adjacent to
/// line vertices other than through the triangles of consecutive line vertices would be joined
/// to the merged vertex by an edge of too many triangles (a pinched interface). Each such
/// "shortcut" edge is split at its midpoint, repeatedly, so every off-line vertex keeps at
/// most a run of consecutive line neighbours joined by triangles. Returns the mesh and the index
/// of the same line in it.
fn separate_shortcuts(mesh: &MultiMaterialMesh, line: usize) -> Result<(MultiMaterialMesh, usize), SimError> {
    let Some(l) = mesh.topology().lines.get(line) else {
        return Err(SimError::Transition(format!("no junction line {line} (the mesh has {})", mesh.topology().lines.len())));
    };
    let (materials, first) = (l.materials.clone(), l.vertices.first().copied());
    let mut current = mesh.clone();
    let mut index = line;
    for _ in 0..6 {
        let topo = current.topology();
        let l = &topo.lines[index];
        if !l.is_simple() {
            break;
        }
        let position: BTreeMap<u32, usize> = l.vertices.iter().enumerate().map(|(i, &v)| (v, i)).collect();
        let tris = current.triangles();
        let mut shortcuts: Vec<u32> = Vec::new();
        // Off-line neighbours of the line, with the line vertices each one touches.
        let mut touching: BTreeMap<u32, Vec<(usize, u32)>> = BTreeMap::new();
        for (e, &[u, w]) in topo.edges.iter().enumerate() {
            match (position.get(&u), position.get(&w)) {
                (Some(&i), None) => touching.entry(w).or_default().push((i, e as u32)),
                (None, Some(&i)) => touching.entry(u).or_default().push((i, e as u32)),
                _ => {}
            }
        }
        for (w, mut list) in touching {
            if list.len() < 2 {
                continue;
            }
            list.sort_unstable();
            // Keep the longest run starting at the first entry where consecutive line vertices
            // share a triangle with w; split the edges to the others.
            let mut keep = 1;
            while keep < list.len() {
                let (i, j) = (list[keep - 1].0, list[keep].0);
                let (vi, vj) = (l.vertices[i], l.vertices[j]);
                let joined = j == i + 1
                    && topo.vertex_triangles(w).iter().any(|&t| {
                        let tri = tris[t as usize];
                        tri.contains(&vi) && tri.contains(&vj)
                    });
                if !joined {
                    break;
                }
                keep += 1;
            }
            shortcuts.extend(list[keep..].iter().map(|&(_, e)| e));
        }
        if shortcuts.is_empty() {
            return Ok((current, index));
        }
        shortcuts.sort_unstable();
        shortcuts.dedup();
        let (next, _) = split_edges(&current, shortcuts)?;
        current = next;
        let Some(found) = current
            .topology()
            .lines
            .iter()
            .position(|m| m.materials == materials && first.is_some_and(|f| m.vertices.contains(&f)))
        else {
            return Err(SimError::Transition(format!("junction line {materials:?} lost while separating its neighbours")));
        };
        index = found;
    }
    Ok((current, index))
}

/// Steps 1–3 of the module docs on a mesh prepared by [`separate_shortcuts`].
fn t1_surgery(
    mesh: &MultiMaterialMesh,
    line: usize,
    edge_length: f64,
) -> Result<(MultiMaterialMesh, TransitionRecord), SimError> {
    let topo = mesh.topology();
    let x = mesh.vertices();
    let Some(l) = topo.lines.get(line) else {
        return Err(SimError::Transition(format!("no junction line {line} (the mesh has {})", topo.lines.len())));
    };
    let lm = l.materials.clone();
    if !l.is_triple() || !l.is_simple() || l.closed {
        return Err(fail(&lm, "not an open simple triple line"));
    }
    let fourth = |v: u32| -> Result<Label, SimError> {
        fourth_material(mesh, &lm, v).ok_or_else(|| {
            let materials = topo.points.iter().find(|p| p.vertex == v).map(|p| p.materials.clone()).unwrap_or_default();
            fail(&lm, format!("ends at vertex {v} with materials {materials:?}, not at a quadruple point"))
        })
    };
    let (first, last) = (l.vertices[0], l.vertices[l.vertices.len() - 1]);
    let (d, e) = (fourth(first)?, fourth(last)?);
    if d == e {
        return Err(fail(&lm, format!("both ends have the fourth material {d}")));
    }
    let length = line_length(mesh, line);
    let warnings_before = mesh.validate().violations.iter().filter(|v| v.is_warning()).count();

    // 1. Merge the line into V = `first`.
    let v = first;
    let on_line: Vec<u32> = l.vertices.clone();
    let merged = |w: u32| if on_line.contains(&w) { v } else { w };
    let centre = scale(on_line.iter().fold([0.0; 3], |s, &w| add(s, x[w as usize])), 1.0 / on_line.len() as f64);
    let mut vertices = x.to_vec();
    vertices[v as usize] = centre;
    let mut triangles: Vec<[u32; 3]> = Vec::with_capacity(mesh.num_triangles() + 8);
    let mut materials: Vec<[Label; 2]> = Vec::with_capacity(mesh.num_triangles() + 8);
    for (&tri, &mat) in mesh.triangles().iter().zip(mesh.materials()) {
        let m = tri.map(merged);
        if m[0] == m[1] || m[1] == m[2] || m[0] == m[2] {
            continue;
        }
        triangles.push(m);
        materials.push(mat);
    }

    // The nine fans around V.
    let mut groups: BTreeMap<[Label; 2], Vec<usize>> = BTreeMap::new();
    for (t, tri) in triangles.iter().enumerate() {
        if tri.contains(&v) {
            groups.entry(materials[t]).or_default().push(t);
        }
    }
    let [a, b, c] = [lm[0], lm[1], lm[2]];
    let pair = |p: Label, q: Label| [p.min(q), p.max(q)];
    let mut expected: Vec<[Label; 2]> = vec![pair(a, b), pair(b, c), pair(a, c)];
    for s in [d, e] {
        for xm in [a, b, c] {
            expected.push(pair(xm, s));
        }
    }
    expected.sort_unstable();
    let present: Vec<[Label; 2]> = groups.keys().copied().collect();
    if present != expected {
        return Err(fail(&lm, format!("the merged vertex has the interfaces {present:?}, expected {expected:?}")));
    }
    let mut fans: BTreeMap<[Label; 2], Fan> = BTreeMap::new();
    for (k, tris) in &groups {
        let fan = chain_fan(&triangles, tris, v)
            .ok_or_else(|| fail(&lm, format!("interface {k:?} is not one fan around the merged vertex")))?;
        fans.insert(*k, fan);
    }
    // Materials of the junction edge (V, r) at each end of each fan: the labels of the
    // triangles containing both.
    let edge_labels = |r: u32| -> Vec<Label> {
        let mut out: Vec<Label> = triangles
            .iter()
            .zip(&materials)
            .filter(|(tri, _)| tri.contains(&v) && tri.contains(&r))
            .flat_map(|(_, m)| m.iter().copied())
            .collect();
        out.sort_unstable();
        out.dedup();
        out
    };
    let fan_ends: BTreeMap<[Label; 2], (Vec<Label>, Vec<Label>)> =
        fans.iter().map(|(k, f)| (*k, (edge_labels(f.rim[0]), edge_labels(f.rim[f.rim.len() - 1])))).collect();

    // 2. Split V into W_ab, W_bc, W_ca (new vertex indices; positions set in step 3).
    let cell_pairs = [pair(a, b), pair(b, c), pair(a, c)];
    let w_index: BTreeMap<[Label; 2], u32> =
        cell_pairs.iter().enumerate().map(|(i, &p)| (p, (vertices.len() + i) as u32)).collect();
    for _ in 0..3 {
        vertices.push(centre);
    }
    let replace = |tri: &mut [u32; 3], w: u32| {
        for q in tri.iter_mut() {
            if *q == v {
                *q = w;
            }
        }
    };
    // The W of the cell pair {x, y} of a side line {x, y, s} (s = d or e).
    let w_of_line = |labels: &[Label], s: Label| -> Option<u32> {
        if labels.len() != 3 || !labels.contains(&s) {
            return None;
        }
        let cells: Vec<Label> = labels.iter().copied().filter(|&m| m != s).collect();
        w_index.get(&pair(cells[0], cells[1])).copied()
    };
    let mut new_triangles: Vec<([u32; 3], [Label; 2])> = Vec::new();
    let mut outward_d_edge: Option<(u32, u32)> = None; // a directed edge of cell d's new face
    for (k, fan) in &fans {
        if let Some(&w) = w_index.get(k) {
            for &t in &fan.triangles {
                replace(&mut triangles[t], w);
            }
            continue;
        }
        let side = if k.contains(&d) { d } else { e };
        let (start, end) = &fan_ends[k];
        let (Some(w1), Some(w2)) = (w_of_line(start, side), w_of_line(end, side)) else {
            return Err(fail(&lm, format!("fan {k:?} ends on the junctions {start:?} and {end:?}")));
        };
        if w1 == w2 {
            return Err(fail(&lm, format!("fan {k:?} starts and ends on the same line {start:?}")));
        }
        let half = fan.triangles.len() / 2;
        for (i, &t) in fan.triangles.iter().enumerate() {
            replace(&mut triangles[t], if i < half { w1 } else { w2 });
        }
        let filler = [w1, fan.rim[half], w2];
        new_triangles.push((filler, *k));
        if side == d && outward_d_edge.is_none() {
            // The filler, stored with normal from k[0] into k[1], runs w2 → w1; that is cell d's
            // outward direction when d = k[0].
            outward_d_edge = Some(if k[0] == d { (w2, w1) } else { (w1, w2) });
        }
    }
    let Some((p, q)) = outward_d_edge else { return Err(fail(&lm, "no fan on the d side")) };
    let other = *w_index.values().find(|&&w| w != p && w != q).ok_or_else(|| fail(&lm, "degenerate split"))?;
    // Cell d's outward triangles cancel along the shared edge: the new face runs q → p.
    new_triangles.push(([q, p, other], [d, e]));
    for (tri, mat) in new_triangles {
        triangles.push(tri);
        materials.push(mat);
    }

    // 3. Place the W's; shrink δ until no triangle turns over.
    let rim_centroid = |keys: &[[Label; 2]]| {
        let pts: Vec<[f64; 3]> = keys.iter().flat_map(|k| fans[k].rim.iter().map(|&r| x[r as usize])).collect();
        scale(pts.iter().fold([0.0; 3], |s, &p| add(s, p)), 1.0 / pts.len().max(1) as f64)
    };
    let d_side: Vec<[Label; 2]> = [a, b, c].iter().map(|&m| pair(m, d)).collect();
    let e_side: Vec<[Label; 2]> = [a, b, c].iter().map(|&m| pair(m, e)).collect();
    let axis = normalize(sub(rim_centroid(&e_side), rim_centroid(&d_side)));
    let directions: BTreeMap<u32, [f64; 3]> = cell_pairs
        .iter()
        .map(|k| {
            let u = sub(rim_centroid(&[*k]), centre);
            (w_index[k], normalize(sub(u, scale(axis, dot(u, axis)))))
        })
        .collect();
    if !directions.values().chain([&axis]).all(|u| norm(*u) > 0.5) {
        return Err(fail(&lm, "the fans around the line give no direction for the new face"));
    }
    let is_new = |w: u32| w_index.values().any(|&i| i == w);
    let touched: Vec<usize> = (0..triangles.len()).filter(|&t| triangles[t].iter().any(|&w| is_new(w))).collect();
    let normal = |pts: &[[f64; 3]], tri: [u32; 3]| {
        let [p0, p1, p2] = tri.map(|i| pts[i as usize]);
        cross(sub(p1, p0), sub(p2, p0))
    };
    // Laplacian placement: each new vertex at the mean of its neighbours (Jacobi sweeps from
    // just off the merged centre along its direction).
    let mut around: BTreeMap<u32, Vec<u32>> = BTreeMap::new();
    for &t in &touched {
        let tri = triangles[t];
        for &w in tri.iter().filter(|&&w| is_new(w)) {
            around.entry(w).or_default().extend(tri.iter().copied().filter(|&o| o != w));
        }
    }
    for list in around.values_mut() {
        list.sort_unstable();
        list.dedup();
    }
    for (&w, u) in &directions {
        vertices[w as usize] = add(centre, scale(*u, 0.1 * edge_length));
    }
    for _ in 0..30 {
        let next: Vec<(u32, [f64; 3])> = around
            .iter()
            .map(|(&w, nb)| {
                let s = nb.iter().fold([0.0; 3], |s, &o| add(s, vertices[o as usize]));
                (w, scale(s, 1.0 / nb.len().max(1) as f64))
            })
            .collect();
        for (w, p) in next {
            vertices[w as usize] = p;
        }
    }
    // Triangle order survives `new` and the renumbering; the new vertices stay the last three.
    let surgery = MultiMaterialMesh::new(vertices, triangles, materials)?.without_unused_vertices();
    let n = surgery.num_vertices();
    let new_vertices = [n - 3, n - 2, n - 1];
    // Untangling: Laplacian smoothing of the rings around the new face (the merge moved the
    // line's vertices by up to half its length, which can turn over the slivers next to it),
    // growing until no old triangle of the region is turned over and none is degenerate.
    let mut accepted = None;
    let mut last_problem = (0, 0);
    for (rings, sweeps) in [(2usize, 20usize), (3, 20), (5, 30), (8, 60)] {
        let mut mask = vec![false; n];
        let mut frontier: Vec<usize> = new_vertices.to_vec();
        for &w in &frontier {
            mask[w] = true;
        }
        for _ in 0..rings {
            let mut next = Vec::new();
            for &w in &frontier {
                for &t in surgery.topology().vertex_triangles(w as u32) {
                    for o in surgery.triangles()[t as usize] {
                        if !mask[o as usize] {
                            mask[o as usize] = true;
                            next.push(o as usize);
                        }
                    }
                }
            }
            frontier = next;
        }
        let mut smoothed = smooth_laplacian_where(&surgery, sweeps, 0.5, Some(&mask))?;
        // The new face must start with lines well above the collapse limit: scale it about its
        // centroid to a shortest side of 0.6 L.
        let mut y = smoothed.vertices().to_vec();
        let face = new_vertices.map(|w| y[w]);
        let middle = scale(add(add(face[0], face[1]), face[2]), 1.0 / 3.0);
        let shortest = (0..3).map(|i| norm(sub(face[i], face[(i + 1) % 3]))).fold(f64::INFINITY, f64::min);
        if shortest < 0.6 * edge_length && shortest > 0.0 {
            let grow = 0.6 * edge_length / shortest;
            for w in new_vertices {
                y[w] = add(middle, scale(sub(y[w], middle), grow));
            }
            smoothed = smoothed.with_vertices(y)?;
        }
        let y = smoothed.vertices();
        let tris = smoothed.triangles();
        let near = |t: usize| tris[t].iter().any(|&w| mask[w as usize]);
        let degenerate = (0..tris.len())
            .filter(|&t| near(t))
            .filter(|&t| {
                let [p0, p1, p2] = tris[t].map(|i| y[i as usize]);
                triangle_quality(p0, p1, p2) < 1e-3
            })
            .count();
        // No fold: the two triangles of an interface edge in the region make a dihedral angle
        // below 120°.
        let st = smoothed.topology();
        let folds = (0..st.edges.len())
            .filter(|&e| {
                let et = st.edge_triangles(e as u32);
                if et.len() != 2 || st.triangle_interface[et[0] as usize] != st.triangle_interface[et[1] as usize] {
                    return false;
                }
                let (t1, t2) = (et[0] as usize, et[1] as usize);
                let (n1, n2) = (normal(y, tris[t1]), normal(y, tris[t2]));
                (near(t1) || near(t2)) && dot(n1, n2) < -0.5 * norm(n1) * norm(n2)
            })
            .count();
        last_problem = (degenerate, folds);
        // (Accepting the folds left after the widest smoothing was measured worse: such runs
        // end unconverged.)
        let ok = degenerate == 0 && folds == 0;
        if ok {
            accepted = Some(smoothed);
            break;
        }
    }
    let Some(out) = accepted else {
        return Err(fail(
            &lm,
            format!(
                "no smoothing of the neighbourhood untangles it ({} degenerate triangles, {} folded edges left)",
                last_problem.0, last_problem.1
            ),
        ));
    };
    let report = out.validate();
    if !report.is_valid() {
        let first = report.violations.iter().find(|v| !v.is_warning()).map(|v| v.to_string()).unwrap_or_default();
        return Err(fail(&lm, format!("the result is invalid: {first}")));
    }
    if report.violations.iter().filter(|v| v.is_warning()).count() > warnings_before {
        return Err(fail(&lm, "the result has new non-manifold edges"));
    }
    let mut quads: Vec<Vec<Label>> = out.topology().points.iter().map(|p| p.materials.clone()).collect();
    quads.sort();
    for [m, n] in cell_pairs {
        let mut want = vec![m, n, d, e];
        want.sort_unstable();
        if quads.binary_search(&want).is_err() {
            return Err(fail(&lm, format!("the result lacks the quadruple point {want:?}")));
        }
    }
    let record = TransitionRecord { removed_line: lm, new_contact: pair(d, e), line_length: length, iteration: 0, resampled: false };
    Ok((out, record))
}
