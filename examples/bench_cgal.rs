//! Benchmark of the CGAL Mesh_3 baseline: time, triangles, volume error and junction-curve
//! error against resolution and facet size, with and without junction protection.
//!
//! Shapes (generated in memory): `balls2`, two overlapping balls split by their bisector plane
//! (triple circle of radius √(r² − d²)), and `sectors3`, a ball cut into three 120° sectors
//! (triple line = the z diameter). Junction error: length over analytic length, and the mean
//! / max distance (voxels) of the junction vertices from the analytic curve.
//!
//! `cargo run --release --example bench_cgal [-- --quick] [--json] [--sizes 64,128]
//! [--facet-sizes 1,2] [--shapes balls2,sectors3]`; prints a Markdown table (or JSON lines).

#[cfg(not(feature = "cgal"))]
fn main() {
    eprintln!("bench_cgal needs the cargo feature `cgal` (on by default)");
    std::process::exit(1);
}

#[cfg(feature = "cgal")]
fn main() {
    bench::main();
}

#[cfg(feature = "cgal")]
mod bench {
    use mechatlas::image::LabelImage;
    use mechatlas::core::Label;
    use mechatlas::mesh::MultiMaterialMesh;
    use mechatlas::mesher::cgal::{cgal_version, mesh_labels, CgalParams};
    use std::collections::BTreeMap;
    use std::f64::consts::PI;

    fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
        ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
    }

    fn rasterise(n: usize, label: impl Fn([f64; 3]) -> Label) -> LabelImage {
        let mut data = Vec::with_capacity(n * n * n);
        for i in 0..n {
            for j in 0..n {
                for k in 0..n {
                    data.push(label([k as f64, j as f64, i as f64]));
                }
            }
        }
        LabelImage::new(data, [n; 3], [1.0; 3]).expect("a valid phantom")
    }

    /// The analytic shape: its image, the materials of its triple line, the line's length and
    /// the distance of a point from it.
    struct Shape {
        image: LabelImage,
        materials: Vec<Label>,
        length: f64,
        distance: Box<dyn Fn([f64; 3]) -> f64>,
    }

    fn centre(n: usize) -> [f64; 3] {
        let m = (n as f64 - 1.0) / 2.0;
        [m + 0.17, m + 0.23, m + 0.31]
    }

    fn balls2(n: usize) -> Shape {
        let c = centre(n);
        let (r, d) = (0.3 * n as f64, 0.15 * n as f64);
        let (a, b) = ([c[0] - d, c[1], c[2]], [c[0] + d, c[1], c[2]]);
        let image = rasterise(n, |p| {
            if dist(p, a) < r || dist(p, b) < r { if p[0] < c[0] { 1 } else { 2 } } else { 0 }
        });
        let rho = (r * r - d * d).sqrt();
        Shape {
            image,
            materials: vec![0, 1, 2],
            length: 2.0 * PI * rho,
            distance: Box::new(move |p| {
                let radial = ((p[1] - c[1]).powi(2) + (p[2] - c[2]).powi(2)).sqrt();
                ((p[0] - c[0]).powi(2) + (radial - rho).powi(2)).sqrt()
            }),
        }
    }

    fn sectors3(n: usize) -> Shape {
        let c = centre(n);
        let r = 0.35 * n as f64;
        let image = rasterise(n, |p| {
            if dist(p, c) >= r {
                return 0;
            }
            let angle = (p[1] - c[1]).atan2(p[0] - c[0]) + PI + 0.1;
            1 + ((angle / (2.0 * PI / 3.0)) as Label % 3)
        });
        Shape {
            image,
            materials: vec![1, 2, 3],
            length: 2.0 * r,
            distance: Box::new(move |p| ((p[0] - c[0]).powi(2) + (p[1] - c[1]).powi(2)).sqrt()),
        }
    }

    fn cell_volumes(mesh: &MultiMaterialMesh) -> BTreeMap<Label, f64> {
        let mut volumes = BTreeMap::new();
        let v = mesh.vertices();
        for (t, m) in mesh.triangles().iter().zip(mesh.materials()) {
            let [p0, p1, p2] = t.map(|i| v[i as usize]);
            let cross = [p1[1] * p2[2] - p1[2] * p2[1], p1[2] * p2[0] - p1[0] * p2[2], p1[0] * p2[1] - p1[1] * p2[0]];
            let signed = (p0[0] * cross[0] + p0[1] * cross[1] + p0[2] * cross[2]) / 6.0;
            *volumes.entry(m[0]).or_insert(0.0) += signed;
            *volumes.entry(m[1]).or_insert(0.0) -= signed;
        }
        volumes.remove(&0);
        volumes
    }

    /// CPU seconds consumed so far by the calling thread (Linux `schedstat`; the mesher is
    /// single-threaded), so that timings do not depend on the load of a shared machine.
    fn thread_cpu_seconds() -> f64 {
        std::fs::read_to_string("/proc/thread-self/schedstat")
            .ok()
            .and_then(|s| s.split_whitespace().next().and_then(|ns| ns.parse::<f64>().ok()))
            .map_or(f64::NAN, |ns| ns * 1e-9)
    }

    struct Row {
        shape: &'static str,
        n: usize,
        fs: f64,
        features: bool,
        cpu_seconds: f64,
        seconds: f64,
        triangles: usize,
        volume_error: f64,
        length_ratio: f64,
        mean_distance: f64,
        max_distance: f64,
        nonmanifold_warnings: usize,
    }

    fn measure(name: &'static str, shape: &Shape, n: usize, fs: f64, features: bool) -> Row {
        let params = CgalParams { facet_size: Some(fs), features, ..CgalParams::default() };
        let cpu0 = thread_cpu_seconds();
        let out = mesh_labels(&shape.image, &params).expect("meshing");
        let cpu_seconds = thread_cpu_seconds() - cpu0;
        let mesh = &out.mesh;
        let mut voxels: BTreeMap<Label, f64> = BTreeMap::new();
        for l in shape.image.labels().iter().filter(|&l| l != 0) {
            *voxels.entry(l).or_insert(0.0) += 1.0;
        }
        let volumes = cell_volumes(mesh);
        let volume_error = voxels
            .iter()
            .map(|(l, want)| volumes.get(l).map_or(1.0, |got| (got - want).abs() / want))
            .fold(0.0, f64::max);
        let topo = mesh.topology();
        let v = mesh.vertices();
        let mut length = 0.0;
        let mut junction_vertices = Vec::new();
        for line in topo.lines.iter().filter(|l| l.materials == shape.materials) {
            for &e in &line.edges {
                let [a, b] = topo.edges[e as usize];
                length += dist(v[a as usize], v[b as usize]);
                junction_vertices.extend([a, b]);
            }
        }
        junction_vertices.sort_unstable();
        junction_vertices.dedup();
        let distances: Vec<f64> = junction_vertices.iter().map(|&i| (shape.distance)(v[i as usize])).collect();
        let mean_distance = distances.iter().sum::<f64>() / distances.len().max(1) as f64;
        let max_distance = distances.iter().copied().fold(0.0, f64::max);
        Row {
            shape: name,
            n,
            fs,
            features: out.features_used,
            cpu_seconds,
            seconds: out.timings.total(),
            triangles: mesh.num_triangles(),
            volume_error,
            length_ratio: length / shape.length,
            mean_distance,
            max_distance,
            nonmanifold_warnings: out.warnings.iter().filter(|w| w.kind == "non_manifold_cell_edge").count(),
        }
    }

    /// `--name a,b,c` parsed as a list, or `default`.
    fn list_arg<T: std::str::FromStr>(args: &[String], name: &str, default: &[T]) -> Vec<T>
    where
        T: Clone,
    {
        match args.iter().position(|a| a == name).and_then(|i| args.get(i + 1)) {
            Some(v) => v
                .split(',')
                .map(|x| x.trim().parse().unwrap_or_else(|_| panic!("{name}: cannot parse {x:?}")))
                .collect(),
            None => default.to_vec(),
        }
    }

    pub fn main() {
        let args: Vec<String> = std::env::args().collect();
        let quick = args.iter().any(|a| a == "--quick");
        let json = args.iter().any(|a| a == "--json");
        let resolutions: Vec<usize> =
            list_arg(&args, "--sizes", if quick { &[64, 128] } else { &[64, 128, 192, 256] });
        let facet_sizes: Vec<f64> =
            list_arg(&args, "--facet-sizes", if quick { &[1.0, 2.0, 4.0] } else { &[1.0, 1.5, 2.0, 3.0, 4.0, 6.0] });
        let shape_names: Vec<String> = list_arg(&args, "--shapes", &["balls2".to_string(), "sectors3".to_string()]);
        if !json {
            println!(
                "CGAL {} (Mesh_3, Sequential, seeded image initialisation, no perturb/exude); \
                 CPU seconds of the calling thread and wall seconds of one call",
                cgal_version()
            );
            println!("fs = facet_size in voxels (facet_distance 0.5 voxel, facet_angle 30); 'junction' = the triple line");
            println!();
            println!(
                "| shape | N | fs | features | CPU s | wall s | triangles | max vol err % | junction len / analytic \
                 | mean dist (vox) | max dist (vox) | cells with non-manifold edges |"
            );
            println!("|---|---|---|---|---|---|---|---|---|---|---|---|");
        }
        let shapes: [(&'static str, fn(usize) -> Shape); 2] = [("balls2", balls2), ("sectors3", sectors3)];
        for (name, make) in shapes.into_iter().filter(|(n, _)| shape_names.iter().any(|s| s == n)) {
            // The full grid: every resolution with every facet size.
            for &n in &resolutions {
                let shape = make(n);
                for &fs in &facet_sizes {
                    for features in [true, false] {
                        let r = measure(name, &shape, n, fs, features);
                        if json {
                            println!(
                                "{}",
                                serde_json::json!({
                                    "mesher": "cgal", "cgal_version": cgal_version(), "shape": r.shape, "n": r.n,
                                    "facet_size_voxels": r.fs, "features": r.features, "cpu_s": r.cpu_seconds,
                                    "wall_s": r.seconds, "triangles": r.triangles,
                                    "max_volume_error": r.volume_error, "junction_length_ratio": r.length_ratio,
                                    "junction_mean_distance_voxels": r.mean_distance,
                                    "junction_max_distance_voxels": r.max_distance,
                                    "cells_with_nonmanifold_edges": r.nonmanifold_warnings,
                                })
                            );
                            continue;
                        }
                        println!(
                            "| {} | {}³ | {} | {} | {:.2} | {:.2} | {} | {:.2} | {:.3} | {:.2} | {:.2} | {} |",
                            r.shape,
                            r.n,
                            r.fs,
                            if r.features { "on" } else { "off" },
                            r.cpu_seconds,
                            r.seconds,
                            r.triangles,
                            100.0 * r.volume_error,
                            r.length_ratio,
                            r.mean_distance,
                            r.max_distance,
                            r.nonmanifold_warnings
                        );
                    }
                }
            }
        }
    }
}
