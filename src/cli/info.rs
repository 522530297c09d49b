//! `mechatlas info MESH [--json]`: the mesh summary; exits non-zero when validation fails.

use anyhow::{Context, Result, bail};
use std::path::Path;

pub fn run(path: &Path, json: bool) -> Result<()> {
    let data = super::mesh_files::read(path).with_context(|| format!("cannot read mesh {}", path.display()))?;
    let summary = mechatlas::summary::summarise(&data.mesh);
    // A mesh file carries no label image: the report checks self-intersections and
    // non-manifold edges only.
    let report = mechatlas::mesher::report::MeshReport::of(&data.mesh, None);
    if json {
        let value = serde_json::json!({ "input": path.display().to_string(), "summary": &summary });
        let mut merged = serde_json::to_value(&summary)?;
        if let (Some(obj), Some(input)) = (merged.as_object_mut(), value.get("input")) {
            obj.insert("input".into(), input.clone());
            obj.insert("mesh_report".into(), serde_json::to_value(&report)?);
        }
        println!("{}", serde_json::to_string_pretty(&merged)?);
    } else {
        print!("{}: {}", path.display(), summary.to_text());
        println!(
            "mesh report: {} self-intersecting triangle pairs, {} non-manifold edges",
            report.self_intersections, report.non_manifold_edges
        );
        for w in &report.warnings {
            println!("{}: {w}", w.severity.name());
        }
    }
    // The report is printed either way (it says what is wrong); the exit code says whether the
    // mesh passed, so scripts need not parse it.
    if !summary.valid {
        let first = summary.validation.errors().next().map(|v| v.to_string()).unwrap_or_default();
        bail!("{}: the mesh fails validation ({first})", path.display());
    }
    Ok(())
}
