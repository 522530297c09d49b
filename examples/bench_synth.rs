//! Benchmark of synthetic microscopy (issue 8): rasterise + membrane + blur + noise + segment a
//! 256³ volume holding eight cells (four doublets), reporting each stage. Run with
//! `cargo run --release --example bench_synth [n] [segments]` (n = edge of the cube, default 256;
//! segments around each junction circle, default 192: triangle edges of about 1.2 voxels).
//! The machine is shared: each stage is the best of `RUNS` runs (wall time, with the process CPU
//! time user + system of that run, and the load average before and after).

use mechatlas::mesh::MultiMaterialMesh;
use mechatlas::mesh::builders::{Cap, Doublet};
use mechatlas::synth::*;
use std::time::Instant;

const RUNS: usize = 3;

/// Best wall time, the CPU time (all threads) and the output of that run; `setup` (untimed) makes the input
/// of each run.
fn best_of<I, T>(mut setup: impl FnMut() -> I, mut f: impl FnMut(I) -> T) -> ((f64, f64), T) {
    let mut best = (f64::INFINITY, 0.0);
    let mut out = None;
    for _ in 0..RUNS {
        let input = setup();
        let t = Instant::now();
        let c = cpu_seconds();
        let r = f(input);
        let wall = t.elapsed().as_secs_f64();
        if wall < best.0 {
            best = (wall, cpu_seconds() - c);
            out = Some(r);
        }
    }
    (best, out.expect("at least one run"))
}

/// The 1-, 5- and 15-minute load averages.
fn load() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .map(|s| s.split_whitespace().take(3).collect::<Vec<_>>().join(" "))
        .unwrap_or_default()
}

/// Four doublets along x, arranged 2 × 2 in (y, z), scaled to fill a cube of edge `n`.
fn scene(n: f64, segments: usize) -> MultiMaterialMesh {
    let s = n / 256.0;
    let doublet = Doublet {
        r: 36.0 * s,
        outer_1: Cap { sagitta: -100.0 * s },
        outer_2: Cap { sagitta: 105.0 * s },
        interface: Cap { sagitta: 8.0 * s },
    };
    let (mut v, mut t, mut m) = (Vec::new(), Vec::new(), Vec::new());
    for (q, (dy, dz)) in [(-1.0, -1.0), (1.0, -1.0), (-1.0, 1.0), (1.0, 1.0)].into_iter().enumerate() {
        let (vq, tq, mq) = doublet.mesh(segments).into_parts();
        let base = v.len() as u32;
        v.extend(vq.iter().map(|p| [p[0] + (q as f64 - 1.5) * 3.0 * s, p[1] + dy * 60.0 * s, p[2] + dz * 60.0 * s]));
        t.extend(tq.iter().map(|tri| tri.map(|i| i + base)));
        m.extend(mq.iter().map(|pair| pair.map(|l| if l == 0 { 0 } else { l + 2 * q as u32 })));
    }
    MultiMaterialMesh::new(v, t, m).expect("scene is well formed")
}

fn main() {
    let n: usize = std::env::args().nth(1).and_then(|s| s.parse().ok()).unwrap_or(256);
    let segments: usize = std::env::args().nth(2).and_then(|s| s.parse().ok()).unwrap_or(192);
    let mesh = scene(n as f64, segments);
    // Exactly n³ voxels centred on the scene.
    let half = (n as f64 - 1.0) / 2.0;
    let grid = Grid { shape: [n; 3], spacing: [1.0; 3], origin: [-half; 3], memory_limit: DEFAULT_MEMORY_LIMIT };
    println!(
        "{} triangles, grid {:?} ({} voxels), {} threads",
        mesh.num_triangles(),
        grid.shape,
        grid.voxels(),
        rayon::current_num_threads()
    );
    let _ = mesh.topology();
    let load_before = load();

    let (t_labels, truth) = best_of(|| (), |()| rasterise_labels(&mesh, &grid).expect("rasterise"));
    let (t_membrane, membrane) =
        best_of(|| (), |()| membrane_image(&mesh, &grid, &MembraneSpec::default()).expect("membrane"));
    let optics = OpticsSpec::default();
    let (t_blur, blurred) = best_of(
        || membrane.clone(),
        |mut im| {
            gaussian_blur(&mut im, optics.psf_sigma, optics.memory_limit).expect("blur");
            im
        },
    );
    let (t_noise, noisy) = best_of(
        || blurred.clone(),
        |mut im| {
            add_noise(&mut im, &optics).expect("noise");
            im
        },
    );
    let (t_u16, stack) = best_of(|| (), |()| to_u16(&noisy));
    let (t_segment, (labels, steps)) = best_of(
        || (),
        |()| {
            let mut steps: Vec<(&'static str, f64, f64)> = Vec::new();
            let (mut wall, mut cpu) = (Instant::now(), cpu_seconds());
            let labels = segment_profiled(&stack, &SegmentSpec::default(), &mut |step| {
                let c = cpu_seconds();
                steps.push((step, wall.elapsed().as_secs_f64(), c - cpu));
                (wall, cpu) = (Instant::now(), c);
            })
            .expect("segment");
            (labels, steps)
        },
    );

    // Sanity: cells found and their overlap with the truth.
    let cells = truth.label_counts_simple();
    let mut worst = 1.0f64;
    for &(cell, size) in cells.iter().filter(|(l, _)| *l != 0) {
        let mut hits = std::collections::BTreeMap::<u32, usize>::new();
        for (a, b) in truth.labels().iter().zip(labels.labels().iter()) {
            if a == cell {
                *hits.entry(b).or_default() += 1;
            }
        }
        let (&best, &common) = hits.iter().max_by_key(|(_, c)| **c).expect("cell present");
        let predicted = labels.labels().iter().filter(|&l| l == best).count();
        worst = worst.min(2.0 * common as f64 / (size + predicted) as f64);
    }
    let stages = [
        ("rasterise labels", t_labels),
        ("membrane image", t_membrane),
        ("PSF blur (FFT)", t_blur),
        ("noise", t_noise),
        ("to_u16", t_u16),
        ("segment", t_segment),
    ];
    println!("{:20} {:>8} {:>8}", "stage", "wall s", "cpu s");
    for (name, (wall, cpu)) in stages {
        println!("{name:20} {wall:8.3} {cpu:8.3}");
        if name == "segment" {
            for (step, wall, cpu) in &steps {
                println!("  {step:18} {wall:8.3} {cpu:8.3}");
            }
        }
    }
    let wall: f64 = stages.iter().map(|s| s.1.0).sum();
    let cpu: f64 = stages.iter().map(|s| s.1.1).sum();
    println!("{:20} {wall:8.3} {cpu:8.3}   (target ≤ 3 s wall on 2 cores)", "total");
    println!("load average before {load_before}, after {}", load());
    println!("{} true cells, worst Dice {worst:.4}", cells.len() - 1);
}

trait Counts {
    fn label_counts_simple(&self) -> Vec<(u32, usize)>;
}

impl Counts for mechatlas::image::LabelImage {
    fn label_counts_simple(&self) -> Vec<(u32, usize)> {
        let mut map = std::collections::BTreeMap::<u32, usize>::new();
        for l in self.labels().iter() {
            *map.entry(l).or_default() += 1;
        }
        map.into_iter().collect()
    }
}

/// CPU time of this process (user + system, seconds) from `/proc/self/stat`, for the
/// stage table; 0 where unavailable.
fn cpu_seconds() -> f64 {
    let Ok(stat) = std::fs::read_to_string("/proc/self/stat") else { return 0.0 };
    // Fields after the parenthesised command name; utime and stime are the 12th and 13th.
    let Some(rest) = stat.rsplit(')').next() else { return 0.0 };
    let f: Vec<&str> = rest.split_whitespace().collect();
    let ticks = |i: usize| f.get(i).and_then(|v| v.parse::<f64>().ok()).unwrap_or(0.0);
    (ticks(11) + ticks(12)) / 100.0
}
