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

use super::gradients::{VertexGradients, corner_of};
use super::vector::*;
use crate::mesh::MultiMaterialMesh;
use rayon::prelude::*;

/// Mean curvature at one vertex of one interface.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VertexCurvature {
    pub vertex: u32,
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

/// Mixed Voronoi area of corner `k` of triangle `p` (Meyer et al. 2003, Fig. 4).
fn mixed_area(p: [[f64; 3]; 3], k: usize) -> f64 {
    let (a, b, c) = (p[k], p[(k + 1) % 3], p[(k + 2) % 3]);
    let area = 0.5 * norm(cross(sub(b, a), sub(c, a)));
    if area == 0.0 {
        return 0.0;
    }
    let dot_at = |o: [f64; 3], q: [f64; 3], r: [f64; 3]| dot(sub(q, o), sub(r, o));
    let (da, db, dc) = (dot_at(a, b, c), dot_at(b, c, a), dot_at(c, a, b));
    if da < 0.0 {
        area / 2.0
    } else if db < 0.0 || dc < 0.0 {
        area / 4.0
    } else {
        // cot at b = db / (2·area), cot at c = dc / (2·area).
        let ac2 = dot(sub(c, a), sub(c, a));
        let ab2 = dot(sub(b, a), sub(b, a));
        (ac2 * db + ab2 * dc) / (2.0 * area) / 8.0
    }
}

/// Vertex and interface mean curvatures (see the module documentation).
pub fn curvatures(
    mesh: &MultiMaterialMesh,
    normals: &[[f64; 3]],
    area_gradients: &VertexGradients,
) -> (Vec<VertexCurvature>, Vec<InterfaceCurvature>) {
    let topo = mesh.topology();
    let x = mesh.vertices();
    let tris = mesh.triangles();
    let n = mesh.num_vertices();
    // An edge is interior to one interface when it has exactly two triangles of that interface;
    // a vertex is left out when any edge at it is not (junction edges, pinches, open borders).
    let interior: Vec<bool> = (0..topo.edges.len() as u32)
        .into_par_iter()
        .map(|e| {
            let around = topo.edge_triangles(e);
            around.len() == 2
                && topo.triangle_interface[around[0] as usize] == topo.triangle_interface[around[1] as usize]
        })
        .collect();
    // Mixed Voronoi areas of the three corners of every triangle, once.
    let corner_areas: Vec<[f64; 3]> = tris
        .par_iter()
        .map(|tri| {
            let p = tri.map(|i| x[i as usize]);
            [mixed_area(p, 0), mixed_area(p, 1), mixed_area(p, 2)]
        })
        .collect();
    const BLOCK: usize = 4096;
    let blocks: Vec<Vec<VertexCurvature>> = (0..n.div_ceil(BLOCK))
        .into_par_iter()
        .map(|blk| {
            let mut out = Vec::new();
            'vertices: for v in blk * BLOCK..((blk + 1) * BLOCK).min(n) {
                let around = topo.vertex_triangles(v as u32);
                let Some(&first) = around.first() else { continue };
                // Off the junctions every triangle at v belongs to one interface.
                let m = topo.triangle_interface[first as usize];
                let mut area = 0.0;
                let mut nsum = [0.0; 3];
                for &t in around {
                    let tri = tris[t as usize];
                    let k = corner_of(tri, v as u32);
                    let te = topo.triangle_edges[t as usize];
                    if !interior[te[k] as usize] || !interior[te[(k + 2) % 3] as usize] {
                        continue 'vertices;
                    }
                    area += corner_areas[t as usize][k];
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
