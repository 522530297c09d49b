//! Phantoms: voxel counts against the analytic volumes, angle formulas against independent
//! constructions (law of cosines, direct measurement on a fine 2D raster).

use std::f64::consts::PI;

use mechatlas::image::phantoms::{self, Phantom};

fn voxel_volume_error(ph: &Phantom) -> Vec<(u32, f64)> {
    let counts = ph.image.label_counts();
    ph.truth
        .volumes
        .iter()
        .map(|&(l, v)| {
            let n = counts.iter().find(|c| c.0 == l).map_or(0, |c| c.1);
            (l, (n as f64 * ph.image.voxel_volume() - v) / v)
        })
        .collect()
}

fn assert_volumes(ph: &Phantom, tol: f64, what: &str) {
    for (l, err) in voxel_volume_error(ph) {
        assert!(err.abs() < tol, "{what}: label {l} volume error {err:.4}");
    }
    let labels: Vec<u32> = ph.image.label_counts().iter().map(|c| c.0).filter(|&l| l != 0).collect();
    let truth: Vec<u32> = ph.truth.volumes.iter().map(|v| v.0).collect();
    assert_eq!(labels, truth, "{what}: cells present");
}

#[test]
fn voxel_counts_approach_the_analytic_volumes() {
    let iso = [1.0; 3];
    let aniso = [2.0, 1.0, 1.0];
    let aniso4 = [4.0, 1.0, 1.0];
    assert_volumes(&phantoms::symmetric_doublet([64, 64, 64], iso, 18.0, 20.0).unwrap(), 0.01, "sym doublet");
    assert_volumes(&phantoms::symmetric_doublet([32, 64, 64], aniso, 18.0, 20.0).unwrap(), 0.015, "sym doublet z2");
    assert_volumes(&phantoms::asymmetric_doublet([64, 64, 80], iso, 20.0, 14.0).unwrap(), 0.015, "asym doublet");
    assert_volumes(&phantoms::asymmetric_doublet([16, 64, 80], aniso4, 20.0, 14.0).unwrap(), 0.03, "asym doublet z4");
    assert_volumes(&phantoms::three_sectors([64, 64, 64], iso, 25.0, 0.3).unwrap(), 0.01, "three sectors");
    assert_volumes(&phantoms::four_sectors([32, 64, 64], aniso, 25.0, 0.2).unwrap(), 0.015, "four sectors z2");
    assert_volumes(&phantoms::border_cell([48, 48, 48], iso, 16.0, 5.0).unwrap(), 0.015, "border cell");
    assert_volumes(&phantoms::symmetric_doublet([1, 128, 128], iso, 30.0, 36.0).unwrap(), 0.005, "2D doublet");
    assert_volumes(&phantoms::three_sectors([1, 128, 128], [1.0, 0.5, 1.0], 30.0, 0.1).unwrap(), 0.01, "2D sectors");
    assert_volumes(&phantoms::border_cell([1, 100, 100], iso, 30.0, -10.0).unwrap(), 0.01, "2D border");
    assert_volumes(
        &phantoms::disks_2d([1, 128, 128], iso, &[([35.3, 40.6], 25.0), ([90.2, 80.7], 30.0), ([30.45, 100.1], 15.0)])
            .unwrap(),
        0.01,
        "disks",
    );
}

#[test]
fn double_bubble_angles_are_120_degrees_and_volumes_add_up() {
    for (r1, r2) in [(20.0, 14.0), (10.0, 3.0), (5.0, 4.9)] {
        let spacing = [r2 / 3.0; 3];
        let ph = phantoms::asymmetric_doublet([24, 24, 24], spacing, r1, r2).unwrap();
        // The law of cosines for exterior normals meeting at 60° and Laplace's r3 make every
        // sector 120°, hence equal tensions.
        for (l, a) in &ph.truth.junctions[0].angles {
            assert!((a - 2.0 * PI / 3.0).abs() < 1e-12, "r1 {r1} r2 {r2} label {l}: {a}");
        }
        for t in &ph.truth.tensions {
            assert!((t.1 - 1.0).abs() < 1e-12);
        }
        // V1 + V2 = union of the two balls = sum of balls − lens (two caps cut by the radical plane).
        let d = (r1 * r1 + r2 * r2 - r1 * r2).sqrt();
        let x0 = (d * d + r1 * r1 - r2 * r2) / (2.0 * d);
        let cap = |r: f64, h: f64| PI * h * h * (3.0 * r - h) / 3.0;
        let union = 4.0 / 3.0 * PI * (r1.powi(3) + r2.powi(3)) - cap(r1, r1 - x0) - cap(r2, r2 - (d - x0));
        let total: f64 = ph.truth.volumes.iter().map(|v| v.1).sum();
        assert!((total - union).abs() < 1e-9 * union, "{total} vs {union}");
        // The interface bulges into the larger cell: cell 2 gains volume beyond its radical cap.
        assert!(ph.truth.volumes[1].1 > 4.0 / 3.0 * PI * r2.powi(3) - cap(r2, r2 - (d - x0)));
    }
}

/// Measures the sector angles around a junction point of a fine 2D raster: the fraction of
/// pixel centres of each label in an annulus around the point, times 2π. The arcs' curvature
/// biases this linearly in the annulus radius, so two annuli (radii ε and 2ε) are extrapolated
/// to zero radius: `2·m(ε) − m(2ε)`.
fn extrapolated_angles(ph: &Phantom, point: [f64; 2], eps: f64) -> Vec<(u32, f64)> {
    let a = measured_angles(ph, point, eps, 2.0 * eps);
    let b = measured_angles(ph, point, 2.0 * eps, 4.0 * eps);
    a.iter().zip(&b).map(|(x, y)| (x.0, 2.0 * x.1 - y.1)).collect()
}

fn measured_angles(ph: &Phantom, point: [f64; 2], r_in: f64, r_out: f64) -> Vec<(u32, f64)> {
    let img = &ph.image;
    let [_, ny, nx] = img.shape();
    let mut counts: Vec<(u32, usize)> = Vec::new();
    let mut total = 0;
    for j in 0..ny {
        for k in 0..nx {
            let p = img.position([0, j, k]);
            let r = ((p[0] - point[0]).powi(2) + (p[1] - point[1]).powi(2)).sqrt();
            if r >= r_in && r < r_out {
                let l = img.label(img.index(0, j, k));
                match counts.iter_mut().find(|c| c.0 == l) {
                    Some(c) => c.1 += 1,
                    None => counts.push((l, 1)),
                }
                total += 1;
            }
        }
    }
    counts.sort();
    counts.into_iter().map(|(l, n)| (l, 2.0 * PI * n as f64 / total as f64)).collect()
}

#[test]
fn angle_formulas_match_a_direct_measurement() {
    let deg = PI / 180.0;
    // General asymmetric doublet (unequal tensions), meridian section as a 2D image.
    let (r1, r2, d, r3) = (600.0, 400.0, 660.0, 1300.0);
    let ph = phantoms::asymmetric_doublet_general([1, 1601, 2401], [1.0; 3], r1, r2, d, r3).unwrap();
    let x0 = (d * d + r1 * r1 - r2 * r2) / (2.0 * d);
    let rho: f64 = (r1 * r1 - x0 * x0).sqrt();
    let c = phantoms::box_centre(ph.image.shape(), ph.image.spacing());
    let junction = [c[0] - d / 2.0 + x0, c[1] + rho];
    let measured = extrapolated_angles(&ph, junction, 10.0);
    let truth = &ph.truth.junctions[0].angles;
    assert_eq!(measured.len(), 3);
    for ((l, m), (lt, t)) in measured.iter().zip(truth) {
        assert_eq!(l, lt);
        assert!((m - t).abs() < 2.0 * deg, "label {l}: measured {:.2}°, formula {:.2}°", m / deg, t / deg);
    }
    assert!((truth.iter().map(|a| a.1).sum::<f64>() - 2.0 * PI).abs() < 1e-12);

    // Symmetric doublet (even nx, so that no pixel column lies on the bisector plane).
    let (r, d) = (600.0, 840.0);
    let ph = phantoms::symmetric_doublet([1, 1601, 2000], [1.0; 3], r, d).unwrap();
    let c = phantoms::box_centre(ph.image.shape(), ph.image.spacing());
    let rho = (r * r - d * d / 4.0).sqrt();
    let measured = extrapolated_angles(&ph, [c[0], c[1] + rho], 10.0);
    for ((l, m), (_, t)) in measured.iter().zip(&ph.truth.junctions[0].angles) {
        assert!((m - t).abs() < 2.0 * deg, "label {l}: measured {:.2}°, formula {:.2}°", m / deg, t / deg);
    }
    // γ12/γ01 = D/r from force balance on the symmetric junction.
    let t = &ph.truth.tensions;
    assert!((t[2].1 / t[0].1 - d / r).abs() < 1e-12);

    // Three unequal sectors of a disk: the central junction angles are the sector angles.
    let angles = [100.0 * deg, 110.0 * deg, 150.0 * deg];
    let ph = phantoms::sectors([1, 401, 401], [1.0; 3], 150.0, 0.4, &angles).unwrap();
    let c = phantoms::box_centre(ph.image.shape(), ph.image.spacing());
    let measured = measured_angles(&ph, [c[0], c[1]], 20.0, 40.0);
    for ((l, m), a) in measured.iter().zip(&angles) {
        assert!((m - a).abs() < 2.0 * deg, "sector {l}: {:.2}° vs {:.2}°", m / deg, a / deg);
    }
}

#[test]
fn invalid_geometry_is_an_error() {
    assert!(phantoms::symmetric_doublet([8, 8, 8], [1.0; 3], 2.0, 5.0).is_err());
    assert!(phantoms::asymmetric_doublet([8, 8, 8], [1.0; 3], 2.0, 3.0).is_err());
    assert!(phantoms::sectors([8, 8, 8], [1.0; 3], 3.0, 0.0, &[1.0, 1.0]).is_err());
    assert!(phantoms::border_cell([8, 8, 8], [1.0; 3], 2.0, 5.0).is_err());
    assert!(phantoms::disks_2d([1, 20, 20], [1.0; 3], &[([5.0, 5.0], 4.0), ([10.0, 5.0], 4.0)]).is_err());
}
