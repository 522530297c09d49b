//! Mean curvature from the cotangent formula (SN eq. 11).
//!
//! At vertex α of interface m, the cotangent sum of eq. 11 equals the area gradient:
//! `∇_α 𝒜_m = ½ Σ_j (cot α_j + cot β_j)(x_α − x_j)`. The mean-curvature normal is that gradient
//! divided by the vertex's area share, `2 H n = ∇_α 𝒜_m / A_α` (Meyer et al. 2003); eq. 11 as
//! printed omits the area normalisation, without which H would scale with the mesh size. We use
//! the mixed Voronoi area for `A_α`.
//!
//! **Sign convention**: `H_α = (∇_α 𝒜_m · n_α) / (2 A_α)` with `n_α` the interface normal (from
//! `a` into `b`). `H > 0` when the interface bulges into `b` (its centre of curvature lies on the
//! `a` side). Laplace's law then reads `p_a − p_b = 2 γ H`; a spherical cell `k` in the medium has
//! interface `(0, k)` with `H = −1/R` and `p_k = 2γ/R`.
//!
//! Vertices on a junction line, or on an open boundary of the interface, are left out.

use super::gradients::{VertexGradients, others};
use crate::core::vector::*;
use crate::mesh::MultiMaterialMesh;
use rayon::prelude::*;

/// Mean curvature at one vertex of one interface.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VertexCurvature {
    /// The vertex index.
    pub vertex: u32,
    /// Index of the interface in [`Topology::interfaces`](crate::mesh::Topology::interfaces).
    pub interface: u32,
    /// `H` with the sign convention of the module documentation.
    pub mean_curvature: f64,
    /// Mixed Voronoi area of the vertex within the interface.
    pub area: f64,
}

/// Mean curvature of one interface.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InterfaceCurvature {
    /// Plain mean of `H` over the interface's vertices off the junctions (SN §A.4.5);
    /// `None` when the interface has no such vertex.
    pub mean: Option<f64>,
    /// `Σ H_α A_α / Σ A_α`, the area-weighted mean; `None` likewise.
    pub area_weighted: Option<f64>,
    /// Number of vertices averaged.
    pub vertices: usize,
}

/// Mixed Voronoi area of the corner at `a` of triangle `(a, b, c)` of area `area`
/// (Meyer et al. 2003, Fig. 4): the Voronoi share `(|ac|² cot β + |ab|² cot γ) / 8` when the
/// triangle is non-obtuse, else half (obtuse at `a`) or a quarter (obtuse elsewhere) of `area`.
/// Computed per corner as the vertices are visited: storing all three corners of every triangle
/// first (a 24 B/triangle array) was measured slower on the 1 M-triangle bench.
#[inline]
fn mixed_area(a: [f64; 3], b: [f64; 3], c: [f64; 3], area: f64) -> f64 {
    if area == 0.0 {
        return 0.0;
    }
    let (ab, ac, bc) = (sub(b, a), sub(c, a), sub(c, b));
    let da = dot(ab, ac);
    let db = -dot(ab, bc);
    let dc = dot(ac, bc);
    if da < 0.0 {
        area / 2.0
    } else if db < 0.0 || dc < 0.0 {
        area / 4.0
    } else {
        // cot at b = db / (2·area), cot at c = dc / (2·area).
        // (·) / (2·area) / 8 in one division.
        (dot(ac, ac) * db + dot(ab, ab) * dc) / (16.0 * area)
    }
}

/// Vertices to leave out of the curvature: `true` when some edge at the vertex is not interior
/// to one interface (fewer or more than two triangles, or two of different interfaces:
/// junction edges, pinches, open borders). Coordinate-free; the edge scan runs in fixed blocks
/// and only the few failing edges are marked, in edge order.
fn off_interior_vertices(mesh: &MultiMaterialMesh) -> Vec<bool> {
    let topo = mesh.topology();
    const EDGE_BLOCK: usize = 1 << 14;
    let failing: Vec<Vec<u32>> = (0..topo.edges.len().div_ceil(EDGE_BLOCK))
        .into_par_iter()
        .map(|b| {
            let mut failing = Vec::new();
            for e in b * EDGE_BLOCK..((b + 1) * EDGE_BLOCK).min(topo.edges.len()) {
                let interior = match *topo.edge_triangles(e as u32) {
                    [t0, t1] => topo.triangle_interface[t0 as usize] == topo.triangle_interface[t1 as usize],
                    _ => false,
                };
                if !interior {
                    failing.push(e as u32);
                }
            }
            failing
        })
        .collect();
    let mut off = vec![false; mesh.num_vertices()];
    for e in failing.into_iter().flatten() {
        for v in topo.edges[e as usize] {
            off[v as usize] = true;
        }
    }
    off
}

/// Vertex and interface mean curvatures (see the module documentation). `normals` and `areas`
/// are the triangles' non-unit normals `N_t` and areas `A_t` (SN eq. 2, 3) at positions `x`.
pub fn curvatures(
    mesh: &MultiMaterialMesh,
    x: &[[f64; 3]],
    normals: &[[f64; 3]],
    areas: &[f64],
    area_gradients: &VertexGradients,
) -> (Vec<VertexCurvature>, Vec<InterfaceCurvature>) {
    let topo = mesh.topology();
    let tris = mesh.triangles();
    let n = mesh.num_vertices();
    let off = off_interior_vertices(mesh);
    const BLOCK: usize = 4096;
    let blocks: Vec<Vec<VertexCurvature>> = (0..n.div_ceil(BLOCK))
        .into_par_iter()
        .map(|blk| {
            let mut out = Vec::with_capacity(BLOCK);
            for v in blk * BLOCK..((blk + 1) * BLOCK).min(n) {
                let around = topo.vertex_triangles(v as u32);
                let Some(&first) = around.first() else { continue };
                if off[v] {
                    continue;
                }
                // Off the junctions every triangle at v belongs to one interface.
                let m = topo.triangle_interface[first as usize];
                let xv = x[v];
                let mut area = 0.0;
                let mut nsum = [0.0; 3];
                for &t in around {
                    let (b, c) = others(tris[t as usize], v as u32);
                    let (b, c) = (x[b as usize], x[c as usize]);
                    area += mixed_area(xv, b, c, areas[t as usize]);
                    nsum = add(nsum, normals[t as usize]);
                }
                if area <= 0.0 {
                    continue;
                }
                let Some((_, g)) = area_gradients.of_vertex(v).find(|e| e.0 == m) else { continue };
                let h = dot(g, normalize(nsum)) / (2.0 * area);
                out.push(VertexCurvature { vertex: v as u32, interface: m, mean_curvature: h, area });
            }
            out
        })
        .collect();
    let vertex: Vec<VertexCurvature> = blocks.into_iter().flatten().collect();
    let mut sums = vec![(0.0f64, 0.0f64, 0.0f64, 0usize); topo.interfaces.len()];
    for vc in &vertex {
        let s = &mut sums[vc.interface as usize];
        s.0 += vc.mean_curvature;
        s.1 += vc.mean_curvature * vc.area;
        s.2 += vc.area;
        s.3 += 1;
    }
    let per_interface = sums
        .iter()
        .map(|&(h, ha, a, count)| InterfaceCurvature {
            mean: (count > 0).then(|| h / count as f64),
            area_weighted: (count > 0 && a > 0.0).then(|| ha / a),
            vertices: count,
        })
        .collect();
    (vertex, per_interface)
}
