//! Synthetic microscopy from multimaterial meshes and segmentation back to label images
//! (SN §C.2, in silico validation): a mesh is rasterised on a voxel grid ([`rasterise`]: the
//! exact label image and a membrane signal image), blurred by a Gaussian point-spread function in
//! Fourier space and degraded by shot and read noise ([`optics`]), then segmented by threshold and
//! seeded watershed back to a label image ([`segment`]). The road is the same as for real data,
//! so the mesher and the inference see realistic segmentation errors.
//!
//! Frames. A [`Grid`] is fitted around a mesh: voxel `(i, j, k)` (z, y, x) has its centre at the
//! mesh's physical point `origin + (k·sx, j·sy, i·sz)`. The images produced follow the
//! [`LabelImage`](crate::image::LabelImage) convention, whose voxel `(i, j, k)` sits at
//! `(k·sx, j·sy, i·sz)`: a mesh built from them is the input mesh translated by `−origin`.
//! `origin` is a multiple of the spacing on each axis, so voxel centres of grids fitted to
//! different meshes with the same spacing lie on one common lattice.
//!
//! CLI mapping (for `src/main.rs`; every default is the library default):
//!
//! `mechatlas synth FOAM.vtp -o IMAGE.tif --labels LABELS.tif [options]`
//! | flag | field | default | meaning |
//! |---|---|---|---|
//! | `--spacing Z,Y,X` | [`GridSpec::spacing`] | `1,1,1` | voxel size, physical units of the mesh |
//! | `--margin M` | [`GridSpec::margin`] | `10` | empty space around the mesh's bounding box |
//! | `--membrane-thickness T` | [`MembraneSpec::thickness`] | 1.5 × largest spacing | FWHM of the membrane cross-section |
//! | `--psf-sigma Z,Y,X` | [`OpticsSpec::psf_sigma`] | `2,1,1` | Gaussian PSF σ per axis, physical units (> 0) |
//! | `--photons N` | [`OpticsSpec::photons`] | `200` | expected photons at the brightest voxel |
//! | `--background B` | [`OpticsSpec::background`] | `5` | expected background photons per voxel |
//! | `--read-noise S` | [`OpticsSpec::read_noise`] | `2` | σ of the Gaussian read noise, camera units |
//! | `--offset O` | [`OpticsSpec::offset`] | `100` | camera baseline |
//! | `--seed S` | [`OpticsSpec::seed`] | `0` | noise seed (same seed ⇒ same image) |
//!
//! It runs `Grid::fit` → [`rasterise_labels`] (written to `--labels` by [`write_label_image`]) →
//! [`membrane_image`] → [`apply_optics`] → [`to_u16`] → [`write_u16_stack`] (`-o`). The label
//! image and the stack share the grid; print `grid.origin` (the mesh point of voxel (0, 0, 0)),
//! which maps meshes of these images back onto the input mesh.
//!
//! `mechatlas segment IMAGE.tif -o LABELS.tif [options]`
//! | flag | field | default | meaning |
//! |---|---|---|---|
//! | `--spacing Z,Y,X` | override of the file's spacing | from metadata | see [`read_membrane_stack`] |
//! | `--smoothing S` | [`SegmentSpec::smoothing`] | `1` | pre-smoothing σ in voxels (0 = none) |
//! | `--threshold otsu\|F\|=T` | [`SegmentSpec::threshold`] | Otsu | [`Threshold::Otsu`], fraction `F` of the range, or absolute `T` |
//! | `--min-dynamic H` | [`SeedRule::DistanceMaxima`] | 2 × largest spacing | basins of the distance transform shallower than `H` merge |
//! | `--min-seed-radius R` | [`SeedRule::DistanceMaxima`] | 2 × largest spacing | basins whose peak distance is below `R` seed nothing |
//!
//! It runs [`read_membrane_stack`] → [`segment`] → [`write_label_image`].
//!
//! Typical use (what `mechatlas synth` / `mechatlas segment` run):
//! ```no_run
//! # use mechatlas::synth::*;
//! # fn f(mesh: &mechatlas::mesh::MultiMaterialMesh) -> Result<(), SynthError> {
//! let grid = Grid::fit(mesh, &GridSpec::default())?;
//! let truth = rasterise_labels(mesh, &grid)?;
//! let mut image = membrane_image(mesh, &grid, &MembraneSpec::for_spacing(grid.spacing))?;
//! apply_optics(&mut image, &OpticsSpec::default())?;
//! let stack = to_u16(&image); // 16-bit camera counts, spacing kept
//! let labels = segment(&stack, &SegmentSpec::default())?;
//! write_u16_stack(std::path::Path::new("image.tif"), &stack)?;
//! write_label_image(std::path::Path::new("labels.tif"), &truth)?;
//! # Ok(()) }
//! ```

pub mod io;
pub mod lines;
pub mod optics;
pub mod rasterise;
pub mod rng;
pub mod segment;

use crate::mesh::MultiMaterialMesh;

pub use io::{MembraneFile, read_membrane_file, read_membrane_stack, write_label_image, write_label_image_with_unit, write_u16_stack, write_u16_stack_with_unit};
pub use optics::{OpticsSpec, add_noise, apply_optics, gaussian_blur, to_u16};
pub use rasterise::{MembraneSpec, RasterReport, membrane_image, rasterise_labels, rasterise_labels_with_report};
pub use segment::{SeedRule, SegmentSpec, Threshold, segment, segment_profiled};

/// Default memory ceiling of one stage: 8 GiB. A grid whose buffers would need more is refused
/// before anything is allocated.
pub const DEFAULT_MEMORY_LIMIT: u64 = 8 << 30;

/// Everything that can go wrong in this module. Each variant names the problem and what would be
/// accepted.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum SynthError {
    /// [`rasterise_labels`] or [`membrane_image`] was given a mesh that fails
    /// [`MultiMaterialMesh::validate`] (a cell not closed or not oriented outward).
    #[error(
        "the mesh is not a closed, consistently oriented multimaterial surface ({count} problem(s), first: {first}); rasterisation needs every cell closed and oriented outward (see MultiMaterialMesh::validate)"
    )]
    InvalidMesh {
        /// Number of validation errors.
        count: usize,
        /// The first validation error, as text.
        first: String,
    },
    /// The mesh has no triangle, so there is no bounding box to fit a grid to and nothing to
    /// rasterise.
    #[error("the mesh has no triangles; at least one closed cell is required")]
    EmptyMesh,
    /// A voxel spacing is zero, negative, NaN or infinite.
    #[error("voxel spacing {spacing:?} (z, y, x) is invalid; every spacing must be a finite number > 0")]
    InvalidSpacing {
        /// The spacing `(sz, sy, sx)` given.
        spacing: [f64; 3],
    },
    /// A point-spread-function σ of [`OpticsSpec::psf_sigma`] is not finite and > 0.
    #[error("PSF sigma {sigma:?} (z, y, x) is invalid; every sigma must be a finite number > 0 (physical units)")]
    InvalidPsfSigma {
        /// The σ `(z, y, x)` given, physical units.
        sigma: [f64; 3],
    },
    /// A Gaussian (the PSF, or segment's smoothing) is wider than the image along an axis: it
    /// would blur the image to a constant, and its kernel grows with σ without bound.
    #[error(
        "{what} σ = {sigma_voxels} voxels along {axis} is wider than the image ({length} voxels along {axis}): it would blur the image to a constant and its kernel would take unbounded memory; give at most {length} voxels ({accepted})"
    )]
    WiderThanImage {
        /// What the Gaussian is, e.g. `"the PSF"`.
        what: &'static str,
        /// The axis, `z`, `y` or `x`.
        axis: &'static str,
        /// σ in voxels along that axis.
        sigma_voxels: f64,
        /// The image's length along that axis, voxels.
        length: usize,
        /// How σ is given, e.g. "--psf-sigma is in mesh units".
        accepted: &'static str,
    },
    /// A scalar option is out of its range (a negative margin, photon count or noise level, a
    /// threshold fraction outside (0, 1), ...).
    #[error("{name} = {value} is invalid; {accepted}")]
    InvalidParameter {
        /// The option's field name, e.g. `"margin"`.
        name: &'static str,
        /// The value given (NaN when the problem is not one value).
        value: f64,
        /// What would be accepted, as a sentence.
        accepted: &'static str,
    },
    /// A stage's buffers would exceed the memory limit (or the segmentation's 2³² voxel index
    /// range); refused before anything is allocated.
    #[error(
        "the {what} of shape {shape:?} (z, y, x) would need {bytes} bytes ({gib:.2} GiB), more than the limit of {limit} bytes; use a coarser spacing, a smaller margin, or raise memory_limit"
    )]
    TooLarge {
        /// The buffer or stage refused, e.g. `"label image"`.
        what: &'static str,
        /// Its shape `(nz, ny, nx)`, in `u128` so that absurd grids do not overflow.
        shape: [u128; 3],
        /// Bytes it would need.
        bytes: u128,
        /// The same in GiB (2³⁰ bytes), for the message.
        gib: f64,
        /// The memory limit in bytes ([`GridSpec::memory_limit`] or [`SegmentSpec::memory_limit`]).
        limit: u64,
    },
    /// [`Image3::new`] (or a stage given an image) found a data length other than `nz·ny·nx`.
    #[error("image data hold {len} values but shape {shape:?} needs {expected}")]
    ShapeMismatch {
        /// Number of values given.
        len: usize,
        /// The shape `(nz, ny, nx)` given.
        shape: [usize; 3],
        /// `nz·ny·nx`, in `u128` so that the product cannot overflow.
        expected: u128,
    },
    /// An image shape has a zero-length axis.
    #[error("the image is empty (shape {shape:?}); at least one voxel along every axis is required")]
    EmptyImage {
        /// The shape `(nz, ny, nx)` given.
        shape: [usize; 3],
    },
    /// The image to segment holds a NaN or infinite intensity.
    #[error("the image holds a non-finite value at voxel {index}; intensities must be finite numbers")]
    NonFiniteIntensity {
        /// Linear C-order index of the first such voxel.
        index: usize,
    },
    /// A seed point of [`SeedRule::Points`] lies outside the image (more than half a voxel beyond
    /// the outermost voxel centres).
    #[error(
        "seed {index} at {position:?} lies outside the image (physical extent {extent:?}, x, y, z); seed points must lie inside the image"
    )]
    SeedOutsideImage {
        /// Position of the seed in the list.
        index: usize,
        /// The seed's physical position `(x, y, z)` in the image frame.
        position: [f64; 3],
        /// Physical `(x, y, z)` of the last voxel centre; centres span `0..=extent`.
        extent: [f64; 3],
    },
    /// A seed label of [`SeedRule::Points`] is 0, repeated, or one of the labels reserved for the
    /// border.
    #[error(
        "seed {index} has label {label}; seed labels must be distinct, ≥ 1 (0 is the exterior) and below 4294967294 (reserved)"
    )]
    InvalidSeedLabel {
        /// Position of the seed in the list.
        index: usize,
        /// The label given.
        label: u32,
    },
    /// An image file of [`io`] could not be read or written (the file error, as text, so that the
    /// enum stays `Clone`).
    #[error("image file: {message}")]
    Io {
        /// The underlying error, as text.
        message: String,
    },
    /// Segmentation found no interior region: the threshold leaves no basin whose
    /// distance-transform peak reaches the minimum seed radius.
    #[error(
        "no cell was found: the threshold {threshold} leaves no interior region with a distance-transform peak ≥ {min_radius} (min_seed_radius); lower min_seed_radius or choose another threshold"
    )]
    NoCells {
        /// The intensity threshold used, in the image's units.
        threshold: f64,
        /// The minimum seed radius used, physical units.
        min_radius: f64,
    },
}

/// A 3D image of values of type `T`, C-order over `shape = (nz, ny, nx)` (x fastest), voxel size
/// `spacing = (sz, sy, sx)`; voxel `(i, j, k)` has its centre at physical `(k·sx, j·sy, i·sz)`,
/// the [`LabelImage`](crate::image::LabelImage) convention.
#[derive(Debug, Clone, PartialEq)]
pub struct Image3<T> {
    /// Values, C-order over `shape` (x fastest); `data.len() == nz·ny·nx`.
    pub data: Vec<T>,
    /// `(nz, ny, nx)`, each ≥ 1.
    pub shape: [usize; 3],
    /// Voxel size `(sz, sy, sx)`, physical units, each finite and > 0.
    pub spacing: [f64; 3],
}

impl<T> Image3<T> {
    /// Checks that `data` fills `shape`, no axis is empty and the spacing is finite and > 0.
    pub fn new(data: Vec<T>, shape: [usize; 3], spacing: [f64; 3]) -> Result<Self, SynthError> {
        if shape.contains(&0) {
            return Err(SynthError::EmptyImage { shape });
        }
        let expected = shape.iter().map(|&n| n as u128).product::<u128>();
        if expected != data.len() as u128 {
            return Err(SynthError::ShapeMismatch { len: data.len(), shape, expected });
        }
        check_spacing(spacing)?;
        Ok(Self { data, shape, spacing })
    }
    /// Linear index of voxel `(i, j, k)` = `(z, y, x)`.
    #[inline]
    pub fn index(&self, i: usize, j: usize, k: usize) -> usize {
        (i * self.shape[1] + j) * self.shape[2] + k
    }
    /// Number of voxels (`nz·ny·nx`).
    pub fn len(&self) -> usize {
        self.data.len()
    }
    /// Whether the image has no voxel (never true for an image built by [`Image3::new`]).
    pub fn is_empty(&self) -> bool {
        self.data.is_empty()
    }
}

/// How to lay a voxel grid around a mesh.
#[derive(Debug, Clone, PartialEq)]
pub struct GridSpec {
    /// Voxel size `(sz, sy, sx)`, physical units, each finite and > 0 (anisotropic allowed).
    /// Default `(1, 1, 1)`.
    pub spacing: [f64; 3],
    /// Empty space kept around the mesh's bounding box on every side, physical units, ≥ 0.
    /// Default 10: enough for the default membrane and PSF (4σ_z = 8) to fade to background
    /// before the border, which the segmentation needs to find the exterior.
    pub margin: f64,
    /// Largest number of bytes one stage may allocate for its buffers (default
    /// [`DEFAULT_MEMORY_LIMIT`]). Carried into the [`Grid`].
    pub memory_limit: u64,
}

impl Default for GridSpec {
    fn default() -> Self {
        Self { spacing: [1.0; 3], margin: 10.0, memory_limit: DEFAULT_MEMORY_LIMIT }
    }
}

/// A voxel grid in the mesh's physical frame: voxel `(i, j, k)` has its centre at
/// `origin + (k·sx, j·sy, i·sz)` (`origin` in (x, y, z) order, `spacing` and `shape` in
/// (z, y, x) order).
#[derive(Debug, Clone, PartialEq)]
pub struct Grid {
    /// `(nz, ny, nx)` of the grid, each ≥ 1.
    pub shape: [usize; 3],
    /// Voxel size `(sz, sy, sx)`, physical units of the mesh (from [`GridSpec::spacing`]).
    pub spacing: [f64; 3],
    /// Physical (x, y, z) centre of voxel (0, 0, 0).
    pub origin: [f64; 3],
    /// Largest number of bytes one stage on this grid may allocate (from
    /// [`GridSpec::memory_limit`]).
    pub memory_limit: u64,
}

impl Grid {
    /// The grid covering the mesh's bounding box grown by `spec.margin` on every side, with
    /// `origin` rounded down to a multiple of the spacing (so every voxel centre is at an integer
    /// multiple of the spacing): `origin_x = ⌊(x_min − margin)/sx⌋·sx`,
    /// `nx = ⌊(x_max + margin − origin_x)/sx⌋ + 1`, and likewise in y and z.
    /// Fails on an empty mesh, an invalid spacing or margin, or a grid whose label image alone
    /// would exceed `spec.memory_limit` (reported with the size it would need).
    pub fn fit(mesh: &MultiMaterialMesh, spec: &GridSpec) -> Result<Self, SynthError> {
        check_spacing(spec.spacing)?;
        if !(spec.margin.is_finite() && spec.margin >= 0.0) {
            return Err(SynthError::InvalidParameter {
                name: "margin",
                value: spec.margin,
                accepted: "the margin must be a finite number ≥ 0 (physical units)",
            });
        }
        if mesh.num_triangles() == 0 {
            return Err(SynthError::EmptyMesh);
        }
        let mut lo = [f64::INFINITY; 3];
        let mut hi = [f64::NEG_INFINITY; 3];
        for tri in mesh.triangles() {
            for &v in tri {
                let p = mesh.vertices()[v as usize];
                for a in 0..3 {
                    lo[a] = lo[a].min(p[a]);
                    hi[a] = hi[a].max(p[a]);
                }
            }
        }
        let mut origin = [0.0; 3];
        let mut counts = [0u128; 3];
        for a in 0..3 {
            // Axis a of (x, y, z) is axis 2 − a of (z, y, x).
            let s = spec.spacing[2 - a];
            let first = ((lo[a] - spec.margin) / s).floor();
            let last = ((hi[a] + spec.margin) / s).floor();
            origin[a] = first * s;
            let n = last - first + 1.0;
            counts[a] = if n.is_finite() && n < 1e30 { n as u128 } else { u128::MAX / 8 };
        }
        let shape128 = [counts[2], counts[1], counts[0]];
        check_memory("label image", shape128, 4, spec.memory_limit)?;
        let shape = shape128.map(|n| n as usize);
        Ok(Self { shape, spacing: spec.spacing, origin, memory_limit: spec.memory_limit })
    }

    /// Physical (x, y, z) centre of voxel `(i, j, k)`.
    #[inline]
    pub fn centre(&self, i: usize, j: usize, k: usize) -> [f64; 3] {
        [
            self.origin[0] + k as f64 * self.spacing[2],
            self.origin[1] + j as f64 * self.spacing[1],
            self.origin[2] + i as f64 * self.spacing[0],
        ]
    }

    /// Number of voxels.
    pub fn voxels(&self) -> usize {
        self.shape.iter().product()
    }

    /// Refuses, before allocation, a stage whose buffers need `bytes_per_voxel` bytes per voxel
    /// beyond `memory_limit`.
    pub fn check_memory(&self, what: &'static str, bytes_per_voxel: u64) -> Result<(), SynthError> {
        check_memory(what, self.shape.map(|n| n as u128), bytes_per_voxel, self.memory_limit)
    }
}

/// Fails with [`SynthError::TooLarge`] when `shape` voxels of `bytes_per_voxel` bytes exceed `limit`.
pub(crate) fn check_memory(
    what: &'static str,
    shape: [u128; 3],
    bytes_per_voxel: u64,
    limit: u64,
) -> Result<(), SynthError> {
    let bytes = shape.iter().try_fold(bytes_per_voxel as u128, |acc, &n| acc.checked_mul(n)).unwrap_or(u128::MAX);
    // A usize must also be able to count the voxels.
    let voxels = shape.iter().try_fold(1u128, |acc, &n| acc.checked_mul(n)).unwrap_or(u128::MAX);
    if bytes > limit as u128 || voxels > usize::MAX as u128 / 8 {
        return Err(SynthError::TooLarge { what, shape, bytes, gib: bytes as f64 / (1u64 << 30) as f64, limit });
    }
    Ok(())
}

pub(crate) fn check_spacing(spacing: [f64; 3]) -> Result<(), SynthError> {
    if spacing.iter().all(|s| s.is_finite() && *s > 0.0) { Ok(()) } else { Err(SynthError::InvalidSpacing { spacing }) }
}
