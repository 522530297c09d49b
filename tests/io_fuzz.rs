//! Fuzzing the mesh readers: files written by our writers (and hand-written ASCII variants) are
//! truncated and corrupted at random; every reader must return `Ok` or an `IoError`, never
//! panic. (proptest reports a panic inside a case as a failure.)

mod common;
use common::vtk_written::{VTK_WRITTEN_51_ASCII_VTK, VTK_WRITTEN_APPENDED_B64_VTP};
use mechatlas::io::{self, Field, MeshData};
use mechatlas::mesh::MultiMaterialMesh;
use proptest::prelude::*;

/// A closed two-cell mesh (two tetrahedra glued on a face) with point and triangle fields.
fn sample() -> MeshData {
    let v = vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.2, 0.3, 1.0], [0.3, 0.2, -1.0]];
    let t = vec![[0, 1, 3], [1, 2, 3], [2, 0, 3], [0, 1, 2], [0, 1, 4], [1, 2, 4], [2, 0, 4]];
    let m = vec![[0, 1], [0, 1], [0, 1], [1, 2], [0, 2], [0, 2], [0, 2]];
    let mesh = MultiMaterialMesh::new(v, t, m).unwrap();
    MeshData {
        point_fields: vec![Field::new("h", 1, (0..5).map(|i| i as f64 * 0.25).collect())],
        triangle_fields: vec![
            Field::new("s", 1, (0..7).map(|i| i as f64).collect()),
            Field::new("v", 3, (0..21).map(|i| -(i as f64)).collect()),
            Field::new("t", 9, (0..63).map(|i| i as f64 / 7.0).collect()),
        ],
        metadata: Vec::new(),
        mesh,
    }
}

type Parser = fn(&[u8]) -> Result<MeshData, io::IoError>;

fn corpus() -> Vec<(&'static str, Vec<u8>, Parser)> {
    let d = sample();
    let mut out: Vec<(&'static str, Vec<u8>, Parser)> = Vec::new();
    let mut b = Vec::new();
    io::write_vtk_legacy(&mut b, &d).unwrap();
    out.push(("vtk binary", b, io::vtk_legacy::parse));
    let mut b = Vec::new();
    io::write_vtp(&mut b, &d).unwrap();
    out.push(("vtp", b, io::vtp::parse));
    let mut b = Vec::new();
    io::write_ply(&mut b, &d).unwrap();
    out.push(("ply binary", b, io::ply::parse));
    let mut b = Vec::new();
    io::write_rec_binary(&mut b, &d).unwrap();
    out.push(("rec binary", b, io::rec::parse));
    let mut b = Vec::new();
    io::write_rec_text(&mut b, &d).unwrap();
    out.push(("rec text", b, io::rec::parse));
    let vtk_ascii = "# vtk DataFile Version 5.1\nx\nASCII\nDATASET UNSTRUCTURED_GRID\nPOINTS 4 double\n0 0 0 1 0 0 0 1 0 0 0 1\nCELLS 5 12\nOFFSETS vtktypeint64\n0 3 6 9 12\nCONNECTIVITY vtktypeint64\n0 1 2 0 3 1 0 2 3 1 3 2\nCELL_TYPES 4\n5 5 5 5\nCELL_DATA 4\nFIELD FieldData 2\nlabel1 1 4 int\n0 0 0 0\nlabel2 1 4 int\n1 1 1 1\nSCALARS w float 2\nLOOKUP_TABLE default\n1 2 3 4 5 6 7 8\nPOINT_DATA 4\nVECTORS q double\n1 2 3 4 5 6 7 8 9 10 11 12\n";
    out.push(("vtk ascii", vtk_ascii.as_bytes().to_vec(), io::vtk_legacy::parse));
    let ply_ascii = "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\nproperty list uchar int junk\nelement face 4\nproperty list uchar int vertex_indices\nproperty int label1\nproperty int label2\nproperty float q_0\nproperty float q_1\nend_header\n0 0 0 0\n1 0 0 1 5\n0 1 0 0\n0 0 1 0\n3 0 1 2 0 1 1 2\n3 0 3 1 0 1 3 4\n3 0 2 3 0 1 5 6\n3 1 3 2 0 1 7 8\n";
    out.push(("ply ascii", ply_ascii.as_bytes().to_vec(), io::ply::parse));
    let vtp_ascii = r#"<?xml version="1.0"?><VTKFile type="PolyData" byte_order="LittleEndian"><PolyData><Piece NumberOfPoints="4" NumberOfPolys="4"><CellData><DataArray type="UInt8" Name="materials" NumberOfComponents="2" format="binary">CAAAAA==AAEAAQABAAE=</DataArray></CellData><Points><DataArray type="Float32" NumberOfComponents="3" format="binary">MAAAAAAAAAAAAAAAAAAAAAAAgD8AAAAAAAAAAAAAAAAAAIA/AAAAAAAAAAAAAAAAAACAPw==</DataArray></Points><Polys><DataArray type="Int32" Name="connectivity" format="ascii">0 1 2 0 3 1 0 2 3 1 3 2</DataArray><DataArray type="Int32" Name="offsets" format="ascii">3 6 9 12</DataArray></Polys></Piece></PolyData></VTKFile>"#;
    out.push(("vtp ascii", vtp_ascii.as_bytes().to_vec(), io::vtp::parse));
    out.push(("vtp appended (VTK)", VTK_WRITTEN_APPENDED_B64_VTP.as_bytes().to_vec(), io::vtp::parse));
    out.push(("vtk 5.1 ascii (VTK)", VTK_WRITTEN_51_ASCII_VTK.as_bytes().to_vec(), io::vtk_legacy::parse));
    out
}


/// Bytes that steer parsers into interesting branches.
const INTERESTING: &[u8] = b"0123456789 \n-.e<>\"=/_#\x00\xff\x03\x7f";

fn corruption() -> impl Strategy<Value = (u32, Vec<(u32, u8, bool)>)> {
    (any::<u32>(), prop::collection::vec((any::<u32>(), any::<u8>(), any::<bool>()), 0..6))
}

fn apply(bytes: &[u8], cut: u32, edits: &[(u32, u8, bool)]) -> Vec<u8> {
    let mut b = bytes.to_vec();
    for &(at, v, pick) in edits {
        if b.is_empty() {
            break;
        }
        let i = at as usize % b.len();
        b[i] = if pick { INTERESTING[v as usize % INTERESTING.len()] } else { v };
    }
    // truncate in a third of the cases
    if cut % 3 == 0 && !b.is_empty() {
        let len = (cut as usize / 3) % b.len();
        b.truncate(len);
    }
    b
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 400, ..ProptestConfig::default() })]

    #[test]
    fn corrupted_files_never_panic((cut, edits) in corruption()) {
        for (name, bytes, parse) in corpus() {
            let b = apply(&bytes, cut, &edits);
            if let Ok(d) = parse(&b) {
                // whatever was accepted is a well-formed mesh
                prop_assert!(d.mesh.triangles().iter().flatten().all(|&i| (i as usize) < d.mesh.num_vertices()), "{name}");
                prop_assert!(d.mesh.materials().iter().all(|m| m[0] < m[1]), "{name}");
            }
        }
    }
}

/// Numbers that stress counts, indices and labels.
const NUMBERS: &[&str] = &["0", "1", "-1", "3", "4", "7", "2147483648", "4294967295", "4294967296", "18446744073709551615", "99999999999999999999999", "1e308", "nan", "-0", "0.5", ""];

proptest! {
    #![proptest_config(ProptestConfig { cases: 400, ..ProptestConfig::default() })]

    /// Text files with one or two tokens (counts, indices, sizes, labels) replaced.
    #[test]
    fn text_files_with_replaced_numbers_never_panic(picks in prop::collection::vec((any::<u32>(), any::<u8>()), 1..3)) {
        for (name, bytes, parse) in corpus() {
            let Ok(text) = std::str::from_utf8(&bytes) else { continue };
            let mut tokens: Vec<&str> = text.split(' ').collect();
            for &(at, v) in &picks {
                let i = at as usize % tokens.len();
                // keep the line structure: replace the token's leading number only
                let t = tokens[i];
                let cut = t.find(|c: char| !(c.is_ascii_alphanumeric() || c == '-' || c == '.' || c == '+')).unwrap_or(t.len());
                tokens[i] = NUMBERS[v as usize % NUMBERS.len()];
                if cut < t.len() {
                    // the rest (a newline and the next line's first token) is kept by appending it
                    tokens.insert(i + 1, &t[cut..]);
                }
            }
            let joined = tokens.join(" ");
            if let Ok(d) = parse(joined.as_bytes()) {
                prop_assert!(d.mesh.triangles().iter().flatten().all(|&i| (i as usize) < d.mesh.num_vertices()), "{name}");
            }
        }
    }
}

#[test]
fn uncorrupted_corpus_parses() {
    for (name, bytes, parse) in corpus() {
        assert!(parse(&bytes).is_ok(), "{name}: {:?}", parse(&bytes).err());
    }
}

#[test]
fn every_truncation_of_every_binary_file_is_handled() {
    for (name, bytes, parse) in corpus() {
        for len in 0..bytes.len() {
            let r = parse(&bytes[..len]);
            // the binary layouts cannot lose bytes silently
            if name == "rec binary" || name == "ply binary" {
                assert!(r.is_err(), "{name}: prefix {len} accepted");
            }
        }
    }
}
