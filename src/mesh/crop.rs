//! Crop faces: the faces a mesher makes where a cell is cut by the image border (docs/design.md,
//! "Crop faces"). They are not a cell–medium interface — the cell goes on beyond the image — so
//! the mesh carries them with the reserved material [`OUTSIDE_IMAGE`] (the pair
//! `[cell, OUTSIDE_IMAGE]`, normal out of the cell) and everything downstream can leave them out.
//!
//! Files store a crop face as the peers do: the pair `(0, cell)` with the normal into the cell,
//! and a per-triangle flag (`crop_face` field, or the `.rec` appendix's `crop_faces` range).
//! [`MultiMaterialMesh::with_crop_faces`] turns such flagged `(0, cell)` triangles into crop
//! faces, and [`MultiMaterialMesh::crop_faces_as_exterior`] is its inverse.

use super::{MeshError, MultiMaterialMesh};
use crate::core::{EXTERIOR, Label, OUTSIDE_IMAGE, is_cell};

impl MultiMaterialMesh {
    /// The same mesh with every flagged triangle made a crop face: its exterior label `0` becomes
    /// [`OUTSIDE_IMAGE`], the pair is re-sorted and the winding reversed, so the normal, which
    /// pointed from the medium into the cell, now points from the cell into the outside of the
    /// image (the geometry is unchanged). Triangles already on [`OUTSIDE_IMAGE`] stay crop faces.
    ///
    /// Fails when `flags` does not have one entry per triangle, or when a flagged triangle does
    /// not separate the medium `0` from a cell (only a cell can be cut by the border).
    pub fn with_crop_faces(self, flags: &[bool]) -> Result<Self, MeshError> {
        if flags.len() != self.triangles.len() {
            return Err(MeshError::CropFlagCount { flags: flags.len(), triangles: self.triangles.len() });
        }
        let (vertices, triangles, mut materials) = self.into_parts();
        for (t, (m, &crop)) in materials.iter_mut().zip(flags).enumerate() {
            if !crop || m[1] == OUTSIDE_IMAGE {
                continue;
            }
            if m[0] != EXTERIOR || !is_cell(m[1]) {
                return Err(MeshError::CropFaceNotExterior { triangle: t, labels: *m });
            }
            // Given as [OUTSIDE_IMAGE, cell] with the normal still from the first label into the
            // cell: `new` swaps the pair and the winding.
            *m = [OUTSIDE_IMAGE, m[1]];
        }
        MultiMaterialMesh::new(vertices, triangles, materials)
    }

    /// The inverse of [`Self::with_crop_faces`]: every crop face written back as the pair
    /// `(0, cell)` with the normal into the cell (the form files store), and the flag of each
    /// triangle (true for a former crop face). A mesh without crop faces comes back unchanged
    /// with all flags false.
    pub fn crop_faces_as_exterior(&self) -> (MultiMaterialMesh, Vec<bool>) {
        let flags: Vec<bool> = self.materials.iter().map(|m| m[1] == OUTSIDE_IMAGE).collect();
        let mut triangles = self.triangles.clone();
        let mut materials = self.materials.clone();
        for ((tri, m), &crop) in triangles.iter_mut().zip(materials.iter_mut()).zip(&flags) {
            if crop {
                *m = [EXTERIOR, m[0]];
                tri.swap(1, 2);
            }
        }
        let mesh = MultiMaterialMesh {
            vertices: self.vertices.clone(),
            triangles,
            materials,
            topology: std::sync::OnceLock::new(),
        };
        (mesh, flags)
    }

    /// True when some triangle is a crop face.
    pub fn has_crop_faces(&self) -> bool {
        self.materials.iter().any(|m| m[1] == OUTSIDE_IMAGE)
    }

    /// For each vertex, whether it is a corner of a crop face. Inference leaves out every junction
    /// edge and every vertex force balance that touches one: near the border the mesh closes the
    /// cell artificially, so angles and gradients there are not the cell's own.
    pub fn crop_face_vertices(&self) -> Vec<bool> {
        let mut mask = vec![false; self.vertices.len()];
        for (tri, m) in self.triangles.iter().zip(&self.materials) {
            if m[1] == OUTSIDE_IMAGE {
                for &v in tri {
                    mask[v as usize] = true;
                }
            }
        }
        mask
    }

    /// Number of crop faces.
    pub fn num_crop_faces(&self) -> usize {
        self.materials.iter().filter(|m| m[1] == OUTSIDE_IMAGE).count()
    }

    /// The cut cells — those with at least one crop face — ascending.
    pub fn cut_cells(&self) -> Vec<Label> {
        let mut cells: Vec<Label> =
            self.materials.iter().filter(|m| m[1] == OUTSIDE_IMAGE).map(|m| m[0]).collect();
        cells.sort_unstable();
        cells.dedup();
        cells
    }

    /// The warning (kind `cut_cells`) that names the cut cells of the mesh (`None` without crop
    /// faces): how many, which (the first 20), and what that means for their outputs.
    pub fn cut_cells_finding(&self) -> Option<crate::core::Warning> {
        let cut = self.cut_cells();
        if cut.is_empty() {
            return None;
        }
        let shown: Vec<String> = cut.iter().take(20).map(|c| c.to_string()).collect();
        let more = if cut.len() > 20 { format!(" and {} more", cut.len() - 20) } else { String::new() };
        Some(crate::core::Warning::warning("cut_cells", format!(
            "{} cell(s) cut by the image border ({} crop faces): {}{more}; crop faces are left out of inference, cut cells get no pressure and no stress, and their volumes are those of the part inside the image",
            cut.len(),
            self.num_crop_faces(),
            shown.join(", ")
        )))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::builders;

    fn volume(mesh: &MultiMaterialMesh) -> f64 {
        crate::mesh::volume::cell_volume_at(mesh.vertices(), mesh.triangles(), &mesh.topology().cells[0])
    }

    #[test]
    fn crop_marks_round_trip_and_keep_the_cell_closed_and_outward() {
        // A sphere cell 1 in the medium whose cap x > 0.5 is taken as cut by the border.
        let ball = builders::icosphere([0.0; 3], 1.0, 2, 1);
        let on_border: Vec<bool> = ball
            .triangles()
            .iter()
            .map(|t| t.iter().all(|&v| ball.vertices()[v as usize][0] > 0.5))
            .collect();
        let flagged = on_border.iter().filter(|&&f| f).count();
        assert!(flagged > 0 && flagged < ball.num_triangles());
        let cropped = ball.clone().with_crop_faces(&on_border).expect("border faces are cell–medium faces");
        assert_eq!(cropped.num_crop_faces(), flagged);
        assert_eq!(cropped.cut_cells(), vec![1]);
        assert!(cropped.validate().is_valid(), "{:?}", cropped.validate());
        assert_eq!(cropped.topology().cells.len(), 1, "the outside of the image is not a cell");
        assert!((volume(&cropped) - volume(&ball)).abs() < 1e-12 * volume(&ball));
        // A crop face's normal points out of the cell (the sphere is centred at the origin).
        let t = cropped.materials().iter().position(|m| m[1] == OUTSIDE_IMAGE).expect("a crop face");
        let [a, b, c] = cropped.triangles()[t].map(|v| cropped.vertices()[v as usize]);
        let n = crate::core::vector::triangle_normal(a, b, c);
        assert!(crate::core::vector::dot(n, a) > 0.0);
        let (back, flags) = cropped.crop_faces_as_exterior();
        assert_eq!(flags, on_border);
        assert_eq!(back, ball);
    }

    #[test]
    fn only_cell_medium_faces_can_be_crop_faces() {
        // Two balls of cells 1 and 2 (no medium face is shared, but relabel one as 1–2).
        let ball = builders::icosphere([0.0; 3], 1.0, 1, 1);
        let (v, t, mut m) = ball.into_parts();
        m[0] = [1, 2];
        let mixed = MultiMaterialMesh::new(v, t, m).expect("arrays are valid");
        let mut flags = vec![false; mixed.num_triangles()];
        flags[0] = true;
        assert!(matches!(mixed.clone().with_crop_faces(&flags), Err(MeshError::CropFaceNotExterior { triangle: 0, .. })));
        assert!(matches!(mixed.with_crop_faces(&[true]), Err(MeshError::CropFlagCount { .. })));
    }
}
