//! Sparse matrices assembled from `(row, column, value)` entries: duplicates are summed in a
//! fixed order (by column, then row, then value), so the assembled matrix is the same bytes
//! whatever order — or thread count — the entries came from.

use faer::sparse::{SparseColMat, Triplet};

/// The entries sorted by `(column, row)` with duplicates summed (in increasing value order).
pub fn summed_entries(mut entries: Vec<(usize, usize, f64)>) -> Vec<(usize, usize, f64)> {
    entries.sort_by(|a, b| (a.1, a.0).cmp(&(b.1, b.0)).then(a.2.total_cmp(&b.2)));
    let mut out: Vec<(usize, usize, f64)> = Vec::with_capacity(entries.len());
    for (r, c, v) in entries {
        match out.last_mut() {
            Some(t) if t.0 == r && t.1 == c => t.2 += v,
            _ => out.push((r, c, v)),
        }
    }
    out
}

/// The `nrows × ncols` column-major sparse matrix of `entries` (duplicates summed, see
/// [`summed_entries`]); `None` when an entry lies outside the shape.
pub fn sparse_matrix(nrows: usize, ncols: usize, entries: Vec<(usize, usize, f64)>) -> Option<SparseColMat<usize, f64>> {
    let triplets: Vec<Triplet<usize, usize, f64>> =
        summed_entries(entries).into_iter().map(|(r, c, v)| Triplet::new(r, c, v)).collect();
    SparseColMat::try_new_from_triplets(nrows, ncols, &triplets).ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn duplicates_are_summed_whatever_the_order() {
        let a = sparse_matrix(2, 3, vec![(1, 2, 1.0), (0, 0, 2.0), (1, 2, 0.5)]).unwrap();
        let b = sparse_matrix(2, 3, vec![(1, 2, 0.5), (1, 2, 1.0), (0, 0, 2.0)]).unwrap();
        assert_eq!(a.to_dense(), b.to_dense());
        assert_eq!(a.get(1, 2), Some(&1.5));
        assert_eq!(a.get(0, 1), None);
        assert!(sparse_matrix(2, 3, vec![(2, 0, 1.0)]).is_none());
    }
}
