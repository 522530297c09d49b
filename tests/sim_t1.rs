//! Simulator with topological transitions (issue 7): a random cluster of more than 7 cells, whose
//! initial packing has a junction line that must vanish, reaches an equilibrium through T1
//! transitions — converged residuals, volumes at their targets, a valid mesh — and tension
//! inference on it recovers the drawn tensions (the cross-check of tests/sim_inference.rs).

use mechatlas::geometry::{AngleEstimator, MeshGeometry};
use mechatlas::inference::adapter;
use mechatlas::inference::{TensionMethod, TensionOptions, infer_tensions, variational_tensions};
use mechatlas::sim::*;

#[path = "common/tension_check.rs"]
mod tension_check;
use tension_check::{errors, median};

#[test]
fn eight_cell_cluster_needs_t1_transitions_and_its_tensions_are_recovered() {
    check_cluster(8, SEED, YD_MEDIAN);
}

/// Ten cells (issue 7's "2–11 and beyond"): the seed's packing needs transitions, some of them
/// performed by resampling (`sim::resample`) where the local surgery does not apply.
#[test]
fn ten_cell_cluster_reaches_equilibrium_through_transitions() {
    // 500 triangles per cell (the 8-cell scene has 625): the discrete junction angles are
    // coarser, so Young–Dupré's bound is looser (measured median 0.85 %); the variational
    // inference, exact on the discrete equilibrium, keeps its bound.
    let r = check_cluster(10, SEED_10, 0.02);
    assert!(r.transitions.iter().any(|t| t.resampled), "this seed was chosen for a resampled transition");
}

fn check_cluster(cells: usize, seed: u64, yd_median: f64) -> SimulationResult {
    let spec = SceneSpec { cells, seed, ..SceneSpec::default() };
    let r = simulate(&spec).expect("simulates");
    // The packing's topology was not the equilibrium's: at least one T1 was performed, and each
    // brought its two cells into contact.
    assert!(!r.transitions.is_empty(), "a T1 transition was expected");
    let topo = r.relaxed.mesh.topology();
    for t in &r.transitions {
        let [d, e] = t.new_contact;
        // A resampled transition may give the line's place to the one fourth cell of both ends.
        assert!((d != e || t.resampled) && !t.removed_line.contains(&d) && !t.removed_line.contains(&e), "{t:?}");
    }
    assert!(r.truth.residuals.converged, "residual {:e}", r.relaxed.force_residual);
    assert!(r.relaxed.force_residual <= 1e-6);
    for (label, v) in &r.relaxed.volumes {
        assert!((v - r.target_volumes[label]).abs() / r.target_volumes[label] <= 1e-8, "cell {label}");
    }
    assert!(r.relaxed.mesh.validate().is_valid());
    assert_eq!(topo.cells.len(), cells);
    // Every interface of the final mesh has its drawn tension, and only those are reported.
    let present: Vec<[u32; 2]> = topo.interfaces.iter().map(|i| i.labels).collect();
    assert_eq!(r.tensions.keys().copied().collect::<Vec<_>>(), present);
    assert_eq!(r.truth.transitions.len(), r.transitions.len());

    let geometry = MeshGeometry::new(&r.relaxed.mesh);
    let variational = variational_tensions(&adapter::gram_blocks(&geometry)).expect("variational");
    let ev = errors(&variational.values, &r.tensions);
    let (junctions, _) = adapter::junction_data(&geometry, AngleEstimator::Extrapolated);
    let yd = infer_tensions(TensionMethod::YoungDupre, &junctions, &TensionOptions::default()).expect("yd");
    let ey = errors(&yd.values, &r.tensions);
    println!(
        "{cells} cells seed {seed}: {} transitions ({} resampled), attempt {}, {:.1} s; variational median {:.2e}; YD median {:.2e} max {:.2e}",
        r.transitions.len(), r.transitions.iter().filter(|t| t.resampled).count(), r.attempt, r.relaxed.seconds, median(ev.clone()), median(ey.clone()), ey.iter().copied().fold(0.0, f64::max)
    );
    assert!(median(ev.clone()) < 0.01, "variational errors {ev:?}");
    assert!(median(ey.clone()) < yd_median, "YD errors {ey:?}");
    r
}

/// A seed whose first attempt needs T1 transitions (measured with `examples/bench_sim sweep 8`).
const SEED: u64 = 6;
/// A 10-cell seed converging on its first attempt (6 transitions, 5 of them resampled).
const SEED_10: u64 = 2;
/// Young-Dupré with the second-order (extrapolated) angles (measured median 0.36 %).
const YD_MEDIAN: f64 = 0.01;
