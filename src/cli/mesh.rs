//! `mechatlas mesh LABELS -o OUT [--mesher dw|cgal] ...`: label image → multimaterial mesh.

use super::args::MeshArgs;
use super::outputs::{OutputPlan, write_text};
use super::progress::Stage;
use anyhow::{Context, Result};
use mechatlas::core::StageTimings;
use mechatlas::image::read_labels_with_unit;
use mechatlas::io::{MeshData, write_mesh};
use mechatlas::mesh::MeshCounts;
use mechatlas::mesher::report::MeshReport;
use mechatlas::mesher::{MeshedImage, mesh_image_with_border};
use std::path::Path;
use std::time::Instant;

/// A meshed label image: its spacing and the spacing's unit, the mesh (its warnings preceded by
/// the reader's and followed by the mesh report's), the mesh report, and the read time.
pub struct MeshedLabels {
    pub spacing: [f64; 3],
    pub unit: String,
    pub meshed: MeshedImage,
    pub report: MeshReport,
    pub t_read: f64,
    /// Seconds to compute the mesh report (not part of the meshing time).
    pub t_report: f64,
}

/// Reads a label image and meshes it.
pub fn mesh_labels(path: &Path, args: &MeshArgs, quiet: bool) -> Result<MeshedLabels> {
    let stage = Stage::start("reading labels", quiet);
    let t = Instant::now();
    let file = read_labels_with_unit(path, args.spacing, args.unit.as_deref())
        .with_context(|| format!("cannot read label image {}", path.display()))?;
    let image = file.image;
    let t_read = t.elapsed().as_secs_f64();
    stage.finish();
    let mesher = args.mesher(image.spacing())?;
    let stage = Stage::start(&format!("meshing ({})", mesher.name()), quiet);
    let mut meshed = mesh_image_with_border(&image, &mesher, args.border.0).with_context(|| format!("cannot mesh {}", path.display()))?;
    stage.finish();
    meshed.warnings.splice(0..0, file.warnings.into_iter().map(|w| w.in_stage("read")));
    let clock = Instant::now();
    let report = MeshReport::of(&meshed.mesh, Some(&image));
    let t_report = clock.elapsed().as_secs_f64();
    meshed.warnings.extend(report.warnings.iter().map(|w| w.clone().in_stage("report")));
    Ok(MeshedLabels { spacing: image.spacing(), unit: file.unit, meshed, report, t_read, t_report })
}

pub fn run(labels: &Path, output: &Path, args: &MeshArgs, json: Option<&Path>, quiet: bool) -> Result<()> {
    mechatlas::io::MeshFormat::from_path(output).with_context(|| format!("cannot write {}", output.display()))?;
    OutputPlan::new().input("the label image", labels).output("-o", output).output_opt("--json", json).check()?;
    let MeshedLabels { spacing, unit, meshed, report, t_read, t_report } = mesh_labels(labels, args, quiet)?;
    let warnings: Vec<mechatlas::core::Warning> = meshed.warnings.iter().map(|w| w.clone().in_stage("mesh")).collect();
    super::warnings::print(&warnings, quiet);
    let t = Instant::now();
    let data = MeshData::from_mesh(meshed.mesh);
    write_mesh(output, &data).with_context(|| format!("cannot write mesh {}", output.display()))?;
    let t_write = t.elapsed().as_secs_f64();
    if let Some(json) = json {
        let mut timings = StageTimings::default();
        timings.push("read", t_read);
        timings.extend_prefixed("mesh_", &meshed.timings);
        timings.push("mesh", meshed.timings.total());
        timings.push("report", t_report);
        timings.push("write", t_write);
        let value = serde_json::json!({
            "input": labels.display().to_string(),
            "output": output.display().to_string(),
            "mesher": args.mesher.0.as_str(),
            "border": args.border.0.as_str(),
            "spacing": spacing,
            "unit": unit,
            "mesh": counts_json(&MeshCounts::of(&data.mesh)),
            "timings_s": timings,
            "mesh_report": report,
            "warnings": mechatlas::core::WarningsReport::of(&warnings),
        });
        write_text(json, &serde_json::to_string_pretty(&value)?)?;
    }
    Ok(())
}

/// The `mesh` object of the `mesh` and `infer` JSON: every count of [`MeshCounts`], the same
/// fields as in the truth files and the `info` summary.
pub fn counts_json(counts: &MeshCounts) -> serde_json::Value {
    serde_json::to_value(counts).unwrap_or_default()
}
