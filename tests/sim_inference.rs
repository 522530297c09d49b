//! Cross-check of the simulator and the inference together (issue 7): on converged simulated
//! clusters, tension inference must recover the input tensions (normalised to the gauge of
//! SN eq. 18, mean tension 1).

use mechatlas::geometry::{AngleEstimator, MeshGeometry};
use mechatlas::inference::adapter;
use mechatlas::inference::{TensionMethod, TensionOptions, infer_tensions, variational_tensions};
use mechatlas::sim::*;

#[path = "common/tension_check.rs"]
mod tension_check;
use tension_check::{errors, median};

#[test]
fn inference_recovers_simulated_tensions() {
    for cells in [3, 4] {
        let r = simulate(&SceneSpec { cells, seed: 1, triangles: 4000, ..SceneSpec::default() }).expect("simulates");
        assert!(r.relaxed.converged);
        let geometry = MeshGeometry::new(&r.relaxed.mesh);
        let variational = variational_tensions(&adapter::gram_blocks(&geometry)).expect("variational");
        let ev = errors(&variational.values, &r.tensions);
        let yd_errors = |estimator| {
            let (junctions, _) = adapter::junction_data(&geometry, estimator);
            let yd = infer_tensions(TensionMethod::YoungDupre, &junctions, &TensionOptions::default()).expect("yd");
            errors(&yd.values, &r.tensions)
        };
        let first_ring = yd_errors(AngleEstimator::FirstRing);
        let ey = yd_errors(AngleEstimator::Extrapolated);
        println!("{cells} cells: YD median with first-ring angles {:.2e}", median(first_ring.clone()));
        // First-ring angles (SN eq. 10) carry a first-order error (≈ h̄/R) at this resolution.
        assert!(median(first_ring.clone()) < 0.1, "{cells} cells: first-ring YD errors {first_ring:?}");
        println!("{cells} cells: variational median {:.2e} max {:.2e}; YD median {:.2e} max {:.2e}",
            median(ev.clone()), ev.iter().copied().fold(0.0, f64::max), median(ey.clone()), ey.iter().copied().fold(0.0, f64::max));
        // The variational equations use the vertex force balance the simulator converged:
        // median error < 1 %.
        assert!(median(ev) < 0.01, "{cells} cells: variational errors {:?}", errors(&variational.values, &r.tensions));
        // The second-order (extrapolated) angles: median error below 2 %.
        assert!(median(ey.clone()) < 0.02, "{cells} cells: YD errors {ey:?}");
    }
}
