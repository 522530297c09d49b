//! Synthetic microscopy: rasterisation against analytic volumes and winding numbers, the membrane
//! image against brute-force distances, the FFT blur against a direct spatial convolution, the
//! noise model against its moments, bad inputs.

use mechatlas::mesh::builders::{Cap, Doublet, icosphere};
use mechatlas::core::Label;
use mechatlas::mesh::MultiMaterialMesh;
use mechatlas::synth::rasterise::point_triangle_distance2;
use mechatlas::synth::*;
use std::f64::consts::PI;

fn count(labels: &[Label], label: Label) -> usize {
    labels.iter().filter(|&&l| l == label).count()
}

/// Generalised winding number of the closed, outward-oriented triangle set `tris` at `p`
/// (solid angles by Van Oosterom & Strackee): 1 inside, 0 outside.
fn winding(p: [f64; 3], x: &[[f64; 3]], tris: &[[u32; 3]]) -> f64 {
    let mut total = 0.0;
    for t in tris {
        let [a, b, c] = t.map(|v| {
            let q = x[v as usize];
            [q[0] - p[0], q[1] - p[1], q[2] - p[2]]
        });
        let la = (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
        let lb = (b[0] * b[0] + b[1] * b[1] + b[2] * b[2]).sqrt();
        let lc = (c[0] * c[0] + c[1] * c[1] + c[2] * c[2]).sqrt();
        let det = a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0])
            + a[2] * (b[0] * c[1] - b[1] * c[0]);
        let dot = |u: [f64; 3], v: [f64; 3]| u[0] * v[0] + u[1] * v[1] + u[2] * v[2];
        let den = la * lb * lc + dot(a, b) * lc + dot(a, c) * lb + dot(b, c) * la;
        total += 2.0 * det.atan2(den);
    }
    total / (4.0 * PI)
}

/// Outward-oriented triangles of every cell.
fn cell_surfaces(mesh: &MultiMaterialMesh) -> Vec<(Label, Vec<[u32; 3]>)> {
    mesh.topology()
        .cells
        .iter()
        .map(|cell| {
            let tris = cell
                .triangles
                .iter()
                .zip(&cell.reversed)
                .map(|(&t, &rev)| {
                    let tri = mesh.triangles()[t as usize];
                    if rev { [tri[0], tri[2], tri[1]] } else { tri }
                })
                .collect();
            (cell.label, tris)
        })
        .collect()
}

/// Every voxel of the rasterisation against the label whose winding number is 1 at its centre;
/// voxels within `skip` of ½ (centres on a surface) are left out. Returns the voxels compared.
fn assert_matches_winding(mesh: &MultiMaterialMesh, grid: &Grid) -> usize {
    let (image, report) = rasterise_labels_with_report(mesh, grid).unwrap();
    assert_eq!(report.inconsistent_rows, 0);
    let cells = cell_surfaces(mesh);
    let [nz, ny, nx] = grid.shape;
    let mut compared = 0;
    for i in 0..nz {
        for j in 0..ny {
            for k in 0..nx {
                let p = grid.centre(i, j, k);
                let mut expected = 0;
                // Centres on the surface itself (within rounding) belong to either side.
                let mut ambiguous = mesh
                    .triangles()
                    .iter()
                    .any(|t| point_triangle_distance2(p, &t.map(|v| mesh.vertices()[v as usize])) < 1e-18);
                for (label, tris) in &cells {
                    let w = winding(p, mesh.vertices(), tris);
                    if (w - 0.5).abs() < 0.25 {
                        ambiguous = true;
                    }
                    if w > 0.5 {
                        expected = *label;
                    }
                }
                if ambiguous {
                    continue;
                }
                compared += 1;
                let got = image.label(image.index(i, j, k));
                assert_eq!(got, expected, "voxel ({i}, {j}, {k}) at {p:?}");
            }
        }
    }
    compared
}

#[test]
fn icosphere_voxel_volume_within_one_percent() {
    let r = 20.0;
    let exact = 4.0 / 3.0 * PI * r * r * r;
    // Off the lattice and exactly on it (rows then run through vertices and edges of the mesh).
    for centre in [[0.37, -0.21, 0.13], [0.0, 0.0, 0.0]] {
        let mesh = icosphere(centre, r, 5, 1);
        let grid = Grid::fit(&mesh, &GridSpec { margin: 2.0, ..Default::default() }).unwrap();
        let (image, report) = rasterise_labels_with_report(&mesh, &grid).unwrap();
        assert_eq!(report.inconsistent_rows, 0);
        let volume = count(&image.labels().to_vec(), 1) as f64;
        assert!((volume / exact - 1.0).abs() < 0.01, "centre {centre:?}: voxel volume {volume}, exact {exact}");
        assert_eq!(count(&image.labels().to_vec(), 0) + count(&image.labels().to_vec(), 1), image.len());
    }
}

#[test]
fn icosphere_anisotropic_volume() {
    let r = 20.0;
    let exact = 4.0 / 3.0 * PI * r * r * r;
    let mesh = icosphere([0.0, 0.0, 0.0], r, 5, 7);
    let spacing = [2.0, 0.8, 0.5];
    let grid = Grid::fit(&mesh, &GridSpec { spacing, margin: 2.0, ..Default::default() }).unwrap();
    let image = rasterise_labels(&mesh, &grid).unwrap();
    let volume = count(&image.labels().to_vec(), 7) as f64 * spacing.iter().product::<f64>();
    assert!((volume / exact - 1.0).abs() < 0.01, "voxel volume {volume}, exact {exact}");
}

#[test]
fn every_voxel_agrees_with_winding_numbers() {
    // Coarse icosphere centred on the lattice: many rows hit its vertices and edges exactly.
    let mesh = icosphere([0.0, 0.0, 0.0], 6.0, 2, 3);
    for spacing in [[0.5, 0.5, 0.5], [0.7, 0.5, 0.3], [1.0, 0.25, 0.5]] {
        let grid = Grid::fit(&mesh, &GridSpec { spacing, margin: 1.0, ..Default::default() }).unwrap();
        let compared = assert_matches_winding(&mesh, &grid);
        assert!(compared as f64 > 0.9 * grid.voxels() as f64);
    }
    // A doublet: three interfaces and a junction circle; the junction plane x = 0 is on the
    // lattice.
    let doublet = Doublet {
        r: 6.0,
        outer_1: Cap { sagitta: -7.0 },
        outer_2: Cap { sagitta: 8.0 },
        interface: Cap { sagitta: 2.0 },
    };
    let mesh = doublet.mesh(24);
    for spacing in [[1.0, 1.0, 1.0], [0.9, 0.6, 0.8]] {
        let grid = Grid::fit(&mesh, &GridSpec { spacing, margin: 1.0, ..Default::default() }).unwrap();
        assert_matches_winding(&mesh, &grid);
    }
}

#[test]
fn doublet_labels_and_volumes() {
    let doublet = Doublet {
        r: 16.0,
        outer_1: Cap { sagitta: -22.0 },
        outer_2: Cap { sagitta: 26.0 },
        interface: Cap { sagitta: 5.0 },
    };
    let (v1, v2) = doublet.volumes();
    let mesh = doublet.mesh(96);
    let grid = Grid::fit(&mesh, &GridSpec { margin: 3.0, ..Default::default() }).unwrap();
    let image = rasterise_labels(&mesh, &grid).unwrap();
    for (label, exact) in [(1, v1), (2, v2)] {
        let volume = count(&image.labels().to_vec(), label) as f64;
        assert!((volume / exact - 1.0).abs() < 0.01, "cell {label}: voxel volume {volume}, exact {exact}");
    }
    // Places: the apex sides and the interface bulge.
    let at = |p: [f64; 3]| {
        let idx = |a: usize| ((p[a] - grid.origin[a]) / grid.spacing[2 - a]).round() as usize;
        image.label(image.index(idx(2), idx(1), idx(0)))
    };
    assert_eq!(at([-15.0, 0.0, 0.0]), 1);
    assert_eq!(at([3.0, 0.0, 0.0]), 1); // inside the interface cap, which bulges into cell 2
    assert_eq!(at([7.0, 0.0, 0.0]), 2);
    assert_eq!(at([20.0, 2.0, -3.0]), 2);
    assert_eq!(at([0.0, 17.5, 0.0]), 0); // just outside the junction circle
    assert_eq!(at([-21.0, 8.0, 8.0]), 0);
}

#[test]
fn membrane_image_matches_brute_force_distances() {
    let mesh = icosphere([0.1, 0.2, -0.3], 3.0, 1, 1);
    let grid = Grid::fit(&mesh, &GridSpec { spacing: [0.8, 0.6, 0.5], margin: 3.0, ..Default::default() }).unwrap();
    let spec = MembraneSpec { thickness: 1.1, intensity: 2.0 };
    let image = membrane_image(&mesh, &grid, &spec).unwrap();
    let tris: Vec<[[f64; 3]; 3]> = mesh.triangles().iter().map(|t| t.map(|v| mesh.vertices()[v as usize])).collect();
    let [nz, ny, nx] = grid.shape;
    let mut lit = 0;
    for i in 0..nz {
        for j in 0..ny {
            for k in 0..nx {
                let p = grid.centre(i, j, k);
                let d2 = tris.iter().map(|t| point_triangle_distance2(p, t)).fold(f64::INFINITY, f64::min);
                let d = d2.sqrt();
                let expected = if d < mechatlas::synth::rasterise::MEMBRANE_CUTOFF * spec.thickness {
                    spec.intensity * (-4.0 * 2f64.ln() * d * d / (spec.thickness * spec.thickness)).exp()
                } else {
                    0.0
                };
                let got = image.data[image.index(i, j, k)] as f64;
                assert!((got - expected).abs() < 1e-6, "voxel ({i}, {j}, {k}): {got} vs {expected}");
                if got > 0.5 * spec.intensity {
                    lit += 1;
                }
            }
        }
    }
    assert!(lit > 100);
}

/// Direct 3D convolution with the product of the truncated sampled Gaussians, zero boundary.
fn direct_blur(data: &[f32], shape: [usize; 3], spacing: [f64; 3], sigma: [f64; 3]) -> Vec<f64> {
    let kernels: Vec<Vec<f64>> = (0..3)
        .map(|a| {
            let s = sigma[a] / spacing[a];
            let r = ((4.0 * s).ceil() as i64).max(1);
            let k: Vec<f64> = (-r..=r).map(|m| (-(m * m) as f64 / (2.0 * s * s)).exp()).collect();
            let sum: f64 = k.iter().sum();
            k.iter().map(|v| v / sum).collect()
        })
        .collect();
    let radius: Vec<i64> = kernels.iter().map(|k| (k.len() / 2) as i64).collect();
    let [nz, ny, nx] = shape.map(|n| n as i64);
    let mut out = vec![0.0; data.len()];
    for i in 0..nz {
        for j in 0..ny {
            for k in 0..nx {
                let mut s = 0.0;
                for a in -radius[0]..=radius[0] {
                    let ii = i - a;
                    if ii < 0 || ii >= nz {
                        continue;
                    }
                    for b in -radius[1]..=radius[1] {
                        let jj = j - b;
                        if jj < 0 || jj >= ny {
                            continue;
                        }
                        let wzy = kernels[0][(a + radius[0]) as usize] * kernels[1][(b + radius[1]) as usize];
                        for c in -radius[2]..=radius[2] {
                            let kk = k - c;
                            if kk < 0 || kk >= nx {
                                continue;
                            }
                            s += wzy
                                * kernels[2][(c + radius[2]) as usize]
                                * data[((ii * ny + jj) * nx + kk) as usize] as f64;
                        }
                    }
                }
                out[((i * ny + j) * nx + k) as usize] = s;
            }
        }
    }
    out
}

#[test]
fn fft_blur_equals_direct_convolution() {
    let mut state = 2024u64;
    let mut rnd = || {
        state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (state >> 40) as f32 / (1u64 << 24) as f32
    };
    // The second case has an axis shorter than the kernel radius (padding against wrap).
    for (shape, spacing, sigma) in
        [([9usize, 14, 11], [1.5, 1.0, 0.8], [2.0, 1.3, 0.9]), ([3, 16, 5], [1.0, 1.0, 1.0], [2.5, 0.4, 1.7])]
    {
        let n = shape.iter().product();
        let mut data: Vec<f32> = (0..n).map(|_| rnd()).collect();
        // A bright point near a corner, to catch any circular wrap.
        data[1] = 50.0;
        let expected = direct_blur(&data, shape, spacing, sigma);
        let mut image = Image3::new(data, shape, spacing).unwrap();
        gaussian_blur(&mut image, sigma, DEFAULT_MEMORY_LIMIT).unwrap();
        let peak = expected.iter().cloned().fold(0.0, f64::max);
        let worst = image.data.iter().zip(&expected).map(|(&a, &b)| (a as f64 - b).abs()).fold(0.0, f64::max);
        assert!(worst <= 1e-6 * peak, "shape {shape:?}: max difference {worst}, peak {peak}");
    }
}

#[test]
fn noise_is_deterministic_and_has_the_right_moments() {
    let shape = [20, 50, 60];
    let n: usize = shape.iter().product();
    let image = Image3::new(vec![1.0f32; n], shape, [1.0; 3]).unwrap();
    let spec =
        OpticsSpec { photons: 40.0, background: 3.0, read_noise: 2.5, offset: 100.0, seed: 9, ..Default::default() };
    let noisy = |seed: u64| {
        let mut im = image.clone();
        add_noise(&mut im, &OpticsSpec { seed, ..spec.clone() }).unwrap();
        im
    };
    let a = noisy(9);
    assert_eq!(a, noisy(9));
    assert_ne!(a, noisy(10));
    // Every voxel: offset + Poisson(photons + background) + N(0, read²).
    let lambda = spec.photons + spec.background;
    let mean = a.data.iter().map(|&v| v as f64).sum::<f64>() / n as f64;
    let var = a.data.iter().map(|&v| (v as f64 - mean).powi(2)).sum::<f64>() / n as f64;
    let expected_var = lambda + spec.read_noise * spec.read_noise;
    assert!((mean - spec.offset - lambda).abs() < 6.0 * (expected_var / n as f64).sqrt(), "mean {mean}");
    assert!((var / expected_var - 1.0).abs() < 0.03, "variance {var}, expected {expected_var}");
    let stack = to_u16(&a);
    assert_eq!(stack.shape, shape);
    assert!(stack.data.iter().zip(&a.data).all(|(&s, &v)| (s as f32 - v).abs() <= 0.5));
}

#[test]
fn bad_inputs_are_refused() {
    let mesh = icosphere([0.0; 3], 5.0, 2, 1);
    let grid = Grid::fit(&mesh, &GridSpec::default()).unwrap();
    let mut image = membrane_image(&mesh, &grid, &MembraneSpec::default()).unwrap();
    let before = image.clone();
    for sigma in [[0.0, 1.0, 1.0], [2.0, -1.0, 1.0], [2.0, 1.0, f64::NAN], [f64::INFINITY, 1.0, 1.0]] {
        let err = apply_optics(&mut image, &OpticsSpec { psf_sigma: sigma, ..Default::default() }).unwrap_err();
        assert!(matches!(err, SynthError::InvalidPsfSigma { .. }), "{err}");
        assert!(err.to_string().contains("sigma"));
    }
    assert_eq!(image, before, "a refused call leaves the image unchanged");
    let err = apply_optics(&mut image, &OpticsSpec { photons: 0.0, ..Default::default() }).unwrap_err();
    assert!(matches!(err, SynthError::InvalidParameter { name: "photons", .. }));

    // A grid that would exceed memory is refused with the size it needs, before allocating.
    let err = Grid::fit(&mesh, &GridSpec { spacing: [1e-3; 3], ..Default::default() }).unwrap_err();
    match &err {
        SynthError::TooLarge { bytes, limit, .. } => assert!(*bytes > *limit as u128 && *bytes > 100_000_000_000_000),
        other => panic!("expected TooLarge, got {other}"),
    }
    assert!(err.to_string().contains("would need"));
    let err = Grid::fit(&mesh, &GridSpec { spacing: [1.0; 3], memory_limit: 1000, ..Default::default() }).unwrap_err();
    assert!(matches!(err, SynthError::TooLarge { .. }));
    assert!(matches!(
        Grid::fit(&mesh, &GridSpec { spacing: [0.0, 1.0, 1.0], ..Default::default() }),
        Err(SynthError::InvalidSpacing { .. })
    ));
    assert!(matches!(
        Grid::fit(&mesh, &GridSpec { margin: -1.0, ..Default::default() }),
        Err(SynthError::InvalidParameter { .. })
    ));

    // An open mesh: the sphere without one triangle.
    let (v, mut t, mut m) = icosphere([0.0; 3], 5.0, 2, 1).into_parts();
    t.pop();
    m.pop();
    let open = MultiMaterialMesh::new(v, t, m).unwrap();
    let grid = Grid::fit(&open, &GridSpec::default()).unwrap();
    let err = rasterise_labels(&open, &grid).unwrap_err();
    assert!(matches!(err, SynthError::InvalidMesh { .. }), "{err}");
    assert!(err.to_string().contains("not closed"), "{err}");

    // Segmentation parameters.
    let stack = to_u16(&before);
    assert!(segment(&stack, &SegmentSpec { smoothing: -1.0, ..Default::default() }).is_err());
    assert!(segment(&stack, &SegmentSpec { threshold: Threshold::FractionOfMax(1.5), ..Default::default() }).is_err());
    let outside = SegmentSpec { seeds: SeedRule::Points(vec![(1, [1e6, 0.0, 0.0])]), ..Default::default() };
    assert!(matches!(segment(&stack, &outside), Err(SynthError::SeedOutsideImage { .. })));
    let zero = SegmentSpec { seeds: SeedRule::Points(vec![(0, [1.0, 1.0, 1.0])]), ..Default::default() };
    assert!(matches!(segment(&stack, &zero), Err(SynthError::InvalidSeedLabel { .. })));
    let reserved = SegmentSpec { seeds: SeedRule::Points(vec![(u32::MAX - 1, [1.0, 1.0, 1.0])]), ..Default::default() };
    assert!(matches!(segment(&stack, &reserved), Err(SynthError::InvalidSeedLabel { .. })));
    let twice =
        SegmentSpec { seeds: SeedRule::Points(vec![(3, [1.0, 1.0, 1.0]), (3, [2.0, 2.0, 2.0])]), ..Default::default() };
    assert!(matches!(segment(&stack, &twice), Err(SynthError::InvalidSeedLabel { index: 1, .. })));
    let blank = Image3::new(vec![100u16; 1000], [10, 10, 10], [1.0; 3]).unwrap();
    assert!(matches!(segment(&blank, &SegmentSpec::default()), Err(SynthError::NoCells { .. })));
}
