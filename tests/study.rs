//! The small version of the comparison study in the test command (issue 9, item 7): three
//! scenes at 64³ (a simulated 3-cell and 4-cell cluster, the analytic double bubble), one DW
//! setting, the whole road — simulation, synthetic microscopy, segmentation, meshing, every
//! method, scoring against the truth — with bounds on the errors that a regression would break,
//! the determinism of the records, and the pyvista read-back of every exported mesh.
//!
//! Bounds: the truths are the simulator's equilibria (residual ≤ 1e-6) and the closed-form
//! double bubble (all tensions equal, p = 2/r); at 64³ the exact label images give median
//! Young–Dupré errors of a few per cent, the segmented images about twice that.

use mechatlas::study::set::{SetSpec, generate_set};
use mechatlas::study::sweep::{SweepSpec, run_sweep};
use std::path::PathBuf;

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("mechatlas-study-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

#[test]
fn quick_study_recovers_the_truth_on_three_scenes() {
    let dir = scratch("quick");
    let set = generate_set(&SetSpec::quick(), &dir, &mut |_| {}).expect("the quick set generates");
    assert_eq!(set.scenes.len(), 3, "{:?}", set.scenes);
    assert!(set.failed_simulations.is_empty() && set.short.is_empty());
    let cases = run_sweep(&dir, &set, &SweepSpec::quick(), &mut |_| {}).expect("the sweep runs");
    // 2 clusters × (exact, segmented) + the double bubble (exact only).
    assert_eq!(cases.len(), 5);
    for c in &cases {
        assert!(c.failure.is_none(), "{} {}: {:?}", c.scene, c.input, c.failure);
        let mesh = c.mesh.as_ref().expect("mesh stats");
        assert!(mesh.valid, "{} {}: invalid mesh", c.scene, c.input);
        assert_eq!(mesh.cells, c.cells, "{} {}: every cell meshed", c.scene, c.input);
        let q = c.quality.as_ref().expect("quality");
        assert!(q.hausdorff < 3.0, "{} {}: Hausdorff {} voxels", c.scene, c.input, q.hausdorff);
        assert!(q.junction_position_mean.unwrap() < 1.0, "{} {}: lines {:?} voxels off", c.scene, c.input, q.junction_position_mean);
        let yd = &c.tensions["yd/weighted/first-ring"];
        let e = yd.errors.as_ref().expect("YD solved");
        assert!(e.missing.is_empty() && e.spurious.is_empty(), "{} {}: interfaces {:?} {:?}", c.scene, c.input, e.missing, e.spurious);
        let bound = if c.input == "exact" { 0.06 } else { 0.12 };
        assert!(e.median.unwrap() < bound, "{} {}: YD median error {:?}", c.scene, c.input, e.median);
        for (key, m) in c.tensions.iter().chain(&c.pressures) {
            if let Some(e) = &m.errors {
                assert!(e.errors.values().all(|x| x.is_finite()), "{key}: non-finite error");
            }
        }
        // The command's default angles (annulus fits, first-ring where a line cannot be fitted).
        let annulus = c.tensions["yd/weighted/annulus"].errors.as_ref().expect("YD solved from annulus angles");
        assert!(annulus.missing.is_empty(), "{} {}: interfaces {:?}", c.scene, c.input, annulus.missing);
        assert!(annulus.median.unwrap() < bound, "{} {}: YD (annulus) median error {:?}", c.scene, c.input, annulus.median);
        let p = c.pressures["variational/first-ring"].errors.as_ref().expect("pressures");
        assert!(p.median.unwrap() < 0.12, "{} {}: variational pressure error {:?}", c.scene, c.input, p.median);
    }
    // Deterministic: a second sweep from scratch gives the same numbers (timings aside).
    let again = run_sweep(&dir, &set, &SweepSpec { force: true, ..SweepSpec::quick() }, &mut |_| {}).unwrap();
    for (a, b) in cases.iter().zip(&again) {
        assert_eq!(a.mesh, b.mesh);
        assert_eq!(a.quality, b.quality);
        for (k, m) in &a.tensions {
            assert_eq!(m.errors, b.tensions[k].errors, "{k}");
        }
    }
    // Every exported mesh read back by pyvista (the venv of the test command).
    match std::env::var("MECHATLAS_PYTHON") {
        Ok(python) => {
            let script = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("comparisons/study/validate_meshes.py");
            let out = std::process::Command::new(python).arg(&script).arg(&dir).output().expect("python runs");
            assert!(out.status.success(), "pyvista read-back failed: {}{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
        }
        Err(_) => assert!(std::env::var("CI").is_err(), "CI must set MECHATLAS_PYTHON (the pyvista venv)"),
    }
    let _ = std::fs::remove_dir_all(&dir);
}
