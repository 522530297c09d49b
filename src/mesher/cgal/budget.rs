//! How many triangles CGAL would make of an image, estimated from the image before CGAL runs,
//! so that parameters implying unbounded work (a tiny `--facet-size`, label noise) are refused
//! with the reason instead of running for minutes at gigabytes.
//!
//! Two terms, each calibrated on CGAL runs of this crate's bridge (docs/benchmarks.md, "CGAL
//! triangle budget"):
//! - **surfaces**: CGAL's surface facets cover the interfaces at ≈ `AREA_PER_TRIANGLE · s²` of
//!   smooth area each for facet size `s`; the voxel faces between different labels overstate the
//!   smooth area by about the same factor 1/`AREA_PER_TRIANGLE`, so this term is
//!   `A_faces / s²` (`A_faces` = the area of the voxel faces between different labels, the
//!   image box's faces of cells included, as CGAL pads the image with the medium);
//! - **junction points**: where four or more labels meet at a voxel corner CGAL refines down to
//!   far below the facet size; each such corner costs about [`TRIANGLES_PER_MULTI_CORNER`]
//!   triangles. Label noise is made of them; a segmented tissue has about one per cell vertex.
//!
//! The facet distance and angle also add triangles on curved interfaces; the estimate ignores
//! them (their defaults are what it was calibrated with).

use crate::image::LabelImage;

/// Smooth interface area per CGAL triangle, in units of the squared facet size (the calibration
/// of the surface term; the voxel-face area is larger than the smooth area by about 1/this).
pub const AREA_PER_TRIANGLE: f64 = 0.65;

/// CGAL triangles per voxel corner where four or more labels meet.
pub const TRIANGLES_PER_MULTI_CORNER: f64 = 200.0;

/// Default limit of the estimated triangles ([`super::CgalParams::max_triangles`]).
pub const DEFAULT_MAX_TRIANGLES: u64 = 1_000_000;

/// What the image implies for CGAL at a facet size.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TriangleEstimate {
    /// Area of the voxel faces between different labels (box faces of cells included),
    /// physical units squared.
    pub face_area: f64,
    /// Voxel corners (grid vertices of the image padded by the medium) where four or more
    /// distinct labels meet.
    pub multi_label_corners: u64,
    /// The estimated number of triangles: `face_area / s² + TRIANGLES_PER_MULTI_CORNER ·
    /// multi_label_corners`.
    pub triangles: f64,
}

/// The label at voxel `(i, j, k)` of the image padded by one voxel of medium (indices shifted by
/// one: `(0, 0, 0)` is padding).
fn padded_label(image: &LabelImage, i: usize, j: usize, k: usize) -> u32 {
    let [nz, ny, nx] = image.shape;
    if i == 0 || j == 0 || k == 0 || i > nz || j > ny || k > nx {
        0
    } else {
        image.labels.get(image.index(i - 1, j - 1, k - 1))
    }
}

/// Estimates CGAL's triangle count for `image` at facet size `facet_size` (physical units); see
/// the module documentation.
pub fn estimate_triangles(image: &LabelImage, facet_size: f64) -> TriangleEstimate {
    let [nz, ny, nx] = image.shape;
    let [sz, sy, sx] = image.spacing;
    // Faces between neighbours along each axis of the padded image: face area is the product
    // of the other two spacings.
    let mut faces = [0u64; 3];
    let mut multi = 0u64;
    for i in 0..=nz {
        for j in 0..=ny {
            for k in 0..=nx {
                let here = padded_label(image, i, j, k);
                let next = [padded_label(image, i + 1, j, k), padded_label(image, i, j + 1, k), padded_label(image, i, j, k + 1)];
                for (f, n) in faces.iter_mut().zip(next) {
                    *f += u64::from(here != n);
                }
                // the corner shared by the 2×2×2 voxels (i..=i+1, j..=j+1, k..=k+1)
                let mut seen = [here, 0, 0, 0];
                let mut distinct = 1;
                'corner: for (di, dj, dk) in [(0, 0, 1), (0, 1, 0), (0, 1, 1), (1, 0, 0), (1, 0, 1), (1, 1, 0), (1, 1, 1)] {
                    let l = padded_label(image, i + di, j + dj, k + dk);
                    if !seen[..distinct].contains(&l) {
                        seen[distinct] = l;
                        distinct += 1;
                        if distinct == 4 {
                            break 'corner;
                        }
                    }
                }
                multi += u64::from(distinct >= 4);
            }
        }
    }
    let face_area = faces[0] as f64 * sy * sx + faces[1] as f64 * sz * sx + faces[2] as f64 * sz * sy;
    let triangles = face_area / (facet_size * facet_size) + TRIANGLES_PER_MULTI_CORNER * multi as f64;
    TriangleEstimate { face_area, multi_label_corners: multi, triangles }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A `[nz, ny, nx]` block of `label` inside one voxel of medium on every side.
    fn block(shape: [usize; 3], spacing: [f64; 3]) -> LabelImage {
        let outer = shape.map(|n| n + 2);
        let mut data = Vec::new();
        for i in 0..outer[0] {
            for j in 0..outer[1] {
                for k in 0..outer[2] {
                    let inside = (1..=shape[0]).contains(&i) && (1..=shape[1]).contains(&j) && (1..=shape[2]).contains(&k);
                    data.push(u32::from(inside));
                }
            }
        }
        LabelImage::new(data, outer, spacing).unwrap()
    }

    #[test]
    fn a_box_cell_and_a_four_label_corner_are_counted_exactly() {
        // a 2×3×4 box cell: its surface is 2(2·3 + 2·4 + 3·4) = 52 voxel faces, no corner with
        // four labels; at facet size 2 that is 52 / 4 triangles
        let e = estimate_triangles(&block([2, 3, 4], [1.0; 3]), 2.0);
        assert_eq!((e.face_area, e.multi_label_corners), (52.0, 0));
        assert_eq!(e.triangles, 13.0);
        // spacing scales each face by the product of the other two spacings: faces normal to z,
        // 2·(3·4) of area sy·sx = 1; to y, 2·(2·4) of sz·sx = 1.5; to x, 2·(2·3) of sz·sy = 6
        let e = estimate_triangles(&block([2, 3, 4], [3.0, 2.0, 0.5]), 1.0);
        assert_eq!(e.face_area, 24.0 * 1.0 + 16.0 * 1.5 + 12.0 * 6.0);
        // labels 1, 2, 3, 3 in a 1×2×2 slab touching the image box: the corners at the centre of
        // its two faces see 0 (the padding), 1, 2 and 3
        let slab = LabelImage::new(vec![1, 2, 3, 3], [1, 2, 2], [1.0; 3]).unwrap();
        assert_eq!(estimate_triangles(&slab, 1.0).multi_label_corners, 2);
    }
}
