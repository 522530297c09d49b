//! Sub-voxel vertex placement for the 2D mesher: the Delaunay-watershed
//! vertices sit on pixel centres of the two-pixel-thick boundary band, so a cell's outline zig-zags
//! by ±½ pixel around the true interface, which biases contact angles. This pass moves them onto
//! the label boundary itself:
//!
//! - **Interface sites**: the midpoint of every pair of face-adjacent pixels with different
//!   labels `{a, b}` (the digitised interface passes between them; the midpoint is an unbiased
//!   sample of where the continuous interface crossed). **Junction sites**: the centre (common
//!   corner) of every 2×2 pixel block holding three or more labels.
//! - An **interface vertex** (all incident edges between the same `{a, b}`) is projected onto a
//!   local fit of the `{a, b}` interface sites within the search radius R: their principal axis
//!   (total least squares) and across it a least-squares quadratic (see `LocalCurve`).
//! - A **junction vertex** (three or more materials) moves to the mean of the junction sites with
//!   exactly its materials within R.
//! - **Box vertices** (on the hull of the pixel centres, closing cells cut by the image box) move
//!   out by half a pixel onto the true image boundary (the outer edges of the border pixels), so
//!   that a cut cell's closing face encloses its whole border pixels; there an interface vertex
//!   goes to where its fitted line crosses that boundary, a junction vertex to its junction sites'
//!   mean moved onto it, and box corners to the outer corners.
//! - **Smoothing** keeps the structure: interface vertices only slide along their fitted curve
//!   towards the midpoint of their two curve neighbours (Jacobi, factor ½), junction points and box
//!   vertices stay fixed; so interfaces stay on their interface and junctions where they are.
//!
//! R = `search_radius` × the coarsest pixel spacing (so the window spans at least that many
//! pixels along each axis); no vertex moves farther than R from its lattice position. Vertices
//! without enough sites in reach stay where they are. Topology is unchanged, so every cell stays
//! closed; if moving would invalidate the curves (a non-positive cell area, a zero-length edge,
//! any `validate()` error), the lattice curves are returned unchanged and the report says so.

use std::collections::HashMap;

use crate::curves::MultiMaterialCurves;
use crate::image::LabelImage;
use crate::core::Label;

/// Options of the sub-voxel pass.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SubvoxelOptions {
    /// Search radius R, in pixels of the coarsest axis (default 3); junction branches are fitted
    /// within 2R.
    pub search_radius: f64,
    /// Tangential smoothing iterations (default 4; 0 disables smoothing).
    pub smoothing_iterations: usize,
}

impl Default for SubvoxelOptions {
    fn default() -> Self {
        Self { search_radius: 3.0, smoothing_iterations: 4 }
    }
}

/// What the sub-voxel pass did.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct SubvoxelReport {
    /// Interface vertices moved onto their interface.
    pub interface_vertices_moved: usize,
    /// Junction vertices moved onto their junction.
    pub junction_vertices_moved: usize,
    /// Junction neighbours placed on their branch's fitted direction.
    pub branch_vertices_pinned: usize,
    /// Vertices put back on the lattice because an edge had collapsed.
    pub vertices_put_back: usize,
    /// Largest displacement from the lattice position (physical units).
    pub max_displacement: f64,
    /// True when the moved curves failed validation and the lattice curves were kept.
    pub reverted: bool,
}

/// Sites bucketed on a square grid of cell size R.
struct SiteGrid<T> {
    cell: f64,
    buckets: HashMap<(i64, i64), Vec<([f64; 2], T)>>,
}

impl<T> SiteGrid<T> {
    fn new(cell: f64) -> Self {
        Self { cell, buckets: HashMap::new() }
    }
    fn key(&self, p: [f64; 2]) -> (i64, i64) {
        ((p[0] / self.cell).floor() as i64, (p[1] / self.cell).floor() as i64)
    }
    fn insert(&mut self, p: [f64; 2], value: T) {
        let key = self.key(p);
        self.buckets.entry(key).or_default().push((p, value));
    }
    /// Sites within distance `r` of `p`, in a deterministic order (bucket by bucket, each in
    /// insertion order).
    fn near<'a>(&'a self, p: [f64; 2], r: f64) -> impl Iterator<Item = &'a ([f64; 2], T)> + 'a {
        let (kx, ky) = self.key(p);
        let reach = (r / self.cell).ceil() as i64;
        (-reach..=reach)
            .flat_map(move |dy| (-reach..=reach).map(move |dx| (kx + dx, ky + dy)))
            .filter_map(move |k| self.buckets.get(&k))
            .flatten()
            .filter(move |(q, _)| (q[0] - p[0]).powi(2) + (q[1] - p[1]).powi(2) <= r * r)
    }
}

/// A local fit of an interface: in the frame of the sites' principal axis (`u` along, `w`
/// across, origin at their centroid), the quadratic `n(s) = c₀ + c₁ s + c₂ s²`; points are
/// `centre + s·u + n(s)·w`. The quadratic term removes the bias a straight line fit would have on
/// a curved interface (the chord of an arc lies inside it by about R²/(6ρ) at radius of curvature ρ).
#[derive(Debug, Clone, Copy)]
struct LocalCurve {
    centre: [f64; 2],
    u: [f64; 2],
    w: [f64; 2],
    c: [f64; 3],
}

impl LocalCurve {
    /// Coordinate along `u` of `p` (the parameter of its nearest curve point, to first order).
    fn param(&self, p: [f64; 2]) -> f64 {
        (p[0] - self.centre[0]) * self.u[0] + (p[1] - self.centre[1]) * self.u[1]
    }
    fn at(&self, s: f64) -> [f64; 2] {
        let n = self.c[0] + self.c[1] * s + self.c[2] * s * s;
        [self.centre[0] + s * self.u[0] + n * self.w[0], self.centre[1] + s * self.u[1] + n * self.w[1]]
    }
    /// Derivative of `at(s)[axis]`.
    fn slope(&self, s: f64, axis: usize) -> f64 {
        self.u[axis] + self.w[axis] * (self.c[1] + 2.0 * self.c[2] * s)
    }
}

/// Solves the 3×3 system `a x = b` by Cramer's rule; `None` when (nearly) singular.
fn solve3(a: [[f64; 3]; 3], b: [f64; 3]) -> Option<[f64; 3]> {
    let det = |m: [[f64; 3]; 3]| {
        m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1]) - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
            + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
    };
    let d = det(a);
    let scale = a.iter().flatten().map(|v| v.abs()).fold(0.0, f64::max).powi(3);
    if !(d.abs() > 1e-12 * scale) {
        return None;
    }
    let mut x = [0.0; 3];
    for (col, xi) in x.iter_mut().enumerate() {
        let mut m = a;
        for row in 0..3 {
            m[row][col] = b[row];
        }
        *xi = det(m) / d;
    }
    Some(x)
}

/// Fits a [`LocalCurve`] to at least two sites: total-least-squares axis, then a least-squares
/// quadratic across it when there are at least four sites spread along it (else a straight line).
fn fit_curve(points: &[[f64; 2]]) -> Option<LocalCurve> {
    if points.len() < 2 {
        return None;
    }
    let n = points.len() as f64;
    let c = [points.iter().map(|p| p[0]).sum::<f64>() / n, points.iter().map(|p| p[1]).sum::<f64>() / n];
    let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
    for p in points {
        let (dx, dy) = (p[0] - c[0], p[1] - c[1]);
        sxx += dx * dx;
        sxy += dx * dy;
        syy += dy * dy;
    }
    let spread = (sxx - syy).hypot(2.0 * sxy);
    if !(spread > 0.0) {
        return None;
    }
    // Major axis of the 2×2 covariance.
    let theta = 0.5 * (2.0 * sxy).atan2(sxx - syy);
    let u = [theta.cos(), theta.sin()];
    let w = [-u[1], u[0]];
    let mut curve = LocalCurve { centre: c, u, w, c: [0.0; 3] };
    if points.len() >= 4 {
        let mut a = [[0.0; 3]; 3];
        let mut b = [0.0; 3];
        for p in points {
            let d = [p[0] - c[0], p[1] - c[1]];
            let s = d[0] * u[0] + d[1] * u[1];
            let t = d[0] * w[0] + d[1] * w[1];
            let basis = [1.0, s, s * s];
            for i in 0..3 {
                for j in 0..3 {
                    a[i][j] += basis[i] * basis[j];
                }
                b[i] += basis[i] * t;
            }
        }
        if let Some(coeffs) = solve3(a, b) {
            curve.c = coeffs;
        }
    }
    Some(curve)
}

/// Which sides of the image box (of pixel centres) a point lies on: bit 0 x = 0, bit 1 x = max,
/// bit 2 y = 0, bit 3 y = max.
fn box_sides(p: [f64; 2], extent: [f64; 2], eps: f64) -> u8 {
    (p[0] <= eps) as u8
        | ((p[0] >= extent[0] - eps) as u8) << 1
        | ((p[1] <= eps) as u8) << 2
        | ((p[1] >= extent[1] - eps) as u8) << 3
}

/// The outer image box: the pixel-centre box `[0, extent]` grown by half a pixel on every side,
/// `[lo, hi]` per axis — the true extent of the pixels.
#[derive(Debug, Clone, Copy)]
struct OuterBox {
    lo: [f64; 2],
    hi: [f64; 2],
}

impl OuterBox {
    /// Moves `q` onto the outer box side(s) named by `sides` (bits as in [`box_sides`]).
    fn onto(&self, mut q: [f64; 2], sides: u8) -> [f64; 2] {
        if sides & 1 != 0 {
            q[0] = self.lo[0];
        }
        if sides & 2 != 0 {
            q[0] = self.hi[0];
        }
        if sides & 4 != 0 {
            q[1] = self.lo[1];
        }
        if sides & 8 != 0 {
            q[1] = self.hi[1];
        }
        q
    }
}

/// Where `curve` crosses the single outer box side `side` (Newton from the crossing of its axis),
/// if it is not nearly parallel to it there.
fn cross_side(curve: &LocalCurve, side: u8, outer: &OuterBox) -> Option<[f64; 2]> {
    let (axis, value) = match side {
        1 => (0, outer.lo[0]),
        2 => (0, outer.hi[0]),
        4 => (1, outer.lo[1]),
        8 => (1, outer.hi[1]),
        _ => return None,
    };
    if curve.u[axis].abs() < 0.2 {
        return None;
    }
    let mut s = (value - curve.centre[axis]) / curve.u[axis];
    for _ in 0..8 {
        let slope = curve.slope(s, axis);
        if slope.abs() < 0.2 {
            return None;
        }
        s -= (curve.at(s)[axis] - value) / slope;
    }
    let q = curve.at(s);
    ((q[axis] - value).abs() < 1e-9 * (1.0 + value.abs())).then_some(q)
}

/// How far (in units of R) the branches of a junction are fitted.
const BRANCH_REACH: f64 = 2.0;

/// Places an interior junction from its branches: for each incident edge's pair `{a, b}`, the
/// `{a, b}` interface sites within `BRANCH_REACH`·R of `estimate` but farther than one pixel from
/// it (the digitised junction corrupts the nearest ones) are fitted by a total-least-squares
/// line (a quadratic extrapolated to the branch end proved too noisy); the junction is the
/// least-squares intersection of these lines, `Σ nᵢnᵢᵀ p = Σ nᵢnᵢᵀ cᵢ` (nᵢ the line normals,
/// cᵢ points on them), kept when it lies within R of `estimate` and the system is well
/// conditioned (else `estimate`). Returns the point and, per fitted branch, the edge and the unit
/// branch direction at the junction, pointing away from it.
fn junction_from_branches(
    sites: &SiteGrid<[Label; 2]>,
    estimate: [f64; 2],
    incident: &[u32],
    mats: &[[Label; 2]],
    r: f64,
    min_spacing: f64,
) -> ([f64; 2], Vec<(u32, [f64; 2])>) {
    // (edge, centroid, unit direction) of each fitted branch line.
    let mut lines: Vec<(u32, [f64; 2], [f64; 2])> = Vec::new();
    for &e in incident {
        let pair = mats[e as usize];
        let near: Vec<[f64; 2]> = sites
            .near(estimate, BRANCH_REACH * r)
            .filter(|(q, m)| *m == pair && (q[0] - estimate[0]).hypot(q[1] - estimate[1]) > min_spacing)
            .map(|(q, _)| *q)
            .collect();
        if let Some(fit) = fit_curve(&near) {
            lines.push((e, fit.centre, fit.u));
        }
    }
    let mut a = [[0.0; 2]; 2];
    let mut b = [0.0; 2];
    for (_, c, t) in &lines {
        let n = [-t[1], t[0]];
        for i in 0..2 {
            for j in 0..2 {
                a[i][j] += n[i] * n[j];
            }
            b[i] += n[i] * (n[0] * c[0] + n[1] * c[1]);
        }
    }
    let det = a[0][0] * a[1][1] - a[0][1] * a[1][0];
    let trace = a[0][0] + a[1][1];
    let mut point = estimate;
    if lines.len() >= 2 && det > 0.05 * trace * trace {
        let q = [(b[0] * a[1][1] - b[1] * a[0][1]) / det, (a[0][0] * b[1] - a[1][0] * b[0]) / det];
        if (q[0] - estimate[0]).hypot(q[1] - estimate[1]) <= r {
            point = q;
        }
    }
    // Branch directions, pointing away from the junction (towards the fitted sites).
    let branches = lines
        .into_iter()
        .map(|(e, c, t)| {
            let towards = [c[0] - point[0], c[1] - point[1]];
            let sign = if towards[0] * t[0] + towards[1] * t[1] >= 0.0 { 1.0 } else { -1.0 };
            (e, [sign * t[0], sign * t[1]])
        })
        .collect();
    (point, branches)
}

/// Moves the vertices of lattice curves from [`super::mesh_2d`] onto the sub-pixel boundary (see
/// the module documentation). Deterministic and single-threaded (the work is O(vertices · R²)).
pub fn refine_2d(
    curves: &MultiMaterialCurves,
    image: &LabelImage,
    options: &SubvoxelOptions,
) -> (MultiMaterialCurves, SubvoxelReport) {
    let [_, ny, nx] = image.shape;
    let (sy, sx) = (image.spacing[1], image.spacing[2]);
    let r = options.search_radius.max(0.5) * sx.max(sy);
    let extent = [(nx - 1) as f64 * sx, (ny - 1) as f64 * sy];
    let outer = OuterBox { lo: [-0.5 * sx, -0.5 * sy], hi: [extent[0] + 0.5 * sx, extent[1] + 0.5 * sy] };
    let eps = 1e-9 * sx.min(sy);
    let label = |j: usize, k: usize| image.label(j * nx + k);

    let mut interface_sites: SiteGrid<[Label; 2]> = SiteGrid::new(r);
    let mut junction_sites: SiteGrid<Vec<Label>> = SiteGrid::new(r);
    for j in 0..ny {
        for k in 0..nx {
            let l = label(j, k);
            if k + 1 < nx && label(j, k + 1) != l {
                let m = label(j, k + 1);
                interface_sites.insert([(k as f64 + 0.5) * sx, j as f64 * sy], [l.min(m), l.max(m)]);
            }
            if j + 1 < ny && label(j + 1, k) != l {
                let m = label(j + 1, k);
                interface_sites.insert([k as f64 * sx, (j as f64 + 0.5) * sy], [l.min(m), l.max(m)]);
            }
            if j + 1 < ny && k + 1 < nx {
                let mut block = vec![l, label(j, k + 1), label(j + 1, k), label(j + 1, k + 1)];
                block.sort_unstable();
                block.dedup();
                if block.len() >= 3 {
                    junction_sites.insert([(k as f64 + 0.5) * sx, (j as f64 + 0.5) * sy], block);
                }
            }
        }
    }

    let x0 = curves.vertices().to_vec();
    let edges = curves.edges();
    let mats = curves.materials();
    let topo = curves.topology();
    let mut x = x0.clone();
    let mut report = SubvoxelReport::default();
    // Per vertex: its interface line when it is a free interface vertex (for smoothing).
    let mut slide: Vec<Option<LocalCurve>> = vec![None; x.len()];
    // Where a vertex goes when its move is undone: box vertices straight out onto the outer box,
    // the others back to the lattice.
    let mut fallback = x0.clone();
    let min_spacing = sx.min(sy);
    // (neighbour vertex, junction vertex, unit branch direction) for the junctions' branches.
    let mut pins: Vec<(usize, usize, [f64; 2])> = Vec::new();
    let is_junction: Vec<bool> = topo.junction_vertex_mask();
    for v in 0..x.len() {
        let p = x0[v];
        let incident = topo.vertex_edges(v as u32);
        let mut materials: Vec<Label> = incident.iter().flat_map(|&e| mats[e as usize]).collect();
        materials.sort_unstable();
        materials.dedup();
        let sides = box_sides(p, extent, eps);
        if sides != 0 {
            fallback[v] = outer.onto(p, sides);
            x[v] = fallback[v];
        }
        if sides.count_ones() >= 2 {
            continue; // box corner: the outer corner
        }
        let target = if materials.len() == 2 {
            let pair = [materials[0], materials[1]];
            let near: Vec<[f64; 2]> = interface_sites.near(p, r).filter(|(_, m)| *m == pair).map(|(q, _)| *q).collect();
            let Some(curve) = fit_curve(&near) else { continue };
            if sides == 0 {
                if incident.len() == 2 {
                    slide[v] = Some(curve);
                }
                Some(curve.at(curve.param(p)))
            } else {
                cross_side(&curve, sides, &outer)
            }
        } else {
            let near: Vec<[f64; 2]> =
                junction_sites.near(p, r).filter(|(_, m)| *m == materials).map(|(q, _)| *q).collect();
            let estimate = if near.is_empty() {
                p
            } else {
                let n = near.len() as f64;
                [near.iter().map(|q| q[0]).sum::<f64>() / n, near.iter().map(|q| q[1]).sum::<f64>() / n]
            };
            if sides != 0 {
                (!near.is_empty()).then(|| outer.onto(estimate, sides))
            } else {
                let (point, branches) =
                    junction_from_branches(&interface_sites, estimate, incident, mats, r, min_spacing);
                for (e, direction) in branches {
                    let [a, b] = edges[e as usize];
                    let neighbour = if a as usize == v { b } else { a } as usize;
                    pins.push((neighbour, v, direction));
                }
                (point != p || !near.is_empty()).then_some(point)
            }
        };
        let Some(q) = target else { continue };
        let d = (q[0] - p[0]).hypot(q[1] - p[1]);
        if !(d <= r) {
            slide[v] = None;
            continue;
        }
        x[v] = q;
        if materials.len() == 2 {
            report.interface_vertices_moved += 1;
        } else {
            report.junction_vertices_moved += 1;
        }
    }

    // The neighbours of each junction go onto the rays of its fitted branches, so that the first
    // edge of every branch leaves the junction along the interface's direction there (what a
    // contact angle measures). A vertex next to two junctions, or itself a junction or on the box,
    // is not pinned.
    let mut pin_count = vec![0u32; x.len()];
    for &(n, _, _) in &pins {
        pin_count[n] += 1;
    }
    for &(n, junction, d) in &pins {
        if pin_count[n] != 1 || is_junction[n] || box_sides(x0[n], extent, eps) != 0 {
            continue;
        }
        // Where the junction ended up (its own move may have been refused).
        let point = x[junction];
        let reach = ((x[n][0] - point[0]) * d[0] + (x[n][1] - point[1]) * d[1]).max(0.5 * min_spacing);
        let q = [point[0] + reach * d[0], point[1] + reach * d[1]];
        if (q[0] - x0[n][0]).hypot(q[1] - x0[n][1]) <= r {
            x[n] = q;
            slide[n] = None;
            report.branch_vertices_pinned += 1;
        }
    }

    // Tangential smoothing of free interface vertices along their lines.
    for _ in 0..options.smoothing_iterations {
        let previous = x.clone();
        for v in 0..x.len() {
            let Some(curve) = slide[v] else { continue };
            let incident = topo.vertex_edges(v as u32);
            let other = |e: u32| {
                let [a, b] = edges[e as usize];
                previous[if a as usize == v { b } else { a } as usize]
            };
            let (n0, n1) = (other(incident[0]), other(incident[1]));
            let mid = [(n0[0] + n1[0]) / 2.0, (n0[1] + n1[1]) / 2.0];
            let s = 0.5 * curve.param(previous[v]) + 0.5 * curve.param(mid);
            let q = curve.at(s);
            if (q[0] - x0[v][0]).hypot(q[1] - x0[v][1]) <= r {
                x[v] = q;
            }
        }
    }

    // Two neighbours may land on the same spot (the two lattice points on either side of one box
    // crossing, or of one interface, project to the same point): put both ends of any edge
    // shorter than a tenth of a pixel back to their fallback, until none is left (distinct
    // fallbacks are at least half a pixel apart, so this ends).
    let min_length = 0.1 * sx.min(sy);
    loop {
        let mut reverted_any = false;
        for &[a, b] in edges {
            let (a, b) = (a as usize, b as usize);
            if (x[a][0] - x[b][0]).hypot(x[a][1] - x[b][1]) < min_length {
                for v in [a, b] {
                    if x[v] != fallback[v] {
                        x[v] = fallback[v];
                        reverted_any = true;
                        report.vertices_put_back += 1;
                    }
                }
            }
        }
        if !reverted_any {
            break;
        }
    }

    report.max_displacement = x.iter().zip(&x0).map(|(a, b)| (a[0] - b[0]).hypot(a[1] - b[1])).fold(0.0, f64::max);
    match curves.with_vertices(x) {
        Ok(moved) if moved.validate().is_valid() => (moved, report),
        _ => {
            report.reverted = true;
            (curves.clone(), report)
        }
    }
}
