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
    #[error("study specification: {0}")]
    Spec(String),
    #[error("{path}: {reason}")]
    File { path: PathBuf, reason: String },
    #[error("simulation: {0}")]
    Simulation(String),
    #[error(transparent)]
    Io(#[from] crate::io::IoError),
    #[error(transparent)]
    Image(#[from] crate::image::ImageError),
    #[error(transparent)]
    Synth(#[from] crate::synth::SynthError),
}
