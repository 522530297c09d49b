//! Parity with the Python peer foambryo 0.7.0 on its own benchmark mesh (a simulated 6-cell
//! aggregate at equilibrium, `../shared/fixtures/foambryo/`): our Young-Dupré with foambryo's
//! conventions must reproduce its default tensions (`reference_tensions.txt`).
//!
//! foambryo's conventions (read from its source; comparisons/peers/CONVENTIONS.md): angles
//! from the first ring of triangles (SN eq. 10 as printed: our `AngleEstimator::FirstRing`),
//! plain mean over the edges of a label triple, rows weighted by the triple's length (eq. 42;
//! its division by the total length does not change the solution), mean tension exactly 1.
//! The test is skipped, with a message, when the fixtures folder is absent.

use mechatlas::geometry::{AngleEstimator, MeshGeometry};
use mechatlas::inference::adapter::junction_data;
use mechatlas::inference::{TensionMethod, TensionOptions, infer_tensions};
use std::path::Path;

fn fixtures() -> Option<&'static Path> {
    let dir = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../shared/fixtures/foambryo"));
    if dir.join("Benchmark_original_mesh.rec").is_file() {
        Some(dir)
    } else {
        eprintln!("skipped: ../shared/fixtures/foambryo is absent");
        None
    }
}

fn reference(dir: &Path, name: &str) -> Vec<(Vec<u32>, f64)> {
    std::fs::read_to_string(dir.join(name))
        .unwrap()
        .lines()
        .filter(|l| !l.trim().is_empty())
        .map(|l| {
            let f: Vec<&str> = l.split_whitespace().collect();
            let (keys, value) = f.split_at(f.len() - 1);
            (keys.iter().map(|k| k.parse().unwrap()).collect(), value[0].parse().unwrap())
        })
        .collect()
}

#[test]
fn young_dupre_with_foambryo_conventions_matches_its_tensions() {
    let Some(dir) = fixtures() else { return };
    let data = mechatlas::io::read_mesh(&dir.join("Benchmark_original_mesh.rec")).unwrap();
    let mesh = data.mesh;
    assert!(mesh.validate().is_valid());
    let geometry = MeshGeometry::new(&mesh);
    let (junctions, warnings) = junction_data(&geometry, AngleEstimator::FirstRing);
    assert!(warnings.is_empty(), "{warnings:?}");
    let result = infer_tensions(TensionMethod::YoungDupre, &junctions, &TensionOptions { length_weighting: true, ..TensionOptions::default() }).unwrap();
    let reference = reference(dir, "reference_tensions.txt");
    assert_eq!(reference.len(), 18);
    let mut worst: f64 = 0.0;
    for (pair, gamma) in &reference {
        let got = result.get([pair[0], pair[1]]).unwrap_or_else(|| panic!("no tension for {pair:?}"));
        worst = worst.max((got - gamma).abs());
    }
    // The reference was written by an older foambryo whose mean missed 1 by 3e-9 (CONVENTIONS.md).
    assert!(worst < 1e-6, "max |Δγ| = {worst:e}");
}

#[test]
fn our_default_angles_stay_close_to_the_equilibrium_tensions() {
    // The benchmark mesh is an accurate equilibrium, so its tensions are the truth to ~1e-4;
    // the second-order angle estimator must not move them by more than a few per cent.
    let Some(dir) = fixtures() else { return };
    let mesh = mechatlas::io::read_mesh(&dir.join("Benchmark_original_mesh.rec")).unwrap().mesh;
    let geometry = MeshGeometry::new(&mesh);
    let (junctions, _) = junction_data(&geometry, AngleEstimator::Extrapolated);
    let result = infer_tensions(TensionMethod::YoungDupre, &junctions, &TensionOptions::default()).unwrap();
    let mut errors: Vec<f64> = reference(dir, "reference_tensions.txt")
        .iter()
        .map(|(p, g)| (result.get([p[0], p[1]]).unwrap() - g).abs() / g)
        .collect();
    errors.sort_by(f64::total_cmp);
    let median = errors[errors.len() / 2];
    eprintln!("extrapolated angles on the equilibrium mesh: median relative difference {median:.2e}, max {:.2e}", errors.last().unwrap());
    assert!(median < 0.02, "median {median}");
}
