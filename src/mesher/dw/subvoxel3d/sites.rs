//! The site searches of the sub-voxel pass: where the continuous boundary crosses between
//! voxels near a vertex — the interface sites (midpoints of face-adjacent voxels of two labels)
//! and the junction sites (centres of 2×2 voxel squares of three or more labels) — found in one
//! scan of a voxel window with one byte per voxel ([`MaterialWindow`]), and the per-pair
//! reference scans over the labels ([`Grid`]) it is tested against.

use super::{V3, dist};
use crate::core::Label;
use crate::image::{LabelImage, LabelRun};

#[inline]
/// `x.floor()` for |x| < 2⁶³ without the libm call (the baseline x86-64 target has no rounding
/// instruction, and the window searches round twice per row); −0 comes out as +0.
fn floor(x: f64) -> f64 {
    let t = x as i64 as f64;
    if t > x { t - 1.0 } else { t }
}

#[inline]
/// `x.ceil()` for |x| < 2⁶³, as [`floor`].
fn ceil(x: f64) -> f64 {
    let t = x as i64 as f64;
    if t < x { t + 1.0 } else { t }
}

/// The 2×2 voxel squares at a voxel: its forward neighbours `(x, y, z)` offsets along two axes,
/// spanning the square around the grid edge parallel to the third (x, then y, then z).
const SQUARE_SIDES: [([usize; 3], [usize; 3]); 3] =
    [([0, 1, 0], [0, 0, 1]), ([1, 0, 0], [0, 0, 1]), ([1, 0, 0], [0, 1, 0])];

/// Voxel-grid geometry used to collect sites.
pub(super) struct Grid<'a> {
    pub(super) image: &'a LabelImage,
    /// Spacing `(sx, sy, sz)` in point order.
    pub(super) s: V3,
    /// `(nx, ny, nz)`.
    pub(super) n: [usize; 3],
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
    pub(super) fn interface_sites(&self, p: V3, r: f64, exclude: f64, pair: [Label; 2], out: &mut Vec<V3>) {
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
    pub(super) fn junction_sites(&self, p: V3, r: f64, materials: &[Label], out: &mut Vec<V3>) {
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
pub(super) struct MaterialWindow {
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
    pub(super) fn fill(&mut self, grid: &Grid, p: V3, r: f64, materials: &[Label]) {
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
    pub(super) fn covers(&self, grid: &Grid, p: V3, r: f64) -> bool {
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
    pub(super) fn junction_sites(&self, grid: &Grid, p: V3, r: f64, out: &mut Vec<V3>) {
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
    pub(super) fn pair_sites(&self, grid: &Grid, p: V3, r: f64, exclude: f64, out: &mut Vec<Vec<V3>>) {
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
