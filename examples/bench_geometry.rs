//! Benchmark of the geometry stage (issue 2): areas, volumes, all gradients, curvature and
//! angles on a ≥ 1 M-triangle multimaterial mesh. Run with
//! `cargo run --release --example bench_geometry [segments] [runs]`.
//!
//! The machine is shared and noisy, so besides wall-clock seconds it reports, per stage, the
//! CPU time of all the process's threads (less sensitive to other processes than wall time on
//! a loaded machine, though rayon's brief idle spinning counts in it) and a ratio against a
//! baseline measured in the same run: one single-threaded pass computing every triangle's area
//! (the cost of merely touching the mesh once). Each run starts from an empty cache; every
//! stage's best over the runs is reported.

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

/// CPU seconds consumed so far by all threads of this process (Linux `schedstat`; 0 elsewhere).
fn process_cpu_seconds() -> f64 {
    let Ok(tasks) = std::fs::read_dir("/proc/self/task") else { return 0.0 };
    tasks
        .flatten()
        .filter_map(|t| std::fs::read_to_string(t.path().join("schedstat")).ok())
        .filter_map(|s| s.split_whitespace().next().and_then(|ns| ns.parse::<f64>().ok()))
        .sum::<f64>()
        * 1e-9
}

fn main() {
    let segments: usize = std::env::args().nth(1).and_then(|s| s.parse().ok()).unwrap_or(800);
    let runs: usize = std::env::args().nth(2).and_then(|s| s.parse().ok()).unwrap_or(5).max(1);
    let doublet = Doublet { r: 1.0, outer_1: Cap { sagitta: -1.5 }, outer_2: Cap { sagitta: 1.1 }, interface: Cap { sagitta: 0.2 } };
    let mesh = doublet.mesh(segments);
    let nt = mesh.num_triangles();
    let per_million = 1e6 / nt as f64;
    let _ = mesh.topology(); // connectivity is built once per mesh, timed separately below
    let (t_topo, _) = best_of(3, || mechatlas::mesh::Topology::build(mesh.num_vertices(), mesh.triangles(), mesh.materials()));
    let x = mesh.vertices();
    let (t_base, total) = best_of(5, || {
        mesh.triangles().iter().map(|t| triangle_area(x[t[0] as usize], x[t[1] as usize], x[t[2] as usize])).sum::<f64>()
    });
    assert!(total > 0.0);
    // (name, best wall s, best CPU s) per stage.
    let mut stages: Vec<(&str, f64, f64)> = Vec::new();
    let mut cpu_all = f64::INFINITY;
    let (t_all, _) = best_of(runs, || {
        let cpu_start = process_cpu_seconds();
        let g = MeshGeometry::new(&mesh);
        let mut times = Vec::new();
        let mut lap = (Instant::now(), cpu_start);
        let mut mark = |name: &'static str, times: &mut Vec<(&'static str, f64, f64)>| {
            let cpu = process_cpu_seconds();
            times.push((name, lap.0.elapsed().as_secs_f64(), cpu - lap.1));
            lap = (Instant::now(), process_cpu_seconds());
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
        cpu_all = cpu_all.min(process_cpu_seconds() - cpu_start);
        if stages.is_empty() {
            stages = times;
        } else {
            for (s, t) in stages.iter_mut().zip(times) {
                s.1 = s.1.min(t.1);
                s.2 = s.2.min(t.2);
            }
        }
    });
    println!("mesh: {} vertices, {} triangles, {} interfaces, {} lines; threads: {}", mesh.num_vertices(), nt, mesh.topology().interfaces.len(), mesh.topology().lines.len(), rayon::current_num_threads());
    println!("baseline (one single-threaded area pass): {:.4} s", t_base);
    println!("topology (connectivity, once per mesh):  {:.4} s = {:.4} s per million triangles", t_topo, t_topo * per_million);
    println!("  stage               wall s   CPU s   (best of {runs}; wall s per million triangles)");
    for (name, t, c) in &stages {
        println!("  {name:<18} {t:>7.4} {c:>7.4}   ({:.4})", t * per_million);
    }
    let sum: f64 = stages.iter().map(|s| s.1).sum();
    println!("sum of the stages' best wall times: {:.4} s = {:.4} s per million triangles", sum, sum * per_million);
    println!("geometry total (best of {runs}): {:.4} s wall, {:.4} s CPU = {:.4} s per million triangles = {:.1}× baseline", t_all, cpu_all, t_all * per_million, t_all / t_base);
}
