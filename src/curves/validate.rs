//! `validate()` for multimaterial curves: every invariant of the 2D twin checked, each violation
//! reported (not just the first).
//!
//! Errors: an open cell boundary (some vertex carries an odd number of the cell's edges), an
//! inconsistently oriented cell (a vertex with as many of the cell's edges on each side but not
//! as many incoming as outgoing once they are oriented counter-clockwise — a reversed edge), a
//! closed cell with non-positive signed area (inside out), a zero-length edge, a duplicate edge.
//! Warnings: a vertex where a cell's boundary touches itself (four or more of its edges: closed
//! but not a simple polygon), a vertex with three or more edges but only two materials (a pinched
//! interface).

use crate::core::Label;

use super::MultiMaterialCurves;
use serde::Serialize;

/// One violated invariant.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Violation {
    /// Cell `label` has `vertices` vertices carrying an odd number of its edges; `example` is one.
    OpenCellBoundary {
        /// The cell's label.
        label: Label,
        /// Number of such vertices.
        vertices: usize,
        /// The index of one such vertex.
        example: u32,
    },
    /// Cell `label` is closed but at `vertices` vertices its counter-clockwise edges do not come
    /// in and go out equally often (some edge runs the wrong way); `example` is one.
    InconsistentOrientation {
        /// The cell's label.
        label: Label,
        /// Number of such vertices.
        vertices: usize,
        /// The index of one such vertex.
        example: u32,
    },
    /// Cell `label` is closed and consistently oriented but its signed area is ≤ 0.
    NonPositiveArea {
        /// The cell's label.
        label: Label,
        /// Its signed area with counter-clockwise orientation.
        area: f64,
    },
    /// Edge `edge` has (near) zero length relative to the extent of the curves.
    DegenerateEdge {
        /// Index of the edge.
        edge: u32,
    },
    /// Edges `first` and `second` join the same two vertices.
    DuplicateEdge {
        /// Index of the first edge.
        first: u32,
        /// Index of the later one with the same vertices.
        second: u32,
    },
    /// Warning: the boundary of cell `label` passes `vertices` vertices more than once.
    NonManifoldCellVertex {
        /// The cell's label.
        label: Label,
        /// Number of such vertices.
        vertices: usize,
        /// The index of one such vertex.
        example: u32,
    },
    /// Warning: `vertices` vertices carry three or more edges but only two materials.
    PinchedInterfaceVertex {
        /// Number of such vertices.
        vertices: usize,
        /// The index of one such vertex.
        example: u32,
    },
}

impl Violation {
    /// Warnings do not make the curves invalid.
    pub fn is_warning(&self) -> bool {
        matches!(self, Violation::NonManifoldCellVertex { .. } | Violation::PinchedInterfaceVertex { .. })
    }
}

impl std::fmt::Display for Violation {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Violation::OpenCellBoundary { label, vertices, example } => write!(
                f,
                "cell {label} is not closed: {vertices} vertices carry an odd number of its edges (e.g. vertex {example})"
            ),
            Violation::InconsistentOrientation { label, vertices, example } => write!(
                f,
                "cell {label} is inconsistently oriented: at {vertices} vertices its edges do not come in and go out equally often (e.g. vertex {example})"
            ),
            Violation::NonPositiveArea { label, area } => {
                write!(f, "cell {label} has non-positive area {area:e} with counter-clockwise orientation")
            }
            Violation::DegenerateEdge { edge } => write!(f, "edge {edge} has zero length"),
            Violation::DuplicateEdge { first, second } => {
                write!(f, "edges {first} and {second} join the same two vertices")
            }
            Violation::NonManifoldCellVertex { label, vertices, example } => write!(
                f,
                "warning: the boundary of cell {label} passes {vertices} vertices more than once (e.g. vertex {example})"
            ),
            Violation::PinchedInterfaceVertex { vertices, example } => write!(
                f,
                "warning: {vertices} vertices carry three or more edges of only two materials (e.g. vertex {example})"
            ),
        }
    }
}

/// The outcome of [`MultiMaterialCurves::validate`]: every violation found.
pub type ValidationReport = crate::core::validation::ValidationReport<Violation>;

impl crate::core::validation::Finding for Violation {
    fn is_warning(&self) -> bool {
        Violation::is_warning(self)
    }
}

/// Relative length below which an edge is degenerate: `L ≤ DEGENERATE_RATIO · D`, with `D` the
/// diagonal of the bounding box of all vertices.
pub const DEGENERATE_RATIO: f64 = 1e-12;

/// A count of offending vertices with the first one seen.
#[derive(Default, Clone, Copy)]
struct Tally {
    count: usize,
    example: u32,
}

impl Tally {
    fn add(&mut self, v: u32) {
        if self.count == 0 {
            self.example = v;
        }
        self.count += 1;
    }
}

pub(super) fn validate(curves: &MultiMaterialCurves) -> ValidationReport {
    let topo = curves.topology();
    let edges = curves.edges();
    let mats = curves.materials();
    let x = curves.vertices();
    let mut violations = Vec::new();

    // Per cell: at each vertex, how many of the cell's edges touch it and how many of them,
    // oriented counter-clockwise, leave it minus arrive at it.
    let mut uses: Vec<(u32, i32)> = Vec::new(); // (vertex, +1 outgoing / −1 incoming)
    for cell in &topo.cells {
        uses.clear();
        for [tail, head] in cell.oriented_edges(edges) {
            uses.push((tail, 1));
            uses.push((head, -1));
        }
        uses.sort_unstable();
        let (mut open, mut unoriented, mut nonmanifold) = (Tally::default(), Tally::default(), Tally::default());
        for group in uses.chunk_by(|p, q| p.0 == q.0) {
            let v = group[0].0;
            let balance: i32 = group.iter().map(|u| u.1).sum();
            if group.len() % 2 == 1 {
                open.add(v);
            } else if balance != 0 {
                unoriented.add(v);
            }
            if group.len() >= 4 {
                nonmanifold.add(v);
            }
        }
        let label = cell.label;
        if open.count > 0 {
            violations.push(Violation::OpenCellBoundary { label, vertices: open.count, example: open.example });
        }
        if unoriented.count > 0 {
            violations.push(Violation::InconsistentOrientation {
                label,
                vertices: unoriented.count,
                example: unoriented.example,
            });
        }
        if nonmanifold.count > 0 {
            violations.push(Violation::NonManifoldCellVertex {
                label,
                vertices: nonmanifold.count,
                example: nonmanifold.example,
            });
        }
        if open.count == 0 && unoriented.count == 0 {
            let area = super::geometry::cell_area(curves, cell);
            if !(area > 0.0) {
                violations.push(Violation::NonPositiveArea { label, area });
            }
        }
    }

    // Pinched vertices: three or more edges, two materials.
    let mut pinched = Tally::default();
    for v in 0..curves.num_vertices() as u32 {
        let incident = topo.vertex_edges(v);
        if incident.len() >= 3 && topo.point_index(v).is_none() {
            let first = mats[incident[0] as usize];
            if incident.iter().all(|&e| mats[e as usize] == first) {
                pinched.add(v);
            }
        }
    }
    if pinched.count > 0 {
        violations.push(Violation::PinchedInterfaceVertex { vertices: pinched.count, example: pinched.example });
    }

    // Zero-length edges, relative to the extent of the curves.
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for p in x {
        for k in 0..2 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    }
    let diagonal = if x.is_empty() { 0.0 } else { (hi[0] - lo[0]).hypot(hi[1] - lo[1]) };
    for (e, &edge) in edges.iter().enumerate() {
        if super::geometry::edge_length(x, edge) <= DEGENERATE_RATIO * diagonal {
            violations.push(Violation::DegenerateEdge { edge: e as u32 });
        }
    }

    // Duplicate edges: the same unordered vertex pair, whatever the labels or direction.
    let mut keyed: Vec<([u32; 2], u32)> =
        edges.iter().enumerate().map(|(e, &[u, v])| ([u.min(v), u.max(v)], e as u32)).collect();
    keyed.sort_unstable();
    for w in keyed.windows(2) {
        if w[0].0 == w[1].0 {
            violations.push(Violation::DuplicateEdge { first: w[0].1, second: w[1].1 });
        }
    }
    ValidationReport { violations }
}
