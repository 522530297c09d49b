//! Cell pressures from tensions: Laplace's law per interface (SN §C.5.2–C.5.3, eq. 45–46) and
//! the variational Laplace equations (SN eq. 33/44). The exterior medium (label 0) has pressure 0
//! and is not an unknown. Units: (gauge tension) / (length unit of the mesh).

use std::collections::HashMap;

use faer::Mat;
use serde::{Deserialize, Serialize};

use super::sparse_cholesky::SparseCholesky;
use super::sparse_lstsq::{SPARSE_MIN_UNKNOWNS, SparseRows, lanczos_largest, solve_gauged};
use super::labelled_values::LabelledValues;
use super::tensions::{GramBlocks, ILL_CONDITIONED, TensionEstimate};
use super::uncertainty::model_errors;
use super::{InferenceError, index_interfaces};
use crate::core::{Label, LabelPair, UnionFind, Warning};

/// Dimension of the scene: sets the Laplace factor (`2H` in 3D, `κ` in 2D).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Dimension {
    /// A 2D scene (curves): Laplace's law with the curve curvature κ.
    Two,
    /// A 3D scene (surfaces): Laplace's law with twice the mean curvature, `2H`.
    Three,
}

impl Dimension {
    /// `p_a − p_b = factor · γ · curvature`: 2 with the mean curvature `H` in 3D, 1 with the
    /// curve curvature `κ` in 2D.
    pub fn laplace_factor(self) -> f64 {
        match self {
            Dimension::Two => 1.0,
            Dimension::Three => 2.0,
        }
    }
}

/// One interface for Laplace's law.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct InterfaceCurvature {
    /// The interface `[a, b]`, `a < b`.
    pub pair: [Label; 2],
    /// Area (3D) or length (2D): the weight of its equation (SN eq. 46).
    pub area: f64,
    /// Mean curvature H (3D) or curvature κ (2D), averaged over the interface; positive when the
    /// interface bulges into `pair[1]` (centre of curvature on `pair[0]`'s side).
    pub curvature: f64,
}

/// Inputs of [`laplace_pressures`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LaplaceInput {
    /// One entry per interface: its area and mean curvature.
    pub interfaces: Vec<InterfaceCurvature>,
    /// 2D or 3D: the Laplace factor ([`Dimension::laplace_factor`]).
    pub dimension: Dimension,
    /// Length unit of the mesh coordinates, e.g. "µm"; carried into the result's units.
    pub length_unit: String,
    /// Weight each equation by its interface area (SN eq. 46). Default in the CLI: `true`.
    pub area_weighting: bool,
}

/// Pressure methods.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum PressureMethod {
    /// Laplace's law per interface, `p_a − p_b = 2γ H` (3D) or `γ κ` (2D), solved in least squares
    /// over the cells with the exterior at 0 (SN §C.5, eq. 46 for the area weights).
    #[serde(rename = "laplace")]
    Laplace,
    /// Variational Laplace from the mesh's area and volume gradients, `G_P P = B_Γ Γ` (SN eq. 44).
    #[serde(rename = "variational")]
    Variational,
}

/// Pressures as numbers for downstream stages (stress): one optional value per cell.
#[derive(Debug, Clone, Default)]
pub struct PressureEstimate {
    /// The cells (labels ≠ 0); the order of `values`.
    pub cells: Vec<Label>,
    /// Pressure of each cell in `cells` order, exterior at 0; `None` when undetermined.
    pub values: Vec<Option<f64>>,
}

impl PressureEstimate {
    /// Pressure of `cell` (0 for the exterior), if determined.
    pub fn get(&self, cell: Label) -> Option<f64> {
        if cell == 0 {
            return Some(0.0);
        }
        self.cells.iter().position(|&c| c == cell).and_then(|k| self.values[k])
    }
}

/// One pressure solve (JSON shape of docs/design.md plus diagnostics).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct PressureResult {
    /// The method that produced these pressures.
    pub method: PressureMethod,
    /// Pressure per cell label; undetermined ones are absent.
    pub values: LabelledValues,
    /// Standard error per determined cell (same keys as `values`); `None` (JSON `null`) where
    /// not estimable, the reason in `std_error_note`.
    pub std_errors: LabelledValues<Option<f64>>,
    /// How `std_errors` were obtained: `"model"` (Laplace: the residual scatter of its equations,
    /// [`super::uncertainty::model_errors`]), `"propagated"` (variational: the tension covariance
    /// carried through `P = JΓ`), or `"none"`.
    pub std_error_method: String,
    /// Why some or all standard errors are not estimable; `None` when all are given.
    pub std_error_note: Option<String>,
    /// Length unit of the mesh coordinates, e.g. `"µm"` (empty when unknown).
    pub length_unit: String,
    /// e.g. "tension / µm": pressures scale with the gauge tension over the length unit.
    pub unit: String,
    /// Norm of the minimised (weighted) residual, in pressure units.
    pub residual: f64,
    /// Numerical rank of the pressure system.
    pub rank: usize,
    /// Condition number of the pressure system (`null` if nothing was solved).
    pub condition_number: Option<f64>,
    /// Equations (rows) used.
    pub equations: usize,
    /// `equations − rank`: the redundancy behind Laplace's standard errors (0 for the square
    /// variational system).
    pub degrees_of_freedom: usize,
    /// Residual of each interface's equation (Laplace) or cell's equation (variational).
    pub equation_residuals: LabelledValues,
    /// Cells whose pressure is undetermined (also in `warnings`).
    pub undetermined: Vec<String>,
    /// Non-fatal findings; collected into the report's top-level `"warnings"`.
    #[serde(skip)]
    pub warnings: Vec<Warning>,
    /// The same pressures as numbers for the stress stage (not serialised).
    #[serde(skip)]
    pub estimate: PressureEstimate,
}

impl PressureResult {
    /// The same result with `cells` (ascending) taken out: their values, standard errors and
    /// equation residuals absent, their estimates undetermined. For the cells cut by the image
    /// border, whose pressure the mesh cannot give (docs/design.md, "Crop faces").
    pub fn without_cells(mut self, cells: &[Label]) -> Self {
        let gone = |name: &str| name.parse::<Label>().is_ok_and(|c| cells.binary_search(&c).is_ok());
        self.values.0.retain(|(name, _)| !gone(name));
        self.std_errors.0.retain(|(name, _)| !gone(name));
        if self.method == PressureMethod::Variational {
            self.equation_residuals.0.retain(|(name, _)| !gone(name));
        }
        self.undetermined.retain(|name| !gone(name));
        for (cell, value) in self.estimate.cells.iter().zip(self.estimate.values.iter_mut()) {
            if cells.binary_search(cell).is_ok() {
                *value = None;
            }
        }
        self
    }
}

fn labelled_cells<T: Copy>(cells: &[Label], vals: &[Option<T>]) -> LabelledValues<T> {
    LabelledValues(cells.iter().zip(vals).filter_map(|(c, v)| v.map(|v| (c.to_string(), v))).collect())
}

impl PressureResult {
    /// The same result with every standard error withheld (`null`) for `reason`
    /// (`--std-errors none`).
    pub fn without_std_errors(mut self, reason: impl Into<String>) -> Self {
        self.std_errors.0.iter_mut().for_each(|(_, v)| *v = None);
        self.std_error_method = "none".into();
        self.std_error_note = Some(reason.into());
        self
    }
}

/// Laplace pressures (SN eq. 45): for every interface `[a, b]` with a determined tension,
/// `p_a − p_b = f γ_ab H_ab` (`f` = 2 in 3D, 1 in 2D), `p_0 = 0`; least squares over the cells,
/// each row weighted by the interface area when `area_weighting` (SN eq. 46; weights divided
/// by their RMS, which leaves the solution unchanged).
///
/// Cells are the non-zero labels of the interfaces. A cell is undetermined (named, absent) when
/// no chain of usable interfaces links it to the exterior. Interfaces whose tension is
/// undetermined are left out with a warning. Standard errors: the weighted-least-squares
/// residual covariance (as for tensions): the scatter of the Laplace equations about the fit
/// measures the combined error of curvatures and tensions; `None` ("not estimable") below
/// [`super::uncertainty::MIN_DEGREES_OF_FREEDOM`] degrees of freedom (`equations − rank`).
pub fn laplace_pressures(input: &LaplaceInput, tensions: &TensionEstimate) -> Result<PressureResult, InferenceError> {
    let pairs: Vec<[Label; 2]> = input.interfaces.iter().map(|i| i.pair).collect();
    index_interfaces(&pairs)?;
    for i in &input.interfaces {
        if !i.curvature.is_finite() || !i.area.is_finite() || i.area < 0.0 {
            return Err(InferenceError::NonFinite {
                what: format!(
                    "interface {}: area {} and curvature {} must be finite, area ≥ 0",
                    LabelPair::key_of(i.pair),
                    i.area,
                    i.curvature
                ),
            });
        }
    }
    let mut cells: Vec<Label> = pairs.iter().flatten().copied().filter(|&l| l != 0).collect();
    cells.sort_unstable();
    cells.dedup();
    let col = |l: Label| cells.binary_search(&l).ok();
    let mut warnings = Vec::new();
    let mut used = Vec::new();
    for (m, i) in input.interfaces.iter().enumerate() {
        match tensions.get(i.pair) {
            Some(g) => used.push((m, g)),
            None => {
                let name = LabelPair::key_of(i.pair);
                warnings.push(
                    Warning::warning(
                        "interface_left_out",
                        format!("interface {name} left out of Laplace's law: its tension is undetermined"),
                    )
                    .about(format!("interface {name}")),
                )
            }
        }
    }
    let factor = input.dimension.laplace_factor();
    let n_eq = used.len();
    let weights = if input.area_weighting && n_eq > 0 {
        let rms = (used.iter().map(|&(m, _)| input.interfaces[m].area.powi(2)).sum::<f64>() / n_eq as f64).sqrt();
        if rms > 0.0 {
            Some(used.iter().map(|&(m, _)| input.interfaces[m].area / rms).collect::<Vec<f64>>())
        } else {
            warnings.push(Warning::info("weighting_skipped", "all interface areas are zero: area weighting skipped"));
            None
        }
    } else {
        None
    };
    // A cell is determined iff a chain of used equations with non-zero weight links it to the
    // exterior (node 0 here, cells 1..): found structurally, so the solve only sees cells it can
    // fix (its normal matrix is then a grounded weighted graph Laplacian, positive definite).
    let mut links = UnionFind::new(cells.len() + 1);
    for (r, &(m, _)) in used.iter().enumerate() {
        if weights.as_ref().is_none_or(|w| w[r] > 0.0) {
            let node = |l: Label| col(l).map_or(0, |c| c + 1) as u32;
            let [pa, pb] = input.interfaces[m].pair;
            links.union_keep_smaller(node(pa), node(pb));
        }
    }
    let exterior = links.find(0);
    let linked: Vec<bool> = (0..cells.len()).map(|c| links.find(c as u32 + 1) == exterior).collect();
    let mut unknown_of = vec![None; cells.len()];
    let mut next = 0;
    for (c, &l) in linked.iter().enumerate() {
        if l {
            unknown_of[c] = Some(next);
            next += 1;
        }
    }
    let mut a = SparseRows::new(next);
    let mut b = Vec::with_capacity(n_eq);
    for &(m, g) in &used {
        let [pa, pb] = input.interfaces[m].pair;
        let unknown = |l: Label| col(l).and_then(|c| unknown_of[c]);
        a.push_row(unknown(pa).map(|u| (u, 1.0)).into_iter().chain(unknown(pb).map(|u| (u, -1.0))));
        b.push(factor * g * input.interfaces[m].curvature);
    }
    let sol = solve_gauged(&a, &b, weights.as_deref(), None)?;
    // Laplace's rows are independent equations, one per interface.
    let (errors, nu) = model_errors(&sol, n_eq);
    let mut undetermined = Vec::new();
    let mut values = vec![None; cells.len()];
    let mut std = vec![None; cells.len()];
    for (k, &cell) in cells.iter().enumerate() {
        match unknown_of[k].filter(|&u| sol.determined[u]) {
            Some(u) => {
                values[k] = Some(sol.x[(u, 0)]);
                std[k] = Some(errors.variances[u].map(|v| v.max(0.0).sqrt()));
            }
            None => {
                warnings.push(
                    Warning::warning(
                        "undetermined",
                        format!("cell {cell}: no usable Laplace equation links it to the exterior; pressure undetermined"),
                    )
                    .about(format!("cell {cell}")),
                );
                undetermined.push(cell.to_string());
            }
        }
    }
    if let (Some(note), true) = (&errors.note, values.iter().any(Option::is_some)) {
        warnings.push(Warning::info("no_redundancy", format!("laplace: pressure standard errors {note}")));
    }
    if let Some(c) = sol.condition_number.filter(|&c| c > ILL_CONDITIONED) {
        warnings.push(Warning::unreliable(
            "ill_conditioned",
            format!("laplace: the pressure system is ill-conditioned (condition number {c:.3e})"),
        ));
    }
    let equation_residuals = LabelledValues(
        used.iter().enumerate().map(|(r, &(m, _))| (LabelPair::key_of(input.interfaces[m].pair), sol.residuals[(r, 0)])).collect(),
    );
    Ok(PressureResult {
        method: PressureMethod::Laplace,
        values: labelled_cells(&cells, &values),
        std_errors: labelled_cells(&cells, &std),
        std_error_method: "model".into(),
        std_error_note: errors.note,
        length_unit: input.length_unit.clone(),
        unit: format!("tension / {}", input.length_unit),
        residual: sol.weighted_residual_norm[0],
        rank: sol.rank,
        condition_number: sol.condition_number,
        equations: n_eq,
        degrees_of_freedom: nu,
        equation_residuals,
        undetermined,
        warnings,
        estimate: PressureEstimate { cells, values },
    })
}

/// Variational Laplace (SN eq. 33/44): `G_P P = B_Γ Γ`, solved as `P = J Γ` with
/// `J = G_P⁻¹ B_Γ`. `G_P` is invertible (SN §B.4.4); small systems use the dense SVD
/// pseudo-inverse (singular directions reported undetermined), systems of at least
/// [`SPARSE_MIN_UNKNOWNS`] cells a sparse Cholesky factorisation of `G_P` (falling back to the
/// dense path when `G_P` is not numerically positive definite). A cell whose pressure depends
/// (`|J_km| > 10⁻¹² max_m |J_km|`) on an undetermined tension is undetermined. Standard errors
/// propagate the tension covariance, `var p_k = J_k cov Γ J_kᵀ` (`J_k` row `k` of `J`, obtained as
/// `B_P G_P⁻¹ e_k` in blocks of cells) — the system itself is square, so it has no residual
/// scatter of its own. The condition number is that of `G_P` (Lanczos estimate on the sparse path).
pub fn variational_pressures(
    gram: &GramBlocks,
    tensions: &TensionEstimate,
    length_unit: &str,
) -> Result<PressureResult, InferenceError> {
    gram.validate()?;
    let (nm, nc) = (gram.interfaces.len(), gram.cells.len());
    let mut warnings = Vec::new();
    let tension_index: HashMap<[Label; 2], usize> =
        tensions.interfaces.iter().enumerate().map(|(i, &p)| (p, i)).collect();
    let gram_to_tension: Vec<Option<usize>> = gram.interfaces.iter().map(|p| tension_index.get(p).copied()).collect();
    let gammas: Vec<Option<f64>> = gram_to_tension.iter().map(|i| i.and_then(|i| tensions.values[i])).collect();
    let gamma: Vec<f64> = gammas.iter().map(|g| g.unwrap_or(0.0)).collect();
    // B_P by interface rows, its non-zeros only.
    let mut b_lists: Vec<Vec<(usize, f64)>> = vec![Vec::new(); nm];
    for t in gram.b_p.triplet_iter() {
        b_lists[t.row].push((t.col, *t.val));
    }
    let mut b_rows = SparseRows::new(nc);
    for list in b_lists {
        b_rows.push_row(list);
    }
    // G_P as rows (symmetric: its columns).
    let mut g_rows = SparseRows::new(nc);
    for k in 0..nc {
        let col = gram.g_p.as_ref();
        g_rows.push_row(col.row_idx_of_col(k).zip(col.val_of_col(k).iter().copied()));
    }
    let rhs = b_rows.mul_transpose(&gamma);
    let sparse = if nc >= SPARSE_MIN_UNKNOWNS {
        let upper: Vec<(usize, usize, f64)> =
            gram.g_p.triplet_iter().filter(|t| t.row <= t.col).map(|t| (t.row, t.col, *t.val)).collect();
        SparseCholesky::factor(nc, upper)?
    } else {
        None
    };
    // (p, determined, rank, condition, J rows as columns of Jᵀ for a block of cells)
    let (p, determined, rank, condition_number, j_block): (Vec<f64>, Vec<bool>, usize, Option<f64>, Box<dyn Fn(usize, usize) -> Mat<f64>>) =
        match sparse {
            Some(chol) => {
                let p = chol.solve(&rhs);
                let start: Vec<f64> = (0..nc).map(|k| 1.0 + ((k * 7919) % 101) as f64 / 101.0).collect();
                let gp_mul = |v: &[f64]| g_rows.mul(v);
                let lambda_max = lanczos_largest(nc, &start, &|_| {}, &gp_mul)?;
                let inverse_min = lanczos_largest(nc, &start, &|_| {}, &|v: &[f64]| chol.solve(v))?;
                let b_rows = b_rows.clone();
                let block = move |first: usize, count: usize| {
                    let mut e = Mat::<f64>::zeros(nc, count);
                    (0..count).for_each(|j| e[(first + j, j)] = 1.0);
                    chol.solve_in_place(e.as_mut());
                    Mat::from_fn(nm, count, |l, j| b_rows.row(l).map(|(k, v)| v * e[(k, j)]).sum())
                };
                (p, vec![true; nc], nc, Some(lambda_max * inverse_min), Box::new(block))
            }
            None => {
                let op = gram.pressure_operator()?;
                let p = (0..nc).map(|k| (0..nm).map(|m| op.x[(k, m)] * gamma[m]).sum()).collect();
                let (rank, condition) = (op.rank, op.condition_number);
                let determined = op.determined.clone();
                let block = move |first: usize, count: usize| Mat::from_fn(nm, count, |m, j| op.x[(first + j, m)]);
                (p, determined, rank, condition, Box::new(block))
            }
        };
    // Residual of G_P P = B_Γ Γ.
    let res: Vec<f64> = g_rows.mul(&p).iter().zip(&rhs).map(|(gp, r)| gp - r).collect();
    let no_covariance = "not estimable: the tensions' covariance is unavailable (their standard errors are not \
                         estimable or withheld, or the jackknife had too many replicates to keep)";
    if tensions.covariance.is_none() {
        warnings.push(Warning::info("no_redundancy", format!("variational pressures: standard errors {no_covariance}")));
    }
    let mut values = vec![None; nc];
    let mut std = vec![None; nc];
    let mut undetermined = Vec::new();
    const BLOCK: usize = 64;
    for first in (0..nc).step_by(BLOCK) {
        let count = BLOCK.min(nc - first);
        let jt = j_block(first, count);
        let variances = tensions.covariance.as_ref().map(|cov| {
            let mut v = Mat::<f64>::zeros(cov.len(), count);
            for (m, t) in gram_to_tension.iter().enumerate() {
                if let Some(t) = *t {
                    for j in 0..count {
                        v[(t, j)] = jt[(m, j)];
                    }
                }
            }
            cov.quadratic_forms(v.as_ref())
        });
        for j in 0..count {
            let k = first + j;
            let cell = gram.cells[k];
            let row_max = (0..nm).map(|m| jt[(m, j)].abs()).fold(0.0, f64::max);
            let missing = (0..nm).find(|&m| gammas[m].is_none() && jt[(m, j)].abs() > 1e-12 * row_max);
            if !determined[k] {
                warnings.push(
                    Warning::warning("undetermined", format!("cell {cell}: G_P is singular in its direction; pressure undetermined"))
                        .about(format!("cell {cell}")),
                );
                undetermined.push(cell.to_string());
            } else if let Some(m) = missing {
                warnings.push(
                    Warning::warning(
                        "undetermined",
                        format!(
                            "cell {cell}: its variational pressure depends on the undetermined tension of {}; pressure undetermined",
                            LabelPair::key_of(gram.interfaces[m])
                        ),
                    )
                    .about(format!("cell {cell}")),
                );
                undetermined.push(cell.to_string());
            } else {
                values[k] = Some(p[k]);
                std[k] = Some(variances.as_ref().map(|v| v[j].max(0.0).sqrt()));
            }
        }
    }
    if let Some(c) = condition_number.filter(|&c| c > ILL_CONDITIONED) {
        warnings.push(Warning::unreliable(
            "ill_conditioned",
            format!("variational pressures: G_P is ill-conditioned (condition number {c:.3e})"),
        ));
    }
    Ok(PressureResult {
        method: PressureMethod::Variational,
        values: labelled_cells(&gram.cells, &values),
        std_errors: labelled_cells(&gram.cells, &std),
        std_error_method: "propagated".into(),
        std_error_note: tensions.covariance.is_none().then(|| no_covariance.to_string()),
        length_unit: length_unit.to_string(),
        unit: format!("tension / {length_unit}"),
        residual: res.iter().map(|r| r * r).sum::<f64>().sqrt(),
        rank,
        condition_number,
        equations: nc,
        degrees_of_freedom: 0,
        equation_residuals: LabelledValues(gram.cells.iter().zip(&res).map(|(c, r)| (c.to_string(), *r)).collect()),
        undetermined,
        warnings,
        estimate: PressureEstimate { cells: gram.cells.clone(), values },
    })
}
