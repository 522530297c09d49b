//! Crop faces (issue 18, item 1): cells cut by the image border. Scenes are meshed whole and
//! cut by a plane (the image cropped); the cut run must mark the faces on the image box as crop
//! faces, give the cut cells no pressure and no stress with a warning, and keep the tensions of
//! the interfaces between uncut cells and the pressures of the uncut cells of the whole run
//! (compared at the same gauge: both runs scaled to the same mean over the compared interfaces).

use std::collections::BTreeMap;
use std::path::Path;

use mechatlas::core::{LabelPair, OUTSIDE_IMAGE};
use mechatlas::geometry::MeshGeometry;
use mechatlas::geometry::annulus_angles::AnnulusSpec;
use mechatlas::image::{LabelImage, phantoms};
use mechatlas::inference::{InferenceError, InferenceReport, InferenceRequest, infer};
use mechatlas::io::{MeshData, MeshFormat, read_mesh, write_mesh_as};
use mechatlas::mesh::MultiMaterialMesh;
use mechatlas::mesher::{BorderMode, Mesher, dw::DwOptions, mesh_image_with_border};

/// The image restricted to the voxels with `from ≤ index < to` along array axis `axis`
/// (0 = z, 1 = y, 2 = x), same spacing.
fn crop(image: &LabelImage, axis: usize, from: usize, to: usize) -> LabelImage {
    let mut shape = image.shape();
    assert!(from < to && to <= shape[axis]);
    shape[axis] = to - from;
    let mut data = Vec::with_capacity(shape.iter().product());
    for i in 0..shape[0] {
        for j in 0..shape[1] {
            for k in 0..shape[2] {
                let mut v = [i, j, k];
                v[axis] += from;
                data.push(image.label(image.index(v[0], v[1], v[2])));
            }
        }
    }
    LabelImage::new(data, shape, image.spacing()).expect("a crop of a valid image")
}

/// Cells with a voxel on the faces of the image box normal to `axis`.
fn labels_on_faces(image: &LabelImage, axis: usize) -> Vec<u32> {
    let shape = image.shape();
    let mut out = Vec::new();
    for i in 0..shape[0] {
        for j in 0..shape[1] {
            for k in 0..shape[2] {
                let v = [i, j, k];
                if v[axis] == 0 || v[axis] == shape[axis] - 1 {
                    out.push(image.label(image.index(i, j, k)));
                }
            }
        }
    }
    out.retain(|&l| l != 0);
    out.sort_unstable();
    out.dedup();
    out
}

struct Run {
    mesh: MultiMaterialMesh,
    report: InferenceReport,
    tensions: BTreeMap<String, f64>,
    pressures: BTreeMap<String, f64>,
}

fn run(image: &LabelImage, border: BorderMode) -> Run {
    run_with(image, border, false)
}

fn run_with(image: &LabelImage, border: BorderMode, annulus: bool) -> Run {
    run_mesher(image, &Mesher::Dw(DwOptions::default()), border, annulus)
}

fn run_mesher(image: &LabelImage, mesher: &Mesher, border: BorderMode, annulus: bool) -> Run {
    let meshed = mesh_image_with_border(image, mesher, border).expect("meshes");
    let mesh = meshed.mesh;
    assert!(mesh.validate().is_valid(), "{:?}", mesh.validate());
    let geometry = MeshGeometry::new(&mesh);
    // Annulus angles, as `mechatlas infer` reads label images (the first ring of a voxel mesh
    // is off by several degrees, which the comparison of two junction sets would see).
    let annulus = annulus.then(|| AnnulusSpec::default_for_voxel(image.spacing().iter().copied().fold(0.0, f64::max)));
    let request = InferenceRequest { stress: true, annulus, ..InferenceRequest::default() };
    let (report, _) = infer(&geometry, &request).expect("infers");
    let Some(t) = report.tensions.as_ref().and_then(|t| t.first()) else { panic!("one tension method") };
    let tensions = t.values.iter().map(|(k, v)| (k.to_string(), v)).collect();
    let pressures = report.pressures.as_ref().expect("pressures").values.iter().map(|(k, v)| (k.to_string(), v)).collect();
    Run { mesh, report, tensions, pressures }
}

/// Relative differences of the cut run's tensions on `interfaces` and its pressures of `cells`
/// from the whole run's, both runs scaled to the same mean tension over `interfaces`.
fn differences(whole: &Run, cut: &Run, interfaces: &[String], cells: &[String]) -> Vec<(String, f64)> {
    let mean = |r: &Run| interfaces.iter().map(|k| r.tensions[k]).sum::<f64>() / interfaces.len() as f64;
    let scale = mean(whole) / mean(cut);
    let rel = |a: f64, b: f64| (a - b).abs() / b.abs();
    let mut out: Vec<(String, f64)> =
        interfaces.iter().map(|k| (format!("γ {k}"), rel(scale * cut.tensions[k], whole.tensions[k]))).collect();
    out.extend(cells.iter().map(|c| (format!("p {c}"), rel(scale * cut.pressures[c], whole.pressures[c]))));
    out
}

/// What a cut run must say about its cut cells: crop faces present, the cut cells exactly the
/// labels on the cut faces of the image, none of them with a pressure or a stress, a warning
/// naming them, and every crop face on the image box.
fn assert_cut_cells_reported(cut: &Run, image: &LabelImage, expected_cut: &[u32]) {
    assert!(cut.mesh.has_crop_faces());
    assert_eq!(cut.mesh.cut_cells(), expected_cut);
    for c in expected_cut {
        assert!(!cut.pressures.contains_key(&c.to_string()), "cut cell {c} has a pressure");
        let stress = cut.report.stress.as_ref().expect("stress");
        assert!(stress.iter().all(|(l, _)| l != c), "cut cell {c} has a stress");
        assert!(cut.tensions.keys().all(|k| !k.contains(&OUTSIDE_IMAGE.to_string())), "a crop interface has a tension");
    }
    let named = cut.report.warnings.iter().find(|w| w.kind == "cut_cells").expect("a cut-cell warning");
    assert!(named.message.contains("cut by the image border"), "{named}");
    for c in expected_cut {
        assert!(named.message.contains(&c.to_string()), "{named}");
    }
    // Every crop face lies on a face of the image box (within a quarter voxel of the box of
    // voxel centres, or beyond it).
    let [nz, ny, nx] = image.shape();
    let [sz, sy, sx] = image.spacing();
    let (n, s) = ([nx, ny, nz], [sx, sy, sz]);
    for (tri, m) in cut.mesh.triangles().iter().zip(cut.mesh.materials()) {
        if m[1] == OUTSIDE_IMAGE {
            let p = tri.map(|v| cut.mesh.vertices()[v as usize]);
            let on_box = (0..3).any(|a| {
                p.iter().all(|q| q[a] <= 0.25 * s[a]) || p.iter().all(|q| q[a] >= (n[a] as f64 - 1.25) * s[a])
            });
            assert!(on_box, "crop face off the image box: {p:?}");
        }
    }
}

#[test]
fn a_doublet_cut_by_a_plane_keeps_the_uncut_cell_and_the_tensions() {
    // Cell 1 (r = 20) spans x ≈ 18.6…58.6 and cell 2 (r = 14) x ≈ 42.4…70.4: keeping x < 64
    // cuts cell 2 only, with medium between cell 1 and the new border.
    let ph = phantoms::asymmetric_doublet([64, 64, 96], [1.0; 3], 20.0, 14.0).expect("a doublet");
    let cut_image = crop(&ph.image, 2, 0, 64);
    assert_eq!(labels_on_faces(&cut_image, 2), vec![2]);
    let whole = run(&ph.image, BorderMode::Crop);
    assert!(!whole.mesh.has_crop_faces());
    let cut = run(&cut_image, BorderMode::Crop);
    assert_cut_cells_reported(&cut, &cut_image, &[2]);
    let interfaces = ["0-1", "0-2", "1-2"].map(String::from);
    for (what, d) in differences(&whole, &cut, &interfaces, &["1".into()]) {
        assert!(d < 0.03, "{what}: {:.2} % from the whole run", 100.0 * d);
    }
    // The cut cell's mesh closes at the border: its volume is that of its voxels in the image.
    let cell2 = cut.mesh.topology().cells.iter().position(|c| c.label == 2).expect("cell 2");
    let volume = MeshGeometry::new(&cut.mesh).cell_volumes()[cell2];
    let voxels = cut_image.label_counts().into_iter().find(|c| c.0 == 2).expect("cell 2 voxels").1 as f64;
    assert!((volume - voxels).abs() < 0.02 * voxels, "cut cell volume {volume} against {voxels} voxels");
    // With the border taken as the medium (the behaviour before crop faces), the cut cell gets a
    // pressure from its face on the border, and the uncut cell's pressure moves with it.
    let medium = run(&cut_image, BorderMode::Medium);
    assert!(!medium.mesh.has_crop_faces() && medium.pressures.contains_key("2"));
    eprintln!(
        "doublet cut at x = 64: whole {:?} {:?}; crop {:?} {:?}; medium {:?} {:?}",
        whole.tensions, whole.pressures, cut.tensions, cut.pressures, medium.tensions, medium.pressures
    );
}

/// The same cut doublet meshed by CGAL: its closing faces on the box are crop faces too (the
/// rule is the mesher's geometry, not its code), the cut cell has no pressure, and the uncut
/// cell's pressure and the tensions stay within 5 % of CGAL's whole run (CGAL's surface is
/// smooth, so first-ring angles suffice).
#[cfg(feature = "cgal")]
#[test]
fn a_cgal_doublet_cut_by_a_plane_keeps_the_uncut_cell_and_the_tensions() {
    use mechatlas::mesher::cgal::CgalParams;
    let ph = phantoms::asymmetric_doublet([64, 64, 96], [1.0; 3], 20.0, 14.0).expect("a doublet");
    let cut_image = crop(&ph.image, 2, 0, 64);
    let cgal = Mesher::Cgal(CgalParams::default());
    let whole = run_mesher(&ph.image, &cgal, BorderMode::Crop, false);
    assert!(!whole.mesh.has_crop_faces());
    let cut = run_mesher(&cut_image, &cgal, BorderMode::Crop, false);
    assert_cut_cells_reported(&cut, &cut_image, &[2]);
    let interfaces = ["0-1", "0-2", "1-2"].map(String::from);
    let diffs = differences(&whole, &cut, &interfaces, &["1".into()]);
    eprintln!("CGAL doublet cut at x = 64: {diffs:?}; whole {:?} {:?}; cut {:?} {:?}", whole.tensions, whole.pressures, cut.tensions, cut.pressures);
    for (what, d) in diffs {
        assert!(d < 0.05, "{what}: {:.2} % from CGAL's whole run", 100.0 * d);
    }
}

/// The peers' 6-cell benchmark mesh rasterised (128 voxels along its longest side, as the
/// segmented-accuracy harness does), or `None` when the fixture is absent.
fn benchmark_mask() -> Option<LabelImage> {
    let path = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../shared/fixtures/foambryo/Benchmark_original_mesh.rec"));
    if !path.is_file() {
        eprintln!("skipped: {} is absent", path.display());
        return None;
    }
    let mesh = read_mesh(path).expect("reads").mesh;
    let (lo, hi) = mechatlas::core::vector::bounding_box(mesh.vertices());
    let h = (0..3).map(|a| hi[a] - lo[a]).fold(0.0, f64::max) / (128 - 1 - 20) as f64;
    let spec = mechatlas::synth::GridSpec { spacing: [h; 3], margin: 10.0 * h, ..Default::default() };
    let grid = mechatlas::synth::Grid::fit(&mesh, &spec).expect("a grid");
    Some(mechatlas::synth::rasterise_labels(&mesh, &grid).expect("rasterises"))
}

/// The upper half along x of the benchmark mask cuts cells 1, 2, 5 and 6 and keeps cell 4
/// whole; the interfaces of cell 4 off the crop lines are 1-4, 2-4 and 4-5. Measured
/// (first-ring angles, variational pressures; both runs scaled to the same mean over those three):
/// 3.1 %, 3.3 % and 4.8 % from the whole run (4-5 shares the junction 4-5-6 with the cut
/// interface 5-6), the pressure of cell 4 4.4 %. The whole run's least squares use the junctions
/// of the other half too, whose angles on a voxel mesh are not exactly consistent with these.
#[test]
fn the_benchmark_mask_cut_in_half_keeps_the_uncut_interfaces() {
    let Some(image) = benchmark_mask() else { return };
    let nx = image.shape()[2];
    let cut_image = crop(&image, 2, nx / 2, nx);
    let cut_cells = labels_on_faces(&cut_image, 2);
    assert_eq!(cut_cells, vec![1, 2, 5, 6]);
    let whole = run(&image, BorderMode::Crop);
    assert!(!whole.mesh.has_crop_faces());
    let cut = run(&cut_image, BorderMode::Crop);
    assert_cut_cells_reported(&cut, &cut_image, &cut_cells);
    // An interface is cut when one of its junction lines runs along crop faces; the others lie
    // wholly inside the image, whichever cells they bound.
    let topo = cut.mesh.topology();
    let on_crop_line = |labels: [u32; 2]| {
        topo.lines.iter().any(|l| l.materials.contains(&OUTSIDE_IMAGE) && labels.iter().all(|m| l.materials.contains(m)))
    };
    let uncut_interfaces: Vec<String> = topo
        .interfaces
        .iter()
        .filter(|i| !i.labels.contains(&OUTSIDE_IMAGE) && !on_crop_line(i.labels))
        .filter(|i| i.labels.iter().any(|l| !cut_cells.contains(l) && *l != 0))
        .map(|i| LabelPair::key_of(i.labels))
        .collect();
    assert_eq!(uncut_interfaces, ["1-4", "2-4", "4-5"]);
    let diffs = differences(&whole, &cut, &uncut_interfaces, &["4".into()]);
    eprintln!("benchmark, upper half along x (cut cells {cut_cells:?}): {diffs:?}");
    eprintln!("whole {:?} {:?}; cut {:?} {:?}", whole.tensions, whole.pressures, cut.tensions, cut.pressures);
    for (what, d) in &diffs {
        assert!(*d < 0.06, "{what}: {:.2} % from the whole run", 100.0 * d);
    }
    // The border as the medium instead: the cut cells get pressures from their faces on the box.
    let medium = run(&cut_image, BorderMode::Medium);
    assert!(cut_cells.iter().all(|c| medium.pressures.contains_key(&c.to_string())));
    eprintln!("medium {:?} {:?}", medium.tensions, medium.pressures);
}

#[test]
fn a_mesh_whose_cells_are_all_cut_is_refused() {
    let ph = phantoms::border_cell([32, 32, 32], [1.0; 3], 10.0, 3.0).expect("a border cell");
    let meshed = mesh_image_with_border(&ph.image, &Mesher::Dw(DwOptions::default()), BorderMode::Crop).expect("meshes");
    assert_eq!(meshed.mesh.cut_cells(), vec![1]);
    assert!(meshed.warnings.iter().any(|w| w.kind == "cut_cells" && w.message.contains("cut by the image border")), "{:?}", meshed.warnings);
    let geometry = MeshGeometry::new(&meshed.mesh);
    let err = infer(&geometry, &InferenceRequest::default()).expect_err("no cell is whole");
    assert!(matches!(err, InferenceError::AllCellsCut { cells: 1, .. }), "{err}");
    assert!(err.to_string().contains("--border medium"), "{err}");
    // The same image with the border as the medium: the cell is whole, and inference runs.
    let medium = mesh_image_with_border(&ph.image, &Mesher::Dw(DwOptions::default()), BorderMode::Medium).expect("meshes");
    assert!(!medium.mesh.has_crop_faces());
    // An image with no cell is refused when it is built.
    let none = LabelImage::new(vec![0; 8], [2, 2, 2], [1.0; 3]).expect_err("no cell");
    assert!(none.to_string().contains('0'), "{none}");
}

#[test]
fn crop_faces_survive_every_mesh_format() {
    let ph = phantoms::border_cell([24, 24, 24], [1.0; 3], 8.0, 2.0).expect("a border cell");
    let mesh = mesh_image_with_border(&ph.image, &Mesher::Dw(DwOptions::lattice()), BorderMode::Crop).expect("meshes").mesh;
    let crop = mesh.num_crop_faces();
    assert!(crop > 0);
    let dir = std::env::temp_dir().join(format!("mechatlas-crop-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("a temporary folder");
    let data = MeshData::from_mesh(mesh.clone());
    for (name, format) in [
        ("m.vtp", MeshFormat::Vtp),
        ("m.vtk", MeshFormat::VtkLegacy),
        ("m.ply", MeshFormat::Ply),
        ("m.rec", MeshFormat::RecBinary),
        ("m.arec", MeshFormat::RecText),
    ] {
        let path = dir.join(name);
        write_mesh_as(&path, &data, format).expect("writes");
        let read = read_mesh(&path).expect("reads");
        assert!(read.triangle_fields.is_empty(), "{name}: the crop flag is not a field once read");
        let back = read.mesh;
        assert_eq!(back.num_crop_faces(), crop, "{name}");
        if matches!(format, MeshFormat::RecBinary | MeshFormat::RecText) {
            // `.rec` puts the crop faces last, as the peers do: same triangles, other order.
            let key = |m: &MultiMaterialMesh| {
                let mut rows: Vec<_> = m.triangles().iter().zip(m.materials()).map(|(t, l)| (*t, *l)).collect();
                rows.sort();
                rows
            };
            assert_eq!(key(&back), key(&mesh), "{name}");
            assert!(back.materials()[back.num_triangles() - crop..].iter().all(|m| m[1] == OUTSIDE_IMAGE), "{name}");
        } else {
            assert_eq!(back, mesh, "{name}");
        }
        if format == MeshFormat::RecText {
            let text = std::fs::read_to_string(&path).expect("text");
            let line = format!("# crop_faces = {} {crop}\n", mesh.num_triangles() - crop);
            assert!(text.starts_with(&mesh.num_vertices().to_string()) && text.ends_with(&line), "{}", &text[text.len() - 80..]);
            // A range that does not end at the last triangle is refused, naming the line.
            std::fs::write(&path, text.replace(&line, "# crop_faces = 0 1\n")).expect("writes");
            let err = read_mesh(&path).expect_err("a wrong crop range");
            assert!(err.to_string().contains("crop_faces = 0 1"), "{err}");
        }
    }
    std::fs::remove_dir_all(&dir).ok();
}
