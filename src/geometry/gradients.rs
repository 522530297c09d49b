//! Vertex gradients of interface areas (SN eq. 1, 4), cell volumes (eq. 7) and junction-line
//! lengths (eq. 9), stored vertex-major: for each vertex, the quantities it moves and the
//! 3-vector `∂Q/∂x_α` of each. This is the layout force balance (eq. 14, 30) and the Gram
//! blocks (§B.4.3) consume: everything is a sum over vertices of products at one vertex.
//!
//! The area and volume gradients are gathered, not scattered: each vertex walks its incident
//! triangles (the topology's vertex → triangle CSR, ascending triangle index) and sums their
//! contributions in that fixed order, so no two threads ever add into the same entry and the
//! result is bit-identical for any thread count.

use crate::core::vector::*;
use crate::core::EXTERIOR;
use crate::mesh::{MultiMaterialMesh, Topology};
use rayon::prelude::*;

/// Sparse vertex-major gradients: the entries of vertex `v` are
/// `quantities[offsets[v]..offsets[v+1]]` (ascending quantity index) with matching `vectors`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct VertexGradients {
    /// `num_vertices + 1` offsets into `quantities` and `vectors`, ascending.
    pub offsets: Vec<u32>,
    /// Quantity index (interface or cell) of each entry.
    pub quantities: Vec<u32>,
    /// Gradient `∂Q/∂x_v` of each entry.
    pub vectors: Vec<[f64; 3]>,
}

impl VertexGradients {
    /// `(quantity, ∂Q/∂x_v)` entries of vertex `v`.
    #[inline]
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
}

/// Vertices per parallel block: large enough to amortise scheduling, fixed for determinism.
const BLOCK: usize = 4096;

/// The per-triangle contributions to one family of gradients, visited vertex by vertex.
trait Contributions: Sync {
    /// Calls `emit(quantity, ∂Q/∂x_v)` once per contribution of every triangle at vertex `v`,
    /// in ascending triangle order.
    fn visit(&self, v: u32, emit: impl FnMut(u32, [f64; 3]));

    /// Whether each sum starts from `+0` rather than from its first contribution. The two agree
    /// except for a sum whose terms are all `−0` (`+0` from zero, `−0` otherwise). Volume
    /// gradients sum from zero, area gradients from their first term; each family keeps its
    /// convention so that everything computed from it stays bit-stable.
    const SUMS_FROM_ZERO: bool = false;
}

/// The summed contributions of one vertex, one entry per quantity in order of first
/// appearance: a few inline (a vertex off the junctions has one or two quantities), any more
/// spilled to a reusable vector.
struct VertexSums {
    len: usize,
    inline: [(u32, [f64; 3]); INLINE],
    spill: Vec<(u32, [f64; 3])>,
}

/// Quantities per vertex kept inline by [`VertexSums`].
const INLINE: usize = 8;

impl VertexSums {
    fn new() -> Self {
        Self { len: 0, inline: [(0, [0.0; 3]); INLINE], spill: Vec::new() }
    }

    /// Adds `g` to quantity `q`'s sum (the first contribution is stored as is, or added to `+0`
    /// when `from_zero`).
    #[inline(always)]
    fn add(&mut self, q: u32, g: [f64; 3], from_zero: bool) {
        let first = |g| if from_zero { add([0.0; 3], g) } else { g };
        if self.len <= INLINE {
            if let Some(e) = self.inline[..self.len].iter_mut().find(|e| e.0 == q) {
                e.1 = add(e.1, g);
                return;
            }
            if self.len < INLINE {
                self.inline[self.len] = (q, first(g));
                self.len += 1;
                return;
            }
            self.spill.clear();
            self.spill.extend_from_slice(&self.inline);
            self.len = INLINE + 1;
        }
        match self.spill.iter_mut().find(|e| e.0 == q) {
            Some(e) => e.1 = add(e.1, g),
            None => self.spill.push((q, first(g))),
        }
    }

    /// The sums, sorted by quantity; empties the accumulator for the next vertex.
    fn take_sorted(&mut self) -> &[(u32, [f64; 3])] {
        let len = std::mem::take(&mut self.len);
        if len > INLINE {
            self.spill.sort_unstable_by_key(|e| e.0);
            return &self.spill;
        }
        // Insertion sort of the few inline entries (distinct keys): cheaper than a call into
        // the general sort for the usual one or two.
        let entries = &mut self.inline[..len];
        for i in 1..len {
            let mut j = i;
            while j > 0 && entries[j - 1].0 > entries[j].0 {
                entries.swap(j - 1, j);
                j -= 1;
            }
        }
        entries
    }
}

/// Assembles the CSR: fixed vertex blocks gather their vertices' sums in parallel into
/// block-local arrays, which are then copied, also in parallel, into their disjoint slices of
/// the output. Within a vertex the contributions of one quantity are summed in triangle order.
/// (Measured on the 1 M-triangle bench: sizing the output first with a coordinate-free counting
/// pass, to write in place, was slower than this copy.)
fn vertex_major<C: Contributions>(num_vertices: usize, c: &C) -> VertexGradients {
    type Block = (Vec<u32>, Vec<u32>, Vec<[f64; 3]>);
    let blocks: Vec<Block> = (0..num_vertices.div_ceil(BLOCK))
        .into_par_iter()
        .map(|b| {
            let range = b * BLOCK..((b + 1) * BLOCK).min(num_vertices);
            let mut counts = Vec::with_capacity(range.len());
            let mut quantities = Vec::with_capacity(2 * range.len());
            let mut vectors = Vec::with_capacity(2 * range.len());
            let mut sums = VertexSums::new();
            for v in range {
                c.visit(v as u32, |q, g| sums.add(q, g, C::SUMS_FROM_ZERO));
                let entries = sums.take_sorted();
                counts.push(entries.len() as u32);
                for &(q, g) in entries {
                    quantities.push(q);
                    vectors.push(g);
                }
            }
            (counts, quantities, vectors)
        })
        .collect();
    let total: usize = blocks.iter().map(|b| b.1.len()).sum();
    let mut offsets = vec![0u32; num_vertices + 1];
    let mut quantities = vec![0u32; total];
    let mut vectors = vec![[0.0; 3]; total];
    let mut parts = Vec::with_capacity(blocks.len());
    let (mut o_rest, mut q_rest, mut v_rest) = (&mut offsets[1..], &mut quantities[..], &mut vectors[..]);
    let mut base = 0u32;
    for block in blocks {
        let (o, o_tail) = std::mem::take(&mut o_rest).split_at_mut(block.0.len());
        let (q, q_tail) = std::mem::take(&mut q_rest).split_at_mut(block.1.len());
        let (g, g_tail) = std::mem::take(&mut v_rest).split_at_mut(block.1.len());
        (o_rest, q_rest, v_rest) = (o_tail, q_tail, g_tail);
        let len = block.1.len() as u32;
        parts.push((base, block, o, q, g));
        base += len;
    }
    parts.into_par_iter().for_each(|(base, (counts, qs, gs), o, q, g)| {
        let mut end = base;
        for (slot, k) in o.iter_mut().zip(counts) {
            end += k;
            *slot = end;
        }
        q.copy_from_slice(&qs);
        g.copy_from_slice(&gs);
    });
    VertexGradients { offsets, quantities, vectors }
}

/// The other two corners `(β, γ)` of triangle `tri` after vertex `v`, in winding order.
#[inline]
pub(crate) fn others(tri: [u32; 3], v: u32) -> (u32, u32) {
    if tri[0] == v {
        (tri[1], tri[2])
    } else if tri[1] == v {
        (tri[2], tri[0])
    } else {
        (tri[0], tri[1])
    }
}

struct AreaContributions<'a> {
    topo: &'a Topology,
    x: &'a [[f64; 3]],
    tris: &'a [[u32; 3]],
    normals: &'a [[f64; 3]],
    areas: &'a [f64],
}

impl Contributions for AreaContributions<'_> {
    #[inline]
    fn visit(&self, v: u32, mut emit: impl FnMut(u32, [f64; 3])) {
        for &t in self.topo.vertex_triangles(v) {
            let (b, c) = others(self.tris[t as usize], v);
            let (b, c) = (self.x[b as usize], self.x[c as usize]);
            // ½ n × e = (N × e) / (4 A): one division instead of normalising N (a square root
            // and a division) at each of the triangle's three corners.
            let area = self.areas[t as usize];
            let g = if area > 0.0 { scale(cross(self.normals[t as usize], sub(c, b)), 0.25 / area) } else { [0.0; 3] };
            emit(self.topo.triangle_interface[t as usize], g);
        }
    }
}

/// `∂𝒜_m/∂x_α = Σ_{t∈m, α∈t} ½ n_t × (x_γ − x_β)` (SN eq. 1 and 4), for every vertex and
/// interface; quantity index = interface index.
/// `normals` and `areas` are the non-unit triangle normals `N_t` and the areas
/// `A_t = ½ |N_t|` (SN eq. 2, 3) at positions `x`.
pub fn interface_area_gradients(mesh: &MultiMaterialMesh, x: &[[f64; 3]], normals: &[[f64; 3]], areas: &[f64]) -> VertexGradients {
    let c = AreaContributions { topo: mesh.topology(), x, tris: mesh.triangles(), normals, areas };
    vertex_major(mesh.num_vertices(), &c)
}

/// No cell on this side of an interface (the exterior).
const NO_CELL: u32 = u32::MAX;

struct VolumeContributions<'a> {
    topo: &'a Topology,
    x: &'a [[f64; 3]],
    tris: &'a [[u32; 3]],
    /// `[cell of a, cell of b]` of every interface `(a, b)`, or [`NO_CELL`].
    interface_cells: Vec<[u32; 2]>,
    origin: Origin<'a>,
}

/// The origin `o` of the volume gradients, resolved for one evaluation.
enum Origin<'a> {
    Fixed([f64; 3]),
    /// `o = x_α`: `(x_β − x_α) × (x_γ − x_α)` is the triangle's normal `N_t`.
    EachVertex { normals: &'a [[f64; 3]] },
}

/// Where [`cell_volume_gradients`] puts the origin `o` of SN eq. 7. For a closed cell the
/// gradient does not depend on it; the rounding does.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum VolumeOrigin {
    /// The centre of the mesh's bounding box: one origin for every vertex.
    BoundingBoxCentre,
    /// Each vertex itself, `o = x_α`: the terms are `N_t / 6`, the already computed triangle
    /// normals (SN eq. 2), so no cross product is evaluated.
    EachVertex,
}

impl Contributions for VolumeContributions<'_> {
    #[inline]
    fn visit(&self, v: u32, mut emit: impl FnMut(u32, [f64; 3])) {
        for &t in self.topo.vertex_triangles(v) {
            let g = match self.origin {
                Origin::Fixed(o) => {
                    let (b, c) = others(self.tris[t as usize], v);
                    scale(cross(sub(self.x[b as usize], o), sub(self.x[c as usize], o)), 1.0 / 6.0)
                }
                Origin::EachVertex { normals } => scale(normals[t as usize], 1.0 / 6.0),
            };
            // The stored winding is outward for `a` and inward for `b`.
            let [ca, cb] = self.interface_cells[self.topo.triangle_interface[t as usize] as usize];
            if ca != NO_CELL {
                emit(ca, g);
            }
            if cb != NO_CELL {
                emit(cb, scale(g, -1.0));
            }
        }
    }

    const SUMS_FROM_ZERO: bool = true;
}

/// `∂𝒱_k/∂x_α = 1/6 Σ (x_β − o) × (x_γ − o)` over the outward triangles `(α, β, γ)` of cell k
/// around α (SN eq. 7) at positions `x`; quantity index = cell index. The origin `o` (see
/// [`VolumeOrigin`]) drops out for closed cells and limits rounding error. `normals` are the
/// triangles' non-unit normals `N_t` at `x` (SN eq. 2), read for [`VolumeOrigin::EachVertex`].
pub fn cell_volume_gradients(mesh: &MultiMaterialMesh, x: &[[f64; 3]], normals: &[[f64; 3]], origin: VolumeOrigin) -> VertexGradients {
    let topo = mesh.topology();
    let cell_of = |label| match label {
        EXTERIOR => NO_CELL,
        l => topo.cell_index(l).map_or(NO_CELL, |c| c as u32),
    };
    let interface_cells = topo.interfaces.iter().map(|i| i.labels.map(cell_of)).collect();
    let origin = match origin {
        VolumeOrigin::BoundingBoxCentre => Origin::Fixed(bounding_box_centre(x)),
        VolumeOrigin::EachVertex => Origin::EachVertex { normals },
    };
    let c = VolumeContributions { topo, x, tris: mesh.triangles(), interface_cells, origin };
    vertex_major(mesh.num_vertices(), &c)
}

/// `∂ℒ_l/∂x_α = Σ (x_α − x_β)/|x_α − x_β|` over the edges `(α, β)` of line l (SN eq. 9);
/// quantity index = line index; at positions `x`.
pub fn line_length_gradients(mesh: &MultiMaterialMesh, x: &[[f64; 3]]) -> VertexGradients {
    let topo = mesh.topology();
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
