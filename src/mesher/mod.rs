//! Meshers: label image → [`MultiMaterialMesh`]. `dw` is the native Delaunay-watershed mesher;
//! `cgal` (feature `cgal`, GPL) is the CGAL Mesh_3 baseline. Both return the same mesh type with
//! the same conventions; [`mesh_image`] runs either, marks the crop faces the image border made
//! ([`border`]) and reports per-stage timings uniformly.
//! [`report`] checks a mesh against its label image (volumes, contacts, self-intersections,
//! non-manifold edges).

pub mod border;
#[cfg(feature = "cgal")]
pub mod cgal;
pub mod dw;
pub mod report;

pub use border::BorderMode;

use crate::core::{StageTimings, Warning};
use crate::image::LabelImage;
use crate::mesh::MultiMaterialMesh;

/// Which mesher, with its options.
#[derive(Debug, Clone)]
pub enum Mesher {
    /// The native Delaunay-watershed mesher (SN §A.3).
    Dw(dw::DwOptions),
    /// The CGAL Mesh_3 baseline (SN §A.2).
    #[cfg(feature = "cgal")]
    Cgal(cgal::CgalParams),
}

impl Mesher {
    /// Which mesher this is.
    pub fn kind(&self) -> MesherKind {
        match self {
            Mesher::Dw(_) => MesherKind::Dw,
            #[cfg(feature = "cgal")]
            Mesher::Cgal(_) => MesherKind::Cgal,
        }
    }

    /// `"dw"` or `"cgal"` ([`MesherKind::as_str`]).
    pub fn name(&self) -> &'static str {
        self.kind().as_str()
    }
}

/// The name of a mesher, as the command line, reports and study files spell it: `dw` or `cgal`.
/// Both names exist in every build; whether CGAL can run depends on the `cgal` feature.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum MesherKind {
    /// The native Delaunay-watershed mesher (SN §A.3).
    Dw,
    /// The CGAL Mesh_3 baseline (SN §A.2; feature `cgal`).
    Cgal,
}

impl MesherKind {
    /// Every mesher, in the order the command line lists them.
    pub const ALL: [MesherKind; 2] = [MesherKind::Dw, MesherKind::Cgal];

    /// `"dw"` or `"cgal"`.
    pub fn as_str(self) -> &'static str {
        match self {
            MesherKind::Dw => "dw",
            MesherKind::Cgal => "cgal",
        }
    }

    /// One line on what the mesher is (the command line's help for the name).
    pub fn description(self) -> &'static str {
        match self {
            MesherKind::Dw => "Native Delaunay-watershed (SN §A.3)",
            MesherKind::Cgal => "CGAL Mesh_3 baseline (SN §A.2; feature `cgal`)",
        }
    }
}

impl std::fmt::Display for MesherKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// A mesher name other than `dw` and `cgal`.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown mesher `{0}` (expected dw or cgal)")]
pub struct UnknownMesher(pub String);

impl std::str::FromStr for MesherKind {
    type Err = UnknownMesher;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        MesherKind::ALL.into_iter().find(|k| k.as_str() == s).ok_or_else(|| UnknownMesher(s.to_string()))
    }
}

/// A meshed 3D image: the mesh, wall seconds per stage (in order, named by the mesher), non-fatal
/// findings.
#[derive(Debug, Clone)]
pub struct MeshedImage {
    /// The multimaterial surface mesh.
    pub mesh: MultiMaterialMesh,
    /// Wall seconds per stage, in order, named by the mesher.
    pub timings: StageTimings,
    /// The mesher's non-fatal findings (stage not set: callers attribute them, e.g. `"mesh"`).
    pub warnings: Vec<Warning>,
}

/// Errors of [`mesh_image`].
#[derive(Debug, thiserror::Error)]
pub enum MesherError {
    /// The Delaunay-watershed mesher failed.
    #[error(transparent)]
    Dw(#[from] dw::DwError),
    /// The CGAL mesher failed.
    #[cfg(feature = "cgal")]
    #[error(transparent)]
    Cgal(#[from] cgal::CgalError),
    /// The image is 2D: [`mesh_image`] makes surface meshes only.
    #[error("the image is 2D; surface meshes need a 3D image (2D images give curves: mechatlas::mesher::dw::mesh_2d)")]
    NotThreeD,
    /// Marking the crop faces failed ([`border::apply_border`]).
    #[error(transparent)]
    Border(#[from] border::BorderError),
}

/// Meshes a 3D label image with the chosen mesher, the image border cutting the cells that
/// reach it ([`BorderMode::Crop`], the default: see [`mesh_image_with_border`]).
pub fn mesh_image(image: &LabelImage, mesher: &Mesher) -> Result<MeshedImage, MesherError> {
    mesh_image_with_border(image, mesher, BorderMode::default())
}

/// Meshes a 3D label image with the chosen mesher, then treats the faces on the image box as
/// `border` says ([`border::apply_border`]: crop faces for [`BorderMode::Crop`]; the cut cells
/// are named in the warnings). The marking is timed as the stage `border`.
pub fn mesh_image_with_border(image: &LabelImage, mesher: &Mesher, border: BorderMode) -> Result<MeshedImage, MesherError> {
    if image.dims() != 3 {
        return Err(MesherError::NotThreeD);
    }
    let mut meshed = match mesher {
        Mesher::Dw(options) => {
            let out = dw::mesh_3d(image, options)?;
            MeshedImage { mesh: out.mesh, timings: out.timings, warnings: out.warnings }
        }
        #[cfg(feature = "cgal")]
        Mesher::Cgal(params) => {
            let out = cgal::mesh_labels(image, params)?;
            MeshedImage { mesh: out.mesh, timings: out.timings, warnings: out.warnings }
        }
    };
    let clock = std::time::Instant::now();
    let (mesh, finding) = border::apply_border(meshed.mesh, image, border)?;
    meshed.mesh = mesh;
    meshed.warnings.extend(finding);
    meshed.timings.push("border", clock.elapsed().as_secs_f64());
    Ok(meshed)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mesher_names_parse_and_print() {
        assert_eq!("dw".parse::<MesherKind>(), Ok(MesherKind::Dw));
        assert_eq!("cgal".parse::<MesherKind>(), Ok(MesherKind::Cgal));
        assert_eq!("DW".parse::<MesherKind>(), Err(UnknownMesher("DW".into())));
        assert_eq!(MesherKind::Dw.to_string(), "dw");
        assert_eq!(MesherKind::Cgal.to_string(), "cgal");
        assert_eq!(Mesher::Dw(dw::DwOptions::default()).name(), "dw");
    }
}
