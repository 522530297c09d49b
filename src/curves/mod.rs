//! The 2D twin of the multimaterial mesh: polygonal curves between materials in the plane.
//!
//! Conventions: `vertices` are physical `(x, y)`, x along the last array axis of a `(y, x)` image
//! (pixel `(j, k)` sits at `(k·sx, j·sy)`); `edges[e]` is a vertex pair and `materials[e] = [a, b]`
//! with **a < b**, oriented so that the right-hand normal of the edge — the direction `d = p1 − p0`
//! turned clockwise, `(d.y, −d.x)` — points **from a into b**. Cell `a` therefore lies to the left
//! of its edges and is traversed counter-clockwise. Label `0` is the exterior medium.

use crate::mesh::Label;

/// Errors raised while building curves from raw arrays.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum CurvesError {
    #[error("edges ({edges}) and material pairs ({materials}) differ in number; one pair per edge is required")]
    LengthMismatch { edges: usize, materials: usize },
    #[error("vertex {vertex} has a non-finite coordinate {coords:?}; coordinates must be finite numbers")]
    NonFiniteVertex { vertex: usize, coords: [f64; 2] },
    #[error("edge {edge} refers to vertex {index}, but there are {vertices} vertices (indices 0..{vertices} are accepted)")]
    IndexOutOfRange { edge: usize, index: u64, vertices: usize },
    #[error("edge {edge} joins vertex {vertex} to itself; an edge needs two distinct vertices")]
    RepeatedVertex { edge: usize, vertex: u32 },
    #[error("edge {edge} has the same material on both sides ({label}); an interface separates two different labels")]
    SameMaterial { edge: usize, label: Label },
}

/// Multimaterial curves in 2D (see the module documentation for conventions).
#[derive(Debug, Clone, PartialEq)]
pub struct MultiMaterialCurves {
    vertices: Vec<[f64; 2]>,
    edges: Vec<[u32; 2]>,
    materials: Vec<[Label; 2]>,
}

impl MultiMaterialCurves {
    /// Builds curves from raw arrays; a pair given as `[a, b]` with `a > b` is swapped and its edge
    /// reversed, so the normal keeps pointing from the first given label into the second.
    pub fn new(
        vertices: Vec<[f64; 2]>,
        mut edges: Vec<[u32; 2]>,
        mut materials: Vec<[Label; 2]>,
    ) -> Result<Self, CurvesError> {
        if edges.len() != materials.len() {
            return Err(CurvesError::LengthMismatch { edges: edges.len(), materials: materials.len() });
        }
        if let Some((vertex, coords)) =
            vertices.iter().enumerate().find(|(_, p)| !p.iter().all(|c| c.is_finite()))
        {
            return Err(CurvesError::NonFiniteVertex { vertex, coords: *coords });
        }
        let n = vertices.len();
        for (e, (edge, mat)) in edges.iter_mut().zip(materials.iter_mut()).enumerate() {
            if let Some(&index) = edge.iter().find(|&&i| i as usize >= n) {
                return Err(CurvesError::IndexOutOfRange { edge: e, index: index as u64, vertices: n });
            }
            if edge[0] == edge[1] {
                return Err(CurvesError::RepeatedVertex { edge: e, vertex: edge[0] });
            }
            if mat[0] == mat[1] {
                return Err(CurvesError::SameMaterial { edge: e, label: mat[0] });
            }
            if mat[0] > mat[1] {
                mat.swap(0, 1);
                edge.swap(0, 1);
            }
        }
        Ok(Self { vertices, edges, materials })
    }
    pub fn vertices(&self) -> &[[f64; 2]] {
        &self.vertices
    }
    pub fn edges(&self) -> &[[u32; 2]] {
        &self.edges
    }
    pub fn materials(&self) -> &[[Label; 2]] {
        &self.materials
    }
}
