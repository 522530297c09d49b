//! `validate()`: every invariant of docs/design.md checked on a mesh, each violation reported.
//!
//! Errors: an open cell surface (some edge used an odd number of times by one cell), an
//! inconsistently oriented cell (directed edges of its outward triangles do not cancel), a cell
//! with non-positive volume, a degenerate (zero-area) triangle, a duplicate triangle.
//! Warnings: a non-manifold edge inside one cell (the cell uses it four or more times; CGAL
//! leaves a few near junctions), a pinched interface edge.

use rayon::prelude::*;

use crate::core::{Label, Severity, Warning};

use super::MultiMaterialMesh;
use crate::core::vector::{cross, dot, sub};
use serde::Serialize;

/// One violated invariant.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Violation {
    /// Cell `label` uses `edges` edges an odd number of times (an open surface); `example` is one.
    OpenCellSurface {
        /// The cell's label.
        label: Label,
        /// Number of such edges.
        edges: usize,
        /// One of them, as its two vertex indices.
        example: [u32; 2],
    },
    /// Cell `label` is closed but its outward triangles disagree in orientation along `edges` edges.
    InconsistentOrientation {
        /// The cell's label.
        label: Label,
        /// Number of such edges.
        edges: usize,
        /// One of them, as its two vertex indices.
        example: [u32; 2],
    },
    /// Cell `label` has volume ≤ 0 with outward orientation (it is inside out or flat).
    NonPositiveVolume {
        /// The cell's label.
        label: Label,
        /// Its signed volume with outward orientation.
        volume: f64,
    },
    /// Triangle `triangle` has (near) zero area relative to its longest edge squared.
    DegenerateTriangle {
        /// Index of the triangle.
        triangle: u32,
    },
    /// Triangles `first` and `second` use the same three vertices.
    DuplicateTriangle {
        /// Index of the first triangle.
        first: u32,
        /// Index of the later one with the same vertices.
        second: u32,
    },
    /// Warning: cell `label` uses `edges` edges four or more times (non-manifold but closed).
    NonManifoldCellEdge {
        /// The cell's label.
        label: Label,
        /// Number of such edges.
        edges: usize,
        /// One of them, as its two vertex indices.
        example: [u32; 2],
    },
    /// Warning: `edges` edges carry three or more triangles of a single interface.
    PinchedInterfaceEdge {
        /// Number of such edges.
        edges: usize,
        /// One of them, as its two vertex indices.
        example: [u32; 2],
    },
}

impl Violation {
    /// Warnings do not make a mesh invalid.
    pub fn is_warning(&self) -> bool {
        matches!(self, Violation::NonManifoldCellEdge { .. } | Violation::PinchedInterfaceEdge { .. })
    }

    /// The violation as a structured [`Warning`]: its kind is the JSON tag (e.g.
    /// `"non_manifold_cell_edge"`); a warning-level violation has [`Severity::Warning`], an
    /// invalidating one [`Severity::Unreliable`].
    pub fn as_warning(&self) -> Warning {
        let (kind, subject) = match self {
            Violation::OpenCellSurface { label, .. } => ("open_cell_surface", Some(format!("cell {label}"))),
            Violation::InconsistentOrientation { label, .. } => ("inconsistent_orientation", Some(format!("cell {label}"))),
            Violation::NonPositiveVolume { label, .. } => ("non_positive_volume", Some(format!("cell {label}"))),
            Violation::DegenerateTriangle { triangle } => ("degenerate_triangle", Some(format!("triangle {triangle}"))),
            Violation::DuplicateTriangle { first, .. } => ("duplicate_triangle", Some(format!("triangle {first}"))),
            Violation::NonManifoldCellEdge { label, .. } => ("non_manifold_cell_edge", Some(format!("cell {label}"))),
            Violation::PinchedInterfaceEdge { .. } => ("pinched_interface_edge", None),
        };
        let severity = if self.is_warning() { Severity::Warning } else { Severity::Unreliable };
        let text = self.to_string();
        let message = text.strip_prefix("warning: ").unwrap_or(&text).to_string();
        let w = Warning::new(severity, kind, message);
        match subject {
            Some(s) => w.about(s),
            None => w,
        }
    }
}

impl std::fmt::Display for Violation {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Violation::OpenCellSurface { label, edges, example } => {
                write!(f, "cell {label} is not closed: {edges} edges are used an odd number of times (e.g. {example:?})")
            }
            Violation::InconsistentOrientation { label, edges, example } => {
                write!(f, "cell {label} is inconsistently oriented along {edges} edges (e.g. {example:?})")
            }
            Violation::NonPositiveVolume { label, volume } => {
                write!(f, "cell {label} has non-positive volume {volume:e} with outward orientation")
            }
            Violation::DegenerateTriangle { triangle } => write!(f, "triangle {triangle} is degenerate (zero area)"),
            Violation::DuplicateTriangle { first, second } => {
                write!(f, "triangles {first} and {second} use the same three vertices")
            }
            Violation::NonManifoldCellEdge { label, edges, example } => {
                write!(f, "warning: cell {label} uses {edges} edges four or more times (non-manifold, e.g. {example:?})")
            }
            Violation::PinchedInterfaceEdge { edges, example } => {
                write!(f, "warning: {edges} edges carry three or more triangles of one interface (e.g. {example:?})")
            }
        }
    }
}

/// The outcome of [`MultiMaterialMesh::validate`]: every violation found.
pub type ValidationReport = crate::core::validation::ValidationReport<Violation>;

impl crate::core::validation::Finding for Violation {
    fn is_warning(&self) -> bool {
        Violation::is_warning(self)
    }
}

/// Relative area below which a triangle is degenerate: |N| ≤ `DEGENERATE_RATIO` · (longest edge)².
pub const DEGENERATE_RATIO: f64 = 1e-12;

pub(super) fn validate(mesh: &MultiMaterialMesh) -> ValidationReport {
    let topo = mesh.topology();
    let tris = mesh.triangles();
    let mats = mesh.materials();
    let x = mesh.vertices();
    let mut violations = Vec::new();

    // Per cell, per edge: count of uses and signed directed-edge sum (outward orientation).
    #[derive(Default, Clone, Copy)]
    struct Tally {
        odd: usize,
        odd_example: [u32; 2],
        unoriented: usize,
        unoriented_example: [u32; 2],
        nonmanifold: usize,
        nonmanifold_example: [u32; 2],
    }
    // Edges in fixed blocks, in parallel; the blocks' tallies are merged in order, so counts and
    // examples (the first edge found) are those of one sequential pass, whatever the thread count.
    const EDGE_BLOCK: usize = 16384;
    let block_tallies: Vec<Vec<Tally>> = (0..topo.edges.len().div_ceil(EDGE_BLOCK))
        .into_par_iter()
        .map(|block| {
            let mut tallies = vec![Tally::default(); topo.cells.len()];
            let mut per_cell: Vec<(usize, i32)> = Vec::new();
            let end = ((block + 1) * EDGE_BLOCK).min(topo.edges.len());
            for e in block * EDGE_BLOCK..end {
                let [u, v] = topo.edges[e];
                per_cell.clear();
                for &t in topo.edge_triangles(e as u32) {
                    let tri = tris[t as usize];
                    let k = (0..3).find(|&k| topo.triangle_edges[t as usize][k] == e as u32).unwrap_or(0);
                    let forward = if tri[k] == u { 1 } else { -1 };
                    for (side, &label) in mats[t as usize].iter().enumerate() {
                        if let Some(c) = topo.cell_index(label) {
                            // The triangle is reversed for its `b` side.
                            per_cell.push((c, if side == 0 { forward } else { -forward }));
                        }
                    }
                }
                per_cell.sort_unstable();
                let mut i = 0;
                while i < per_cell.len() {
                    let c = per_cell[i].0;
                    let mut j = i;
                    let mut sum = 0;
                    while j < per_cell.len() && per_cell[j].0 == c {
                        sum += per_cell[j].1;
                        j += 1;
                    }
                    let count = j - i;
                    let tally = &mut tallies[c];
                    if count % 2 == 1 {
                        if tally.odd == 0 {
                            tally.odd_example = [u, v];
                        }
                        tally.odd += 1;
                    } else if sum != 0 {
                        if tally.unoriented == 0 {
                            tally.unoriented_example = [u, v];
                        }
                        tally.unoriented += 1;
                    }
                    if count >= 4 {
                        if tally.nonmanifold == 0 {
                            tally.nonmanifold_example = [u, v];
                        }
                        tally.nonmanifold += 1;
                    }
                    i = j;
                }
            }
            tallies
        })
        .collect();
    let mut tallies = vec![Tally::default(); topo.cells.len()];
    for block in block_tallies {
        for (total, b) in tallies.iter_mut().zip(block) {
            if total.odd == 0 {
                total.odd_example = b.odd_example;
            }
            if total.unoriented == 0 {
                total.unoriented_example = b.unoriented_example;
            }
            if total.nonmanifold == 0 {
                total.nonmanifold_example = b.nonmanifold_example;
            }
            total.odd += b.odd;
            total.unoriented += b.unoriented;
            total.nonmanifold += b.nonmanifold;
        }
    }
    for (cell, tally) in topo.cells.iter().zip(&tallies) {
        let label = cell.label;
        if tally.odd > 0 {
            violations.push(Violation::OpenCellSurface { label, edges: tally.odd, example: tally.odd_example });
        }
        if tally.unoriented > 0 {
            violations.push(Violation::InconsistentOrientation {
                label,
                edges: tally.unoriented,
                example: tally.unoriented_example,
            });
        }
        if tally.nonmanifold > 0 {
            violations.push(Violation::NonManifoldCellEdge {
                label,
                edges: tally.nonmanifold,
                example: tally.nonmanifold_example,
            });
        }
        if tally.odd == 0 && tally.unoriented == 0 {
            let volume = super::volume::cell_volume_at(mesh.vertices(), mesh.triangles(), cell);
            if !(volume > 0.0) {
                violations.push(Violation::NonPositiveVolume { label, volume });
            }
        }
    }
    if let Some(&e) = topo.nonmanifold_interface_edges.first() {
        violations.push(Violation::PinchedInterfaceEdge {
            edges: topo.nonmanifold_interface_edges.len(),
            example: topo.edges[e as usize],
        });
    }

    let degenerate: Vec<u32> = tris
        .par_iter()
        .enumerate()
        .filter(|(_, tri)| {
            let [a, b, c] = tri.map(|i| x[i as usize]);
            let e1 = sub(b, a);
            let e2 = sub(c, a);
            let e3 = sub(c, b);
            let n = cross(e1, e2);
            let longest = dot(e1, e1).max(dot(e2, e2)).max(dot(e3, e3));
            dot(n, n).sqrt() <= DEGENERATE_RATIO * longest
        })
        .map(|(t, _)| t as u32)
        .collect();
    violations.extend(degenerate.into_iter().map(|triangle| Violation::DegenerateTriangle { triangle }));

    // (sorted vertices, index) keys are distinct, so the parallel unstable sort is deterministic.
    let mut keyed: Vec<([u32; 3], u32)> = tris
        .par_iter()
        .enumerate()
        .map(|(t, tri)| {
            let mut k = *tri;
            k.sort_unstable();
            (k, t as u32)
        })
        .collect();
    keyed.par_sort_unstable();
    for w in keyed.windows(2) {
        if w[0].0 == w[1].0 {
            violations.push(Violation::DuplicateTriangle { first: w[0].1, second: w[1].1 });
        }
    }
    ValidationReport { violations }
}

