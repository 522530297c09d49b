//! A summary of a multimaterial mesh — counts, cell volumes, interface areas and curvatures,
//! junction lines with their lengths and mean contact angles, and the validation result — as
//! plain serialisable data (the `info` command's JSON) and as text.
//!
//! Crop faces (docs/design.md, "Crop faces"): the JSON names the far side of a crop interface by
//! the reserved label [`OUTSIDE_IMAGE`] (4294967295, in `labels` and in a junction line's
//! `materials`) and marks the interface `"crop": true`; the text names it `crop`. Files store the
//! same faces as `(0, cell)` with a `crop_face` flag (see `crate::io`).

use crate::geometry::MeshGeometry;
use crate::core::{Label, OUTSIDE_IMAGE};
use crate::mesh::{MeshCounts, MultiMaterialMesh, ValidationReport};
use serde::Serialize;
use std::fmt::Write;

/// One cell of a [`MeshSummary`].
#[derive(Debug, Clone, Serialize)]
pub struct CellSummary {
    /// The cell's label (≠ 0).
    pub label: Label,
    /// The cell's volume, cubic mesh units.
    pub volume: f64,
    /// Number of triangles of its surface.
    pub triangles: usize,
}

/// One interface of a [`MeshSummary`].
#[derive(Debug, Clone, Serialize)]
pub struct InterfaceSummary {
    /// The interface `[a, b]`, `a < b`.
    pub labels: [Label; 2],
    /// Its area, square mesh units.
    pub area: f64,
    /// Number of its triangles.
    pub triangles: usize,
    /// True for a crop interface (`labels[1]` is [`OUTSIDE_IMAGE`]); absent otherwise.
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub crop: bool,
    /// Mean curvature (SN §A.4.5; positive when bulging into `labels[1]`), absent when the
    /// interface has no vertex off the junctions.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mean_curvature: Option<f64>,
}

/// One junction line of a [`MeshSummary`].
#[derive(Debug, Clone, Serialize)]
pub struct LineSummary {
    /// The materials meeting along the line, ascending.
    pub materials: Vec<Label>,
    /// Its length, mesh units.
    pub length: f64,
    /// Number of its edges.
    pub edges: usize,
    /// Whether the line is a closed loop (no end points).
    pub closed: bool,
    /// Mean interior angle of each material along the line, degrees, same order as `materials`
    /// (plain per-edge mean, SN §A.4.4). Empty when no edge is usable.
    pub mean_angles_deg: Vec<f64>,
    /// The same from the second-order estimator (`geometry::AngleEstimator::Extrapolated`, what
    /// `infer --angles extrapolated` uses; its default on a mesh is the first ring).
    pub extrapolated_angles_deg: Vec<f64>,
}

/// What `mechatlas info` prints about a mesh: counts, each cell, interface and junction line, and
/// the validation report.
#[derive(Debug, Clone, Serialize)]
pub struct MeshSummary {
    /// How many vertices, triangles, cells, interfaces and lines.
    pub mesh: MeshCounts,
    /// Each cell, by label.
    pub cells: Vec<CellSummary>,
    /// Each interface, by pair.
    pub interfaces: Vec<InterfaceSummary>,
    /// Each junction line.
    pub lines: Vec<LineSummary>,
    /// Whether the mesh passes [`MultiMaterialMesh::validate`] (warnings allowed).
    pub valid: bool,
    /// The full validation report.
    pub validation: ValidationReport,
}

/// A label as the text report writes it: `crop` for [`OUTSIDE_IMAGE`], else the number.
fn label_text(label: Label) -> String {
    if label == OUTSIDE_IMAGE { "crop".into() } else { label.to_string() }
}

/// Summarises `mesh` (computes areas, volumes, lengths, angles and curvature).
pub fn summarise(mesh: &MultiMaterialMesh) -> MeshSummary {
    let topo = mesh.topology();
    let g = MeshGeometry::new(mesh);
    let validation = mesh.validate();
    let curv = g.interface_curvatures();
    MeshSummary {
        mesh: MeshCounts::of(mesh),
        cells: topo
            .cells
            .iter()
            .zip(g.cell_volumes())
            .map(|(c, &volume)| CellSummary { label: c.label, volume, triangles: c.triangles.len() })
            .collect(),
        interfaces: topo
            .interfaces
            .iter()
            .zip(g.interface_areas())
            .zip(curv)
            .map(|((i, &area), c)| InterfaceSummary {
                labels: i.labels,
                area,
                triangles: i.triangles.len(),
                crop: i.labels[1] == OUTSIDE_IMAGE,
                mean_curvature: c.mean,
            })
            .collect(),
        lines: topo
            .lines
            .iter()
            .zip(g.line_lengths())
            .zip(g.line_angles())
            .map(|((l, &length), a)| LineSummary {
                materials: l.materials.clone(),
                length,
                edges: l.edges.len(),
                closed: l.closed,
                mean_angles_deg: a.mean.iter().map(|x| x.to_degrees()).collect(),
                extrapolated_angles_deg: a.extrapolated.iter().map(|x| x.to_degrees()).collect(),
            })
            .collect(),
        valid: validation.is_valid(),
        validation,
    }
}

impl MeshSummary {
    /// A short human-readable report.
    pub fn to_text(&self) -> String {
        let mut s = String::new();
        let c = &self.mesh;
        let _ = writeln!(
            s,
            "{} vertices, {} triangles, {} cells, {} interfaces, {} triple lines, {} higher-order lines, {} junction points",
            c.vertices, c.triangles, c.cells, c.interfaces, c.triple_lines, c.higher_order_lines, c.junction_points
        );
        let _ = writeln!(s, "cells (label: volume):");
        for cell in &self.cells {
            let _ = writeln!(s, "  {}: {:.6e}", cell.label, cell.volume);
        }
        let _ = writeln!(s, "interfaces (a-b: area, mean curvature):");
        for i in &self.interfaces {
            let h = i.mean_curvature.map_or("-".to_string(), |h| format!("{h:.6e}"));
            let _ = writeln!(s, "  {}-{}: {:.6e}, {}", i.labels[0], label_text(i.labels[1]), i.area, h);
        }
        let _ = writeln!(s, "junction lines (materials: length, edges, mean angles in degrees: first ring | extrapolated):");
        for l in &self.lines {
            let mats: Vec<String> = l.materials.iter().map(|&m| label_text(m)).collect();
            let fmt = |v: &[f64]| v.iter().map(|a| format!("{a:.2}")).collect::<Vec<_>>().join(", ");
            let _ = writeln!(
                s,
                "  {}: {:.6e}, {} edges{}, [{}] | [{}]",
                mats.join("-"),
                l.length,
                l.edges,
                if l.closed { ", closed" } else { "" },
                fmt(&l.mean_angles_deg),
                fmt(&l.extrapolated_angles_deg)
            );
        }
        if self.validation.violations.is_empty() {
            let _ = writeln!(s, "validation: ok");
        } else {
            let _ = writeln!(s, "validation: {}", if self.valid { "ok with warnings" } else { "FAILED" });
            for v in &self.validation.violations {
                let _ = writeln!(s, "  {v}");
            }
        }
        s
    }
}
