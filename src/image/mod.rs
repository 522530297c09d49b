//! Label images: the input of both meshers. Reading (TIFF stacks, `.npy`), validation,
//! boundaries, the anisotropic Euclidean distance transform and control points live here.
//!
//! Axis convention: arrays are stored C-order with shape `(z, y, x)` (x fastest), as in a TIFF
//! stack or a NumPy array; spacing is given in the same `(z, y, x)` order. The voxel of index
//! `(i, j, k)` has its centre at physical `(x, y, z) = (k·sx, j·sy, i·sz)`. A 2D image has
//! `shape[0] == 1` and `dims == 2`.
//!
//! Submodules: [`npy`] and `tiff_io` (file formats), [`adjacency`] (voxel faces shared by each
//! pair of labels), [`boundary`] (which voxels lie on a label
//! boundary), [`edt`] (exact anisotropic Euclidean distance transform), [`control_points`]
//! (SN §A.3.2 sampling), [`pieces`] (the face-connected pieces of every label), [`phantoms`] (analytic test scenes with their truth).

pub mod adjacency;
pub mod boundary;
pub mod control_points;
pub mod edt;
pub mod labels;
pub mod npy;
pub mod phantoms;
pub mod pieces;
pub(crate) mod tiff_io;

use std::path::{Path, PathBuf};

use crate::core::{Label, Warning};

pub use boundary::boundaries;
pub use control_points::{
    ControlPointKind, ControlPoints, LabelMaximum, control_points, control_points_and_maxima, label_maxima,
};
pub use edt::distance_to_boundaries;
pub use labels::{LabelData, LabelRun};

/// Everything that can go wrong when reading or building a label image. Each variant names the
/// problem and what would be accepted.
#[derive(Debug, thiserror::Error)]
pub enum ImageError {
    /// A label file could not be opened or read.
    #[error("cannot read {path}: {source}")]
    Io {
        /// The file that could not be read.
        path: PathBuf,
        /// The operating system's error.
        source: std::io::Error,
    },
    /// A label file could not be created or written.
    #[error("cannot write {path}: {source}")]
    Write {
        /// The file that could not be written.
        path: PathBuf,
        /// The operating system's error.
        source: std::io::Error,
    },
    /// The TIFF decoder refused the file (corrupt, or a layout it does not read).
    #[error("{path} is not a readable TIFF ({message}); a multipage greyscale TIFF stack is accepted")]
    Tiff {
        /// The TIFF file being read.
        path: PathBuf,
        /// The decoder's description of the problem.
        message: String,
    },
    /// The `.npy` preamble or header is malformed or truncated (no magic string, an unknown
    /// format version, a missing key, a shape that is not a tuple of non-negative integers).
    #[error("{path} is not a valid .npy file ({message}); NumPy format versions 1–3 are accepted")]
    Npy {
        /// The `.npy` file being read.
        path: PathBuf,
        /// What is wrong with the header or layout.
        message: String,
    },
    /// The file ends before all the pixel data its header declares.
    #[error("{path} is truncated: {expected} bytes of pixel data expected, {found} present")]
    Truncated {
        /// The truncated file.
        path: PathBuf,
        /// Bytes of pixel data the header declares.
        expected: u64,
        /// Bytes of pixel data actually present.
        found: u64,
    },
    /// The path's extension is none of `.tif`, `.tiff`, `.npy`.
    #[error("{path}: unknown file extension; .tif, .tiff and .npy are accepted")]
    UnsupportedExtension {
        /// The path with the unknown extension.
        path: PathBuf,
    },
    /// The headers describe more voxels than [`max_voxels`] allows (checked before decoding).
    #[error(
        "{path}: the headers describe {voxels} voxels, more than the limit of {limit}; raise it with the environment variable MECHATLAS_MAX_VOXELS if the image is real and fits in memory"
    )]
    TooLarge {
        /// The label file being read.
        path: PathBuf,
        /// Voxels the headers describe.
        voxels: u64,
        /// The limit in force.
        limit: u64,
    },
    /// The voxels are within the limit but their memory could not be reserved.
    #[error("{path}: cannot allocate memory for {voxels} voxels")]
    OutOfMemory {
        /// The label file being read.
        path: PathBuf,
        /// Voxels the headers describe.
        voxels: u64,
    },
    /// The pixels are floating point (a probability map or raw intensities, not labels).
    #[error(
        "{path}: pixels are floating point ({found}); label images must hold integers (u8, u16, u32, or signed/64-bit integers with values in 0..=4294967295)"
    )]
    FloatPixels {
        /// The label file being read.
        path: PathBuf,
        /// The pixel type found, e.g. `f32`.
        found: String,
    },
    /// The pixels are not greyscale integers (RGB, complex, bit-packed, ...).
    #[error(
        "{path}: unsupported pixel type {found}; greyscale integers (u8, u16, u32, i8–i64 with values in 0..=4294967295) are accepted"
    )]
    UnsupportedPixelType {
        /// The label file being read.
        path: PathBuf,
        /// The pixel type or colour layout found.
        found: String,
    },
    /// The array is neither 2D nor 3D (a `.npy` of 1 or ≥ 4 axes).
    #[error(
        "{path}: the image has {dims} dimensions (shape {shape:?}); only 2D (y, x) and 3D (z, y, x) label images are accepted"
    )]
    WrongDimensionality {
        /// The label file being read.
        path: PathBuf,
        /// Number of axes found.
        dims: usize,
        /// The array's shape as stored, slowest axis first.
        shape: Vec<usize>,
    },
    /// The TIFF's OME or ImageJ metadata declares more than one channel or time point (a 4D or 5D
    /// hyperstack).
    #[error(
        "{path} declares {count} {what}: the stack is 4D or more; only 2D (y, x) and 3D (z, y, x) label images are accepted (save a single channel and time point; a 3D stack written by tifffile with imagej=True needs metadata={{'axes': 'ZYX'}}, without which its slices are stored as channels)"
    )]
    ExtraDimensions {
        /// The label file being read.
        path: PathBuf,
        /// Which axis, and the metadata entry that declares it, e.g. `"channels (ImageJ channels=)"`.
        what: &'static str,
        /// How many the metadata declares (> 1).
        count: usize,
    },
    /// A signed-integer image holds a negative value.
    #[error("{path}: negative label {value} at voxel {index}; labels must be ≥ 0 (0 = exterior)")]
    NegativeLabel {
        /// The label file being read.
        path: PathBuf,
        /// The negative value found.
        value: i64,
        /// Linear C-order index of the first such voxel.
        index: usize,
    },
    /// A 64-bit image holds a value above `u32::MAX`.
    #[error("{path}: label {value} at voxel {index} exceeds 4294967295; labels must fit in u32")]
    LabelTooLarge {
        /// The label file being read.
        path: PathBuf,
        /// The value found.
        value: u64,
        /// Linear C-order index of the first such voxel.
        index: usize,
    },
    /// [`LabelImage::new`] was given a shape with a zero-length axis.
    #[error("the image is empty (shape {shape:?}); at least one voxel along every axis is required")]
    Empty {
        /// The shape `(nz, ny, nx)` given.
        shape: [usize; 3],
    },
    /// Every voxel holds the same label, so there is no interface to mesh.
    #[error(
        "the image holds a single label ({label}); at least two labels (e.g. a cell and the exterior 0) are required"
    )]
    SingleLabel {
        /// The one label present.
        label: Label,
    },
    /// A voxel spacing is zero, negative, NaN or infinite.
    #[error("voxel spacing {spacing:?} (z, y, x) is invalid; every spacing must be a finite number > 0")]
    InvalidSpacing {
        /// The spacing `(sz, sy, sx)` given.
        spacing: [f64; 3],
    },
    /// A voxel size in a file's metadata is zero, negative, NaN or infinite.
    #[error(
        "{path}: the metadata tag {tag} gives the voxel size {value}, which is not a finite number > 0; fix the file's metadata or give the spacing (--spacing Z,Y,X overrides it)"
    )]
    InvalidSpacingMetadata {
        /// The file.
        path: PathBuf,
        /// The tag, e.g. `XResolution`, `ImageJ spacing=`, `OME PhysicalSizeZ`.
        tag: String,
        /// The value as read.
        value: String,
    },
    /// The number of labels given to [`LabelImage::new`] is not `nz·ny·nx`.
    #[error("{len} labels do not fill shape {shape:?} ({expected} voxels)")]
    ShapeMismatch {
        /// Number of labels given.
        len: usize,
        /// The shape `(nz, ny, nx)` given.
        shape: [usize; 3],
        /// `nz·ny·nx` (`usize::MAX` if the product overflows).
        expected: usize,
    },
    /// A page of a TIFF stack has another size than page 0.
    #[error(
        "{path}: page {page} is {found:?} (width, height) but page 0 is {expected:?}; all pages of a stack must have the same size"
    )]
    InconsistentPages {
        /// The label file being read.
        path: PathBuf,
        /// Index of the first page of another size.
        page: usize,
        /// That page's `(width, height)` in pixels.
        found: (u32, u32),
        /// Page 0's `(width, height)` in pixels.
        expected: (u32, u32),
    },
    /// The ImageJ metadata's plane count disagrees with the file's page count (ImageJ's raw layout
    /// for stacks over 4 GiB).
    #[error(
        "{path}: the ImageJ metadata declares {declared} planes but the file has {found} pages (ImageJ's raw layout for stacks over 4 GiB is not supported); save the stack as a standard multipage TIFF or .npy"
    )]
    PageCountMismatch {
        /// The label file being read.
        path: PathBuf,
        /// Planes the ImageJ `images=` entry declares.
        declared: usize,
        /// Pages the TIFF actually holds.
        found: usize,
    },
    /// A [`phantoms`] builder was given parameters with no valid scene (e.g. radii that do not fit
    /// the grid).
    #[error("invalid phantom geometry: {reason}")]
    InvalidPhantom {
        /// Which parameter is wrong and why.
        reason: String,
    },
    /// The image does not fit the format chosen for writing: a label > 65535 as a 16-bit TIFF, or a
    /// page wider or taller than a TIFF can hold.
    #[error("cannot write labels up to {max} as {format}; use a wider pixel type (u32 holds every label)")]
    LabelsTooWideForFormat {
        /// The largest label of the image (0 when the page size is the problem).
        max: Label,
        /// The format that was asked for, e.g. `"16-bit TIFF"`.
        format: &'static str,
    },
}

/// A validated label image: one label per voxel (`0` = exterior medium), stored in 16 bits when
/// every label fits ([`LabelData`]), read as `u32`.
#[derive(Debug, Clone, PartialEq)]
pub struct LabelImage {
    // Private to the crate so that every image outside it went through `LabelImage::new`'s checks.
    /// Labels, C-order over `shape` (x fastest).
    pub(crate) labels: LabelData,
    /// `(nz, ny, nx)`; `nz == 1` for a 2D image.
    pub(crate) shape: [usize; 3],
    /// Voxel size `(sz, sy, sx)` in physical units, each finite and > 0.
    pub(crate) spacing: [f64; 3],
    /// 2 or 3.
    pub(crate) dims: usize,
}

impl LabelImage {
    /// Builds and validates a label image: `data.len() == nz·ny·nx`, no axis empty, spacing finite
    /// and > 0, at least two distinct labels. `dims` is 2 when `nz == 1`, else 3.
    pub fn new(data: Vec<Label>, shape: [usize; 3], spacing: [f64; 3]) -> Result<Self, ImageError> {
        if shape.contains(&0) {
            return Err(ImageError::Empty { shape });
        }
        let expected = shape.iter().try_fold(1usize, |acc, &n| acc.checked_mul(n));
        if expected != Some(data.len()) {
            return Err(ImageError::ShapeMismatch { len: data.len(), shape, expected: expected.unwrap_or(usize::MAX) });
        }
        validate_spacing(spacing)?;
        let first = data[0];
        if data.iter().all(|&l| l == first) {
            return Err(ImageError::SingleLabel { label: first });
        }
        let dims = if shape[0] == 1 { 2 } else { 3 };
        Ok(Self { labels: LabelData::new(data), shape, spacing, dims })
    }

    /// The same grid with other labels (one per voxel, C order; not re-validated: for in-crate
    /// edits of a valid image such as erosion). Panics if the count differs (a caller bug).
    pub(crate) fn relabelled(&self, labels: Vec<Label>) -> Self {
        assert_eq!(labels.len(), self.len(), "one label per voxel");
        Self { labels: LabelData::new(labels), shape: self.shape, spacing: self.spacing, dims: self.dims }
    }

    /// The same labels with another voxel size `(sz, sy, sx)` (each finite and > 0), e.g. a
    /// user's override of the file's metadata.
    pub fn with_spacing(mut self, spacing: [f64; 3]) -> Result<Self, ImageError> {
        validate_spacing(spacing)?;
        self.spacing = spacing;
        Ok(self)
    }

    /// The labels, C-order over [`LabelImage::shape`] (x fastest).
    #[inline]
    pub fn labels(&self) -> &LabelData {
        &self.labels
    }
    /// `(nz, ny, nx)`; `nz == 1` for a 2D image.
    #[inline]
    pub fn shape(&self) -> [usize; 3] {
        self.shape
    }
    /// Voxel size `(sz, sy, sx)` in physical units, each finite and > 0.
    #[inline]
    pub fn spacing(&self) -> [f64; 3] {
        self.spacing
    }
    /// 2 for a single-slice image (`nz == 1`), else 3.
    #[inline]
    pub fn dims(&self) -> usize {
        self.dims
    }

    /// Label of voxel `index` (C order, see [`LabelImage::index`]).
    #[inline]
    pub fn label(&self, index: usize) -> Label {
        self.labels.get(index)
    }

    /// Linear index of voxel `(i, j, k)` = `(z, y, x)`.
    #[inline]
    pub fn index(&self, i: usize, j: usize, k: usize) -> usize {
        (i * self.shape[1] + j) * self.shape[2] + k
    }
    /// Voxel `(i, j, k)` of a linear index (inverse of [`LabelImage::index`]).
    #[inline]
    pub fn voxel(&self, index: usize) -> [usize; 3] {
        let k = index % self.shape[2];
        let rest = index / self.shape[2];
        [rest / self.shape[1], rest % self.shape[1], k]
    }
    /// Physical centre `(x, y, z) = (k·sx, j·sy, i·sz)` of voxel `(i, j, k)`.
    #[inline]
    pub fn position(&self, voxel: [usize; 3]) -> [f64; 3] {
        [voxel[2] as f64 * self.spacing[2], voxel[1] as f64 * self.spacing[1], voxel[0] as f64 * self.spacing[0]]
    }
    /// Label of the voxel whose centre is nearest to physical point `(x, y, z)` (z ignored in 2D),
    /// clamped into the image.
    pub fn label_at(&self, point: [f64; 3]) -> Label {
        let index = |p: f64, s: f64, n: usize| ((p / s).round().max(0.0) as usize).min(n - 1);
        let k = index(point[0], self.spacing[2], self.shape[2]);
        let j = index(point[1], self.spacing[1], self.shape[1]);
        let i = if self.dims == 2 { 0 } else { index(point[2], self.spacing[0], self.shape[0]) };
        self.labels.get(self.index(i, j, k))
    }
    /// Number of voxels.
    pub fn len(&self) -> usize {
        self.labels.len()
    }
    /// Whether the image has no voxel (never true for an image built by [`LabelImage::new`]).
    pub fn is_empty(&self) -> bool {
        self.labels.is_empty()
    }
    /// Volume (area in 2D) of one voxel: `sz·sy·sx` (`sy·sx` in 2D).
    pub fn voxel_volume(&self) -> f64 {
        let [sz, sy, sx] = self.spacing;
        if self.dims == 2 { sy * sx } else { sz * sy * sx }
    }
    /// Distinct labels present, ascending, with their voxel counts.
    pub fn label_counts(&self) -> Vec<(Label, usize)> {
        match &self.labels {
            // A histogram: no copy of the image.
            LabelData::Narrow(v) => {
                let mut counts = vec![0usize; u16::MAX as usize + 1];
                for &l in v {
                    counts[l as usize] += 1;
                }
                counts.into_iter().enumerate().filter(|&(_, n)| n > 0).map(|(l, n)| (l as Label, n)).collect()
            }
            LabelData::Wide(v) => {
                let mut sorted = v.clone();
                sorted.sort_unstable();
                let mut out: Vec<(Label, usize)> = Vec::new();
                for l in sorted {
                    match out.last_mut() {
                        Some((last, n)) if *last == l => *n += 1,
                        _ => out.push((l, 1)),
                    }
                }
                out
            }
        }
    }
}

/// Checks that every spacing is finite and > 0.
pub(crate) fn validate_spacing(spacing: [f64; 3]) -> Result<(), ImageError> {
    if spacing.iter().all(|s| s.is_finite() && *s > 0.0) { Ok(()) } else { Err(ImageError::InvalidSpacing { spacing }) }
}

/// Default largest label image the readers decode: 2³⁰ voxels (4 GiB as u32 labels), checked
/// against the sizes in the file's headers before any allocation.
pub const DEFAULT_MAX_VOXELS: u64 = 1 << 30;

/// The voxel limit of the readers: the environment variable `MECHATLAS_MAX_VOXELS` (a positive
/// integer) when set, else [`DEFAULT_MAX_VOXELS`].
pub fn max_voxels() -> u64 {
    std::env::var("MECHATLAS_MAX_VOXELS").ok().and_then(|v| v.trim().parse().ok()).filter(|&v: &u64| v > 0).unwrap_or(DEFAULT_MAX_VOXELS)
}

/// Reads a label image from a `.tif`/`.tiff` stack or a `.npy` array, chosen by extension
/// (case-insensitive). Spacing comes from the file's metadata when present (see
/// `tiff_io::read_tiff`; `.npy` carries none and defaults to 1), and `spacing_override`
/// `(sz, sy, sx)` replaces it when given. An invalid voxel size in the metadata is an error
/// ([`ImageError::InvalidSpacingMetadata`]) unless overridden. The result is validated by
/// [`LabelImage::new`]. [`read_labels_with_unit`] also returns the spacing's unit.
pub fn read_labels(path: &Path, spacing_override: Option<[f64; 3]>) -> Result<LabelImage, ImageError> {
    read_labels_with_unit(path, spacing_override, None).map(|file| file.image)
}

/// The unit of lengths measured in voxels: what outputs say when no physical unit is known and
/// the spacing is 1 (no metadata, no override).
pub const VOXEL_UNIT: &str = "voxel";

/// The unit outputs say when a spacing was given without a unit (`--spacing` on a file whose
/// metadata names none, and no `--unit`).
pub const UNSPECIFIED_UNIT: &str = "unspecified";

/// A label image with the unit of its spacing and what the reader noticed about them.
#[derive(Debug, Clone, PartialEq)]
pub struct LabelFile {
    /// The validated image.
    pub image: LabelImage,
    /// Length unit of the spacing and of every length derived from it: `unit_override`, else the
    /// metadata's unit (normalised: `µm`, `nm`, …), else [`VOXEL_UNIT`] (spacing 1 from no
    /// metadata) or [`UNSPECIFIED_UNIT`] (a spacing override without a unit).
    pub unit: String,
    /// Non-fatal findings: no voxel size in the metadata (`no_voxel_size`), axes it leaves out
    /// (`partial_voxel_size`), a spacing without a unit (`spacing_without_unit`).
    pub warnings: Vec<Warning>,
}

/// [`read_labels`] with the spacing's unit: `unit_override` names the unit of
/// `spacing_override` (or of the metadata's spacing); see [`LabelFile::unit`] for the rules.
pub fn read_labels_with_unit(
    path: &Path,
    spacing_override: Option<[f64; 3]>,
    unit_override: Option<&str>,
) -> Result<LabelFile, ImageError> {
    if let Some(s) = spacing_override {
        validate_spacing(s)?;
    }
    let raw = match extension_of(path).as_str() {
        "tif" | "tiff" => tiff_io::read_tiff(path)?,
        "npy" => npy::read_npy(path)?,
        _ => return Err(ImageError::UnsupportedExtension { path: path.to_path_buf() }),
    };
    let (spacing, unit, warnings) = spacing_and_unit(path, raw.shape, raw.spacing, &raw.metadata, spacing_override, unit_override)?;
    let image = LabelImage::new(raw.data, raw.shape, spacing)?;
    Ok(LabelFile { image, unit, warnings })
}

/// What a label file's headers say, without its pixels: enough to plan work over many files
/// (the memory a frame needs, whether frames share one voxel size) before reading any of them.
#[derive(Debug, Clone, PartialEq)]
pub struct ImageHeader {
    /// `(nz, ny, nx)`, `nz == 1` for 2D.
    pub shape: [usize; 3],
    /// The spacing [`read_labels_with_unit`] would use (same override and metadata rules).
    pub spacing: [f64; 3],
    /// The unit [`read_labels_with_unit`] would report.
    pub unit: String,
}

impl ImageHeader {
    /// `nz · ny · nx`.
    pub fn voxels(&self) -> u64 {
        self.shape.iter().map(|&n| n as u64).product()
    }
}

/// Reads the headers of a `.tif`/`.tiff` stack (every page's directory, no pixel data) or a
/// `.npy` array (the data size checked against the file size) and applies the spacing and unit
/// rules of [`read_labels_with_unit`], with the same errors for a bad file or invalid metadata.
pub fn read_header(path: &Path, spacing_override: Option<[f64; 3]>, unit_override: Option<&str>) -> Result<ImageHeader, ImageError> {
    if let Some(s) = spacing_override {
        validate_spacing(s)?;
    }
    let raw = match extension_of(path).as_str() {
        "tif" | "tiff" => tiff_io::read_tiff_header(path)?,
        "npy" => npy::read_npy_header(path)?,
        _ => return Err(ImageError::UnsupportedExtension { path: path.to_path_buf() }),
    };
    let (spacing, unit, _) = spacing_and_unit(path, raw.shape, raw.spacing, &raw.metadata, spacing_override, unit_override)?;
    Ok(ImageHeader { shape: raw.shape, spacing, unit })
}

/// The lower-case extension of `path` ("" when it has none).
fn extension_of(path: &Path) -> String {
    path.extension().and_then(|e| e.to_str()).map(|e| e.to_ascii_lowercase()).unwrap_or_default()
}

/// The spacing and unit of a label file of `shape` whose metadata gave `metadata_spacing` (1 where
/// absent) and `meta`, under the overrides, and the warnings about them (see [`LabelFile`]).
fn spacing_and_unit(
    path: &Path,
    shape: [usize; 3],
    metadata_spacing: [f64; 3],
    meta: &SpacingMetadata,
    spacing_override: Option<[f64; 3]>,
    unit_override: Option<&str>,
) -> Result<([f64; 3], String, Vec<Warning>), ImageError> {
    if spacing_override.is_none()
        && let Some((tag, value)) = &meta.invalid
    {
        return Err(ImageError::InvalidSpacingMetadata { path: path.to_path_buf(), tag: tag.clone(), value: value.clone() });
    }
    let spacing = spacing_override.unwrap_or(metadata_spacing);
    let dims = if shape[0] == 1 { 2 } else { 3 };
    let mut warnings = Vec::new();
    let unit = match (unit_override, &meta.unit, spacing_override) {
        (Some(u), _, _) => u.to_string(),
        (None, Some(u), _) => u.clone(),
        (None, None, Some(_)) => {
            warnings.push(Warning::warning("spacing_without_unit", format!(
                "{}: the spacing given has no unit (the file's metadata names none): lengths are in an unspecified unit; give --unit",
                path.display()
            )));
            UNSPECIFIED_UNIT.to_string()
        }
        (None, None, None) => VOXEL_UNIT.to_string(),
    };
    if spacing_override.is_none() {
        let axes: &[(usize, &str)] = if dims == 2 { &[(1, "y"), (2, "x")] } else { &[(0, "z"), (1, "y"), (2, "x")] };
        let missing: Vec<&str> = axes.iter().filter(|(a, _)| !meta.found[*a]).map(|(_, n)| *n).collect();
        if missing.len() == axes.len() {
            warnings.push(Warning::warning("no_voxel_size", format!(
                "{}: no voxel size in the file's metadata: spacing 1 and the unit \"{unit}\" are used (give --spacing Z,Y,X and --unit)",
                path.display()
            )));
        } else if !missing.is_empty() {
            warnings.push(Warning::warning("partial_voxel_size", format!(
                "{}: the metadata gives no voxel size along {}: 1 {unit} is used there (give --spacing Z,Y,X)",
                path.display(),
                missing.join(", ")
            )));
        } else if meta.unit.is_none() && unit_override.is_none() {
            warnings.push(Warning::warning("spacing_without_unit", format!(
                "{}: the metadata gives a voxel size but no unit: lengths are in \"{unit}\" (give --unit)",
                path.display()
            )));
        }
    }
    Ok((spacing, unit, warnings))
}

/// What a file's metadata says about the voxel size (see [`tiff_io`] for the tags read).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct SpacingMetadata {
    /// The spacing's unit as the file names it, normalised (`µm`, `nm`, …); `None` when the file
    /// names none (or "pixel").
    pub unit: Option<String>,
    /// Axes `(z, y, x)` whose voxel size the metadata gives.
    pub found: [bool; 3],
    /// A voxel size the metadata gives that is not a finite number > 0: `(tag, value as read)`.
    pub invalid: Option<(String, String)>,
}

/// The headers of a label file: [`RawLabels`] without the data.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct RawHeader {
    /// `(nz, ny, nx)`, `nz == 1` for 2D.
    pub shape: [usize; 3],
    /// `(sz, sy, sx)` from metadata, 1 where absent.
    pub spacing: [f64; 3],
    /// Where the spacing came from and its unit.
    pub metadata: SpacingMetadata,
}

/// Labels read from a file before validation of their content (label count, spacing).
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct RawLabels {
    pub data: Vec<Label>,
    /// `(nz, ny, nx)`, `nz == 1` for 2D.
    pub shape: [usize; 3],
    /// `(sz, sy, sx)` from metadata, 1 where absent.
    pub spacing: [f64; 3],
    /// Where the spacing came from and its unit.
    pub metadata: SpacingMetadata,
}

/// Writes `image` to `path` with its spacing in µm: [`write_labels_with_unit`] with `"µm"`.
pub fn write_labels(path: &Path, image: &LabelImage, narrow: bool) -> Result<(), ImageError> {
    write_labels_with_unit(path, image, narrow, "µm")
}

/// Writes `image` to `path`, the format chosen by extension: `.npy` (`<u4`, or `<u2` when
/// `narrow` and every label ≤ 65535; `.npy` has no spacing metadata) or `.tif`/`.tiff` (u32 or,
/// when `narrow`, u16 pages with ImageJ spacing metadata whose `unit=` is `unit`: `micron` for
/// µm, `pixel` for [`VOXEL_UNIT`] and [`UNSPECIFIED_UNIT`], which read back as no unit).
pub fn write_labels_with_unit(path: &Path, image: &LabelImage, narrow: bool, unit: &str) -> Result<(), ImageError> {
    let ext = path.extension().and_then(|e| e.to_str()).map(|e| e.to_ascii_lowercase()).unwrap_or_default();
    match ext.as_str() {
        "tif" | "tiff" => {
            if narrow {
                tiff_io::write_tiff_u16(path, image, unit)
            } else {
                tiff_io::write_tiff_u32(path, image, unit)
            }
        }
        "npy" => {
            let dtype = if narrow { npy::NpyWriteType::U2 } else { npy::NpyWriteType::U4 };
            npy::write_npy(path, image, dtype)
        }
        _ => Err(ImageError::UnsupportedExtension { path: path.to_path_buf() }),
    }
}
