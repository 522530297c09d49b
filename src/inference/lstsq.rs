//! Weighted linear least squares with an exact linear equality constraint (SN §C.3–C.4,
//! eq. 39–42), with the diagnostics every force-inference solve reports: residual, numerical
//! rank, condition number, which unknowns the data actually fix, and the covariance needed for
//! standard errors.
//!
//! Problem: minimise `‖W (A x − b)‖²` subject to `C x = d` exactly, `W = diag(w)`.
//!
//! Method (null-space elimination, dense `faer` factorisations, all sequential so the output
//! does not depend on the thread count):
//! 1. SVD of `C`: a particular solution `x_p = C⁺ d` and an orthonormal basis `Z` of `ker C`,
//!    so every feasible `x = x_p + Z y` (the constraint holds to rounding, never softly).
//! 2. The reduced problem `min ‖M y − W (b − A x_p)‖`, `M = W A Z` (`m × f`, `f = n − rank C`):
//!    * fast path — normal equations `(ZᵀAᵀW²AZ) y = …`, with `AᵀW²A` assembled from the
//!      non-zeros of each row (junction rows have 2–3), Cholesky, one step of refinement
//!      (corrected semi-normal equations), and the eigenvalues of `ZᵀAᵀW²AZ` (no vectors) for the
//!      rank and the condition number `√(λ_max/λ_min)`. Taken only when that condition number is
//!      ≤ 1e4, where the normal equations lose at most ~8 digits before refinement;
//!    * robust path — otherwise (ill-conditioned or rank-deficient): Householder QR compression of
//!      the tall `M` to its `f × f` factor `R`, then an SVD of `R`. Right singular vectors with zero
//!      singular value span the directions the equations leave free; unknown `j` is *determined*
//!      iff row `j` of `Z·N` vanishes.
//!    Both report the condition number *of the gauge-fixed problem*, the quantity that says how
//!    well the data determine the answer.
//!
//! This is the solver of small systems; [`super::sparse_lstsq`] solves the large ones and falls
//! back to this one when it cannot certify its answer.
//!
//! Why dense: after assembly these systems are small (≈ 3 rows per junction, a few hundred
//! unknowns even for 50-cell aggregates). Sparse QR would only pay for far larger systems; a
//! dense SVD is the most robust option for near-degenerate junctions and gives the rank, the
//! condition number and the pseudo-inverse (hence the covariance) from one factorisation, and the
//! normal-equations path makes the common well-conditioned case ~5× cheaper (measured: 0.08 s for
//! all six methods on 240 interfaces × 1410 equations, against 0.24–0.36 s with SVD only, on the
//! loaded 2-core machine).

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::svd::{ComputeSvdVectors, svd, svd_scratch};
use faer::{Mat, MatRef, Par};

use super::InferenceError;
use super::covariance::UnscaledCovariance;

/// Relative threshold on a row of `Z·N` below which an unknown counts as fixed by the data.
const DETERMINED_TOLERANCE: f64 = 1e-8;

/// The result of [`solve_constrained_lstsq`] for `k` right-hand sides sharing one matrix.
#[derive(Debug, Clone)]
pub struct LstsqSolution {
    /// Solution, `n × k`. Undetermined unknowns hold the minimum-norm value (callers must not
    /// report them; see [`Self::determined`]).
    pub x: Mat<f64>,
    /// Unweighted residuals `A x − b`, `m × k`.
    pub residuals: Mat<f64>,
    /// `‖W (A x − b)‖` per right-hand side: the minimised quantity.
    pub weighted_residual_norm: Vec<f64>,
    /// Numerical rank of the reduced matrix `W A Z` (tolerance `σ_max · max(m, f) · ε`).
    pub rank: usize,
    /// Unknowns left free by the constraint: `f = n − rank C`.
    pub free_unknowns: usize,
    /// `σ_max / σ_min` over the retained singular values of `W A Z`; `None` when the rank is 0.
    /// When `rank < free_unknowns` the problem is rank-deficient (reported separately) and this
    /// is the condition number of the determined part.
    pub condition_number: Option<f64>,
    /// Singular values of `W A Z`, non-increasing (the sparse solver gives only the largest and
    /// the smallest, estimated).
    pub singular_values: Vec<f64>,
    /// Whether each unknown is fixed by the equations and the constraint.
    pub determined: Vec<bool>,
    /// `Z (Mᵀ M)⁺ Zᵀ` (`n × n`, dense or factored): the covariance of `x` for unit residual
    /// variance.
    pub unscaled_covariance: UnscaledCovariance,
    /// `m − rank`: the redundancy available to estimate the residual variance.
    pub degrees_of_freedom: usize,
}

impl LstsqSolution {
    /// Residual variance estimate `s² = ‖W r‖² / (m − rank)` for right-hand side `col`, or
    /// `None` when there is no redundancy (`m = rank`).
    pub fn variance_factor(&self, col: usize) -> Option<f64> {
        (self.degrees_of_freedom > 0)
            .then(|| self.weighted_residual_norm[col].powi(2) / self.degrees_of_freedom as f64)
    }

    /// Variances `s² diag Z (MᵀM)⁺ Zᵀ` of the solution for right-hand side `col` (the diagonal
    /// of the classical weighted-least-squares covariance, the weights being taken as inverse
    /// standard deviations up to the common factor `s`), or `None` without redundancy.
    pub fn variances(&self, col: usize) -> Option<Vec<f64>> {
        let s2 = self.variance_factor(col)?;
        Some(self.unscaled_covariance.diagonal().into_iter().map(|d| s2 * d).collect())
    }
}

/// Dense SVD with sequential parallelism: `(U thin, s, V full)`.
fn svd_seq(a: MatRef<'_, f64>) -> Result<(Mat<f64>, Vec<f64>, Mat<f64>), InferenceError> {
    let (m, n) = a.shape();
    let size = m.min(n);
    let mut u = Mat::<f64>::zeros(m, size);
    let mut v = Mat::<f64>::zeros(n, n);
    let mut s = faer::diag::Diag::<f64>::zeros(size);
    if size > 0 {
        let mut mem = MemBuffer::new(svd_scratch::<f64>(
            m,
            n,
            ComputeSvdVectors::Thin,
            ComputeSvdVectors::Full,
            Par::Seq,
            Default::default(),
        ));
        svd(
            a,
            s.as_mut(),
            Some(u.as_mut()),
            Some(v.as_mut()),
            Par::Seq,
            MemStack::new(&mut mem),
            Default::default(),
        )
        .map_err(|_| InferenceError::SolverFailed {
            what: format!("the SVD of a {m}×{n} matrix did not converge"),
        })?;
    } else {
        v = Mat::identity(n, n);
    }
    let s = (0..size).map(|i| s[i]).collect();
    Ok((u, s, v))
}

/// Householder QR of a tall `m × f` matrix (`m > f`), sequential: returns `R` (`f × f`, upper
/// triangular) and the first `f` rows of `Qᵀ rhs`.
fn qr_compress(mut a: Mat<f64>, mut rhs: Mat<f64>) -> (Mat<f64>, Mat<f64>) {
    use faer::linalg::householder as hh;
    use faer::linalg::qr::no_pivoting::factor as qr;
    let (m, f) = a.shape();
    let k = rhs.ncols();
    let block = qr::recommended_block_size::<f64>(m, f);
    let mut coeff = Mat::<f64>::zeros(block, f);
    let mut mem = MemBuffer::new(qr::qr_in_place_scratch::<f64>(m, f, block, Par::Seq, Default::default()));
    qr::qr_in_place(a.as_mut(), coeff.as_mut(), Par::Seq, MemStack::new(&mut mem), Default::default());
    let r = Mat::from_fn(f, f, |i, j| if i <= j { a[(i, j)] } else { 0.0 });
    // The Householder basis: strictly lower part of the factored matrix with a unit diagonal.
    let basis = Mat::from_fn(m, f, |i, j| if i > j { a[(i, j)] } else if i == j { 1.0 } else { 0.0 });
    let mut mem = MemBuffer::new(hh::apply_block_householder_sequence_transpose_on_the_left_in_place_scratch::<f64>(m, block, k));
    hh::apply_block_householder_sequence_transpose_on_the_left_in_place_with_conj(
        basis.as_ref(),
        coeff.as_ref(),
        faer::Conj::No,
        rhs.as_mut(),
        Par::Seq,
        MemStack::new(&mut mem),
    );
    let top = rhs.as_ref().subrows(0, f).to_owned();
    (r, top)
}

/// `(x, Z (MᵀM)⁺ Zᵀ, determined, rank, condition number, singular values of M)`.
type Reduced = (Mat<f64>, Mat<f64>, Vec<bool>, usize, Option<f64>, Vec<f64>);

/// Largest condition number of `M = W A Z` for which the normal equations are used: their
/// rounding error grows like `cond² ε` (≤ 1e-8 here) and one step of refinement (corrected
/// semi-normal equations, Björck 1996 §6.6) brings it back to about `cond · ε`.
const NORMAL_EQUATIONS_MAX_CONDITION: f64 = 1e4;

/// Fast path for well-conditioned problems, without forming `Z` products: with `Q₁` an
/// orthonormal basis of `range Cᵀ` (`n × r`, `r` = rank of the constraint, 1 per gauge component)
/// and `P = I − Q₁Q₁ᵀ` the projector on `ker C`, the reduced normal equations read
/// `(P H P) δ = P g`, `H = AᵀW²A`, `g = AᵀW²(b − A x_p)`, `x = x_p + δ`, `δ ∈ ker C`. The matrix
/// `G = P H P + τ Q₁Q₁ᵀ` (τ = mean eigenvalue of `PHP` on `ker C`) is positive definite when the
/// reduced problem has full rank; it acts as `ZᵀHZ` on `ker C` and as `τ` on `range Cᵀ`, so
/// `δ = G⁻¹ P g`, `Z (ZᵀHZ)⁻¹ Zᵀ = G⁻¹ − Q₁Q₁ᵀ/τ`, and the eigenvalues of `ZᵀHZ` are those of `G`
/// less `r` copies of `τ`. `H` is assembled from the non-zeros of each row (junction rows have
/// 2–3); `P H P` costs `O(n² r)`. One refinement step follows (corrected semi-normal equations).
/// Returns `None` when the problem is too ill-conditioned or rank-deficient for this path.
fn normal_equations(
    a: MatRef<'_, f64>,
    b: MatRef<'_, f64>,
    w: &dyn Fn(usize) -> f64,
    x_p: &Mat<f64>,
    q1: MatRef<'_, f64>,
) -> Result<Option<Reduced>, InferenceError> {
    use faer::linalg::cholesky::llt;
    let (m, n) = a.shape();
    let (r, k) = (q1.ncols(), b.ncols());
    let f = n - r;
    if f == 0 || m < f {
        return Ok(None);
    }
    // H = Aᵀ W² A from row non-zeros when sparse, else by a dense product.
    let rows: Vec<Vec<(usize, f64)>> =
        (0..m).map(|i| (0..n).filter(|&j| a[(i, j)] != 0.0).map(|j| (j, w(i) * a[(i, j)])).collect()).collect();
    let sparse_cost: usize = rows.iter().map(|r| r.len() * r.len()).sum();
    let h = if sparse_cost < m * n * n / 8 {
        let mut h = Mat::<f64>::zeros(n, n);
        for r in &rows {
            for &(p, vp) in r {
                for &(q, vq) in r {
                    h[(p, q)] += vp * vq;
                }
            }
        }
        h
    } else {
        let wa = Mat::from_fn(m, n, |i, j| w(i) * a[(i, j)]);
        mul(wa.as_ref().transpose(), wa.as_ref())
    };
    // P H P = H − Q₁(HQ₁)ᵀ − (HQ₁)Q₁ᵀ + Q₁(Q₁ᵀHQ₁)Q₁ᵀ.
    let hq = mul(h.as_ref(), q1);
    let qhq = mul(q1.transpose(), hq.as_ref());
    let q_qhq = mul(q1, qhq.as_ref());
    let g = Mat::from_fn(n, n, |i, j| {
        let mut v = h[(i, j)];
        for c in 0..r {
            v += -q1[(i, c)] * hq[(j, c)] - hq[(i, c)] * q1[(j, c)] + q_qhq[(i, c)] * q1[(j, c)];
        }
        v
    });
    let trace_php: f64 = (0..n).map(|i| g[(i, i)]).sum();
    let tau = trace_php / f as f64;
    if !(tau > 0.0 && tau.is_finite()) {
        return Ok(None);
    }
    let g = Mat::from_fn(n, n, |i, j| {
        let (lo, hi) = if i >= j { (i, j) } else { (j, i) };
        g[(lo, hi)] + tau * (0..r).map(|c| q1[(i, c)] * q1[(j, c)]).sum::<f64>()
    });
    // Eigenvalues (no vectors) for the rank/condition check; drop the r copies of τ.
    let mut ev = faer::diag::Diag::<f64>::zeros(n);
    {
        use faer::linalg::evd;
        let mut mem = MemBuffer::new(evd::self_adjoint_evd_scratch::<f64>(
            n,
            evd::ComputeEigenvectors::No,
            Par::Seq,
            Default::default(),
        ));
        if evd::self_adjoint_evd(g.as_ref(), ev.as_mut(), None, Par::Seq, MemStack::new(&mut mem), Default::default())
            .is_err()
        {
            return Ok(None);
        }
    }
    let mut lam: Vec<f64> = (0..n).map(|i| ev[i]).collect();
    for _ in 0..r {
        if let Some(i) = (0..lam.len()).min_by(|&x, &y| (lam[x] - tau).abs().total_cmp(&(lam[y] - tau).abs())) {
            lam.remove(i);
        }
    }
    lam.sort_by(|x, y| y.total_cmp(x));
    let (lmax, lmin) = (lam[0], lam[f - 1]);
    if !(lmin > 0.0) || lmax / lmin > NORMAL_EQUATIONS_MAX_CONDITION * NORMAL_EQUATIONS_MAX_CONDITION {
        return Ok(None);
    }
    let mut l = g;
    let mut mem = MemBuffer::new(llt::factor::cholesky_in_place_scratch::<f64>(n, Par::Seq, Default::default()));
    if llt::factor::cholesky_in_place(l.as_mut(), Default::default(), Par::Seq, MemStack::new(&mut mem), Default::default())
        .is_err()
    {
        return Ok(None);
    }
    let solve = |rhs: &mut Mat<f64>| {
        llt::solve::solve_in_place_with_conj(l.as_ref(), faer::Conj::No, rhs.as_mut(), Par::Seq, MemStack::new(&mut []));
    };
    // P Aᵀ W² (b − A x): the projected gradient at x.
    let projected_gradient = |x: &Mat<f64>| {
        let ax = mul(a, x.as_ref());
        let res = Mat::from_fn(m, k, |i, j| w(i) * w(i) * (b[(i, j)] - ax[(i, j)]));
        let atr = mul(a.transpose(), res.as_ref());
        let qt = mul(q1.transpose(), atr.as_ref());
        let qqt = mul(q1, qt.as_ref());
        Mat::from_fn(n, k, |i, j| atr[(i, j)] - qqt[(i, j)])
    };
    let mut delta = projected_gradient(x_p);
    solve(&mut delta);
    let mut x = Mat::from_fn(n, k, |i, j| x_p[(i, j)] + delta[(i, j)]);
    // One refinement step against the rounding of the normal equations.
    let mut correction = projected_gradient(&x);
    solve(&mut correction);
    x = Mat::from_fn(n, k, |i, j| x[(i, j)] + correction[(i, j)]);
    let mut ginv = Mat::<f64>::zeros(n, n);
    let mut mem = MemBuffer::new(llt::inverse::inverse_scratch::<f64>(n, Par::Seq));
    llt::inverse::inverse(ginv.as_mut(), l.as_ref(), Par::Seq, MemStack::new(&mut mem));
    // `inverse` fills the lower triangle.
    let cov = Mat::from_fn(n, n, |i, j| {
        let v = if i >= j { ginv[(i, j)] } else { ginv[(j, i)] };
        v - (0..r).map(|c| q1[(i, c)] * q1[(j, c)]).sum::<f64>() / tau
    });
    let s: Vec<f64> = lam.iter().map(|l| l.max(0.0).sqrt()).collect();
    Ok(Some((x, cov, vec![true; n], f, Some((lmax / lmin).sqrt()), s)))
}

/// Robust path (any rank, any conditioning): SVD of `M = W A Z`, after a Householder QR
/// compression when `M` is tall. Unknowns along right singular vectors of zero singular value
/// are reported undetermined.
fn robust_svd(
    a: MatRef<'_, f64>,
    b: MatRef<'_, f64>,
    w: &dyn Fn(usize) -> f64,
    x_p: &Mat<f64>,
    z: &Mat<f64>,
) -> Result<Reduced, InferenceError> {
    let (m, n) = a.shape();
    let (f, k) = (z.ncols(), b.ncols());
    let az = mul(a, z.as_ref());
    let m_red = Mat::from_fn(m, f, |i, j| w(i) * az[(i, j)]);
    let ax_p = mul(a, x_p.as_ref());
    let rhs = Mat::from_fn(m, k, |i, j| w(i) * (b[(i, j)] - ax_p[(i, j)]));
    let (red, rhs) = if m > f && f > 0 { qr_compress(m_red, rhs) } else { (m_red, rhs) };
    let (u, s, v) = svd_seq(red.as_ref())?;
    let rank = numerical_rank(&s, m, f);
    let condition_number = (rank > 0).then(|| s[0] / s[rank - 1]);
    let utr = mul(u.as_ref().subcols(0, rank).transpose(), rhs.as_ref());
    let scaled = Mat::from_fn(rank, k, |i, j| utr[(i, j)] / s[i]);
    let y = mul(v.as_ref().subcols(0, rank), scaled.as_ref());
    let zy = mul(z.as_ref(), y.as_ref());
    let x = Mat::from_fn(n, k, |i, j| x_p[(i, j)] + zy[(i, j)]);
    let zv = mul(z.as_ref(), v.as_ref());
    // Z (MᵀM)⁺ Zᵀ = Σ_{i<rank} (Z v_i)(Z v_i)ᵀ / s_i²
    let zv_scaled = Mat::from_fn(n, rank, |i, j| zv[(i, j)] / s[j]);
    let cov = mul(zv_scaled.as_ref(), zv_scaled.as_ref().transpose());
    let determined = (0..n).map(|i| (rank..f).all(|j| zv[(i, j)].abs() <= DETERMINED_TOLERANCE)).collect();
    Ok((x, cov, determined, rank, condition_number, s))
}

/// Sequential dense product `a · b`.
pub(crate) use super::covariance::product as mul;

/// Numerical rank of singular values `s` of an `m × n` matrix (LAPACK/NumPy convention).
fn numerical_rank(s: &[f64], m: usize, n: usize) -> usize {
    let smax = s.first().copied().unwrap_or(0.0);
    let tol = smax * (m.max(n) as f64) * f64::EPSILON;
    s.iter().take_while(|&&x| x > tol && x > 0.0).count()
}

fn check_finite(what: &str, a: MatRef<'_, f64>) -> Result<(), InferenceError> {
    for j in 0..a.ncols() {
        for i in 0..a.nrows() {
            if !a[(i, j)].is_finite() {
                return Err(InferenceError::NonFinite { what: format!("{what} entry ({i}, {j})") });
            }
        }
    }
    Ok(())
}

/// Solves `min ‖W (A x − b)‖` subject to `C x = d` exactly (see the module docs for the method).
///
/// * `a`: `m × n`; `b`: `m × k` (one column per right-hand side);
/// * `weights`: `None` for `W = I`, else `m` finite non-negative row weights (SN eq. 42/46);
/// * `constraint`: `None`, or `(C, d)` with `C` `p × n` and `d` `p × k`.
///
/// Errors on mismatched shapes, non-finite entries, negative weights, an inconsistent
/// constraint (`d` outside the range of `C`), or an SVD that does not converge.
pub fn solve_constrained_lstsq(
    a: MatRef<'_, f64>,
    b: MatRef<'_, f64>,
    weights: Option<&[f64]>,
    constraint: Option<(MatRef<'_, f64>, MatRef<'_, f64>)>,
) -> Result<LstsqSolution, InferenceError> {
    let (m, n) = a.shape();
    let k = b.ncols();
    let mismatch = |what: &str, expected: usize, found: usize| InferenceError::DimensionMismatch {
        what: what.to_string(),
        expected,
        found,
    };
    if b.nrows() != m {
        return Err(mismatch("rows of the right-hand side", m, b.nrows()));
    }
    check_finite("least-squares matrix", a)?;
    check_finite("least-squares right-hand side", b)?;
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

    // Step 1: eliminate the constraint.
    // x_p ∈ range Cᵀ; Z (n × f) spans ker C and Q₁ (n × r) spans range Cᵀ.
    let (x_p, z, q1) = match constraint {
        Some((c, d)) if c.nrows() > 0 => {
            if c.ncols() != n {
                return Err(mismatch("columns of the constraint matrix", n, c.ncols()));
            }
            if d.nrows() != c.nrows() || d.ncols() != k {
                return Err(mismatch("rows of the constraint right-hand side", c.nrows(), d.nrows()));
            }
            check_finite("constraint matrix", c)?;
            check_finite("constraint right-hand side", d)?;
            let (u, s, v) = svd_seq(c)?;
            let r = numerical_rank(&s, c.nrows(), n);
            // x_p = V_r S_r⁻¹ U_rᵀ d
            let utd = mul(u.as_ref().subcols(0, r).transpose(), d);
            let scaled = Mat::from_fn(r, k, |i, j| utd[(i, j)] / s[i]);
            let x_p = mul(v.as_ref().subcols(0, r), scaled.as_ref());
            let check = mul(c, x_p.as_ref());
            for j in 0..k {
                for i in 0..c.nrows() {
                    let scale = 1.0 + d[(i, j)].abs();
                    if (check[(i, j)] - d[(i, j)]).abs() > 1e-9 * scale {
                        return Err(InferenceError::SolverFailed {
                            what: format!("the equality constraints are inconsistent (row {i})"),
                        });
                    }
                }
            }
            (x_p, v.as_ref().subcols(r, n - r).to_owned(), v.as_ref().subcols(0, r).to_owned())
        }
        _ => (Mat::<f64>::zeros(n, k), Mat::<f64>::identity(n, n), Mat::<f64>::zeros(n, 0)),
    };
    // Step 2: reduced weighted problem.
    let w = |i: usize| weights.map_or(1.0, |w| w[i]);
    let (x, unscaled_covariance, determined, rank, condition_number, s) =
        match normal_equations(a, b, &w, &x_p, q1.as_ref())? {
            Some(fast) => fast,
            None => robust_svd(a, b, &w, &x_p, &z)?,
        };

    // Step 3: diagnostics.
    let ax = mul(a, x.as_ref());
    let residuals = Mat::from_fn(m, k, |i, j| ax[(i, j)] - b[(i, j)]);
    let weighted_residual_norm =
        (0..k).map(|j| (0..m).map(|i| (w(i) * residuals[(i, j)]).powi(2)).sum::<f64>().sqrt()).collect();
    Ok(LstsqSolution {
        x,
        residuals,
        weighted_residual_norm,
        rank,
        free_unknowns: z.ncols(),
        condition_number,
        singular_values: s,
        determined,
        unscaled_covariance: UnscaledCovariance::Dense(unscaled_covariance),
        degrees_of_freedom: m.saturating_sub(rank),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Small deterministic generator for test matrices (no RNG dependency needed).
    fn lcg(seed: &mut u64) -> f64 {
        *seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        ((*seed >> 11) as f64 / (1u64 << 53) as f64) - 0.5
    }

    /// The constrained solution must satisfy the KKT system
    /// `[AᵀW²A  Cᵀ; C 0] [x; λ] = [AᵀW²b; d]`, solved here independently with nalgebra's LU.
    #[test]
    fn matches_kkt_solution_and_covariance() {
        let (m, n) = (9, 5);
        let mut seed = 7;
        let a = Mat::from_fn(m, n, |_, _| lcg(&mut seed));
        let b = Mat::from_fn(m, 1, |_, _| lcg(&mut seed));
        let w: Vec<f64> = (0..m).map(|i| 0.5 + i as f64 * 0.3).collect();
        let c = Mat::from_fn(2, n, |i, j| if (i == 0) == (j < 3) { 1.0 } else { 0.0 });
        let d = Mat::from_fn(2, 1, |i, _| [3.0, 2.0][i]);
        let sol = solve_constrained_lstsq(a.as_ref(), b.as_ref(), Some(&w), Some((c.as_ref(), d.as_ref())))
            .unwrap();
        let p = 2;
        let mut kkt = nalgebra::DMatrix::<f64>::zeros(n + p, n + p);
        let mut rhs = nalgebra::DVector::<f64>::zeros(n + p);
        for i in 0..n {
            for j in 0..n {
                kkt[(i, j)] = (0..m).map(|r| w[r] * w[r] * a[(r, i)] * a[(r, j)]).sum();
            }
            rhs[i] = (0..m).map(|r| w[r] * w[r] * a[(r, i)] * b[(r, 0)]).sum();
            for q in 0..p {
                kkt[(i, n + q)] = c[(q, i)];
                kkt[(n + q, i)] = c[(q, i)];
            }
        }
        for q in 0..p {
            rhs[n + q] = d[(q, 0)];
        }
        let inv = kkt.clone().try_inverse().unwrap();
        let sol_kkt = &inv * &rhs;
        for i in 0..n {
            assert!((sol.x[(i, 0)] - sol_kkt[i]).abs() < 1e-10, "x[{i}]");
        }
        // The top-left block of the KKT inverse is Z (ZᵀHZ)⁻¹ Zᵀ, the unscaled covariance.
        for i in 0..n {
            for j in 0..n {
                let cov = sol.unscaled_covariance.as_dense().expect("dense solver");
                assert!((cov[(i, j)] - inv[(i, j)]).abs() < 1e-9);
            }
        }
        assert_eq!(sol.rank, n - p);
        assert_eq!(sol.free_unknowns, n - p);
        assert_eq!(sol.degrees_of_freedom, m - (n - p));
        assert!(sol.determined.iter().all(|&d| d));
        assert!(sol.condition_number.unwrap() >= 1.0);
        // Constraint exact to rounding.
        let s0: f64 = (0..3).map(|j| sol.x[(j, 0)]).sum();
        assert!((s0 - 3.0).abs() < 1e-13);
    }

    /// Two unknowns that only ever appear as a sum are not determined; a third is.
    #[test]
    fn detects_undetermined_unknowns() {
        // rows: x0 + x1 = 1, x2 = 2, 2 x2 = 4
        let a = Mat::from_fn(3, 3, |i, j| [[1.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, 2.0]][i][j]);
        let b = Mat::from_fn(3, 1, |i, _| [1.0, 2.0, 4.0][i]);
        let sol = solve_constrained_lstsq(a.as_ref(), b.as_ref(), None, None).unwrap();
        assert_eq!(sol.rank, 2);
        assert_eq!(sol.determined, vec![false, false, true]);
        assert!((sol.x[(2, 0)] - 2.0).abs() < 1e-14);
        assert!(sol.x.col(0).iter().all(|v| v.is_finite()));
    }

    /// The normal-equations fast path and the QR + SVD robust path agree on a well-conditioned
    /// sparse problem (values and covariance), and the robust path is taken when it must be.
    #[test]
    fn fast_and_robust_paths_agree() {
        let (m, n) = (40, 12);
        let mut seed = 3;
        let a = Mat::from_fn(m, n, |i, j| if (i + 2 * j) % 5 < 2 { lcg(&mut seed) + 1.0 } else { 0.0 });
        let b = Mat::from_fn(m, 2, |_, _| lcg(&mut seed));
        let w: Vec<f64> = (0..m).map(|i| 1.0 + (i % 3) as f64).collect();
        let wf = |i: usize| w[i];
        let c = Mat::from_fn(1, n, |_, _| 1.0);
        let d = Mat::from_fn(1, 2, |_, j| [n as f64, 0.0][j]);
        let (u, s, v) = svd_seq(c.as_ref()).unwrap();
        let x_p = mul(v.as_ref().subcols(0, 1), Mat::from_fn(1, 2, |_, j| u[(0, 0)] * d[(0, j)] / s[0]).as_ref());
        let z = v.as_ref().subcols(1, n - 1).to_owned();
        let q1 = v.as_ref().subcols(0, 1);
        let fast = normal_equations(a.as_ref(), b.as_ref(), &wf, &x_p, q1).unwrap().expect("well conditioned");
        let robust = robust_svd(a.as_ref(), b.as_ref(), &wf, &x_p, &z).unwrap();
        for i in 0..n {
            for j in 0..2 {
                assert!((fast.0[(i, j)] - robust.0[(i, j)]).abs() < 1e-12, "x[{i},{j}]");
            }
            for j in 0..n {
                assert!((fast.1[(i, j)] - robust.1[(i, j)]).abs() < 1e-10);
            }
        }
        assert_eq!(fast.3, robust.3);
        let (cf, cr) = (fast.4.unwrap(), robust.4.unwrap());
        assert!((cf - cr).abs() < 1e-8 * cr, "{cf} vs {cr}");
        // A rank-deficient system is refused by the fast path.
        let mut a2 = a.clone();
        for i in 0..m {
            a2[(i, 1)] = a2[(i, 0)];
        }
        let no_constraint = Mat::<f64>::zeros(n, 0);
        let zero = Mat::<f64>::zeros(n, 2);
        assert!(normal_equations(a2.as_ref(), b.as_ref(), &wf, &zero, no_constraint.as_ref()).unwrap().is_none());
        // Unconstrained well-conditioned: both paths agree too.
        let fast = normal_equations(a.as_ref(), b.as_ref(), &wf, &zero, no_constraint.as_ref()).unwrap().unwrap();
        let robust = robust_svd(a.as_ref(), b.as_ref(), &wf, &zero, &Mat::<f64>::identity(n, n)).unwrap();
        for i in 0..n {
            assert!((fast.0[(i, 0)] - robust.0[(i, 0)]).abs() < 1e-12);
            assert!((fast.1[(i, i)] - robust.1[(i, i)]).abs() < 1e-10);
        }
    }

    #[test]
    fn rejects_inconsistent_constraint_and_bad_weights() {
        let a = Mat::<f64>::identity(2, 2);
        let b = Mat::<f64>::zeros(2, 1);
        let c = Mat::from_fn(2, 2, |_, _| 1.0);
        let d = Mat::from_fn(2, 1, |i, _| i as f64);
        assert!(solve_constrained_lstsq(a.as_ref(), b.as_ref(), None, Some((c.as_ref(), d.as_ref()))).is_err());
        assert!(solve_constrained_lstsq(a.as_ref(), b.as_ref(), Some(&[1.0, -1.0]), None).is_err());
        assert!(solve_constrained_lstsq(a.as_ref(), b.as_ref(), Some(&[1.0, f64::NAN]), None).is_err());
    }
}
