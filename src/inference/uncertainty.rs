//! Standard errors of the least-squares force inference, and when they can be given at all.
//!
//! Two estimates (chosen by [`StdErrorMethod`]):
//! * **model** — the classical weighted-least-squares covariance `s² Σ₀`, `Σ₀ = Z (ZᵀAᵀW²AZ)⁺ Zᵀ`
//!   (SN §C.4), `s² = ‖W r‖² / ν`. It takes the scatter of the equations about the fit as the
//!   measurement error, with the weights as its relative precision, and needs `ν` redundant
//!   equations to measure that scatter: `ν = q − rank`, `q` the *independent* equations. A
//!   junction's force balance lies in the plane normal to its line, so every angle method's rows
//!   of one junction carry 2 independent conditions, whatever their number (Young–Dupré's three
//!   rows are projections of one 2-vector; Lami's and inverse Lami's three rows are linearly
//!   dependent; Lami-log's likewise): `q = 2 × (junctions used)`. The rows of the variational
//!   system and of Laplace's law are independent: `q = rows`.
//! * **jackknife** — delete-one-junction-line: the tensions are re-estimated without each used
//!   junction in turn (the gauge kept), and `var γ_m = (J_c − 1)/J_c Σ_g (γ_m^(−g) − γ̄_m)²` over
//!   the `J_c` junctions of `m`'s connected component. It uses only the junction-to-junction
//!   scatter of the data, not the weights as a noise model. Each replicate is the exact
//!   least-squares update `Δx_g = Σ₀ Ãᵀ_g (I − Ã_g Σ₀ Ãᵀ_g)⁺ r_g` (`Ã_g = W_g A_g` the junction's
//!   weighted rows, `r_g` their weighted residuals at the full fit), so no system is solved again.
//!   The jackknife rather than a bootstrap: it is deterministic with no seed, and each replicate
//!   lacks one junction only, so the gauge components and the determinacy of the interfaces survive
//!   it far more often than a bootstrap resample, which leaves out about 37 % of the junctions.
//!
//! Rule for "not estimable" (`null` in the JSON, with the reason in `std_error_note`): fewer than
//! [`MIN_DEGREES_OF_FREEDOM`] degrees of freedom — `ν` for the model, `J_c − 1` for the jackknife
//! — or, for the jackknife, an interface whose tension is no longer fixed when one of the
//! junctions is dropped (e.g. it touches that junction only, or the junction holds two parts of
//! its component together), or a rank-deficient system. With `ν` degrees of freedom the estimated
//! scatter is itself uncertain by about `1/√(2ν)`: 71 % at `ν = 1`, 50 % at `ν = 2`.
//!
//! What neither covers: a bias common to all junctions (e.g. the angle bias of a voxel mesh or of
//! a segmentation) shows as no scatter and is not in the errors.

use serde::{Deserialize, Serialize};

use super::covariance::UnscaledCovariance;
use super::lstsq::LstsqSolution;
use super::sparse_lstsq::SparseRows;

/// Fewest degrees of freedom behind a reported standard error (module docs: with fewer, the
/// error's own uncertainty is 50 % or more).
pub const MIN_DEGREES_OF_FREEDOM: usize = 3;

/// Largest `unknowns × junctions` for which the jackknife keeps its replicates, the covariance
/// that variational pressures propagate (8 bytes each: 64 MB). Above it the tension errors are
/// still given, the pressures' are not.
pub const MAX_REPLICATE_ENTRIES: usize = 8 << 20;

/// Largest `n²` for which the jackknife makes `Σ₀` dense (8 bytes each: 128 MB) rather than
/// solving with its factorisation for every junction row.
const MAX_DENSE_COVARIANCE_ENTRIES: usize = 16 << 20;

/// Eigenvalues of `I − H_gg` below this count as zero: dropping the junction loses rank.
const LEVERAGE_TOLERANCE: f64 = 1e-8;

/// How standard errors are estimated (CLI `--std-errors`; default [`Self::Model`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
pub enum StdErrorMethod {
    /// The residual covariance of the weighted least squares (module docs); CLI `model`.
    #[default]
    #[serde(rename = "model")]
    Model,
    /// Delete-one-junction-line jackknife (angle methods; module docs); CLI `jackknife`.
    #[serde(rename = "jackknife")]
    Jackknife,
    /// No standard errors; CLI `none`.
    #[serde(rename = "none")]
    None,
}

impl StdErrorMethod {
    /// All three, in CLI order.
    pub const ALL: [StdErrorMethod; 3] = [StdErrorMethod::Model, StdErrorMethod::Jackknife, StdErrorMethod::None];

    /// `model`, `jackknife` or `none`.
    pub fn name(self) -> &'static str {
        match self {
            StdErrorMethod::Model => "model",
            StdErrorMethod::Jackknife => "jackknife",
            StdErrorMethod::None => "none",
        }
    }

    /// Inverse of [`Self::name`].
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|m| m.name() == name)
    }
}

/// Standard errors of the unknowns of one solve (before any transform such as Lami-log's `exp`).
#[derive(Debug, Clone)]
pub struct UnknownErrors {
    /// Variance of each unknown; `None` where not estimable.
    pub variances: Vec<Option<f64>>,
    /// Why some or all are not estimable (`None` when all are).
    pub note: Option<String>,
    /// `(c, Σ)`: the covariance of the unknowns is `c_u c_v Σ[u][v]`, for propagation; `None`
    /// when an error is not estimable or the replicates were not kept.
    pub covariance: Option<(Vec<f64>, UnscaledCovariance)>,
}

impl UnknownErrors {
    /// No estimate, for `reason`.
    pub fn none(unknowns: usize, reason: impl Into<String>) -> Self {
        Self { variances: vec![None; unknowns], note: Some(reason.into()), covariance: None }
    }
}

/// The model estimate `s² diag Σ₀` with `ν = independent_equations − rank` (module docs);
/// not estimable when `ν <` [`MIN_DEGREES_OF_FREEDOM`]. Returns the errors and `ν`.
pub fn model_errors(sol: &LstsqSolution, independent_equations: usize) -> (UnknownErrors, usize) {
    let n = sol.determined.len();
    let nu = independent_equations.saturating_sub(sol.rank);
    if nu < MIN_DEGREES_OF_FREEDOM {
        let reason = format!(
            "not estimable: {nu} degree(s) of freedom ({independent_equations} independent equations, rank {}); \
             the model estimate needs at least {MIN_DEGREES_OF_FREEDOM}",
            sol.rank
        );
        return (UnknownErrors::none(n, reason), nu);
    }
    let s2 = sol.weighted_residual_norm[0].powi(2) / nu as f64;
    let diagonal = sol.unscaled_covariance.diagonal();
    let variances = (0..n).map(|u| sol.determined[u].then(|| s2 * diagonal[u].max(0.0))).collect();
    let scale = vec![s2.sqrt(); n];
    (UnknownErrors { variances, note: None, covariance: Some((scale, sol.unscaled_covariance.clone())) }, nu)
}

/// The delete-one-junction jackknife (module docs) of the solve `sol` of `min ‖W (A x − b)‖`:
/// `groups[g]` are the rows of junction `g` (contiguous), `component[u]` the gauge component of
/// unknown `u`, `labels[g]` the junction's name for the notes.
pub fn jackknife_errors(
    a: &SparseRows,
    weights: Option<&[f64]>,
    sol: &LstsqSolution,
    groups: &[std::ops::Range<usize>],
    component: &[usize],
    labels: &[String],
) -> UnknownErrors {
    let n = a.ncols;
    if sol.rank < sol.free_unknowns {
        return UnknownErrors::none(n, "not estimable by the jackknife: the system is rank-deficient");
    }
    let w = |i: usize| weights.map_or(1.0, |w| w[i]);
    // Every replicate needs `Σ₀ Ãᵀ_g`: from a dense `Σ₀` these are column reads, from the factored
    // form one solve per row; `n` solves once are far fewer than the ~3 per junction.
    let dense = sol.unscaled_covariance.densified(MAX_DENSE_COVARIANCE_ENTRIES);
    let covariance = dense.as_ref().unwrap_or(&sol.unscaled_covariance);
    let n_comp = component.iter().copied().max().map_or(0, |c| c + 1);
    let group_component: Vec<usize> =
        groups.iter().map(|g| a.row(g.start).next().map_or(0, |(u, _)| component[u])).collect();
    let mut per_component = vec![0usize; n_comp];
    group_component.iter().for_each(|&c| per_component[c] += 1);
    let keep = n.saturating_mul(groups.len()) <= MAX_REPLICATE_ENTRIES;
    let mut replicates = if keep { faer::Mat::<f64>::zeros(n, groups.len()) } else { faer::Mat::zeros(0, 0) };
    let (mut sum, mut sum_sq) = (vec![0.0; n], vec![0.0; n]);
    // The first junction whose removal leaves each unknown undetermined.
    let mut lost: Vec<Option<usize>> = vec![None; n];
    for (g, rows) in groups.iter().enumerate() {
        let weighted: Vec<Vec<(usize, f64)>> =
            rows.clone().map(|i| a.row(i).map(|(u, v)| (u, w(i) * v)).collect()).collect();
        let residual: Vec<f64> = rows.clone().map(|i| w(i) * sol.residuals[(i, 0)]).collect();
        let k = weighted.len();
        let u_cols: Vec<Vec<f64>> = weighted.iter().map(|row| covariance.apply_sparse(row)).collect();
        let s = nalgebra::DMatrix::from_fn(k, k, |i, j| {
            let h: f64 = weighted[i].iter().map(|&(u, v)| v * u_cols[j][u]).sum();
            if i == j { 1.0 - h } else { -h }
        });
        let s = 0.5 * (&s + s.transpose());
        let eig = s.symmetric_eigen();
        let mut c = vec![0.0; k];
        for (e, &lambda) in eig.eigenvalues.iter().enumerate() {
            let q = eig.eigenvectors.column(e);
            if lambda > LEVERAGE_TOLERANCE {
                let coef = q.iter().zip(&residual).map(|(qi, ri)| qi * ri).sum::<f64>() / lambda;
                c.iter_mut().zip(q.iter()).for_each(|(ci, qi)| *ci += coef * qi);
            } else {
                // The replicate is free along v = Σ₀ Ãᵀ_g q: the unknowns it moves are not fixed.
                let v: Vec<f64> = (0..n).map(|u| (0..k).map(|i| u_cols[i][u] * q[i]).sum()).collect();
                let vmax = v.iter().fold(0.0f64, |m, x| m.max(x.abs()));
                for (u, x) in v.iter().enumerate() {
                    if x.abs() > 1e-6 * vmax && lost[u].is_none() {
                        lost[u] = Some(g);
                    }
                }
            }
        }
        let own = group_component[g];
        for u in (0..n).filter(|&u| component[u] == own) {
            let delta: f64 = (0..k).map(|i| u_cols[i][u] * c[i]).sum();
            sum[u] += delta;
            sum_sq[u] += delta * delta;
            if keep {
                replicates[(u, g)] = delta;
            }
        }
    }
    let mut notes: Vec<String> = Vec::new();
    let mut note = |text: String| {
        if notes.len() < 3 && !notes.contains(&text) {
            notes.push(text);
        }
    };
    let mut variances = vec![None; n];
    for u in 0..n {
        let jc = per_component[component[u]];
        if let Some(g) = lost[u] {
            note(format!("without junction {} some tensions are not fixed", labels[g]));
            continue;
        }
        if jc < MIN_DEGREES_OF_FREEDOM + 1 {
            note(format!(
                "a component has {jc} junction line(s), {} degree(s) of freedom; the jackknife needs at least {MIN_DEGREES_OF_FREEDOM}",
                jc.saturating_sub(1)
            ));
            continue;
        }
        let j = jc as f64;
        let mean = sum[u] / j;
        variances[u] = Some(((j - 1.0) / j * (sum_sq[u] - j * mean * mean)).max(0.0));
    }
    let all = variances.iter().all(Option::is_some);
    let note = (!all).then(|| {
        let missing = variances.iter().filter(|v| v.is_none()).count();
        format!("{missing} of {n} not estimable by the jackknife: {}", notes.join("; "))
    });
    let covariance = (all && keep).then(|| {
        // Columns centred on their component's mean and scaled so that Σ = D Dᵀ.
        for (g, &c) in group_component.iter().enumerate() {
            let j = per_component[c] as f64;
            let f = ((j - 1.0) / j).sqrt();
            for u in 0..n {
                replicates[(u, g)] = if component[u] == c { f * (replicates[(u, g)] - sum[u] / j) } else { 0.0 };
            }
        }
        (vec![1.0; n], UnscaledCovariance::Replicates(replicates))
    });
    UnknownErrors { variances, note, covariance }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::core::SplitMix64;
    use crate::inference::sparse_lstsq::{Gauge, solve_dense};

    /// A standard normal deviate (Box–Muller).
    fn normal(rng: &mut SplitMix64) -> f64 {
        let (u, v) = (rng.uniform().max(1e-300), rng.uniform());
        (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
    }

    /// `groups` groups of `per` rows over `n` unknowns (3 non-zeros a row), one gauge component
    /// with `Σ x = n`, `b = A x* + σ ε`.
    fn system(n: usize, groups: usize, per: usize, sigma: f64, seed: u64) -> (SparseRows, Vec<f64>, Gauge, Vec<f64>) {
        let mut rng = SplitMix64::new(seed);
        let truth: Vec<f64> = (0..n).map(|u| 0.5 + u as f64 / n as f64).collect();
        let total: f64 = truth.iter().sum();
        let truth: Vec<f64> = truth.iter().map(|x| x * n as f64 / total).collect();
        let mut a = SparseRows::new(n);
        let mut b = Vec::new();
        for g in 0..groups {
            for r in 0..per {
                let cols = [(g + r) % n, (g + r + 1) % n, (g + 2 * r + 3) % n];
                let terms: Vec<(usize, f64)> = cols.iter().map(|&c| (c, rng.range(-1.0, 1.0))).collect();
                let exact: f64 = terms.iter().map(|&(c, v)| v * truth[c]).sum::<f64>();
                a.push_row(terms);
                b.push(exact + sigma * normal(&mut rng));
            }
        }
        (a, b, Gauge { component: vec![0; n], totals: vec![n as f64] }, truth)
    }

    /// Each jackknife replicate, computed by the closed-form update, equals an explicit refit
    /// without that group's rows (same gauge); the variance is then the jackknife formula over
    /// those refits.
    #[test]
    fn jackknife_matches_explicit_refits() {
        let (n, groups, per) = (5, 9, 3);
        let (a, b, gauge, _) = system(n, groups, per, 0.1, 11);
        let weights: Vec<f64> = (0..groups * per).map(|i| 0.5 + (i % 4) as f64 * 0.4).collect();
        let sol = solve_dense(&a, &b, Some(&weights), Some(&gauge)).unwrap();
        let ranges: Vec<_> = (0..groups).map(|g| g * per..(g + 1) * per).collect();
        let labels: Vec<String> = (0..groups).map(|g| g.to_string()).collect();
        let jk = jackknife_errors(&a, Some(&weights), &sol, &ranges, &vec![0; n], &labels);
        let mut refits = Vec::new();
        for drop in &ranges {
            let mut a2 = SparseRows::new(n);
            let (mut b2, mut w2) = (Vec::new(), Vec::new());
            for i in (0..groups * per).filter(|i| !drop.contains(i)) {
                a2.push_row(a.row(i));
                b2.push(b[i]);
                w2.push(weights[i]);
            }
            let s = solve_dense(&a2, &b2, Some(&w2), Some(&gauge)).unwrap();
            refits.push((0..n).map(|u| s.x[(u, 0)]).collect::<Vec<f64>>());
        }
        let j = groups as f64;
        for u in 0..n {
            let mean = refits.iter().map(|r| r[u]).sum::<f64>() / j;
            let var = (j - 1.0) / j * refits.iter().map(|r| (r[u] - mean).powi(2)).sum::<f64>();
            let got = jk.variances[u].unwrap();
            assert!((got - var).abs() < 1e-9 * var.max(1e-12), "unknown {u}: {got} vs {var}");
        }
        assert!(jk.note.is_none());
        // The kept replicates give the same variances as a covariance.
        let (scale, cov) = jk.covariance.expect("replicates kept");
        let diag = cov.diagonal();
        for u in 0..n {
            assert!((scale[u] * scale[u] * diag[u] - jk.variances[u].unwrap()).abs() < 1e-12);
        }
    }

    /// With known noise σ on every row, both estimates match the analytic standard error
    /// `σ √(Σ₀)_uu` (`Σ₀ = Z (ZᵀAᵀAZ)⁻¹ Zᵀ` from the KKT inverse, computed here by nalgebra).
    #[test]
    fn both_estimates_match_the_analytic_error_under_known_noise() {
        let (n, groups, per, sigma) = (4, 150, 2, 0.05);
        let (a, b, gauge, _) = system(n, groups, per, sigma, 5);
        let sol = solve_dense(&a, &b, None, Some(&gauge)).unwrap();
        let dense = a.to_dense();
        let mut kkt = nalgebra::DMatrix::<f64>::zeros(n + 1, n + 1);
        for i in 0..n {
            for j in 0..n {
                kkt[(i, j)] = (0..dense.nrows()).map(|r| dense[(r, i)] * dense[(r, j)]).sum();
            }
            kkt[(i, n)] = 1.0;
            kkt[(n, i)] = 1.0;
        }
        let inv = kkt.try_inverse().unwrap();
        let (model, nu) = model_errors(&sol, groups * per);
        assert_eq!(nu, groups * per - (n - 1));
        let ranges: Vec<_> = (0..groups).map(|g| g * per..(g + 1) * per).collect();
        let labels: Vec<String> = (0..groups).map(|g| g.to_string()).collect();
        let jk = jackknife_errors(&a, None, &sol, &ranges, &vec![0; n], &labels);
        for u in 0..n {
            let analytic = sigma * inv[(u, u)].sqrt();
            let m = model.variances[u].unwrap().sqrt();
            let j = jk.variances[u].unwrap().sqrt();
            // s/σ has a relative spread of 1/√(2ν) ≈ 4 %; the jackknife's is larger.
            assert!((m / analytic - 1.0).abs() < 0.12, "model {u}: {m} vs {analytic}");
            assert!((j / analytic - 1.0).abs() < 0.25, "jackknife {u}: {j} vs {analytic}");
        }
    }

    /// On a system large enough for the sparse solver, whose covariance is the factored form,
    /// the jackknife (a factored solve per row) equals the one from the dense solver's matrix.
    #[test]
    fn factored_and_dense_covariances_give_the_same_jackknife() {
        let n = crate::inference::sparse_lstsq::SPARSE_MIN_UNKNOWNS;
        let (groups, per) = (n, 3);
        let (a, b, gauge, _) = system(n, groups, per, 0.05, 9);
        let sparse = crate::inference::sparse_lstsq::solve_sparse(&a, &b, None, Some(&gauge)).unwrap().expect("sparse path");
        assert!(sparse.unscaled_covariance.as_dense().is_none());
        let dense = solve_dense(&a, &b, None, Some(&gauge)).unwrap();
        let ranges: Vec<_> = (0..groups).map(|g| g * per..(g + 1) * per).collect();
        let labels: Vec<String> = (0..groups).map(|g| g.to_string()).collect();
        let js = jackknife_errors(&a, None, &sparse, &ranges, &vec![0; n], &labels);
        let jd = jackknife_errors(&a, None, &dense, &ranges, &vec![0; n], &labels);
        for u in 0..n {
            let (s, d) = (js.variances[u].unwrap(), jd.variances[u].unwrap());
            assert!((s - d).abs() < 1e-6 * d, "unknown {u}: {s} vs {d}");
        }
        // Σ₀ v from the factorisation, from its densified form and from the dense solver agree.
        let v = [(3, 0.5), (17, -1.0), (250, 2.0)];
        let from_factor = sparse.unscaled_covariance.apply_sparse(&v);
        let from_densified = sparse.unscaled_covariance.densified(usize::MAX).unwrap().apply_sparse(&v);
        let from_dense = dense.unscaled_covariance.apply_sparse(&v);
        let scale = from_dense.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        for u in 0..n {
            assert!((from_factor[u] - from_dense[u]).abs() < 1e-8 * scale, "Σ₀v[{u}]");
            assert!((from_densified[u] - from_dense[u]).abs() < 1e-8 * scale, "dense Σ₀v[{u}]");
        }
        assert!(sparse.unscaled_covariance.densified(n * n - 1).is_none());
    }

    /// Too little redundancy: the model needs ν ≥ 3; the jackknife names the group without which
    /// an unknown is no longer fixed.
    #[test]
    fn not_estimable_cases() {
        let (n, groups, per) = (4, 2, 2);
        let (a, b, gauge, _) = system(n, groups, per, 0.1, 3);
        let sol = solve_dense(&a, &b, None, Some(&gauge)).unwrap();
        let (model, nu) = model_errors(&sol, groups * per);
        assert_eq!(nu, 1);
        assert!(model.variances.iter().all(Option::is_none) && model.covariance.is_none());
        assert!(model.note.unwrap().contains("1 degree(s) of freedom"));
        let ranges: Vec<_> = (0..groups).map(|g| g * per..(g + 1) * per).collect();
        let labels = vec!["first".to_string(), "second".to_string()];
        let jk = jackknife_errors(&a, None, &sol, &ranges, &vec![0; n], &labels);
        // 4 rows for 3 free unknowns: dropping a group of 2 leaves 2 rows, rank 2 < 3.
        assert!(jk.variances.iter().all(Option::is_none) && jk.covariance.is_none());
        assert!(jk.note.unwrap().contains("without junction first"));
    }
}
