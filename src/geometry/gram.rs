//! The Gram blocks of SN §B.4.3, sums over vertices of products of gradients at one vertex:
//! `G_Γ[l][m] = Σ_α ∇_α𝒜_m · ∇_α𝒜_l`, `B_P[l][k] = Σ_α ∇_α𝒱_k · ∇_α𝒜_l` (`B_Γ = B_Pᵀ`),
//! `G_P[n][k] = Σ_α ∇_α𝒱_k · ∇_α𝒱_n`. They feed the variational Young-Dupré (eq. 35) and
//! variational Laplace (eq. 33/44) equations.
//!
//! The vertices of crop faces (faces on the image border, material
//! [`OUTSIDE_IMAGE`](crate::core::OUTSIDE_IMAGE)) are left out of every sum: their force balance
//! involves the part of the cell beyond the image, which the mesh does not hold. A crop
//! interface's row and column are then zero; the inference adapter drops them.

use super::gradients::VertexGradients;
use crate::core::sparse::{sparse_matrix, summed_entries};
use crate::core::vector::dot;
use crate::mesh::MultiMaterialMesh;
use faer::sparse::SparseColMat;
use rayon::prelude::*;

/// Sparse Gram blocks (each vertex couples only the few quantities whose gradients touch it);
/// rows/columns follow the topology's interface and cell order.
#[derive(Debug, Clone)]
pub struct GramBlocks {
    /// `n_m × n_m`.
    pub g_gamma: SparseColMat<usize, f64>,
    /// `n_m × n_c`.
    pub b_p: SparseColMat<usize, f64>,
    /// `n_c × n_c`.
    pub g_p: SparseColMat<usize, f64>,
}

/// `(row, col, value)` entries of the three blocks.
type Entries = (Vec<(usize, usize, f64)>, Vec<(usize, usize, f64)>, Vec<(usize, usize, f64)>);

/// Assembles the blocks from sparse vertex-major gradients: each fixed block of vertices gives
/// its entries summed (in a fixed order, see [`crate::core::sparse`]), the blocks' entries are
/// summed again in the same way — deterministic for any thread count, memory linear in the
/// number of non-zeros. Vertices of crop faces are skipped (module documentation).
pub fn gram_blocks(area: &VertexGradients, volume: &VertexGradients, mesh: &MultiMaterialMesh) -> GramBlocks {
    let topo = mesh.topology();
    let (nm, nc) = (topo.interfaces.len(), topo.cells.len());
    let n = area.num_vertices().min(volume.num_vertices());
    let on_crop_face = mesh.crop_face_vertices();
    const BLOCK: usize = 16384;
    let partials: Vec<Entries> = (0..n.div_ceil(BLOCK))
        .into_par_iter()
        .map(|b| {
            let (mut gg, mut bp, mut gp) = (Vec::new(), Vec::new(), Vec::new());
            for v in b * BLOCK..((b + 1) * BLOCK).min(n) {
                if on_crop_face[v] {
                    continue;
                }
                for (l, gl) in area.of_vertex(v) {
                    for (m, gm) in area.of_vertex(v) {
                        gg.push((l as usize, m as usize, dot(gl, gm)));
                    }
                    for (k, hk) in volume.of_vertex(v) {
                        bp.push((l as usize, k as usize, dot(gl, hk)));
                    }
                }
                for (k, hk) in volume.of_vertex(v) {
                    for (q, hq) in volume.of_vertex(v) {
                        gp.push((k as usize, q as usize, dot(hk, hq)));
                    }
                }
            }
            (summed_entries(gg), summed_entries(bp), summed_entries(gp))
        })
        .collect();
    let (mut gg, mut bp, mut gp) = (Vec::new(), Vec::new(), Vec::new());
    for (a, b, c) in partials {
        gg.extend(a);
        bp.extend(b);
        gp.extend(c);
    }
    let assemble = |r: usize, c: usize, e| sparse_matrix(r, c, e).expect("gradient quantities index the topology");
    GramBlocks { g_gamma: assemble(nm, nm, gg), b_p: assemble(nm, nc, bp), g_p: assemble(nc, nc, gp) }
}
