//! Simulator tests (issue 7) against independent truths: Young-Dupré and Laplace on doublets
//! (analytic equilibria), force balance at triple lines with the input tensions, volume
//! conservation, triangle quality, determinism, and the shell constraint.

use mechatlas::geometry::MeshGeometry;
use mechatlas::mesh::MultiMaterialMesh;
use mechatlas::mesh::builders::{Cap, Doublet};
use mechatlas::sim::remesh::min_quality;
use mechatlas::sim::*;
use nalgebra::{Matrix4, Vector4};
use std::collections::BTreeMap;

/// Least-squares sphere through points: `|x|² = 2 c·x + (R² − |c|²)`. Returns (centre, radius).
fn fit_sphere(points: &[[f64; 3]]) -> ([f64; 3], f64) {
    let mut a = Matrix4::<f64>::zeros();
    let mut b = Vector4::<f64>::zeros();
    for p in points {
        let row = Vector4::new(2.0 * p[0], 2.0 * p[1], 2.0 * p[2], 1.0);
        let rhs = p[0] * p[0] + p[1] * p[1] + p[2] * p[2];
        a += row * row.transpose();
        b += row * rhs;
    }
    let s = a.lu().solve(&b).expect("points span a sphere");
    let c = [s[0], s[1], s[2]];
    (c, (s[3] + c[0] * c[0] + c[1] * c[1] + c[2] * c[2]).sqrt())
}

/// Vertices of interface `(a, b)` that are not on a junction.
fn interface_vertices(mesh: &MultiMaterialMesh, a: u32, b: u32) -> Vec<[f64; 3]> {
    let topo = mesh.topology();
    let mask = topo.junction_vertex_mask();
    let i = topo.interface_index(a, b).expect("interface present");
    let mut vs: Vec<u32> = topo.interfaces[i].triangles.iter().flat_map(|&t| mesh.triangles()[t as usize]).collect();
    vs.sort_unstable();
    vs.dedup();
    vs.into_iter().filter(|&v| !mask[v as usize]).map(|v| mesh.vertices()[v as usize]).collect()
}

fn tensions(pairs: &[([u32; 2], f64)]) -> Tensions {
    pairs.iter().copied().collect()
}

fn volumes_of(mesh: &MultiMaterialMesh) -> Volumes {
    let g = MeshGeometry::new(mesh);
    mesh.topology().cells.iter().zip(g.cell_volumes()).map(|(c, &v)| (c.label, v)).collect()
}

/// Force balance at every triple line with the true tensions: with region angles θ_i, θ_j of
/// the two cells/medium adjacent to interface ij (from `line_angles`), the three unit tension
/// vectors in the plane normal to the line are ij: (1, 0), ik: (cos θ_i, sin θ_i),
/// jk: (cos θ_j, −sin θ_j), and `|Σ γ t| / γ̄` must vanish (Young-Dupré, SN eq. 19–21).
fn young_dupre_residuals(mesh: &MultiMaterialMesh, t: &Tensions) -> Vec<f64> {
    let g = MeshGeometry::new(mesh);
    let mean = t.values().sum::<f64>() / t.len() as f64;
    g.line_angles()
        .iter()
        .filter(|l| l.materials.len() == 3 && !l.mean.is_empty())
        .map(|l| {
            let [i, j, k] = [l.materials[0], l.materials[1], l.materials[2]];
            let (ti, tj) = (l.mean[0], l.mean[1]);
            let gam = |a: u32, b: u32| t[&[a.min(b), a.max(b)]];
            let fx = gam(i, j) + gam(i, k) * ti.cos() + gam(j, k) * tj.cos();
            let fy = gam(i, k) * ti.sin() - gam(j, k) * tj.sin();
            (fx * fx + fy * fy).sqrt() / mean
        })
        .collect()
}

#[test]
fn symmetric_doublet_young_dupre_flat_interface_and_laplace() {
    // Start away from equilibrium (d/R = 0.3); γ_01 = γ_02 = γ_0 = 1, γ_12 = 1 gives, by
    // Young-Dupré γ_12 = −2 γ_0 cos θ (θ the cell's interior angle, cos θ = −d/R), d/R = 1/2.
    let start = Doublet::symmetric(1.0, 0.3);
    let mesh = start.mesh(72);
    let (v1, v2) = start.volumes();
    let gamma0 = 1.0;
    let gamma12 = 1.0;
    let t = tensions(&[([0, 1], gamma0), ([0, 2], gamma0), ([1, 2], gamma12)]);
    let targets: Volumes = BTreeMap::from([(1, v1), (2, v2)]);
    let r = relax(&mesh, &t, &targets, &RelaxOptions::default()).expect("relaxes");
    assert!(r.converged, "residual {:e}, volume error {:e}", r.force_residual, r.volume_error);
    assert!(r.force_residual <= 1e-6 && r.volume_error <= 1e-8);
    let m = &r.mesh;
    let (c1, r1) = fit_sphere(&interface_vertices(m, 0, 1));
    let (c2, r2) = fit_sphere(&interface_vertices(m, 0, 2));
    let radius = 0.5 * (r1 + r2);
    let half_distance = 0.5 * ((c1[0] - c2[0]).powi(2) + (c1[1] - c2[1]).powi(2) + (c1[2] - c2[2]).powi(2)).sqrt();
    // Young-Dupré: γ_12 = 2 γ_0 d / R.
    let yd = 2.0 * gamma0 * half_distance / radius;
    assert!((yd - gamma12).abs() < 1e-3, "2γ0 d/R = {yd}, γ12 = {gamma12}");
    // The interface is flat: distance of its vertices to the bisector plane of the centres.
    let axis = [c2[0] - c1[0], c2[1] - c1[1], c2[2] - c1[2]];
    let len = (axis[0] * axis[0] + axis[1] * axis[1] + axis[2] * axis[2]).sqrt();
    let mid = [(c1[0] + c2[0]) / 2.0, (c1[1] + c2[1]) / 2.0, (c1[2] + c2[2]) / 2.0];
    let flat = interface_vertices(m, 1, 2)
        .iter()
        .map(|p| ((p[0] - mid[0]) * axis[0] + (p[1] - mid[1]) * axis[1] + (p[2] - mid[2]) * axis[2]).abs() / len)
        .fold(0.0, f64::max);
    assert!(flat / radius < 1e-3, "interface deviates {flat} from its plane");
    // Laplace: p = 2 γ_0 / R, with R from the exact volume (within 1e-3) and from the fit
    // (within 2e-3: the fit sees the inscribed polyhedron's vertices, an O(h²/R²) offset). R from the exact volume of a truncated
    // sphere with d/R = 1/2: V = π R³ (4/3 − (1/2)² (3 − 1/2)/3) = 1.125 π R³.
    let r_volume = (v1 / (1.125 * std::f64::consts::PI)).cbrt();
    for (label, rk) in [(1, r1), (2, r2)] {
        let p = r.pressures[&label];
        assert!((p - 2.0 * gamma0 / rk).abs() / (2.0 * gamma0 / rk) < 2e-3, "cell {label}: p {p}, 2γ/R_fit {}", 2.0 / rk);
        assert!((p - 2.0 * gamma0 / r_volume).abs() / (2.0 * gamma0 / r_volume) < 1e-3, "cell {label}: p {p}");
    }
    // Volumes conserved, triangles kept above the stated bound.
    for (label, v) in &r.volumes {
        assert!((v - targets[label]).abs() / targets[label] <= 1e-8);
    }
    assert!(min_quality(m) >= 0.3, "min quality {}", min_quality(m));
    assert!(m.validate().is_valid());
}

#[test]
fn asymmetric_doublet_pressure_jump_matches_interface_curvature() {
    // Different volumes: the interface bulges into the smaller cell 2 and p_2 − p_1 = 2 γ_12 H,
    // H = 1/R_12 from a sphere fit of the interface.
    let start = Doublet { r: 1.0, outer_1: Cap { sagitta: -1.6 }, outer_2: Cap { sagitta: 0.9 }, interface: Cap { sagitta: 0.2 } };
    let mesh = start.mesh(48);
    let (v1, v2) = start.volumes();
    let t = tensions(&[([0, 1], 1.0), ([0, 2], 1.0), ([1, 2], 0.8)]);
    let targets: Volumes = BTreeMap::from([(1, v1), (2, v2)]);
    let r = relax(&mesh, &t, &targets, &RelaxOptions::default()).expect("relaxes");
    assert!(r.converged, "residual {:e}", r.force_residual);
    let (_, r12) = fit_sphere(&interface_vertices(&r.mesh, 1, 2));
    let jump = r.pressures[&2] - r.pressures[&1];
    let laplace = 2.0 * 0.8 / r12;
    assert!(jump > 0.0);
    assert!((jump - laplace).abs() / laplace < 5e-3, "p2 − p1 = {jump}, 2γH = {laplace}");
    // Each outer cap obeys Laplace with the medium too.
    let (_, r1) = fit_sphere(&interface_vertices(&r.mesh, 0, 1));
    let p1 = r.pressures[&1];
    assert!((p1 - 2.0 / r1).abs() / (2.0 / r1) < 5e-3, "p1 {p1}, 2γ/R1 {}", 2.0 / r1);
}

fn chain_triplet() -> (MultiMaterialMesh, Tensions, Volumes) {
    let centres = [[-1.3, 0.0, 0.0], [0.0, 0.05, 0.0], [1.3, 0.0, 0.02]];
    let mesh = scene::cluster_mesh(&centres, 1.0, 3000).expect("cluster mesh");
    let t = tensions(&[([0, 1], 1.0), ([0, 2], 1.1), ([0, 3], 0.9), ([1, 2], 0.7), ([2, 3], 0.6)]);
    let v = volumes_of(&mesh);
    (mesh, t, v)
}

#[test]
fn triplet_chain_force_balance_volumes_quality_and_determinism() {
    let (mesh, t, v) = chain_triplet();
    assert_eq!(mesh.topology().cells.len(), 3);
    assert!(mesh.validate().is_valid());
    let options = RelaxOptions { force_tolerance: 1e-5, ..RelaxOptions::default() };
    let a = relax(&mesh, &t, &v, &options).expect("relaxes");
    assert!(a.converged, "residual {:e} after {} iterations", a.force_residual, a.iterations);
    for (label, vol) in &a.volumes {
        assert!((vol - v[label]).abs() / v[label] <= 1e-8, "cell {label}");
    }
    // The discrete junction angle (first ring's dihedral) carries a first-order error of about
    // one edge over the radius of curvature (tests/geometry.rs), so the residual is bounded by
    // h̄/R (R = 1 here); a tension 20 % off must exceed it.
    let res = young_dupre_residuals(&a.mesh, &t);
    assert_eq!(res.len(), 2);
    for r in &res {
        assert!(*r < a.mean_edge_length, "Young-Dupré residuals {res:?}, h̄ {}", a.mean_edge_length);
    }
    let mut wrong = t.clone();
    *wrong.get_mut(&[1, 2]).unwrap() *= 1.2;
    let w = young_dupre_residuals(&a.mesh, &wrong)[0];
    assert!(w > a.mean_edge_length, "wrong tensions: {w}, right {res:?}, h̄ {}", a.mean_edge_length);
    assert!(min_quality(&a.mesh) >= 0.2, "min quality {}", min_quality(&a.mesh));
    let b = relax(&mesh, &t, &v, &options).expect("relaxes");
    assert_eq!(a.mesh, b.mesh, "same input, same output");
    assert_eq!(a.pressures, b.pressures);
}

#[test]
fn clusters_of_three_and_four_cells_balance_forces_at_every_triple_line() {
    for cells in [3, 4] {
        let spec = SceneSpec { cells, seed: 1, triangles: 4000, ..SceneSpec::default() };
        let r = simulate(&spec).expect("simulates");
        let relaxed = &r.relaxed;
        assert!(relaxed.converged, "{cells} cells: residual {:e}", relaxed.force_residual);
        let topo = relaxed.mesh.topology();
        assert!(topo.points.len() >= 2, "{cells} cells: quadruple points expected");
        let res = young_dupre_residuals(&relaxed.mesh, &r.tensions);
        assert!(res.len() >= 4);
        for x in &res {
            assert!(*x < relaxed.mean_edge_length, "{cells} cells: Young-Dupré residuals {res:?}, h̄ {}", relaxed.mean_edge_length);
        }
        for (label, v) in &relaxed.volumes {
            assert!((v - r.target_volumes[label]).abs() / r.target_volumes[label] <= 1e-8);
        }
        assert!(min_quality(&relaxed.mesh) >= 0.3, "min quality {}", min_quality(&relaxed.mesh));
        assert!(relaxed.mesh.validate().is_valid());
    }
}

#[test]
fn shell_keeps_four_cells_inside() {
    // Free equilibrium of a 4-cell cluster, then an ellipsoid at 92 % of its extent per axis
    // (a stronger squeeze would need cells to rearrange, a T1 transition).
    let free = simulate(&SceneSpec { cells: 4, seed: 1, triangles: 3000, ..SceneSpec::default() }).expect("simulates");
    let m = &free.relaxed.mesh;
    let n = m.num_vertices() as f64;
    let c = m.vertices().iter().fold([0.0; 3], |a, p| [a[0] + p[0] / n, a[1] + p[1] / n, a[2] + p[2] / n]);
    let extent = [0, 1, 2].map(|d| m.vertices().iter().map(|p| (p[d] - c[d]).abs()).fold(0.0, f64::max));
    let ellipsoid = Ellipsoid { centre: c, semi_axes: extent.map(|e| 0.92 * e) };
    let outside_before = m.vertices().iter().map(|&p| ellipsoid.outside_distance(p)).fold(0.0, f64::max);
    assert!(outside_before > 0.05, "the free shape must exceed the shell ({outside_before})");
    let kappa = 30.0;
    let shell = Shell { ellipsoid, stiffness: kappa };
    let options = RelaxOptions { shell: Some(shell), force_tolerance: 1e-5, ..RelaxOptions::default() };
    let r = relax(m, &free.tensions, &free.target_volumes, &options).expect("relaxes");
    assert!(r.converged, "residual {:e} after {} iterations", r.force_residual, r.iterations);
    // Penalty tolerance: at equilibrium κ d balances the vertex's share of the pressure force,
    // p_max A_α with A_α ≈ 2 Ā_t (two triangles per vertex); we allow twice that.
    let areas = MeshGeometry::new(&r.mesh).triangle_areas().to_vec();
    let mean_area = areas.iter().sum::<f64>() / areas.len() as f64;
    let p_max = r.pressures.values().copied().fold(0.0, f64::max);
    let tolerance = 2.0 * p_max * 2.0 * mean_area / kappa;
    assert!(r.max_shell_distance < tolerance, "max distance outside {} > {tolerance}", r.max_shell_distance);
    assert!(min_quality(&r.mesh) >= 0.3);
    assert!(r.shell_energy > 0.0, "the shell must be pressing");
    for (label, vol) in &r.volumes {
        assert!((vol - free.target_volumes[label]).abs() / free.target_volumes[label] <= 1e-8);
    }
    // Squeezed cells are under higher pressure than free ones.
    let mean = |p: &BTreeMap<u32, f64>| p.values().sum::<f64>() / p.len() as f64;
    assert!(mean(&r.pressures) > mean(&free.relaxed.pressures));
}

#[test]
fn simulate_scene_is_deterministic_and_writes_the_truth_keys() {
    let spec = SceneSpec {
        cells: 2,
        seed: 7,
        triangles: 1500,
        options: RelaxOptions { force_tolerance: 1e-5, ..RelaxOptions::default() },
        ..SceneSpec::default()
    };
    let a = simulate(&spec).expect("simulates");
    let b = simulate(&spec).expect("simulates");
    assert_eq!(a.relaxed.mesh, b.relaxed.mesh);
    assert_eq!(a.tensions, b.tensions);
    assert!(a.relaxed.converged, "residual {:e}", a.relaxed.force_residual);
    let truth = &a.truth;
    assert_eq!(truth.tensions.len(), 3);
    for key in ["0-1", "0-2", "1-2"] {
        let g = truth.tensions[key];
        let range = if key.starts_with("0-") { spec.medium_tension } else { spec.tension_range };
        assert!(g >= range[0] && g <= range[1], "{key}: {g}");
    }
    assert_eq!(truth.pressures["0"], 0.0);
    assert!(truth.pressures["1"] > 0.0 && truth.pressures["2"] > 0.0);
    let json: serde_json::Value = serde_json::from_str(&truth.to_json()).expect("valid JSON");
    assert!(json["residuals"]["force"].as_f64().unwrap() <= 1e-5);
    assert!(json["residuals"]["volume"].as_f64().unwrap() <= 1e-8);
    // A different seed gives different tensions.
    let c = simulate(&SceneSpec { seed: 8, ..spec.clone() }).expect("simulates");
    assert_ne!(a.tensions, c.tensions);
}

#[test]
fn bad_inputs_give_errors() {
    let mesh = Doublet::symmetric(1.0, 0.5).mesh(12);
    let v: Volumes = BTreeMap::from([(1, 1.0), (2, 1.0)]);
    let missing = tensions(&[([0, 1], 1.0), ([0, 2], 1.0)]);
    assert!(matches!(relax(&mesh, &missing, &v, &RelaxOptions::default()), Err(SimError::MissingTension { a: 1, b: 2 })));
    let negative = tensions(&[([0, 1], 1.0), ([0, 2], -1.0), ([1, 2], 1.0)]);
    assert!(matches!(relax(&mesh, &negative, &v, &RelaxOptions::default()), Err(SimError::BadTension { .. })));
    let ok = tensions(&[([0, 1], 1.0), ([0, 2], 1.0), ([1, 2], 1.0)]);
    let bad_v: Volumes = BTreeMap::from([(1, 1.0), (2, f64::NAN)]);
    assert!(matches!(relax(&mesh, &ok, &bad_v, &RelaxOptions::default()), Err(SimError::BadVolume { label: 2, .. })));
    assert!(matches!(simulate(&SceneSpec { cells: 1, ..SceneSpec::default() }), Err(SimError::Scene(_))));
    assert!(matches!(simulate(&SceneSpec { tension_range: [0.1, 1.0], ..SceneSpec::default() }), Err(SimError::Scene(_))));
}
