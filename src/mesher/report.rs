//! The mesh report: how faithful a multimaterial mesh is to its label image, and whether it is
//! a clean surface, checked on every run (`mesh --json`, the `infer` JSON, `info`).
//!
//! - **cells**: each cell's mesh volume against its voxel volume (voxel count × voxel volume),
//!   as the relative difference `V_mesh / V_voxels − 1`;
//! - **contacts**: the image's contacts (pairs of labels sharing at least
//!   [`MIN_CONTACT_FACES`] voxel faces in a patch at least two faces wide,
//!   [`is_resolved_contact`]) that are no interface of the mesh (missed), and the mesh's
//!   interfaces whose labels share no voxel face (spurious); pairs with 1 to
//!   `MIN_CONTACT_FACES − 1` faces, or whose faces form one row (the digitisation's sliver between
//!   non-adjacent cells along a multi-fold junction line), are below the resolution, neither;
//!   crop faces (a cell against `OUTSIDE_IMAGE`) count as the cell's contact with 0, as the
//!   image adjacency counts the image box;
//! - **self-intersections**: pairs of triangles with no common vertex where an edge of one
//!   crosses the other's interior (exact `orient3d` signs from `robust`, candidates from a
//!   uniform grid of the triangles' bounding boxes); touching without crossing is not counted;
//! - **non-manifold edges**: edges around which some material meets a number of triangles other
//!   than 0 or 2 (a pinched cell surface).
//!
//! Each finding above its threshold is a warning: a cell volume off by more than
//! [`VOLUME_TOLERANCE`], any missed or spurious contact, any self-intersection, any non-manifold
//! edge. Without the image (a mesh input) only the last two are checked.
//!
//! Why not parry3d-f64's BVH and triangle tests: it is not among the dependencies (its build
//! adds a glam stack of its own), and its intersection tests are floating point; a uniform grid
//! and four `orient3d` signs per edge–triangle pair are exact and take a few dozen lines.

use std::collections::{BTreeMap, HashMap};

use rayon::prelude::*;
use serde::Serialize;

use crate::core::{EXTERIOR, Label, LabelPair, OUTSIDE_IMAGE, Warning};
use crate::geometry::MeshGeometry;
use crate::image::LabelImage;
use crate::image::adjacency::ContactShape;
use crate::mesh::MultiMaterialMesh;

/// Fewest shared voxel faces for a pair of labels to be a contact the mesh must have.
pub const MIN_CONTACT_FACES: usize = 10;

/// Least [`ContactShape::width_variance`] (voxel²) of a contact the mesh must have: 0.2 admits a
/// straight strip two faces wide (0.25) and leaves out a row of faces (0) and a row that
/// zig-zags by a voxel along a diagonal line (≈ 0.06–0.1).
pub const MIN_CONTACT_WIDTH_VARIANCE: f64 = 0.2;

/// Whether a contact of the image is one the mesh must have as an interface: at least
/// [`MIN_CONTACT_FACES`] shared voxel faces and [`MIN_CONTACT_WIDTH_VARIANCE`] of width.
pub fn is_resolved_contact(shape: &ContactShape) -> bool {
    shape.faces >= MIN_CONTACT_FACES && shape.width_variance >= MIN_CONTACT_WIDTH_VARIANCE
}

/// Largest relative difference of a cell's mesh volume from its voxel volume without a warning.
pub const VOLUME_TOLERANCE: f64 = 0.1;

/// One cell's volume in the mesh and in the image.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CellVolumeCheck {
    /// The cell.
    pub label: Label,
    /// Its volume in the mesh (divergence theorem, SN eq. 6).
    pub mesh_volume: f64,
    /// Voxel count × voxel volume.
    pub voxel_volume: f64,
    /// `mesh_volume / voxel_volume − 1`; absent when the image has no voxel of the label.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub relative_difference: Option<f64>,
}

/// A contact of the image the mesh lacks: the pair `"a-b"` and its shared voxel faces.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MissedContact {
    /// `"a-b"`, `a < b`.
    pub pair: String,
    /// Voxel faces the two labels share in the image.
    pub faces: usize,
}

/// The mesh's interfaces against the image's contacts.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ContactCheck {
    /// [`MIN_CONTACT_FACES`].
    pub min_faces: usize,
    /// Pairs of labels sharing at least `min_faces` voxel faces.
    pub image_contacts: usize,
    /// Interfaces of the mesh.
    pub mesh_interfaces: usize,
    /// Image contacts that are no interface of the mesh, in pair order.
    pub missed: Vec<MissedContact>,
    /// Mesh interfaces whose labels share no voxel face in the image, `"a-b"` in pair order.
    pub spurious: Vec<String>,
}

/// The report (see the module documentation). `cells` and `contacts` are absent without an
/// image.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MeshReport {
    /// Per cell, mesh volume against voxel volume (with an image).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub cells: Option<Vec<CellVolumeCheck>>,
    /// The mesh's interfaces against the image's contacts (with an image).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub contacts: Option<ContactCheck>,
    /// Pairs of triangles that cross each other.
    pub self_intersections: usize,
    /// Edges where some material meets other than 0 or 2 triangles.
    pub non_manifold_edges: usize,
    /// The thresholds above which a finding is a warning.
    pub thresholds: Thresholds,
    /// One warning per finding above its threshold (kinds `cell_volume`, `missed_contacts`,
    /// `spurious_contacts`, `self_intersections`, `non_manifold_edges`).
    pub warnings: Vec<Warning>,
}

/// The report's thresholds, written into it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Thresholds {
    /// [`VOLUME_TOLERANCE`].
    pub volume_relative_difference: f64,
    /// [`MIN_CONTACT_FACES`].
    pub contact_min_faces: usize,
    /// [`MIN_CONTACT_WIDTH_VARIANCE`].
    pub contact_min_width_variance: f64,
    /// Self-intersections allowed without a warning (0).
    pub self_intersections: usize,
    /// Non-manifold edges allowed without a warning (0).
    pub non_manifold_edges: usize,
}

impl MeshReport {
    /// Checks `mesh` (against `image` when given: the label image it was made from, in the
    /// same physical coordinates).
    pub fn of(mesh: &MultiMaterialMesh, image: Option<&LabelImage>) -> Self {
        let mut warnings = Vec::new();
        let (cells, contacts) = match image {
            Some(image) => {
                let cells = cell_volumes(mesh, image);
                for c in &cells {
                    if let Some(d) = c.relative_difference
                        && d.abs() > VOLUME_TOLERANCE
                    {
                        warnings.push(
                            Warning::warning(
                                "cell_volume",
                                format!(
                                    "cell {}: mesh volume {:.6e} differs from its voxel volume {:.6e} by {:+.1} % (more than {} %)",
                                    c.label, c.mesh_volume, c.voxel_volume, 100.0 * d, 100.0 * VOLUME_TOLERANCE
                                ),
                            )
                            .about(format!("cell {}", c.label)),
                        );
                    }
                }
                let contacts = contact_check(mesh, image);
                if !contacts.missed.is_empty() {
                    let names: Vec<String> = contacts.missed.iter().map(|m| format!("{} ({} faces)", m.pair, m.faces)).collect();
                    warnings.push(Warning::warning(
                        "missed_contacts",
                        format!(
                            "{} of {} image contacts (≥ {} voxel faces) are no interface of the mesh: {}",
                            contacts.missed.len(),
                            contacts.image_contacts,
                            MIN_CONTACT_FACES,
                            abbreviated(&names)
                        ),
                    ));
                }
                if !contacts.spurious.is_empty() {
                    warnings.push(Warning::warning(
                        "spurious_contacts",
                        format!(
                            "{} interfaces of the mesh join labels that share no voxel face in the image: {}",
                            contacts.spurious.len(),
                            abbreviated(&contacts.spurious)
                        ),
                    ));
                }
                (Some(cells), Some(contacts))
            }
            None => (None, None),
        };
        let self_intersections = self_intersections(mesh);
        if self_intersections > 0 {
            warnings.push(Warning::warning(
                "self_intersections",
                format!("{self_intersections} pairs of triangles of the mesh cross each other"),
            ));
        }
        let non_manifold_edges = non_manifold_edges(mesh);
        if non_manifold_edges > 0 {
            warnings.push(Warning::warning(
                "non_manifold_edges",
                format!("{non_manifold_edges} non-manifold edges (a material meets more than two triangles around them)"),
            ));
        }
        let thresholds = Thresholds {
            volume_relative_difference: VOLUME_TOLERANCE,
            contact_min_faces: MIN_CONTACT_FACES,
            contact_min_width_variance: MIN_CONTACT_WIDTH_VARIANCE,
            self_intersections: 0,
            non_manifold_edges: 0,
        };
        Self { cells, contacts, self_intersections, non_manifold_edges, thresholds, warnings }
    }
}

/// The first ten names, then how many more.
fn abbreviated(names: &[String]) -> String {
    let shown = names.iter().take(10).cloned().collect::<Vec<_>>().join(", ");
    if names.len() > 10 { format!("{shown} and {} more", names.len() - 10) } else { shown }
}

fn cell_volumes(mesh: &MultiMaterialMesh, image: &LabelImage) -> Vec<CellVolumeCheck> {
    let geometry = MeshGeometry::new(mesh);
    let counts: HashMap<Label, usize> = image.label_counts().into_iter().collect();
    mesh.topology()
        .cells
        .iter()
        .zip(geometry.cell_volumes())
        .map(|(cell, &mesh_volume)| {
            let n = counts.get(&cell.label).copied().unwrap_or(0);
            let voxel_volume = n as f64 * image.voxel_volume();
            let relative_difference = (n > 0).then(|| mesh_volume / voxel_volume - 1.0);
            CellVolumeCheck { label: cell.label, mesh_volume, voxel_volume, relative_difference }
        })
        .collect()
}

fn contact_check(mesh: &MultiMaterialMesh, image: &LabelImage) -> ContactCheck {
    let shapes: BTreeMap<[Label; 2], ContactShape> = crate::image::adjacency::contact_shapes(image).into_iter().collect();
    // A crop face (a cell against `OUTSIDE_IMAGE`) is the cell's contact with the image box,
    // which the image adjacency counts as a contact with the medium 0.
    let mut interfaces: Vec<[Label; 2]> = mesh
        .topology()
        .interfaces
        .iter()
        .map(|i| if i.labels[1] == OUTSIDE_IMAGE { [EXTERIOR, i.labels[0]] } else { i.labels })
        .collect();
    interfaces.sort_unstable();
    interfaces.dedup();
    let missed = shapes
        .iter()
        .filter(|&(pair, shape)| is_resolved_contact(shape) && interfaces.binary_search(pair).is_err())
        .map(|(&pair, shape)| MissedContact { pair: LabelPair::key_of(pair), faces: shape.faces })
        .collect();
    let spurious = interfaces.iter().filter(|pair| !shapes.contains_key(*pair)).map(|&p| LabelPair::key_of(p)).collect();
    ContactCheck {
        min_faces: MIN_CONTACT_FACES,
        image_contacts: shapes.values().filter(|s| is_resolved_contact(s)).count(),
        mesh_interfaces: interfaces.len(),
        missed,
        spurious,
    }
}

/// Edges where some material meets other than 0 or 2 of the edge's triangles.
fn non_manifold_edges(mesh: &MultiMaterialMesh) -> usize {
    let topology = mesh.topology();
    let materials = mesh.materials();
    (0..topology.edges.len() as u32)
        .into_par_iter()
        .filter(|&e| {
            let around = topology.edge_triangles(e);
            if around.len() <= 2 {
                return false;
            }
            let mut seen: Vec<(Label, usize)> = Vec::with_capacity(2 * around.len());
            for &t in around {
                for l in materials[t as usize] {
                    match seen.iter_mut().find(|(m, _)| *m == l) {
                        Some((_, n)) => *n += 1,
                        None => seen.push((l, 1)),
                    }
                }
            }
            seen.iter().any(|&(_, n)| n != 2)
        })
        .count()
}

/// Whether segment `a b` crosses the interior of triangle `t`: `a` and `b` strictly on opposite
/// sides of its plane, and the line through them strictly inside its three edges (exact signs).
fn segment_crosses(a: [f64; 3], b: [f64; 3], t: [[f64; 3]; 3]) -> bool {
    let c = |p: [f64; 3]| robust::Coord3D { x: p[0], y: p[1], z: p[2] };
    let o = |p: [f64; 3], q: [f64; 3], r: [f64; 3], s: [f64; 3]| robust::orient3d(c(p), c(q), c(r), c(s));
    let (sa, sb) = (o(t[0], t[1], t[2], a), o(t[0], t[1], t[2], b));
    if !(sa > 0.0 && sb < 0.0 || sa < 0.0 && sb > 0.0) {
        return false;
    }
    let e0 = o(a, b, t[0], t[1]);
    let e1 = o(a, b, t[1], t[2]);
    let e2 = o(a, b, t[2], t[0]);
    e0 > 0.0 && e1 > 0.0 && e2 > 0.0 || e0 < 0.0 && e1 < 0.0 && e2 < 0.0
}

/// Whether two triangles with no common vertex cross: an edge of one through the other.
fn triangles_cross(p: [[f64; 3]; 3], q: [[f64; 3]; 3]) -> bool {
    (0..3).any(|k| segment_crosses(p[k], p[(k + 1) % 3], q)) || (0..3).any(|k| segment_crosses(q[k], q[(k + 1) % 3], p))
}

/// Pairs of triangles with no common vertex that cross ([`triangles_cross`]). Candidates: the
/// triangles' bounding boxes binned on a uniform grid of cell twice the mean box extent; a pair
/// is tested in the first grid cell (lexicographically) of the intersection of its two boxes'
/// cell ranges only, so each pair once.
fn self_intersections(mesh: &MultiMaterialMesh) -> usize {
    let x = mesh.vertices();
    let tris = mesh.triangles();
    if tris.len() < 2 {
        return 0;
    }
    let boxes: Vec<[[f64; 3]; 2]> = tris
        .iter()
        .map(|t| {
            let mut lo = x[t[0] as usize];
            let mut hi = lo;
            for &v in &t[1..] {
                for a in 0..3 {
                    lo[a] = lo[a].min(x[v as usize][a]);
                    hi[a] = hi[a].max(x[v as usize][a]);
                }
            }
            [lo, hi]
        })
        .collect();
    let mean_extent = boxes.iter().map(|[lo, hi]| (0..3).map(|a| hi[a] - lo[a]).fold(0.0, f64::max)).sum::<f64>()
        / boxes.len() as f64;
    let mut origin = [f64::INFINITY; 3];
    for [lo, _] in &boxes {
        for a in 0..3 {
            origin[a] = origin[a].min(lo[a]);
        }
    }
    let cell = 2.0 * mean_extent;
    if !(cell.is_finite() && cell > 0.0) {
        return 0;
    }
    let index = |p: [f64; 3]| [0, 1, 2].map(|a| ((p[a] - origin[a]) / cell).floor() as i64);
    let range = |b: &[[f64; 3]; 2]| {
        let (lo, hi) = (index(b[0]), index(b[1]));
        [[lo[0], hi[0]], [lo[1], hi[1]], [lo[2], hi[2]]]
    };
    let mut grid: HashMap<[i64; 3], Vec<u32>> = HashMap::new();
    for (t, b) in boxes.iter().enumerate() {
        let r = range(b);
        for i in r[0][0]..=r[0][1] {
            for j in r[1][0]..=r[1][1] {
                for k in r[2][0]..=r[2][1] {
                    grid.entry([i, j, k]).or_default().push(t as u32);
                }
            }
        }
    }
    let mut cells: Vec<(&[i64; 3], &Vec<u32>)> = grid.iter().collect();
    cells.sort_unstable_by_key(|(key, _)| **key);
    let overlap = |a: &[[f64; 3]; 2], b: &[[f64; 3]; 2]| (0..3).all(|k| a[0][k] <= b[1][k] && b[0][k] <= a[1][k]);
    let corners = |t: u32| tris[t as usize].map(|v| x[v as usize]);
    cells
        .par_iter()
        .map(|&(key, members)| {
            let mut count = 0;
            for (n, &s) in members.iter().enumerate() {
                for &t in &members[n + 1..] {
                    let (bs, bt) = (&boxes[s as usize], &boxes[t as usize]);
                    if !overlap(bs, bt) || tris[s as usize].iter().any(|v| tris[t as usize].contains(v)) {
                        continue;
                    }
                    let (rs, rt) = (range(bs), range(bt));
                    let first = [0, 1, 2].map(|a| rs[a][0].max(rt[a][0]));
                    if &first != key {
                        continue;
                    }
                    if triangles_cross(corners(s), corners(t)) {
                        count += 1;
                    }
                }
            }
            count
        })
        .sum()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two triangles through each other cross; moved apart, or only touching at a vertex of one
    /// lying on the other, they do not.
    #[test]
    fn crossing_triangles_are_found_exactly() {
        let flat = [[0.0, 0.0, 0.0], [4.0, 0.0, 0.0], [0.0, 4.0, 0.0]];
        let through = [[1.0, 1.0, -1.0], [1.0, 1.0, 1.0], [2.0, 0.5, 1.0]];
        assert!(triangles_cross(flat, through));
        let above = through.map(|p| [p[0], p[1], p[2] + 3.0]);
        assert!(!triangles_cross(flat, above));
        let touching = [[1.0, 1.0, 0.0], [1.0, 1.0, 1.0], [2.0, 0.5, 1.0]];
        assert!(!triangles_cross(flat, touching));
        // As a mesh: the two crossing triangles give one self-intersection.
        let mut vertices = flat.to_vec();
        vertices.extend(through);
        let mesh = MultiMaterialMesh::new(vertices, vec![[0, 1, 2], [3, 4, 5]], vec![[0, 1], [0, 2]]).unwrap();
        assert_eq!(self_intersections(&mesh), 1);
    }
}
