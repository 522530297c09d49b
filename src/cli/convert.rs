//! `mechatlas convert IN OUT`: any supported mesh format to any other, fields kept.

use anyhow::{Context, Result};
use std::path::Path;

pub fn run(input: &Path, output: &Path) -> Result<()> {
    mechatlas::io::MeshFormat::from_path(output).with_context(|| format!("cannot write mesh {}", output.display()))?;
    super::outputs::OutputPlan::new().input("the input mesh", input).output("the output", output).check()?;
    let data = super::mesh_files::read(input).with_context(|| format!("cannot read mesh {}", input.display()))?;
    super::mesh_files::write(output, &data).with_context(|| format!("cannot write mesh {}", output.display()))?;
    Ok(())
}
