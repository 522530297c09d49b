//! Connectivity of [`MultiMaterialCurves`](super::MultiMaterialCurves): interfaces, cells,
//! junction points and interface chains. Built from indices and labels only — this module never
//! sees a coordinate, so it can be cached and reused when vertices move.
//!
//! Definitions (the 2D twin of [`crate::mesh::topology`]):
//! - an **interface** `(a, b)` is the set of edges whose material pair is `[a, b]`;
//! - the **cell** `k ≠ 0` is every edge with `k` in its pair; an edge is *reversed* for its `b`
//!   side, so that every oriented edge of the cell runs counter-clockwise around it (cell on the
//!   left, outward normal on the right);
//! - a **junction point** is a vertex with at least three incident edges where at least three
//!   distinct materials meet (the 2D counterpart of a junction line);
//! - an **interface chain** is a maximal path of edges of one interface whose inner vertices are
//!   neither junction points nor vertices where the interface branches or ends (interface degree
//!   ≠ 2). A chain either runs between two such break vertices or is a closed loop.

use crate::core::{Label, material_groups};

/// One interface: the edges between two materials.
#[derive(Debug, Clone, PartialEq)]
pub struct Interface {
    /// The two materials, `a < b`; edge normals point from `a` into `b`.
    pub labels: [Label; 2],
    /// Edge indices, ascending.
    pub edges: Vec<u32>,
}

/// One cell (label ≠ 0): the closed polygon(s) made of every edge that carries its label.
#[derive(Debug, Clone, PartialEq)]
pub struct Cell {
    /// The cell's label (≠ 0).
    pub label: Label,
    /// Edge indices, ascending.
    pub edges: Vec<u32>,
    /// `reversed[i]` is true when `edges[i]` must be flipped to run counter-clockwise around the
    /// cell (the cell is the edge's `b` side).
    pub reversed: Vec<bool>,
}

impl Cell {
    /// The cell's edges as oriented vertex pairs `[tail, head]`, counter-clockwise around it.
    pub fn oriented_edges<'a>(&'a self, edges: &'a [[u32; 2]]) -> impl Iterator<Item = [u32; 2]> + 'a {
        self.edges.iter().zip(&self.reversed).map(move |(&e, &rev)| {
            let [u, v] = edges[e as usize];
            if rev { [v, u] } else { [u, v] }
        })
    }
}

/// A vertex where at least three materials meet.
#[derive(Debug, Clone, PartialEq)]
pub struct JunctionPoint {
    /// The vertex index.
    pub vertex: u32,
    /// Union of the materials of the incident edges, ascending (three for a triple point).
    pub materials: Vec<Label>,
    /// Incident edges, ascending (their angular order needs coordinates: see
    /// [`geometry::junction_angles`](super::geometry::junction_angles)).
    pub edges: Vec<u32>,
}

impl JunctionPoint {
    /// A triple point: exactly three materials meet.
    pub fn is_triple(&self) -> bool {
        self.materials.len() == 3
    }
}

/// A maximal chain of edges of one interface (see the module documentation).
#[derive(Debug, Clone, PartialEq)]
pub struct InterfaceChain {
    /// Index into [`Topology::interfaces`].
    pub interface: u32,
    /// Vertices in chain order: `edges.len() + 1` of them for an open chain; for a closed chain
    /// `edges.len()`, the first vertex not repeated.
    pub vertices: Vec<u32>,
    /// Edges in chain order: `edges[i]` joins `vertices[i]` and `vertices[(i + 1) % n]`.
    pub edges: Vec<u32>,
    /// `reversed[i]` is true when `edges[i]` runs against the chain direction. The chain is
    /// directed along its edges (all false) whenever they agree, i.e. on valid curves.
    pub reversed: Vec<bool>,
    /// Whether the chain is a closed loop (its last vertex joins its first) rather than an open path.
    pub closed: bool,
}

/// Cached connectivity of multimaterial curves. Indices are `u32` throughout.
#[derive(Debug, Clone, PartialEq)]
pub struct Topology {
    /// Every label present (the exterior `0` included when some edge touches it), ascending.
    pub labels: Vec<Label>,
    /// Interfaces sorted by their label pair.
    pub interfaces: Vec<Interface>,
    /// Index into `interfaces` of each edge.
    pub edge_interface: Vec<u32>,
    /// Cells (labels ≠ 0), sorted by label.
    pub cells: Vec<Cell>,
    vertex_offsets: Vec<u32>,
    vertex_incidence: Vec<u32>,
    /// Junction points, sorted by vertex.
    pub points: Vec<JunctionPoint>,
    /// Interface chains, sorted by (interface, smallest edge index).
    pub chains: Vec<InterfaceChain>,
    /// For every edge, the chain it belongs to.
    pub edge_chain: Vec<u32>,
}

impl Topology {
    /// Builds the connectivity. `materials` must be normalised (`a < b`), as
    /// [`MultiMaterialCurves::new`](super::MultiMaterialCurves::new) guarantees, and every index
    /// must be below `num_vertices`.
    pub fn build(num_vertices: usize, edges: &[[u32; 2]], materials: &[[Label; 2]]) -> Self {
        // Interfaces (edges grouped by their pair), labels, cells and the vertex → edge
        // incidence, as for surface meshes.
        let (groups, edge_interface) = material_groups::group_by_pair(materials);
        let labels = material_groups::labels_of(&groups);
        let interfaces: Vec<Interface> =
            groups.into_iter().map(|g| Interface { labels: g.labels, edges: g.elements }).collect();
        let cells: Vec<Cell> = material_groups::cell_groups(&labels, materials)
            .into_iter()
            .map(|c| Cell { label: c.label, edges: c.elements, reversed: c.reversed })
            .collect();
        let (vertex_offsets, vertex_incidence) = material_groups::vertex_incidence(num_vertices, edges);

        let mut topo = Topology {
            labels,
            interfaces,
            edge_interface,
            cells,
            vertex_offsets,
            vertex_incidence,
            points: Vec::new(),
            chains: Vec::new(),
            edge_chain: Vec::new(),
        };
        topo.points = topo.find_junction_points(materials);
        let (chains, edge_chain) = topo.build_chains(edges);
        topo.chains = chains;
        topo.edge_chain = edge_chain;
        topo
    }

    /// Number of vertices of the curves.
    pub fn num_vertices(&self) -> usize {
        self.vertex_offsets.len() - 1
    }

    /// Edges incident to vertex `v`, ascending.
    pub fn vertex_edges(&self, v: u32) -> &[u32] {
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

    /// Index into [`Topology::points`] of the junction point at vertex `v`, if any.
    pub fn point_index(&self, v: u32) -> Option<usize> {
        self.points.binary_search_by_key(&v, |p| p.vertex).ok()
    }

    /// `mask[v]` is true when vertex `v` is a junction point.
    pub fn junction_vertex_mask(&self) -> Vec<bool> {
        let mut mask = vec![false; self.num_vertices()];
        for p in &self.points {
            mask[p.vertex as usize] = true;
        }
        mask
    }

    fn find_junction_points(&self, materials: &[[Label; 2]]) -> Vec<JunctionPoint> {
        let mut points = Vec::new();
        for v in 0..self.num_vertices() as u32 {
            let incident = self.vertex_edges(v);
            if incident.len() < 3 {
                continue;
            }
            let mut mats: Vec<Label> = incident.iter().flat_map(|&e| materials[e as usize]).collect();
            mats.sort_unstable();
            mats.dedup();
            if mats.len() >= 3 {
                points.push(JunctionPoint { vertex: v, materials: mats, edges: incident.to_vec() });
            }
        }
        points
    }

    /// Splits every interface into chains at junction points and at vertices where the interface
    /// does not continue through exactly two of its edges.
    fn build_chains(&self, edges: &[[u32; 2]]) -> (Vec<InterfaceChain>, Vec<u32>) {
        let is_junction = self.junction_vertex_mask();
        let mut edge_chain = vec![u32::MAX; edges.len()];
        let mut chains: Vec<InterfaceChain> = Vec::new();
        for (i, interface) in self.interfaces.iter().enumerate() {
            let i = i as u32;
            // Edges of this interface at vertex v.
            let own =
                |v: u32| self.vertex_edges(v).iter().copied().filter(move |&e| self.edge_interface[e as usize] == i);
            let is_break = |v: u32| is_junction[v as usize] || own(v).count() != 2;
            let start_chain = |first: u32, from: u32, chains: &mut Vec<InterfaceChain>, edge_chain: &mut [u32]| {
                let id = chains.len() as u32;
                let mut vertices = vec![from];
                let mut chain_edges = Vec::new();
                let mut reversed = Vec::new();
                let (mut e, mut v) = (first, from);
                let closed = loop {
                    edge_chain[e as usize] = id;
                    chain_edges.push(e);
                    let [a, b] = edges[e as usize];
                    reversed.push(a != v);
                    v = if a == v { b } else { a };
                    if v == from && !is_break(v) {
                        break true;
                    }
                    vertices.push(v);
                    if is_break(v) {
                        break false;
                    }
                    match own(v).find(|&n| edge_chain[n as usize] == u32::MAX) {
                        Some(next) => e = next,
                        // Both edges at v already taken: only possible when the loop closes.
                        None => break false,
                    }
                };
                let mut chain = InterfaceChain { interface: i, vertices, edges: chain_edges, reversed, closed };
                // Direct the chain along its edges when most of them agree.
                let against = chain.reversed.iter().filter(|&&r| r).count();
                if 2 * against > chain.edges.len() {
                    reverse_chain(&mut chain);
                }
                chains.push(chain);
            };
            // Open chains start at break vertices, then what is left are closed loops.
            for &e in &interface.edges {
                for v in edges[e as usize] {
                    if edge_chain[e as usize] == u32::MAX && is_break(v) {
                        start_chain(e, v, &mut chains, &mut edge_chain);
                    }
                }
            }
            for &e in &interface.edges {
                if edge_chain[e as usize] == u32::MAX {
                    start_chain(e, edges[e as usize][0], &mut chains, &mut edge_chain);
                }
            }
        }
        // Deterministic order: by interface, then smallest edge.
        let mut keyed: Vec<(u32, u32, usize)> = chains
            .iter()
            .enumerate()
            .map(|(c, ch)| (ch.interface, ch.edges.iter().copied().min().unwrap_or(u32::MAX), c))
            .collect();
        keyed.sort_unstable();
        let mut renumber = vec![0u32; chains.len()];
        for (new, &(_, _, old)) in keyed.iter().enumerate() {
            renumber[old] = new as u32;
        }
        let mut slots: Vec<Option<InterfaceChain>> = chains.into_iter().map(Some).collect();
        let chains = keyed.iter().filter_map(|&(_, _, old)| slots[old].take()).collect();
        for c in edge_chain.iter_mut() {
            *c = renumber[*c as usize];
        }
        (chains, edge_chain)
    }
}

/// Reverses the direction of a chain in place (keeping the vertex/edge index relation).
fn reverse_chain(chain: &mut InterfaceChain) {
    if chain.closed {
        // vertices v0..v(n−1), edge i joins v_i and v_(i+1): reversed, start at v0 going backwards.
        chain.vertices[1..].reverse();
        chain.edges.reverse();
        chain.reversed.reverse();
    } else {
        chain.vertices.reverse();
        chain.edges.reverse();
        chain.reversed.reverse();
    }
    for r in chain.reversed.iter_mut() {
        *r = !*r;
    }
}
