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
use super::boundary::boundary_row;

/// Per-thread scratch of the 1D lower-envelope algorithm.
#[derive(Default)]
struct Envelope {
    vertices: Vec<usize>,
    bounds: Vec<f64>,
}

impl Envelope {
    /// `out[q] = min_p ((q − p)·h)² + f[p]` over the finite `f[p]` (+∞ when none).
    fn run(&mut self, f: &[f64], out: &mut [f64], h: f64) {
        let n = f.len();
        debug_assert_eq!(out.len(), n);
        self.vertices.clear();
        self.bounds.clear();
        let Some(first) = f.iter().position(|x| x.is_finite()) else {
            out.fill(f64::INFINITY);
            return;
        };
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
        for (q, o) in out.iter_mut().enumerate() {
            let xq = q as f64 * h;
            while k + 1 < self.vertices.len() && self.bounds[k + 1] < xq {
                k += 1;
            }
            let p = self.vertices[k];
            let d = xq - p as f64 * h;
            *o = d * d + f[p];
        }
    }
}

/// Columns transformed together in the y and z passes: gathering a block of adjacent columns
/// reads each row segment once (contiguous) instead of one value per cache line per column;
/// 16 columns of 512 f64 values are 64 KiB.
const COLUMN_BLOCK: usize = 16;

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

/// The value stored after the last pass: the distance, from the f32-rounded squared distance.
fn finish(squared: f64) -> f32 {
    ((squared as f32) as f64).sqrt() as f32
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
    let z_pass = dims == 3 && nz > 1;
    let y_pass = ny > 1;
    // Pass x: from the site indicator, the 1D distance to the nearest site of the line by two
    // sweeps (the lower envelope of zero-height parabolas is just the nearest site).
    let x_last = !y_pass && !z_pass;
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
        if x_last {
            for v in line.iter_mut() {
                *v = finish(*v as f64);
            }
        }
    });
    // Pass y: blocks of adjacent columns within each z slice.
    if y_pass {
        let last = !z_pass;
        field.par_chunks_mut(ny * nx).for_each_init(
            || (Envelope::default(), vec![0f64; ny * COLUMN_BLOCK], vec![0f64; ny * COLUMN_BLOCK]),
            |(env, input, output), slice| {
                for k0 in (0..nx).step_by(COLUMN_BLOCK) {
                    let width = COLUMN_BLOCK.min(nx - k0);
                    for j in 0..ny {
                        for (q, &v) in slice[j * nx + k0..j * nx + k0 + width].iter().enumerate() {
                            input[q * ny + j] = v as f64;
                        }
                    }
                    for q in 0..width {
                        env.run(&input[q * ny..(q + 1) * ny], &mut output[q * ny..(q + 1) * ny], spacing[1]);
                    }
                    for j in 0..ny {
                        for (q, o) in slice[j * nx + k0..j * nx + k0 + width].iter_mut().enumerate() {
                            let v = output[q * ny + j];
                            *o = if last { finish(v) } else { v as f32 };
                        }
                    }
                }
            },
        );
    }
    if z_pass {
        pass_z(&mut field, shape, spacing[0]);
    }
    field
}

/// Pass z (the last pass of a 3D transform, so it stores distances): for each y row index j
/// (in parallel) the nz × nx block of rows `(i, j, ·)`, in blocks of adjacent columns.
fn pass_z(field: &mut [f32], [nz, ny, nx]: [usize; 3], h: f64) {
    let ptr = SharedField(field.as_mut_ptr());
    (0..ny).into_par_iter().for_each_init(
        || (Envelope::default(), vec![0f64; nz * COLUMN_BLOCK], vec![0f64; nz * COLUMN_BLOCK]),
        |(env, input, output), j| {
            let ptr = ptr;
            for k0 in (0..nx).step_by(COLUMN_BLOCK) {
                let width = COLUMN_BLOCK.min(nx - k0);
                for i in 0..nz {
                    let start = (i * ny + j) * nx + k0;
                    // SAFETY: indices (i, j, ·) belong to this task only (see SharedField).
                    let row = unsafe { std::slice::from_raw_parts(ptr.0.add(start), width) };
                    for (q, &v) in row.iter().enumerate() {
                        input[q * nz + i] = v as f64;
                    }
                }
                for q in 0..width {
                    env.run(&input[q * nz..(q + 1) * nz], &mut output[q * nz..(q + 1) * nz], h);
                }
                for i in 0..nz {
                    let start = (i * ny + j) * nx + k0;
                    // SAFETY: as above, this task's own row.
                    let row = unsafe { std::slice::from_raw_parts_mut(ptr.0.add(start), width) };
                    for (q, o) in row.iter_mut().enumerate() {
                        *o = finish(output[q * nz + i]);
                    }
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
        boundary_row(image, [row / ny, row % ny], out)
    })
}

/// Multilinear interpolation of a voxel field at physical point `(x, y, z)`: bilinear in 2D
/// (z ignored), trilinear in 3D, between the voxel centres; points outside the grid are clamped
/// to its box.
pub fn interpolate(field: &[f32], image: &LabelImage, point: [f64; 3]) -> f64 {
    let [nz, ny, nx] = image.shape;
    let [sz, sy, sx] = image.spacing;
    // Lower corner and fraction per axis. `u` is clamped to [0, n − 1], so truncation is the
    // floor (no libm call; this runs 9 times per dual-graph link); the upper corner repeats the
    // lower one on the last sample.
    let coord = |p: f64, s: f64, n: usize| -> (usize, usize, f64) {
        let u = (p / s).clamp(0.0, (n - 1) as f64);
        let lo = (u as usize).min(n - 1);
        (lo, usize::from(lo + 1 < n), u - lo as f64)
    };
    let (k0, dk, tx) = coord(point[0], sx, nx);
    let (j0, dj, ty) = coord(point[1], sy, ny);
    let plane = |base: usize| {
        let row = |r: usize| {
            let (lo, hi) = (field[r] as f64, field[r + dk] as f64);
            lo * (1.0 - tx) + hi * tx
        };
        row(base) * (1.0 - ty) + row(base + dj * nx) * ty
    };
    let base = j0 * nx + k0;
    if image.dims == 2 || nz == 1 {
        plane(base)
    } else {
        let (i0, di, tz) = coord(point[2], sz, nz);
        let base = i0 * ny * nx + base;
        plane(base) * (1.0 - tz) + plane(base + di * ny * nx) * tz
    }
}
