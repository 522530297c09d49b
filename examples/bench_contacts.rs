//! Benchmark of the Delaunay-watershed mesh's faithfulness on dense aggregates (issue 18, item 2):
//! Voronoi cells in a ball ([`phantoms::voronoi_ball`]), meshed with the default options and on
//! the voxel lattice (`--no-subvoxel`), each checked against the image by the mesh report: image
//! contacts (≥ 10 shared voxel faces) missed by the mesh, mesh interfaces the image lacks,
//! crossing triangle pairs, non-manifold edges; and the meshing wall time, best of `--repeat`.
//!
//! ```text
//! cargo run --release --example bench_contacts -- [--cells 50,300] [--sizes 128,200]
//!     [--seed 20] [--repeat 3] [--lattice] [--list] [--stages]
//! ```
//! `--cells` and `--sizes` are paired (the k-th scene has `cells[k]` cells in a `sizes[k]³`
//! image). `--list` prints every missed contact with its face count, `--stages` the mesher's
//! stage times (of the last run). One line per scene and mode,
//! `key=value` fields, so two builds run in the same script can be compared line by line.

use std::time::Instant;

use mechatlas::image::phantoms;
use mechatlas::mesher::dw::{DwOptions, mesh_3d};
use mechatlas::mesher::report::MeshReport;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let get = |name: &str| args.iter().position(|a| a == name).and_then(|i| args.get(i + 1)).cloned();
    let list = |name: &str, default: &str| -> Vec<usize> {
        get(name).unwrap_or_else(|| default.into()).split(',').map(|s| s.parse().expect(name)).collect()
    };
    let cells = list("--cells", "50,300");
    let sizes = list("--sizes", "128,200");
    assert_eq!(cells.len(), sizes.len(), "--cells and --sizes are paired");
    let seed: u64 = get("--seed").map_or(20, |s| s.parse().expect("--seed"));
    let repeat: usize = get("--repeat").map_or(3, |s| s.parse().expect("--repeat"));
    let with_lattice = args.iter().any(|a| a == "--lattice");
    let list_missed = args.iter().any(|a| a == "--list");
    for (&c, &n) in cells.iter().zip(&sizes) {
        let image = phantoms::voronoi_ball(c, n, seed).expect("Voronoi ball");
        let mut modes = vec![("default", DwOptions::default())];
        if with_lattice {
            modes.push(("lattice", DwOptions::lattice()));
        }
        for (mode, options) in modes {
            let mut best = f64::INFINITY;
            let mut out = None;
            for _ in 0..repeat.max(1) {
                let clock = Instant::now();
                let meshed = mesh_3d(&image, &options).expect("mesh_3d");
                best = best.min(clock.elapsed().as_secs_f64());
                out = Some(meshed);
            }
            let out = out.expect("at least one run");
            let report = MeshReport::of(&out.mesh, Some(&image));
            let contacts = report.contacts.as_ref().expect("contacts with an image");
            let largest_missed = contacts.missed.iter().map(|m| m.faces).max().unwrap_or(0);
            println!(
                "scene=voronoi{c}_{n} mode={mode} time_s={best:.3} triangles={} image_contacts={} mesh_interfaces={} missed={} largest_missed_faces={largest_missed} spurious={} self_intersections={} non_manifold_edges={}",
                out.mesh.num_triangles(),
                contacts.image_contacts,
                contacts.mesh_interfaces,
                contacts.missed.len(),
                contacts.spurious.len(),
                report.self_intersections,
                report.non_manifold_edges,
            );
            if args.iter().any(|a| a == "--stages") {
                let stages: Vec<String> = out.timings.iter().map(|(name, t)| format!("{name}={t:.3}")).collect();
                println!("  stages {}", stages.join(" "));
            }
            if list_missed {
                for m in &contacts.missed {
                    println!("  missed {} ({} faces)", m.pair, m.faces);
                }
                for s in &contacts.spurious {
                    println!("  spurious {s}");
                }
            }
        }
    }
}
