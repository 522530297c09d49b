//! Time to equilibrium of the foam simulator against cell count and triangle count.
//!
//! `cargo run --release --example bench_sim -- [cells 2,3,...] [triangles 5000,20000] [seed S]
//!  [iterations N] [doublet 48,96,...] [descent]`
//! - `cells`/`triangles`: simulated scenes (`mechatlas::sim::simulate`), every combination;
//! - `doublet`: symmetric doublets relaxed from d/R = 0.3 with that many junction segments;
//! - `descent`: compares L-BFGS and PR+ conjugate gradient on the 48-segment doublet.
//! Prints one line per run: converged, residual, iterations, remeshing passes, seconds.

use mechatlas::mesh::builders::Doublet;
use mechatlas::sim::*;
use std::collections::BTreeMap;
use std::time::Instant;

fn list(args: &[String], key: &str) -> Option<Vec<usize>> {
    let i = args.iter().position(|a| a == key)?;
    Some(args.get(i + 1)?.split(',').filter_map(|s| s.parse().ok()).collect())
}

fn doublet_run(segments: usize, descent: Descent) {
    let start = Doublet::symmetric(1.0, 0.3);
    let mesh = start.mesh(segments);
    let (v1, v2) = start.volumes();
    let t: Tensions = BTreeMap::from([([0, 1], 1.0), ([0, 2], 1.0), ([1, 2], 1.0)]);
    let v: Volumes = BTreeMap::from([(1, v1), (2, v2)]);
    let options = RelaxOptions { descent, ..RelaxOptions::default() };
    let clock = Instant::now();
    match relax(&mesh, &t, &v, &options) {
        Ok(r) => println!(
            "doublet segments {segments:4} {descent:?}: triangles {:6} converged {} residual {:.2e} (full {:.2e}) volume {:.1e} iterations {:6} remesh {:3} time {:.2} s",
            r.mesh.num_triangles(), r.converged, r.force_residual, r.full_force_residual, r.volume_error, r.iterations, r.remesh_passes, clock.elapsed().as_secs_f64()
        ),
        Err(e) => println!("doublet segments {segments}: error {e}"),
    }
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let seed = list(&args, "seed").and_then(|v| v.first().copied()).unwrap_or(1) as u64;
    let iterations = list(&args, "iterations").and_then(|v| v.first().copied()).unwrap_or(20_000);
    println!("rayon threads: {}", rayon::current_num_threads());
    if args.iter().any(|a| a == "descent") {
        doublet_run(48, Descent::Lbfgs { memory: 8 });
        doublet_run(48, Descent::ConjugateGradient);
    }
    if let Some(segments) = list(&args, "doublet") {
        for s in segments {
            doublet_run(s, Descent::Lbfgs { memory: 8 });
        }
    }
    let cells = list(&args, "cells").unwrap_or_default();
    let triangles = list(&args, "triangles").unwrap_or(vec![5000]);
    for &n in &cells {
        for &tri in &triangles {
            let spec = SceneSpec {
                cells: n,
                seed,
                triangles: tri,
                options: RelaxOptions { max_iterations: iterations, ..RelaxOptions::default() },
                ..SceneSpec::default()
            };
            let clock = Instant::now();
            match simulate(&spec) {
                Ok(r) => println!(
                    "cells {n:2} triangles {tri:6}: final triangles {:6} converged {} residual {:.2e} (full {:.2e}) volume {:.1e} iterations {:6} remesh {:3} attempt {} min quality {:.3} time {:.2} s",
                    r.relaxed.mesh.num_triangles(), r.relaxed.converged, r.relaxed.force_residual, r.relaxed.full_force_residual,
                    r.relaxed.volume_error, r.relaxed.iterations, r.relaxed.remesh_passes, r.attempt,
                    remesh::min_quality(&r.relaxed.mesh), clock.elapsed().as_secs_f64()
                ),
                Err(e) => println!("cells {n:2} triangles {tri:6}: error {e} after {:.2} s", clock.elapsed().as_secs_f64()),
            }
        }
    }
}
