//! Label images: the input of both meshers. Reading (TIFF stacks, `.npy`), validation,
//! boundaries, the anisotropic Euclidean distance transform and control points live here.
//!
//! Axis convention: arrays are stored C-order with shape `(z, y, x)` (x fastest), as in a TIFF
//! stack or a NumPy array; spacing is given in the same `(z, y, x)` order. The voxel of index
//! `(i, j, k)` has its centre at physical `(x, y, z) = (k·sx, j·sy, i·sz)`. A 2D image has
//! `shape[0] == 1` and `dims == 2`.

use crate::mesh::Label;

/// A validated label image: one `u32` label per voxel (`0` = exterior medium).
#[derive(Debug, Clone, PartialEq)]
pub struct LabelImage {
    /// Labels, C-order over `shape` (x fastest).
    pub data: Vec<Label>,
    /// `(nz, ny, nx)`; `nz == 1` for a 2D image.
    pub shape: [usize; 3],
    /// Voxel size `(sz, sy, sx)` in physical units, each finite and > 0.
    pub spacing: [f64; 3],
    /// 2 or 3.
    pub dims: usize,
}

impl LabelImage {
    /// Linear index of voxel `(i, j, k)` = `(z, y, x)`.
    #[inline]
    pub fn index(&self, i: usize, j: usize, k: usize) -> usize {
        (i * self.shape[1] + j) * self.shape[2] + k
    }
    /// Number of voxels.
    pub fn len(&self) -> usize {
        self.data.len()
    }
    pub fn is_empty(&self) -> bool {
        self.data.is_empty()
    }
}
