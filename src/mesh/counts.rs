//! The sizes of a multimaterial mesh — vertices, triangles, cells, interfaces, junction lines
//! and points — counted once from its topology, for every report that states them.

use serde::{Deserialize, Serialize};

use super::MultiMaterialMesh;

/// How many of each element a mesh has. Every junction line has three or more materials, so
/// `triple_lines + higher_order_lines` is the number of junction lines.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct MeshCounts {
    /// Number of vertices.
    pub vertices: usize,
    /// Number of triangles.
    pub triangles: usize,
    /// Cells (labels other than the exterior).
    pub cells: usize,
    /// Interfaces (material pairs with triangles).
    pub interfaces: usize,
    /// Junction lines of exactly three materials.
    pub triple_lines: usize,
    /// Junction lines of four or more materials.
    pub higher_order_lines: usize,
    /// Junction points: vertices where junction lines meet or an open line ends.
    pub junction_points: usize,
    /// Crop faces (faces made by the image border, [`super::crop`]); they are counted in
    /// `triangles`, their interfaces in `interfaces` and the lines along them in the line counts.
    pub crop_faces: usize,
    /// Cells with at least one crop face.
    pub cut_cells: usize,
}

impl MeshCounts {
    /// The counts of `mesh` (its topology, built once and cached by the mesh).
    pub fn of(mesh: &MultiMaterialMesh) -> Self {
        let topo = mesh.topology();
        let triple_lines = topo.lines.iter().filter(|l| l.is_triple()).count();
        MeshCounts {
            vertices: mesh.num_vertices(),
            triangles: mesh.num_triangles(),
            cells: topo.cells.len(),
            interfaces: topo.interfaces.len(),
            triple_lines,
            higher_order_lines: topo.lines.len() - triple_lines,
            junction_points: topo.points.len(),
            crop_faces: mesh.num_crop_faces(),
            cut_cells: mesh.cut_cells().len(),
        }
    }

    /// All junction lines: `triple_lines + higher_order_lines`.
    pub fn junction_lines(&self) -> usize {
        self.triple_lines + self.higher_order_lines
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A doublet (two cells in the medium): 2 cells, interfaces {0,1}, {0,2}, {1,2}, one closed
    /// triple line (the junction circle) and so no junction point.
    #[test]
    fn counts_of_a_doublet() {
        let mesh = crate::mesh::builders::Doublet::symmetric(1.0, 0.5).mesh(32);
        let counts = MeshCounts::of(&mesh);
        assert_eq!(
            counts,
            MeshCounts {
                vertices: mesh.vertices().len(),
                triangles: mesh.triangles().len(),
                cells: 2,
                interfaces: 3,
                triple_lines: 1,
                higher_order_lines: 0,
                junction_points: 0,
                crop_faces: 0,
                cut_cells: 0,
            }
        );
        assert_eq!(counts.junction_lines(), 1);
    }
}
