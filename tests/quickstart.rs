//! The quickstart example runs: on the phantom doublet's label TIFF it prints the three
//! interface tensions, within a few percent of the phantom's force-balance truth, and writes the
//! atlas. Cargo builds examples for `cargo test`; when only this test was built, it builds the
//! example itself.

use std::path::{Path, PathBuf};
use std::process::Command;

use mechatlas::LabelPair;
use mechatlas::image::phantoms::asymmetric_doublet_general;

/// `target/<profile>/examples/quickstart`, built if absent.
fn example_binary() -> PathBuf {
    let test_exe = std::env::current_exe().expect("the test binary has a path");
    let profile_dir = test_exe.parent().and_then(Path::parent).expect("tests run from target/<profile>/deps");
    let exe = profile_dir.join("examples").join(format!("quickstart{}", std::env::consts::EXE_SUFFIX));
    if !exe.exists() {
        let mut build = Command::new(env!("CARGO"));
        build.args(["build", "--example", "quickstart"]).current_dir(env!("CARGO_MANIFEST_DIR"));
        if profile_dir.file_name().is_some_and(|n| n == "release") {
            build.arg("--release");
        }
        assert!(build.status().expect("cargo runs").success(), "cannot build the quickstart example");
    }
    exe
}

#[test]
fn quickstart_recovers_the_phantom_tensions() {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("quickstart");
    std::fs::create_dir_all(&dir).unwrap();
    let phantom = asymmetric_doublet_general([96, 96, 100], [1.0; 3], 30.0, 22.0, 36.0, 55.0).unwrap();
    let labels = dir.join("labels.tif");
    mechatlas::write_labels(&labels, &phantom.image, true).unwrap();
    let atlas = dir.join("atlas.vtp");
    let _ = std::fs::remove_file(&atlas);

    let out = Command::new(example_binary()).arg(&labels).arg(&atlas).output().expect("the example runs");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "quickstart failed: {}", String::from_utf8_lossy(&out.stderr));

    let tensions: Vec<(String, f64)> = stdout
        .lines()
        .filter_map(|l| l.strip_prefix("tension "))
        .map(|l| {
            let (key, value) = l.split_once(' ').expect("`tension a-b value`");
            (key.to_string(), value.parse().expect("a number"))
        })
        .collect();
    assert_eq!(tensions.len(), phantom.truth.tensions.len(), "{stdout}");
    for (pair, truth) in &phantom.truth.tensions {
        let key = LabelPair::key_of(*pair);
        let got = tensions.iter().find(|(k, _)| *k == key).map(|x| x.1).unwrap_or_else(|| panic!("no tension {key}: {stdout}"));
        assert!((got - truth).abs() / truth < 0.08, "{key}: {got} vs truth {truth}");
    }
    assert_eq!(stdout.lines().filter(|l| l.starts_with("pressure ")).count(), 2, "{stdout}");
    let data = mechatlas::read_mesh(&atlas).expect("the atlas is a readable mesh");
    assert!(data.triangle_fields.iter().any(|f| f.name == "tension"));
}
