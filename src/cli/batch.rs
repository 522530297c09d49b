//! `mechatlas batch INPUT... --out DIR [mesh and infer options]`: `infer` on every frame of a
//! time series, frames in parallel as memory allows, resumable, going on past a failing frame;
//! then the tables over all frames and their plot. `mechatlas gather DIR`: those tables and
//! the plot alone, from the frame folders that `batch` or the Snakemake workflow
//! (`workflow/Snakefile`, one `infer` job per frame) left in `DIR/frames/`. [`BATCH_RULES`]
//! states every rule (it is the `--help` text).

use super::args::{MeshArgs, is_mesh_path};
use super::infer::{InferArgs, InferOutputs, infer_input, write_outputs};
use super::outputs::OutputPlan;
use anyhow::{Context, Result, anyhow, bail};
use clap::Args;
use mechatlas::core::atomic_file::write_bytes_atomically;
use mechatlas::core::natural_order::natural_cmp;
use mechatlas::core::provenance::InputRecord;
use mechatlas::inference::frame_tables::{FrameTable, series_in_every_frame, stack};
use mechatlas::render::plot::{Line, Panel, line_plot};
use mechatlas::run::{SCHEMA_ID, options_json};
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

/// The rules of `batch`, shown by `mechatlas batch --help`.
pub const BATCH_RULES: &str = "\
Frames: every file the patterns match (quote a pattern, e.g. 'seg/t*.tif', so that the shell \
leaves it to batch; file names are taken as given), label images or meshes as `infer` takes them. \
A pattern that matches no file, an unknown extension or two frames with the same name are refused \
before any work.

Frame order: natural sort of the file names without their extension (t2 before t10); a frame's \
position in that order, from 0, is its `frame` in the tables.

Label identity across frames is the segmentation's: label 3 in one frame is taken to be the same \
cell as label 3 in every other (track the cells first if the segmentation does not).

Voxel size: every label image must have the same spacing and unit (from its metadata, or \
--spacing and --unit for all frames); frames that differ are refused before any work, naming two \
of them.

Frames at once: each frame's peak memory is estimated from its header as 128 MiB + 32 bytes per \
voxel (a mesh input: 128 MiB + 32 times its file size); batch runs min(the number of cores, 80 % \
of the available memory / the largest estimate, the number of frames) frames at once, at least 1, \
or --jobs N (said on stderr when the estimate allows fewer).

Resumable: a frame is skipped when DIR/frames/NAME/infer.json records the same mechatlas version, \
options and input bytes (size and SHA-256) and its tables are present. Every file is written \
atomically, infer.json last, so an interrupted frame is redone. A failing frame is reported (its \
message in DIR/frames/NAME/error.txt) and the others go on; the exit code is non-zero when any \
frame failed, and rerunning the same command redoes only the failed and missing frames.

Outputs: per frame, DIR/frames/NAME/infer.json, tensions.csv, pressures.csv, stress.csv (as \
`infer --json --csv` writes them) and atlas.vtp with --atlas; over all frames, DIR/tensions.csv, \
DIR/pressures.csv and DIR/stress.csv, each `frame,name` followed by the columns and rows of the \
frames' own tables (frame,name,method,label_1,label_2,tension,std_error,...), DIR/frames.csv (frame,name,input,status,seconds,message) and DIR/series.png (tension and pressure \
against frame for the interfaces and cells present in every frame, first tension method).";

/// Options of `mechatlas batch`.
#[derive(Args, Debug, Clone)]
pub struct BatchArgs {
    /// Frames: glob patterns (quoted: 'seg/t*.tif'; `*`, `?`, `[abc]`, `**`) or file names.
    #[arg(required = true)]
    pub inputs: Vec<String>,
    /// Output folder, created if missing (see the rules below for what goes in it).
    #[arg(long)]
    pub out: PathBuf,
    /// Frames inferred at once [default: as many as the cores and the memory estimate allow].
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Also write each frame's atlas, DIR/frames/NAME/atlas.vtp.
    #[arg(long)]
    pub atlas: bool,
    #[command(flatten)]
    pub mesh: MeshArgs,
    #[command(flatten)]
    pub infer: InferArgs,
}

/// Where a frame's files go: `DIR/frames/NAME/`.
pub fn frame_folder(out: &Path, name: &str) -> PathBuf {
    out.join("frames").join(name)
}

/// The per-frame JSON, written last: its presence with matching provenance marks the frame complete.
const FRAME_JSON: &str = "infer.json";
const FRAME_ERROR: &str = "error.txt";
const FRAME_ATLAS: &str = "atlas.vtp";
/// Every file a frame folder may hold, removed before a frame is redone so nothing stale stays.
const FRAME_FILES: [&str; 6] = [FRAME_JSON, "tensions.csv", "pressures.csv", "stress.csv", FRAME_ATLAS, "atlas_stress.vtp"];
/// The tables over all frames, in DIR.
const SERIES_TABLES: [&str; 3] = ["tensions.csv", "pressures.csv", "stress.csv"];
const STATUS_TABLE: &str = "frames.csv";
const SERIES_PLOT: &str = "series.png";

/// Bytes of the memory estimate every frame starts from, and per voxel of a label image: about
/// twice the peak of `infer` on Voronoi aggregates (docs/design.md), since a frame that runs out
/// of memory takes the others with it.
const FRAME_BASE_BYTES: u64 = 128 << 20;
const FRAME_BYTES_PER_VOXEL: u64 = 32;
/// Bytes of the estimate per byte of a mesh file.
const FRAME_BYTES_PER_MESH_BYTE: u64 = 32;
/// Share of the available memory that frames may take together.
const MEMORY_SHARE: f64 = 0.8;

/// One frame of the series.
#[derive(Debug, Clone)]
struct Frame {
    /// Position in natural order, from 0.
    index: usize,
    /// File name without its extension.
    name: String,
    input: PathBuf,
}

/// What happened to a frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Status {
    /// Inferred in this run.
    Done,
    /// Complete from an earlier run (same version, options and input bytes).
    Skipped,
    /// Failed in this run; the message says why.
    Failed,
    /// No complete outputs in the folder (`gather` only).
    Missing,
}

impl Status {
    fn name(self) -> &'static str {
        match self {
            Status::Done => "done",
            Status::Skipped => "skipped",
            Status::Failed => "failed",
            Status::Missing => "missing",
        }
    }
    fn has_outputs(self) -> bool {
        matches!(self, Status::Done | Status::Skipped)
    }
}

/// One row of `frames.csv`.
#[derive(Debug, Clone)]
pub struct FrameStatus {
    pub index: usize,
    pub name: String,
    pub input: String,
    pub status: Status,
    /// Seconds spent on the frame in this run.
    pub seconds: Option<f64>,
    pub message: String,
}

fn has_glob_syntax(s: &str) -> bool {
    s.contains(['*', '?', '['])
}

/// True for the extensions `infer` reads.
fn is_frame_file(path: &Path) -> bool {
    let ext = path.extension().and_then(|e| e.to_str()).map(|e| e.to_ascii_lowercase()).unwrap_or_default();
    matches!(ext.as_str(), "tif" | "tiff" | "npy") || is_mesh_path(path)
}

/// The frames named by `patterns`, in natural order of their names (see [`BATCH_RULES`]).
fn discover(patterns: &[String]) -> Result<Vec<Frame>> {
    let mut files: Vec<PathBuf> = Vec::new();
    for pattern in patterns {
        if has_glob_syntax(pattern) {
            let matches = glob::glob(pattern).map_err(|e| anyhow!("`{pattern}` is not a valid pattern ({e}); `*`, `?`, `[abc]` and `**` are accepted"))?;
            let before = files.len();
            for m in matches {
                let path = m.map_err(|e| anyhow!("`{pattern}`: cannot read {} ({})", e.path().display(), e.error()))?;
                if path.is_file() {
                    files.push(path);
                }
            }
            if files.len() == before {
                bail!("`{pattern}` matches no file; give label images (.tif, .tiff, .npy) or meshes (.vtp, .vtk, .ply, .rec) by name or by a quoted pattern such as 'seg/t*.tif'");
            }
        } else {
            let path = PathBuf::from(pattern);
            if !path.is_file() {
                bail!("{pattern}: no such file; give label images (.tif, .tiff, .npy) or meshes (.vtp, .vtk, .ply, .rec) by name or by a quoted pattern such as 'seg/t*.tif'");
            }
            files.push(path);
        }
    }
    if let Some(other) = files.iter().find(|p| !is_frame_file(p)) {
        bail!("{}: not a label image (.tif, .tiff, .npy) or a mesh (.vtp, .vtk, .ply, .rec); narrow the pattern", other.display());
    }
    let mut frames: Vec<Frame> = Vec::new();
    for path in files {
        let name = path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
        if let Some(other) = frames.iter().find(|f| f.name == name) {
            if std::fs::canonicalize(&other.input).ok() == std::fs::canonicalize(&path).ok() {
                continue;
            }
            bail!(
                "{} and {} have the same frame name `{name}` (the file name without its extension); each frame needs its own name",
                other.input.display(),
                path.display()
            );
        }
        frames.push(Frame { index: 0, name, input: path });
    }
    frames.sort_by(|a, b| natural_cmp(&a.name, &b.name));
    for (i, f) in frames.iter_mut().enumerate() {
        f.index = i;
    }
    Ok(frames)
}

/// A frame's memory estimate in bytes, or the reason its header cannot be read (then the frame
/// fails, and the others go on), with the label image's spacing and unit.
struct Planned {
    estimate: Result<u64, String>,
    spacing: Option<([f64; 3], String)>,
}

fn plan_frame(frame: &Frame, mesh: &MeshArgs) -> Planned {
    if is_mesh_path(&frame.input) {
        let bytes = std::fs::metadata(&frame.input).map(|m| m.len()).map_err(|e| format!("cannot read {}: {e}", frame.input.display()));
        return Planned { estimate: bytes.map(|b| FRAME_BASE_BYTES.saturating_add(b.saturating_mul(FRAME_BYTES_PER_MESH_BYTE))), spacing: None };
    }
    match mechatlas::image::read_header(&frame.input, mesh.spacing, mesh.unit.as_deref()) {
        Ok(h) => Planned {
            estimate: Ok(FRAME_BASE_BYTES.saturating_add(h.voxels().saturating_mul(FRAME_BYTES_PER_VOXEL))),
            spacing: Some((h.spacing, h.unit)),
        },
        Err(e) => Planned { estimate: Err(format!("cannot read label image {}: {e}", frame.input.display())), spacing: None },
    }
}

/// Refuses frames whose voxel sizes or units differ (relative tolerance 1e-6, the precision of
/// TIFF resolution rationals), naming the first frame and the first that differs.
fn check_one_spacing(frames: &[Frame], plans: &[Planned]) -> Result<()> {
    let mut first: Option<(&Frame, &([f64; 3], String))> = None;
    for (f, p) in frames.iter().zip(plans) {
        let Some(s) = &p.spacing else { continue };
        match first {
            None => first = Some((f, s)),
            Some((f0, s0)) => {
                let same = s0.1 == s.1 && s0.0.iter().zip(&s.0).all(|(a, b)| (a - b).abs() <= 1e-6 * a.abs().max(b.abs()));
                if !same {
                    bail!(
                        "the frames differ in voxel size: {} has spacing {:?} {} and {} has {:?} {}; one series needs one voxel size (check the files, or give --spacing Z,Y,X and --unit for every frame)",
                        f0.input.display(),
                        s0.0,
                        s0.1,
                        f.input.display(),
                        s.0,
                        s.1
                    );
                }
            }
        }
    }
    Ok(())
}

fn gib(bytes: u64) -> f64 {
    bytes as f64 / (1u64 << 30) as f64
}

/// Frames at once (see [`BATCH_RULES`]) and the sentence that explains the choice.
fn frames_at_once(requested: Option<usize>, largest: u64, frames: usize) -> (usize, String) {
    let cores = std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1);
    let available = super::memory::available_bytes();
    let by_memory = available.map(|a| ((a as f64 * MEMORY_SHARE) / largest.max(1) as f64).floor() as usize);
    let memory_text = match available {
        Some(a) => format!("{:.2} GiB available", gib(a)),
        None => "available memory unknown".to_string(),
    };
    let want = requested.unwrap_or(cores);
    let k = match (requested, by_memory) {
        (Some(j), _) => j,
        (None, Some(m)) => want.min(m),
        (None, None) => 1,
    }
    .min(frames)
    .max(1);
    let mut why = format!("{k} at once (largest frame estimated at {:.2} GiB, {memory_text}, {cores} cores)", gib(largest));
    if let (Some(_), Some(m)) = (requested, by_memory)
        && k > m.max(1)
    {
        why.push_str(&format!("; --jobs {k} is more than the memory estimate allows ({})", m.max(1)));
    }
    (k, why)
}

/// True when `folder` holds a complete result of `frame` under `options`: an `infer.json` of
/// this schema and version whose provenance records these options and the input's bytes, and
/// the tables (and atlas) it implies.
fn is_complete(folder: &Path, frame: &Frame, options: &serde_json::Value, atlas: bool) -> bool {
    let Ok(text) = std::fs::read_to_string(folder.join(FRAME_JSON)) else { return false };
    let Ok(json) = serde_json::from_str::<serde_json::Value>(&text) else { return false };
    let provenance = &json["provenance"];
    if json["schema"] != SCHEMA_ID || provenance["version"] != env!("CARGO_PKG_VERSION") || &provenance["options"] != options {
        return false;
    }
    let Ok(record) = InputRecord::of_file(&frame.input) else { return false };
    let recorded = &provenance["inputs"][0];
    if recorded["bytes"] != record.bytes || recorded["sha256"] != record.sha256.as_str() {
        return false;
    }
    let mut needed = vec!["tensions.csv"];
    if json["pressures"].is_object() {
        needed.push("pressures.csv");
    }
    if json["stress"].is_object() {
        needed.push("stress.csv");
    }
    if atlas {
        needed.push(FRAME_ATLAS);
    }
    needed.iter().all(|f| folder.join(f).is_file())
}

/// The text of a panic's payload.
fn panic_text(payload: &(dyn std::any::Any + Send)) -> String {
    payload.downcast_ref::<&str>().map(|s| s.to_string()).or_else(|| payload.downcast_ref::<String>().cloned()).unwrap_or_default()
}

/// Infers one frame into its folder, or finds it complete; never returns an error, a failure is
/// the frame's status (its message also written to `error.txt`).
fn run_frame(frame: &Frame, planned: &Planned, args: &BatchArgs, options: &serde_json::Value) -> FrameStatus {
    let clock = Instant::now();
    let folder = frame_folder(&args.out, &frame.name);
    let status = |status: Status, message: String| FrameStatus {
        index: frame.index,
        name: frame.name.clone(),
        input: frame.input.display().to_string(),
        status,
        seconds: Some(clock.elapsed().as_secs_f64()),
        message,
    };
    if is_complete(&folder, frame, options, args.atlas) {
        let _ = std::fs::remove_file(folder.join(FRAME_ERROR));
        return status(Status::Skipped, String::new());
    }
    let result = (|| -> Result<usize> {
        if let Err(reason) = &planned.estimate {
            bail!("{reason}");
        }
        for f in FRAME_FILES {
            match std::fs::remove_file(folder.join(f)) {
                Err(e) if e.kind() != std::io::ErrorKind::NotFound => bail!("cannot remove the old {}: {e}", folder.join(f).display()),
                _ => {}
            }
        }
        let outputs = InferOutputs {
            json: Some(folder.join(FRAME_JSON)),
            csv: Some(folder.clone()),
            atlas: args.atlas.then(|| folder.join(FRAME_ATLAS)),
        };
        let outcome = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| infer_input(&frame.input, &args.mesh, &args.infer, true)))
            .map_err(|p| anyhow!("internal error (a panic, please report it): {}", panic_text(p.as_ref())))??;
        write_outputs(&outcome, &outputs)?;
        Ok(outcome.warnings.len())
    })();
    match result {
        Ok(warnings) => {
            let _ = std::fs::remove_file(folder.join(FRAME_ERROR));
            status(Status::Done, if warnings > 0 { format!("{warnings} warnings (in infer.json)") } else { String::new() })
        }
        Err(e) => {
            let message = crate::one_sentence(&e);
            let _ = write_bytes_atomically(&folder.join(FRAME_ERROR), format!("{message}\n").as_bytes());
            status(Status::Failed, message)
        }
    }
}

/// Refuses a frame that lies inside `DIR/frames/`, where batch replaces and removes files.
fn refuse_inputs_in_frame_folders(frames: &[Frame], out: &Path) -> Result<()> {
    let Ok(root) = std::fs::canonicalize(out.join("frames")) else { return Ok(()) };
    for f in frames {
        if std::fs::canonicalize(&f.input).is_ok_and(|p| p.starts_with(&root)) {
            bail!("{}: a frame inside {}, where batch writes and removes the frames' outputs; move it out or choose another --out", f.input.display(), root.display());
        }
    }
    Ok(())
}

fn status_line(s: &FrameStatus, total: usize) -> String {
    let seconds = s.seconds.map_or(String::new(), |t| format!(" in {t:.1} s"));
    let message = if s.message.is_empty() { String::new() } else { format!(": {}", s.message) };
    format!("[{}/{}] {}: {}{seconds}{message}", s.index + 1, total, s.name, s.status.name())
}

pub fn run(args: &BatchArgs, quiet: bool) -> Result<()> {
    if args.jobs == Some(0) {
        bail!("--jobs 0: give at least 1 frame at once");
    }
    args.infer.request()?;
    let frames = discover(&args.inputs)?;
    let mut plan = OutputPlan::new();
    for f in &frames {
        plan = plan.input(&format!("frame {}", f.name), &f.input);
    }
    let mut top: Vec<&str> = SERIES_TABLES.to_vec();
    top.extend([STATUS_TABLE, SERIES_PLOT]);
    plan = plan.folder("--out", &args.out, &top);
    refuse_inputs_in_frame_folders(&frames, &args.out)?;
    let plans: Vec<Planned> = frames.iter().map(|f| plan_frame(f, &args.mesh)).collect();
    check_one_spacing(&frames, &plans)?;
    plan.check()?;
    // Every frame gets its folder before any work, so that a frame's position is the same for
    // `gather`, which counts the folders.
    for f in &frames {
        let folder = frame_folder(&args.out, &f.name);
        std::fs::create_dir_all(&folder).with_context(|| format!("cannot create the frame folder {}", folder.display()))?;
    }
    let largest = plans.iter().filter_map(|p| p.estimate.as_ref().ok()).copied().max().unwrap_or(FRAME_BASE_BYTES);
    let (at_once, why) = frames_at_once(args.jobs, largest, frames.len());
    if !quiet {
        eprintln!("batch: {} frames into {}, {why}", frames.len(), args.out.display());
    }
    // The provenance options `infer` records: mesher options only for a label image.
    let infer_options = args.infer.options();
    let label_options = options_json(Some(&args.mesh.options()), &infer_options);
    let mesh_options = options_json(None, &infer_options);
    let next = AtomicUsize::new(0);
    let results: Mutex<Vec<Option<FrameStatus>>> = Mutex::new(vec![None; frames.len()]);
    std::thread::scope(|scope| {
        for _ in 0..at_once {
            scope.spawn(|| {
                loop {
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    let Some(frame) = frames.get(i) else { break };
                    let options = if is_mesh_path(&frame.input) { &mesh_options } else { &label_options };
                    let status = run_frame(frame, &plans[i], args, options);
                    if !quiet {
                        eprintln!("{}", status_line(&status, frames.len()));
                    }
                    if let Ok(mut r) = results.lock() {
                        r[i] = Some(status);
                    }
                }
            });
        }
    });
    let statuses: Vec<FrameStatus> = results
        .into_inner()
        .map_err(|_| anyhow!("internal error: a frame worker stopped"))?
        .into_iter()
        .zip(&frames)
        .map(|(s, f)| {
            s.unwrap_or_else(|| FrameStatus {
                index: f.index,
                name: f.name.clone(),
                input: f.input.display().to_string(),
                status: Status::Failed,
                seconds: None,
                message: "not run (internal error)".into(),
            })
        })
        .collect();
    let gathered = gather(&args.out, &statuses);
    print_table(&statuses);
    let failed: Vec<&FrameStatus> = statuses.iter().filter(|s| s.status == Status::Failed).collect();
    if let Some(first) = failed.first() {
        bail!(
            "{} of {} frames failed (first: {}: {}); the other frames' results are in {}; rerun the same command to redo only the failed frames",
            failed.len(),
            statuses.len(),
            first.name,
            first.message,
            args.out.display()
        );
    }
    gathered
}

fn print_table(statuses: &[FrameStatus]) {
    let width = statuses.iter().map(|s| s.name.len()).max().unwrap_or(4).max(4);
    println!("{:>5}  {:<width$}  {:<7}  {:>8}  message", "frame", "name", "status", "seconds");
    for s in statuses {
        let seconds = s.seconds.map_or("-".to_string(), |t| format!("{t:.2}"));
        println!("{:>5}  {:<width$}  {:<7}  {:>8}  {}", s.index, s.name, s.status.name(), seconds, s.message);
    }
}

/// The tables over all frames, `frames.csv` and `series.png` in `out`, from the folders of the
/// frames whose status has outputs; a table no frame has is removed (so none is stale).
pub fn gather(out: &Path, statuses: &[FrameStatus]) -> Result<()> {
    let mut tables: [Vec<(usize, String, Vec<u8>)>; 3] = Default::default();
    let mut statuses = statuses.to_vec();
    for s in statuses.iter_mut().filter(|s| s.status.has_outputs()) {
        let folder = frame_folder(out, &s.name);
        let read = || -> Result<[Option<Vec<u8>>; 3]> {
            let json: serde_json::Value = serde_json::from_slice(&std::fs::read(folder.join(FRAME_JSON))?)?;
            let want = [true, json["pressures"].is_object(), json["stress"].is_object()];
            let mut found: [Option<Vec<u8>>; 3] = Default::default();
            for ((name, wanted), slot) in SERIES_TABLES.iter().zip(want).zip(found.iter_mut()) {
                if wanted {
                    let p = folder.join(name);
                    *slot = Some(std::fs::read(&p).with_context(|| format!("cannot read {}", p.display()))?);
                }
            }
            Ok(found)
        };
        match read() {
            Ok(found) => {
                for (table, body) in tables.iter_mut().zip(found) {
                    if let Some(body) = body {
                        table.push((s.index, s.name.clone(), body));
                    }
                }
            }
            Err(e) => {
                s.status = Status::Missing;
                s.message = format!("outputs unreadable: {}", crate::one_sentence(&e));
            }
        }
    }
    let mut status_csv = csv::Writer::from_writer(Vec::new());
    status_csv.write_record(["frame", "name", "input", "status", "seconds", "message"])?;
    for s in &statuses {
        let seconds = s.seconds.map_or(String::new(), mechatlas::inference::tables::shortest);
        status_csv.write_record([s.index.to_string(), s.name.clone(), s.input.clone(), s.status.name().into(), seconds, s.message.clone()])?;
    }
    let body = status_csv.into_inner().map_err(|e| anyhow!("cannot build {STATUS_TABLE}: {e}"))?;
    write_bytes_atomically(&out.join(STATUS_TABLE), &body).with_context(|| format!("cannot write {}", out.join(STATUS_TABLE).display()))?;
    let mut stacked: [Option<Vec<u8>>; 3] = Default::default();
    for ((name, table), slot) in SERIES_TABLES.iter().zip(&tables).zip(stacked.iter_mut()) {
        let path = out.join(name);
        let frames: Vec<FrameTable> = table.iter().map(|(frame, n, csv)| FrameTable { frame: *frame, name: n, csv }).collect();
        match stack(&frames)? {
            Some(body) => {
                write_bytes_atomically(&path, &body).with_context(|| format!("cannot write {}", path.display()))?;
                *slot = Some(body);
            }
            None => match std::fs::remove_file(&path) {
                Err(e) if e.kind() != std::io::ErrorKind::NotFound => bail!("cannot remove the stale {}: {e}", path.display()),
                _ => {}
            },
        }
    }
    let Some(tensions) = &stacked[0] else {
        let _ = std::fs::remove_file(out.join(SERIES_PLOT));
        bail!("no frame in {} has complete outputs: nothing to gather (see {})", out.join("frames").display(), out.join(STATUS_TABLE).display());
    };
    let plot = series_plot(tensions, stacked[1].as_deref())?;
    plot.write_png(&out.join(SERIES_PLOT))?;
    Ok(())
}

/// The first value of `column` in a CSV table.
fn first_field(table: &[u8], column: &str) -> Option<String> {
    let mut reader = csv::Reader::from_reader(table);
    let at = reader.headers().ok()?.iter().position(|h| h == column)?;
    reader.records().next()?.ok()?.get(at).map(String::from)
}

/// Tension (first method) and pressure against frame for the interfaces and cells present in
/// every frame.
fn series_plot(tensions: &[u8], pressures: Option<&[u8]>) -> Result<mechatlas::render::Picture> {
    let lines = |s: Vec<mechatlas::inference::frame_tables::Series>| -> Vec<Line> {
        s.into_iter().map(|s| Line { name: s.key, points: s.points.into_iter().map(|(f, v)| [f as f64, v]).collect() }).collect()
    };
    let method = first_field(tensions, "method").unwrap_or_default();
    let mut panels = vec![Panel {
        title: format!("tension of each interface in every frame ({method})"),
        unit: "relative: mean 1 in each frame".into(),
        lines: lines(series_in_every_frame(tensions, &["label_1", "label_2"], "tension", None)?),
    }];
    if let Some(p) = pressures {
        let method = first_field(p, "method").unwrap_or_default();
        let unit = first_field(p, "unit").unwrap_or_default();
        panels.push(Panel { title: format!("pressure of each cell in every frame ({method})"), unit, lines: lines(series_in_every_frame(p, &["label"], "pressure", None)?) });
    }
    Ok(line_plot(&panels, "frame", 960, 300 * panels.len() as u32 + 60))
}

/// `mechatlas gather DIR`: every folder of `DIR/frames/`, in natural order of its name, is a
/// frame; one with an `infer.json` is gathered, one without is reported missing (with its
/// `error.txt` when present).
pub fn run_gather(out: &Path, quiet: bool) -> Result<()> {
    let frames_dir = out.join("frames");
    let entries = std::fs::read_dir(&frames_dir).with_context(|| format!("{}: no frame folders to gather (batch and the workflow write DIR/frames/NAME/)", frames_dir.display()))?;
    let mut names: Vec<String> = Vec::new();
    for entry in entries {
        let entry = entry.with_context(|| format!("cannot list {}", frames_dir.display()))?;
        if entry.path().is_dir() {
            names.push(entry.file_name().to_string_lossy().into_owned());
        }
    }
    names.sort_by(|a, b| natural_cmp(a, b));
    OutputPlan::new().folder("DIR", out, &[SERIES_TABLES[0], SERIES_TABLES[1], SERIES_TABLES[2], STATUS_TABLE, SERIES_PLOT]).check()?;
    let statuses: Vec<FrameStatus> = names
        .iter()
        .enumerate()
        .map(|(index, name)| {
            let folder = frame_folder(out, name);
            let json = std::fs::read(folder.join(FRAME_JSON)).ok().and_then(|b| serde_json::from_slice::<serde_json::Value>(&b).ok());
            let (status, message) = match &json {
                Some(_) => (Status::Done, String::new()),
                None => {
                    let error = std::fs::read_to_string(folder.join(FRAME_ERROR)).map(|t| t.trim().to_string());
                    (Status::Missing, error.unwrap_or_else(|_| format!("no readable {FRAME_JSON}")))
                }
            };
            let input = json.as_ref().and_then(|j| j["input"].as_str().map(String::from)).unwrap_or_default();
            FrameStatus { index, name: name.clone(), input, status, seconds: None, message }
        })
        .collect();
    for s in statuses.iter().filter(|s| s.status == Status::Missing) {
        if !quiet {
            eprintln!("gather: frame {} has no complete outputs ({}); left out of the tables", s.name, s.message);
        }
    }
    gather(out, &statuses)?;
    if !quiet {
        let done = statuses.iter().filter(|s| s.status.has_outputs()).count();
        eprintln!("gather: {done} of {} frames into {}", statuses.len(), out.display());
    }
    Ok(())
}
