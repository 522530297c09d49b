//! The command line end to end: `demo`, `info --json`, `convert`, the pyvista check of exports
//! against `info --json`, and clear errors on bad input.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn mechatlas(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_mechatlas")).args(args).output().expect("the binary runs")
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("mechatlas-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn python() -> Option<PathBuf> {
    let candidate = std::env::var_os("MECHATLAS_PYTHON")
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("comparisons/.venv/bin/python"));
    let ok = Command::new(&candidate).args(["-c", "import pyvista"]).output().map(|o| o.status.success()).unwrap_or(false);
    ok.then_some(candidate)
}

#[test]
fn demo_writes_the_atlas_and_info_matches_the_analytic_scene() {
    let dir = scratch("demo");
    let out = mechatlas(&["demo", "--out", dir.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let info = mechatlas(&["info", dir.join("scene.vtp").to_str().unwrap(), "--json"]);
    assert!(info.status.success());
    let json: serde_json::Value = serde_json::from_slice(&info.stdout).unwrap();
    assert_eq!(json["mesh"]["cells"], 2);
    assert_eq!(json["mesh"]["interfaces"], 3);
    assert_eq!(json["mesh"]["triple_lines"], 1);
    assert_eq!(json["valid"], true);
    // The demo doublet's exact cap volumes (Doublet::volumes), meshed with 64 segments.
    use mechatlas::mesh::builders::{Cap, Doublet};
    let d = Doublet { r: 1.0, outer_1: Cap { sagitta: -1.4 }, outer_2: Cap { sagitta: 1.0 }, interface: Cap { sagitta: 0.25 } };
    let (v1, v2) = d.volumes();
    let got1 = json["cells"][0]["volume"].as_f64().unwrap();
    let got2 = json["cells"][1]["volume"].as_f64().unwrap();
    assert!((got1 - v1).abs() / v1 < 0.01 && (got2 - v2).abs() / v2 < 0.01, "{got1} {got2} vs {v1} {v2}");
}

#[test]
fn convert_round_trips_and_pyvista_agrees_with_info() {
    let dir = scratch("convert");
    assert!(mechatlas(&["demo", "--out", dir.to_str().unwrap()]).status.success());
    let vtp = dir.join("scene.vtp");
    let (ply, rec, vtk) = (dir.join("scene.ply"), dir.join("scene.rec"), dir.join("scene.vtk"));
    for target in [&ply, &rec, &vtk] {
        let o = mechatlas(&["convert", vtp.to_str().unwrap(), target.to_str().unwrap()]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
    let info_of = |p: &Path| -> serde_json::Value {
        let o = mechatlas(&["info", p.to_str().unwrap(), "--json"]);
        assert!(o.status.success());
        serde_json::from_slice(&o.stdout).unwrap()
    };
    let reference = info_of(&vtp);
    for p in [&ply, &rec, &vtk] {
        let other = info_of(p);
        assert_eq!(reference["cells"], other["cells"], "{}", p.display());
        assert_eq!(reference["interfaces"], other["interfaces"], "{}", p.display());
    }
    let json_path = dir.join("info.json");
    std::fs::write(&json_path, serde_json::to_vec(&reference).unwrap()).unwrap();
    match python() {
        Some(py) => {
            let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("comparisons/validate_export.py");
            let o = Command::new(py).arg(script).args([&vtp, &ply, &json_path]).output().unwrap();
            assert!(o.status.success(), "pyvista check failed:\n{}{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr));
        }
        None if std::env::var_os("CI").is_some() => panic!("CI must run the pyvista check: no comparisons/.venv with pyvista"),
        None => eprintln!("skipped the pyvista check: no Python with pyvista (run `make test`)"),
    }
}

#[test]
fn bad_input_gives_one_clear_error() {
    let dir = scratch("bad");
    let missing = dir.join("missing.vtp");
    let o = mechatlas(&["info", missing.to_str().unwrap()]);
    assert!(!o.status.success());
    let msg = String::from_utf8_lossy(&o.stderr);
    assert!(msg.contains("missing.vtp"), "{msg}");
    assert_eq!(msg.lines().count(), 1, "{msg}");
    let truncated = dir.join("cut.rec");
    std::fs::write(&truncated, [5u8, 0, 0, 0, 0, 0, 0, 0, 1, 2, 3]).unwrap();
    let o = mechatlas(&["info", truncated.to_str().unwrap()]);
    assert!(!o.status.success());
    let msg = String::from_utf8_lossy(&o.stderr);
    assert!(msg.contains("cut.rec") && !msg.contains("panicked"), "{msg}");
    let unknown = dir.join("mesh.obj");
    std::fs::write(&unknown, "v 0 0 0\n").unwrap();
    let o = mechatlas(&["convert", unknown.to_str().unwrap(), dir.join("x.vtp").to_str().unwrap()]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("mesh.obj"));
}
