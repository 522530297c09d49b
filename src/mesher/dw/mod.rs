//! Native Delaunay-watershed mesher (SN §A.3): label image → multimaterial mesh (3D) or
//! multimaterial curves (2D).
//!
//! Shared pieces: `graph` (dual graph of a tessellation as plain arrays, facet sample
//! patterns for 2D edges and 3D triangles) and [`watershed`] (seed placement without
//! collisions, maximum-spanning-forest flood), both dimension-agnostic (nodes are indices,
//! centroids are `[f64; 3]`). [`dw2d`] is the 2D mesher over spade's triangulation and
//! [`subvoxel2d`] its sub-voxel vertex placement (on by default); [`dw3d`] is the 3D mesher over
//! the crate's own tetrahedralisation ([`crate::delaunay3`]) with the same graph and watershed,
//! and [`subvoxel3d`] its sub-voxel vertex placement. [`mesh`] dispatches on the image dimension.

pub mod dw2d;
pub mod dw3d;
pub(crate) mod graph;
pub mod subvoxel2d;
pub mod subvoxel3d;
pub mod watershed;

pub use dw2d::{Dw2dMesh, mesh_2d};
pub use dw3d::{Dw3dMesh, mesh_3d};
pub use subvoxel2d::{SubvoxelOptions, SubvoxelReport};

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
/// boundaries, the control points and each label's EDT maximum (its watershed seed), timed as
/// `edt` and `control_points`.
fn control_stage(
    image: &LabelImage,
    options: &DwOptions,
    timings: &mut StageTimings,
) -> (Vec<f32>, crate::image::ControlPoints, Vec<crate::image::LabelMaximum>) {
    let clock = std::time::Instant::now();
    let edt = crate::image::distance_to_boundaries(image);
    timings.push("edt", clock.elapsed().as_secs_f64());
    let clock = std::time::Instant::now();
    let (cp, maxima) = crate::image::control_points_and_maxima(image, &edt, options.min_distance);
    timings.push("control_points", clock.elapsed().as_secs_f64());
    (edt, cp, maxima)
}

/// Errors of the Delaunay-watershed mesher.
#[derive(Debug, thiserror::Error)]
pub enum DwError {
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
