//! Force inference on analytic equilibria built directly as plain data (no mesh, no image):
//! junction angles from the Neumann triangle of chosen tensions, curvatures from Laplace's law
//! of chosen pressures, Gram blocks with a chosen (Γ, P) in the kernel of M, area tensors of
//! spheres and boxes.

use std::f64::consts::{PI, TAU};

use faer::Mat;
use mechatlas::inference::*;

fn deg(x: f64) -> f64 {
    x.to_radians()
}

/// Region angles `[θ_i, θ_j, θ_k]` of a triple junction in equilibrium with tensions
/// `γ_ij, γ_ik, γ_jk` (the Neumann triangle).
///
/// Derivation: the unit tangents `t_ij, t_ik, t_jk` of the three interfaces leaving the line
/// satisfy `γ_ij t_ij + γ_ik t_ik + γ_jk t_jk = 0`, so the three vectors `γ t` close a triangle.
/// Region i lies between interfaces ij and ik, so `t_ij · t_ik = cos θ_i`. Squaring
/// `γ_jk t_jk = −(γ_ij t_ij + γ_ik t_ik)` gives `γ_jk² = γ_ij² + γ_ik² + 2 γ_ij γ_ik cos θ_i`
/// (the law of cosines with the triangle's inner angle `π − θ_i`), hence
/// `cos θ_i = (γ_jk² − γ_ij² − γ_ik²) / (2 γ_ij γ_ik)` and likewise for j (between ij, jk) and k
/// (between ik, jk).
fn neumann_angles(g_ij: f64, g_ik: f64, g_jk: f64) -> [f64; 3] {
    let ti = ((g_jk * g_jk - g_ij * g_ij - g_ik * g_ik) / (2.0 * g_ij * g_ik)).acos();
    let tj = ((g_ik * g_ik - g_ij * g_ij - g_jk * g_jk) / (2.0 * g_ij * g_jk)).acos();
    let tk = ((g_ij * g_ij - g_ik * g_ik - g_jk * g_jk) / (2.0 * g_ik * g_jk)).acos();
    [ti, tj, tk]
}

/// Planar force balance of tensions `[γ_ij, γ_ik, γ_jk]` at region angles `[θ_i, θ_j, θ_k]`:
/// `t_ij` along x, `t_ik` at `+θ_i`, `t_jk` at `−θ_j`; returns `|Σ γ t|`.
fn force_imbalance(g: [f64; 3], theta: [f64; 3]) -> f64 {
    let t = |phi: f64| [phi.cos(), phi.sin()];
    let (a, b, c) = (t(0.0), t(theta[0]), t(-theta[1]));
    let fx = g[0] * a[0] + g[1] * b[0] + g[2] * c[0];
    let fy = g[0] * a[1] + g[1] * b[1] + g[2] * c[1];
    // The third angle closes the turn: t_ik to t_jk going through region k is θ_k.
    assert!((theta.iter().sum::<f64>() - TAU).abs() < 1e-12);
    fx.hypot(fy)
}

fn junction(materials: [u32; 3], angles: [f64; 3], length: f64) -> TripleJunction {
    TripleJunction { materials, angles, length }
}

/// Single junction (0, 1, 2): interfaces 0-1 (ij), 0-2 (ik), 1-2 (jk).
fn single(g: [f64; 3], length: f64) -> JunctionData {
    let theta = neumann_angles(g[0], g[1], g[2]);
    JunctionData {
        interfaces: vec![[0, 1], [0, 2], [1, 2]],
        triple_junctions: vec![junction([0, 1, 2], theta, length)],
        higher_order_junctions: vec![],
    }
}

/// The truth in each method's gauge: arithmetic mean 1, or geometric mean 1 for Lami-log.
fn gauged(method: TensionMethod, g: &[f64]) -> Vec<f64> {
    let n = g.len() as f64;
    if method == TensionMethod::LamiLog {
        let gm = (g.iter().map(|x| x.ln()).sum::<f64>() / n).exp();
        g.iter().map(|x| x / gm).collect()
    } else {
        let mean = g.iter().sum::<f64>() / n;
        g.iter().map(|x| x / mean).collect()
    }
}

fn assert_all_finite(r: &TensionResult) {
    for (_, v) in r.values.iter().chain(r.std_errors.estimable()) {
        assert!(v.is_finite());
    }
    assert!(r.residual.is_finite());
    if let Some(c) = r.condition_number {
        assert!(c.is_finite() && c >= 1.0);
    }
}

fn check_recovers(data: &JunctionData, truth: &[f64], tol: f64) {
    for method in TensionMethod::ANGLE_BASED {
        let r = infer_tensions(method, data, &TensionOptions::default()).unwrap();
        assert_all_finite(&r);
        let expect = gauged(method, truth);
        for (m, &pair) in data.interfaces.iter().enumerate() {
            let got = r.get(pair).unwrap();
            assert!(
                (got - expect[m]).abs() <= tol * expect[m],
                "{}: interface {:?}: {got} vs {}",
                method.name(),
                pair,
                expect[m]
            );
        }
        assert!(r.condition_number.is_some(), "{}: condition number reported", method.name());
        assert_eq!(r.rank, 2, "{}", method.name());
        assert_eq!(r.components, 1);
    }
}

#[test]
fn neumann_triangle_angles_balance_forces() {
    for g in [[1.0, 1.0, 1.0], [1.0, 1.5, 0.8], [1.0, 20.0, 20.0], [0.3, 1.0, 1.0]] {
        let theta = neumann_angles(g[0], g[1], g[2]);
        assert!(force_imbalance(g, theta) < 1e-12, "{g:?}");
    }
    let t = neumann_angles(1.0, 1.0, 1.0);
    for x in t {
        assert!((x - deg(120.0)).abs() < 1e-12);
    }
}

#[test]
fn equal_tensions_at_120_degrees() {
    check_recovers(&single([1.0, 1.0, 1.0], 1.0), &[1.0, 1.0, 1.0], 1e-12);
}

#[test]
fn unequal_tensions_from_neumann_triangle() {
    check_recovers(&single([1.0, 1.5, 0.8], 2.0), &[1.0, 1.5, 0.8], 1e-12);
}

#[test]
fn tension_ratio_one_to_twenty() {
    // θ_k ≈ 177.1°: a stiff junction, still exact.
    let g = [1.0, 20.0, 20.0];
    check_recovers(&single(g, 1.0), &g, 1e-9);
    let r = infer_tensions(TensionMethod::YoungDupre, &single(g, 1.0), &TensionOptions::default()).unwrap();
    println!("1:20 YD condition number {:?}", r.condition_number);
}

/// Contact angles of 5° and 175°: tensions from Lami's theorem on the chosen angles
/// (γ_ij ∝ sin θ_k, γ_ik ∝ sin θ_j, γ_jk ∝ sin θ_i), checked by the planar force balance.
#[test]
fn contact_angles_of_5_and_175_degrees() {
    for theta in [[deg(5.0), deg(177.5), deg(177.5)], [deg(175.0), deg(92.5), deg(92.5)], [deg(5.0), deg(178.0), deg(177.0)]] {
        let g = [theta[2].sin(), theta[1].sin(), theta[0].sin()];
        assert!(force_imbalance(g, theta) < 1e-12);
        let data = JunctionData {
            interfaces: vec![[0, 1], [0, 2], [1, 2]],
            triple_junctions: vec![junction([0, 1, 2], theta, 1.0)],
            higher_order_junctions: vec![],
        };
        check_recovers(&data, &g, 1e-9);
        for method in TensionMethod::ANGLE_BASED {
            let r = infer_tensions(method, &data, &TensionOptions::default()).unwrap();
            println!("angles {:?}°: {} condition number {:?}", theta.map(f64::to_degrees), method.name(), r.condition_number);
        }
    }
}

/// A junction at exactly 180° (θ_i = π ⇒ γ_jk = 0 by Lami): Lami and Lami-log refuse it by
/// name; with a second, regular junction in the system they still give finite values. No ±∞,
/// no NaN, and the JSON stays valid.
#[test]
fn lami_log_refuses_a_180_degree_junction() {
    let flat = junction([0, 1, 2], [PI, PI / 2.0, PI / 2.0], 1.0);
    let only_flat = JunctionData {
        interfaces: vec![[0, 1], [0, 2], [1, 2]],
        triple_junctions: vec![flat],
        higher_order_junctions: vec![],
    };
    for method in [TensionMethod::LamiLog, TensionMethod::Lami] {
        let err = infer_tensions(method, &only_flat, &TensionOptions::default()).unwrap_err();
        assert!(matches!(err, InferenceError::NoUsableJunction { .. }), "{err}");
    }
    // Young-Dupré has no 1/sin: γ_jk = 0, γ_ij = γ_ik, mean 1 ⇒ (1.5, 1.5, 0).
    let yd = infer_tensions(TensionMethod::YoungDupre, &only_flat, &TensionOptions::default()).unwrap();
    assert!((yd.get([0, 1]).unwrap() - 1.5).abs() < 1e-12);
    assert!(yd.get([1, 2]).unwrap().abs() < 1e-12);

    // Add a regular junction 1-2-3 so the log system still has equations.
    let g = [1.0, 1.2, 0.9]; // 1-2, 1-3, 2-3
    let theta = neumann_angles(g[0], g[1], g[2]);
    let data = JunctionData {
        interfaces: vec![[0, 1], [0, 2], [1, 2], [1, 3], [2, 3]],
        triple_junctions: vec![flat, junction([1, 2, 3], theta, 1.0)],
        higher_order_junctions: vec![],
    };
    let r = infer_tensions(TensionMethod::LamiLog, &data, &TensionOptions::default()).unwrap();
    assert_eq!(r.refused_junctions, vec!["0-1-2".to_string()]);
    assert!(r.warnings.iter().any(|w| w.message.contains("0-1-2") && w.message.contains("180")));
    assert!(r.undetermined.contains(&"0-1".to_string()) && r.undetermined.contains(&"0-2".to_string()));
    assert!(r.values.get("0-1").is_none());
    assert_all_finite(&r);
    let expect = gauged(TensionMethod::LamiLog, &g);
    for (m, pair) in [[1, 2], [1, 3], [2, 3]].into_iter().enumerate() {
        assert!((r.get(pair).unwrap() - expect[m]).abs() < 1e-12);
    }
    let json = serde_json::to_string(&InferenceReport::new(vec![r], None, None)).unwrap();
    assert!(!json.contains("NaN") && !json.contains(":inf") && !json.contains("Infinity"), "{json}");
}

/// Two junctions of the same materials with inconsistent angles, lengths 10 and 1.
/// Lami-log closed form: minimising Σ_j L_j² ‖A u − b_j‖² with a common A equals
/// (Σ L_j²) ‖A u − b̄‖² + const, b̄ = Σ L_j² b_j / Σ L_j²; Lami-log's right-hand sides are
/// consistent for any angles (b = D s with s_r = ln sin θ_r), so u_ij = s̄_k + c, u_ik = s̄_j + c,
/// u_jk = s̄_i + c with the L²-weighted means s̄ and c fixed by Σ u = 0.
#[test]
fn length_weighting_matches_eq_42_closed_form() {
    let t1 = neumann_angles(1.0, 1.3, 0.9);
    let t2 = neumann_angles(1.0, 0.8, 1.1);
    let (l1, l2) = (10.0, 1.0);
    let data = JunctionData {
        interfaces: vec![[0, 1], [0, 2], [1, 2]],
        triple_junctions: vec![junction([0, 1, 2], t1, l1), junction([0, 1, 2], t2, l2)],
        higher_order_junctions: vec![],
    };
    for (weighted, w1, w2) in [(true, l1 * l1, l2 * l2), (false, 1.0, 1.0)] {
        let s: Vec<f64> = (0..3).map(|r| (w1 * t1[r].sin().ln() + w2 * t2[r].sin().ln()) / (w1 + w2)).collect();
        let raw = [s[2], s[1], s[0]];
        let c = raw.iter().sum::<f64>() / 3.0;
        let r = infer_tensions(TensionMethod::LamiLog, &data, &TensionOptions { length_weighting: weighted, ..TensionOptions::default() }).unwrap();
        for (m, pair) in [[0, 1], [0, 2], [1, 2]].into_iter().enumerate() {
            let expect = (raw[m] - c).exp();
            assert!((r.get(pair).unwrap() - expect).abs() < 1e-12, "weighted={weighted} {pair:?}");
        }
        assert!(r.std_errors.len() == 3 && r.degrees_of_freedom > 0);
    }

    // Young-Dupré: the weighted and unweighted solutions are the KKT solutions of
    // min Σ_j w_j ‖A_j γ‖², Σ γ = 3, with w_j = L_j² and w_j = 1 respectively (solved here with
    // nalgebra, independently of the library's SVD elimination).
    let yd_rows = |t: [f64; 3]| {
        let (ci, cj, ck) = (t[0].cos(), t[1].cos(), t[2].cos());
        nalgebra::Matrix3::new(1.0, ci, cj, ci, 1.0, ck, cj, ck, 1.0)
    };
    let kkt = |w1: f64, w2: f64| {
        let (a1, a2) = (yd_rows(t1), yd_rows(t2));
        let h = w1 * a1.transpose() * a1 + w2 * a2.transpose() * a2;
        let mut k = nalgebra::Matrix4::<f64>::zeros();
        k.fixed_view_mut::<3, 3>(0, 0).copy_from(&h);
        for i in 0..3 {
            k[(i, 3)] = 1.0;
            k[(3, i)] = 1.0;
        }
        let x = k.lu().solve(&nalgebra::Vector4::new(0.0, 0.0, 0.0, 3.0)).unwrap();
        [x[0], x[1], x[2]]
    };
    let yd_w = infer_tensions(TensionMethod::YoungDupre, &data, &TensionOptions { length_weighting: true, ..TensionOptions::default() }).unwrap();
    let yd_u = infer_tensions(TensionMethod::YoungDupre, &data, &TensionOptions { length_weighting: false, ..TensionOptions::default() }).unwrap();
    let (ew, eu) = (kkt(l1 * l1, l2 * l2), kkt(1.0, 1.0));
    let mut diff = 0.0f64;
    for (m, pair) in [[0, 1], [0, 2], [1, 2]].into_iter().enumerate() {
        assert!((yd_w.get(pair).unwrap() - ew[m]).abs() < 1e-12);
        assert!((yd_u.get(pair).unwrap() - eu[m]).abs() < 1e-12);
        diff = diff.max((ew[m] - eu[m]).abs());
    }
    assert!(diff > 1e-2, "the constructed case must distinguish the weightings ({diff})");
    assert_eq!(yd_w.weighting, "junction length (SN eq. 42)");
    assert_eq!(yd_u.weighting, "none");
    // Scaling every length by the same factor changes nothing (eq. 42 is scale-free).
    let mut scaled = data.clone();
    for j in &mut scaled.triple_junctions {
        j.length *= 37.0;
    }
    let yd_s = infer_tensions(TensionMethod::YoungDupre, &scaled, &TensionOptions::default()).unwrap();
    for pair in [[0, 1], [0, 2], [1, 2]] {
        assert!((yd_s.get(pair).unwrap() - yd_w.get(pair).unwrap()).abs() < 1e-12);
    }
    // Per-junction residuals: the long junction fits better when weighted.
    assert!(yd_w.junction_residuals[0].residual < yd_u.junction_residuals[0].residual);
}

/// Symmetric doublet: cells 1 and 2 in medium 0, γ_01 = γ_02 = 1, γ_12 = γ. Every angle-based
/// method recovers γ (in its gauge) from the circular triple line, here cut into 8 segments.
#[test]
fn symmetric_doublet_every_method_recovers_gamma() {
    for gamma in [0.3, 0.8, 1.0, 1.6] {
        let theta = neumann_angles(1.0, 1.0, gamma);
        let data = JunctionData {
            interfaces: vec![[0, 1], [0, 2], [1, 2]],
            triple_junctions: (0..8).map(|s| junction([0, 1, 2], theta, 0.5 + s as f64 * 0.1)).collect(),
            higher_order_junctions: vec![],
        };
        check_recovers(&data, &[1.0, 1.0, gamma], 1e-10);
    }
}

/// Two separate doublets (cells 1,2 and 3,4): two components, each with mean tension 1
/// exactly; an interface that touches no junction is undetermined, named, and absent; a
/// quadruple line is reported and left out.
#[test]
fn gauge_per_component_undetermined_and_quadruple_lines() {
    let (ga, gb) = ([1.0, 1.0, 0.5], [2.0, 1.0, 1.5]);
    let data = JunctionData {
        interfaces: vec![[0, 1], [0, 2], [0, 3], [0, 4], [1, 2], [3, 4], [5, 6]],
        triple_junctions: vec![
            junction([0, 1, 2], neumann_angles(ga[0], ga[1], ga[2]), 1.0),
            junction([0, 3, 4], neumann_angles(gb[0], gb[1], gb[2]), 3.0),
        ],
        higher_order_junctions: vec![HigherOrderJunction { materials: vec![0, 1, 2, 5], length: 0.1, cycle: vec![], angles: vec![] }],
    };
    for method in TensionMethod::ANGLE_BASED {
        let r = infer_tensions(method, &data, &TensionOptions::default()).unwrap();
        assert_eq!(r.components, 2);
        assert_eq!(r.undetermined, vec!["5-6".to_string()]);
        assert!(r.values.get("5-6").is_none() && r.std_errors.get("5-6").is_none());
        assert!(r.warnings.iter().any(|w| w.subject.as_deref() == Some("junction 0-1-2-5")));
        let ea = gauged(method, &ga);
        let eb = gauged(method, &gb);
        for (pair, e) in [([0, 1], ea[0]), ([0, 2], ea[1]), ([1, 2], ea[2]), ([0, 3], eb[0]), ([0, 4], eb[1]), ([3, 4], eb[2])] {
            assert!((r.get(pair).unwrap() - e).abs() < 1e-10, "{} {pair:?}", method.name());
        }
        assert_all_finite(&r);
    }
}

#[test]
fn bad_inputs_are_named_errors() {
    let mut d = single([1.0, 1.0, 1.0], 1.0);
    d.interfaces[0] = [1, 0];
    assert!(matches!(infer_tensions(TensionMethod::YoungDupre, &d, &TensionOptions::default()), Err(InferenceError::InterfaceNotOrdered { .. })));
    let mut d = single([1.0, 1.0, 1.0], 1.0);
    d.interfaces.pop();
    assert!(matches!(infer_tensions(TensionMethod::YoungDupre, &d, &TensionOptions::default()), Err(InferenceError::MissingInterface { .. })));
    let mut d = single([1.0, 1.0, 1.0], 1.0);
    d.triple_junctions[0].angles[1] = f64::NAN;
    assert!(matches!(infer_tensions(TensionMethod::Lami, &d, &TensionOptions::default()), Err(InferenceError::BadJunction { .. })));
    let mut d = single([1.0, 1.0, 1.0], 1.0);
    d.triple_junctions[0].length = -1.0;
    assert!(infer_tensions(TensionMethod::Lami, &d, &TensionOptions::default()).is_err());
    let d = JunctionData { interfaces: vec![[0, 1]], ..Default::default() };
    assert!(matches!(infer_tensions(TensionMethod::YoungDupre, &d, &TensionOptions::default()), Err(InferenceError::NoUsableJunction { .. })));
}

/// Standard errors: on noisy junctions (the exact doublet angles plus fixed perturbations) the
/// reported standard errors equal √(s² diag(Z (ZᵀAᵀW²AZ)⁻¹ Zᵀ)), recomputed here from the KKT
/// inverse with nalgebra; with exact angles they vanish.
#[test]
fn standard_errors_from_residual_covariance() {
    let theta = neumann_angles(1.0, 1.0, 0.7);
    let noise = [[0.01, -0.02], [-0.015, 0.005], [0.02, 0.01], [0.0, -0.01]];
    let lengths = [1.0, 2.0, 0.5, 1.5];
    let data = JunctionData {
        interfaces: vec![[0, 1], [0, 2], [1, 2]],
        triple_junctions: noise
            .iter()
            .zip(lengths)
            .map(|(e, l)| junction([0, 1, 2], [theta[0] + e[0], theta[1] + e[1], theta[2] - e[0] - e[1]], l))
            .collect(),
        higher_order_junctions: vec![],
    };
    let r = infer_tensions(TensionMethod::YoungDupre, &data, &TensionOptions::default()).unwrap();
    let rms = (lengths.iter().map(|l| l * l).sum::<f64>() / 4.0).sqrt();
    let mut h = nalgebra::Matrix3::<f64>::zeros();
    let mut rss = 0.0;
    let g = nalgebra::Vector3::new(r.get([0, 1]).unwrap(), r.get([0, 2]).unwrap(), r.get([1, 2]).unwrap());
    for j in &data.triple_junctions {
        let [ti, tj, tk] = j.angles;
        let a = nalgebra::Matrix3::new(1.0, ti.cos(), tj.cos(), ti.cos(), 1.0, tk.cos(), tj.cos(), tk.cos(), 1.0);
        let w2 = (j.length / rms).powi(2);
        h += w2 * a.transpose() * a;
        rss += w2 * (a * g).norm_squared();
    }
    let mut k = nalgebra::Matrix4::<f64>::zeros();
    k.fixed_view_mut::<3, 3>(0, 0).copy_from(&h);
    for i in 0..3 {
        k[(i, 3)] = 1.0;
        k[(3, i)] = 1.0;
    }
    let kinv = k.try_inverse().unwrap();
    // Each junction's three rows carry 2 independent conditions (its planar force balance):
    // ν = 2 × 4 junctions − 2 free unknowns.
    let dof = 2 * 4 - 2;
    assert_eq!(r.degrees_of_freedom, dof);
    let s2 = rss / dof as f64;
    assert!((r.residual.powi(2) - rss).abs() < 1e-12);
    for (m, pair) in ["0-1", "0-2", "1-2"].into_iter().enumerate() {
        let expect = (s2 * kinv[(m, m)]).sqrt();
        let got = r.std_errors.get(pair).unwrap();
        assert!((got - expect).abs() < 1e-10 * expect.max(1e-3), "{pair}: {got} vs {expect}");
        assert!(got > 1e-4, "noisy junctions give non-zero standard errors");
    }
    // A single junction: 2 independent conditions for 2 free unknowns, no redundancy.
    let exact = infer_tensions(TensionMethod::YoungDupre, &single([1.0, 1.0, 0.7], 1.0), &TensionOptions::default()).unwrap();
    assert!(exact.std_errors.len() == 3 && exact.std_errors.iter().all(|(_, s)| s.is_none()));
}

/// A single junction has 2 independent conditions for 2 free unknowns: every method's standard
/// errors are "not estimable" (none, with the reason), never a ~1e-17 number, under both
/// estimates; and `none` withholds them.
#[test]
fn single_junction_standard_errors_are_not_estimable() {
    let data = single([1.0, 0.9, 0.7], 1.0);
    for method in TensionMethod::ANGLE_BASED {
        for std_errors in [StdErrorMethod::Model, StdErrorMethod::Jackknife, StdErrorMethod::None] {
            let r = infer_tensions(method, &data, &TensionOptions { std_errors, ..TensionOptions::default() }).unwrap();
            assert_eq!(r.values.len(), 3, "{method:?}");
            assert_eq!(r.std_errors.len(), 3, "{method:?}: one entry per determined interface");
            assert!(r.std_errors.iter().all(|(_, s)| s.is_none()), "{method:?} {std_errors:?}: {:?}", r.std_errors);
            assert!(r.std_error_note.as_deref().is_some_and(|n| n.contains("not")), "{method:?}: {:?}", r.std_error_note);
            assert_eq!(r.std_error_method, std_errors);
            assert_eq!(r.degrees_of_freedom, 0, "{method:?}");
            assert!(r.estimate.covariance.is_none());
        }
    }
}

/// Monte Carlo check of both estimates on junction data with known angle noise: `J` junctions of
/// the same three interfaces, each region angle perturbed by independent noise (the angle sum
/// kept at 2π). Over many realisations, the mean reported standard error matches the empirical
/// spread of the estimates, and the ±1.96·SE interval covers the truth (in the estimate's gauge)
/// in about 95 % of the cases: for both estimates when the noise scales as 1/length, as the
/// length weighting assumes; for the jackknife also when it does not (equal noise on every
/// junction), where the model estimate, which trusts the weights, is not calibrated.
#[test]
fn standard_errors_match_the_spread_under_known_angle_noise() {
    let truth = [1.0, 0.8, 0.6];
    let theta = neumann_angles(truth[0], truth[1], truth[2]);
    let mean = truth.iter().sum::<f64>() / 3.0;
    let gauged: Vec<f64> = truth.iter().map(|g| g / mean).collect();
    let (junctions, realisations, sigma) = (20, 300, 0.02);
    let mut rng = mechatlas::core::SplitMix64::new(17);
    let mut normal = move || {
        let (u, v) = (rng.uniform().max(1e-300), rng.uniform());
        (-2.0 * u.ln()).sqrt() * (TAU * v).cos()
    };
    let cases = [(StdErrorMethod::Model, true), (StdErrorMethod::Jackknife, true), (StdErrorMethod::Jackknife, false)];
    for (std_errors, noise_as_weights) in cases {
        let mut estimates = vec![Vec::new(); 3];
        let mut reported = vec![0.0; 3];
        let mut covered = 0;
        for _ in 0..realisations {
            let triple_junctions = (0..junctions)
                .map(|j| {
                    let length = 1.0 + (j % 3) as f64 * 0.5;
                    let s = if noise_as_weights { sigma / length } else { sigma };
                    let (e0, e1) = (s * normal(), s * normal());
                    junction([0, 1, 2], [theta[0] + e0, theta[1] + e1, theta[2] - e0 - e1], length)
                })
                .collect();
            let data = JunctionData { interfaces: vec![[0, 1], [0, 2], [1, 2]], triple_junctions, higher_order_junctions: vec![] };
            let r = infer_tensions(TensionMethod::YoungDupre, &data, &TensionOptions { std_errors, ..TensionOptions::default() }).unwrap();
            for (m, pair) in ["0-1", "0-2", "1-2"].into_iter().enumerate() {
                let (g, se) = (r.values.get(pair).unwrap(), r.std_errors.get(pair).unwrap());
                estimates[m].push(g);
                reported[m] += se / realisations as f64;
                covered += usize::from((g - gauged[m]).abs() <= 1.96 * se);
            }
        }
        for m in 0..3 {
            let n = estimates[m].len() as f64;
            let mu = estimates[m].iter().sum::<f64>() / n;
            let spread = (estimates[m].iter().map(|g| (g - mu).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
            println!("{std_errors:?} noise ∝ 1/length {noise_as_weights}: interface {m} mean SE {:.5}, spread {spread:.5}", reported[m]);
            // The model takes the three rows of a junction as equal, independent errors; angle
            // noise gives them neither (each row's error weighs the angles by the tensions'
            // sines), so per interface it is off by up to ~25 %; the jackknife assumes nothing of
            // the rows.
            let tolerance = if std_errors == StdErrorMethod::Model { 0.3 } else { 0.2 };
            assert!(
                (reported[m] / spread - 1.0).abs() < tolerance,
                "{std_errors:?} {noise_as_weights} interface {m}: mean SE {} vs spread {spread}",
                reported[m]
            );
        }
        let coverage = covered as f64 / (3 * realisations) as f64;
        println!("{std_errors:?} noise ∝ 1/length {noise_as_weights}: coverage {coverage:.3}");
        assert!((0.9..=0.99).contains(&coverage), "{std_errors:?} {noise_as_weights}: coverage {coverage}");
    }
}

// ---------------------------------------------------------------------------------------------
// Pressures

fn sphere_h(radius: f64) -> f64 {
    // Interface [0, c] with the cell c inside: the normal a→b points into the cell, the surface
    // bulges into 0 = a, so H = −1/R.
    -1.0 / radius
}

/// Asymmetric doublet: radii R1, R2 with p_i = 2 γ_0i / R_i; the shared cap has
/// H_12 = (p1 − p2) / (2 γ_12). Laplace recovers both pressures, with and without area
/// weighting; the flat case (equal cells, H = 0) and a cell 50× smaller in volume included.
#[test]
fn laplace_recovers_doublet_pressures() {
    // (R1, R2, γ_02, γ_12): the first is the flat case (equal cells, H_12 = 0); the last has a
    // cell 50× smaller in volume than its neighbour.
    for (r1, r2, g02, g12) in [(1.0, 1.0, 1.0, 0.8), (1.0, 1.0, 1.2, 0.8), (1.3, 0.7, 1.2, 0.6), (2.0, 2.0 / 50f64.cbrt(), 1.2, 1.1)] {
        let g01 = 1.0;
        let (p1, p2) = (2.0 * g01 / r1, 2.0 * g02 / r2);
        let h12 = (p1 - p2) / (2.0 * g12);
        if r1 == r2 && g01 == g02 {
            assert_eq!(h12, 0.0);
        }
        let tensions = TensionEstimate::exact(vec![[0, 1], [0, 2], [1, 2]], vec![g01, g02, g12]);
        for weighting in [true, false] {
            let input = LaplaceInput {
                interfaces: vec![
                    InterfaceCurvature { pair: [0, 1], area: 4.0 * PI * r1 * r1, curvature: sphere_h(r1) },
                    InterfaceCurvature { pair: [0, 2], area: 4.0 * PI * r2 * r2, curvature: sphere_h(r2) },
                    InterfaceCurvature { pair: [1, 2], area: 0.5, curvature: h12 },
                ],
                dimension: Dimension::Three,
                length_unit: "µm".into(),
                area_weighting: weighting,
            };
            let p = laplace_pressures(&input, &tensions).unwrap();
            assert!((p.values.get("1").unwrap() - p1).abs() < 1e-12 * p1);
            assert!((p.values.get("2").unwrap() - p2).abs() < 1e-12 * p2);
            assert_eq!(p.length_unit, "µm");
            assert_eq!(p.unit, "tension / µm");
            assert_eq!(p.rank, 2);
            let cond = p.condition_number.unwrap();
            assert!(cond.is_finite() && cond >= 1.0);
            // 3 equations, rank 2: 1 degree of freedom, below the 3 an estimate needs.
            assert!(p.std_errors.len() == 2 && p.std_errors.iter().all(|(_, s)| s.is_none()));
            println!("R = ({r1}, {r2}) weighting {weighting}: Laplace condition number {cond}");
        }
    }
}

/// Inconsistent curvatures, area-weighted: minimise Σ A_m² (row_m · p − 2 γ_m H_m)² over
/// (p1, p2); the 2×2 normal equations solved by Cramer's rule give the expected pressures.
#[test]
fn laplace_area_weighting_closed_form() {
    let rows = [([0u32, 1u32], 3.0, -0.9, 1.0), ([0, 2], 1.0, -1.3, 1.2), ([1, 2], 0.4, 0.2, 0.7)];
    let tensions = TensionEstimate::exact(rows.iter().map(|r| r.0).collect(), rows.iter().map(|r| r.3).collect());
    let input = LaplaceInput {
        interfaces: rows.iter().map(|&(pair, area, curvature, _)| InterfaceCurvature { pair, area, curvature }).collect(),
        dimension: Dimension::Three,
        length_unit: "µm".into(),
        area_weighting: true,
    };
    // Row coefficients on (p1, p2): 0-1 → (−1, 0), 0-2 → (0, −1), 1-2 → (1, −1).
    let coef = [[-1.0, 0.0], [0.0, -1.0], [1.0, -1.0]];
    let (mut n11, mut n12, mut n22, mut r1, mut r2) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for (c, &(_, area, h, g)) in coef.iter().zip(&rows) {
        let w = area * area;
        let rhs = 2.0 * g * h;
        n11 += w * c[0] * c[0];
        n12 += w * c[0] * c[1];
        n22 += w * c[1] * c[1];
        r1 += w * c[0] * rhs;
        r2 += w * c[1] * rhs;
    }
    let det = n11 * n22 - n12 * n12;
    let (e1, e2) = ((r1 * n22 - n12 * r2) / det, (n11 * r2 - n12 * r1) / det);
    let p = laplace_pressures(&input, &tensions).unwrap();
    assert!((p.values.get("1").unwrap() - e1).abs() < 1e-12);
    assert!((p.values.get("2").unwrap() - e2).abs() < 1e-12);
    assert_eq!(p.degrees_of_freedom, 1);
    assert!(p.std_errors.is_not_estimable("1") && p.std_error_note.is_some());
}

/// A cell whose interfaces all have undetermined tensions has no usable Laplace equation: it is
/// named and absent; the others are still solved.
#[test]
fn laplace_cell_without_usable_equation() {
    let tensions = TensionEstimate {
        interfaces: vec![[0, 1], [0, 2], [1, 2], [0, 3], [2, 3]],
        values: vec![Some(1.0), Some(1.0), Some(0.5), None, None],
        covariance: None,
    };
    let input = LaplaceInput {
        interfaces: vec![
            InterfaceCurvature { pair: [0, 1], area: 1.0, curvature: -1.0 },
            InterfaceCurvature { pair: [0, 2], area: 1.0, curvature: -1.0 },
            InterfaceCurvature { pair: [1, 2], area: 1.0, curvature: 0.0 },
            InterfaceCurvature { pair: [0, 3], area: 1.0, curvature: -1.0 },
            InterfaceCurvature { pair: [2, 3], area: 1.0, curvature: 0.0 },
        ],
        dimension: Dimension::Three,
        length_unit: "px".into(),
        area_weighting: true,
    };
    let p = laplace_pressures(&input, &tensions).unwrap();
    assert_eq!(p.undetermined, vec!["3".to_string()]);
    assert!(p.values.get("3").is_none());
    assert!((p.values.get("1").unwrap() - 2.0).abs() < 1e-12);
    assert!(p.warnings.iter().any(|w| w.subject.as_deref() == Some("cell 3")));
}

/// 2D: junction points (length 1) and Laplace with the curve curvature (p = γ κ): a lens
/// doublet of circles, same functions as 3D.
#[test]
fn two_dimensional_junction_points_and_laplace() {
    let g = [1.0, 1.0, 0.6];
    let theta = neumann_angles(g[0], g[1], g[2]);
    // A 2D doublet has two junction points with the same angles.
    let data = JunctionData {
        interfaces: vec![[0, 1], [0, 2], [1, 2]],
        triple_junctions: vec![TripleJunction::point([0, 1, 2], theta), TripleJunction::point([0, 1, 2], theta)],
        higher_order_junctions: vec![],
    };
    check_recovers(&data, &g, 1e-12);
    let (r1, r2) = (1.0, 1.4);
    let (p1, p2) = (g[0] / r1, g[1] / r2);
    let input = LaplaceInput {
        interfaces: vec![
            InterfaceCurvature { pair: [0, 1], area: 5.0, curvature: -1.0 / r1 },
            InterfaceCurvature { pair: [0, 2], area: 7.0, curvature: -1.0 / r2 },
            InterfaceCurvature { pair: [1, 2], area: 1.0, curvature: (p1 - p2) / g[2] },
        ],
        dimension: Dimension::Two,
        length_unit: "µm".into(),
        area_weighting: true,
    };
    let p = laplace_pressures(&input, &TensionEstimate::exact(data.interfaces.clone(), g.to_vec())).unwrap();
    assert!((p.values.get("1").unwrap() - p1).abs() < 1e-12);
    assert!((p.values.get("2").unwrap() - p2).abs() < 1e-12);
}

// ---------------------------------------------------------------------------------------------
// Variational methods

fn lcg(seed: &mut u64) -> f64 {
    *seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
    ((*seed >> 11) as f64 / (1u64 << 53) as f64) - 0.5
}

/// Gram blocks of a configuration whose vertex forces balance for a chosen (Γ, P): area
/// gradients a_1, a_2 and volume gradients v_k are chosen vectors in R^{3 n_v}; a_3 is set by
/// the force balance Σ γ_m a_m − Σ p_k v_k = 0 (SN eq. 30). Then (Γ, P) spans the kernel of M
/// (eq. 34) and G_Γ = [a_l·a_m], B_P = [a_l·v_k], G_P = [v_n·v_k]. `offset` places the vectors
/// in a separate coordinate block (a second, disconnected cluster).
fn balanced_vectors(gamma: [f64; 3], p: [f64; 2], dim: usize, offset: usize, seed: &mut u64) -> (Vec<Vec<f64>>, Vec<Vec<f64>>) {
    let mut vec = || {
        let mut v = vec![0.0; dim * 2];
        for x in &mut v[offset..offset + dim] {
            *x = lcg(seed);
        }
        v
    };
    let a1 = vec();
    let a2 = vec();
    let v1 = vec();
    let v2 = vec();
    let a3: Vec<f64> = (0..dim * 2)
        .map(|i| (p[0] * v1[i] + p[1] * v2[i] - gamma[0] * a1[i] - gamma[1] * a2[i]) / gamma[2])
        .collect();
    (vec![a1, a2, a3], vec![v1, v2])
}

fn gram(interfaces: Vec<[u32; 2]>, cells: Vec<u32>, a: &[Vec<f64>], v: &[Vec<f64>]) -> GramBlocks {
    let dot = |x: &[f64], y: &[f64]| x.iter().zip(y).map(|(p, q)| p * q).sum::<f64>();
    GramBlocks::from_dense(
        interfaces,
        cells,
        &Mat::from_fn(a.len(), a.len(), |l, m| dot(&a[l], &a[m])),
        &Mat::from_fn(a.len(), v.len(), |l, k| dot(&a[l], &v[k])),
        &Mat::from_fn(v.len(), v.len(), |n, k| dot(&v[n], &v[k])),
    )
}

#[test]
fn variational_tensions_and_pressures_recover_the_kernel() {
    let gamma = [1.2, 0.7, 1.1];
    let p = [0.3, 0.5];
    let mut seed = 11;
    let (a, v) = balanced_vectors(gamma, p, 12, 0, &mut seed);
    let g = gram(vec![[0, 1], [0, 2], [1, 2]], vec![1, 2], &a, &v);
    let t = variational_tensions(&g).unwrap();
    let scale = 3.0 / gamma.iter().sum::<f64>();
    for (m, pair) in [[0, 1], [0, 2], [1, 2]].into_iter().enumerate() {
        assert!((t.get(pair).unwrap() - gamma[m] * scale).abs() < 1e-10, "{pair:?}");
    }
    assert_eq!(t.rank, 2);
    assert!(t.condition_number.unwrap().is_finite());
    assert!(t.residual < 1e-10);
    let pr = variational_pressures(&g, &t.estimate, "µm").unwrap();
    for (k, cell) in ["1", "2"].into_iter().enumerate() {
        assert!((pr.values.get(cell).unwrap() - p[k] * scale).abs() < 1e-10);
        // The variational tensions of one component have ν = 1: not estimable, so nothing to
        // propagate.
        assert!(pr.std_errors.is_not_estimable(cell));
    }
    assert_eq!(pr.length_unit, "µm");
    assert!(pr.condition_number.unwrap().is_finite());
    // Variational Laplace from the true tensions gives the true pressures.
    let exact = TensionEstimate::exact(g.interfaces.clone(), gamma.to_vec());
    let pr = variational_pressures(&g, &exact, "µm").unwrap();
    assert!((pr.values.get("1").unwrap() - p[0]).abs() < 1e-10);
    assert!((pr.values.get("2").unwrap() - p[1]).abs() < 1e-10);
}

/// Two disconnected clusters in separate coordinate blocks: block-diagonal Gram matrices, two
/// components, mean tension 1 in each exactly.
#[test]
fn variational_gauge_per_component() {
    let (ga, gb) = ([1.2, 0.7, 1.1], [2.0, 0.5, 0.9]);
    let mut seed = 5;
    let (a1, v1) = balanced_vectors(ga, [0.3, 0.5], 9, 0, &mut seed);
    let (a2, v2) = balanced_vectors(gb, [0.2, 0.1], 9, 9, &mut seed);
    let a: Vec<Vec<f64>> = a1.into_iter().chain(a2).collect();
    let v: Vec<Vec<f64>> = v1.into_iter().chain(v2).collect();
    let g = gram(vec![[0, 1], [0, 2], [1, 2], [0, 3], [0, 4], [3, 4]], vec![1, 2, 3, 4], &a, &v);
    let t = variational_tensions(&g).unwrap();
    assert_eq!(t.components, 2);
    let (sa, sb) = (3.0 / ga.iter().sum::<f64>(), 3.0 / gb.iter().sum::<f64>());
    for (m, pair) in [[0, 1], [0, 2], [1, 2]].into_iter().enumerate() {
        assert!((t.get(pair).unwrap() - ga[m] * sa).abs() < 1e-9);
    }
    for (m, pair) in [[0, 3], [0, 4], [3, 4]].into_iter().enumerate() {
        assert!((t.get(pair).unwrap() - gb[m] * sb).abs() < 1e-9);
    }
    let pr = variational_pressures(&g, &t.estimate, "µm").unwrap();
    assert!((pr.values.get("3").unwrap() - 0.2 * sb).abs() < 1e-9);
}

// ---------------------------------------------------------------------------------------------
// Stress

/// A sphere of radius R in the medium: ∫(I − n nᵀ) dA = 4πR² I − (4πR²/3) I = (8πR²/3) I,
/// V = 4πR³/3, so σ = (−p + 2γ/R) I, which vanishes at the Laplace pressure p = 2γ/R.
/// A box a×b×c whose faces are interfaces with the medium (tension γ): a face of normal e_x
/// and area bc contributes bc (I − e_x e_xᵀ), so σ_xx = −p + 2γ(ab + ac)/(abc) = −p + 2γ(1/b + 1/c)
/// with the principal axes along x, y, z. A face shared with another cell carries γ/2.
#[test]
fn stress_of_sphere_and_box() {
    let (r, g) = (1.7, 0.9);
    let c = 8.0 * PI * r * r / 3.0;
    let sphere = CellStressInput {
        cell: 1,
        volume: 4.0 * PI * r.powi(3) / 3.0,
        interfaces: vec![InterfaceAreaTensor { pair: [0, 1], tensor: [[c, 0.0, 0.0], [0.0, c, 0.0], [0.0, 0.0, c]] }],
    };
    let tensions = TensionEstimate::exact(vec![[0, 1], [1, 2]], vec![g, 0.6]);
    let pressures = PressureEstimate { cells: vec![1], values: vec![Some(2.0 * g / r)] };
    let (s, w) = cell_stresses(&[sphere], &tensions, &pressures).unwrap();
    assert!(w.is_empty());
    assert!(s[0].1.eigenvalues.iter().all(|e| e.abs() < 1e-12));

    // Box: faces ±x (area bc), ±y (ac) with the medium; ±z (ab): +z shared with cell 2.
    let (a, b, cc) = (1.0, 2.0, 4.0);
    let diag = |v: [f64; 3]| [[v[0], 0.0, 0.0], [0.0, v[1], 0.0], [0.0, 0.0, v[2]]];
    let medium = {
        let x = diag([0.0, 2.0 * b * cc, 2.0 * b * cc]);
        let y = diag([2.0 * a * cc, 0.0, 2.0 * a * cc]);
        let z = diag([a * b, a * b, 0.0]); // −z face with the medium
        [0, 1, 2].map(|i| [0, 1, 2].map(|j| x[i][j] + y[i][j] + z[i][j]))
    };
    let shared = diag([a * b, a * b, 0.0]);
    let cell = CellStressInput {
        cell: 1,
        volume: a * b * cc,
        interfaces: vec![InterfaceAreaTensor { pair: [0, 1], tensor: medium }, InterfaceAreaTensor { pair: [1, 2], tensor: shared }],
    };
    let p = 0.25;
    let pressures = PressureEstimate { cells: vec![1], values: vec![Some(p)] };
    let (s, _) = cell_stresses(&[cell], &tensions, &pressures).unwrap();
    let v = a * b * cc;
    let g12 = 0.6;
    let expect_x = -p + (g * (2.0 * a * cc + a * b) + 0.5 * g12 * a * b) / v;
    let expect_y = -p + (g * (2.0 * b * cc + a * b) + 0.5 * g12 * a * b) / v;
    let expect_z = -p + g * (2.0 * b * cc + 2.0 * a * cc) / v;
    let t = s[0].1.tensor;
    assert!((t[0][0] - expect_x).abs() < 1e-12);
    assert!((t[1][1] - expect_y).abs() < 1e-12);
    assert!((t[2][2] - expect_z).abs() < 1e-12);
    // Descending: σ₁ the largest.
    let mut e = [expect_x, expect_y, expect_z];
    e.sort_by(|a, b| b.total_cmp(a));
    for r in 0..3 {
        assert!((s[0].1.eigenvalues[r] - e[r]).abs() < 1e-12);
        let vct = s[0].1.eigenvectors[r];
        let axis = [expect_x, expect_y, expect_z].iter().position(|&x| (x - e[r]).abs() < 1e-12).unwrap();
        assert!((vct[axis] - 1.0).abs() < 1e-12, "principal axis {r} along {axis}: {vct:?}");
    }

    // An undetermined pressure gives no tensor and a named warning.
    let none = PressureEstimate { cells: vec![1], values: vec![None] };
    let (s, w) = cell_stresses(&[sphere_again(r)], &tensions, &none).unwrap();
    assert!(s.is_empty() && w[0].subject.as_deref() == Some("cell 1"));
}

fn sphere_again(r: f64) -> CellStressInput {
    let c = 8.0 * PI * r * r / 3.0;
    CellStressInput {
        cell: 1,
        volume: 4.0 * PI * r.powi(3) / 3.0,
        interfaces: vec![InterfaceAreaTensor { pair: [0, 1], tensor: [[c, 0.0, 0.0], [0.0, c, 0.0], [0.0, 0.0, c]] }],
    }
}

// ---------------------------------------------------------------------------------------------
// JSON

#[test]
fn json_report_has_the_design_shape() {
    let data = single([1.0, 1.0, 0.8], 1.0);
    let tensions: Vec<TensionResult> = TensionMethod::ANGLE_BASED
        .into_iter()
        .map(|m| infer_tensions(m, &data, &TensionOptions::default()).unwrap())
        .collect();
    let input = LaplaceInput {
        interfaces: vec![
            InterfaceCurvature { pair: [0, 1], area: 1.0, curvature: -1.0 },
            InterfaceCurvature { pair: [0, 2], area: 1.0, curvature: -1.0 },
            InterfaceCurvature { pair: [1, 2], area: 0.3, curvature: 0.0 },
        ],
        dimension: Dimension::Three,
        length_unit: "µm".into(),
        area_weighting: true,
    };
    let p = laplace_pressures(&input, &tensions[0].estimate).unwrap();
    let stress = cell_stresses(&[sphere_again(1.0)], &tensions[0].estimate, &p.estimate).unwrap();
    let report = InferenceReport::new(tensions, Some(p), Some(stress));
    let v: serde_json::Value = serde_json::to_value(&report).unwrap();
    let yd = &v["tensions"]["yd"];
    assert_eq!(yd["method"], "yd");
    // One junction: its standard errors are not estimable (null), and the note says why.
    assert!(yd["values"]["0-1"].is_number() && yd["std_errors"]["1-2"].is_null());
    assert!(yd["std_error_note"].as_str().unwrap().contains("not estimable"));
    assert_eq!(yd["std_error_method"], "model");
    assert!(yd["residual"].is_number() && yd["rank"].is_number() && yd["condition_number"].is_number());
    assert_eq!(v["tensions"]["loglami"]["method"], "loglami");
    assert!(v["tensions"]["loglami"]["gauge"].as_str().unwrap().contains("geometric"));
    assert_eq!(v["pressures"]["method"], "laplace");
    assert_eq!(v["pressures"]["length_unit"], "µm");
    assert!(v["pressures"]["values"]["1"].is_number());
    assert!(v["stress"]["cells"]["1"]["tensor"].is_array() && v["stress"]["cells"]["1"]["eigenvectors"][2].is_array());
    assert_eq!(v["stress"]["unit"], "tension / µm");
    let e = v["stress"]["cells"]["1"]["eigenvalues"].as_array().unwrap();
    assert!(e[0].as_f64() >= e[1].as_f64() && e[1].as_f64() >= e[2].as_f64(), "{e:?}");
    // pyd has 2 rows for 2 free unknowns: no redundancy → named in the aggregated warnings,
    // whose counts add up to the total.
    let groups = v["warnings"]["by_kind"].as_array().unwrap();
    assert!(groups.iter().any(|g| g["stage"] == "tensions/pyd" && g["kind"] == "no_redundancy" && g["severity"] == "info"));
    let counted: u64 = groups.iter().map(|g| g["count"].as_u64().unwrap()).sum();
    assert_eq!(counted, v["warnings"]["total"].as_u64().unwrap());
    assert_eq!(v["warnings"]["all"].as_array().unwrap().len() as u64, counted);
    let text = serde_json::to_string(&report).unwrap();
    assert!(!text.contains("NaN"), "{text}");
    assert!(yd["values"].as_object().unwrap().values().all(|v| v.is_number()));
    // Keys keep label order (2 before 10), not string order.
    let ordered = LabelledValues(vec![("2".into(), 1.0), ("10".into(), 2.0)]);
    assert_eq!(serde_json::to_string(&ordered).unwrap(), r#"{"2":1.0,"10":2.0}"#);
    let back: LabelledValues = serde_json::from_str(r#"{"2":1.0,"10":2.0}"#).unwrap();
    assert_eq!(back, ordered);
}
