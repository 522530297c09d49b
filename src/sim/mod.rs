//! Foam simulator (SN §B.1–B.2, eq. 12–17): equilibrium shapes of cell clusters for given surface
//! tensions and cell volumes — the ground truth every accuracy claim of inference rests on.
//!
//! - [`minimise`]: the surface energy `E = Σ γ_m 𝒜_m` (eq. 12) minimised under one volume
//!   constraint per cell (eq. 13); pressures are the Lagrange multipliers re-projected at each
//!   iteration from `B_Γ Γ − G_P P = 0`, volumes restored by Newton steps along `∇𝒱`.
//! - [`remesh`]: mesh quality during the motion without topology change.
//! - [`transition`]: the T1 transition when a junction line collapses (topology change).
//! - [`lattice`]: the multimaterial mesh of a labelling sampled on a Kuhn lattice.
//! - [`shell`]: an optional rigid ellipsoidal shell with stiffness κ (eq. 15–17).
//! - [`scene`]: deterministic initial clusters of N cells and random tensions.
//! - [`truth`]: the truth file written next to the simulated mesh.
//!
//! Entry points: [`relax`] (a given mesh, tensions and volumes; fixed topology),
//! [`relax_or_collapse`] (the same, handing back a collapsing line) and [`simulate`] (a scene,
//! with T1 transitions).

pub mod lattice;
pub mod minimise;
pub mod remesh;
pub mod resample;
pub mod scene;
pub mod shell;
pub mod transition;
pub mod truth;

use crate::core::Label;

use crate::mesh::MeshError;
use std::collections::BTreeMap;

pub use minimise::{Descent, LineCollapse, Motion, RelaxOptions, RelaxOutcome, Relaxed, relax, relax_or_collapse};
pub use remesh::{RemeshOptions, RemeshReport, triangle_quality};
pub use scene::{SceneSpec, SimulationResult, simulate};
pub use shell::{DEFAULT_SHELL_STIFFNESS, Ellipsoid, Shell};
pub use truth::Truth;

/// Surface tension of every interface, keyed by its sorted label pair `[a, b]`, `a < b`.
pub type Tensions = BTreeMap<[Label; 2], f64>;

/// Target volume of every cell, keyed by its label (the exterior `0` has none).
pub type Volumes = BTreeMap<Label, f64>;

/// Errors of the simulator. Each names the problem and what is accepted.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum SimError {
    /// An interface of the mesh has no entry in the tension map.
    #[error("interface {a}-{b} has no tension; every interface of the mesh needs a finite γ > 0")]
    MissingTension {
        /// The interface's smaller label.
        a: Label,
        /// The interface's larger label.
        b: Label,
    },
    /// A tension is zero, negative, NaN or infinite.
    #[error("interface {a}-{b} has tension {value}; tensions must be finite and strictly positive")]
    BadTension {
        /// The interface's smaller label.
        a: Label,
        /// The interface's larger label.
        b: Label,
        /// The tension given.
        value: f64,
    },
    /// A cell of the mesh has no target volume.
    #[error("cell {label} has no target volume; every cell of the mesh needs a finite volume > 0")]
    MissingVolume {
        /// The cell's label.
        label: Label,
    },
    /// A target volume is zero, negative, NaN or infinite.
    #[error("cell {label} has target volume {value}; volumes must be finite and strictly positive")]
    BadVolume {
        /// The cell's label.
        label: Label,
        /// The volume given.
        value: f64,
    },
    /// The input mesh fails
    /// [`MultiMaterialMesh::validate`](crate::mesh::MultiMaterialMesh::validate) (its first error,
    /// as text).
    #[error("the input mesh is invalid ({0}); the simulator needs closed, consistently oriented cells")]
    InvalidMesh(String),
    /// Building a mesh (scene construction, remeshing, a transition) failed.
    #[error("mesh construction failed: {0}")]
    Mesh(#[from] MeshError),
    /// A junction line became shorter than the remesher's limit: the topology must change (a T1),
    /// which [`relax`] does not do.
    #[error(
        "junction line {materials:?} shrank to length {length:.3e} (below {limit:.3e}, a fraction of the target edge length): \
         a topological transition (T1) is needed (relax keeps the topology; simulate performs it)"
    )]
    JunctionCollapse {
        /// The materials of the line, ascending.
        materials: Vec<Label>,
        /// Its length, mesh units.
        length: f64,
        /// The limit it fell below, mesh units (`min_line_length · L`).
        limit: f64,
    },
    /// The Newton projection back onto the target volumes did not converge.
    #[error("the volume constraints could not be restored (relative error {error:.3e} after {iterations} Newton steps)")]
    VolumeRestore {
        /// Largest relative volume error `max_k |𝒱_k − 𝒱_k⁰| / 𝒱_k⁰` reached.
        error: f64,
        /// Newton steps taken.
        iterations: usize,
    },
    /// The Gram matrix `G_P` of the volume gradients is singular (SN §B.4.4 proves it invertible
    /// for cells of positive area).
    #[error("the Gram matrix of the volume gradients G_P is singular (a cell with no area?)")]
    SingularVolumeGram,
    /// A vertex position became NaN or infinite during the descent.
    #[error("a vertex became non-finite during the descent (step too large for the mesh)")]
    NonFinite,
    /// A scene specification is invalid (cell count, tension range, lattice size, ...); the
    /// problem, as text.
    #[error("invalid scene: {0}")]
    Scene(String),
    /// The shell is invalid (non-finite centre, semi-axes or stiffness ≤ 0); the problem, as text.
    #[error("invalid shell: {0}")]
    Shell(String),
    /// A T1 transition could not be carried out; the reason, as text.
    #[error("topological transition failed: {0}")]
    Transition(String),
}
