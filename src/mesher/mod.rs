//! Meshers: label image → [`MultiMaterialMesh`](crate::mesh::MultiMaterialMesh).
//! `dw` is the native Delaunay-watershed mesher; `cgal` (feature `cgal`, GPL) is the CGAL Mesh_3
//! baseline. Both return the same mesh type with the same conventions.

#[cfg(feature = "cgal")]
pub mod cgal;
pub mod dw;
