//! What the border of the image is, and the crop faces it makes (docs/design.md, "Crop faces").
//!
//! Both meshers close a cell that reaches the image box with faces on the box, labelled as if the
//! medium `0` were outside the image. With [`BorderMode::Crop`] (the default) those faces are
//! **crop faces**: the cell goes on beyond the field of view, so they are marked with
//! [`OUTSIDE_IMAGE`](crate::core::OUTSIDE_IMAGE) ([`MultiMaterialMesh::with_crop_faces`]) and
//! inference leaves them out. With [`BorderMode::Medium`] the border is the medium (an embryo
//! wholly inside a padded image, whose cells never truly touch the box), and the faces stay
//! cell–medium interfaces.
//!
//! A crop face is told by geometry, the same way for every mesher: a `(0, cell)` triangle whose
//! three vertices all lie within [`CROP_FACE_TOLERANCE`] voxels of the same plane of the image
//! box (the outer faces of the border voxels, `−s/2` and `(n − 1/2)·s` along each axis). The
//! Delaunay-watershed mesher puts its closing faces on the box of voxel centres (half a voxel
//! inside) or, after its sub-voxel pass, on the image box itself; CGAL's lie on the box within
//! its surface error. A real cell–medium face, with medium voxels between the cell and the box,
//! lies at least one voxel inside the box and is never taken for a crop face; a triangle in a box
//! plane of the Delaunay mesh is always a hull face (its other side is outside the hull).

use crate::core::{EXTERIOR, OUTSIDE_IMAGE, is_cell};
use crate::image::LabelImage;
use crate::mesh::{MeshError, MultiMaterialMesh};

/// How far (voxels, along the plane's axis) a crop face's vertices may lie inside the image box:
/// ¾ voxel keeps faces on the box of voxel centres (½ voxel inside) and excludes real
/// cell–medium faces (≥ 1 voxel inside).
pub const CROP_FACE_TOLERANCE: f64 = 0.75;

/// What lies beyond the image border (CLI `--border crop|medium`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Hash)]
pub enum BorderMode {
    /// Cells reaching the border are cut by it: their faces on the box are crop faces, left out
    /// of inference; cut cells get no pressure and no stress.
    #[default]
    Crop,
    /// The border is the medium: faces on the box are cell–medium interfaces (for a sample
    /// wholly inside a padded image).
    Medium,
}

impl BorderMode {
    /// Both modes, in the order the command line lists them.
    pub const ALL: [BorderMode; 2] = [BorderMode::Crop, BorderMode::Medium];

    /// `"crop"` or `"medium"`.
    pub fn as_str(self) -> &'static str {
        match self {
            BorderMode::Crop => "crop",
            BorderMode::Medium => "medium",
        }
    }
}

impl std::fmt::Display for BorderMode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// A border mode other than `crop` and `medium`.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown border mode `{0}` (expected crop or medium)")]
pub struct UnknownBorderMode(pub String);

impl std::str::FromStr for BorderMode {
    type Err = UnknownBorderMode;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        BorderMode::ALL.into_iter().find(|m| m.as_str() == s).ok_or_else(|| UnknownBorderMode(s.to_string()))
    }
}

/// Errors of [`apply_border`].
#[derive(Debug, thiserror::Error)]
pub enum BorderError {
    /// The image uses the label reserved for the outside of the image.
    #[error("the image uses label {label}, which is reserved for the outside of the image (crop faces); relabel it")]
    ReservedLabel {
        /// The reserved label, [`OUTSIDE_IMAGE`].
        label: crate::core::Label,
    },
    /// The flagged faces could not be made crop faces (a mesher bug: the rule only flags
    /// cell–medium faces).
    #[error("marking the crop faces failed: {0}")]
    Mesh(#[from] MeshError),
}

/// For each triangle of `mesh` (a mesh of `image`, vertices at `(k·sx, j·sy, i·sz)`), whether it
/// is a crop face by the rule of the module documentation.
pub fn crop_face_flags(mesh: &MultiMaterialMesh, image: &LabelImage) -> Vec<bool> {
    let [sz, sy, sx] = image.spacing();
    let [nz, ny, nx] = image.shape();
    let spacing = [sx, sy, sz];
    let count = [nx, ny, nz];
    // Along axis a the image box is [−s/2, (n − 1/2)·s]; a vertex is "at" the low (high) plane
    // when it lies below (above) the plane moved CROP_FACE_TOLERANCE voxels inwards.
    let low: [f64; 3] = std::array::from_fn(|a| (CROP_FACE_TOLERANCE - 0.5) * spacing[a]);
    let high: [f64; 3] = std::array::from_fn(|a| (count[a] as f64 - 0.5 - CROP_FACE_TOLERANCE) * spacing[a]);
    let x = mesh.vertices();
    mesh.triangles()
        .iter()
        .zip(mesh.materials())
        .map(|(tri, m)| {
            if m[0] != EXTERIOR || !is_cell(m[1]) {
                return false;
            }
            let p = tri.map(|v| x[v as usize]);
            (0..3).any(|a| {
                count[a] > 1 && (p.iter().all(|q| q[a] <= low[a]) || p.iter().all(|q| q[a] >= high[a]))
            })
        })
        .collect()
}

/// The mesh with the border treated as `mode` says: crop faces marked for [`BorderMode::Crop`],
/// unchanged for [`BorderMode::Medium`]. Also returns a finding for the warnings when cells are
/// cut ([`MultiMaterialMesh::cut_cells_finding`]: their number and labels, and what that means).
/// Fails when the image itself uses the reserved label [`OUTSIDE_IMAGE`].
pub fn apply_border(
    mesh: MultiMaterialMesh,
    image: &LabelImage,
    mode: BorderMode,
) -> Result<(MultiMaterialMesh, Option<crate::core::Warning>), BorderError> {
    if mesh.materials().iter().any(|m| m[1] == OUTSIDE_IMAGE) {
        return Err(BorderError::ReservedLabel { label: OUTSIDE_IMAGE });
    }
    if mode == BorderMode::Medium {
        return Ok((mesh, None));
    }
    let flags = crop_face_flags(&mesh, image);
    if !flags.contains(&true) {
        return Ok((mesh, None));
    }
    let mesh = mesh.with_crop_faces(&flags)?;
    let finding = mesh.cut_cells_finding();
    Ok((mesh, finding))
}
