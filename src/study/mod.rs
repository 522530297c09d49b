//! The comparison study: deterministic benchmark sets of simulated and analytic scenes,
//! sweeps of meshers × settings × inference methods against their ground truth, the per-case
//! metrics, and the named suite of stiff and extreme cases.

pub mod extreme;
pub mod scene;
pub mod metrics;
pub mod set;
pub mod sweep;

use std::path::PathBuf;

/// Errors of the study's generation and sweep. Per-case failures of a mesher or a method are
/// not errors: they are recorded in the case (see [`sweep`]).
#[derive(Debug, thiserror::Error)]
pub enum StudyError {
    /// The set or sweep specification is inconsistent (e.g. cell counts out of order).
    #[error("study specification: {0}")]
    Spec(String),
    /// A record or image file of the set folder could not be read, parsed or written.
    #[error("{path}: {reason}")]
    File {
        /// The file of the set folder that could not be read, parsed or written.
        path: PathBuf,
        /// The I/O or parse error, as text.
        reason: String,
    },
    /// The simulation of a truth scene failed (the source and the simulator's error, as text).
    #[error("simulation: {0}")]
    Simulation(String),
    /// Reading or writing a mesh failed.
    #[error(transparent)]
    Io(#[from] crate::io::IoError),
    /// Reading or writing a label image failed.
    #[error(transparent)]
    Image(#[from] crate::image::ImageError),
    /// Rasterisation, synthetic optics or segmentation failed.
    #[error(transparent)]
    Synth(#[from] crate::synth::SynthError),
}
