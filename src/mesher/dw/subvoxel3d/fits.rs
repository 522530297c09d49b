//! The local fits of the sub-voxel pass: an interface vertex's [`LocalSurface`] (principal plane
//! of its sites plus a quadratic height), a junction-line vertex's [`LineFit`] (its branches'
//! least-squares intersection, held on its level along the line), and both kinds made ahead of
//! the placement ([`InterfaceFits`], [`LineFits`]) so that they run beside sequential stages.

use nalgebra::{Matrix3, SMatrix, SVector, Vector3};
use rayon::prelude::*;

use super::rounds::staircase_merges;
use super::sites::{Grid, MaterialWindow};
use super::{V3, axpy, lattice_voxel, search_radius, vertex_materials};
use crate::core::Label;
use crate::core::vector::{cross, dot, sub};
use crate::image::LabelImage;
use crate::mesh::MultiMaterialMesh;
use crate::mesher::dw::SubvoxelOptions;

/// A local fit of an interface: in the frame of the sites' principal plane (origin at their
/// centroid `centre`, `e1`, `e2` in the plane, `n` its normal), the quadratic height
/// `h(u, v) = c₀ + c₁u + c₂v + c₃u² + c₄uv + c₅v²`; surface points are
/// `centre + u·e1 + v·e2 + h(u, v)·n`. The quadratic terms remove the bias a plane fit would have
/// on a curved interface (the sag of a cap of radius R on a sphere of radius ρ is R²/(2ρ)).
#[derive(Debug, Clone, Copy)]
pub(super) struct LocalSurface {
    centre: V3,
    e1: V3,
    e2: V3,
    n: V3,
    c: [f64; 6],
}

impl LocalSurface {
    fn at(&self, u: f64, v: f64) -> V3 {
        let h = self.c[0] + self.c[1] * u + self.c[2] * v + self.c[3] * u * u + self.c[4] * u * v + self.c[5] * v * v;
        axpy(h, self.n, axpy(v, self.e2, axpy(u, self.e1, self.centre)))
    }
    /// Partial derivatives of [`LocalSurface::at`] with respect to u and v.
    fn tangents(&self, u: f64, v: f64) -> (V3, V3) {
        let hu = self.c[1] + 2.0 * self.c[3] * u + self.c[4] * v;
        let hv = self.c[2] + self.c[4] * u + 2.0 * self.c[5] * v;
        (axpy(hu, self.n, self.e1), axpy(hv, self.n, self.e2))
    }
    /// Nearest surface point to `p` (Gauss–Newton on the parameters from the in-plane coordinates
    /// of `p`), with the unit normal there.
    pub(super) fn project(&self, p: V3) -> (V3, V3) {
        let d = sub(p, self.centre);
        let (mut u, mut v) = (dot(d, self.e1), dot(d, self.e2));
        for _ in 0..6 {
            let q = self.at(u, v);
            let (tu, tv) = self.tangents(u, v);
            let r = sub(p, q);
            let (a11, a12, a22) = (dot(tu, tu), dot(tu, tv), dot(tv, tv));
            let (b1, b2) = (dot(tu, r), dot(tv, r));
            let det = a11 * a22 - a12 * a12;
            if !(det > 1e-12) {
                break;
            }
            let (du, dv) = ((a22 * b1 - a12 * b2) / det, (a11 * b2 - a12 * b1) / det);
            u += du;
            v += dv;
            // A zero step is a fixed point: the remaining iterations would repeat it exactly.
            if du == 0.0 && dv == 0.0 {
                break;
            }
        }
        let (tu, tv) = self.tangents(u, v);
        let n = cross(tu, tv);
        let len = dot(n, n).sqrt();
        (self.at(u, v), [n[0] / len, n[1] / len, n[2] / len])
    }
}

/// Principal frame of points: centroid and the eigenvectors of their covariance by increasing
/// eigenvalue (`axes[0]` the normal of the best plane, `axes[2]` the best line direction), with
/// the eigenvalues.
fn principal_frame(points: &[V3]) -> Option<(V3, [V3; 3], [f64; 3])> {
    if points.len() < 3 {
        return None;
    }
    let n = points.len() as f64;
    let mut c = [0.0; 3];
    for p in points {
        for a in 0..3 {
            c[a] += p[a] / n;
        }
    }
    let mut cov = Matrix3::zeros();
    for p in points {
        let d = Vector3::from(sub(*p, c));
        cov += d * d.transpose();
    }
    let eig = cov.symmetric_eigen();
    let mut order = [0usize, 1, 2];
    order.sort_by(|&a, &b| eig.eigenvalues[a].total_cmp(&eig.eigenvalues[b]));
    let axis = |i: usize| {
        let col = eig.eigenvectors.column(order[i]);
        // Deterministic sign: largest component positive.
        let v = [col[0], col[1], col[2]];
        let big = (0..3).max_by(|&a, &b| v[a].abs().total_cmp(&v[b].abs()).then(b.cmp(&a))).unwrap_or(0);
        if v[big] < 0.0 { [-v[0], -v[1], -v[2]] } else { v }
    };
    let vals = [eig.eigenvalues[order[0]], eig.eigenvalues[order[1]], eig.eigenvalues[order[2]]];
    Some((c, [axis(0), axis(1), axis(2)], vals))
}

/// Fits a [`LocalSurface`] to at least 3 sites spread over a plane; the quadratic height when
/// there are at least 12 sites (else the plane).
fn fit_surface(points: &[V3]) -> Option<LocalSurface> {
    let (centre, axes, vals) = principal_frame(points)?;
    if !(vals[1] > 1e-9 * vals[2].max(1e-300)) {
        return None; // collinear sites: no plane
    }
    let [n, e1, _] = axes;
    let e2 = cross(n, e1);
    let mut surface = LocalSurface { centre, e1, e2, n, c: [0.0; 6] };
    if points.len() >= 12 {
        // Normal equations, the upper triangle accumulated and mirrored (b_r·b_c = b_c·b_r
        // exactly, so the matrix is that of the full outer products).
        let mut upper = [[0.0f64; 6]; 6];
        let mut rhs = [0.0f64; 6];
        for p in points {
            let d = sub(*p, centre);
            let (u, v, h) = (dot(d, e1), dot(d, e2), dot(d, n));
            let basis = [1.0, u, v, u * u, u * v, v * v];
            for r in 0..6 {
                for c in r..6 {
                    upper[r][c] += basis[r] * basis[c];
                }
                rhs[r] += basis[r] * h;
            }
        }
        let a = SMatrix::<f64, 6, 6>::from_fn(|r, c| upper[r.min(c)][r.max(c)]);
        let b = SVector::<f64, 6>::from(rhs);
        if let Some(x) = a.cholesky().map(|ch| ch.solve(&b)) {
            if x.iter().all(|c| c.is_finite()) {
                surface.c = [x[0], x[1], x[2], x[3], x[4], x[5]];
            }
        }
    }
    Some(surface)
}

/// Like [`fit_surface`], but keeps the plane unless the quadratic height departs from it by
/// more than `sag` somewhere on the sites: a branch fitted over 3R is often flat (sector
/// interfaces) and there the free quadratic only fits the ±½-voxel digitisation pattern, whose
/// extrapolation to the junction moved the line (0.3–0.4 voxel on the 3-sector phantom); a curved
/// branch (the 128³ doublet's sphere of radius 38 sags ≈ 1 voxel over 9 voxels) keeps it.
fn fit_branch(points: &[V3], sag: f64) -> Option<LocalSurface> {
    let mut s = fit_surface(points)?;
    let dev = points
        .iter()
        .map(|p| {
            let d = sub(*p, s.centre);
            let (u, v) = (dot(d, s.e1), dot(d, s.e2));
            (s.c[3] * u * u + s.c[4] * u * v + s.c[5] * v * v + s.c[1] * u + s.c[2] * v + s.c[0]).abs()
        })
        .fold(0.0, f64::max);
    if dev <= sag {
        s.c = [0.0; 6];
    }
    Some(s)
}

/// Largest departure (voxels of the coarsest axis) of a branch's quadratic fit from its plane
/// over its sites for which the plane is kept ([`fit_branch`]). Chosen from 0.2–1.0 on the
/// bench phantoms (64³–256³): 0.4 and above flatten the 256³ doublet (sphere of radius 77, whose
/// quadratic departs only ≈ 0.27 voxel from the plane over the reach; mean error 0.43° → 2.26° at
/// 0.4), 0.7 and above the 128³ one; 0.25 gives first-ring means 128³ 2.7/3.1/4.0° and 256³
/// 1.9/1.7/4.6° on the 3/4/8 sectors (no threshold does best on every scene).
const BRANCH_SAG: f64 = 0.25;

/// How far (in units of R) the branches of a junction line are fitted: 3R was best of 1.5, 2,
/// 3, 4 on the 64³ and 128³ doublets (mean angle error 2.3°/0.65°/1.1° at 3R; 7–14° at 1.5R, 3–8° at 4R).
const BRANCH_REACH: f64 = 3.0;

/// The interface fit of a vertex at `p` between `materials` (two labels, sorted): the
/// [`LocalSurface`] of their sites within `r` and the projection of `p` onto it; `None` when the
/// sites span no plane.
pub(super) fn interface_fit(
    grid: &Grid,
    window: &mut MaterialWindow,
    pair_buf: &mut Vec<Vec<V3>>,
    p: V3,
    r: f64,
    materials: &[Label],
) -> Option<(LocalSurface, V3)> {
    window.fill(grid, p, r, materials);
    window.pair_sites(grid, p, r, -1.0, pair_buf);
    let surface = fit_surface(&pair_buf[1])?;
    let (q, _) = surface.project(p);
    Some((surface, q))
}

/// Interface fits of boundary control points computed before the mesh exists, so that they can
/// run while the (sequential) tetrahedralization holds one thread: the fit of a vertex depends
/// only on its position and its two materials ([`interface_fit`]), and the materials of a
/// boundary control point's vertex are, as a rule, its voxel's label and the other label of its
/// face neighbours. The placement uses a fit when the vertex's materials are the guessed pair and
/// computes it otherwise, so the result is the same with or without them.
pub(crate) struct InterfaceFits {
    /// Voxel index of every control point, ascending.
    voxels: Vec<usize>,
    /// Per control point: the guessed pair and its fitted surface (`None` for a point not fitted,
    /// `Some((pair, None))` where the sites span no plane).
    fits: Vec<Option<([Label; 2], Option<LocalSurface>)>>,
}

impl InterfaceFits {
    /// The fits of the boundary control points (`points` physical, at the centres of `voxels`,
    /// ascending; `boundary[c]` whether point `c` is a boundary point) whose voxel has face
    /// neighbours of exactly one other label; in parallel.
    pub(crate) fn ahead(image: &LabelImage, points: &[V3], voxels: &[usize], boundary: &[bool], options: &SubvoxelOptions) -> Self {
        let [sz, sy, sx] = image.spacing;
        let [nz, ny, nx] = image.shape;
        let grid = Grid { image, s: [sx, sy, sz], n: [nx, ny, nz] };
        let r = search_radius(image, options);
        let guessed_pair = |v: usize| -> Option<[Label; 2]> {
            let own = image.label(v);
            let mut other: Option<Label> = None;
            let mut several = false;
            crate::image::boundary::for_each_face_neighbour(image, image.voxel(v), |n| {
                let l = image.label(n);
                if l != own {
                    match other {
                        None => other = Some(l),
                        Some(o) if o != l => several = true,
                        _ => {}
                    }
                }
            });
            let other = other.filter(|_| !several)?;
            Some([own.min(other), own.max(other)])
        };
        let fits = (0..points.len())
            .into_par_iter()
            .map_init(
                || (MaterialWindow::default(), Vec::new()),
                |(window, pair_buf), c| {
                    if !boundary[c] {
                        return None;
                    }
                    let pair = guessed_pair(voxels[c])?;
                    Some((pair, interface_fit(&grid, window, pair_buf, points[c], r, &pair).map(|(s, _)| s)))
                },
            )
            .collect();
        Self { voxels: voxels.to_vec(), fits }
    }

    /// The fit made for the vertex at lattice position `p` between `materials`, if any:
    /// `Some(fit)` when `p` is a control point's voxel centre fitted for exactly that pair (the
    /// surface and the projection of `p` onto it, as [`interface_fit`] gives them).
    pub(super) fn get(&self, image: &LabelImage, p: V3, materials: &[Label]) -> Option<Option<(LocalSurface, V3)>> {
        let at = self.voxels.binary_search(&lattice_voxel(image, p)?).ok()?;
        let (pair, surface) = self.fits[at]?;
        (pair.as_slice() == materials).then(|| surface.map(|s| (s, s.project(p).0)))
    }
}

/// A junction-line vertex's fit ([`line_fit`]): the least-squares point of its branches (before
/// the placement's distance check), the line direction, and the fitted branches with their
/// material pairs.
#[derive(Clone)]
pub(super) struct LineFit {
    pub(super) point: V3,
    pub(super) direction: V3,
    pub(super) branches: Vec<LocalSurface>,
    pub(super) pairs: Vec<[Label; 2]>,
}

/// The line direction could not be taken from the junction sites, and none was given.
#[derive(Debug)]
pub(super) struct NoLineDirection;

/// The fit of a junction-line vertex at `p` between `materials` (three or more, sorted, at most
/// 64): the line direction is the principal axis of the junction sites within 3R (else
/// `along_line`, the direction to its line neighbours); each material pair with sites within 3R
/// of the junction estimate, farther than one voxel from it, is fitted ([`fit_branch`]); the point
/// is the Gauss–Newton least-squares intersection of the branches, held on `p`'s level along the
/// line (see the module documentation).
#[allow(clippy::too_many_arguments)]
pub(super) fn line_fit(
    grid: &Grid,
    window: &mut MaterialWindow,
    buf: &mut Vec<V3>,
    pair_buf: &mut Vec<Vec<V3>>,
    p: V3,
    r: f64,
    materials: &[Label],
    along_line: Option<V3>,
) -> Result<LineFit, NoLineDirection> {
    let s_min = grid.s[0].min(grid.s[1]).min(grid.s[2]);
    let s_max = grid.s[0].max(grid.s[1]).max(grid.s[2]);
    // One window for both searches when it can: filled one coarsest voxel wider than the first
    // search needs, it usually also covers the second, around the estimate (the sites a search
    // finds do not depend on the window, only on the ball, as long as the window covers it).
    window.fill(grid, p, BRANCH_REACH * r + s_max, materials);
    window.junction_sites(grid, p, BRANCH_REACH * r, buf);
    let direction = match principal_frame(buf) {
        Some((_, axes, _)) => axes[2],
        None => along_line.ok_or(NoLineDirection)?,
    };
    let estimate = if buf.is_empty() {
        p
    } else {
        // Nearest junction sites' mean, moved along the line back to p's level.
        let n = buf.len() as f64;
        let mut m = [0.0; 3];
        for q in buf.iter() {
            for a in 0..3 {
                m[a] += q[a] / n;
            }
        }
        axpy(dot(sub(p, m), direction), direction, m)
    };
    let mut branches: Vec<LocalSurface> = Vec::new();
    let mut pairs: Vec<[Label; 2]> = Vec::new();
    if !window.covers(grid, estimate, BRANCH_REACH * r) {
        window.fill(grid, estimate, BRANCH_REACH * r, materials);
    }
    window.pair_sites(grid, estimate, BRANCH_REACH * r, s_min, pair_buf);
    let m = materials.len();
    for i in 0..m {
        for j in i + 1..m {
            if let Some(s) = fit_branch(&pair_buf[i * m + j], BRANCH_SAG * s_max) {
                branches.push(s);
                pairs.push([materials[i], materials[j]]);
            }
        }
    }
    let mut q = estimate;
    if branches.len() >= 2 {
        for _ in 0..4 {
            let mut a = Matrix3::zeros();
            let mut b = Vector3::zeros();
            for s in &branches {
                let (foot, n) = s.project(q);
                let n = Vector3::from(n);
                a += n * n.transpose();
                b += n * n.dot(&Vector3::from(foot));
            }
            let t = Vector3::from(direction);
            a += t * t.transpose();
            b += t * t.dot(&Vector3::from(p));
            let Some(sol) = a.try_inverse().map(|inv| inv * b) else { break };
            q = [sol[0], sol[1], sol[2]];
        }
    }
    Ok(LineFit { point: q, direction, branches, pairs })
}

/// Junction-line fits of the lattice mesh's line vertices computed while the connectivity
/// rounds run (on one thread, mostly): a merge keeps the surviving vertices' positions, and a
/// vertex's [`line_fit`] depends only on its position and materials, so the placement reuses a
/// fit when the vertex kept its materials, and fits otherwise. A vertex whose junction sites give
/// no direction is left to the placement (which then uses its line neighbours after the
/// rounds).
pub(super) struct LineFits {
    /// Voxel index of every fitted vertex, ascending.
    voxels: Vec<usize>,
    /// Per fitted vertex: its materials and fit.
    fits: Vec<(Vec<Label>, LineFit)>,
}

impl LineFits {
    /// The fits of the vertices of `mesh` (on voxel centres) with three to 64 materials that are
    /// not junction points and not merged away by the first staircase round; in parallel.
    pub(super) fn ahead(mesh: &MultiMaterialMesh, image: &LabelImage, options: &SubvoxelOptions) -> Self {
        let [sz, sy, sx] = image.spacing;
        let [nz, ny, nx] = image.shape;
        let grid = Grid { image, s: [sx, sy, sz], n: [nx, ny, nz] };
        let r = search_radius(image, options);
        let topo = mesh.topology();
        let mats = mesh.materials();
        // Skipped: junction points, and the vertices the first staircase round will merge away
        // (a quarter of the line vertices on the 8-sector phantom).
        let mut skip = vec![false; mesh.num_vertices()];
        for p in &topo.points {
            skip[p.vertex as usize] = true;
        }
        for (b, _) in staircase_merges(mesh) {
            skip[b as usize] = true;
        }
        let fitted: Vec<Option<(usize, Vec<Label>, LineFit)>> = (0..mesh.num_vertices() as u32)
            .into_par_iter()
            .map_init(
                || (MaterialWindow::default(), Vec::new(), Vec::new()),
                |(window, buf, pair_buf), v| {
                    if skip[v as usize] {
                        return None;
                    }
                    let materials = vertex_materials(topo, mats, v);
                    if materials.len() < 3 || materials.len() > 64 {
                        return None;
                    }
                    let p = mesh.vertices()[v as usize];
                    let voxel = lattice_voxel(image, p)?;
                    let fit = line_fit(&grid, window, buf, pair_buf, p, r, &materials, None).ok()?;
                    Some((voxel, materials, fit))
                },
            )
            .collect();
        let (voxels, fits) = fitted.into_iter().flatten().map(|(v, m, f)| (v, (m, f))).unzip();
        Self { voxels, fits }
    }

    /// The fit made for the vertex at lattice position `p` with exactly `materials`, if any.
    pub(super) fn get(&self, image: &LabelImage, p: V3, materials: &[Label]) -> Option<LineFit> {
        let at = self.voxels.binary_search(&lattice_voxel(image, p)?).ok()?;
        let (m, fit) = &self.fits[at];
        (m.as_slice() == materials).then(|| fit.clone())
    }
}
