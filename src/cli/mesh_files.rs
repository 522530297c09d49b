//! Mesh files as the command line reads and writes them: the library's readers and writers with
//! the `--rec-axes` choice of this run (a global option, so every subcommand reads and writes
//! `.rec` coordinates in the same order).

use clap::ValueEnum;
use mechatlas::io::{IoError, MeshData, RecAxes};
use std::path::Path;
use std::sync::OnceLock;

/// `--rec-axes`: the order of a `.rec` file's coordinate columns.
#[derive(Copy, Clone, Debug, PartialEq, Eq, ValueEnum)]
pub enum RecAxesArg {
    /// x y z: the coordinates as they are (this program's files, foambryo's meshes).
    Xyz,
    /// z y x: dw3d's order (its points follow the mask's (z, y, x) array axes).
    Zyx,
}

static REC_AXES: OnceLock<RecAxes> = OnceLock::new();

/// Sets the run's `--rec-axes` (once, from `main`).
pub fn set_rec_axes(axes: RecAxesArg) {
    let _ = REC_AXES.set(match axes {
        RecAxesArg::Xyz => RecAxes::Xyz,
        RecAxesArg::Zyx => RecAxes::Zyx,
    });
}

fn rec_axes() -> RecAxes {
    REC_AXES.get().copied().unwrap_or_default()
}

/// Reads a mesh file ([`mechatlas::io::read_mesh_with`] with the run's `--rec-axes`).
pub fn read(path: &Path) -> Result<MeshData, IoError> {
    mechatlas::io::read_mesh_with(path, rec_axes())
}

/// Writes a mesh file ([`mechatlas::io::write_mesh_with`] with the run's `--rec-axes`).
pub fn write(path: &Path, data: &MeshData) -> Result<(), IoError> {
    mechatlas::io::write_mesh_with(path, data, rec_axes())
}
