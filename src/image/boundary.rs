//! Label boundaries (SN §A.3.1): which voxels touch another label.
//!
//! A voxel is a **boundary voxel** when at least one of its face neighbours — 6-connectivity in
//! 3D (±x, ±y, ±z), 4-connectivity in 2D (±x, ±y) — holds a different label. Both sides of an
//! interface are therefore marked (a "thick" boundary, two voxels wide), as with scikit-image's
//! `find_boundaries(mode="thick")` restricted to face neighbours. The image border does **not**
//! count as a boundary: outside the image is unknown, not exterior, so a cell cut by the image
//! box gets no boundary voxels (and no control points) on its cut face; the mesher closes it with
//! the tessellation's hull instead.

use rayon::prelude::*;

use super::{LabelData, LabelImage};

/// The face-neighbour offsets used everywhere in the crate: `(di, dj, dk)`; the z offsets are
/// only used when `dims == 3`.
pub const FACE_NEIGHBOURS: [[isize; 3]; 6] = [[0, 0, -1], [0, 0, 1], [0, -1, 0], [0, 1, 0], [-1, 0, 0], [1, 0, 0]];

/// Calls `f(neighbour_index)` for each face neighbour of voxel `(i, j, k)` inside the image
/// (4 in 2D, 6 in 3D).
#[inline]
pub(crate) fn for_each_face_neighbour(image: &LabelImage, [i, j, k]: [usize; 3], mut f: impl FnMut(usize)) {
    let [nz, ny, nx] = image.shape;
    let idx = image.index(i, j, k);
    if k > 0 {
        f(idx - 1);
    }
    if k + 1 < nx {
        f(idx + 1);
    }
    if j > 0 {
        f(idx - nx);
    }
    if j + 1 < ny {
        f(idx + nx);
    }
    if image.dims == 3 {
        if i > 0 {
            f(idx - nx * ny);
        }
        if i + 1 < nz {
            f(idx + nx * ny);
        }
    }
}

/// Whether voxel `(i, j, k)` is a boundary voxel (a face neighbour has another label).
#[inline]
pub fn is_boundary(image: &LabelImage, voxel: [usize; 3]) -> bool {
    let l = image.label(image.index(voxel[0], voxel[1], voxel[2]));
    let mut differs = false;
    for_each_face_neighbour(image, voxel, |n| differs |= image.label(n) != l);
    differs
}

/// The boundary flags of row `(i, j, ·)`: `out[k] = is_boundary(image, [i, j, k])` (length nx),
/// by whole-row comparisons with the row's x neighbours and the four neighbouring rows — the
/// per-voxel test's bounds checks and index arithmetic cost more than the comparisons.
pub(crate) fn boundary_row(image: &LabelImage, [i, j]: [usize; 2], out: &mut [bool]) {
    let [nz, ny, nx] = image.shape;
    assert_eq!(out.len(), nx, "one flag per voxel of the row");
    let start = (i * ny + j) * nx;
    let mut others = [usize::MAX; 4];
    if j > 0 {
        others[0] = start - nx;
    }
    if j + 1 < ny {
        others[1] = start + nx;
    }
    if image.dims == 3 {
        if i > 0 {
            others[2] = start - nx * ny;
        }
        if i + 1 < nz {
            others[3] = start + nx * ny;
        }
    }
    match &image.labels {
        LabelData::Narrow(v) => flag_row(v, start, nx, &others, out),
        LabelData::Wide(v) => flag_row(v, start, nx, &others, out),
    }
}

/// [`boundary_row`] on one storage width: `others` are the starts of the neighbouring rows
/// (`usize::MAX` where the image ends).
fn flag_row<T: Copy + Eq>(labels: &[T], start: usize, nx: usize, others: &[usize; 4], out: &mut [bool]) {
    let row = &labels[start..start + nx];
    // x neighbours: the row against itself shifted by one, both ways (branch-free, vectorises).
    out[0] = nx > 1 && row[1] != row[0];
    out[nx - 1] = nx > 1 && row[nx - 2] != row[nx - 1];
    if nx > 2 {
        let m = nx - 2;
        let (left, centre, right) = (&row[..m], &row[1..m + 1], &row[2..]);
        for (t, o) in out[1..m + 1].iter_mut().enumerate() {
            *o = (left[t] != centre[t]) | (right[t] != centre[t]);
        }
    }
    for &other in others.iter().filter(|&&o| o != usize::MAX) {
        for (o, (&l, &m)) in out.iter_mut().zip(row.iter().zip(&labels[other..other + nx])) {
            *o |= l != m;
        }
    }
}

/// Boundary mask, C-order like the labels: `true` where a face neighbour has another label
/// (see the module documentation). Parallel over z slices. The meshers do not keep this mask:
/// the boundary set is the zero set of [`super::distance_to_boundaries`].
pub fn boundaries(image: &LabelImage) -> Vec<bool> {
    let [_, ny, nx] = image.shape;
    let mut mask = vec![false; image.len()];
    mask.par_chunks_mut(ny * nx).enumerate().for_each(|(i, slice)| {
        for (j, row) in slice.chunks_mut(nx).enumerate() {
            boundary_row(image, [i, j], row);
        }
    });
    mask
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn two_halves_give_a_two_voxel_band() {
        // 2D 4×6 image, left half 1, right half 2: columns 2 and 3 are the boundary.
        let data: Vec<u32> = (0..24).map(|i| if i % 6 < 3 { 1 } else { 2 }).collect();
        let image = LabelImage::new(data, [1, 4, 6], [1.0; 3]).unwrap();
        let mask = boundaries(&image);
        for (i, &m) in mask.iter().enumerate() {
            assert_eq!(m, i % 6 == 2 || i % 6 == 3, "voxel {i}");
        }
    }

    /// The row-wise flags equal the per-voxel definition on an irregular 3D image (labels from a
    /// hash, so runs of every length and all six neighbour directions occur) and on a 2D one.
    #[test]
    fn boundary_rows_equal_the_per_voxel_test() {
        for shape in [[5, 7, 9], [1, 6, 11], [4, 1, 3], [3, 4, 1]] {
            let n: usize = shape.iter().product();
            // Labels constant on 2×2×3 blocks, hashed: interiors and boundaries in every direction.
            let mut data = Vec::with_capacity(n);
            for i in 0..shape[0] as u64 {
                for j in 0..shape[1] as u64 {
                    for k in 0..shape[2] as u64 {
                        let block = (i / 2) * 1009 + (j / 2) * 31 + k / 3;
                        data.push((block.wrapping_mul(0x9E37_79B9_7F4A_7C15) >> 62) as u32);
                    }
                }
            }
            let image = LabelImage::new(data, shape, [1.0; 3]).unwrap();
            let mask = boundaries(&image);
            let mut marked = 0;
            for i in 0..shape[0] {
                for j in 0..shape[1] {
                    for k in 0..shape[2] {
                        let want = is_boundary(&image, [i, j, k]);
                        assert_eq!(mask[image.index(i, j, k)], want, "shape {shape:?} voxel {i},{j},{k}");
                        marked += want as usize;
                    }
                }
            }
            assert!(marked > 0 && marked < n, "shape {shape:?}: {marked} of {n} marked");
        }
    }

    #[test]
    fn diagonal_contact_is_not_a_boundary() {
        // 3D 3×3×3 of label 1 with one corner voxel of label 2: only the corner and its three
        // face neighbours are marked; edge and vertex neighbours are not.
        let mut data = vec![1u32; 27];
        data[0] = 2; // corner (0,0,0)
        let image = LabelImage::new(data, [3, 3, 3], [1.0; 3]).unwrap();
        let mask = boundaries(&image);
        let marked: Vec<usize> = (0..27).filter(|&i| mask[i]).collect();
        // the corner and its three face neighbours (0,0,1), (0,1,0), (1,0,0)
        assert_eq!(marked, vec![0, 1, 3, 9]);
    }
}
