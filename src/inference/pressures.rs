//! Cell pressures from tensions: Laplace's law per interface (SN §C.5.2–C.5.3, eq. 45–46) and
//! the variational Laplace equations (SN eq. 33/44). The exterior medium (label 0) has pressure 0
//! and is not an unknown. Units: (gauge tension) / (length unit of the mesh).

use faer::Mat;
use serde::{Deserialize, Serialize};

use super::lstsq::{mul, solve_constrained_lstsq};
use super::labelled_values::LabelledValues;
use super::tensions::{GramBlocks, ILL_CONDITIONED, TensionEstimate};
use super::{InferenceError, index_interfaces};
use crate::core::{Label, LabelPair, Warning};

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
    /// Standard error per cell (see each method); absent when it cannot be estimated.
    pub std_errors: LabelledValues,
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
    /// `equations − rank`: the redundancy behind the standard errors.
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

fn labelled_cells(cells: &[Label], vals: &[Option<f64>]) -> LabelledValues {
    LabelledValues(cells.iter().zip(vals).filter_map(|(c, v)| v.map(|v| (c.to_string(), v))).collect())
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
/// measures the combined error of curvatures and tensions; absent without redundancy.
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
    let mut a = Mat::<f64>::zeros(n_eq, cells.len());
    let mut b = Mat::<f64>::zeros(n_eq, 1);
    for (r, &(m, g)) in used.iter().enumerate() {
        let [pa, pb] = input.interfaces[m].pair;
        if let Some(c) = col(pa) {
            a[(r, c)] += 1.0;
        }
        if let Some(c) = col(pb) {
            a[(r, c)] -= 1.0;
        }
        b[(r, 0)] = factor * g * input.interfaces[m].curvature;
    }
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
    let sol = solve_constrained_lstsq(a.as_ref(), b.as_ref(), weights.as_deref(), None)?;
    let cov = sol.covariance(0);
    let mut undetermined = Vec::new();
    let mut values = vec![None; cells.len()];
    let mut std = vec![None; cells.len()];
    for (k, &cell) in cells.iter().enumerate() {
        if sol.determined[k] {
            values[k] = Some(sol.x[(k, 0)]);
            std[k] = cov.as_ref().map(|c| c[(k, k)].max(0.0).sqrt());
        } else {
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
    if cov.is_none() && values.iter().any(Option::is_some) {
        warnings.push(Warning::info(
            "no_redundancy",
            "laplace: no redundant equation; pressure standard errors cannot be estimated",
        ));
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
        length_unit: input.length_unit.clone(),
        unit: format!("tension / {}", input.length_unit),
        residual: sol.weighted_residual_norm[0],
        rank: sol.rank,
        condition_number: sol.condition_number,
        equations: n_eq,
        degrees_of_freedom: sol.degrees_of_freedom,
        equation_residuals,
        undetermined,
        warnings,
        estimate: PressureEstimate { cells, values },
    })
}

/// Variational Laplace (SN eq. 33/44): `G_P P = B_Γ Γ`, solved as `P = J Γ` with
/// `J = G_P⁺ B_Γ` (SVD; `G_P` is invertible, SN §B.4.4, else the singular directions are
/// reported undetermined). A cell whose pressure depends (`J_km ≠ 0`) on an undetermined
/// tension is undetermined. Standard errors propagate the tension covariance,
/// `cov P = J cov Γ Jᵀ` — the system itself is square, so it has no residual scatter of its own.
pub fn variational_pressures(
    gram: &GramBlocks,
    tensions: &TensionEstimate,
    length_unit: &str,
) -> Result<PressureResult, InferenceError> {
    gram.validate()?;
    let (nm, nc) = (gram.interfaces.len(), gram.cells.len());
    let op = gram.pressure_operator()?;
    let mut warnings = Vec::new();
    let gammas: Vec<Option<f64>> = gram.interfaces.iter().map(|&p| tensions.get(p)).collect();
    let gamma = Mat::from_fn(nm, 1, |m, _| gammas[m].unwrap_or(0.0));
    let p = mul(op.x.as_ref(), gamma.as_ref());
    // Residual of G_P P = B_Γ Γ.
    let gpp = mul(gram.g_p.as_ref(), p.as_ref());
    let bg = mul(gram.b_p.transpose(), gamma.as_ref());
    let res: Vec<f64> = (0..nc).map(|k| gpp[(k, 0)] - bg[(k, 0)]).collect();
    // Tension covariance over the Gram interfaces, if available.
    let cov_gamma = tensions.covariance.as_ref().map(|cov| {
        let idx: Vec<Option<usize>> =
            gram.interfaces.iter().map(|p| tensions.interfaces.iter().position(|q| q == p)).collect();
        Mat::from_fn(nm, nm, |l, m| match (idx[l], idx[m]) {
            (Some(a), Some(b)) => cov[(a, b)],
            _ => 0.0,
        })
    });
    let cov_p = cov_gamma.map(|cg| {
        let jc = mul(op.x.as_ref(), cg.as_ref());
        mul(jc.as_ref(), op.x.transpose())
    });
    if cov_p.is_none() {
        warnings.push(Warning::info(
            "no_redundancy",
            "variational pressures: tension covariance unavailable; no standard errors",
        ));
    }
    let mut values = vec![None; nc];
    let mut std = vec![None; nc];
    let mut undetermined = Vec::new();
    for k in 0..nc {
        let cell = gram.cells[k];
        let row_max = (0..nm).map(|m| op.x[(k, m)].abs()).fold(0.0, f64::max);
        let missing = (0..nm).find(|&m| gammas[m].is_none() && op.x[(k, m)].abs() > 1e-12 * row_max);
        if !op.determined[k] {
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
            values[k] = Some(p[(k, 0)]);
            std[k] = cov_p.as_ref().map(|c| c[(k, k)].max(0.0).sqrt());
        }
    }
    if let Some(c) = op.condition_number.filter(|&c| c > ILL_CONDITIONED) {
        warnings.push(Warning::unreliable(
            "ill_conditioned",
            format!("variational pressures: G_P is ill-conditioned (condition number {c:.3e})"),
        ));
    }
    Ok(PressureResult {
        method: PressureMethod::Variational,
        values: labelled_cells(&gram.cells, &values),
        std_errors: labelled_cells(&gram.cells, &std),
        length_unit: length_unit.to_string(),
        unit: format!("tension / {length_unit}"),
        residual: res.iter().map(|r| r * r).sum::<f64>().sqrt(),
        rank: op.rank,
        condition_number: op.condition_number,
        equations: nc,
        degrees_of_freedom: 0,
        equation_residuals: LabelledValues(gram.cells.iter().zip(&res).map(|(c, r)| (c.to_string(), *r)).collect()),
        undetermined,
        warnings,
        estimate: PressureEstimate { cells: gram.cells.clone(), values },
    })
}
