//! The unscaled covariance `Σ₀ = Z (ZᵀAᵀW²AZ)⁺ Zᵀ` of a gauge-constrained least-squares
//! solution (SN §C.4): held densely for small systems, or as the sparse factorisation it came
//! from for large ones, where the `n × n` matrix would not fit in memory; or a resampling
//! covariance `D Dᵀ` held as its replicate columns `D` ([`super::uncertainty`]'s jackknife).
//! Callers only need its diagonal (standard errors), products `Σ₀ v` (the jackknife's
//! replicates) and quadratic forms `vᵀ Σ₀ v` (errors propagated through a linear map, e.g.
//! variational pressures), which every form gives exactly.

use std::sync::Arc;

use faer::{Mat, MatRef};

use super::sparse_cholesky::SparseCholesky;

/// `Σ₀` in one of two forms (see the module docs).
#[derive(Debug, Clone)]
pub enum UnscaledCovariance {
    /// The `n × n` matrix.
    Dense(Mat<f64>),
    /// `Σ₀ = H⁻¹ − Σ_c y_c y_cᵀ / s_c` for `H = AᵀW²A` positive definite, the gauge
    /// `Σ_{u∈c} x_u = d_c` per component `c`, `y_c = H⁻¹ 1_c` and `s_c = 1_cᵀ H⁻¹ 1_c` (the
    /// top-left block of the inverse of the KKT matrix `[H Cᵀ; C 0]`).
    Factored(Arc<FactoredCovariance>),
    /// `Σ = D Dᵀ` from the `n × q` matrix `D` of centred, scaled resampling replicates (one column
    /// per replicate).
    Replicates(Mat<f64>),
}

/// The factored form of [`UnscaledCovariance`].
#[derive(Debug)]
pub struct FactoredCovariance {
    pub(crate) cholesky: SparseCholesky,
    /// Component of each unknown (`None` without a gauge).
    pub(crate) component: Option<Vec<usize>>,
    /// `y = H⁻¹ 1` (all components at once: `H` is block diagonal over them).
    pub(crate) y: Vec<f64>,
    /// `s_c = Σ_{u∈c} y_u`.
    pub(crate) s: Vec<f64>,
    /// The diagonal of `Σ₀`, computed once.
    pub(crate) diagonal: Vec<f64>,
}

/// `a · b`, sequential; here rather than in `lstsq`, which imports this module.
pub(crate) fn product(a: MatRef<'_, f64>, b: MatRef<'_, f64>) -> Mat<f64> {
    let mut out = Mat::<f64>::zeros(a.nrows(), b.ncols());
    if a.ncols() > 0 {
        faer::linalg::matmul::matmul(out.as_mut(), faer::Accum::Replace, a, b, 1.0, faer::Par::Seq);
    }
    out
}

impl UnscaledCovariance {
    /// Number of unknowns.
    pub fn dim(&self) -> usize {
        match self {
            Self::Dense(m) => m.nrows(),
            Self::Factored(f) => f.diagonal.len(),
            Self::Replicates(d) => d.nrows(),
        }
    }

    /// `diag Σ₀`.
    pub fn diagonal(&self) -> Vec<f64> {
        match self {
            Self::Dense(m) => (0..m.nrows()).map(|i| m[(i, i)]).collect(),
            Self::Factored(f) => f.diagonal.clone(),
            Self::Replicates(d) => (0..d.nrows()).map(|i| (0..d.ncols()).map(|j| d[(i, j)].powi(2)).sum()).collect(),
        }
    }

    /// `Σ₀ v` for a vector `v` given by its non-zeros `(index, value)`: the columns of a dense
    /// `Σ₀`, two triangular solves with the gauge correction `H⁻¹v − Σ_c y_c (y_cᵀ v)/s_c` for the
    /// factored form, `D (Dᵀ v)` for replicates.
    pub fn apply_sparse(&self, v: &[(usize, f64)]) -> Vec<f64> {
        match self {
            Self::Dense(m) => {
                let mut out = vec![0.0; m.nrows()];
                for &(j, vj) in v {
                    for (i, o) in out.iter_mut().enumerate() {
                        *o += m[(i, j)] * vj;
                    }
                }
                out
            }
            Self::Factored(f) => {
                let n = f.diagonal.len();
                let mut dense = vec![0.0; n];
                for &(j, vj) in v {
                    dense[j] += vj;
                }
                let mut out = f.cholesky.solve(&dense);
                if let Some(component) = &f.component {
                    let mut dots = vec![0.0; f.s.len()];
                    for &(j, vj) in v {
                        dots[component[j]] += f.y[j] * vj;
                    }
                    for (u, o) in out.iter_mut().enumerate() {
                        let c = component[u];
                        *o -= f.y[u] * dots[c] / f.s[c];
                    }
                }
                out
            }
            Self::Replicates(d) => {
                let dtv: Vec<f64> = (0..d.ncols()).map(|q| v.iter().map(|&(j, vj)| d[(j, q)] * vj).sum()).collect();
                (0..d.nrows()).map(|i| (0..d.ncols()).map(|q| d[(i, q)] * dtv[q]).sum()).collect()
            }
        }
    }

    /// `vᵀ Σ₀ v` for every column `v` of `vs` (`n × q`).
    pub fn quadratic_forms(&self, vs: MatRef<'_, f64>) -> Vec<f64> {
        match self {
            Self::Dense(m) => {
                let mv = product(m.as_ref(), vs);
                (0..vs.ncols()).map(|j| (0..vs.nrows()).map(|i| vs[(i, j)] * mv[(i, j)]).sum()).collect()
            }
            Self::Factored(f) => {
                let mut q = f.cholesky.inverse_quadratic_forms(vs);
                if let Some(component) = &f.component {
                    for (j, qj) in q.iter_mut().enumerate() {
                        let mut dots = vec![0.0; f.s.len()];
                        for (u, &c) in component.iter().enumerate() {
                            dots[c] += f.y[u] * vs[(u, j)];
                        }
                        *qj -= dots.iter().zip(&f.s).map(|(d, s)| d * d / s).sum::<f64>();
                    }
                }
                q
            }
            Self::Replicates(d) => {
                let dtv = product(d.as_ref().transpose(), vs);
                (0..vs.ncols()).map(|j| (0..dtv.nrows()).map(|q| dtv[(q, j)].powi(2)).sum()).collect()
            }
        }
    }

    /// This covariance as the dense `n × n` matrix when that has at most `max_entries` entries
    /// (the factored form by solves on blocks of unit vectors, `Σ₀ e_j = H⁻¹ e_j − y y_j / s_c`
    /// on `j`'s component `c`); `None` when it would be larger. For the many products `Σ₀ v` of
    /// the jackknife: `n` solves once instead of one per product.
    pub fn densified(&self, max_entries: usize) -> Option<UnscaledCovariance> {
        let n = self.dim();
        if n.saturating_mul(n) > max_entries {
            return None;
        }
        Some(match self {
            Self::Dense(_) => self.clone(),
            Self::Factored(f) => {
                const BLOCK: usize = 64;
                let mut out = Mat::<f64>::zeros(n, n);
                for first in (0..n).step_by(BLOCK) {
                    let count = BLOCK.min(n - first);
                    let mut e = Mat::<f64>::zeros(n, count);
                    (0..count).for_each(|j| e[(first + j, j)] = 1.0);
                    f.cholesky.solve_in_place(e.as_mut());
                    for j in 0..count {
                        let col = first + j;
                        for i in 0..n {
                            let mut v = e[(i, j)];
                            if let Some(component) = &f.component {
                                let c = component[col];
                                if component[i] == c {
                                    v -= f.y[i] * f.y[col] / f.s[c];
                                }
                            }
                            out[(i, col)] = v;
                        }
                    }
                }
                Self::Dense(out)
            }
            Self::Replicates(d) => Self::Dense(product(d.as_ref(), d.as_ref().transpose())),
        })
    }

    /// The dense matrix (tests and small systems); `None` for the factored form.
    pub fn as_dense(&self) -> Option<&Mat<f64>> {
        match self {
            Self::Dense(m) => Some(m),
            Self::Factored(_) | Self::Replicates(_) => None,
        }
    }
}

/// A covariance over a list of items (e.g. all interfaces) from a solve over a subset of them:
/// `Σ[l][m] = c_l c_m Σ₀[u(l)][u(m)]` for items with an unknown `u(l)` and scale `c_u` (the
/// residual scale `s`, times a delta-method Jacobian for transformed unknowns), zero for items
/// without one.
#[derive(Debug, Clone)]
pub struct MappedCovariance {
    /// Unknown of each item, if any.
    pub unknown_of: Vec<Option<usize>>,
    /// `c_u` per unknown (0 for an undetermined one: its rows and columns are zero).
    pub scale: Vec<f64>,
    /// `Σ₀` over the unknowns.
    pub inner: UnscaledCovariance,
}

impl MappedCovariance {
    /// The zero covariance over `items` items (exactly known values).
    pub fn zero(items: usize) -> Self {
        Self { unknown_of: vec![None; items], scale: Vec::new(), inner: UnscaledCovariance::Dense(Mat::zeros(0, 0)) }
    }

    /// Number of items.
    pub fn len(&self) -> usize {
        self.unknown_of.len()
    }

    /// Whether there are no items.
    pub fn is_empty(&self) -> bool {
        self.unknown_of.is_empty()
    }

    /// `vᵀ Σ v` for every column `v` of `vs` (`items × q`).
    pub fn quadratic_forms(&self, vs: MatRef<'_, f64>) -> Vec<f64> {
        let n = self.inner.dim();
        if n == 0 {
            return vec![0.0; vs.ncols()];
        }
        let mut mapped = Mat::<f64>::zeros(n, vs.ncols());
        for (l, u) in self.unknown_of.iter().enumerate() {
            if let Some(u) = *u {
                for j in 0..vs.ncols() {
                    mapped[(u, j)] += self.scale[u] * vs[(l, j)];
                }
            }
        }
        self.inner.quadratic_forms(mapped.as_ref())
    }
}
