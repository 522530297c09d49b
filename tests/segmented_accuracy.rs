//! Accuracy on segmented images (issue 19): a simulated equilibrium with known tensions and
//! pressures, imaged (membrane signal, PSF σ = (2, 1, 1) voxels, Poisson + read noise, fixed
//! seed), segmented by `synth::segment`, meshed by the default DW mesher; Young–Dupré tensions
//! and variational pressures through the inference pipeline with annulus angles must stay
//! within bounds on both the exact and the segmented labels, and beat the first-ring angles on
//! the segmented ones by a wide margin. Also the annulus estimator alone on an analytic doublet.
//!
//! Bounds: measured (examples/segmented_accuracy.rs, same seeds, `annulus[3,18]s6:trim`) 0.9 %
//! (exact) and 1.2 % (segmented) median tension error with the default annulus (trimmed mean
//! over each line's fits), 8.5 % with first-ring angles on the segmented labels; pressures
//! 3.0–4.6 %. The bounds leave a margin of about 2×.

use mechatlas::geometry::annulus_angles::{AnnulusSpec, annulus_line_angles};
use mechatlas::geometry::{AngleEstimator, MeshGeometry};
use mechatlas::image::LabelImage;
use mechatlas::inference::{InferenceRequest, PressureMethod, infer};
use mechatlas::mesher::{Mesher, dw::DwOptions, mesh_image};
use mechatlas::sim::{SceneSpec, simulate};
use mechatlas::study::metrics::{pressure_errors, tension_errors};
use mechatlas::core::LabelPair;
use mechatlas::study::scene::{SceneKind, SceneTruth, equilibrium_angles, symmetric_doublet};
use mechatlas::study::set::match_labels;
use mechatlas::synth::{Grid, GridSpec, MembraneSpec, OpticsSpec, SegmentSpec, apply_optics, membrane_image, rasterise_labels, segment, to_u16};

/// Median tension and pressure errors of YD + variational pressures on `labels`.
fn errors(labels: &LabelImage, truth: &SceneTruth, annulus: Option<AnnulusSpec>) -> (f64, f64) {
    let mesh = mesh_image(labels, &Mesher::Dw(DwOptions::default())).expect("meshes").mesh;
    let geometry = MeshGeometry::new(&mesh);
    let request = InferenceRequest {
        annulus,
        angle_estimator: AngleEstimator::FirstRing,
        pressure: Some(PressureMethod::Variational),
        stress: false,
        ..InferenceRequest::default()
    };
    let (report, _) = infer(&geometry, &request).expect("infers");
    let Some(t) = report.tensions.as_ref().and_then(|t| t.first()) else { panic!("one tension method") };
    let pairs: Vec<([u32; 2], f64)> = t.values.iter().map(|(k, v)| (k.parse::<LabelPair>().unwrap().labels(), v)).collect();
    let te = tension_errors(&pairs, truth);
    let p = report.pressures.as_ref().expect("pressures");
    let cells: Vec<(u32, f64)> = p.values.iter().map(|(k, v)| (k.parse().unwrap(), v)).collect();
    let pe = pressure_errors(&cells, truth, te.scale);
    assert!(te.missing.is_empty(), "interfaces missing: {:?}", te.missing);
    (te.median.unwrap(), pe.median.unwrap())
}

#[test]
fn annulus_angles_recover_a_segmented_four_cell_equilibrium() {
    let spec = SceneSpec { cells: 4, seed: 4000, triangles: 6000, attempts: 3, ..SceneSpec::default() };
    let sim = simulate(&spec).expect("simulates");
    assert!(sim.truth.residuals.converged);
    let truth = SceneTruth {
        name: "cluster-4".into(),
        kind: SceneKind::Simulated,
        cells: 4,
        tensions: sim.truth.tensions.clone(),
        pressures: sim.truth.pressures.clone(),
    };
    let mesh = &sim.relaxed.mesh;
    // A 128-voxel box along the longest side, 10 voxels of margin (the study's grid).
    let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
    for p in mesh.vertices() {
        for a in 0..3 {
            lo[a] = lo[a].min(p[a]);
            hi[a] = hi[a].max(p[a]);
        }
    }
    let h = (0..3).map(|a| hi[a] - lo[a]).fold(0.0, f64::max) / (128 - 1 - 20) as f64;
    let grid = Grid::fit(mesh, &GridSpec { spacing: [h; 3], margin: 10.0 * h, ..GridSpec::default() }).unwrap();
    let exact = rasterise_labels(mesh, &grid).unwrap();
    let mut image = membrane_image(mesh, &grid, &MembraneSpec::for_spacing([h; 3])).unwrap();
    apply_optics(&mut image, &OpticsSpec { psf_sigma: [2.0 * h, h, h], seed: 1, ..OpticsSpec::default() }).unwrap();
    let segmented = segment(&to_u16(&image), &SegmentSpec::default()).unwrap();
    let (segmented, record) = match_labels(&exact, &segmented);
    assert!(record.missing.is_empty() && record.extra == 0, "{record:?}");

    let annulus = Some(AnnulusSpec::default_for_voxel(h));
    let (t_exact, p_exact) = errors(&exact, &truth, annulus);
    let (t_seg, p_seg) = errors(&segmented, &truth, annulus);
    let (t_seg_first_ring, _) = errors(&segmented, &truth, None);
    eprintln!("annulus: exact {t_exact:.4} / {p_exact:.4}, segmented {t_seg:.4} / {p_seg:.4}; first-ring segmented {t_seg_first_ring:.4}");
    assert!(t_exact < 0.02, "exact labels: median tension error {t_exact}");
    assert!(t_seg < 0.025, "segmented labels: median tension error {t_seg}");
    assert!(t_seg < 0.5 * t_seg_first_ring, "annulus {t_seg} against first-ring {t_seg_first_ring}");
    assert!(p_exact < 0.06 && p_seg < 0.06, "pressures: exact {p_exact}, segmented {p_seg}");
}

#[test]
fn annulus_angles_match_the_analytic_doublet() {
    // Two unit spheres 1.2 apart: the cell angle at the junction circle is 2·acos(−0.6) ≈ 106°.
    let scene = symmetric_doublet("doublet", 1.0, 1.2, 200);
    let truth = &scene.truth;
    let expected = equilibrium_angles(truth.tension(0, 1).unwrap(), truth.tension(0, 2).unwrap(), truth.tension(1, 2).unwrap()).unwrap();
    let angles = annulus_line_angles(&scene.mesh, &AnnulusSpec::default_for_voxel(0.02));
    let topo = scene.mesh.topology();
    let mut checked = 0;
    for (line, theta) in topo.lines.iter().zip(&angles) {
        if line.materials != [0, 1, 2] {
            continue;
        }
        let theta = theta.expect("the junction circle is fitted");
        for r in 0..3 {
            // Measured 0.83° for the cell angles with the default annulus reaching 0.36 of the
            // sphere radius: what a quadratic cross-section leaves of the cap's higher orders.
            assert!((theta[r] - expected[r]).abs().to_degrees() < 1.0, "region {r}: {theta:?} against {expected:?}");
        }
        assert!((theta.iter().sum::<f64>() - std::f64::consts::TAU).abs() < 1e-9);
        checked += 1;
    }
    assert_eq!(checked, 1);
}
