//! mechatlas: force atlases of embryos and cell aggregates.
//!
//! Data flow (DESIGN.md): label image → mesher (Delaunay-watershed or CGAL) →
//! [`mesh::MultiMaterialMesh`] → [`geometry`] → [`inference`] (tensions, pressures, stress) →
//! export ([`atlas`]) → pictures ([`render`]). Each stage is a plain function over plain data.

pub mod atlas;
pub mod core;
pub mod curves;
pub mod delaunay3;
pub mod geometry;
pub mod image;
pub mod inference;
pub mod io;
pub mod mesh;
pub mod mesher;
pub mod render;
pub mod sim;
pub mod study;
pub mod summary;
pub mod synth;

// The public API used by the Python bindings (`python/`): every name they need, at the root.
pub use atlas::Atlas;
pub use geometry::{AngleEstimator, MeshGeometry};
pub use image::{ImageError, LabelData, LabelImage, read_labels};
pub use inference::report::TensionsReport;
pub use inference::{InferenceError, InferenceReport, InferenceRequest, PressureMethod, TensionMethod, TensionResult, infer};
pub use io::{Field, IoError, MeshData, read_mesh, write_mesh};
pub use core::{Label, LabelPair};
pub use mesh::{MeshError, MultiMaterialMesh};
#[cfg(feature = "cgal")]
pub use mesher::cgal::CgalParams;
pub use mesher::dw::DwOptions;
pub use mesher::{MeshedImage, Mesher, MesherError, mesh_image};
pub use render::{AtlasScene, Quantity, RenderError, RenderOptions, View, render};
