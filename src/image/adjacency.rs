//! The contacts of a label image: for every pair of labels, the number of voxel faces they
//! share — what a faithful mesh must turn into interfaces. One pass over the image comparing
//! each voxel with its +x, +y and +z neighbours. Faces on the image box count as contacts with
//! the medium 0 (the meshers close a cell cut by the box with medium faces, so this is the
//! contact they must reproduce).

use std::collections::BTreeMap;

use rayon::prelude::*;

use super::LabelImage;
use crate::core::Label;

/// Voxel faces shared by each pair of labels `(a, b)`, `a < b`, in pair order; pairs sharing no
/// face are absent. Label 0 includes the outside of the image box (see the module docs).
pub fn face_contacts(image: &LabelImage) -> Vec<([Label; 2], usize)> {
    let [nz, ny, nx] = image.shape;
    let three_d = image.dims == 3;
    let slices: Vec<BTreeMap<[Label; 2], usize>> = (0..nz)
        .into_par_iter()
        .map(|i| {
            let mut counts: BTreeMap<[Label; 2], usize> = BTreeMap::new();
            let mut add = |a: Label, b: Label| {
                if a != b {
                    *counts.entry(if a < b { [a, b] } else { [b, a] }).or_default() += 1;
                }
            };
            for j in 0..ny {
                for k in 0..nx {
                    let v = image.index(i, j, k);
                    let l = image.label(v);
                    if k + 1 < nx {
                        add(l, image.label(v + 1));
                    }
                    if j + 1 < ny {
                        add(l, image.label(v + nx));
                    }
                    if three_d && i + 1 < nz {
                        add(l, image.label(v + nx * ny));
                    }
                    // The image box: faces towards the outside count as medium.
                    let mut border = (k == 0) as usize + (k + 1 == nx) as usize + (j == 0) as usize + (j + 1 == ny) as usize;
                    if three_d {
                        border += (i == 0) as usize + (i + 1 == nz) as usize;
                    }
                    for _ in 0..border {
                        add(l, 0);
                    }
                }
            }
            counts
        })
        .collect();
    let mut total: BTreeMap<[Label; 2], usize> = BTreeMap::new();
    for slice in slices {
        for (pair, n) in slice {
            *total.entry(pair).or_default() += n;
        }
    }
    total.into_iter().collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two boxes side by side in a 4×3×2 (x, y, z) image: the shared faces and the box faces
    /// counted by hand.
    #[test]
    fn faces_of_two_boxes() {
        // x < 2 → label 1, x ≥ 2 → label 2; shape (z, y, x) = (2, 3, 4).
        let data: Vec<Label> = (0..24).map(|v| if v % 4 < 2 { 1 } else { 2 }).collect();
        let image = LabelImage::new(data, [2, 3, 4], [1.0; 3]).unwrap();
        let contacts = face_contacts(&image);
        // 1–2: one face per (y, z) row: 3 × 2 = 6. Each box 2×3×2 has box faces:
        // x side 3·2 = 6 (one side on the box), y sides 2·2·2 = 8, z sides 2·3·2 = 12 → 26.
        assert_eq!(contacts, vec![([0, 1], 26), ([0, 2], 26), ([1, 2], 6)]);
    }
}
