//! The 2D Delaunay-watershed mesher on analytic phantoms at 128²: every cell present and closed,
//! cell areas within 2 % of pixel count × pixel area, deterministic across runs and thread counts.

use std::collections::BTreeMap;

use mechatlas::curves::MultiMaterialCurves;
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

fn check(name: &str, image: &LabelImage, tolerance: f64) {
    let mesh = mesh_2d(image, &DwOptions::default()).unwrap();
    let curves = &mesh.curves;
    assert_closed(curves);
    let areas = cell_areas(curves);
    let pixel = image.voxel_volume();
    let cells: Vec<(u32, usize)> = image.label_counts().into_iter().filter(|c| c.0 != 0).collect();
    assert_eq!(areas.keys().copied().collect::<Vec<_>>(), cells.iter().map(|c| c.0).collect::<Vec<_>>(), "{name}: cells present");
    for (label, count) in cells {
        let expected = count as f64 * pixel;
        let err = (areas[&label] - expected) / expected;
        eprintln!("{name}: cell {label} area {:.1} vs {expected:.1} ({:+.2} %)", areas[&label], 100.0 * err);
        assert!(err.abs() < tolerance, "{name}: cell {label} area {} vs {expected} ({:+.2} %)", areas[&label], 100.0 * err);
    }
    // Deterministic: a second run and runs on 1 and 2 threads give identical curves.
    assert_eq!(mesh_2d(image, &DwOptions::default()).unwrap().curves, *curves, "{name}: second run differs");
    for threads in [1, 2] {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        let again = pool.install(|| mesh_2d(image, &DwOptions::default()).unwrap());
        assert_eq!(again.curves, *curves, "{name}: {threads} thread(s) differ");
    }
}

fn phantom_cases() -> Vec<(&'static str, Phantom)> {
    let iso = [1.0; 3];
    vec![
        ("disks", phantoms::disks_2d([1, 128, 128], iso, &[([35.3, 40.6], 25.0), ([90.2, 80.7], 30.0), ([30.45, 100.1], 15.0)]).unwrap()),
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
