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
fn demo_runs_the_pipeline_and_writes_every_output() {
    let dir = scratch("demo");
    let out = mechatlas(&["demo", "--out", dir.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    for f in ["labels.tif", "atlas.vtp", "atlas_stress.vtp", "result.json", "tensions.csv", "pressures.csv", "stress.csv"] {
        assert!(dir.join(f).is_file(), "demo did not write {f}");
    }
    let info = mechatlas(&["info", dir.join("atlas.vtp").to_str().unwrap(), "--json"]);
    assert!(info.status.success());
    let json: serde_json::Value = serde_json::from_slice(&info.stdout).unwrap();
    assert_eq!(json["mesh"]["cells"], 2);
    assert_eq!(json["mesh"]["interfaces"], 3);
    assert_eq!(json["mesh"]["triple_lines"], 1);
    assert_eq!(json["valid"], true);
    // The bundled scene's analytic cell volumes (the phantom's truth, from sphere caps).
    let phantom = mechatlas::image::phantoms::asymmetric_doublet_general([96, 96, 100], [1.0; 3], 30.0, 22.0, 36.0, 55.0).unwrap();
    for (i, (label, v)) in phantom.truth.volumes.iter().enumerate() {
        assert_eq!(json["cells"][i]["label"], *label);
        let got = json["cells"][i]["volume"].as_f64().unwrap();
        assert!((got - v).abs() / v < 0.02, "cell {label}: volume {got} vs analytic {v}");
    }
    // The JSON of docs/design.md: all six methods keyed by name, interface keys "a-b", finite numbers.
    let text = std::fs::read_to_string(dir.join("result.json")).unwrap();
    assert!(!text.contains("NaN") && !text.contains("Infinity"), "non-finite number in result.json");
    let result: serde_json::Value = serde_json::from_str(&text).unwrap();
    for method in ["yd", "pyd", "lami", "ilami", "loglami", "variational"] {
        let values = &result["tensions"][method]["values"];
        for key in ["0-1", "0-2", "1-2"] {
            assert!(values[key].as_f64().is_some_and(f64::is_finite), "{method} {key}: {values}");
        }
    }
    assert!(result["pressures"]["values"]["1"].is_number() && result["stress"]["cells"]["1"]["eigenvalues"].is_array());
}

#[test]
fn convert_round_trips_and_pyvista_agrees_with_info() {
    let dir = scratch("convert");
    assert!(mechatlas(&["demo", "--out", dir.to_str().unwrap()]).status.success());
    let vtp = dir.join("atlas.vtp");
    let (ply, rec, vtk) = (dir.join("atlas.ply"), dir.join("atlas.rec"), dir.join("atlas.vtk"));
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

#[test]
fn mesh_and_infer_on_a_label_image_with_both_meshers() {
    let dir = scratch("mesh");
    let phantom = mechatlas::image::phantoms::symmetric_doublet([48, 48, 64], [1.0; 3], 14.0, 16.0);
    let Ok(phantom) = phantom else { panic!("phantom: {phantom:?}") };
    let labels = dir.join("doublet.npy");
    mechatlas::image::write_labels(&labels, &phantom.image, true).unwrap();
    let meshers: &[&str] = if cfg!(feature = "cgal") { &["dw", "cgal"] } else { &["dw"] };
    for mesher in meshers {
        let out = dir.join(format!("{mesher}.vtp"));
        let json = dir.join(format!("{mesher}.json"));
        let o = mechatlas(&["mesh", labels.to_str().unwrap(), "-o", out.to_str().unwrap(), "--mesher", mesher, "--json", json.to_str().unwrap()]);
        assert!(o.status.success(), "{mesher}: {}", String::from_utf8_lossy(&o.stderr));
        let j: serde_json::Value = serde_json::from_slice(&std::fs::read(&json).unwrap()).unwrap();
        assert_eq!(j["mesh"]["cells"], 2, "{mesher}");
        // A .npy has no voxel size: spacing 1, the unit "voxel", and a warning saying so.
        assert_eq!(j["unit"], "voxel", "{mesher}");
        assert!(j["warnings"]["all"].as_array().unwrap().iter().any(|w| w["kind"] == "no_voxel_size"), "{mesher}: {}", j["warnings"]);
        assert!(j["timings_s"]["mesh"].as_f64().unwrap() > 0.0);
        let o = mechatlas(&["infer", out.to_str().unwrap(), "--tension", "yd,variational", "--pressure", "laplace", "--stress"]);
        assert!(o.status.success(), "{mesher}: {}", String::from_utf8_lossy(&o.stderr));
        let r: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        // Mesh accuracy is the meshers' tests' business; here: every value present and positive.
        for method in ["yd", "variational"] {
            for key in ["0-1", "0-2", "1-2"] {
                let v = r["tensions"][method]["values"][key].as_f64();
                assert!(v.is_some_and(|v| v.is_finite() && v > 0.0), "{mesher} {method} {key}: {v:?}");
            }
        }
        assert!(r["stress"]["cells"]["1"]["tensor"].is_array(), "{mesher}");
    }
    // The label image's unit reaches the pressures; --unit names it.
    for (extra, unit) in [(None, "voxel"), (Some("nm"), "nm")] {
        let mut args = vec!["infer", labels.to_str().unwrap(), "--pressure", "laplace"];
        if let Some(u) = extra {
            args.extend(["--spacing", "2,2,2", "--unit", u]);
        }
        let o = mechatlas(&args);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let r: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        assert_eq!((r["unit"].as_str(), r["pressures"]["length_unit"].as_str()), (Some(unit), Some(unit)));
    }
    // Bad arguments: one clear error each.
    let o = mechatlas(&["infer", labels.to_str().unwrap(), "--tension", "nope"]);
    assert!(!o.status.success() && String::from_utf8_lossy(&o.stderr).contains("accepted"));
    let o = mechatlas(&["mesh", labels.to_str().unwrap(), "-o", dir.join("x.vtp").to_str().unwrap(), "--spacing", "1,0,1"]);
    assert!(!o.status.success() && String::from_utf8_lossy(&o.stderr).contains("> 0"));
    let flat = dir.join("flat.npy");
    std::fs::write(&flat, b"not an npy file").unwrap();
    let o = mechatlas(&["mesh", flat.to_str().unwrap(), "-o", dir.join("y.vtp").to_str().unwrap()]);
    assert!(!o.status.success() && String::from_utf8_lossy(&o.stderr).contains("flat.npy"));
}

/// A doublet whose box cuts both cells (at x = 0 and x = 39): with the default `--border crop`
/// every mesher marks crop faces and `infer` refuses (no cell is whole); `--border medium` meshes
/// closed cells in the medium and infers their pressures. The JSON records the border.
#[test]
fn border_crop_and_medium() {
    let dir = scratch("border");
    let phantom = mechatlas::image::phantoms::symmetric_doublet([48, 48, 40], [1.0; 3], 14.0, 16.0);
    let Ok(phantom) = phantom else { panic!("phantom: {phantom:?}") };
    let labels = dir.join("cut.npy");
    mechatlas::image::write_labels(&labels, &phantom.image, true).unwrap();
    let meshers: &[&str] = if cfg!(feature = "cgal") { &["dw", "cgal"] } else { &["dw"] };
    for mesher in meshers {
        for border in ["crop", "medium"] {
            let out = dir.join(format!("{mesher}-{border}.vtp"));
            let json = dir.join(format!("{mesher}-{border}.json"));
            let mut args = vec!["mesh", labels.to_str().unwrap(), "-o", out.to_str().unwrap(), "--mesher", mesher];
            args.extend(["--json", json.to_str().unwrap()]);
            if border == "medium" {
                args.extend(["--border", "medium"]);
            }
            let o = mechatlas(&args);
            assert!(o.status.success(), "{mesher} {border}: {}", String::from_utf8_lossy(&o.stderr));
            let j: serde_json::Value = serde_json::from_slice(&std::fs::read(&json).unwrap()).unwrap();
            assert_eq!(j["border"], border, "{mesher}");
            let (crop_faces, cut_cells) = (j["mesh"]["crop_faces"].as_u64().unwrap(), j["mesh"]["cut_cells"].as_u64().unwrap());
            if border == "crop" {
                assert!(crop_faces > 0 && cut_cells == 2, "{mesher}: {}", j["mesh"]);
                // The file keeps the crop faces: inference on it refuses, naming the way out.
                let o = mechatlas(&["infer", out.to_str().unwrap()]);
                let err = String::from_utf8_lossy(&o.stderr);
                assert!(!o.status.success() && err.contains("cut by the image border") && err.contains("--border medium"), "{mesher}: {err}");
            } else {
                assert!(crop_faces == 0 && cut_cells == 0, "{mesher}: {}", j["mesh"]);
            }
        }
        let o = mechatlas(&["infer", labels.to_str().unwrap(), "--mesher", mesher, "--border", "medium"]);
        assert!(o.status.success(), "{mesher}: {}", String::from_utf8_lossy(&o.stderr));
        let r: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        assert_eq!(r["border"], "medium");
        assert!(r["pressures"]["values"]["1"].is_number() && r["pressures"]["values"]["2"].is_number(), "{mesher}: {}", r["pressures"]);
    }
}

/// A doublet whose image border cuts one cell: `infer` names the cut cell in exactly one
/// `cut_cells` warning (the mesher's and the inference's findings are one), and gives it no
/// pressure while the whole cell keeps its.
#[test]
fn a_cut_cell_is_named_once() {
    let dir = scratch("cut_once");
    // Cell 1 (r = 20) spans x ≈ 18.6…58.6, cell 2 (r = 14) x ≈ 42.4…70.4: x < 64 cuts cell 2.
    let phantom = mechatlas::image::phantoms::asymmetric_doublet([64, 64, 96], [1.0; 3], 20.0, 14.0).unwrap();
    let image = &phantom.image;
    let [nz, ny, _] = image.shape();
    let mut data = Vec::with_capacity(nz * ny * 64);
    for i in 0..nz {
        for j in 0..ny {
            for k in 0..64 {
                data.push(image.label(image.index(i, j, k)));
            }
        }
    }
    let cut = mechatlas::image::LabelImage::new(data, [nz, ny, 64], [1.0; 3]).unwrap();
    let labels = dir.join("cut.npy");
    mechatlas::image::write_labels(&labels, &cut, true).unwrap();
    let o = mechatlas(&["infer", labels.to_str().unwrap(), "--tension", "yd"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let r: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let cut_warnings: Vec<_> = r["warnings"]["all"].as_array().unwrap().iter().filter(|w| w["kind"] == "cut_cells").collect();
    assert_eq!(cut_warnings.len(), 1, "{:?}", r["warnings"]);
    assert!(cut_warnings[0]["message"].as_str().unwrap().contains('2'), "{:?}", cut_warnings[0]);
    assert!(r["pressures"]["values"]["1"].is_number() && r["pressures"]["values"].get("2").is_none(), "{}", r["pressures"]);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(stderr.matches("cut by the image border").count(), 1, "{stderr}");
}

#[test]
fn simulate_synth_segment_infer_road() {
    let dir = scratch("road");
    let p = |n: &str| dir.join(n).to_str().unwrap().to_string();
    let o = mechatlas(&["simulate", "--cells", "3", "--seed", "1", "--triangles", "2500", "-o", &p("foam.vtp"), "--truth", &p("truth.json")]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let truth: serde_json::Value = serde_json::from_slice(&std::fs::read(dir.join("truth.json")).unwrap()).unwrap();
    assert_eq!(truth["tensions"].as_object().unwrap().len(), 6, "3 cells in contact: 3 cell–medium + 3 cell–cell interfaces");
    let o = mechatlas(&["synth", &p("foam.vtp"), "-o", &p("img.tif"), "--labels", &p("exact.tif"), "--spacing", "0.06,0.06,0.06", "--margin", "0.5", "--psf-sigma", "0.1,0.05,0.05"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = mechatlas(&["segment", &p("img.tif"), "-o", &p("seg.tif")]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stdout).starts_with("3 cells"), "{}", String::from_utf8_lossy(&o.stdout));
    // The exact label image meshes back into 3 cells whose volumes match the simulated ones.
    let o = mechatlas(&["infer", &p("exact.tif"), "--tension", "yd", "--pressure", "none"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let r: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(r["mesh"]["cells"], 3);
    // `--angles auto` (the default) chooses annulus fits on a label image, scaled by its voxel
    // size, and first-ring angles on a mesh input, and says so.
    assert_eq!(r["angles"]["estimator"], "annulus", "{}", r["angles"]);
    assert!((r["angles"]["voxel_size"].as_f64().unwrap() - 0.06).abs() < 1e-9);
    let o = mechatlas(&["infer", &p("foam.vtp"), "--tension", "yd", "--pressure", "none"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let m: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(m["angles"]["estimator"], "first-ring", "{}", m["angles"]);
    let o = mechatlas(&["infer", &p("foam.vtp"), "--angles", "annulus"]);
    assert!(!o.status.success() && String::from_utf8_lossy(&o.stderr).contains("--voxel-size"));
    // `--annulus INNER,OUTER,SLAB` in the documented comma form reaches the JSON as given;
    // an inverted annulus or a voxel size that is not positive is refused with the reason.
    let o = mechatlas(&["infer", &p("foam.vtp"), "--tension", "yd", "--pressure", "none", "--angles", "annulus", "--annulus", "4,20,8", "--voxel-size", "0.06"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let a: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(a["angles"]["annulus_voxels"], serde_json::json!([4.0, 20.0, 8.0]), "{}", a["angles"]);
    let o = mechatlas(&["infer", &p("exact.tif"), "--annulus", "5,2,1"]);
    assert!(!o.status.success() && String::from_utf8_lossy(&o.stderr).contains("INNER < OUTER"), "{}", String::from_utf8_lossy(&o.stderr));
    for bad in ["--voxel-size=-1", "--voxel-size=nan", "--voxel-size=0"] {
        let o = mechatlas(&["infer", &p("foam.vtp"), "--angles", "annulus", bad]);
        assert!(!o.status.success() && String::from_utf8_lossy(&o.stderr).contains("expected a finite voxel size > 0"), "{bad}: {}", String::from_utf8_lossy(&o.stderr));
    }
    // Bad input: a PSF σ of 0 is refused with a clear error.
    let o = mechatlas(&["synth", &p("foam.vtp"), "-o", &p("x.tif"), "--labels", &p("y.tif"), "--psf-sigma", "0,1,1"]);
    assert!(!o.status.success() && String::from_utf8_lossy(&o.stderr).contains("> 0"));
}

/// Runs `args` expecting a refusal whose message contains `expect`.
fn refused(args: &[&str], expect: &str) {
    let o = mechatlas(args);
    let msg = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && msg.contains(expect), "{args:?}: {msg}");
    assert!(!msg.contains("panicked"), "{msg}");
}

#[test]
fn outputs_never_replace_inputs_or_each_other_and_are_checked_before_the_work() {
    let dir = scratch("outputs");
    let p = |n: &str| dir.join(n).to_str().unwrap().to_string();
    // Inputs whose bytes must survive: the refusal comes before the input is even read.
    for name in ["s.vtp", "m.tif", "foam.vtp"] {
        std::fs::write(dir.join(name), format!("the original {name}")).unwrap();
    }
    refused(&["infer", &p("s.vtp"), "--json", &p("s.vtp")], "same file");
    refused(&["segment", &p("m.tif"), "-o", &p("m.tif")], "same file");
    refused(&["synth", &p("foam.vtp"), "-o", &p("a.tif"), "--labels", &p("a.tif")], "same file");
    refused(&["infer", &p("s.vtp"), "--json", &p("p.vtp"), "-o", &p("p.vtp")], "same file");
    refused(&["convert", &p("s.vtp"), &p("s.vtp")], "same file");
    // The same file through another spelling, a symlink and a hard link.
    std::fs::create_dir_all(dir.join("sub")).unwrap();
    refused(&["infer", &p("s.vtp"), "--json", &format!("{}/sub/../s.vtp", dir.display())], "same file");
    #[cfg(unix)]
    {
        std::os::unix::fs::symlink(dir.join("s.vtp"), dir.join("link.vtp")).unwrap();
        refused(&["convert", &p("link.vtp"), &p("s.vtp")], "same file");
        std::fs::hard_link(dir.join("m.tif"), dir.join("hard.tif")).unwrap();
        refused(&["segment", &p("m.tif"), "-o", &p("hard.tif")], "same file");
    }
    for name in ["s.vtp", "m.tif", "foam.vtp"] {
        assert_eq!(std::fs::read_to_string(dir.join(name)).unwrap(), format!("the original {name}"));
    }
    assert!(!dir.join("a.tif").exists() && !dir.join("p.vtp").exists());
    // A destination folder that does not exist is found before the work: nothing is written,
    // not even the outputs whose folder exists.
    let phantom = mechatlas::image::phantoms::symmetric_doublet([24, 24, 32], [1.0; 3], 7.0, 8.0).unwrap();
    mechatlas::image::write_labels(&dir.join("doublet.npy"), &phantom.image, true).unwrap();
    refused(&["infer", &p("doublet.npy"), "--json", &p("a.json"), "-o", &p("nodir/x.vtp")], "does not exist");
    refused(&["infer", &p("doublet.npy"), "--json", &p("sub"), "--pressure", "none"], "is a folder");
    assert!(!dir.join("a.json").exists());
    // The same run with a real folder writes all three outputs and no temporary file remains.
    let o = mechatlas(&["infer", &p("doublet.npy"), "--json", &p("a.json"), "-o", &p("sub/x.vtp"), "--csv", &p("csv")]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(dir.join("a.json").is_file() && dir.join("sub/x.vtp").is_file() && dir.join("csv/tensions.csv").is_file());
    for folder in [dir.clone(), dir.join("sub"), dir.join("csv")] {
        for entry in std::fs::read_dir(&folder).unwrap() {
            let name = entry.unwrap().file_name().to_string_lossy().into_owned();
            assert!(!name.ends_with(".tmp") && !name.contains("probe"), "left behind: {name}");
        }
    }
}

/// The test venv's Python when it has the `jsonschema` package (MECHATLAS_PYTHON or
/// comparisons/.venv, as for pyvista).
fn python_with_jsonschema() -> Option<PathBuf> {
    let candidate = std::env::var_os("MECHATLAS_PYTHON")
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("comparisons/.venv/bin/python"));
    let ok = Command::new(&candidate).args(["-c", "import jsonschema"]).output().map(|o| o.status.success()).unwrap_or(false);
    ok.then_some(candidate)
}

/// Validates each JSON file against docs/schema/infer.schema.json; returns the validator's
/// verdict per file ("ok" or the first error).
fn validate_against_schema(python: &Path, files: &[&Path]) -> Vec<String> {
    let schema = Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/schema/infer.schema.json");
    let script = "import json, sys, jsonschema\n\
        s = json.load(open(sys.argv[1]))\n\
        jsonschema.Draft202012Validator.check_schema(s)\n\
        v = jsonschema.Draft202012Validator(s)\n\
        for f in sys.argv[2:]:\n\
        \x20   e = next(iter(v.iter_errors(json.load(open(f)))), None)\n\
        \x20   print('ok' if e is None else 'error: ' + e.message.replace('\\n', ' '))\n";
    let mut args = vec!["-c".to_string(), script.to_string(), schema.display().to_string()];
    args.extend(files.iter().map(|f| f.display().to_string()));
    let o = Command::new(python).args(&args).output().expect("python runs");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    String::from_utf8_lossy(&o.stdout).lines().map(String::from).collect()
}

#[test]
fn infer_json_has_one_shape_with_provenance_and_the_tables_have_integer_labels() {
    let dir = scratch("schema");
    let p = |n: &str| dir.join(n).to_str().unwrap().to_string();
    let phantom = mechatlas::image::phantoms::symmetric_doublet([24, 24, 32], [1.0; 3], 7.0, 8.0).unwrap();
    mechatlas::image::write_labels(&dir.join("doublet.npy"), &phantom.image, true).unwrap();
    let o = mechatlas(&["infer", &p("doublet.npy"), "--json", &p("one.json"), "--csv", &p("csv"), "--stress", "--pressure", "laplace"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let one: serde_json::Value = serde_json::from_slice(&std::fs::read(dir.join("one.json")).unwrap()).unwrap();
    // One method is still keyed by its name.
    assert!(one["tensions"]["yd"]["values"]["1-2"].is_number(), "{}", one["tensions"]);
    assert!(one["tensions"].get("values").is_none());
    // Provenance: the version, the command line and the input's size and SHA-256.
    let bytes = std::fs::read(dir.join("doublet.npy")).unwrap();
    assert_eq!(one["provenance"]["version"], env!("CARGO_PKG_VERSION"));
    assert_eq!(one["provenance"]["inputs"][0]["bytes"], bytes.len());
    assert_eq!(one["provenance"]["inputs"][0]["sha256"].as_str().unwrap().len(), 64);
    assert!(one["provenance"]["command_line"].as_array().unwrap().iter().any(|a| a == "--stress"));
    assert_eq!(one["provenance"]["options"]["pressure"], "laplace");
    // Stress: unit stated, eigenvalues descending.
    assert_eq!(one["stress"]["unit"], one["pressures"]["unit"]);
    let e: Vec<f64> = one["stress"]["cells"]["1"]["eigenvalues"].as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect();
    assert!(e[0] >= e[1] && e[1] >= e[2], "{e:?}");
    // CSV: integer label columns; every number is the shortest text of its f64 (the f64 it parses
    // to prints back as the same text) and equals the JSON's value (within the 1 ulp that
    // serde_json's default, not correctly rounded, float parser may lose).
    let t = std::fs::read_to_string(dir.join("csv/tensions.csv")).unwrap();
    let mut lines = t.lines();
    assert_eq!(lines.next(), Some("method,label_1,label_2,tension,std_error,std_error_method"));
    let mut rows = 0;
    for line in lines {
        let f: Vec<&str> = line.split(',').collect();
        let (a, b): (u32, u32) = (f[1].parse().unwrap(), f[2].parse().unwrap());
        assert!(a < b, "{line}");
        let json = one["tensions"]["yd"]["values"][format!("{a}-{b}")].as_f64().unwrap();
        let csv: f64 = f[3].parse().unwrap();
        assert!(csv.to_bits().abs_diff(json.to_bits()) <= 1, "{line} vs {json}");
        // An empty std_error is the JSON's null ("not estimable").
        let se_json = &one["tensions"]["yd"]["std_errors"][format!("{a}-{b}")];
        assert_eq!(f[4].is_empty(), se_json.is_null(), "{line} vs {se_json}");
        assert_eq!(f[5], "model");
        for text in [f[3], f[4]].into_iter().filter(|t| !t.is_empty()) {
            let x: f64 = text.parse().unwrap();
            assert_eq!(mechatlas::inference::tables::shortest(x), text, "not the shortest round-trip form: {line}");
        }
        rows += 1;
    }
    assert_eq!(rows, 3);
    let s = std::fs::read_to_string(dir.join("csv/stress.csv")).unwrap();
    assert!(s.starts_with("label,s_xx,s_xy,s_xz,s_yy,s_yz,s_zz,sigma_1,sigma_2,sigma_3,axis1_x"), "{s}");
    // Several methods: the same shape, one key each.
    let o = mechatlas(&["infer", &p("doublet.npy"), "--tension", "yd,lami,variational", "--json", &p("three.json")]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // The doublet has one junction line: no estimate can give its errors; each says so in the
    // JSON (null and a note) and the CSV (an empty cell and the estimate's name).
    for (choice, file) in [("jackknife", "jackknife.json"), ("none", "none.json")] {
        let csv = format!("csv_{choice}");
        let o = mechatlas(&["infer", &p("doublet.npy"), "--std-errors", choice, "--json", &p(file), "--csv", &p(&csv)]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let v: serde_json::Value = serde_json::from_slice(&std::fs::read(dir.join(file)).unwrap()).unwrap();
        let yd = &v["tensions"]["yd"];
        assert_eq!(yd["std_error_method"], choice);
        assert_eq!(v["provenance"]["options"]["std_errors"], choice);
        assert!(yd["std_errors"].as_object().unwrap().values().all(|s| s.is_null()), "{yd}");
        assert_eq!(yd["std_errors"].as_object().unwrap().len(), yd["values"].as_object().unwrap().len());
        assert!(yd["std_error_note"].as_str().unwrap().contains(if choice == "none" { "not requested" } else { "not estimable" }));
        assert!(v["pressures"]["std_errors"].as_object().unwrap().values().all(|s| s.is_null()));
        let t = std::fs::read_to_string(dir.join(&csv).join("tensions.csv")).unwrap();
        assert!(t.lines().skip(1).all(|l| l.ends_with(&format!(",,{choice}"))), "{t}");
    }
    // The schema accepts both documents, and refuses one of the old shape (tensions not keyed).
    let Some(python) = python_with_jsonschema() else {
        eprintln!("skipping the JSON Schema check: no Python with jsonschema (pip install -r comparisons/requirements.txt)");
        return;
    };
    let mut old = one.clone();
    old["tensions"] = one["tensions"]["yd"].clone();
    std::fs::write(dir.join("old.json"), serde_json::to_string(&old).unwrap()).unwrap();
    let files = ["one.json", "three.json", "jackknife.json", "none.json", "old.json"].map(|f| dir.join(f));
    let verdicts = validate_against_schema(&python, &files.iter().map(|f| f.as_path()).collect::<Vec<_>>());
    assert_eq!(verdicts[..4], ["ok", "ok", "ok", "ok"], "{verdicts:?}");
    assert!(verdicts[4].starts_with("error"), "{verdicts:?}");
}

#[test]
fn scripting_contracts_info_exit_code_rec_atlas_and_reproducible_truth() {
    let dir = scratch("contracts");
    let p = |n: &str| dir.join(n).to_str().unwrap().to_string();
    // `info` on a mesh that fails validation (an open cell: one triangle) exits non-zero, after
    // printing its report.
    std::fs::write(dir.join("open.vtk"), "# vtk DataFile Version 3.0\nopen\nASCII\nDATASET POLYDATA\nPOINTS 3 double\n0 0 0 1 0 0 0 1 0\nPOLYGONS 1 4\n3 0 1 2\nCELL_DATA 1\nSCALARS label_a int 1\nLOOKUP_TABLE default\n1\nSCALARS label_b int 1\nLOOKUP_TABLE default\n0\n").unwrap();
    let o = mechatlas(&["info", &p("open.vtk"), "--json"]);
    assert!(!o.status.success(), "{}", String::from_utf8_lossy(&o.stdout));
    let report: serde_json::Value = serde_json::from_slice(&o.stdout).expect("the report is still printed");
    assert_eq!(report["valid"], false);
    assert!(String::from_utf8_lossy(&o.stderr).contains("fails validation"));
    // An atlas in a format that cannot carry its fields is refused, naming those that can.
    refused(&["infer", &p("open.vtk"), "-o", &p("atlas.rec")], ".vtp, .vtk or .ply");
    // Same seed, same truth bytes (no wall seconds in the truth).
    let run = |n: &str| {
        let o = mechatlas(&["simulate", "--cells", "2", "--seed", "3", "--triangles", "600", "-o", &p(&format!("{n}.vtp")), "--truth", &p(&format!("{n}.json"))]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        std::fs::read(dir.join(format!("{n}.json"))).unwrap()
    };
    let (a, b) = (run("a"), run("b"));
    assert!(!String::from_utf8_lossy(&a).contains("seconds"));
    assert_eq!(a, b);
}

#[test]
fn readers_refuse_special_files_and_images_beyond_the_voxel_limit_before_reading() {
    let dir = scratch("limits");
    let p = |n: &str| dir.join(n).to_str().unwrap().to_string();
    // A folder, /dev/zero and a FIFO named like meshes: refused at once (a FIFO would block
    // forever, /dev/zero would be read until memory runs out).
    std::fs::create_dir_all(dir.join("folder.vtp")).unwrap();
    refused(&["info", &p("folder.vtp")], "folder");
    #[cfg(unix)]
    {
        std::os::unix::fs::symlink("/dev/zero", dir.join("zero.vtp")).unwrap();
        refused(&["info", &p("zero.vtp")], "not a regular file");
        let made = Command::new("mkfifo").arg(dir.join("fifo.vtp")).status().is_ok_and(|s| s.success());
        if made {
            refused(&["info", &p("fifo.vtp")], "not a regular file");
            refused(&["mesh", &p("fifo.vtp"), "-o", &p("x.vtp")], "");
        }
    }
    // A sparse .npy whose header claims 2048³ u32 voxels (32 GiB): refused from the header,
    // before any allocation.
    let header = "{'descr': '<u4', 'fortran_order': False, 'shape': (2048, 2048, 2048), }";
    let mut bytes = b"\x93NUMPY\x01\x00".to_vec();
    let padded = format!("{header:<width$}\n", width = 128 - 10 - 1);
    bytes.extend((padded.len() as u16).to_le_bytes());
    bytes.extend(padded.as_bytes());
    std::fs::write(dir.join("huge.npy"), &bytes).unwrap();
    let file = std::fs::OpenOptions::new().write(true).open(dir.join("huge.npy")).unwrap();
    file.set_len(128 + 4 * 2048u64.pow(3)).unwrap();
    drop(file);
    refused(&["mesh", &p("huge.npy"), "-o", &p("huge.vtp")], "MECHATLAS_MAX_VOXELS");
    // The limit comes from MECHATLAS_MAX_VOXELS: a real 24×24×32 TIFF and .npy (18 432 voxels)
    // pass the default and are refused under a limit of 10 000.
    let phantom = mechatlas::image::phantoms::symmetric_doublet([24, 24, 32], [1.0; 3], 7.0, 8.0).unwrap();
    for name in ["small.npy", "small.tif"] {
        mechatlas::image::write_labels(&dir.join(name), &phantom.image, true).unwrap();
        let o = Command::new(env!("CARGO_BIN_EXE_mechatlas"))
            .args(["mesh", &p(name), "-o", &p("small.vtp")])
            .env("MECHATLAS_MAX_VOXELS", "10000")
            .output()
            .unwrap();
        let msg = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success() && msg.contains("18432 voxels") && msg.contains("10000"), "{name}: {msg}");
        let o = mechatlas(&["mesh", &p(name), "-o", &p("small.vtp")]);
        assert!(o.status.success(), "{name}: {}", String::from_utf8_lossy(&o.stderr));
    }
}

/// Runs `args` expecting a refusal containing `expect` within `seconds` (the work is refused
/// before it starts, not bounded by running out of time or memory).
fn refused_fast(args: &[&str], expect: &str, seconds: f64) {
    let start = std::time::Instant::now();
    refused(args, expect);
    let took = start.elapsed().as_secs_f64();
    assert!(took < seconds, "{args:?} took {took:.1} s to be refused");
}

/// Parameters that imply unbounded work (issue 21, item 2) are refused with the reason before
/// the work: a shell smaller than the cells, a PSF or a smoothing wider than the image, and CGAL
/// runs whose estimated triangle count exceeds --max-triangles (a tiny facet size, label noise).
#[test]
fn parameters_implying_unbounded_work_are_refused_before_the_work() {
    let dir = scratch("unbounded");
    let p = |n: &str| dir.join(n).to_str().unwrap().to_string();
    // 4 cells of radius 1 hold ~4 × 4.19 of volume; a unit sphere holds 4.19
    refused_fast(&["simulate", "--cells", "4", "--shell", "1,1,1", "-o", &p("f.vtp"), "--truth", &p("t.json")], "cannot fit", 20.0);
    // a small label image: a doublet, written as a mesh and as a membrane-like integer TIFF
    let ph = mechatlas::image::phantoms::symmetric_doublet([24, 24, 32], [1.0; 3], 7.0, 8.0).unwrap();
    mechatlas::image::write_labels(&dir.join("doublet.tif"), &ph.image, true).unwrap();
    let o = mechatlas(&["mesh", &p("doublet.tif"), "-o", &p("doublet.vtp")]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    refused_fast(&["synth", &p("doublet.vtp"), "-o", &p("i.tif"), "--labels", &p("l.tif"), "--psf-sigma", "1e9,1,1"], "wider than the image", 10.0);
    assert!(!dir.join("l.tif").exists(), "refused before rasterising");
    let o = mechatlas(&["synth", &p("doublet.vtp"), "-o", &p("membrane.tif"), "--labels", &p("exact.tif")]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    refused_fast(&["segment", &p("membrane.tif"), "-o", &p("s.tif"), "--smoothing", "1e9"], "wider than the image", 10.0);
    // a width within the image passes the check (this small scene's segmentation may still
    // find too little; only the width refusal is tested here)
    let o = mechatlas(&["segment", &p("membrane.tif"), "-o", &p("s.tif"), "--smoothing", "20"]);
    assert!(!String::from_utf8_lossy(&o.stderr).contains("wider than the image"), "{}", String::from_utf8_lossy(&o.stderr));
    if cfg!(feature = "cgal") {
        // the doublet's ~2 000 voxel faces at facet size 0.03 voxels: ~2·10⁶ triangles
        refused_fast(&["mesh", &p("doublet.tif"), "-o", &p("c.vtp"), "--mesher", "cgal", "--facet-size", "0.03"], "--max-triangles", 10.0);
        // 32³ random 4-label noise: ~18 000 corners where four labels meet
        let mut state = 12345u64;
        let noise: Vec<u32> = (0..32 * 32 * 32)
            .map(|_| {
                state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                (state >> 62) as u32
            })
            .collect();
        let image = mechatlas::image::LabelImage::new(noise, [32, 32, 32], [1.0; 3]).unwrap();
        mechatlas::image::write_labels(&dir.join("noise.tif"), &image, true).unwrap();
        refused_fast(&["mesh", &p("noise.tif"), "-o", &p("n.vtp"), "--mesher", "cgal"], "four or more labels meet", 10.0);
        // the default facet size on the doublet is far below the limit and meshes
        let o = mechatlas(&["mesh", &p("doublet.tif"), "-o", &p("c.vtp"), "--mesher", "cgal"]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
}

/// `--rec-axes zyx` reads dw3d's `.rec` order (points in the mask's (z, y, x) axes) and writes
/// it: the first and third columns exchanged, windings reversed so the cells keep positive
/// volumes; the default `xyz` takes the columns as they are.
#[test]
fn rec_axes_zyx_exchanges_x_and_z_and_keeps_the_orientation() {
    let dir = scratch("rec_axes");
    let p = |n: &str| dir.join(n).to_str().unwrap().to_string();
    // a doublet elongated along x (the image's last axis): cells at x ≈ 16 ± 5 in a 20×20×32 box
    let ph = mechatlas::image::phantoms::symmetric_doublet([20, 20, 32], [1.0; 3], 7.0, 8.0).unwrap();
    mechatlas::image::write_labels(&dir.join("d.tif"), &ph.image, true).unwrap();
    let o = mechatlas(&["mesh", &p("d.tif"), "-o", &p("d.vtp")]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = mechatlas(&["convert", &p("d.vtp"), &p("zyx.rec"), "--rec-axes", "zyx"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let ours = mechatlas::io::read_mesh(&dir.join("d.vtp")).unwrap().mesh;
    // read as the columns are, the file holds (z, y, x): its first column spans the long axis
    let raw = mechatlas::io::read_mesh(&dir.join("zyx.rec")).unwrap().mesh;
    for (a, b) in ours.vertices().iter().zip(raw.vertices()) {
        assert_eq!([a[2], a[1], a[0]], *b);
    }
    // read back with --rec-axes zyx: the same mesh, positive volumes, valid
    let info = |args: &[&str]| -> serde_json::Value {
        let o = mechatlas(args);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        serde_json::from_slice(&o.stdout).unwrap()
    };
    let back = info(&["info", &p("zyx.rec"), "--json", "--rec-axes", "zyx"]);
    let original = info(&["info", &p("d.vtp"), "--json"]);
    assert_eq!(back["valid"], true);
    for k in 0..2 {
        let (v, w) = (back["cells"][k]["volume"].as_f64().unwrap(), original["cells"][k]["volume"].as_f64().unwrap());
        assert!(v > 0.0 && (v - w).abs() <= 1e-9 * w, "cell {k}: {v} vs {w}");
    }
    let o = mechatlas(&["convert", &p("zyx.rec"), &p("back.vtp"), "--rec-axes", "zyx"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let round = mechatlas::io::read_mesh(&dir.join("back.vtp")).unwrap().mesh;
    assert_eq!(round.vertices(), ours.vertices());
    // read with the default order, the mirror image keeps its own consistent orientation too
    // (volumes equal), but its long axis is the first column
    let mirrored = info(&["info", &p("zyx.rec"), "--json"]);
    assert_eq!(mirrored["valid"], true);
}
