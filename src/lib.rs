//! mechatlas: force atlases of embryos and cell aggregates.
//!
//! From a 3D instance segmentation (a label image: one integer label per voxel, `0` the
//! exterior medium) mechatlas builds a multimaterial surface mesh of the cells — with the native
//! Delaunay-watershed mesher ([`DwOptions`], SN §A.3) or the CGAL Mesh_3 baseline
//! ([`CgalParams`], feature `cgal`, SN §A.2) — and infers from the mesh's geometry the surface
//! tension of every interface (SN §B.1–B.2), the pressure of every cell (SN §B.3) and each
//! cell's stress tensor (SN eq. 53).
//!
//! Data flow: [`read_labels`] → [`mesh_image`] → [`MultiMaterialMesh`] → [`MeshGeometry`] →
//! [`infer`] ([`InferenceRequest`] → [`InferenceReport`]) → [`Atlas`] → [`write_mesh`], and a
//! picture of the atlas ([`render()`]). Each stage is a plain
//! function over plain data; the types a library user needs are re-exported here, and the modules
//! remain as namespaces for method developers.
//!
//! # Quickstart
//!
//! Read a label TIFF, mesh it, infer tensions and pressures, print them and write the atlas
//! (the same steps as `examples/quickstart.rs`; here the TIFF is first written from the
//! library's own phantom, an asymmetric doublet at equilibrium):
//!
//! ```
//! use mechatlas::{
//!     DwOptions, Field, InferenceRequest, MeshData, MeshGeometry, Mesher, infer, mesh_image,
//!     read_labels, write_mesh,
//! };
//! # let dir = std::env::temp_dir().join(format!("mechatlas-doc-quickstart-{}", std::process::id()));
//! # std::fs::create_dir_all(&dir)?;
//! # let phantom = mechatlas::image::phantoms::asymmetric_doublet_general([96, 96, 100], [1.0; 3], 30.0, 22.0, 36.0, 55.0)?;
//! # mechatlas::write_labels(&dir.join("labels.tif"), &phantom.image, true)?;
//! # let (labels, atlas) = (dir.join("labels.tif"), dir.join("atlas.vtp"));
//!
//! let image = read_labels(&labels, None)?; // voxel spacing from the file's metadata
//! let meshed = mesh_image(&image, &Mesher::Dw(DwOptions::default()))?;
//! let geometry = MeshGeometry::new(&meshed.mesh);
//! // Young–Dupré tensions from annulus angles at the voxel scale, variational pressures: what
//! // `mechatlas infer` does by default on a label image.
//! let request = InferenceRequest::for_label_image(image.spacing());
//! let (report, _stage_seconds) = infer(&geometry, &request)?;
//!
//! let Some(tensions) = report.tensions.as_ref().and_then(|t| t.first()) else { return Err("no tensions".into()) };
//! for (interface, tension) in tensions.values.iter() {
//!     println!("tension {interface} {tension:.4}");
//! }
//! if let Some(pressures) = &report.pressures {
//!     for (cell, pressure) in pressures.values.iter() {
//!         println!("pressure {cell} {pressure:.4} ({})", pressures.unit);
//!     }
//! }
//!
//! // The atlas: the mesh with each triangle's interface tension (0 where undetermined).
//! let tension = meshed.mesh.materials().iter().map(|&pair| tensions.get(pair).unwrap_or(0.0)).collect();
//! let field = Field::new("tension", 1, tension);
//! let data = MeshData { triangle_fields: vec![field], ..MeshData::from_mesh(meshed.mesh.clone()) };
//! write_mesh(&atlas, &data)?;
//! # assert_eq!(tensions.values.len(), 3);
//! # for (pair, truth) in &phantom.truth.tensions {
//! #     let got = tensions.get(*pair).expect("every interface determined");
//! #     assert!((got - truth).abs() / truth < 0.08, "{pair:?}: {got} vs {truth}");
//! # }
//! # std::fs::remove_dir_all(&dir)?;
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

#![deny(unsafe_code)]
#![warn(missing_docs)]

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
pub mod run;
pub mod sim;
pub mod study;
pub mod summary;
pub mod synth;

// The core vocabulary.
pub use crate::core::{EXTERIOR, Label, LabelPair};

// Label images.
pub use crate::image::{ImageError, LabelImage, read_labels, write_labels};

// Meshers: either one through `mesh_image`, with its options.
#[cfg(feature = "cgal")]
pub use crate::mesher::cgal::{CgalError, CgalParams};
pub use crate::mesher::dw::{DwError, DwOptions};
pub use crate::mesher::{MeshedImage, Mesher, MesherError, mesh_image};

// The mesh and its geometry.
pub use crate::geometry::{AngleEstimator, MeshGeometry};
pub use crate::mesh::{MeshError, MultiMaterialMesh};

// Inference.
pub use crate::inference::{
    InferenceError, InferenceReport, InferenceRequest, PressureMethod, PressureResult, TensionMethod, TensionResult,
    TensionsReport, infer,
};

// Mesh files.
pub use crate::io::{Field, IoError, MeshData, MeshFormat, read_mesh, write_mesh};

// Simulated foams (ground truth) and synthetic microscopy.
pub use crate::sim::{SceneSpec, SimError, SimulationResult, simulate};
pub use crate::synth::{
    Grid, GridSpec, MembraneSpec, OpticsSpec, SegmentSpec, SynthError, apply_optics, membrane_image, rasterise_labels,
    segment,
};

// The atlas (mesh + fields) and its picture.
pub use crate::atlas::Atlas;
pub use crate::render::{AtlasScene, Quantity, RenderError, RenderOptions, View, render};
