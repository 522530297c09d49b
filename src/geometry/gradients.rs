//! Vertex gradients of interface areas (SN eq. 1, 4), cell volumes (eq. 7) and junction-line
//! lengths (eq. 9), stored vertex-major: for each vertex, the quantities it moves and the
//! 3-vector `∂Q/∂x_α` of each. This is the layout force balance (eq. 14, 30) and the Gram
//! blocks (§B.4.3) consume: everything is a sum over vertices of products at one vertex.

use super::vector::*;
use crate::mesh::{EXTERIOR, MultiMaterialMesh};
use rayon::prelude::*;

/// Sparse vertex-major gradients: the entries of vertex `v` are
/// `quantities[offsets[v]..offsets[v+1]]` (ascending quantity index) with matching `vectors`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct VertexGradients {
    pub offsets: Vec<u32>,
    pub quantities: Vec<u32>,
    pub vectors: Vec<[f64; 3]>,
}

impl VertexGradients {
    /// `(quantity, ∂Q/∂x_v)` entries of vertex `v`.
    pub fn of_vertex(&self, v: usize) -> impl Iterator<Item = (u32, [f64; 3])> + '_ {
        let r = self.offsets[v] as usize..self.offsets[v + 1] as usize;
        self.quantities[r.clone()].iter().copied().zip(self.vectors[r].iter().copied())
    }

    /// Number of vertices covered.
    pub fn num_vertices(&self) -> usize {
        self.offsets.len().saturating_sub(1)
    }

    /// The gradient of one quantity as `(vertex, ∂Q/∂x_v)` pairs, ascending vertex.
    pub fn of_quantity(&self, q: u32) -> Vec<(u32, [f64; 3])> {
        (0..self.num_vertices())
            .filter_map(|v| self.of_vertex(v).find(|e| e.0 == q).map(|e| (v as u32, e.1)))
            .collect()
    }

    /// Builds the CSR from per-vertex entry lists produced block by block (fixed blocks keep the
    /// result independent of the thread count).
    fn from_blocks(blocks: Vec<(Vec<u32>, Vec<u32>, Vec<[f64; 3]>)>) -> Self {
        let mut offsets = vec![0u32];
        let mut quantities = Vec::new();
        let mut vectors = Vec::new();
        for (counts, q, v) in blocks {
            for c in counts {
                let last = *offsets.last().unwrap_or(&0);
                offsets.push(last + c);
            }
            quantities.extend(q);
            vectors.extend(v);
        }
        Self { offsets, quantities, vectors }
    }
}

/// Vertices per parallel block: large enough to amortise scheduling, fixed for determinism.
const BLOCK: usize = 4096;

/// Accumulates `(quantity, vector)` contributions of one vertex into a short sorted list.
fn accumulate(list: &mut Vec<(u32, [f64; 3])>, q: u32, g: [f64; 3]) {
    match list.iter_mut().find(|e| e.0 == q) {
        Some(e) => e.1 = add(e.1, g),
        None => list.push((q, g)),
    }
}

/// Runs `per_vertex` over all vertices in fixed blocks and assembles the CSR.
fn vertex_major(
    num_vertices: usize,
    per_vertex: impl Fn(usize, &mut Vec<(u32, [f64; 3])>) + Sync,
) -> VertexGradients {
    let blocks: Vec<_> = (0..num_vertices.div_ceil(BLOCK))
        .into_par_iter()
        .map(|b| {
            let mut counts = Vec::with_capacity(BLOCK);
            let mut qs = Vec::new();
            let mut vs = Vec::new();
            let mut list = Vec::new();
            for v in b * BLOCK..((b + 1) * BLOCK).min(num_vertices) {
                list.clear();
                per_vertex(v, &mut list);
                list.sort_unstable_by_key(|e| e.0);
                counts.push(list.len() as u32);
                for &(q, g) in &list {
                    qs.push(q);
                    vs.push(g);
                }
            }
            (counts, qs, vs)
        })
        .collect();
    VertexGradients::from_blocks(blocks)
}

/// `∂𝒜_m/∂x_α = Σ_{t∈m, α∈t} ½ n_t × (x_γ − x_β)` (SN eq. 1 and 4), for every vertex and
/// interface; quantity index = interface index.
/// `normals` are the non-unit triangle normals `N_t` (SN eq. 2).
pub fn interface_area_gradients(mesh: &MultiMaterialMesh, normals: &[[f64; 3]]) -> VertexGradients {
    let topo = mesh.topology();
    let x = mesh.vertices();
    let tris = mesh.triangles();
    vertex_major(mesh.num_vertices(), |v, list| {
        for &t in topo.vertex_triangles(v as u32) {
            let tri = tris[t as usize];
            let k = corner_of(tri, v as u32);
            let b = x[tri[(k + 1) % 3] as usize];
            let c = x[tri[(k + 2) % 3] as usize];
            let g = scale(cross(normalize(normals[t as usize]), sub(c, b)), 0.5);
            accumulate(list, topo.triangle_interface[t as usize], g);
        }
    })
}

/// `∂𝒱_k/∂x_α = 1/6 Σ (x_β − o) × (x_γ − o)` over the outward triangles `(α, β, γ)` of cell k
/// around α (SN eq. 7); quantity index = cell index. The origin `o` (the mesh's bounding-box
/// centre) drops out for closed cells and limits rounding error.
pub fn cell_volume_gradients(mesh: &MultiMaterialMesh) -> VertexGradients {
    let topo = mesh.topology();
    let x = mesh.vertices();
    let tris = mesh.triangles();
    let mats = mesh.materials();
    let o = bounding_box_centre(x);
    vertex_major(mesh.num_vertices(), |v, list| {
        for &t in topo.vertex_triangles(v as u32) {
            let tri = tris[t as usize];
            let k = corner_of(tri, v as u32);
            let b = sub(x[tri[(k + 1) % 3] as usize], o);
            let c = sub(x[tri[(k + 2) % 3] as usize], o);
            let g = scale(cross(b, c), 1.0 / 6.0);
            let [la, lb] = mats[t as usize];
            // The stored winding is outward for `a` and inward for `b`.
            if la != EXTERIOR {
                if let Some(ci) = topo.cell_index(la) {
                    accumulate(list, ci as u32, g);
                }
            }
            if let Some(ci) = topo.cell_index(lb) {
                accumulate(list, ci as u32, scale(g, -1.0));
            }
        }
    })
}

/// `∂ℒ_l/∂x_α = Σ (x_α − x_β)/|x_α − x_β|` over the edges `(α, β)` of line l (SN eq. 9);
/// quantity index = line index.
pub fn line_length_gradients(mesh: &MultiMaterialMesh) -> VertexGradients {
    let topo = mesh.topology();
    let x = mesh.vertices();
    let mut entries: Vec<(u32, u32, [f64; 3])> = Vec::new();
    for (l, line) in topo.lines.iter().enumerate() {
        for &e in &line.edges {
            let [u, v] = topo.edges[e as usize];
            let d = normalize(sub(x[u as usize], x[v as usize]));
            entries.push((u, l as u32, d));
            entries.push((v, l as u32, scale(d, -1.0)));
        }
    }
    entries.sort_by_key(|e| (e.0, e.1));
    let mut offsets = vec![0u32; mesh.num_vertices() + 1];
    let mut quantities: Vec<u32> = Vec::new();
    let mut vectors: Vec<[f64; 3]> = Vec::new();
    let mut i = 0;
    while i < entries.len() {
        let (v, l, mut g) = entries[i];
        let mut j = i + 1;
        while j < entries.len() && entries[j].0 == v && entries[j].1 == l {
            g = add(g, entries[j].2);
            j += 1;
        }
        quantities.push(l);
        vectors.push(g);
        offsets[v as usize + 1] += 1;
        i = j;
    }
    for v in 0..mesh.num_vertices() {
        offsets[v + 1] += offsets[v];
    }
    VertexGradients { offsets, quantities, vectors }
}

/// Position (0, 1 or 2) of vertex `v` in triangle `tri`.
#[inline]
pub(crate) fn corner_of(tri: [u32; 3], v: u32) -> usize {
    if tri[0] == v {
        0
    } else if tri[1] == v {
        1
    } else {
        2
    }
}

/// Centre of the axis-aligned bounding box of `x` (the origin for volume terms).
pub fn bounding_box_centre(x: &[[f64; 3]]) -> [f64; 3] {
    if x.is_empty() {
        return [0.0; 3];
    }
    let mut lo = x[0];
    let mut hi = x[0];
    for p in x {
        for d in 0..3 {
            lo[d] = lo[d].min(p[d]);
            hi[d] = hi[d].max(p[d]);
        }
    }
    [(lo[0] + hi[0]) / 2.0, (lo[1] + hi[1]) / 2.0, (lo[2] + hi[2]) / 2.0]
}
