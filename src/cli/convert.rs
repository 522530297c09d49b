//! `mechatlas convert IN OUT`: any supported mesh format to any other, fields kept.

use anyhow::{Context, Result};
use std::path::Path;

pub fn run(input: &Path, output: &Path) -> Result<()> {
    let data = mechatlas::io::read_mesh(input).with_context(|| format!("cannot read mesh {}", input.display()))?;
    mechatlas::io::write_mesh(output, &data).with_context(|| format!("cannot write mesh {}", output.display()))?;
    Ok(())
}
