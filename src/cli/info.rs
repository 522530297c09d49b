//! `mechatlas info MESH [--json]`.

use anyhow::{Context, Result};
use std::path::Path;

pub fn run(path: &Path, json: bool) -> Result<()> {
    let data = mechatlas::io::read_mesh(path).with_context(|| format!("cannot read mesh {}", path.display()))?;
    let summary = mechatlas::summary::summarise(&data.mesh);
    if json {
        let value = serde_json::json!({ "input": path.display().to_string(), "summary": &summary });
        let mut merged = serde_json::to_value(&summary)?;
        if let (Some(obj), Some(input)) = (merged.as_object_mut(), value.get("input")) {
            obj.insert("input".into(), input.clone());
        }
        println!("{}", serde_json::to_string_pretty(&merged)?);
    } else {
        print!("{}: {}", path.display(), summary.to_text());
    }
    Ok(())
}
