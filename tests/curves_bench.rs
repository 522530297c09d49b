//! A grid of unit square cells: the geometry checked against the squares' exact values, and
//! timed on a large grid (`cargo test --release --test curves_bench -- --ignored --nocapture`).

use mechatlas::core::Label;

use mechatlas::curves::{MultiMaterialCurves, geometry};
use std::time::Instant;

/// `k × k` unit squares (labels 1..=k², exterior 0), each side split in `s` edges. Vertices are
/// shared between neighbouring cells.
fn grid(k: usize, s: usize) -> MultiMaterialCurves {
    let n = k * s + 1; // lattice points per axis
    let mut vertices = Vec::new();
    let mut id = vec![u32::MAX; n * n];
    for j in 0..n {
        for i in 0..n {
            if i % s == 0 || j % s == 0 {
                id[j * n + i] = vertices.len() as u32;
                vertices.push([i as f64 / s as f64, j as f64 / s as f64]);
            }
        }
    }
    let label = |ci: isize, cj: isize| -> Label {
        if ci < 0 || cj < 0 || ci >= k as isize || cj >= k as isize {
            0
        } else {
            (cj as usize * k + ci as usize + 1) as Label
        }
    };
    let (mut edges, mut materials) = (Vec::new(), Vec::new());
    for j in 0..n {
        for i in 0..n {
            // Horizontal edge (i, j) → (i+1, j): left (above) is cell row j/s, right (below) row j/s − 1.
            if j % s == 0 && i + 1 < n {
                let (ci, cj) = ((i / s) as isize, (j / s) as isize);
                edges.push([id[j * n + i], id[j * n + i + 1]]);
                materials.push([label(ci, cj), label(ci, cj - 1)]);
            }
            // Vertical edge (i, j) → (i, j+1): left is column i/s − 1, right column i/s.
            if i % s == 0 && j + 1 < n {
                let (ci, cj) = ((i / s) as isize, (j / s) as isize);
                edges.push([id[j * n + i], id[(j + 1) * n + i]]);
                materials.push([label(ci - 1, cj), label(ci, cj)]);
            }
        }
    }
    MultiMaterialCurves::new(vertices, edges, materials).expect("valid grid")
}

#[test]
fn grid_geometry_matches_unit_squares() {
    check_grid(40, 3, false);
}

#[test]
#[ignore = "timing; run with --ignored --nocapture"]
fn time_geometry_on_a_large_grid() {
    check_grid(300, 4, true);
}

fn check_grid(k: usize, s: usize, gram: bool) {
    let curves = grid(k, s);
    println!("{} vertices, {} edges, {} cells", curves.num_vertices(), curves.num_edges(), k * k);
    let t = Instant::now();
    let topo = curves.topology();
    println!(
        "topology: {:?} ({} interfaces, {} points, {} chains)",
        t.elapsed(),
        topo.interfaces.len(),
        topo.points.len(),
        topo.chains.len()
    );
    let t = Instant::now();
    let report = curves.validate();
    println!("validate: {:?}", t.elapsed());
    assert!(report.is_valid());
    let total = Instant::now();
    let t = Instant::now();
    let lengths = geometry::interface_lengths(&curves);
    println!("  interface lengths {:?}", t.elapsed());
    let t = Instant::now();
    let areas = geometry::cell_areas(&curves);
    println!("  cell areas {:?}", t.elapsed());
    let t = Instant::now();
    let lg = geometry::interface_length_gradients(&curves);
    println!("  length gradients {:?}", t.elapsed());
    let t = Instant::now();
    let ag = geometry::cell_area_gradients(&curves);
    println!("  area gradients {:?}", t.elapsed());
    let t = Instant::now();
    let angles = geometry::junction_angles(&curves);
    println!("  junction angles {:?}", t.elapsed());
    let t = Instant::now();
    let kappa = geometry::interface_curvatures(&curves);
    println!("  curvature {:?}", t.elapsed());
    println!("lengths + areas + gradients + angles + curvature: {:?}", total.elapsed());
    // Independent truth: unit squares, unit interior interfaces, right angles, straight sides.
    assert!(areas.iter().all(|a| (a - 1.0).abs() < 1e-12));
    let topo = curves.topology();
    for (i, l) in topo.interfaces.iter().zip(&lengths) {
        // Interior interfaces are one unit side; a boundary cell meets the exterior along one
        // side, a corner cell along two.
        let corner = [1, k as Label, (k * k - k + 1) as Label, (k * k) as Label].contains(&i.labels[1]);
        let expected = if i.labels[0] == 0 && corner { 2.0 } else { 1.0 };
        assert!((l - expected).abs() < 1e-12, "{:?}: {l}", i.labels);
    }
    assert!(
        angles.iter().all(|p| p
            .sectors
            .iter()
            .all(|s| s.material == 0 || (s.angle - std::f64::consts::FRAC_PI_2).abs() < 1e-12))
    );
    // Straight sides have zero curvature; a corner cell's exterior interface turns once by −π/2.
    for (i, c) in topo.interfaces.iter().zip(&kappa) {
        let corner = [1, k as Label, (k * k - k + 1) as Label, (k * k) as Label].contains(&i.labels[1]);
        if !(i.labels[0] == 0 && corner) {
            assert!(c.mean.is_none_or(|m| m.abs() < 1e-12), "{c:?}");
        }
    }
    assert_eq!((lg.len(), ag.len()), (lengths.len(), areas.len()));
    // Every interior grid corner is a quadruple point; each boundary corner a triple point.
    let quadruple = topo.points.iter().filter(|p| p.materials.len() == 4).count();
    assert_eq!(quadruple, (k - 1) * (k - 1));
    assert_eq!(topo.points.len(), (k - 1) * (k - 1) + 4 * (k - 1));
    if !gram {
        return;
    }
    let t = Instant::now();
    let _ = geometry::gram_blocks(&grid(30, 4));
    println!("gram blocks 30×30 grid (dense {}²): {:?}", 30 * 30 + 2 * 30 * 31, t.elapsed());
}
