//! Contact angles at junction edges (SN eq. 10) and their per-line averages (SN §A.4.4).
//!
//! Around a junction edge, each incident triangle is a half-plane. In the plane orthogonal to
//! the edge each half-plane has a direction; sorted by polar angle, two consecutive half-planes
//! bound one region (the material their pairs share), and the region's **interior dihedral
//! angle** θ is the polar angle between them. The θ of all regions around an edge sum to 2π.
//! This is eq. 10's `α_ab = arccos(n_ac · n_bc)` made unambiguous: arccos cannot tell θ from
//! 2π − θ, which matters whenever a region (often the medium) spans more than 180°.
//! In the SN's notation, `α_ab` (the angle facing interface ab) is θ of the third region c.
//!
//! Two estimators of each half-plane's direction are computed:
//! - **first ring** (SN eq. 10): the direction to the triangle's own opposite vertex. On a curved
//!   interface this chord deviates from the tangent by about `κ r / 2` (`r` its distance from the
//!   edge): a first-order error in the mesh size;
//! - **extrapolated**: the polar angle `φ(r)` of the first-ring vertex and of the second-ring
//!   vertices of the same interface (the triangles across the first-ring triangle's other two
//!   edges) fitted by a line `φ(r) = φ₀ + a r` in least squares, and `φ₀` taken. For a circle
//!   `φ(r) = φ₀ + arcsin(κ r / 2)`, so the fit removes the first-order term. Where no second-ring
//!   vertex exists (open boundary, another junction) the first-ring direction is kept.

use crate::core::vector::*;
use crate::core::Label;
use crate::mesh::MultiMaterialMesh;
use rayon::prelude::*;
use std::f64::consts::TAU;

/// Region angles around one junction edge.
#[derive(Debug, Clone, PartialEq)]
pub struct EdgeAngles {
    /// Edge index into `topology().edges`.
    pub edge: u32,
    /// `(material, θ)` for each region around the edge, ascending material, from the first-ring
    /// directions (SN eq. 10). Empty when the triangles around the edge do not bound one region
    /// each (a malformed neighbourhood).
    pub regions: Vec<(Label, f64)>,
    /// The same from the extrapolated directions (see the module documentation); empty likewise.
    pub regions_extrapolated: Vec<(Label, f64)>,
}

/// Which half-plane directions the per-line angles use.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum AngleEstimator {
    /// Direction to each triangle's opposite vertex (SN eq. 10; first order in the mesh size).
    /// The default: on meshes of label images the second ring carries the digitisation noise,
    /// which extrapolation amplifies (measured in docs/design.md, "Architecture as built").
    #[default]
    FirstRing,
    /// First- and second-ring vertices extrapolated to the edge (second order): far better on
    /// smooth meshes (analytic shapes, simulated foams), worse on noisy ones.
    Extrapolated,
}

/// Mean region angles along one junction line.
#[derive(Debug, Clone, PartialEq)]
pub struct LineAngles {
    /// The line's materials, ascending (same order as `mean` and `length_weighted`).
    pub materials: Vec<Label>,
    /// Plain mean of θ over the line's edges, per material (SN §A.4.4). Empty when no edge of
    /// the line has a well-formed neighbourhood (`edges_used == 0`).
    pub mean: Vec<f64>,
    /// Mean of θ weighted by edge length, per material.
    pub length_weighted: Vec<f64>,
    /// Plain mean over the line's edges of the extrapolated angles, per material; empty likewise.
    pub extrapolated: Vec<f64>,
    /// Number of edges that entered the means.
    pub edges_used: usize,
}

impl LineAngles {
    /// The plain per-edge means of the chosen estimator.
    pub fn means(&self, estimator: AngleEstimator) -> &[f64] {
        match estimator {
            AngleEstimator::FirstRing => &self.mean,
            AngleEstimator::Extrapolated => &self.extrapolated,
        }
    }
}

/// Region angles around every junction edge at positions `x`, in the order of
/// `topology().junction_edges`.
pub fn junction_edge_angles(mesh: &MultiMaterialMesh, x: &[[f64; 3]]) -> Vec<EdgeAngles> {
    let topo = mesh.topology();
    let on_junction = topo.junction_vertex_mask();
    let curvature = junction_edge_curvatures(mesh, x);
    topo.junction_edges
        .par_iter()
        .zip(curvature.par_iter())
        .map(|(&e, &k)| edge_angles(mesh, x, e, &on_junction, k))
        .collect()
}

/// Curvature vector of the junction line at every junction edge (order of
/// `topology().junction_edges`): the mean of the discrete curvature vectors
/// `k = (t_out − t_in) / (½(|e_in| + |e_out|))` at the edge's two vertices along its line. Zero
/// at the ends of open lines and on branching lines. `x` are the vertex positions.
pub fn junction_edge_curvatures(mesh: &MultiMaterialMesh, x: &[[f64; 3]]) -> Vec<[f64; 3]> {
    let topo = mesh.topology();
    let mut out = vec![[0.0; 3]; topo.junction_edges.len()];
    for line in &topo.lines {
        let n = line.vertices.len();
        if n < 3 || line.edges.len() + usize::from(!line.closed) != n {
            continue;
        }
        let at = |i: usize| x[line.vertices[i] as usize];
        let k_vertex = |i: usize| -> [f64; 3] {
            if !line.closed && (i == 0 || i + 1 == n) {
                return [0.0; 3];
            }
            let (p, q, r) = (at((i + n - 1) % n), at(i), at((i + 1) % n));
            let (l_in, l_out) = (norm(sub(q, p)), norm(sub(r, q)));
            if l_in == 0.0 || l_out == 0.0 {
                return [0.0; 3];
            }
            scale(sub(scale(sub(r, q), 1.0 / l_out), scale(sub(q, p), 1.0 / l_in)), 2.0 / (l_in + l_out))
        };
        for (i, &e) in line.edges.iter().enumerate() {
            if let Ok(pos) = topo.junction_edges.binary_search(&e) {
                out[pos] = scale(add(k_vertex(i), k_vertex((i + 1) % n)), 0.5);
            }
        }
    }
    out
}

/// Region angles around edge `e` at positions `x` (see the module documentation).
/// `on_junction` is [`Topology::junction_vertex_mask`](crate::mesh::Topology::junction_vertex_mask).
/// `line_curvature` is the junction line's curvature vector at the edge
/// ([`junction_edge_curvatures`]; zero when unknown).
pub fn edge_angles(mesh: &MultiMaterialMesh, x: &[[f64; 3]], e: u32, on_junction: &[bool], line_curvature: [f64; 3]) -> EdgeAngles {
    let topo = mesh.topology();
    let tris = mesh.triangles();
    let mats = mesh.materials();
    let [u, v] = topo.edges[e as usize];
    let (xu, xv) = (x[u as usize], x[v as usize]);
    let axis = normalize(sub(xv, xu));
    let mid = scale(add(xu, xv), 0.5);
    let k_perp = sub(line_curvature, scale(axis, dot(line_curvature, axis)));
    let around = topo.edge_triangles(e);
    let mut e1 = [0.0; 3];
    let mut e2 = [0.0; 3];
    // (first-ring φ, extrapolated φ, triangle)
    let mut directions: Vec<(f64, f64, u32)> = Vec::with_capacity(around.len());
    for (i, &t) in around.iter().enumerate() {
        let w = tris[t as usize].into_iter().find(|&p| p != u && p != v).unwrap_or(u);
        let d = sub(x[w as usize], xu);
        let dir = normalize(sub(d, scale(axis, dot(d, axis))));
        if i == 0 {
            e1 = dir;
            e2 = cross(axis, e1);
        }
        // (distance from the junction curve, polar angle, |axial offset| from the edge midpoint).
        // The curve near the edge is the arc through its two ends with the line's curvature:
        // at axial offset a it lies ½(ℓ²/4 − a²) away from the chord, on the side opposite to
        // the curvature vector k (the chord cuts inside the arc; ℓ is the edge length). Measuring
        // from the arc rather than the chord keeps the junction's own bending out of the angles.
        let half_len2 = 0.25 * dot(sub(xv, xu), sub(xv, xu));
        let polar = |p: [f64; 3]| {
            let d = sub(p, mid);
            let along = dot(d, axis);
            let curve = scale(k_perp, -0.5 * (half_len2 - along * along));
            let d = sub(sub(d, scale(axis, along)), curve);
            (norm(d), dot(d, e2).atan2(dot(d, e1)), along.abs())
        };
        let phi = dot(dir, e2).atan2(dot(dir, e1)).rem_euclid(TAU);
        let (r1, phi1, _) = polar(x[w as usize]);
        // Second-ring samples: the neighbours of w in the same interface, off the junctions.
        let m = topo.triangle_interface[t as usize];
        let mut samples = vec![(r1, 0.0)];
        for &s in topo.vertex_triangles(w) {
            if topo.triangle_interface[s as usize] != m {
                continue;
            }
            for q in tris[s as usize] {
                if q == w || on_junction[q as usize] || samples.len() > 16 {
                    continue;
                }
                let (r, ph, along) = polar(x[q as usize]);
                // Only samples roughly across from the edge: beside it, the junction line's own
                // curvature shifts the polar angle by as much as the effect being removed.
                if along > 0.5 * r || r < 1.2 * r1 {
                    continue;
                }
                let dphi = (ph - phi1 + std::f64::consts::PI).rem_euclid(TAU) - std::f64::consts::PI;
                samples.push((r, dphi));
            }
        }
        samples.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
        samples.dedup();
        let extrapolated = (phi1 + linear_intercept(&samples).unwrap_or(0.0)).rem_euclid(TAU);
        directions.push((phi, extrapolated, t));
    }
    let first: Vec<(f64, u32)> = directions.iter().map(|d| (d.0, d.2)).collect();
    let extra: Vec<(f64, u32)> = directions.iter().map(|d| (d.1, d.2)).collect();
    EdgeAngles { edge: e, regions: regions_from(first, mats), regions_extrapolated: regions_from(extra, mats) }
}

/// Intercept at `r = 0` of the least-squares line through `(r, y)` samples; `None` when fewer
/// than two distinct radii are available.
fn linear_intercept(samples: &[(f64, f64)]) -> Option<f64> {
    if samples.len() < 2 {
        return None;
    }
    let n = samples.len() as f64;
    let (sr, sy) = samples.iter().fold((0.0, 0.0), |a, s| (a.0 + s.0, a.1 + s.1));
    let (mr, my) = (sr / n, sy / n);
    let (srr, sry) = samples.iter().fold((0.0, 0.0), |a, s| (a.0 + (s.0 - mr) * (s.0 - mr), a.1 + (s.0 - mr) * (s.1 - my)));
    if srr <= 1e-12 * mr * mr {
        return None;
    }
    let slope = sry / srr;
    Some(my - slope * mr)
}

/// Regions between consecutive half-planes sorted by polar angle.
pub(crate) fn regions_from(mut directions: Vec<(f64, u32)>, mats: &[[Label; 2]]) -> Vec<(Label, f64)> {
    directions.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    let n = directions.len();
    let mut regions = Vec::with_capacity(n);
    for i in 0..n {
        let (phi0, t0) = directions[i];
        let (phi1, t1) = directions[(i + 1) % n];
        let theta = if i + 1 == n { TAU - phi0 + phi1 } else { phi1 - phi0 };
        let [a0, b0] = mats[t0 as usize];
        let [a1, b1] = mats[t1 as usize];
        let shared: Vec<Label> = [a0, b0].into_iter().filter(|m| *m == a1 || *m == b1).collect();
        if shared.len() != 1 {
            return Vec::new();
        }
        regions.push((shared[0], theta));
    }
    regions.sort_by_key(|r| r.0);
    if regions.windows(2).any(|w| w[0].0 == w[1].0) {
        // A material appearing twice around an edge is not a junction of distinct regions.
        return Vec::new();
    }
    regions
}

/// Per-line averages of the edge angles: plain mean and edge-length-weighted mean (edge lengths
/// at positions `x`). Edges with a vertex on a crop face (the image border,
/// [`MultiMaterialMesh::crop_face_vertices`]) are left out: the border closes the cells there.
pub fn line_angles(mesh: &MultiMaterialMesh, x: &[[f64; 3]], edge_angles: &[EdgeAngles]) -> Vec<LineAngles> {
    let topo = mesh.topology();
    let position = |e: u32| topo.junction_edges.binary_search(&e).ok();
    let on_crop_face = mesh.crop_face_vertices();
    topo.lines
        .par_iter()
        .map(|line| {
            let k = line.materials.len();
            let mut sum = vec![0.0; k];
            let mut esum = vec![0.0; k];
            let mut eused = 0usize;
            let mut wsum = vec![0.0; k];
            let mut total_w = 0.0;
            let mut used = 0usize;
            for &e in &line.edges {
                let Some(p) = position(e) else { continue };
                if topo.edges[e as usize].iter().any(|&v| on_crop_face[v as usize]) {
                    continue;
                }
                let ea = &edge_angles[p];
                if ea.regions.len() != k || ea.regions.iter().zip(&line.materials).any(|(r, m)| r.0 != *m) {
                    continue;
                }
                let [a, b] = topo.edges[e as usize];
                let w = norm(sub(x[a as usize], x[b as usize]));
                for (i, r) in ea.regions.iter().enumerate() {
                    sum[i] += r.1;
                    wsum[i] += w * r.1;
                }
                total_w += w;
                used += 1;
                if ea.regions_extrapolated.len() == k
                    && ea.regions_extrapolated.iter().zip(&line.materials).all(|(r, m)| r.0 == *m)
                {
                    for (i, r) in ea.regions_extrapolated.iter().enumerate() {
                        esum[i] += r.1;
                    }
                    eused += 1;
                }
            }
            let extrapolated = if eused > 0 { esum.iter().map(|s| s / eused as f64).collect() } else { Vec::new() };
            // A line with no usable edge gets empty means, never NaN.
            let (mean, length_weighted) = if used > 0 && total_w > 0.0 {
                (sum.iter().map(|s| s / used as f64).collect(), wsum.iter().map(|s| s / total_w).collect())
            } else {
                (Vec::new(), Vec::new())
            };
            LineAngles { materials: line.materials.clone(), mean, length_weighted, extrapolated, edges_used: used }
        })
        .collect()
}
