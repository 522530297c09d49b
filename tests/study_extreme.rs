//! The stiff and extreme suite (issue 9, item 5): its quick subset against the analytic truths,
//! the equilibrium-doublet builder it rests on, and regressions of the inference bugs it found.
//!
//! Independent truths: the Neumann triangle of the chosen tensions (law of cosines) for the
//! doublet's angles; the symmetric doublet's Young–Dupré relation γ_12 = 2γ_01 cos(ψ/2);
//! closed-form cap volumes; the exact 180° junction of a sphere split by a plane.

use std::f64::consts::PI;
use std::sync::OnceLock;

use mechatlas::geometry::MeshGeometry;
use mechatlas::mesh::volume::cell_volume_at;
use mechatlas::inference::{InferenceRequest, PressureMethod, TensionMethod, TensionsReport, infer};
use mechatlas::mesh::builders::Doublet;
use mechatlas::study::extreme::*;

fn quick_report() -> &'static ExtremeReport {
    static REPORT: OnceLock<ExtremeReport> = OnceLock::new();
    REPORT.get_or_init(|| {
        let r = run_extreme_suite(&ExtremeOptions::quick());
        eprintln!("{}", r.to_markdown());
        r
    })
}

fn case<'a>(r: &'a ExtremeReport, name: &str) -> &'a CaseReport {
    r.cases.iter().find(|c| c.name == name).unwrap_or_else(|| panic!("case {name} missing"))
}

fn analytic(c: &CaseReport) -> &SourceRun {
    c.runs.iter().find(|r| r.source.starts_with("analytic")).expect("analytic run")
}

fn method<'a>(run: &'a SourceRun, name: &str) -> &'a MethodOutcome {
    run.methods.iter().find(|m| m.method == name).unwrap_or_else(|| panic!("method {name} missing in {}", run.source))
}

/// Triangle angle opposite side `a` (law of cosines).
fn opposite(a: f64, b: f64, c: f64) -> f64 {
    ((b * b + c * c - a * a) / (2.0 * b * c)).acos()
}

#[test]
fn doublet_from_tensions_has_the_neumann_angles_and_exact_volumes() {
    for (gammas, direction) in
        [([1.0, 1.0, 1.0], -PI / 2.0), ([1.0, 1.0, 0.1], -PI / 2.0), ([1.0, 1.5, 1.2], -1.3), ([1.0, 10.0, 10.0], -1.5)]
    {
        let d = Doublet::from_tensions(1.0, gammas, direction).expect("admissible tensions");
        let (t0, t1, t2) = d.angles();
        let [g01, g02, g12] = gammas;
        let expect = [PI - opposite(g12, g01, g02), PI - opposite(g02, g01, g12), PI - opposite(g01, g02, g12)];
        for (got, want) in [t0, t1, t2].iter().zip(expect) {
            assert!((got - want).abs() < 1e-9, "{gammas:?}: angle {got} vs Neumann {want}");
        }
        // Lami (γ_ij / sin θ_k constant) as an independent check of the convention.
        let q = [g12 / t0.sin(), g02 / t1.sin(), g01 / t2.sin()];
        assert!((q[0] - q[1]).abs() < 1e-9 * q[0] && (q[0] - q[2]).abs() < 1e-9 * q[0], "{q:?}");
        // Laplace consistency of the three spheres: p_1 − p_2 = 2γ_12 H_12 with p_k = 2γ_0k/R_k
        // (H_12 > 0 when the interface bulges into cell 2).
        let (r1, r2, r12) = d.radii();
        let h12 = if d.interface.sagitta == 0.0 { 0.0 } else { d.interface.sagitta.signum() / r12 };
        let lhs = 2.0 * g01 / r1 - 2.0 * g02 / r2;
        assert!(
            (lhs - 2.0 * g12 * h12).abs() < 1e-9 * (1.0 + lhs.abs()),
            "{gammas:?}: Laplace {lhs} vs {}",
            2.0 * g12 * h12
        );
        // The mesh is valid and its cell volumes converge to the caps' closed form.
        let mesh = d.scaled(10.0).mesh(96);
        assert!(mesh.validate().is_valid());
        let (v1, v2) = d.scaled(10.0).volumes();
        let topo = mesh.topology();
        for (cell, v) in topo.cells.iter().zip([v1, v2]) {
            let got = cell_volume_at(mesh.vertices(), mesh.triangles(), cell);
            assert!((got - v).abs() < 0.01 * v, "{gammas:?} cell {}: mesh volume {got} vs {v}", cell.label);
        }
    }
    // No equilibrium junction when the triangle inequality fails.
    assert!(Doublet::from_tensions(1.0, [1.0, 1.0, 2.5], -PI / 2.0).is_none());
}

#[test]
fn doublet_region_rasterises_to_the_exact_volumes() {
    // Count unit voxels of each label on a lattice: the counts approach the continuous volumes.
    let d = Doublet::from_tensions(1.0, [1.0, 1.0, 1.0], -1.2).unwrap().scaled(15.0);
    let (v1, v2) = d.volumes();
    let ([x0, x1], rad) = d.extent();
    let mut counts = [0usize; 3];
    let n = |a: f64, b: f64| (a.floor() as i64)..=(b.ceil() as i64);
    for x in n(x0 - 1.0, x1 + 1.0) {
        for y in n(-rad - 1.0, rad + 1.0) {
            for z in n(-rad - 1.0, rad + 1.0) {
                counts[d.region([x as f64 + 0.25, y as f64 + 0.5, z as f64 + 0.125]) as usize] += 1;
            }
        }
    }
    assert!(d.interface.sagitta != 0.0);
    for (c, v) in [(counts[1], v1), (counts[2], v2)] {
        assert!((c as f64 - v).abs() < 0.02 * v, "voxel count {c} vs volume {v}");
    }
}

#[test]
fn quick_suite_has_no_crash_and_no_nan() {
    let r = quick_report();
    assert_eq!(r.cases.len(), case_names(true).len());
    for c in &r.cases {
        assert!(!c.runs.is_empty(), "{}: no run", c.name);
        for run in &c.runs {
            if let Some(f) = &run.failure {
                assert!(!f.contains("panicked"), "{} / {}: {f}", c.name, run.source);
            }
            let exact = run.source.starts_with("exact");
            assert!(exact || run.mesh.is_some(), "{} / {}: no mesh ({:?})", c.name, run.source, run.failure);
            assert_eq!(run.methods.len(), if exact { 5 } else { 6 }, "{} / {}", c.name, run.source);
            for m in &run.methods {
                assert!(m.finite, "{} / {} / {}: a non-finite number", c.name, run.source, m.method);
                assert!(
                    !matches!(m.verdict, Verdict::NonFinite | Verdict::Crashed),
                    "{} / {} / {}",
                    c.name,
                    run.source,
                    m.method
                );
                // A method returns values or says why not.
                assert!(m.refusal.is_some() || !m.values.is_empty(), "{} / {} / {}", c.name, run.source, m.method);
                for v in
                    m.values.iter().map(|x| x.1).chain(m.pressures.iter().flat_map(|p| p.values.iter().map(|x| x.1)))
                {
                    assert!(v.is_finite());
                }
            }
        }
    }
    // The JSON round-trips.
    let json = r.to_json();
    let back: ExtremeReport = serde_json::from_str(&json).expect("the JSON parses back");
    assert_eq!(back.cases.len(), r.cases.len());
    let md = r.to_markdown();
    for name in case_names(true) {
        assert!(md.contains(&format!("## {name}")), "markdown lacks {name}");
    }
}

#[test]
fn exact_angles_and_analytic_meshes_have_no_silent_garbage() {
    for c in &quick_report().cases {
        for run in c.runs.iter().filter(|r| r.source.starts_with("analytic") || r.source.starts_with("exact")) {
            for m in &run.methods {
                assert!(m.verdict.is_sound(), "{} / {}: {:?} ({:?})", c.name, m.method, m.verdict, m.explanation);
            }
        }
    }
}

#[test]
fn lami_family_refuses_the_180_degree_junction() {
    let c = case(quick_report(), "contact-180");
    // Exact angles (180°, 90°, 90°): 1/sin θ and ln sin θ are unbounded, so Lami and Lami-log
    // must refuse; the other three return the truth γ = (1.5, 1.5, 0) to rounding.
    let exact = c.runs.iter().find(|r| r.source.starts_with("exact")).expect("exact-angle run");
    for name in ["lami", "loglami"] {
        let m = method(exact, name);
        assert_eq!(m.verdict, Verdict::Refused, "{name}: {:?}", m.values);
        assert!(m.refusal.as_deref().is_some_and(|r| r.contains("refused")), "{name}: {:?}", m.refusal);
    }
    for name in ["yd", "pyd", "ilami"] {
        let m = method(exact, name);
        assert!(m.error.unwrap() < 1e-9, "{name}: {:?}", m.error);
    }
    // On the analytic mesh the measured angle lies a little on either side of 180°: Lami then
    // refuses or is accurate. The others return the truth to the mesh's angle error, and a
    // negative γ_12 (a measured angle beyond 180°) is flagged, never silent.
    let run = analytic(c);
    for name in ["lami", "loglami"] {
        let m = method(run, name);
        assert!(matches!(m.verdict, Verdict::Refused | Verdict::Accurate), "{name}: {:?}", m.verdict);
    }
    for name in ["yd", "pyd", "ilami", "variational"] {
        let m = method(run, name);
        let e = m.error.expect("values");
        assert!(e < 0.05, "{name}: error {e}");
        if m.values.get("1-2").is_some_and(|g| g < 0.0) {
            assert!(m.warnings.iter().any(|w| w.contains("negative tension")), "{name}: {:?}", m.warnings);
        }
    }
}

#[test]
fn young_dupre_on_the_analytic_1_to_10_doublet() {
    // ψ = 2 acos(γ_12 / 2γ_01) = 174.27°: truth (1, 1, 0.1)/0.7. With extrapolated angles on 64
    // segments the angle error is ~0.1°, and YD's condition number ~2.4 keeps the tension error
    // within 0.02 of the mean tension; variational YD (no angles) within 0.005.
    let c = case(quick_report(), "ratio-1-10");
    let run = analytic(c);
    let psi = run.measured_angles_deg.expect("angles")[0];
    assert!((psi - 2.0 * (0.05f64).acos().to_degrees()).abs() < 0.5, "ψ = {psi}");
    let yd = method(run, "yd");
    assert!(yd.error.unwrap() < 0.02, "yd error {:?}", yd.error);
    let ratio = yd.values.get("1-2").unwrap() / yd.values.get("0-1").unwrap();
    assert!((ratio - 0.1).abs() < 0.02, "γ_12/γ_01 = {ratio}");
    assert!(method(run, "variational").error.unwrap() < 0.005);
    // Every method is accurate on the analytic equal-tension doublet and the 50× small cell.
    for name in ["doublet", "small-cell-50x"] {
        for m in &analytic(case(quick_report(), name)).methods {
            assert!(m.error.unwrap() < 0.02, "{name} / {}: {:?}", m.method, m.error);
            for p in &m.pressures {
                assert!(p.error.unwrap() < 0.05, "{name} / {} / {}: {:?}", m.method, p.method, p.error);
            }
        }
    }
}

#[test]
fn image_meshes_of_the_quick_subset_are_valid_and_sound_or_flagged() {
    // The DW meshes exist and are valid; the angle methods on the clean equal-tension doublet
    // stay within 0.3 of the mean tension (the mesher's angle error at 12 voxels per radius).
    for c in &quick_report().cases {
        for run in c.runs.iter().filter(|r| !r.source.starts_with("analytic") && !r.source.starts_with("exact")) {
            let mesh = run.mesh.as_ref().expect("mesh");
            assert!(mesh.valid, "{} / {}", c.name, run.source);
            assert!(mesh.counts.triple_lines >= 1, "{} / {}", c.name, run.source);
        }
    }
    let run = case(quick_report(), "doublet").runs.iter().find(|r| r.source.starts_with("dw")).unwrap();
    let yd = method(run, "yd");
    assert!(yd.error.unwrap() < 0.3, "{:?}", yd.error);
    // The headline property, case by case: every large error is refused, flagged by a warning or
    // the residual, or within condition number × measured angle error.
    for c in &quick_report().cases {
        assert!(c.sound, "{}: {}", c.name, c.verdict);
    }
    assert!(quick_report().sound);
}

#[test]
fn infer_with_every_method_survives_a_refusing_method() {
    // Regression: `infer` with all six methods used to fail as a whole when Lami refused the
    // single (180°) junction of a sphere split by a plane; now the refusal is a warning.
    let mesh = Doublet::symmetric(1.0, 0.0).mesh(48);
    let geometry = MeshGeometry::new(&mesh);
    let request = InferenceRequest {
        tensions: TensionMethod::ALL.to_vec(),
        pressure: Some(PressureMethod::Laplace),
        stress: true,
        ..InferenceRequest::default()
    };
    let (report, _) = infer(&geometry, &request).expect("the other methods still run");
    let Some(TensionsReport::ByMethod(results)) = &report.tensions else { panic!("expected results by method") };
    let names: Vec<&str> = results.iter().map(|(n, _)| n.as_str()).collect();
    assert_eq!(names, ["yd", "pyd", "ilami", "variational"]);
    for name in ["lami", "loglami"] {
        assert!(
            report.warnings.iter().any(|w| w.stage == format!("tensions/{name}") && w.kind == "method_refused"),
            "{:?}",
            report.warnings
        );
    }
    assert!(report.pressures.is_some());
    // A single refusing method is still an error.
    let lami = InferenceRequest { tensions: vec![TensionMethod::Lami], ..InferenceRequest::default() };
    assert!(infer(&geometry, &lami).is_err());
}

#[test]
#[ignore = "the full suite (~20 s with CGAL, boxes up to 119×63×63): cargo test --release --test study_extreme -- --ignored"]
fn full_suite_is_sound() {
    let r = run_extreme_suite(&ExtremeOptions::full());
    if let Ok(dir) = std::env::var("MECHATLAS_EXTREME_OUT") {
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(format!("{dir}/extreme.md"), r.to_markdown()).unwrap();
        std::fs::write(format!("{dir}/extreme.json"), r.to_json()).unwrap();
    }
    for c in &r.cases {
        eprintln!("{}: {}", c.name, c.verdict);
        for run in &c.runs {
            for m in &run.methods {
                assert!(
                    m.finite && !matches!(m.verdict, Verdict::Crashed),
                    "{} / {} / {}",
                    c.name,
                    run.source,
                    m.method
                );
            }
        }
    }
}

#[test]
fn a_negative_tension_is_flagged() {
    // Regression: angles measured past 180° (θ_0 = 184°, θ_1 = θ_2 = 88°) give Young–Dupré a
    // negative γ_12 = 2 cos(θ_0/2) γ_01 < 0, which used to come back without a word.
    use mechatlas::inference::{JunctionData, TensionOptions, TripleJunction, infer_tensions};
    let data = JunctionData {
        interfaces: vec![[0, 1], [0, 2], [1, 2]],
        triple_junctions: vec![TripleJunction {
            materials: [0, 1, 2],
            angles: [184f64.to_radians(), 88f64.to_radians(), 88f64.to_radians()],
            length: 1.0,
        }],
        higher_order_junctions: vec![],
    };
    let t = infer_tensions(TensionMethod::YoungDupre, &data, &TensionOptions::default()).unwrap();
    let g12 = t.get([1, 2]).unwrap();
    let g01 = t.get([0, 1]).unwrap();
    assert!((g12 / g01 - 2.0 * 92f64.to_radians().cos()).abs() < 1e-9, "γ_12/γ_01 = {}", g12 / g01);
    assert!(g12 < 0.0);
    assert!(t.warnings.iter().any(|w| w.kind == "negative_tension" && w.subject.as_deref() == Some("interface 1-2")), "{:?}", t.warnings);
    // Positive tensions carry no such warning.
    let fine = JunctionData {
        triple_junctions: vec![TripleJunction { materials: [0, 1, 2], angles: [2.0 * PI / 3.0; 3], length: 1.0 }],
        ..data
    };
    let t = infer_tensions(TensionMethod::YoungDupre, &fine, &TensionOptions::default()).unwrap();
    assert!(!t.warnings.iter().any(|w| w.kind == "negative_tension"), "{:?}", t.warnings);
}

#[test]
fn the_suite_is_deterministic() {
    // Same options, same seed: the same images, meshes and numbers (timings aside).
    let again = run_extreme_suite(&ExtremeOptions::quick());
    for (a, b) in quick_report().cases.iter().zip(&again.cases) {
        for (ra, rb) in a.runs.iter().zip(&b.runs) {
            for (ma, mb) in ra.methods.iter().zip(&rb.methods) {
                assert_eq!(ma.values, mb.values, "{} / {} / {}", a.name, ra.source, ma.method);
            }
        }
    }
}

#[cfg(feature = "cgal")]
#[test]
fn quick_suite_with_cgal_has_no_crash_and_no_nan() {
    let options = ExtremeOptions { cgal: Some(Default::default()), ..ExtremeOptions::quick() };
    let r = run_extreme_suite(&options);
    assert!(r.meshers.contains(&"cgal".to_string()));
    let mut cgal_runs = 0;
    for c in &r.cases {
        for run in c.runs.iter().filter(|r| r.source.starts_with("cgal")) {
            cgal_runs += 1;
            if let Some(f) = &run.failure {
                assert!(!f.contains("panicked"), "{} / {}: {f}", c.name, run.source);
            }
            for m in &run.methods {
                assert!(
                    m.finite && !matches!(m.verdict, Verdict::Crashed | Verdict::NonFinite),
                    "{} / {}",
                    c.name,
                    m.method
                );
            }
        }
    }
    assert_eq!(cgal_runs, r.cases.len());
}

#[test]
fn variational_warns_when_its_equations_are_far_from_satisfied() {
    // Regression: on meshes of voxel images the variational equations K Γ = 0 are far from
    // satisfied (relative residual 0.05–0.4) and its tensions miss by up to ~1.8, without a
    // warning before. Analytic equilibrium meshes (residual ~1e-5) must stay quiet.
    let r = quick_report();
    let mut warned = 0;
    for c in &r.cases {
        for run in c.runs.iter().filter(|r| !r.source.starts_with("exact")) {
            let m = method(run, "variational");
            let Some(rel) = m.relative_residual else { continue };
            let has = m.warnings.iter().any(|w| w.contains("far from satisfied"));
            if run.source.starts_with("analytic") {
                assert!(rel < 1e-3 && !has, "{} analytic: residual {rel}, {:?}", c.name, m.warnings);
            } else if rel > 0.03 {
                assert!(has, "{} / {}: residual {rel} without a warning", c.name, run.source);
                warned += 1;
            }
        }
    }
    assert!(warned > 0);
}

#[test]
fn variational_stays_quiet_on_a_simulated_equilibrium() {
    // The warning's threshold must not fire on a converged simulated foam (the simulator's
    // vertex force balance is what K Γ = 0 expresses), whose variational tensions are accurate.
    use mechatlas::inference::{adapter, variational_tensions};
    use mechatlas::sim::{SceneSpec, simulate};
    let r = simulate(&SceneSpec { cells: 3, seed: 1, triangles: 4000, ..SceneSpec::default() }).expect("simulates");
    let geometry = MeshGeometry::new(&r.relaxed.mesh);
    let v = variational_tensions(&adapter::gram_blocks(&geometry)).expect("variational");
    assert!(!v.warnings.iter().any(|w| w.kind == "far_from_equilibrium"), "{:?}", v.warnings);
}
