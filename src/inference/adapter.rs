//! From a [`MultiMaterialMesh`] and its cached [`MeshGeometry`] to the plain inputs of the
//! inference functions. Each function asks the geometry only for what its method needs
//! (junction angles and lengths; curvature and areas; gradients and Gram blocks; membrane
//! tensors and volumes), so a request that does not use a quantity never computes it.
//!
//! [`MultiMaterialMesh`]: crate::mesh::MultiMaterialMesh

use crate::geometry::annulus_angles::{AnnulusSpec, annulus_line_angles};
use crate::geometry::{AngleEstimator, LineAngles, MeshGeometry};

use super::pressures::{Dimension, InterfaceCurvature, LaplaceInput};
use super::stress::{CellStressInput, InterfaceAreaTensor};
use super::tensions::GramBlocks;
use super::{HigherOrderJunction, JunctionData, TripleJunction};
use crate::core::{LabelPair, Warning};

/// Junction lines as plain data: every triple line with its plain mean region angles
/// (SN §A.4.4: the average over the line's edges) from the chosen estimator
/// ([`AngleEstimator::FirstRing`] is SN eq. 10 as printed; [`AngleEstimator::Extrapolated`]
/// removes its first-order chord error) and its length; lines of four or more
/// materials as [`HigherOrderJunction`]s. Also returns warnings for lines whose angles could
/// not be measured (no well-formed edge), which are left out.
pub fn junction_data(geometry: &MeshGeometry<'_>, estimator: AngleEstimator) -> (JunctionData, Vec<Warning>) {
    junction_data_from(geometry, |_, line| <[f64; 3]>::try_from(line.means(estimator)).ok())
}

/// [`junction_data`] with the angles of each triple line fitted over an annulus around it
/// ([`annulus_line_angles`], which reads them beyond the junction's segmentation distortion);
/// a line the annulus cannot fit (its interfaces too small or too short) keeps the angles of
/// `fallback`. Returns the data, the warnings and how many triple lines were fitted.
pub fn junction_data_annulus(
    geometry: &MeshGeometry<'_>,
    spec: &AnnulusSpec,
    fallback: AngleEstimator,
) -> (JunctionData, Vec<Warning>, AnnulusCoverage) {
    let fitted = annulus_line_angles(geometry.mesh(), spec);
    let mut coverage = AnnulusCoverage::default();
    let (data, mut warnings) = junction_data_from(geometry, |l, line| match fitted[l] {
        Some(theta) => {
            coverage.fitted += 1;
            Some(theta)
        }
        None => {
            let fallback = <[f64; 3]>::try_from(line.means(fallback)).ok();
            coverage.fallback += usize::from(fallback.is_some());
            fallback
        }
    });
    if coverage.fallback > 0 {
        warnings.push(Warning::info(
            "annulus_fallback",
            format!(
                "{} of {} triple lines could not be fitted over the annulus [{:.4}, {:.4}] and keep their {} angles",
                coverage.fallback,
                coverage.fitted + coverage.fallback,
                spec.inner,
                spec.outer,
                estimator_name(fallback)
            ),
        ));
    }
    (data, warnings, coverage)
}

/// How many triple lines [`junction_data_annulus`] fitted, and how many kept the fallback angles.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct AnnulusCoverage {
    /// Triple lines whose angles come from the annulus fit.
    pub fitted: usize,
    /// Triple lines the annulus could not fit, which kept the fallback estimator's angles.
    pub fallback: usize,
}

fn estimator_name(e: AngleEstimator) -> &'static str {
    match e {
        AngleEstimator::FirstRing => "first-ring",
        AngleEstimator::Extrapolated => "extrapolated",
    }
}

/// The junction data with the angles of each triple line `l` given by `angles(l, line_angles)`
/// (`None`: the line is left out with a warning).
fn junction_data_from(
    geometry: &MeshGeometry<'_>,
    mut angles: impl FnMut(usize, &LineAngles) -> Option<[f64; 3]>,
) -> (JunctionData, Vec<Warning>) {
    let topo = geometry.mesh().topology();
    let line_angles = geometry.line_angles();
    let lengths = geometry.line_lengths();
    let mut data = JunctionData {
        interfaces: topo.interfaces.iter().map(|i| i.labels).collect(),
        ..Default::default()
    };
    let mut warnings = Vec::new();
    for (l, line) in topo.lines.iter().enumerate() {
        if line.materials.len() > 3 {
            data.higher_order_junctions
                .push(HigherOrderJunction { materials: line.materials.clone(), length: lengths[l] });
            continue;
        }
        if line.materials.len() < 3 {
            continue; // a non-manifold edge of one interface, not a junction of regions
        }
        let Some(a) = angles(l, &line_angles[l]) else {
            let names: Vec<String> = line.materials.iter().map(|m| m.to_string()).collect();
            let name = names.join("-");
            warnings.push(
                Warning::warning(
                    "junction_left_out",
                    format!("junction line {name} has no edge with a well-formed neighbourhood: left out"),
                )
                .about(format!("junction {name}")),
            );
            continue;
        };
        data.triple_junctions.push(TripleJunction {
            materials: [line.materials[0], line.materials[1], line.materials[2]],
            angles: a,
            length: lengths[l],
        });
    }
    (data, warnings)
}

/// Interface areas and mean curvatures for Laplace's law (3D). Interfaces without an interior
/// vertex have no curvature: they are left out with a warning.
pub fn laplace_input(geometry: &MeshGeometry<'_>, length_unit: &str, area_weighting: bool) -> (LaplaceInput, Vec<Warning>) {
    let topo = geometry.mesh().topology();
    let areas = geometry.interface_areas();
    let curv = geometry.interface_curvatures();
    let mut warnings = Vec::new();
    let mut interfaces = Vec::with_capacity(topo.interfaces.len());
    for (m, i) in topo.interfaces.iter().enumerate() {
        match curv[m].mean {
            Some(h) if h.is_finite() => {
                interfaces.push(InterfaceCurvature { pair: i.labels, area: areas[m], curvature: h })
            }
            _ => {
                let name = LabelPair::key_of(i.labels);
                warnings.push(
                    Warning::warning(
                        "interface_left_out",
                        format!("interface {name} has no vertex off the junctions: no curvature, left out of Laplace's law"),
                    )
                    .about(format!("interface {name}")),
                )
            }
        }
    }
    let input = LaplaceInput { interfaces, dimension: Dimension::Three, length_unit: length_unit.into(), area_weighting };
    (input, warnings)
}

/// The Gram blocks of SN §B.4.3 labelled with the topology's interfaces and cells.
pub fn gram_blocks(geometry: &MeshGeometry<'_>) -> GramBlocks {
    let topo = geometry.mesh().topology();
    let g = geometry.gram_blocks();
    GramBlocks {
        interfaces: topo.interfaces.iter().map(|i| i.labels).collect(),
        cells: topo.cells.iter().map(|c| c.label).collect(),
        g_gamma: g.g_gamma.clone(),
        b_p: g.b_p.clone(),
        g_p: g.g_p.clone(),
    }
}

/// Per-cell volume and `Σ_t A_t (I − n_t n_tᵀ)` of each of its interfaces (SN eq. 52).
pub fn stress_inputs(geometry: &MeshGeometry<'_>) -> Vec<CellStressInput> {
    let topo = geometry.mesh().topology();
    let volumes = geometry.cell_volumes();
    let tensors = geometry.membrane_tensors();
    topo.cells
        .iter()
        .zip(volumes)
        .map(|(cell, &volume)| CellStressInput {
            cell: cell.label,
            volume,
            interfaces: topo
                .interfaces
                .iter()
                .zip(tensors)
                .filter(|(i, _)| i.labels.contains(&cell.label))
                .map(|(i, t)| InterfaceAreaTensor { pair: i.labels, tensor: *t })
                .collect(),
        })
        .collect()
}
