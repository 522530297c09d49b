//! CGAL Mesh_3 baseline mesher (SN §A.2) and the CGAL `Delaunay_triangulation_3` reference.
//!
//! [`mesh_labels`] runs CGAL's tetrahedral mesher on a 3D label image and keeps the facets
//! between tetrahedra of different labels as a [`MultiMaterialMesh`] with the shared
//! conventions (physical units, (x, y, z) axis order, `a < b`, normal from `a` into `b`).
//! [`delaunay3_reference`] exposes CGAL's 3D Delaunay triangulation of a point set, the truth
//! the native [`crate::delaunay3`] is validated against.
//!
//! The C++ side (`cpp/`, bridge in [`ffi`]) follows the recipe measured in
//! `shared/notes/cgal-baseline.md`: image padded by one voxel of exterior, seeded image
//! initialisation then refinement, no perturb/exude, Sequential_tag, all randomness seeded
//! (bit-identical output), labels from the two cells of each facet. Junction (triple) lines are
//! protected with `Detect_features_in_image` when the CGAL headers are ≥ 5.6 (cfg
//! `cgal_features`, see `build.rs`); with older CGAL they zig-zag (+20–34 % length).
//!
//! Licence: CGAL's Mesh_3 is GPL-3.0-or-later, so a binary built with the `cgal` feature is too.

// SAFETY: the `unsafe extern "C++"` block is cxx's declaration of the C++ functions; cxx checks
// the signatures against `cpp/bridge.h` at build time and exposes them as safe Rust functions.
#[allow(unsafe_code)]
mod ffi;
pub mod budget;

use crate::image::LabelImage;
use crate::core::{Label, StageTimings, Warning};
use crate::mesh::{MeshError, MultiMaterialMesh};
use std::time::Instant;

/// Parameters of [`mesh_labels`]. Lengths are in physical units; `None` means "the default in
/// voxel units times `h`", where `h` = the smallest voxel spacing of the image.
#[derive(Debug, Clone, PartialEq)]
pub struct CgalParams {
    /// Upper bound on the radius of the surface Delaunay balls (CGAL `facet_size`); edges come
    /// out up to ≈ √3 times longer. Default `2·h`. CLI `--facet-size` (physical units).
    pub facet_size: Option<f64>,
    /// Upper bound on the distance between a facet's circumcentre and the interface it
    /// approximates (CGAL `facet_distance`). Default `0.5·h`. CLI `--facet-distance`.
    pub facet_distance: Option<f64>,
    /// Lower bound on the minimum angle of surface facets, in degrees (CGAL `facet_angle`);
    /// accepted 0 (off) to 30 (the largest value with guaranteed termination). Default 30.
    /// CLI `--facet-angle`.
    pub facet_angle: f64,
    /// Upper bound on the length of the segments of the protected junction lines (CGAL
    /// `edge_size`; used only with features). Default = the facet size.
    pub edge_size: Option<f64>,
    /// Detect the junction lines where three or more labels (exterior included) meet and
    /// protect them (`CGAL::Mesh_3::Detect_features_in_image`, CGAL ≥ 5.6). Default `true`;
    /// CLI `--no-features` turns it off. Ignored, with a warning, when the CGAL headers the
    /// crate was built with are older than 5.6.
    pub features: bool,
    /// Seed of every random draw (initial rays, bisection); equal seeds give bit-identical
    /// meshes, different seeds different but equally valid ones. Default 0. CLI `--seed`.
    pub seed: u32,
    /// Tolerance of the interface-point bisection, relative to the diagonal of the domain's
    /// bounding box (the padded image plus one physical unit each side). Default 1e-6;
    /// accepted (0, 0.01].
    pub relative_error_bound: f64,
    /// Largest number of triangles CGAL may be asked to make, as estimated from the image
    /// before it runs ([`budget::estimate_triangles`]); a larger estimate is refused with
    /// [`CgalError::TooManyTriangles`]. Default [`budget::DEFAULT_MAX_TRIANGLES`]. CLI
    /// `--max-triangles`.
    pub max_triangles: u64,
}

impl Default for CgalParams {
    fn default() -> Self {
        Self {
            facet_size: None,
            facet_distance: None,
            facet_angle: 30.0,
            edge_size: None,
            features: true,
            seed: 0,
            relative_error_bound: 1e-6,
            max_triangles: budget::DEFAULT_MAX_TRIANGLES,
        }
    }
}

impl CgalParams {
    /// Sets the lengths from values in **voxel units**, each multiplied by
    /// [`voxel_unit`]`(spacing)` (the smallest spacing); `None` keeps the current value. This is
    /// the mapping of the CLI options, whose lengths are given in voxels.
    pub fn with_voxel_lengths(
        mut self,
        spacing: [f64; 3],
        facet_size_voxels: Option<f64>,
        facet_distance_voxels: Option<f64>,
        edge_size_voxels: Option<f64>,
    ) -> Self {
        let h = voxel_unit(spacing);
        if let Some(v) = facet_size_voxels {
            self.facet_size = Some(v * h);
        }
        if let Some(v) = facet_distance_voxels {
            self.facet_distance = Some(v * h);
        }
        if let Some(v) = edge_size_voxels {
            self.edge_size = Some(v * h);
        }
        self
    }
}

/// The length unit of the voxel-unit defaults: the smallest voxel spacing, `min(sz, sy, sx)`.
pub fn voxel_unit(spacing: [f64; 3]) -> f64 {
    spacing.iter().copied().fold(f64::INFINITY, f64::min)
}

/// Default facet size in voxels (multiplied by the smallest spacing).
pub const DEFAULT_FACET_SIZE_VOXELS: f64 = 2.0;
/// Default facet distance in voxels (multiplied by the smallest spacing).
pub const DEFAULT_FACET_DISTANCE_VOXELS: f64 = 0.5;

/// The criteria actually used, in physical units (defaults resolved).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct ResolvedCriteria {
    /// CGAL `facet_size`: upper bound on the surface Delaunay balls' radius, physical units.
    pub facet_size: f64,
    /// CGAL `facet_distance`: upper bound on a facet's distance to its interface, physical units.
    pub facet_distance: f64,
    /// CGAL `facet_angle`: lower bound on facet angles, degrees.
    pub facet_angle: f64,
    /// CGAL `edge_size`: upper bound on the protected junction segments, physical units.
    pub edge_size: f64,
}

/// The result of [`mesh_labels`].
#[derive(Debug, Clone)]
pub struct CgalMeshOutput {
    /// The multimaterial surface (validated; see `warnings`).
    pub mesh: MultiMaterialMesh,
    /// Wall seconds per stage, in order: `image` (checking the image and copying it, padded,
    /// into a CGAL image), `features` (`Detect_features_in_image`; 0 without features), `domain`
    /// (the labelled mesh domain with its feature polylines), `init`
    /// (`initialize_triangulation_from_labeled_image`: seeds every connected component, inserts
    /// the protecting balls of the features), `refine` (`refine_mesh_3`), `extract` (facets of
    /// the complex → labelled triangles), `convert` (building and validating the
    /// [`MultiMaterialMesh`]).
    pub timings: StageTimings,
    /// Non-fatal findings: features requested but unavailable, cells of the image missing from
    /// the mesh, `validate()` warnings (a few non-manifold cell edges near junctions).
    pub warnings: Vec<Warning>,
    /// The CGAL version the C++ was compiled against, e.g. "6.0.1".
    pub cgal_version: String,
    /// Whether junction-line detection ran (features requested and CGAL ≥ 5.6). The lines
    /// found, if any, are protected.
    pub features_used: bool,
    /// Number of junction polylines detected and protected (0 without features, or when no
    /// three labels meet anywhere, e.g. disjoint cells).
    pub feature_polylines: usize,
    /// The meshing criteria actually used, in physical units.
    pub criteria: ResolvedCriteria,
}

/// Errors of the CGAL mesher and the Delaunay reference.
#[derive(Debug, thiserror::Error)]
pub enum CgalError {
    /// The image is 2D (CGAL Mesh_3 meshes volumes).
    #[error("the CGAL mesher needs a 3D image; this image has dims = {0} (3 is accepted)")]
    NotThreeD(usize),
    /// The image shape has a zero-length axis.
    #[error("the image is empty (shape {shape:?}); every dimension must be at least 1 voxel")]
    EmptyImage {
        /// The shape `(nz, ny, nx)` given.
        shape: [usize; 3],
    },
    /// The number of labels is not `nz·ny·nx`.
    #[error("the image holds {len} labels but its shape {shape:?} needs {expected}")]
    ShapeMismatch {
        /// The shape `(nz, ny, nx)` given.
        shape: [usize; 3],
        /// Number of labels given.
        len: usize,
        /// `nz·ny·nx`.
        expected: usize,
    },
    /// A voxel spacing `(sz, sy, sx)` is zero, negative, NaN or infinite.
    #[error("spacing {0:?} is invalid; each voxel size must be finite and > 0")]
    BadSpacing([f64; 3]),
    /// The image holds fewer than two distinct labels (the count found).
    #[error("the image has {0} distinct label(s); at least two (e.g. exterior 0 and one cell) are required")]
    TooFewLabels(usize),
    /// A label does not fit CGAL's `int` subdomain index (the label found).
    #[error("label {0} is too large; CGAL subdomain indices accept labels up to 2147483647")]
    LabelTooLarge(Label),
    /// The image and the parameters imply more triangles than [`CgalParams::max_triangles`].
    #[error(
        "CGAL would make about {estimate:.0} triangles (more than the limit {limit}): {face_area:.4e} of interfaces (voxel faces) at facet size {facet_size:.4} and {corners} voxel corners where four or more labels meet (label noise makes these); give a larger --facet-size, or raise --max-triangles if the time (~0.15 ms) and memory (~1.4 KB) per triangle are acceptable"
    )]
    TooManyTriangles {
        /// The estimated triangle count.
        estimate: f64,
        /// The limit.
        limit: u64,
        /// The interface area of the estimate, physical units squared.
        face_area: f64,
        /// The facet size, physical units.
        facet_size: f64,
        /// Voxel corners where four or more labels meet.
        corners: u64,
    },
    /// A field of [`CgalParams`] is out of its accepted range.
    #[error("parameter {name} = {value} is invalid; accepted: {accepted}")]
    BadParameter {
        /// The parameter's field name, e.g. `"facet_size"`.
        name: &'static str,
        /// The value given (after resolving the voxel-unit defaults).
        value: f64,
        /// What would be accepted.
        accepted: &'static str,
    },
    /// A point given to the Delaunay reference has a NaN or infinite coordinate.
    #[error("point {index} has a non-finite coordinate {coords:?}; coordinates must be finite")]
    NonFinitePoint {
        /// Position of the point in the input.
        index: usize,
        /// Its coordinates `(x, y, z)`.
        coords: [f64; 3],
    },
    /// More points than `u32` indices address were given to the Delaunay reference (the count).
    #[error("{0} points given; at most 2^32 − 1 are supported")]
    TooManyPoints(usize),
    /// CGAL threw a C++ exception, or the C++ side returned inconsistent arrays (the message).
    #[error("CGAL failed: {0}")]
    Cgal(String),
    /// CGAL's labelled facets do not form a [`MultiMaterialMesh`].
    #[error("CGAL produced an unusable surface: {0}")]
    Mesh(#[from] MeshError),
    /// CGAL returned no facet at all (cells smaller than the facet criteria).
    #[error("CGAL produced no surface at all; the cells may be smaller than the facet criteria (try a smaller facet size)")]
    EmptyMesh,
    /// The mesh fails [`MultiMaterialMesh::validate`] (its errors, joined).
    #[error("CGAL produced an invalid mesh: {0}")]
    Invalid(String),
}

/// The CGAL version the C++ side was compiled against (from `CGAL_VERSION_STR`).
pub fn cgal_version() -> String {
    ffi::bridge::cgal_version_string()
}

/// `CGAL_VERSION_NR` of the headers used, e.g. 1060011000 for 6.0.1.
pub fn cgal_version_number() -> u64 {
    ffi::bridge::cgal_version_number()
}

/// Whether junction-line protection is compiled in (CGAL ≥ 5.6; same as cfg `cgal_features`).
pub fn feature_detection_available() -> bool {
    ffi::bridge::feature_detection_available()
}

/// Resolves the `None` defaults against the image spacing and checks every parameter.
pub fn resolve_criteria(params: &CgalParams, spacing: [f64; 3]) -> Result<ResolvedCriteria, CgalError> {
    if !spacing.iter().all(|s| s.is_finite() && *s > 0.0) {
        return Err(CgalError::BadSpacing(spacing));
    }
    let h = voxel_unit(spacing);
    let positive = |name: &'static str, value: f64| {
        if value.is_finite() && value > 0.0 {
            Ok(value)
        } else {
            Err(CgalError::BadParameter { name, value, accepted: "a finite length > 0" })
        }
    };
    let facet_size = positive("facet_size", params.facet_size.unwrap_or(DEFAULT_FACET_SIZE_VOXELS * h))?;
    let facet_distance =
        positive("facet_distance", params.facet_distance.unwrap_or(DEFAULT_FACET_DISTANCE_VOXELS * h))?;
    let edge_size = positive("edge_size", params.edge_size.unwrap_or(facet_size))?;
    if !(0.0..=30.0).contains(&params.facet_angle) {
        return Err(CgalError::BadParameter {
            name: "facet_angle",
            value: params.facet_angle,
            accepted: "degrees in [0, 30]",
        });
    }
    if !(params.relative_error_bound > 0.0 && params.relative_error_bound <= 0.01) {
        return Err(CgalError::BadParameter {
            name: "relative_error_bound",
            value: params.relative_error_bound,
            accepted: "(0, 0.01]",
        });
    }
    Ok(ResolvedCriteria { facet_size, facet_distance, facet_angle: params.facet_angle, edge_size })
}

/// Meshes a 3D label image with CGAL Mesh_3 and returns the interfaces between labels.
///
/// Every facet of the restricted Delaunay triangulation whose two tetrahedra carry different
/// labels (`0` outside the complex) becomes one triangle with `materials = [a, b]`, `a < b`,
/// normal from `a` into `b`. Interfaces lie on the voxel faces, halfway between voxel centres
/// (CGAL's "labellized trilinear" interpolation), so a cell's enclosed volume approximates its
/// voxel count × `sx·sy·sz`. The image is padded by one exterior voxel, so cells touching the
/// border are closed by the image boundary plane half a voxel beyond the last voxel centre.
///
/// Vertices are in the shared physical convention: voxel `(i, j, k)` of a `(z, y, x)` image
/// sits at `(k·sx, j·sy, i·sz)`. Output is bit-identical for equal inputs and `seed`.
///
/// Errors: a non-3D or empty image, fewer than two distinct labels, labels above `i32::MAX`,
/// invalid parameters, or a C++ exception from CGAL (reported as [`CgalError::Cgal`]).
pub fn mesh_labels(image: &LabelImage, params: &CgalParams) -> Result<CgalMeshOutput, CgalError> {
    let start = Instant::now();
    check_image(image)?;
    let criteria = resolve_criteria(params, image.spacing)?;
    let labels_present = distinct_labels(image.labels.iter());
    if labels_present.len() < 2 {
        return Err(CgalError::TooFewLabels(labels_present.len()));
    }
    if let Some(&big) = labels_present.iter().find(|&&l| l > i32::MAX as Label) {
        return Err(CgalError::LabelTooLarge(big));
    }
    let estimate = budget::estimate_triangles(image, criteria.facet_size);
    if estimate.triangles > params.max_triangles as f64 {
        return Err(CgalError::TooManyTriangles {
            estimate: estimate.triangles,
            limit: params.max_triangles,
            face_area: estimate.face_area,
            facet_size: criteria.facet_size,
            corners: estimate.multi_label_corners,
        });
    }
    let mut warnings = Vec::new();
    let available = feature_detection_available();
    if params.features && !available {
        warnings.push(Warning::warning(
            "features_unavailable",
            format!(
                "feature detection needs CGAL >= 5.6 but this build uses CGAL {}; junction lines are not protected \
                 (run scripts/fetch-cgal.sh and rebuild)",
                cgal_version()
            ),
        ));
    }
    let [nz, ny, nx] = image.shape;
    let [sz, sy, sx] = image.spacing;
    let ffi_params = ffi::bridge::MeshParamsFfi {
        facet_angle: criteria.facet_angle,
        facet_size: criteria.facet_size,
        facet_distance: criteria.facet_distance,
        edge_size: criteria.edge_size,
        relative_error_bound: params.relative_error_bound,
        seed: params.seed,
        detect_features: params.features && available,
    };
    let image_checked = start.elapsed().as_secs_f64();
    // CGAL's image axes are (x, y, z) with x fastest, the same memory order as our (z, y, x)
    // C-order array, and world = index · spacing: no transpose is needed (the C++ side copies
    // the labels once, into the padded CGAL image).
    // The bridge takes 32-bit labels: 16-bit storage is widened for the call (CGAL copies them
    // again into its padded image, so this adds nothing to the peak of the meshing itself).
    let wide: std::borrow::Cow<[Label]> = match &image.labels {
        crate::image::LabelData::Wide(v) => std::borrow::Cow::Borrowed(v),
        narrow => std::borrow::Cow::Owned(narrow.to_vec()),
    };
    let raw = ffi::bridge::mesh_labeled_image(&wide, [nx, ny, nz], [sx, sy, sz], &ffi_params)
        .map_err(|e| CgalError::Cgal(e.what().to_string()))?;
    drop(wide);

    let convert_start = Instant::now();
    let mesh = to_mesh(&raw)?;
    if mesh.num_triangles() == 0 {
        return Err(CgalError::EmptyMesh);
    }
    let present_in_mesh = {
        let mut labels: Vec<Label> = mesh.materials().iter().flatten().copied().collect();
        labels.sort_unstable();
        labels.dedup();
        labels
    };
    let missing: Vec<Label> =
        labels_present.iter().copied().filter(|l| *l != 0 && present_in_mesh.binary_search(l).is_err()).collect();
    if !missing.is_empty() {
        warnings.push(Warning::unreliable(
            "cells_missing",
            format!(
                "{} cell(s) of the image are missing from the mesh (too small for the criteria?): {:?}",
                missing.len(),
                &missing[..missing.len().min(20)]
            ),
        ));
    }
    let report = mesh.validate();
    if !report.is_valid() {
        let errors: Vec<String> = report.errors().take(5).map(|v| v.to_string()).collect();
        return Err(CgalError::Invalid(errors.join("; ")));
    }
    warnings.extend(report.warnings().map(|v| v.as_warning()));
    let convert = convert_start.elapsed().as_secs_f64();

    Ok(CgalMeshOutput {
        mesh,
        timings: {
            let mut t = StageTimings::default();
            t.push("image", image_checked + raw.t_image);
            t.push("features", raw.t_features);
            t.push("domain", raw.t_domain);
            t.push("init", raw.t_init);
            t.push("refine", raw.t_refine);
            t.push("extract", raw.t_extract);
            t.push("convert", convert);
            t
        },
        warnings,
        cgal_version: cgal_version(),
        features_used: raw.features_used,
        feature_polylines: raw.feature_polylines,
        criteria,
    })
}

/// Finite tetrahedra of CGAL's 3D Delaunay triangulation of `points`, as indices into
/// `points`.
///
/// Each tetrahedron `[a, b, c, d]` is positively oriented, `det[pb − pa, pc − pa, pd − pa] > 0`,
/// written with its smallest index first and the smallest of the other three second (both
/// even permutations), and the list is sorted, so the answer is canonical. Exactly repeated
/// points are one vertex, named by their smallest index (the others appear in no tetrahedron).
/// Degenerate cases (co-spherical points) are resolved by CGAL's symbolic perturbation; fewer
/// than 4 points or all points coplanar give an empty list.
pub fn delaunay3_reference(points: &[[f64; 3]]) -> Result<Vec<[u32; 4]>, CgalError> {
    if points.len() >= u32::MAX as usize {
        return Err(CgalError::TooManyPoints(points.len()));
    }
    if let Some((index, coords)) = points.iter().enumerate().find(|(_, p)| !p.iter().all(|c| c.is_finite())) {
        return Err(CgalError::NonFinitePoint { index, coords: *coords });
    }
    let flat = points.as_flattened();
    let tets = ffi::bridge::delaunay3(flat).map_err(|e| CgalError::Cgal(e.what().to_string()))?;
    Ok(tets.chunks_exact(4).map(|t| [t[0], t[1], t[2], t[3]]).collect())
}

fn check_image(image: &LabelImage) -> Result<(), CgalError> {
    if image.dims != 3 {
        return Err(CgalError::NotThreeD(image.dims));
    }
    if image.shape.contains(&0) || image.labels.is_empty() {
        return Err(CgalError::EmptyImage { shape: image.shape });
    }
    let expected = image.shape.iter().try_fold(1usize, |acc, &n| acc.checked_mul(n));
    match expected {
        Some(expected) if expected == image.labels.len() => {}
        _ => {
            return Err(CgalError::ShapeMismatch {
                shape: image.shape,
                len: image.labels.len(),
                expected: expected.unwrap_or(usize::MAX),
            });
        }
    }
    if !image.spacing.iter().all(|s| s.is_finite() && *s > 0.0) {
        return Err(CgalError::BadSpacing(image.spacing));
    }
    Ok(())
}

/// Sorted distinct labels of the image.
fn distinct_labels(data: impl IntoIterator<Item = Label>) -> Vec<Label> {
    // Labels are usually few and repeated in runs: dedup consecutive runs before sorting.
    let mut labels: Vec<Label> = Vec::new();
    let mut compact_at = 4096;
    let mut last = None;
    for l in data {
        if last != Some(l) {
            labels.push(l);
            last = Some(l);
            if labels.len() > compact_at {
                labels.sort_unstable();
                labels.dedup();
                compact_at = compact_at.max(2 * labels.len());
            }
        }
    }
    labels.sort_unstable();
    labels.dedup();
    labels
}

fn to_mesh(raw: &ffi::bridge::MeshOutputFfi) -> Result<MultiMaterialMesh, CgalError> {
    if raw.vertices.len() % 3 != 0 || raw.triangles.len() % 3 != 0 || raw.labels.len() * 3 != raw.triangles.len() * 2
    {
        return Err(CgalError::Cgal("inconsistent array lengths from the C++ side".into()));
    }
    let vertices: Vec<[f64; 3]> = raw.vertices.chunks_exact(3).map(|v| [v[0], v[1], v[2]]).collect();
    let triangles: Vec<[u32; 3]> = raw.triangles.chunks_exact(3).map(|t| [t[0], t[1], t[2]]).collect();
    let materials: Vec<[Label; 2]> = raw.labels.chunks_exact(2).map(|m| [m[0], m[1]]).collect();
    Ok(MultiMaterialMesh::new(vertices, triangles, materials)?)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A C++ exception (here std::invalid_argument from the bridge's own length check, which
    /// the public API never lets through) arrives as a Rust `Err`, not an abort.
    #[test]
    fn cpp_exceptions_become_errors() {
        let params = ffi::bridge::MeshParamsFfi {
            facet_angle: 30.0,
            facet_size: 2.0,
            facet_distance: 0.5,
            edge_size: 2.0,
            relative_error_bound: 1e-6,
            seed: 0,
            detect_features: false,
        };
        let Err(err) = ffi::bridge::mesh_labeled_image(&[0, 1, 0], [2, 2, 2], [1.0; 3], &params) else {
            panic!("a 3-label buffer for a 2×2×2 image must be rejected");
        };
        assert!(err.what().contains("does not match"), "{}", err.what());
        let err = ffi::bridge::delaunay3(&[0.0, 1.0]).unwrap_err();
        assert!(err.what().contains("multiple of 3"), "{}", err.what());
    }

    #[test]
    fn defaults_scale_with_the_smallest_spacing() {
        let c = resolve_criteria(&CgalParams::default(), [2.0, 0.5, 1.0]).unwrap();
        assert_eq!((c.facet_size, c.facet_distance, c.edge_size, c.facet_angle), (1.0, 0.25, 1.0, 30.0));
        let c = resolve_criteria(&CgalParams { facet_size: Some(3.0), ..CgalParams::default() }, [1.0; 3]).unwrap();
        assert_eq!((c.facet_size, c.edge_size), (3.0, 3.0));
        let p = CgalParams::default().with_voxel_lengths([2.0, 0.5, 1.0], Some(4.0), None, Some(1.0));
        assert_eq!((p.facet_size, p.facet_distance, p.edge_size), (Some(2.0), None, Some(0.5)));
    }

    #[test]
    fn distinct_labels_are_sorted_and_unique() {
        let data: Vec<Label> = (0..20_000u32).map(|i| (i * 7919) % 5003).collect();
        let mut want = data.clone();
        want.sort_unstable();
        want.dedup();
        assert_eq!(distinct_labels(data.iter().copied()), want);
    }
}
