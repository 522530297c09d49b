//! Mesh maintenance during the relaxation, without topology change: the cells,
//! interfaces and junction lines keep their connectivity; only the triangulation inside them
//! changes.
//!
//! Each vertex lies in one *stratum*: the inside of one interface, the inside of one simple
//! junction line, or a fixed vertex (a junction point, or any vertex of an ambiguous
//! neighbourhood). A pass performs, in rounds of independent operations (no two operations of one
//! batch touch the same triangle or one-ring, so each is checked on the unmodified mesh):
//! 1. **splits** of edges longer than `split_above · L` (any edge; a junction edge's midpoint
//!    becomes a line vertex, so junction lines are re-sampled);
//! 2. **collapses** of edges shorter than `collapse_below · L`, removing an interface vertex into
//!    any neighbour or a line vertex into its neighbour along the same line, under the link
//!    condition (the common neighbours of the two ends are exactly the apexes of the edge's
//!    triangles) and with no triangle turning over or becoming worse than quality 0.1;
//! 3. **flips** of interface edges (two triangles of one interface, not a junction edge) that
//!    violate the Delaunay criterion, where the two triangles are nearly coplanar;
//! 4. **tangential relaxation**: an interface vertex moves towards the centroid of its neighbours
//!    within its tangent plane, a line vertex towards the midpoint of its two line neighbours
//!    along the line's tangent; junction points do not move.
//!
//! `L` is the target edge length. A junction line shorter than `min_line_length · L` means the
//! line is shrinking towards zero (a topological transition is needed): the pass stops with
//! [`SimError::JunctionCollapse`] rather than produce an invalid shape (the relaxation checks
//! first and hands the mesh to [`super::transition`] through
//! [`super::RelaxOutcome::LineCollapse`]).

use super::SimError;
use crate::core::vector::*;
use crate::mesh::MultiMaterialMesh;
use rayon::prelude::*;
use std::collections::HashSet;

/// Options of a remeshing pass.
#[derive(Debug, Clone, PartialEq)]
pub struct RemeshOptions {
    /// Target edge length `L`; `None` takes the mean edge length of the mesh being relaxed.
    pub target_edge_length: Option<f64>,
    /// Split edges longer than this multiple of `L` (default 4/3).
    pub split_above: f64,
    /// Collapse edges shorter than this multiple of `L` (default 0.6).
    pub collapse_below: f64,
    /// Rounds of split / collapse / flip batches per pass (default 3).
    pub rounds: usize,
    /// Tangential relaxation sweeps per pass (default 3) and their step (default 0.5).
    pub smoothing_sweeps: usize,
    /// See `smoothing_sweeps`: the step of each Jacobi sweep towards the tangential target (default
    /// 0.5).
    pub smoothing_step: f64,
    /// Error out when a junction line is shorter than this multiple of `L` (default 0.3).
    pub min_line_length: f64,
}

impl Default for RemeshOptions {
    fn default() -> Self {
        Self {
            target_edge_length: None,
            split_above: 4.0 / 3.0,
            collapse_below: 0.6,
            rounds: 3,
            smoothing_sweeps: 3,
            smoothing_step: 0.5,
            min_line_length: 0.3,
        }
    }
}

/// What one pass did.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RemeshReport {
    /// Edges split.
    pub splits: usize,
    /// Edges collapsed.
    pub collapses: usize,
    /// Edges flipped.
    pub flips: usize,
    /// Smallest triangle quality after the pass (see [`triangle_quality`]).
    pub min_quality: f64,
    /// True when the pass produced an invalid mesh and was discarded.
    pub discarded: bool,
}

/// Triangle quality `q = 4√3 A / (ℓ₁² + ℓ₂² + ℓ₃²)`: 1 for an equilateral triangle, 0 for a
/// degenerate one.
pub fn triangle_quality(a: [f64; 3], b: [f64; 3], c: [f64; 3]) -> f64 {
    let area = 0.5 * norm(cross(sub(b, a), sub(c, a)));
    let s = dot(sub(b, a), sub(b, a)) + dot(sub(c, b), sub(c, b)) + dot(sub(a, c), sub(a, c));
    if s > 0.0 { 4.0 * 3f64.sqrt() * area / s } else { 0.0 }
}

/// Smallest triangle quality of a mesh.
pub fn min_quality(mesh: &MultiMaterialMesh) -> f64 {
    let x = mesh.vertices();
    mesh.triangles()
        .par_iter()
        .map(|t| triangle_quality(x[t[0] as usize], x[t[1] as usize], x[t[2] as usize]))
        .reduce(|| 1.0, f64::min)
}

/// The stratum of a vertex.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Stratum {
    Surface(u32),
    Line(u32),
    Fixed,
}

pub(crate) fn strata(mesh: &MultiMaterialMesh) -> Vec<Stratum> {
    let topo = mesh.topology();
    let n = mesh.num_vertices();
    // Interface vertices first; a vertex touching several interfaces is decided by the lines
    // (or ends up fixed when no simple triple line claims it).
    let mut s: Vec<Option<Stratum>> = vec![None; n];
    for (v, slot) in s.iter_mut().enumerate() {
        let tris = topo.vertex_triangles(v as u32);
        if let Some(&t0) = tris.first() {
            let m = topo.triangle_interface[t0 as usize];
            if tris.iter().all(|&t| topo.triangle_interface[t as usize] == m) {
                *slot = Some(Stratum::Surface(m));
            }
        }
    }
    for (l, line) in topo.lines.iter().enumerate() {
        for &e in &line.edges {
            for v in topo.edges[e as usize] {
                let slot = &mut s[v as usize];
                *slot = Some(match *slot {
                    Some(Stratum::Line(other)) if other != l as u32 => Stratum::Fixed,
                    Some(Stratum::Fixed) => Stratum::Fixed,
                    _ if !line.is_simple() || !line.is_triple() => Stratum::Fixed,
                    _ => Stratum::Line(l as u32),
                });
            }
        }
    }
    for &e in &topo.nonmanifold_interface_edges {
        for v in topo.edges[e as usize] {
            s[v as usize] = Some(Stratum::Fixed);
        }
    }
    for p in &topo.points {
        s[p.vertex as usize] = Some(Stratum::Fixed);
    }
    s.into_iter().map(|x| x.unwrap_or(Stratum::Fixed)).collect()
}

fn neighbours(mesh: &MultiMaterialMesh, v: u32) -> Vec<u32> {
    let mut out: Vec<u32> = mesh
        .topology()
        .vertex_triangles(v)
        .iter()
        .flat_map(|&t| mesh.triangles()[t as usize])
        .filter(|&w| w != v)
        .collect();
    out.sort_unstable();
    out.dedup();
    out
}

fn edge_length(x: &[[f64; 3]], e: [u32; 2]) -> f64 {
    norm(sub(x[e[0] as usize], x[e[1] as usize]))
}

/// Fails with [`SimError::JunctionCollapse`] when a junction line is shorter than `limit`.
pub(crate) fn check_line_lengths(mesh: &MultiMaterialMesh, limit: f64) -> Result<(), SimError> {
    match shortest_line_below(mesh, limit) {
        Some((line, length)) => {
            let materials = mesh.topology().lines[line].materials.clone();
            Err(SimError::JunctionCollapse { materials, length, limit })
        }
        None => Ok(()),
    }
}

/// Length `Σ |edge|` of junction line `line` (an index into `topology().lines`).
pub fn line_length(mesh: &MultiMaterialMesh, line: usize) -> f64 {
    let topo = mesh.topology();
    topo.lines[line].edges.iter().map(|&e| edge_length(mesh.vertices(), topo.edges[e as usize])).sum()
}

/// The shortest junction line (index into `topology().lines`, and its length `Σ |edge|`) when
/// it is shorter than `limit`; ties go to the lower index.
pub(crate) fn shortest_line_below(mesh: &MultiMaterialMesh, limit: f64) -> Option<(usize, f64)> {
    let mut best: Option<(usize, f64)> = None;
    for l in 0..mesh.topology().lines.len() {
        let length = line_length(mesh, l);
        if length < limit && best.is_none_or(|b| length < b.1) {
            best = Some((l, length));
        }
    }
    best
}

/// One remeshing pass (module documentation). Returns the new mesh and what was done. A pass
/// whose result would fail [`MultiMaterialMesh::validate`] is discarded (the input is returned
/// with an empty report), so the relaxation never continues from an invalid mesh.
pub fn remesh(mesh: &MultiMaterialMesh, options: &RemeshOptions) -> Result<(MultiMaterialMesh, RemeshReport), SimError> {
    let target = options.target_edge_length.unwrap_or_else(|| crate::geometry::MeshGeometry::new(mesh).mean_edge_length());
    if !(target.is_finite() && target > 0.0) {
        return Err(SimError::InvalidMesh(format!("target edge length {target} must be finite and > 0")));
    }
    check_line_lengths(mesh, options.min_line_length * target)?;
    let mut report = RemeshReport::default();
    let mut current = mesh.clone();
    for _ in 0..options.rounds {
        let (m, n) = split_long_edges(&current, options.split_above * target)?;
        current = m;
        report.splits += n;
        let (m, n) = collapse_short_edges(&current, options.collapse_below * target, options.split_above * target)?;
        current = m;
        report.collapses += n;
        let (m, n) = flip_edges(&current)?;
        current = m;
        report.flips += n;
    }
    current = smooth_tangentially(&current, options.smoothing_sweeps, options.smoothing_step)?;
    if !current.validate().is_valid() {
        return Ok((mesh.clone(), RemeshReport { min_quality: min_quality(mesh), discarded: true, ..RemeshReport::default() }));
    }
    report.min_quality = min_quality(&current);
    Ok((current, report))
}

/// Splits, longest first, every edge longer than `limit` whose triangles are not already split
/// in this batch; each incident triangle `(p, q, r)` of edge `pq` becomes `(p, m, r)`, `(m, q, r)`.
fn split_long_edges(mesh: &MultiMaterialMesh, limit: f64) -> Result<(MultiMaterialMesh, usize), SimError> {
    let topo = mesh.topology();
    let x = mesh.vertices();
    // Bridges: interface edges joining two junction vertices. A triangle with three junction
    // vertices flattens as its lines straighten, so every bridge is split, giving the triangle
    // an interface vertex that can move. Bridges are ranked after the long edges.
    let on_junction = topo.junction_vertex_mask();
    let mut candidates: Vec<(f64, u32)> = topo
        .edges
        .iter()
        .enumerate()
        .filter_map(|(e, &uv)| {
            let len = edge_length(x, uv);
            let bridge = topo.edge_line[e] == u32::MAX
                && on_junction[uv[0] as usize]
                && on_junction[uv[1] as usize]
                && len > 1e-3 * limit;
            if len > limit {
                Some((len, e as u32))
            } else if bridge {
                Some((len - limit, e as u32))
            } else {
                None
            }
        })
        .collect();
    if candidates.is_empty() {
        return Ok((mesh.clone(), 0));
    }
    candidates.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
    split_edges(mesh, candidates.into_iter().map(|c| c.1))
}

/// Splits the given edges (indices into `topology().edges`) at their midpoints, in order,
/// skipping an edge whose triangles are already split in this batch; returns the mesh and the
/// number of splits. Vertex indices are kept (midpoints are appended).
pub(crate) fn split_edges(
    mesh: &MultiMaterialMesh,
    candidates: impl IntoIterator<Item = u32>,
) -> Result<(MultiMaterialMesh, usize), SimError> {
    let topo = mesh.topology();
    let x = mesh.vertices();
    let mut taken = vec![u32::MAX; mesh.num_triangles()]; // the splitting midpoint per triangle
    let mut which_edge = vec![[0u32; 2]; mesh.num_triangles()];
    let mut vertices = x.to_vec();
    let mut count = 0;
    for e in candidates {
        let tris = topo.edge_triangles(e);
        if tris.iter().any(|&t| taken[t as usize] != u32::MAX) {
            continue;
        }
        let [u, v] = topo.edges[e as usize];
        vertices.push(scale(add(x[u as usize], x[v as usize]), 0.5));
        let m = (vertices.len() - 1) as u32;
        for &t in tris {
            taken[t as usize] = m;
            which_edge[t as usize] = [u, v];
        }
        count += 1;
    }
    let mut triangles = Vec::with_capacity(mesh.num_triangles() + 4 * count);
    let mut materials = Vec::with_capacity(triangles.capacity());
    for (t, (&tri, &mat)) in mesh.triangles().iter().zip(mesh.materials()).enumerate() {
        let m = taken[t];
        if m == u32::MAX {
            triangles.push(tri);
            materials.push(mat);
            continue;
        }
        let [u, v] = which_edge[t];
        // Rotate so the split edge is (tri[0], tri[1]) in the triangle's own order.
        let k = (0..3).find(|&k| {
            let (p, q) = (tri[k], tri[(k + 1) % 3]);
            (p == u && q == v) || (p == v && q == u)
        });
        let Some(k) = k else {
            triangles.push(tri);
            materials.push(mat);
            continue;
        };
        let (p, q, r) = (tri[k], tri[(k + 1) % 3], tri[(k + 2) % 3]);
        triangles.push([p, m, r]);
        triangles.push([m, q, r]);
        materials.push(mat);
        materials.push(mat);
    }
    Ok((MultiMaterialMesh::new(vertices, triangles, materials)?, count))
}

/// Collapses, shortest first, edges shorter than `limit` under the checks of the module
/// documentation; new edges must stay shorter than `max_new_edge`.
fn collapse_short_edges(
    mesh: &MultiMaterialMesh,
    limit: f64,
    max_new_edge: f64,
) -> Result<(MultiMaterialMesh, usize), SimError> {
    let topo = mesh.topology();
    let x = mesh.vertices();
    let tris = mesh.triangles();
    let mut candidates: Vec<(f64, u32)> = topo
        .edges
        .iter()
        .enumerate()
        .map(|(e, &uv)| (edge_length(x, uv), e as u32))
        .filter(|c| c.0 < limit)
        .collect();
    if candidates.is_empty() {
        return Ok((mesh.clone(), 0));
    }
    candidates.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    let strata = strata(mesh);
    let mut locked = vec![false; mesh.num_vertices()];
    let mut target = vec![u32::MAX; mesh.num_vertices()];
    let mut count = 0;
    for (_, e) in candidates {
        let [a, b] = topo.edges[e as usize];
        if locked[a as usize] || locked[b as usize] {
            continue;
        }
        let line_of_edge = topo.edge_line[e as usize];
        for (u, v) in [(a, b), (b, a)] {
            let allowed = match strata[u as usize] {
                Stratum::Surface(_) => true,
                Stratum::Line(l) => line_of_edge == l && topo.lines[l as usize].edges.len() > 2,
                Stratum::Fixed => false,
            };
            if !allowed {
                continue;
            }
            let nu = neighbours(mesh, u);
            let nv = neighbours(mesh, v);
            let mut apexes: Vec<u32> = topo
                .edge_triangles(e)
                .iter()
                .filter_map(|&t| tris[t as usize].into_iter().find(|&w| w != u && w != v))
                .collect();
            apexes.sort_unstable();
            apexes.dedup();
            let common: Vec<u32> = nu.iter().copied().filter(|w| nv.binary_search(w).is_ok()).collect();
            if common != apexes {
                continue;
            }
            let xv = x[v as usize];
            let v_junction = !matches!(strata[v as usize], Stratum::Surface(_));
            let ok = topo.vertex_triangles(u).iter().all(|&t| {
                let tri = tris[t as usize];
                if tri.contains(&v) {
                    return true;
                }
                // No triangle with three junction vertices (see the bridges of the splits).
                if v_junction && tri.iter().all(|&w| w == u || !matches!(strata[w as usize], Stratum::Surface(_))) {
                    return false;
                }
                let old = tri.map(|i| x[i as usize]);
                let new = tri.map(|i| if i == u { xv } else { x[i as usize] });
                let n_old = cross(sub(old[1], old[0]), sub(old[2], old[0]));
                let n_new = cross(sub(new[1], new[0]), sub(new[2], new[0]));
                let q_new = triangle_quality(new[0], new[1], new[2]);
                dot(n_old, n_new) > 0.0
                    && (q_new > 0.1 || q_new >= triangle_quality(old[0], old[1], old[2]))
                    && tri.iter().all(|&w| w == u || norm(sub(x[w as usize], xv)) < max_new_edge)
            });
            if !ok {
                continue;
            }
            target[u as usize] = v;
            for w in nu.iter().chain(nv.iter()).chain([u, v].iter()) {
                locked[*w as usize] = true;
            }
            count += 1;
            break;
        }
    }
    if count == 0 {
        return Ok((mesh.clone(), 0));
    }
    let map = |i: u32| if target[i as usize] != u32::MAX { target[i as usize] } else { i };
    let mut triangles = Vec::with_capacity(mesh.num_triangles());
    let mut materials = Vec::with_capacity(mesh.num_triangles());
    for (&tri, &mat) in tris.iter().zip(mesh.materials()) {
        let t = tri.map(map);
        if t[0] == t[1] || t[1] == t[2] || t[0] == t[2] {
            continue;
        }
        triangles.push(t);
        materials.push(mat);
    }
    let out = MultiMaterialMesh::new(x.to_vec(), triangles, materials)?.without_unused_vertices();
    Ok((out, count))
}

/// Flips non-Delaunay interface edges between nearly coplanar triangles (module documentation).
fn flip_edges(mesh: &MultiMaterialMesh) -> Result<(MultiMaterialMesh, usize), SimError> {
    let topo = mesh.topology();
    let x = mesh.vertices();
    let mut triangles = mesh.triangles().to_vec();
    let mut touched = vec![false; triangles.len()];
    let mut created: HashSet<[u32; 2]> = HashSet::new();
    let on_junction = topo.junction_vertex_mask();
    let mut count = 0;
    let angle = |p: [f64; 3], q: [f64; 3], r: [f64; 3]| {
        // angle at p in triangle (p, q, r)
        let (a, b) = (sub(q, p), sub(r, p));
        norm(cross(a, b)).atan2(dot(a, b))
    };
    for (e, &[u, v]) in topo.edges.iter().enumerate() {
        let et = topo.edge_triangles(e as u32);
        if et.len() != 2 || topo.edge_line[e] != u32::MAX {
            continue;
        }
        let (t1, t2) = (et[0] as usize, et[1] as usize);
        if touched[t1] || touched[t2] || topo.triangle_interface[t1] != topo.triangle_interface[t2] {
            continue;
        }
        // Orient: t1 = (p, q, a) with p→q along its winding, t2 = (q, p, b).
        let tri1 = triangles[t1];
        let k = (0..3).find(|&k| tri1[k] == u && tri1[(k + 1) % 3] == v || tri1[k] == v && tri1[(k + 1) % 3] == u);
        let Some(k) = k else { continue };
        let (p, q, a) = (tri1[k], tri1[(k + 1) % 3], tri1[(k + 2) % 3]);
        let tri2 = triangles[t2];
        let Some(b) = tri2.into_iter().find(|&w| w != p && w != q) else { continue };
        let k2 = (0..3).find(|&k| tri2[k] == q && tri2[(k + 1) % 3] == p);
        if k2.is_none() || a == b {
            continue;
        }
        if topo.vertex_triangles(p).len() <= 3 || topo.vertex_triangles(q).len() <= 3 {
            continue;
        }
        let key = [a.min(b), a.max(b)];
        if on_junction[a as usize] && on_junction[b as usize] {
            continue; // would create a bridge
        }
        if created.contains(&key) || neighbours(mesh, a).binary_search(&b).is_ok() {
            continue;
        }
        let [xp, xq, xa, xb] = [p, q, a, b].map(|i| x[i as usize]);
        if angle(xa, xp, xq) + angle(xb, xq, xp) <= std::f64::consts::PI + 1e-9 {
            continue;
        }
        let n1 = cross(sub(xq, xp), sub(xa, xp));
        let n2 = cross(sub(xp, xq), sub(xb, xq));
        if dot(n1, n2) < 0.95 * norm(n1) * norm(n2) {
            continue;
        }
        let new1 = [p, b, a];
        let new2 = [q, a, b];
        let nsum = add(n1, n2);
        let good = [new1, new2].iter().all(|t| {
            let [r, s, w] = t.map(|i| x[i as usize]);
            dot(cross(sub(s, r), sub(w, r)), nsum) > 0.0
        });
        let q_old = triangle_quality(xp, xq, xa).min(triangle_quality(xq, xp, xb));
        let q_new = triangle_quality(xp, xb, xa).min(triangle_quality(xq, xa, xb));
        if !good || q_new <= q_old {
            continue;
        }
        triangles[t1] = new1;
        triangles[t2] = new2;
        touched[t1] = true;
        touched[t2] = true;
        created.insert(key);
        count += 1;
    }
    if count == 0 {
        return Ok((mesh.clone(), 0));
    }
    Ok((MultiMaterialMesh::new(x.to_vec(), triangles, mesh.materials().to_vec())?, count))
}

/// Tangential relaxation sweeps (Jacobi, so parallel and deterministic); see the module docs.
fn smooth_tangentially(mesh: &MultiMaterialMesh, sweeps: usize, step: f64) -> Result<MultiMaterialMesh, SimError> {
    let topo = mesh.topology();
    let strata = strata(mesh);
    let tris = mesh.triangles();
    let line_nb = line_neighbours(mesh);
    let nbs: Vec<Vec<u32>> = (0..mesh.num_vertices() as u32).into_par_iter().map(|v| neighbours(mesh, v)).collect();
    let mut x = mesh.vertices().to_vec();
    for _ in 0..sweeps {
        let next: Vec<[f64; 3]> = (0..x.len())
            .into_par_iter()
            .map(|v| {
                let p = x[v];
                match strata[v] {
                    Stratum::Fixed => p,
                    Stratum::Line(_) => {
                        let [a, b] = line_nb[v];
                        if a == u32::MAX {
                            return p;
                        }
                        let (xa, xb) = (x[a as usize], x[b as usize]);
                        let t = normalize(sub(xb, xa));
                        let mid = scale(add(xa, xb), 0.5);
                        add(p, scale(t, step * dot(sub(mid, p), t)))
                    }
                    Stratum::Surface(_) => {
                        let nb = &nbs[v];
                        if nb.is_empty() {
                            return p;
                        }
                        let mut c = [0.0; 3];
                        for &w in nb {
                            c = add(c, x[w as usize]);
                        }
                        c = scale(c, 1.0 / nb.len() as f64);
                        let mut n = [0.0; 3];
                        for &t in topo.vertex_triangles(v as u32) {
                            let [a, b, cc] = tris[t as usize].map(|i| x[i as usize]);
                            n = add(n, cross(sub(b, a), sub(cc, a)));
                        }
                        let n = normalize(n);
                        let m = sub(c, p);
                        add(p, scale(sub(m, scale(n, dot(m, n))), step))
                    }
                }
            })
            .collect();
        x = next;
    }
    Ok(mesh.with_vertices(x)?)
}

/// Plain (not tangential) Laplacian smoothing by stratum, for initial meshes only: interface
/// vertices move towards the centroid of their neighbours, line vertices towards the midpoint of
/// their line neighbours, junction points towards the mean of their junction-edge neighbours.
/// It rounds off the lattice steps of a freshly built cluster; volumes shrink slightly, so
/// callers take target volumes after it.
pub fn smooth_laplacian(mesh: &MultiMaterialMesh, sweeps: usize, step: f64) -> Result<MultiMaterialMesh, SimError> {
    smooth_laplacian_where(mesh, sweeps, step, None)
}

/// [`smooth_laplacian`] moving only the vertices where `movable` is true (all when `None`); the
/// others stay fixed and act as the boundary (used to untangle a neighbourhood after a
/// topological transition).
pub fn smooth_laplacian_where(
    mesh: &MultiMaterialMesh,
    sweeps: usize,
    step: f64,
    movable: Option<&[bool]>,
) -> Result<MultiMaterialMesh, SimError> {
    let topo = mesh.topology();
    let strata = strata(mesh);
    let n = mesh.num_vertices();
    let mut junction_nb: Vec<Vec<u32>> = vec![Vec::new(); n];
    for &e in &topo.junction_edges {
        let [u, v] = topo.edges[e as usize];
        junction_nb[u as usize].push(v);
        junction_nb[v as usize].push(u);
    }
    let is_point: Vec<bool> = {
        let mut m = vec![false; n];
        for p in &topo.points {
            m[p.vertex as usize] = true;
        }
        m
    };
    let nbs: Vec<Vec<u32>> = (0..n as u32).into_par_iter().map(|v| neighbours(mesh, v)).collect();
    let mut x = mesh.vertices().to_vec();
    for _ in 0..sweeps {
        let next: Vec<[f64; 3]> = (0..n)
            .into_par_iter()
            .map(|v| {
                if movable.is_some_and(|m| !m[v]) {
                    return x[v];
                }
                let list: &[u32] = match strata[v] {
                    Stratum::Surface(_) => &nbs[v],
                    Stratum::Line(_) => &junction_nb[v],
                    Stratum::Fixed if is_point[v] => &junction_nb[v],
                    Stratum::Fixed => &[],
                };
                if list.is_empty() {
                    return x[v];
                }
                let mut c = [0.0; 3];
                for &w in list {
                    c = add(c, x[w as usize]);
                }
                c = scale(c, 1.0 / list.len() as f64);
                add(x[v], scale(sub(c, x[v]), step))
            })
            .collect();
        x = next;
    }
    Ok(mesh.with_vertices(x)?)
}

/// The two neighbours along its junction line of every inner vertex of a simple line
/// (`[u32::MAX; 2]` elsewhere).
pub(crate) fn line_neighbours(mesh: &MultiMaterialMesh) -> Vec<[u32; 2]> {
    let topo = mesh.topology();
    let mut line_nb = vec![[u32::MAX; 2]; mesh.num_vertices()];
    for line in &topo.lines {
        if !line.is_simple() {
            continue;
        }
        let vs = &line.vertices;
        let n = vs.len();
        for i in 0..n {
            let prev = if i > 0 { Some(vs[i - 1]) } else if line.closed { Some(vs[n - 1]) } else { None };
            let next = if i + 1 < n { Some(vs[i + 1]) } else if line.closed { Some(vs[0]) } else { None };
            if let (Some(a), Some(b)) = (prev, next) {
                line_nb[vs[i] as usize] = [a, b];
            }
        }
    }
    line_nb
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::builders::Doublet;

    /// On a doublet, junction-circle vertices are line vertices, all others interface vertices.
    #[test]
    fn strata_of_a_doublet() {
        let mesh = Doublet::symmetric(1.0, 0.5).mesh(12);
        let mask = mesh.topology().junction_vertex_mask();
        for (v, s) in strata(&mesh).iter().enumerate() {
            if mask[v] {
                assert_eq!(*s, Stratum::Line(0), "vertex {v}");
            } else {
                assert!(matches!(s, Stratum::Surface(_)), "vertex {v}");
            }
        }
    }
}
