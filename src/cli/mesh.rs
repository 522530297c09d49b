//! `mechatlas mesh LABELS -o OUT [--mesher dw|cgal] ...`: label image → multimaterial mesh.

use super::args::MeshArgs;
use super::outputs::{OutputPlan, write_text};
use super::progress::Stage;
use anyhow::{Context, Result};
use mechatlas::core::StageTimings;
use mechatlas::io::MeshData;
use mechatlas::mesh::MeshCounts;
use mechatlas::run::{MeshedLabels, read_label_file};
use std::path::Path;
use std::time::Instant;

/// Reads a label image and meshes it ([`mechatlas::run::mesh_labels`]), with progress on
/// stderr.
pub fn mesh_labels(path: &Path, args: &MeshArgs, quiet: bool) -> Result<MeshedLabels> {
    let options = args.options();
    let stage = Stage::start("reading labels", quiet);
    let (file, t_read) = read_label_file(path, &options)?;
    stage.finish();
    let stage = Stage::start(&format!("meshing ({})", options.mesher.as_str()), quiet);
    let meshed = mechatlas::run::mesh_labels(file, t_read, &path.display().to_string(), &options)?;
    stage.finish();
    Ok(meshed)
}

pub fn run(labels: &Path, output: &Path, args: &MeshArgs, json: Option<&Path>, quiet: bool) -> Result<()> {
    mechatlas::io::MeshFormat::from_path(output).with_context(|| format!("cannot write {}", output.display()))?;
    OutputPlan::new().input("the label image", labels).output("-o", output).output_opt("--json", json).check()?;
    let MeshedLabels { spacing, unit, meshed, report, t_read, t_report } = mesh_labels(labels, args, quiet)?;
    let warnings: Vec<mechatlas::core::Warning> = meshed.warnings.iter().map(|w| w.clone().in_stage("mesh")).collect();
    super::warnings::print(&warnings, quiet);
    let t = Instant::now();
    let data = MeshData::from_mesh(meshed.mesh);
    super::mesh_files::write(output, &data).with_context(|| format!("cannot write mesh {}", output.display()))?;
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
