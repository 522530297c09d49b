//! CGAL Mesh_3 baseline on analytic label images generated here: cells present, meshes valid,
//! volumes against voxel count × voxel volume, junction lengths against the analytic curves,
//! determinism, border cells, anisotropic spacing, and bad-input errors.
#![cfg(feature = "cgal")]

use mechatlas::image::LabelImage;
use mechatlas::core::Label;
use mechatlas::mesh::MultiMaterialMesh;
use mechatlas::mesher::cgal::{feature_detection_available, mesh_labels, CgalError, CgalMeshOutput, CgalParams};
use std::collections::BTreeMap;
use std::f64::consts::PI;

// ---------- analytic label images ----------

/// An image of shape `(nz, ny, nx)` whose voxel (i, j, k) gets `label(x, y, z)` at its centre
/// `(x, y, z) = (k·sx, j·sy, i·sz)`.
fn rasterise(shape: [usize; 3], spacing: [f64; 3], label: impl Fn([f64; 3]) -> Label) -> LabelImage {
    let [nz, ny, nx] = shape;
    let [sz, sy, sx] = spacing;
    let mut data = Vec::with_capacity(nz * ny * nx);
    for i in 0..nz {
        for j in 0..ny {
            for k in 0..nx {
                data.push(label([k as f64 * sx, j as f64 * sy, i as f64 * sz]));
            }
        }
    }
    LabelImage::new(data, shape, spacing).unwrap()
}

fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

/// The physical centre of the image, nudged off the voxel grid so that no surface passes
/// exactly through voxel centres.
fn centre(shape: [usize; 3], spacing: [f64; 3]) -> [f64; 3] {
    [
        (shape[2] as f64 - 1.0) * spacing[2] / 2.0 + 0.17 * spacing[2],
        (shape[1] as f64 - 1.0) * spacing[1] / 2.0 + 0.23 * spacing[1],
        (shape[0] as f64 - 1.0) * spacing[0] / 2.0 + 0.31 * spacing[0],
    ]
}

/// Two balls of radius `r` centred at `c ∓ d·x̂`, their union split by the bisector plane
/// `x = c.x` into cells 1 and 2. Triple line (0, 1, 2): the circle of radius √(r² − d²).
struct TwoBalls {
    c: [f64; 3],
    r: f64,
    d: f64,
}
impl TwoBalls {
    fn label(&self, p: [f64; 3]) -> Label {
        let a = [self.c[0] - self.d, self.c[1], self.c[2]];
        let b = [self.c[0] + self.d, self.c[1], self.c[2]];
        if dist(p, a) < self.r || dist(p, b) < self.r {
            if p[0] < self.c[0] { 1 } else { 2 }
        } else {
            0
        }
    }
    fn junction_length(&self) -> f64 {
        2.0 * PI * (self.r * self.r - self.d * self.d).sqrt()
    }
}

fn two_balls(shape: [usize; 3], spacing: [f64; 3], physical_size: f64) -> (LabelImage, TwoBalls) {
    let balls = TwoBalls { c: centre(shape, spacing), r: 0.3 * physical_size, d: 0.15 * physical_size };
    (rasterise(shape, spacing, |p| balls.label(p)), balls)
}

/// A ball of radius `r` cut into three 120° sectors around the z axis (cells 1, 2, 3). Triple
/// line (1, 2, 3): the diameter along z, length 2r.
fn three_sectors(n: usize) -> (LabelImage, f64) {
    let spacing = [1.0; 3];
    let c = centre([n; 3], spacing);
    let r = 0.35 * n as f64;
    let image = rasterise([n; 3], spacing, |p| {
        if dist(p, c) >= r {
            return 0;
        }
        let angle = (p[1] - c[1]).atan2(p[0] - c[0]) + PI + 0.1; // in (0.1, 2π + 0.1]
        1 + ((angle / (2.0 * PI / 3.0)) as Label % 3)
    });
    (image, 2.0 * r)
}

/// 27 disjoint balls (radii 3.5–6 voxels) on a 3×3×3 grid: cells 1..=27.
fn many_small_balls(n: usize) -> LabelImage {
    let step = n as f64 / 3.0;
    let mut balls = Vec::new();
    for a in 0..3 {
        for b in 0..3 {
            for c in 0..3 {
                let idx = balls.len();
                let centre = [
                    (a as f64 + 0.5) * step + 0.13,
                    (b as f64 + 0.5) * step + 0.29,
                    (c as f64 + 0.5) * step + 0.41,
                ];
                balls.push((centre, 3.5 + 2.5 * (idx as f64 / 26.0)));
            }
        }
    }
    rasterise([n; 3], [1.0; 3], |p| {
        balls.iter().position(|(c, r)| dist(p, *c) < *r).map_or(0, |i| i as Label + 1)
    })
}

/// The whole image cut into 8 octants (cells 1..=8): every cell touches the image border and
/// there is no exterior voxel.
fn octants(n: usize) -> LabelImage {
    let c = centre([n; 3], [1.0; 3]);
    rasterise([n; 3], [1.0; 3], |p| {
        1 + (p[0] > c[0]) as Label + 2 * (p[1] > c[1]) as Label + 4 * (p[2] > c[2]) as Label
    })
}

// ---------- measurements on the output ----------

/// Enclosed volume of every cell by the divergence theorem: Σ ±(p0 · (p1 × p2)) / 6, with `+`
/// for the cell on the `a` side (the normal points from `a` out into `b`).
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

fn voxel_volumes(image: &LabelImage) -> BTreeMap<Label, f64> {
    let voxel = image.spacing().iter().product::<f64>();
    let mut volumes = BTreeMap::new();
    for &l in image.labels().to_vec().iter().filter(|&&l| l != 0) {
        *volumes.entry(l).or_insert(0.0) += voxel;
    }
    volumes
}

/// Total length of the junction lines whose materials are exactly `materials`.
fn junction_length(mesh: &MultiMaterialMesh, materials: &[Label]) -> f64 {
    let topo = mesh.topology();
    let v = mesh.vertices();
    topo.lines
        .iter()
        .filter(|l| l.materials == materials)
        .flat_map(|l| l.edges.iter())
        .map(|&e| {
            let [a, b] = topo.edges[e as usize];
            dist(v[a as usize], v[b as usize])
        })
        .sum()
}

fn run(image: &LabelImage, params: &CgalParams) -> CgalMeshOutput {
    let out = mesh_labels(image, params).expect("CGAL meshing");
    let report = out.mesh.validate();
    assert!(report.is_valid(), "invalid mesh: {:?}", report.errors().collect::<Vec<_>>());
    out
}

/// Every cell of the image has a mesh volume within `tol` (relative) of its voxel volume.
fn assert_volumes(image: &LabelImage, mesh: &MultiMaterialMesh, tol: f64) {
    let expected = voxel_volumes(image);
    let got = cell_volumes(mesh);
    assert_eq!(
        got.keys().collect::<Vec<_>>(),
        expected.keys().collect::<Vec<_>>(),
        "every cell of the image must be in the mesh"
    );
    for (label, want) in &expected {
        let err = (got[label] - want).abs() / want;
        assert!(err < tol, "cell {label}: volume {} vs voxels {want} (error {:.3} %)", got[label], 100.0 * err);
    }
}

// ---------- tests ----------

/// With CGAL ≥ 5.6 the triple lines are protected; with older CGAL the mesher must say so.
fn features_expected(out: &CgalMeshOutput) -> bool {
    if feature_detection_available() {
        assert!(out.features_used && out.feature_polylines > 0, "features were not used: {:?}", out.warnings);
        true
    } else {
        assert!(!out.features_used && out.warnings.iter().any(|w| w.kind == "features_unavailable" && w.message.contains("5.6")), "{:?}", out.warnings);
        false
    }
}

#[test]
fn two_balls_128_volumes_and_junction_circle_length() {
    let (image, balls) = two_balls([128; 3], [1.0; 3], 128.0);
    let out = run(&image, &CgalParams::default());
    assert_volumes(&image, &out.mesh, 0.01);
    if features_expected(&out) {
        let length = junction_length(&out.mesh, &[0, 1, 2]);
        let want = balls.junction_length();
        assert!((length / want - 1.0).abs() < 0.05, "junction length {length} vs analytic {want}");
    }
}

#[test]
fn three_sectors_128_volumes_and_axis_junction() {
    let (image, axis_length) = three_sectors(128);
    let out = run(&image, &CgalParams::default());
    assert_volumes(&image, &out.mesh, 0.01);
    if features_expected(&out) {
        let length = junction_length(&out.mesh, &[1, 2, 3]);
        assert!((length / axis_length - 1.0).abs() < 0.05, "axis junction {length} vs analytic {axis_length}");
    }
}

#[test]
fn many_small_disjoint_cells_are_all_meshed() {
    // Plain make_mesh_3 finds 1 of such cells; the seeded image initialisation finds all.
    let image = many_small_balls(64);
    let params = CgalParams { facet_size: Some(1.0), facet_distance: Some(0.25), ..CgalParams::default() };
    let out = run(&image, &params);
    let got = cell_volumes(&out.mesh);
    assert_eq!(got.len(), 27, "cells meshed: {:?}", got.keys().collect::<Vec<_>>());
    assert!(out.warnings.iter().all(|w| w.kind != "cells_missing"), "{:?}", out.warnings);
    // Small balls (a few hundred voxels) are coarse: only check the volume is the right one.
    for (label, want) in voxel_volumes(&image) {
        let err = (got[&label] - want).abs() / want;
        assert!(err < 0.1, "cell {label}: volume {} vs voxels {want}", got[&label]);
    }
}

#[test]
fn border_cells_are_not_shrunk() {
    // Without the one-voxel padding these cells lose half a voxel on each border face (≈ 4.8 %
    // of their volume at 64³).
    let image = octants(64);
    let out = run(&image, &CgalParams::default());
    assert_volumes(&image, &out.mesh, 0.01);
    // The mesh reaches the image boundary planes, half a voxel beyond the outer voxel centres.
    let (lo, hi) = out.mesh.vertices().iter().fold(([f64::MAX; 3], [f64::MIN; 3]), |(lo, hi), p| {
        ([0, 1, 2].map(|a| lo[a].min(p[a])), [0, 1, 2].map(|a| hi[a].max(p[a])))
    });
    for a in 0..3 {
        assert!((lo[a] + 0.5).abs() < 0.05 && (hi[a] - 63.5).abs() < 0.05, "axis {a}: {lo:?} {hi:?}");
    }
}

#[test]
fn anisotropic_spacing_volumes_and_positions() {
    // 128 × 128 × 64 voxels of 1 × 1 × 2: the same physical two balls as an isotropic 128³.
    let (image, balls) = two_balls([64, 128, 128], [2.0, 1.0, 1.0], 128.0);
    let out = run(&image, &CgalParams::default());
    assert_volumes(&image, &out.mesh, 0.01);
    // Physical convention: the union's extent along z is 2r around the centre.
    let zs = out.mesh.vertices().iter().map(|p| p[2]);
    let (zmin, zmax) = zs.fold((f64::MAX, f64::MIN), |(a, b), z| (a.min(z), b.max(z)));
    assert!((zmin - (balls.c[2] - balls.r)).abs() < 2.0 && (zmax - (balls.c[2] + balls.r)).abs() < 2.0);
}

#[test]
fn output_is_bit_identical_across_runs() {
    let (image, _) = two_balls([48; 3], [1.0; 3], 48.0);
    for features in [true, false] {
        let params = CgalParams { features, seed: 3, ..CgalParams::default() };
        let a = run(&image, &params);
        let b = run(&image, &params);
        assert!(a.mesh.num_triangles() > 500);
        assert_eq!(a.mesh, b.mesh, "features = {features}");
        if !features {
            // The seed reaches the initial rays: another seed, another (valid) mesh.
            let c = run(&image, &CgalParams { seed: 4, ..params });
            assert_ne!(a.mesh, c.mesh, "the seed has no effect");
        }
    }
}

#[test]
fn concurrent_calls_match_sequential_ones() {
    // CGAL's default generator is thread-local and the stdout redirection is reference-counted:
    // calls on several threads at once give exactly the sequential meshes.
    let images: Vec<LabelImage> = vec![two_balls([40; 3], [1.0; 3], 40.0).0, three_sectors(40).0, octants(24)];
    let params = CgalParams::default();
    let sequential: Vec<MultiMaterialMesh> = images.iter().map(|im| run(im, &params).mesh).collect();
    let parallel: Vec<MultiMaterialMesh> = std::thread::scope(|s| {
        let handles: Vec<_> = images.iter().map(|im| s.spawn(|| run(im, &params).mesh)).collect();
        handles.into_iter().map(|h| h.join().expect("meshing thread")).collect()
    });
    assert_eq!(sequential, parallel);
}

#[test]
fn bad_inputs_are_clear_errors() {
    let (good, _) = two_balls([12; 3], [1.0; 3], 12.0);
    let p = CgalParams::default();

    let flat = LabelImage::new(vec![0, 1, 1, 0], [1, 2, 2], [1.0; 3]).unwrap();
    assert!(matches!(mesh_labels(&flat, &p), Err(CgalError::NotThreeD(2))));

    // An empty grid, a single label, a short buffer or a bad spacing cannot reach the mesher:
    // `LabelImage::new` is the only way to build an image and refuses each.
    assert!(LabelImage::new(vec![], [0, 4, 4], [1.0; 3]).is_err());
    assert!(LabelImage::new(vec![0; 64], [4, 4, 4], [1.0; 3]).is_err());
    assert!(LabelImage::new(vec![0; 10], good.shape(), good.spacing()).is_err());
    assert!(LabelImage::new(good.labels().to_vec(), good.shape(), [1.0, 0.0, 1.0]).is_err());

    let mut raw = good.labels().to_vec();
    raw[0] = u32::MAX;
    let huge = LabelImage::new(raw, good.shape(), good.spacing()).unwrap();
    assert!(matches!(mesh_labels(&huge, &p), Err(CgalError::LabelTooLarge(u32::MAX))));

    for params in [
        CgalParams { facet_size: Some(-1.0), ..p.clone() },
        CgalParams { facet_distance: Some(f64::NAN), ..p.clone() },
        CgalParams { facet_angle: 45.0, ..p.clone() },
        CgalParams { relative_error_bound: 0.0, ..p.clone() },
    ] {
        let err = mesh_labels(&good, &params).unwrap_err();
        assert!(matches!(err, CgalError::BadParameter { .. }), "{err}");
        assert!(err.to_string().contains("accepted"));
    }
    // The good image itself meshes.
    assert!(mesh_labels(&good, &p).is_ok());
}
