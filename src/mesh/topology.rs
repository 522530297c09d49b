//! Connectivity of a [`MultiMaterialMesh`](super::MultiMaterialMesh): interfaces, cells, edges,
//! junction lines and junction points. Built from indices and labels only — this module never
//! sees a coordinate (the spade/geometry-central split of topology and geometry).
//!
//! Definitions:
//! - an **interface** `(a, b)` is the set of triangles whose material pair is `[a, b]`;
//! - the **cell** `k ≠ 0` is every triangle with `k` in its pair, oriented outward (a triangle is
//!   reversed for its `b` side, since its normal points from `a` into `b`);
//! - a **junction edge** is an edge where at least three distinct materials meet (so at least
//!   three triangles). An edge with three or more triangles but only two materials is a pinch of
//!   one interface, listed in [`Topology::nonmanifold_interface_edges`], not a junction;
//! - a **junction line** is a connected component of junction edges sharing one material set: two
//!   disconnected pieces with the same triple are two lines. Lines with exactly three materials
//!   are *triple* lines; more materials make a higher-order line, kept and reported;
//! - a **junction point** is a vertex where junction edges of more than one line meet, or an end
//!   of an open line.

use crate::core::{Label, UnionFind, material_groups};
use rayon::prelude::*;

/// One interface: the triangles between two materials.
#[derive(Debug, Clone, PartialEq)]
pub struct Interface {
    /// The two materials, `a < b`; triangle normals point from `a` into `b`.
    pub labels: [Label; 2],
    /// Triangle indices, ascending.
    pub triangles: Vec<u32>,
}

/// One cell (label ≠ 0): the closed surface of all triangles that carry its label.
#[derive(Debug, Clone, PartialEq)]
pub struct Cell {
    /// The cell's label (≠ 0).
    pub label: Label,
    /// Triangle indices, ascending.
    pub triangles: Vec<u32>,
    /// `reversed[i]` is true when `triangles[i]` must be flipped to face outward (the cell is the
    /// triangle's `b` side).
    pub reversed: Vec<bool>,
}

/// A maximal connected set of junction edges with the same materials.
#[derive(Debug, Clone, PartialEq)]
pub struct JunctionLine {
    /// The materials meeting along the line, ascending (three for a triple line).
    pub materials: Vec<Label>,
    /// Edge indices into [`Topology::edges`], in chain order when the line is a simple chain.
    pub edges: Vec<u32>,
    /// Vertices in chain order (for a closed line the first vertex is not repeated). Empty when
    /// the line branches (some vertex has more than two of its edges), which is reported.
    pub vertices: Vec<u32>,
    /// True when the line is a closed loop.
    pub closed: bool,
}

impl JunctionLine {
    /// A triple line: exactly three materials meet along it.
    pub fn is_triple(&self) -> bool {
        self.materials.len() == 3
    }
    /// The line is a single chain (open or closed) rather than a branching graph.
    pub fn is_simple(&self) -> bool {
        !self.vertices.is_empty()
    }
}

/// A vertex where several junction lines meet, or where an open line ends.
#[derive(Debug, Clone, PartialEq)]
pub struct JunctionPoint {
    /// The vertex index.
    pub vertex: u32,
    /// Union of the materials of the junction edges at this vertex, ascending.
    pub materials: Vec<Label>,
    /// Lines incident to this vertex (indices into [`Topology::lines`]), ascending.
    pub lines: Vec<u32>,
}

/// Cached connectivity of a multimaterial mesh. Field invariants are documented per field;
/// indices are `u32` throughout.
#[derive(Debug, Clone, PartialEq)]
pub struct Topology {
    /// Every label present (the exterior `0` included when some triangle touches it), ascending.
    pub labels: Vec<Label>,
    /// Interfaces sorted by their label pair.
    pub interfaces: Vec<Interface>,
    /// Index into `interfaces` of each triangle.
    pub triangle_interface: Vec<u32>,
    /// Cells (labels ≠ 0), sorted by label.
    pub cells: Vec<Cell>,
    /// Unique undirected edges `[u, v]`, `u < v`, sorted.
    pub edges: Vec<[u32; 2]>,
    /// `triangle_edges[t][k]` is the edge joining `triangles[t][k]` and `triangles[t][(k+1)%3]`.
    pub triangle_edges: Vec<[u32; 3]>,
    edge_offsets: Vec<u32>,
    /// Triangles around each edge (CSR, see [`Topology::edge_triangles`]).
    edge_incidence: Vec<u32>,
    vertex_offsets: Vec<u32>,
    vertex_incidence: Vec<u32>,
    /// Edges where three or more materials meet, ascending.
    pub junction_edges: Vec<u32>,
    /// Edges with three or more triangles but only two materials (a pinched interface).
    pub nonmanifold_interface_edges: Vec<u32>,
    /// Junction lines, sorted by (materials, smallest edge index).
    pub lines: Vec<JunctionLine>,
    /// For every edge, the line it belongs to, or `u32::MAX` when it is not a junction edge.
    pub edge_line: Vec<u32>,
    /// Junction points, sorted by vertex.
    pub points: Vec<JunctionPoint>,
}

impl Topology {
    /// Builds the connectivity. `materials` must be normalised (`a < b`), as
    /// [`MultiMaterialMesh::new`](super::MultiMaterialMesh::new) guarantees.
    pub fn build(num_vertices: usize, triangles: &[[u32; 3]], materials: &[[Label; 2]]) -> Self {
        let nt = triangles.len();

        // Interfaces (triangles grouped by their pair), labels, cells and the vertex → triangle
        // incidence, as for curves.
        let (groups, triangle_interface) = material_groups::group_by_pair(materials);
        let labels = material_groups::labels_of(&groups);
        let interfaces: Vec<Interface> =
            groups.into_iter().map(|g| Interface { labels: g.labels, triangles: g.elements }).collect();
        let cells: Vec<Cell> = material_groups::cell_groups(&labels, materials)
            .into_iter()
            .map(|c| Cell { label: c.label, triangles: c.elements, reversed: c.reversed })
            .collect();
        let (vertex_offsets, vertex_incidence) = material_groups::vertex_incidence(num_vertices, triangles);

        // Edges, from each vertex to its larger neighbours: sorting a vertex's few sides replaces
        // a global sort of all 3·n_t sides. Fixed blocks keep the numbering thread-independent;
        // edges come out sorted by (u, v).
        const BLOCK: usize = 8192;
        let blocks: Vec<(Vec<[u32; 2]>, Vec<u32>, Vec<u32>)> = (0..num_vertices.div_ceil(BLOCK))
            .into_par_iter()
            .map(|b| {
                let mut edges = Vec::new();
                let mut counts = Vec::new(); // triangles per edge
                let mut codes = Vec::new(); // 3t + k per incidence, grouped by edge
                let mut local: Vec<(u32, u32)> = Vec::new();
                for u in b * BLOCK..((b + 1) * BLOCK).min(num_vertices) {
                    local.clear();
                    let around = &vertex_incidence[vertex_offsets[u] as usize..vertex_offsets[u + 1] as usize];
                    for &t in around {
                        let tri = triangles[t as usize];
                        for k in 0..3 {
                            let (a, c) = (tri[k], tri[(k + 1) % 3]);
                            if a.min(c) as usize == u {
                                local.push((a.max(c), 3 * t + k as u32));
                            }
                        }
                    }
                    local.sort_unstable();
                    let mut i = 0;
                    while i < local.len() {
                        let w = local[i].0;
                        let mut j = i;
                        while j < local.len() && local[j].0 == w {
                            codes.push(local[j].1);
                            j += 1;
                        }
                        edges.push([u as u32, w]);
                        counts.push((j - i) as u32);
                        i = j;
                    }
                }
                (edges, counts, codes)
            })
            .collect();
        let total_edges: usize = blocks.iter().map(|b| b.0.len()).sum();
        let mut edges: Vec<[u32; 2]> = Vec::with_capacity(total_edges);
        let mut edge_offsets: Vec<u32> = Vec::with_capacity(total_edges + 1);
        edge_offsets.push(0);
        let mut edge_incidence: Vec<u32> = Vec::with_capacity(3 * nt);
        let mut triangle_edges = vec![[0u32; 3]; nt];
        for (block_edges, counts, codes) in blocks {
            let mut c = 0;
            for (edge, count) in block_edges.into_iter().zip(counts) {
                let e = edges.len() as u32;
                edges.push(edge);
                for &code in &codes[c..c + count as usize] {
                    let (t, k) = ((code / 3) as usize, (code % 3) as usize);
                    triangle_edges[t][k] = e;
                    edge_incidence.push(t as u32);
                }
                c += count as usize;
                edge_offsets.push(edge_incidence.len() as u32);
            }
        }

        let mut topo = Topology {
            labels,
            interfaces,
            triangle_interface,
            cells,
            edges,
            triangle_edges,
            edge_offsets,
            edge_incidence,
            vertex_offsets,
            vertex_incidence,
            junction_edges: Vec::new(),
            nonmanifold_interface_edges: Vec::new(),
            lines: Vec::new(),
            edge_line: Vec::new(),
            points: Vec::new(),
        };
        topo.build_junctions(materials);
        topo
    }

    /// Triangles incident to edge `e`, ascending.
    pub fn edge_triangles(&self, e: u32) -> &[u32] {
        let e = e as usize;
        &self.edge_incidence[self.edge_offsets[e] as usize..self.edge_offsets[e + 1] as usize]
    }

    /// Triangles incident to vertex `v`, ascending.
    pub fn vertex_triangles(&self, v: u32) -> &[u32] {
        let v = v as usize;
        &self.vertex_incidence[self.vertex_offsets[v] as usize..self.vertex_offsets[v + 1] as usize]
    }

    /// Index of the interface `(a, b)` (either order), if present.
    pub fn interface_index(&self, a: Label, b: Label) -> Option<usize> {
        let key = [a.min(b), a.max(b)];
        self.interfaces.binary_search_by_key(&key, |i| i.labels).ok()
    }

    /// Index of the cell with `label`, if present.
    pub fn cell_index(&self, label: Label) -> Option<usize> {
        self.cells.binary_search_by_key(&label, |c| c.label).ok()
    }

    /// Sorted distinct materials of the triangles around edge `e`.
    pub fn edge_materials(&self, e: u32, materials: &[[Label; 2]]) -> Vec<Label> {
        let mut m: Vec<Label> = self.edge_triangles(e).iter().flat_map(|&t| materials[t as usize]).collect();
        m.sort_unstable();
        m.dedup();
        m
    }

    /// Vertices on a junction line or junction point: `on_junction[v]`.
    pub fn junction_vertex_mask(&self) -> Vec<bool> {
        let mut mask = vec![false; self.vertex_offsets.len() - 1];
        for &e in &self.junction_edges {
            for v in self.edges[e as usize] {
                mask[v as usize] = true;
            }
        }
        mask
    }

    fn build_junctions(&mut self, materials: &[[Label; 2]]) {
        let ne = self.edges.len();
        let mut junction: Vec<(Vec<Label>, u32)> = Vec::new();
        for e in 0..ne as u32 {
            if self.edge_triangles(e).len() < 3 {
                continue;
            }
            let m = self.edge_materials(e, materials);
            if m.len() >= 3 {
                junction.push((m, e));
            } else {
                self.nonmanifold_interface_edges.push(e);
            }
        }
        self.junction_edges = junction.iter().map(|(_, e)| *e).collect();
        junction.sort();
        self.edge_line = vec![u32::MAX; ne];

        // Group by material set; within a group, connected components by union-find on vertices.
        let mut lines: Vec<JunctionLine> = Vec::new();
        let mut start = 0;
        while start < junction.len() {
            let mut end = start;
            while end < junction.len() && junction[end].0 == junction[start].0 {
                end += 1;
            }
            let group: Vec<u32> = junction[start..end].iter().map(|(_, e)| *e).collect();
            let set = junction[start].0.clone();
            for component in connected_edge_components(&group, &self.edges) {
                lines.push(chain_line(set.clone(), component, &self.edges));
            }
            start = end;
        }
        lines.sort_by(|a, b| (&a.materials, a.edges.iter().min()).cmp(&(&b.materials, b.edges.iter().min())));
        for (l, line) in lines.iter().enumerate() {
            for &e in &line.edges {
                self.edge_line[e as usize] = l as u32;
            }
        }

        // Junction points: vertices touching several lines, or ends of open lines.
        let mut vertex_lines: Vec<(u32, u32)> = Vec::new(); // (vertex, line)
        for (l, line) in lines.iter().enumerate() {
            for &e in &line.edges {
                for v in self.edges[e as usize] {
                    vertex_lines.push((v, l as u32));
                }
            }
        }
        vertex_lines.sort_unstable();
        let mut points = Vec::new();
        let mut i = 0;
        while i < vertex_lines.len() {
            let v = vertex_lines[i].0;
            let mut j = i;
            while j < vertex_lines.len() && vertex_lines[j].0 == v {
                j += 1;
            }
            let mut line_ids: Vec<u32> = vertex_lines[i..j].iter().map(|x| x.1).collect();
            let degree_in_first = line_ids.iter().filter(|&&l| l == line_ids[0]).count();
            line_ids.dedup();
            let line_end = line_ids.len() == 1 && degree_in_first == 1;
            if line_ids.len() > 1 || line_end {
                let mut mats: Vec<Label> = line_ids.iter().flat_map(|&l| lines[l as usize].materials.clone()).collect();
                mats.sort_unstable();
                mats.dedup();
                points.push(JunctionPoint { vertex: v, materials: mats, lines: line_ids });
            }
            i = j;
        }
        self.lines = lines;
        self.points = points;
    }
}

/// Connected components of a set of edges (sharing vertices), each sorted ascending, in order of
/// their smallest edge.
fn connected_edge_components(group: &[u32], edges: &[[u32; 2]]) -> Vec<Vec<u32>> {
    let mut verts: Vec<u32> = group.iter().flat_map(|&e| edges[e as usize]).collect();
    verts.sort_unstable();
    verts.dedup();
    let idx = |v: u32| verts.binary_search(&v).unwrap_or(0) as u32;
    let mut sets = UnionFind::new(verts.len());
    for &e in group {
        let [u, v] = edges[e as usize];
        sets.union_keep_smaller(idx(u), idx(v));
    }
    let mut tagged: Vec<(u32, u32)> = group.iter().map(|&e| (sets.find(idx(edges[e as usize][0])), e)).collect();
    tagged.sort_unstable();
    let mut comps: Vec<Vec<u32>> = Vec::new();
    let mut last = u32::MAX;
    for (root, e) in tagged {
        if root != last {
            comps.push(Vec::new());
            last = root;
        }
        comps.last_mut().expect("just pushed").push(e);
    }
    comps.sort_by_key(|c| c[0]);
    comps
}

/// Orders a connected set of edges into a chain when every vertex has degree ≤ 2.
fn chain_line(materials: Vec<Label>, component: Vec<u32>, edges: &[[u32; 2]]) -> JunctionLine {
    let mut adjacency: Vec<(u32, u32)> = Vec::with_capacity(2 * component.len()); // (vertex, edge)
    for &e in &component {
        let [u, v] = edges[e as usize];
        adjacency.push((u, e));
        adjacency.push((v, e));
    }
    adjacency.sort_unstable();
    let neighbours = |v: u32| {
        let lo = adjacency.partition_point(|x| x.0 < v);
        let hi = adjacency.partition_point(|x| x.0 <= v);
        &adjacency[lo..hi]
    };
    let mut degree_ok = true;
    let mut ends: Vec<u32> = Vec::new();
    let mut i = 0;
    while i < adjacency.len() {
        let v = adjacency[i].0;
        let d = neighbours(v).len();
        if d > 2 {
            degree_ok = false;
        }
        if d == 1 {
            ends.push(v);
        }
        i += d;
    }
    if !degree_ok || !(ends.is_empty() || ends.len() == 2) {
        return JunctionLine { materials, edges: component, vertices: Vec::new(), closed: false };
    }
    let closed = ends.is_empty();
    let start = if closed { adjacency[0].0 } else { ends[0] };
    let mut vertices = vec![start];
    let mut chain_edges = Vec::with_capacity(component.len());
    let mut prev_edge = u32::MAX;
    let mut v = start;
    for _ in 0..component.len() {
        let next = neighbours(v).iter().find(|x| x.1 != prev_edge).map(|x| x.1);
        let Some(e) = next else { break };
        chain_edges.push(e);
        let [a, b] = edges[e as usize];
        v = if a == v { b } else { a };
        prev_edge = e;
        if v == start {
            break;
        }
        vertices.push(v);
    }
    JunctionLine { materials, edges: chain_edges, vertices, closed }
}
