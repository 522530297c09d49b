//! Native Delaunay-watershed mesher (SN §A.3): label image → multimaterial mesh (3D) or
//! multimaterial curves (2D).
//!
//! Shared pieces: `graph` (dual graph of a tessellation as plain arrays, facet sample
//! patterns for 2D edges and 3D triangles) and [`watershed`] (seed placement without
//! collisions, maximum-spanning-forest flood), both dimension-agnostic (nodes are indices,
//! centroids are `[f64; 3]`). [`dw2d`] is the 2D mesher over spade's triangulation and
//! [`subvoxel2d`] its sub-voxel vertex placement (on by default); [`dw3d`] is the 3D mesher over
//! the crate's own tetrahedralisation ([`crate::delaunay3`]) with the same graph and watershed,
//! and [`subvoxel3d`] its sub-voxel vertex placement; [`contacts`] gives the 3D watershed back the
//! image contacts its first flood missed. [`mesh`] dispatches on the image dimension.

pub mod contacts;
pub mod dw2d;
pub mod dw3d;
pub(crate) mod graph;
pub mod subvoxel2d;
pub mod subvoxel3d;
pub mod watershed;

pub use dw2d::{Dw2dMesh, mesh_2d};
pub use dw3d::{Dw3dMesh, mesh_3d};
pub use subvoxel2d::{SubvoxelOptions, SubvoxelReport};

use std::borrow::Cow;

use crate::core::StageTimings;
use crate::curves::CurvesError;
use crate::delaunay3::DelaunayError;
use crate::image::LabelImage;
use crate::mesh::MeshError;

/// Output of [`mesh`]: curves for a 2D image, a surface mesh for a 3D one.
#[derive(Debug, Clone)]
pub enum DwOutput {
    /// A 2D image's multimaterial curves.
    TwoD(Dw2dMesh),
    /// A 3D image's multimaterial surface mesh.
    ThreeD(Dw3dMesh),
}

/// Meshes a label image with the Delaunay-watershed mesher of its dimension: [`mesh_2d`] when
/// `image.dims == 2`, else [`mesh_3d`].
pub fn mesh(image: &LabelImage, options: &DwOptions) -> Result<DwOutput, DwError> {
    if image.dims == 2 { mesh_2d(image, options).map(DwOutput::TwoD) } else { mesh_3d(image, options).map(DwOutput::ThreeD) }
}

/// Options of the Delaunay-watershed mesher.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DwOptions {
    /// Resolution knob `d` (voxels along the finest axis): the size of the blocks that thin the
    /// boundary points and of the window of the interior EDT maxima; see
    /// [`crate::image::control_points`]. Smaller is finer. Default 3 (the peer's `min_distance`).
    pub min_distance: usize,
    /// Sub-voxel vertex placement (on by default; `None` keeps the vertices on voxel centres,
    /// as the peer does). See [`subvoxel2d`].
    pub subvoxel: Option<SubvoxelOptions>,
}

impl Default for DwOptions {
    fn default() -> Self {
        Self { min_distance: 3, subvoxel: Some(SubvoxelOptions::default()) }
    }
}

impl DwOptions {
    /// Default options with vertices left on the voxel lattice.
    pub fn lattice() -> Self {
        Self { subvoxel: None, ..Self::default() }
    }

    /// The options at resolution `min_distance` (voxels along the finest axis, so the same for
    /// any spacing), with the default sub-voxel placement when `subvoxel`, else on the lattice.
    pub fn with_min_distance(min_distance: usize, subvoxel: bool) -> Self {
        let base = if subvoxel { Self::default() } else { Self::lattice() };
        Self { min_distance, ..base }
    }
}

/// The stages both dimensions share (SN §A.3.1–A.3.2): the distance transform to the label
/// boundaries, the control points and the EDT maximum of every piece of every label (the
/// watershed seeds: one per face-connected piece, so that a label in several parts and a cavity
/// of the medium keep every part; [`crate::image::pieces`]), timed as `edt`, `control_points` and
/// `pieces`; and one warning per label in several pieces.
fn control_stage(
    image: &LabelImage,
    options: &DwOptions,
    timings: &mut StageTimings,
) -> (Vec<f32>, crate::image::ControlPoints, Vec<crate::image::LabelMaximum>, Vec<crate::core::Warning>) {
    let clock = std::time::Instant::now();
    let edt = crate::image::distance_to_boundaries(image);
    timings.push("edt", clock.elapsed().as_secs_f64());
    let clock = std::time::Instant::now();
    let (cp, _) = crate::image::control_points_and_maxima(image, &edt, options.min_distance);
    timings.push("control_points", clock.elapsed().as_secs_f64());
    let clock = std::time::Instant::now();
    let pieces = crate::image::pieces::label_pieces(image, &edt);
    let warnings = crate::image::pieces::piece_warnings(&pieces);
    let maxima = pieces.into_iter().map(|p| p.maximum).collect();
    timings.push("pieces", clock.elapsed().as_secs_f64());
    (edt, cp, maxima, warnings)
}

/// The image in voxel units and the factor back to physical units: the spacing divided by the
/// finest spacing `s_min` of the image's axes (y and x in 2D, where the z spacing is set to 1),
/// so the finest axis has spacing exactly 1 and the anisotropy `s_a / s_min` is kept; returns
/// `(image, s_min)`. Every length the mesher compares (EDT values, seed distances, the sub-voxel
/// search radius and fits) is then of order one whatever the physical unit, so no absolute
/// tolerance and no f32 EDT value can underflow or overflow. The image is borrowed when it is
/// already in voxel units, else its labels are copied (2 or 4 bytes per voxel while meshing).
pub(crate) fn in_voxel_units(image: &LabelImage) -> Result<(Cow<'_, LabelImage>, f64), DwError> {
    let axes = if image.dims == 2 { 1..3 } else { 0..3 };
    let s_min = axes.clone().map(|a| image.spacing[a]).fold(f64::INFINITY, f64::min);
    let mut spacing = [1.0; 3];
    for a in axes {
        spacing[a] = image.spacing[a] / s_min;
    }
    if !(s_min.is_normal() && spacing.iter().all(|s| s.is_finite())) {
        return Err(DwError::UnrepresentableSpacing { spacing: image.spacing });
    }
    if spacing == image.spacing {
        return Ok((Cow::Borrowed(image), 1.0));
    }
    let mut scaled = image.clone();
    scaled.spacing = spacing;
    Ok((Cow::Owned(scaled), s_min))
}

/// Errors of the Delaunay-watershed mesher.
#[derive(Debug, thiserror::Error)]
pub enum DwError {
    /// A spacing the in-voxel-units conversion cannot represent: the finest spacing subnormal, or
    /// a ratio to it not finite.
    #[error(
        "voxel spacing {spacing:?} (z, y, x) cannot be meshed: the finest spacing must be a normal (not subnormal) number and every spacing over the finest must be finite"
    )]
    UnrepresentableSpacing {
        /// The spacing `(sz, sy, sx)` given.
        spacing: [f64; 3],
    },
    /// [`mesh_2d`] was given a 3D image.
    #[error("the 2D mesher needs a 2D image (nz = 1), got shape {shape:?}")]
    NotTwoDimensional {
        /// The image's shape `(nz, ny, nx)`.
        shape: [usize; 3],
    },
    /// [`mesh_3d`] was given a 2D image.
    #[error("the 3D mesher needs a 3D image (nz > 1), got shape {shape:?}")]
    NotThreeDimensional {
        /// The image's shape `(nz, ny, nx)`.
        shape: [usize; 3],
    },
    /// The 3D Delaunay tessellation of the control points failed.
    #[error("the tetrahedralisation of the control points failed: {0}")]
    Tetrahedralization(DelaunayError),
    /// The extracted triangles do not form a valid
    /// [`MultiMaterialMesh`](crate::mesh::MultiMaterialMesh).
    #[error("the extracted mesh is inconsistent: {0}")]
    Mesh(MeshError),
    /// The 2D Delaunay triangulation of the control points failed.
    #[error("the triangulation failed: {message}")]
    Triangulation {
        /// The triangulator's error, as text.
        message: String,
    },
    /// The 2D control points are collinear, so there is no triangle.
    #[error(
        "the {points} control points are collinear (image one voxel thick?); a 2D image needs at least 2 voxels along x and y"
    )]
    Degenerate {
        /// Number of control points.
        points: usize,
    },
    /// The tessellation has fewer simplices than there are labels, so some label gets no watershed
    /// seed.
    #[error(
        "{labels} labels (exterior included) but only {simplices} simplices: every label needs a simplex of its own; lower --min-distance, or the image is too small for this many labels"
    )]
    TooFewSimplices {
        /// Number of simplices (dual-graph nodes).
        simplices: usize,
        /// Number of labels, exterior included.
        labels: usize,
    },
    /// The extracted edges do not form valid
    /// [`MultiMaterialCurves`](crate::curves::MultiMaterialCurves).
    #[error("the extracted curves are inconsistent: {0}")]
    Curves(CurvesError),
}
