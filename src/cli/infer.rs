//! `mechatlas infer (LABELS|MESH) ...`: tensions, pressures and stress, as JSON, CSV and an
//! atlas `.vtp` (tension per triangle, pressures of both sides, and a companion
//! `<atlas>_stress.vtp` with each cell's stress tensor and principal axes at its centroid).

use super::args::{MeshArgs, is_mesh_path};
use super::outputs::{OutputPlan, write_text};
use super::progress::Stage;
use anyhow::{Context, Result, bail};
use clap::{Args, ValueEnum};
use mechatlas::atlas::Atlas;
use mechatlas::core::provenance::{InputRecord, Provenance};
use mechatlas::core::{StageTimings, Warning, WarningsReport};
use mechatlas::geometry::{AngleEstimator, MeshGeometry};
use mechatlas::geometry::annulus_angles::AnnulusSpec;
use mechatlas::inference::{InferenceReport, InferenceRequest, PressureMethod, TensionMethod, infer};
use mechatlas::io::read_mesh;
use mechatlas::mesh::{MeshCounts, MultiMaterialMesh};
use mechatlas::mesher::report::MeshReport;
use std::path::{Path, PathBuf};
use std::time::Instant;

#[derive(Copy, Clone, Debug, PartialEq, Eq, ValueEnum)]
pub enum PressureChoice {
    Laplace,
    Variational,
    None,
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
    /// How junction angles are measured: auto (annulus on label images, first-ring on meshes),
    /// annulus (fits beyond the junction's segmentation distortion), first-ring (SN eq. 10) or
    /// extrapolated (second order; best on smooth meshes such as simulated foams).
    #[arg(long, value_enum, default_value_t = AngleChoice::Auto)]
    pub angles: AngleChoice,
    /// The annulus of `--angles annulus|auto`: inner radius, outer radius and slab half-width
    /// along the line, in voxels (the image's largest spacing; `--voxel-size` for mesh inputs).
    #[arg(long, value_delimiter = ',', default_values_t = DEFAULT_ANNULUS_VOXELS)]
    pub annulus: Vec<f64>,
    /// Voxel size in mesh units, for `--angles annulus` on a mesh input.
    #[arg(long)]
    pub voxel_size: Option<f64>,
    /// Length unit of the mesh coordinates, carried into pressures [default: a label image's
    /// unit (see --unit), µm for a mesh input].
    #[arg(long)]
    pub length_unit: Option<String>,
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

impl InferArgs {
    pub fn request(&self) -> Result<InferenceRequest> {
        let mut tensions = Vec::new();
        for name in &self.tension {
            if name == "all" {
                tensions.extend(TensionMethod::ALL);
            } else {
                match TensionMethod::from_name(name) {
                    Some(m) => tensions.push(m),
                    None => bail!("unknown tension method `{name}`; accepted: yd, pyd, lami, ilami, loglami, variational, all"),
                }
            }
        }
        let mut seen = Vec::new();
        tensions.retain(|m| if seen.contains(m) { false } else { seen.push(*m); true });
        if self.stress && self.pressure == PressureChoice::None {
            bail!("--stress needs pressures: choose --pressure laplace or variational");
        }
        Ok(InferenceRequest {
            tensions,
            length_weighting: !self.no_weights,
            angle_estimator: match self.angles {
                AngleChoice::Extrapolated => AngleEstimator::Extrapolated,
                AngleChoice::FirstRing | AngleChoice::Auto | AngleChoice::Annulus => AngleEstimator::FirstRing,
            },
            annulus: None,
            pressure: match self.pressure {
                PressureChoice::Laplace => Some(PressureMethod::Laplace),
                PressureChoice::Variational => Some(PressureMethod::Variational),
                PressureChoice::None => None,
            },
            area_weighting: !self.no_area_weights,
            stress: self.stress,
            length_unit: self.length_unit.clone().unwrap_or(InferenceRequest::default().length_unit),
        })
    }
}

/// The schema of the `infer` JSON (docs/schema/infer.schema.json), written as its `"schema"`.
pub const SCHEMA_ID: &str = "mechatlas/infer/1";

/// Every option of an `infer` run, defaults included, for the provenance (mesher options only
/// for a label image).
fn options_json(mesh_args: &MeshArgs, args: &InferArgs, mesh_input: bool) -> serde_json::Value {
    let mesher = (!mesh_input).then(|| {
        serde_json::json!({
            "mesher": mesh_args.mesher.0.as_str(), "border": mesh_args.border.0.as_str(), "spacing": mesh_args.spacing, "min_distance": mesh_args.min_distance,
            "subvoxel": !mesh_args.no_subvoxel, "facet_size": mesh_args.facet_size, "facet_distance": mesh_args.facet_distance,
            "facet_angle": mesh_args.facet_angle, "features": !mesh_args.no_features, "seed": mesh_args.seed,
        })
    });
    let name = |v: Option<clap::builder::PossibleValue>| v.map(|v| v.get_name().to_string());
    serde_json::json!({
        "tension": args.tension, "length_weighting": !args.no_weights, "pressure": name(args.pressure.to_possible_value()),
        "area_weighting": !args.no_area_weights, "stress": args.stress, "angles": name(args.angles.to_possible_value()),
        "annulus": args.annulus, "voxel_size": args.voxel_size, "length_unit": args.length_unit, "mesh": mesher,
    })
}

/// Everything `infer` produces, for the CLI and the demo.
pub struct InferOutcome {
    pub mesh: MultiMaterialMesh,
    pub report: InferenceReport,
    /// The mesher's warnings (stage `"mesh"`) followed by the inference's.
    pub warnings: Vec<Warning>,
    pub json: serde_json::Value,
    /// Length unit of the mesh coordinates (the JSON's `unit`).
    pub length_unit: String,
}

/// The annulus of `args` for an input whose voxel size is `voxel` (None for meshes), and the
/// JSON that reports the choice.
fn choose_angles(args: &InferArgs, voxel: Option<f64>) -> Result<(Option<AnnulusSpec>, serde_json::Value)> {
    let [inner, outer, slab] = match args.annulus[..] {
        [a, b, c] if a > 0.0 && b > a && c > 0.0 && b.is_finite() && c.is_finite() => [a, b, c],
        _ => bail!("--annulus {:?}: expected three numbers INNER,OUTER,SLAB with 0 < INNER < OUTER and SLAB > 0 (voxels)", args.annulus),
    };
    if let Some(h) = args.voxel_size
        && !(h.is_finite() && h > 0.0)
    {
        bail!("--voxel-size {h}: expected a finite voxel size > 0 in mesh units");
    }
    let voxel = args.voxel_size.or(voxel);
    let annulus_json = |h: f64, why: &str| {
        serde_json::json!({"estimator": "annulus", "annulus_voxels": [inner, outer, slab], "voxel_size": h, "min_cell_radius": AnnulusSpec::scaled(h, inner, outer, slab).min_cell_radius, "fallback": "first-ring", "chosen_because": why})
    };
    Ok(match (args.angles, voxel) {
        (AngleChoice::Annulus, None) => bail!("--angles annulus on a mesh input needs --voxel-size (the voxel size in mesh units) to scale the annulus"),
        (AngleChoice::Annulus, Some(h)) => (Some(AnnulusSpec::scaled(h, inner, outer, slab)), annulus_json(h, "requested")),
        (AngleChoice::Auto, Some(h)) => (
            Some(AnnulusSpec::scaled(h, inner, outer, slab)),
            annulus_json(h, "auto: a label image (or --voxel-size) gives the voxel scale; annulus fits read the angles beyond the junction's segmentation distortion"),
        ),
        (AngleChoice::Auto, None) => (
            None,
            serde_json::json!({"estimator": "first-ring", "chosen_because": "auto: a mesh input has no voxel size to scale an annulus (give --voxel-size to use one)"}),
        ),
        (AngleChoice::FirstRing, _) => (None, serde_json::json!({"estimator": "first-ring", "chosen_because": "requested"})),
        (AngleChoice::Extrapolated, _) => (None, serde_json::json!({"estimator": "extrapolated", "chosen_because": "requested"})),
    })
}

pub fn infer_input(input: &Path, mesh_args: &MeshArgs, args: &InferArgs, quiet: bool) -> Result<InferOutcome> {
    let mut request = args.request()?;
    let mut timings = StageTimings::default();
    let mut warnings: Vec<Warning> = Vec::new();
    // `border`: how the image border was treated; a mesh file carries its own crop faces.
    let (mesh, mesher, spacing, border, mesh_report) = if is_mesh_path(input) {
        let t = Instant::now();
        let data = read_mesh(input).with_context(|| format!("cannot read mesh {}", input.display()))?;
        timings.push("read", t.elapsed().as_secs_f64());
        let report = MeshReport::of(&data.mesh, None);
        warnings.extend(report.warnings.iter().map(|w| w.clone().in_stage("mesh_report")));
        (data.mesh, serde_json::Value::Null, serde_json::Value::Null, serde_json::json!("from the mesh file"), report)
    } else {
        let super::mesh::MeshedLabels { spacing, unit, meshed, report, t_read, t_report } =
            super::mesh::mesh_labels(input, mesh_args, quiet)?;
        if args.length_unit.is_none() {
            request.length_unit = unit;
        }
        timings.push("read", t_read);
        timings.push("report", t_report);
        timings.push("mesh", meshed.timings.total());
        timings.extend_prefixed("mesh_", &meshed.timings);
        warnings.extend(meshed.warnings.iter().map(|w| w.clone().in_stage("mesh")));
        (meshed.mesh, mesh_args.mesher.0.as_str().into(), serde_json::json!(spacing), serde_json::json!(mesh_args.border.0.as_str()), report)
    };
    // The annulus scales with the finest voxel side, as `InferenceRequest::for_label_image`
    // explains.
    let voxel = spacing.as_array().and_then(|s| s.iter().filter_map(|v| v.as_f64()).reduce(f64::min));
    let (annulus, angles_json) = choose_angles(args, voxel)?;
    request.annulus = annulus;
    let report = mesh.validate();
    if !report.is_valid() {
        let first = report.errors().next().map(|v| v.to_string()).unwrap_or_default();
        bail!("{}: the mesh is not a valid multimaterial mesh ({first}); inference needs closed, consistently oriented cells", input.display());
    }
    let stage = Stage::start("inferring forces", quiet);
    let t = Instant::now();
    let geometry = MeshGeometry::new(&mesh);
    let (inference, stages) = infer(&geometry, &request).with_context(|| format!("cannot infer forces on {}", input.display()))?;
    let t_infer = t.elapsed().as_secs_f64();
    stage.finish();
    // The inference's stages under their own names, then two totals: all geometry stages, and
    // the whole inference.
    timings.extend_prefixed("", &stages);
    timings.push("geometry", stages.total_of("geometry"));
    timings.push("inference_total", t_infer);
    let record = InputRecord::of_file(input).with_context(|| format!("cannot read {} to hash it", input.display()))?;
    let provenance = Provenance::of_run(options_json(mesh_args, args, is_mesh_path(input)), vec![record]);
    let mut value = serde_json::json!({
        "schema": SCHEMA_ID,
        "provenance": provenance,
        "input": input.display().to_string(),
        "mesher": mesher,
        "border": border,
        "spacing": spacing,
        "unit": request.length_unit,
        "mesh": super::mesh::counts_json(&MeshCounts::of(&mesh)),
        "timings_s": timings,
        "angles": angles_json,
        "mesh_report": mesh_report,
    });
    let mut inference_json = serde_json::to_value(&inference)?;
    warnings.extend(inference.warnings.iter().cloned());
    if let (Some(obj), Some(inf)) = (value.as_object_mut(), inference_json.as_object_mut()) {
        for (k, v) in std::mem::take(inf) {
            obj.insert(k, v);
        }
        obj.insert("warnings".into(), serde_json::to_value(WarningsReport::of(&warnings))?);
    }
    Ok(InferOutcome { mesh, report: inference, warnings, json: value, length_unit: request.length_unit.clone() })
}

/// The files `infer` reads and writes, for the checks made before any work.
pub fn output_plan(input: &Path, args: &InferArgs) -> OutputPlan {
    let mut plan = OutputPlan::new().input("the input", input).output_opt("--json", args.json.as_deref());
    if let Some(atlas) = &args.atlas {
        plan = plan.output("-o", atlas);
        if args.stress {
            plan = plan.output("the atlas's stress file", &mechatlas::atlas::stress_path(atlas));
        }
    }
    if let Some(dir) = &args.csv {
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

pub fn run(input: &Path, mesh_args: &MeshArgs, args: &InferArgs, quiet: bool) -> Result<()> {
    if let Some(atlas) = &args.atlas {
        let format = mechatlas::io::MeshFormat::from_path(atlas).with_context(|| format!("cannot write atlas {}", atlas.display()))?;
        if matches!(format, mechatlas::io::MeshFormat::RecBinary | mechatlas::io::MeshFormat::RecText) {
            bail!("-o {}: a .rec mesh cannot carry the atlas fields (tension, pressures); write the atlas as .vtp, .vtk or .ply", atlas.display());
        }
    }
    args.request()?;
    output_plan(input, args).check()?;
    let outcome = infer_input(input, mesh_args, args, quiet)?;
    super::warnings::print(&outcome.warnings, quiet);
    write_outputs(&outcome, args)?;
    if args.json.is_none() {
        println!("{}", serde_json::to_string_pretty(&outcome.json)?);
    }
    Ok(())
}

/// Writes the JSON, CSV and atlas outputs that `args` asks for.
pub fn write_outputs(outcome: &InferOutcome, args: &InferArgs) -> Result<()> {
    if let Some(path) = &args.json {
        write_text(path, &serde_json::to_string_pretty(&outcome.json)?)?;
    }
    if let Some(dir) = &args.csv {
        write_csv(dir, &outcome.report)?;
    }
    if let Some(atlas) = &args.atlas {
        outcome.atlas().write(atlas).with_context(|| format!("cannot write atlas {}", atlas.display()))?;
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

/// The atlas (per-triangle tension and pressures, and the companion `<stem>_stress.vtp`; see
/// [`mechatlas::atlas`]).
impl InferOutcome {
    /// The atlas of this run, with its methods and units recorded.
    pub fn atlas(&self) -> Atlas {
        Atlas::from_report(&self.mesh, &self.report).with_length_unit(&self.length_unit)
    }
}
