//! Kuhn (Freudenthal) tetrahedral lattices and the multimaterial surface of a labelling sampled
//! on their vertices — the mesh construction shared by the initial clusters ([`super::scene`])
//! (one concept: labels on lattice vertices → a valid multimaterial mesh).
//!
//! **Surface.** The multimaterial surface is the boundary between the dual cells of differently
//! labelled lattice vertices, built tetrahedron by tetrahedron (6 Kuhn tetrahedra per cube): for
//! each lattice edge ij with different labels, the quad (edge midpoint, centroid of face ijk,
//! tetrahedron centroid, centroid of face ijl), as two triangles oriented from the lower-index
//! label into the other. Every mesh edge then carries at most three triangles, so junctions are
//! only triple lines meeting at quadruple points (a tetrahedron with four labels), the generic
//! structure of a foam, and every cell surface is closed.
//!
//! **Tunnels.** Two face-adjacent tetrahedra with the same four labels make two quadruple points
//! with the same materials joined by a tiny triple line through their common face, around which
//! the fourth cell forms a tunnel. Such a pair is dissolved by giving one vertex of the common
//! face the fourth label, repeated until none is left (at most 50 rounds).

use super::SimError;
use crate::core::vector::*;
use crate::core::Label;
use crate::mesh::MultiMaterialMesh;
use rayon::prelude::*;
use std::collections::HashMap;

/// Largest lattice accepted (vertices), about 80 MB of labels.
pub const MAX_LATTICE_VERTICES: usize = 20_000_000;

/// A regular cubic lattice of spacing `spacing`: vertex `(i, j, k)` (x, y, z indices) sits at
/// `origin + spacing · (i, j, k)` and has the linear index `(i · dims[1] + j) · dims[2] + k`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Lattice {
    /// Position `(x, y, z)` of vertex `(0, 0, 0)`.
    pub origin: [f64; 3],
    /// Vertices along x, y, z.
    pub dims: [usize; 3],
    /// Distance between neighbouring vertices, > 0.
    pub spacing: f64,
}

impl Lattice {
    /// The lattice of spacing `h` covering the box `[lo, hi]` with at least two spacings of
    /// margin, its origin offset by an irrational fraction of `h` so that no lattice vertex lies
    /// on a bisector plane, a sphere or a mesh vertex by accident.
    pub fn covering(lo: [f64; 3], hi: [f64; 3], h: f64) -> Result<Self, SimError> {
        if !(h.is_finite() && h > 0.0) || !lo.iter().chain(&hi).all(|c| c.is_finite()) {
            return Err(SimError::Scene(format!("lattice spacing {h} over the box {lo:?}–{hi:?} must be finite and > 0")));
        }
        let origin = [0, 1, 2].map(|d| lo[d] - 2.0 * h - 0.318_309_886 * h * (d as f64 + 1.0) / 3.0);
        let extent = [0, 1, 2].map(|d| ((hi[d] - origin[d]) / h).ceil() + 3.0);
        let total = extent.iter().product::<f64>();
        if total > MAX_LATTICE_VERTICES as f64 {
            return Err(SimError::Scene(format!(
                "lattice of {total:.0} vertices is too large (at most {MAX_LATTICE_VERTICES}); request fewer triangles"
            )));
        }
        Ok(Self { origin, dims: extent.map(|e| e as usize), spacing: h })
    }

    /// Number of vertices.
    pub fn len(&self) -> usize {
        self.dims[0] * self.dims[1] * self.dims[2]
    }

    /// Whether the lattice has no vertex.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Linear index of vertex `(i, j, k)`.
    pub fn index(&self, i: usize, j: usize, k: usize) -> usize {
        (i * self.dims[1] + j) * self.dims[2] + k
    }

    /// Position of the vertex of linear index `g`.
    pub fn position(&self, g: usize) -> [f64; 3] {
        let k = g % self.dims[2];
        let j = (g / self.dims[2]) % self.dims[1];
        let i = g / (self.dims[1] * self.dims[2]);
        let h = self.spacing;
        [self.origin[0] + i as f64 * h, self.origin[1] + j as f64 * h, self.origin[2] + k as f64 * h]
    }

    /// The label of every vertex from a point function (in parallel; deterministic).
    pub fn sample(&self, label_at: impl Fn([f64; 3]) -> Label + Sync) -> Vec<Label> {
        (0..self.len()).into_par_iter().map(|g| label_at(self.position(g))).collect()
    }
}

/// The multimaterial surface of `labels` sampled on `lattice` (module docs), with the tunnel
/// artefacts dissolved (which may change a few labels).
pub fn lattice_mesh(lattice: &Lattice, mut labels: Vec<Label>) -> Result<MultiMaterialMesh, SimError> {
    if labels.len() != lattice.len() {
        return Err(SimError::Scene(format!("{} labels for a lattice of {} vertices", labels.len(), lattice.len())));
    }
    for _ in 0..50 {
        let (mesh, face_of_vertex) = lattice_surface(&labels, lattice)?;
        let topo = mesh.topology();
        let point_materials: HashMap<u32, &Vec<Label>> = topo.points.iter().map(|p| (p.vertex, &p.materials)).collect();
        let mut changed = false;
        for line in &topo.lines {
            // A tunnel's line crosses one lattice face: two edges. (Longer lines joining two
            // points of the same materials are real, e.g. the axis of a triangle of cells.)
            if !line.is_simple() || line.closed || !line.is_triple() || line.edges.len() > 2 {
                continue;
            }
            let (first, last) = (line.vertices[0], line.vertices[line.vertices.len() - 1]);
            let (Some(ma), Some(mb)) = (point_materials.get(&first), point_materials.get(&last)) else { continue };
            if ma != mb || ma.len() != 4 {
                continue;
            }
            let Some(&fourth) = ma.iter().find(|m| !line.materials.contains(m)) else { continue };
            for v in &line.vertices {
                if let Some(face) = face_of_vertex.get(v) {
                    let g = face[0];
                    if labels[g] != fourth {
                        labels[g] = fourth;
                        changed = true;
                    }
                    break;
                }
            }
        }
        if !changed {
            return Ok(mesh);
        }
    }
    Ok(lattice_surface(&labels, lattice)?.0)
}

/// The dual surface of a labelled Kuhn lattice (module docs), with the lattice face behind
/// every face-centroid vertex.
#[allow(clippy::type_complexity)]
fn lattice_surface(labels: &[Label], lattice: &Lattice) -> Result<(MultiMaterialMesh, HashMap<u32, [usize; 3]>), SimError> {
    let dims = lattice.dims;
    let index = |i: usize, j: usize, k: usize| lattice.index(i, j, k);
    let position = |g: usize| lattice.position(g);
    let mut vertices: Vec<[f64; 3]> = Vec::new();
    let mut edge_mid: HashMap<(usize, usize), u32> = HashMap::new();
    let mut face_mid: HashMap<[usize; 3], u32> = HashMap::new();
    let mut triangles: Vec<[u32; 3]> = Vec::new();
    let mut materials: Vec<[Label; 2]> = Vec::new();
    const PERMS: [[usize; 3]; 6] = [[0, 1, 2], [0, 2, 1], [1, 0, 2], [1, 2, 0], [2, 0, 1], [2, 1, 0]];
    for i in 0..dims[0] - 1 {
        for j in 0..dims[1] - 1 {
            for k in 0..dims[2] - 1 {
                // Skip cubes with a single label (the vast majority).
                let corners = [0, 1].map(|a| [0, 1].map(|b| [0, 1].map(|c| labels[index(i + a, j + b, k + c)])));
                let first = corners[0][0][0];
                if corners.iter().flatten().flatten().all(|&l| l == first) {
                    continue;
                }
                for perm in PERMS {
                    let mut p = [i, j, k];
                    let mut g = [0usize; 4];
                    g[0] = index(p[0], p[1], p[2]);
                    for (s, &axis) in perm.iter().enumerate() {
                        p[axis] += 1;
                        g[s + 1] = index(p[0], p[1], p[2]);
                    }
                    let l = g.map(|q| labels[q]);
                    if l.iter().all(|&q| q == l[0]) {
                        continue;
                    }
                    let xs = g.map(position);
                    let centre = scale(add(add(xs[0], xs[1]), add(xs[2], xs[3])), 0.25);
                    vertices.push(centre);
                    let ct = (vertices.len() - 1) as u32;
                    for a in 0..4 {
                        for b in a + 1..4 {
                            if l[a] == l[b] {
                                continue;
                            }
                            let others: Vec<usize> = (0..4).filter(|&c| c != a && c != b).collect();
                            let key = (g[a].min(g[b]), g[a].max(g[b]));
                            let m = *edge_mid.entry(key).or_insert_with(|| {
                                vertices.push(scale(add(xs[a], xs[b]), 0.5));
                                (vertices.len() - 1) as u32
                            });
                            let mut f = [0u32; 2];
                            for (s, &c) in others.iter().enumerate() {
                                let mut key = [g[a], g[b], g[c]];
                                key.sort_unstable();
                                f[s] = *face_mid.entry(key).or_insert_with(|| {
                                    vertices.push(scale(add(add(xs[a], xs[b]), xs[c]), 1.0 / 3.0));
                                    (vertices.len() - 1) as u32
                                });
                            }
                            let towards = sub(xs[b], xs[a]);
                            for tri in [[m, f[0], ct], [m, ct, f[1]]] {
                                let [p0, p1, p2] = tri.map(|v| vertices[v as usize]);
                                let n = cross(sub(p1, p0), sub(p2, p0));
                                let t = if dot(n, towards) >= 0.0 { tri } else { [tri[0], tri[2], tri[1]] };
                                triangles.push(t);
                                materials.push([l[a], l[b]]);
                            }
                        }
                    }
                }
            }
        }
    }
    if triangles.is_empty() {
        return Err(SimError::Scene("the cluster produced no surface (lattice too coarse)".into()));
    }
    let face_of_vertex = face_mid.into_iter().map(|(k, v)| (v, k)).collect();
    // Every created vertex is used by some triangle, so no renumbering is needed.
    Ok((MultiMaterialMesh::new(vertices, triangles, materials)?, face_of_vertex))
}

