//! Exact Euclidean distance transform with anisotropic spacing (SN §A.3.1).
//!
//! For a set of *sites* S (here: the boundary voxels of [`super::boundary`]) the transform is
//! `D(v) = min_{s ∈ S} ‖(v − s) ⊙ spacing‖₂`, the physical distance between voxel centres, so
//! `D = 0` exactly on S. It is computed separably (Felzenszwalb & Huttenlocher 2012, "Distance
//! transforms of sampled functions"): the squared distance is `min_s Σ_a ((v_a − s_a)·h_a)²`,
//! and minimising one axis at a time over the lower envelope of parabolas
//! `(x − x_p)² + f(p)`, `x_p = p·h_a`, gives the exact result in O(n) per line.
//!
//! Memory: one f32 field (the output, holding squared distances between passes) plus per-block
//! f32 scratch (the values are f32 between passes anyway; every intersection and distance is
//! computed in f64 from them); no full-volume f64 temporary. The x and y passes run slice by
//! slice (the slice stays in cache between them), the z pass by y rows; blocks of lines are
//! processed in parallel with rayon, and each output value depends only on its line, so the
//! result does not depend on the thread count.

use rayon::prelude::*;

use super::LabelImage;
use super::boundary::boundary_row;

/// One parabola `(x − x_p)² + f_p` of the lower envelope, with `lifted = f_p + x_p²` (the part of
/// the intersection formula that depends on p alone) and the abscissa `from` where it becomes the
/// lowest.
#[derive(Clone, Copy, Default)]
struct Vertex {
    x: f64,
    f: f64,
    lifted: f64,
    from: f64,
}

/// Per-thread scratch of the 1D lower-envelope algorithm: the envelope as a stack of parabolas
/// (one slot per sample plus the end sentinel).
#[derive(Default)]
struct Envelope {
    stack: Vec<Vertex>,
}

impl Envelope {
    /// `out[q] = (min_p ((q − p)·h)² + f[p]) as f32` over the finite `f[p]` (+∞ when none), the
    /// intersections `s = ((f_q + x_q²) − (f_p + x_p²)) / (2(x_q − x_p))` and the values in f64.
    // Unchecked stack indexing in the hot loop; each access carries its SAFETY bound.
    #[allow(unsafe_code)]
    fn run(&mut self, f: &[f32], out: &mut [f32], h: f64) {
        let n = f.len();
        assert_eq!(out.len(), n, "one output per sample");
        let Some(first) = f.iter().position(|v| v.is_finite()) else {
            out.fill(f32::INFINITY);
            return;
        };
        if self.stack.len() < n + 1 {
            self.stack.resize(n + 1, Vertex::default());
        }
        let stack = &mut self.stack[..n + 1];
        let x0 = first as f64 * h;
        let f0 = f[first] as f64;
        stack[0] = Vertex { x: x0, f: f0, lifted: f0 + x0 * x0, from: f64::NEG_INFINITY };
        // `top` < number of finite samples ≤ n, so `top + 1` (the sentinel) is in the stack.
        let mut top = 0;
        // `qf` is q as f64, counted in f64 (exact below 2⁵³; no integer conversion per sample).
        let mut qf = first as f64;
        for &fq in &f[first + 1..] {
            qf += 1.0;
            if !fq.is_finite() {
                continue;
            }
            let xq = qf * h;
            let fq = fq as f64;
            let lifted = fq + xq * xq;
            let mut s;
            loop {
                debug_assert!(top < n);
                // SAFETY: `top` < number of finite samples seen so far ≤ n < stack.len().
                let p = unsafe { stack.get_unchecked(top) };
                // Abscissa where parabola q starts to lie below parabola p.
                s = (lifted - p.lifted) / (2.0 * (xq - p.x));
                if top > 0 && s <= p.from {
                    top -= 1;
                } else {
                    break;
                }
            }
            top += 1;
            debug_assert!(top < n);
            // SAFETY: as above, after counting sample q.
            unsafe { *stack.get_unchecked_mut(top) = Vertex { x: xq, f: fq, lifted, from: s } };
        }
        stack[top + 1].from = f64::INFINITY;
        let mut k = 0;
        let mut qf = 0.0;
        for o in out.iter_mut() {
            let xq = qf * h;
            qf += 1.0;
            // SAFETY: k ≤ top (the sentinel `from = +∞` at top + 1 ≤ n stops the scan).
            while unsafe { stack.get_unchecked(k + 1) }.from < xq {
                k += 1;
            }
            let vertex = unsafe { stack.get_unchecked(k) };
            let d = xq - vertex.x;
            *o = (d * d + vertex.f) as f32;
        }
    }
}

/// Target scratch size of one block of columns in the y and z passes: the columns of a block are
/// gathered row segment by row segment (contiguous reads, one visit of each row's cache lines
/// and pages per block), transformed, and scattered back; the block's input and output scratch
/// (f32) stay within this many values, well inside L2.
const BLOCK_VALUES: usize = 1 << 15;

/// Columns per block for lines of `len` samples on rows of `nx` values.
fn block_width(len: usize, nx: usize) -> usize {
    (BLOCK_VALUES / len.max(1)).max(16).min(nx)
}

/// Raw pointer to the field, shared between rayon tasks that write disjoint index sets.
#[derive(Clone, Copy)]
struct SharedField(*mut f32);
// SAFETY: used only in `transform_blocks` callers, where the tasks read and write disjoint sets
// of voxels (distinct y rows in the z pass, distinct column blocks in the 2D y pass), so no two
// threads touch the same element.
#[allow(unsafe_code)]
unsafe impl Send for SharedField {}
#[allow(unsafe_code)]
unsafe impl Sync for SharedField {}

/// Per-thread scratch of a column pass.
#[derive(Default)]
struct ColumnScratch {
    envelope: Envelope,
    input: Vec<f32>,
    output: Vec<f32>,
}

/// Lower-envelope transform of the `width` lines starting at field index `base`: line c holds
/// the values `field[base + c + t·stride]`, t < len, spacing `h`; the last pass stores distances
/// ([`finish`]) instead of squares.
///
/// # Safety
/// `field` must be valid for every index `base + c + t·stride` (c < width, t < len), and no other
/// thread may access those elements during the call.
#[allow(unsafe_code)]
unsafe fn transform_block(
    field: SharedField,
    [base, stride, len, width]: [usize; 4],
    h: f64,
    last: bool,
    scratch: &mut ColumnScratch,
) {
    // Lines in the scratch are `pitch` apart: one cache line more than `len`, so that the
    // transposing copies spread over all L1 sets (a power-of-two pitch maps every line of a row
    // segment to the same few sets).
    let pitch = len + 16;
    scratch.input.resize(pitch * width, 0.0);
    scratch.output.resize(pitch * width, 0.0);
    let (input, output) = (&mut scratch.input[..pitch * width], &mut scratch.output[..pitch * width]);
    for t in 0..len {
        // SAFETY: in bounds and exclusive by the caller's contract.
        let row = unsafe { std::slice::from_raw_parts(field.0.add(base + t * stride), width) };
        for (line, &v) in input.chunks_exact_mut(pitch).zip(row) {
            line[t] = v;
        }
    }
    for (line, out) in input.chunks_exact(pitch).zip(output.chunks_exact_mut(pitch)) {
        let out = &mut out[..len];
        scratch.envelope.run(&line[..len], out, h);
        if last {
            out.iter_mut().for_each(|v| *v = finish(*v));
        }
    }
    for t in 0..len {
        // SAFETY: as above.
        let row = unsafe { std::slice::from_raw_parts_mut(field.0.add(base + t * stride), width) };
        for (line, o) in output.chunks_exact(pitch).zip(row) {
            *o = line[t];
        }
    }
}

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

/// The value stored after the last pass: the distance `√s` of the f32 squared distance `s`.
/// The f32 square root is correctly rounded, and so equals the f64 root rounded to f32 (double
/// rounding through a format of ≥ 2·24 + 2 bits is innocuous for √).
fn finish(squared: f32) -> f32 {
    squared.sqrt()
}

/// Pass x of one row: the squared distance to the nearest site of the row (the lower envelope of
/// zero-height parabolas is just the nearest site), `squares[d]` being the squared distance
/// `(d·sx)²` of d voxels (f64, rounded to f32). Filled gap by gap between consecutive sites
/// (found 16 flags at a time), each voxel taking the nearer of the two sites that bound its gap
/// (the left one on a tie, which has the same value): no test per voxel.
fn pass_x_row(sites: &[bool], squares: &[f32], line: &mut [f32]) {
    let n = line.len();
    let next_site = |from: usize| {
        let mut k = from;
        while k + 16 <= n && !sites[k..k + 16].iter().fold(false, |any, &s| any | s) {
            k += 16;
        }
        while k < n && !sites[k] {
            k += 1;
        }
        (k < n).then_some(k)
    };
    let mut previous: Option<usize> = None;
    loop {
        let Some(s) = next_site(previous.map_or(0, |p| p + 1)) else {
            match previous {
                None => line.fill(f32::INFINITY),
                Some(p) => {
                    for (t, o) in line[p + 1..].iter_mut().enumerate() {
                        *o = squares[t + 1];
                    }
                }
            }
            return;
        };
        match previous {
            None => {
                for (t, o) in line[..s].iter_mut().enumerate() {
                    *o = squares[s - t];
                }
            }
            Some(p) => {
                for (t, o) in line[p + 1..s].iter_mut().enumerate() {
                    let (left, right) = (squares[t + 1], squares[s - p - 1 - t]);
                    *o = if right < left { right } else { left };
                }
            }
        }
        line[s] = squares[0];
        previous = Some(s);
    }
}

/// Zero-filled field of `len` values. A large one is fresh memory (mmap) that is faulted in by
/// the x pass; it is advised for transparent huge pages, which saves most of the page faults
/// and, in the z pass (one row segment per slice, a new 4 KiB page at every step), the TLB
/// misses. The advice is only a hint: the contents are the same either way.
fn zeroed_field(len: usize) -> Vec<f32> {
    let field = vec![0f32; len];
    advise_huge_pages(&field);
    field
}

#[cfg(target_os = "linux")]
#[allow(unsafe_code)]
fn advise_huge_pages(field: &[f32]) {
    const HUGE_PAGE: usize = 2 << 20;
    let start = field.as_ptr() as usize;
    let end = start + std::mem::size_of_val(field);
    let (first, last) = (start.next_multiple_of(HUGE_PAGE), end / HUGE_PAGE * HUGE_PAGE);
    if last > first {
        // SAFETY: the range lies inside the allocation of `field`; MADV_HUGEPAGE changes how
        // its pages are backed, never their contents. A failure (THP off) is harmless.
        unsafe {
            libc::madvise(first as *mut libc::c_void, last - first, libc::MADV_HUGEPAGE);
        }
    }
}

#[cfg(not(target_os = "linux"))]
fn advise_huge_pages(_field: &[f32]) {}

/// As [`distance_transform`], with the sites given row by row: `row_sites(r, out)` fills
/// `out[k]` (length nx) for the row `r = i·ny + j`, so no full-volume mask is needed.
// Column passes write disjoint blocks of one field from rayon tasks through a raw pointer.
#[allow(unsafe_code)]
pub(crate) fn distance_transform_of_rows(
    shape: [usize; 3],
    spacing: [f64; 3],
    dims: usize,
    row_sites: impl Fn(usize, &mut [bool]) + Sync,
) -> Vec<f32> {
    let [nz, ny, nx] = shape;
    let mut field = zeroed_field(nz * ny * nx);
    let z_pass = dims == 3 && nz > 1;
    let y_pass = ny > 1;
    let squares: Vec<f32> = (0..nx).map(|d| ((d as f64 * spacing[2]).powi(2)) as f32).collect();
    let x_row = |row: usize, sites: &mut Vec<bool>, line: &mut [f32]| {
        sites.clear();
        sites.resize(nx, false);
        row_sites(row, sites);
        pass_x_row(sites, &squares, line);
        if !y_pass && !z_pass {
            line.iter_mut().for_each(|v| *v = finish(*v));
        }
    };
    if nz == 1 {
        // 2D: one slice; rows in parallel, then blocks of columns in parallel.
        field.par_chunks_mut(nx).enumerate().for_each_init(Vec::new, |sites, (row, line)| x_row(row, sites, line));
        if y_pass {
            let width = block_width(ny, nx);
            let ptr = SharedField(field.as_mut_ptr());
            (0..nx.div_ceil(width)).into_par_iter().for_each_init(ColumnScratch::default, |scratch, b| {
                let k0 = b * width;
                // SAFETY: block b is columns k0..k0 + width of every row, disjoint from the others.
                unsafe { transform_block(ptr, [k0, nx, ny, width.min(nx - k0)], spacing[1], true, scratch) };
            });
        }
        return field;
    }
    // 3D: passes x and y slice by slice.
    field.par_chunks_mut(ny * nx).enumerate().for_each_init(
        || (Vec::new(), ColumnScratch::default()),
        |(sites, scratch), (i, slice)| {
            for (j, line) in slice.chunks_mut(nx).enumerate() {
                x_row(i * ny + j, sites, line);
            }
            if y_pass {
                let width = block_width(ny, nx);
                let ptr = SharedField(slice.as_mut_ptr());
                for k0 in (0..nx).step_by(width) {
                    // SAFETY: inside this task's own slice.
                    unsafe { transform_block(ptr, [k0, nx, ny, width.min(nx - k0)], spacing[1], !z_pass, scratch) };
                }
            }
        },
    );
    if z_pass {
        let width = block_width(nz, nx);
        let ptr = SharedField(field.as_mut_ptr());
        (0..ny).into_par_iter().for_each_init(ColumnScratch::default, |scratch, j| {
            for k0 in (0..nx).step_by(width) {
                // SAFETY: the voxels (·, j, ·) belong to this task only.
                unsafe {
                    transform_block(ptr, [j * nx + k0, ny * nx, nz, width.min(nx - k0)], spacing[0], true, scratch)
                };
            }
        });
    }
    field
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
/// to its box. One point; for many points of one field build a [`FieldSampler`] once (the same
/// value). Panics if `field` does not hold one value per voxel (a caller bug).
pub fn interpolate(field: &[f32], image: &LabelImage, point: [f64; 3]) -> f64 {
    FieldSampler::new(field, image).at(point)
}

/// Multilinear interpolation of one voxel field of `image` (see [`interpolate`]), with the
/// per-image constants computed once. A spacing that is a power of two is applied by multiplying
/// by its reciprocal (exact, so equal to dividing), any other by dividing.
pub struct FieldSampler<'a> {
    field: &'a [f32],
    /// `(nx, ny, nz)`.
    n: [usize; 3],
    /// `(sx, sy, sz)`.
    spacing: [f64; 3],
    reciprocal: [Option<f64>; 3],
    /// 2D image (or a single slice): bilinear in (x, y), z ignored.
    flat: bool,
}

impl<'a> FieldSampler<'a> {
    /// A sampler of `field`, one value per voxel of `image` (C order). Panics otherwise: the
    /// field is derived from the image by the caller, never read from a file.
    pub fn new(field: &'a [f32], image: &LabelImage) -> Self {
        let [nz, ny, nx] = image.shape;
        assert_eq!(field.len(), nz * ny * nx, "the field must hold one value per voxel");
        let [sz, sy, sx] = image.spacing;
        let spacing = [sx, sy, sz];
        // p / s == p · (1/s) exactly when s is a power of two (1/s is then exact too).
        let reciprocal = spacing.map(|s| {
            let r = 1.0 / s;
            (s.is_finite() && s > 0.0 && r.is_normal() && s.to_bits() & ((1u64 << 52) - 1) == 0).then_some(r)
        });
        Self { field, n: [nx, ny, nz], spacing, reciprocal, flat: image.dims == 2 || nz == 1 }
    }

    /// The multilinear value at physical point `(x, y, z)`.
    #[inline(always)]
    pub fn at(&self, point: [f64; 3]) -> f64 {
        let [nx, ny, _] = self.n;
        // Lower corner and fraction per axis. `u` is clamped to [0, n − 1], so truncation is the
        // floor (no libm call; this runs 9 times per dual-graph link); the upper corner repeats
        // the lower one on the last sample.
        let coord = |a: usize| -> (usize, usize, f64) {
            let n = self.n[a];
            let scaled = match self.reciprocal[a] {
                Some(r) => point[a] * r,
                None => point[a] / self.spacing[a],
            };
            let u = scaled.clamp(0.0, (n - 1) as f64);
            let lo = (u as usize).min(n - 1);
            (lo, usize::from(lo + 1 < n), u - lo as f64)
        };
        let (k0, dk, tx) = coord(0);
        let (j0, dj, ty) = coord(1);
        let field = self.field;
        let plane = |base: usize| {
            let row = |r: usize| {
                let (lo, hi) = (field[r] as f64, field[r + dk] as f64);
                lo * (1.0 - tx) + hi * tx
            };
            row(base) * (1.0 - ty) + row(base + dj * nx) * ty
        };
        let base = j0 * nx + k0;
        if self.flat {
            plane(base)
        } else {
            let (i0, di, tz) = coord(2);
            let base = i0 * ny * nx + base;
            plane(base) * (1.0 - tz) + plane(base + di * ny * nx) * tz
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::core::Label;

    /// The straightforward lower envelope (Felzenszwalb & Huttenlocher), all in f64, with the
    /// same intersection formula: the reference the optimised [`Envelope::run`] must reproduce
    /// bit for bit.
    fn reference_envelope(f: &[f64], h: f64) -> Vec<f64> {
        let n = f.len();
        let mut vertices: Vec<usize> = Vec::new();
        let mut bounds: Vec<f64> = Vec::new();
        for q in 0..n {
            if !f[q].is_finite() {
                continue;
            }
            let xq = q as f64 * h;
            let mut s = f64::NEG_INFINITY;
            while let Some(&p) = vertices.last() {
                let xp = p as f64 * h;
                s = ((f[q] + xq * xq) - (f[p] + xp * xp)) / (2.0 * (xq - xp));
                if vertices.len() > 1 && s <= bounds[bounds.len() - 1] {
                    vertices.pop();
                    bounds.pop();
                } else {
                    break;
                }
            }
            vertices.push(q);
            bounds.push(s);
        }
        if vertices.is_empty() {
            return vec![f64::INFINITY; n];
        }
        let mut k = 0;
        (0..n)
            .map(|q| {
                let xq = q as f64 * h;
                while k + 1 < vertices.len() && bounds[k + 1] < xq {
                    k += 1;
                }
                let d = xq - vertices[k] as f64 * h;
                d * d + f[vertices[k]]
            })
            .collect()
    }

    /// The same transform line by line with [`reference_envelope`] (no blocks, no slices).
    fn reference_transform(shape: [usize; 3], spacing: [f64; 3], sites: &[bool]) -> Vec<f32> {
        let [nz, ny, nx] = shape;
        let mut field: Vec<f64> = vec![f64::INFINITY; sites.len()];
        for (row, line) in field.chunks_mut(nx).enumerate() {
            for (k, v) in line.iter_mut().enumerate() {
                let nearest = (0..nx).filter(|&l| sites[row * nx + l]).map(|l| l.abs_diff(k)).min();
                *v = nearest.map_or(f64::INFINITY, |d| ((d as f64 * spacing[2]).powi(2)) as f32 as f64);
            }
        }
        let axes = [(ny, nx, 1usize, spacing[1]), (nz, ny * nx, 0, spacing[0])];
        for (len, stride, _, h) in axes {
            if len < 2 {
                continue;
            }
            for start in (0..field.len()).filter(|&v| (v / stride) % len == 0) {
                let line: Vec<f64> = (0..len).map(|t| field[start + t * stride]).collect();
                for (t, v) in reference_envelope(&line, h).into_iter().enumerate() {
                    // stored in f32 between passes
                    field[start + t * stride] = v as f32 as f64;
                }
            }
        }
        field.iter().map(|&v| (v as f32 as f64).sqrt() as f32).collect()
    }

    struct Rng(u64);
    impl Rng {
        fn next(&mut self) -> u64 {
            self.0 ^= self.0 << 13;
            self.0 ^= self.0 >> 7;
            self.0 ^= self.0 << 17;
            self.0
        }
        fn unit(&mut self) -> f64 {
            (self.next() >> 11) as f64 / (1u64 << 53) as f64
        }
    }

    #[test]
    fn envelope_reproduces_the_reference_bit_for_bit() {
        let mut rng = Rng(0x2545_F491_4F6C_DD1D);
        let mut envelope = Envelope::default();
        for trial in 0..400 {
            let n = 1 + (rng.next() % 70) as usize;
            let h = [1.0, 0.3, 2.7, 1.0 / 3.0][trial % 4];
            // f32 inputs (as between passes): sites, ties, infinities, squared distances.
            let f: Vec<f32> = (0..n)
                .map(|_| match rng.next() % 6 {
                    0 => f32::INFINITY,
                    1 => 0.0,
                    2 => ((rng.next() % 9) as f64 * h).powi(2) as f32,
                    _ => (rng.unit() * 400.0) as f32,
                })
                .collect();
            let mut out = vec![0f32; n];
            envelope.run(&f, &mut out, h);
            let want = reference_envelope(&f.iter().map(|&v| v as f64).collect::<Vec<_>>(), h);
            for q in 0..n {
                assert_eq!(out[q].to_bits(), (want[q] as f32).to_bits(), "trial {trial} q {q}: {f:?}");
            }
        }
    }

    /// Blocked, slice-fused passes (including partial column blocks and 2D) equal the line-by-line
    /// reference bit for bit, and the exact distance to the nearest site within f32 rounding.
    #[test]
    fn blocked_transform_matches_the_reference_and_brute_force() {
        let mut rng = Rng(0x9E37_79B9_7F4A_7C15);
        let cases = [
            ([130, 3, 300], [0.7, 1.3, 1.0], 3),
            ([3, 130, 300], [2.0, 1.0, 1.0], 3),
            ([4, 9, 530], [1.0, 1.0, 0.4], 3),
            ([1, 140, 270], [1.0, 1.0, 1.0], 2),
            ([1, 31, 17], [1.0, 0.6, 1.7], 2),
            ([7, 1, 40], [1.3, 1.0, 0.9], 3),
            ([5, 6, 7], [1.0, 2.0, 0.5], 3),
            ([9, 12, 1], [1.0, 1.0, 1.0], 3),
        ];
        for (shape, spacing, dims) in cases {
            let n: usize = shape.iter().product();
            // Sparse random sites (the brute force is O(voxels × sites)), one plane without any.
            let sites: Vec<bool> =
                (0..n).map(|v| v / (shape[1] * shape[2]) != 1 && rng.next() % (n as u64 / 30).max(2) == 0).collect();
            let got = distance_transform(shape, spacing, dims, &sites);
            let want = reference_transform(shape, spacing, &sites);
            let site_list: Vec<[usize; 3]> = (0..n)
                .filter(|&v| sites[v])
                .map(|v| [v / (shape[1] * shape[2]), (v / shape[2]) % shape[1], v % shape[2]])
                .collect();
            assert!(!site_list.is_empty());
            for v in 0..n {
                assert_eq!(got[v].to_bits(), want[v].to_bits(), "{shape:?} voxel {v}");
                let p = [v / (shape[1] * shape[2]), (v / shape[2]) % shape[1], v % shape[2]];
                let exact = site_list
                    .iter()
                    .map(|s| (0..3).map(|a| ((p[a] as f64 - s[a] as f64) * spacing[a]).powi(2)).sum::<f64>())
                    .fold(f64::INFINITY, f64::min)
                    .sqrt();
                assert!((got[v] as f64 - exact).abs() <= 4e-7 * exact, "{shape:?} voxel {v}: {} vs {exact}", got[v]);
            }
        }
    }

    /// Straightforward multilinear interpolation, dividing by the spacing on every axis: the
    /// reference of [`FieldSampler`].
    fn reference_interpolate(field: &[f32], shape: [usize; 3], spacing: [f64; 3], flat: bool, p: [f64; 3]) -> f64 {
        let [nz, ny, nx] = shape;
        let [sz, sy, sx] = spacing;
        let axis = |p: f64, s: f64, n: usize| {
            let u = (p / s).clamp(0.0, (n - 1) as f64);
            let lo = (u.floor() as usize).min(n - 1);
            (lo, (lo + 1).min(n - 1), u - lo as f64)
        };
        let (k0, k1, tx) = axis(p[0], sx, nx);
        let (j0, j1, ty) = axis(p[1], sy, ny);
        let at = |i: usize, j: usize, k: usize| field[(i * ny + j) * nx + k] as f64;
        let plane = |i: usize| {
            (at(i, j0, k0) * (1.0 - tx) + at(i, j0, k1) * tx) * (1.0 - ty)
                + (at(i, j1, k0) * (1.0 - tx) + at(i, j1, k1) * tx) * ty
        };
        if flat {
            return plane(0);
        }
        let (i0, i1, tz) = axis(p[2], sz, nz);
        plane(i0) * (1.0 - tz) + plane(i1) * tz
    }

    /// The sampler equals the straightforward reference bit for bit (power-of-two spacings take
    /// the reciprocal path, others divide), inside and outside the box, in 3D and 2D, and
    /// reproduces a linear field (which multilinear interpolation does exactly) within rounding.
    #[test]
    fn field_sampler_equals_the_reference() {
        let mut rng = Rng(0x1234_5678_9ABC_DEF1);
        for (shape, spacing) in [
            ([5, 7, 9], [1.0, 1.0, 1.0]),
            ([5, 7, 9], [2.0, 0.5, 0.25]),
            ([5, 7, 9], [0.7, 1.3, 1.0]),
            ([5, 7, 9], [3.0, 1.0, 0.1]),
            ([1, 7, 9], [1.0, 0.3, 2.0]),
        ] {
            let [nz, ny, nx] = shape;
            let voxels = nz * ny * nx;
            let image = LabelImage::new((0..voxels).map(|v| (v % 2) as Label).collect(), shape, spacing).expect("image");
            let flat = nz == 1;
            let [sz, sy, sx] = spacing;
            // Linear in physical (x, y, z) at the voxel centres.
            let linear = |x: f64, y: f64, z: f64| 0.5 + 0.25 * x - 0.125 * y + if flat { 0.0 } else { 0.375 * z };
            let field: Vec<f32> = (0..voxels)
                .map(|v| {
                    let (i, j, k) = (v / (ny * nx), (v / nx) % ny, v % nx);
                    linear(k as f64 * sx, j as f64 * sy, i as f64 * sz) as f32
                })
                .collect();
            let sampler = FieldSampler::new(&field, &image);
            for _ in 0..2000 {
                let p = [(rng.unit() * 11.0 - 1.0) * sx, (rng.unit() * 9.0 - 1.0) * sy, (rng.unit() * 7.0 - 1.0) * sz];
                let got = sampler.at(p);
                let want = reference_interpolate(&field, shape, spacing, flat, p);
                assert_eq!(got.to_bits(), want.to_bits(), "{spacing:?} {p:?}");
                assert_eq!(interpolate(&field, &image, p).to_bits(), want.to_bits());
                let inside = [
                    p[0].clamp(0.0, (nx - 1) as f64 * sx),
                    p[1].clamp(0.0, (ny - 1) as f64 * sy),
                    p[2].clamp(0.0, (nz - 1) as f64 * sz),
                ];
                assert!((got - linear(inside[0], inside[1], inside[2])).abs() < 1e-5, "{spacing:?} {p:?}");
            }
        }
    }

    /// The f32 square root of [`finish`] equals the f64 root rounded to f32 (sampled over all
    /// non-negative f32 bit patterns, plus +∞).
    #[test]
    fn f32_root_equals_the_rounded_f64_root() {
        for bits in (0..0x7f80_0001u32).step_by(61).chain([0x7f80_0000, 1, 0x7f7f_ffff]) {
            let v = f32::from_bits(bits);
            assert_eq!(finish(v).to_bits(), ((v as f64).sqrt() as f32).to_bits(), "{v:e}");
        }
    }
}
