//! Native Delaunay-watershed mesher (SN §A.3): label image → multimaterial mesh (3D) or
//! multimaterial curves (2D).
//!
//! Shared pieces: [`graph`] (dual graph of a tessellation as plain arrays, facet sample
//! patterns) and [`watershed`] (seed placement without collisions, maximum-spanning-forest
//! flood). [`dw2d`] is the 2D mesher over spade's triangulation; the 3D mesher reuses the same
//! graph and watershed over the crate's own tetrahedralisation.

pub mod dw2d;
pub mod graph;
pub mod subvoxel2d;
pub mod watershed;

pub use dw2d::{Dw2dMesh, mesh_2d};
pub use subvoxel2d::{SubvoxelOptions, SubvoxelReport};

use crate::curves::CurvesError;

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
}

/// Wall time of each stage, in order, in seconds.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct StageTimings(pub Vec<(&'static str, f64)>);

impl StageTimings {
    pub fn push(&mut self, stage: &'static str, seconds: f64) {
        self.0.push((stage, seconds));
    }
    pub fn total(&self) -> f64 {
        self.0.iter().map(|s| s.1).sum()
    }
}

/// Errors of the Delaunay-watershed mesher.
#[derive(Debug, thiserror::Error)]
pub enum DwError {
    #[error("the 2D mesher needs a 2D image (nz = 1), got shape {shape:?}")]
    NotTwoDimensional { shape: [usize; 3] },
    #[error("the triangulation failed: {message}")]
    Triangulation { message: String },
    #[error(
        "the {points} control points are collinear (image one voxel thick?); a 2D image needs at least 2 voxels along x and y"
    )]
    Degenerate { points: usize },
    #[error(
        "{labels} labels (exterior included) but only {simplices} simplices: every label needs a simplex of its own; lower --min-distance, or the image is too small for this many labels"
    )]
    TooFewSimplices { simplices: usize, labels: usize },
    #[error("the extracted curves are inconsistent: {0}")]
    Curves(CurvesError),
}
