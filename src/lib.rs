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
