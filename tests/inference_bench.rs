//! Benchmark of force inference (issue 6): all six tension methods, both pressure methods and
//! stress on a ≈100k-triangle, 50-cell mesh, plus the solves alone on plain data of the size of
//! a connected 50-cell aggregate. Ignored by default; run with
//! `cargo test --release --test inference_bench -- --ignored --nocapture`.

use std::time::Instant;

use faer::Mat;
use mechatlas::geometry::MeshGeometry;
use mechatlas::inference::adapter::{gram_blocks, junction_data, laplace_input, stress_inputs};
use mechatlas::inference::*;
use mechatlas::mesh::MultiMaterialMesh;
use mechatlas::mesh::builders::Doublet;

fn best_of<T>(runs: usize, mut f: impl FnMut() -> T) -> (f64, T) {
    let mut best = f64::INFINITY;
    let mut out = None;
    for _ in 0..runs {
        let t = Instant::now();
        let r = f();
        best = best.min(t.elapsed().as_secs_f64());
        out = Some(r);
    }
    (best, out.expect("at least one run"))
}

/// 25 symmetric doublets side by side (cells 2i+1, 2i+2): 50 cells, 75 interfaces, 25 triple
/// lines, 25 connected components (one gauge each).
fn fifty_cell_mesh(segments: usize) -> MultiMaterialMesh {
    let (mut v, mut t, mut m) = (Vec::new(), Vec::new(), Vec::new());
    for i in 0..25u32 {
        let d = 0.2 + 0.4 * i as f64 / 24.0;
        let (vi, ti, mi) = Doublet::symmetric(1.0, d).mesh(segments).into_parts();
        let base = v.len() as u32;
        let shift = [4.0 * (i % 5) as f64, 4.0 * (i / 5) as f64, 0.0];
        v.extend(vi.iter().map(|p| [p[0] + shift[0], p[1] + shift[1], p[2] + shift[2]]));
        t.extend(ti.iter().map(|x| x.map(|k| k + base)));
        m.extend(mi.iter().map(|p| p.map(|l| if l == 0 { 0 } else { l + 2 * i })));
    }
    MultiMaterialMesh::new(v, t, m).expect("disjoint doublets form a valid mesh")
}

#[test]
#[ignore]
fn bench_inference_on_a_100k_triangle_50_cell_mesh() {
    let mesh = fifty_cell_mesh(50);
    let topo = mesh.topology();
    println!(
        "mesh: {} triangles, {} cells, {} interfaces, {} lines; threads {}",
        mesh.num_triangles(),
        topo.cells.len(),
        topo.interfaces.len(),
        topo.lines.len(),
        rayon::current_num_threads()
    );
    let geometry = MeshGeometry::new(&mesh);
    let t = Instant::now();
    let (data, _) = junction_data(&geometry, mechatlas::geometry::AngleEstimator::FirstRing);
    let t_junctions = t.elapsed().as_secs_f64();
    let t = Instant::now();
    let gram = gram_blocks(&geometry);
    let t_gram = t.elapsed().as_secs_f64();
    let t = Instant::now();
    let (lap, _) = laplace_input(&geometry, "µm", true);
    let t_curv = t.elapsed().as_secs_f64();
    let t = Instant::now();
    let sin = stress_inputs(&geometry);
    let t_stress_in = t.elapsed().as_secs_f64();
    println!("geometry: junctions {t_junctions:.4} s, gram {t_gram:.4} s, curvature {t_curv:.4} s, membrane tensors {t_stress_in:.4} s");
    let mut total = 0.0;
    let mut yd = None;
    for method in TensionMethod::ALL {
        let (dt, r) = best_of(5, || match method {
            TensionMethod::Variational => variational_tensions(&gram).unwrap(),
            m => infer_tensions(m, &data, &TensionOptions::default()).unwrap(),
        });
        println!("tension {:<12} {dt:.5} s (rank {}, condition {:.3e})", method.name(), r.rank, r.condition_number.unwrap());
        total += dt;
        if method == TensionMethod::YoungDupre {
            yd = Some(r);
        }
    }
    let yd = yd.unwrap();
    let (dt, p) = best_of(5, || laplace_pressures(&lap, &yd.estimate).unwrap());
    println!("pressure laplace     {dt:.5} s");
    total += dt;
    let (dt, _) = best_of(5, || variational_pressures(&gram, &yd.estimate, "µm").unwrap());
    println!("pressure variational {dt:.5} s");
    total += dt;
    let (dt, s) = best_of(5, || cell_stresses(&sin, &yd.estimate, &p.estimate).unwrap());
    println!("stress               {dt:.5} s ({} cells)", s.0.len());
    total += dt;
    println!("inference total (solves, best of 5 each): {total:.4} s");
    let geometry_total = t_junctions + t_gram + t_curv + t_stress_in;
    println!("with geometry (one cold pass): {:.4} s", total + geometry_total);
    // The whole request through the pipeline, cold geometry cache.
    let request = InferenceRequest {
        tensions: TensionMethod::ALL.to_vec(),
        pressure: Some(PressureMethod::Laplace),
        stress: true,
        ..Default::default()
    };
    let (dt, (_, timings)) = best_of(3, || {
        let g = MeshGeometry::new(&mesh);
        infer(&g, &request).unwrap()
    });
    println!("pipeline (all six methods + Laplace + stress, cold geometry): {dt:.4} s; stages {timings:?}");
    assert!(total < 0.2, "inference solves took {total} s");
}

fn lcg(seed: &mut u64) -> f64 {
    *seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
    ((*seed >> 11) as f64 / (1u64 << 53) as f64) - 0.5
}

/// Plain data of the size of a connected 50-cell aggregate: 50 cells in a chain-like contact
/// graph with ≈ 250 interfaces and ≈ 400 triple junctions with noisy angles; dense Gram blocks
/// of that size.
#[test]
#[ignore]
fn bench_solves_on_aggregate_sized_plain_data() {
    let mut seed = 3;
    let n_cells = 50u32;
    let mut interfaces = std::collections::BTreeSet::new();
    let mut junctions = Vec::new();
    // Every cell touches the medium and its next 4 neighbours; junctions (0, a, b) and (a, b, c).
    for a in 1..=n_cells {
        interfaces.insert([0, a]);
        for b in a + 1..=(a + 4).min(n_cells) {
            interfaces.insert([a, b]);
            junctions.push([0, a, b]);
            for c in b + 1..=(a + 4).min(n_cells) {
                junctions.push([a, b, c]);
            }
        }
    }
    let interfaces: Vec<[u32; 2]> = interfaces.into_iter().collect();
    let triple_junctions: Vec<TripleJunction> = junctions
        .iter()
        .map(|&m| {
            let e = [0.05 * lcg(&mut seed), 0.05 * lcg(&mut seed)];
            let t = 2.0 * std::f64::consts::PI / 3.0;
            TripleJunction { materials: m, angles: [t + e[0], t + e[1], t - e[0] - e[1]], length: 1.0 + lcg(&mut seed) }
        })
        .collect();
    let data = JunctionData { interfaces: interfaces.clone(), triple_junctions, higher_order_junctions: vec![] };
    let nm = interfaces.len();
    let nc = n_cells as usize;
    // Gram blocks from random gradient vectors with local support (as on a mesh).
    let dim = 3 * 2000;
    let vecs = |n: usize, seed: &mut u64| -> Vec<Vec<(usize, f64)>> {
        (0..n).map(|i| (0..60).map(|k| ((i * 97 + k * 13) % dim, lcg(seed))).collect()).collect()
    };
    let a = vecs(nm, &mut seed);
    let v = vecs(nc, &mut seed);
    let dense = |x: &[(usize, f64)]| {
        let mut d = vec![0.0; dim];
        for &(i, val) in x {
            d[i] += val;
        }
        d
    };
    let ad: Vec<Vec<f64>> = a.iter().map(|x| dense(x)).collect();
    let vd: Vec<Vec<f64>> = v.iter().map(|x| dense(x)).collect();
    let dot = |x: &[f64], y: &[f64]| x.iter().zip(y).map(|(p, q)| p * q).sum::<f64>();
    let gram = GramBlocks::from_dense(
        interfaces.clone(),
        (1..=n_cells).collect(),
        &Mat::from_fn(nm, nm, |l, m| dot(&ad[l], &ad[m])),
        &Mat::from_fn(nm, nc, |l, k| dot(&ad[l], &vd[k])),
        &Mat::from_fn(nc, nc, |n, k| dot(&vd[n], &vd[k]) + if n == k { 1.0 } else { 0.0 }),
    );
    println!("plain data: {} interfaces, {} junctions, {} cells", nm, data.triple_junctions.len(), nc);
    let mut total = 0.0;
    let mut yd = None;
    for method in TensionMethod::ALL {
        let (dt, r) = best_of(5, || match method {
            TensionMethod::Variational => variational_tensions(&gram).unwrap(),
            m => infer_tensions(m, &data, &TensionOptions::default()).unwrap(),
        });
        println!("tension {:<12} {dt:.5} s ({} equations, rank {})", method.name(), r.equations, r.rank);
        total += dt;
        if method == TensionMethod::YoungDupre {
            yd = Some(r);
        }
    }
    let yd = yd.unwrap();
    let lap = LaplaceInput {
        interfaces: interfaces.iter().map(|&pair| InterfaceCurvature { pair, area: 1.0 + lcg(&mut seed).abs(), curvature: lcg(&mut seed) }).collect(),
        dimension: Dimension::Three,
        length_unit: "µm".into(),
        area_weighting: true,
    };
    let (dt, _) = best_of(5, || laplace_pressures(&lap, &yd.estimate).unwrap());
    println!("pressure laplace     {dt:.5} s");
    total += dt;
    let (dt, _) = best_of(5, || variational_pressures(&gram, &yd.estimate, "µm").unwrap());
    println!("pressure variational {dt:.5} s");
    total += dt;
    println!("solves total: {total:.4} s");
    assert!(total < 0.2, "solves took {total} s");
}

/// A connected 50-cell aggregate: a ball of radius 40 voxels cut into the Voronoi cells of 50
/// well-separated seeds, meshed by the CGAL baseline to ≈100k triangles; all six tension
/// methods, both pressure methods and stress through the pipeline.
#[cfg(feature = "cgal")]
#[test]
#[ignore]
fn bench_inference_on_a_cgal_meshed_50_cell_aggregate() {
    use mechatlas::image::LabelImage;
    use mechatlas::mesher::cgal::{CgalParams, mesh_labels};
    let n = 96usize;
    let c = n as f64 / 2.0;
    let mut seed = 17;
    let mut seeds: Vec<[f64; 3]> = Vec::new();
    while seeds.len() < 50 {
        let p = [c + 80.0 * lcg(&mut seed), c + 80.0 * lcg(&mut seed), c + 80.0 * lcg(&mut seed)];
        let r = ((p[0] - c).powi(2) + (p[1] - c).powi(2) + (p[2] - c).powi(2)).sqrt();
        if r < 36.0 && seeds.iter().all(|q| (0..3).map(|i| (p[i] - q[i]).powi(2)).sum::<f64>() > 100.0) {
            seeds.push(p);
        }
    }
    let mut data = Vec::with_capacity(n * n * n);
    for i in 0..n {
        for j in 0..n {
            for k in 0..n {
                let p = [k as f64, j as f64, i as f64];
                let r2 = (0..3).map(|a| (p[a] - c).powi(2)).sum::<f64>();
                let label = if r2 > 40.0 * 40.0 {
                    0
                } else {
                    let d = |q: &[f64; 3]| (0..3).map(|a| (p[a] - q[a]).powi(2)).sum::<f64>();
                    (0..50).min_by(|&x, &y| d(&seeds[x]).total_cmp(&d(&seeds[y]))).unwrap() as u32 + 1
                };
                data.push(label);
            }
        }
    }
    let image = LabelImage::new(data, [n; 3], [1.0; 3]).unwrap();
    let facet: f64 = std::env::var("BENCH_FACET").ok().and_then(|s| s.parse().ok()).unwrap_or(1.2);
    let t = Instant::now();
    let out = mesh_labels(&image, &CgalParams { facet_size: Some(facet), ..Default::default() }).unwrap();
    let mesh = out.mesh;
    let topo = mesh.topology();
    let triple = topo.lines.iter().filter(|l| l.is_triple()).count();
    println!(
        "CGAL mesh in {:.1} s: {} triangles, {} cells, {} interfaces, {} lines ({} triple)",
        t.elapsed().as_secs_f64(),
        mesh.num_triangles(),
        topo.cells.len(),
        topo.interfaces.len(),
        topo.lines.len(),
        triple
    );
    let request = InferenceRequest {
        tensions: TensionMethod::ALL.to_vec(),
        pressure: Some(PressureMethod::Laplace),
        stress: true,
        length_unit: "voxel".into(),
        ..Default::default()
    };
    let geometry = MeshGeometry::new(&mesh);
    let t = Instant::now();
    let (report, timings) = infer(&geometry, &request).unwrap();
    let total = t.elapsed().as_secs_f64();
    for (stage, s) in timings.iter() {
        println!("  {stage:<22} {s:.4} s");
    }
    println!("all six tension methods + Laplace + stress, cold geometry: {total:.4} s");
    // Variational pressures on the same (now cached) geometry.
    let tv = Instant::now();
    let gram = gram_blocks(&geometry);
    let yd = infer_tensions(TensionMethod::YoungDupre, &junction_data(&geometry, mechatlas::geometry::AngleEstimator::FirstRing).0, &TensionOptions::default()).unwrap();
    let pv = variational_pressures(&gram, &yd.estimate, "voxel").unwrap();
    println!("variational pressures (cached geometry): {:.4} s, rank {}", tv.elapsed().as_secs_f64(), pv.rank);
    let v = serde_json::to_value(&report).unwrap();
    for m in TensionMethod::ALL {
        let r = &v["tensions"][m.name()];
        println!(
            "  {:<12} values {:>4}, rank {}, condition {:.3e}, residual {:.3e}",
            m.name(),
            r["values"].as_object().unwrap().len(),
            r["rank"],
            r["condition_number"].as_f64().unwrap_or(f64::NAN),
            r["residual"].as_f64().unwrap()
        );
    }
    println!("warnings: {}", report.warnings.len());
    for w in report.warnings.iter().take(8) {
        println!("  {w}");
    }
    let solve_time: f64 =
        timings.iter().filter(|(k, _)| !k.starts_with("geometry") && !k.starts_with("tension_")).map(|(_, s)| s).sum();
    println!("solves only: {solve_time:.4} s");
    assert!(solve_time < 0.2);
}
