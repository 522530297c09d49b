//! Force inference on analytic meshes through the geometry adapter: the symmetric doublet of
//! two spheres of radius R with centres 2d apart, cut by their bisector plane. Its contact
//! angle is θ_1 = θ_2 = arccos(−d/R) and the Neumann triangle with γ_01 = γ_02 = 1 gives
//! γ_12 = 2 cos(θ_0/2) = 2d/R (θ_0 = 2π − 2θ_1); both pressures are 2γ_01/R, the flat interface
//! has H = 0.

use mechatlas::geometry::{AngleEstimator, MeshGeometry};
use mechatlas::inference::adapter::{gram_blocks, junction_data, laplace_input, stress_inputs};
use mechatlas::inference::*;
use mechatlas::mesh::builders::Doublet;

const R: f64 = 1.0;
const D: f64 = 0.3;

fn relative_errors(segments: usize, estimator: AngleEstimator) -> Vec<(String, f64, Option<f64>)> {
    let mesh = Doublet::symmetric(R, D).mesh(segments);
    let geometry = MeshGeometry::new(&mesh);
    let (data, warnings) = junction_data(&geometry, estimator);
    assert!(warnings.is_empty(), "{warnings:?}");
    assert_eq!(data.triple_junctions.len(), 1);
    let (t0, t1, _) = Doublet::symmetric(R, D).angles();
    let measured = data.triple_junctions[0].angles;
    println!("{segments} segments: θ_0 measured {:.5}° exact {:.5}°, θ_1 measured {:.5}° exact {:.5}°", measured[0].to_degrees(), t0.to_degrees(), measured[1].to_degrees(), t1.to_degrees());
    let truth = 2.0 * D / R;
    let mut out = Vec::new();
    let ratio = |r: &TensionResult| r.get([1, 2]).unwrap() / (0.5 * (r.get([0, 1]).unwrap() + r.get([0, 2]).unwrap()));
    for method in TensionMethod::ANGLE_BASED {
        let r = infer_tensions(method, &data, &TensionOptions::default()).unwrap();
        out.push((method.name().to_string(), (ratio(&r) - truth).abs() / truth, r.condition_number));
    }
    let gram = gram_blocks(&geometry);
    let r = variational_tensions(&gram).unwrap();
    out.push(("variational".into(), (ratio(&r) - truth).abs() / truth, r.condition_number));
    out
}

#[test]
fn symmetric_doublet_mesh_every_method_converges() {
    let coarse = relative_errors(48, AngleEstimator::FirstRing);
    let fine = relative_errors(192, AngleEstimator::FirstRing);
    for ((name, ec, cc), (_, ef, cf)) in coarse.iter().zip(&fine) {
        println!("{name:<12} rel. error {ec:.3e} (48 segments) → {ef:.3e} (192), condition {cc:?} → {cf:?}");
    }
    for ((name, ec, _), (_, ef, _)) in coarse.iter().zip(&fine) {
        if name == "variational" {
            // Second order in the mesh size: ×4 segments gives ≥ ×10 smaller error.
            assert!(*ef <= 1e-3 && *ef <= ec / 10.0, "{name}: {ec} → {ef}");
        } else {
            // The angle methods inherit the first-order error of the measured junction angles
            // (the first ring of triangles leaves the line along a chord, not the tangent):
            // ×4 segments gives ≈ ×4 smaller error.
            assert!(*ef <= 0.05 && *ef <= ec / 3.0, "{name}: {ec} → {ef}");
        }
    }
}

#[test]
fn extrapolated_angles_give_every_angle_method_1e3_on_a_fine_mesh() {
    // The second-order angle estimator (geometry::angles) removes the chord error: the issue's
    // bound, relative error ≤ 1e-3 on a fine mesh, decreasing with refinement.
    let coarse = relative_errors(48, AngleEstimator::Extrapolated);
    let fine = relative_errors(192, AngleEstimator::Extrapolated);
    for ((name, ec, _), (_, ef, _)) in coarse.iter().zip(&fine) {
        println!("{name:<12} extrapolated angles: rel. error {ec:.3e} (48) → {ef:.3e} (192)");
        assert!(*ef <= 1e-3 && ef <= ec, "{name}: {ec} → {ef}");
    }
}

#[test]
fn doublet_mesh_pressures_and_stress() {
    let mesh = Doublet::symmetric(R, D).mesh(160);
    let geometry = MeshGeometry::new(&mesh);
    let (data, _) = junction_data(&geometry, AngleEstimator::FirstRing);
    let t = infer_tensions(TensionMethod::YoungDupre, &data, &TensionOptions::default()).unwrap();
    let g01 = t.get([0, 1]).unwrap();
    let (input, w) = laplace_input(&geometry, "µm", true);
    assert!(w.is_empty(), "{w:?}");
    let p = laplace_pressures(&input, &t.estimate).unwrap();
    let expect = 2.0 * g01 / R;
    for cell in ["1", "2"] {
        let got = p.values.get(cell).unwrap();
        println!("Laplace p_{cell} = {got} (expected {expect}), std error {:?}", p.std_errors.get(cell));
        assert!((got - expect).abs() < 2e-2 * expect, "p_{cell} = {got}, expected {expect}");
    }
    let gram = gram_blocks(&geometry);
    let pv = variational_pressures(&gram, &t.estimate, "µm").unwrap();
    for cell in ["1", "2"] {
        let got = pv.values.get(cell).unwrap();
        println!("variational p_{cell} = {got} (expected {expect})");
        assert!((got - expect).abs() < 2e-2 * expect, "variational p_{cell} = {got}, expected {expect}");
    }
    let (stress, w) = cell_stresses(&stress_inputs(&geometry), &t.estimate, &p.estimate).unwrap();
    assert!(w.is_empty());
    assert_eq!(stress.len(), 2);
    // Axisymmetry about x: x is a principal axis, and the two transverse stresses are equal.
    for (_, s) in &stress {
        let axis = (0..3).find(|&r| s.eigenvectors[r][0].abs() > 0.999).expect("x is a principal axis");
        let others: Vec<f64> = (0..3).filter(|&r| r != axis).map(|r| s.eigenvalues[r]).collect();
        assert!((others[0] - others[1]).abs() < 1e-2 * others[0].abs().max(1e-3), "{s:?}");
    }
}

/// The pipeline computes only what a request needs, and its timings show it: Young–Dupré alone
/// touches junction angles only; adding variational tensions adds the Gram blocks; Laplace
/// pressures add curvature; stress adds the membrane tensors. The JSON has the DESIGN shape.
#[test]
fn pipeline_computes_only_what_is_requested() {
    let mesh = Doublet::symmetric(R, D).mesh(48);
    let stages = |request: &InferenceRequest| {
        let geometry = MeshGeometry::new(&mesh);
        let (report, timings) = infer(&geometry, request).unwrap();
        (report, timings.iter().map(|(k, _)| k.to_string()).collect::<Vec<String>>())
    };
    let only_yd = InferenceRequest { pressure: None, stress: false, ..Default::default() };
    let (_, s) = stages(&only_yd);
    assert_eq!(s, vec!["geometry_junctions", "tension_yd", "tensions_wall"]);
    let with_var = InferenceRequest {
        tensions: vec![TensionMethod::Variational],
        pressure: Some(PressureMethod::Variational),
        stress: false,
        ..Default::default()
    };
    let (_, s) = stages(&with_var);
    assert_eq!(s, vec!["geometry_gram", "tension_variational", "tensions_wall", "pressure"]);
    let full = InferenceRequest {
        tensions: TensionMethod::ALL.to_vec(),
        pressure: Some(PressureMethod::Laplace),
        stress: true,
        ..Default::default()
    };
    let (report, s) = stages(&full);
    assert!(s.contains(&"geometry_curvature".to_string()) && s.contains(&"geometry_stress".to_string()));
    let v = serde_json::to_value(&report).unwrap();
    for m in TensionMethod::ALL {
        assert!(v["tensions"][m.name()]["values"]["1-2"].is_number(), "{}", m.name());
    }
    assert_eq!(v["pressures"]["length_unit"], "µm");
    assert!(v["stress"]["cells"]["2"]["eigenvalues"].is_array());
}

/// Deterministic output regardless of the thread count: the whole request's JSON is identical
/// with 1 and 2 rayon threads.
#[test]
fn pipeline_output_independent_of_thread_count() {
    let mesh = Doublet::symmetric(R, D).mesh(64);
    let request = InferenceRequest {
        tensions: TensionMethod::ALL.to_vec(),
        pressure: Some(PressureMethod::Laplace),
        stress: true,
        ..Default::default()
    };
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| {
            let geometry = MeshGeometry::new(&mesh);
            serde_json::to_string(&infer(&geometry, &request).unwrap().0).unwrap()
        })
    };
    assert_eq!(run(1), run(2));
}
