//! Meshers: label image → [`MultiMaterialMesh`]. `dw` is the native Delaunay-watershed mesher;
//! `cgal` (feature `cgal`, GPL) is the CGAL Mesh_3 baseline. Both return the same mesh type with
//! the same conventions; [`mesh_image`] runs either and reports per-stage timings uniformly.

#[cfg(feature = "cgal")]
pub mod cgal;
pub mod dw;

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
    /// `"dw"` or `"cgal"`.
    pub fn name(&self) -> &'static str {
        match self {
            Mesher::Dw(_) => "dw",
            #[cfg(feature = "cgal")]
            Mesher::Cgal(_) => "cgal",
        }
    }
}

/// A meshed 3D image: the mesh, wall seconds per stage (in order), non-fatal findings.
#[derive(Debug, Clone)]
pub struct MeshedImage {
    pub mesh: MultiMaterialMesh,
    pub timings: Vec<(String, f64)>,
    pub warnings: Vec<String>,
}

/// Errors of [`mesh_image`].
#[derive(Debug, thiserror::Error)]
pub enum MesherError {
    #[error(transparent)]
    Dw(#[from] dw::DwError),
    #[cfg(feature = "cgal")]
    #[error(transparent)]
    Cgal(#[from] cgal::CgalError),
    #[error("the image is 2D; surface meshes need a 3D image (2D images give curves: mechatlas::mesher::dw::mesh_2d)")]
    NotThreeD,
}

/// Meshes a 3D label image with the chosen mesher.
pub fn mesh_image(image: &LabelImage, mesher: &Mesher) -> Result<MeshedImage, MesherError> {
    if image.dims != 3 {
        return Err(MesherError::NotThreeD);
    }
    match mesher {
        Mesher::Dw(options) => {
            let out = dw::mesh_3d(image, options)?;
            let timings = out.timings.0.iter().map(|(k, v)| (k.to_string(), *v)).collect();
            Ok(MeshedImage { mesh: out.mesh, timings, warnings: out.warnings })
        }
        #[cfg(feature = "cgal")]
        Mesher::Cgal(params) => {
            let out = cgal::mesh_labels(image, params)?;
            let t = &out.timings;
            let timings = [
                ("image", t.image),
                ("features", t.features),
                ("domain", t.domain),
                ("init", t.init),
                ("refine", t.refine),
                ("extract", t.extract),
                ("convert", t.convert),
            ]
            .into_iter()
            .map(|(k, v)| (k.to_string(), v))
            .collect();
            Ok(MeshedImage { mesh: out.mesh, timings, warnings: out.warnings })
        }
    }
}
