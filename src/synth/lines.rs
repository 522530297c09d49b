//! One-dimensional passes over every line of a 3D `f32` volume along one axis, in parallel: the
//! building block of the separable Gaussian blur ([`super::optics`]) and of the exact distance
//! transform ([`super::segment`]). Each line is copied into an `f64` buffer, transformed by the
//! caller's function, and written back; lines are independent, so the result does not depend on
//! the thread count.

use rayon::prelude::*;

/// Number of neighbouring lines gathered together along the strided axes (z and y): reading
/// `BLOCK` consecutive values per plane keeps the gathers cache friendly.
const BLOCK: usize = 32;

/// Samples per line copied together by [`gather`] and [`scatter`]: 8 `f64` = one cache line.
const TILE: usize = 8;

/// Column blocks transformed together along z before they are written back (bounds the
/// temporary buffers to `GROUP · BLOCK` lines).
const GROUP: usize = 256;

/// Applies `f(state, line)` to every line of `data` (C-order over `shape = (nz, ny, nx)`) along
/// `axis` (0 = z, 1 = y, 2 = x). `line` has length `shape[axis]` and is transformed in place;
/// `f` returns whether it changed the line (lines left unchanged are not written back, which
/// saves the strided writes); `init` makes one scratch state per worker.
pub(crate) fn map_lines<S, I, F>(data: &mut [f32], shape: [usize; 3], axis: usize, init: I, f: F)
where
    I: Fn() -> S + Sync + Send,
    F: Fn(&mut S, &mut [f64]) -> bool + Sync + Send,
{
    let [nz, ny, nx] = shape;
    debug_assert_eq!(data.len(), nz * ny * nx);
    if data.is_empty() {
        return;
    }
    match axis {
        2 => data.par_chunks_mut(nx).for_each_init(
            || (init(), vec![0.0f64; nx]),
            |(state, buf), row| {
                for (b, &v) in buf.iter_mut().zip(row.iter()) {
                    *b = v as f64;
                }
                if f(state, buf) {
                    for (v, &b) in row.iter_mut().zip(buf.iter()) {
                        *v = b as f32;
                    }
                }
            },
        ),
        1 => data.par_chunks_mut(ny * nx).for_each_init(
            || (init(), vec![0.0f64; ny * BLOCK]),
            |(state, buf), slice| {
                for k0 in (0..nx).step_by(BLOCK) {
                    let width = BLOCK.min(nx - k0);
                    gather(slice, ny, nx, k0, width, buf);
                    let mut changed = false;
                    for q in 0..width {
                        changed |= f(state, &mut buf[q * ny..(q + 1) * ny]);
                    }
                    if changed {
                        scatter(slice, ny, nx, k0, width, buf);
                    }
                }
            },
        ),
        _ => {
            // z is the outermost axis: no disjoint mutable chunks exist, so a group of column
            // blocks is transformed from a shared view into buffers (in parallel), then written
            // back plane by plane (in parallel); groups bound the buffers' memory.
            let plane = ny * nx;
            let blocks = plane.div_ceil(BLOCK);
            for g0 in (0..blocks).step_by(GROUP) {
                let view: &[f32] = data;
                let done: Vec<Option<Vec<f32>>> = (g0..blocks.min(g0 + GROUP))
                    .into_par_iter()
                    .map_init(
                        || (init(), vec![0.0f64; nz * BLOCK]),
                        |(state, buf), b| {
                            let p0 = b * BLOCK;
                            let width = BLOCK.min(plane - p0);
                            let buf = &mut buf[..nz * width];
                            gather(view, nz, plane, p0, width, buf);
                            let mut changed = false;
                            for q in 0..width {
                                changed |= f(state, &mut buf[q * nz..(q + 1) * nz]);
                            }
                            // Back to plane-major order within the block, so the write-back
                            // copies one contiguous run per plane.
                            changed.then(|| {
                                let mut out = vec![0f32; nz * width];
                                scatter(&mut out, nz, width, 0, width, buf);
                                out
                            })
                        },
                    )
                    .collect();
                data.par_chunks_mut(plane).enumerate().for_each(|(i, slice)| {
                    for (g, buf) in done.iter().enumerate() {
                        let Some(buf) = buf else { continue };
                        let p0 = (g0 + g) * BLOCK;
                        let width = buf.len() / nz;
                        slice[p0..p0 + width].copy_from_slice(&buf[i * width..(i + 1) * width]);
                    }
                });
            }
        }
    }
}

/// Copies lines `p0..p0+width` of a block with `n` samples of stride `stride` into `buf`
/// (line `q` at `buf[q·n..(q+1)·n]`). Blocked by `TILE` samples: each write fills a whole cache
/// line of `buf` while the `TILE` source rows stay in L1 (a transposition, as in [`scatter`]).
fn gather(src: &[f32], n: usize, stride: usize, p0: usize, width: usize, buf: &mut [f64]) {
    for a0 in (0..n).step_by(TILE) {
        let h = TILE.min(n - a0);
        for q in 0..width {
            for (t, b) in buf[q * n + a0..q * n + a0 + h].iter_mut().enumerate() {
                *b = src[(a0 + t) * stride + p0 + q] as f64;
            }
        }
    }
}

/// The inverse of [`gather`]: line `q` of `buf` back to samples `p0 + q` of the `n` rows.
fn scatter(dst: &mut [f32], n: usize, stride: usize, p0: usize, width: usize, buf: &[f64]) {
    for a0 in (0..n).step_by(TILE) {
        let h = TILE.min(n - a0);
        for q in 0..width {
            for (t, &b) in buf[q * n + a0..q * n + a0 + h].iter().enumerate() {
                dst[(a0 + t) * stride + p0 + q] = b as f32;
            }
        }
    }
}
