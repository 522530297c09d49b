//! The dual graph of a tessellation (SN §A.3.4) as plain arrays, shared by the 2D and 3D meshers:
//! nodes are simplices (triangles in 2D, tetrahedra in 3D), links join simplices sharing a facet
//! (an edge in 2D, a triangle in 3D), and each link carries the mean distance-transform value
//! sampled on that facet.
//!
//! Sample patterns (documented in [`edge_samples`] and [`triangle_samples`]) are fixed lists of
//! barycentric weights, so a weight is a plain average of `n_s` interpolated EDT values.

use rayon::prelude::*;

use crate::image::edt::FieldSampler;

/// Dual graph: `links[e] = [a, b]` (node indices, a ≠ b) with `weights[e]` ≥ 0.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct DualGraph {
    pub num_nodes: usize,
    pub links: Vec<[u32; 2]>,
    pub weights: Vec<f64>,
}

/// 2D pattern, `n_s = 10` points along an edge `p0 → p1` (SN §A.3.4): `p0 + t_m (p1 − p0)` with
/// `t_m = (m + ½)/10`, m = 0..9 — the midpoints of ten equal sub-segments. The end points are
/// left out on purpose: they are control points, most of them on boundaries (EDT 0), and would
/// weigh every edge towards zero alike.
pub fn edge_samples() -> [[f64; 2]; 10] {
    std::array::from_fn(|m| {
        let t = (m as f64 + 0.5) / 10.0;
        [1.0 - t, t]
    })
}

/// 3D pattern, `n_s = 9` points inside a triangle (SN §A.3.4): the centroids of the 9
/// sub-triangles of its regular subdivision (each side cut into thirds). In barycentric
/// coordinates: the 6 "upward" sub-triangles with lattice corner (i, j, k), i + j + k = 2, have
/// centroid `(i + ⅓, j + ⅓, k + ⅓)/3`; the 3 "downward" ones with i + j + k = 1 have centroid
/// `(i + ⅔, j + ⅔, k + ⅔)/3`. Each row sums to 1, all 9 points are interior (no vertex or edge
/// sample, for the reason given in [`edge_samples`]), and the set is symmetric under any
/// permutation of the vertices.
pub fn triangle_samples() -> [[f64; 3]; 9] {
    // Upward sub-triangles with lattice corner (i, j, k), i + j + k = 2: centroid (i + ⅓, j + ⅓, k + ⅓)/3.
    // Downward sub-triangles with lattice corner (i, j, k), i + j + k = 1: centroid (i + ⅔, j + ⅔, k + ⅔)/3.
    let up = |i: f64, j: f64, k: f64| [(i + 1.0 / 3.0) / 3.0, (j + 1.0 / 3.0) / 3.0, (k + 1.0 / 3.0) / 3.0];
    let down = |i: f64, j: f64, k: f64| [(i + 2.0 / 3.0) / 3.0, (j + 2.0 / 3.0) / 3.0, (k + 2.0 / 3.0) / 3.0];
    [
        up(2.0, 0.0, 0.0),
        up(0.0, 2.0, 0.0),
        up(0.0, 0.0, 2.0),
        up(1.0, 1.0, 0.0),
        up(1.0, 0.0, 1.0),
        up(0.0, 1.0, 1.0),
        down(1.0, 0.0, 0.0),
        down(0.0, 1.0, 0.0),
        down(0.0, 0.0, 1.0),
    ]
}

/// Mean of the sampled field (multilinear interpolation, see [`FieldSampler`]) over the points
/// `Σ_v w_v · corners[v]` for each weight row `w` of `pattern`.
#[inline]
pub fn facet_weight<const N: usize, const S: usize>(
    sampler: &FieldSampler,
    corners: &[[f64; 3]; N],
    pattern: &[[f64; N]; S],
) -> f64 {
    let mut sum = 0.0;
    for w in pattern {
        sum += sampler.at(barycentric_point(corners, w));
    }
    sum / S as f64
}

/// `Σ_v w_v · corners[v]`, summed in vertex order.
#[inline(always)]
fn barycentric_point<const N: usize>(corners: &[[f64; 3]; N], w: &[f64; N]) -> [f64; 3] {
    let mut p = [0.0; 3];
    for (c, wv) in corners.iter().zip(w) {
        for a in 0..3 {
            p[a] += wv * c[a];
        }
    }
    p
}

/// Weights of all links in parallel: `weight(e)` for each link index (order kept).
pub fn compute_weights(num_links: usize, weight: impl Fn(usize) -> f64 + Sync + Send) -> Vec<f64> {
    (0..num_links).into_par_iter().map(weight).collect()
}
