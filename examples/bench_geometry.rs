//! Benchmark of the geometry stage (issue 2): areas, volumes, all gradients, curvature and
//! angles on a ≥ 1 M-triangle multimaterial mesh. Run with
//! `cargo run --release --example bench_geometry [segments]`.
//!
//! The machine is shared and noisy, so besides seconds it reports a ratio against a baseline
//! measured in the same run: one single-threaded pass computing every triangle's area (the cost
//! of merely touching the mesh once).

use mechatlas::geometry::{MeshGeometry, triangle_area};
use mechatlas::mesh::builders::{Cap, Doublet};
use std::time::Instant;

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

fn main() {
    let segments: usize = std::env::args().nth(1).and_then(|s| s.parse().ok()).unwrap_or(800);
    let doublet = Doublet { r: 1.0, outer_1: Cap { sagitta: -1.5 }, outer_2: Cap { sagitta: 1.1 }, interface: Cap { sagitta: 0.2 } };
    let mesh = doublet.mesh(segments);
    let nt = mesh.num_triangles();
    let _ = mesh.topology(); // connectivity is built once per mesh, timed separately below
    let (t_topo, _) = best_of(3, || mechatlas::mesh::Topology::build(mesh.num_vertices(), mesh.triangles(), mesh.materials()));
    let x = mesh.vertices();
    let (t_base, total) = best_of(5, || {
        mesh.triangles().iter().map(|t| triangle_area(x[t[0] as usize], x[t[1] as usize], x[t[2] as usize])).sum::<f64>()
    });
    assert!(total > 0.0);
    let mut stages: Vec<(&str, f64)> = Vec::new();
    let (t_all, _) = best_of(5, || {
        let g = MeshGeometry::new(&mesh);
        let mut times = Vec::new();
        let mut lap = Instant::now();
        let mut mark = |name: &'static str, times: &mut Vec<(&'static str, f64)>| {
            times.push((name, lap.elapsed().as_secs_f64()));
            lap = Instant::now();
        };
        let _ = g.interface_areas();
        mark("areas", &mut times);
        let _ = g.cell_volumes();
        mark("volumes", &mut times);
        let _ = g.line_lengths();
        mark("lengths", &mut times);
        let _ = g.line_angles();
        mark("angles", &mut times);
        let _ = g.area_gradients();
        mark("area gradients", &mut times);
        let _ = g.volume_gradients();
        mark("volume gradients", &mut times);
        let _ = g.length_gradients();
        mark("length gradients", &mut times);
        let _ = g.interface_curvatures();
        mark("curvature", &mut times);
        let _ = g.gram_blocks();
        mark("gram blocks", &mut times);
        stages = times;
    });
    println!("mesh: {} vertices, {} triangles, {} interfaces, {} lines; threads: {}", mesh.num_vertices(), nt, mesh.topology().interfaces.len(), mesh.topology().lines.len(), rayon::current_num_threads());
    println!("baseline (one single-threaded area pass): {:.4} s", t_base);
    println!("topology (connectivity, once per mesh):  {:.4} s", t_topo);
    for (name, t) in &stages {
        println!("  {name:<18} {:.4} s", t);
    }
    println!("geometry total (best of 5): {:.4} s = {:.4} s per million triangles = {:.1}× baseline", t_all, t_all * 1e6 / nt as f64, t_all / t_base);
}
