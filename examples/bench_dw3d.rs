//! Benchmark of the 3D Delaunay-watershed mesher: per-stage wall time, peak RSS and contact-angle
//! error on analytic phantoms (2-cell symmetric doublet, 3- and 4-cell sectors, 8-cell sectors).
//!
//! ```text
//! cargo run --release --example bench_dw3d -- [--sizes 64,128,192,256] [--scenes 2,3,4,8]
//!     [--min-distance 3] [--no-subvoxel] [--write-npy DIR]
//! cargo run --release --example bench_dw3d -- --input LABELS.npy [--json OUT.json] [--no-subvoxel]
//! ```
//! With `--write-npy DIR` each phantom is also written as `DIR/scene{cells}_{n}.npy` (for the
//! Python peer, see `comparisons/bench_dw_vs_dw3d.sh`). Peak RSS is the process high-water mark
//! (`VmHWM`), so run one size per process for a clean per-size figure (the script does).

use std::path::PathBuf;

use mechatlas::geometry::MeshGeometry;
use mechatlas::image::phantoms::{self, Phantom};
use mechatlas::image::{self, LabelImage};
use mechatlas::mesh::MultiMaterialMesh;
use mechatlas::mesher::dw::{DwOptions, mesh_3d};

fn peak_rss_mib() -> f64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| s.lines().find(|l| l.starts_with("VmHWM")).map(|l| l.to_string()))
        .and_then(|l| l.split_whitespace().nth(1).and_then(|v| v.parse::<f64>().ok()))
        .map_or(f64::NAN, |kb| kb / 1024.0)
}

fn scene(cells: usize, n: usize) -> Phantom {
    let shape = [n, n, n];
    let s = [1.0; 3];
    let r = 0.36 * n as f64;
    let tau = 2.0 * std::f64::consts::PI;
    match cells {
        2 => phantoms::symmetric_doublet(shape, s, 0.3 * n as f64, 0.3 * n as f64),
        3 => phantoms::three_sectors(shape, s, r, 0.3),
        4 => phantoms::four_sectors(shape, s, r, 0.3),
        8 => phantoms::sectors(shape, s, r, 0.3, &[tau / 8.0; 8]),
        _ => panic!("scenes: 2, 3, 4 or 8 cells"),
    }
    .expect("phantom")
}

/// Contact-angle errors (degrees) of every triple line with a known truth: (mean |error| over the
/// angles of all matched lines, max |error|), and the tension error from Lami's theorem.
pub fn angle_errors(mesh: &MultiMaterialMesh, truth: &phantoms::PhantomTruth) -> (f64, f64, usize) {
    let geometry = MeshGeometry::new(mesh);
    let lines = geometry.line_angles();
    let (mut sum, mut max, mut count) = (0.0f64, 0.0f64, 0usize);
    for j in &truth.junctions {
        for line in lines.iter().filter(|l| l.materials == j.labels && !l.mean.is_empty()) {
            for ((_, want), got) in j.angles.iter().zip(&line.mean) {
                let e = (got - want).abs().to_degrees();
                sum += e;
                max = max.max(e);
                count += 1;
            }
        }
    }
    (if count > 0 { sum / count as f64 } else { f64::NAN }, max, count)
}

fn run(label: &str, image: &LabelImage, truth: Option<&phantoms::PhantomTruth>, options: &DwOptions) -> String {
    let out = mesh_3d(image, options).expect("mesh_3d");
    let stages: Vec<String> = out.timings.0.iter().map(|(s, t)| format!("\"{s}\": {t:.4}")).collect();
    let (mean_err, max_err, n) = truth.map_or((f64::NAN, f64::NAN, 0), |t| angle_errors(&out.mesh, t));
    let valid = out.mesh.validate().is_valid();
    let json = format!(
        "{{\"scene\": \"{label}\", \"voxels\": {}, \"subvoxel\": {}, \"total_s\": {:.4}, \"stages\": {{{}}}, \"peak_rss_mib\": {:.1}, \"control_points\": {}, \"tets\": {}, \"vertices\": {}, \"triangles\": {}, \"valid\": {valid}, \"angle_err_mean_deg\": {mean_err:.3}, \"angle_err_max_deg\": {max_err:.3}, \"angles\": {n}, \"warnings\": {}}}",
        image.len(),
        options.subvoxel.is_some(),
        out.timings.total(),
        stages.join(", "),
        peak_rss_mib(),
        out.control_points,
        out.tetrahedra,
        out.mesh.num_vertices(),
        out.mesh.num_triangles(),
        out.warnings.len()
    );
    if std::env::var_os("DW3D_LINES").is_some() {
        print_lines(&out.mesh);
        eprintln!("{:?}", out.subvoxel);
    }
    println!("{json}");
    json
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let get = |name: &str| args.iter().position(|a| a == name).and_then(|i| args.get(i + 1)).cloned();
    let min_distance = get("--min-distance").map_or(3, |s| s.parse().expect("--min-distance"));
    let mut options = DwOptions { min_distance, ..DwOptions::default() };
    if args.iter().any(|a| a == "--no-subvoxel") {
        options.subvoxel = None;
    }
    if let Some(input) = get("--input") {
        let image = image::read_labels(&PathBuf::from(&input), None).expect("read labels");
        // Truth for phantoms written by this program: scene{cells}_{n}.npy.
        let stem = PathBuf::from(&input).file_stem().map(|s| s.to_string_lossy().to_string()).unwrap_or_default();
        let truth = stem
            .strip_prefix("scene")
            .and_then(|rest| rest.split_once('_'))
            .and_then(|(c, n)| Some((c.parse::<usize>().ok()?, n.parse::<usize>().ok()?)))
            .map(|(c, n)| scene(c, n).truth);
        if let Some(peer) = get("--peer-mesh") {
            // dw3d's mesh: columns (z, y, x) in voxel units, swapped to (x, y, z) and scaled; the
            // swap is a reflection, so the winding is reversed too (comparisons/peers/CONVENTIONS.md).
            let data = mechatlas::io::read_mesh(&PathBuf::from(&peer)).expect("read peer mesh");
            let [sz, sy, sx] = image.spacing;
            let (v, t, m) = data.mesh.into_parts();
            let v = v.into_iter().map(|p| [p[2] * sx, p[1] * sy, p[0] * sz]).collect();
            let t = t.into_iter().map(|t| [t[0], t[2], t[1]]).collect();
            let mesh = MultiMaterialMesh::new(v, t, m).expect("peer mesh");
            let (mean_err, max_err, n) = truth.as_ref().map_or((f64::NAN, f64::NAN, 0), |t| angle_errors(&mesh, t));
            let json = format!(
                "{{\"scene\": \"{stem}\", \"peer\": \"dw3d\", \"vertices\": {}, \"triangles\": {}, \"angle_err_mean_deg\": {mean_err:.3}, \"angle_err_max_deg\": {max_err:.3}, \"angles\": {n}}}",
                mesh.num_vertices(),
                mesh.num_triangles()
            );
            println!("{json}");
            if let Some(path) = get("--json") {
                std::fs::write(path, json + "\n").expect("write json");
            }
            return;
        }
        let json = run(&stem, &image, truth.as_ref(), &options);
        if let Some(path) = get("--json") {
            std::fs::write(path, json + "\n").expect("write json");
        }
        return;
    }
    let sizes: Vec<usize> = get("--sizes")
        .unwrap_or_else(|| "64,128".into())
        .split(',')
        .map(|s| s.parse().expect("--sizes"))
        .collect();
    let scenes: Vec<usize> =
        get("--scenes").unwrap_or_else(|| "2,3,4,8".into()).split(',').map(|s| s.parse().expect("--scenes")).collect();
    for &n in &sizes {
        for &c in &scenes {
            let p = scene(c, n);
            if let Some(dir) = get("--write-npy") {
                let path = PathBuf::from(dir).join(format!("scene{c}_{n}.npy"));
                image::write_labels(&path, &p.image, false).expect("write npy");
            }
            run(&format!("scene{c}_{n}"), &p.image, Some(&p.truth), &options);
        }
    }
}

/// Prints every junction line's mean angles (debugging aid for `--lines`).
#[allow(dead_code)]
fn print_lines(mesh: &MultiMaterialMesh) {
    let geometry = MeshGeometry::new(mesh);
    for l in geometry.line_angles() {
        let deg: Vec<String> = l.mean.iter().map(|a| format!("{:.1}", a.to_degrees())).collect();
        let lw: Vec<String> = l.length_weighted.iter().map(|a| format!("{:.1}", a.to_degrees())).collect();
        eprintln!("line {:?} edges {} mean {:?} lw {:?}", l.materials, l.edges_used, deg, lw);
    }
}
