//! Time to equilibrium of the foam simulator against cell count and triangle count.
//!
//! `cargo run --release --example bench_sim -- [cells 2,3,...] [triangles 5000,20000] [seed S]
//!  [iterations N] [doublet 48,96,...] [descent]`
//! - `cells`/`triangles`: simulated scenes (`mechatlas::sim::simulate`), every combination;
//! - `doublet`: symmetric doublets relaxed from d/R = 0.3 with that many junction segments;
//! - `descent`: compares L-BFGS and PR+ conjugate gradient on the 48-segment doublet;
//! - `sweep N,...`: for each N, seeds 0..`seeds` (default 10) of the default scene with N cells
//!   (and each `triangles` value): how many converge (residuals and a valid mesh), with the
//!   attempt (`a`), the T1 transitions (`t`) and the time of each;
//! - `chain N,...`: N cells in a row (no quadruple point, so no T1 transition is needed) with
//!   tensions drawn as in `simulate`, for every `triangles` value.
//! Prints one line per run: converged, residual, iterations, remeshing passes, seconds.
//!
//! Measured (2 cores shared with other jobs, so times are upper bounds), default scenes (5000
//! triangles), seeds 0–9, 10 attempts each: converged / mean time per cluster —
//! session 2 (T1 surgery only): 2 cells 10/10 2.8 s; 3: 10/10 2.8 s; 4: 10/10 3.6 s; 5: 10/10
//! 9.3 s; 6: 10/10 14.7 s; 7: 8/10 25.6 s; 8: 3/10, 23 s; 9: 2/10, 13 s; 10: 0/10; 11: 0/10.
//! Session 3, with the transitions by resampling (`mechatlas::sim::resample`) where the
//! surgery does not apply, the resampled mesh remeshed at once, and independent attempt seeds
//! (load 2–4): 7 cells 10/10, 5.4 s; 8: 10/10, 13.2 s; 9: 10/10, 13.2 s; 10: 10/10, 11.5 s;
//! 11: 10/10, 17.8 s (up to 39 transitions and 3 attempts per cluster).
//! `cells 10 triangles 20000 seed S` at load 1.3–1.6: seed 2 22.6 s (attempt 0, 9 transitions,
//! 21 913 final triangles, minimum quality 0.56), seed 0 34.1 s (attempt 0, 11 transitions),
//! seed 1 100.6 s (attempt 1: the first attempt failed); at load 6.5 seed 2 took 41.8 s.
//! Seed 2 against triangles (load 1.2): 5 k 4.5 s (6 transitions), 20 k 22.6 s (9), 50 k 134 s
//! (29: a finer mesh resolves, and must transition, shorter lines).

use mechatlas::mesh::builders::Doublet;
use mechatlas::core::rng;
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

fn chain_run(n: usize, triangles: usize, seed: u64) {
    let mut rng = rng::SplitMix64::new(seed);
    let centres: Vec<[f64; 3]> = (0..n)
        .map(|i| [1.3 * i as f64, rng.range(-0.05, 0.05), rng.range(-0.05, 0.05)])
        .collect();
    let clock = Instant::now();
    let mesh = scene::cluster_mesh(&centres, 1.0, triangles).expect("chain mesh");
    let t = scene::draw_tensions(&mesh, [0.5, 0.9], [0.9, 1.1], &mut rng).expect("tensions");
    let g = mechatlas::geometry::MeshGeometry::new(&mesh);
    let v: Volumes = mesh.topology().cells.iter().zip(g.cell_volumes()).map(|(c, &x)| (c.label, x)).collect();
    let area: f64 = g.interface_areas().iter().sum();
    let edge = (4.0 * area / (3f64.sqrt() * triangles as f64)).sqrt();
    let options = RelaxOptions {
        remesh: Some(RemeshOptions { target_edge_length: Some(edge), ..RemeshOptions::default() }),
        ..RelaxOptions::default()
    };
    let built = clock.elapsed().as_secs_f64();
    match relax(&mesh, &t, &v, &options) {
        Ok(r) => println!(
            "chain {n:2} triangles {triangles:6}: final triangles {:6} converged {} residual {:.2e} (full {:.2e}) volume {:.1e} iterations {:6} remesh {:3} min quality {:.3} build {built:.2} s relax {:.2} s",
            r.mesh.num_triangles(), r.converged, r.force_residual, r.full_force_residual, r.volume_error, r.iterations, r.remesh_passes,
            remesh::min_quality(&r.mesh), r.seconds
        ),
        Err(e) => println!("chain {n:2} triangles {triangles:6}: error {e}"),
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
    for n in list(&args, "chain").unwrap_or_default() {
        for &tri in &list(&args, "triangles").unwrap_or(vec![5000]) {
            chain_run(n, tri, seed);
        }
    }
    if let Some(ns) = list(&args, "sweep") {
        // Success rate per cell count over seeds 0..seeds (default 10), default scenes.
        let seeds = list(&args, "seeds").and_then(|v| v.first().copied()).unwrap_or(10) as u64;
        for &tri in &list(&args, "triangles").unwrap_or(vec![5000]) {
            for &n in &ns {
                let clock = Instant::now();
                let mut ok = 0;
                let mut line = String::new();
                for seed in 0..seeds {
                    let t = Instant::now();
                    let spec = SceneSpec { cells: n, seed, triangles: tri, ..SceneSpec::default() };
                    match simulate(&spec) {
                        Ok(r) if r.truth.residuals.converged && r.relaxed.mesh.validate().is_valid() => {
                            ok += 1;
                            line += &format!(" {seed}:a{}t{}/{:.1}s", r.attempt, r.transitions.len(), t.elapsed().as_secs_f64());
                        }
                        Ok(r) => line += &format!(" {seed}:unconverged({:.1e})/{:.1}s", r.relaxed.force_residual, t.elapsed().as_secs_f64()),
                        Err(_) => line += &format!(" {seed}:failed/{:.1}s", t.elapsed().as_secs_f64()),
                    }
                }
                println!(
                    "sweep cells {n:2} triangles {tri:6}: {ok}/{seeds} converged, mean {:.1} s per cluster;{line}",
                    clock.elapsed().as_secs_f64() / seeds as f64
                );
            }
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
                    "cells {n:2} triangles {tri:6}: final triangles {:6} converged {} residual {:.2e} (full {:.2e}) volume {:.1e} iterations {:6} remesh {:3} attempt {} T1 {} min quality {:.3} time {:.2} s",
                    r.relaxed.mesh.num_triangles(), r.relaxed.converged, r.relaxed.force_residual, r.relaxed.full_force_residual,
                    r.relaxed.volume_error, r.relaxed.iterations, r.relaxed.remesh_passes, r.attempt, r.transitions.len(),
                    remesh::min_quality(&r.relaxed.mesh), clock.elapsed().as_secs_f64()
                ),
                Err(e) => println!("cells {n:2} triangles {tri:6}: error {e} after {:.2} s", clock.elapsed().as_secs_f64()),
            }
        }
    }
}
