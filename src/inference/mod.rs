//! Force inference (SN §B.3, §B.4, §C, §D): surface tensions from junction angles (five
//! angle-based methods) or from the variational Gram blocks, pressures from Laplace's law or the
//! variational Laplace equations, and the mean stress tensor of each cell.
//!
//! Every function here takes **plain data** (junction angles and lengths, interface areas and
//! curvatures, Gram matrices, per-cell area tensors) so it is independent of how the geometry is
//! computed; an adapter from `MultiMaterialMesh` + geometry fills these structs.
//!
//! Conventions
//! * Interfaces are label pairs `[a, b]`, `a < b`, label `0` the exterior medium; named `"a-b"`.
//! * [`TripleJunction::angles`]`[r]` is the interior dihedral angle θ of region
//!   `materials[r]` — the angle of that region between its two interfaces — so
//!   `θ_i + θ_j + θ_k = 2π`. The SN's α_ab (eq. 10, "opposite" interface ab) is θ_c of the third
//!   region c. Young–Dupré along interface ij (eq. 19) reads `γ_ij + γ_ik cos θ_i + γ_jk cos θ_j
//!   = 0`, Lami (eq. 24) `γ_ij / sin θ_k = γ_ik / sin θ_j = γ_jk / sin θ_i`.
//! * Curvature sign: `H > 0` when interface `[a, b]` bulges into `b` (centre of curvature on
//!   `a`'s side), so Laplace reads `p_a − p_b = 2 γ H` (3D) or `γ κ` (2D).
//! * Gauge: tensions are relative; the mean tension is 1 (SN eq. 18/36) in every connected
//!   component of the interface graph, imposed exactly. Lami-log fixes the *geometric* mean
//!   instead (its unknowns are log γ), and says so in its result.
//! * Pressures are in units of (gauge tension) / (length unit of the mesh); exterior pressure 0.
//! * 2D uses the same functions: a junction point is a [`TripleJunction`] with `length = 1`
//!   (see [`TripleJunction::point`]), an interface curve's length plays the role of its area.

pub mod adapter;
pub mod covariance;
pub mod curves2d;
pub mod frame_tables;
pub(crate) mod labelled_values;
pub mod lstsq;
pub mod pipeline;
pub mod pressures;
pub mod report;
pub mod sparse_cholesky;
pub mod sparse_lstsq;
pub mod stress;
pub mod tables;
pub mod tensions;
pub mod uncertainty;

pub use pressures::{
    Dimension, InterfaceCurvature, LaplaceInput, PressureEstimate, PressureMethod, PressureResult,
    laplace_pressures, variational_pressures,
};
pub use pipeline::{InferenceRequest, infer};
pub use labelled_values::LabelledValues;
pub use report::{InferenceReport, TensionsReport};
pub use uncertainty::StdErrorMethod;
pub use stress::{CellStress, CellStressInput, InterfaceAreaTensor, cell_stresses};
pub use tensions::{
    GramBlocks, TensionEstimate, TensionMethod, TensionOptions, TensionResult, infer_tensions,
    variational_tensions,
};

use serde::{Deserialize, Serialize};

use crate::core::{Label, LabelPair};

/// One triple junction line (3D) or point (2D): the three materials meeting there, each
/// material's interior dihedral angle θ (radians, `θ_i + θ_j + θ_k = 2π`; averaged along the
/// line, SN §A.4.4) and the line's length (the weight of its equations, SN eq. 42).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TripleJunction {
    /// The three materials `(i, j, k)` meeting there (labels, `0` the exterior).
    pub materials: [Label; 3],
    /// Interior angle θ of each material in `materials` order, radians, `θ_i + θ_j + θ_k = 2π`.
    pub angles: [f64; 3],
    /// Length of the junction line (1 for a 2D point): the weight `L` of its equations (SN eq. 42).
    pub length: f64,
}

impl TripleJunction {
    /// A 2D junction point: there is no line length, so each point weighs 1.
    pub fn point(materials: [Label; 3], angles: [f64; 3]) -> Self {
        Self { materials, angles, length: 1.0 }
    }

    /// `"i-j-k"` in the given material order.
    pub fn name(&self) -> String {
        let [i, j, k] = self.materials;
        format!("{i}-{j}-{k}")
    }
}

/// A junction line where four or more materials meet. Young–Dupré's vector balance holds at any
/// junction, `Σ_m γ_m t_m = 0` over its interfaces (`t_m` the unit tangent of interface m normal
/// to the line, in the interface, pointing away from it), so Young–Dupré and projected
/// Young–Dupré use it ([`Self::directions`] gives the `t_m` as polar angles); the Lami family,
/// whose equations are written for three interfaces, refuse it. The variational method needs no
/// special treatment: its vertices enter through the area gradients like any other.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HigherOrderJunction {
    /// The four or more materials meeting there, ascending.
    pub materials: Vec<Label>,
    /// Length of the junction line (physical units; 1 for a 2D point).
    pub length: f64,
    /// The regions in their cyclic order around the line: consecutive regions (and the last and
    /// the first) share an interface. Empty when the neighbourhood is not a simple cycle of
    /// regions; the junction is then left out of every method.
    #[serde(default)]
    pub cycle: Vec<Label>,
    /// The interior angle θ of each region of `cycle`, same order (radians, `Σθ = 2π`).
    #[serde(default)]
    pub angles: Vec<f64>,
}

impl HigherOrderJunction {
    /// `"a-b-c-d"`, materials ascending.
    pub fn name(&self) -> String {
        self.materials.iter().map(|m| m.to_string()).collect::<Vec<_>>().join("-")
    }

    /// The interfaces around the line in cyclic order, `I_k = (cycle[k], cycle[k+1])` (pairs
    /// sorted `a < b`), with the polar angle `φ_k` of each one's tangent in the plane normal to the
    /// line: `φ_0 = 0`, `φ_k = φ_{k−1} + θ(cycle[k])` (region `cycle[k]` lies between `I_{k−1}`
    /// and `I_k`). `None` without a cycle or when the angles do not match it.
    pub fn directions(&self) -> Option<Vec<([Label; 2], f64)>> {
        let n = self.cycle.len();
        if n < 3 || self.angles.len() != n {
            return None;
        }
        let mut phi = 0.0;
        Some(
            (0..n)
                .map(|k| {
                    if k > 0 {
                        phi += self.angles[k];
                    }
                    let (a, b) = (self.cycle[k], self.cycle[(k + 1) % n]);
                    ([a.min(b), a.max(b)], phi)
                })
                .collect(),
        )
    }
}

/// Inputs of the angle-based tension methods.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct JunctionData {
    /// The unknowns: one tension per interface, in this order (pairs `a < b`, no duplicates).
    pub interfaces: Vec<[Label; 2]>,
    /// The triple junctions: three interfaces each, their angles and weights.
    pub triple_junctions: Vec<TripleJunction>,
    /// Junctions of four or more materials: reported, not used by the angle methods.
    pub higher_order_junctions: Vec<HigherOrderJunction>,
}

/// Errors of force inference: each names the offending item and what is accepted.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum InferenceError {
    /// An interface `[a, b]` of the input has `a ≥ b`.
    #[error("interface {a}-{b} is not an ordered pair of distinct labels; interfaces must be [a, b] with a < b")]
    InterfaceNotOrdered {
        /// The pair's first label.
        a: Label,
        /// The pair's second label.
        b: Label,
    },
    /// The interface list holds the same pair twice (the `"a-b"` key of the pair).
    #[error("interface {0} is listed twice; each interface must appear once")]
    DuplicateInterface(String),
    /// A junction's data are malformed: repeated materials, an angle outside `[0, 2π]`, a negative
    /// or non-finite length.
    #[error("junction {junction}: {problem}")]
    BadJunction {
        /// The junction, as `"i-j-k"`.
        junction: String,
        /// What is wrong with it.
        problem: String,
    },
    /// A junction names an interface that is not in the interface list (so it has no unknown).
    #[error("junction {junction} needs interface {interface}, which is not in the interface list")]
    MissingInterface {
        /// The junction, as `"i-j-k"`.
        junction: String,
        /// The missing interface, as `"a-b"`.
        interface: String,
    },
    /// An input matrix or vector has the wrong size (e.g. Gram blocks that do not match their label
    /// lists).
    #[error("{what} has size {found}, expected {expected}")]
    DimensionMismatch {
        /// Which input.
        what: String,
        /// The size it must have.
        expected: usize,
        /// The size it has.
        found: usize,
    },
    /// An input or intermediate value is NaN, infinite or otherwise invalid (e.g. a non-positive
    /// volume).
    #[error("non-finite or invalid value: {what}")]
    NonFinite {
        /// Which value, with its owner.
        what: String,
    },
    /// A tension method has no equation to solve: every triple junction was refused (e.g. Lami
    /// and Lami-log refuse angles whose sine is near 0), or the variational method was asked of
    /// the angle-based solver.
    #[error("tension inference impossible with {method}: {reason}")]
    NoUsableJunction {
        /// The method's CLI name (see [`TensionMethod::name`]).
        method: String,
        /// Why no junction could be used.
        reason: String,
    },
    /// An input refers to a label that is not among the known cells or interfaces.
    #[error("{what} refers to label {label}, which is not among the {among}")]
    UnknownLabel {
        /// The input that refers to it.
        what: String,
        /// The unknown label.
        label: Label,
        /// The set it was looked up in, e.g. `"labels of that interface"`.
        among: String,
    },
    /// The least-squares solver failed: the SVD did not converge, or the equality constraints are
    /// inconsistent.
    #[error("linear solver failed: {what}")]
    SolverFailed {
        /// Which solve, and what went wrong.
        what: String,
    },
    /// The mesh has no cell: every triangle separates the medium from the outside of the image.
    #[error("the mesh has no cell (only the medium{crop}); inference needs at least one cell, a label other than 0")]
    NoCell {
        /// `" and crop faces"` when the mesh has crop faces, else empty.
        crop: &'static str,
    },
    /// Every cell of the mesh is cut by the image border (has crop faces).
    #[error("all {cells} cells are cut by the image border ({examples}); no cell is wholly inside the image, so no pressure or stress can be inferred (use --border medium if the border is the medium)")]
    AllCellsCut {
        /// Number of cells (all cut).
        cells: usize,
        /// The first labels, comma-separated.
        examples: String,
    },
}

/// Checks an interface list (ordered pairs, no duplicates) and returns a lookup `pair → index`.
pub(crate) fn index_interfaces(
    interfaces: &[[Label; 2]],
) -> Result<std::collections::HashMap<[Label; 2], usize>, InferenceError> {
    let mut index = std::collections::HashMap::with_capacity(interfaces.len());
    for (m, &[a, b]) in interfaces.iter().enumerate() {
        if a >= b {
            return Err(InferenceError::InterfaceNotOrdered { a, b });
        }
        if index.insert([a, b], m).is_some() {
            return Err(InferenceError::DuplicateInterface(LabelPair::key_of([a, b])));
        }
    }
    Ok(index)
}
