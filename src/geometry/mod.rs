//! Discrete geometry of a multimaterial mesh (SN §A.4): triangle areas and normals, interface
//! areas, cell volumes, junction-line lengths, contact angles, mean curvature, their vertex
//! gradients, the membrane tensors of SN §D and the Gram blocks of SN §B.4.3.
//!
//! [`MeshGeometry`] is the geometry of a connectivity at given vertex positions (geometry-central's
//! `VertexPositionGeometry`): the mesh supplies the triangles and topology, the positions are its
//! own ([`MeshGeometry::new`]) or any others ([`MeshGeometry::at`], e.g. a trial step of the
//! simulator). Each quantity is computed once, on first request, and cached ("quantities as
//! cached properties"): a caller that only needs contact angles never pays for curvature or
//! gradients. All arithmetic is `f64`. Every parallel
//! reduction has a fixed chunking, so results are bit-identical for any thread count.

pub mod angles;
pub mod annulus_angles;
pub mod curvature;
pub mod gradients;
pub mod gram;

use crate::mesh::volume::{SUM_CHUNK, volume_partial};
use crate::mesh::{Cell, MultiMaterialMesh};
use rayon::prelude::*;
use std::sync::OnceLock;
use crate::core::vector::*;

pub use angles::{AngleEstimator, EdgeAngles, LineAngles};
pub use curvature::{InterfaceCurvature, VertexCurvature};
pub use gradients::{VertexGradients, VolumeOrigin};
pub use gram::GramBlocks;

pub use crate::core::vector::triangle_normal;

/// Area of triangle `(a, b, c)`: `A = ½ |N|` (SN eq. 3).
#[inline]
pub fn triangle_area(a: [f64; 3], b: [f64; 3], c: [f64; 3]) -> f64 {
    0.5 * norm(triangle_normal(a, b, c))
}

/// Gradient of the area of triangle `(x_α, x_β, x_γ)` with respect to each of its vertices
/// (SN eq. 4): `∂A/∂x_α = ½ n × (x_γ − x_β)` and cyclically, `n` the unit normal.
/// Zero for a degenerate triangle.
#[inline]
pub fn triangle_area_gradient(a: [f64; 3], b: [f64; 3], c: [f64; 3]) -> [[f64; 3]; 3] {
    let n = normalize(triangle_normal(a, b, c));
    [
        scale(cross(n, sub(c, b)), 0.5),
        scale(cross(n, sub(a, c)), 0.5),
        scale(cross(n, sub(b, a)), 0.5),
    ]
}

/// Triangles per parallel task of the per-triangle passes: big enough that scheduling is
/// negligible next to the work, small enough to balance two to a few dozen threads.
const TRIANGLE_CHUNK: usize = 1 << 13;

/// Vertices per parallel task of the per-vertex passes (same reasoning as [`TRIANGLE_CHUNK`]).
const VERTEX_CHUNK: usize = 1 << 11;

/// Geometry of one mesh's connectivity at one set of vertex positions, each quantity computed on
/// first request and cached.
///
/// Indices follow the mesh's [`Topology`](crate::mesh::Topology): interface `m` is
/// `topology().interfaces[m]`, cell `k` is `topology().cells[k]`, line `l` is
/// `topology().lines[l]`.
pub struct MeshGeometry<'m> {
    mesh: &'m MultiMaterialMesh,
    /// One position per vertex of `mesh`.
    positions: &'m [[f64; 3]],
    triangle_normals: OnceLock<Vec<[f64; 3]>>,
    triangle_areas: OnceLock<Vec<f64>>,
    interface_areas: OnceLock<Vec<f64>>,
    cell_volumes: OnceLock<Vec<f64>>,
    line_lengths: OnceLock<Vec<f64>>,
    edge_angles: OnceLock<Vec<EdgeAngles>>,
    line_angles: OnceLock<Vec<LineAngles>>,
    area_gradients: OnceLock<VertexGradients>,
    volume_gradients: OnceLock<VertexGradients>,
    length_gradients: OnceLock<VertexGradients>,
    curvature: OnceLock<(Vec<VertexCurvature>, Vec<InterfaceCurvature>)>,
    membrane_tensors: OnceLock<Vec<[[f64; 3]; 3]>>,
    gram: OnceLock<GramBlocks>,
}

impl<'m> MeshGeometry<'m> {
    /// The geometry of `mesh` at its own vertex positions.
    pub fn new(mesh: &'m MultiMaterialMesh) -> Self {
        Self::at(mesh, mesh.vertices())
    }

    /// The geometry of `mesh`'s connectivity at `positions`, one per vertex of `mesh` (for
    /// example a trial step of a descent). Panics if the counts differ: positions belong to a
    /// connectivity by construction, so a mismatch is a programming error, not bad input.
    pub fn at(mesh: &'m MultiMaterialMesh, positions: &'m [[f64; 3]]) -> Self {
        assert_eq!(positions.len(), mesh.num_vertices(), "one position per mesh vertex");
        Self {
            mesh,
            positions,
            triangle_normals: OnceLock::new(),
            triangle_areas: OnceLock::new(),
            interface_areas: OnceLock::new(),
            cell_volumes: OnceLock::new(),
            line_lengths: OnceLock::new(),
            edge_angles: OnceLock::new(),
            line_angles: OnceLock::new(),
            area_gradients: OnceLock::new(),
            volume_gradients: OnceLock::new(),
            length_gradients: OnceLock::new(),
            curvature: OnceLock::new(),
            membrane_tensors: OnceLock::new(),
            gram: OnceLock::new(),
        }
    }

    /// The mesh whose connectivity this geometry evaluates.
    pub fn mesh(&self) -> &'m MultiMaterialMesh {
        self.mesh
    }

    /// The vertex positions this geometry evaluates (the mesh's own for [`MeshGeometry::new`]).
    pub fn positions(&self) -> &'m [[f64; 3]] {
        self.positions
    }

    /// Non-unit normal `N_t` of every triangle (SN eq. 2), pointing from `a` into `b`.
    pub fn triangle_normals(&self) -> &[[f64; 3]] {
        self.triangle_normals.get_or_init(|| {
            let x = self.positions;
            self.mesh
                .triangles()
                .par_iter()
                .with_min_len(TRIANGLE_CHUNK)
                .map(|&[a, b, c]| triangle_normal(x[a as usize], x[b as usize], x[c as usize]))
                .collect()
        })
    }

    /// Area of every triangle (SN eq. 3). Computed in the same pass as the normals when those
    /// are not cached yet (each triangle's vertices are read once for both).
    pub fn triangle_areas(&self) -> &[f64] {
        self.triangle_areas.get_or_init(|| {
            if let Some(normals) = self.triangle_normals.get() {
                return normals.par_iter().with_min_len(TRIANGLE_CHUNK).map(|n| 0.5 * norm(*n)).collect();
            }
            let x = self.positions;
            let (normals, areas): (Vec<[f64; 3]>, Vec<f64>) = self
                .mesh
                .triangles()
                .par_iter()
                .with_min_len(TRIANGLE_CHUNK)
                .map(|&[a, b, c]| {
                    let n = triangle_normal(x[a as usize], x[b as usize], x[c as usize]);
                    (n, 0.5 * norm(n))
                })
                .unzip();
            // Another thread may have cached the (identical) normals meanwhile.
            let _ = self.triangle_normals.set(normals);
            areas
        })
    }

    /// Area of every interface, `𝒜_m = Σ_{t∈m} A_t` (SN eq. 1).
    pub fn interface_areas(&self) -> &[f64] {
        self.interface_areas.get_or_init(|| {
            let areas = self.triangle_areas();
            self.mesh
                .topology()
                .interfaces
                .par_iter()
                .map(|i| {
                    let partials: Vec<f64> = i
                        .triangles
                        .par_chunks(SUM_CHUNK)
                        .map(|c| c.iter().fold(0.0, |a, &t| a + areas[t as usize]))
                        .collect();
                    partials.into_iter().fold(0.0, |a, p| a + p)
                })
                .collect()
        })
    }

    /// Volume of every cell (SN eq. 6).
    pub fn cell_volumes(&self) -> &[f64] {
        self.cell_volumes.get_or_init(|| {
            let (x, tris) = (self.positions, self.mesh.triangles());
            // cell_volume_at's partial sums, computed in parallel and added in the same order.
            self.mesh
                .topology()
                .cells
                .par_iter()
                .map(|cell| {
                    let Some(&first) = cell.triangles.first() else { return 0.0 };
                    let o = x[tris[first as usize][0] as usize];
                    let partials: Vec<f64> = cell
                        .triangles
                        .par_chunks(SUM_CHUNK)
                        .zip(cell.reversed.par_chunks(SUM_CHUNK))
                        .map(|(t, r)| volume_partial(x, tris, o, t, r))
                        .collect();
                    partials.into_iter().fold(0.0, |v, p| v + p) / 6.0
                })
                .collect()
        })
    }

    /// Length of every junction line, `ℒ = Σ |x_α − x_β|` over its edges (SN eq. 8).
    pub fn line_lengths(&self) -> &[f64] {
        self.line_lengths.get_or_init(|| {
            let topo = self.mesh.topology();
            let x = self.positions;
            topo.lines
                .par_iter()
                .map(|l| {
                    l.edges
                        .iter()
                        .map(|&e| {
                            let [u, v] = topo.edges[e as usize];
                            norm(sub(x[u as usize], x[v as usize]))
                        })
                        .sum()
                })
                .collect()
        })
    }

    /// Mean length of the mesh's edges, `h̄ = Σ_e |x_u − x_v| / #edges` (0 without edges): the
    /// length scale of the simulator's force residual and remeshing.
    pub fn mean_edge_length(&self) -> f64 {
        let edges = &self.mesh.topology().edges;
        if edges.is_empty() {
            return 0.0;
        }
        let x = self.positions;
        let s: f64 = edges.iter().map(|[u, v]| norm(sub(x[*u as usize], x[*v as usize]))).sum();
        s / edges.len() as f64
    }

    /// `∇_α Σ_t w_t A_t = Σ_{t∋α} w_t ½ n_t × (x_γ − x_β)` at every vertex α (SN eq. 4, with
    /// `(α, β, γ)` in winding order and `n_t` the unit normal), for one weight `w_t` per triangle:
    /// the gradient of a surface energy `Σ_m γ_m 𝒜_m` (SN eq. 12) when `w_t` is the tension of
    /// triangle t's interface. Each vertex sums from zero over its triangles in ascending order.
    pub fn weighted_area_gradient(&self, weights: &[f64]) -> Vec<[f64; 3]> {
        let topo = self.mesh.topology();
        let (x, tris, normals) = (self.positions, self.mesh.triangles(), self.triangle_normals());
        (0..self.mesh.num_vertices() as u32)
            .into_par_iter()
            .with_min_len(VERTEX_CHUNK)
            .map(|v| {
                let mut g = [0.0; 3];
                for &t in topo.vertex_triangles(v) {
                    let (b, c) = gradients::others(tris[t as usize], v);
                    let n = normalize(normals[t as usize]);
                    g = add(g, scale(cross(n, sub(x[c as usize], x[b as usize])), 0.5 * weights[t as usize]));
                }
                g
            })
            .collect()
    }

    /// Region angles around every junction edge (SN eq. 10), in the order of
    /// `topology().junction_edges`.
    pub fn edge_angles(&self) -> &[EdgeAngles] {
        self.edge_angles.get_or_init(|| angles::junction_edge_angles(self.mesh, self.positions))
    }

    /// Per-line mean region angles (plain and length-weighted), one entry per junction line.
    pub fn line_angles(&self) -> &[LineAngles] {
        self.line_angles.get_or_init(|| angles::line_angles(self.mesh, self.positions, self.edge_angles()))
    }

    /// `∂𝒜_m/∂x_α` for every vertex α and interface m (SN eq. 1, 4); quantity = interface index.
    pub fn area_gradients(&self) -> &VertexGradients {
        self.area_gradients.get_or_init(|| gradients::interface_area_gradients(self.mesh, self.positions, self.triangle_normals(), self.triangle_areas()))
    }

    /// `∂𝒱_k/∂x_α` for every vertex α and cell k (SN eq. 7), about the bounding-box centre;
    /// quantity = cell index.
    pub fn volume_gradients(&self) -> &VertexGradients {
        self.volume_gradients.get_or_init(|| self.volume_gradients_about(VolumeOrigin::BoundingBoxCentre))
    }

    /// [`MeshGeometry::volume_gradients`] about the chosen origin, computed afresh and owned by
    /// the caller (who may project them in place, as the simulator does).
    pub fn volume_gradients_about(&self, origin: VolumeOrigin) -> VertexGradients {
        let normals = match origin {
            VolumeOrigin::EachVertex => self.triangle_normals(),
            VolumeOrigin::BoundingBoxCentre => &[],
        };
        gradients::cell_volume_gradients(self.mesh, self.positions, normals, origin)
    }

    /// `∂ℒ_l/∂x_α` for every vertex α and junction line l (SN eq. 9); quantity = line index.
    pub fn length_gradients(&self) -> &VertexGradients {
        self.length_gradients.get_or_init(|| gradients::line_length_gradients(self.mesh, self.positions))
    }

    /// Mean curvature at every (vertex, interface) pair off the junctions, from the cotangent
    /// formula (SN eq. 11) normalised by the mixed Voronoi area. See [`curvature`].
    pub fn vertex_curvatures(&self) -> &[VertexCurvature] {
        &self.curvature_pair().0
    }

    /// Mean curvature of every interface (SN §A.4.5: the average over its vertices that are not
    /// on a junction), sign convention of [`curvature`].
    pub fn interface_curvatures(&self) -> &[InterfaceCurvature] {
        &self.curvature_pair().1
    }

    fn curvature_pair(&self) -> &(Vec<VertexCurvature>, Vec<InterfaceCurvature>) {
        self.curvature.get_or_init(|| curvature::curvatures(self.mesh, self.positions, self.triangle_normals(), self.triangle_areas(), self.area_gradients()))
    }

    /// `Σ_{t∈m} A_t (I − n_t ⊗ n_t)` for every interface m (SN eq. 52), the membrane part of the
    /// per-cell stress (eq. 53). Independent of the normal's orientation.
    pub fn membrane_tensors(&self) -> &[[[f64; 3]; 3]] {
        self.membrane_tensors.get_or_init(|| {
            let normals = self.triangle_normals();
            self.mesh
                .topology()
                .interfaces
                .par_iter()
                .map(|i| {
                    let mut s = [[0.0; 3]; 3];
                    for &t in &i.triangles {
                        let nn = normals[t as usize];
                        let len = norm(nn);
                        if len == 0.0 {
                            continue;
                        }
                        let area = 0.5 * len;
                        let n = scale(nn, 1.0 / len);
                        for r in 0..3 {
                            for c in 0..3 {
                                let delta = if r == c { 1.0 } else { 0.0 };
                                s[r][c] += area * (delta - n[r] * n[c]);
                            }
                        }
                    }
                    s
                })
                .collect()
        })
    }

    /// The Gram blocks `G_Γ`, `B_P` (`B_Γ = B_Pᵀ`) and `G_P` of SN §B.4.3.
    pub fn gram_blocks(&self) -> &GramBlocks {
        self.gram.get_or_init(|| gram::gram_blocks(self.area_gradients(), self.volume_gradients(), self.mesh))
    }
}

/// Centroid of one closed cell: `Σ_t V_t (o + x_α + x_β + x_γ)/4 / Σ_t V_t` over the tetrahedra
/// `(o, x_α, x_β, x_γ)` of the divergence-theorem fan (SN eq. 6), `o` the cell's first vertex.
/// Falls back to the mean of the cell's vertices when its volume is zero.
pub fn cell_centroid(mesh: &MultiMaterialMesh, cell: &Cell) -> [f64; 3] {
    let x = mesh.vertices();
    let tris = mesh.triangles();
    let Some(&first) = cell.triangles.first() else { return [0.0; 3] };
    let o = x[tris[first as usize][0] as usize];
    let mut weighted = [0.0; 3];
    let mut total = 0.0;
    let mut plain = [0.0; 3];
    for (&t, &rev) in cell.triangles.iter().zip(&cell.reversed) {
        let [a, b, c] = tris[t as usize].map(|i| sub(x[i as usize], o));
        let d = det3(a, b, c) * if rev { -1.0 } else { 1.0 };
        weighted = add(weighted, scale(add(add(a, b), c), d / 4.0));
        total += d;
        plain = add(plain, scale(add(add(a, b), c), 1.0 / 3.0));
    }
    if total.abs() > 0.0 {
        add(o, scale(weighted, 1.0 / total))
    } else {
        add(o, scale(plain, 1.0 / cell.triangles.len() as f64))
    }
}
