//! Discrete geometry of a multimaterial mesh (SN §A.4): areas, volumes, lengths, contact angles,
//! mean curvature, their vertex gradients, and the Gram blocks of SN §B.4.3.

pub mod vector;

use crate::mesh::{Cell, MultiMaterialMesh};
use vector::*;

/// Volume of one cell by the divergence theorem (SN eq. 6):
/// `V = 1/6 Σ_t det(x_α − o, x_β − o, x_γ − o)` over the cell's outward triangles.
/// The origin `o` (the cell's first vertex) cancels for a closed surface and keeps the
/// determinants small, which avoids cancellation far from the coordinate origin.
pub fn cell_volume(mesh: &MultiMaterialMesh, cell: &Cell) -> f64 {
    let x = mesh.vertices();
    let tris = mesh.triangles();
    let Some(&first) = cell.triangles.first() else { return 0.0 };
    let o = x[tris[first as usize][0] as usize];
    let mut v = 0.0;
    for (&t, &rev) in cell.triangles.iter().zip(&cell.reversed) {
        let [a, b, c] = tris[t as usize].map(|i| sub(x[i as usize], o));
        let d = det3(a, b, c);
        v += if rev { -d } else { d };
    }
    v / 6.0
}
