//! The signed volume a cell's outward triangles enclose (SN eq. 6), at any positions. It lives
//! with the mesh because the mesh's own validation needs it (a cell must enclose a positive
//! volume); the geometry's cell volumes are sums of the same partials, so both agree bit for bit.

use super::Cell;
use crate::core::vector::{det3, sub};

/// Triangles per partial sum of a cell volume or interface area. Each such sum is
/// `Σ_chunks (Σ_{t ∈ chunk} …)` in order: a fixed association, so the sequential
/// [`cell_volume_at`] and the parallel
/// [`MeshGeometry::cell_volumes`](crate::geometry::MeshGeometry::cell_volumes) agree bit for bit,
/// for any thread count.
pub(crate) const SUM_CHUNK: usize = 1 << 14;

/// Volume of one cell at positions `x` by the divergence theorem (SN eq. 6):
/// `V = 1/6 Σ_t det(x_α − o, x_β − o, x_γ − o)` over the cell's outward triangles; `tris` are
/// the mesh's triangles. The origin `o` (the cell's first vertex) cancels for a closed surface
/// and keeps the determinants small, which avoids cancellation far from the coordinate origin.
pub fn cell_volume_at(x: &[[f64; 3]], tris: &[[u32; 3]], cell: &Cell) -> f64 {
    let Some(&first) = cell.triangles.first() else { return 0.0 };
    let o = x[tris[first as usize][0] as usize];
    let partials = cell.triangles.chunks(SUM_CHUNK).zip(cell.reversed.chunks(SUM_CHUNK));
    partials.map(|(t, r)| volume_partial(x, tris, o, t, r)).fold(0.0, |v, p| v + p) / 6.0
}

/// `Σ ±det(x_α − o, x_β − o, x_γ − o)` over one chunk of a cell's triangles (SN eq. 6), minus
/// where `reversed` says the triangle faces into the cell.
pub(crate) fn volume_partial(x: &[[f64; 3]], tris: &[[u32; 3]], o: [f64; 3], triangles: &[u32], reversed: &[bool]) -> f64 {
    let mut v = 0.0;
    for (&t, &rev) in triangles.iter().zip(reversed) {
        let [a, b, c] = tris[t as usize];
        let d = det3(sub(x[a as usize], o), sub(x[b as usize], o), sub(x[c as usize], o));
        v += if rev { -d } else { d };
    }
    v
}
