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
use crate::core::{LabelPair, OUTSIDE_IMAGE, Warning};

/// True for an interface or junction that involves a crop face (the outside of the image): left
/// out of every equation (docs/design.md, "Crop faces").
fn on_crop(labels: &[crate::core::Label]) -> bool {
    labels.contains(&OUTSIDE_IMAGE)
}

/// Junction lines as plain data: every triple line with its plain mean region angles
/// (SN §A.4.4: the average over the line's edges) from the chosen estimator
/// ([`AngleEstimator::FirstRing`] is SN eq. 10 as printed; [`AngleEstimator::Extrapolated`]
/// removes its first-order chord error) and its length; lines of four or more
/// materials as [`HigherOrderJunction`]s. Crop interfaces and the lines along crop faces are left
/// out. Also returns warnings for lines whose angles could not be measured (no well-formed
/// edge), which are left out.
pub fn junction_data(geometry: &MeshGeometry<'_>, estimator: AngleEstimator) -> (JunctionData, Vec<Warning>) {
    junction_data_from(geometry, estimator, |_, line| <[f64; 3]>::try_from(line.means(estimator)).ok())
}

/// [`junction_data`] with the angles of each triple line fitted over an annulus around it
/// ([`annulus_line_angles`], which reads them beyond the junction's segmentation distortion);
/// a line the annulus cannot fit (its interfaces too short, or a cell next to it too small for
/// the annulus, [`AnnulusSpec::min_cell_radius`]) keeps the angles of
/// `fallback`. Returns the data, the warnings and how many triple lines were fitted.
pub fn junction_data_annulus(
    geometry: &MeshGeometry<'_>,
    spec: &AnnulusSpec,
    fallback: AngleEstimator,
) -> (JunctionData, Vec<Warning>, AnnulusCoverage) {
    let fitted = annulus_line_angles(geometry.mesh(), spec);
    let mut coverage = AnnulusCoverage::default();
    let (data, mut warnings) = junction_data_from(geometry, fallback, |l, line| match fitted[l] {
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
                "{} of {} triple lines could not be fitted over the annulus [{:.4}, {:.4}] (interfaces too short, or a cell of equivalent radius below {:.4}) and keep their {} angles",
                coverage.fallback,
                coverage.fitted + coverage.fallback,
                spec.inner,
                spec.outer,
                spec.min_cell_radius,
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
/// (`None`: the line is left out with a warning); lines of four or more materials get the mean
/// angles of `estimator` and their cyclic order of regions ([`region_cycle`]).
fn junction_data_from(
    geometry: &MeshGeometry<'_>,
    estimator: AngleEstimator,
    mut angles: impl FnMut(usize, &LineAngles) -> Option<[f64; 3]>,
) -> (JunctionData, Vec<Warning>) {
    let topo = geometry.mesh().topology();
    let line_angles = geometry.line_angles();
    let lengths = geometry.line_lengths();
    let mut data = JunctionData {
        interfaces: topo.interfaces.iter().map(|i| i.labels).filter(|l| !on_crop(l)).collect(),
        ..Default::default()
    };
    let mut warnings = Vec::new();
    for (l, line) in topo.lines.iter().enumerate() {
        if on_crop(&line.materials) {
            continue;
        }
        if line.materials.len() > 3 {
            let means = line_angles[l].means(estimator);
            let (cycle, angles) = match region_cycle(geometry.mesh(), line) {
                Some(cycle) if means.len() == line.materials.len() => {
                    let angle_of = |m: &crate::core::Label| {
                        line.materials.iter().position(|x| x == m).map_or(f64::NAN, |i| means[i])
                    };
                    let angles: Vec<f64> = cycle.iter().map(angle_of).collect();
                    (cycle, angles)
                }
                _ => (Vec::new(), Vec::new()),
            };
            data.higher_order_junctions.push(HigherOrderJunction {
                materials: line.materials.clone(),
                length: lengths[l],
                cycle,
                angles,
            });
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

/// The regions around a junction line in their cyclic order: from the first of its edges whose
/// triangles' material pairs form one cycle through all the line's materials (each material in
/// exactly two pairs), starting at the smallest material and going on to its smaller neighbour.
/// `None` when no edge of the line has such a neighbourhood.
pub fn region_cycle(mesh: &crate::mesh::MultiMaterialMesh, line: &crate::mesh::JunctionLine) -> Option<Vec<crate::core::Label>> {
    let topo = mesh.topology();
    let n = line.materials.len();
    'edges: for &e in &line.edges {
        let mut pairs: Vec<[crate::core::Label; 2]> =
            topo.edge_triangles(e).iter().map(|&t| mesh.materials()[t as usize]).collect();
        pairs.sort_unstable();
        pairs.dedup();
        if pairs.len() != n {
            continue;
        }
        let neighbours = |m: crate::core::Label| -> Vec<crate::core::Label> {
            pairs.iter().filter(|p| p.contains(&m)).map(|p| if p[0] == m { p[1] } else { p[0] }).collect()
        };
        if line.materials.iter().any(|&m| neighbours(m).len() != 2) {
            continue;
        }
        let start = line.materials[0];
        let first = neighbours(start);
        let mut cycle = vec![start, first[0].min(first[1])];
        while cycle.len() < n {
            let (prev, here) = (cycle[cycle.len() - 2], cycle[cycle.len() - 1]);
            let next = neighbours(here).into_iter().find(|&m| m != prev)?;
            if cycle.contains(&next) {
                continue 'edges;
            }
            cycle.push(next);
        }
        if neighbours(cycle[n - 1]).contains(&start) {
            return Some(cycle);
        }
    }
    None
}

/// Interface areas and mean curvatures for Laplace's law (3D). Interfaces without an interior
/// vertex have no curvature: they are left out with a warning. Crop interfaces are left out.
pub fn laplace_input(geometry: &MeshGeometry<'_>, length_unit: &str, area_weighting: bool) -> (LaplaceInput, Vec<Warning>) {
    let topo = geometry.mesh().topology();
    let areas = geometry.interface_areas();
    let curv = geometry.interface_curvatures();
    let mut warnings = Vec::new();
    let mut interfaces = Vec::with_capacity(topo.interfaces.len());
    for (m, i) in topo.interfaces.iter().enumerate() {
        if on_crop(&i.labels) {
            continue;
        }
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

/// The Gram blocks of SN §B.4.3 labelled with the topology's interfaces and cells, without the
/// crop interfaces (the geometry already leaves the vertices of crop faces out of the sums).
pub fn gram_blocks(geometry: &MeshGeometry<'_>) -> GramBlocks {
    let topo = geometry.mesh().topology();
    let g = geometry.gram_blocks();
    let kept: Vec<usize> = (0..topo.interfaces.len()).filter(|&m| !on_crop(&topo.interfaces[m].labels)).collect();
    let nc = topo.cells.len();
    GramBlocks {
        interfaces: kept.iter().map(|&m| topo.interfaces[m].labels).collect(),
        cells: topo.cells.iter().map(|c| c.label).collect(),
        g_gamma: faer::Mat::from_fn(kept.len(), kept.len(), |i, j| g.g_gamma[(kept[i], kept[j])]),
        b_p: faer::Mat::from_fn(kept.len(), nc, |i, k| g.b_p[(kept[i], k)]),
        g_p: g.g_p.clone(),
    }
}

/// Per-cell volume and `Σ_t A_t (I − n_t n_tᵀ)` of each of its interfaces (SN eq. 52), for
/// every cell not cut by the image border (a cut cell's volume and surface are only the part
/// inside the image, so it has no stress).
pub fn stress_inputs(geometry: &MeshGeometry<'_>) -> Vec<CellStressInput> {
    let topo = geometry.mesh().topology();
    let volumes = geometry.cell_volumes();
    let tensors = geometry.membrane_tensors();
    let cut = geometry.mesh().cut_cells();
    topo.cells
        .iter()
        .zip(volumes)
        .filter(|(cell, _)| cut.binary_search(&cell.label).is_err())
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
