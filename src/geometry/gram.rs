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
use crate::core::vector::dot;
use crate::mesh::MultiMaterialMesh;
use faer::Mat;
use rayon::prelude::*;

/// Dense Gram blocks; rows/columns follow the topology's interface and cell order.
#[derive(Debug, Clone)]
pub struct GramBlocks {
    /// `n_m × n_m`.
    pub g_gamma: Mat<f64>,
    /// `n_m × n_c`.
    pub b_p: Mat<f64>,
    /// `n_c × n_c`.
    pub g_p: Mat<f64>,
}

impl GramBlocks {
    /// `B_Γ = B_Pᵀ` (`n_c × n_m`).
    pub fn b_gamma(&self) -> Mat<f64> {
        self.b_p.transpose().to_owned()
    }
}

/// Assembles the blocks from sparse vertex-major gradients, in fixed vertex blocks summed in
/// order (deterministic for any thread count). Vertices of crop faces are skipped (module
/// documentation).
pub fn gram_blocks(area: &VertexGradients, volume: &VertexGradients, mesh: &MultiMaterialMesh) -> GramBlocks {
    let topo = mesh.topology();
    let (nm, nc) = (topo.interfaces.len(), topo.cells.len());
    let n = area.num_vertices().min(volume.num_vertices());
    let on_crop_face = mesh.crop_face_vertices();
    const BLOCK: usize = 16384;
    let partials: Vec<(Vec<f64>, Vec<f64>, Vec<f64>)> = (0..n.div_ceil(BLOCK))
        .into_par_iter()
        .map(|b| {
            let mut gg = vec![0.0; nm * nm];
            let mut bp = vec![0.0; nm * nc];
            let mut gp = vec![0.0; nc * nc];
            for v in b * BLOCK..((b + 1) * BLOCK).min(n) {
                if on_crop_face[v] {
                    continue;
                }
                for (l, gl) in area.of_vertex(v) {
                    for (m, gm) in area.of_vertex(v) {
                        gg[l as usize * nm + m as usize] += dot(gl, gm);
                    }
                    for (k, hk) in volume.of_vertex(v) {
                        bp[l as usize * nc + k as usize] += dot(gl, hk);
                    }
                }
                for (k, hk) in volume.of_vertex(v) {
                    for (q, hq) in volume.of_vertex(v) {
                        gp[k as usize * nc + q as usize] += dot(hk, hq);
                    }
                }
            }
            (gg, bp, gp)
        })
        .collect();
    let mut gg = vec![0.0; nm * nm];
    let mut bp = vec![0.0; nm * nc];
    let mut gp = vec![0.0; nc * nc];
    for (a, b, c) in partials {
        gg.iter_mut().zip(a).for_each(|(x, y)| *x += y);
        bp.iter_mut().zip(b).for_each(|(x, y)| *x += y);
        gp.iter_mut().zip(c).for_each(|(x, y)| *x += y);
    }
    GramBlocks {
        g_gamma: Mat::from_fn(nm, nm, |i, j| gg[i * nm + j]),
        b_p: Mat::from_fn(nm, nc, |i, j| bp[i * nc + j]),
        g_p: Mat::from_fn(nc, nc, |i, j| gp[i * nc + j]),
    }
}
