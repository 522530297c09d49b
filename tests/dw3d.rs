//! The 3D Delaunay-watershed mesher on analytic phantoms (truth from `image::phantoms`, derived
//! from the continuous shapes, not from the mesher): validity, every cell present, cell volumes
//! against voxel counts, contact angles against the analytic angles, determinism across thread
//! counts, degenerate inputs.

use mechatlas::geometry::{AngleEstimator, MeshGeometry};
use mechatlas::image::LabelImage;
use mechatlas::image::phantoms::{self, PhantomTruth};
use mechatlas::core::Label;
use mechatlas::mesh::MultiMaterialMesh;
use mechatlas::mesher::dw::{DwError, DwOptions, DwOutput, mesh, mesh_3d};

fn check_valid(m: &MultiMaterialMesh) {
    let report = m.validate();
    assert!(report.is_valid(), "invalid mesh: {:?}", report.errors().collect::<Vec<_>>());
}

/// Every label of the image (but 0) is a closed cell of the mesh.
fn check_cells(m: &MultiMaterialMesh, image: &LabelImage) {
    let want: Vec<Label> = image.label_counts().into_iter().map(|(l, _)| l).filter(|&l| l != 0).collect();
    let got: Vec<Label> = m.topology().cells.iter().map(|c| c.label).collect();
    assert_eq!(got, want, "cells of the mesh vs labels of the image");
}

/// Largest relative deviation of a cell volume from its voxel count × voxel volume.
fn worst_volume_error(m: &MultiMaterialMesh, image: &LabelImage) -> f64 {
    let g = MeshGeometry::new(m);
    let counts = image.label_counts();
    m.topology()
        .cells
        .iter()
        .zip(g.cell_volumes())
        .map(|(c, v)| {
            let n = counts.iter().find(|x| x.0 == c.label).map_or(0, |x| x.1) as f64;
            (v / (n * image.voxel_volume()) - 1.0).abs()
        })
        .fold(0.0, f64::max)
}

/// Mean over the matched triple lines' materials of |line mean angle − analytic angle|
/// (radians), and the number of lines matched.
fn worst_angle_error(m: &MultiMaterialMesh, truth: &PhantomTruth, only: &[Label]) -> (f64, usize) {
    let g = MeshGeometry::new(m);
    let mut sum = 0.0f64;
    let mut count = 0usize;
    let mut lines = 0;
    for j in truth.junctions.iter().filter(|j| j.labels == only) {
        for line in g.line_angles().iter().filter(|l| l.materials == j.labels && !l.mean.is_empty()) {
            lines += 1;
            eprintln!("  line {:?}: mean {:?} length-weighted {:?} truth {:?}", line.materials,
                line.mean.iter().map(|a| a.to_degrees()).collect::<Vec<_>>(),
                line.length_weighted.iter().map(|a| a.to_degrees()).collect::<Vec<_>>(),
                j.angles.iter().map(|a| a.1.to_degrees()).collect::<Vec<_>>());
            for ((_, want), got) in j.angles.iter().zip(&line.mean) {
                sum += (got - want).abs();
                count += 1;
            }
        }
    }
    (sum / count.max(1) as f64, lines)
}

fn cube(n: usize) -> [usize; 3] {
    [n, n, n]
}

#[test]
fn symmetric_doublet_angles() {
    let p = phantoms::symmetric_doublet(cube(64), [1.0; 3], 19.0, 19.0).unwrap();
    let sub = mesh_3d(&p.image, &DwOptions::default()).unwrap();
    let lat = mesh_3d(&p.image, &DwOptions::lattice()).unwrap();
    for m in [&sub.mesh, &lat.mesh] {
        check_valid(m);
        check_cells(m, &p.image);
    }
    let (e_sub, n) = worst_angle_error(&sub.mesh, &p.truth, &[0, 1, 2]);
    let (e_lat, _) = worst_angle_error(&lat.mesh, &p.truth, &[0, 1, 2]);
    eprintln!("symmetric doublet 64³: mean angle error sub-voxel {:.2}°, lattice {:.2}°", e_sub.to_degrees(), e_lat.to_degrees());
    assert_eq!(n, 1, "one triple line");
    // Tolerance 4° mean absolute error per angle at 64³ (measured 2.3°): dw3d 0.7.0 measured
    // 12.3° on the same kind of doublet at 64³ (comparisons/bench_dw_vs_dw3d.sh).
    assert!(e_sub.to_degrees() < 4.0, "sub-voxel angle error {:.2}°", e_sub.to_degrees());
    assert!(e_sub < e_lat);
    assert!(worst_volume_error(&sub.mesh, &p.image) < 0.02);
}

#[test]
fn asymmetric_doublet_angles() {
    let p = phantoms::asymmetric_doublet(cube(64), [1.0; 3], 20.0, 14.0).unwrap();
    let sub = mesh_3d(&p.image, &DwOptions::default()).unwrap();
    check_valid(&sub.mesh);
    check_cells(&sub.mesh, &p.image);
    let lat = mesh_3d(&p.image, &DwOptions::lattice()).unwrap();
    let (e_sub, n) = worst_angle_error(&sub.mesh, &p.truth, &[0, 1, 2]);
    let (e_lat, _) = worst_angle_error(&lat.mesh, &p.truth, &[0, 1, 2]);
    eprintln!("asymmetric doublet 64³: mean angle error sub-voxel {:.2}°, lattice {:.2}°", e_sub.to_degrees(), e_lat.to_degrees());
    assert_eq!(n, 1);
    // Tolerance 4° (see the symmetric case; measured 0.65°, the lattice 11.7°).
    assert!(e_sub.to_degrees() < 4.0, "sub-voxel angle error {:.2}°", e_sub.to_degrees());
    assert!(e_sub < e_lat);
}

#[test]
fn volumes_at_128() {
    let p = phantoms::symmetric_doublet(cube(128), [1.0; 3], 38.0, 38.0).unwrap();
    let sub = mesh_3d(&p.image, &DwOptions::default()).unwrap();
    check_valid(&sub.mesh);
    check_cells(&sub.mesh, &p.image);
    let e = worst_volume_error(&sub.mesh, &p.image);
    let (a, _) = worst_angle_error(&sub.mesh, &p.truth, &[0, 1, 2]);
    eprintln!("symmetric doublet 128³: worst volume error {:.3} %, mean angle error {:.2}°", 100.0 * e, a.to_degrees());
    // Issue 4: within 2 % of voxel count × voxel volume at 128³; the sub-voxel pass must keep it
    // within 1 %.
    assert!(e < 0.01, "volume error {e}");
    // Tolerance 2° (measured 1.1°, ≈ 1.1 % on the tensions via Lami, γ ∝ sin θ, at θ = 120°);
    // dw3d 0.7.0: 10.0° mean on the same kind of doublet at 128³.
    assert!(a.to_degrees() < 2.0, "mean angle error {:.2}°", a.to_degrees());
}

#[test]
fn three_and_four_cells() {
    for p in [
        phantoms::three_sectors(cube(64), [1.0; 3], 23.0, 0.3).unwrap(),
        phantoms::four_sectors(cube(64), [1.0; 3], 23.0, 0.3).unwrap(),
    ] {
        for options in [DwOptions::default(), DwOptions::lattice()] {
            let out = mesh_3d(&p.image, &options).unwrap();
            check_valid(&out.mesh);
            check_cells(&out.mesh, &p.image);
            let e = worst_volume_error(&out.mesh, &p.image);
            assert!(e < 0.03, "volume error {e}");
        }
    }
}

fn bytes(m: &MultiMaterialMesh) -> (Vec<u64>, Vec<[u32; 3]>, Vec<[u32; 2]>) {
    (
        m.vertices().iter().flat_map(|p| p.map(f64::to_bits)).collect(),
        m.triangles().to_vec(),
        m.materials().to_vec(),
    )
}

#[test]
fn deterministic_across_runs_and_thread_counts() {
    // Three sectors (staircase merges) and four (rung merges of the split 4-fold line).
    for p in [
        phantoms::three_sectors(cube(48), [1.0; 3], 17.0, 0.3).unwrap(),
        phantoms::four_sectors(cube(48), [1.0; 3], 17.0, 0.3).unwrap(),
    ] {
        let run = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            pool.install(|| mesh_3d(&p.image, &DwOptions::default()).unwrap())
        };
        let a = run(1);
        let b = run(2);
        let c = run(2);
        assert_eq!(bytes(&a.mesh), bytes(&b.mesh));
        assert_eq!(bytes(&b.mesh), bytes(&c.mesh));
    }
}

#[test]
fn cell_touching_the_border_is_closed() {
    let p = phantoms::border_cell(cube(48), [1.0; 3], 16.0, 4.0).unwrap();
    for options in [DwOptions::default(), DwOptions::lattice()] {
        let out = mesh_3d(&p.image, &options).unwrap();
        check_valid(&out.mesh);
        check_cells(&out.mesh, &p.image);
        if options.subvoxel.is_some() {
            // The closing face moves out onto the image box, so the whole border voxels count.
            let e = worst_volume_error(&out.mesh, &p.image);
            assert!(e < 0.02, "border cell volume error {e}");
        }
    }
}

#[test]
fn anisotropic_spacing() {
    // z voxels twice as thick: the same physical doublet on half as many slices.
    let p = phantoms::symmetric_doublet([32, 64, 64], [2.0, 1.0, 1.0], 19.0, 19.0).unwrap();
    let out = mesh_3d(&p.image, &DwOptions::default()).unwrap();
    check_valid(&out.mesh);
    check_cells(&out.mesh, &p.image);
    let e = worst_volume_error(&out.mesh, &p.image);
    assert!(e < 0.03, "volume error {e}");
    // Physical coordinates: z spans the physical box.
    let zmax = out.mesh.vertices().iter().map(|v| v[2]).fold(0.0, f64::max);
    assert!(zmax > 31.0 * 2.0 / 2.0, "z in physical units");
}

#[test]
fn degenerate_inputs() {
    let n = 16;
    let make = |cells: &[([usize; 3], Label)], fill: Option<Label>| {
        let mut data = vec![0; n * n * n];
        if let Some(l) = fill {
            for i in 4..12 {
                for j in 4..12 {
                    for k in 4..12 {
                        data[(i * n + j) * n + k] = l;
                    }
                }
            }
        }
        for &([i, j, k], l) in cells {
            data[(i * n + j) * n + k] = l;
        }
        LabelImage::new(data, [n, n, n], [1.0; 3]).unwrap()
    };
    let cases = [
        // A single-voxel cell in the exterior.
        make(&[([8, 8, 8], 1)], None),
        // A single-voxel cell inside a cube cell.
        make(&[([8, 8, 8], 2)], Some(1)),
        // Two cells touching at one voxel corner.
        make(&[([7, 7, 7], 1), ([8, 8, 8], 2)], None),
        // Labels up to 2³² − 2 (2³² − 1 is reserved for the outside of the image, crop faces).
        make(&[([8, 8, 8], u32::MAX - 1)], Some(u32::MAX - 2)),
    ];
    // The reserved label is refused by name.
    let reserved = make(&[([8, 8, 8], u32::MAX)], Some(1));
    let err = mechatlas::mesher::mesh_image(&reserved, &mechatlas::mesher::Mesher::Dw(DwOptions::default()));
    assert!(err.is_err_and(|e| e.to_string().contains("reserved")));
    for image in &cases {
        for options in [DwOptions::default(), DwOptions::lattice(), DwOptions { min_distance: 1, ..DwOptions::default() }]
        {
            let out = mesh_3d(image, &options).unwrap();
            check_valid(&out.mesh);
            check_cells(&out.mesh, image);
        }
    }
}

#[test]
fn dispatch_and_errors() {
    let p2 = phantoms::disks_2d([1, 32, 32], [1.0; 3], &[([15.5, 15.5], 8.0)]).unwrap();
    assert!(matches!(mesh(&p2.image, &DwOptions::default()), Ok(DwOutput::TwoD(_))));
    assert!(matches!(mesh_3d(&p2.image, &DwOptions::default()), Err(DwError::NotThreeDimensional { .. })));
    let p3 = phantoms::border_cell(cube(16), [1.0; 3], 6.0, 2.0).unwrap();
    assert!(matches!(mesh(&p3.image, &DwOptions::default()), Ok(DwOutput::ThreeD(_))));
}

/// Mean |line mean angle − analytic angle| (degrees) over every junction line of the phantom's
/// truth (all lines with those materials), for one estimator, and the number of angles.
fn mean_angle_error_deg(m: &MultiMaterialMesh, truth: &PhantomTruth, estimator: AngleEstimator) -> (f64, usize) {
    let g = MeshGeometry::new(m);
    let (mut sum, mut count) = (0.0f64, 0usize);
    for j in &truth.junctions {
        for line in g.line_angles().iter().filter(|l| l.materials == j.labels && !l.means(estimator).is_empty()) {
            for ((_, want), got) in j.angles.iter().zip(line.means(estimator)) {
                sum += (got - want).abs().to_degrees();
                count += 1;
            }
        }
    }
    (sum / count.max(1) as f64, count)
}

#[test]
fn multicell_contact_angles() {
    // Truth: the sector phantoms' analytic angles — 120° / 90° / 45° (3 / 4 / 8 sectors) around
    // the central line, 180°/90°/90° where a dividing half-plane meets the sphere.
    let tau = std::f64::consts::TAU;
    for (name, p, tol_first, tol_ext) in [
        ("3 sectors 64³", phantoms::three_sectors(cube(64), [1.0; 3], 23.0, 0.3).unwrap(), 4.2, 9.5),
        ("3 sectors 128³", phantoms::three_sectors(cube(128), [1.0; 3], 46.0, 0.3).unwrap(), 3.0, 5.5),
        ("4 sectors 64³", phantoms::four_sectors(cube(64), [1.0; 3], 23.0, 0.3).unwrap(), 4.0, 9.0),
        ("4 sectors 128³", phantoms::four_sectors(cube(128), [1.0; 3], 46.0, 0.3).unwrap(), 3.1, 7.0),
        ("8 sectors 64³", phantoms::sectors(cube(64), [1.0; 3], 23.0, 0.3, &[tau / 8.0; 8]).unwrap(), 5.0, 9.0),
    ] {
        let out = mesh_3d(&p.image, &DwOptions::default()).unwrap();
        check_valid(&out.mesh);
        check_cells(&out.mesh, &p.image);
        let (first, n) = mean_angle_error_deg(&out.mesh, &p.truth, AngleEstimator::FirstRing);
        let (ext, _) = mean_angle_error_deg(&out.mesh, &p.truth, AngleEstimator::Extrapolated);
        eprintln!("{name}: mean angle error first-ring {first:.2}°, extrapolated {ext:.2}° ({n} angles)");
        // Every outer line (one per dividing half-plane) and, for 3 and 4 sectors, the central line.
        assert!(n >= 3 * (p.truth.junctions.len() - 1), "{name}: only {n} angles matched");
        // Measured (first-ring / extrapolated mean error, in the order above): 4.13°/7.94°,
        // 2.06°/4.19°, 3.01°/7.64°, 2.58°/5.51°, 3.54°/7.26°. dw3d 0.7.0 (min_distance 3) on the
        // bench's versions of these phantoms (radius 0.36n = 23.04 / 46.08, first-ring mean):
        // 4.21°, 3.35°, 5.04°, 3.16°, 22.0° — the first-ring tolerances sit between ours and
        // dw3d's (comparisons/notes/dw3d-multicell-angles.md). A mean error of 3° on the 120°
        // angles is ≈ 3 % on the tensions via Lami (γ ∝ sin θ, |dγ/γ| = |cot θ|·dθ).
        // The 3-sector 64³ tolerance is within 0.01° of dw3d's figure (ours 4.13°: the margin
        // is thin). Not asserted: 8 sectors at 128³ (4.0°, above dw3d's 2.8°: one 1-edge
        // fragment of an outer line near a pole carries 26°).
        assert!(first < tol_first, "{name}: first-ring mean angle error {first:.2}°");
        assert!(ext < tol_ext, "{name}: extrapolated mean angle error {ext:.2}°");
    }
}

/// Four 90° sectors whose 4-fold axis lies on voxel corners where four control-point blocks
/// meet: n = 6m puts the box centre (n − 1)/2 = 3m − ½ on a boundary of the 3-voxel blocks
/// (min_distance 3) in x and y, the configuration of the 192³ benchmark (and of 48³, 60³). Before
/// junction thinning the four blocks each took the voxel next to the axis, one cospherical
/// square per layer, and the axis came out as dozens of 0–5-edge [1,2,3] / [1,3,4] / [1,2,3,4]
/// fragments with 1|3 and 2|4 patches. Truth (phantom): one junction line of cells 1–4 with 90°
/// each, cells 1 and 3 (2 and 4) touching only along it.
#[test]
fn four_fold_axis_on_block_corners_is_one_line() {
    for n in [48, 60] {
        let p = phantoms::four_sectors(cube(n), [1.0; 3], 0.36 * n as f64, 0.3).unwrap();
        let out = mesh_3d(&p.image, &DwOptions::default()).unwrap();
        check_valid(&out.mesh);
        check_cells(&out.mesh, &p.image);
        let topo = out.mesh.topology();
        // No interface between opposite sectors.
        for pair in [[1, 3], [2, 4]] {
            assert!(topo.interface_index(pair[0], pair[1]).is_none(), "n = {n}: spurious interface {pair:?}");
        }
        // Exactly one 4-fold line, spanning most of the axis (length 2r), and no line of three of
        // the four sectors.
        let central: Vec<_> = topo.lines.iter().filter(|l| l.materials == [1, 2, 3, 4]).collect();
        assert_eq!(central.len(), 1, "n = {n}: {} lines [1,2,3,4]", central.len());
        let v = out.mesh.vertices();
        let length: f64 = central[0]
            .edges
            .iter()
            .map(|&e| {
                let [a, b] = topo.edges[e as usize];
                (0..3).map(|k| (v[a as usize][k] - v[b as usize][k]).powi(2)).sum::<f64>().sqrt()
            })
            .sum();
        assert!(length > 0.8 * 2.0 * 0.36 * n as f64, "n = {n}: central line length {length}");
        assert!(
            !topo.lines.iter().any(|l| l.materials.len() == 3 && l.materials.iter().all(|&m| m != 0)),
            "n = {n}: a triple line of three sectors"
        );
        // Its angles: 90° each within 4° on average (first-ring estimator; the benchmark's 192³
        // case gives 0.9° mean over all lines).
        let (e, lines) = worst_angle_error(&out.mesh, &p.truth, &[1, 2, 3, 4]);
        assert_eq!(lines, 1);
        assert!(e.to_degrees() < 4.0, "n = {n}: mean 4-fold angle error {:.2}°", e.to_degrees());
    }
}

/// Eight 45° sectors: the 2×2 voxels at the axis carry only every other sector, and the axis lies
/// on block corners at 48³. Before junction thinning and fragment collapse the axis was a tangle
/// of ~60 short lines and no line of all eight cells. Truth (phantom): one junction line of
/// cells 1–8 with 45° each, and the eight triple lines `[0, i, i+1]` on the sphere (180°/90°/90°).
#[test]
fn eight_fold_axis_is_one_line() {
    let tau = 2.0 * std::f64::consts::PI;
    let p = phantoms::sectors(cube(48), [1.0; 3], 0.36 * 48.0, 0.3, &[tau / 8.0; 8]).unwrap();
    let out = mesh_3d(&p.image, &DwOptions::default()).unwrap();
    check_valid(&out.mesh);
    check_cells(&out.mesh, &p.image);
    let topo = out.mesh.topology();
    let all: Vec<Label> = (1..=8).collect();
    let central: Vec<_> = topo.lines.iter().filter(|l| l.materials == all).collect();
    assert_eq!(central.len(), 1, "{} lines of all eight cells", central.len());
    assert!(central[0].edges.len() >= 8, "central line of {} edges", central[0].edges.len());
    // No fragment: no line of ≤ 2 edges whose materials also run along a longer line.
    for l in &topo.lines {
        let longest = topo.lines.iter().filter(|m| m.materials == l.materials).map(|m| m.edges.len()).max().unwrap_or(0);
        assert!(l.closed || l.edges.len() > 2 || longest == l.edges.len(), "fragment {:?} of {} edges", l.materials, l.edges.len());
    }
    // A few lines beyond the 9 of the truth may remain where the axis meets the sphere.
    assert!(topo.lines.len() <= 16, "{} junction lines", topo.lines.len());
    let (e, lines) = worst_angle_error(&out.mesh, &p.truth, &all);
    assert_eq!(lines, 1);
    // Measured 0.7° mean (max 1.5°) at 48³.
    assert!(e.to_degrees() < 3.0, "mean 8-fold angle error {:.2}°", e.to_degrees());
    // The sphere's triple lines at this coarse size (r ≈ 17 voxels): present, and within 12°.
    for m in 1..=8u32 {
        let (lo, hi) = (m.min(m % 8 + 1), m.max(m % 8 + 1));
        let (e, n) = worst_angle_error(&out.mesh, &p.truth, &[0, lo, hi]);
        assert!(n >= 1 && e.to_degrees() < 12.0, "line [0, {lo}, {hi}]: {n} lines, mean error {:.2}°", e.to_degrees());
    }
}

/// Meshing runs in voxel units and scales at the end: a spacing `c·s` gives the mesh of spacing
/// `s` with every vertex multiplied by `c` (same triangles, same materials, relative difference
/// ≤ 1e-9 of the box size) for c from 1e-30 to 1e30, anisotropy kept; the inference on it gives
/// the same tensions and pressures and stresses divided by `c` (pressure = tension / length).
/// A subnormal spacing is refused with a clear error, not meshed into NaN.
#[test]
fn any_spacing_gives_the_same_mesh_up_to_scale() {
    use mechatlas::inference::{InferenceRequest, infer};
    let base = phantoms::symmetric_doublet([20, 28, 36], [2.0, 1.0, 1.0], 8.0, 9.0).unwrap().image;
    let at = |c: f64| {
        base.clone().with_spacing(base.spacing().map(|s| s * c)).expect("a finite spacing > 0")
    };
    let request = InferenceRequest { stress: true, ..InferenceRequest::default() };
    let run = |c: f64| {
        let m = mesh_3d(&at(c), &DwOptions::default()).unwrap().mesh;
        let (report, _) = infer(&MeshGeometry::new(&m), &request).unwrap();
        let Some(t) = report.tensions.as_ref().and_then(|t| t.first()) else { panic!("one tension method") };
        let tensions = t.values.0.clone();
        let pressures = report.pressures.as_ref().unwrap().values.0.clone();
        let stress: Vec<f64> = report.stress.as_ref().unwrap().iter().flat_map(|(_, s)| s.tensor.concat()).collect();
        (m, tensions, pressures, stress)
    };
    let (m1, t1, p1, s1) = run(1.0);
    check_valid(&m1);
    assert_eq!(m1.topology().cells.len(), 2);
    let size = 2.0 * 36.0;
    for c in [1e-30, 1e-12, 1e-3, 7.0, 1e12, 1e30] {
        let (m, t, p, s) = run(c);
        assert_eq!(m.triangles(), m1.triangles(), "spacing × {c}: triangles");
        assert_eq!(m.materials(), m1.materials(), "spacing × {c}: materials");
        let worst = m
            .vertices()
            .iter()
            .zip(m1.vertices())
            .flat_map(|(a, b)| (0..3).map(move |k| (a[k] / c - b[k]).abs()))
            .fold(0.0, f64::max);
        assert!(worst <= 1e-9 * size, "spacing × {c}: vertices differ by {worst}");
        for ((ka, a), (kb, b)) in t.iter().zip(&t1) {
            assert_eq!(ka, kb);
            assert!((a - b).abs() <= 1e-9 * b.abs(), "spacing × {c}: tension {ka} {a} vs {b}");
        }
        for ((ka, a), (_, b)) in p.iter().zip(&p1) {
            assert!((a * c - b).abs() <= 1e-9 * b.abs(), "spacing × {c}: pressure {ka} {a} vs {b}/c");
        }
        let s_max = s1.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        for (a, b) in s.iter().zip(&s1) {
            assert!((a * c - b).abs() <= 1e-9 * s_max, "spacing × {c}: stress {a} vs {b}/c");
        }
    }
    let denormal = at(1e-320);
    match mesh_3d(&denormal, &DwOptions::default()) {
        Err(e @ DwError::UnrepresentableSpacing { .. }) => assert!(e.to_string().contains("subnormal"), "{e}"),
        other => panic!("subnormal spacing: {:?}", other.map(|m| m.mesh.num_triangles())),
    }
}

/// An image of `shape` whose label at voxel centre `(x, y, z)` is `f(x, y, z)`.
fn image_of(shape: [usize; 3], f: impl Fn(f64, f64, f64) -> Label) -> LabelImage {
    let [nz, ny, nx] = shape;
    let mut data = Vec::with_capacity(nz * ny * nx);
    for i in 0..nz {
        for j in 0..ny {
            for k in 0..nx {
                data.push(f(k as f64, j as f64, i as f64));
            }
        }
    }
    LabelImage::new(data, shape, [1.0; 3]).unwrap()
}

/// Every piece of a label is meshed, and a cavity is kept: label 1 drawn as two disjoint balls,
/// and label 2 as a hollow ball (radii 7 and 11: a shell around a cavity of medium). Each
/// cell's mesh volume is within 8 % of its voxel count (the discretisation of balls of radius
/// 7–8 voxels at d = 3 takes ≈ 6 %; keeping one ball of label 1 would give −47 %, filling the
/// cavity +35 %), cell 1's surface has two connected components, and a warning names each label
/// in several pieces.
#[test]
fn every_piece_and_every_cavity_is_meshed() {
    let d2 = |x: f64, y: f64, z: f64, c: [f64; 3]| (x - c[0]).powi(2) + (y - c[1]).powi(2) + (z - c[2]).powi(2);
    let image = image_of([36, 36, 64], |x, y, z| {
        if d2(x, y, z, [12.0, 18.0, 18.0]) <= 64.0 || d2(x, y, z, [31.0, 18.0, 18.0]) <= 49.0 {
            1
        } else if (49.0..=121.0).contains(&d2(x, y, z, [50.0, 18.0, 18.0])) {
            2
        } else {
            0
        }
    });
    let out = mesh_3d(&image, &DwOptions::default()).unwrap();
    check_valid(&out.mesh);
    check_cells(&out.mesh, &image);
    let e = worst_volume_error(&out.mesh, &image);
    assert!(e < 0.08, "volume error {e}");
    // Connected components of cell 1's surface (triangles sharing a vertex).
    let mut uf = mechatlas::core::UnionFind::new(out.mesh.num_vertices());
    for (t, m) in out.mesh.triangles().iter().zip(out.mesh.materials()) {
        if m.contains(&1) {
            uf.union_keep_smaller(t[0], t[1]);
            uf.union_keep_smaller(t[0], t[2]);
        }
    }
    let mut roots: Vec<u32> = out
        .mesh
        .triangles()
        .iter()
        .zip(out.mesh.materials())
        .filter(|(_, m)| m.contains(&1))
        .map(|(t, _)| uf.find(t[0]))
        .collect();
    roots.sort_unstable();
    roots.dedup();
    assert_eq!(roots.len(), 2, "cell 1 is two balls");
    assert!(out.warnings.iter().any(|w| w.message.contains("label 1 is in 2 disconnected pieces")), "{:?}", out.warnings);
    assert!(out.warnings.iter().any(|w| w.message.contains("medium (label 0) is in 2")), "{:?}", out.warnings);
}

/// The mesh report of the default DW mesh of a doublet: every contact present and none
/// spurious (image contacts 0-1, 0-2, 1-2, counted from the image), volumes within the 10 %
/// threshold; its non-manifold edges are the pinched edges `validate()` finds (the voxelised
/// balls pinch at a few surface points), each finding a warning; the lattice mesh (no sub-voxel
/// move) has no crossing triangles. Against an image whose label 2 is renamed 3, the contacts of
/// 3 are missed (with their face counts from the image) and those of 2 are spurious.
#[test]
fn mesh_report_against_the_image() {
    use mechatlas::image::adjacency::face_contacts;
    use mechatlas::mesh::Violation;
    use mechatlas::mesher::report::MeshReport;
    let p = phantoms::symmetric_doublet([32, 32, 48], [1.0; 3], 10.0, 11.0).unwrap();
    let mesh = mesh_3d(&p.image, &DwOptions::default()).unwrap().mesh;
    let report = MeshReport::of(&mesh, Some(&p.image));
    let contacts = report.contacts.as_ref().unwrap();
    assert_eq!((contacts.image_contacts, contacts.mesh_interfaces), (3, 3));
    assert!(contacts.missed.is_empty() && contacts.spurious.is_empty(), "{contacts:?}");
    let cells = report.cells.as_ref().unwrap();
    assert_eq!(cells.len(), 2);
    assert!(cells.iter().all(|c| c.relative_difference.unwrap().abs() < 0.05), "{cells:?}");
    let pinched: usize = mesh
        .validate()
        .warnings()
        .map(|v| if let Violation::PinchedInterfaceEdge { edges, .. } = v { *edges } else { 0 })
        .sum();
    assert_eq!(report.non_manifold_edges, pinched);
    let expected_warnings = (report.self_intersections > 0) as usize + (pinched > 0) as usize;
    assert_eq!(report.warnings.len(), expected_warnings, "{:?}", report.warnings);
    let lattice = mesh_3d(&p.image, &DwOptions::lattice()).unwrap().mesh;
    assert_eq!(MeshReport::of(&lattice, None).self_intersections, 0);

    let renamed = LabelImage::new(p.image.labels().iter().map(|l| if l == 2 { 3 } else { l }).collect(), p.image.shape(), p.image.spacing()).unwrap();
    let faces = face_contacts(&renamed);
    let report = MeshReport::of(&mesh, Some(&renamed));
    let contacts = report.contacts.as_ref().unwrap();
    let missed: Vec<(String, usize)> = contacts.missed.iter().map(|m| (m.pair.clone(), m.faces)).collect();
    let want: Vec<(String, usize)> =
        faces.iter().filter(|(pair, _)| pair.contains(&3)).map(|(pair, n)| (format!("{}-{}", pair[0], pair[1]), *n)).collect();
    assert_eq!(missed, want);
    assert_eq!(contacts.spurious, vec!["0-2".to_string(), "1-2".to_string()]);
    assert!(report.cells.as_ref().unwrap().iter().any(|c| c.label == 2 && c.relative_difference.is_none()));
    assert_eq!(report.warnings.len(), expected_warnings + 2, "{:?}", report.warnings);
}

/// The mesh's interfaces as label pairs `a < b`, sorted.
fn interface_pairs(m: &MultiMaterialMesh) -> Vec<[Label; 2]> {
    let mut pairs: Vec<[Label; 2]> = m.materials().to_vec();
    pairs.sort_unstable();
    pairs.dedup();
    pairs
}

/// Every contact of a dense aggregate is an interface, and (nearly) none is made up: 50 Voronoi
/// cells in a ball at 128³, where small contacts (10–50 voxel faces between cells meeting near a
/// junction) used to be flooded by a third cell or merged away by the sub-voxel rounds. Truth:
/// the image's own voxel faces, counted here independently of the mesher (one pass over the
/// voxels and their +x, +y, +z neighbours): a contact is one of ≥ 10 faces whose centres spread
/// across their longest direction with a variance ≥ 0.2 voxel² (not a single row of faces); a
/// made-up interface is one between labels sharing no face (three remain, see below). Both the default mesh and the
/// lattice mesh; the lattice mesh has no crossing triangles, and the default one keeps every cell
/// within 10 % of its voxel volume.
#[test]
fn every_image_contact_of_a_voronoi_ball_is_an_interface() {
    use std::collections::BTreeMap;
    let image = phantoms::voronoi_ball(50, 128, 20).expect("Voronoi ball");
    let [nz, ny, nx] = image.shape();
    let labels = image.labels();
    let at = |i: usize, j: usize, k: usize| labels.get((i * ny + j) * nx + k);
    let mut centres: BTreeMap<[Label; 2], Vec<[f64; 3]>> = BTreeMap::new();
    for i in 0..nz {
        for j in 0..ny {
            for k in 0..nx {
                let a = at(i, j, k);
                let (x, y, z) = (k as f64, j as f64, i as f64);
                for (b, c) in [
                    ((k + 1 < nx).then(|| at(i, j, k + 1)), [x + 0.5, y, z]),
                    ((j + 1 < ny).then(|| at(i, j + 1, k)), [x, y + 0.5, z]),
                    ((i + 1 < nz).then(|| at(i + 1, j, k)), [x, y, z + 0.5]),
                ] {
                    if let Some(b) = b
                        && a != b
                    {
                        centres.entry([a.min(b), a.max(b)]).or_default().push(c);
                    }
                }
            }
        }
    }
    let width_variance = |c: &[[f64; 3]]| {
        let n = c.len() as f64;
        let m: [f64; 3] = std::array::from_fn(|a| c.iter().map(|p| p[a]).sum::<f64>() / n);
        let cov = nalgebra::Matrix3::from_fn(|a, b| c.iter().map(|p| (p[a] - m[a]) * (p[b] - m[b])).sum::<f64>() / n);
        let mut e: Vec<f64> = cov.symmetric_eigenvalues().iter().copied().collect();
        e.sort_by(f64::total_cmp);
        e[1]
    };
    let contacts: Vec<[Label; 2]> =
        centres.iter().filter(|(_, c)| c.len() >= 10 && width_variance(c) >= 0.2).map(|(p, _)| *p).collect();
    let rows = centres.values().filter(|c| c.len() >= 10 && width_variance(c) < 0.2).count();
    eprintln!("{} contacts of ≥ 10 faces, {rows} of them one row wide", contacts.len() + rows);
    assert!(contacts.len() > 200, "{} contacts", contacts.len());
    for (name, options) in [("default", DwOptions::default()), ("lattice", DwOptions::lattice())] {
        let m = mesh_3d(&image, &options).expect("mesh").mesh;
        check_valid(&m);
        check_cells(&m, &image);
        let pairs = interface_pairs(&m);
        let missed: Vec<_> = contacts.iter().filter(|p| pairs.binary_search(p).is_err()).collect();
        let made_up: Vec<_> = pairs.iter().filter(|p| !centres.contains_key(*p)).collect();
        assert!(missed.is_empty(), "{name}: image contacts missed: {missed:?}");
        // Not yet zero: the watershed joins three pairs of cells that touch only across a voxel
        // edge or corner (13–27, 18–25, 23–34), in both meshes.
        assert!(made_up.len() <= 3, "{name}: interfaces between labels sharing no voxel face: {made_up:?}");
        let report = mechatlas::mesher::report::MeshReport::of(&m, Some(&image));
        if name == "lattice" {
            assert_eq!(report.self_intersections, 0, "lattice mesh: crossing triangles");
        } else {
            let worst = worst_volume_error(&m, &image);
            assert!(worst < 0.1, "default mesh: a cell volume off by {worst}");
        }
    }
}
