//! Mean stress tensor of each cell (SN §D, eq. 53) and its principal stresses and axes:
//! `σ_a = −p_a I + Σ_{m ∋ a} (γ_m^a / V_a) Σ_{t ∈ m} A_t (I − n_t n_tᵀ)`, with `γ_m^a = γ_m` on
//! an interface with the exterior and `γ_m / 2` on an interface shared by two cells (each
//! cell carries half of it, SN eq. 47). Units: those of the pressures (tension / length).

use nalgebra::{Matrix3, SymmetricEigen};
use serde::{Deserialize, Serialize};

use super::pressures::PressureEstimate;
use super::tensions::TensionEstimate;
use super::InferenceError;
use crate::core::{Label, LabelPair, Warning};

/// `Σ_{t ∈ m} A_t (I − n_t n_tᵀ)` over the triangles of one interface `m` of the cell
/// (symmetric 3×3, row-major). Independent of the normal's orientation.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct InterfaceAreaTensor {
    /// The interface `[a, b]`, `a < b`; one of them is the cell.
    pub pair: [Label; 2],
    /// `Σ_{t ∈ m} A_t (I − n_t n_tᵀ)`, symmetric, row-major; units of area.
    pub tensor: [[f64; 3]; 3],
}

/// Stress inputs of one cell: its volume and the area tensor of each of its interfaces.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CellStressInput {
    /// The cell's label (≠ 0).
    pub cell: Label,
    /// The cell's volume `V_a`, physical units, > 0.
    pub volume: f64,
    /// The area tensor of each interface of the cell.
    pub interfaces: Vec<InterfaceAreaTensor>,
}

/// Mean stress of one cell with its eigen-decomposition, in the pressures' unit (tension /
/// length). Eigenvalues descending, `σ₁ ≥ σ₂ ≥ σ₃` (σ₁ the most tensile); `eigenvectors[r]` (a
/// row) is the unit principal axis `(x, y, z)` of `eigenvalues[r]`, sign fixed so its
/// largest-magnitude component is positive (deterministic output).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CellStress {
    /// Mean stress `σ_a` (SN eq. 53), symmetric, row-major; units of the pressures.
    pub tensor: [[f64; 3]; 3],
    /// Principal stresses, ascending (most compressive first).
    pub eigenvalues: [f64; 3],
    /// `eigenvectors[r]`: unit principal axis of `eigenvalues[r]`, largest-magnitude component
    /// positive.
    pub eigenvectors: [[f64; 3]; 3],
}

/// Stress tensors of the cells (SN eq. 53), in input order, as `(cell, stress)`; a cell whose
/// pressure or one of whose tensions is undetermined is left out and named in the returned
/// warnings. Errors on a non-positive or non-finite volume, a non-finite tensor, or an
/// interface that does not contain the cell.
pub fn cell_stresses(
    cells: &[CellStressInput],
    tensions: &TensionEstimate,
    pressures: &PressureEstimate,
) -> Result<(Vec<(Label, CellStress)>, Vec<Warning>), InferenceError> {
    let mut out = Vec::with_capacity(cells.len());
    let mut warnings = Vec::new();
    'cells: for input in cells {
        let cell = input.cell;
        if !(input.volume.is_finite() && input.volume > 0.0) {
            return Err(InferenceError::NonFinite {
                what: format!("cell {cell}: volume {} must be finite and > 0", input.volume),
            });
        }
        let Some(p) = pressures.get(cell) else {
            warnings.push(
                Warning::warning("undetermined", format!("cell {cell}: pressure undetermined, no stress tensor"))
                    .about(format!("cell {cell}")),
            );
            continue;
        };
        let mut sigma = -p * Matrix3::identity();
        for iface in &input.interfaces {
            let [a, b] = iface.pair;
            if a != cell && b != cell {
                return Err(InferenceError::UnknownLabel {
                    what: format!("cell {cell}'s stress input lists interface {}", LabelPair::key_of(iface.pair)),
                    label: cell,
                    among: "labels of that interface".into(),
                });
            }
            if iface.tensor.iter().flatten().any(|v| !v.is_finite()) {
                return Err(InferenceError::NonFinite {
                    what: format!("cell {cell}: area tensor of interface {}", LabelPair::key_of(iface.pair)),
                });
            }
            let Some(g) = tensions.get(iface.pair) else {
                warnings.push(
                    Warning::warning(
                        "undetermined",
                        format!("cell {cell}: tension of interface {} undetermined, no stress tensor", LabelPair::key_of(iface.pair)),
                    )
                    .about(format!("cell {cell}")),
                );
                continue 'cells;
            };
            // Each of two cells sharing an interface carries half its tension (SN eq. 47).
            let share = if a == 0 || b == 0 { g } else { 0.5 * g };
            let t = Matrix3::from_fn(|r, c| iface.tensor[r][c]);
            sigma += (share / input.volume) * t;
        }
        // Symmetrise against rounding in the inputs before the symmetric eigen-solver.
        let sigma = 0.5 * (sigma + sigma.transpose());
        let eig = SymmetricEigen::new(sigma);
        let mut order = [0usize, 1, 2];
        order.sort_by(|&i, &j| eig.eigenvalues[j].total_cmp(&eig.eigenvalues[i]));
        let mut eigenvalues = [0.0; 3];
        let mut eigenvectors = [[0.0; 3]; 3];
        for (r, &i) in order.iter().enumerate() {
            eigenvalues[r] = eig.eigenvalues[i];
            let v = eig.eigenvectors.column(i);
            let big = (0..3).max_by(|&x, &y| v[x].abs().total_cmp(&v[y].abs())).unwrap_or(0);
            let sign = if v[big] < 0.0 { -1.0 } else { 1.0 };
            eigenvectors[r] = [sign * v[0], sign * v[1], sign * v[2]];
        }
        let tensor = [0, 1, 2].map(|r| [0, 1, 2].map(|c| sigma[(r, c)]));
        out.push((cell, CellStress { tensor, eigenvalues, eigenvectors }));
    }
    Ok((out, warnings))
}
