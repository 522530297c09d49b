//! Mesh I/O: round trips in every format, readers of foreign layouts (hand-written files and
//! the peers' fixtures), the label-order normalisation of `.rec`, and malformed input.
//!
//! Independent truths: the test meshes are built here with their orientation checked by cross
//! products against known cell centroids; foreign files are written by hand (base64 strings
//! produced by Python's `base64` module, binary layouts packed here byte by byte); fixture
//! numbers were read with Python's `struct` module from the fixture files.

mod common;
use common::vtk_written::{VTK_WRITTEN_51_ASCII_VTK, VTK_WRITTEN_APPENDED_B64_VTP};
use std::path::{Path, PathBuf};

use mechatlas::core::vector::{cross, dot, sub};
use mechatlas::io::{self, Field, FieldType, IoError, MeshData, MeshFormat};
use mechatlas::mesh::{MeshError, MultiMaterialMesh};


/// Two tetrahedra glued on the face (0,1,2) in z = 0: cell 1 above (apex 3), cell 2 below
/// (apex 4). Returns vertices, triangles (wound so the normal points into the cell named
/// second), pairs, and the two cell centroids.
fn two_tets() -> (Vec<[f64; 3]>, Vec<[u32; 3]>, Vec<[u32; 2]>, [[f64; 3]; 2]) {
    let v = vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.2, 0.3, 1.0], [0.3, 0.2, -1.0]];
    let centroid = |ids: [usize; 4]| {
        let mut c = [0.0; 3];
        for i in ids {
            for k in 0..3 {
                c[k] += v[i][k] / 4.0;
            }
        }
        c
    };
    let cents = [centroid([0, 1, 2, 3]), centroid([0, 1, 2, 4])];
    let raw: [([u32; 3], [u32; 2]); 7] = [
        ([0, 1, 3], [0, 1]),
        ([1, 2, 3], [0, 1]),
        ([2, 0, 3], [0, 1]),
        ([0, 1, 2], [1, 2]),
        ([0, 1, 4], [0, 2]),
        ([1, 2, 4], [0, 2]),
        ([2, 0, 4], [0, 2]),
    ];
    let mut tris = Vec::new();
    let mut mats = Vec::new();
    for (mut t, m) in raw {
        let p = t.map(|i| v[i as usize]);
        let n = cross(sub(p[1], p[0]), sub(p[2], p[0]));
        let mid = [(p[0][0] + p[1][0] + p[2][0]) / 3.0, (p[0][1] + p[1][1] + p[2][1]) / 3.0, (p[0][2] + p[1][2] + p[2][2]) / 3.0];
        if dot(n, sub(cents[m[1] as usize - 1], mid)) < 0.0 {
            t.swap(1, 2);
        }
        tris.push(t);
        mats.push(m);
    }
    (v, tris, mats, cents)
}

/// Awkward but exactly representable values (subnormal, huge, negative, non-terminating decimals).
fn value(i: usize) -> f64 {
    match i % 5 {
        0 => 0.1 * i as f64 + 1e-17,
        1 => -(i as f64) / 3.0,
        2 => 5e-324 * (i + 1) as f64,
        3 => 1.7e300 / (i + 1) as f64,
        _ => std::f64::consts::PI * i as f64,
    }
}

fn field(name: &str, components: usize, count: usize, seed: usize) -> Field {
    Field::new(name, components, (0..components * count).map(|i| value(i + seed)).collect())
}

fn sample() -> MeshData {
    let (v, t, m, _) = two_tets();
    let mesh = MultiMaterialMesh::new(v, t, m).unwrap();
    let (nv, nt) = (mesh.num_vertices(), mesh.num_triangles());
    // integer fields (a 0/1 flag, signed counts) and metadata records round-trip with their
    // types in every format that carries fields
    let flag = Field::flags("determined", (0..nt).map(|t| t % 3 != 0));
    let count = Field::new("count", 1, (0..nt).map(|t| t as f64 * 1000.0 - 2500.0).collect()).stored_as(FieldType::Int32);
    MeshData {
        point_fields: vec![field("temperature", 1, nv, 1), field("displacement", 3, nv, 7)],
        triangle_fields: vec![field("tension", 1, nt, 3), field("normal", 3, nt, 11), flag, count, field("stress", 9, nt, 13), field("pair", 2, nt, 17)],
        metadata: vec![("tension_method".into(), "yd".into()), ("length_unit".into(), "µm".into()), ("pressure_unit".into(), "tension / µm".into())],
        mesh,
    }
}

fn tmp(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("io_formats");
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

fn without_fields(d: &MeshData) -> MeshData {
    MeshData::from_mesh(d.mesh.clone())
}

#[test]
fn round_trip_vtk_legacy_is_exact() {
    let d = sample();
    let mut buf = Vec::new();
    io::write_vtk_legacy(&mut buf, &d).unwrap();
    let back = io::read_vtk_legacy(buf.as_slice()).unwrap();
    assert_eq!(back, d);
}

#[test]
fn round_trip_vtp_is_exact() {
    let d = sample();
    let mut buf = Vec::new();
    io::write_vtp(&mut buf, &d).unwrap();
    assert!(std::str::from_utf8(&buf).is_ok(), "the .vtp is pure text (inline base64)");
    assert_eq!(io::read_vtp(buf.as_slice()).unwrap(), d);
}

#[test]
fn round_trip_ply_is_exact() {
    let d = sample();
    let mut buf = Vec::new();
    io::write_ply(&mut buf, &d).unwrap();
    assert_eq!(io::read_ply(buf.as_slice()).unwrap(), d);
}

#[test]
fn round_trip_rec_binary_and_text_are_exact() {
    let d = sample();
    let mut bin = Vec::new();
    io::write_rec_binary(&mut bin, &d).unwrap();
    // the layout: u64 N, N×3 f64, u64 M, M×(3 i64 + 2 i32)
    assert_eq!(bin.len(), 8 + 5 * 24 + 8 + 7 * 32);
    assert_eq!(io::read_rec(bin.as_slice()).unwrap(), without_fields(&d));
    let mut text = Vec::new();
    io::write_rec_text(&mut text, &d).unwrap();
    let s = String::from_utf8(text.clone()).unwrap();
    let lines: Vec<&str> = s.lines().collect();
    assert_eq!(lines.len(), 1 + 5 + 1 + 7);
    assert_eq!(lines[0], "5");
    assert_eq!(lines[6], "7");
    assert_eq!(lines[7].split_whitespace().count(), 5);
    assert_eq!(io::read_rec(text.as_slice()).unwrap(), without_fields(&d));
}

#[test]
fn empty_mesh_round_trips_in_every_format() {
    let d = MeshData::from_mesh(MultiMaterialMesh::new(Vec::new(), Vec::new(), Vec::new()).unwrap());
    type W = fn(&mut Vec<u8>, &MeshData) -> Result<(), IoError>;
    type R = fn(&[u8]) -> Result<MeshData, IoError>;
    let cases: [(&str, W, R); 5] = [
        ("vtk", |w, d| io::write_vtk_legacy(w, d), io::vtk_legacy::parse),
        ("vtp", |w, d| io::write_vtp(w, d), io::vtp::parse),
        ("ply", |w, d| io::write_ply(w, d), io::ply::parse),
        ("rec", |w, d| io::write_rec_binary(w, d), io::rec::parse),
        ("arec", |w, d| io::write_rec_text(w, d), io::rec::parse),
    ];
    for (name, write, read) in cases {
        let mut buf = Vec::new();
        write(&mut buf, &d).unwrap();
        assert_eq!(read(&buf).unwrap_or_else(|e| panic!("{name}: {e}")), d, "{name}");
    }
}

#[test]
fn text_rec_with_python_float_spellings() {
    // Python's str(float): `1e-05`, `-0.0`, `2.5e+20`, `0.1`; integers as numpy prints them
    let text = "3\n0.1 1e-05 -0.0\n2.5e+20 0.0 1.0\n-3.0 0.5 1e+16\n1\n0 1 2 4 3\n";
    let d = io::rec::parse(text.as_bytes()).unwrap();
    assert_eq!(d.mesh.vertices(), &[[0.1, 1e-5, -0.0], [2.5e20, 0.0, 1.0], [-3.0, 0.5, 1e16]]);
    // the pair (4, 3) becomes (3, 4) with the winding swapped
    assert_eq!(d.mesh.materials(), &[[3, 4]]);
    assert_eq!(d.mesh.triangles(), &[[0, 2, 1]]);
    // without the final newline
    assert_eq!(io::rec::parse(text.trim_end().as_bytes()).unwrap(), d);
    let ply = "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nproperty int label_a\nproperty int label_b\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2 0 1";
    assert_eq!(io::ply::parse(ply.as_bytes()).unwrap().mesh.num_triangles(), 1);
}

#[test]
fn path_functions_choose_the_format_by_extension_and_content() {
    let d = sample();
    for (name, format) in [
        ("m.vtk", MeshFormat::VtkLegacy),
        ("m.vtp", MeshFormat::Vtp),
        ("m.PLY", MeshFormat::Ply),
        ("m.rec", MeshFormat::RecBinary),
        ("m.arec", MeshFormat::RecText),
        ("m.txt.rec", MeshFormat::RecText),
    ] {
        let p = tmp(name);
        assert_eq!(MeshFormat::from_path(&p).unwrap(), format);
        io::write_mesh(&p, &d).unwrap();
        let back = io::read_mesh(&p).unwrap();
        let expected = if matches!(format, MeshFormat::RecBinary | MeshFormat::RecText) { without_fields(&d) } else { d.clone() };
        assert_eq!(back, expected, "{name}");
        let bytes = std::fs::read(&p).unwrap();
        assert_eq!(io::rec::is_text_rec(&bytes), format == MeshFormat::RecText, "{name}");
    }
    // a text .rec under the binary extension is still read (content decides)
    let p = tmp("text_content.rec");
    io::write_mesh_as(&p, &d, MeshFormat::RecText).unwrap();
    assert_eq!(io::read_mesh(&p).unwrap(), without_fields(&d));
    assert!(matches!(MeshFormat::from_path(Path::new("m.obj")), Err(IoError::UnknownFormat { .. })));
}

#[test]
fn points_vtp_carries_tensor_and_vector_fields() {
    let pts = vec![[0.5, 1.0, -2.0], [3.0, 1e-9, 7.25], [1.0 / 3.0, 2.0, 0.0]];
    let fields = vec![field("stress", 9, 3, 2), field("axis", 3, 3, 5), field("pressure", 1, 3, 9)];
    let p = tmp("points.vtp");
    io::write_points_vtp(&p, &pts, &fields, &[]).unwrap();
    let back = io::read_mesh(&p).unwrap();
    assert_eq!(back.mesh.vertices(), pts.as_slice());
    assert_eq!(back.mesh.num_triangles(), 0);
    assert_eq!(back.point_fields, fields);
    let text = std::fs::read_to_string(&p).unwrap();
    assert!(text.contains("NumberOfVerts=\"3\""));
    // a field of the wrong length is refused
    let bad = vec![Field::new("short", 3, vec![1.0; 8])];
    let e = io::write_points_vtp(&p, &pts, &bad, &[]).unwrap_err();
    assert!(matches!(e.kind(), IoError::InvalidField { .. }) && e.to_string().contains("points.vtp"), "{e}");
    // the refused write left the earlier file intact
    assert_eq!(io::read_mesh(&p).unwrap().point_fields, fields);
}

#[test]
fn writers_refuse_invalid_fields() {
    let mut d = sample();
    d.triangle_fields.push(Field::new("label_a", 1, vec![0.0; 7]));
    let mut buf = Vec::new();
    assert!(matches!(io::write_vtp(&mut buf, &d), Err(IoError::InvalidField { .. })));
    let mut d = sample();
    d.point_fields[0].values.pop();
    assert!(matches!(io::write_vtk_legacy(&mut buf, &d), Err(IoError::InvalidField { .. })));
    let mut d = sample();
    d.triangle_fields[0].name = "two words".into();
    assert!(matches!(io::write_ply(&mut buf, &d), Err(IoError::InvalidField { .. })));
    // VTK legacy encodes the space
    let mut out = Vec::new();
    io::write_vtk_legacy(&mut out, &d).unwrap();
    assert_eq!(io::read_vtk_legacy(out.as_slice()).unwrap().triangle_fields[0].name, "two words");
    // metadata: keys are words, values one line without `;`; the VTK legacy title holds 255
    // bytes, VTP has no limit
    for (key, value) in [("two words", "x"), ("k", "a;b"), ("k", "line\nbreak")] {
        let mut d = sample();
        d.metadata = vec![(key.into(), value.into())];
        assert!(matches!(io::write_vtp(&mut buf, &d), Err(IoError::InvalidMetadata { .. })), "{key:?} = {value:?}");
    }
    let mut d = sample();
    d.metadata = vec![("long".into(), "x".repeat(200))];
    let e = io::write_vtk_legacy(&mut buf, &d).unwrap_err();
    assert!(matches!(e, IoError::InvalidMetadata { .. }) && e.to_string().contains(".vtp"), "{e}");
    let mut vtp = Vec::new();
    io::write_vtp(&mut vtp, &d).unwrap();
    assert_eq!(io::vtp::parse(&vtp).unwrap().metadata, d.metadata);
    // an integer field refuses a value its type cannot hold
    let mut d = sample();
    d.triangle_fields[2].values[0] = 0.5;
    assert!(matches!(io::write_ply(&mut buf, &d), Err(IoError::InvalidField { .. })));
}

// ---------- .rec written by hand, labels reversed ----------

/// The binary `.rec` of `two_tets` with every pair given as (larger, smaller) and the winding
/// reversed to match, as the peers write it (a normal from the first label into the second).
fn reversed_rec_binary() -> Vec<u8> {
    let (v, t, m, _) = two_tets();
    let mut b = Vec::new();
    b.extend_from_slice(&(v.len() as u64).to_le_bytes());
    for p in &v {
        for x in p {
            b.extend_from_slice(&x.to_le_bytes());
        }
    }
    b.extend_from_slice(&(t.len() as u64).to_le_bytes());
    for (tri, mat) in t.iter().zip(&m) {
        for i in [tri[0], tri[2], tri[1]] {
            b.extend_from_slice(&(i as i64).to_le_bytes());
        }
        for l in [mat[1], mat[0]] {
            b.extend_from_slice(&(l as i32).to_le_bytes());
        }
    }
    b
}

fn assert_normals_point_into_larger_label(d: &MeshData) {
    let (_, _, _, cents) = two_tets();
    let mesh = &d.mesh;
    for (t, m) in mesh.triangles().iter().zip(mesh.materials()) {
        assert!(m[0] < m[1]);
        let p = t.map(|i| mesh.vertices()[i as usize]);
        let n = cross(sub(p[1], p[0]), sub(p[2], p[0]));
        // every pair's larger label is a cell: the normal points toward its centroid
        assert!(dot(n, sub(cents[m[1] as usize - 1], p[0])) > 0.0, "triangle {t:?} {m:?}");
    }
    assert!(mesh.validate().is_valid(), "{:?}", mesh.validate());
}

#[test]
fn rec_with_reversed_labels_is_normalised() {
    let d = io::read_rec(reversed_rec_binary().as_slice()).unwrap();
    assert_normals_point_into_larger_label(&d);
    let (v, t, m, _) = two_tets();
    assert_eq!(d.mesh, MultiMaterialMesh::new(v.clone(), t.clone(), m.clone()).unwrap());
    // the same in the text layout, written line by line as the peers do
    let mut s = format!("{}\n", v.len());
    for p in &v {
        s += &format!("{} {} {}\n", p[0], p[1], p[2]);
    }
    s += &format!("{}\n", t.len());
    for (tri, mat) in t.iter().zip(&m) {
        s += &format!("{} {} {} {} {}\n", tri[0], tri[2], tri[1], mat[1], mat[0]);
    }
    s += "# rec-appendix 1\n# spacing = 1 1 1\n";
    let d = io::read_rec(s.as_bytes()).unwrap();
    assert_normals_point_into_larger_label(&d);
}

// ---------- malformed input ----------

fn inner(e: &IoError) -> &IoError {
    e.kind()
}

#[test]
fn truncated_binary_rec_is_an_error_at_every_length() {
    let b = reversed_rec_binary();
    for len in 0..b.len() {
        let e = io::rec::parse(&b[..len]).expect_err(&format!("prefix of {len} bytes"));
        assert!(e.to_string().contains("truncated") || e.to_string().contains("empty") || e.to_string().contains("count"), "{len}: {e}");
    }
}

#[test]
fn wrong_counts_are_errors_without_allocation() {
    let b = reversed_rec_binary();
    // huge vertex count
    let mut c = b.clone();
    c[..8].copy_from_slice(&u64::MAX.to_le_bytes());
    let e = io::rec::parse(&c).unwrap_err();
    assert!(e.to_string().contains("vertex count"), "{e}");
    // huge triangle count
    let mut c = b.clone();
    let at = 8 + 5 * 24;
    c[at..at + 8].copy_from_slice(&(1u64 << 60).to_le_bytes());
    assert!(io::rec::parse(&c).unwrap_err().to_string().contains("triangle count"));
    // one triangle too few announced: the last record is left over
    let mut c = b.clone();
    c[at..at + 8].copy_from_slice(&6u64.to_le_bytes());
    assert!(io::rec::parse(&c).unwrap_err().to_string().contains("count is wrong"));
    // one vertex too few: everything shifts, and the parse fails (whatever the first symptom)
    let mut c = b.clone();
    c[..8].copy_from_slice(&4u64.to_le_bytes());
    assert!(io::rec::parse(&c).is_err());
    // text: a count larger than the lines
    assert!(io::rec::parse(b"1000000000000\n0 0 0\n").unwrap_err().to_string().contains("vertex count"));
    // PLY and VTK headers with absurd counts
    let ply = b"ply\nformat binary_little_endian 1.0\nelement vertex 4000000000000\nproperty double x\nproperty double y\nproperty double z\nend_header\n";
    assert!(io::ply::parse(ply).unwrap_err().to_string().contains("count"));
    let vtk = b"# vtk DataFile Version 3.0\nx\nBINARY\nDATASET POLYDATA\nPOINTS 999999999999 double\n\0\0\0";
    assert!(io::vtk_legacy::parse(vtk).unwrap_err().to_string().contains("count"));
    let vtp = br#"<VTKFile type="PolyData"><PolyData><Piece NumberOfPoints="99999999999999" NumberOfPolys="1"></Piece></PolyData></VTKFile>"#;
    assert!(io::vtp::parse(vtp).is_err());
}

/// Replaces the little-endian 8 bytes at `at`.
fn patch(b: &[u8], at: usize, bytes: [u8; 8]) -> Vec<u8> {
    let mut c = b.to_vec();
    c[at..at + 8].copy_from_slice(&bytes);
    c
}

#[test]
fn bad_vertices_and_triangles_are_mesh_errors() {
    let b = reversed_rec_binary();
    let tri0 = 8 + 5 * 24 + 8;
    let cases: Vec<(Vec<u8>, &str)> = vec![
        (patch(&b, 8 + 24 + 8, f64::NAN.to_le_bytes()), "nan"),
        (patch(&b, tri0, 5i64.to_le_bytes()), "range"),
        (patch(&b, tri0, (-1i64).to_le_bytes()), "negative"),
        (patch(&b, tri0, 1i64.to_le_bytes()), "repeat"),
    ];
    // triangle 0 was written as [0, 3, 1] (reversed [0, 1, 3]); index 1 repeats its last vertex
    for (bytes, what) in cases {
        let e = io::rec::parse(&bytes).unwrap_err();
        match (what, inner(&e)) {
            ("nan", IoError::Mesh(MeshError::NonFiniteVertex { vertex: 1, .. })) => {}
            ("range", IoError::Mesh(MeshError::IndexOutOfRange { triangle: 0, index: 5, vertices: 5 })) => {}
            ("negative", IoError::Malformed { .. }) => {}
            ("repeat", IoError::Mesh(MeshError::RepeatedVertex { triangle: 0, .. })) => {}
            _ => panic!("{what}: unexpected error {e:?}"),
        }
    }
    // through a path, the error names the file
    let p = tmp("nan.rec");
    std::fs::write(&p, patch(&b, 8, f64::NAN.to_le_bytes())).unwrap();
    let msg = io::read_mesh(&p).unwrap_err().to_string();
    assert!(msg.contains("nan.rec") && msg.contains("non-finite"), "{msg}");
}

#[test]
fn bad_input_in_every_format_is_a_clear_error() {
    // NaN coordinate, ASCII VTK
    let vtk = "# vtk DataFile Version 3.0\nt\nASCII\nDATASET POLYDATA\nPOINTS 3 float\n0 0 0 1 0 0 nan 1 0\nPOLYGONS 1 4\n3 0 1 2\nCELL_DATA 1\nSCALARS label_a int 1\nLOOKUP_TABLE default\n0\nSCALARS label_b int 1\nLOOKUP_TABLE default\n1\n";
    assert!(matches!(inner(&io::vtk_legacy::parse(vtk.as_bytes()).unwrap_err()), IoError::Mesh(MeshError::NonFiniteVertex { vertex: 2, .. })));
    // repeated vertex
    let v2 = vtk.replace("nan", "0").replace("3 0 1 2", "3 0 1 1");
    assert!(matches!(inner(&io::vtk_legacy::parse(v2.as_bytes()).unwrap_err()), IoError::Mesh(MeshError::RepeatedVertex { .. })));
    // out-of-range index
    let v3 = vtk.replace("nan", "0").replace("3 0 1 2", "3 0 1 3");
    assert!(matches!(inner(&io::vtk_legacy::parse(v3.as_bytes()).unwrap_err()), IoError::Mesh(MeshError::IndexOutOfRange { index: 3, .. })));
    // missing labels
    let v4 = vtk.replace("nan", "0").replace("label_a", "tension").replace("label_b", "other");
    assert!(io::vtk_legacy::parse(v4.as_bytes()).unwrap_err().to_string().contains("no material labels"));
    // a quad
    let v5 = vtk.replace("nan", "0").replace("POLYGONS 1 4\n3 0 1 2", "POLYGONS 1 5\n4 0 1 2 0");
    assert!(matches!(io::vtk_legacy::parse(v5.as_bytes()).unwrap_err(), IoError::Unsupported { .. }));
    // PLY: out-of-range index, ascii
    let ply = "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nproperty int label_a\nproperty int label_b\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 7 0 1\n";
    assert!(matches!(io::ply::parse(ply.as_bytes()).unwrap_err(), IoError::Mesh(MeshError::IndexOutOfRange { index: 7, .. })));
    // PLY truncated body
    assert!(io::ply::parse(&ply.as_bytes()[..ply.len() - 6]).unwrap_err().to_string().contains("truncated"));
    // PLY negative label
    let p2 = ply.replace("3 0 1 7 0 1", "3 0 1 2 -1 1");
    assert!(io::ply::parse(p2.as_bytes()).unwrap_err().to_string().contains("label"));
    // VTP, zlib: the point (1, 2, 3) as one block (header: 1 block of 32768 bytes, last 12,
    // compressed 18), made with Python's zlib
    let vtp = r#"<?xml version="1.0"?><VTKFile type="PolyData" compressor="vtkZLibDataCompressor"><PolyData><Piece NumberOfPoints="1"><Points><DataArray type="Float32" NumberOfComponents="3" format="binary">AQAAAACAAAAMAAAAEgAAAA==eJxjYGiwZ2BgcAAiBwAJQwGA</DataArray></Points></Piece></PolyData></VTKFile>"#;
    assert_eq!(io::vtp::parse(vtp.as_bytes()).unwrap().mesh.vertices(), &[[1.0, 2.0, 3.0]]);
    // a compressed size beyond the data present, a corrupt block, another compressor
    let short = vtp.replace("AQAAAACAAAAMAAAAEgAAAA==", "AQAAAACAAAAMAAAAEwAAAA==");
    let msg = io::vtp::parse(short.as_bytes()).unwrap_err().to_string();
    assert!(msg.contains("more bytes than the file holds"), "{msg}");
    let corrupt = vtp.replace("eJxjYGiwZ2BgcAAiBwAJQwGA", "eJxjYGiwZ2BgcAAiBwAJQwGB");
    let msg = io::vtp::parse(corrupt.as_bytes()).unwrap_err().to_string();
    assert!(msg.contains("does not inflate"), "{msg}");
    let lz4 = vtp.replace("vtkZLibDataCompressor", "vtkLZ4DataCompressor");
    let msg = io::vtp::parse(lz4.as_bytes()).unwrap_err().to_string();
    assert!(msg.contains("vtkLZ4DataCompressor") && msg.contains("zlib"), "{msg}");
    // a header announcing more uncompressed bytes than the array holds: refused before inflating
    let big = vtp.replace("AQAAAACAAAAMAAAAEgAAAA==", "AQAAAAAAAAEAAAABEgAAAA==");
    let msg = io::vtp::parse(big.as_bytes()).unwrap_err().to_string();
    assert!(msg.contains("more than the 12 it should hold"), "{msg}");
    // VTP: not PolyData
    let vtu = r#"<VTKFile type="UnstructuredGrid"></VTKFile>"#;
    assert!(matches!(io::vtp::parse(vtu.as_bytes()).unwrap_err(), IoError::Unsupported { .. }));
}

// ---------- foreign layouts, written by hand ----------

/// Unit tetrahedron, cell 1, wound with normals pointing inward (from 0 into 1).
const TET_TRIS: [[u32; 3]; 4] = [[0, 1, 2], [0, 3, 1], [0, 2, 3], [1, 3, 2]];
const TET_POINTS: [[f64; 3]; 4] = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];

fn assert_unit_tet(d: &MeshData) {
    assert_eq!(d.mesh.vertices(), &TET_POINTS);
    assert_eq!(d.mesh.triangles(), &TET_TRIS);
    assert_eq!(d.mesh.materials(), &[[0, 1]; 4]);
    assert!(d.mesh.validate().is_valid());
}

#[test]
fn vtk_legacy_ascii_old_layout_and_51_layout_with_meshio_labels() {
    let old = "# vtk DataFile Version 2.0\ntet\nASCII\nDATASET POLYDATA\nPOINTS 4 float\n0 0 0  1 0 0\n0 1 0  0 0 1\nPOLYGONS 4 16\n3 0 1 2\n3 0 3 1\n3 0 2 3\n3 1 3 2\nCELL_DATA 4\nSCALARS label_b int\nLOOKUP_TABLE default\n1 1 1 1\nSCALARS label_a unsigned_char 1\nLOOKUP_TABLE default\n0 0 0 0\nNORMALS n float\n0 0 1 0 1 0 1 0 0 -1 -1 -1\nPOINT_DATA 4\nSCALARS h double 1\nLOOKUP_TABLE default\n0.5 1.5 2.5 3.5\n";
    let d = io::vtk_legacy::parse(old.as_bytes()).unwrap();
    assert_unit_tet(&d);
    assert_eq!(d.triangle_fields, vec![Field::new("n", 3, vec![0., 0., 1., 0., 1., 0., 1., 0., 0., -1., -1., -1.])]);
    assert_eq!(d.point_fields, vec![Field::new("h", 1, vec![0.5, 1.5, 2.5, 3.5])]);

    let new = "# vtk DataFile Version 5.1\nwritten by hand\nASCII\nDATASET UNSTRUCTURED_GRID\nPOINTS 4 double\n0 0 0 1 0 0 0 1 0 0 0 1\nCELLS 5 12\nOFFSETS vtktypeint64\n0 3 6 9 12\nCONNECTIVITY vtktypeint64\n0 1 2 0 3 1 0 2 3 1 3 2\nCELL_TYPES 4\n5 5 5 5\nCELL_DATA 4\nFIELD FieldData 3\nlabel1 1 4 vtktypeuint64\n0 0 0 0\nMETADATA\nINFORMATION 0\n\nlabel2 1 4 vtktypeuint64\n1 1 1 1\nweird%20name 2 4 float\n1 2 3 4 5 6 7 8\n";
    let d = io::vtk_legacy::parse(new.as_bytes()).unwrap();
    assert_unit_tet(&d);
    assert_eq!(d.triangle_fields, vec![Field::new("weird name", 2, vec![1., 2., 3., 4., 5., 6., 7., 8.])]);

    // one 2-component label array, binary 5.1 layout, big-endian, built here byte by byte
    let mut b = b"# vtk DataFile Version 5.1\nx\nBINARY\nDATASET POLYDATA\nPOINTS 4 float\n".to_vec();
    for p in TET_POINTS.iter().flatten() {
        b.extend_from_slice(&(*p as f32).to_be_bytes());
    }
    b.extend_from_slice(b"\nPOLYGONS 5 12\nOFFSETS vtktypeint64\n");
    for o in [0i64, 3, 6, 9, 12] {
        b.extend_from_slice(&o.to_be_bytes());
    }
    b.extend_from_slice(b"\nCONNECTIVITY vtktypeint64\n");
    for i in TET_TRIS.iter().flatten() {
        b.extend_from_slice(&(*i as i64).to_be_bytes());
    }
    b.extend_from_slice(b"\nCELL_DATA 4\nFIELD FieldData 1\nmaterials 2 4 int\n");
    for _ in 0..4 {
        b.extend_from_slice(&1i32.to_be_bytes());
        b.extend_from_slice(&0i32.to_be_bytes());
    }
    b.push(b'\n');
    let d = io::vtk_legacy::parse(&b).unwrap();
    // pairs given as (1, 0): normalised to (0, 1) with the winding swapped
    assert_eq!(d.mesh.materials(), &[[0, 1]; 4]);
    assert_eq!(d.mesh.triangles(), &TET_TRIS.map(|t| [t[0], t[2], t[1]]));
}


#[test]
fn files_written_by_vtk_itself() {
    assert_unit_tet(&io::vtp::parse(VTK_WRITTEN_APPENDED_B64_VTP.as_bytes()).unwrap());
    assert_unit_tet(&io::vtk_legacy::parse(VTK_WRITTEN_51_ASCII_VTK.as_bytes()).unwrap());
}

#[test]
fn vtp_ascii_inline_uint32_binary_and_appended_raw() {
    // Points: Float32, base64 of (UInt32 byte count + data) as one stream (Python base64).
    // materials: UInt8 × 2, header and data base64-encoded separately.
    let vtp = r#"<?xml version="1.0"?>
<!-- hand-written -->
<VTKFile type="PolyData" version="0.1" byte_order="LittleEndian">
  <PolyData>
    <Piece NumberOfPoints="4" NumberOfPolys="4">
      <CellData>
        <DataArray type="UInt8" Name="materials" NumberOfComponents="2" format="binary">CAAAAA==AAEAAQABAAE=</DataArray>
        <DataArray type="Float64" Name="g &amp; h" format="ascii">1.5 2.5
          3.5 4.5</DataArray>
      </CellData>
      <Points>
        <DataArray type="Float32" NumberOfComponents="3" format="binary">
          MAAAAAAAAAAAAAAAAAAAAAAAgD8AAAAAAAAAAAAAAAAAAIA/AAAAAAAAAAAAAAAAAACAPw==
        </DataArray>
      </Points>
      <Polys>
        <DataArray type="Int32" Name="connectivity" format="ascii">0 1 2 0 3 1 0 2 3 1 3 2</DataArray>
        <DataArray type="Int32" Name="offsets" format="ascii">3 6 9 12</DataArray>
      </Polys>
    </Piece>
  </PolyData>
</VTKFile>
"#;
    let d = io::vtp::parse(vtp.as_bytes()).unwrap();
    assert_unit_tet(&d);
    assert_eq!(d.triangle_fields, vec![Field::new("g & h", 1, vec![1.5, 2.5, 3.5, 4.5])]);

    // Big-endian, UInt64 header, inline Float64 points (Python base64), labels ascii
    let be = vtp
        .replace(r#"byte_order="LittleEndian""#, r#"byte_order="BigEndian" header_type="UInt64""#)
        .replace(r#"type="Float32""#, r#"type="Float64""#)
        .replace(
            "MAAAAAAAAAAAAAAAAAAAAAAAgD8AAAAAAAAAAAAAAAAAAIA/AAAAAAAAAAAAAAAAAACAPw==",
            "AAAAAAAAAGAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAA/8AAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAD/wAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAP/AAAAAAAAA=",
        )
        .replace(r#"<DataArray type="UInt8" Name="materials" NumberOfComponents="2" format="binary">CAAAAA==AAEAAQABAAE=</DataArray>"#, r#"<DataArray type="Int32" Name="label1" format="ascii">0 0 0 0</DataArray><DataArray type="Int32" Name="label2" format="ascii">1 1 1 1</DataArray>"#);
    let d = io::vtp::parse(be.as_bytes()).unwrap();
    assert_unit_tet(&d);

    // Appended raw, UInt32 headers, little-endian, packed here
    let mut app = Vec::new();
    let mut offsets = Vec::new();
    let mut block = |data: Vec<u8>| {
        offsets.push(app.len());
        app.extend_from_slice(&(data.len() as u32).to_le_bytes());
        app.extend_from_slice(&data);
    };
    block(TET_POINTS.iter().flatten().flat_map(|x| x.to_le_bytes()).collect());
    block(TET_TRIS.iter().flatten().flat_map(|&i| (i as i64).to_le_bytes()).collect());
    block([3i64, 6, 9, 12].iter().flat_map(|o| o.to_le_bytes()).collect());
    block([0i32; 4].iter().flat_map(|l| l.to_le_bytes()).collect());
    block([1i32; 4].iter().flat_map(|l| l.to_le_bytes()).collect());
    let head = format!(
        r#"<VTKFile type="PolyData" version="1.0" byte_order="LittleEndian">
<PolyData><Piece NumberOfPoints="4" NumberOfPolys="4">
<CellData><DataArray type="Int32" Name="label_a" format="appended" offset="{3}"/><DataArray type="Int32" Name="label_b" format="appended" offset="{4}"/></CellData>
<Points><DataArray type="Float64" NumberOfComponents="3" format="appended" offset="{0}"/></Points>
<Polys><DataArray type="Int64" Name="connectivity" format="appended" offset="{1}"/><DataArray type="Int64" Name="offsets" format="appended" offset="{2}"/></Polys>
</Piece></PolyData>
<AppendedData encoding="raw">
 _"#,
        offsets[0], offsets[1], offsets[2], offsets[3], offsets[4]
    );
    let mut file = head.into_bytes();
    file.extend_from_slice(&app);
    file.extend_from_slice(b"\n</AppendedData>\n</VTKFile>\n");
    let d = io::vtp::parse(&file).unwrap();
    assert_unit_tet(&d);
    // truncating the appended block is an error
    assert!(io::vtp::parse(&file[..file.len() - 40]).is_err());
}

#[test]
fn ply_ascii_and_big_endian_with_extra_properties() {
    let ascii = "ply\r\nformat ascii 1.0\r\ncomment hand-written\r\nelement vertex 4\r\nproperty float x\r\nproperty float y\r\nproperty float z\r\nproperty uchar red\r\nproperty list uchar int junk\r\nelement face 4\r\nproperty list ushort uint vertex_indices\r\nproperty int label2\r\nproperty float q\r\nproperty int label1\r\nelement edge 1\r\nproperty int vertex1\r\nproperty int vertex2\r\nend_header\r\n0 0 0 255 0\r\n1 0 0 1 2 7 8\r\n0 1 0 2 1 9\r\n0 0 1 3 0\r\n3 0 1 2 1 0.5 0\r\n3 0 3 1 1 1.5 0\r\n3 0 2 3 1 2.5 0\r\n3 1 3 2 1 3.5 0\r\n0 1\r\n";
    let d = io::ply::parse(ascii.as_bytes()).unwrap();
    assert_unit_tet(&d);
    assert_eq!(d.point_fields, vec![Field::new("red", 1, vec![255.0, 1.0, 2.0, 3.0]).stored_as(FieldType::UInt8)]);
    assert_eq!(d.triangle_fields, vec![Field::new("q", 1, vec![0.5, 1.5, 2.5, 3.5])]);

    // binary big-endian: float vertices, uchar/int lists, labels as uint, a 3-component face run
    let header = "ply\nformat binary_big_endian 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\nelement face 4\nproperty list uchar int vertex_indices\nproperty uint label_a\nproperty uint label_b\nproperty double n_0\nproperty double n_1\nproperty double n_2\nproperty list uint uchar extra\nend_header\n";
    let mut b = header.as_bytes().to_vec();
    for p in TET_POINTS.iter().flatten() {
        b.extend_from_slice(&(*p as f32).to_be_bytes());
    }
    for (k, t) in TET_TRIS.iter().enumerate() {
        b.push(3);
        for &i in t {
            b.extend_from_slice(&(i as i32).to_be_bytes());
        }
        b.extend_from_slice(&0u32.to_be_bytes());
        b.extend_from_slice(&1u32.to_be_bytes());
        for c in 0..3 {
            b.extend_from_slice(&((k * 3 + c) as f64).to_be_bytes());
        }
        b.extend_from_slice(&2u32.to_be_bytes());
        b.extend_from_slice(&[9, 9]);
    }
    let d = io::ply::parse(&b).unwrap();
    assert_unit_tet(&d);
    assert_eq!(d.triangle_fields, vec![Field::new("n", 3, (0..12).map(|i| i as f64).collect())]);
}

// ---------- the peers' fixtures ----------

fn fixture(name: &str) -> Option<PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/fixtures/foambryo");
    let dir = if dir.exists() { dir } else { PathBuf::from("/work/shared/fixtures/foambryo") };
    let p = dir.join(name);
    if p.exists() {
        Some(p)
    } else {
        eprintln!("skipping: fixture {} not found (the shared fixtures folder is absent)", p.display());
        None
    }
}

#[test]
fn fixture_meshio_vtk_51_binary() {
    let Some(p) = fixture("simple_mesh.vtk") else { return };
    let d = io::read_mesh(&p).unwrap();
    let m = &d.mesh;
    assert_eq!(m.num_vertices(), 1327);
    assert_eq!(m.num_triangles(), 2708);
    // values read independently with Python's struct module
    assert_eq!(m.vertices()[0], [0.33536585365853666, -0.012195121951219523, 0.6585365853658536]);
    let count = |a, b| m.materials().iter().filter(|x| **x == [a, b]).count();
    assert_eq!((count(0, 1), count(0, 2), count(1, 2)), (1166, 1100, 442));
    assert!(d.triangle_fields.is_empty() && d.point_fields.is_empty());
}

#[test]
fn fixture_benchmark_rec() {
    let Some(p) = fixture("Benchmark_original_mesh.rec") else { return };
    let d = io::read_mesh(&p).unwrap();
    let m = &d.mesh;
    assert_eq!(m.num_vertices(), 11357);
    assert_eq!(m.num_triangles(), 23055);
    assert_eq!(m.vertices()[0], [0.2316402393909592, 0.8305708743749299, 0.8384155190796955]);
    let mut labels: Vec<u32> = m.materials().iter().flatten().copied().collect();
    labels.sort_unstable();
    labels.dedup();
    assert_eq!(labels, (0..=6).collect::<Vec<_>>());
    // 17 920 pairs are stored reversed; after normalisation every cell is closed and outward
    // oriented with positive volume
    let report = m.validate();
    assert!(report.is_valid(), "{:?}", report.errors().collect::<Vec<_>>());
}
