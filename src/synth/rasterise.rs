//! Rasterisation of a [`MultiMaterialMesh`] on a [`Grid`]: the exact label image (each voxel
//! centre gets the label of the region containing it) and the membrane signal image (intensity
//! from the distance of each voxel centre to the nearest interface triangle).
//!
//! **Labels: scanline crossings along x.** For every row (slice `i`, row `j`) the line
//! `{(x, y_j, z_i)}` is intersected with the triangles whose (y, z) bounding box covers it
//! (triangles are bucketed by the slices their z range spans). The crossings are sorted by x and
//! walked from `x = −∞`, where the label is 0 (exterior): crossing a triangle with normal
//! `n_x > 0` goes from its label `a` into `b`, with `n_x < 0` from `b` into `a`; each voxel
//! gets the label current at its centre (a crossing exactly at a centre applies to it).
//! No new dependency: exact 2D orientation predicates come from `robust`.
//!
//! **Rows through edges and vertices.** The point-in-projected-triangle test uses exact
//! orientation signs (`robust::orient2d` on the (y, z) projection) and breaks ties by
//! *simulation of simplicity*: the row is treated as displaced to `(y + ε, z + ε²)` for an
//! infinitesimal ε. A zero orientation of edge `p → q` at the row is then replaced by the sign
//! of `−(q_z − p_z)`, or of `q_y − p_y` when `q_z = p_z` (a consistent half-open rule: every
//! edge owns the points on one of its sides). Triangles whose projection has zero area
//! (containing the x direction) are never hit by the displaced row. So every row crosses each
//! closed cell surface an even number of times and each crossing is counted once, exactly as a
//! generic line would, even when the row hits edges and vertices exactly (as happens for meshes
//! with coordinates on the voxel lattice). Crossings within [`CROSSING_TOLERANCE`] of each other
//! (a silhouette edge, a junction line) are applied in the order that chains their labels
//! (`from` = current label), since their computed x may be rounded either way.
//!
//! **Membrane profile.** `I(d) = I₀ · exp(−4 ln 2 · d²/t²)`: a Gaussian cross-section of full
//! width at half maximum `t` (the membrane thickness), centred on the interface, cut to 0 beyond
//! `d = 1.75 t` ([`MEMBRANE_CUTOFF`]; 4.1 standard deviations, where it is 2·10⁻⁴ I₀). Distances
//! are exact point–triangle distances, computed only inside that band: per slice and row, a
//! triangle visits only the voxels within `band` of its plane and within `radius + band` of its
//! centroid (`radius` of its bounding sphere), which contain every voxel of its band.

use super::{Grid, Image3, SynthError};
use crate::image::LabelImage;
use crate::mesh::validate::Violation;
use crate::core::Label;
use crate::mesh::MultiMaterialMesh;
use rayon::prelude::*;
use robust::{Coord, orient2d};

/// Crossings of one row closer than this (in voxels along x) are one cluster whose transitions
/// are chained by label rather than by their rounded positions.
pub const CROSSING_TOLERANCE: f64 = 1e-7;

/// Diagnostics of one rasterisation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct RasterReport {
    /// Row–triangle crossings found.
    pub crossings: usize,
    /// Rows where some crossing did not start from the current label, or the walk did not end in
    /// the exterior. Zero for a valid mesh without self-intersections.
    pub inconsistent_rows: usize,
}

/// The exact label image of `mesh` on `grid`: voxel `(i, j, k)` gets the label of the region
/// containing its centre `grid.centre(i, j, k)` (0 outside every cell). See the module
/// documentation for the method and the rule at edges and vertices.
///
/// The returned [`LabelImage`] has `shape = grid.shape`, `spacing = grid.spacing` and the image
/// frame of the [`super`] module documentation (mesh point = image point + `grid.origin`).
/// Fails when the mesh is not closed and consistently oriented (see `check_closed`) or the
/// image would exceed `grid.memory_limit`.
pub fn rasterise_labels(mesh: &MultiMaterialMesh, grid: &Grid) -> Result<LabelImage, SynthError> {
    rasterise_labels_with_report(mesh, grid).map(|(image, _)| image)
}

/// [`rasterise_labels`] with its [`RasterReport`].
pub fn rasterise_labels_with_report(
    mesh: &MultiMaterialMesh,
    grid: &Grid,
) -> Result<(LabelImage, RasterReport), SynthError> {
    check_closed(mesh)?;
    grid.check_memory("label image", 4)?;
    let [nz, ny, nx] = grid.shape;
    let inv = grid.spacing.map(|s| 1.0 / s);
    // Vertices in voxel units: (x, y, z) → ((x − ox)/sx, (y − oy)/sy, (z − oz)/sz); rows are at
    // integer (y, z). Each vertex is transformed once, so triangles sharing it see the same value.
    let verts: Vec<[f64; 3]> = mesh
        .vertices()
        .iter()
        .map(|p| [(p[0] - grid.origin[0]) * inv[2], (p[1] - grid.origin[1]) * inv[1], (p[2] - grid.origin[2]) * inv[0]])
        .collect();
    let tris = mesh.triangles();
    let mats = mesh.materials();
    let buckets = SliceBuckets::build(nz, tris.len(), |t| {
        let z = tris[t].map(|v| verts[v as usize][2]);
        (z[0].min(z[1]).min(z[2]), z[0].max(z[1]).max(z[2]))
    });

    let mut data = vec![0 as Label; nz * ny * nx];
    let plane = ny * nx;
    let reports: Vec<RasterReport> = data
        .par_chunks_mut(plane.max(1))
        .enumerate()
        .map_init(Vec::<Crossing>::new, |crossings, (i, slice)| {
            crossings.clear();
            let zi = i as f64;
            for &t in buckets.of(i) {
                let tri = tris[t as usize];
                let p = tri.map(|v| verts[v as usize]);
                let q = p.map(|v| Coord { x: v[1], y: v[2] });
                let area = orient2d(q[0], q[1], q[2]);
                if area == 0.0 {
                    continue;
                }
                let positive = area > 0.0;
                let ylo = ceil(p[0][1].min(p[1][1]).min(p[2][1])).max(0.0);
                let yhi = floor(p[0][1].max(p[1][1]).max(p[2][1])).min(ny as f64 - 1.0);
                if !(ylo <= yhi) {
                    continue;
                }
                let [a, b] = mats[t as usize];
                let (from, to) = if positive { (a, b) } else { (b, a) };
                for j in ylo as usize..=yhi as usize {
                    let r = Coord { x: j as f64, y: zi };
                    let Some(w) = barycentric_weights(q, r, positive) else { continue };
                    let x = (w[0] * p[0][0] + w[1] * p[1][0] + w[2] * p[2][0]) / (w[0] + w[1] + w[2]);
                    crossings.push(Crossing { row: j as u32, x, triangle: t, from, to });
                }
            }
            crossings
                .sort_unstable_by(|a, b| a.row.cmp(&b.row).then(a.x.total_cmp(&b.x)).then(a.triangle.cmp(&b.triangle)));
            let mut report = RasterReport { crossings: crossings.len(), inconsistent_rows: 0 };
            let mut start = 0;
            while start < crossings.len() {
                let row = crossings[start].row as usize;
                let mut end = start;
                while end < crossings.len() && crossings[end].row as usize == row {
                    end += 1;
                }
                if !walk_row(&crossings[start..end], &mut slice[row * nx..(row + 1) * nx]) {
                    report.inconsistent_rows += 1;
                }
                start = end;
            }
            report
        })
        .collect();
    let report = reports.iter().fold(RasterReport::default(), |acc, r| RasterReport {
        crossings: acc.crossings + r.crossings,
        inconsistent_rows: acc.inconsistent_rows + r.inconsistent_rows,
    });
    let image = LabelImage { labels: crate::image::LabelData::new(data), shape: grid.shape, spacing: grid.spacing, dims: if nz == 1 { 2 } else { 3 } };
    Ok((image, report))
}

/// Refuses a mesh that cannot be rasterised: any error of [`MultiMaterialMesh::validate`] (an
/// open cell, an inconsistently oriented cell, a non-positive volume, a duplicate triangle)
/// except degenerate triangles, which the exact crossing test handles (a zero-area projection is
/// never crossed). Warnings (non-manifold but closed cells) are accepted.
pub(crate) fn check_closed(mesh: &MultiMaterialMesh) -> Result<(), SynthError> {
    if mesh.num_triangles() == 0 {
        return Err(SynthError::EmptyMesh);
    }
    let report = mesh.validate();
    let errors: Vec<&Violation> =
        report.errors().filter(|v| !matches!(v, Violation::DegenerateTriangle { .. })).collect();
    match errors.first() {
        None => Ok(()),
        Some(first) => Err(SynthError::InvalidMesh { count: errors.len(), first: first.to_string() }),
    }
}

#[derive(Debug, Clone, Copy)]
struct Crossing {
    row: u32,
    x: f64,
    triangle: u32,
    from: Label,
    to: Label,
}

/// Unnormalised barycentric weights `(w₀, w₁, w₂)` of `r` in the projected triangle `q`, or
/// `None` when the displaced point `r + (ε, ε²)` lies outside. `positive` is the sign of the
/// triangle's projected orientation (non-zero).
#[inline]
fn barycentric_weights(q: [Coord<f64>; 3], r: Coord<f64>, positive: bool) -> Option<[f64; 3]> {
    let mut w = [0.0; 3];
    for e in 0..3 {
        let (p0, p1) = (q[(e + 1) % 3], q[(e + 2) % 3]);
        let o = orient2d(p0, p1, r);
        let side = if o != 0.0 {
            o > 0.0
        } else {
            // Simulation of simplicity: orient(p0, p1, r + (ε, ε²)) = −dz·ε + dy·ε².
            let (dy, dz) = (p1.x - p0.x, p1.y - p0.y);
            if dz != 0.0 { dz < 0.0 } else { dy > 0.0 }
        };
        if side != positive {
            return None;
        }
        w[e] = o;
    }
    Some(w)
}

/// Fills one row from its crossings (sorted by x); returns false when the labels did not chain.
fn walk_row(crossings: &[Crossing], row: &mut [Label]) -> bool {
    let nx = row.len();
    let mut label: Label = 0;
    let mut filled = 0usize;
    let mut consistent = true;
    let mut pending: Vec<Crossing> = Vec::new();
    let mut c = 0;
    while c < crossings.len() {
        let x0 = crossings[c].x;
        let mut e = c + 1;
        while e < crossings.len() && crossings[e].x - x0 <= CROSSING_TOLERANCE {
            e += 1;
        }
        // Voxels k < x0 keep the current label; the voxel whose centre is at x0 gets the new one.
        let until = if x0 <= 0.0 { 0 } else { (x0.ceil() as usize).min(nx) };
        if until > filled {
            row[filled..until].fill(label);
            filled = until;
        }
        if e == c + 1 {
            if crossings[c].from != label {
                consistent = false;
            }
            label = crossings[c].to;
        } else {
            pending.clear();
            pending.extend_from_slice(&crossings[c..e]);
            while let Some(pos) = pending.iter().position(|m| m.from == label) {
                label = pending.remove(pos).to;
            }
            if !pending.is_empty() {
                consistent = false;
                for m in &pending {
                    label = m.to;
                }
            }
        }
        c = e;
    }
    row[filled..].fill(label);
    consistent && label == 0
}

/// Triangle indices listed per z slice (CSR): triangle `t` is listed in every slice `i` with
/// `z_min(t) ≤ i ≤ z_max(t)` (voxel units, already grown by any band).
struct SliceBuckets {
    offsets: Vec<usize>,
    items: Vec<u32>,
}

impl SliceBuckets {
    fn build(nz: usize, triangles: usize, range: impl Fn(usize) -> (f64, f64)) -> Self {
        let slices = |t: usize| -> Option<(usize, usize)> {
            let (lo, hi) = range(t);
            let lo = lo.ceil().max(0.0);
            let hi = hi.floor().min(nz as f64 - 1.0);
            (lo <= hi).then(|| (lo as usize, hi as usize))
        };
        let mut offsets = vec![0usize; nz + 1];
        for t in 0..triangles {
            if let Some((lo, hi)) = slices(t) {
                for i in lo..=hi {
                    offsets[i + 1] += 1;
                }
            }
        }
        for i in 0..nz {
            offsets[i + 1] += offsets[i];
        }
        let mut cursor = offsets.clone();
        let mut items = vec![0u32; offsets[nz]];
        for t in 0..triangles {
            if let Some((lo, hi)) = slices(t) {
                for i in lo..=hi {
                    items[cursor[i]] = t as u32;
                    cursor[i] += 1;
                }
            }
        }
        Self { offsets, items }
    }
    fn of(&self, i: usize) -> &[u32] {
        &self.items[self.offsets[i]..self.offsets[i + 1]]
    }
}

/// The membrane profile is cut to 0 beyond `d = MEMBRANE_CUTOFF · t` (4.1 standard deviations
/// of the Gaussian cross-section; `I/I₀ = 2.1·10⁻⁴` there).
pub const MEMBRANE_CUTOFF: f64 = 1.75;

/// Bounding sphere and plane of one triangle, for pruning the membrane band.
struct TriangleBounds {
    centre: [f64; 3],
    radius: f64,
    /// Unit normal (zero for a degenerate triangle) and `normal · a`.
    normal: [f64; 3],
    offset: f64,
}

impl TriangleBounds {
    fn new(t: &[[f64; 3]; 3]) -> Self {
        let centre = [0, 1, 2].map(|a| (t[0][a] + t[1][a] + t[2][a]) / 3.0);
        let radius = t
            .iter()
            .map(|p| ((p[0] - centre[0]).powi(2) + (p[1] - centre[1]).powi(2) + (p[2] - centre[2]).powi(2)).sqrt())
            .fold(0.0, f64::max)
            // Rounding of the centroid must not prune a voxel at the band's edge.
            * (1.0 + 1e-12);
        let u = [0, 1, 2].map(|a| t[1][a] - t[0][a]);
        let v = [0, 1, 2].map(|a| t[2][a] - t[0][a]);
        let n = [u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]];
        let len = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
        // A degenerate triangle gets no plane test (a zero normal makes `rest` 0 ≤ band).
        let normal = if len > 0.0 { n.map(|c| c / len) } else { [0.0; 3] };
        let offset = normal[0] * t[0][0] + normal[1] * t[0][1] + normal[2] * t[0][2];
        Self { centre, radius, normal, offset }
    }
}

/// A triangle in its own orthonormal frame — origin at vertex `a`, `e1` along `ab`, `e2` in the
/// plane towards `c`, `n` normal — for fast point distances: `d² = h² + d₂²`, `h` the height
/// above the plane and `d₂` the in-plane distance to the 2D triangle `(0,0), (b,0), (c_u,c_v)`,
/// `c_v > 0`. Degenerate triangles fall back to [`point_triangle_distance2`].
struct TriangleFrame {
    a: [f64; 3],
    e1: [f64; 3],
    e2: [f64; 3],
    n: [f64; 3],
    b: f64,
    c: [f64; 2],
    /// Per edge (ab, bc, ca): start, direction, 1/|direction|².
    edges: [([f64; 2], [f64; 2], f64); 3],
    degenerate: Option<[[f64; 3]; 3]>,
}

impl TriangleFrame {
    fn new(t: &[[f64; 3]; 3]) -> Self {
        let sub = |u: [f64; 3], v: [f64; 3]| [u[0] - v[0], u[1] - v[1], u[2] - v[2]];
        let dot = |u: [f64; 3], v: [f64; 3]| u[0] * v[0] + u[1] * v[1] + u[2] * v[2];
        let [a, b, c] = *t;
        let ab = sub(b, a);
        let ac = sub(c, a);
        let n = [ab[1] * ac[2] - ab[2] * ac[1], ab[2] * ac[0] - ab[0] * ac[2], ab[0] * ac[1] - ab[1] * ac[0]];
        let (lab, ln) = (dot(ab, ab).sqrt(), dot(n, n).sqrt());
        let longest = dot(ab, ab).max(dot(ac, ac)).max(dot(sub(c, b), sub(c, b)));
        let mut frame = Self {
            a,
            e1: [0.0; 3],
            e2: [0.0; 3],
            n: [0.0; 3],
            b: 0.0,
            c: [0.0; 2],
            edges: [([0.0; 2], [0.0; 2], 0.0); 3],
            degenerate: None,
        };
        if !(ln > 1e-12 * longest && lab > 0.0) {
            frame.degenerate = Some(*t);
            return frame;
        }
        let e1 = ab.map(|v| v / lab);
        let nn = n.map(|v| v / ln);
        let e2 = [nn[1] * e1[2] - nn[2] * e1[1], nn[2] * e1[0] - nn[0] * e1[2], nn[0] * e1[1] - nn[1] * e1[0]];
        let cc = [dot(ac, e1), dot(ac, e2)];
        let pts = [[0.0, 0.0], [lab, 0.0], cc];
        for e in 0..3 {
            let (p, q) = (pts[e], pts[(e + 1) % 3]);
            let d = [q[0] - p[0], q[1] - p[1]];
            frame.edges[e] = (p, d, 1.0 / (d[0] * d[0] + d[1] * d[1]));
        }
        frame.e1 = e1;
        frame.e2 = e2;
        frame.n = nn;
        frame.b = lab;
        frame.c = cc;
        frame
    }

    /// Lowers each `row[m]` (a squared distance) to the squared distance from the voxel centre
    /// `(x0 + m·sx, y, z)` when that is smaller. Branch-free per voxel (so the loop vectorises):
    /// `d² = h² + d₂²`, where the in-plane part `d₂²` is 0 inside the 2D triangle (all three
    /// edge functions ≥ 0) and otherwise the smallest squared distance to its three edges (the
    /// distance to a convex polygon from outside is that to its boundary).
    fn improve_row(&self, x0: f64, sx: f64, y: f64, z: f64, row: &mut [f64]) {
        if let Some(t) = &self.degenerate {
            for (m, best) in row.iter_mut().enumerate() {
                *best = best.min(point_triangle_distance2([x0 + m as f64 * sx, y, z], t));
            }
            return;
        }
        let q = [x0 - self.a[0], y - self.a[1], z - self.a[2]];
        let dot = |w: [f64; 3]| q[0] * w[0] + q[1] * w[1] + q[2] * w[2];
        // Along the row the frame coordinates change linearly with the voxel index.
        let (h0, dh) = (dot(self.n), sx * self.n[0]);
        let (u0, du) = (dot(self.e1), sx * self.e1[0]);
        let (v0, dv) = (dot(self.e2), sx * self.e2[0]);
        let edge = |(s, d, inv): ([f64; 2], [f64; 2], f64), u: f64, v: f64| {
            let (ru, rv) = (u - s[0], v - s[1]);
            let side = d[0] * rv - d[1] * ru;
            let t = ((ru * d[0] + rv * d[1]) * inv).max(0.0).min(1.0);
            let (eu, ev) = (ru - t * d[0], rv - t * d[1]);
            (side, eu * eu + ev * ev)
        };
        let [e0, e1, e2] = self.edges;
        for (m, best) in row.iter_mut().enumerate() {
            let t = m as f64;
            let (h, u, v) = (h0 + t * dh, u0 + t * du, v0 + t * dv);
            let (s0, q0) = edge(e0, u, v);
            let (s1, q1) = edge(e1, u, v);
            let (s2, q2) = edge(e2, u, v);
            let inside = (s0 >= 0.0) & (s1 >= 0.0) & (s2 >= 0.0);
            let in_plane = if inside { 0.0 } else { q0.min(q1).min(q2) };
            let total = h * h + in_plane;
            if total < *best {
                *best = total;
            }
        }
    }
}

/// Parameters of the membrane signal image.
#[derive(Debug, Clone, PartialEq)]
pub struct MembraneSpec {
    /// Membrane thickness `t`: full width at half maximum of the Gaussian cross-section,
    /// physical units, finite and > 0. [`MembraneSpec::for_spacing`] uses 1.5 × the largest voxel
    /// spacing, so the sheet is sampled without gaps along every axis.
    pub thickness: f64,
    /// Peak intensity `I₀` on the interface, finite and > 0 (default 1).
    pub intensity: f64,
}

impl MembraneSpec {
    /// Thickness 1.5 × the largest spacing, intensity 1.
    pub fn for_spacing(spacing: [f64; 3]) -> Self {
        Self { thickness: 1.5 * spacing[0].max(spacing[1]).max(spacing[2]), intensity: 1.0 }
    }
}

impl Default for MembraneSpec {
    /// [`MembraneSpec::for_spacing`] of a unit spacing: thickness 1.5, intensity 1.
    fn default() -> Self {
        Self::for_spacing([1.0; 3])
    }
}

/// The membrane signal image of `mesh` on `grid`: `I(d) = I₀ exp(−4 ln 2 · d²/t²)` for
/// `d < 1.75 t` ([`MEMBRANE_CUTOFF`]), 0 beyond, `d` the exact distance from the voxel centre to the nearest triangle
/// (every interface, cell–cell and cell–medium alike). Output spacing = `grid.spacing`.
/// Fails on an invalid thickness or intensity, or beyond `grid.memory_limit`. The mesh needs no
/// closedness for this image.
pub fn membrane_image(mesh: &MultiMaterialMesh, grid: &Grid, spec: &MembraneSpec) -> Result<Image3<f32>, SynthError> {
    if !(spec.thickness.is_finite() && spec.thickness > 0.0) {
        return Err(SynthError::InvalidParameter {
            name: "membrane thickness",
            value: spec.thickness,
            accepted: "the thickness must be a finite number > 0 (physical units)",
        });
    }
    if !(spec.intensity.is_finite() && spec.intensity > 0.0) {
        return Err(SynthError::InvalidParameter {
            name: "membrane intensity",
            value: spec.intensity,
            accepted: "the intensity must be a finite number > 0",
        });
    }
    if mesh.num_triangles() == 0 {
        return Err(SynthError::EmptyMesh);
    }
    grid.check_memory("membrane image", 4)?;
    let [nz, ny, nx] = grid.shape;
    let [sz, sy, sx] = grid.spacing;
    let band = MEMBRANE_CUTOFF * spec.thickness;
    let band2 = band * band;
    // Physical coordinates relative to voxel (0, 0, 0).
    let verts: Vec<[f64; 3]> =
        mesh.vertices().iter().map(|p| [p[0] - grid.origin[0], p[1] - grid.origin[1], p[2] - grid.origin[2]]).collect();
    let tris: Vec<[[f64; 3]; 3]> = mesh.triangles().iter().map(|t| t.map(|v| verts[v as usize])).collect();
    let bounds: Vec<TriangleBounds> = tris.iter().map(TriangleBounds::new).collect();
    let frames: Vec<TriangleFrame> = tris.iter().map(TriangleFrame::new).collect();
    let buckets = SliceBuckets::build(nz, tris.len(), |t| {
        let b = &bounds[t];
        ((b.centre[2] - b.radius - band) / sz, (b.centre[2] + b.radius + band) / sz)
    });
    let falloff = 4.0 * std::f64::consts::LN_2 / (spec.thickness * spec.thickness);
    let mut data = vec![0f32; nz * ny * nx];
    data.par_chunks_mut((ny * nx).max(1)).enumerate().for_each_init(
        || vec![0f64; ny * nx],
        |d2, (i, slice)| {
            d2.fill(band2);
            let z = i as f64 * sz;
            for &t in buckets.of(i) {
                let b = &bounds[t as usize];
                // Voxels within the band of the triangle lie within `radius + band` of its
                // centroid and within `band` of its plane.
                let reach = b.radius + band;
                let dz = z - b.centre[2];
                let rem_z = reach * reach - dz * dz;
                if rem_z < 0.0 {
                    continue;
                }
                let rz = rem_z.sqrt();
                let j0 = ceil((b.centre[1] - rz) / sy).max(0.0);
                let j1 = floor((b.centre[1] + rz) / sy).min(ny as f64 - 1.0);
                if !(j0 <= j1) {
                    continue;
                }
                let frame = &frames[t as usize];
                for j in j0 as usize..=j1 as usize {
                    let y = j as f64 * sy;
                    let dy = y - b.centre[1];
                    let rem = rem_z - dy * dy;
                    if rem < 0.0 {
                        continue;
                    }
                    let r = rem.sqrt();
                    let (mut x0, mut x1) = (b.centre[0] - r, b.centre[0] + r);
                    // Signed plane distance along the row: n_x·x + rest.
                    let rest = b.normal[1] * y + b.normal[2] * z - b.offset;
                    if b.normal[0].abs() > 1e-9 {
                        let (u, v) = ((-band - rest) / b.normal[0], (band - rest) / b.normal[0]);
                        x0 = x0.max(u.min(v));
                        x1 = x1.min(u.max(v));
                    } else if rest.abs() > band {
                        continue;
                    }
                    let k0 = ceil(x0 / sx).max(0.0);
                    let k1 = floor(x1 / sx).min(nx as f64 - 1.0);
                    if !(k0 <= k1) {
                        continue;
                    }
                    let (k0, k1) = (k0 as usize, k1 as usize);
                    frame.improve_row(k0 as f64 * sx, sx, y, z, &mut d2[j * nx + k0..=j * nx + k1]);
                }
            }
            for (v, &d) in slice.iter_mut().zip(d2.iter()) {
                *v = if d < band2 { (spec.intensity * (-falloff * d).exp()) as f32 } else { 0.0 };
            }
        },
    );
    Ok(Image3 { data, shape: grid.shape, spacing: grid.spacing })
}

/// `⌈x⌉` for finite `x` (the same value as `f64::ceil`), inlined: without SSE4.1 the standard
/// one is a library call, and the membrane loop takes four per triangle row.
#[inline]
fn ceil(x: f64) -> f64 {
    if x.abs() >= 4503599627370496.0 {
        return x; // |x| ≥ 2⁵²: already an integer
    }
    let t = x as i64 as f64;
    if t < x { t + 1.0 } else { t }
}

/// `⌊x⌋` for finite `x` (the same value as `f64::floor`), inlined (see [`ceil`]).
#[inline]
fn floor(x: f64) -> f64 {
    if x.abs() >= 4503599627370496.0 {
        return x;
    }
    let t = x as i64 as f64;
    if t > x { t - 1.0 } else { t }
}

/// Squared distance from `p` to the closed triangle `t` (closest-point test by Voronoi regions of
/// the vertices, edges and face; Ericson, *Real-Time Collision Detection*, §5.1.5).
pub fn point_triangle_distance2(p: [f64; 3], t: &[[f64; 3]; 3]) -> f64 {
    let sub = |u: [f64; 3], v: [f64; 3]| [u[0] - v[0], u[1] - v[1], u[2] - v[2]];
    let dot = |u: [f64; 3], v: [f64; 3]| u[0] * v[0] + u[1] * v[1] + u[2] * v[2];
    let [a, b, c] = *t;
    let ab = sub(b, a);
    let ac = sub(c, a);
    let ap = sub(p, a);
    let d1 = dot(ab, ap);
    let d2 = dot(ac, ap);
    let dist2_to = |q: [f64; 3]| {
        let d = sub(p, q);
        dot(d, d)
    };
    if d1 <= 0.0 && d2 <= 0.0 {
        return dot(ap, ap);
    }
    let bp = sub(p, b);
    let d3 = dot(ab, bp);
    let d4 = dot(ac, bp);
    if d3 >= 0.0 && d4 <= d3 {
        return dot(bp, bp);
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        let v = d1 / (d1 - d3);
        return dist2_to([a[0] + v * ab[0], a[1] + v * ab[1], a[2] + v * ab[2]]);
    }
    let cp = sub(p, c);
    let d5 = dot(ab, cp);
    let d6 = dot(ac, cp);
    if d6 >= 0.0 && d5 <= d6 {
        return dot(cp, cp);
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        let w = d2 / (d2 - d6);
        return dist2_to([a[0] + w * ac[0], a[1] + w * ac[1], a[2] + w * ac[2]]);
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        let w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
        let bc = sub(c, b);
        return dist2_to([b[0] + w * bc[0], b[1] + w * bc[1], b[2] + w * bc[2]]);
    }
    let denom = va + vb + vc;
    if !(denom.abs() > 0.0) {
        // Degenerate triangle: the nearest of its three edges.
        return seg2(p, a, b).min(seg2(p, b, c)).min(seg2(p, a, c));
    }
    let v = vb / denom;
    let w = vc / denom;
    dist2_to([a[0] + ab[0] * v + ac[0] * w, a[1] + ab[1] * v + ac[1] * w, a[2] + ab[2] * v + ac[2] * w])
}

fn seg2(p: [f64; 3], a: [f64; 3], b: [f64; 3]) -> f64 {
    let ab = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
    let ap = [p[0] - a[0], p[1] - a[1], p[2] - a[2]];
    let l2 = ab[0] * ab[0] + ab[1] * ab[1] + ab[2] * ab[2];
    let s = if l2 > 0.0 { ((ap[0] * ab[0] + ap[1] * ab[1] + ap[2] * ab[2]) / l2).clamp(0.0, 1.0) } else { 0.0 };
    let d = [ap[0] - s * ab[0], ap[1] - s * ab[1], ap[2] - s * ab[2]];
    d[0] * d[0] + d[1] * d[1] + d[2] * d[2]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inlined_ceil_and_floor_match_the_standard_ones() {
        for x in [-3.5, -3.0, -2.999, -0.5, -0.0, 0.0, 1e-300, 0.5, 1.0, 2.0000001, 7.99, 1e15 + 0.5, 5e15, -1e17] {
            assert_eq!(ceil(x), x.ceil(), "ceil {x}");
            assert_eq!(floor(x), x.floor(), "floor {x}");
        }
    }

    /// Against a dense brute-force minimum over points sampled on the triangle.
    #[test]
    fn point_triangle_distance_matches_sampling() {
        let t = [[0.3, -0.2, 0.1], [2.1, 0.4, -0.3], [0.7, 1.9, 0.8]];
        let mut state = 12345u64;
        let mut rnd = || {
            state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (state >> 11) as f64 / (1u64 << 53) as f64 * 6.0 - 2.0
        };
        for _ in 0..200 {
            let p = [rnd(), rnd(), rnd()];
            let n = 300;
            let mut best = f64::INFINITY;
            for u in 0..=n {
                for v in 0..=(n - u) {
                    let (s, r) = (u as f64 / n as f64, v as f64 / n as f64);
                    let q = [0, 1, 2].map(|a| t[0][a] + s * (t[1][a] - t[0][a]) + r * (t[2][a] - t[0][a]));
                    let d = [0, 1, 2].map(|a| p[a] - q[a]);
                    best = best.min(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
                }
            }
            let exact = point_triangle_distance2(p, &t);
            assert!(exact <= best + 1e-12, "exact {exact} > sampled {best}");
            assert!(best.sqrt() - exact.sqrt() < 0.02, "exact {exact} ≪ sampled {best}");
        }
    }

    /// The displaced-point rule claims a shared edge or vertex for exactly one triangle of a
    /// planar fan around it.
    #[test]
    fn shared_vertex_claimed_once() {
        // A fan of 6 triangles around (0, 0), with the query exactly at the centre vertex and on
        // every spoke.
        let centre = Coord { x: 0.0, y: 0.0 };
        let ring: Vec<Coord<f64>> = (0..6)
            .map(|k| {
                let a = k as f64 * std::f64::consts::PI / 3.0;
                Coord { x: (2.0 * a.cos()).round(), y: (2.0 * a.sin()).round() }
            })
            .collect();
        let mut queries = vec![centre];
        for p in &ring {
            queries.push(Coord { x: p.x / 2.0, y: p.y / 2.0 });
        }
        for r in queries {
            let mut claims = 0;
            for k in 0..6 {
                let q = [centre, ring[k], ring[(k + 1) % 6]];
                let area = orient2d(q[0], q[1], q[2]);
                assert!(area != 0.0);
                if barycentric_weights(q, r, area > 0.0).is_some() {
                    claims += 1;
                }
                // The same triangle wound the other way claims the same points.
                let q2 = [centre, ring[(k + 1) % 6], ring[k]];
                assert_eq!(
                    barycentric_weights(q, r, area > 0.0).is_some(),
                    barycentric_weights(q2, r, area < 0.0).is_some()
                );
            }
            assert_eq!(claims, 1, "query ({}, {})", r.x, r.y);
        }
    }
}
