//! From 2D [`MultiMaterialCurves`] to the plain inputs of the (dimension-agnostic) inference
//! functions, the 2D twin of [`adapter`](super::adapter): junction points with their region
//! angles, and interfaces with their length and mean curvature κ. The same tension functions
//! then apply (a junction point weighs 1), and Laplace's law reads `p_a − p_b = γ κ`
//! ([`Dimension::Two`]).
//!
//! Every quantity comes from [`crate::curves::geometry`]:
//! * region angles from [`geometry::junction_angles`] (one sector per incident edge,
//!   counter-clockwise, summing to 2π);
//! * interface curvatures from [`geometry::interface_curvatures`]: the plain mean of
//!   `κ_v = φ / ℓ*` (turning angle over dual length) over the interface's chain-interior
//!   vertices, junction points left out; `κ > 0` when the interface bulges into `b`, as in 3D (a
//!   circular cell `c` in the medium has `κ = −1/R` on `[0, c]`);
//! * interface lengths from [`geometry::interface_lengths`].
//!
//! [`MultiMaterialCurves`]: crate::curves::MultiMaterialCurves

use crate::curves::MultiMaterialCurves;
use crate::curves::geometry::{self, JunctionAngles};

use super::pressures::{Dimension, InterfaceCurvature, LaplaceInput};
use super::{HigherOrderJunction, JunctionData, TripleJunction};
use crate::core::{Label, LabelPair, Warning};

/// Junction points as plain data: triple points with their region angles and weight 1
/// ([`TripleJunction::point`]); points of four or more materials as [`HigherOrderJunction`]s
/// with their cyclic order of regions and angles. A vertex where three or more edges meet but do
/// not bound as many distinct regions, consistently oriented, is left out with a warning.
pub fn junction_data_2d(curves: &MultiMaterialCurves) -> (JunctionData, Vec<Warning>) {
    let topo = curves.topology();
    let interfaces = topo.interfaces.iter().map(|i| i.labels).collect();
    let mut data = JunctionData { interfaces, ..Default::default() };
    let mut warnings = Vec::new();
    let angles = geometry::junction_angles(curves);
    for v in 0..topo.num_vertices() as u32 {
        let n = topo.vertex_edges(v).len();
        if n < 3 {
            continue;
        }
        // A vertex of three or more edges but fewer than three materials is no junction point.
        let point = topo.point_index(v).map(|i| (&topo.points[i], &angles[i]));
        let Some((point, junction)) = point.filter(|(p, j)| proper(&p.materials, j)) else {
            warnings.push(
                Warning::warning(
                    "improper_junction_left_out",
                    format!("vertex {v}: {n} edges meet but do not bound {n} distinct regions; left out"),
                )
                .about(format!("vertex {v}")),
            );
            continue;
        };
        let angle_of = |m: &Label| junction.angle_of(*m).unwrap_or(f64::NAN);
        if let [a, b, c] = point.materials[..] {
            data.triple_junctions.push(TripleJunction::point([a, b, c], [a, b, c].map(|m| angle_of(&m))));
        } else {
            let cycle = region_cycle(junction);
            let angles = cycle.iter().map(angle_of).collect();
            data.higher_order_junctions.push(HigherOrderJunction {
                materials: point.materials.clone(),
                length: 1.0,
                cycle,
                angles,
            });
        }
    }
    (data, warnings)
}

/// True when every sector is consistent and each of the point's materials fills exactly one.
fn proper(materials: &[Label], junction: &JunctionAngles) -> bool {
    let mut regions: Vec<Label> = junction.sectors.iter().map(|s| s.material).collect();
    regions.sort_unstable();
    junction.sectors.iter().all(|s| s.consistent) && regions == materials
}

/// The regions around a proper junction point in their cyclic order, starting at the smallest
/// material and going on to its smaller neighbour (the convention of
/// [`adapter::region_cycle`](super::adapter::region_cycle)).
fn region_cycle(junction: &JunctionAngles) -> Vec<Label> {
    let ccw: Vec<Label> = junction.sectors.iter().map(|s| s.material).collect();
    let n = ccw.len();
    let start = (0..n).min_by_key(|&i| ccw[i]).unwrap_or(0);
    let (next, prev) = (ccw[(start + 1) % n], ccw[(start + n - 1) % n]);
    if next <= prev {
        (0..n).map(|k| ccw[(start + k) % n]).collect()
    } else {
        (0..n).map(|k| ccw[(start + n - k) % n]).collect()
    }
}

/// Interface lengths and mean curvatures for Laplace's law in 2D (see the module docs).
/// Interfaces without an interior vertex are left out with a warning.
pub fn laplace_input_2d(
    curves: &MultiMaterialCurves,
    length_unit: &str,
    area_weighting: bool,
) -> (LaplaceInput, Vec<Warning>) {
    let lengths = geometry::interface_lengths(curves);
    let curvatures = geometry::interface_curvatures(curves);
    let mut warnings = Vec::new();
    let mut interfaces = Vec::new();
    for (len, curvature) in lengths.into_iter().zip(curvatures) {
        let pair = curvature.labels;
        let Some(mean) = curvature.mean else {
            let name = LabelPair::key_of(pair);
            warnings.push(
                Warning::warning(
                    "interface_left_out",
                    format!("interface {name} has no interior vertex: no curvature, left out of Laplace's law"),
                )
                .about(format!("interface {name}")),
            );
            continue;
        };
        interfaces.push(InterfaceCurvature { pair, area: len, curvature: mean });
    }
    (LaplaceInput { interfaces, dimension: Dimension::Two, length_unit: length_unit.into(), area_weighting }, warnings)
}
