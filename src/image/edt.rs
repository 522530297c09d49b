//! Exact Euclidean distance transform with anisotropic spacing (SN §A.3.1).
//!
//! For a set of *sites* S (here: the boundary voxels of [`super::boundary`]) the transform is
//! `D(v) = min_{s ∈ S} ‖(v − s) ⊙ spacing‖₂`, the physical distance between voxel centres, so
//! `D = 0` exactly on S. It is computed separably (Felzenszwalb & Huttenlocher 2012, "Distance
//! transforms of sampled functions"): the squared distance is `min_s Σ_a ((v_a − s_a)·h_a)²`,
//! and minimising one axis at a time over the lower envelope of parabolas
//! `(x − x_p)² + f(p)`, `x_p = p·h_a`, gives the exact result in O(n) per line.
//!
//! Memory: one f32 field (the output, holding squared distances between passes) plus per-line
//! f64 scratch; no full-volume f64 temporary. Lines are processed in parallel with rayon; each
//! output value depends only on its line, so the result does not depend on the thread count.

use rayon::prelude::*;

use super::LabelImage;
use super::boundary::is_boundary;

/// Per-thread scratch of the 1D lower-envelope algorithm.
#[derive(Default)]
struct Envelope {
    input: Vec<f64>,
    output: Vec<f64>,
    vertices: Vec<usize>,
    bounds: Vec<f64>,
}

impl Envelope {
    /// `output[q] = min_p ((q − p)·h)² + input[p]` over the finite `input[p]` (+∞ when none).
    fn run(&mut self, h: f64) {
        let n = self.input.len();
        self.output.clear();
        self.output.resize(n, f64::INFINITY);
        self.vertices.clear();
        self.bounds.clear();
        let f = &self.input;
        let Some(first) = f.iter().position(|x| x.is_finite()) else { return };
        self.vertices.push(first);
        self.bounds.push(f64::NEG_INFINITY);
        for q in first + 1..n {
            if !f[q].is_finite() {
                continue;
            }
            let xq = q as f64 * h;
            let mut s;
            loop {
                let p = *self.vertices.last().unwrap_or(&first);
                let xp = p as f64 * h;
                // Abscissa where parabola q starts to lie below parabola p.
                s = ((f[q] + xq * xq) - (f[p] + xp * xp)) / (2.0 * (xq - xp));
                if self.vertices.len() > 1 && s <= *self.bounds.last().unwrap_or(&f64::NEG_INFINITY) {
                    self.vertices.pop();
                    self.bounds.pop();
                } else {
                    break;
                }
            }
            self.vertices.push(q);
            self.bounds.push(s);
        }
        let mut k = 0;
        for q in 0..n {
            let xq = q as f64 * h;
            while k + 1 < self.vertices.len() && self.bounds[k + 1] < xq {
                k += 1;
            }
            let p = self.vertices[k];
            let d = xq - p as f64 * h;
            self.output[q] = d * d + f[p];
        }
    }
}

/// Raw pointer to the field, shared between rayon tasks that write disjoint index sets.
#[derive(Clone, Copy)]
struct SharedField(*mut f32);
// SAFETY: used only in `pass_z`, where task `j` reads and writes exactly the voxels with y index
// `j`; these sets are disjoint, so no two threads touch the same element.
unsafe impl Send for SharedField {}
unsafe impl Sync for SharedField {}

/// Exact anisotropic EDT of `sites` on a `(nz, ny, nx)` grid with spacing `(sz, sy, sx)`; the z
/// pass is skipped when `dims == 2`. Returns physical distances in f32 (rounded from f64 per
/// line; the squared distances are stored in f32 between passes, so the result is exact to f32
/// rounding). A grid without any site gives +∞ everywhere. Panics if `sites` does not have
/// `nz·ny·nx` entries (a caller bug, not bad input data).
pub fn distance_transform(shape: [usize; 3], spacing: [f64; 3], dims: usize, sites: &[bool]) -> Vec<f32> {
    assert_eq!(sites.len(), shape.iter().product::<usize>(), "site mask must match the shape");
    let nx = shape[2];
    distance_transform_of_rows(shape, spacing, dims, |row, out| out.copy_from_slice(&sites[row * nx..(row + 1) * nx]))
}

/// As [`distance_transform`], with the sites given row by row: `row_sites(r, out)` fills
/// `out[k]` (length nx) for the row `r = i·ny + j`, so no full-volume mask is needed.
pub fn distance_transform_of_rows(
    shape: [usize; 3],
    spacing: [f64; 3],
    dims: usize,
    row_sites: impl Fn(usize, &mut [bool]) + Sync,
) -> Vec<f32> {
    let [nz, ny, nx] = shape;
    let mut field = vec![0f32; nz * ny * nx];
    // Pass x: from the site indicator, the 1D distance to the nearest site of the line by two
    // sweeps (the lower envelope of zero-height parabolas is just the nearest site).
    field.par_chunks_mut(nx).enumerate().for_each_init(Vec::new, |s, (row, line)| {
        s.clear();
        s.resize(nx, false);
        row_sites(row, s);
        let mut last: Option<usize> = None;
        for (k, (o, &site)) in line.iter_mut().zip(s.iter()).enumerate() {
            if site {
                last = Some(k);
            }
            *o = last.map_or(f32::INFINITY, |l| (((k - l) as f64 * spacing[2]).powi(2)) as f32);
        }
        let mut next: Option<usize> = None;
        for k in (0..nx).rev() {
            if s[k] {
                next = Some(k);
            }
            if let Some(n) = next {
                let d = (((n - k) as f64 * spacing[2]).powi(2)) as f32;
                if d < line[k] {
                    line[k] = d;
                }
            }
        }
    });
    // Pass y: columns within each z slice.
    if ny > 1 {
        field.par_chunks_mut(ny * nx).for_each_init(Envelope::default, |env, slice| {
            for k in 0..nx {
                env.input.clear();
                env.input.extend((0..ny).map(|j| slice[j * nx + k] as f64));
                env.run(spacing[1]);
                for j in 0..ny {
                    slice[j * nx + k] = env.output[j] as f32;
                }
            }
        });
    }
    if dims == 3 && nz > 1 {
        pass_z(&mut field, shape, spacing[0]);
    }
    field.par_iter_mut().for_each(|v| *v = (*v as f64).sqrt() as f32);
    field
}

/// Pass z: for each y row index j (in parallel) the nz × nx block of rows `(i, j, ·)`.
fn pass_z(field: &mut [f32], [nz, ny, nx]: [usize; 3], h: f64) {
    let ptr = SharedField(field.as_mut_ptr());
    (0..ny).into_par_iter().for_each_init(
        || (Envelope::default(), Vec::<f64>::new()),
        |(env, block), j| {
            let ptr = ptr;
            block.clear();
            for i in 0..nz {
                let start = (i * ny + j) * nx;
                // SAFETY: indices (i, j, 0..nx) belong to this task only (see SharedField).
                let row = unsafe { std::slice::from_raw_parts(ptr.0.add(start), nx) };
                block.extend(row.iter().map(|&v| v as f64));
            }
            for k in 0..nx {
                env.input.clear();
                env.input.extend((0..nz).map(|i| block[i * nx + k]));
                env.run(h);
                for i in 0..nz {
                    block[i * nx + k] = env.output[i];
                }
            }
            for i in 0..nz {
                let start = (i * ny + j) * nx;
                // SAFETY: as above, this task's own row.
                let row = unsafe { std::slice::from_raw_parts_mut(ptr.0.add(start), nx) };
                for (o, v) in row.iter_mut().zip(&block[i * nx..(i + 1) * nx]) {
                    *o = *v as f32;
                }
            }
        },
    );
}

/// Distance of every voxel to the nearest boundary voxel (the set of
/// [`super::boundary`]: a face neighbour has another label), in physical units. It is 0 exactly
/// on the boundary voxels (any other voxel is at least the finest spacing away from one), so the
/// boundary set is the zero set of the result and no mask is kept: peak memory is the labels
/// plus this f32 field.
pub fn distance_to_boundaries(image: &LabelImage) -> Vec<f32> {
    let ny = image.shape[1];
    distance_transform_of_rows(image.shape, image.spacing, image.dims, |row, out| {
        let (i, j) = (row / ny, row % ny);
        for (k, o) in out.iter_mut().enumerate() {
            *o = is_boundary(image, [i, j, k]);
        }
    })
}

/// Multilinear interpolation of a voxel field at physical point `(x, y, z)`: bilinear in 2D
/// (z ignored), trilinear in 3D, between the voxel centres; points outside the grid are clamped
/// to its box.
pub fn interpolate(field: &[f32], image: &LabelImage, point: [f64; 3]) -> f64 {
    let [nz, ny, nx] = image.shape;
    let [sz, sy, sx] = image.spacing;
    let coord = |p: f64, s: f64, n: usize| -> (usize, usize, f64) {
        let u = (p / s).clamp(0.0, (n - 1) as f64);
        let lo = (u.floor() as usize).min(n - 1);
        let hi = (lo + 1).min(n - 1);
        (lo, hi, u - lo as f64)
    };
    let (k0, k1, tx) = coord(point[0], sx, nx);
    let (j0, j1, ty) = coord(point[1], sy, ny);
    let at = |i: usize, j: usize, k: usize| field[(i * ny + j) * nx + k] as f64;
    let plane = |i: usize| {
        let a = at(i, j0, k0) * (1.0 - tx) + at(i, j0, k1) * tx;
        let b = at(i, j1, k0) * (1.0 - tx) + at(i, j1, k1) * tx;
        a * (1.0 - ty) + b * ty
    };
    if image.dims == 2 || nz == 1 {
        plane(0)
    } else {
        let (i0, i1, tz) = coord(point[2], sz, nz);
        plane(i0) * (1.0 - tz) + plane(i1) * tz
    }
}
