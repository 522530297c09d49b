//! Sub-voxel vertex placement for the 3D mesher (issue 4, item 8). The Delaunay-watershed vertices
//! are voxel centres of the two-voxel-thick boundary band, so every surface zig-zags by ±½ voxel
//! around the true interface and contact angles carry a resolution-dependent bias. This pass moves
//! the vertices onto the label boundary itself, keeping the connectivity:
//!
//! - **Staircase removal** (connectivity, before any move): see `dissolve_staircase` — the
//!   triangles lying along a digitised junction line are removed by merging their middle vertex
//!   into a line neighbour, so the line runs along the junction instead of across it, and thin
//!   strips of a cell–cell interface between two lines (a split 4-fold line) are collapsed. Each
//!   merge is checked locally (closed, oriented, no duplicate or zero-area triangle, every cell
//!   kept with positive volume), the result once globally (after all rounds; per round only
//!   when that fails).
//! - **Line fragments** (connectivity, after the staircase): see `collapse_line_fragments` — a
//!   junction line of one or two edges whose materials also run along a longer line (a piece cut
//!   off by a tangle, e.g. where an 8-fold axis meets the ball surface) is collapsed onto one of
//!   its end points, with the same checks.
//! - **Sites** (found on demand in a voxel window around each vertex): the midpoint of every
//!   pair of face-adjacent voxels with labels `{a, b}`, a ≠ b — an unbiased sample of where the
//!   continuous interface crosses between them; and the centre of every 2×2 voxel square (a
//!   voxel-grid edge) holding three or more labels — a sample of a junction line.
//! - An **interface vertex** (all its triangles between the same `{a, b}`) is projected onto a
//!   local fit of the `{a, b}` sites within R: principal plane of the sites (total least squares)
//!   and over it a least-squares quadratic height `h(u, v)` (see `LocalSurface`), so curved
//!   interfaces are not flattened.
//! - A **junction-line vertex** (three materials, on a junction line) goes to the least-squares
//!   intersection of its branches: each pair of the line's materials is fitted (a plane, or plane +
//!   quadratic where the quadratic departs from the plane by more than `BRANCH_SAG`)
//!   from its sites within 3R farther than one voxel from the estimate (the digitised junction
//!   corrupts the nearest ones); Gauss–Newton on `Σ_i dist(p, surface_i)² + (t·(p − p₀))²`, with
//!   `t` the line direction (principal axis of the junction sites), so the vertex moves only
//!   across its line. Kept when it stays within R of its lattice position.
//! - A vertex of a line of **four or more materials** is placed the same way (branches: the
//!   material pairs that have sites).
//! - **Junction points** (where lines meet) stay fixed.
//! - **Pinning** (after smoothing): the third vertex of every triangle on a junction edge is
//!   projected onto the plane through that edge spanned by the edge and its branch's tangent
//!   plane at the junction, so the triangle leaves the junction along the interface's tangent —
//!   what a contact angle measures — rather than along a chord of the curved interface.
//! - **Box vertices** (on the box of voxel centres, where the closing faces of cut cells lie) are
//!   moved out by half a voxel onto the true image box (the outer faces of the border voxels), so a
//!   cut cell encloses its whole border voxels; a box vertex on the rim of a cut face is first
//!   projected like an interface vertex, then snapped.
//! - **Smoothing** (junction-preserving, Jacobi, factor ½; the junction lines first get 4× as
//!   many passes on their own, to straighten the lattice staircase): interface vertices move towards the
//!   mean of their neighbours and are re-projected onto their own fitted surface (so they stay in
//!   their interface); junction-line vertices move towards the mean of their two line neighbours
//!   and are re-projected onto their fitted line (they slide along it); junction points and box
//!   vertices stay fixed.
//!
//! R = `search_radius` × the coarsest voxel spacing. No vertex moves farther than R from its
//! lattice position. A triangle whose normal would turn by more than 120° or whose area would
//! collapse (below 1 % of its lattice area) moves its vertices back towards their lattice (box:
//! snapped) positions — only its interface vertices when it has moved ones (the line vertices
//! carry the contact angles), halfway at a time for `BACKOFF_STEPS` steps, then all the way —
//! until none is left; if the result still fails `validate()`, the lattice mesh is returned unchanged
//! and the report says so. Parallel over vertices, deterministic (each vertex's result depends on
//! the previous iterate only).

use nalgebra::{Matrix3, SMatrix, SVector, Vector3};
use rayon::prelude::*;

use super::{SubvoxelOptions, SubvoxelReport};
use crate::core::vector::{cross, dot, sub};
use crate::image::{LabelImage, LabelRun};
use crate::core::Label;
use crate::mesh::MultiMaterialMesh;

type V3 = [f64; 3];

fn axpy(a: f64, x: V3, y: V3) -> V3 {
    [a * x[0] + y[0], a * x[1] + y[1], a * x[2] + y[2]]
}
/// `x.floor()` for |x| < 2⁶³ without the libm call (the baseline x86-64 target has no rounding
/// instruction, and the window searches round twice per row); −0 comes out as +0.
fn floor(x: f64) -> f64 {
    let t = x as i64 as f64;
    if t > x { t - 1.0 } else { t }
}

/// `x.ceil()` for |x| < 2⁶³, as [`floor`].
fn ceil(x: f64) -> f64 {
    let t = x as i64 as f64;
    if t < x { t + 1.0 } else { t }
}

fn dist(a: V3, b: V3) -> f64 {
    dot(sub(a, b), sub(a, b)).sqrt()
}

/// A local fit of an interface: in the frame of the sites' principal plane (origin at their
/// centroid `centre`, `e1`, `e2` in the plane, `n` its normal), the quadratic height
/// `h(u, v) = c₀ + c₁u + c₂v + c₃u² + c₄uv + c₅v²`; surface points are
/// `centre + u·e1 + v·e2 + h(u, v)·n`. The quadratic terms remove the bias a plane fit would have
/// on a curved interface (the sag of a cap of radius R on a sphere of radius ρ is R²/(2ρ)).
#[derive(Debug, Clone, Copy)]
struct LocalSurface {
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
    fn project(&self, p: V3) -> (V3, V3) {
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

/// The 2×2 voxel squares at a voxel: its forward neighbours `(x, y, z)` offsets along two axes,
/// spanning the square around the grid edge parallel to the third (x, then y, then z).
const SQUARE_SIDES: [([usize; 3], [usize; 3]); 3] =
    [([0, 1, 0], [0, 0, 1]), ([1, 0, 0], [0, 0, 1]), ([1, 0, 0], [0, 1, 0])];

/// Voxel-grid geometry used to collect sites.
struct Grid<'a> {
    image: &'a LabelImage,
    /// Spacing `(sx, sy, sz)` in point order.
    s: V3,
    /// `(nx, ny, nz)`.
    n: [usize; 3],
}

impl Grid<'_> {
    #[cfg(test)]
    fn label(&self, k: usize, j: usize, i: usize) -> Label {
        self.image.label((i * self.n[1] + j) * self.n[0] + k)
    }
    /// Voxel range (x, y, z) within `r` of `p` (clamped to the image).
    fn window(&self, p: V3, r: f64) -> [(usize, usize); 3] {
        std::array::from_fn(|a| {
            let lo = floor((p[a] - r) / self.s[a]).max(0.0) as usize;
            let hi = (ceil((p[a] + r) / self.s[a]).max(0.0) as usize).min(self.n[a] - 1);
            (lo.min(self.n[a] - 1), hi)
        })
    }
    /// Interface sites of the pair `pair` (a < b) within `r` of `p`, farther than `exclude` from
    /// it, in voxel order. The reference for [`MaterialWindow::pair_sites`].
    #[cfg(test)]
    fn interface_sites(&self, p: V3, r: f64, exclude: f64, pair: [Label; 2], out: &mut Vec<V3>) {
        out.clear();
        let [(k0, k1), (j0, j1), (i0, i1)] = self.window(p, r);
        for i in i0..=i1 {
            for j in j0..=j1 {
                for k in k0..=k1 {
                    let l = self.label(k, j, i);
                    if l != pair[0] && l != pair[1] {
                        continue;
                    }
                    let other = if l == pair[0] { pair[1] } else { pair[0] };
                    let c = [k as f64 * self.s[0], j as f64 * self.s[1], i as f64 * self.s[2]];
                    // Forward neighbours only, so each pair is seen once.
                    let mut push = |q: V3| {
                        let d = dist(q, p);
                        if d <= r && d > exclude {
                            out.push(q);
                        }
                    };
                    if k < k1 && self.label(k + 1, j, i) == other {
                        push([c[0] + 0.5 * self.s[0], c[1], c[2]]);
                    }
                    if j < j1 && self.label(k, j + 1, i) == other {
                        push([c[0], c[1] + 0.5 * self.s[1], c[2]]);
                    }
                    if i < i1 && self.label(k, j, i + 1) == other {
                        push([c[0], c[1], c[2] + 0.5 * self.s[2]]);
                    }
                }
            }
        }
    }
    /// Junction-line sites within `r` of `p`: centres of 2×2 voxel squares whose label set is
    /// exactly `materials` (sorted). The reference for [`MaterialWindow::junction_sites`].
    #[cfg(test)]
    fn junction_sites(&self, p: V3, r: f64, materials: &[Label], out: &mut Vec<V3>) {
        out.clear();
        let [(k0, k1), (j0, j1), (i0, i1)] = self.window(p, r);
        let mut set: Vec<Label> = Vec::with_capacity(4);
        for i in i0..=i1 {
            for j in j0..=j1 {
                for k in k0..=k1 {
                    let c = [k as f64 * self.s[0], j as f64 * self.s[1], i as f64 * self.s[2]];
                    // Squares spanned by the voxel and its forward neighbours along two axes,
                    // around the grid edge parallel to the third axis.
                    for (da, db) in SQUARE_SIDES {
                        let (ka, ja, ia) = (k + da[0], j + da[1], i + da[2]);
                        let (kb, jb, ib) = (k + db[0], j + db[1], i + db[2]);
                        if ka > k1 || ja > j1 || ia > i1 || kb > k1 || jb > j1 || ib > i1 {
                            continue;
                        }
                        set.clear();
                        set.extend([
                            self.label(k, j, i),
                            self.label(ka, ja, ia),
                            self.label(kb, jb, ib),
                            self.label(k + da[0] + db[0], j + da[1] + db[1], i + da[2] + db[2]),
                        ]);
                        set.sort_unstable();
                        set.dedup();
                        if set.as_slice() != materials {
                            continue;
                        }
                        let mut q = c;
                        for a in 0..3 {
                            q[a] += 0.5 * (da[a] + db[a]) as f64 * self.s[a];
                        }
                        if dist(q, p) <= r {
                            out.push(q);
                        }
                    }
                }
            }
        }
    }
}

/// No material of the window's list ([`MaterialWindow::index`]).
const NOT_LISTED: u8 = u8::MAX;
/// Bytes per word of the window's eight-voxels-at-a-time scans.
const WORD: usize = 8;

/// The high bit of every non-zero byte of `v` (the others are 0).
#[inline(always)]
fn nonzero_bytes(v: u64) -> u64 {
    const LOW: u64 = 0x7f7f_7f7f_7f7f_7f7f;
    (((v & LOW) + LOW) | v) & !LOW
}

/// The labels of a voxel window around a vertex, as indices into the vertex's short material list
/// (`NOT_LISTED` for any other label). The site searches below scan the window once for all
/// material pairs with one byte per voxel, instead of once per pair over the `u32` labels: a
/// junction-line vertex of m materials needs its junction sites and the sites of m(m−1)/2 pairs
/// within 3R (19³ voxels at R = 3). The sites and their order are exactly those of the per-pair
/// scans `Grid::interface_sites` / `Grid::junction_sites` (unit-tested against them).
#[derive(Default)]
struct MaterialWindow {
    /// First voxel `(k, j, i)` of the window.
    lo: [usize; 3],
    /// Voxels along x, y, z.
    len: [usize; 3],
    /// Material index per voxel, x fastest.
    index: Vec<u8>,
    /// Number of listed materials (≤ 64).
    count: usize,
}

impl MaterialWindow {
    /// Fills the window of voxels within `r` of `p` for `materials` (sorted, at most 64).
    fn fill(&mut self, grid: &Grid, p: V3, r: f64, materials: &[Label]) {
        debug_assert!(materials.len() <= 64);
        let [(k0, k1), (j0, j1), (i0, i1)] = grid.window(p, r);
        self.lo = [k0, j0, i0];
        self.len = [k1 + 1 - k0, j1 + 1 - j0, i1 + 1 - i0];
        self.count = materials.len();
        self.index.clear();
        let (nx, ny) = (grid.n[0], grid.n[1]);
        for i in i0..=i1 {
            for j in j0..=j1 {
                match grid.image.labels.run((i * ny + j) * nx + k0, k1 + 1 - k0) {
                    LabelRun::Narrow(row) => self.extend_row(row, materials),
                    LabelRun::Wide(row) => self.extend_row(row, materials),
                }
            }
        }
        // Padding, so that `word` may read 8 bytes from one past any voxel of the window.
        self.index.extend([NOT_LISTED; WORD + 1]);
    }

    /// Appends the material indices of one row of labels: one compare-and-select pass over the
    /// row per material (the materials are distinct, so at most one matches a voxel), which the
    /// compiler vectorises; a material that does not fit the row's label type matches nothing.
    fn extend_row<T: Copy + PartialEq + TryFrom<Label>>(&mut self, row: &[T], materials: &[Label]) {
        let start = self.index.len();
        self.index.resize(start + row.len(), NOT_LISTED);
        let out = &mut self.index[start..];
        for (x, &m) in materials.iter().enumerate() {
            let Ok(m) = T::try_from(m) else { continue };
            let x = x as u8;
            for (o, &l) in out.iter_mut().zip(row) {
                *o = if l == m { x } else { *o };
            }
        }
    }

    /// The 8 material indices from flat position `at` on, as the bytes of a little-endian word
    /// (the window is padded, so `at` may be any voxel's position plus one).
    #[inline(always)]
    fn word(&self, at: usize) -> u64 {
        let bytes: [u8; WORD] = self.index[at..at + WORD].try_into().expect("8 bytes");
        u64::from_le_bytes(bytes)
    }

    /// Calls `visit(dk)`, in ascending order, for every listed voxel `dk` of row `(dj, di)` that
    /// differs from at least one of its forward neighbours (x, y, z): only those can own an
    /// interface site, or a junction site of three or more materials. A neighbour outside the
    /// window counts as equal; the last voxel of a row may be visited without differing (its
    /// word compares it with the next row's first voxel), the caller's exact checks decide.
    /// Eight voxels per step: most of a window lies inside one material.
    #[inline(always)]
    fn for_each_changing(&self, dj: usize, di: usize, mut visit: impl FnMut(usize)) {
        let [lx, ly, lz] = self.len;
        let here = (di * ly + dj) * lx;
        // A missing neighbour row is replaced by the row itself: equal everywhere.
        let up_y = if dj + 1 < ly { here + lx } else { here };
        let up_z = if di + 1 < lz { here + lx * ly } else { here };
        let mut c = 0;
        while c < lx {
            let a = self.word(here + c);
            let changes = (a ^ self.word(here + c + 1)) | (a ^ self.word(up_y + c)) | (a ^ self.word(up_z + c));
            let mut hits = nonzero_bytes(changes) & nonzero_bytes(!a);
            if lx - c < WORD {
                hits &= (1u64 << (8 * (lx - c))) - 1;
            }
            while hits != 0 {
                visit(c + (hits.trailing_zeros() / 8) as usize);
                hits &= hits - 1;
            }
            c += WORD;
        }
    }

    /// Whether the window holds every voxel of `grid.window(p, r)` (the voxels a search within
    /// `r` of `p` reads).
    fn covers(&self, grid: &Grid, p: V3, r: f64) -> bool {
        grid.window(p, r).iter().enumerate().all(|(a, &(lo, hi))| lo >= self.lo[a] && hi < self.lo[a] + self.len[a])
    }

    fn centre(&self, grid: &Grid, dk: usize, dj: usize, di: usize) -> V3 {
        let [k0, j0, i0] = self.lo;
        [(k0 + dk) as f64 * grid.s[0], (j0 + dj) as f64 * grid.s[1], (i0 + di) as f64 * grid.s[2]]
    }

    /// Whether row `(dj, di)` can own a site within `r` of `p`: every site of a voxel (interface
    /// midpoint or junction-square centre) lies in the box from its centre `c` to
    /// `c + ½·spacing`, so a row whose boxes are farther than `r` from `p` across y and z alone
    /// owns none (with a relative margin of 1e-9; the exact distance test stays with the
    /// caller, so the sites are exactly those of a full scan).
    fn row_reaches(&self, grid: &Grid, p: V3, r: f64, dj: usize, di: usize) -> bool {
        let c = self.centre(grid, 0, dj, di);
        let gap = |a: usize| (c[a] - p[a]).max(p[a] - c[a] - 0.5 * grid.s[a]).max(0.0);
        gap(1) * gap(1) + gap(2) * gap(2) <= r * r * (1.0 + 1e-9)
    }

    /// Row `(dj, di)` of the window's material indices.
    fn row(&self, dj: usize, di: usize) -> &[u8] {
        let start = (di * self.len[1] + dj) * self.len[0];
        &self.index[start..start + self.len[0]]
    }

    /// Junction-line sites within `r` of `p`: centres of the 2×2 voxel squares whose labels are
    /// exactly the listed materials (as `Grid::junction_sites`). With three listed materials or
    /// more a square needs as many distinct ones, so a voxel whose three forward neighbours all
    /// repeat its own material (or lie outside the window) owns no site and is skipped after
    /// three reads: most voxels of the window are inside one cell.
    fn junction_sites(&self, grid: &Grid, p: V3, r: f64, out: &mut Vec<V3>) {
        out.clear();
        if self.count > 4 {
            return; // four voxels cannot hold five materials
        }
        let full: u64 = (1u64 << self.count) - 1;
        let [lx, ly, lz] = self.len;
        for di in 0..lz {
            for dj in 0..ly {
                if !self.row_reaches(grid, p, r, dj, di) {
                    continue;
                }
                let here = self.row(dj, di);
                // Rows of the forward neighbours along y and z and of the diagonal one (empty
                // outside the window: no square reaches there).
                let up_y: &[u8] = if dj + 1 < ly { self.row(dj + 1, di) } else { &[] };
                let up_z: &[u8] = if di + 1 < lz { self.row(dj, di + 1) } else { &[] };
                let up_yz: &[u8] = if dj + 1 < ly && di + 1 < lz { self.row(dj + 1, di + 1) } else { &[] };
                let mut visit = |dk: usize| {
                    let a = here[dk];
                    if a == NOT_LISTED {
                        return;
                    }
                    let (x, y, z) = (here.get(dk + 1), up_y.get(dk), up_z.get(dk));
                    // The squares in SQUARE_SIDES order: (y, z), (x, z), (x, y); each as its three
                    // voxels besides this one, `None` when one lies outside the window.
                    let squares = [
                        y.zip(z).zip(up_yz.get(dk)).map(|((&b, &c), &d)| [b, c, d]),
                        x.zip(z).zip(up_z.get(dk + 1)).map(|((&b, &c), &d)| [b, c, d]),
                        x.zip(y).zip(up_y.get(dk + 1)).map(|((&b, &c), &d)| [b, c, d]),
                    ];
                    for ((da, db), others) in SQUARE_SIDES.into_iter().zip(squares) {
                        let Some(others) = others else { continue };
                        if others.contains(&NOT_LISTED) {
                            continue;
                        }
                        let mask = others.iter().fold(1u64 << a, |m, &x| m | 1u64 << x);
                        if mask != full {
                            continue;
                        }
                        let mut q = self.centre(grid, dk, dj, di);
                        for ax in 0..3 {
                            q[ax] += 0.5 * (da[ax] + db[ax]) as f64 * grid.s[ax];
                        }
                        if dist(q, p) <= r {
                            out.push(q);
                        }
                    }
                };
                if self.count >= 3 {
                    // A square of three or more materials holds as many distinct voxels, so a
                    // voxel whose forward neighbours all repeat its material owns none.
                    self.for_each_changing(dj, di, &mut visit);
                } else {
                    (0..lx).for_each(&mut visit);
                }
            }
        }
    }

    /// Interface sites of every pair of listed materials within `r` of `p` and farther than
    /// `exclude` from it: `out[x·count + y]` (x < y) gets those of `(materials[x], materials[y])`,
    /// in the order of `Grid::interface_sites` for that pair. `out` is resized to count².
    fn pair_sites(&self, grid: &Grid, p: V3, r: f64, exclude: f64, out: &mut Vec<Vec<V3>>) {
        let m = self.count;
        out.resize_with(m * m, Vec::new);
        for o in out.iter_mut() {
            o.clear();
        }
        let [ly, lz] = [self.len[1], self.len[2]];
        for di in 0..lz {
            for dj in 0..ly {
                if !self.row_reaches(grid, p, r, dj, di) {
                    continue;
                }
                let here = self.row(dj, di);
                let up_y: &[u8] = if dj + 1 < ly { self.row(dj + 1, di) } else { &[] };
                let up_z: &[u8] = if di + 1 < lz { self.row(dj, di + 1) } else { &[] };
                // A site lies between a voxel and a forward neighbour of another material.
                self.for_each_changing(dj, di, |dk| {
                    let a = here[dk];
                    // Forward neighbours only (x, y, z), so each pair of voxels is seen once.
                    let forward = [here.get(dk + 1), up_y.get(dk), up_z.get(dk)];
                    for (axis, b) in forward.into_iter().enumerate() {
                        let Some(&b) = b else { continue };
                        if b == NOT_LISTED || b == a {
                            continue;
                        }
                        let mut q = self.centre(grid, dk, dj, di);
                        q[axis] += 0.5 * grid.s[axis];
                        let d = dist(q, p);
                        if d <= r && d > exclude {
                            let (x, y) = (a.min(b) as usize, a.max(b) as usize);
                            out[x * m + y].push(q);
                        }
                    }
                });
            }
        }
    }
}

/// What a vertex is, for placement and smoothing.
#[derive(Debug, Clone, Copy)]
enum Role {
    /// Left where it is (junction point, or nothing to fit).
    Fixed,
    /// On one interface, with its fitted surface.
    Interface(LocalSurface),
    /// On a junction line: a point on it and its unit direction.
    Line(V3, V3),
}

/// The tangent plane of one branch of a junction line at the junction: `pair` its materials.
#[derive(Debug, Clone, Copy)]
struct Branch {
    pair: [Label; 2],
    normal: V3,
}

/// Line-only smoothing passes per interface smoothing pass.
const LINE_SMOOTHING_FACTOR: usize = 4;

/// Largest departure (voxels of the coarsest axis) of a branch's quadratic fit from its plane
/// over its sites for which the plane is kept ([`fit_branch`]). Chosen from 0.2–1.0 on the
/// bench phantoms (64³–256³): 0.4 and above flatten the 256³ doublet (sphere of radius 77, whose
/// quadratic departs only ≈ 0.27 voxel from the plane over the reach; mean error 0.43° → 2.26° at
/// 0.4), 0.7 and above the 128³ one; 0.25 gives first-ring means 128³ 2.7/3.1/4.0° and 256³
/// 1.9/1.7/4.6° on the 3/4/8 sectors (no threshold does best on every scene).
const BRANCH_SAG: f64 = 0.25;

/// Halvings of a vertex's move towards its fallback position before it is sent there outright,
/// when one of its triangles flips or collapses.
const BACKOFF_STEPS: u8 = 3;

/// How far (in units of R) the branches of a junction line are fitted: 3R was best of 1.5, 2,
/// 3, 4 on the 64³ and 128³ doublets (mean angle error 2.3°/0.65°/1.1° at 3R; 7–14° at 1.5R, 3–8° at 4R).
const BRANCH_REACH: f64 = 3.0;

/// Moves the vertices of a lattice mesh from [`super::mesh_3d`] onto the sub-voxel boundary (see
/// the module documentation).
pub fn refine_3d(
    mesh: &MultiMaterialMesh,
    image: &LabelImage,
    options: &SubvoxelOptions,
) -> (MultiMaterialMesh, SubvoxelReport) {
    refine_3d_with_fits(mesh, image, options, None)
}

/// [`refine_3d`], reusing the interface fits made ahead (`ahead`, see [`InterfaceFits`]); the
/// result is the same.
pub(crate) fn refine_3d_with_fits(
    mesh: &MultiMaterialMesh,
    image: &LabelImage,
    options: &SubvoxelOptions,
    ahead: Option<&InterfaceFits>,
) -> (MultiMaterialMesh, SubvoxelReport) {
    // The connectivity rounds on one merge structure, each round's plan read off the junction
    // neighbourhood only ([`rounds_on_junctions`]), the result checked once globally. Should that
    // check fail, the rounds are redone on whole meshes with a `validate()` per round and its
    // fallback ([`checked_connectivity_rounds`]). Either way the mesh handed to the placement is
    // valid or the checked rounds' result.
    // The rounds are sequential: the other threads meanwhile fit the junction lines. Both read
    // the lattice mesh's topology, built here once rather than by whichever side comes first.
    let _ = mesh.topology();
    let (fast, ahead_lines) = rayon::join(
        || rounds_on_junctions(mesh).filter(|m| cell_labels(m) == cell_labels(mesh) && m.validate().is_valid()),
        || LineFits::ahead(mesh, image, options),
    );
    let current = fast.unwrap_or_else(|| checked_connectivity_rounds(mesh));
    place(&current, image, options, ahead, Some(&ahead_lines))
}

/// The search radius R of the sub-voxel pass: `search_radius` (at least ½) × the coarsest
/// spacing.
fn search_radius(image: &LabelImage, options: &SubvoxelOptions) -> f64 {
    let [sz, sy, sx] = image.spacing;
    options.search_radius.max(0.5) * sx.max(sy).max(sz)
}

/// The interface fit of a vertex at `p` between `materials` (two labels, sorted): the
/// [`LocalSurface`] of their sites within `r` and the projection of `p` onto it; `None` when the
/// sites span no plane.
fn interface_fit(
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
    fn get(&self, image: &LabelImage, p: V3, materials: &[Label]) -> Option<Option<(LocalSurface, V3)>> {
        let at = self.voxels.binary_search(&lattice_voxel(image, p)?).ok()?;
        let (pair, surface) = self.fits[at]?;
        (pair.as_slice() == materials).then(|| surface.map(|s| (s, s.project(p).0)))
    }
}

/// A junction-line vertex's fit ([`line_fit`]): the least-squares point of its branches (before
/// the placement's distance check), the line direction, and the fitted branches with their
/// material pairs.
#[derive(Clone)]
struct LineFit {
    point: V3,
    direction: V3,
    branches: Vec<LocalSurface>,
    pairs: Vec<[Label; 2]>,
}

/// The line direction could not be taken from the junction sites, and none was given.
#[derive(Debug)]
struct NoLineDirection;

/// The fit of a junction-line vertex at `p` between `materials` (three or more, sorted, at most
/// 64): the line direction is the principal axis of the junction sites within 3R (else
/// `along_line`, the direction to its line neighbours); each material pair with sites within 3R
/// of the junction estimate, farther than one voxel from it, is fitted ([`fit_branch`]); the point
/// is the Gauss–Newton least-squares intersection of the branches, held on `p`'s level along the
/// line (see the module documentation).
#[allow(clippy::too_many_arguments)]
fn line_fit(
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
struct LineFits {
    /// Voxel index of every fitted vertex, ascending.
    voxels: Vec<usize>,
    /// Per fitted vertex: its materials and fit.
    fits: Vec<(Vec<Label>, LineFit)>,
}

impl LineFits {
    /// The fits of the vertices of `mesh` (on voxel centres) with three to 64 materials that are
    /// not junction points and not merged away by the first staircase round; in parallel.
    fn ahead(mesh: &MultiMaterialMesh, image: &LabelImage, options: &SubvoxelOptions) -> Self {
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
    fn get(&self, image: &LabelImage, p: V3, materials: &[Label]) -> Option<LineFit> {
        let at = self.voxels.binary_search(&lattice_voxel(image, p)?).ok()?;
        let (m, fit) = &self.fits[at];
        (m.as_slice() == materials).then(|| fit.clone())
    }
}

/// The materials of the triangles around vertex `v`, ascending.
fn vertex_materials(topo: &crate::mesh::Topology, materials: &[[Label; 2]], v: u32) -> Vec<Label> {
    let mut m: Vec<Label> = topo.vertex_triangles(v).iter().flat_map(|&t| materials[t as usize]).collect();
    m.sort_unstable();
    m.dedup();
    m
}

/// The voxel whose centre is exactly `p`, if any.
fn lattice_voxel(image: &LabelImage, p: V3) -> Option<usize> {
    let [sz, sy, sx] = image.spacing;
    let [nz, ny, nx] = image.shape;
    let index = |c: f64, s: f64, n: usize| -> Option<usize> {
        let u = (c / s).round();
        (u >= 0.0 && u < n as f64).then_some(u as usize)
    };
    let (k, j, i) = (index(p[0], sx, nx)?, index(p[1], sy, ny)?, index(p[2], sz, nz)?);
    ([k as f64 * sx, j as f64 * sy, i as f64 * sz] == p).then_some((i * ny + j) * nx + k)
}

/// The staircase rounds, then the fragment rounds, on one [`MergeMesh`] of the whole mesh: the
/// same merges, in the same order, as [`checked_connectivity_rounds`] when all of its rounds pass
/// their check (the rule), at a fraction of the cost. Each round's plan
/// ([`staircase_merges`], [`fragment_plans`]) reads only the junction lines, their points and
/// the triangles around their vertices, so it is computed on the **junction view**: the live
/// triangles with a vertex in a set `J`, on all vertices. The view gives the same plan as the
/// whole mesh when `J` holds every end of an edge with three or more triangles, since then the
/// view holds every triangle around each such vertex (so the same junction edges, lines and
/// points, numbered in the same relative order) and the rung test sees whole edges. Initially
/// `J` is the ends of those edges; a merge `b → a` only changes triangles at `a`, so a new such
/// edge has `a` as one end and a neighbour of `a` as the other: adding `a`'s star after each
/// merge keeps the invariant. The merge checks ([`MergeMesh::try_merge`]) see whole stars and the
/// whole-mesh cell tallies. `None` when the merged mesh cannot be built.
fn rounds_on_junctions(mesh: &MultiMaterialMesh) -> Option<MultiMaterialMesh> {
    let topo = mesh.topology();
    let mut near = vec![false; mesh.num_vertices()];
    for (e, &[u, v]) in topo.edges.iter().enumerate() {
        if topo.edge_triangles(e as u32).len() >= 3 {
            near[u as usize] = true;
            near[v as usize] = true;
        }
    }
    let mut work = MergeMesh::new(mesh);
    let mut merged_any = false;
    let mut accepted: Vec<(u32, u32)> = Vec::new();
    for _ in 0..STAIRCASE_ROUNDS {
        let view = work.junction_view(&near)?;
        let merges = staircase_merges(&view);
        accepted.clear();
        accepted.extend(merges.iter().copied().filter(|&(b, into)| work.try_merge(b, into)));
        if accepted.is_empty() {
            break;
        }
        work.mark_stars(&accepted, &mut near);
        merged_any = true;
    }
    for _ in 0..FRAGMENT_ROUNDS {
        let view = work.junction_view(&near)?;
        let merges = merge_fragments(&mut work, &fragment_plans(&view));
        if merges.is_empty() {
            break;
        }
        work.mark_stars(&merges, &mut near);
        merged_any = true;
    }
    if merged_any { work.into_mesh() } else { Some(mesh.clone()) }
}

/// The staircase rounds ([`dissolve_staircase`]), then the fragment rounds
/// ([`collapse_line_fragments`]), each until nothing changes, each round's result checked by
/// `validate()` (with its fallback): the slow path of [`refine_3d`].
fn checked_connectivity_rounds(mesh: &MultiMaterialMesh) -> MultiMaterialMesh {
    let mut current = mesh.clone();
    for _ in 0..STAIRCASE_ROUNDS {
        match dissolve_staircase(&current) {
            Some(cleaned) => current = cleaned,
            None => break,
        }
    }
    for _ in 0..FRAGMENT_ROUNDS {
        match collapse_line_fragments(&current) {
            Some(cleaned) => current = cleaned,
            None => break,
        }
    }
    current
}

/// The labels of the mesh's cells, ascending.
fn cell_labels(mesh: &MultiMaterialMesh) -> Vec<Label> {
    mesh.topology().cells.iter().map(|c| c.label).collect()
}

/// The round's result when it keeps every cell and passes `validate()`.
fn accept_round(cleaned: Option<MultiMaterialMesh>, before: &MultiMaterialMesh) -> Option<MultiMaterialMesh> {
    cleaned.filter(|m| cell_labels(m) == cell_labels(before) && m.validate().is_valid())
}

/// Rounds of [`collapse_line_fragments`] (a collapse can leave a shorter fragment next to it).
const FRAGMENT_ROUNDS: usize = 8;

/// Longest junction line, in edges, that [`collapse_line_fragments`] treats as a fragment.
const FRAGMENT_MAX_EDGES: usize = 2;

/// Where several cells meet in a point that the voxels cannot resolve (the pole where an 8-fold
/// axis meets the ball surface, a tangled multi-fold axis), a junction line is interrupted: a long
/// line of materials M stops at a junction point, and a separate line of the same materials M
/// with one or two edges lies beyond it, its angles off by 40–90° (its edges sit in the tangle).
/// Such a **fragment** — an open line of at most [`FRAGMENT_MAX_EDGES`] edges, both ends junction
/// points, whose material set also occurs on a longer line — is collapsed onto one of its ends:
/// the end whose junction point has more materials (then the smaller vertex index), or the other
/// end when the first merge onto it is refused; its other vertices are merged into that end. Each
/// merge is checked locally as in [`dissolve_staircase`] (fragments sharing a vertex wait for
/// the next round), the result globally (as there), with the same fallback.
/// Returns `None` when nothing was collapsed.
fn collapse_line_fragments(mesh: &MultiMaterialMesh) -> Option<MultiMaterialMesh> {
    let plans = fragment_plans(mesh);
    if plans.is_empty() {
        return None;
    }
    let mut work = MergeMesh::new(mesh);
    let merges = merge_fragments(&mut work, &plans);
    if merges.is_empty() {
        return None;
    }
    accept_round(work.into_mesh(), mesh).or_else(|| dissolve_staircase_by_halving(mesh, &merges))
}

/// The fragments of one round of [`collapse_line_fragments`]: per fragment its vertices and its
/// two ends, preferred end first; fragments sharing a vertex with an earlier one wait.
fn fragment_plans(mesh: &MultiMaterialMesh) -> Vec<(Vec<u32>, [u32; 2])> {
    let topo = mesh.topology();
    let nv = mesh.num_vertices();
    let mut point_materials = vec![0usize; nv];
    for p in &topo.points {
        point_materials[p.vertex as usize] = p.materials.len();
    }
    let mut longest_by_materials: std::collections::HashMap<&[Label], usize> = std::collections::HashMap::new();
    for l in &topo.lines {
        let e = longest_by_materials.entry(l.materials.as_slice()).or_insert(0);
        *e = (*e).max(l.edges.len());
    }
    let longest = |m: &Vec<Label>| longest_by_materials.get(m.as_slice()).copied().unwrap_or(0);
    let mut locked = vec![false; nv];
    let mut plans: Vec<(Vec<u32>, [u32; 2])> = Vec::new();
    for line in &topo.lines {
        let n = line.edges.len();
        if line.closed || n == 0 || n > FRAGMENT_MAX_EDGES || line.vertices.len() != n + 1 {
            continue;
        }
        if longest(&line.materials) <= n {
            continue;
        }
        let (first, last) = (line.vertices[0], line.vertices[n]);
        if point_materials[first as usize] == 0 || point_materials[last as usize] == 0 {
            continue;
        }
        let key = |v: u32| (std::cmp::Reverse(point_materials[v as usize]), v);
        if line.vertices.iter().any(|&v| locked[v as usize]) {
            continue;
        }
        for &v in &line.vertices {
            locked[v as usize] = true;
        }
        let ends = if key(first) <= key(last) { [first, last] } else { [last, first] };
        plans.push((line.vertices.clone(), ends));
    }
    plans
}

/// Collapses each planned fragment in `work` (onto its preferred end; when the first merge onto
/// it is refused, onto the other end); returns the merges made, in order.
fn merge_fragments(work: &mut MergeMesh, plans: &[(Vec<u32>, [u32; 2])]) -> Vec<(u32, u32)> {
    let mut merges: Vec<(u32, u32)> = Vec::new();
    for (vertices, ends) in plans {
        for into in ends {
            let mut done = Vec::new();
            for &v in vertices.iter().filter(|&&v| v != *into) {
                if work.try_merge(v, *into) {
                    done.push((v, *into));
                } else if done.is_empty() {
                    break;
                }
            }
            if !done.is_empty() {
                merges.extend(done);
                break;
            }
        }
    }
    merges
}

/// Rounds of [`dissolve_staircase`].
const STAIRCASE_ROUNDS: usize = 3;

/// The digitised junction line is a staircase: consecutive line vertices alternate between the
/// two sides of the true line, joined by edges *across* it, and the triangles with all three
/// vertices on the line (two of their edges line edges) lie along the line, so the angles around
/// those edges say nothing about the interfaces. Each such triangle's middle vertex (shared by
/// its two line edges) is merged into the other end of the shorter of those two edges (greedily,
/// triangle order, each vertex in at most one merge per round; junction points never move). The
/// triangles that become degenerate are dropped, as are pairs of triangles that become equal
/// (same vertices, same materials, opposite windings: a fold of one interface onto itself).
///
/// Each merge is checked locally, on the triangles around the surviving vertex, against the
/// merges already applied (see [`MergeMesh::try_merge`]): a merge that would open or misorient a
/// cell, duplicate a triangle, make a zero-area triangle, empty a cell or turn its volume
/// non-positive is skipped, and the others are kept — so one bad merge (e.g. where two staircase
/// steps share a neighbourhood) no longer costs its neighbours theirs. The result is then checked
/// once more globally (every cell present, and `validate()`: this is the slow path of
/// [`refine_3d`]); should that ever fail, the round falls back to
/// [`dissolve_staircase_by_halving`]. Returns `None` when no merge could be kept.
fn dissolve_staircase(mesh: &MultiMaterialMesh) -> Option<MultiMaterialMesh> {
    let merges = staircase_merges(mesh);
    if merges.is_empty() {
        return None;
    }
    let mut work = MergeMesh::new(mesh);
    let accepted: Vec<(u32, u32)> = merges.iter().copied().filter(|&(b, into)| work.try_merge(b, into)).collect();
    if accepted.is_empty() {
        return None;
    }
    accept_round(work.into_mesh(), mesh).or_else(|| dissolve_staircase_by_halving(mesh, &merges))
}

/// The slow, global fallback of [`dissolve_staircase`]: the largest valid subsets of `merges`
/// found by recursive halving, each subset checked by a full `validate()`.
fn dissolve_staircase_by_halving(mesh: &MultiMaterialMesh, merges: &[(u32, u32)]) -> Option<MultiMaterialMesh> {
    let mut accepted: Vec<(u32, u32)> = Vec::new();
    let mut result = None;
    let mut pending: Vec<&[(u32, u32)]> = vec![merges];
    while let Some(chunk) = pending.pop() {
        let mut trial = accepted.clone();
        trial.extend_from_slice(chunk);
        if let Some(m) = apply_merges(mesh, &trial) {
            accepted = trial;
            result = Some(m);
        } else if chunk.len() > 1 {
            let (a, b) = chunk.split_at(chunk.len() / 2);
            // Popped last first: `a` is tried before `b`.
            pending.push(b);
            pending.push(a);
        }
    }
    result
}

/// A triangle soup under vertex merges, with what the local validity check of a merge needs:
/// the live triangles around each vertex, and per cell its triangle count and signed volume.
struct MergeMesh<'a> {
    x: &'a [V3],
    tris: Vec<[u32; 3]>,
    mats: Vec<[Label; 2]>,
    alive: Vec<bool>,
    /// Triangles around each vertex (may hold dead ones; filtered on use).
    star: Vec<Vec<u32>>,
    /// Cell labels (ascending, exterior 0 excluded), their triangle counts and 6× volumes.
    cell_labels: Vec<Label>,
    cell_triangles: Vec<usize>,
    cell_volume6: Vec<f64>,
    /// Reference point of the volume sums (keeps the products small).
    origin: V3,
}

impl<'a> MergeMesh<'a> {
    fn new(mesh: &'a MultiMaterialMesh) -> Self {
        let x = mesh.vertices();
        let tris = mesh.triangles().to_vec();
        let mats = mesh.materials().to_vec();
        let mut star = vec![Vec::new(); x.len()];
        for (t, tri) in tris.iter().enumerate() {
            for &v in tri {
                star[v as usize].push(t as u32);
            }
        }
        let cell_labels: Vec<Label> = mesh.topology().cells.iter().map(|c| c.label).collect();
        let origin = x.first().copied().unwrap_or([0.0; 3]);
        let mut work = Self {
            x,
            alive: vec![true; tris.len()],
            tris,
            mats,
            star,
            cell_triangles: vec![0; cell_labels.len()],
            cell_volume6: vec![0.0; cell_labels.len()],
            cell_labels,
            origin,
        };
        for t in 0..work.tris.len() {
            let (tri, mat) = (work.tris[t], work.mats[t]);
            work.account(tri, mat, 1.0);
        }
        work
    }

    fn cell(&self, label: Label) -> Option<usize> {
        self.cell_labels.binary_search(&label).ok()
    }

    /// 6 × signed volume of the tetrahedron (origin, triangle): the triangle's share of the
    /// divergence-theorem volume of the cell it faces outward from.
    fn volume6(&self, tri: [u32; 3]) -> f64 {
        let [a, b, c] = tri.map(|v| sub(self.x[v as usize], self.origin));
        dot(a, cross(b, c))
    }

    /// Adds (`sign` = 1) or removes (−1) a triangle's contribution to its cells' tallies. The
    /// normal points from `mat[0]` into `mat[1]`, so it is outward for `mat[0]`.
    fn account(&mut self, tri: [u32; 3], mat: [Label; 2], sign: f64) {
        let v = self.volume6(tri);
        for (side, &label) in mat.iter().enumerate() {
            if let Some(c) = self.cell(label) {
                self.cell_volume6[c] += sign * if side == 0 { v } else { -v };
                if sign > 0.0 {
                    self.cell_triangles[c] += 1;
                } else {
                    self.cell_triangles[c] -= 1;
                }
            }
        }
    }

    fn live_star(&self, v: u32) -> Vec<u32> {
        let mut s: Vec<u32> = self.star[v as usize].iter().copied().filter(|&t| self.alive[t as usize]).collect();
        s.sort_unstable();
        s.dedup();
        s
    }

    /// Merges vertex `b` into `a` when the result stays valid around `a`; returns whether it did.
    ///
    /// Only triangles around `b` change (those holding `a` too collapse and go; the others have
    /// `b` replaced by `a`), so every edge whose triangles change is incident to `a` afterwards,
    /// except the edges of a dropped fold pair, whose opposite windings cancel on them. The check:
    /// no new triangle has zero area (the `validate()` criterion); two triangles with the same
    /// vertices after the merge must be a fold (same materials, opposite windings; both go);
    /// around every edge at `a`, every cell has an even number of triangles whose directed edges
    /// cancel (closed and consistently oriented); no cell loses its last triangle or gets a
    /// non-positive volume.
    fn try_merge(&mut self, b: u32, a: u32) -> bool {
        let star_b = self.live_star(b);
        let star_a = self.live_star(a);
        let mut removed: Vec<u32> = Vec::new();
        let mut changed: Vec<(u32, [u32; 3])> = Vec::new();
        for &t in &star_b {
            let tri = self.tris[t as usize];
            if tri.contains(&a) {
                removed.push(t);
            } else {
                changed.push((t, tri.map(|v| if v == b { a } else { v })));
            }
        }
        for &(_, tri) in &changed {
            let [p, q, r] = tri.map(|v| self.x[v as usize]);
            let (e1, e2, e3) = (sub(q, p), sub(r, p), sub(r, q));
            let n = cross(e1, e2);
            let longest = dot(e1, e1).max(dot(e2, e2)).max(dot(e3, e3));
            if dot(n, n).sqrt() <= crate::mesh::validate::DEGENERATE_RATIO * longest {
                return false;
            }
        }
        // The triangles around `a` afterwards (id, vertices).
        let mut around: Vec<(u32, [u32; 3])> =
            star_a.iter().filter(|t| !removed.contains(t)).map(|&t| (t, self.tris[t as usize])).collect();
        around.extend_from_slice(&changed);
        let key = |tri: [u32; 3]| {
            let mut k = tri;
            k.sort_unstable();
            k
        };
        let mut keyed: Vec<([u32; 3], usize)> = around.iter().enumerate().map(|(i, &(_, tri))| (key(tri), i)).collect();
        keyed.sort_unstable();
        let mut dropped = vec![false; around.len()];
        let mut i = 0;
        while i < keyed.len() {
            let mut j = i + 1;
            while j < keyed.len() && keyed[j].0 == keyed[i].0 {
                j += 1;
            }
            match j - i {
                1 => {}
                2 => {
                    let (p, q) = (around[keyed[i].1], around[keyed[i + 1].1]);
                    let same_materials = self.mats[p.0 as usize] == self.mats[q.0 as usize];
                    // Opposite windings: q's cycle is p's reversed.
                    let reversed = (0..3).any(|s| (0..3).all(|k| p.1[k] == q.1[(s + 3 - k) % 3]));
                    if !(same_materials && reversed) {
                        return false;
                    }
                    dropped[keyed[i].1] = true;
                    dropped[keyed[i + 1].1] = true;
                }
                _ => return false,
            }
            i = j;
        }
        let kept: Vec<(u32, [u32; 3])> =
            around.iter().zip(&dropped).filter(|(_, d)| !**d).map(|(t, _)| *t).collect();
        // Edges at `a`: per neighbour, per cell, (count, directed sum).
        let mut neighbours: Vec<u32> = kept.iter().flat_map(|&(_, tri)| tri).filter(|&v| v != a).collect();
        neighbours.extend(removed.iter().flat_map(|&t| self.tris[t as usize]).filter(|&v| v != a && v != b));
        neighbours.sort_unstable();
        neighbours.dedup();
        let mut tally: Vec<(Label, i32)> = Vec::new();
        for &c in &neighbours {
            tally.clear();
            for &(t, tri) in &kept {
                let Some(k) = (0..3).find(|&k| tri[k] == a) else { continue };
                let forward = if tri[(k + 1) % 3] == c {
                    1
                } else if tri[(k + 2) % 3] == c {
                    -1
                } else {
                    continue;
                };
                let [l0, l1] = self.mats[t as usize];
                if l0 != 0 {
                    tally.push((l0, forward));
                }
                if l1 != 0 {
                    tally.push((l1, -forward));
                }
            }
            tally.sort_unstable();
            let mut s = 0;
            while s < tally.len() {
                let (mut e, mut sum) = (s, 0);
                while e < tally.len() && tally[e].0 == tally[s].0 {
                    sum += tally[e].1;
                    e += 1;
                }
                if (e - s) % 2 == 1 || sum != 0 {
                    return false;
                }
                s = e;
            }
        }
        // Cells: counts and volumes after the change.
        let before = (self.cell_triangles.clone(), self.cell_volume6.clone());
        let gone: Vec<u32> = removed
            .iter()
            .copied()
            .chain(around.iter().zip(&dropped).filter(|(_, d)| **d).map(|(t, _)| t.0))
            .collect();
        for &t in &gone {
            let (tri, mat) = (self.tris[t as usize], self.mats[t as usize]);
            self.account(tri, mat, -1.0);
        }
        for &(t, tri) in &changed {
            if gone.contains(&t) {
                continue;
            }
            let mat = self.mats[t as usize];
            self.account(self.tris[t as usize], mat, -1.0);
            self.account(tri, mat, 1.0);
        }
        let cells_ok = self.cell_triangles.iter().all(|&n| n > 0) && self.cell_volume6.iter().all(|&v| v > 0.0);
        if !cells_ok {
            (self.cell_triangles, self.cell_volume6) = before;
            return false;
        }
        // Commit. A changed triangle that is also dropped holds its old vertices (already gone).
        for &t in &gone {
            self.alive[t as usize] = false;
        }
        for &(t, tri) in &changed {
            if !gone.contains(&t) {
                self.tris[t as usize] = tri;
            }
        }
        self.star[a as usize] = kept.iter().map(|&(t, _)| t).collect();
        self.star[b as usize].clear();
        true
    }

    /// The live triangles with a vertex marked in `near`, in index order, as a mesh on all the
    /// vertices (see [`rounds_on_junctions`]); `None` if it cannot be built.
    fn junction_view(&self, near: &[bool]) -> Option<MultiMaterialMesh> {
        let (triangles, materials): (Vec<[u32; 3]>, Vec<[Label; 2]>) = (0..self.tris.len())
            .filter(|&t| self.alive[t] && self.tris[t].iter().any(|&v| near[v as usize]))
            .map(|t| (self.tris[t], self.mats[t]))
            .unzip();
        MultiMaterialMesh::new(self.x.to_vec(), triangles, materials).ok()
    }

    /// Marks in `near` every vertex of the live triangles around the surviving vertex of each
    /// merge (see [`rounds_on_junctions`]).
    fn mark_stars(&self, merges: &[(u32, u32)], near: &mut [bool]) {
        for &(_, a) in merges {
            for t in self.live_star(a) {
                for v in self.tris[t as usize] {
                    near[v as usize] = true;
                }
            }
        }
    }

    /// The merged mesh, unused vertices dropped (`None` if it cannot be built).
    fn into_mesh(self) -> Option<MultiMaterialMesh> {
        let (triangles, materials): (Vec<[u32; 3]>, Vec<[Label; 2]>) =
            (0..self.tris.len()).filter(|&t| self.alive[t]).map(|t| (self.tris[t], self.mats[t])).unzip();
        Some(MultiMaterialMesh::new(self.x.to_vec(), triangles, materials).ok()?.without_unused_vertices())
    }
}

/// The staircase merges `(b, into)` of one round: the middle vertex `b` of every triangle with
/// two edges on one junction line, merged into the nearer of the other two; then the **rungs** of
/// split multi-material lines: an interface edge (two triangles, both between two cells, every
/// vertex of both on a junction) joining vertices of two different lines (or a line and a junction
/// point), whose line vertex is merged into the other end. A digitised 4-fold line often comes out
/// as two triple lines ([1,2,3] and [1,3,4]) one voxel apart with a strip of a diagonal interface
/// ({1,3}) between them; merging its rungs collapses the strip onto one 4-material line. No vertex
/// takes part in two merges; junction points never move.
fn staircase_merges(mesh: &MultiMaterialMesh) -> Vec<(u32, u32)> {
    let topo = mesh.topology();
    let tris = mesh.triangles();
    let x = mesh.vertices();
    let nv = x.len();
    let mut is_point = vec![false; nv];
    for p in &topo.points {
        is_point[p.vertex as usize] = true;
    }
    let mut locked = vec![false; nv];
    let mut merges = Vec::new();
    for (t, tri) in tris.iter().enumerate() {
        let te = topo.triangle_edges[t];
        let lines: Vec<u32> = te.iter().map(|&e| topo.edge_line[e as usize]).collect();
        // Edge k joins tri[k] and tri[(k+1)%3]; the vertex shared by edges k and k+2 is tri[k].
        for k in 0..3 {
            let (e_next, e_prev) = (k, (k + 2) % 3);
            let l = lines[e_next];
            if l == u32::MAX || lines[e_prev] != l {
                continue;
            }
            let b = tri[k] as usize;
            let (a, c) = (tri[(k + 1) % 3] as usize, tri[(k + 2) % 3] as usize);
            if is_point[b] || locked[b] {
                continue;
            }
            let into = if dist(x[a], x[b]) <= dist(x[c], x[b]) { a } else { c };
            if locked[into] {
                continue;
            }
            merges.push((b as u32, into as u32));
            locked[b] = true;
            locked[into] = true;
            break;
        }
    }
    // Rungs of a split multi-material line (see the function documentation).
    {
        let mats = mesh.materials();
        let mut vline = vec![u32::MAX; nv];
        for &e in &topo.junction_edges {
            let l = topo.edge_line[e as usize];
            for v in topo.edges[e as usize] {
                let v = v as usize;
                if vline[v] == u32::MAX {
                    vline[v] = l;
                } else if vline[v] != l {
                    is_point[v] = true;
                }
            }
        }
        let on_junction = |v: u32| vline[v as usize] != u32::MAX || is_point[v as usize];
        for (e, &[u, v]) in topo.edges.iter().enumerate() {
            if topo.edge_line[e] != u32::MAX {
                continue;
            }
            let ts = topo.edge_triangles(e as u32);
            if ts.len() != 2 || ts.iter().any(|&t| mats[t as usize][0] == 0) {
                continue;
            }
            if !ts.iter().all(|&t| tris[t as usize].iter().all(|&w| on_junction(w))) {
                continue;
            }
            let (pu, pv) = (is_point[u as usize], is_point[v as usize]);
            if !pu && !pv && vline[u as usize] == vline[v as usize] {
                continue;
            }
            let (b, into) = if pu { (v, u) } else { (u, v) };
            if is_point[b as usize] || locked[b as usize] || locked[into as usize] {
                continue;
            }
            merges.push((b, into));
            locked[b as usize] = true;
            locked[into as usize] = true;
        }
    }
    merges
}

/// `mesh` with each merge `(b, into)` applied (vertex `b` replaced by `into`, collapsed
/// triangles dropped), when the result is valid and keeps every cell.
fn apply_merges(mesh: &MultiMaterialMesh, merges: &[(u32, u32)]) -> Option<MultiMaterialMesh> {
    let tris = mesh.triangles();
    let x = mesh.vertices();
    let mut target: Vec<u32> = (0..x.len() as u32).collect();
    for &(b, into) in merges {
        target[b as usize] = into;
    }
    let mut keep: Vec<([u32; 3], [Label; 2])> = Vec::with_capacity(tris.len());
    for (t, tri) in tris.iter().enumerate() {
        let m = tri.map(|v| target[v as usize]);
        if m[0] != m[1] && m[1] != m[2] && m[0] != m[2] {
            keep.push((m, mesh.materials()[t]));
        }
    }
    // Drop pairs that became the same triangle of the same interface.
    let mut order: Vec<usize> = (0..keep.len()).collect();
    let key = |i: usize| {
        let mut v = keep[i].0;
        v.sort_unstable();
        (v, keep[i].1)
    };
    order.sort_by_key(|&i| (key(i), i));
    let mut drop_it = vec![false; keep.len()];
    for w in order.windows(2) {
        if key(w[0]) == key(w[1]) && !drop_it[w[0]] {
            drop_it[w[0]] = true;
            drop_it[w[1]] = true;
        }
    }
    let (triangles, materials): (Vec<[u32; 3]>, Vec<[Label; 2]>) =
        keep.into_iter().zip(drop_it).filter(|(_, d)| !d).map(|(k, _)| k).unzip();
    let cleaned = MultiMaterialMesh::new(x.to_vec(), triangles, materials).ok()?.without_unused_vertices();
    // Every cell must survive (a tiny cell could otherwise fold away entirely); a sliver
    // interface along a line may go.
    (cell_labels(&cleaned) == cell_labels(mesh) && cleaned.validate().is_valid()).then_some(cleaned)
}

/// Vertex placement and smoothing on a fixed connectivity (see the module documentation).
fn place(
    mesh: &MultiMaterialMesh,
    image: &LabelImage,
    options: &SubvoxelOptions,
    ahead: Option<&InterfaceFits>,
    ahead_lines: Option<&LineFits>,
) -> (MultiMaterialMesh, SubvoxelReport) {
    let [sz, sy, sx] = image.spacing;
    let [nz, ny, nx] = image.shape;
    let grid = Grid { image, s: [sx, sy, sz], n: [nx, ny, nz] };
    let s_min = sx.min(sy).min(sz);
    let r = search_radius(image, options);
    let extent = [(nx - 1) as f64 * sx, (ny - 1) as f64 * sy, (nz - 1) as f64 * sz];
    let eps = 1e-9 * s_min;
    let box_sides = |p: V3| -> [i8; 3] {
        std::array::from_fn(|a| {
            if p[a] <= eps {
                -1
            } else if p[a] >= extent[a] - eps {
                1
            } else {
                0
            }
        })
    };
    let snap = |mut q: V3, sides: [i8; 3]| -> V3 {
        for a in 0..3 {
            match sides[a] {
                -1 => q[a] = -0.5 * grid.s[a],
                1 => q[a] = extent[a] + 0.5 * grid.s[a],
                _ => {}
            }
        }
        q
    };

    let x0 = mesh.vertices().to_vec();
    let tris = mesh.triangles();
    let mats = mesh.materials();
    let topo = mesh.topology();
    let nv = x0.len();

    // Vertex → materials of its triangles and its neighbours (ascending), from the triangles
    // around it; then line membership.
    let (vertex_materials, neighbours): (Vec<Vec<Label>>, Vec<Vec<u32>>) = (0..nv as u32)
        .into_par_iter()
        .map(|v| {
            let around = topo.vertex_triangles(v);
            let m = vertex_materials(topo, mats, v);
            let mut nb: Vec<u32> = around.iter().flat_map(|&t| tris[t as usize]).filter(|&w| w != v).collect();
            nb.sort_unstable();
            nb.dedup();
            (m, nb)
        })
        .unzip();
    let mut is_point = vec![false; nv];
    for p in &topo.points {
        is_point[p.vertex as usize] = true;
    }
    // Per vertex: the junction line it lies on and its neighbours along it.
    let mut line_of: Vec<Option<u32>> = vec![None; nv];
    let mut line_neighbours: Vec<Vec<u32>> = vec![Vec::new(); nv];
    for &e in &topo.junction_edges {
        let l = topo.edge_line[e as usize];
        let [a, b] = topo.edges[e as usize];
        for (v, w) in [(a, b), (b, a)] {
            match line_of[v as usize] {
                None => line_of[v as usize] = Some(l),
                Some(m) if m != l => is_point[v as usize] = true,
                _ => {}
            }
            line_neighbours[v as usize].push(w);
        }
    }
    // A vertex whose triangles all lie in one box plane is inside a closing face.
    let mut in_box_plane = vec![true; nv];
    for tri in tris {
        let sides: [[i8; 3]; 3] = tri.map(|v| box_sides(x0[v as usize]));
        let shared = (0..3).any(|a| sides[0][a] != 0 && sides.iter().all(|s| s[a] == sides[0][a]));
        if !shared {
            for &v in tri {
                in_box_plane[v as usize] = false;
            }
        }
    }

    // Placement, in parallel: (position, role, moved kind) per vertex.
    let placed: Vec<(V3, Role, u8, Vec<Branch>)> = (0..nv)
        .into_par_iter()
        .map_init(
            || (Vec::new(), MaterialWindow::default(), Vec::new()),
            |(buf, window, pair_buf): &mut (Vec<V3>, MaterialWindow, Vec<Vec<V3>>), v| {
            let p = x0[v];
            let sides = box_sides(p);
            let on_box = sides.iter().any(|&s| s != 0);
            let materials = &vertex_materials[v];
            if on_box && (in_box_plane[v] || sides.iter().filter(|&&s| s != 0).count() >= 2) {
                return (snap(p, sides), Role::Fixed, 0, Vec::new());
            }
            // A vertex of a line of four or more materials (the 4-sector phantom's central line)
            // is placed like a triple-line vertex: its branches are the pairs with sites.
            let on_own_line = line_of[v].is_some_and(|l| topo.lines[l as usize].materials == *materials);
            // (More than 64 materials at one vertex: beyond the window's bit masks; left fixed.)
            if is_point[v]
                || materials.len() > 64
                || (materials.len() > 3 && !on_own_line)
                || (materials.len() == 3 && line_of[v].is_none())
            {
                return (if on_box { snap(p, sides) } else { p }, Role::Fixed, 0, Vec::new());
            }
            if materials.len() == 2 {
                let fit = ahead
                    .and_then(|a| a.get(image, p, materials))
                    .unwrap_or_else(|| interface_fit(&grid, window, pair_buf, p, r, materials));
                let Some((surface, q)) = fit else {
                    return (if on_box { snap(p, sides) } else { p }, Role::Fixed, 0, Vec::new());
                };
                if !(dist(q, p) <= r) {
                    return (if on_box { snap(p, sides) } else { p }, Role::Fixed, 0, Vec::new());
                }
                if on_box {
                    return (snap(q, sides), Role::Fixed, 1, Vec::new());
                }
                return (q, Role::Interface(surface), 1, Vec::new());
            }
            // Junction line: direction from the junction sites, position from the branches.
            let fitted = ahead_lines.and_then(|a| a.get(image, p, materials)).or_else(|| {
                let nb = &line_neighbours[v];
                let along_line = (nb.len() >= 2).then(|| {
                    let d = sub(x0[nb[1] as usize], x0[nb[0] as usize]);
                    let len = dot(d, d).sqrt();
                    [d[0] / len, d[1] / len, d[2] / len]
                });
                line_fit(&grid, window, buf, pair_buf, p, r, materials, along_line).ok()
            });
            let Some(LineFit { point: mut q, direction, branches, pairs }) = fitted else {
                return (if on_box { snap(p, sides) } else { p }, Role::Fixed, 0, Vec::new());
            };
            if !(dist(q, p) <= r) || !q.iter().all(|c| c.is_finite()) {
                q = p;
            }
            if on_box {
                return (snap(q, sides), Role::Fixed, 2, Vec::new());
            }
            // Tangent planes of the branches where they meet the junction.
            let tangents: Vec<Branch> =
                branches.iter().zip(&pairs).map(|(s, &pair)| { let (_, n) = s.project(q); Branch { pair, normal: n } }).collect();
            (q, Role::Line(q, direction), 2, tangents)
        },
        )
        .collect();

    let mut report = SubvoxelReport::default();
    let mut x: Vec<V3> = placed.iter().map(|p| p.0).collect();
    let roles: Vec<Role> = placed.iter().map(|p| p.1).collect();
    for (v, p) in placed.iter().enumerate() {
        if p.0 != x0[v] {
            match p.2 {
                1 => report.interface_vertices_moved += 1,
                2 => report.junction_vertices_moved += 1,
                _ => {}
            }
        }
    }
    // Where a vertex goes back to when a triangle breaks: the lattice, snapped on the box.
    let fallback: Vec<V3> = x0.iter().map(|&p| snap(p, box_sides(p))).collect();

    // Junction lines first: the lattice junction is a staircase (pairs of vertices at the same
    // level, joined by edges across the line), whose edges across the line make the angles
    // around them meaningless; sliding the line vertices along their line (1D Laplacian, 4× as
    // many passes as the interfaces get) spreads them evenly along it. Then both together.
    let line_passes = LINE_SMOOTHING_FACTOR * options.smoothing_iterations;
    // One Jacobi step of vertex `v` from the iterate `previous`.
    let smoothed = |v: usize, previous: &[V3], lines_only: bool| -> V3 {
        let mean = |nb: &[u32]| {
            let mut m = [0.0; 3];
            for &w in nb {
                for a in 0..3 {
                    m[a] += previous[w as usize][a] / nb.len() as f64;
                }
            }
            m
        };
        let target = match roles[v] {
            Role::Fixed => return previous[v],
            Role::Interface(_) if lines_only => return previous[v],
            Role::Interface(surface) => {
                let m = mean(&neighbours[v]);
                surface.project(axpy(0.5, sub(m, previous[v]), previous[v])).0
            }
            Role::Line(point, t) => {
                let nb = &line_neighbours[v];
                if nb.len() != 2 {
                    return previous[v];
                }
                let m = mean(nb);
                let goal = axpy(0.5, sub(m, previous[v]), previous[v]);
                axpy(dot(sub(goal, point), t), t, point)
            }
        };
        if dist(target, x0[v]) <= r { target } else { previous[v] }
    };
    // The line-only passes move the line vertices alone: only those are computed.
    let line_vertices: Vec<usize> = (0..nv).filter(|&v| matches!(roles[v], Role::Line(..))).collect();
    for pass in 0..line_passes + options.smoothing_iterations {
        if pass < line_passes {
            let moved: Vec<V3> = line_vertices.par_iter().map(|&v| smoothed(v, &x, true)).collect();
            for (&v, q) in line_vertices.iter().zip(moved) {
                x[v] = q;
            }
        } else {
            let previous = std::mem::take(&mut x);
            x = (0..nv).into_par_iter().map(|v| smoothed(v, &previous, false)).collect();
        }
    }

    // Pinning: the third vertex of every triangle on a junction edge goes onto the tangent plane
    // of its branch at the junction (the mean of the planes fitted at the edge's two ends), so the
    // triangle leaves the junction line along the interface's direction there — what a contact
    // angle measures — instead of along a chord of the curved interface. A vertex pinned by
    // several triangles takes the mean of its pins. Done after smoothing, on the final junction.
    let mut pin_sum: Vec<(V3, u32)> = vec![([0.0; 3], 0); nv];
    for (t, tri) in tris.iter().enumerate() {
        for k in 0..3 {
            let (a, b, w) = (tri[k] as usize, tri[(k + 1) % 3] as usize, tri[(k + 2) % 3] as usize);
            if !matches!(roles[w], Role::Interface(_)) {
                continue;
            }
            let plane = |v: usize| placed[v].3.iter().find(|br| br.pair == mats[t]).copied();
            let (Some(pa), Some(pb)) = (plane(a), plane(b)) else { continue };
            if !(matches!(roles[a], Role::Line(..)) && matches!(roles[b], Role::Line(..))) {
                continue;
            }
            let sign = if dot(pa.normal, pb.normal) < 0.0 { -1.0 } else { 1.0 };
            let n = axpy(sign, pb.normal, pa.normal);
            // The plane through the junction edge itself (its final position), with the branch
            // normal made orthogonal to the edge: the triangle then leaves the edge exactly along
            // the branch's tangent direction in the edge's normal plane.
            let e = sub(x[b], x[a]);
            let elen2 = dot(e, e);
            if !(elen2 > 0.0) {
                continue;
            }
            let n = axpy(-dot(n, e) / elen2, e, n);
            let len = dot(n, n).sqrt();
            if !(len > 1e-6) {
                continue;
            }
            let n = [n[0] / len, n[1] / len, n[2] / len];
            let q = axpy(-dot(sub(x[w], x[a]), n), n, x[w]);
            let entry = &mut pin_sum[w];
            entry.0 = axpy(1.0, q, entry.0);
            entry.1 += 1;
        }
    }
    for v in 0..nv {
        let (sum, count) = pin_sum[v];
        if count == 0 {
            continue;
        }
        let q = [sum[0] / count as f64, sum[1] / count as f64, sum[2] / count as f64];
        if dist(q, x0[v]) <= r {
            x[v] = q;
            report.branch_vertices_pinned += 1;
        }
    }

    // Undo moves that flip or collapse a triangle.
    let lattice_normals: Vec<V3> = tris
        .par_iter()
        .map(|t| {
            let p = |i: usize| fallback[t[i] as usize];
            cross(sub(p(1), p(0)), sub(p(2), p(0)))
        })
        .collect();
    let mut backoff = vec![0u8; nv];
    let mut touched = vec![false; nv];
    loop {
        let bad: Vec<u32> = tris
            .par_iter()
            .zip(&lattice_normals)
            .filter_map(|(t, n0)| {
                let p = |i: usize| x[t[i] as usize];
                let n = cross(sub(p(1), p(0)), sub(p(2), p(0)));
                // Collapsed (area below 1 % of the lattice area) or turned by more than 120°.
                let (len, len0) = (dot(n, n).sqrt(), dot(*n0, *n0).sqrt());
                (len <= 0.01 * len0 || dot(n, *n0) < -0.5 * len * len0).then_some(*t)
            })
            .flatten()
            .collect();
        // Per bad triangle, only its moved interface vertices when it has any: the line
        // vertices (and so the contact angles) are kept where they were placed if possible.
        let bad = {
            let mut chosen = Vec::new();
            for t in bad.chunks(3) {
                let movable: Vec<u32> = t
                    .iter()
                    .copied()
                    .filter(|&v| matches!(roles[v as usize], Role::Interface(_)) && x[v as usize] != fallback[v as usize])
                    .collect();
                chosen.extend(if movable.is_empty() { t.to_vec() } else { movable });
            }
            chosen.sort_unstable();
            chosen.dedup();
            chosen
        };
        let mut reverted_any = false;
        for v in bad {
            let v = v as usize;
            if x[v] != fallback[v] {
                if backoff[v] < BACKOFF_STEPS {
                    x[v] = axpy(0.5, sub(fallback[v], x[v]), x[v]);
                    backoff[v] += 1;
                } else {
                    x[v] = fallback[v];
                }
                if !touched[v] {
                    report.vertices_put_back += 1;
                    touched[v] = true;
                }
                reverted_any = true;
            }
        }
        if !reverted_any {
            break;
        }
    }
    report.max_displacement = x.iter().zip(&x0).map(|(a, b)| dist(*a, *b)).fold(0.0, f64::max);
    match mesh.with_vertices(x) {
        Ok(moved) if moved.validate().is_valid() => (moved, report),
        _ => {
            report.reverted = true;
            (mesh.clone(), report)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 3D label image of 5 labels in irregular blobs (labels from a hash of 3-voxel blocks,
    /// so 2-, 3- and 4-label squares all occur), anisotropic spacing.
    fn blob_image() -> LabelImage {
        let shape = [14, 17, 19];
        let mut data = Vec::new();
        for i in 0..shape[0] {
            for j in 0..shape[1] {
                for k in 0..shape[2] {
                    let h = ((i / 3) * 73 + (j / 3) * 151 + (k / 2) * 31 + (i + j + k) / 5) as u64;
                    data.push((h.wrapping_mul(0x9E37_79B9_7F4A_7C15) >> 61) as Label % 5);
                }
            }
        }
        LabelImage::new(data, shape, [1.5, 1.0, 0.8]).expect("image")
    }

    /// The rounds on the junction view make the same merges as the rounds on whole meshes with
    /// a `validate()` per round (the straightforward implementation, the oracle here): same
    /// vertices, triangles and materials, on lattice meshes with staircases, split 4-fold lines
    /// and 8-fold fragments (the 192³ block alignment of the 4-sector phantom, the 8-sector one,
    /// the irregular anisotropic blobs).
    #[test]
    fn junction_view_rounds_equal_the_checked_rounds() {
        use crate::image::phantoms;
        use crate::mesher::dw::{DwOptions, mesh_3d};
        let tau = 2.0 * std::f64::consts::PI;
        let images = [
            phantoms::four_sectors([60; 3], [1.0; 3], 0.36 * 60.0, 0.3).expect("phantom").image,
            phantoms::sectors([48; 3], [1.0; 3], 0.36 * 48.0, 0.3, &[tau / 8.0; 8]).expect("phantom").image,
            blob_image(),
        ];
        let mut merged = 0;
        for (n, image) in images.iter().enumerate() {
            let lattice = mesh_3d(image, &DwOptions { min_distance: 2, ..DwOptions::lattice() }).expect("mesh").mesh;
            let checked = checked_connectivity_rounds(&lattice);
            let fast = rounds_on_junctions(&lattice).expect("merged mesh");
            assert_eq!(fast.vertices(), checked.vertices(), "image {n}: vertices");
            assert_eq!(fast.triangles(), checked.triangles(), "image {n}: triangles");
            assert_eq!(fast.materials(), checked.materials(), "image {n}: materials");
            merged += lattice.num_vertices() - checked.num_vertices();
        }
        // The comparison is not vacuous: the rounds merged vertices.
        assert!(merged > 50, "{merged} vertices merged");
    }

    /// Interface fits made ahead from the lattice positions, and line fits made ahead on the
    /// lattice mesh before the rounds, give the same refined mesh as fits made during the
    /// placement, and are used for most interface and line vertices (anisotropic spacing, so the
    /// lookup's voxel arithmetic is exercised).
    #[test]
    fn fits_made_ahead_change_nothing() {
        use crate::image::phantoms;
        use crate::mesher::dw::{DwOptions, mesh_3d};
        let p = phantoms::three_sectors([24, 40, 40], [2.0, 1.0, 1.0], 0.36 * 40.0, 0.3).expect("phantom");
        let image = &p.image;
        let lattice = mesh_3d(image, &DwOptions::lattice()).expect("mesh").mesh;
        let options = SubvoxelOptions::default();
        let [sz, sy, sx] = image.spacing;
        let voxels: Vec<usize> = lattice
            .vertices()
            .iter()
            .map(|q| image.index((q[2] / sz).round() as usize, (q[1] / sy).round() as usize, (q[0] / sx).round() as usize))
            .collect();
        let ahead = InterfaceFits::ahead(image, lattice.vertices(), &voxels, &vec![true; voxels.len()], &options);
        let (with, _) = refine_3d_with_fits(&lattice, image, &options, Some(&ahead));
        let (without, _) = refine_3d(&lattice, image, &options);
        assert_eq!(with.vertices(), without.vertices());
        assert_eq!(with.triangles(), without.triangles());
        // Most two-material vertices of the lattice mesh find their fit.
        let (mut interface, mut found) = (0, 0);
        for v in 0..lattice.num_vertices() as u32 {
            let m = vertex_materials(lattice.topology(), lattice.materials(), v);
            if m.len() == 2 {
                interface += 1;
                found += usize::from(ahead.get(image, lattice.vertices()[v as usize], &m).is_some());
            }
        }
        assert!(found * 10 > interface * 9, "{found} of {interface} interface vertices fitted ahead");

        // Line fits made ahead on the lattice mesh, used on the mesh after the rounds.
        let rounded = checked_connectivity_rounds(&lattice);
        let lines = LineFits::ahead(&lattice, image, &options);
        let (with, _) = place(&rounded, image, &options, None, Some(&lines));
        let (without, _) = place(&rounded, image, &options, None, None);
        assert_eq!(with.vertices(), without.vertices());
        let topo = rounded.topology();
        let (mut line_vertices, mut found) = (0, 0);
        for v in 0..rounded.num_vertices() as u32 {
            let m = vertex_materials(topo, rounded.materials(), v);
            if m.len() >= 3 {
                line_vertices += 1;
                found += usize::from(lines.get(image, rounded.vertices()[v as usize], &m).is_some());
            }
        }
        assert!(line_vertices > 20 && found * 2 > line_vertices, "{found} of {line_vertices} line vertices fitted ahead");
    }

    /// The one-pass window searches return exactly the sites, in the same order, of the
    /// per-pair / per-set reference scans over the `u32` labels — also from a wider window
    /// around a nearby point.
    #[test]
    fn window_site_searches_equal_the_reference_scans() {
        let image = blob_image();
        let [sz, sy, sx] = image.spacing;
        let [nz, ny, nx] = image.shape;
        let grid = Grid { image: &image, s: [sx, sy, sz], n: [nx, ny, nz] };
        let mut window = MaterialWindow::default();
        let (mut reference, mut fast, mut pairs) = (Vec::new(), Vec::new(), Vec::new());
        let material_sets: [&[Label]; 5] = [&[0, 1], &[1, 3], &[0, 2, 4], &[1, 2, 3, 4], &[0, 1, 2, 3, 4]];
        let (mut junction_total, mut pair_total, mut covered) = (0, 0, 0);
        for (n, &p) in [[3.0, 4.0, 5.0], [7.7, 8.1, 9.9], [0.0, 0.0, 0.0], [14.4, 16.0, 19.5], [10.2, 2.5, 6.0]]
            .iter()
            .enumerate()
        {
            for materials in material_sets {
                for (r, exclude) in [(3.0, -1.0), (9.0, 1.0), (5.5, 0.8)] {
                    window.fill(&grid, p, r, materials);
                    window.pair_sites(&grid, p, r, exclude, &mut pairs);
                    let m = materials.len();
                    for x in 0..m {
                        for y in x + 1..m {
                            grid.interface_sites(p, r, exclude, [materials[x], materials[y]], &mut reference);
                            assert_eq!(pairs[x * m + y], reference, "point {n}, pair {x},{y} of {materials:?}");
                            pair_total += reference.len();
                        }
                    }
                    if m >= 3 {
                        window.junction_sites(&grid, p, r, &mut fast);
                        grid.junction_sites(p, r, materials, &mut reference);
                        assert_eq!(fast, reference, "point {n}, junction {materials:?}");
                        junction_total += reference.len();
                    }
                    // A wider window, searched around a nearby point it covers: the same sites.
                    window.fill(&grid, p, r + 1.6, materials);
                    let q = [p[0] + 0.7, p[1] - 0.45, p[2] + 0.3];
                    if window.covers(&grid, q, r) {
                        covered += 1;
                        window.pair_sites(&grid, q, r, exclude, &mut pairs);
                        for x in 0..m {
                            for y in x + 1..m {
                                grid.interface_sites(q, r, exclude, [materials[x], materials[y]], &mut reference);
                                assert_eq!(pairs[x * m + y], reference, "wide window, point {n}, pair {x},{y}");
                            }
                        }
                        if m >= 3 {
                            window.junction_sites(&grid, q, r, &mut fast);
                            grid.junction_sites(q, r, materials, &mut reference);
                            assert_eq!(fast, reference, "wide window, point {n}, junction {materials:?}");
                        }
                    }
                }
            }
        }
        // The comparison is not vacuous.
        assert!(pair_total > 1000 && junction_total > 50, "{pair_total} pair sites, {junction_total} junction sites");
        assert!(covered > 20, "{covered} wide-window searches");
    }
}
