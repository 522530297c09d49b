//! Surface tensions: the five angle-based variants of the Young–Dupré balance (SN §B.3,
//! eq. 19–28) and variational Young–Dupré (SN §B.4, eq. 35–36), each solved as a weighted least
//! squares problem with the gauge imposed exactly (SN eq. 18, §C.4).
//!
//! Angle-method rows for a junction `(i, j, k)` with region angles `θ_i, θ_j, θ_k` (see the
//! module-level convention in [`super`]), `s_r = sin θ_r`, `c_r = cos θ_r`:
//! * Young–Dupré (eq. 19–21): `γ_ij + γ_ik c_i + γ_jk c_j = 0`, `γ_ij c_i + γ_ik + γ_jk c_k = 0`,
//!   `γ_ij c_j + γ_ik c_k + γ_jk = 0` (force balance along each of the three interfaces);
//! * projection Young–Dupré (eq. 22–23): the first row above and `γ_ik s_i − γ_jk s_j = 0`
//!   (balance across interface ij; "ij" is the pair of the first two listed materials);
//! * Lami (eq. 24): `γ_ij/s_k − γ_ik/s_j = 0`, `γ_ij/s_k − γ_jk/s_i = 0`, `γ_ik/s_j − γ_jk/s_i = 0`;
//! * inverse Lami (eq. 25–27): `γ_ij s_j − γ_ik s_k = 0`, `γ_ij s_i − γ_jk s_k = 0`,
//!   `γ_ik s_i − γ_jk s_j = 0`;
//! * Lami logarithm (eq. 28), unknowns `u = ln γ`: `u_ij − u_ik = ln s_k − ln s_j`,
//!   `u_ij − u_jk = ln s_k − ln s_i`, `u_ik − u_jk = ln s_j − ln s_i`.
//!
//! Lami and Lami-log need every `sin θ > 0`; a junction with an angle at (or beyond) 180° is
//! refused with a warning instead of producing ±∞.

use std::collections::HashMap;

use faer::Mat;
use faer::sparse::SparseColMat;
use serde::{Deserialize, Serialize};

use super::covariance::MappedCovariance;
use super::lstsq::{LstsqSolution, mul, solve_constrained_lstsq};
use super::sparse_lstsq::{Gauge, SparseRows, solve_gauged};
use super::labelled_values::LabelledValues;
use super::uncertainty::{StdErrorMethod, UnknownErrors, jackknife_errors, model_errors};
use super::{InferenceError, JunctionData, index_interfaces};
use crate::core::sparse::sparse_matrix;
use crate::core::{Label, LabelPair, UnionFind, Warning};

/// Below this sine a junction is refused by Lami and Lami-log (angle within ~1e-9 rad of 0 or
/// 180°, or beyond): the coefficient 1/sin θ or ln sin θ would be unbounded.
pub const MIN_SIN_LAMI: f64 = 1e-9;

/// Angle sums further than this from 2π (rad) are reported: the angles are then inconsistent.
const ANGLE_SUM_TOLERANCE: f64 = 1e-3;

/// Condition numbers above this are reported as ill-conditioned.
pub const ILL_CONDITIONED: f64 = 1e8;

/// Variational Young–Dupré warns when `‖K Γ‖ / (‖K‖_F ‖Γ‖)` exceeds this (SN eq. 35: the
/// residual vanishes at an equilibrium; measured ~1e-5 on analytic doublet meshes, 0.05–0.4 on
/// meshes of voxel images of the same doublets, whose tensions it then misses by 0.3–1.8).
pub const VARIATIONAL_RESIDUAL_WARNING: f64 = 0.02;

/// The six tension inference methods (CLI names in `serde`/[`Self::name`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum TensionMethod {
    /// Young–Dupré force balance, three equations per triple junction (SN eqs. 19–21); CLI `yd`.
    #[serde(rename = "yd")]
    YoungDupre,
    /// Young–Dupré projected on and normal to one interface, two equations per junction (SN eqs.
    /// 22–23); CLI `pyd`.
    #[serde(rename = "pyd")]
    ProjectionYoungDupre,
    /// Lami's theorem `γ_ij / sin α_ij` equal at each junction (SN eq. 24); CLI `lami`.
    #[serde(rename = "lami")]
    Lami,
    /// Lami's theorem multiplied out, `γ_ij sin α_ik = γ_ik sin α_ij` (SN eqs. 25–27); CLI `ilami`.
    #[serde(rename = "ilami")]
    InverseLami,
    /// Lami's theorem in logarithms, `log γ_ij − log sin α_ij` equal (SN eq. 28), solved for `log
    /// γ`; CLI `loglami`.
    #[serde(rename = "loglami")]
    LamiLog,
    /// Variational Young–Dupré from the area and volume gradients of the mesh, `K Γ = 0` with `K =
    /// G_Γ − B_P G_P⁺ B_Γ` (SN eq. 35); uses no junction angle; CLI `variational`.
    #[serde(rename = "variational")]
    Variational,
}

impl TensionMethod {
    /// The five methods that work from junction angles.
    pub const ANGLE_BASED: [TensionMethod; 5] = [
        TensionMethod::YoungDupre,
        TensionMethod::ProjectionYoungDupre,
        TensionMethod::Lami,
        TensionMethod::InverseLami,
        TensionMethod::LamiLog,
    ];
    /// All six, in the order used for `--tension all`.
    pub const ALL: [TensionMethod; 6] = [
        TensionMethod::YoungDupre,
        TensionMethod::ProjectionYoungDupre,
        TensionMethod::Lami,
        TensionMethod::InverseLami,
        TensionMethod::LamiLog,
        TensionMethod::Variational,
    ];

    /// Short name (`yd`, `pyd`, `lami`, `ilami`, `loglami`, `variational`).
    pub fn name(self) -> &'static str {
        match self {
            TensionMethod::YoungDupre => "yd",
            TensionMethod::ProjectionYoungDupre => "pyd",
            TensionMethod::Lami => "lami",
            TensionMethod::InverseLami => "ilami",
            TensionMethod::LamiLog => "loglami",
            TensionMethod::Variational => "variational",
        }
    }

    /// Inverse of [`Self::name`].
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|m| m.name() == name)
    }
}

/// Options of the angle-based methods.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TensionOptions {
    /// Weight each junction's equations by its length (SN eq. 42). Default `true`.
    pub length_weighting: bool,
    /// How the standard errors are estimated ([`super::uncertainty`]). Default
    /// [`StdErrorMethod::Model`].
    #[serde(default)]
    pub std_errors: StdErrorMethod,
}

impl Default for TensionOptions {
    fn default() -> Self {
        Self { length_weighting: true, std_errors: StdErrorMethod::Model }
    }
}

/// Tensions as numbers for downstream stages (pressures, stress): one optional value per
/// interface (absent = undetermined) and, when it could be estimated, their covariance.
#[derive(Debug, Clone, Default)]
pub struct TensionEstimate {
    /// The interfaces, ordered pairs `a < b`; the order of `values`.
    pub interfaces: Vec<[Label; 2]>,
    /// Tension of each interface in `interfaces` order; `None` when undetermined.
    pub values: Vec<Option<f64>>,
    /// Covariance over `interfaces` (rows/columns of undetermined ones are zero), dense or
    /// factored (large systems).
    pub covariance: Option<MappedCovariance>,
}

impl TensionEstimate {
    /// Known tensions without uncertainty (e.g. a ground truth).
    pub fn exact(interfaces: Vec<[Label; 2]>, values: Vec<f64>) -> Self {
        let n = interfaces.len();
        Self { interfaces, values: values.into_iter().map(Some).collect(), covariance: Some(MappedCovariance::zero(n)) }
    }

    /// Tension of interface `pair`, if determined.
    pub fn get(&self, pair: [Label; 2]) -> Option<f64> {
        self.interfaces.iter().position(|&p| p == pair).and_then(|m| self.values[m])
    }
}

/// Residual of one junction's equations (unweighted, in tension units; log units for Lami-log).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct JunctionResidual {
    /// The junction, as `"i-j-k"`.
    pub junction: String,
    /// The junction's length (its weight when length weighting is on).
    pub length: f64,
    /// Norm of the junction's unweighted equation residuals at the solution.
    pub residual: f64,
}

/// One tension solve: values, standard errors and diagnostics (JSON shape of docs/design.md).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct TensionResult {
    /// The method that produced these tensions.
    pub method: TensionMethod,
    /// How the scale is fixed, e.g. "arithmetic mean = 1 per connected component".
    pub gauge: String,
    /// "junction length (SN eq. 42)" or "none".
    pub weighting: String,
    /// Tension per interface `"a-b"`; undetermined ones are absent.
    pub values: LabelledValues,
    /// Standard error per determined interface (same keys as `values`), estimated by
    /// `std_error_method` ([`super::uncertainty`]); `None` (JSON `null`) where not estimable, the
    /// reason in `std_error_note`.
    pub std_errors: LabelledValues<Option<f64>>,
    /// How `std_errors` were estimated: `model`, `jackknife` or `none`.
    pub std_error_method: StdErrorMethod,
    /// Why some or all standard errors are not estimable; `None` when all are given.
    pub std_error_note: Option<String>,
    /// Norm of the minimised (weighted) residual; weights normalised to unit RMS.
    pub residual: f64,
    /// Numerical rank of the gauge-fixed system.
    pub rank: usize,
    /// Condition number of the gauge-fixed system (`null` if nothing was solved).
    pub condition_number: Option<f64>,
    /// Unknown tensions solved for.
    pub unknowns: usize,
    /// Equations (rows) used.
    pub equations: usize,
    /// Connected components of the interface graph (one gauge each).
    pub components: usize,
    /// `ν = q − rank`, `q` the independent equations (2 per junction for the angle methods, the
    /// rows for the variational one): the redundancy behind the model standard errors
    /// ([`super::uncertainty`]).
    pub degrees_of_freedom: usize,
    /// Residual of each junction's equations (angle methods; empty for the variational method).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub junction_residuals: Vec<JunctionResidual>,
    /// Residual of each interface's equation (variational method: the rows of `K Γ`); empty for the
    /// angle methods.
    #[serde(default, skip_serializing_if = "LabelledValues::is_empty")]
    pub interface_residuals: LabelledValues,
    /// Interfaces whose tension could not be determined (also named in `warnings`).
    pub undetermined: Vec<String>,
    /// Junctions the method left out, as `"i-j-k"` (the reason of each is in `warnings`).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub refused_junctions: Vec<String>,
    /// Non-fatal findings; collected into the report's top-level `"warnings"`.
    #[serde(skip)]
    pub warnings: Vec<Warning>,
    /// The numbers for downstream stages.
    #[serde(skip)]
    pub estimate: TensionEstimate,
}

impl TensionResult {
    /// Tension of interface `pair`, if determined.
    pub fn get(&self, pair: [Label; 2]) -> Option<f64> {
        self.estimate.get(pair)
    }

    /// The same result with every standard error withheld (`null`) for `reason`, under
    /// `method`: for `--std-errors none`, and for the jackknife of a method without junction
    /// lines. The covariance goes too, so nothing downstream propagates an error.
    pub fn without_std_errors(mut self, method: StdErrorMethod, reason: impl Into<String>) -> Self {
        self.std_errors.0.iter_mut().for_each(|(_, v)| *v = None);
        // The model estimate's own finding no longer applies: the note says why they are null.
        self.warnings.retain(|w| w.kind != "no_redundancy");
        self.std_error_method = method;
        self.std_error_note = Some(reason.into());
        self.estimate.covariance = None;
        self
    }
}

/// One equation: `(interface index, coefficient)` terms (three for a triple junction, one per
/// interface for a higher-order one) and a right-hand side.
struct Row {
    terms: Vec<(usize, f64)>,
    rhs: f64,
}

/// A junction whose equations entered the system: its name, length (the weight of its rows)
/// and the interfaces (indices into the interface list) its rows couple.
struct UsedJunction {
    name: String,
    length: f64,
    columns: Vec<usize>,
}

/// Rows of the junctions of four or more materials (pushed after the triple junctions'). For
/// Young–Dupré, the vector balance `Σ_q γ_q t_q = 0` projected on each interface `p`,
/// `Σ_q γ_q cos(φ_q − φ_p) = 0` (for three interfaces these are eq. 19–21); for projected
/// Young–Dupré its two components along and across the first interface, `Σ_q γ_q cos φ_q = 0`
/// and `Σ_q γ_q sin φ_q = 0` (eq. 22–23). `φ_q` are the tangent directions of
/// [`HigherOrderJunction::directions`]. The Lami family's equations are written for three
/// interfaces: they refuse these junctions, with one warning for all of them; a junction whose
/// regions do not form a known cycle is left out of every method, with one warning.
#[allow(clippy::too_many_arguments)]
fn higher_order_rows(
    method: TensionMethod,
    data: &JunctionData,
    index: &HashMap<[Label; 2], usize>,
    rows: &mut Vec<Row>,
    row_junction: &mut Vec<usize>,
    used: &mut Vec<UsedJunction>,
    refused: &mut Vec<String>,
    warnings: &mut Vec<Warning>,
) -> Result<(), InferenceError> {
    let vector_balance = matches!(method, TensionMethod::YoungDupre | TensionMethod::ProjectionYoungDupre);
    let (mut no_cycle, mut not_for_method) = (Vec::new(), Vec::new());
    for h in &data.higher_order_junctions {
        let name = h.name();
        if !h.length.is_finite() || h.length < 0.0 {
            return Err(InferenceError::BadJunction { junction: name, problem: format!("length {} must be finite and ≥ 0", h.length) });
        }
        if let Some(t) = h.angles.iter().find(|t| !t.is_finite() || **t < 0.0 || **t > std::f64::consts::TAU) {
            return Err(InferenceError::BadJunction { junction: name, problem: format!("angle {t} is not in [0, 2π] radians") });
        }
        let Some(directions) = h.directions() else {
            no_cycle.push(name);
            continue;
        };
        if !vector_balance {
            not_for_method.push(name);
            continue;
        }
        warnings.extend(angle_sum_warning(&name, &h.angles));
        let mut columns = Vec::with_capacity(directions.len());
        for (pair, _) in &directions {
            columns.push(*index.get(pair).ok_or_else(|| InferenceError::MissingInterface {
                junction: name.clone(),
                interface: LabelPair::key_of(*pair),
            })?);
        }
        let terms = |f: &dyn Fn(f64) -> f64| -> Vec<(usize, f64)> {
            columns.iter().zip(&directions).map(|(&c, &(_, phi))| (c, f(phi))).collect()
        };
        let new_rows: Vec<Row> = if method == TensionMethod::YoungDupre {
            directions.iter().map(|&(_, phi_p)| Row { terms: terms(&|phi| (phi - phi_p).cos()), rhs: 0.0 }).collect()
        } else {
            vec![Row { terms: terms(&f64::cos), rhs: 0.0 }, Row { terms: terms(&f64::sin), rhs: 0.0 }]
        };
        for row in new_rows {
            rows.push(row);
            row_junction.push(used.len());
        }
        used.push(UsedJunction { name, length: h.length, columns });
    }
    let listed = |names: &[String]| {
        let shown = names.iter().take(3).cloned().collect::<Vec<_>>().join(", ");
        if names.len() > 3 { format!("{shown}, …") } else { shown }
    };
    let one_subject = |w: Warning, names: &[String]| if names.len() == 1 { w.about(format!("junction {}", names[0])) } else { w };
    if !not_for_method.is_empty() {
        warnings.push(one_subject(
            Warning::info(
                "higher_order_junction_refused",
                format!(
                    "{} junction line(s) of four or more materials refused by {} (its equations are written for three interfaces; yd and pyd use them): {}",
                    not_for_method.len(),
                    method.name(),
                    listed(&not_for_method)
                ),
            ),
            &not_for_method,
        ));
        refused.extend(not_for_method.iter().cloned());
    }
    if !no_cycle.is_empty() {
        warnings.push(one_subject(
            Warning::info(
                "higher_order_junction_left_out",
                format!(
                    "{} junction line(s) of four or more materials left out of the angle-based methods (their regions do not form one cycle around the line): {}",
                    no_cycle.len(),
                    listed(&no_cycle)
                ),
            ),
            &no_cycle,
        ));
    }
    Ok(())
}

/// Rows of one junction for `method`, or the reason it is refused.
fn junction_rows(method: TensionMethod, idx: [usize; 3], theta: [f64; 3]) -> Result<Vec<Row>, String> {
    let [ij, ik, jk] = idx;
    let [ti, tj, tk] = theta;
    let (si, sj, sk) = (ti.sin(), tj.sin(), tk.sin());
    let (ci, cj, ck) = (ti.cos(), tj.cos(), tk.cos());
    let row = |terms: Vec<(usize, f64)>, rhs: f64| Row { terms, rhs };
    let needs_sines = || {
        let min = si.min(sj).min(sk);
        if min <= MIN_SIN_LAMI {
            Err(format!(
                "an angle is at or beyond 180° (or at 0°): sin θ = {min:.3e} ≤ {MIN_SIN_LAMI:e}, \
                 so {} would be unbounded",
                if method == TensionMethod::LamiLog { "ln sin θ" } else { "1/sin θ" }
            ))
        } else {
            Ok(())
        }
    };
    Ok(match method {
        TensionMethod::YoungDupre => vec![
            row(vec![(ij, 1.0), (ik, ci), (jk, cj)], 0.0),
            row(vec![(ij, ci), (ik, 1.0), (jk, ck)], 0.0),
            row(vec![(ij, cj), (ik, ck), (jk, 1.0)], 0.0),
        ],
        TensionMethod::ProjectionYoungDupre => vec![
            row(vec![(ij, 1.0), (ik, ci), (jk, cj)], 0.0),
            row(vec![(ik, si), (jk, -sj)], 0.0),
        ],
        TensionMethod::Lami => {
            needs_sines()?;
            vec![
                row(vec![(ij, 1.0 / sk), (ik, -1.0 / sj)], 0.0),
                row(vec![(ij, 1.0 / sk), (jk, -1.0 / si)], 0.0),
                row(vec![(ik, 1.0 / sj), (jk, -1.0 / si)], 0.0),
            ]
        }
        TensionMethod::InverseLami => vec![
            row(vec![(ij, sj), (ik, -sk)], 0.0),
            row(vec![(ij, si), (jk, -sk)], 0.0),
            row(vec![(ik, si), (jk, -sj)], 0.0),
        ],
        TensionMethod::LamiLog => {
            needs_sines()?;
            let (li, lj, lk) = (si.ln(), sj.ln(), sk.ln());
            vec![
                row(vec![(ij, 1.0), (ik, -1.0)], lk - lj),
                row(vec![(ij, 1.0), (jk, -1.0)], lk - li),
                row(vec![(ik, 1.0), (jk, -1.0)], lj - li),
            ]
        }
        TensionMethod::Variational => unreachable!("variational rows are not per junction"),
    })
}

/// Tensions from junction angles with one of the five angle-based methods (SN eq. 19–28).
///
/// The gauge is exact: `Σ_{m ∈ c} γ_m = |c|` for each connected component `c` of the graph
/// whose nodes are interfaces and whose edges join interfaces meeting at a used junction
/// (Lami-log: `Σ_{m ∈ c} ln γ_m = 0`, geometric mean 1). Rows are weighted by the junction length
/// (SN eq. 42) when `options.length_weighting`; weights are divided by their RMS, which leaves the
/// solution unchanged and keeps the residual in tension units.
///
/// Standard errors (`options.std_errors`, [`super::uncertainty`]): the model estimate
/// `s² Z (ZᵀAᵀW²AZ)⁻¹ Zᵀ`, `s² = ‖W r‖²/ν`, `ν = 2 × (junctions used) − rank` (each junction's
/// balance has 2 independent components), which takes the scatter of the junction equations
/// about the fit as the measurement error of the angles (through the weights, error ∝
/// 1/length); or the delete-one-junction jackknife; either is "not estimable" (`None`) below
/// [`super::uncertainty::MIN_DEGREES_OF_FREEDOM`] degrees of freedom — a single junction has
/// none. Lami-log's errors are carried to γ by the delta method, `se(γ) = γ se(ln γ)`.
///
/// Interfaces that touch no used triple junction, and interfaces left free by a rank-deficient
/// system, are absent from `values` and named in `undetermined` and `warnings`. Junctions of four
/// or more materials enter Young–Dupré and projected Young–Dupré through the vector balance and
/// are refused by the Lami family, with one warning ([`higher_order_rows`]).
pub fn infer_tensions(
    method: TensionMethod,
    data: &JunctionData,
    options: &TensionOptions,
) -> Result<TensionResult, InferenceError> {
    if method == TensionMethod::Variational {
        return Err(InferenceError::NoUsableJunction {
            method: method.name().into(),
            reason: "the variational method takes Gram blocks: call variational_tensions".into(),
        });
    }
    let index = index_interfaces(&data.interfaces)?;
    let n_all = data.interfaces.len();
    let mut warnings = Vec::new();

    // Equations per junction; `row_junction[r]` indexes `used`.
    let mut rows: Vec<Row> = Vec::new();
    let mut row_junction: Vec<usize> = Vec::new();
    let mut used: Vec<UsedJunction> = Vec::new();
    let mut refused = Vec::new();
    for junction in &data.triple_junctions {
        let name = junction.name();
        let [i, j, k] = junction.materials;
        if i == j || i == k || j == k {
            return Err(InferenceError::BadJunction {
                junction: name,
                problem: "its three materials must be distinct".into(),
            });
        }
        if let Some(t) = junction.angles.iter().find(|t| !t.is_finite() || **t < 0.0 || **t > std::f64::consts::TAU) {
            return Err(InferenceError::BadJunction {
                junction: name,
                problem: format!("angle {t} is not in [0, 2π] radians"),
            });
        }
        if !junction.length.is_finite() || junction.length < 0.0 {
            return Err(InferenceError::BadJunction {
                junction: name,
                problem: format!("length {} must be finite and ≥ 0", junction.length),
            });
        }
        warnings.extend(angle_sum_warning(&name, &junction.angles));
        let lookup = |a: Label, b: Label| {
            let pair = [a.min(b), a.max(b)];
            index.get(&pair).copied().ok_or_else(|| InferenceError::MissingInterface {
                junction: name.clone(),
                interface: LabelPair::key_of(pair),
            })
        };
        let idx = [lookup(i, j)?, lookup(i, k)?, lookup(j, k)?];
        match junction_rows(method, idx, junction.angles) {
            Ok(r) => {
                for row in r {
                    rows.push(row);
                    row_junction.push(used.len());
                }
                used.push(UsedJunction { name, length: junction.length, columns: idx.to_vec() });
            }
            Err(reason) => {
                warnings.push(
                    Warning::warning("junction_refused", format!("junction {name} refused by {}: {reason}", method.name()))
                        .about(format!("junction {name}")),
                );
                refused.push(name);
            }
        }
    }
    higher_order_rows(method, data, &index, &mut rows, &mut row_junction, &mut used, &mut refused, &mut warnings)?;
    if used.is_empty() {
        let reason = if data.triple_junctions.is_empty() {
            format!(
                "the mesh has no triple junction line ({} higher-order lines were left out)",
                data.higher_order_junctions.len()
            )
        } else {
            format!("all {} junctions were refused", data.triple_junctions.len() + data.higher_order_junctions.len())
        };
        return Err(InferenceError::NoUsableJunction { method: method.name().into(), reason });
    }

    // Unknowns: interfaces that appear in a used junction, in interface order.
    let mut touched = vec![false; n_all];
    for row in &rows {
        for &(m, _) in &row.terms {
            touched[m] = true;
        }
    }
    let mut undetermined = Vec::new();
    for (m, &t) in touched.iter().enumerate() {
        if !t {
            let name = LabelPair::key_of(data.interfaces[m]);
            warnings.push(
                Warning::warning("undetermined", format!("interface {name} touches no usable triple junction: tension undetermined"))
                    .about(format!("interface {name}")),
            );
            undetermined.push(name);
        }
    }
    let unknown_of: Vec<Option<usize>> = {
        let mut next = 0;
        touched.iter().map(|&t| t.then(|| { next += 1; next - 1 })).collect()
    };
    let unknowns: Vec<usize> = (0..n_all).filter(|&m| touched[m]).collect();
    let n = unknowns.len();

    // Components: interfaces of one used junction are connected.
    let mut uf = UnionFind::new(n);
    for junction in &used {
        let col = |m: usize| unknown_of[m].expect("touched") as u32;
        for &m in &junction.columns[1..] {
            uf.union_keep_smaller(col(junction.columns[0]), col(m));
        }
    }
    let (component, n_comp) = uf.components();

    // Weights (SN eq. 42), normalised to unit RMS.
    let weights = if options.length_weighting {
        let lengths: Vec<f64> = row_junction.iter().map(|&u| used[u].length).collect();
        let rms = (lengths.iter().map(|l| l * l).sum::<f64>() / lengths.len() as f64).sqrt();
        if rms > 0.0 {
            Some(lengths.iter().map(|l| l / rms).collect::<Vec<f64>>())
        } else {
            warnings.push(Warning::info("weighting_skipped", "all junction lengths are zero: length weighting skipped"));
            None
        }
    } else {
        None
    };
    for junction in &used {
        if options.length_weighting && junction.length == 0.0 {
            let name = &junction.name;
            warnings.push(
                Warning::info("zero_length_junction", format!("junction {name} has zero length: its equations carry no weight"))
                    .about(format!("junction {name}")),
            );
        }
    }

    let mut a = SparseRows::new(n);
    for row in &rows {
        a.push_row(row.terms.iter().map(|&(m, v)| (unknown_of[m].expect("touched"), v)));
    }
    let b: Vec<f64> = rows.iter().map(|r| r.rhs).collect();
    let log = method == TensionMethod::LamiLog;
    let mut sizes = vec![0usize; n_comp];
    component.iter().for_each(|&q| sizes[q] += 1);
    let gauge = Gauge {
        component: component.clone(),
        totals: sizes.iter().map(|&size| if log { 0.0 } else { size as f64 }).collect(),
    };
    let sol = solve_gauged(&a, &b, weights.as_deref(), Some(&gauge))?;
    // Each junction carries 2 independent conditions, whatever its rows (module docs of
    // `uncertainty`).
    let independent_equations = 2 * used.len();
    let (errors, nu) = match options.std_errors {
        StdErrorMethod::Model => model_errors(&sol, independent_equations),
        StdErrorMethod::Jackknife => {
            let mut groups = Vec::with_capacity(used.len());
            let mut start = 0;
            for u in 0..used.len() {
                let end = start + row_junction[start..].iter().take_while(|&&j| j == u).count();
                groups.push(start..end);
                start = end;
            }
            let labels: Vec<String> = used.iter().map(|j| j.name.clone()).collect();
            let nu = independent_equations.saturating_sub(sol.rank);
            (jackknife_errors(&a, weights.as_deref(), &sol, &groups, &component, &labels), nu)
        }
        StdErrorMethod::None => {
            (UnknownErrors::none(n, "not requested (--std-errors none)"), independent_equations.saturating_sub(sol.rank))
        }
    };

    // Per-junction residuals.
    let mut junction_residuals = Vec::with_capacity(used.len());
    let mut r = 0;
    for (u, junction) in used.iter().enumerate() {
        let mut s = 0.0;
        while r < rows.len() && row_junction[r] == u {
            s += sol.residuals[(r, 0)].powi(2);
            r += 1;
        }
        junction_residuals.push(JunctionResidual { junction: junction.name.clone(), length: junction.length, residual: s.sqrt() });
    }

    let gauge = if log {
        "geometric mean = 1 per connected component (Lami-log solves for ln γ)".to_string()
    } else {
        "arithmetic mean = 1 per connected component (SN eq. 18)".to_string()
    };
    let weighting = if weights.is_some() { "junction length (SN eq. 42)" } else { "none" };
    Ok(assemble_result(
        method,
        gauge,
        weighting.into(),
        &data.interfaces,
        &unknowns,
        &sol,
        (options.std_errors, errors, nu),
        log,
        n_comp,
        rows.len(),
        junction_residuals,
        LabelledValues::default(),
        undetermined,
        refused,
        warnings,
    ))
}

/// Builds the public result from a solve over `unknowns` (indices into `interfaces`).
#[allow(clippy::too_many_arguments)]
fn assemble_result(
    method: TensionMethod,
    gauge: String,
    weighting: String,
    interfaces: &[[Label; 2]],
    unknowns: &[usize],
    sol: &LstsqSolution,
    (std_error_method, errors, degrees_of_freedom): (StdErrorMethod, UnknownErrors, usize),
    log: bool,
    components: usize,
    equations: usize,
    junction_residuals: Vec<JunctionResidual>,
    interface_residuals: LabelledValues,
    mut undetermined: Vec<String>,
    refused_junctions: Vec<String>,
    mut warnings: Vec<Warning>,
) -> TensionResult {
    let n_all = interfaces.len();
    let n = unknowns.len();
    if sol.rank < sol.free_unknowns {
        warnings.push(Warning::unreliable(
            "rank_deficient",
            format!(
                "{}: the tension system is rank-deficient (rank {} of {} after the gauge)",
                method.name(),
                sol.rank,
                sol.free_unknowns
            ),
        ));
    }
    if let Some(cond) = sol.condition_number.filter(|&c| c > ILL_CONDITIONED) {
        warnings.push(Warning::unreliable(
            "ill_conditioned",
            format!("{}: the tension system is ill-conditioned (condition number {cond:.3e})", method.name()),
        ));
    }
    if let (StdErrorMethod::Model, Some(note)) = (std_error_method, &errors.note) {
        warnings.push(Warning::info("no_redundancy", format!("{}: standard errors {note}", method.name())));
    }
    if let (StdErrorMethod::Jackknife, Some(note)) = (std_error_method, &errors.note) {
        warnings.push(Warning::info("jackknife_not_estimable", format!("{}: standard errors {note}", method.name())));
    }
    let mut values = vec![None; n_all];
    let mut std = vec![None; n_all];
    for (u, &m) in unknowns.iter().enumerate() {
        if !sol.determined[u] {
            let name = LabelPair::key_of(interfaces[m]);
            warnings.push(
                Warning::warning("undetermined", format!("interface {name}: tension not fixed by the equations (undetermined)"))
                    .about(format!("interface {name}")),
            );
            undetermined.push(name);
            continue;
        }
        let x = sol.x[(u, 0)];
        let value = if log { x.exp() } else { x };
        if value < 0.0 {
            // A surface tension cannot be negative: the angles lie beyond the equilibrium range
            // (e.g. a junction measured past 180°). The value is kept, the result flagged.
            let name = LabelPair::key_of(interfaces[m]);
            warnings.push(
                Warning::unreliable(
                    "negative_tension",
                    format!("interface {name}: negative tension {value:.4} (unphysical; the junction angles are beyond 180° or inconsistent)"),
                )
                .about(format!("interface {name}")),
            );
        }
        values[m] = Some(value);
        std[m] = Some(errors.variances[u].map(|var| {
            let se = var.max(0.0).sqrt();
            if log { value * se } else { se }
        }));
    }
    // Covariance over all interfaces: s² J Σ₀ J with the delta-method Jacobian J = diag(γ) for
    // Lami-log; undetermined unknowns get a zero scale (zero rows and columns).
    let covariance = errors.covariance.map(|(scale, inner)| {
        let mut unknown_of = vec![None; n_all];
        for (u, &m) in unknowns.iter().enumerate() {
            unknown_of[m] = Some(u);
        }
        let scale = (0..n)
            .map(|u| {
                let jac = if log { sol.x[(u, 0)].exp() } else { 1.0 };
                if sol.determined[u] { scale[u] * jac } else { 0.0 }
            })
            .collect();
        MappedCovariance { unknown_of, scale, inner }
    });
    let labelled = |vals: &[Option<f64>]| {
        LabelledValues(
            interfaces
                .iter()
                .zip(vals)
                .filter_map(|(&p, v)| v.map(|v| (LabelPair::key_of(p), v)))
                .collect(),
        )
    };
    let labelled_errors = LabelledValues(
        interfaces.iter().zip(&std).filter_map(|(&p, v)| v.map(|v| (LabelPair::key_of(p), v))).collect(),
    );
    TensionResult {
        method,
        gauge,
        weighting,
        values: labelled(&values),
        std_errors: labelled_errors,
        std_error_method,
        std_error_note: errors.note,
        residual: sol.weighted_residual_norm[0],
        rank: sol.rank,
        condition_number: sol.condition_number,
        unknowns: n,
        equations,
        components,
        degrees_of_freedom,
        junction_residuals,
        interface_residuals,
        undetermined,
        refused_junctions,
        warnings,
        estimate: TensionEstimate { interfaces: interfaces.to_vec(), values, covariance },
    }
}

/// The Gram blocks of SN §B.4.3, over `interfaces` (rows/cols of `g_gamma`, rows of `b_p`) and
/// `cells` (cols of `b_p`, rows/cols of `g_p`, non-zero labels):
/// `G_Γ[l][m] = Σ_i ∇_i A_l · ∇_i A_m`, `B_P[l][k] = Σ_i ∇_i A_l · ∇_i V_k` (`B_Γ = B_Pᵀ`),
/// `G_P[n][k] = Σ_i ∇_i V_n · ∇_i V_k`. Stored sparse: each vertex couples only the few
/// quantities whose gradients touch it.
#[derive(Debug, Clone)]
pub struct GramBlocks {
    /// The interfaces, ordered pairs `a < b`: rows and columns of `g_gamma`, rows of `b_p`.
    pub interfaces: Vec<[Label; 2]>,
    /// The cells (labels ≠ 0): columns of `b_p`, rows and columns of `g_p`.
    pub cells: Vec<Label>,
    /// `G_Γ`, `interfaces × interfaces`: `G_Γ[l][m] = Σ_i ∇_i A_l · ∇_i A_m` (sparse).
    pub g_gamma: SparseColMat<usize, f64>,
    /// `B_P`, `interfaces × cells`: `B_P[l][k] = Σ_i ∇_i A_l · ∇_i V_k` (sparse).
    pub b_p: SparseColMat<usize, f64>,
    /// `G_P`, `cells × cells`: `G_P[n][k] = Σ_i ∇_i V_n · ∇_i V_k` (sparse).
    pub g_p: SparseColMat<usize, f64>,
}

/// The non-zeros of a dense matrix as a sparse one.
fn sparse_of_dense(m: &Mat<f64>) -> SparseColMat<usize, f64> {
    let entries = (0..m.ncols())
        .flat_map(|j| (0..m.nrows()).map(move |i| (i, j)))
        .filter(|&(i, j)| m[(i, j)] != 0.0)
        .map(|(i, j)| (i, j, m[(i, j)]))
        .collect();
    sparse_matrix(m.nrows(), m.ncols(), entries).expect("entries lie inside the matrix")
}

impl GramBlocks {
    /// Blocks given as dense matrices (their non-zeros are kept).
    pub fn from_dense(interfaces: Vec<[Label; 2]>, cells: Vec<Label>, g_gamma: &Mat<f64>, b_p: &Mat<f64>, g_p: &Mat<f64>) -> Self {
        Self { interfaces, cells, g_gamma: sparse_of_dense(g_gamma), b_p: sparse_of_dense(b_p), g_p: sparse_of_dense(g_p) }
    }

    /// Checks shapes, finiteness and labels.
    pub(crate) fn validate(&self) -> Result<(), InferenceError> {
        let (nm, nc) = (self.interfaces.len(), self.cells.len());
        let dims = [
            ("G_Γ rows", self.g_gamma.nrows(), nm),
            ("G_Γ columns", self.g_gamma.ncols(), nm),
            ("B_P rows", self.b_p.nrows(), nm),
            ("B_P columns", self.b_p.ncols(), nc),
            ("G_P rows", self.g_p.nrows(), nc),
            ("G_P columns", self.g_p.ncols(), nc),
        ];
        for (what, found, expected) in dims {
            if found != expected {
                return Err(InferenceError::DimensionMismatch { what: what.into(), expected, found });
            }
        }
        index_interfaces(&self.interfaces)?;
        let mut seen = std::collections::HashSet::new();
        for &c in &self.cells {
            if c == 0 || !seen.insert(c) {
                return Err(InferenceError::UnknownLabel {
                    what: "the Gram blocks' cell list".into(),
                    label: c,
                    among: "distinct non-zero cell labels (the exterior 0 has no pressure unknown)".into(),
                });
            }
        }
        for (name, m) in [("G_Γ", &self.g_gamma), ("B_P", &self.b_p), ("G_P", &self.g_p)] {
            if let Some(t) = m.triplet_iter().find(|t| !t.val.is_finite()) {
                return Err(InferenceError::NonFinite { what: format!("{name} entry ({}, {})", t.row, t.col) });
            }
        }
        Ok(())
    }

    /// `J = G_P⁺ B_Γ` (`n_c × n_m`, dense): pressures as a linear function of tensions (SN eq. 33).
    pub(crate) fn pressure_operator(&self) -> Result<LstsqSolution, InferenceError> {
        let b_gamma = self.b_p.to_dense().transpose().to_owned();
        solve_constrained_lstsq(self.g_p.to_dense().as_ref(), b_gamma.as_ref(), None, None)
    }
}

/// Variational Young–Dupré (SN eq. 35–36): `(G_Γ − B_P G_P⁻¹ B_Γ) Γ = 0` with the mean tension
/// 1 per connected component, pressures eliminated through `G_P` (the Schur complement of the
/// block matrix M of eq. 34). Quadruple and higher lines need no special treatment: their
/// vertices contribute to the Gram sums like any other.
///
/// Components: interfaces are linked when their area gradients overlap (`G_Γ ≠ 0`) or when
/// they touch cells coupled through `B_P`/`G_P`. Interfaces with a zero area gradient
/// (`G_Γ[m][m] = 0`) carry no information and are reported undetermined.
/// Standard errors: the model estimate of the angle methods with `ν = n − rank`, the number of
/// connected components (the `n` rows of `K Γ` against `n − components` free unknowns), so they
/// are "not estimable" unless there are [`super::uncertainty::MIN_DEGREES_OF_FREEDOM`] separate
/// components; the jackknife needs junction lines, which this method does not use. A relative residual `‖KΓ‖/(‖K‖_F ‖Γ‖)` above
/// [`VARIATIONAL_RESIDUAL_WARNING`] is a warning: the mesh is then far from an equilibrium and
/// the values unreliable.
pub fn variational_tensions(gram: &GramBlocks) -> Result<TensionResult, InferenceError> {
    gram.validate()?;
    let (nm, nc) = (gram.interfaces.len(), gram.cells.len());
    let mut warnings = Vec::new();
    let op = gram.pressure_operator()?;
    if op.rank < nc {
        warnings.push(Warning::warning(
            "singular_pressure_block",
            format!("variational: G_P is singular (rank {} of {nc}); its pseudo-inverse is used", op.rank),
        ));
    }
    // K = G_Γ − B_P J, symmetrised against rounding (dense: J couples every interface of a
    // component through G_P⁻¹).
    let g_gamma = gram.g_gamma.to_dense();
    let bj = mul(gram.b_p.to_dense().as_ref(), op.x.as_ref());
    let k_full = Mat::from_fn(nm, nm, |l, m| {
        0.5 * ((g_gamma[(l, m)] - bj[(l, m)]) + (g_gamma[(m, l)] - bj[(m, l)]))
    });

    let mut undetermined = Vec::new();
    let unknowns: Vec<usize> = (0..nm)
        .filter(|&m| {
            let keep = g_gamma[(m, m)] > 0.0;
            if !keep {
                let name = LabelPair::key_of(gram.interfaces[m]);
                warnings.push(
                    Warning::warning("undetermined", format!("interface {name} has no area gradient: tension undetermined"))
                        .about(format!("interface {name}")),
                );
                undetermined.push(name);
            }
            keep
        })
        .collect();
    if unknowns.is_empty() {
        return Err(InferenceError::NoUsableJunction {
            method: "variational".into(),
            reason: "no interface has a non-zero area gradient".into(),
        });
    }
    let n = unknowns.len();
    // Components over interfaces (0..nm) and cells (nm..nm+nc).
    let mut uf = UnionFind::new(nm + nc);
    for t in gram.g_gamma.triplet_iter().filter(|t| *t.val != 0.0) {
        uf.union_keep_smaller(t.row as u32, t.col as u32);
    }
    for t in gram.b_p.triplet_iter().filter(|t| *t.val != 0.0) {
        uf.union_keep_smaller(t.row as u32, (nm + t.col) as u32);
    }
    for t in gram.g_p.triplet_iter().filter(|t| *t.val != 0.0) {
        uf.union_keep_smaller((nm + t.row) as u32, (nm + t.col) as u32);
    }
    let (comp_all, _) = uf.components();
    // Renumber the components that contain unknowns.
    let mut comp_id: HashMap<usize, usize> = HashMap::new();
    let component: Vec<usize> = unknowns
        .iter()
        .map(|&m| {
            let next = comp_id.len();
            *comp_id.entry(comp_all[m]).or_insert(next)
        })
        .collect();
    let n_comp = comp_id.len();

    let a = Mat::from_fn(n, n, |r, c| k_full[(unknowns[r], unknowns[c])]);
    let b = Mat::<f64>::zeros(n, 1);
    let c = Mat::from_fn(n_comp, n, |q, u| if component[u] == q { 1.0 } else { 0.0 });
    let d = Mat::from_fn(n_comp, 1, |q, _| component.iter().filter(|&&cq| cq == q).count() as f64);
    let sol = solve_constrained_lstsq(a.as_ref(), b.as_ref(), None, Some((c.as_ref(), d.as_ref())))?;
    // At an equilibrium K Γ = 0 holds exactly (it does to ~1e-5 on analytic meshes); a large
    // relative residual means the mesh is far from any equilibrium (e.g. a voxel staircase), and
    // the minimiser then returns values with no relation to the tensions: say so.
    let k_norm = (0..n).flat_map(|i| (0..n).map(move |j| (i, j))).map(|(i, j)| a[(i, j)].powi(2)).sum::<f64>().sqrt();
    let x_norm = (0..n).map(|u| sol.x[(u, 0)].powi(2)).sum::<f64>().sqrt();
    if k_norm > 0.0 && x_norm > 0.0 {
        let relative = sol.weighted_residual_norm[0] / (k_norm * x_norm);
        if relative > VARIATIONAL_RESIDUAL_WARNING {
            warnings.push(Warning::unreliable(
                "far_from_equilibrium",
                format!(
                    "variational: the equations are far from satisfied (relative residual ‖KΓ‖/(‖K‖‖Γ‖) = {relative:.3} > \
                     {VARIATIONAL_RESIDUAL_WARNING}): the mesh is far from a mechanical equilibrium; the tensions are unreliable"
                ),
            ));
        }
    }
    let interface_residuals = LabelledValues(
        unknowns.iter().enumerate().map(|(u, &m)| (LabelPair::key_of(gram.interfaces[m]), sol.residuals[(u, 0)])).collect(),
    );
    // The rows of K Γ are independent equations: ν = n − rank, the number of components.
    let (errors, nu) = model_errors(&sol, n);
    Ok(assemble_result(
        TensionMethod::Variational,
        "arithmetic mean = 1 per connected component (SN eq. 36)".into(),
        "none".into(),
        &gram.interfaces,
        &unknowns,
        &sol,
        (StdErrorMethod::Model, errors, nu),
        false,
        n_comp,
        n,
        Vec::new(),
        interface_residuals,
        undetermined,
        Vec::new(),
        warnings,
    ))
}

/// The `angle_sum_not_2pi` warning of a junction whose region angles do not sum to 2π within
/// [`ANGLE_SUM_TOLERANCE`] (the angles are inconsistent), or `None`.
fn angle_sum_warning(name: &str, angles: &[f64]) -> Option<Warning> {
    let sum: f64 = angles.iter().sum();
    ((sum - std::f64::consts::TAU).abs() > ANGLE_SUM_TOLERANCE).then(|| {
        Warning::unreliable("angle_sum_not_2pi", format!("junction {name}: angles sum to {sum:.4} rad, not 2π; the angles are inconsistent"))
            .about(format!("junction {name}"))
    })
}
