//! Contact angles read beyond the junction's own distortion: each interface is fitted over an
//! annulus `[r₁, r₂]` around its junction line and the fitted curves are carried to the line.
//!
//! Why: on meshes of *segmented* images, the few voxels nearest a junction line carry the
//! segmentation's own prior (blurred membranes merge, the watershed bends the boundaries toward
//! 120°), so the first ring of triangles (SN eq. 10) measures that prior rather than the cells'
//! geometry. Farther out the interfaces are well resolved.
//!
//! Method, per junction edge of a triple line:
//! 1. the junction line near the edge is fitted by a parabola `c(s) = o + t s + ½ k s²` in its
//!    arclength `s` over a window of half-width `max(r₂, slab)`, which gives a smooth tangent `t`
//!    and curvature `k` that the edge's two vertices alone cannot;
//! 2. each of the three interfaces contributes its vertices (off the junctions) within
//!    `|s| ≤ slab` of the edge, moved into the plane normal to `t` relative to the curve,
//!    `q = p − c(s)`, and kept when `r₁ ≤ |q| ≤ r₂`;
//! 3. in that plane, with `u` the mean direction of an interface's samples and `v ⟂ u`, the
//!    interface is fitted by `b = c₀ + c₁ a + c₂ a²` (`a = q·u`, `b = q·v`; least squares;
//!    linear when the samples are too few for the quadratic term);
//! 4. the junction point is the least-squares intersection of the three tangent lines at the
//!    points of the fitted curves nearest to it (a fixed-point iteration started at the mesh's
//!    junction), so a junction line displaced by the segmentation does not tilt the angles;
//! 5. the directions of the three tangents there give the region angles (as in SN eq. 10, see
//!    [`super::angles`]); a line's angles are the plain mean over its edges that could be fitted.

use super::angles::regions_from;
use crate::core::vector::*;
use crate::core::Label;
use crate::mesh::MultiMaterialMesh;
use crate::mesh::volume::cell_volume_at;
use rayon::prelude::*;
use std::f64::consts::TAU;

/// Radii of the annulus and half-width of the slab, in the mesh's length unit.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct AnnulusSpec {
    /// Inner radius `r₁`: samples nearer the junction line are ignored (> 0).
    pub inner: f64,
    /// Outer radius `r₂ > r₁`.
    pub outer: f64,
    /// Half-width along the line of the slab of samples around each edge (> 0).
    pub slab: f64,
    /// Fit each interface's cross-section with a quadratic (true) or a straight line.
    pub quadratic: bool,
    /// A line next to a cell whose equivalent radius `(3|V|/4π)^{1/3}` is below this is not
    /// fitted (`None`, so it keeps its first-order angles): an annulus reaching across most of
    /// a small cell fits the cell's far side, not the interface near the line. `0` fits every
    /// line.
    #[serde(default)]
    pub min_cell_radius: f64,
    /// A line's angles are the [`trimmed_mean_angles`] of its edge fits (true) or their plain
    /// [`mean_angles`].
    #[serde(default)]
    pub trimmed: bool,
}

impl AnnulusSpec {
    /// Default `(inner, outer, slab)` in voxels, chosen on segmented and exact images of six
    /// simulated equilibria at 128³–256³ (`examples/segmented_accuracy.rs`, two segmentations):
    /// beyond the 2–3 voxels a segmentation distorts near a junction, short enough for the
    /// curvature of cells of 20 voxels and more. With the trimmed mean over a line's edges
    /// ([`trimmed_mean_angles`]), the slab of ±6 voxels (a fit every 3 voxels along the line)
    /// gave the lowest or near-lowest median error of the measured annuli at every box on both
    /// segmentations, falling with resolution (docs/benchmarks.md).
    pub const DEFAULT_VOXELS: [f64; 3] = [3.0, 18.0, 6.0];

    /// The smallest equivalent cell radius, as a multiple of the outer radius `r₂`, next to
    /// which a line is fitted ([`Self::min_cell_radius`] of [`Self::scaled`]). On the six
    /// equilibria of `examples/segmented_accuracy.rs` the default annulus is worse than the first
    /// ring where cells have radii of 10–13 voxels (`r₂/R` ≈ 1.4–1.8) and better from about
    /// 18 voxels (`r₂/R` ≲ 1); between, it is better on segmented labels and slightly worse on
    /// exact ones (docs/benchmarks.md).
    pub const MIN_CELL_RADIUS_PER_OUTER: f64 = 0.8;

    /// [`Self::DEFAULT_VOXELS`] for a voxel size `h`.
    pub fn default_for_voxel(h: f64) -> Self {
        let [inner, outer, slab] = Self::DEFAULT_VOXELS;
        Self::scaled(h, inner, outer, slab)
    }

    /// The annulus in multiples of a length `h` (a voxel size): `r₁ = inner·h`, `r₂ = outer·h`,
    /// slab half-width `slab·h`, quadratic fits, lines fitted only next to cells of equivalent
    /// radius ≥ [`Self::MIN_CELL_RADIUS_PER_OUTER`]` · r₂`, trimmed means over each line's edges.
    pub fn scaled(h: f64, inner: f64, outer: f64, slab: f64) -> Self {
        let outer = outer * h;
        Self { inner: inner * h, outer, slab: slab * h, quadratic: true, min_cell_radius: Self::MIN_CELL_RADIUS_PER_OUTER * outer, trimmed: true }
    }

    fn is_valid(&self) -> bool {
        self.inner.is_finite() && self.outer.is_finite() && self.slab.is_finite() && self.inner > 0.0 && self.outer > self.inner && self.slab > 0.0
    }
}

/// One edge of a junction line fitted over the annulus: the edge, its midpoint, the region
/// angles there (ascending materials, `Σθ = 2π`) and the RMS distance of the interfaces'
/// samples from their fitted cross-sections (the fit residual, in the mesh's length unit).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EdgeFit {
    /// Index of the edge in `topology().edges`.
    pub edge: u32,
    /// Midpoint of the edge.
    pub midpoint: [f64; 3],
    /// Region angles at the edge, in the order of the line's materials.
    pub angles: [f64; 3],
    /// `sqrt(Σ d² / n)` over the `n` samples of the three interfaces, `d` a sample's offset
    /// from its interface's fitted cross-section `b = c₀ + c₁ a + c₂ a²` (along `b`).
    pub residual: f64,
}

/// Per-line mean region angles from the annulus fits, in the order of `topology().lines`:
/// `Some(θ)` (ascending materials, as `JunctionLine::materials`, `Σθ = 2π`) for triple lines
/// with at least one edge whose three interfaces could be fitted, `None` otherwise (and for
/// every line when `spec` is not valid, for lines along crop faces, and for lines next to a cell
/// of equivalent radius below [`AnnulusSpec::min_cell_radius`]; edges with a vertex on a crop
/// face are not fitted). The mean over [`annulus_edge_fits`]' angles is trimmed
/// ([`trimmed_mean_angles`]) when [`AnnulusSpec::trimmed`], plain ([`mean_angles`]) otherwise.
pub fn annulus_line_angles(mesh: &MultiMaterialMesh, spec: &AnnulusSpec) -> Vec<Option<[f64; 3]>> {
    let average = if spec.trimmed { trimmed_mean_angles } else { mean_angles };
    annulus_edge_fits(mesh, spec).iter().map(|fits| average(fits)).collect()
}

/// The plain mean of the edges' region angles (`None` for no edge); it keeps `Σθ = 2π`.
pub fn mean_angles(fits: &[EdgeFit]) -> Option<[f64; 3]> {
    if fits.is_empty() {
        return None;
    }
    let mut sum = [0.0; 3];
    for f in fits {
        for r in 0..3 {
            sum[r] += f.angles[r];
        }
    }
    Some(sum.map(|v| v / fits.len() as f64))
}

/// The mean of the edges' region angles over the edges nearest the line's per-region median:
/// with `m_r` the median of region `r`'s angles over the edges and `d = max_r |θ_r − m_r|` an
/// edge's distance from it, the edges with `d ≤ median(d)` (at least half of them; both of two,
/// the one of one). `None` for no edge; keeps `Σθ = 2π`.
///
/// Why: along a line, some edge fits read a disturbance rather than the line's angles — the
/// annulus near the line's ends reaching the neighbouring lines, a bend of the segmented
/// boundary, a spur — and these are the fits farthest from the line's median; the mean of the
/// rest keeps the averaging of the plain mean over the undisturbed part.
pub fn trimmed_mean_angles(fits: &[EdgeFit]) -> Option<[f64; 3]> {
    if fits.len() <= 2 {
        return mean_angles(fits);
    }
    let median_of = |mut v: Vec<f64>| {
        v.sort_by(f64::total_cmp);
        let n = v.len();
        if n % 2 == 1 { v[n / 2] } else { 0.5 * (v[n / 2 - 1] + v[n / 2]) }
    };
    let m: [f64; 3] = std::array::from_fn(|r| median_of(fits.iter().map(|f| f.angles[r]).collect()));
    let distance = |f: &EdgeFit| (0..3).map(|r| (f.angles[r] - m[r]).abs()).fold(0.0, f64::max);
    let cut = median_of(fits.iter().map(distance).collect());
    let kept: Vec<EdgeFit> = fits.iter().copied().filter(|f| distance(f) <= cut).collect();
    mean_angles(&kept)
}

/// The fitted edges of every line, in the order of `topology().lines` (empty where
/// [`annulus_line_angles`] gives `None`). Edges closer than half a slab to one already fitted
/// are skipped (they share most of its samples), so the fits are spaced along the line.
pub fn annulus_edge_fits(mesh: &MultiMaterialMesh, spec: &AnnulusSpec) -> Vec<Vec<EdgeFit>> {
    let topo = mesh.topology();
    if !spec.is_valid() {
        return vec![Vec::new(); topo.lines.len()];
    }
    let small = small_cells(mesh, spec.min_cell_radius);
    let on_junction = topo.junction_vertex_mask();
    let on_crop_face = mesh.crop_face_vertices();
    topo.lines
        .par_iter()
        .map(|line| if line.materials.iter().any(|m| small.contains(m)) { Vec::new() } else { line_fits(mesh, line, spec, &on_junction, &on_crop_face) })
        .collect()
}

/// Labels of the cells whose equivalent radius `(3|V|/4π)^{1/3}` is below `radius`, ascending.
fn small_cells(mesh: &MultiMaterialMesh, radius: f64) -> Vec<Label> {
    if !(radius > 0.0) {
        return Vec::new();
    }
    let topo = mesh.topology();
    let equivalent_radius = |v: f64| (3.0 * v.abs() / (2.0 * TAU)).cbrt();
    topo.cells
        .iter()
        .filter(|c| equivalent_radius(cell_volume_at(mesh.vertices(), mesh.triangles(), c)) < radius)
        .map(|c| c.label)
        .collect()
}

fn line_fits(
    mesh: &MultiMaterialMesh,
    line: &crate::mesh::topology::JunctionLine,
    spec: &AnnulusSpec,
    on_junction: &[bool],
    on_crop_face: &[bool],
) -> Vec<EdgeFit> {
    if line.materials.len() != 3 || line.edges.is_empty() || line.materials.contains(&crate::core::OUTSIDE_IMAGE) {
        return Vec::new();
    }
    let topo = mesh.topology();
    let x = mesh.vertices();
    // Every vertex of the line: the local fits need no chain order, so branching lines (spurs
    // of segmented meshes) are handled like simple ones.
    let mut points: Vec<u32> = line.edges.iter().flat_map(|&e| topo.edges[e as usize]).collect();
    points.sort_unstable();
    points.dedup();
    let points: Vec<[f64; 3]> = points.iter().map(|&v| x[v as usize]).collect();
    let window = spec.outer.max(spec.slab);
    let mut fits = Vec::new();
    // Neighbouring edges share most of their slab: edges closer than half a slab to one
    // already fitted add little but time.
    let mut fitted_at: Vec<[f64; 3]> = Vec::new();
    for &e in &line.edges {
        let [u, v] = topo.edges[e as usize];
        if on_crop_face[u as usize] || on_crop_face[v as usize] {
            continue;
        }
        let mid = scale(add(x[u as usize], x[v as usize]), 0.5);
        if fitted_at.iter().any(|m| norm(sub(*m, mid)) < 0.5 * spec.slab) {
            continue;
        }
        fitted_at.push(mid);
        let Some(frame) = local_line(&points, x[u as usize], x[v as usize], window) else { continue };
        if let Some((angles, residual)) = edge_angles(mesh, e, &frame, spec, on_junction, &line.materials) {
            fits.push(EdgeFit { edge: e, midpoint: mid, angles, residual });
        }
    }
    fits
}

/// The fitted junction line near one edge: point `o`, unit tangent `t`, curvature vector `k`
/// (normal to `t`).
struct LineFrame {
    o: [f64; 3],
    t: [f64; 3],
    k: [f64; 3],
}

/// The line's points within `window` of the edge `(a, b)`'s midpoint: principal direction `t`
/// (power iteration on their scatter, started from the edge), then the least-squares parabola
/// `o + t σ + ½ k σ²` in `σ = (p − mid)·t`.
fn local_line(points: &[[f64; 3]], a: [f64; 3], b: [f64; 3], window: f64) -> Option<LineFrame> {
    let mid = scale(add(a, b), 0.5);
    let near: Vec<[f64; 3]> = points.iter().map(|&p| sub(p, mid)).filter(|d| norm(*d) <= window).collect();
    if near.len() < 2 {
        return None;
    }
    let n = near.len() as f64;
    let mean = scale(near.iter().fold([0.0; 3], |s, d| add(s, *d)), 1.0 / n);
    let mut cov = [[0.0; 3]; 3];
    for d in &near {
        let c = sub(*d, mean);
        for i in 0..3 {
            for j in 0..3 {
                cov[i][j] += c[i] * c[j];
            }
        }
    }
    let mut t = normalize(sub(b, a));
    for _ in 0..20 {
        let next = [dot(cov[0], t), dot(cov[1], t), dot(cov[2], t)];
        let l = norm(next);
        if !(l > 0.0) {
            break;
        }
        let next = scale(next, 1.0 / l);
        t = if dot(next, t) < 0.0 { scale(next, -1.0) } else { next };
    }
    if !t.iter().all(|v| v.is_finite()) {
        return None;
    }
    let rows: Vec<(f64, [f64; 3])> = near.iter().map(|d| (dot(*d, t), *d)).collect();
    let degree = if rows.len() >= 5 { 2 } else { 1 };
    let mut coef = [[0.0; 3]; 3];
    for c in 0..3 {
        let ys: Vec<(f64, f64)> = rows.iter().map(|r| (r.0, r.1[c])).collect();
        let fit = polyfit(&ys, degree)?;
        for d in 0..3 {
            coef[d][c] = fit[d];
        }
    }
    let t = normalize(coef[1]);
    if !t.iter().all(|v| v.is_finite()) || norm(t) == 0.0 {
        return None;
    }
    let k = scale(coef[2], 2.0);
    let k = sub(k, scale(t, dot(k, t)));
    Some(LineFrame { o: add(mid, coef[0]), t, k })
}

/// Region angles at edge `e` from the annulus fits of its three interfaces, and the RMS fit
/// residual over their samples.
fn edge_angles(
    mesh: &MultiMaterialMesh,
    e: u32,
    frame: &LineFrame,
    spec: &AnnulusSpec,
    on_junction: &[bool],
    materials: &[Label],
) -> Option<([f64; 3], f64)> {
    let topo = mesh.topology();
    let around = topo.edge_triangles(e);
    if around.len() != 3 {
        return None;
    }
    // In-plane frame (e1, e2) normal to the tangent.
    let helper = if frame.t[0].abs() < 0.9 { [1.0, 0.0, 0.0] } else { [0.0, 1.0, 0.0] };
    let e1 = normalize(sub(helper, scale(frame.t, dot(helper, frame.t))));
    let e2 = cross(frame.t, e1);
    let reach = (spec.outer * spec.outer + spec.slab * spec.slab).sqrt() * 1.2;
    let mut fits = Vec::with_capacity(3);
    let (mut squares, mut count) = (0.0, 0usize);
    for &t0 in around {
        let interface = topo.triangle_interface[t0 as usize];
        let samples = interface_samples(mesh, t0, interface, frame, reach, spec, on_junction, e1, e2);
        let fit = fit_interface(&samples, spec.quadratic)?;
        squares += fit.squared_residuals;
        count += samples.len();
        fits.push((fit, t0));
    }
    let residual = (squares / count as f64).sqrt();
    // Junction point: fixed point of "intersect the tangents at the feet of the current point".
    let mut p = [0.0, 0.0];
    for _ in 0..8 {
        let (mut a11, mut a12, mut a22, mut b1, mut b2) = (0.0, 0.0, 0.0, 0.0, 0.0);
        for (fit, _) in &fits {
            let (foot, tangent) = fit.foot_and_tangent(p);
            let nrm = [-tangent[1], tangent[0]];
            let c = nrm[0] * foot[0] + nrm[1] * foot[1];
            a11 += nrm[0] * nrm[0];
            a12 += nrm[0] * nrm[1];
            a22 += nrm[1] * nrm[1];
            b1 += nrm[0] * c;
            b2 += nrm[1] * c;
        }
        let det = a11 * a22 - a12 * a12;
        if det.abs() < 1e-6 {
            break;
        }
        let next = [(a22 * b1 - a12 * b2) / det, (a11 * b2 - a12 * b1) / det];
        // A point far from the mesh's junction means the fits do not describe one junction:
        // keep the mesh's own.
        if (next[0] * next[0] + next[1] * next[1]).sqrt() > spec.inner {
            p = [0.0, 0.0];
            break;
        }
        p = next;
    }
    let mut directions = Vec::with_capacity(3);
    for (fit, t) in &fits {
        let (_, tangent) = fit.foot_and_tangent(p);
        directions.push((tangent[1].atan2(tangent[0]).rem_euclid(TAU), *t));
    }
    let regions = regions_from(directions, mesh.materials());
    if regions.len() != 3 || regions.iter().zip(materials).any(|(r, m)| r.0 != *m) {
        return None;
    }
    Some(([regions[0].1, regions[1].1, regions[2].1], residual))
}

/// In-plane samples `(x, y)` of one interface around the edge: vertices reached from triangle
/// `t0` through the interface's triangles within `reach` of the line point `o`, off the
/// junctions, inside the slab and the annulus.
#[allow(clippy::too_many_arguments)]
fn interface_samples(
    mesh: &MultiMaterialMesh,
    t0: u32,
    interface: u32,
    frame: &LineFrame,
    reach: f64,
    spec: &AnnulusSpec,
    on_junction: &[bool],
    e1: [f64; 3],
    e2: [f64; 3],
) -> Vec<[f64; 2]> {
    let topo = mesh.topology();
    let tris = mesh.triangles();
    let x = mesh.vertices();
    let mut seen: std::collections::HashSet<u32> = tris[t0 as usize].into_iter().collect();
    let mut queue: Vec<u32> = tris[t0 as usize].to_vec();
    let mut samples = Vec::new();
    while let Some(v) = queue.pop() {
        let p = x[v as usize];
        let d = sub(p, frame.o);
        let sigma = dot(d, frame.t);
        // The walk stays in a strip a little wider than the slab: the samples are reached
        // through it without visiting the whole interface.
        if norm(d) > reach || sigma.abs() > 1.5 * spec.slab {
            continue;
        }
        if !on_junction[v as usize] {
            if sigma.abs() <= spec.slab {
                let q = sub(sub(d, scale(frame.t, sigma)), scale(frame.k, 0.5 * sigma * sigma));
                let r = norm(q);
                if r >= spec.inner && r <= spec.outer {
                    samples.push([dot(q, e1), dot(q, e2)]);
                }
            }
        } else if !tris[t0 as usize].contains(&v) {
            // Do not walk along or across other junction lines.
            continue;
        }
        for &t in topo.vertex_triangles(v) {
            if topo.triangle_interface[t as usize] != interface {
                continue;
            }
            for w in tris[t as usize] {
                if seen.insert(w) {
                    queue.push(w);
                }
            }
        }
    }
    samples
}

/// One interface's cross-section near the junction: `b = c₀ + c₁ a + c₂ a²` in the frame
/// `(u, v)` of the plane normal to the line.
struct CrossSection {
    u: [f64; 2],
    v: [f64; 2],
    c: [f64; 3],
    /// `Σ (b − c₀ − c₁ a − c₂ a²)²` over the samples.
    squared_residuals: f64,
}

impl CrossSection {
    /// The point of the curve at the abscissa of `p` and the unit tangent there (pointing away
    /// from the junction, i.e. toward increasing `a`).
    fn foot_and_tangent(&self, p: [f64; 2]) -> ([f64; 2], [f64; 2]) {
        let a = p[0] * self.u[0] + p[1] * self.u[1];
        let b = self.c[0] + self.c[1] * a + self.c[2] * a * a;
        let slope = self.c[1] + 2.0 * self.c[2] * a;
        let foot = [self.u[0] * a + self.v[0] * b, self.u[1] * a + self.v[1] * b];
        let t = [self.u[0] + self.v[0] * slope, self.u[1] + self.v[1] * slope];
        let l = (t[0] * t[0] + t[1] * t[1]).sqrt();
        (foot, [t[0] / l, t[1] / l])
    }
}

fn fit_interface(samples: &[[f64; 2]], quadratic: bool) -> Option<CrossSection> {
    if samples.len() < 2 {
        return None;
    }
    let mut u = [0.0, 0.0];
    for q in samples {
        let l = (q[0] * q[0] + q[1] * q[1]).sqrt();
        u[0] += q[0] / l;
        u[1] += q[1] / l;
    }
    let l = (u[0] * u[0] + u[1] * u[1]).sqrt();
    if !(l > 0.0) {
        return None;
    }
    let u = [u[0] / l, u[1] / l];
    let v = [-u[1], u[0]];
    let ab: Vec<(f64, f64)> = samples.iter().map(|q| (q[0] * u[0] + q[1] * u[1], q[0] * v[0] + q[1] * v[1])).collect();
    let (lo, hi) = ab.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |m, s| (m.0.min(s.0), m.1.max(s.0)));
    let spread = hi - lo;
    if !(spread > 0.0) {
        return None;
    }
    // The quadratic term needs samples spread over the annulus; a narrow cloud gets a line.
    let degree = if quadratic && ab.len() >= 6 && spread > 0.3 * hi { 2 } else { 1 };
    let fit = polyfit(&ab, degree)?;
    let squared_residuals = ab.iter().map(|&(a, b)| (b - fit[0] - fit[1] * a - fit[2] * a * a).powi(2)).sum();
    Some(CrossSection { u, v, c: fit, squared_residuals })
}

/// Least-squares polynomial `y = c₀ + c₁ x + c₂ x²` of degree 1 or 2 (c₂ = 0 for degree 1),
/// by the normal equations on centred abscissae; `None` when singular.
fn polyfit(samples: &[(f64, f64)], degree: usize) -> Option<[f64; 3]> {
    let n = samples.len() as f64;
    let mx = samples.iter().map(|s| s.0).sum::<f64>() / n;
    let mut m = [[0.0; 3]; 3];
    let mut rhs = [0.0; 3];
    let k = degree + 1;
    for &(x, y) in samples {
        let z = x - mx;
        let basis = [1.0, z, z * z];
        for i in 0..k {
            rhs[i] += basis[i] * y;
            for j in 0..k {
                m[i][j] += basis[i] * basis[j];
            }
        }
    }
    let c = solve_small(&m, &rhs, k)?;
    // Back from z = x − mx to x.
    let (c0, c1, c2) = (c[0], c[1], if k == 3 { c[2] } else { 0.0 });
    Some([c0 - c1 * mx + c2 * mx * mx, c1 - 2.0 * c2 * mx, c2])
}

/// Gaussian elimination with partial pivoting on the leading `k × k` block.
fn solve_small(m: &[[f64; 3]; 3], rhs: &[f64; 3], k: usize) -> Option<[f64; 3]> {
    let mut a = *m;
    let mut b = *rhs;
    let scale_ref = (0..k).map(|i| a[i][i].abs()).fold(0.0, f64::max);
    for col in 0..k {
        let pivot = (col..k).max_by(|&i, &j| a[i][col].abs().total_cmp(&a[j][col].abs()))?;
        if a[pivot][col].abs() <= 1e-12 * scale_ref.max(f64::MIN_POSITIVE) {
            return None;
        }
        a.swap(col, pivot);
        b.swap(col, pivot);
        for row in col + 1..k {
            let f = a[row][col] / a[col][col];
            for c in col..k {
                a[row][c] -= f * a[col][c];
            }
            b[row] -= f * b[col];
        }
    }
    let mut x = [0.0; 3];
    for row in (0..k).rev() {
        let mut v = b[row];
        for c in row + 1..k {
            v -= a[row][c] * x[c];
        }
        x[row] = v / a[row][row];
    }
    x.iter().all(|v| v.is_finite()).then_some(x)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn polyfit_recovers_a_parabola() {
        let samples: Vec<(f64, f64)> = (0..10).map(|i| {
            let x = 3.0 + i as f64;
            (x, 0.5 - 0.2 * x + 0.03 * x * x)
        }).collect();
        let c = polyfit(&samples, 2).unwrap();
        assert!((c[0] - 0.5).abs() < 1e-9 && (c[1] + 0.2).abs() < 1e-9 && (c[2] - 0.03).abs() < 1e-9, "{c:?}");
    }

    fn fit(angles_deg: [f64; 2]) -> EdgeFit {
        let [a, b] = angles_deg.map(f64::to_radians);
        EdgeFit { edge: 0, midpoint: [0.0; 3], angles: [a, b, TAU - a - b], residual: 0.0 }
    }

    #[test]
    fn trimmed_mean_leaves_out_the_fits_far_from_the_median() {
        // Five fits near (100°, 120°, 140°) and two disturbed ones: the median distance is that
        // of the fourth-nearest fit, so the two outliers and the farthest good one are left out.
        let fits: Vec<EdgeFit> = [[100.0, 120.0], [101.0, 119.0], [99.0, 121.0], [100.5, 120.5], [98.0, 122.0], [130.0, 100.0], [70.0, 150.0]]
            .into_iter()
            .map(fit)
            .collect();
        let kept_by_hand = mean_angles(&[fits[0], fits[1], fits[2], fits[3]]).unwrap();
        let trimmed = trimmed_mean_angles(&fits).unwrap();
        for r in 0..3 {
            assert!((trimmed[r] - kept_by_hand[r]).abs() < 1e-12, "{trimmed:?} against {kept_by_hand:?}");
        }
        assert!((trimmed.iter().sum::<f64>() - TAU).abs() < 1e-12);
        // The plain mean is pulled by the outliers; the trimmed one stays within 0.5°.
        let plain = mean_angles(&fits).unwrap();
        assert!((plain[0].to_degrees() - 100.0).abs() > 0.6 || (plain[1].to_degrees() - 120.0).abs() > 0.6);
        assert!((trimmed[0].to_degrees() - 100.125).abs() < 1e-9 && (trimmed[1].to_degrees() - 120.125).abs() < 1e-9);
    }

    #[test]
    fn trimmed_mean_of_one_or_two_fits_is_their_mean() {
        assert_eq!(trimmed_mean_angles(&[]), None);
        let one = [fit([100.0, 120.0])];
        assert_eq!(trimmed_mean_angles(&one), mean_angles(&one));
        let two = [fit([100.0, 120.0]), fit([110.0, 115.0])];
        assert_eq!(trimmed_mean_angles(&two), mean_angles(&two));
    }
}
