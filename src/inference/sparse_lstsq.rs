//! Weighted least squares with an exact gauge for the large, sparse force-inference systems
//! (thousands of interfaces, ≈3 rows per junction with 2–3 non-zeros each), and the dispatcher
//! [`solve_gauged`] that picks the dense solver of [`super::lstsq`] for small systems.
//!
//! Problem: minimise `‖W (A x − b)‖²` subject to `Σ_{u∈c} x_u = d_c` for every connected
//! component `c` of the unknowns (SN eq. 18/36: the mean tension per component; rows only couple
//! unknowns of one component, so `H = AᵀW²A` is block diagonal over them).
//!
//! Method (KKT system `[H Cᵀ; C 0] [x; λ] = [AᵀW²b; d]`, never forming `Z` or a dense matrix):
//! 1. `H` assembled sparsely from the row non-zeros, factored `P H Pᵀ = L Lᵀ`
//!    ([`SparseCholesky`], AMD order);
//! 2. `y = H⁻¹ 1`, `s_c = Σ_{u∈c} y_u`; then `x = H⁻¹ g − λ_c y` on component `c` with
//!    `λ_c = (Σ_{u∈c} (H⁻¹g)_u − d_c) / s_c` solves the KKT system exactly (the gauge holds to
//!    rounding, never softly);
//! 3. two steps of iterative refinement on the KKT residual, with `H x` applied as `AᵀW²(A x)`
//!    from the rows (against the rounding of the normal equations);
//! 4. diagnostics: the rank is `n − #components` (full: `H` was positive definite); the condition
//!    number `√(λ_max/λ_min)` of the gauge-fixed problem `ZᵀHZ` is estimated by Lanczos (full
//!    reorthogonalisation, [`LANCZOS_STEPS`] steps) on `PHP` for `λ_max` and on the top-left
//!    block `Σ₀` of the KKT inverse for `1/λ_min`; the standard errors need `diag Σ₀ =
//!    diag H⁻¹ − y_u²/s_c` — `diag H⁻¹` by selected inversion of `L` (no column of `H⁻¹` is ever
//!    formed), see [`super::covariance`].
//!
//! The sparse path declines (returns `None`, and the dense path is used) when `H` is not
//! numerically positive definite (a rank-deficient system, or exactly consistent equations such
//! as analytic angles, where `H` is singular along the solution), when the condition estimate
//! exceeds [`SPARSE_MAX_CONDITION`], or when the subtraction in `diag Σ₀` would lose more than
//! six digits. Above [`DENSE_FALLBACK_MAX_UNKNOWNS`] unknowns the dense fallback is refused with
//! an error naming the size, rather than exhausting the memory.

use std::sync::Arc;

use faer::Mat;

use super::InferenceError;
use super::covariance::{FactoredCovariance, UnscaledCovariance};
use super::lstsq::{LstsqSolution, solve_constrained_lstsq};
use super::sparse_cholesky::SparseCholesky;

/// Below this many unknowns the dense solver is used (it is faster there and gives every
/// singular value).
pub const SPARSE_MIN_UNKNOWNS: usize = 400;

/// Above this many unknowns the dense fallback is refused: its SVD needs several `n × n`
/// matrices (≈ 1.6 GB at 6 000 unknowns) and hours.
pub const DENSE_FALLBACK_MAX_UNKNOWNS: usize = 6000;

/// Largest estimated condition number of `W A Z` accepted on the sparse path; the normal
/// equations square it, and two refinement steps recover about `cond · ε` accuracy up to here.
pub const SPARSE_MAX_CONDITION: f64 = 1e6;

/// Lanczos steps of the condition estimate (extreme eigenvalues converge first).
pub const LANCZOS_STEPS: usize = 40;

/// Largest accepted `diag H⁻¹ / diag Σ₀`: the digits lost in the subtraction of the gauge term.
const MAX_COVARIANCE_CANCELLATION: f64 = 1e6;

/// A sparse matrix by rows (CSR): row `i` holds `(cols[p], vals[p])` for
/// `p ∈ row_ptr[i]..row_ptr[i+1]`, columns increasing and distinct.
#[derive(Debug, Clone, Default)]
pub struct SparseRows {
    /// Number of columns (unknowns).
    pub ncols: usize,
    /// Start of each row in `cols`/`vals`, plus the end (`nrows + 1` entries).
    pub row_ptr: Vec<usize>,
    /// Column of each non-zero.
    pub cols: Vec<usize>,
    /// Value of each non-zero.
    pub vals: Vec<f64>,
}

impl SparseRows {
    /// An empty matrix with `ncols` columns.
    pub fn new(ncols: usize) -> Self {
        Self { ncols, row_ptr: vec![0], cols: Vec::new(), vals: Vec::new() }
    }

    /// Appends a row; repeated columns are summed.
    pub fn push_row(&mut self, terms: impl IntoIterator<Item = (usize, f64)>) {
        let mut t: Vec<(usize, f64)> = terms.into_iter().collect();
        t.sort_by_key(|e| e.0);
        let start = self.cols.len();
        for (c, v) in t {
            if self.cols.len() > start && *self.cols.last().expect("non-empty") == c {
                *self.vals.last_mut().expect("non-empty") += v;
            } else {
                self.cols.push(c);
                self.vals.push(v);
            }
        }
        self.row_ptr.push(self.cols.len());
    }

    /// Number of rows (equations).
    pub fn nrows(&self) -> usize {
        self.row_ptr.len() - 1
    }

    /// `(column, value)` of row `i`.
    pub fn row(&self, i: usize) -> impl Iterator<Item = (usize, f64)> + '_ {
        let r = self.row_ptr[i]..self.row_ptr[i + 1];
        self.cols[r.clone()].iter().copied().zip(self.vals[r].iter().copied())
    }

    /// `A x`.
    pub fn mul(&self, x: &[f64]) -> Vec<f64> {
        (0..self.nrows()).map(|i| self.row(i).map(|(c, v)| v * x[c]).sum()).collect()
    }

    /// `Aᵀ y`.
    pub fn mul_transpose(&self, y: &[f64]) -> Vec<f64> {
        let mut out = vec![0.0; self.ncols];
        for (i, &yi) in y.iter().enumerate() {
            for (c, v) in self.row(i) {
                out[c] += v * yi;
            }
        }
        out
    }

    /// The dense `m × n` matrix.
    pub fn to_dense(&self) -> Mat<f64> {
        let mut a = Mat::<f64>::zeros(self.nrows(), self.ncols);
        for i in 0..self.nrows() {
            for (c, v) in self.row(i) {
                a[(i, c)] += v;
            }
        }
        a
    }
}

/// The gauge `Σ_{u : component[u] = c} x_u = totals[c]` for every component `c`.
#[derive(Debug, Clone, PartialEq)]
pub struct Gauge {
    /// Component of each unknown, `0..totals.len()`.
    pub component: Vec<usize>,
    /// `d_c`, the required sum over component `c`.
    pub totals: Vec<f64>,
}

impl Gauge {
    /// The constraint as a dense `C` (`#components × n`) and `d` (`#components × 1`).
    fn dense(&self) -> (Mat<f64>, Mat<f64>) {
        let n = self.component.len();
        let c = Mat::from_fn(self.totals.len(), n, |q, u| if self.component[u] == q { 1.0 } else { 0.0 });
        let d = Mat::from_fn(self.totals.len(), 1, |q, _| self.totals[q]);
        (c, d)
    }
}

/// Solves `min ‖W (A x − b)‖` subject to `gauge` exactly, for one right-hand side: the dense
/// solver below [`SPARSE_MIN_UNKNOWNS`] unknowns, else the sparse one (module docs), falling back
/// to the dense solver when the sparse one declines.
pub fn solve_gauged(
    a: &SparseRows,
    b: &[f64],
    weights: Option<&[f64]>,
    gauge: Option<&Gauge>,
) -> Result<LstsqSolution, InferenceError> {
    let n = a.ncols;
    validate(a, b, weights, gauge)?;
    if n >= SPARSE_MIN_UNKNOWNS {
        if let Some(sol) = solve_sparse(a, b, weights, gauge)? {
            return Ok(sol);
        }
        if n > DENSE_FALLBACK_MAX_UNKNOWNS {
            return Err(InferenceError::SolverFailed {
                what: format!(
                    "the {n}-unknown system is rank-deficient, singular or too ill-conditioned for the sparse \
                     solver (condition estimate above {SPARSE_MAX_CONDITION:e}), and the dense fallback is limited \
                     to {DENSE_FALLBACK_MAX_UNKNOWNS} unknowns"
                ),
            });
        }
    }
    solve_dense(a, b, weights, gauge)
}

/// The dense solver on the same problem (also the reference of the tests).
pub fn solve_dense(
    a: &SparseRows,
    b: &[f64],
    weights: Option<&[f64]>,
    gauge: Option<&Gauge>,
) -> Result<LstsqSolution, InferenceError> {
    let dense = a.to_dense();
    let rhs = Mat::from_fn(b.len(), 1, |i, _| b[i]);
    let constraint = gauge.map(Gauge::dense);
    solve_constrained_lstsq(
        dense.as_ref(),
        rhs.as_ref(),
        weights,
        constraint.as_ref().map(|(c, d)| (c.as_ref(), d.as_ref())),
    )
}

fn validate(a: &SparseRows, b: &[f64], weights: Option<&[f64]>, gauge: Option<&Gauge>) -> Result<(), InferenceError> {
    let m = a.nrows();
    let mismatch = |what: &str, expected: usize, found: usize| InferenceError::DimensionMismatch {
        what: what.to_string(),
        expected,
        found,
    };
    if b.len() != m {
        return Err(mismatch("rows of the right-hand side", m, b.len()));
    }
    if let Some(p) = a.vals.iter().position(|v| !v.is_finite()) {
        return Err(InferenceError::NonFinite { what: format!("least-squares matrix non-zero {p}") });
    }
    if let Some(i) = b.iter().position(|v| !v.is_finite()) {
        return Err(InferenceError::NonFinite { what: format!("least-squares right-hand side entry {i}") });
    }
    if let Some(&c) = a.cols.iter().find(|&&c| c >= a.ncols) {
        return Err(mismatch("column index bound of the least-squares matrix", a.ncols, c + 1));
    }
    if let Some(w) = weights {
        if w.len() != m {
            return Err(mismatch("least-squares weights", m, w.len()));
        }
        if let Some(i) = w.iter().position(|x| !x.is_finite() || *x < 0.0) {
            return Err(InferenceError::NonFinite {
                what: format!("least-squares weight {i} = {} (weights must be finite and ≥ 0)", w[i]),
            });
        }
    }
    if let Some(g) = gauge {
        if g.component.len() != a.ncols {
            return Err(mismatch("gauge component list", a.ncols, g.component.len()));
        }
        if let Some(&c) = g.component.iter().find(|&&c| c >= g.totals.len()) {
            return Err(mismatch("gauge component index bound", g.totals.len(), c + 1));
        }
        if let Some(i) = g.totals.iter().position(|v| !v.is_finite()) {
            return Err(InferenceError::NonFinite { what: format!("gauge total {i}") });
        }
    }
    Ok(())
}

/// The sparse path (module docs); `Ok(None)` when it declines.
pub fn solve_sparse(
    a: &SparseRows,
    b: &[f64],
    weights: Option<&[f64]>,
    gauge: Option<&Gauge>,
) -> Result<Option<LstsqSolution>, InferenceError> {
    let (m, n) = (a.nrows(), a.ncols);
    let w = |i: usize| weights.map_or(1.0, |w| w[i]);
    let n_comp = gauge.map_or(0, |g| g.totals.len());
    if n == 0 || m + n_comp < n {
        return Ok(None);
    }
    // H = AᵀW²A, upper triangle.
    let mut upper = Vec::new();
    for i in 0..m {
        let wi2 = w(i) * w(i);
        for (p, vp) in a.row(i) {
            for (q, vq) in a.row(i) {
                if p <= q {
                    upper.push((p, q, wi2 * vp * vq));
                }
            }
        }
    }
    let Some(cholesky) = SparseCholesky::factor(n, upper)? else { return Ok(None) };
    let h_mul = |x: &[f64]| -> Vec<f64> {
        let ax = a.mul(x);
        let wax: Vec<f64> = ax.iter().enumerate().map(|(i, v)| w(i) * w(i) * v).collect();
        a.mul_transpose(&wax)
    };
    let g = a.mul_transpose(&b.iter().enumerate().map(|(i, v)| w(i) * w(i) * v).collect::<Vec<f64>>());
    let component = gauge.map(|g| g.component.clone());
    let y = cholesky.solve(&vec![1.0; n]);
    let s: Vec<f64> = match &component {
        Some(comp) => {
            let mut s = vec![0.0; n_comp];
            for (u, &c) in comp.iter().enumerate() {
                s[c] += y[u];
            }
            s
        }
        None => Vec::new(),
    };
    if s.iter().any(|&sc| !(sc > 0.0 && sc.is_finite())) {
        return Ok(None);
    }
    // KKT solve: returns (x, λ) for right-hand sides (r1, r2).
    let kkt = |r1: &[f64], r2: &[f64]| -> (Vec<f64>, Vec<f64>) {
        let mut t = cholesky.solve(r1);
        let Some(comp) = &component else { return (t, Vec::new()) };
        let mut sums = vec![0.0; n_comp];
        for (u, &c) in comp.iter().enumerate() {
            sums[c] += t[u];
        }
        let lambda: Vec<f64> = (0..n_comp).map(|c| (sums[c] - r2[c]) / s[c]).collect();
        for (u, &c) in comp.iter().enumerate() {
            t[u] -= lambda[c] * y[u];
        }
        (t, lambda)
    };
    let d: Vec<f64> = gauge.map_or(Vec::new(), |g| g.totals.clone());
    let (mut x, mut lambda) = kkt(&g, &d);
    for _ in 0..2 {
        let hx = h_mul(&x);
        let mut r1: Vec<f64> = (0..n).map(|u| g[u] - hx[u]).collect();
        let mut r2 = d.clone();
        if let Some(comp) = &component {
            for (u, &c) in comp.iter().enumerate() {
                r1[u] -= lambda[c];
                r2[c] -= x[u];
            }
        }
        let (dx, dl) = kkt(&r1, &r2);
        x.iter_mut().zip(&dx).for_each(|(a, b)| *a += b);
        lambda.iter_mut().zip(&dl).for_each(|(a, b)| *a += b);
    }

    // diag Σ₀ and the digits its subtraction loses.
    let inverse_diagonal = cholesky.inverse_diagonal();
    let mut diagonal = inverse_diagonal.clone();
    if let Some(comp) = &component {
        for (u, &c) in comp.iter().enumerate() {
            diagonal[u] -= y[u] * y[u] / s[c];
        }
    }
    let cancels = diagonal
        .iter()
        .zip(&inverse_diagonal)
        .any(|(&dg, &inv)| !(dg > 0.0) || inv > MAX_COVARIANCE_CANCELLATION * dg);
    if cancels {
        return Ok(None);
    }

    // Condition estimate of the gauge-fixed problem.
    let project = |v: &mut [f64]| {
        if let Some(comp) = &component {
            let mut mean = vec![0.0; n_comp];
            let mut count = vec![0usize; n_comp];
            for (u, &c) in comp.iter().enumerate() {
                mean[c] += v[u];
                count[c] += 1;
            }
            for (u, &c) in comp.iter().enumerate() {
                v[u] -= mean[c] / count[c] as f64;
            }
        }
    };
    let start: Vec<f64> = (0..n).map(|u| 1.0 + ((u * 7919) % 101) as f64 / 101.0).collect();
    let lambda_max = lanczos_largest(n, &start, &project, &|v: &[f64]| {
        let mut hv = h_mul(v);
        project(&mut hv);
        hv
    })?;
    let inverse_lambda_min = lanczos_largest(n, &start, &project, &|v: &[f64]| kkt(v, &vec![0.0; n_comp]).0)?;
    let condition = (lambda_max * inverse_lambda_min).sqrt();
    if !(condition.is_finite() && condition <= SPARSE_MAX_CONDITION) {
        return Ok(None);
    }

    let ax = a.mul(&x);
    let residuals = Mat::from_fn(m, 1, |i, _| ax[i] - b[i]);
    let weighted_residual_norm = vec![(0..m).map(|i| (w(i) * residuals[(i, 0)]).powi(2)).sum::<f64>().sqrt()];
    let f = n - n_comp;
    let covariance = FactoredCovariance { cholesky, component, y, s, diagonal };
    Ok(Some(LstsqSolution {
        x: Mat::from_fn(n, 1, |u, _| x[u]),
        residuals,
        weighted_residual_norm,
        rank: f,
        free_unknowns: f,
        condition_number: Some(condition),
        singular_values: vec![lambda_max.sqrt(), (1.0 / inverse_lambda_min).sqrt()],
        determined: vec![true; n],
        unscaled_covariance: UnscaledCovariance::Factored(Arc::new(covariance)),
        degrees_of_freedom: m.saturating_sub(f),
    }))
}

/// Largest eigenvalue of the symmetric positive semi-definite operator `apply` restricted to
/// the range of the projector `project`, by Lanczos with full reorthogonalisation from `start`.
pub(crate) fn lanczos_largest(
    n: usize,
    start: &[f64],
    project: &dyn Fn(&mut [f64]),
    apply: &dyn Fn(&[f64]) -> Vec<f64>,
) -> Result<f64, InferenceError> {
    let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| x * y).sum::<f64>();
    let mut v = start.to_vec();
    project(&mut v);
    let norm = dot(&v, &v).sqrt();
    if !(norm > 0.0) {
        return Ok(0.0);
    }
    v.iter_mut().for_each(|x| *x /= norm);
    let mut basis: Vec<Vec<f64>> = vec![v];
    let (mut alpha, mut beta) = (Vec::new(), Vec::new());
    for step in 0..LANCZOS_STEPS.min(n) {
        let mut wv = apply(&basis[step]);
        project(&mut wv);
        alpha.push(dot(&wv, &basis[step]));
        for q in &basis {
            let c = dot(&wv, q);
            wv.iter_mut().zip(q).for_each(|(x, y)| *x -= c * y);
        }
        let b = dot(&wv, &wv).sqrt();
        let scale = alpha.iter().fold(0.0f64, |acc, a| acc.max(a.abs()));
        if !(b > 1e-12 * scale) {
            break;
        }
        beta.push(b);
        wv.iter_mut().for_each(|x| *x /= b);
        basis.push(wv);
    }
    let k = alpha.len();
    let t = Mat::from_fn(k, k, |i, j| {
        if i == j {
            alpha[i]
        } else if i + 1 == j || j + 1 == i {
            beta[i.min(j)]
        } else {
            0.0
        }
    });
    use faer::dyn_stack::{MemBuffer, MemStack};
    use faer::linalg::evd;
    let mut ev = faer::diag::Diag::<f64>::zeros(k);
    let mut mem = MemBuffer::new(evd::self_adjoint_evd_scratch::<f64>(
        k,
        evd::ComputeEigenvectors::No,
        faer::Par::Seq,
        Default::default(),
    ));
    evd::self_adjoint_evd(t.as_ref(), ev.as_mut(), None, faer::Par::Seq, MemStack::new(&mut mem), Default::default())
        .map_err(|_| InferenceError::SolverFailed {
            what: "the eigenvalues of the Lanczos tridiagonal matrix did not converge".into(),
        })?;
    Ok((0..k).map(|i| ev[i]).fold(0.0, f64::max))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lcg(seed: &mut u64) -> f64 {
        *seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        ((*seed >> 11) as f64 / (1u64 << 53) as f64) - 0.5
    }

    /// Junction-like rows (three unknowns each, two components) with noise: the sparse and the
    /// dense solvers agree on values, standard errors, rank and residual to 1e-9, and the
    /// condition estimate to 1 %.
    #[test]
    fn sparse_and_dense_paths_agree() {
        let n = 600;
        let mut seed = 11;
        let mut a = SparseRows::new(n);
        let mut b = Vec::new();
        let half = n / 2;
        for comp in 0..2 {
            let base = comp * half;
            for r in 0..3 * half {
                let i = base + r % half;
                let j = base + (r * 7 + 3) % half;
                let k = base + (r * 13 + 5) % half;
                a.push_row([(i, 1.0), (j, -0.5 + 0.2 * lcg(&mut seed)), (k, -0.5 + 0.2 * lcg(&mut seed))]);
                b.push(0.01 * lcg(&mut seed));
            }
        }
        let weights: Vec<f64> = (0..a.nrows()).map(|i| 0.5 + (i % 5) as f64 * 0.25).collect();
        let gauge = Gauge { component: (0..n).map(|u| u / half).collect(), totals: vec![half as f64, half as f64] };
        let sparse = solve_sparse(&a, &b, Some(&weights), Some(&gauge)).unwrap().expect("well conditioned");
        let dense = solve_dense(&a, &b, Some(&weights), Some(&gauge)).unwrap();
        let (ds, dd) = (sparse.unscaled_covariance.diagonal(), dense.unscaled_covariance.diagonal());
        for u in 0..n {
            assert!((sparse.x[(u, 0)] - dense.x[(u, 0)]).abs() < 1e-9, "x[{u}]");
            assert!((ds[u] - dd[u]).abs() < 1e-9 * dd[u].max(1.0), "cov[{u}] {} vs {}", ds[u], dd[u]);
        }
        let se_s: Vec<f64> = ds.iter().map(|d| (sparse.variance_factor(0).unwrap() * d).sqrt()).collect();
        let se_d: Vec<f64> = dd.iter().map(|d| (dense.variance_factor(0).unwrap() * d).sqrt()).collect();
        for u in 0..n {
            assert!((se_s[u] - se_d[u]).abs() < 1e-9, "se[{u}]");
        }
        assert_eq!(sparse.rank, dense.rank);
        assert_eq!(sparse.degrees_of_freedom, dense.degrees_of_freedom);
        assert!((sparse.weighted_residual_norm[0] - dense.weighted_residual_norm[0]).abs() < 1e-9);
        let (cs, cd) = (sparse.condition_number.unwrap(), dense.condition_number.unwrap());
        assert!((cs - cd).abs() < 0.01 * cd, "condition {cs} vs {cd}");
        // Quadratic forms of the factored covariance match the dense matrix.
        let v = Mat::from_fn(n, 2, |u, j| ((u + 3 * j) as f64 * 0.1).cos());
        let dense_cov = dense.unscaled_covariance.as_dense().expect("dense");
        let (qs, qd) = (
            sparse.unscaled_covariance.quadratic_forms(v.as_ref()),
            UnscaledCovariance::Dense(dense_cov.clone()).quadratic_forms(v.as_ref()),
        );
        for j in 0..2 {
            assert!((qs[j] - qd[j]).abs() < 1e-9 * qd[j].abs().max(1.0), "{} vs {}", qs[j], qd[j]);
        }
        // The gauge holds exactly.
        let sum: f64 = (0..half).map(|u| sparse.x[(u, 0)]).sum();
        assert!((sum - half as f64).abs() < 1e-10);
    }

    /// An unknown no equation touches makes `H` singular: the sparse path declines and the
    /// dispatcher's dense fallback reports it undetermined.
    #[test]
    fn singular_systems_fall_back_to_the_dense_solver() {
        let n = SPARSE_MIN_UNKNOWNS + 1;
        let mut a = SparseRows::new(n);
        for u in 0..n - 1 {
            a.push_row([(u, 1.0)]);
            a.push_row([(u, 2.0)]);
        }
        let b: Vec<f64> = (0..a.nrows()).map(|i| (i % 2 + 1) as f64).collect();
        assert!(solve_sparse(&a, &b, None, None).unwrap().is_none());
        let sol = solve_gauged(&a, &b, None, None).unwrap();
        assert!(!sol.determined[n - 1]);
        assert!(sol.determined[..n - 1].iter().all(|&d| d));
        assert!((sol.x[(0, 0)] - 1.0).abs() < 1e-12);
    }

    #[test]
    fn rejects_bad_input() {
        let mut a = SparseRows::new(2);
        a.push_row([(0, 1.0), (1, f64::NAN)]);
        assert!(solve_gauged(&a, &[0.0], None, None).is_err());
        let mut a = SparseRows::new(2);
        a.push_row([(0, 1.0)]);
        assert!(solve_gauged(&a, &[0.0, 1.0], None, None).is_err());
        let gauge = Gauge { component: vec![0, 3], totals: vec![1.0] };
        assert!(solve_gauged(&a, &[0.0], None, Some(&gauge)).is_err());
    }
}
