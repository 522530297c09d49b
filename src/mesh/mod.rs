//! The multimaterial non-manifold triangle mesh shared by both meshers and everything downstream.
//!
//! Conventions (docs/design.md, "Conventions"):
//! - `vertices` are in **physical units**, axis order **(x, y, z)**, x along the last array axis of
//!   a (z, y, x) image: the vertex of voxel index (i, j, k) sits at (k·sx, j·sy, i·sz).
//! - `triangles[t]` holds three vertex indices; `materials[t] = [a, b]` with **a < b**, wound so
//!   that the right-hand normal `(x1 − x0) × (x2 − x0)` points **from a into b**.
//! - Label `0` is the exterior medium; every other label is a cell, except the reserved
//!   [`OUTSIDE_IMAGE`](crate::core::OUTSIDE_IMAGE) on the far side of a crop face (a face made by
//!   the image border, [`crop`]). Labels are kept as given.
//!
//! Connectivity (interfaces, cells, junction lines) lives in [`topology`] and never looks at
//! coordinates; it is computed once on first request and cached inside the mesh.

pub mod builders;
pub mod counts;
pub mod crop;
pub mod topology;
pub mod validate;
pub mod volume;

use std::sync::OnceLock;

use crate::core::Label;

pub use counts::MeshCounts;
pub use topology::{Cell, Interface, JunctionLine, JunctionPoint, Topology};
pub use validate::{ValidationReport, Violation};


/// Errors raised while building a mesh from raw arrays.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum MeshError {
    /// The triangle and material lists given to [`MultiMaterialMesh::new`] differ in length.
    #[error("triangles ({triangles}) and material pairs ({materials}) differ in number; one pair per triangle is required")]
    LengthMismatch {
        /// Number of triangles given.
        triangles: usize,
        /// Number of material pairs given.
        materials: usize,
    },
    /// A vertex coordinate is NaN or infinite.
    #[error("vertex {vertex} has a non-finite coordinate {coords:?}; coordinates must be finite numbers")]
    NonFiniteVertex {
        /// Index of the vertex.
        vertex: usize,
        /// Its coordinates `(x, y, z)`.
        coords: [f64; 3],
    },
    /// A triangle refers to a vertex index ≥ the vertex count.
    #[error("triangle {triangle} refers to vertex {index}, but the mesh has {vertices} vertices (indices 0..{vertices} are accepted)")]
    IndexOutOfRange {
        /// Index of the triangle.
        triangle: usize,
        /// The index it refers to (`u64` so that any input index fits).
        index: u64,
        /// Number of vertices.
        vertices: usize,
    },
    /// A triangle uses one vertex twice.
    #[error("triangle {triangle} repeats a vertex ({indices:?}); a triangle needs three distinct vertices")]
    RepeatedVertex {
        /// Index of the triangle.
        triangle: usize,
        /// Its three vertex indices.
        indices: [u32; 3],
    },
    /// A triangle has the same label on both sides.
    #[error("triangle {triangle} has the same material on both sides ({label}); an interface separates two different labels")]
    SameMaterial {
        /// Index of the triangle.
        triangle: usize,
        /// The label on both sides.
        label: Label,
    },
    /// More vertices than `u32` indices address (the count given).
    #[error("the mesh has {0} vertices; at most 2^32 − 1 are supported")]
    TooManyVertices(usize),
    /// [`MultiMaterialMesh::with_crop_faces`] got a flag list of the wrong length.
    #[error("{flags} crop-face flags for {triangles} triangles; one flag per triangle is required")]
    CropFlagCount {
        /// Number of flags given.
        flags: usize,
        /// Number of triangles of the mesh.
        triangles: usize,
    },
    /// A triangle flagged as a crop face does not separate the medium from a cell.
    #[error("triangle {triangle} is flagged as a crop face but separates {labels:?}; a crop face separates the medium 0 from a cell")]
    CropFaceNotExterior {
        /// The triangle's index.
        triangle: usize,
        /// Its material pair.
        labels: [Label; 2],
    },
}

/// A multimaterial triangle surface mesh (3D). See the module documentation for conventions.
///
/// Invariants established by [`MultiMaterialMesh::new`]: every index is in range, every
/// coordinate is finite, no triangle repeats a vertex, and every material pair is sorted
/// (`a < b`) with the winding adjusted so that the normal points from `a` into `b`.
/// Geometric and topological validity (closed cells, no degenerate or duplicate triangles) is
/// checked by [`MultiMaterialMesh::validate`].
#[derive(Debug)]
pub struct MultiMaterialMesh {
    vertices: Vec<[f64; 3]>,
    triangles: Vec<[u32; 3]>,
    materials: Vec<[Label; 2]>,
    topology: OnceLock<Topology>,
}

impl Clone for MultiMaterialMesh {
    fn clone(&self) -> Self {
        Self {
            vertices: self.vertices.clone(),
            triangles: self.triangles.clone(),
            materials: self.materials.clone(),
            topology: self.topology.clone(),
        }
    }
}

impl PartialEq for MultiMaterialMesh {
    fn eq(&self, other: &Self) -> bool {
        self.vertices == other.vertices
            && self.triangles == other.triangles
            && self.materials == other.materials
    }
}

impl MultiMaterialMesh {
    /// Builds a mesh from raw arrays, normalising every material pair to `a < b`.
    ///
    /// A triangle given with `[a, b]`, `a > b`, has its pair swapped **and** two of its vertices
    /// exchanged, so the geometry keeps meaning "normal from the first given label into the
    /// second". Fails with a [`MeshError`] on any index out of range, non-finite coordinate,
    /// repeated vertex or identical pair of labels.
    pub fn new(
        vertices: Vec<[f64; 3]>,
        mut triangles: Vec<[u32; 3]>,
        mut materials: Vec<[Label; 2]>,
    ) -> Result<Self, MeshError> {
        if triangles.len() != materials.len() {
            return Err(MeshError::LengthMismatch { triangles: triangles.len(), materials: materials.len() });
        }
        if vertices.len() >= u32::MAX as usize {
            return Err(MeshError::TooManyVertices(vertices.len()));
        }
        if let Some((vertex, coords)) =
            vertices.iter().enumerate().find(|(_, p)| !p.iter().all(|c| c.is_finite()))
        {
            return Err(MeshError::NonFiniteVertex { vertex, coords: *coords });
        }
        let n = vertices.len();
        for (t, (tri, mat)) in triangles.iter_mut().zip(materials.iter_mut()).enumerate() {
            if let Some(&index) = tri.iter().find(|&&i| i as usize >= n) {
                return Err(MeshError::IndexOutOfRange { triangle: t, index: index as u64, vertices: n });
            }
            if tri[0] == tri[1] || tri[1] == tri[2] || tri[0] == tri[2] {
                return Err(MeshError::RepeatedVertex { triangle: t, indices: *tri });
            }
            if mat[0] == mat[1] {
                return Err(MeshError::SameMaterial { triangle: t, label: mat[0] });
            }
            if mat[0] > mat[1] {
                mat.swap(0, 1);
                tri.swap(1, 2);
            }
        }
        Ok(Self { vertices, triangles, materials, topology: OnceLock::new() })
    }

    /// Vertex positions, physical units, (x, y, z).
    pub fn vertices(&self) -> &[[f64; 3]] {
        &self.vertices
    }
    /// Triangles as vertex index triples, wound so the normal points from `materials[t][0]` into `materials[t][1]`.
    pub fn triangles(&self) -> &[[u32; 3]] {
        &self.triangles
    }
    /// Material pair of each triangle, `a < b`.
    pub fn materials(&self) -> &[[Label; 2]] {
        &self.materials
    }
    /// Number of vertices.
    pub fn num_vertices(&self) -> usize {
        self.vertices.len()
    }
    /// Number of triangles.
    pub fn num_triangles(&self) -> usize {
        self.triangles.len()
    }

    /// The cached connectivity (computed on first call; never looks at coordinates).
    pub fn topology(&self) -> &Topology {
        self.topology.get_or_init(|| Topology::build(self.vertices.len(), &self.triangles, &self.materials))
    }

    /// The same connectivity with new vertex positions (a simulator step, a smoothing pass).
    /// The cached topology is kept, since it does not depend on coordinates.
    pub fn with_vertices(&self, vertices: Vec<[f64; 3]>) -> Result<Self, MeshError> {
        assert_eq!(vertices.len(), self.vertices.len(), "with_vertices keeps the vertex count");
        if let Some((vertex, coords)) =
            vertices.iter().enumerate().find(|(_, p)| !p.iter().all(|c| c.is_finite()))
        {
            return Err(MeshError::NonFiniteVertex { vertex, coords: *coords });
        }
        Ok(Self {
            vertices,
            triangles: self.triangles.clone(),
            materials: self.materials.clone(),
            topology: self.topology.clone(),
        })
    }

    /// Decomposes the mesh into its raw arrays.
    pub fn into_parts(self) -> (Vec<[f64; 3]>, Vec<[u32; 3]>, Vec<[Label; 2]>) {
        (self.vertices, self.triangles, self.materials)
    }

    /// Checks every invariant of docs/design.md and reports each violation found.
    pub fn validate(&self) -> ValidationReport {
        validate::validate(self)
    }

    /// Drops vertices no triangle uses, renumbering the rest in their original order.
    pub fn without_unused_vertices(self) -> Self {
        let mut used = vec![u32::MAX; self.vertices.len()];
        for tri in &self.triangles {
            for &v in tri {
                used[v as usize] = 0;
            }
        }
        let mut vertices = Vec::new();
        for (i, slot) in used.iter_mut().enumerate() {
            if *slot == 0 {
                *slot = vertices.len() as u32;
                vertices.push(self.vertices[i]);
            }
        }
        let triangles = self.triangles.iter().map(|t| t.map(|v| used[v as usize])).collect();
        Self { vertices, triangles, materials: self.materials, topology: OnceLock::new() }
    }
}
