//! 2D force inference on `MultiMaterialCurves`: the symmetric 2D doublet of two circles of
//! radius R with centres (±d, 0), cut by the line x = 0. Junction points (0, ±√(R² − d²)); the
//! cell angle is θ_1 = θ_2 = arccos(−d/R), so with γ_01 = γ_02 = 1 the Neumann triangle gives
//! γ_12 = 2d/R; the 2D Laplace law gives p_1 = p_2 = γ_01/R, and the straight interface κ = 0.

use mechatlas::curves::MultiMaterialCurves;
use mechatlas::inference::curves2d::{junction_data_2d, laplace_input_2d};
use mechatlas::inference::*;

const R: f64 = 1.0;
const D: f64 = 0.3;

fn material_at(p: [f64; 2]) -> u32 {
    let inside = |c: f64| (p[0] - c).hypot(p[1]) < R;
    if p[0] < 0.0 && inside(-D) {
        1
    } else if p[0] > 0.0 && inside(D) {
        2
    } else {
        0
    }
}

fn doublet_2d(n: usize) -> MultiMaterialCurves {
    let h = (R * R - D * D).sqrt();
    let mut v = vec![[0.0, h], [0.0, -h]];
    let mut chains: Vec<(Vec<u32>, [u32; 2])> = Vec::new();
    let phi = h.atan2(D);
    // Arc of cell 1 (centre (−d, 0)) from the top junction through x = −d − R to the bottom one.
    let mut arc = |centre: f64, from: f64, to: f64, pair: [u32; 2], v: &mut Vec<[f64; 2]>| {
        let mut chain = vec![0u32];
        for i in 1..n {
            let t = from + (to - from) * i as f64 / n as f64;
            v.push([centre + R * t.cos(), R * t.sin()]);
            chain.push(v.len() as u32 - 1);
        }
        chain.push(1);
        chains.push((chain, pair));
    };
    arc(-D, phi, std::f64::consts::TAU - phi, [0, 1], &mut v);
    arc(D, std::f64::consts::PI - phi, -(std::f64::consts::PI - phi), [0, 2], &mut v);
    let m = n / 4;
    let mut chain = vec![0u32];
    for i in 1..m {
        v.push([0.0, h - 2.0 * h * i as f64 / m as f64]);
        chain.push(v.len() as u32 - 1);
    }
    chain.push(1);
    chains.push((chain, [1, 2]));
    let (mut edges, mut mats) = (Vec::new(), Vec::new());
    for (chain, pair) in chains {
        for w in chain.windows(2) {
            let (p, q) = (v[w[0] as usize], v[w[1] as usize]);
            let d = [q[0] - p[0], q[1] - p[1]];
            // Probe a third of an edge length off the midpoint (beyond the chord's sagitta).
            let probe = [0.5 * (p[0] + q[0]) + 0.3 * d[1], 0.5 * (p[1] + q[1]) - 0.3 * d[0]];
            // Orient so that the right-hand normal points from pair[0] into pair[1].
            edges.push(if material_at(probe) == pair[1] { [w[0], w[1]] } else { [w[1], w[0]] });
            mats.push(pair);
        }
    }
    MultiMaterialCurves::new(v, edges, mats).unwrap()
}

fn ratio_error(n: usize) -> Vec<f64> {
    let curves = doublet_2d(n);
    let (data, w) = junction_data_2d(&curves);
    assert!(w.is_empty(), "{w:?}");
    assert_eq!(data.triple_junctions.len(), 2);
    let truth = 2.0 * D / R;
    TensionMethod::ANGLE_BASED
        .iter()
        .map(|&m| {
            let r = infer_tensions(m, &data, &TensionOptions::default()).unwrap();
            let ratio = r.get([1, 2]).unwrap() / r.get([0, 1]).unwrap();
            (ratio - truth).abs() / truth
        })
        .collect()
}

#[test]
fn doublet_2d_tensions_converge_and_laplace_is_exact() {
    let (coarse, fine) = (ratio_error(100), ratio_error(800));
    for (m, (c, f)) in TensionMethod::ANGLE_BASED.iter().zip(coarse.iter().zip(&fine)) {
        println!("2D {}: relative error {c:.3e} (100) → {f:.3e} (800)", m.name());
        // First order in the edge length (chord vs tangent at the junction): ×8 finer ⇒ ≈ ×8.
        assert!(*f < 1e-2 && *f < c / 5.0, "{}: {c} → {f}", m.name());
    }
    let curves = doublet_2d(800);
    let (input, w) = laplace_input_2d(&curves, "µm", true);
    assert!(w.is_empty());
    let flat = input.interfaces.iter().find(|i| i.pair == [1, 2]).unwrap();
    assert!(flat.curvature.abs() < 1e-9);
    let outer = input.interfaces.iter().find(|i| i.pair == [0, 1]).unwrap();
    assert!((outer.curvature + 1.0 / R).abs() < 1e-4, "κ = {}", outer.curvature);
    let g = TensionEstimate::exact(vec![[0, 1], [0, 2], [1, 2]], vec![1.0, 1.0, 2.0 * D / R]);
    let p = laplace_pressures(&input, &g).unwrap();
    for cell in ["1", "2"] {
        assert!((p.values.get(cell).unwrap() - 1.0 / R).abs() < 1e-4);
    }
}

/// Straight spokes of `k` edges each from the origin at the polar angles `dirs`; the region
/// counter-clockwise of spoke `i` (up to the next spoke) is `regions[i]`.
fn star(dirs: &[f64], regions: &[u32], k: usize) -> MultiMaterialCurves {
    let n = dirs.len();
    let mut v = vec![[0.0, 0.0]];
    let (mut edges, mut mats) = (Vec::new(), Vec::new());
    for (i, &t) in dirs.iter().enumerate() {
        let mut prev = 0u32;
        for s in 1..=k {
            v.push([s as f64 * t.cos(), s as f64 * t.sin()]);
            let here = v.len() as u32 - 1;
            // The edge runs outward: its left is regions[i], its right the previous region.
            edges.push([prev, here]);
            mats.push([regions[i], regions[(i + n - 1) % n]]);
            prev = here;
        }
    }
    MultiMaterialCurves::new(v, edges, mats).unwrap()
}

#[test]
fn symmetric_triple_point_gives_equal_tensions() {
    use std::f64::consts::{FRAC_PI_2, TAU};
    let dirs: Vec<f64> = (0..3).map(|i| FRAC_PI_2 + i as f64 * TAU / 3.0).collect();
    let (data, w) = junction_data_2d(&star(&dirs, &[1, 2, 3], 4));
    assert!(w.is_empty(), "{w:?}");
    assert!(data.higher_order_junctions.is_empty());
    let [j] = &data.triple_junctions[..] else { panic!("{:?}", data.triple_junctions) };
    assert_eq!(j.materials, [1, 2, 3]);
    assert_eq!(j.length, 1.0);
    for t in j.angles {
        assert!((t - TAU / 3.0).abs() < 1e-12, "{:?}", j.angles);
    }
    for &m in TensionMethod::ANGLE_BASED.iter() {
        let r = infer_tensions(m, &data, &TensionOptions::default()).unwrap();
        let g13 = r.get([1, 3]).unwrap();
        for pair in [[1, 2], [2, 3]] {
            assert!((r.get(pair).unwrap() / g13 - 1.0).abs() < 1e-9, "{}: {pair:?}", m.name());
        }
    }
}

#[test]
fn four_fold_point_has_its_cycle_and_angles() {
    use std::f64::consts::{FRAC_PI_2, PI};
    // Regions 4, 2, 3, 1 counter-clockwise from the east spoke, angles π/2, π/3, 2π/3, π/2.
    let dirs = [0.0, FRAC_PI_2, FRAC_PI_2 + PI / 3.0, 1.5 * PI];
    let (data, w) = junction_data_2d(&star(&dirs, &[4, 2, 3, 1], 3));
    assert!(w.is_empty(), "{w:?}");
    assert!(data.triple_junctions.is_empty());
    let [h] = &data.higher_order_junctions[..] else { panic!("{:?}", data.higher_order_junctions) };
    assert_eq!(h.materials, [1, 2, 3, 4]);
    // From the smallest material towards its smaller neighbour: 1, 3, 2, 4 (clockwise here).
    assert_eq!(h.cycle, [1, 3, 2, 4]);
    let expected = [FRAC_PI_2, 2.0 * PI / 3.0, PI / 3.0, FRAC_PI_2];
    for (t, e) in h.angles.iter().zip(expected) {
        assert!((t - e).abs() < 1e-12, "{:?}", h.angles);
    }
}

#[test]
fn regular_polygon_cell_has_the_turning_angle_curvature() {
    // A cell 1 in the medium, a regular n-gon of radius R counter-clockwise (cell on the left):
    // κ = −(2π/n) / (2R sin(π/n)) on [0, 1] at every vertex, so also its mean.
    let (n, radius) = (64usize, 2.5);
    let v: Vec<[f64; 2]> = (0..n)
        .map(|i| {
            let t = std::f64::consts::TAU * i as f64 / n as f64;
            [radius * t.cos(), radius * t.sin()]
        })
        .collect();
    let edges: Vec<[u32; 2]> = (0..n as u32).map(|i| [i, (i + 1) % n as u32]).collect();
    let curves = MultiMaterialCurves::new(v, edges, vec![[1, 0]; n]).unwrap();
    let (input, w) = laplace_input_2d(&curves, "µm", false);
    assert!(w.is_empty(), "{w:?}");
    let [i] = &input.interfaces[..] else { panic!("{:?}", input.interfaces) };
    assert_eq!(i.pair, [0, 1]);
    let side = 2.0 * radius * (std::f64::consts::PI / n as f64).sin();
    assert!((i.area - n as f64 * side).abs() < 1e-12);
    let expected = -(std::f64::consts::TAU / n as f64) / side;
    assert!((i.curvature - expected).abs() < 1e-12, "κ = {}, expected {expected}", i.curvature);
}
