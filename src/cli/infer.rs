//! `mechatlas infer (LABELS|MESH) ...`: tensions, pressures and stress, as JSON, CSV and an
//! atlas `.vtp` (tension per triangle, pressures of both sides, and a companion
//! `<atlas>_stress.vtp` with each cell's stress tensor and principal axes at its centroid).

use super::args::{MeshArgs, is_mesh_path};
use super::progress::Stage;
use anyhow::{Context, Result, bail};
use clap::{Args, ValueEnum};
use mechatlas::geometry::annulus_angles::AnnulusSpec;
use mechatlas::geometry::{AngleEstimator, MeshGeometry, cell_centroid};
use mechatlas::inference::report::TensionsReport;
use mechatlas::inference::{InferenceReport, InferenceRequest, PressureMethod, TensionMethod, infer};
use mechatlas::io::{Field, MeshData, read_mesh, write_mesh, write_points_vtp};
use mechatlas::mesh::MultiMaterialMesh;
use std::fmt::Write as _;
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
    #[arg(long, default_value = "yd", value_delimiter = ',')]
    pub tension: Vec<String>,
    /// Turn off the junction-length weighting of the angle methods (SN eq. 42).
    #[arg(long)]
    pub no_weights: bool,
    /// Pressure method (exterior pressure 0).
    #[arg(long, value_enum, default_value_t = PressureChoice::Variational)]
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
    #[arg(long, value_delimiter = ',', num_args = 3, default_values_t = DEFAULT_ANNULUS_VOXELS)]
    pub annulus: Vec<f64>,
    /// Voxel size in mesh units, for `--angles annulus` on a mesh input.
    #[arg(long)]
    pub voxel_size: Option<f64>,
    /// Length unit of the mesh coordinates (the image spacing's unit), carried into pressures.
    #[arg(long, default_value = "µm")]
    pub length_unit: String,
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
            length_unit: self.length_unit.clone(),
        })
    }
}

/// Everything `infer` produces, for the CLI and the demo.
pub struct InferOutcome {
    pub mesh: MultiMaterialMesh,
    pub report: InferenceReport,
    pub json: serde_json::Value,
}

/// The annulus of `args` for an input whose voxel size is `voxel` (None for meshes), and the
/// JSON that reports the choice.
fn choose_angles(args: &InferArgs, voxel: Option<f64>) -> Result<(Option<AnnulusSpec>, serde_json::Value)> {
    let [inner, outer, slab] = match args.annulus[..] {
        [a, b, c] if a > 0.0 && b > a && c > 0.0 && b.is_finite() && c.is_finite() => [a, b, c],
        _ => bail!("--annulus {:?}: expected three numbers INNER,OUTER,SLAB with 0 < INNER < OUTER and SLAB > 0 (voxels)", args.annulus),
    };
    let voxel = args.voxel_size.or(voxel);
    let annulus_json = |h: f64, why: &str| {
        serde_json::json!({"estimator": "annulus", "annulus_voxels": [inner, outer, slab], "voxel_size": h, "fallback": "first-ring", "chosen_because": why})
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
    let mut timings = serde_json::Map::new();
    let mut warnings: Vec<String> = Vec::new();
    let (mesh, mesher, spacing) = if is_mesh_path(input) {
        let t = Instant::now();
        let data = read_mesh(input).with_context(|| format!("cannot read mesh {}", input.display()))?;
        timings.insert("read".into(), t.elapsed().as_secs_f64().into());
        (data.mesh, serde_json::Value::Null, serde_json::Value::Null)
    } else {
        let (spacing, meshed, t_read) = super::mesh::mesh_labels(input, mesh_args, quiet)?;
        timings.insert("read".into(), t_read.into());
        timings.insert("mesh".into(), meshed.timings.iter().map(|x| x.1).sum::<f64>().into());
        for (k, v) in &meshed.timings {
            timings.insert(format!("mesh_{k}"), (*v).into());
        }
        warnings.extend(meshed.warnings.iter().map(|w| format!("mesh: {w}")));
        (meshed.mesh, mesh_args.mesher.name().into(), serde_json::json!(spacing))
    };
    // The annulus scales with the coarsest voxel axis: the distortion near a junction spans a
    // few voxels of the axis with the widest blur.
    let voxel = spacing.as_array().and_then(|s| s.iter().filter_map(|v| v.as_f64()).reduce(f64::max));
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
    let mut geometry_time = 0.0;
    for (k, v) in stages.iter() {
        if k.starts_with("geometry") {
            geometry_time += v;
        }
        timings.insert(k.to_string(), v.into());
    }
    timings.insert("geometry".into(), geometry_time.into());
    let tension_time: f64 = stages.iter().filter(|(k, _)| *k == "tensions_wall").map(|x| x.1).sum();
    timings.insert("tension".into(), tension_time.into());
    timings.insert("pressure".into(), stages.get("pressure").unwrap_or(0.0).into());
    timings.insert("inference_total".into(), t_infer.into());
    let topo = mesh.topology();
    let mut value = serde_json::json!({
        "input": input.display().to_string(),
        "mesher": mesher,
        "spacing": spacing,
        "mesh": {
            "vertices": mesh.num_vertices(), "triangles": mesh.num_triangles(), "cells": topo.cells.len(),
            "interfaces": topo.interfaces.len(), "triple_lines": topo.lines.iter().filter(|l| l.is_triple()).count(),
        },
        "timings_s": timings,
        "angles": angles_json,
    });
    let mut inference_json = serde_json::to_value(&inference)?;
    if let (Some(obj), Some(inf)) = (value.as_object_mut(), inference_json.as_object_mut()) {
        let mut all_warnings: Vec<serde_json::Value> = warnings.into_iter().map(Into::into).collect();
        if let Some(serde_json::Value::Array(w)) = inf.remove("warnings") {
            all_warnings.extend(w);
        }
        for (k, v) in std::mem::take(inf) {
            obj.insert(k, v);
        }
        obj.insert("warnings".into(), all_warnings.into());
    }
    Ok(InferOutcome { mesh, report: inference, json: value })
}

pub fn run(input: &Path, mesh_args: &MeshArgs, args: &InferArgs, quiet: bool) -> Result<()> {
    if let Some(atlas) = &args.atlas {
        mechatlas::io::MeshFormat::from_path(atlas).with_context(|| format!("cannot write atlas {}", atlas.display()))?;
    }
    let outcome = infer_input(input, mesh_args, args, quiet)?;
    write_outputs(&outcome, args)?;
    if args.json.is_none() {
        println!("{}", serde_json::to_string_pretty(&outcome.json)?);
    }
    Ok(())
}

/// Writes the JSON, CSV and atlas outputs that `args` asks for.
pub fn write_outputs(outcome: &InferOutcome, args: &InferArgs) -> Result<()> {
    if let Some(path) = &args.json {
        std::fs::write(path, serde_json::to_string_pretty(&outcome.json)?).with_context(|| format!("cannot write {}", path.display()))?;
    }
    if let Some(dir) = &args.csv {
        write_csv(dir, &outcome.report)?;
    }
    if let Some(atlas) = &args.atlas {
        write_atlas(atlas, &outcome.mesh, &outcome.report)?;
    }
    Ok(())
}

fn first_tensions(report: &InferenceReport) -> Option<&mechatlas::inference::TensionResult> {
    match report.tensions.as_ref()? {
        TensionsReport::Single(t) => Some(t),
        TensionsReport::ByMethod(v) => v.first().map(|x| &x.1),
    }
}

fn write_csv(dir: &Path, report: &InferenceReport) -> Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let mut t = String::from("method,interface,tension,std_error\n");
    let results: Vec<&mechatlas::inference::TensionResult> = match &report.tensions {
        Some(TensionsReport::Single(r)) => vec![r],
        Some(TensionsReport::ByMethod(v)) => v.iter().map(|x| &x.1).collect(),
        None => Vec::new(),
    };
    for r in results {
        for (name, v) in r.values.iter() {
            let se = r.std_errors.get(name).map_or(String::new(), |s| s.to_string());
            let _ = writeln!(t, "{},{name},{v},{se}", r.method.name());
        }
    }
    let write = |name: &str, body: &str| -> Result<()> {
        let p = dir.join(name);
        std::fs::write(&p, body).with_context(|| format!("cannot write {}", p.display()))
    };
    write("tensions.csv", &t)?;
    if let Some(p) = &report.pressures {
        let mut s = String::from("cell,pressure,std_error\n");
        for (name, v) in p.values.iter() {
            let se = p.std_errors.get(name).map_or(String::new(), |s| s.to_string());
            let _ = writeln!(s, "{name},{v},{se}");
        }
        write("pressures.csv", &s)?;
    }
    if let Some(stress) = &report.stress {
        let mut s = String::from("cell,s_xx,s_xy,s_xz,s_yy,s_yz,s_zz,sigma_1,sigma_2,sigma_3,axis1_x,axis1_y,axis1_z,axis2_x,axis2_y,axis2_z,axis3_x,axis3_y,axis3_z\n");
        for (cell, c) in stress {
            let m = c.tensor;
            let e = c.eigenvalues;
            let v = c.eigenvectors;
            let _ = writeln!(
                s,
                "{cell},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
                m[0][0], m[0][1], m[0][2], m[1][1], m[1][2], m[2][2], e[0], e[1], e[2],
                v[0][0], v[0][1], v[0][2], v[1][0], v[1][1], v[1][2], v[2][0], v[2][1], v[2][2]
            );
        }
        write("stress.csv", &s)?;
    }
    Ok(())
}

/// The atlas: per-triangle `tension` (first method; 0 where undetermined, flagged by
/// `tension_determined` = 0), `pressure_a` / `pressure_b` (pressures of the two sides; 0 for the
/// exterior and where undetermined, flagged likewise), and a companion `<stem>_stress.vtp`.
fn write_atlas(path: &Path, mesh: &MultiMaterialMesh, report: &InferenceReport) -> Result<()> {
    let mats = mesh.materials();
    let n = mats.len();
    let mut fields = Vec::new();
    if let Some(t) = first_tensions(report) {
        let mut tension = vec![0.0; n];
        let mut known = vec![0.0; n];
        for (i, pair) in mats.iter().enumerate() {
            if let Some(v) = t.get(*pair) {
                tension[i] = v;
                known[i] = 1.0;
            }
        }
        fields.push(Field { name: "tension".into(), components: 1, values: tension });
        fields.push(Field { name: "tension_determined".into(), components: 1, values: known });
    }
    if let Some(p) = &report.pressures {
        for (side, name) in [(0usize, "pressure_a"), (1, "pressure_b")] {
            let mut values = vec![0.0; n];
            let mut known = vec![0.0; n];
            for (i, pair) in mats.iter().enumerate() {
                if let Some(v) = p.estimate.get(pair[side]) {
                    values[i] = v;
                    known[i] = 1.0;
                }
            }
            fields.push(Field { name: name.into(), components: 1, values });
            fields.push(Field { name: format!("{name}_determined"), components: 1, values: known });
        }
    }
    let data = MeshData { mesh: mesh.clone(), point_fields: Vec::new(), triangle_fields: fields };
    write_mesh(path, &data).with_context(|| format!("cannot write atlas {}", path.display()))?;
    if let Some(stress) = &report.stress {
        let topo = mesh.topology();
        let mut points = Vec::new();
        let mut tensor = Vec::new();
        let mut principal = Vec::new();
        let mut axes = [Vec::new(), Vec::new(), Vec::new()];
        let mut labels = Vec::new();
        for (cell, c) in stress {
            let Some(k) = topo.cell_index(*cell) else { continue };
            points.push(cell_centroid(mesh, &topo.cells[k]));
            labels.push(*cell as f64);
            tensor.extend(c.tensor.iter().flatten());
            principal.extend(c.eigenvalues);
            for (a, v) in axes.iter_mut().zip(c.eigenvectors) {
                a.extend(v);
            }
        }
        let mut fields = vec![
            Field { name: "label".into(), components: 1, values: labels },
            Field { name: "stress".into(), components: 9, values: tensor },
            Field { name: "principal_stresses".into(), components: 3, values: principal },
        ];
        for (i, a) in axes.into_iter().enumerate() {
            fields.push(Field { name: format!("principal_axis_{}", i + 1), components: 3, values: a });
        }
        let stem = path.file_stem().map(|s| s.to_string_lossy().to_string()).unwrap_or_else(|| "atlas".into());
        let stress_path = path.with_file_name(format!("{stem}_stress.vtp"));
        write_points_vtp(&stress_path, &points, &fields).with_context(|| format!("cannot write {}", stress_path.display()))?;
    }
    Ok(())
}
