//! Sparse Cholesky factorisation `P H Pᵀ = L Lᵀ` of a symmetric positive definite matrix, for
//! the normal equations of the large force-inference systems: faer's simplicial `LLᵀ` after an
//! AMD fill-reducing order, all sequential so the results do not depend on the thread count.
//! Besides solves it gives `‖L⁻¹ P v‖²` (the quadratic form `vᵀ H⁻¹ v` for many `v` at once) and
//! the diagonal of `H⁻¹` by selected inversion on the factor's pattern (Takahashi, Fagan & Chen
//! 1973): the entries of `Z = H⁻¹` on the pattern of `L` satisfy, column `j` from last to first,
//! with `S_j` the strictly-lower pattern of column `j`,
//! `Z_ij = −(1/L_jj) Σ_{k∈S_j} L_kj Z_ik` (`i ∈ S_j`) and
//! `Z_jj = (1/L_jj) (1/L_jj − Σ_{k∈S_j} L_kj Z_kj)`, which only read entries of `Z` on the
//! pattern (the set `S_j` is a clique of the filled graph). Its cost is that of the factorisation.

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::cholesky::llt::factor::LltRegularization;
use faer::sparse::linalg::cholesky::{self, simplicial};
use faer::sparse::linalg::{SupernodalThreshold, triangular_solve};
use faer::sparse::SparseColMatRef;

use crate::core::sparse::sparse_matrix;
use faer::{Conj, MatMut, MatRef, Par, Side};

use super::InferenceError;

/// The factorisation `P H Pᵀ = L Lᵀ` (`L` lower triangular, rows of each column sorted, the
/// diagonal first).
#[derive(Debug)]
pub struct SparseCholesky {
    /// `perm_fwd[new] = old`.
    perm_fwd: Vec<usize>,
    /// `perm_inv[old] = new`.
    perm_inv: Vec<usize>,
    symbolic: simplicial::SymbolicSimplicialCholesky<usize>,
    values: Vec<f64>,
}

fn solver_error(what: impl std::fmt::Display) -> InferenceError {
    InferenceError::SolverFailed { what: format!("sparse Cholesky: {what}") }
}

impl SparseCholesky {
    /// Factors the `n × n` symmetric matrix given by `upper`, entries `(row, col, value)` of its
    /// upper triangle (`row ≤ col`; duplicates are summed). Returns `Ok(None)` when the matrix is
    /// not numerically positive definite (a pivot ≤ 0), an error on malformed input.
    pub fn factor(n: usize, upper: Vec<(usize, usize, f64)>) -> Result<Option<Self>, InferenceError> {
        if let Some(&(r, c, _)) = upper.iter().find(|&&(r, c, _)| r > c || c >= n) {
            return Err(solver_error(format!("entry ({r}, {c}) is not in the upper triangle of a {n}×{n} matrix")));
        }
        let h = sparse_matrix(n, n, upper).ok_or_else(|| solver_error("an entry lies outside the matrix"))?;
        let params = cholesky::CholeskySymbolicParams {
            supernodal_flop_ratio_threshold: SupernodalThreshold::FORCE_SIMPLICIAL,
            ..Default::default()
        };
        let symbolic =
            cholesky::factorize_symbolic_cholesky(h.symbolic(), Side::Upper, cholesky::SymmetricOrdering::Amd, params)
                .map_err(solver_error)?;
        let mut values = vec![0.0; symbolic.len_val()];
        let mut mem = MemBuffer::try_new(symbolic.factorize_numeric_llt_scratch::<f64>(Par::Seq, Default::default()))
            .map_err(solver_error)?;
        let factored = symbolic.factorize_numeric_llt(
            &mut values,
            h.as_ref(),
            Side::Upper,
            LltRegularization::default(),
            Par::Seq,
            MemStack::new(&mut mem),
            Default::default(),
        );
        if factored.is_err() || values.iter().any(|v| !v.is_finite()) {
            return Ok(None);
        }
        let (perm_fwd, perm_inv) = match symbolic.perm() {
            Some(p) => {
                let (fwd, inv) = p.arrays();
                (fwd.to_vec(), inv.to_vec())
            }
            None => ((0..n).collect(), (0..n).collect()),
        };
        let cholesky::SymbolicCholeskyRaw::Simplicial(simplicial) = symbolic.raw() else {
            return Err(solver_error("the symbolic factorisation is not simplicial"));
        };
        let symbolic = simplicial.clone();
        Ok(Some(Self { perm_fwd, perm_inv, symbolic, values }))
    }

    /// Order of the matrix.
    pub fn dim(&self) -> usize {
        self.perm_fwd.len()
    }

    /// Non-zeros of `L` (a measure of the cost of every solve).
    pub fn factor_nonzeros(&self) -> usize {
        self.values.len()
    }

    fn l(&self) -> SparseColMatRef<'_, usize, f64> {
        SparseColMatRef::new(self.symbolic.factor(), &self.values)
    }

    /// `P v` for every column of `rhs`.
    fn permuted(&self, rhs: MatRef<'_, f64>) -> faer::Mat<f64> {
        faer::Mat::from_fn(rhs.nrows(), rhs.ncols(), |i, j| rhs[(self.perm_fwd[i], j)])
    }

    /// Solves `H X = rhs` in place (every column).
    pub fn solve_in_place(&self, mut rhs: MatMut<'_, f64>) {
        let mut y = self.permuted(rhs.as_ref());
        triangular_solve::solve_lower_triangular_in_place(self.l(), Conj::No, y.as_mut(), Par::Seq);
        triangular_solve::solve_lower_triangular_transpose_in_place(self.l(), Conj::No, y.as_mut(), Par::Seq);
        for j in 0..rhs.ncols() {
            for i in 0..rhs.nrows() {
                rhs[(i, j)] = y[(self.perm_inv[i], j)];
            }
        }
    }

    /// `H⁻¹ v` for one vector.
    pub fn solve(&self, v: &[f64]) -> Vec<f64> {
        let mut m = faer::Mat::from_fn(v.len(), 1, |i, _| v[i]);
        self.solve_in_place(m.as_mut());
        (0..v.len()).map(|i| m[(i, 0)]).collect()
    }

    /// `vᵀ H⁻¹ v = ‖L⁻¹ P v‖²` for every column `v` of `rhs` (one triangular solve, half the cost
    /// of a full solve).
    pub fn inverse_quadratic_forms(&self, rhs: MatRef<'_, f64>) -> Vec<f64> {
        let mut y = self.permuted(rhs);
        triangular_solve::solve_lower_triangular_in_place(self.l(), Conj::No, y.as_mut(), Par::Seq);
        (0..y.ncols()).map(|j| (0..y.nrows()).map(|i| y[(i, j)] * y[(i, j)]).sum()).collect()
    }

    /// The diagonal of `H⁻¹` (original order) by selected inversion (module docs). For column
    /// `j`, each pair `k < i` of `S_j` is visited once: `Z_ik` is read from column `k` by a merge
    /// of the two sorted patterns (`S_j ∩ (k, n]` lies in column `k`'s pattern), and added to
    /// both sums `Σ_k L_kj Z_ik` (row `i`) and `Σ_i L_ij Z_ki` (row `k`).
    pub fn inverse_diagonal(&self) -> Vec<f64> {
        let col_ptr = self.symbolic.col_ptr();
        let row_idx = self.symbolic.row_idx();
        let l = &self.values;
        let n = self.dim();
        let mut z = vec![0.0; l.len()];
        let mut sums = Vec::new();
        for j in (0..n).rev() {
            let (start, end) = (col_ptr[j], col_ptr[j + 1]);
            let ljj = l[start];
            let pattern = &row_idx[start + 1..end];
            let lj = &l[start + 1..end];
            sums.clear();
            sums.resize(pattern.len(), 0.0);
            for (a, &k) in pattern.iter().enumerate() {
                sums[a] += lj[a] * z[col_ptr[k]];
                // Walk column k's pattern alongside pattern[a + 1..].
                let (mut q, q_end) = (col_ptr[k] + 1, col_ptr[k + 1]);
                for (b, &i) in pattern.iter().enumerate().skip(a + 1) {
                    while q < q_end && row_idx[q] < i {
                        q += 1;
                    }
                    debug_assert!(q < q_end && row_idx[q] == i, "S_j is a clique of the filled graph");
                    let zik = z[q];
                    sums[b] += lj[a] * zik;
                    sums[a] += lj[b] * zik;
                }
            }
            let mut s = 0.0;
            for (offset, sum) in sums.iter().enumerate() {
                let zij = -sum / ljj;
                z[start + 1 + offset] = zij;
                s += lj[offset] * zij;
            }
            z[start] = (1.0 / ljj - s) / ljj;
        }
        (0..n).map(|old| z[col_ptr[self.perm_inv[old]]]).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 2D grid Laplacian plus a diagonal shift (positive definite, with fill under any order):
    /// solves and the inverse diagonal match a dense inverse.
    #[test]
    fn solves_and_inverse_diagonal_match_a_dense_inverse() {
        let side = 7;
        let n = side * side;
        let mut upper = Vec::new();
        for i in 0..n {
            upper.push((i, i, 4.5 + (i % 3) as f64 * 0.1));
            if i % side + 1 < side {
                upper.push((i, i + 1, -1.0));
            }
            if i + side < n {
                upper.push((i, i + side, -1.0 - 0.01 * i as f64));
            }
        }
        let dense = nalgebra::DMatrix::<f64>::from_fn(n, n, |i, j| {
            upper.iter().filter(|&&(r, c, _)| (r, c) == (i.min(j), i.max(j))).map(|e| e.2).sum()
        });
        let inverse = dense.clone().try_inverse().expect("positive definite");
        let chol = SparseCholesky::factor(n, upper).unwrap().expect("positive definite");
        let d = chol.inverse_diagonal();
        for i in 0..n {
            assert!((d[i] - inverse[(i, i)]).abs() < 1e-13 * inverse[(i, i)].abs(), "diag {i}");
        }
        let v: Vec<f64> = (0..n).map(|i| (i as f64 * 0.37).sin()).collect();
        let x = chol.solve(&v);
        for i in 0..n {
            let want: f64 = (0..n).map(|j| inverse[(i, j)] * v[j]).sum();
            assert!((x[i] - want).abs() < 1e-12, "x {i}");
        }
        let q = chol.inverse_quadratic_forms(faer::Mat::from_fn(n, 1, |i, _| v[i]).as_ref());
        let want: f64 = (0..n).map(|i| v[i] * x[i]).sum();
        assert!((q[0] - want).abs() < 1e-12 * want.abs());
    }

    #[test]
    fn refuses_an_indefinite_matrix_and_a_lower_entry() {
        let upper = vec![(0, 0, 1.0), (0, 1, 2.0), (1, 1, 1.0)];
        assert!(SparseCholesky::factor(2, upper).unwrap().is_none());
        assert!(SparseCholesky::factor(2, vec![(1, 0, 1.0)]).is_err());
    }
}
