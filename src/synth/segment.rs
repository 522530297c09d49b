//! Segmentation of a membrane image back to a label image (SN §C.2): threshold, seeds, seeded
//! watershed, with masks grown until they touch so the aggregate has no holes and the exterior
//! kept as 0. Works on synthetic images and on real membrane stacks alike.
//!
//! Steps (all deterministic; parallel steps are per line or per chunk with fixed reductions):
//! 1. **Smoothing**: optional Gaussian pre-smoothing of σ = `smoothing` voxels per axis (a
//!    direct separable convolution, edges replicated), which tames shot noise before
//!    thresholding and moves the watershed ridges to the membranes' centres.
//! 2. **Threshold** ([`Threshold`], default Otsu): voxels brighter than `t` are membrane. Otsu's
//!    `t` maximises the between-class variance `ω₀ω₁(μ₀ − μ₁)²` of a 1024-bin histogram over
//!    `[min, max]`; voxels in bins above the chosen one are membrane.
//! 3. **Exterior**: non-membrane voxels connected (6-neighbourhood) to the image border are the
//!    exterior medium, label 0. The rest of the non-membrane voxels is the *cell interior mask*.
//! 4. **Seeds** ([`SeedRule`]). Default: from the exact anisotropic Euclidean distance transform
//!    `D` of the interior mask (distance from each interior voxel centre to the nearest
//!    non-interior voxel centre, physical units: the mesher's own transform,
//!    [`crate::image::edt`]). Interior voxels are flooded in decreasing `D` (ties by index); basins of `D` are
//!    merged where they meet when the lower one's peak exceeds the meeting level by less than
//!    `min_dynamic` (h-maxima / dynamics criterion), and a final basin whose peak is below
//!    `min_radius` seeds nothing. Each surviving basin — all its interior voxels — is one seed,
//!    numbered 1, 2, … in raster order of its first voxel. Alternatively, known cell centres
//!    ([`SeedRule::Points`], the controlled experiment) each seed one voxel with a given label.
//! 5. **Seeded watershed** on the (smoothed) intensity: a priority flood from every labelled
//!    voxel (seeds and exterior) in increasing intensity (a bucket queue of 2¹⁶ levels between
//!    the image's minimum and maximum), ties first-in first-out; an unlabelled voxel takes the
//!    label of the neighbour that reaches it first. Every voxel ends labelled,
//!    so cells are expanded until they touch each other or the exterior, and the boundary lies on
//!    the membrane's intensity ridge — where the interface was.
//!
//! Limitations: the exterior is found from the image border, so the aggregate must not touch
//! the border (keep a margin; a cell cut by the border would be taken for exterior where its
//! interior reaches the border). A membrane with gaps lets the exterior leak into a cell.

use super::optics::gaussian_kernel;
use super::{Image3, SynthError, check_spacing};
use crate::image::LabelImage;
use crate::image::edt::distance_transform_of_rows;
use crate::core::{Label, UnionFind};
use rayon::prelude::*;

/// Histogram bins of Otsu's threshold.
pub const OTSU_BINS: usize = 1024;

const UNSET: Label = Label::MAX;

/// How membrane voxels are told from the rest.
#[derive(Debug, Clone, PartialEq)]
pub enum Threshold {
    /// Otsu's between-class-variance threshold (default).
    Otsu,
    /// `t = min + f·(max − min)` of the (smoothed) image, `0 < f < 1`.
    FractionOfMax(f64),
    /// A fixed intensity `t`, in the image's units.
    Absolute(f64),
}

/// Where the watershed seeds come from.
#[derive(Debug, Clone, PartialEq)]
pub enum SeedRule {
    /// Basins of the interior mask's distance transform (see the module documentation).
    /// `min_dynamic` (default 2 × the largest spacing) and `min_radius` (default 2 × the largest
    /// spacing) are physical lengths, finite and ≥ 0.
    DistanceMaxima {
        /// Basins shallower than this merge into their neighbour (physical length; `None`: 2 × the
        /// largest spacing).
        min_dynamic: Option<f64>,
        /// Basins whose peak distance is below this seed nothing (physical length; `None`: 2 × the
        /// largest spacing).
        min_radius: Option<f64>,
    },
    /// One seed per known cell: `(label, distinct, in 1..=4294967293; physical (x, y, z) position in the image
    /// frame, i.e. voxel (i, j, k) at (k·sx, j·sy, i·sz))`; the nearest voxel is seeded.
    Points(Vec<(Label, [f64; 3])>),
}

impl Default for SeedRule {
    fn default() -> Self {
        SeedRule::DistanceMaxima { min_dynamic: None, min_radius: None }
    }
}

/// Parameters of [`segment`].
#[derive(Debug, Clone, PartialEq)]
pub struct SegmentSpec {
    /// σ of the Gaussian pre-smoothing in voxels along every axis (finite, ≥ 0; 0 = none).
    /// Default 1.
    pub smoothing: f64,
    /// Default [`Threshold::Otsu`].
    pub threshold: Threshold,
    /// Default [`SeedRule::DistanceMaxima`] with default lengths.
    pub seeds: SeedRule,
    /// Largest number of bytes the segmentation may allocate (default
    /// [`super::DEFAULT_MEMORY_LIMIT`]); about 50 bytes per voxel are needed.
    pub memory_limit: u64,
}

impl Default for SegmentSpec {
    fn default() -> Self {
        Self {
            smoothing: 1.0,
            threshold: Threshold::Otsu,
            seeds: SeedRule::default(),
            memory_limit: super::DEFAULT_MEMORY_LIMIT,
        }
    }
}

/// Bytes per voxel budgeted by [`segment`]: intensity copy (4), mask (1), labels (4), distance
/// (4), basins (4), flood order and its sorting runs (8 + 8 per interior voxel), watershed
/// levels (2) and queue (up to 24 per queued voxel, budgeted at 16).
const SEGMENT_BYTES_PER_VOXEL: u64 = 51;

/// Segments a membrane image (any pixel type convertible to `f64`: `u16` camera stacks, `f32`)
/// into a label image with the same shape and spacing: 0 = exterior, cells 1, 2, …, every voxel
/// labelled. See the module documentation for the method. Fails on invalid parameters, an image
/// with a non-finite value, seeds outside the image, or when no cell is found.
pub fn segment<T>(image: &Image3<T>, spec: &SegmentSpec) -> Result<LabelImage, SynthError>
where
    T: Copy + Into<f64> + Sync,
{
    segment_profiled(image, spec, &mut |_| {})
}

/// [`segment`] calling `step_done(name)` as each step ends, in the order run (`convert`,
/// `smooth`, `threshold`, `pad`, `exterior flood`, `distance transform`, `seed order`,
/// `seed basins`, `seed labels`, `watershed`, `crop`): for profiling — the caller reads its own clocks;
/// the labels are those of [`segment`].
pub fn segment_profiled<T>(
    image: &Image3<T>,
    spec: &SegmentSpec,
    step_done: &mut dyn FnMut(&'static str),
) -> Result<LabelImage, SynthError>
where
    T: Copy + Into<f64> + Sync,
{
    let lap = step_done;
    let shape = image.shape;
    if shape.contains(&0) {
        return Err(SynthError::EmptyImage { shape });
    }
    let expected = shape.iter().map(|&n| n as u128).product::<u128>();
    if expected != image.data.len() as u128 {
        return Err(SynthError::ShapeMismatch { len: image.data.len(), shape, expected });
    }
    check_spacing(image.spacing)?;
    super::check_memory("segmentation buffers", shape.map(|n| n as u128), SEGMENT_BYTES_PER_VOXEL, spec.memory_limit)?;
    // Voxel indices of the padded volume are stored as u32.
    let padded = shape.iter().map(|&n| n as u128 + 2).product::<u128>();
    if padded > u32::MAX as u128 {
        return Err(SynthError::TooLarge {
            what: "segmentation (at most 2³² voxels, padding included)",
            shape: shape.map(|n| n as u128),
            bytes: padded * SEGMENT_BYTES_PER_VOXEL as u128,
            gib: (padded * SEGMENT_BYTES_PER_VOXEL as u128) as f64 / (1u64 << 30) as f64,
            limit: spec.memory_limit,
        });
    }
    if !(spec.smoothing.is_finite() && spec.smoothing >= 0.0) {
        return Err(SynthError::InvalidParameter {
            name: "smoothing",
            value: spec.smoothing,
            accepted: "the smoothing must be a finite number ≥ 0 (voxels; 0 = none)",
        });
    }
    super::optics::check_width("the smoothing", [spec.smoothing; 3], shape, "--smoothing is in voxels")?;
    let max_spacing = image.spacing.iter().cloned().fold(0.0, f64::max);
    let (min_dynamic, min_radius) = match &spec.seeds {
        SeedRule::DistanceMaxima { min_dynamic, min_radius } => {
            let h = min_dynamic.unwrap_or(2.0 * max_spacing);
            let r = min_radius.unwrap_or(2.0 * max_spacing);
            for (name, value) in [("min_dynamic", h), ("min_radius", r)] {
                if !(value.is_finite() && value >= 0.0) {
                    return Err(SynthError::InvalidParameter {
                        name,
                        value,
                        accepted: "seed lengths must be finite numbers ≥ 0 (physical units)",
                    });
                }
            }
            (h, r)
        }
        SeedRule::Points(points) => {
            check_points(points, shape, image.spacing)?;
            (0.0, 0.0)
        }
    };

    let mut value: Vec<f32> = image.data.par_iter().map(|&v| v.into() as f32).collect();
    if let Some(index) = value.iter().position(|v| !v.is_finite()) {
        return Err(SynthError::NonFiniteIntensity { index });
    }
    lap("convert");
    if spec.smoothing > 0.0 {
        smooth(&mut value, shape, spec.smoothing);
    }
    lap("smooth");
    let (lo, hi) = min_max(&value);
    let t = threshold_within(&value, &spec.threshold, lo, hi)?;
    lap("threshold");
    // Work on a copy padded by one voxel of sentinels on every side: neighbours are then plain
    // index offsets without bounds checks, and the sentinels are never labelled or flooded.
    let grid = Padded::new(shape);
    let membrane: Vec<bool> = grid.pad_map(&value, true, |v| v as f64 > t);
    let value = grid.pad_map(&value, 0.0, |v| v);
    let mut labels = grid.filled(UNSET, BORDER);
    lap("pad");
    flood_exterior(&grid, &membrane, &mut labels);
    lap("exterior flood");
    match &spec.seeds {
        SeedRule::DistanceMaxima { .. } => {
            let seeds = distance_seeds(&grid, &membrane, &mut labels, image.spacing, min_dynamic, min_radius, lap);
            if seeds == 0 {
                return Err(SynthError::NoCells { threshold: t, min_radius });
            }
        }
        SeedRule::Points(points) => {
            for &(label, p) in points {
                let [i, j, k] = nearest_voxel(p, shape, image.spacing);
                labels[grid.index(i, j, k)] = label;
            }
        }
    }
    lap("seed labels");
    watershed(&grid, &value, lo, hi, &mut labels);
    lap("watershed");
    let labels: Vec<Label> = grid.crop(&labels).into_iter().map(|l| if l == UNSET { 0 } else { l }).collect();
    lap("crop");
    let dims = if shape[0] == 1 { 2 } else { 3 };
    Ok(LabelImage { labels: crate::image::LabelData::new(labels), shape, spacing: image.spacing, dims })
}

/// Sentinel label of the padding voxels.
const BORDER: Label = Label::MAX - 1;

/// A volume padded by one voxel on every side (see [`segment`]).
struct Padded {
    /// The original shape.
    inner: [usize; 3],
    /// Padded strides: x, y, z.
    nx: usize,
    plane: usize,
    len: usize,
}

impl Padded {
    fn new(inner: [usize; 3]) -> Self {
        let [nz, ny, nx] = inner.map(|n| n + 2);
        Self { inner, nx, plane: ny * nx, len: nz * ny * nx }
    }
    fn shape(&self) -> [usize; 3] {
        self.inner.map(|n| n + 2)
    }
    /// Padded index of original voxel `(i, j, k)`.
    #[inline]
    fn index(&self, i: usize, j: usize, k: usize) -> usize {
        (i + 1) * self.plane + (j + 1) * self.nx + k + 1
    }
    /// The six face neighbours of a non-padding voxel (always in range).
    #[inline]
    fn neighbours(&self, v: usize) -> [usize; 6] {
        [v - self.plane, v - self.nx, v - 1, v + 1, v + self.nx, v + self.plane]
    }
    /// The padded volume of `f(data[v])`, `fill` on the padding.
    fn pad_map<S: Copy + Sync, T: Copy + Send + Sync>(&self, data: &[S], fill: T, f: impl Fn(S) -> T + Sync) -> Vec<T> {
        let [nz, ny, nx] = self.inner;
        let mut out = vec![fill; self.len];
        out.par_chunks_mut(self.plane).enumerate().for_each(|(pi, slice)| {
            if pi == 0 || pi > nz {
                return;
            }
            let i = pi - 1;
            for j in 0..ny {
                let src = &data[(i * ny + j) * nx..(i * ny + j + 1) * nx];
                let at = (j + 1) * self.nx + 1;
                for (o, &v) in slice[at..at + nx].iter_mut().zip(src) {
                    *o = f(v);
                }
            }
        });
        out
    }
    /// The padded volume holding `inner` at every original voxel and `border` on the padding.
    fn filled<T: Copy + Send + Sync>(&self, inner: T, border: T) -> Vec<T> {
        let [nz, ny, nx] = self.inner;
        let mut out = vec![border; self.len];
        out.par_chunks_mut(self.plane).enumerate().for_each(|(pi, slice)| {
            if pi == 0 || pi > nz {
                return;
            }
            for j in 0..ny {
                let at = (j + 1) * self.nx + 1;
                slice[at..at + nx].fill(inner);
            }
        });
        out
    }
    fn crop<T: Copy + Send + Sync + Default>(&self, data: &[T]) -> Vec<T> {
        let [nz, ny, nx] = self.inner;
        let mut out = vec![T::default(); nz * ny * nx];
        out.par_chunks_mut(ny * nx).enumerate().for_each(|(i, slice)| {
            for j in 0..ny {
                let at = self.index(i, j, 0);
                slice[j * nx..(j + 1) * nx].copy_from_slice(&data[at..at + nx]);
            }
        });
        out
    }
}

fn min_max(value: &[f32]) -> (f64, f64) {
    let (lo, hi) = value
        .par_iter()
        .fold(|| (f32::INFINITY, f32::NEG_INFINITY), |(a, b), &v| (a.min(v), b.max(v)))
        .reduce(|| (f32::INFINITY, f32::NEG_INFINITY), |(a, b), (c, d)| (a.min(c), b.max(d)));
    (lo as f64, hi as f64)
}

/// Gaussian pre-smoothing of σ = `sigma` voxels along each axis of length > 1: a direct
/// separable convolution with the truncated normalised kernel of
/// [`super::optics::gaussian_kernel`] (short kernels make this cheaper than the FFT), edge
/// values replicated beyond the border (a real image does not fade to 0 at its edges).
/// Single precision; x and y are convolved slice by slice, z plane by plane — each output is
/// the sum over the taps in kernel order, whatever the thread count.
fn smooth(value: &mut Vec<f32>, shape: [usize; 3], sigma: f64) {
    let kernel: Vec<f32> = gaussian_kernel(sigma).iter().map(|&w| w as f32).collect();
    let [nz, ny, nx] = shape;
    let plane = ny * nx;
    let mut xy = vec![0f32; value.len()];
    xy.par_chunks_mut(plane).zip(value.par_chunks(plane)).for_each_init(
        || vec![0f32; plane],
        |rows, (out, src)| {
            for j in 0..ny {
                convolve_row(&src[j * nx..(j + 1) * nx], &mut rows[j * nx..(j + 1) * nx], &kernel);
            }
            convolve_planes(rows, out, nx, &kernel);
        },
    );
    if nz == 1 {
        *value = xy;
        return;
    }
    value.par_chunks_mut(plane).enumerate().for_each(|(i, out)| {
        let radius = kernel.len() / 2;
        out.fill(0.0);
        for (m, &w) in kernel.iter().enumerate() {
            let src = (i + m).saturating_sub(radius).min(nz - 1);
            axpy(out, w, &xy[src * plane..(src + 1) * plane]);
        }
    });
}

/// `out[q] = Σ_m w_m src[clamp(q + m − R)]`: one row, edges replicated (a copy when the row
/// has one sample).
fn convolve_row(src: &[f32], out: &mut [f32], kernel: &[f32]) {
    let n = src.len();
    let radius = kernel.len() / 2;
    if n == 1 {
        out[0] = src[0];
        return;
    }
    out.fill(0.0);
    if n > 2 * radius {
        // Interior outputs radius..n−radius, tap by tap (vectorised).
        for (m, &w) in kernel.iter().enumerate() {
            axpy(&mut out[radius..n - radius], w, &src[m..m + n - 2 * radius]);
        }
    }
    for q in (0..n).filter(|&q| q < radius || q + radius >= n) {
        let mut sum = 0.0;
        for (m, &w) in kernel.iter().enumerate() {
            sum += w * src[(q + m).saturating_sub(radius).min(n - 1)];
        }
        out[q] = sum;
    }
}

/// The y pass of [`smooth`] on one slice: rows (length `nx`) of `src` convolved across rows into
/// `out`, edges replicated (a copy when the slice has one row).
fn convolve_planes(src: &[f32], out: &mut [f32], nx: usize, kernel: &[f32]) {
    let ny = src.len() / nx;
    if ny == 1 {
        out.copy_from_slice(src);
        return;
    }
    let radius = kernel.len() / 2;
    for j in 0..ny {
        let row = &mut out[j * nx..(j + 1) * nx];
        row.fill(0.0);
        for (m, &w) in kernel.iter().enumerate() {
            let s = (j + m).saturating_sub(radius).min(ny - 1);
            axpy(row, w, &src[s * nx..(s + 1) * nx]);
        }
    }
}

#[inline]
fn axpy(out: &mut [f32], w: f32, src: &[f32]) {
    for (o, &v) in out.iter_mut().zip(src) {
        *o += w * v;
    }
}

fn check_points(points: &[(Label, [f64; 3])], shape: [usize; 3], spacing: [f64; 3]) -> Result<(), SynthError> {
    let extent =
        [(shape[2] - 1) as f64 * spacing[2], (shape[1] - 1) as f64 * spacing[1], (shape[0] - 1) as f64 * spacing[0]];
    let mut seen = std::collections::HashSet::new();
    for (index, &(label, p)) in points.iter().enumerate() {
        if label == 0 || label >= BORDER || !seen.insert(label) {
            return Err(SynthError::InvalidSeedLabel { index, label });
        }
        // Half a voxel beyond the outer centres still rounds to a voxel inside.
        let inside = (0..3).all(|a| {
            let s = spacing[2 - a];
            p[a].is_finite() && p[a] >= -0.5 * s && p[a] < extent[a] + 0.5 * s
        });
        if !inside {
            return Err(SynthError::SeedOutsideImage { index, position: p, extent });
        }
    }
    if points.is_empty() {
        return Err(SynthError::InvalidParameter {
            name: "seed points",
            value: 0.0,
            accepted: "at least one seed point (label, position) is required",
        });
    }
    Ok(())
}

fn nearest_voxel(p: [f64; 3], shape: [usize; 3], spacing: [f64; 3]) -> [usize; 3] {
    // Axis a of (z, y, x) is coordinate 2 − a of (x, y, z); clamped (check_points keeps the
    // point within half a voxel of the image).
    [0, 1, 2].map(|a| ((p[2 - a] / spacing[a]).round().max(0.0) as usize).min(shape[a] - 1))
}

/// The threshold `t` of `rule` on `value` (membrane: `v > t`).
pub fn threshold(value: &[f32], rule: &Threshold) -> Result<f64, SynthError> {
    let (lo, hi) = min_max(value);
    threshold_within(value, rule, lo, hi)
}

/// [`threshold`] given the image's minimum `lo` and maximum `hi`.
fn threshold_within(value: &[f32], rule: &Threshold, lo: f64, hi: f64) -> Result<f64, SynthError> {
    match *rule {
        Threshold::Absolute(t) if t.is_finite() => Ok(t),
        Threshold::Absolute(t) => Err(SynthError::InvalidParameter {
            name: "threshold",
            value: t,
            accepted: "an absolute threshold must be a finite number",
        }),
        Threshold::FractionOfMax(f) if f > 0.0 && f < 1.0 => Ok(lo + f * (hi - lo)),
        Threshold::FractionOfMax(f) => Err(SynthError::InvalidParameter {
            name: "threshold fraction",
            value: f,
            accepted: "the fraction must lie strictly between 0 and 1",
        }),
        Threshold::Otsu => Ok(otsu(value, lo, hi)),
    }
}

/// Otsu's threshold over [`OTSU_BINS`] bins on `[lo, hi]`: the upper edge of the bin `k` that
/// maximises `ω₀(k) ω₁(k) (μ₀(k) − μ₁(k))²` (first maximum on ties). A constant image gives `hi`.
pub fn otsu(value: &[f32], lo: f64, hi: f64) -> f64 {
    if !(hi > lo) {
        return hi;
    }
    let width = (hi - lo) / OTSU_BINS as f64;
    let per_bin = 1.0 / width;
    let bin = |v: f32| (((v as f64 - lo) * per_bin) as usize).min(OTSU_BINS - 1);
    let hist = value
        .par_chunks(1 << 16)
        .map(|chunk| {
            let mut h = vec![0u64; OTSU_BINS];
            for &v in chunk {
                h[bin(v)] += 1;
            }
            h
        })
        .reduce(
            || vec![0u64; OTSU_BINS],
            |mut a, b| {
                for (x, y) in a.iter_mut().zip(b) {
                    *x += y;
                }
                a
            },
        );
    let total: u64 = hist.iter().sum();
    let centre = |k: usize| lo + (k as f64 + 0.5) * width;
    let sum_all: f64 = hist.iter().enumerate().map(|(k, &h)| h as f64 * centre(k)).sum();
    let (mut w0, mut sum0) = (0u64, 0.0f64);
    let (mut best, mut best_k) = (-1.0f64, 0usize);
    for k in 0..OTSU_BINS - 1 {
        w0 += hist[k];
        sum0 += hist[k] as f64 * centre(k);
        let w1 = total - w0;
        if w0 == 0 || w1 == 0 {
            continue;
        }
        let m0 = sum0 / w0 as f64;
        let m1 = (sum_all - sum0) / w1 as f64;
        let between = w0 as f64 * w1 as f64 * (m0 - m1) * (m0 - m1);
        if between > best {
            best = between;
            best_k = k;
        }
    }
    lo + (best_k + 1) as f64 * width
}

/// Labels 0 every non-membrane voxel connected (6-neighbourhood) to the image border, by span
/// filling: runs along x are filled whole, and one seed per run is pushed for the touching runs
/// of the four neighbouring rows (sequential memory access; the result is a connected component,
/// independent of the visiting order). The padding is membrane, so runs stop at the border.
fn flood_exterior(grid: &Padded, membrane: &[bool], labels: &mut [Label]) {
    let [nz, ny, nx] = grid.inner;
    let open = |v: usize, labels: &[Label]| !membrane[v] && labels[v] == UNSET;
    let mut stack: Vec<usize> = Vec::new();
    for i in 0..nz {
        for j in 0..ny {
            if i == 0 || j == 0 || i + 1 == nz || j + 1 == ny {
                stack.extend((0..nx).map(|k| grid.index(i, j, k)));
            } else {
                stack.push(grid.index(i, j, 0));
                stack.push(grid.index(i, j, nx - 1));
            }
        }
    }
    while let Some(s) = stack.pop() {
        if !open(s, labels) {
            continue;
        }
        let (mut a, mut b) = (s, s);
        while open(a - 1, labels) {
            a -= 1;
        }
        while open(b + 1, labels) {
            b += 1;
        }
        labels[a..=b].fill(0);
        for offset in [grid.nx, grid.plane] {
            for w0 in [a - offset, a + offset] {
                for w in w0..=w0 + (b - a) {
                    // One seed per run: its first voxel inside [a, b]'s shadow.
                    if open(w, labels) && (w == w0 || !open(w - 1, labels)) {
                        stack.push(w);
                    }
                }
            }
        }
    }
}

/// Seeds from the distance transform of the interior mask (non-membrane, not yet labelled):
/// writes labels 1, 2, … into `labels` for the voxels of every surviving basin and returns how
/// many there are. See the module documentation. The flooding order sorts voxels by their
/// distance quantised to 1/16 of the smallest spacing (a counting sort; index order within a
/// level), while peaks and the dynamics test use the exact distances.
fn distance_seeds(
    grid: &Padded,
    membrane: &[bool],
    labels: &mut [Label],
    spacing: [f64; 3],
    min_dynamic: f64,
    min_radius: f64,
    lap: &mut dyn FnMut(&'static str),
) -> usize {
    let interior = |v: usize| !membrane[v] && labels[v] == UNSET;
    let nx = grid.shape()[2];
    let dist = distance_transform_of_rows(grid.shape(), spacing, 3, |row, sites| {
        sites.iter_mut().enumerate().for_each(|(k, site)| *site = !interior(row * nx + k));
    });
    lap("distance transform");

    let quantum = spacing.iter().cloned().fold(f64::INFINITY, f64::min) / 16.0;
    let level_of = |d: f32| (d as f64 / quantum) as usize;
    let top = dist.par_iter().map(|&d| if d.is_finite() { level_of(d) } else { 0 }).max().unwrap_or(0);
    let counted = |d: f32| d > 0.0 && d.is_finite();
    // Counting sort by decreasing level, stable in index order: each chunk sorts its own voxels
    // (in parallel), then the chunks' runs of each level are concatenated in chunk order.
    let chunk = grid.len.div_ceil(256).max(1 << 16);
    // Each entry carries its distance, so the flood reads it in sequence (no cache miss).
    let runs: Vec<(Vec<usize>, Vec<(u32, f32)>)> = dist
        .par_chunks(chunk)
        .enumerate()
        .map(|(c, block)| {
            let mut start = vec![0usize; top + 2];
            for &d in block {
                if counted(d) {
                    start[top - level_of(d) + 1] += 1;
                }
            }
            for l in 0..=top {
                start[l + 1] += start[l];
            }
            let mut sorted = vec![(0u32, 0f32); start[top + 1]];
            let mut slot = start.clone();
            for (m, &d) in block.iter().enumerate() {
                if counted(d) {
                    let s = &mut slot[top - level_of(d)];
                    sorted[*s] = ((c * chunk + m) as u32, d);
                    *s += 1;
                }
            }
            (start, sorted)
        })
        .collect();
    drop(dist);
    let mut order: Vec<(u32, f32)> = Vec::with_capacity(runs.iter().map(|r| r.1.len()).sum());
    for l in 0..=top {
        for (start, sorted) in &runs {
            order.extend_from_slice(&sorted[start[l]..start[l + 1]]);
        }
    }
    drop(runs);
    lap("seed order");

    const NONE: u32 = u32::MAX;
    let mut basin = vec![NONE; grid.len];
    let mut basins = UnionFind::default();
    let mut peak: Vec<f32> = Vec::new();
    let mut roots: Vec<u32> = Vec::with_capacity(6);
    for &(v, level) in &order {
        let v = v as usize;
        roots.clear();
        for w in grid.neighbours(v) {
            if basin[w] != NONE {
                let r = basins.find(basin[w]);
                if !roots.contains(&r) {
                    roots.push(r);
                }
            }
        }
        let Some(&first) = roots.first() else {
            basin[v] = basins.push();
            peak.push(level);
            continue;
        };
        // The basin with the highest peak (lowest id on ties) absorbs the insignificant others.
        let mut best = first;
        for &r in &roots[1..] {
            if peak[r as usize] > peak[best as usize] || (peak[r as usize] == peak[best as usize] && r < best) {
                best = r;
            }
        }
        for &r in &roots {
            if r != best && ((peak[r as usize] - level) as f64) < min_dynamic {
                basins.attach(r, best);
            }
        }
        // Quantised order may visit a slightly higher voxel after its basin started.
        peak[best as usize] = peak[best as usize].max(level);
        basin[v] = best;
    }
    lap("seed basins");
    // Number the surviving basins in raster order of their first voxel.
    let mut number = vec![0 as Label; basins.len()];
    let mut count: Label = 0;
    for v in 0..grid.len {
        if basin[v] == NONE {
            continue;
        }
        let r = basins.find(basin[v]) as usize;
        if (peak[r] as f64) < min_radius {
            continue;
        }
        if number[r] == 0 {
            count += 1;
            number[r] = count;
        }
        labels[v] = number[r];
    }
    count as usize
}

/// Intensity levels of the watershed's bucket queue.
pub const WATERSHED_LEVELS: usize = 1 << 16;

/// Priority flood (see the module documentation, step 5) with a bucket queue of
/// [`WATERSHED_LEVELS`] intensity levels over `[lo, hi]`: every voxel left [`UNSET`] takes the
/// label of the labelled neighbour that reaches it first, in increasing level, first in first
/// out within a level (a voxel reached from a higher level joins that level's queue).
fn watershed(grid: &Padded, value: &[f32], lo: f64, hi: f64, labels: &mut [Label]) {
    let scale = if hi > lo { (WATERSHED_LEVELS - 1) as f64 / (hi - lo) } else { 0.0 };
    let level = |v: f32| (((v as f64 - lo) * scale).max(0.0) as usize).min(WATERSHED_LEVELS - 1);
    // Levels of every voxel, computed in parallel before the sequential flood.
    let levels: Vec<u16> = value.par_iter().map(|&v| level(v) as u16).collect();
    let mut buckets: Vec<Vec<usize>> = vec![Vec::new(); WATERSHED_LEVELS];
    // The initial front — labelled voxels next to an unlabelled one — found in parallel by
    // chunks and queued in index order.
    const CHUNK: usize = 1 << 16;
    // A byte mask of the unlabelled voxels makes the neighbour test six byte loads (vectorised).
    let unset: Vec<u8> = labels.par_iter().map(|&l| (l == UNSET) as u8).collect();
    let (sx, sy, sz) = (1, grid.nx, grid.plane);
    let front: Vec<Vec<usize>> = (0..grid.len.div_ceil(CHUNK))
        .into_par_iter()
        .map(|c| {
            let labels: &[Label] = labels;
            // Padding voxels (the first and last plane included) are never in the front.
            let a = (c * CHUNK).max(sz);
            let b = grid.len.min((c + 1) * CHUNK).min(grid.len - sz);
            let mut out = Vec::new();
            if a >= b {
                return out;
            }
            let near: Vec<u8> = (a..b)
                .map(|v| unset[v - sx] | unset[v + sx] | unset[v - sy] | unset[v + sy] | unset[v - sz] | unset[v + sz])
                .collect();
            for (m, &n) in near.iter().enumerate() {
                let v = a + m;
                if n != 0 && labels[v] != UNSET && labels[v] != BORDER {
                    out.push(v);
                }
            }
            out
        })
        .collect();
    for v in front.into_iter().flatten() {
        buckets[levels[v] as usize].push(v);
    }
    for current in 0..WATERSHED_LEVELS {
        let mut head = 0;
        while head < buckets[current].len() {
            let v = buckets[current][head];
            head += 1;
            let label = labels[v];
            for w in grid.neighbours(v) {
                if labels[w] == UNSET {
                    labels[w] = label;
                    buckets[(levels[w] as usize).max(current)].push(w);
                }
            }
        }
        buckets[current] = Vec::new();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Otsu on a two-level histogram puts the threshold between the levels.
    #[test]
    fn otsu_separates_two_levels() {
        let mut v = vec![10.0f32; 9000];
        v.extend(std::iter::repeat_n(50.0f32, 1000));
        let t = otsu(&v, 10.0, 50.0);
        assert!(t > 10.0 && t < 50.0, "t = {t}");
    }
}
