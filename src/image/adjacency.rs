//! The contacts of a label image: for every pair of labels, the number of voxel faces they
//! share — what a faithful mesh must turn into interfaces. One pass over the image comparing
//! each voxel with its +x, +y and +z neighbours. Faces on the image box count as contacts with
//! the medium 0 (the meshers close a cell cut by the box with medium faces, so this is the
//! contact they must reproduce). [`contact_shapes`] also gives each contact's width
//! ([`ContactShape`]), which tells a patch from a row of faces along a junction line.

use std::collections::BTreeMap;

use rayon::prelude::*;

use super::LabelImage;
use crate::core::Label;

/// Voxel faces shared by each pair of labels `(a, b)`, `a < b`, in pair order; pairs sharing no
/// face are absent. Label 0 includes the outside of the image box (see the module docs).
pub fn face_contacts(image: &LabelImage) -> Vec<([Label; 2], usize)> {
    contact_shapes(image).into_iter().map(|(pair, shape)| (pair, shape.faces)).collect()
}

/// How a contact lies in the image: its voxel faces and how wide the patch they form is.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactShape {
    /// Voxel faces the two labels share.
    pub faces: usize,
    /// The second-largest eigenvalue of the covariance of the faces' centres (voxel index units,
    /// voxel²): the spread across the patch's longest direction. 0 for faces in one straight row
    /// (a contact one voxel face wide, as the digitisation leaves between non-adjacent sectors
    /// along a multi-fold junction line), 0.25 for a straight strip two faces wide, about
    /// `w²/12` for a patch `w` faces wide.
    pub width_variance: f64,
}

/// Per-pair sums of the face centres and their products (index units).
#[derive(Debug, Clone, Copy, Default)]
struct Moments {
    n: usize,
    sum: [f64; 3],
    /// xx, yy, zz, xy, xz, yz.
    products: [f64; 6],
}

impl Moments {
    fn add(&mut self, p: [f64; 3]) {
        self.n += 1;
        for a in 0..3 {
            self.sum[a] += p[a];
        }
        let [x, y, z] = p;
        for (slot, v) in self.products.iter_mut().zip([x * x, y * y, z * z, x * y, x * z, y * z]) {
            *slot += v;
        }
    }

    fn merge(&mut self, other: &Moments) {
        self.n += other.n;
        for a in 0..3 {
            self.sum[a] += other.sum[a];
        }
        for k in 0..6 {
            self.products[k] += other.products[k];
        }
    }

    fn shape(&self) -> ContactShape {
        let n = self.n as f64;
        let m = self.sum.map(|s| s / n);
        let c = |k: usize, a: usize, b: usize| self.products[k] / n - m[a] * m[b];
        let cov = nalgebra::Matrix3::new(
            c(0, 0, 0),
            c(3, 0, 1),
            c(4, 0, 2),
            c(3, 0, 1),
            c(1, 1, 1),
            c(5, 1, 2),
            c(4, 0, 2),
            c(5, 1, 2),
            c(2, 2, 2),
        );
        let mut eigen: Vec<f64> = cov.symmetric_eigenvalues().iter().copied().collect();
        eigen.sort_by(f64::total_cmp);
        ContactShape { faces: self.n, width_variance: eigen[1].max(0.0) }
    }
}

/// Every pair of labels sharing a voxel face, with its [`ContactShape`], in pair order (the pairs
/// and face counts of [`face_contacts`]). A face's centre is the midpoint of its two voxels'
/// indices `(i, j, k)`; a face on the image box lies half a voxel outside its voxel.
pub fn contact_shapes(image: &LabelImage) -> Vec<([Label; 2], ContactShape)> {
    let [nz, ny, nx] = image.shape;
    let three_d = image.dims == 3;
    let slices: Vec<BTreeMap<[Label; 2], Moments>> = (0..nz)
        .into_par_iter()
        .map(|i| {
            let mut moments: BTreeMap<[Label; 2], Moments> = BTreeMap::new();
            let mut add = |a: Label, b: Label, p: [f64; 3]| {
                if a != b {
                    moments.entry(if a < b { [a, b] } else { [b, a] }).or_default().add(p);
                }
            };
            for j in 0..ny {
                for k in 0..nx {
                    let v = image.index(i, j, k);
                    let l = image.label(v);
                    let c = [i as f64, j as f64, k as f64];
                    let at = |axis: usize, offset: f64| {
                        let mut p = c;
                        p[axis] += offset;
                        p
                    };
                    if k + 1 < nx {
                        add(l, image.label(v + 1), at(2, 0.5));
                    }
                    if j + 1 < ny {
                        add(l, image.label(v + nx), at(1, 0.5));
                    }
                    if three_d && i + 1 < nz {
                        add(l, image.label(v + nx * ny), at(0, 0.5));
                    }
                    // The image box: faces towards the outside count as medium.
                    let mut border = vec![];
                    if k == 0 {
                        border.push(at(2, -0.5));
                    }
                    if k + 1 == nx {
                        border.push(at(2, 0.5));
                    }
                    if j == 0 {
                        border.push(at(1, -0.5));
                    }
                    if j + 1 == ny {
                        border.push(at(1, 0.5));
                    }
                    if three_d && i == 0 {
                        border.push(at(0, -0.5));
                    }
                    if three_d && i + 1 == nz {
                        border.push(at(0, 0.5));
                    }
                    for p in border {
                        add(l, 0, p);
                    }
                }
            }
            moments
        })
        .collect();
    let mut total: BTreeMap<[Label; 2], Moments> = BTreeMap::new();
    for slice in slices {
        for (pair, m) in slice {
            total.entry(pair).or_default().merge(&m);
        }
    }
    total.into_iter().map(|(pair, m)| (pair, m.shape())).collect()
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
        // The 1–2 faces: centres (i, j) ∈ {0, 1} × {0, 1, 2} at k = 1.5, so the covariance is
        // diag(1/4, 2/3, 0) and its second-largest eigenvalue 1/4.
        let shapes = contact_shapes(&image);
        assert!((shapes[2].1.width_variance - 0.25).abs() < 1e-12, "{:?}", shapes[2]);
    }

    /// A row of faces (a one-voxel-wide contact along z, as between non-adjacent sectors at a
    /// multi-fold line) has width variance 0; a 3 × 3 patch has 2/3.
    #[test]
    fn a_row_of_faces_has_no_width() {
        // Shape (z, y, x) = (5, 3, 3): label 1 at (y, x) = (1, 0), label 2 at (1, 1), else 3; a
        // second image with labels 1 | 2 split at x = 1 over the whole (z, y) = 3 × 3 plane.
        let row: Vec<Label> =
            (0..45).map(|v| match (v / 3 % 3, v % 3) { (1, 0) => 1, (1, 1) => 2, _ => 3 }).collect();
        let image = LabelImage::new(row, [5, 3, 3], [1.0; 3]).unwrap();
        let shape = contact_shapes(&image).into_iter().find(|(p, _)| *p == [1, 2]).unwrap().1;
        assert_eq!(shape.faces, 5);
        assert!(shape.width_variance.abs() < 1e-12, "{shape:?}");
        let patch: Vec<Label> = (0..27).map(|v| if v % 3 == 0 { 1 } else { 2 }).collect();
        let image = LabelImage::new(patch, [3, 3, 3], [1.0; 3]).unwrap();
        let shape = contact_shapes(&image).into_iter().find(|(p, _)| *p == [1, 2]).unwrap().1;
        assert_eq!(shape.faces, 9);
        assert!((shape.width_variance - 2.0 / 3.0).abs() < 1e-12, "{shape:?}");
    }
}
