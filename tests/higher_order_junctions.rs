//! Junctions of four or more materials (issue 18, item 4): Young–Dupré's vector balance
//! `Σ γ t = 0` holds at any junction, so they enter Young–Dupré and projected Young–Dupré; the
//! Lami family refuse them with one warning for all.

use std::f64::consts::PI;
use std::path::Path;

use mechatlas::geometry::MeshGeometry;
use mechatlas::inference::adapter::junction_data;
use mechatlas::inference::{
    HigherOrderJunction, JunctionData, TensionMethod, TensionOptions, TripleJunction, infer_tensions,
};

/// Region angles `[θ_i, θ_j, θ_k]` of a triple junction in equilibrium under `[γ_ij, γ_ik, γ_jk]`
/// (the force triangle: `γ_jk² = γ_ij² + γ_ik² + 2 γ_ij γ_ik cos θ_i`, and cyclically).
fn equilibrium_angles(g_ij: f64, g_ik: f64, g_jk: f64) -> [f64; 3] {
    let ti = ((g_jk * g_jk - g_ij * g_ij - g_ik * g_ik) / (2.0 * g_ij * g_ik)).acos();
    let tj = ((g_ik * g_ik - g_ij * g_ij - g_jk * g_jk) / (2.0 * g_ij * g_jk)).acos();
    [ti, tj, 2.0 * PI - ti - tj]
}

/// A quadruple line of cells 1, 2, 3, 4 (in this cyclic order) and three triple lines with the
/// medium, (0, 1, 2), (0, 2, 3), (0, 3, 4): interface 1-4 meets no triple line, so only the
/// quadruple line can determine it. Tensions: γ_12, γ_23 chosen, γ_34 and γ_14 solved from the
/// quadruple line's balance in its normal plane (interface directions 0, θ_2, θ_2 + θ_3,
/// θ_2 + θ_3 + θ_4), the medium's tensions chosen, and the triple lines' angles from the force
/// triangle.
fn scene() -> (JunctionData, Vec<([u32; 2], f64)>) {
    let theta = [85f64, 100.0, 80.0, 95.0].map(f64::to_radians); // regions 1, 2, 3, 4
    let phi = [0.0, theta[1], theta[1] + theta[2], theta[1] + theta[2] + theta[3]];
    let (g12, g23) = (1.0, 1.2);
    // γ_34 t(φ_2) + γ_14 t(φ_3) = −(γ_12 t(φ_0) + γ_23 t(φ_1)), by Cramer's rule.
    let rhs = [-(g12 * phi[0].cos() + g23 * phi[1].cos()), -(g12 * phi[0].sin() + g23 * phi[1].sin())];
    let det = phi[2].cos() * phi[3].sin() - phi[3].cos() * phi[2].sin();
    let g34 = (rhs[0] * phi[3].sin() - phi[3].cos() * rhs[1]) / det;
    let g14 = (phi[2].cos() * rhs[1] - rhs[0] * phi[2].sin()) / det;
    assert!(g34 > 0.0 && g14 > 0.0, "{g34} {g14}");
    let (g01, g02, g03, g04) = (0.8, 0.9, 1.1, 0.7);
    let truth = vec![
        ([0, 1], g01),
        ([0, 2], g02),
        ([0, 3], g03),
        ([0, 4], g04),
        ([1, 2], g12),
        ([1, 4], g14),
        ([2, 3], g23),
        ([3, 4], g34),
    ];
    let data = JunctionData {
        interfaces: truth.iter().map(|t| t.0).collect(),
        triple_junctions: vec![
            TripleJunction { materials: [0, 1, 2], angles: equilibrium_angles(g01, g02, g12), length: 1.0 },
            TripleJunction { materials: [0, 2, 3], angles: equilibrium_angles(g02, g03, g23), length: 1.5 },
            TripleJunction { materials: [0, 3, 4], angles: equilibrium_angles(g03, g04, g34), length: 0.8 },
        ],
        higher_order_junctions: vec![HigherOrderJunction {
            materials: vec![1, 2, 3, 4],
            length: 1.2,
            cycle: vec![1, 2, 3, 4],
            angles: theta.to_vec(),
        }],
    };
    (data, truth)
}

#[test]
fn young_dupre_and_projected_young_dupre_use_a_quadruple_line() {
    let (data, truth) = scene();
    let mean = truth.iter().map(|t| t.1).sum::<f64>() / truth.len() as f64;
    for method in [TensionMethod::YoungDupre, TensionMethod::ProjectionYoungDupre] {
        let r = infer_tensions(method, &data, &TensionOptions::default()).expect("solves");
        assert!(r.undetermined.is_empty(), "{method:?}: {:?}", r.undetermined);
        for (pair, g) in &truth {
            let key = format!("{}-{}", pair[0], pair[1]);
            let got = r.values.get(&key).expect("determined");
            assert!((got - g / mean).abs() < 1e-9, "{method:?} {key}: {got} against {}", g / mean);
        }
        // Four junctions entered: the three triple lines and the quadruple one.
        let names: Vec<&str> = r.junction_residuals.iter().map(|j| j.junction.as_str()).collect();
        assert_eq!(names, ["0-1-2", "0-2-3", "0-3-4", "1-2-3-4"], "{method:?}");
        assert!(r.warnings.iter().all(|w| !w.kind.starts_with("higher_order")), "{method:?}: {:?}", r.warnings);
    }
    // Without the quadruple line, 1-4 is undetermined: the line above is what determined it.
    let mut without = data.clone();
    without.higher_order_junctions.clear();
    let r = infer_tensions(TensionMethod::YoungDupre, &without, &TensionOptions::default()).expect("solves");
    assert_eq!(r.undetermined, ["1-4"]);
}

#[test]
fn the_lami_family_refuses_quadruple_lines_with_one_warning() {
    let (mut data, _) = scene();
    let mut second = data.higher_order_junctions[0].clone();
    second.length = 0.5;
    data.higher_order_junctions.push(second);
    for method in [TensionMethod::Lami, TensionMethod::InverseLami, TensionMethod::LamiLog] {
        let r = infer_tensions(method, &data, &TensionOptions::default()).expect("solves");
        let refusals: Vec<_> = r.warnings.iter().filter(|w| w.kind == "higher_order_junction_refused").collect();
        assert_eq!(refusals.len(), 1, "{method:?}: {:?}", r.warnings);
        assert!(refusals[0].message.starts_with("2 junction line(s)"), "{}", refusals[0].message);
        assert_eq!(r.undetermined, ["1-4"], "{method:?}");
        assert_eq!(r.junction_residuals.len(), 3, "{method:?}");
    }
}

/// The peers' 6-cell benchmark mesh rasterised at 128 voxels along its longest side (as the
/// segmented-accuracy harness does) and meshed by the default DW mesher.
#[test]
fn quadruple_lines_of_the_benchmark_mask_enter_young_dupre() {
    let path = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../shared/fixtures/foambryo/Benchmark_original_mesh.rec"));
    if !path.is_file() {
        eprintln!("skipped: {} is absent", path.display());
        return;
    }
    let original = mechatlas::io::read_mesh(path).expect("reads").mesh;
    let (lo, hi) = mechatlas::core::vector::bounding_box(original.vertices());
    let h = (0..3).map(|a| hi[a] - lo[a]).fold(0.0, f64::max) / (128 - 1 - 20) as f64;
    let spec = mechatlas::synth::GridSpec { spacing: [h; 3], margin: 10.0 * h, ..Default::default() };
    let grid = mechatlas::synth::Grid::fit(&original, &spec).expect("a grid");
    let mask = mechatlas::synth::rasterise_labels(&original, &grid).expect("rasterises");
    let mesher = mechatlas::mesher::Mesher::Dw(mechatlas::mesher::dw::DwOptions::default());
    let mesh = mechatlas::mesher::mesh_image(&mask, &mesher).expect("meshes").mesh;
    // Counted from the triangles alone: junction edges where four or more materials meet and
    // whose triangles' pairs form one cycle of regions, grouped by material set.
    let mut quadruple_sets: Vec<Vec<u32>> = Vec::new();
    let topo = mesh.topology();
    for &e in &topo.junction_edges {
        let mut pairs: Vec<[u32; 2]> = topo.edge_triangles(e).iter().map(|&t| mesh.materials()[t as usize]).collect();
        pairs.sort_unstable();
        pairs.dedup();
        let mut materials: Vec<u32> = pairs.iter().flatten().copied().collect();
        materials.sort_unstable();
        materials.dedup();
        let each_twice = materials.iter().all(|m| pairs.iter().filter(|p| p.contains(m)).count() == 2);
        if materials.len() >= 4 && pairs.len() == materials.len() && each_twice && !quadruple_sets.contains(&materials) {
            quadruple_sets.push(materials);
        }
    }
    assert!(!quadruple_sets.is_empty(), "the benchmark has quadruple lines");
    let geometry = MeshGeometry::new(&mesh);
    let (data, _) = junction_data(&geometry, Default::default());
    let r = infer_tensions(TensionMethod::YoungDupre, &data, &TensionOptions::default()).expect("solves");
    let mut entered: Vec<Vec<u32>> = r
        .junction_residuals
        .iter()
        .map(|j| j.junction.split('-').map(|m| m.parse().expect("a label")).collect::<Vec<u32>>())
        .filter(|m| m.len() >= 4)
        .collect();
    entered.sort();
    entered.dedup();
    quadruple_sets.sort();
    assert_eq!(entered, quadruple_sets);
    eprintln!("quadruple lines entering YD on the benchmark mesh: {entered:?}");
}
