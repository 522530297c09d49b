//! The 2D twin of the multimaterial mesh: polygonal curves between materials in the plane.
//!
//! Conventions: `vertices` are physical `(x, y)`, x along the last array axis of a `(y, x)` image
//! (pixel `(j, k)` sits at `(k·sx, j·sy)`); `edges[e]` is a vertex pair and `materials[e] = [a, b]`
//! with **a < b**, oriented so that the right-hand normal of the edge — the direction `d = p1 − p0`
//! turned clockwise, `(d.y, −d.x)` — points **from a into b**. Cell `a` therefore lies to the left
//! of its edges and is traversed counter-clockwise. Label `0` is the exterior medium.
//!
//! Connectivity (interfaces, cells, junction points, interface chains) lives in [`topology`] and
//! never looks at coordinates; it is computed once on first request and cached inside the curves.
//! Lengths, areas, angles, curvature, their vertex gradients and the Gram blocks of SN §B.4.3 are
//! in [`geometry`]; invariants are checked by [`validate`]. Curvature is positive when an
//! interface bulges into its `b` side, so the 2D Laplace law reads `p_a − p_b = γ_ab κ_ab`.

pub mod geometry;
pub mod topology;
pub mod validate;

use std::sync::OnceLock;

use crate::core::Label;
pub use topology::{Cell, Interface, InterfaceChain, JunctionPoint, Topology};
pub use validate::{ValidationReport, Violation};

/// Errors raised while building curves from raw arrays.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum CurvesError {
    /// The edge and material lists given to [`MultiMaterialCurves::new`] differ in length.
    #[error("edges ({edges}) and material pairs ({materials}) differ in number; one pair per edge is required")]
    LengthMismatch {
        /// Number of edges given.
        edges: usize,
        /// Number of material pairs given.
        materials: usize,
    },
    /// A vertex coordinate is NaN or infinite.
    #[error("vertex {vertex} has a non-finite coordinate {coords:?}; coordinates must be finite numbers")]
    NonFiniteVertex {
        /// Index of the vertex.
        vertex: usize,
        /// Its coordinates `(x, y)`.
        coords: [f64; 2],
    },
    /// An edge refers to a vertex index ≥ the vertex count.
    #[error("edge {edge} refers to vertex {index}, but there are {vertices} vertices (indices 0..{vertices} are accepted)")]
    IndexOutOfRange {
        /// Index of the edge.
        edge: usize,
        /// The index it refers to (`u64` so that any input index fits).
        index: u64,
        /// Number of vertices.
        vertices: usize,
    },
    /// An edge joins a vertex to itself.
    #[error("edge {edge} joins vertex {vertex} to itself; an edge needs two distinct vertices")]
    RepeatedVertex {
        /// Index of the edge.
        edge: usize,
        /// The vertex it joins to itself.
        vertex: u32,
    },
    /// An edge has the same label on both sides.
    #[error("edge {edge} has the same material on both sides ({label}); an interface separates two different labels")]
    SameMaterial {
        /// Index of the edge.
        edge: usize,
        /// The label on both sides.
        label: Label,
    },
    /// More vertices than `u32` indices address (the count given).
    #[error("the curves have {0} vertices; at most 2^32 − 1 are supported")]
    TooManyVertices(usize),
    /// More edges than 2³¹ − 1 (the count given).
    #[error("the curves have {0} edges; at most 2^31 − 1 are supported")]
    TooManyEdges(usize),
    /// New vertex positions do not match the vertex count of the curves.
    #[error("{given} vertices were given to replace {expected}; new positions must keep the vertex count")]
    VertexCountChanged {
        /// Number of vertices of the curves.
        expected: usize,
        /// Number of positions given.
        given: usize,
    },
}

/// Multimaterial curves in 2D (see the module documentation for conventions).
///
/// Invariants established by [`MultiMaterialCurves::new`]: every index is in range, every
/// coordinate is finite, no edge joins a vertex to itself, and every material pair is sorted
/// (`a < b`) with the edge direction adjusted so that the right-hand normal points from `a` into
/// `b`. Closed cells, positive areas, no zero-length or duplicate edges are checked by
/// [`MultiMaterialCurves::validate`].
#[derive(Debug)]
pub struct MultiMaterialCurves {
    vertices: Vec<[f64; 2]>,
    edges: Vec<[u32; 2]>,
    materials: Vec<[Label; 2]>,
    topology: OnceLock<Topology>,
}

impl Clone for MultiMaterialCurves {
    fn clone(&self) -> Self {
        Self {
            vertices: self.vertices.clone(),
            edges: self.edges.clone(),
            materials: self.materials.clone(),
            topology: self.topology.clone(),
        }
    }
}

/// Equality of the data; whether the topology cache is filled does not matter.
impl PartialEq for MultiMaterialCurves {
    fn eq(&self, other: &Self) -> bool {
        self.vertices == other.vertices && self.edges == other.edges && self.materials == other.materials
    }
}

impl MultiMaterialCurves {
    /// Builds curves from raw arrays; a pair given as `[a, b]` with `a > b` is swapped and its edge
    /// reversed, so the normal keeps pointing from the first given label into the second.
    ///
    /// Fails with a [`CurvesError`] on any index out of range, non-finite coordinate, edge joining
    /// a vertex to itself, identical pair of labels, or a count beyond the u32 index range.
    pub fn new(
        vertices: Vec<[f64; 2]>,
        mut edges: Vec<[u32; 2]>,
        mut materials: Vec<[Label; 2]>,
    ) -> Result<Self, CurvesError> {
        if edges.len() != materials.len() {
            return Err(CurvesError::LengthMismatch { edges: edges.len(), materials: materials.len() });
        }
        // Indices, and the vertex → edge incidence (two entries per edge), are stored as u32.
        if vertices.len() >= u32::MAX as usize {
            return Err(CurvesError::TooManyVertices(vertices.len()));
        }
        if edges.len() > (u32::MAX / 2) as usize {
            return Err(CurvesError::TooManyEdges(edges.len()));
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
        Ok(Self { vertices, edges, materials, topology: OnceLock::new() })
    }
    /// Vertex positions, physical units, (x, y).
    pub fn vertices(&self) -> &[[f64; 2]] {
        &self.vertices
    }
    /// Edges as vertex pairs, directed so the right-hand normal points from `materials[e][0]` into `materials[e][1]`.
    pub fn edges(&self) -> &[[u32; 2]] {
        &self.edges
    }
    /// Material pair of each edge, `a < b`.
    pub fn materials(&self) -> &[[Label; 2]] {
        &self.materials
    }
    /// Number of vertices.
    pub fn num_vertices(&self) -> usize {
        self.vertices.len()
    }
    /// Number of edges.
    pub fn num_edges(&self) -> usize {
        self.edges.len()
    }

    /// The cached connectivity (computed on first call; never looks at coordinates).
    pub fn topology(&self) -> &Topology {
        self.topology.get_or_init(|| Topology::build(self.vertices.len(), &self.edges, &self.materials))
    }

    /// The same connectivity with new vertex positions (a simulation step, a finite-difference
    /// probe). The cached topology is kept, since it does not depend on coordinates.
    pub fn with_vertices(&self, vertices: Vec<[f64; 2]>) -> Result<Self, CurvesError> {
        if vertices.len() != self.vertices.len() {
            return Err(CurvesError::VertexCountChanged { expected: self.vertices.len(), given: vertices.len() });
        }
        if let Some((vertex, coords)) =
            vertices.iter().enumerate().find(|(_, p)| !p.iter().all(|c| c.is_finite()))
        {
            return Err(CurvesError::NonFiniteVertex { vertex, coords: *coords });
        }
        Ok(Self {
            vertices,
            edges: self.edges.clone(),
            materials: self.materials.clone(),
            topology: self.topology.clone(),
        })
    }

    /// Decomposes the curves into their raw arrays.
    pub fn into_parts(self) -> (Vec<[f64; 2]>, Vec<[u32; 2]>, Vec<[Label; 2]>) {
        (self.vertices, self.edges, self.materials)
    }

    /// Checks every invariant (closed, positively oriented cells; no zero-length or duplicate
    /// edges) and reports each violation found.
    pub fn validate(&self) -> ValidationReport {
        validate::validate(self)
    }
}
