//! Benchmark of `infer` at scale (issue 20): Voronoi cells in a ball, generated here, run through
//! the same stages as `mechatlas infer` (Delaunay-watershed mesh, geometry, Young–Dupré tensions,
//! variational pressures by default), printing per-stage wall times, the peak RSS (`VmHWM`) and
//! the time per million voxels and per thousand cells.
//!
//! ```text
//! cargo run --release --example bench_scale -- --cells 2000 --size 400 [--tension yd]
//!     [--pressure variational|laplace|none] [--first-ring] [--compare-dense]
//!     [--std-errors model|jackknife|none] [--write PATH]
//! ```
//! `--write PATH` writes the generated label image (.npy or .tif) and stops, to run the same
//! image through `mechatlas infer` or `mechatlas batch`.
//! `--compare-dense` also solves the Young–Dupré system (first-ring angles) with the dense and
//! the sparse solver, best of 3 each, and prints both times and their largest differences (use it
//! at a few hundred cells: the dense solve grows like n³).
//! Angles as `infer` measures them on a label image (annulus fits, `--first-ring` for the first
//! ring of triangles).
//! Peak RSS is the process high-water mark, so run one size per process (the image alone is
//! 4 bytes per voxel). Seeds are uniform in a ball of radius 0.45·size (fixed seed), each voxel
//! inside the ball takes the label of its nearest seed, outside is the exterior 0.

use std::collections::HashMap;
use std::path::Path;
use std::time::Instant;

use mechatlas::core::UnionFind;
use mechatlas::core::rng::SplitMix64;
use mechatlas::geometry::MeshGeometry;
use mechatlas::geometry::annulus_angles::AnnulusSpec;
use mechatlas::image::LabelImage;
use mechatlas::geometry::angles::AngleEstimator;
use mechatlas::inference::adapter::junction_data;
use mechatlas::inference::covariance::UnscaledCovariance;
use mechatlas::inference::lstsq::LstsqSolution;
use mechatlas::inference::sparse_lstsq::{Gauge, SparseRows, solve_dense, solve_gauged};
use mechatlas::inference::{InferenceRequest, JunctionData, PressureMethod, StdErrorMethod, TensionMethod, infer};
use mechatlas::mesher::dw::{DwOptions, mesh_3d};
use rayon::prelude::*;

fn peak_rss_gib() -> f64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| s.lines().find(|l| l.starts_with("VmHWM")).map(|l| l.to_string()))
        .and_then(|l| l.split_whitespace().nth(1).and_then(|v| v.parse::<f64>().ok()))
        .map_or(f64::NAN, |kb| kb / 1024.0 / 1024.0)
}

/// `cells` Voronoi cells of uniform seeds in the ball of radius `0.45 n` centred in an `n³` grid.
fn voronoi_ball(cells: usize, n: usize) -> LabelImage {
    let centre = 0.5 * n as f64;
    let radius = 0.45 * n as f64;
    let mut rng = SplitMix64::new(20);
    let mut seeds = Vec::with_capacity(cells);
    while seeds.len() < cells {
        let p = [rng.range(-1.0, 1.0), rng.range(-1.0, 1.0), rng.range(-1.0, 1.0)];
        if p.iter().map(|x| x * x).sum::<f64>() <= 1.0 {
            seeds.push(p.map(|x| centre + radius * x));
        }
    }
    // Buckets of side ≈ the mean seed spacing; a voxel's nearest seed is among the buckets within
    // the search radius (grown until one seed is found, then one more ring for exactness).
    let spacing = (4.0 / 3.0 * std::f64::consts::PI * radius.powi(3) / cells as f64).cbrt();
    let nb = ((n as f64 / spacing).ceil() as usize).max(1);
    let side = n as f64 / nb as f64;
    let bucket_of = |x: f64| ((x / side) as usize).min(nb - 1);
    let mut buckets = vec![Vec::new(); nb * nb * nb];
    for (i, s) in seeds.iter().enumerate() {
        buckets[(bucket_of(s[0]) * nb + bucket_of(s[1])) * nb + bucket_of(s[2])].push(i);
    }
    let labels: Vec<u32> = (0..n)
        .into_par_iter()
        .flat_map_iter(|z| {
            let (seeds, buckets) = (&seeds, &buckets);
            (0..n * n).map(move |yx| {
                let p = [z as f64 + 0.5, (yx / n) as f64 + 0.5, (yx % n) as f64 + 0.5];
                if p.iter().map(|x| (x - centre).powi(2)).sum::<f64>() > radius * radius {
                    return 0;
                }
                let b = p.map(bucket_of);
                let (mut best, mut best_d) = (0usize, f64::INFINITY);
                let mut ring = 1usize;
                loop {
                    for bz in b[0].saturating_sub(ring)..=(b[0] + ring).min(nb - 1) {
                        for by in b[1].saturating_sub(ring)..=(b[1] + ring).min(nb - 1) {
                            for bx in b[2].saturating_sub(ring)..=(b[2] + ring).min(nb - 1) {
                                for &i in &buckets[(bz * nb + by) * nb + bx] {
                                    let d: f64 = (0..3).map(|a| (p[a] - seeds[i][a]).powi(2)).sum();
                                    if d < best_d || (d == best_d && i < best) {
                                        best = i;
                                        best_d = d;
                                    }
                                }
                            }
                        }
                    }
                    // Exact once the searched cube contains the ball of radius √best_d.
                    if best_d.sqrt() <= ring as f64 * side || ring >= nb {
                        break;
                    }
                    ring += 1;
                }
                best as u32 + 1
            })
        })
        .collect();
    LabelImage::new(labels, [n, n, n], [1.0; 3]).expect("a Voronoi ball has at least two labels")
}

/// The Young–Dupré system of `data` as `infer_tensions` writes it (SN eq. 19–21, junction-length
/// weights normalised to unit RMS, mean tension 1 per connected component), solved by the dense
/// and by the dispatching (sparse from 400 unknowns) solver: best-of-3 times and the largest
/// differences of values and standard errors.
fn compare_dense(data: &JunctionData) {
    let index: HashMap<[u32; 2], usize> = data.interfaces.iter().enumerate().map(|(m, &p)| (p, m)).collect();
    let mut terms: Vec<[(usize, f64); 3]> = Vec::new();
    let mut lengths = Vec::new();
    for j in &data.triple_junctions {
        let [i, k, l] = j.materials;
        let id = |a: u32, b: u32| index[&[a.min(b), a.max(b)]];
        let (ij, ik, kl) = (id(i, k), id(i, l), id(k, l));
        let [ci, cj, ck] = j.angles.map(f64::cos);
        for row in [[(ij, 1.0), (ik, ci), (kl, cj)], [(ij, ci), (ik, 1.0), (kl, ck)], [(ij, cj), (ik, ck), (kl, 1.0)]] {
            terms.push(row);
            lengths.push(j.length);
        }
    }
    let mut unknown_of = vec![usize::MAX; data.interfaces.len()];
    let mut n = 0;
    for row in &terms {
        for &(m, _) in row {
            if unknown_of[m] == usize::MAX {
                unknown_of[m] = n;
                n += 1;
            }
        }
    }
    let mut components = UnionFind::new(n);
    let mut a = SparseRows::new(n);
    for row in &terms {
        components.union_keep_smaller(unknown_of[row[0].0] as u32, unknown_of[row[1].0] as u32);
        components.union_keep_smaller(unknown_of[row[0].0] as u32, unknown_of[row[2].0] as u32);
        a.push_row(row.iter().map(|&(m, v)| (unknown_of[m], v)));
    }
    let (component, n_comp) = components.components();
    let mut totals = vec![0.0; n_comp];
    component.iter().for_each(|&c| totals[c] += 1.0);
    let gauge = Gauge { component, totals };
    let rms = (lengths.iter().map(|l| l * l).sum::<f64>() / lengths.len() as f64).sqrt();
    let weights: Vec<f64> = lengths.iter().map(|l| l / rms).collect();
    let b = vec![0.0; a.nrows()];
    let best = |f: &dyn Fn() -> LstsqSolution| {
        let mut out = None;
        let mut t_best = f64::INFINITY;
        for _ in 0..3 {
            let t = Instant::now();
            out = Some(f());
            t_best = t_best.min(t.elapsed().as_secs_f64());
        }
        (t_best, out.expect("three runs"))
    };
    let (t_dense, dense) = best(&|| solve_dense(&a, &b, Some(&weights), Some(&gauge)).expect("dense solve"));
    let (t_auto, auto) = best(&|| solve_gauged(&a, &b, Some(&weights), Some(&gauge)).expect("sparse solve"));
    let se = |s: &LstsqSolution| -> Vec<f64> { s.variances(0).expect("redundant").iter().map(|v| v.sqrt()).collect() };
    let (se_d, se_a) = (se(&dense), se(&auto));
    let dx = (0..n).map(|u| (dense.x[(u, 0)] - auto.x[(u, 0)]).abs()).fold(0.0, f64::max);
    let dse = (0..n).map(|u| (se_d[u] - se_a[u]).abs()).fold(0.0, f64::max);
    println!(
        "YD solve, {n} unknowns × {} rows, {n_comp} components: dense {t_dense:.3} s, {} {t_auto:.3} s \
         (ratio {:.1}); max |Δγ| {dx:.2e}, max |Δse| {dse:.2e}; condition dense {:.4e}, estimate {:.4e}",
        a.nrows(),
        if matches!(auto.unscaled_covariance, UnscaledCovariance::Factored(_)) { "sparse" } else { "dense (declined)" },
        t_dense / t_auto,
        dense.condition_number.unwrap_or(f64::NAN),
        auto.condition_number.unwrap_or(f64::NAN),
    );
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let get = |flag: &str| args.iter().position(|a| a == flag).and_then(|i| args.get(i + 1)).cloned();
    let cells: usize = get("--cells").map_or(300, |v| v.parse().expect("--cells N"));
    let size: usize = get("--size").map_or(200, |v| v.parse().expect("--size N"));
    let tension = get("--tension").map_or(TensionMethod::YoungDupre, |v| {
        TensionMethod::from_name(&v).expect("--tension yd|pyd|lami|ilami|loglami|variational")
    });
    let pressure = match get("--pressure").as_deref() {
        None | Some("variational") => Some(PressureMethod::Variational),
        Some("laplace") => Some(PressureMethod::Laplace),
        Some("none") => None,
        Some(other) => panic!("--pressure variational|laplace|none, not {other}"),
    };
    let std_errors = get("--std-errors").map_or(StdErrorMethod::Model, |v| {
        StdErrorMethod::from_name(&v).expect("--std-errors model|jackknife|none")
    });
    let total = Instant::now();
    let t = Instant::now();
    let image = voronoi_ball(cells, size);
    let t_generate = t.elapsed().as_secs_f64();
    let peak_after_generate = peak_rss_gib();
    if let Some(path) = get("--write") {
        mechatlas::image::write_labels(Path::new(&path), &image, true).expect("--write PATH (.npy or .tif)");
        println!("wrote {path}: {cells} cells, {size}³ voxels ({t_generate:.2} s)");
        return;
    }
    let t = Instant::now();
    let meshed = mesh_3d(&image, &DwOptions::default()).expect("the Voronoi ball meshes");
    let t_mesh = t.elapsed().as_secs_f64();
    let peak_after_mesh = peak_rss_gib();
    drop(image);
    let topo = meshed.mesh.topology();
    println!(
        "cells {cells}, {size}³ = {:.1} M voxels, threads {}: mesh {} triangles, {} cells, {} interfaces, {} lines",
        (size as f64).powi(3) / 1e6,
        rayon::current_num_threads(),
        meshed.mesh.num_triangles(),
        topo.cells.len(),
        topo.interfaces.len(),
        topo.lines.len()
    );
    println!("generate {t_generate:.2} s (not part of infer)");
    for (stage, seconds) in meshed.timings.iter() {
        println!("  mesh_{stage} {seconds:.2} s");
    }
    println!("mesh {t_mesh:.2} s");
    // `infer`'s default on a label image: annulus angles at the default radii (voxels).
    let annulus = (!args.iter().any(|a| a == "--first-ring")).then(|| AnnulusSpec::default_for_voxel(1.0));
    let request = InferenceRequest { tensions: vec![tension], pressure, annulus, std_errors, ..InferenceRequest::default() };
    if args.iter().any(|a| a == "--compare-dense") {
        let (data, _) = junction_data(&MeshGeometry::new(&meshed.mesh), AngleEstimator::FirstRing);
        compare_dense(&data);
    }
    let t = Instant::now();
    let geometry = MeshGeometry::new(&meshed.mesh);
    let (report, stages) = infer(&geometry, &request).expect("inference");
    let t_infer = t.elapsed().as_secs_f64();
    for (stage, seconds) in stages.iter() {
        println!("  {stage} {seconds:.2} s");
    }
    println!("inference {t_infer:.2} s, {} warnings", report.warnings.len());
    // The high-water mark after each stage: the stage that raised it holds the peak.
    println!("peak RSS after generation {peak_after_generate:.2} GiB, after meshing {peak_after_mesh:.2} GiB, after inference {:.2} GiB", peak_rss_gib());
    let end_to_end = t_mesh + t_infer;
    let mvox = (size as f64).powi(3) / 1e6;
    println!(
        "end to end (mesh + inference) {end_to_end:.2} s = {:.3} s per M voxels = {:.2} s per thousand cells; \
         peak RSS {:.2} GiB; wall with generation {:.2} s",
        end_to_end / mvox,
        end_to_end / (cells as f64 / 1000.0),
        peak_rss_gib(),
        total.elapsed().as_secs_f64()
    );
}
