//! The 2D Delaunay-watershed mesher on analytic phantoms at 128²: every cell present and closed,
//! `validate()` passes, cell areas within 2 % (lattice vertices) / 1 % (sub-voxel vertices) of
//! pixel count × pixel area, deterministic across runs and thread counts (in-process rayon pools
//! of 1 and 2 threads).

use std::collections::BTreeMap;

use mechatlas::curves::MultiMaterialCurves;
use mechatlas::curves::geometry::junction_angles;
use mechatlas::image::LabelImage;
use mechatlas::image::phantoms::{self, Phantom};
use mechatlas::mesher::dw::{DwOptions, mesh_2d};

/// Signed area of each cell from the curves: cell a lies left of its edges (counter-clockwise),
/// cell b right, so area_a += ½ p0×p1 and area_b −= ½ p0×p1 (shoelace formula).
fn cell_areas(curves: &MultiMaterialCurves) -> BTreeMap<u32, f64> {
    let v = curves.vertices();
    let mut area = BTreeMap::new();
    for (e, m) in curves.edges().iter().zip(curves.materials()) {
        let (p, q) = (v[e[0] as usize], v[e[1] as usize]);
        let cross = 0.5 * (p[0] * q[1] - p[1] * q[0]);
        *area.entry(m[0]).or_insert(0.0) += cross;
        *area.entry(m[1]).or_insert(0.0) -= cross;
    }
    area.remove(&0);
    area
}

/// Every cell boundary is closed: at each vertex, as many of the cell's edges (oriented with the
/// cell on the left) arrive as leave.
fn assert_closed(curves: &MultiMaterialCurves) {
    let mut balance: BTreeMap<(u32, u32), i64> = BTreeMap::new();
    for (e, m) in curves.edges().iter().zip(curves.materials()) {
        for (cell, [from, to]) in [(m[0], [e[0], e[1]]), (m[1], [e[1], e[0]])] {
            if cell == 0 {
                continue;
            }
            *balance.entry((cell, from)).or_insert(0) += 1;
            *balance.entry((cell, to)).or_insert(0) -= 1;
        }
    }
    for ((cell, v), b) in balance {
        assert_eq!(b, 0, "cell {cell} is open at vertex {v}");
    }
}

/// Lattice vertices: areas within `tolerance`; sub-voxel vertices (the default): within half of
/// it (1 % for the 2 % of the brief, the target for the sub-voxel pass).
fn check(name: &str, image: &LabelImage, tolerance: f64) {
    check_with(name, image, tolerance, &DwOptions::lattice());
    check_with(&format!("{name} (sub-voxel)"), image, tolerance / 2.0, &DwOptions::default());
}

fn check_with(name: &str, image: &LabelImage, tolerance: f64, options: &DwOptions) {
    let mesh = mesh_2d(image, options).unwrap();
    let curves = &mesh.curves;
    assert_closed(curves);
    let report = curves.validate();
    assert!(report.is_valid(), "{name}: {:?}", report.errors().collect::<Vec<_>>());
    if let Some(sub) = &mesh.subvoxel {
        assert!(!sub.reverted, "{name}: sub-voxel pass reverted");
        eprintln!("{name}: {sub:?}");
    }
    let areas = cell_areas(curves);
    let pixel = image.voxel_volume();
    let cells: Vec<(u32, usize)> = image.label_counts().into_iter().filter(|c| c.0 != 0).collect();
    assert_eq!(
        areas.keys().copied().collect::<Vec<_>>(),
        cells.iter().map(|c| c.0).collect::<Vec<_>>(),
        "{name}: cells present"
    );
    for (label, count) in cells {
        let expected = count as f64 * pixel;
        let err = (areas[&label] - expected) / expected;
        eprintln!("{name}: cell {label} area {:.1} vs {expected:.1} ({:+.2} %)", areas[&label], 100.0 * err);
        assert!(
            err.abs() < tolerance,
            "{name}: cell {label} area {} vs {expected} ({:+.2} %)",
            areas[&label],
            100.0 * err
        );
    }
    // Deterministic: a second run and runs on 1 and 2 threads give identical curves.
    assert_eq!(mesh_2d(image, options).unwrap().curves, *curves, "{name}: second run differs");
    for threads in [1, 2] {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        let again = pool.install(|| mesh_2d(image, options).unwrap());
        assert_eq!(again.curves, *curves, "{name}: {threads} thread(s) differ");
    }
}

fn phantom_cases() -> Vec<(&'static str, Phantom)> {
    let iso = [1.0; 3];
    vec![
        (
            "disks",
            phantoms::disks_2d(
                [1, 128, 128],
                iso,
                &[([35.3, 40.6], 25.0), ([90.2, 80.7], 30.0), ([30.45, 100.1], 15.0)],
            )
            .unwrap(),
        ),
        ("symmetric doublet", phantoms::symmetric_doublet([1, 128, 128], iso, 35.0, 40.0).unwrap()),
        ("asymmetric doublet", phantoms::asymmetric_doublet([1, 128, 128], iso, 38.0, 26.0).unwrap()),
        ("three sectors", phantoms::three_sectors([1, 128, 128], iso, 50.0, 0.3).unwrap()),
        ("four sectors", phantoms::four_sectors([1, 128, 128], iso, 50.0, 0.2).unwrap()),
        ("border cell", phantoms::border_cell([1, 128, 128], iso, 45.0, 10.0).unwrap()),
        ("anisotropic sectors", phantoms::three_sectors([1, 128, 256], [1.0, 1.0, 0.5], 50.0, 0.3).unwrap()),
    ]
}

#[test]
fn phantoms_at_128_squared() {
    for (name, ph) in phantom_cases() {
        check(name, &ph.image, 0.02);
    }
}

#[test]
fn resolution_knob_and_anisotropy() {
    let ph = phantoms::disks_2d([1, 128, 128], [1.0; 3], &[([40.3, 40.6], 25.0), ([90.2, 85.7], 28.0)]).unwrap();
    let mut points = Vec::new();
    for d in [1, 2, 3, 5, 8] {
        let mesh = mesh_2d(&ph.image, &DwOptions { min_distance: d, ..DwOptions::default() }).unwrap();
        assert_closed(&mesh.curves);
        let areas = cell_areas(&mesh.curves);
        for (label, count) in ph.image.label_counts().into_iter().filter(|c| c.0 != 0) {
            let err = (areas[&label] - count as f64) / count as f64;
            assert!(err.abs() < 0.03, "d = {d}: cell {label} area error {err:+.4}");
        }
        points.push(mesh.curves.vertices().len());
    }
    // coarser knob, fewer curve vertices
    assert!(points.windows(2).all(|w| w[0] > w[1]), "{points:?}");
    // z spacing is irrelevant in 2D; y spacing 2× with half the rows describes the same disks
    let ph = phantoms::disks_2d([1, 64, 128], [7.0, 2.0, 1.0], &[([40.3, 40.6], 25.0), ([90.2, 85.7], 28.0)]).unwrap();
    check("anisotropic disks", &ph.image, 0.02);
}

fn image_2d(rows: &[&[u32]]) -> LabelImage {
    let ny = rows.len();
    let nx = rows[0].len();
    LabelImage::new(rows.concat(), [1, ny, nx], [1.0; 3]).unwrap()
}

#[test]
fn degenerate_inputs_keep_every_cell() {
    let big = u32::MAX;
    let mut cases: Vec<(&str, LabelImage)> = Vec::new();
    // a single-pixel cell inside a larger one
    let mut rows = vec![vec![0u32; 20]; 20];
    for j in 4..16 {
        for k in 4..16 {
            rows[j][k] = 1;
        }
    }
    rows[9][9] = 2;
    let refs: Vec<&[u32]> = rows.iter().map(|r| r.as_slice()).collect();
    cases.push(("single pixel", image_2d(&refs)));
    // two single-pixel cells side by side: their EDT maxima are neighbours, so their nearest
    // triangles coincide; both must still get a seed of their own
    let mut rows = vec![vec![0u32; 24]; 24];
    rows[11][11] = 3;
    rows[11][12] = 4;
    rows[12][11] = 5;
    let refs: Vec<&[u32]> = rows.iter().map(|r| r.as_slice()).collect();
    cases.push(("adjacent pixels", image_2d(&refs)));
    // two cells touching at one corner only, with labels up to 2³²−1
    let mut rows = vec![vec![0u32; 16]; 16];
    for j in 2..8 {
        for k in 2..8 {
            rows[j][k] = 7;
            rows[j + 6][k + 6] = big;
        }
    }
    let refs: Vec<&[u32]> = rows.iter().map(|r| r.as_slice()).collect();
    cases.push(("corner contact", image_2d(&refs)));
    // every pixel a control point (d = 1 on a checkerboard-ish image) and tiny images
    let rows: Vec<Vec<u32>> = (0..9).map(|j| (0..9).map(|k| ((j / 3 + k / 3) % 3) as u32).collect()).collect();
    let refs: Vec<&[u32]> = rows.iter().map(|r| r.as_slice()).collect();
    cases.push(("lattice", image_2d(&refs)));
    cases.push(("2×2", image_2d(&[&[0, 1], &[2, 3]])));
    // no exterior label at all: both cells are closed by the image box
    let rows: Vec<Vec<u32>> = (0..12).map(|j| (0..15).map(|k| if k + j < 13 { 1 } else { 2 }).collect()).collect();
    let refs: Vec<&[u32]> = rows.iter().map(|r| r.as_slice()).collect();
    cases.push(("no exterior", image_2d(&refs)));
    cases.push(("1 row of 2", image_2d(&[&[0], &[5]])));
    for (name, image) in cases {
        for d in [1, 3] {
            let result = mesh_2d(&image, &DwOptions { min_distance: d, ..DwOptions::default() });
            let cells: Vec<u32> = image.label_counts().into_iter().map(|c| c.0).filter(|&l| l != 0).collect();
            match result {
                Ok(mesh) => {
                    assert_closed(&mesh.curves);
                    let areas = cell_areas(&mesh.curves);
                    assert_eq!(areas.keys().copied().collect::<Vec<_>>(), cells, "{name}, d = {d}: cells present");
                    assert!(areas.values().all(|&a| a > 0.0), "{name}, d = {d}: {areas:?}");
                    let seeds: Vec<u32> = mesh.seeds.iter().map(|s| s.1).collect();
                    let mut unique = seeds.clone();
                    unique.sort();
                    unique.dedup();
                    assert_eq!(unique.len(), seeds.len(), "{name}: two labels share a seed");
                }
                Err(e) => {
                    // Only impossible inputs may fail, and they must say why: a collinear point
                    // set, or 4 labels on 4 points (2 triangles).
                    match name {
                        "1 row of 2" => assert!(e.to_string().contains("collinear"), "{e}"),
                        "2×2" => {
                            assert!(e.to_string().contains("4 labels (exterior included) but only 2 simplices"), "{e}")
                        }
                        _ => panic!("{name}, d = {d}: {e}"),
                    }
                }
            }
        }
    }
}

#[test]
fn three_dimensional_input_is_refused() {
    let ph = phantoms::symmetric_doublet([8, 8, 8], [1.0; 3], 3.0, 3.0).unwrap();
    let err = mesh_2d(&ph.image, &DwOptions::default()).unwrap_err();
    assert!(err.to_string().contains("2D"), "{err}");
}

/// Mean absolute contact-angle error (radians) over the junction points of the curves that
/// match the phantom's analytic junctions (same material set), with the angles the crate's
/// geometry measures (`curves::geometry::junction_angles`: the first edge of each branch, what
/// tension inference uses), and how many points matched each analytic junction.
fn angle_errors(ph: &Phantom, curves: &MultiMaterialCurves) -> (f64, Vec<usize>) {
    let topo = curves.topology();
    let measured = junction_angles(curves);
    let (mut sum, mut n) = (0.0, 0);
    let mut matched = Vec::new();
    for truth in &ph.truth.junctions {
        let mut hits = 0;
        for (point, angles) in topo.points.iter().zip(&measured) {
            if point.materials != truth.labels {
                continue;
            }
            hits += 1;
            for (label, a) in &truth.angles {
                sum += (angles.angle_of(*label).unwrap_or(0.0) - a).abs();
                n += 1;
            }
        }
        matched.push(hits);
    }
    (sum / n.max(1) as f64, matched)
}

/// Sub-voxel placement against lattice vertices, on the contact angles at 128² (d = 3). Stated
/// tolerance: the mean error of the sub-voxel curves is below 15° on every phantom and below
/// 0.7 × that of the lattice curves (measured: lattice 18–54°, sub-voxel 2–13°).
#[test]
fn subvoxel_contact_angles_beat_the_lattice() {
    let iso = [1.0; 3];
    let deg = 180.0 / std::f64::consts::PI;
    let cases = vec![
        ("symmetric doublet", phantoms::symmetric_doublet([1, 128, 128], iso, 35.0, 40.0).unwrap()),
        ("asymmetric doublet", phantoms::asymmetric_doublet([1, 128, 128], iso, 38.0, 26.0).unwrap()),
        ("three sectors", phantoms::three_sectors([1, 128, 128], iso, 50.0, 0.3).unwrap()),
        ("four sectors", phantoms::four_sectors([1, 128, 128], iso, 50.0, 0.2).unwrap()),
        (
            "unequal sectors",
            phantoms::sectors([1, 128, 128], iso, 50.0, 0.5, &[1.5, 2.2, 2.0 * std::f64::consts::PI - 3.7]).unwrap(),
        ),
        ("anisotropic doublet", phantoms::symmetric_doublet([1, 64, 128], [1.0, 2.0, 1.0], 35.0, 40.0).unwrap()),
    ];
    for (name, ph) in cases {
        let lattice = mesh_2d(&ph.image, &DwOptions::lattice()).unwrap();
        let sub = mesh_2d(&ph.image, &DwOptions::default()).unwrap();
        let (e_lat, m_lat) = angle_errors(&ph, &lattice.curves);
        let (e_sub, m_sub) = angle_errors(&ph, &sub.curves);
        eprintln!("{name}: mean |angle error| lattice {:.2}°, sub-voxel {:.2}°", e_lat * deg, e_sub * deg);
        let expected: Vec<usize> = ph.truth.junctions.iter().map(|j| j.count).collect();
        assert_eq!(m_lat, expected, "{name}: lattice junction points");
        assert_eq!(m_sub, expected, "{name}: sub-voxel junction points");
        assert!(e_sub * deg < 15.0, "{name}: sub-voxel angle error {:.2}°", e_sub * deg);
        assert!(e_sub < 0.7 * e_lat, "{name}: sub-voxel {:.2}° vs lattice {:.2}°", e_sub * deg, e_lat * deg);
    }
}

/// Per-stage timings of the 2D mesher (run with `--ignored --nocapture`; not part of the suite).
#[test]
#[ignore]
fn timing_2d() {
    for n in [512usize, 2048] {
        let s = n as f64 / 128.0;
        let ph = phantoms::sectors([1, n, n], [1.0; 3], 50.0 * s, 0.3, &[1.5, 2.2, 2.0 * std::f64::consts::PI - 3.7])
            .unwrap();
        let t = std::time::Instant::now();
        let mesh = mesh_2d(&ph.image, &DwOptions::default()).unwrap();
        eprintln!(
            "{n}²: {:.3} s total, {} control points, {} triangles, {} curve vertices; {:?}",
            t.elapsed().as_secs_f64(),
            mesh.control_points,
            mesh.triangles,
            mesh.curves.vertices().len(),
            mesh.timings.iter().map(|(k, v)| format!("{k} {v:.3}")).collect::<Vec<_>>()
        );
    }
}

/// Byte-identical output across processes run with `RAYON_NUM_THREADS=1` and `=2`: the test
/// re-runs itself as a child process that writes its curves (vertex coordinates as exact bit
/// patterns, edges, materials) to a file.
#[test]
fn deterministic_across_rayon_num_threads() {
    let ph =
        phantoms::sectors([1, 128, 128], [1.0, 0.7, 1.0], 50.0, 0.5, &[1.5, 2.2, 2.0 * std::f64::consts::PI - 3.7])
            .unwrap();
    if let Ok(path) = std::env::var("MECHATLAS_DW2D_DUMP") {
        let mesh = mesh_2d(&ph.image, &DwOptions::default()).unwrap();
        let c = &mesh.curves;
        let mut text = String::new();
        for v in c.vertices() {
            text += &format!("{:016x} {:016x}\n", v[0].to_bits(), v[1].to_bits());
        }
        for (e, m) in c.edges().iter().zip(c.materials()) {
            text += &format!("{} {} {} {}\n", e[0], e[1], m[0], m[1]);
        }
        std::fs::write(path, text).unwrap();
        return;
    }
    let exe = std::env::current_exe().unwrap();
    let dir = std::env::temp_dir().join(format!("mechatlas-dw2d-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut outputs = Vec::new();
    for threads in ["1", "2"] {
        let path = dir.join(format!("curves-{threads}.txt"));
        let status = std::process::Command::new(&exe)
            .args(["--exact", "deterministic_across_rayon_num_threads", "--test-threads", "1"])
            .env("MECHATLAS_DW2D_DUMP", &path)
            .env("RAYON_NUM_THREADS", threads)
            .stdout(std::process::Stdio::null())
            .status()
            .unwrap();
        assert!(status.success());
        outputs.push(std::fs::read(&path).unwrap());
    }
    assert!(!outputs[0].is_empty());
    assert_eq!(outputs[0], outputs[1], "RAYON_NUM_THREADS=1 and =2 give different curves");
}

/// Without an exterior label the cells tile the box: their areas add up to the box of pixel
/// centres `(nx−1)(ny−1)·sx·sy` with lattice vertices, and to the whole pixel extent
/// `nx·ny·sx·sy` with sub-voxel vertices (box vertices moved out onto the image boundary).
#[test]
fn cells_tile_the_box_without_exterior() {
    let (ny, nx) = (40, 50);
    let spacing = [1.0, 0.8, 1.3];
    let data: Vec<u32> = (0..ny * nx)
        .map(|v| {
            let (j, k) = (v / nx, v % nx);
            if 2 * k + 3 * j < 90 {
                4
            } else if k < 30 {
                9
            } else {
                11
            }
        })
        .collect();
    let image = LabelImage::new(data, [1, ny, nx], spacing).unwrap();
    for (options, expected) in [
        (DwOptions::lattice(), ((nx - 1) * (ny - 1)) as f64 * spacing[1] * spacing[2]),
        (DwOptions::default(), (nx * ny) as f64 * spacing[1] * spacing[2]),
    ] {
        let mesh = mesh_2d(&image, &options).unwrap();
        assert!(mesh.curves.validate().is_valid());
        let total: f64 = cell_areas(&mesh.curves).values().sum();
        assert!((total - expected).abs() < 1e-9 * expected, "{total} vs {expected}");
    }
}
