//! `mechatlas batch` and `mechatlas gather` over a short time series of synthetic doublets, and
//! the Snakemake workflow on the same frames: the tables over all frames hold exactly the values
//! of single `infer` runs, in natural frame order; a complete frame is skipped on a rerun and a
//! changed one redone; a corrupt frame fails alone; bad input is refused before any work.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn mechatlas(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_mechatlas")).args(args).output().expect("the binary runs")
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("mechatlas-batch-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn text(o: &Output) -> String {
    format!("{}{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr))
}

const RADIUS: f64 = 12.0;

/// A symmetric doublet whose cells are `separation` apart: γ_12/γ_01 = separation/radius.
fn write_doublet(path: &Path, separation: f64, spacing: [f64; 3]) {
    let phantom = mechatlas::image::phantoms::symmetric_doublet([40, 40, 48], spacing, RADIUS, separation).unwrap();
    mechatlas::image::write_labels(path, &phantom.image, true).unwrap();
}

/// Frames named so that plain byte order (t_1, t_10, t_2) differs from natural order
/// (t_1, t_2, t_10), each with its separation.
const FRAMES: [(&str, f64); 3] = [("t_1", 12.0), ("t_2", 14.0), ("t_10", 16.0)];
const OPTIONS: [&str; 4] = ["--tension", "yd", "--pressure", "laplace"];

fn write_frames(dir: &Path) {
    for (name, separation) in FRAMES {
        write_doublet(&dir.join(format!("{name}.npy")), separation, [1.0; 3]);
    }
}

fn rows(path: &Path) -> Vec<String> {
    std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display())).lines().map(String::from).collect()
}

fn batch(frames: &Path, out: &Path, extra: &[&str]) -> Output {
    let pattern = frames.join("t_*.npy");
    let mut args = vec!["batch", pattern.to_str().unwrap(), "--out", out.to_str().unwrap()];
    args.extend(OPTIONS);
    args.extend(extra);
    mechatlas(&args)
}

fn modified(path: &Path) -> std::time::SystemTime {
    std::fs::metadata(path).unwrap().modified().unwrap()
}

/// The long tables are each frame's own `infer` table, row for row, led by the frame's natural
/// position and name; the tensions follow the doublets' force balance.
fn check_long_tables_against_single_runs(frames: &Path, out: &Path, single: &Path) {
    let tensions = rows(&out.join("tensions.csv"));
    let pressures = rows(&out.join("pressures.csv"));
    assert_eq!(tensions[0], "frame,name,method,label_1,label_2,tension,std_error,std_error_method");
    assert_eq!(pressures[0], "frame,name,method,label,pressure,std_error,unit,std_error_method");
    let (mut t, mut p) = (1, 1);
    for (index, (name, separation)) in FRAMES.iter().enumerate() {
        let folder = single.join(name);
        if !folder.join("tensions.csv").exists() {
            let input = frames.join(format!("{name}.npy"));
            let mut args = vec!["infer", input.to_str().unwrap()];
            args.extend(OPTIONS);
            args.extend(["--csv", folder.to_str().unwrap()]);
            let o = mechatlas(&args);
            assert!(o.status.success(), "{}", text(&o));
        }
        for (long, own, at) in [(&tensions, "tensions.csv", &mut t), (&pressures, "pressures.csv", &mut p)] {
            let own_rows = rows(&folder.join(own));
            for row in &own_rows[1..] {
                assert_eq!(long[*at], format!("{index},{name},{row}"), "{own} of {name}");
                *at += 1;
            }
            assert_eq!(std::fs::read(out.join("frames").join(name).join(own)).unwrap(), std::fs::read(folder.join(own)).unwrap(), "{name}/{own}");
        }
        // Force balance of a symmetric doublet: γ_12 / γ_01 = D / r (SN eq. 19 on the phantom's angles).
        let value = |key: &str| -> f64 {
            let row = tensions.iter().find(|r| r.starts_with(&format!("{index},{name},yd,{key},"))).unwrap_or_else(|| panic!("{name} {key}"));
            row.split(',').nth(5).unwrap().parse().unwrap()
        };
        let ratio = value("1,2") / value("0,1");
        let truth = separation / RADIUS;
        assert!((ratio - truth).abs() < 0.1 * truth, "{name}: γ12/γ01 = {ratio}, force balance {truth}");
    }
    assert_eq!((t, p), (tensions.len(), pressures.len()), "no other rows");
}

#[test]
fn batch_tables_equal_single_runs_and_a_rerun_skips_complete_frames() {
    let dir = scratch("series");
    let (frames, out, single) = (dir.join("in"), dir.join("out"), dir.join("single"));
    std::fs::create_dir_all(&frames).unwrap();
    write_frames(&frames);
    let o = batch(&frames, &out, &["--jobs", "2"]);
    assert!(o.status.success(), "{}", text(&o));
    check_long_tables_against_single_runs(&frames, &out, &single);
    let status = rows(&out.join("frames.csv"));
    assert_eq!(status[0], "frame,name,input,status,seconds,message");
    for (index, (name, _)) in FRAMES.iter().enumerate() {
        assert!(status[index + 1].starts_with(&format!("{index},{name},")) && status[index + 1].contains(",done,"), "{}", status[index + 1]);
    }
    let png = std::fs::read(out.join("series.png")).unwrap();
    let info = png::Decoder::new(std::io::Cursor::new(png)).read_info().unwrap().info().clone();
    assert_eq!(info.width, 960, "the series plot");

    // A rerun finds every frame complete: nothing is rewritten, the tables are the same bytes.
    let json_of = |name: &str| out.join("frames").join(name).join("infer.json");
    let before: Vec<_> = FRAMES.iter().map(|(n, _)| (modified(&json_of(n)), std::fs::read(json_of(n)).unwrap())).collect();
    let table = std::fs::read(out.join("tensions.csv")).unwrap();
    let o = batch(&frames, &out, &[]);
    assert!(o.status.success(), "{}", text(&o));
    assert_eq!(String::from_utf8_lossy(&o.stdout).matches(" skipped ").count(), 3, "{}", text(&o));
    for ((name, _), (time, bytes)) in FRAMES.iter().zip(&before) {
        assert_eq!((&modified(&json_of(name)), &std::fs::read(json_of(name)).unwrap()), (time, bytes), "{name} was rewritten");
    }
    assert_eq!(std::fs::read(out.join("tensions.csv")).unwrap(), table);

    // `gather` alone rebuilds the same tables from the frame folders.
    std::fs::remove_file(out.join("tensions.csv")).unwrap();
    let o = mechatlas(&["gather", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", text(&o));
    assert_eq!(std::fs::read(out.join("tensions.csv")).unwrap(), table);

    // A changed frame is redone, the others are not; other options redo every frame.
    write_doublet(&frames.join("t_2.npy"), 15.0, [1.0; 3]);
    let o = batch(&frames, &out, &[]);
    assert!(o.status.success(), "{}", text(&o));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert_eq!((stdout.matches(" skipped ").count(), stdout.matches(" done ").count()), (2, 1), "{stdout}");
    assert!(stdout.lines().any(|l| l.contains("t_2") && l.contains(" done ")), "{stdout}");
    let o = batch(&frames, &out, &["--no-weights"]);
    assert!(o.status.success(), "{}", text(&o));
    assert_eq!(String::from_utf8_lossy(&o.stdout).matches(" done ").count(), 3, "{}", text(&o));
}

/// One ball in the medium: a valid image with no junction, on which inference fails.
fn write_ball(path: &Path) {
    let n = 24usize;
    let data = (0..n * n * n)
        .map(|i| {
            let [z, y, x] = [i / (n * n), (i / n) % n, i % n].map(|c| c as f64 - 11.5);
            u32::from(z * z + y * y + x * x < 64.0)
        })
        .collect();
    let image = mechatlas::image::LabelImage::new(data, [n, n, n], [1.0; 3]).unwrap();
    mechatlas::image::write_labels(path, &image, true).unwrap();
}

#[test]
fn failing_frames_fail_alone_and_a_rerun_redoes_only_them() {
    let dir = scratch("corrupt");
    let (frames, out) = (dir.join("in"), dir.join("out"));
    std::fs::create_dir_all(&frames).unwrap();
    write_frames(&frames);
    // t_2 cannot be read; t_5 reads and meshes but has no junction to infer from.
    std::fs::write(frames.join("t_2.npy"), b"\x93NUMPY\x01\x00garbage").unwrap();
    write_ball(&frames.join("t_5.npy"));
    let o = batch(&frames, &out, &[]);
    assert!(!o.status.success(), "a failed frame makes the exit code non-zero");
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(stderr.contains("2 of 4 frames failed") && stderr.contains("t_2.npy") && !stderr.contains("panicked"), "{stderr}");
    let tensions = rows(&out.join("tensions.csv"));
    assert!(tensions[1..].iter().all(|r| r.starts_with("0,t_1,") || r.starts_with("3,t_10,")), "{tensions:?}");
    assert!(tensions.iter().any(|r| r.starts_with("3,t_10,")), "the frames after the failed ones are kept");
    let status = rows(&out.join("frames.csv"));
    assert!(status[2].starts_with("1,t_2,") && status[2].contains(",failed,"), "{status:?}");
    assert!(status[3].starts_with("2,t_5,") && status[3].contains(",failed,") && status[3].contains("triple junction"), "{status:?}");
    assert!(std::fs::read_to_string(out.join("frames/t_2/error.txt")).unwrap().contains("t_2.npy"));
    let json_t1 = out.join("frames/t_1/infer.json");
    let before = modified(&json_t1);

    // Mended, t_2 is done on the rerun; t_1 and t_10 are skipped; t_5 fails again.
    write_doublet(&frames.join("t_2.npy"), 14.0, [1.0; 3]);
    let o = batch(&frames, &out, &[]);
    assert!(!o.status.success() && String::from_utf8_lossy(&o.stderr).contains("1 of 4 frames failed"), "{}", text(&o));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert_eq!((stdout.matches(" skipped ").count(), stdout.matches(" done ").count()), (2, 1), "{stdout}");
    assert_eq!(modified(&json_t1), before);
    assert!(!out.join("frames/t_2/error.txt").exists());
    assert!(rows(&out.join("tensions.csv")).iter().any(|r| r.starts_with("1,t_2,")));
}

#[test]
fn bad_input_is_refused_before_any_work() {
    let dir = scratch("bad");
    let out = dir.join("out");
    let refused = |args: &[&str], expect: &str| {
        let o = mechatlas(args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success() && err.contains(expect) && err.lines().count() == 1, "{args:?}: {err}");
    };
    let nothing = dir.join("none_*.tif");
    refused(&["batch", nothing.to_str().unwrap(), "--out", out.to_str().unwrap()], "matches no file");
    // Two voxel sizes in one series: refused, naming both files, before any frame is run.
    write_doublet(&dir.join("a.tif"), 14.0, [1.0; 3]);
    write_doublet(&dir.join("b.tif"), 14.0, [2.0, 1.0, 1.0]);
    let pattern = dir.join("*.tif");
    refused(&["batch", pattern.to_str().unwrap(), "--out", out.to_str().unwrap()], "differ in voxel size");
    let o = mechatlas(&["batch", pattern.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert!(String::from_utf8_lossy(&o.stderr).contains("a.tif") && String::from_utf8_lossy(&o.stderr).contains("b.tif"));
    assert!(!out.exists(), "nothing written");
    // Two frames of one name, an unknown extension, --jobs 0.
    write_doublet(&dir.join("a.npy"), 14.0, [1.0; 3]);
    let (a_tif, a_npy) = (dir.join("a.tif"), dir.join("a.npy"));
    refused(&["batch", a_tif.to_str().unwrap(), a_npy.to_str().unwrap(), "--out", out.to_str().unwrap()], "same frame name `a`");
    std::fs::write(dir.join("notes.txt"), "x").unwrap();
    refused(&["batch", dir.join("*").to_str().unwrap(), "--out", out.to_str().unwrap()], "notes.txt: not a label image");
    refused(&["batch", a_npy.to_str().unwrap(), "--out", out.to_str().unwrap(), "--jobs", "0"], "--jobs 0");
    refused(&["gather", dir.join("nowhere").to_str().unwrap()], "no frame folders");
}

/// The Python with snakemake: `MECHATLAS_PYTHON` when set (then snakemake must be there), else
/// the venv's when it has snakemake.
fn python_with_snakemake() -> Option<PathBuf> {
    let has = |p: &Path| Command::new(p).args(["-c", "import snakemake"]).output().is_ok_and(|o| o.status.success());
    if let Some(p) = std::env::var_os("MECHATLAS_PYTHON").map(PathBuf::from) {
        assert!(has(&p), "MECHATLAS_PYTHON={} has no snakemake: install comparisons/requirements.txt", p.display());
        return Some(p);
    }
    let venv = Path::new(env!("CARGO_MANIFEST_DIR")).join("comparisons/.venv/bin/python");
    has(&venv).then_some(venv)
}

#[test]
fn the_snakemake_workflow_gives_the_batch_tables() {
    let Some(python) = python_with_snakemake() else {
        eprintln!("skipped the Snakemake workflow: no Python with snakemake (set MECHATLAS_PYTHON, run `make test`)");
        return;
    };
    let dir = scratch("snakemake");
    let (frames, out, work) = (dir.join("in"), dir.join("out"), dir.join("work"));
    std::fs::create_dir_all(&frames).unwrap();
    std::fs::create_dir_all(&work).unwrap();
    write_frames(&frames);
    let snakefile = Path::new(env!("CARGO_MANIFEST_DIR")).join("workflow/Snakefile");
    let config = [
        format!("inputs={}", frames.join("t_*.npy").display()),
        format!("out={}", out.display()),
        format!("mechatlas={}", env!("CARGO_BIN_EXE_mechatlas")),
        format!("options={}", OPTIONS.join(" ")),
    ];
    let o = Command::new(&python)
        .args(["-m", "snakemake", "--snakefile", snakefile.to_str().unwrap(), "--directory", work.to_str().unwrap(), "--cores", "2", "--config"])
        .args(&config)
        .output()
        .unwrap();
    assert!(o.status.success(), "snakemake failed:\n{}", text(&o));
    check_long_tables_against_single_runs(&frames, &out, &dir.join("single"));
    assert!(out.join("series.png").is_file());
    // The batch command on the same frames and options writes the same long tables.
    let batch_out = dir.join("batch");
    let b = batch(&frames, &batch_out, &[]);
    assert!(b.status.success(), "{}", text(&b));
    for table in ["tensions.csv", "pressures.csv"] {
        assert_eq!(std::fs::read(out.join(table)).unwrap(), std::fs::read(batch_out.join(table)).unwrap(), "{table}");
    }
}
