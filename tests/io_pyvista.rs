//! Our `.vtp`, `.ply` and `.vtk` exports read by an independent reader: pyvista, through
//! `comparisons/validate_export.py`, compared with analytic volumes and areas.
//!
//! The mesh is a box of two stacked cells (each `[0,1]² × [0,½]`, scaled by `s` and shifted), so
//! the truth is exact: each cell has volume `s³/2`; the interfaces 0–1 and 0–2 have area `3s²`
//! (a unit face plus four half faces) and 1–2 has area `s²`. The second test goes the other
//! way: pyvista writes the mesh in VTK's own layouts and our readers read them back.
//!
//! The Python interpreter is `$MECHATLAS_PYTHON` or `comparisons/.venv/bin/python` (made by the
//! setup); without one that imports pyvista the test is skipped with a message.

use std::path::{Path, PathBuf};
use std::process::Command;

use mechatlas::io::{self, Field, MeshData};
use mechatlas::mesh::MultiMaterialMesh;

const S: f64 = 1.7;
const SHIFT: [f64; 3] = [0.1, -0.2, 0.3];

fn stacked_boxes() -> MeshData {
    let mut v = Vec::new();
    for z in [0.0, 0.5, 1.0] {
        for y in [0.0, 1.0] {
            for x in [0.0, 1.0] {
                v.push([S * x + SHIFT[0], S * y + SHIFT[1], S * z + SHIFT[2]]);
            }
        }
    }
    let id = |x: usize, y: usize, z: usize| (4 * z + 2 * y + x) as u32;
    // quads as 4 corners in cyclic order, with their pair; winding fixed below
    let mut quads: Vec<([u32; 4], [u32; 2])> = vec![
        ([id(0, 0, 0), id(1, 0, 0), id(1, 1, 0), id(0, 1, 0)], [0, 1]),
        ([id(0, 0, 1), id(1, 0, 1), id(1, 1, 1), id(0, 1, 1)], [1, 2]),
        ([id(0, 0, 2), id(1, 0, 2), id(1, 1, 2), id(0, 1, 2)], [0, 2]),
    ];
    for (z, cell) in [(0, 1), (1, 2)] {
        quads.push(([id(0, 0, z), id(1, 0, z), id(1, 0, z + 1), id(0, 0, z + 1)], [0, cell]));
        quads.push(([id(0, 1, z), id(1, 1, z), id(1, 1, z + 1), id(0, 1, z + 1)], [0, cell]));
        quads.push(([id(0, 0, z), id(0, 1, z), id(0, 1, z + 1), id(0, 0, z + 1)], [0, cell]));
        quads.push(([id(1, 0, z), id(1, 1, z), id(1, 1, z + 1), id(1, 0, z + 1)], [0, cell]));
    }
    let centre = |cell: u32| [SHIFT[0] + S * 0.5, SHIFT[1] + S * 0.5, SHIFT[2] + S * (if cell == 1 { 0.25 } else { 0.75 })];
    let mut tris = Vec::new();
    let mut mats = Vec::new();
    for (q, m) in quads {
        for mut t in [[q[0], q[1], q[2]], [q[0], q[2], q[3]]] {
            let p = t.map(|i| v[i as usize]);
            let e1 = [p[1][0] - p[0][0], p[1][1] - p[0][1], p[1][2] - p[0][2]];
            let e2 = [p[2][0] - p[0][0], p[2][1] - p[0][1], p[2][2] - p[0][2]];
            let n = [e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2], e1[0] * e2[1] - e1[1] * e2[0]];
            let c = centre(m[1]);
            let to = [c[0] - p[0][0], c[1] - p[0][1], c[2] - p[0][2]];
            if n[0] * to[0] + n[1] * to[1] + n[2] * to[2] < 0.0 {
                t.swap(1, 2);
            }
            tris.push(t);
            mats.push(m);
        }
    }
    let mesh = MultiMaterialMesh::new(v, tris, mats).unwrap();
    assert!(mesh.validate().is_valid());
    let nt = mesh.num_triangles();
    MeshData {
        point_fields: vec![Field::new("height", 1, mesh.vertices().iter().map(|p| p[2]).collect())],
        triangle_fields: vec![Field::new("tension", 1, (0..nt).map(|t| 1.0 + t as f64 / 10.0).collect())],
        metadata: Vec::new(),
        mesh,
    }
}

fn info_json(volume_factor: f64) -> String {
    let vol = S * S * S / 2.0 * volume_factor;
    let a = S * S;
    format!(
        r#"{{"mesh": {{"vertices": 12, "triangles": 22}},
 "cells": [{{"label": 1, "volume": {vol:?}}}, {{"label": 2, "volume": {vol:?}}}],
 "interfaces": [{{"labels": [0, 1], "area": {:?}}}, {{"labels": [0, 2], "area": {:?}}}, {{"labels": [1, 2], "area": {a:?}}}]}}"#,
        3.0 * a,
        3.0 * a
    )
}

fn python() -> Option<PathBuf> {
    let candidates = std::env::var_os("MECHATLAS_PYTHON")
        .map(PathBuf::from)
        .into_iter()
        .chain([Path::new(env!("CARGO_MANIFEST_DIR")).join("comparisons/.venv/bin/python")]);
    for p in candidates {
        let ok = Command::new(&p).args(["-c", "import pyvista, numpy"]).output().is_ok_and(|o| o.status.success());
        if ok {
            return Some(p);
        }
    }
    eprintln!("skipping: no Python with pyvista (set MECHATLAS_PYTHON or create comparisons/.venv)");
    None
}

#[test]
fn pyvista_reads_our_exports_with_the_analytic_volumes_and_areas() {
    let Some(py) = python() else { return };
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("io_pyvista");
    std::fs::create_dir_all(&dir).unwrap();
    let d = stacked_boxes();
    let files: Vec<PathBuf> = ["boxes.vtp", "boxes.ply", "boxes.vtk"].iter().map(|n| dir.join(n)).collect();
    for f in &files {
        io::write_mesh(f, &d).unwrap();
    }
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("comparisons/validate_export.py");
    let run = |json: &str| {
        let info = dir.join("info.json");
        std::fs::write(&info, json).unwrap();
        Command::new(&py).arg(&script).args(&files).arg(&info).output().unwrap()
    };
    let out = run(&info_json(1.0));
    assert!(out.status.success(), "{}\n{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    // a volume off by 1e-6 (relative) is caught
    let out = run(&info_json(1.0 + 1e-6));
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("cell 1 volume"));
}

fn assert_close(a: &MeshData, b: &MeshData, tol: f64) {
    assert_eq!(a.mesh.triangles(), b.mesh.triangles());
    assert_eq!(a.mesh.materials(), b.mesh.materials());
    assert_eq!(a.mesh.num_vertices(), b.mesh.num_vertices());
    for (p, q) in a.mesh.vertices().iter().zip(b.mesh.vertices()) {
        for k in 0..3 {
            assert!((p[k] - q[k]).abs() <= tol * (1.0 + q[k].abs()), "{p:?} vs {q:?}");
        }
    }
    for (fa, fb) in [(&a.triangle_fields, &b.triangle_fields), (&a.point_fields, &b.point_fields)] {
        assert_eq!(fa.len(), fb.len());
        for (x, y) in fa.iter().zip(fb.iter()) {
            assert_eq!((&x.name, x.components), (&y.name, y.components));
            for (u, v) in x.values.iter().zip(&y.values) {
                assert!((u - v).abs() <= tol * (1.0 + v.abs()), "{}: {u} vs {v}", x.name);
            }
        }
    }
}

#[test]
fn our_readers_read_what_pyvista_writes() {
    let Some(py) = python() else { return };
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("io_pyvista_back");
    std::fs::create_dir_all(&dir).unwrap();
    let d = stacked_boxes();
    let ours = dir.join("ours.vtp");
    io::write_mesh(&ours, &d).unwrap();
    let script = r#"
import sys, pyvista as pv
d = sys.argv[1]
m = pv.read(d + "/ours.vtp")
m.save(d + "/pv_raw.vtp", compression=None)
m.save(d + "/pv_zlib.vtp")
m.save(d + "/pv_ascii.vtp", binary=False)
m.save(d + "/pv_bin.vtk")
m.save(d + "/pv_ascii.vtk", binary=False)
import vtk
for name, encode, header64 in [("app_raw", False, False), ("app_b64", True, False), ("app_raw64", False, True), ("app_b6464", True, True)]:
    w = vtk.vtkXMLPolyDataWriter()
    w.SetInputData(m)
    w.SetFileName(d + "/vtk_" + name + ".vtp")
    w.SetDataModeToAppended()
    w.SetCompressorTypeToNone()
    w.SetEncodeAppendedData(encode)
    if header64:
        w.SetHeaderTypeToUInt64()
    assert w.Write() == 1
# zlib in every layout VTK writes, with blocks small enough that arrays span several of them
for name, mode, encode, header64 in [("z_inline", "binary", True, False), ("z_inline64", "binary", True, True),
                                     ("z_app_raw", "appended", False, False), ("z_app_b64", "appended", True, False),
                                     ("z_app_b6464", "appended", True, True)]:
    w = vtk.vtkXMLPolyDataWriter()
    w.SetInputData(m)
    w.SetFileName(d + "/vtk_" + name + ".vtp")
    if mode == "binary":
        w.SetDataModeToBinary()
    else:
        w.SetDataModeToAppended()
        w.SetEncodeAppendedData(encode)
    w.SetCompressorTypeToZLib()
    w.SetBlockSize(64)
    if header64:
        w.SetHeaderTypeToUInt64()
    assert w.Write() == 1
w = vtk.vtkXMLPolyDataWriter()
w.SetInputData(m)
w.SetFileName(d + "/vtk_lz4.vtp")
w.SetCompressorTypeToLZ4()
assert w.Write() == 1
for name, binary in [("old_ascii", False), ("old_bin", True)]:
    w = vtk.vtkPolyDataWriter()
    w.SetInputData(m)
    w.SetFileName(d + "/vtk_" + name + ".vtk")
    w.SetFileVersion(42)
    if binary:
        w.SetFileTypeToBinary()
    assert w.Write() == 1
"#;
    let out = Command::new(&py).args(["-c", script]).arg(&dir).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    for (name, tol) in [
        ("pv_raw.vtp", 0.0),
        ("pv_bin.vtk", 0.0),
        ("pv_ascii.vtp", 1e-15),
        ("pv_ascii.vtk", 1e-15),
        ("vtk_app_raw.vtp", 0.0),
        ("vtk_app_b64.vtp", 0.0),
        ("vtk_app_raw64.vtp", 0.0),
        ("vtk_app_b6464.vtp", 0.0),
        ("vtk_old_ascii.vtk", 1e-15),
        ("vtk_old_bin.vtk", 0.0),
        ("pv_zlib.vtp", 0.0),
        ("vtk_z_inline.vtp", 0.0),
        ("vtk_z_inline64.vtp", 0.0),
        ("vtk_z_app_raw.vtp", 0.0),
        ("vtk_z_app_b64.vtp", 0.0),
        ("vtk_z_app_b6464.vtp", 0.0),
    ] {
        let back = io::read_mesh(&dir.join(name)).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_close(&back, &d, tol);
    }
    let e = io::read_mesh(&dir.join("vtk_lz4.vtp")).unwrap_err().to_string();
    assert!(e.contains("vtkLZ4DataCompressor") && e.contains("vtk_lz4.vtp") && e.contains("zlib"), "{e}");
    // a compressed file whose header announces more data than its array holds is refused
    // before inflating (a zlib bomb cannot make the reader allocate)
    let zlib = std::fs::read(dir.join("pv_zlib.vtp")).unwrap();
    let text = String::from_utf8_lossy(&zlib);
    assert!(text.contains("vtkZLibDataCompressor"), "pyvista's default .vtp is zlib-compressed");
    let np = d.mesh.num_triangles();
    let inflated = text.replacen(&format!("NumberOfPolys=\"{np}\""), &format!("NumberOfPolys=\"{}\"", 1000 * np), 1);
    let e = io::vtp::parse(inflated.as_bytes()).unwrap_err().to_string();
    assert!(e.contains("bytes"), "{e}");
}

/// The stacked boxes cut at the top: cell 2's top face (the square `z = S`, area `S²`) is a crop
/// face, so the JSON's interfaces are 0–1 (`3S²`), 0–2 (`2S²`), 1–2 (`S²`) and 2–crop (`S²`),
/// and both volumes stay `S³/2` (the crop face closes cell 2).
fn cut_boxes() -> MeshData {
    let d = stacked_boxes();
    let top = S + SHIFT[2];
    let on_top = |t: &[u32; 3]| t.iter().all(|&v| (d.mesh.vertices()[v as usize][2] - top).abs() < 1e-12);
    let flags: Vec<bool> = d.mesh.materials().iter().zip(d.mesh.triangles()).map(|(m, t)| *m == [0, 2] && on_top(t)).collect();
    assert_eq!(flags.iter().filter(|&&f| f).count(), 2);
    let mesh = d.mesh.clone().with_crop_faces(&flags).unwrap();
    assert!(mesh.has_crop_faces() && mesh.validate().is_valid());
    MeshData { mesh, ..d }
}

#[test]
fn pyvista_reads_a_cut_mesh_with_its_crop_interface() {
    let Some(py) = python() else { return };
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("io_pyvista_cut");
    std::fs::create_dir_all(&dir).unwrap();
    let d = cut_boxes();
    let files: Vec<PathBuf> = ["cut.vtp", "cut.ply", "cut.vtk"].iter().map(|n| dir.join(n)).collect();
    for f in &files {
        io::write_mesh(f, &d).unwrap();
    }
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("comparisons/validate_export.py");
    let check = |json: &str| {
        let info = dir.join("info.json");
        std::fs::write(&info, json).unwrap();
        Command::new(&py).arg(&script).args(&files).arg(&info).output().unwrap()
    };
    let (vol, a) = (S * S * S / 2.0, S * S);
    let analytic = format!(
        r#"{{"cells": [{{"label": 1, "volume": {vol:?}}}, {{"label": 2, "volume": {vol:?}}}],
 "interfaces": [{{"labels": [0, 1], "area": {:?}}}, {{"labels": [0, 2], "area": {:?}}}, {{"labels": [1, 2], "area": {a:?}}},
                {{"labels": [2, 4294967295], "area": {a:?}, "crop": true}}]}}"#,
        3.0 * a,
        2.0 * a
    );
    let out = check(&analytic);
    assert!(out.status.success(), "{}\n{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    // `info --json`'s own document passes too, and names the crop interface as documented
    let summary = serde_json::to_value(mechatlas::summary::summarise(&d.mesh)).unwrap();
    let crop: Vec<&serde_json::Value> = summary["interfaces"].as_array().unwrap().iter().filter(|i| i["crop"] == true).collect();
    assert_eq!(crop.len(), 1);
    assert_eq!(crop[0]["labels"], serde_json::json!([2, 4294967295u32]));
    let out = check(&summary.to_string());
    assert!(out.status.success(), "{}\n{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    assert!(mechatlas::summary::summarise(&d.mesh).to_text().contains("2-crop"));
    // without the crop interface in the JSON the check fails: the flag is what it read
    let uncut = analytic.replace(r#", "crop": true"#, "").replace("4294967295", "0");
    assert!(!check(&uncut).status.success());
}

/// An atlas of a cut doublet: cell 2 touches the image border, so its pressure (both sides of
/// its triangles) is undetermined.
fn cut_doublet_atlas() -> mechatlas::atlas::Atlas {
    use mechatlas::geometry::MeshGeometry;
    use mechatlas::image::{LabelImage, phantoms};
    use mechatlas::inference::{InferenceRequest, infer};
    use mechatlas::mesher::{BorderMode, Mesher, dw::DwOptions, mesh_image_with_border};
    let ph = phantoms::symmetric_doublet([28, 28, 36], [1.0; 3], 8.0, 9.0).unwrap();
    // keep x < 30: cell 2 (x up to 17.5 + 4.5 + 8 = 30) is cut, cell 1 is not
    let shape = ph.image.shape();
    let keep = 29;
    let mut data = Vec::new();
    for z in 0..shape[0] {
        for y in 0..shape[1] {
            for x in 0..keep {
                data.push(ph.image.label(ph.image.index(z, y, x)));
            }
        }
    }
    let image = LabelImage::new(data, [shape[0], shape[1], keep], [1.0; 3]).unwrap();
    let meshed = mesh_image_with_border(&image, &Mesher::Dw(DwOptions::default()), BorderMode::Crop).unwrap();
    assert!(meshed.mesh.has_crop_faces());
    let geometry = MeshGeometry::new(&meshed.mesh);
    let request = InferenceRequest { stress: true, ..InferenceRequest::default() };
    let (report, _) = infer(&geometry, &request).unwrap();
    mechatlas::atlas::Atlas::from_report(&meshed.mesh, &report).with_length_unit("µm")
}

#[test]
fn atlas_fields_are_nan_where_undetermined_with_integer_flags_and_records() {
    use mechatlas::atlas::{self, Atlas};
    let atlas = cut_doublet_atlas();
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("io_pyvista_atlas");
    std::fs::create_dir_all(&dir).unwrap();
    let mats = atlas.mesh.mesh.materials().to_vec();
    for name in ["atlas.vtp", "atlas.vtk", "atlas.ply"] {
        let path = dir.join(name);
        atlas.write(&path).unwrap();
        let back = Atlas::read(&path).unwrap();
        // our reader: the same values (NaN where undetermined), UInt8 flags, the records
        let b = back.triangle_field(atlas::PRESSURE_B).unwrap();
        let flags = back.mesh.triangle_fields.iter().find(|f| f.name == "pressure_b_determined").unwrap();
        assert_eq!(flags.value_type, io::FieldType::UInt8, "{name}");
        for (t, m) in mats.iter().enumerate() {
            // side b is the cut cell 2, or the outside of the image on a crop face
            let undetermined = m[1] == 2 || m[1] == mechatlas::core::OUTSIDE_IMAGE;
            assert_eq!(b[t].is_nan(), undetermined, "{name}: triangle {t} {m:?}");
            assert_eq!(flags.values[t] == 0.0, undetermined, "{name}");
        }
        assert_eq!(back.record(atlas::META_TENSION_METHOD), Some("yd"), "{name}");
        assert_eq!(back.record(atlas::META_PRESSURE_METHOD), Some("variational"), "{name}");
        assert_eq!(back.record(atlas::META_LENGTH_UNIT), Some("µm"), "{name}");
        assert_eq!(back.record(atlas::META_PRESSURE_UNIT), Some("tension / µm"), "{name}");
        assert!(back.record(atlas::META_TENSION_UNIT).is_some_and(|u| u.starts_with("relative")), "{name}");
        assert_eq!(back.cell_pressures().unwrap().iter().map(|c| c.0).collect::<Vec<_>>(), vec![1], "{name}: only the uncut cell");
    }
    // an independent reader: VTK through pyvista sees NaN, integer flags and the field data
    let Some(py) = python() else { return };
    let script = r#"
import sys, numpy as np, pyvista as pv
d = sys.argv[1]
for name in ["atlas.vtp", "atlas.vtk"]:
    m = pv.read(d + "/" + name)
    flag = np.asarray(m.cell_data["pressure_b_determined"])
    assert flag.dtype == np.uint8, (name, flag.dtype)
    assert np.asarray(m.cell_data["label_a"]).dtype == np.int32
    p = np.asarray(m.cell_data["pressure_b"])
    assert p.dtype == np.float64
    assert np.array_equal(np.isnan(p), flag == 0), name
    assert (flag == 0).any() and (flag == 1).any(), name
    assert np.array_equal(np.asarray(m.cell_data["crop_face"]) != 0, np.asarray(m.cell_data["crop_face"]) == 1)
s = pv.read(d + "/atlas_stress.vtp")
assert np.asarray(s.point_data["label"]).dtype == np.int32
m = pv.read(d + "/atlas.vtp")
assert str(m.field_data["tension_method"][0]) == "yd", m.field_data["tension_method"]
assert str(m.field_data["length_unit"][0]) == "µm"
assert str(s.field_data["stress_unit"][0]) == "tension / µm"
print("ok")
"#;
    let out = Command::new(&py).args(["-c", script]).arg(&dir).output().unwrap();
    assert!(out.status.success(), "{}\n{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
}
