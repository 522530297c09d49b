//! The truth file of a simulated foam (docs/design.md, "Conventions"): γ per interface keyed `"a-b"`
//! (a < b), p per cell keyed by label with the exterior `"0"` at 0, target and final volumes,
//! the final residuals against their tolerances, iterations and time.

use super::minimise::{RelaxOptions, Relaxed};
use super::remesh::min_quality;
use super::shell::Shell;
use super::transition::TransitionRecord;
use super::{Tensions, Volumes};
use crate::core::LabelPair;
use crate::mesh::MeshCounts;
use serde::Serialize;
use std::collections::BTreeMap;

/// Final residuals of the run and the tolerances they were held to (see [`super::minimise`]).
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Residuals {
    /// `max_α |F_α| / (γ̄ h̄)`.
    pub force: f64,
    /// The force tolerance the run was held to
    /// ([`RelaxOptions::force_tolerance`](super::RelaxOptions::force_tolerance)).
    pub force_tolerance: f64,
    /// The same over all three components of every vertex (see `Motion`).
    pub force_all_components: f64,
    /// `max_k |𝒱_k − 𝒱_k⁰| / 𝒱_k⁰`.
    pub volume: f64,
    /// The volume tolerance the run was held to
    /// ([`RelaxOptions::volume_tolerance`](super::RelaxOptions::volume_tolerance)).
    pub volume_tolerance: f64,
    /// Whether both residuals ended below their tolerances.
    pub converged: bool,
}

/// Mesh size summary: counts of [`MeshCounts`] and the relaxed mesh's edge length and quality,
/// the fields of the truth file.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct MeshSummary {
    /// The relaxed mesh's sizes (flattened into this object in JSON).
    #[serde(flatten)]
    pub counts: MeshCounts,
    /// Mean edge length of the relaxed mesh (mesh units).
    pub mean_edge_length: f64,
    /// Smallest `4√3 A / Σℓ²` over the triangles.
    pub min_triangle_quality: f64,
}

/// The shell of the run and how far the worst vertex ended outside it.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct ShellSummary {
    /// The shell ellipsoid's centre `(x, y, z)`.
    pub centre: [f64; 3],
    /// Its semi-axes along x, y, z (> 0).
    pub semi_axes: [f64; 3],
    /// Its stiffness κ (energy per squared length per vertex).
    pub stiffness: f64,
    /// Largest distance of a vertex outside the shell at the end, mesh units.
    pub max_outside_distance: f64,
    /// The shell's penalty energy at the end.
    pub penalty_energy: f64,
}

/// Ground truth of one simulated foam.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Truth {
    /// Scene seed and the attempt that succeeded (None for a plain relaxation).
    pub seed: Option<u64>,
    /// The attempt that succeeded (0 = first); `None` for a plain relaxation.
    pub attempt: Option<usize>,
    /// T1 transitions performed on the way (empty for a plain relaxation).
    pub transitions: Vec<TransitionRecord>,
    /// Tension per interface present in the mesh, keyed `"a-b"` (a < b).
    pub tensions: BTreeMap<String, f64>,
    /// Pressures with the exterior `"0"` at 0.
    pub pressures: BTreeMap<String, f64>,
    /// Target volume per cell, keyed by label.
    pub target_volumes: BTreeMap<String, f64>,
    /// Final volume per cell, keyed by label.
    pub volumes: BTreeMap<String, f64>,
    /// Final energy `Σ_m γ_m A_m`, plus the shell penalty if any ([`Relaxed::energy`](super::Relaxed::energy)).
    pub energy: f64,
    /// Final force and volume residuals and their tolerances.
    pub residuals: Residuals,
    /// Descent iterations of the run.
    pub iterations: usize,
    /// Remeshing passes of the run.
    pub remesh_passes: usize,
    /// Wall seconds of the relaxation; not written to the truth JSON, which must be the same
    /// bytes for the same seed on any machine.
    #[serde(skip)]
    pub seconds: f64,
    /// Size and quality of the relaxed mesh.
    pub mesh: MeshSummary,
    /// The shell and how far the mesh ended outside it, when there was one.
    pub shell: Option<ShellSummary>,
}

impl Truth {
    /// Builds the truth of a relaxation from its inputs and result.
    pub fn new(relaxed: &Relaxed, tensions: &Tensions, targets: &Volumes, options: &RelaxOptions) -> Self {
        let topo = relaxed.mesh.topology();
        let counts = MeshCounts::of(&relaxed.mesh);
        let present: Vec<[u32; 2]> = topo.interfaces.iter().map(|i| i.labels).collect();
        let mut pressures: BTreeMap<String, f64> = relaxed.pressures.iter().map(|(k, p)| (k.to_string(), *p)).collect();
        pressures.insert("0".to_string(), 0.0);
        Truth {
            seed: None,
            attempt: None,
            transitions: Vec::new(),
            tensions: tensions.iter().filter(|(k, _)| present.contains(k)).map(|(&[a, b], g)| (LabelPair::key_unordered(a, b), *g)).collect(),
            pressures,
            target_volumes: targets.iter().map(|(k, v)| (k.to_string(), *v)).collect(),
            volumes: relaxed.volumes.iter().map(|(k, v)| (k.to_string(), *v)).collect(),
            energy: relaxed.energy,
            residuals: Residuals {
                force: relaxed.force_residual,
                force_tolerance: options.force_tolerance,
                force_all_components: relaxed.full_force_residual,
                volume: relaxed.volume_error,
                volume_tolerance: options.volume_tolerance,
                converged: relaxed.converged,
            },
            iterations: relaxed.iterations,
            remesh_passes: relaxed.remesh_passes,
            seconds: relaxed.seconds,
            mesh: MeshSummary {
                counts,
                mean_edge_length: relaxed.mean_edge_length,
                min_triangle_quality: min_quality(&relaxed.mesh),
            },
            shell: options.shell.map(|s: Shell| ShellSummary {
                centre: s.ellipsoid.centre,
                semi_axes: s.ellipsoid.semi_axes,
                stiffness: s.stiffness,
                max_outside_distance: relaxed.max_shell_distance,
                penalty_energy: relaxed.shell_energy,
            }),
        }
    }

    /// Pretty JSON text of the truth.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).unwrap_or_else(|e| format!("{{\"error\": \"{e}\"}}"))
    }
}
