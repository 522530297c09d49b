//! Geometry against analytic shapes and finite differences (issue 2's required tests).

use mechatlas::geometry::{MeshGeometry, VertexGradients};
use mechatlas::mesh::MultiMaterialMesh;
use mechatlas::mesh::builders::{Cap, Doublet, half_plane_fan, icosphere};
use std::f64::consts::PI;

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs()
}

#[test]
fn icosphere_area_volume_curvature_converge_at_second_order() {
    let r = 2.5;
    let mut errors = Vec::new();
    for level in 2..=5 {
        let mesh = icosphere([1.0, -2.0, 3.0], r, level, 7);
        assert!(mesh.validate().is_valid(), "{:?}", mesh.validate());
        let g = MeshGeometry::new(&mesh);
        let area = g.interface_areas()[0];
        let volume = g.cell_volumes()[0];
        // Interface (0, 7) bulges into 0 (= a): H = −1/R by the documented convention.
        let h = g.interface_curvatures()[0].mean.expect("interior vertices");
        errors.push([rel(area, 4.0 * PI * r * r), rel(volume, 4.0 / 3.0 * PI * r.powi(3)), rel(h, -1.0 / r)]);
    }
    for w in errors.windows(2) {
        for q in 0..3 {
            // Halving the edge length divides a second-order error by 4; allow 3.
            assert!(w[0][q] / w[1][q] > 3.0, "quantity {q}: {:?}", errors);
        }
    }
    let last = errors.last().unwrap();
    assert!(last[0] < 1e-3 && last[1] < 2e-3 && last[2] < 1e-3, "{last:?}");
}

#[test]
fn symmetric_doublet_angles_and_volumes_converge() {
    let (radius, d) = (1.0, 0.5);
    let doublet = Doublet::symmetric(radius, d);
    let (t0, t1, t2) = doublet.angles();
    assert!((t1 - (-d / radius as f64).acos()).abs() < 1e-12 && (t2 - t1).abs() < 1e-12);
    let (v1, v2) = doublet.volumes();
    // The discrete dihedral angle at the junction uses the chord of the first ring, which deviates
    // from the tangent by about half the ring step over the radius of curvature: a first-order
    // error. Volumes converge at second order. Each doubling must at least nearly halve both.
    let mut previous = [f64::INFINITY; 2];
    for segments in [24, 48, 96, 192] {
        let mesh = doublet.mesh(segments);
        let report = mesh.validate();
        assert!(report.is_valid(), "{report:?}");
        let topo = mesh.topology();
        assert_eq!(topo.interfaces.len(), 3);
        assert_eq!(topo.cells.len(), 2);
        assert_eq!(topo.lines.len(), 1);
        assert!(topo.lines[0].closed && topo.lines[0].is_triple());
        let g = MeshGeometry::new(&mesh);
        let la = &g.line_angles()[0];
        assert_eq!(la.materials, vec![0, 1, 2]);
        let err_angle = (la.mean[0] - t0).abs().max((la.mean[1] - t1).abs()).max((la.mean[2] - t2).abs());
        let vols = g.cell_volumes();
        let err_vol = rel(vols[0], v1).max(rel(vols[1], v2));
        assert!(previous[0] / err_angle > 1.8, "segments {segments}: angle error {err_angle} after {}", previous[0]);
        assert!(previous[1] / err_vol > 3.0, "segments {segments}: volume error {err_vol} after {}", previous[1]);
        let step = 2.0 * PI * doublet.r / segments as f64;
        assert!(err_angle < step / radius, "angle error {err_angle} above one ring step over R");
        previous = [err_angle, err_vol];
        // The junction length converges to the circle's perimeter.
        assert!(rel(g.line_lengths()[0], 2.0 * PI * doublet.r) < 0.01);
    }
    assert!(previous[0] < 0.025 && previous[1] < 1e-3, "{previous:?}");
}

#[test]
fn asymmetric_doublet_curvatures_angles_and_volumes() {
    // A curved interface bulging into cell 2 (sagitta > 0).
    let doublet = Doublet { r: 1.0, outer_1: Cap { sagitta: -1.6 }, outer_2: Cap { sagitta: 0.9 }, interface: Cap { sagitta: 0.3 } };
    let (t0, t1, t2) = doublet.angles();
    assert!((t0 + t1 + t2 - 2.0 * PI).abs() < 1e-12);
    let segments = 256;
    let mesh = doublet.mesh(segments);
    assert!(mesh.validate().is_valid());
    let g = MeshGeometry::new(&mesh);
    let la = &g.line_angles()[0];
    // First-order chord error (see the symmetric test): bounded by one ring step over the
    // smallest radius of curvature (the 0.9-sagitta cap has ρ ≈ 1.0).
    let step = 2.0 * PI * doublet.r / segments as f64;
    for (got, want) in la.mean.iter().zip([t0, t1, t2]) {
        assert!((got - want).abs() < step, "{got} vs {want}");
    }
    let (v1, v2) = doublet.volumes();
    assert!(rel(g.cell_volumes()[0], v1) < 2e-3 && rel(g.cell_volumes()[1], v2) < 2e-3);
    let topo = mesh.topology();
    let curv = g.interface_curvatures();
    // (0,1): cell 1 bulges into the medium (a = 0) → H < 0; (0,2) likewise; (1,2) bulges into
    // cell 2 (= b) → H > 0.
    let expect = [
        ([0, 1], -1.0 / doublet.outer_1.radius_of_curvature(1.0)),
        ([0, 2], -1.0 / doublet.outer_2.radius_of_curvature(1.0)),
        ([1, 2], 1.0 / doublet.interface.radius_of_curvature(1.0)),
    ];
    for (labels, h) in expect {
        let m = topo.interface_index(labels[0], labels[1]).unwrap();
        let got = curv[m].mean.unwrap();
        assert!(rel(got, h) < 0.02, "{labels:?}: {got} vs {h}");
        let area = g.interface_areas()[m];
        let cap = [doublet.outer_1, doublet.outer_2, doublet.interface][m];
        assert!(rel(area, cap.area(1.0)) < 2e-3);
    }
}

#[test]
fn half_plane_fan_recovers_prescribed_angles_exactly() {
    let deg = PI / 180.0;
    let dirs = [0.0, 100.0 * deg, 220.0 * deg]; // regions of 100°, 120°, 140°
    let mesh = half_plane_fan(&dirs, 1.0, 2.0, 5);
    let g = MeshGeometry::new(&mesh);
    assert_eq!(g.line_angles().len(), 1);
    let la = &g.line_angles()[0];
    assert_eq!(la.materials, vec![1, 2, 3]);
    for (got, want) in la.mean.iter().zip([100.0, 120.0, 140.0]) {
        assert!((got - want * deg).abs() < 1e-9, "{got} vs {}", want * deg);
    }
    for ea in g.edge_angles() {
        let sum: f64 = ea.regions.iter().map(|r| r.1).sum();
        assert!((sum - 2.0 * PI).abs() < 1e-12);
    }
}

/// Deterministic pseudo-random numbers in [−1, 1] (a 64-bit LCG; tests must not depend on a crate's RNG).
fn jitter(seed: &mut u64) -> f64 {
    *seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
    ((*seed >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
}

fn perturbed_doublet() -> MultiMaterialMesh {
    let mesh = Doublet { r: 1.0, outer_1: Cap { sagitta: -1.2 }, outer_2: Cap { sagitta: 0.8 }, interface: Cap { sagitta: 0.2 } }.mesh(12);
    let mut seed = 42;
    let v: Vec<[f64; 3]> = mesh.vertices().iter().map(|p| p.map(|c| c + 0.03 * jitter(&mut seed))).collect();
    mesh.with_vertices(v).unwrap()
}

fn check_gradient(
    mesh: &MultiMaterialMesh,
    grads: &VertexGradients,
    count: usize,
    value: impl Fn(&MeshGeometry) -> Vec<f64>,
) {
    let h = 1e-6;
    let mut worst: f64 = 0.0;
    for q in 0..count {
        for v in 0..mesh.num_vertices() {
            let analytic = grads.of_vertex(v).find(|e| e.0 == q as u32).map(|e| e.1).unwrap_or([0.0; 3]);
            for d in 0..3 {
                let shifted = |s: f64| {
                    let mut x = mesh.vertices().to_vec();
                    x[v][d] += s;
                    let m = mesh.with_vertices(x).unwrap();
                    value(&MeshGeometry::new(&m))[q]
                };
                let fd = (shifted(h) - shifted(-h)) / (2.0 * h);
                let scale = analytic.iter().map(|c| c.abs()).fold(1e-3, f64::max);
                worst = worst.max((fd - analytic[d]).abs() / scale);
            }
        }
    }
    assert!(worst <= 1e-6, "worst relative error {worst}");
}

#[test]
fn area_gradients_match_finite_differences() {
    let mesh = perturbed_doublet();
    let g = MeshGeometry::new(&mesh);
    check_gradient(&mesh, g.area_gradients(), 3, |g| g.interface_areas().to_vec());
}

#[test]
fn volume_gradients_match_finite_differences() {
    let mesh = perturbed_doublet();
    let g = MeshGeometry::new(&mesh);
    check_gradient(&mesh, g.volume_gradients(), 2, |g| g.cell_volumes().to_vec());
}

#[test]
fn length_gradients_match_finite_differences() {
    let mesh = perturbed_doublet();
    let g = MeshGeometry::new(&mesh);
    check_gradient(&mesh, g.length_gradients(), 1, |g| g.line_lengths().to_vec());
}

#[test]
fn gram_blocks_equal_sums_of_gradient_products() {
    let mesh = perturbed_doublet();
    let g = MeshGeometry::new(&mesh);
    let gb = g.gram_blocks();
    let (a, v) = (g.area_gradients(), g.volume_gradients());
    let dense = |grads: &VertexGradients, q: u32| {
        let mut out = vec![[0.0; 3]; mesh.num_vertices()];
        for (vtx, vec) in grads.of_quantity(q) {
            out[vtx as usize] = vec;
        }
        out
    };
    let dot_all = |x: &[[f64; 3]], y: &[[f64; 3]]| -> f64 { x.iter().zip(y).map(|(p, q)| p[0] * q[0] + p[1] * q[1] + p[2] * q[2]).sum() };
    for l in 0..3 {
        for m in 0..3 {
            let want = dot_all(&dense(a, l), &dense(a, m));
            assert!((gb.g_gamma.get(l as usize, m as usize).copied().unwrap_or(0.0) - want).abs() <= 1e-12 * want.abs().max(1.0));
        }
        for k in 0..2 {
            let want = dot_all(&dense(a, l), &dense(v, k));
            assert!((gb.b_p.get(l as usize, k as usize).copied().unwrap_or(0.0) - want).abs() <= 1e-12 * want.abs().max(1.0));
        }
    }
    for k in 0..2 {
        for n in 0..2 {
            let want = dot_all(&dense(v, k), &dense(v, n));
            assert!((gb.g_p.get(k as usize, n as usize).copied().unwrap_or(0.0) - want).abs() <= 1e-12 * want.abs().max(1.0));
        }
    }
}

#[test]
fn reversed_pairs_are_normalised_with_their_winding() {
    // One triangle given as [2, 1]: after construction the pair is [1, 2] and the normal (+z for
    // the given winding, i.e. from 2 into 1) must be flipped to point from 1 into 2 (−z).
    let mesh = MultiMaterialMesh::new(vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]], vec![[0, 1, 2]], vec![[2, 1]]).unwrap();
    assert_eq!(mesh.materials()[0], [1, 2]);
    let g = MeshGeometry::new(&mesh);
    assert!(g.triangle_normals()[0][2] < 0.0);
}

#[test]
fn validate_reports_open_and_misoriented_cells() {
    let sphere = icosphere([0.0; 3], 1.0, 1, 1);
    let (v, mut t, m) = sphere.clone().into_parts();
    // Flip one triangle: closed but inconsistent.
    t[0].swap(1, 2);
    let flipped = MultiMaterialMesh::new(v.clone(), t.clone(), m.clone()).unwrap();
    assert!(flipped.validate().violations.iter().any(|x| matches!(x, mechatlas::mesh::Violation::InconsistentOrientation { .. })));
    // Drop one triangle: open.
    let open = MultiMaterialMesh::new(v.clone(), t[1..].to_vec(), m[1..].to_vec()).unwrap();
    assert!(open.validate().violations.iter().any(|x| matches!(x, mechatlas::mesh::Violation::OpenCellSurface { .. })));
    // Duplicate a triangle.
    let (_, t0, m0) = sphere.into_parts();
    let mut t2 = t0.clone();
    let mut m2 = m0.clone();
    t2.push(t0[3]);
    m2.push(m0[3]);
    let dup = MultiMaterialMesh::new(v, t2, m2).unwrap();
    assert!(dup.validate().violations.iter().any(|x| matches!(x, mechatlas::mesh::Violation::DuplicateTriangle { .. })));
}

#[test]
fn constructor_rejects_bad_arrays() {
    use mechatlas::mesh::MeshError;
    let v = vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]];
    assert!(matches!(MultiMaterialMesh::new(v.clone(), vec![[0, 1, 3]], vec![[0, 1]]), Err(MeshError::IndexOutOfRange { .. })));
    assert!(matches!(MultiMaterialMesh::new(v.clone(), vec![[0, 1, 1]], vec![[0, 1]]), Err(MeshError::RepeatedVertex { .. })));
    assert!(matches!(MultiMaterialMesh::new(v.clone(), vec![[0, 1, 2]], vec![[1, 1]]), Err(MeshError::SameMaterial { .. })));
    assert!(matches!(MultiMaterialMesh::new(v.clone(), vec![[0, 1, 2]], vec![]), Err(MeshError::LengthMismatch { .. })));
    let mut bad = v.clone();
    bad[1][2] = f64::NAN;
    assert!(matches!(MultiMaterialMesh::new(bad, vec![[0, 1, 2]], vec![[0, 1]]), Err(MeshError::NonFiniteVertex { .. })));
}

#[test]
fn extrapolated_angles_converge_at_second_order() {
    use mechatlas::geometry::AngleEstimator;
    let doublet = Doublet { r: 1.0, outer_1: Cap { sagitta: -1.6 }, outer_2: Cap { sagitta: 0.9 }, interface: Cap { sagitta: 0.3 } };
    let (t0, t1, t2) = doublet.angles();
    let mut errors = Vec::new();
    for segments in [32, 64, 128] {
        let mesh = doublet.mesh(segments);
        let g = MeshGeometry::new(&mesh);
        let la = &g.line_angles()[0];
        let first = la.means(AngleEstimator::FirstRing);
        let extra = la.means(AngleEstimator::Extrapolated);
        let err = |m: &[f64]| (m[0] - t0).abs().max((m[1] - t1).abs()).max((m[2] - t2).abs());
        errors.push((err(first), err(extra)));
    }
    // First ring: first order (halves per doubling). Extrapolated: at least 20× smaller from 64
    // segments on, below 2e-4 rad (0.01°) at 128, and never worse than the first ring.
    for w in errors.windows(2) {
        assert!(w[0].0 / w[1].0 > 1.8, "{errors:?}");
    }
    for (i, e) in errors.iter().enumerate() {
        assert!(e.1 < e.0, "{errors:?}");
        if i >= 1 {
            assert!(e.1 < e.0 / 20.0, "{errors:?}");
        }
    }
    assert!(errors[2].1 < 2e-4, "{errors:?}");
}

/// Every cached quantity of `mesh` as raw bits, computed inside a pool of `threads` threads.
fn all_quantities_bits(mesh: &MultiMaterialMesh, threads: usize) -> Vec<u64> {
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
    pool.install(|| {
        let g = MeshGeometry::new(mesh);
        let mut out: Vec<f64> = Vec::new();
        out.extend(g.triangle_areas());
        out.extend(g.triangle_normals().iter().flatten());
        out.extend(g.interface_areas());
        out.extend(g.cell_volumes());
        out.extend(g.line_lengths());
        for la in g.line_angles() {
            out.extend(la.mean.iter().chain(&la.length_weighted).chain(&la.extrapolated));
        }
        for grads in [g.area_gradients(), g.volume_gradients(), g.length_gradients()] {
            out.extend(grads.offsets.iter().chain(&grads.quantities).map(|&i| i as f64));
            out.extend(grads.vectors.iter().flatten());
        }
        for vc in g.vertex_curvatures() {
            out.extend([vc.vertex as f64, vc.interface as f64, vc.mean_curvature, vc.area]);
        }
        for ic in g.interface_curvatures() {
            out.extend([ic.mean.unwrap_or(-1.0), ic.area_weighted.unwrap_or(-1.0), ic.vertices as f64]);
        }
        let gb = g.gram_blocks();
        for m in [gb.g_gamma.to_dense(), gb.b_p.to_dense(), gb.g_p.to_dense()] {
            for j in 0..m.ncols() {
                for i in 0..m.nrows() {
                    out.push(m[(i, j)]);
                }
            }
        }
        out.into_iter().map(f64::to_bits).collect()
    })
}

#[test]
fn every_quantity_is_bit_identical_for_any_thread_count() {
    // Big enough (≈ 60 k triangles) that every parallel pass splits into many blocks.
    let mesh = Doublet { r: 1.0, outer_1: Cap { sagitta: -1.2 }, outer_2: Cap { sagitta: 0.8 }, interface: Cap { sagitta: 0.2 } }.mesh(200);
    let mut seed = 7;
    let x: Vec<[f64; 3]> = mesh.vertices().iter().map(|p| p.map(|c| c + 1e-3 * jitter(&mut seed))).collect();
    let mesh = mesh.with_vertices(x).unwrap();
    assert!(mesh.num_triangles() > 50_000);
    // The parallel cell volumes are the sequential cell_volume_at (used by the simulator).
    let g = MeshGeometry::new(&mesh);
    for (cell, &v) in mesh.topology().cells.iter().zip(g.cell_volumes()) {
        assert!(cell.triangles.len() > 20_000);
        assert_eq!(v.to_bits(), mechatlas::mesh::volume::cell_volume_at(mesh.vertices(), mesh.triangles(), cell).to_bits());
    }
    let one = all_quantities_bits(&mesh, 1);
    assert!(one == all_quantities_bits(&mesh, 2), "1 vs 2 threads");
    assert!(one == all_quantities_bits(&mesh, 5), "1 vs 5 threads");
}

#[test]
fn curvature_vertices_are_those_whose_edges_all_have_two_triangles_of_one_interface() {
    // Brute force from the raw triangle list: count the triangles (and their interfaces) of
    // every undirected edge, then keep the vertices none of whose edges fails.
    // (mesh, has vertices off the junctions and borders): the fan's strips are all border.
    for (mesh, has_interior) in [
        (perturbed_doublet(), true),
        (half_plane_fan(&[0.0, 2.0, 4.0], 1.0, 2.0, 4), false),
        (icosphere([0.0; 3], 1.0, 2, 3), true),
    ] {
        let mut by_edge: std::collections::BTreeMap<[u32; 2], Vec<[u32; 2]>> = Default::default();
        for (tri, pair) in mesh.triangles().iter().zip(mesh.materials()) {
            for k in 0..3 {
                let (u, v) = (tri[k], tri[(k + 1) % 3]);
                by_edge.entry([u.min(v), u.max(v)]).or_default().push(*pair);
            }
        }
        let mut bad = vec![false; mesh.num_vertices()];
        let mut used = vec![false; mesh.num_vertices()];
        for (edge, pairs) in &by_edge {
            for &v in edge {
                used[v as usize] = true;
            }
            if !(pairs.len() == 2 && pairs[0] == pairs[1]) {
                for &v in edge {
                    bad[v as usize] = true;
                }
            }
        }
        let expected: Vec<u32> = (0..mesh.num_vertices() as u32).filter(|&v| used[v as usize] && !bad[v as usize]).collect();
        let g = MeshGeometry::new(&mesh);
        let got: Vec<u32> = g.vertex_curvatures().iter().map(|vc| vc.vertex).collect();
        assert_eq!(!expected.is_empty(), has_interior);
        assert_eq!(got, expected);
    }
}
