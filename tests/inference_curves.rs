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
