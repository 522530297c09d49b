//! From 2D [`MultiMaterialCurves`] to the plain inputs of the (dimension-agnostic) inference
//! functions: junction points with their region angles, and interface curves with their length
//! and mean curvature κ. The same tension functions then apply (a junction point weighs 1), and
//! Laplace's law reads `p_a − p_b = γ κ` ([`Dimension::Two`]).
//!
//! * Region angles: at a vertex where three or more edges meet, the edge directions are sorted by
//!   polar angle; two consecutive directions bound one region (the material their pairs share)
//!   and its interior angle is the counter-clockwise angle between them (they sum to 2π).
//! * Curvature at an interior vertex of an interface (two edges of that interface, consistently
//!   oriented): `κ_v = τ / ((ℓ_in + ℓ_out)/2)`, `τ` the signed turning angle from the incoming to
//!   the outgoing edge (positive to the left). Edges keep `a` on their left (curves convention),
//!   so `κ > 0` when the curve bends around `a` — it bulges into `b` — matching the 3D sign
//!   convention (a circular cell `c` in the medium has `κ = −1/R` on `[0, c]`). The interface
//!   value is the plain mean over its interior vertices; junction vertices are left out.
//!
//! Edge and interface lengths come from [`crate::curves::geometry`], the vertex incidence and the
//! interfaces from the curves' topology. The region angles and the vertex curvatures are this
//! module's own: a junction here is every vertex of three or more edges (so that one whose
//! regions are not distinct is reported, not skipped), its polar angles are taken in `[0, 2π)`,
//! and a curvature vertex is any vertex of exactly two consistently oriented edges of one
//! interface — conventions that [`geometry::junction_angles`](crate::curves::geometry::junction_angles)
//! and [`geometry::vertex_curvatures`](crate::curves::geometry::vertex_curvatures) do not share.
//!
//! [`MultiMaterialCurves`]: crate::curves::MultiMaterialCurves

use std::f64::consts::TAU;

use crate::curves::{MultiMaterialCurves, geometry};

use super::pressures::{Dimension, InterfaceCurvature, LaplaceInput};
use super::{HigherOrderJunction, JunctionData, TripleJunction};
use crate::core::{Label, LabelPair, Warning};

/// Junction points (vertices with three or more edges) as plain data: triple points with their
/// region angles and weight 1 ([`TripleJunction::point`]); points of four or more materials as
/// [`HigherOrderJunction`]s; warnings for points whose neighbourhood is not a proper junction.
pub fn junction_data_2d(curves: &MultiMaterialCurves) -> (JunctionData, Vec<Warning>) {
    let x = curves.vertices();
    let edges = curves.edges();
    let mats = curves.materials();
    let topo = curves.topology();
    let interfaces = topo.interfaces.iter().map(|i| i.labels).collect();
    let mut data = JunctionData { interfaces, ..Default::default() };
    let mut warnings = Vec::new();
    for v in 0..x.len() {
        let inc = topo.vertex_edges(v as u32);
        if inc.len() < 3 {
            continue;
        }
        let mut dirs: Vec<(f64, u32)> = inc
            .iter()
            .map(|&e| {
                let [p, q] = edges[e as usize];
                let other = if p as usize == v { q } else { p };
                let d = [x[other as usize][0] - x[v][0], x[other as usize][1] - x[v][1]];
                (d[1].atan2(d[0]).rem_euclid(TAU), e)
            })
            .collect();
        dirs.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        let n = dirs.len();
        let mut regions: Vec<(Label, f64)> = Vec::with_capacity(n);
        let mut proper = true;
        for i in 0..n {
            let (phi0, e0) = dirs[i];
            let (phi1, e1) = dirs[(i + 1) % n];
            let theta = if i + 1 == n { TAU - phi0 + phi1 } else { phi1 - phi0 };
            let [a0, b0] = mats[e0 as usize];
            let [a1, b1] = mats[e1 as usize];
            let shared: Vec<Label> = [a0, b0].into_iter().filter(|m| *m == a1 || *m == b1).collect();
            if shared.len() != 1 {
                proper = false;
                break;
            }
            regions.push((shared[0], theta));
        }
        regions.sort_by_key(|r| r.0);
        if !proper || regions.windows(2).any(|w| w[0].0 == w[1].0) {
            warnings.push(
                Warning::warning(
                    "improper_junction_left_out",
                    format!("vertex {v}: {n} edges meet but do not bound {n} distinct regions; left out"),
                )
                .about(format!("vertex {v}")),
            );
            continue;
        }
        if n == 3 {
            data.triple_junctions.push(TripleJunction::point(
                [regions[0].0, regions[1].0, regions[2].0],
                [regions[0].1, regions[1].1, regions[2].1],
            ));
        } else {
            data.higher_order_junctions
                .push(HigherOrderJunction { materials: regions.iter().map(|r| r.0).collect(), length: 1.0, cycle: Vec::new(), angles: Vec::new() });
        }
    }
    (data, warnings)
}

/// Interface lengths and mean curvatures for Laplace's law in 2D (see the module docs).
/// Interfaces without an interior vertex are left out with a warning.
pub fn laplace_input_2d(curves: &MultiMaterialCurves, length_unit: &str, area_weighting: bool) -> (LaplaceInput, Vec<Warning>) {
    let x = curves.vertices();
    let edges = curves.edges();
    let mats = curves.materials();
    let topo = curves.topology();
    let length = |e: u32| geometry::edge_length(x, edges[e as usize]);
    // Per interface (in topology order): length, curvature sum, interior vertices.
    let mut per_interface: Vec<(f64, f64, usize)> =
        geometry::interface_lengths(curves).into_iter().map(|len| (len, 0.0, 0)).collect();
    for v in 0..x.len() {
        let inc = topo.vertex_edges(v as u32);
        let &[e0, e1] = inc else { continue };
        if mats[e0 as usize] != mats[e1 as usize] {
            continue;
        }
        // Incoming edge ends at v, outgoing edge starts at v (consistent orientation only).
        let (e_in, e_out) = match (edges[e0 as usize][1] as usize == v, edges[e1 as usize][0] as usize == v) {
            (true, true) => (e0, e1),
            _ if edges[e1 as usize][1] as usize == v && edges[e0 as usize][0] as usize == v => (e1, e0),
            _ => continue,
        };
        let dir = |e: u32| {
            let [p, q] = edges[e as usize];
            [x[q as usize][0] - x[p as usize][0], x[q as usize][1] - x[p as usize][1]]
        };
        let (a, b) = (dir(e_in), dir(e_out));
        let turn = (a[0] * b[1] - a[1] * b[0]).atan2(a[0] * b[0] + a[1] * b[1]);
        let half = 0.5 * (length(e_in) + length(e_out));
        if half > 0.0 {
            let entry = &mut per_interface[topo.edge_interface[e0 as usize] as usize];
            entry.1 += turn / half;
            entry.2 += 1;
        }
    }
    let mut warnings = Vec::new();
    let mut interfaces = Vec::new();
    for (interface, (len, ksum, count)) in topo.interfaces.iter().zip(per_interface) {
        let pair = interface.labels;
        if count == 0 {
            let name = LabelPair::key_of(pair);
            warnings.push(
                Warning::warning(
                    "interface_left_out",
                    format!("interface {name} has no interior vertex: no curvature, left out of Laplace's law"),
                )
                .about(format!("interface {name}")),
            );
            continue;
        }
        interfaces.push(InterfaceCurvature { pair, area: len, curvature: ksum / count as f64 });
    }
    (LaplaceInput { interfaces, dimension: Dimension::Two, length_unit: length_unit.into(), area_weighting }, warnings)
}
