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
//! Angle errors are reported for both estimators (`angle_err_*`: first ring, `angle_err_ext_*`:
//! extrapolated). `DW3D_LINES=1` prints every line's mean angles; `DW3D_DIAG=1` (sector scenes)
//! prints per line the RMS distance of its vertices to the true junction and of the vertices
//! opposite its edges to their true interface (`DW3D_DIAG_V=1`: also the central lines' edges).
//! `DW3D_RSS=1` (with `--input`) prints the peak RSS after the truth is built and the labels read,
//! before meshing.

use std::path::PathBuf;

use mechatlas::geometry::MeshGeometry;
use mechatlas::geometry::angles::AngleEstimator;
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
pub fn angle_errors(
    mesh: &MultiMaterialMesh,
    truth: &phantoms::PhantomTruth,
    estimator: AngleEstimator,
) -> (f64, f64, usize) {
    let geometry = MeshGeometry::new(mesh);
    let lines = geometry.line_angles();
    let (mut sum, mut max, mut count) = (0.0f64, 0.0f64, 0usize);
    for j in &truth.junctions {
        for line in lines.iter().filter(|l| l.materials == j.labels && !l.means(estimator).is_empty()) {
            for ((_, want), got) in j.angles.iter().zip(line.means(estimator)) {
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
    let stages: Vec<String> = out.timings.iter().map(|(s, t)| format!("\"{s}\": {t:.4}")).collect();
    let (mean_err, max_err, n) =
        truth.map_or((f64::NAN, f64::NAN, 0), |t| angle_errors(&out.mesh, t, AngleEstimator::FirstRing));
    let (ext_mean, ext_max, _) =
        truth.map_or((f64::NAN, f64::NAN, 0), |t| angle_errors(&out.mesh, t, AngleEstimator::Extrapolated));
    let valid = out.mesh.validate().is_valid();
    let json = format!(
        "{{\"scene\": \"{label}\", \"voxels\": {}, \"subvoxel\": {}, \"total_s\": {:.4}, \"stages\": {{{}}}, \"peak_rss_mib\": {:.1}, \"control_points\": {}, \"tets\": {}, \"vertices\": {}, \"triangles\": {}, \"valid\": {valid}, \"angle_err_mean_deg\": {mean_err:.3}, \"angle_err_max_deg\": {max_err:.3}, \"angle_err_ext_mean_deg\": {ext_mean:.3}, \"angle_err_ext_max_deg\": {ext_max:.3}, \"angles\": {n}, \"warnings\": {}}}",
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
        // Truth for phantoms written by this program: scene{cells}_{n}.npy. Only its junctions
        // are used, and every scene's junction angles are scale-free (sector angles; the doublet's
        // radius-to-distance ratio), so the phantom is built at 32³: its own image would otherwise
        // count in the peak RSS of the meshing run.
        let stem = PathBuf::from(&input).file_stem().map(|s| s.to_string_lossy().to_string()).unwrap_or_default();
        let truth = stem
            .strip_prefix("scene")
            .and_then(|rest| rest.split_once('_'))
            .and_then(|(c, _)| c.parse::<usize>().ok())
            .map(|c| scene(c, 32).truth);
        let image = image::read_labels(&PathBuf::from(&input), None).expect("read labels");
        if std::env::var_os("DW3D_RSS").is_some() {
            eprintln!("peak RSS after the truth and reading: {:.1} MiB", peak_rss_mib());
        }
        if let Some(peer) = get("--peer-mesh") {
            // dw3d's mesh: columns (z, y, x) in voxel units, swapped to (x, y, z) and scaled; the
            // swap is a reflection, so the winding is reversed too (comparisons/peers/CONVENTIONS.md).
            let data = mechatlas::io::read_mesh(&PathBuf::from(&peer)).expect("read peer mesh");
            let [sz, sy, sx] = image.spacing();
            let (v, t, m) = data.mesh.into_parts();
            let v = v.into_iter().map(|p| [p[2] * sx, p[1] * sy, p[0] * sz]).collect();
            let t = t.into_iter().map(|t| [t[0], t[2], t[1]]).collect();
            let mesh = MultiMaterialMesh::new(v, t, m).expect("peer mesh");
            let (mean_err, max_err, n) = truth
                .as_ref()
                .map_or((f64::NAN, f64::NAN, 0), |t| angle_errors(&mesh, t, AngleEstimator::FirstRing));
            let (ext_mean, ext_max, _) = truth
                .as_ref()
                .map_or((f64::NAN, f64::NAN, 0), |t| angle_errors(&mesh, t, AngleEstimator::Extrapolated));
            let json = format!(
                "{{\"scene\": \"{stem}\", \"peer\": \"dw3d\", \"vertices\": {}, \"triangles\": {}, \"angle_err_mean_deg\": {mean_err:.3}, \"angle_err_max_deg\": {max_err:.3}, \"angle_err_ext_mean_deg\": {ext_mean:.3}, \"angle_err_ext_max_deg\": {ext_max:.3}, \"angles\": {n}}}",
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
            if std::env::var_os("DW3D_DIAG").is_some() && c >= 3 {
                let out = mesh_3d(&p.image, &options).expect("mesh_3d");
                let a = 2.0 * std::f64::consts::PI / c as f64;
                let bounds: Vec<f64> = (1..=c).map(|m| 0.3 + m as f64 * a).collect();
                diag_sectors(&out.mesh, &p.image, &bounds, 0.36 * n as f64);
            }
        }
    }
}

/// Prints every junction line's mean angles (debugging aid for `--lines`).
#[allow(dead_code)]
fn print_lines(mesh: &MultiMaterialMesh) {
    let geometry = MeshGeometry::new(mesh);
    for l in geometry.line_angles() {
        let deg: Vec<String> = l.mean.iter().map(|a| format!("{:.1}", a.to_degrees())).collect();
        let ext: Vec<String> = l.extrapolated.iter().map(|a| format!("{:.1}", a.to_degrees())).collect();
        eprintln!("line {:?} edges {} mean {:?} ext {:?}", l.materials, l.edges_used, deg, ext);
    }
}

/// Diagnostic for the sector phantoms (`DW3D_DIAG=1`): per junction line, the RMS distance of
/// its vertices to the true junction (sphere ∩ half-plane, or the axis) and of the vertices
/// opposite its edges to their interface's true surface, with the mean angles.
#[allow(dead_code)]
fn diag_sectors(mesh: &MultiMaterialMesh, image: &LabelImage, bounds: &[f64], radius: f64) {
    let c = phantoms::box_centre(image.shape(), image.spacing());
    let topo = mesh.topology();
    let v = mesh.vertices();
    let geometry = MeshGeometry::new(mesh);
    let la = geometry.line_angles();
    let n = bounds.len();
    // Interface {m+1, m+2 (mod n)} lies on the half-plane at polar angle bounds[m]; {0, a} on the sphere.
    let surf_dist = |p: [f64; 3], a: u32, b: u32| -> Option<f64> {
        let (lo, hi) = (a.min(b), a.max(b));
        if lo == 0 {
            let d = ((p[0] - c[0]).powi(2) + (p[1] - c[1]).powi(2) + (p[2] - c[2]).powi(2)).sqrt();
            return Some(d - radius);
        }
        let m = (0..n).find(|&m| {
            let (x, y) = ((m + 1) as u32, ((m + 1) % n + 1) as u32);
            (x.min(y), x.max(y)) == (lo, hi)
        })?;
        let phi = bounds[m];
        let (dx, dy) = (p[0] - c[0], p[1] - c[1]);
        Some(-phi.sin() * dx + phi.cos() * dy)
    };
    for (li, line) in topo.lines.iter().enumerate() {
        if line.materials.len() != 3 {
            continue;
        }
        let m = &line.materials;
        let mut verts: Vec<u32> = line.edges.iter().flat_map(|&e| topo.edges[e as usize]).collect();
        verts.sort_unstable();
        verts.dedup();
        let (mut s2, mut cnt) = (0.0, 0);
        for &i in &verts {
            let p = v[i as usize];
            let mut d2 = 0.0;
            for (x, y) in [(m[0], m[1]), (m[0], m[2]), (m[1], m[2])] {
                d2 += surf_dist(p, x, y).unwrap_or(0.0).powi(2);
            }
            s2 += d2;
            cnt += 1;
        }
        if std::env::var_os("DW3D_DIAG_V").is_some() && m[0] != 0 {
            for &e in &line.edges {
                let [a, b] = topo.edges[e as usize];
                let (p, q) = (v[a as usize], v[b as usize]);
                eprintln!("   e{e} v{a} ({:.2},{:.2},{:.2}) -> v{b} ({:.2},{:.2},{:.2})", p[0]-c[0], p[1]-c[1], p[2]-c[2], q[0]-c[0], q[1]-c[1], q[2]-c[2]);
            }
        }
        if std::env::var("DW3D_DIAG_V").is_ok_and(|s| s == "2") && m[0] == 0 {
            for &i in &verts {
                let p = v[i as usize];
                let ds: Vec<String> = [(m[0], m[1]), (m[0], m[2]), (m[1], m[2])]
                    .iter()
                    .map(|&(x, y)| format!("{:+.2}", surf_dist(p, x, y).unwrap_or(f64::NAN)))
                    .collect();
                eprintln!("   v{i} ({:.1},{:.1},{:.1}) d {}", p[0] - c[0], p[1] - c[1], p[2] - c[2], ds.join(" "));
            }
        }
        let (mut o2, mut ocnt) = (0.0, 0);
        for &e in &line.edges {
            let ed = topo.edges[e as usize];
            for &t in topo.edge_triangles(e) {
                let tri = mesh.triangles()[t as usize];
                let [a, b] = mesh.materials()[t as usize];
                let o = tri.iter().find(|&&x| x != ed[0] && x != ed[1]).copied().unwrap();
                if let Some(d) = surf_dist(v[o as usize], a, b) {
                    o2 += d * d;
                    ocnt += 1;
                }
            }
        }
        let deg = |xs: &[f64]| xs.iter().map(|a| format!("{:.0}", a.to_degrees())).collect::<Vec<_>>().join("/");
        eprintln!(
            "line {li} {:?} edges {} vert-rms {:.3} opp-rms {:.3} fr {} ext {}",
            m,
            line.edges.len(),
            (s2 / cnt.max(1) as f64).sqrt(),
            (o2 / ocnt.max(1) as f64).sqrt(),
            deg(&la[li].mean),
            deg(&la[li].extrapolated)
        );
    }
}
