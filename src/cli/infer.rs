//! `mechatlas infer (LABELS|MESH) ...`: tensions, pressures and stress, as JSON, CSV and an
//! atlas `.vtp` (tension per triangle, pressures of both sides, and a companion
//! `<atlas>_stress.vtp` with each cell's stress tensor and principal axes at its centroid).

use super::args::{MeshArgs, is_mesh_path};
use super::outputs::{OutputPlan, write_text};
use super::progress::Stage;
use anyhow::{Context, Result, bail};
use clap::{Args, ValueEnum};
use mechatlas::core::provenance::InputRecord;
use mechatlas::geometry::annulus_angles::AnnulusSpec;
use mechatlas::inference::{InferenceReport, InferenceRequest, PressureMethod, StdErrorMethod};
use mechatlas::run::{self, InferOptions, Meshed};
pub use mechatlas::run::InferOutcome;
use std::path::{Path, PathBuf};
use std::time::Instant;

#[derive(Copy, Clone, Debug, PartialEq, Eq, ValueEnum)]
pub enum PressureChoice {
    Laplace,
    Variational,
    None,
}

/// `--std-errors`: how standard errors are estimated (docs/design.md, "Standard errors").
#[derive(Copy, Clone, Debug, PartialEq, Eq, ValueEnum)]
pub enum StdErrorsChoice {
    /// The residual scatter of the equations (weighted least squares), where they carry at least
    /// 3 degrees of freedom.
    Model,
    /// Delete-one-junction-line jackknife (angle methods; deterministic).
    Jackknife,
    /// No standard errors.
    None,
}

impl StdErrorsChoice {
    fn method(self) -> StdErrorMethod {
        match self {
            StdErrorsChoice::Model => StdErrorMethod::Model,
            StdErrorsChoice::Jackknife => StdErrorMethod::Jackknife,
            StdErrorsChoice::None => StdErrorMethod::None,
        }
    }
    fn of(method: StdErrorMethod) -> Self {
        match method {
            StdErrorMethod::Model => StdErrorsChoice::Model,
            StdErrorMethod::Jackknife => StdErrorsChoice::Jackknife,
            StdErrorMethod::None => StdErrorsChoice::None,
        }
    }
}

#[derive(Copy, Clone, Debug, PartialEq, Eq, ValueEnum)]
pub enum AngleChoice {
    /// Annulus fits on meshes of label images (the voxel size is known), first-ring on mesh
    /// inputs (no voxel size to scale the annulus).
    Auto,
    /// Each interface fitted over an annulus around its junction line and carried to the line:
    /// beyond the distortion a segmentation leaves near junctions (see `--annulus`).
    Annulus,
    /// Second-order: first- and second-ring vertices extrapolated to the junction.
    Extrapolated,
    /// SN eq. 10 as printed: the first ring of triangles (first order in the mesh size).
    FirstRing,
}

/// Default annulus (inner, outer radius, slab half-width) in voxels.
pub const DEFAULT_ANNULUS_VOXELS: [f64; 3] = AnnulusSpec::DEFAULT_VOXELS;

#[derive(Args, Debug, Clone)]
pub struct InferArgs {
    /// Tension methods, comma-separated: yd, pyd, lami, ilami, loglami, variational, or all.
    /// Pressures and stress use the first one.
    #[arg(long, default_values_t = InferenceRequest::default().tensions.iter().map(|m| m.name().to_string()), value_delimiter = ',')]
    pub tension: Vec<String>,
    /// Turn off the junction-length weighting of the angle methods (SN eq. 42).
    #[arg(long)]
    pub no_weights: bool,
    /// Pressure method (exterior pressure 0).
    #[arg(long, value_enum, default_value_t = PressureChoice::of(InferenceRequest::default().pressure))]
    pub pressure: PressureChoice,
    /// Turn off the area weighting of Laplace's law (SN eq. 46).
    #[arg(long)]
    pub no_area_weights: bool,
    /// Per-cell stress tensors (SN eq. 53); needs pressures.
    #[arg(long)]
    pub stress: bool,
    /// Standard errors of tensions and pressures: model (residual scatter of the equations),
    /// jackknife (delete one junction line at a time; angle methods) or none. Either estimate is
    /// null ("not estimable", reason in std_error_note) with fewer than 3 degrees of freedom,
    /// e.g. on a single junction. They cover junction-to-junction scatter, not a bias shared by
    /// all junctions.
    #[arg(long, value_enum, default_value_t = StdErrorsChoice::of(InferenceRequest::default().std_errors))]
    pub std_errors: StdErrorsChoice,
    /// How junction angles are measured: auto (annulus on label images, first-ring on meshes),
    /// annulus (fits beyond the junction's segmentation distortion), first-ring (SN eq. 10) or
    /// extrapolated (second order; best on smooth meshes such as simulated foams).
    #[arg(long, value_enum, default_value_t = AngleChoice::Auto)]
    pub angles: AngleChoice,
    /// The annulus of `--angles annulus|auto`: inner radius, outer radius and slab half-width
    /// along the line, in voxels (the image's finest spacing; `--voxel-size` for mesh inputs).
    /// A line's angles are the trimmed mean of its fits (those nearest the line's median).
    #[arg(long, value_delimiter = ',', default_values_t = DEFAULT_ANNULUS_VOXELS)]
    pub annulus: Vec<f64>,
    /// Voxel size in mesh units, for `--angles annulus` on a mesh input.
    #[arg(long)]
    pub voxel_size: Option<f64>,
    /// Length unit of the mesh coordinates, carried into pressures [default: a label image's
    /// unit (see --unit), µm for a mesh input].
    #[arg(long)]
    pub length_unit: Option<String>,
}

/// Where one `infer` run writes its results (`batch` names its own files per frame instead).
#[derive(Args, Debug, Clone, Default)]
pub struct InferOutputs {
    /// Write the JSON result here.
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// Write tensions.csv, pressures.csv and stress.csv into this folder.
    #[arg(long)]
    pub csv: Option<PathBuf>,
    /// Write the atlas mesh (.vtp, .vtk or .ply) with per-triangle tension and pressures.
    #[arg(short = 'o', long = "output")]
    pub atlas: Option<PathBuf>,
}

// The flags' defaults are the library's `InferenceRequest::default()`, so that the command line
// and a library user get the same inference when neither chooses.
impl PressureChoice {
    fn of(method: Option<PressureMethod>) -> Self {
        match method {
            Some(PressureMethod::Laplace) => PressureChoice::Laplace,
            Some(PressureMethod::Variational) => PressureChoice::Variational,
            None => PressureChoice::None,
        }
    }
}

impl AngleChoice {
    fn choice(self) -> run::AngleChoice {
        match self {
            AngleChoice::Auto => run::AngleChoice::Auto,
            AngleChoice::Annulus => run::AngleChoice::Annulus,
            AngleChoice::Extrapolated => run::AngleChoice::Extrapolated,
            AngleChoice::FirstRing => run::AngleChoice::FirstRing,
        }
    }
}

impl InferArgs {
    /// The library's options of these flags.
    pub fn options(&self) -> InferOptions {
        InferOptions {
            tension: self.tension.clone(),
            length_weighting: !self.no_weights,
            pressure: match self.pressure {
                PressureChoice::Laplace => Some(PressureMethod::Laplace),
                PressureChoice::Variational => Some(PressureMethod::Variational),
                PressureChoice::None => None,
            },
            area_weighting: !self.no_area_weights,
            stress: self.stress,
            std_errors: self.std_errors.method(),
            angles: self.angles.choice(),
            annulus: self.annulus.clone(),
            voxel_size: self.voxel_size,
            length_unit: self.length_unit.clone(),
        }
    }

    pub fn request(&self) -> Result<InferenceRequest> {
        Ok(self.options().request()?)
    }
}

/// Reads (and meshes) `input` and infers the forces on it: the library's run
/// ([`mechatlas::run::infer_meshed`]) with progress on stderr.
pub fn infer_input(input: &Path, mesh_args: &MeshArgs, args: &InferArgs, quiet: bool) -> Result<InferOutcome> {
    let options = args.options();
    options.request()?;
    let mesh_options = mesh_args.options();
    let meshed = if is_mesh_path(input) {
        let t = Instant::now();
        let data = super::mesh_files::read(input).with_context(|| format!("cannot read mesh {}", input.display()))?;
        Meshed::Mesh { mesh: data.mesh, t_read: t.elapsed().as_secs_f64() }
    } else {
        Meshed::Labels(super::mesh::mesh_labels(input, mesh_args, quiet)?)
    };
    let record = InputRecord::of_file(input).with_context(|| format!("cannot read {} to hash it", input.display()))?;
    let stage = Stage::start("inferring forces", quiet);
    let outcome = run::infer_meshed(&input.display().to_string(), vec![record], meshed, &mesh_options, &options)?;
    stage.finish();
    Ok(outcome)
}

/// The files `infer` reads and writes, for the checks made before any work.
pub fn output_plan(input: &Path, args: &InferArgs, outputs: &InferOutputs) -> OutputPlan {
    let mut plan = OutputPlan::new().input("the input", input).output_opt("--json", outputs.json.as_deref());
    if let Some(atlas) = &outputs.atlas {
        plan = plan.output("-o", atlas);
        if args.stress {
            plan = plan.output("the atlas's stress file", &mechatlas::atlas::stress_path(atlas));
        }
    }
    if let Some(dir) = &outputs.csv {
        let mut files = vec!["tensions.csv"];
        if args.pressure != PressureChoice::None {
            files.push("pressures.csv");
        }
        if args.stress {
            files.push("stress.csv");
        }
        plan = plan.folder("--csv", dir, &files);
    }
    plan
}

pub fn run(input: &Path, mesh_args: &MeshArgs, args: &InferArgs, outputs: &InferOutputs, quiet: bool) -> Result<()> {
    if let Some(atlas) = &outputs.atlas {
        let format = mechatlas::io::MeshFormat::from_path(atlas).with_context(|| format!("cannot write atlas {}", atlas.display()))?;
        if matches!(format, mechatlas::io::MeshFormat::RecBinary | mechatlas::io::MeshFormat::RecText) {
            bail!("-o {}: a .rec mesh cannot carry the atlas fields (tension, pressures); write the atlas as .vtp, .vtk or .ply", atlas.display());
        }
    }
    args.request()?;
    output_plan(input, args, outputs).check()?;
    let outcome = infer_input(input, mesh_args, args, quiet)?;
    super::warnings::print(&outcome.warnings, quiet);
    write_outputs(&outcome, outputs)?;
    if outputs.json.is_none() {
        println!("{}", serde_json::to_string_pretty(&outcome.json)?);
    }
    Ok(())
}

/// Writes the JSON, CSV and atlas outputs that `outputs` asks for: the CSV tables and the atlas
/// first and the JSON last, so that a complete JSON means the run's other files are complete
/// (what `batch` checks to resume).
pub fn write_outputs(outcome: &InferOutcome, outputs: &InferOutputs) -> Result<()> {
    if let Some(dir) = &outputs.csv {
        write_csv(dir, &outcome.report)?;
    }
    if let Some(atlas) = &outputs.atlas {
        outcome.atlas().write(atlas).with_context(|| format!("cannot write atlas {}", atlas.display()))?;
    }
    if let Some(path) = &outputs.json {
        write_text(path, &serde_json::to_string_pretty(&outcome.json)?)?;
    }
    Ok(())
}

/// `tensions.csv`, `pressures.csv` and `stress.csv` ([`mechatlas::inference::tables`]) in `dir`.
fn write_csv(dir: &Path, report: &InferenceReport) -> Result<()> {
    use mechatlas::inference::tables::{pressures_csv, stress_csv, tensions_csv};
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let write = |name: &str, body: &[u8]| -> Result<()> {
        let p = dir.join(name);
        mechatlas::core::atomic_file::write_bytes_atomically(&p, body).with_context(|| format!("cannot write {}", p.display()))
    };
    write("tensions.csv", &tensions_csv(report)?)?;
    if let Some(body) = pressures_csv(report)? {
        write("pressures.csv", &body)?;
    }
    if let Some(body) = stress_csv(report)? {
        write("stress.csv", &body)?;
    }
    Ok(())
}

