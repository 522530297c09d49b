//! Insertion order for incremental Delaunay: biased randomized insertion order (BRIO) rounds,
//! each round sorted along a 3D Hilbert curve.
//!
//! BRIO (Amenta, Choi, Rote 2003) keeps the expected-work bound of a random order while the
//! Hilbert sort inside each round makes consecutive points close, so the point-location walk
//! is short and memory access is local. Point `i` is assigned to level
//! `ℓ(i) = min(trailing_zeros(hash(x_i)), L)` (so `P(ℓ ≥ k) = 2^−k`); levels are inserted from
//! `L` down to `0`, i.e. rounds of roughly `n/2^L, …, n/4, n/2` points. The hash is a fixed
//! function of the coordinates, and ties of the (round, Hilbert key) are broken by index, so the
//! order is deterministic, independent of the thread count, and equal points are inserted in
//! index order.

use rayon::prelude::*;

use crate::core::rng::{GOLDEN_GAMMA, mix64};

/// Bits per axis of the Hilbert key.
const HILBERT_BITS: u32 = 19;

/// Smallest expected size of the first BRIO round.
const MIN_ROUND: usize = 64;

/// The Hilbert index of a point with integer coordinates `x[i] < 2^bits` (Skilling's transpose
/// algorithm, "Programming the Hilbert curve", AIP Conf. Proc. 707, 2004). Consecutive indices
/// belong to face-adjacent grid cells.
pub fn hilbert_index(mut x: [u32; 3], bits: u32) -> u64 {
    let m = 1u32 << (bits - 1);
    // Inverse undo excess work.
    let mut q = m;
    while q > 1 {
        let p = q - 1;
        for i in 0..3 {
            if x[i] & q != 0 {
                x[0] ^= p;
            } else {
                let t = (x[0] ^ x[i]) & p;
                x[0] ^= t;
                x[i] ^= t;
            }
        }
        q >>= 1;
    }
    // Gray encode.
    x[1] ^= x[0];
    x[2] ^= x[1];
    let mut t = 0;
    let mut q = m;
    while q > 1 {
        if x[2] & q != 0 {
            t ^= q - 1;
        }
        q >>= 1;
    }
    for xi in &mut x {
        *xi ^= t;
    }
    // Interleave the transposed form, most significant bit of x[0] first.
    let mut key = 0u64;
    for b in (0..bits).rev() {
        for xi in &x {
            key = (key << 1) | ((xi >> b) & 1) as u64;
        }
    }
    key
}

/// SplitMix64's output for state `z + γ`: a fixed bijective scramble of the index.
#[inline]
fn mix(z: u64) -> u64 {
    mix64(z.wrapping_add(GOLDEN_GAMMA))
}

/// A fixed scramble of the coordinates' bits: equal points get equal hashes, so duplicates
/// fall in the same round and the same Hilbert cell, and the first occurrence (smallest index)
/// is inserted first.
#[inline]
fn point_hash(p: &[f64; 3]) -> u64 {
    mix(p[0].to_bits() ^ mix(p[1].to_bits() ^ mix(p[2].to_bits())))
}

/// The BRIO + Hilbert insertion order of `points` (all finite): a permutation of `0..n`.
pub fn insertion_order(points: &[[f64; 3]]) -> Vec<u32> {
    let n = points.len();
    if n == 0 {
        return Vec::new();
    }
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for p in points {
        for k in 0..3 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    }
    // One scale for all axes keeps the curve's cells cubic.
    let extent = (0..3).map(|k| hi[k] - lo[k]).fold(0.0f64, f64::max);
    let cells = (1u64 << HILBERT_BITS) as f64;
    let scale = if extent > 0.0 { (cells - 1.0) / extent } else { 0.0 };
    let max_level = {
        let mut l = 0u32;
        while (n >> (l + 1)) >= MIN_ROUND && l < 40 {
            l += 1;
        }
        l
    };
    let level_bits = 64 - 3 * HILBERT_BITS; // 7 bits: levels up to 127
    let mut keyed: Vec<(u64, u32)> = points
        .par_iter()
        .enumerate()
        .map(|(i, p)| {
            let q = |k: usize| (((p[k] - lo[k]) * scale) as u32).min((1 << HILBERT_BITS) - 1);
            let h = hilbert_index([q(0), q(1), q(2)], HILBERT_BITS);
            let level = point_hash(p).trailing_zeros().min(max_level);
            let round = (max_level - level) as u64; // round 0 = highest level, inserted first
            debug_assert!(round < (1 << level_bits));
            ((round << (3 * HILBERT_BITS)) | h, i as u32)
        })
        .collect();
    // (key, index) pairs are distinct, so the sort result does not depend on the algorithm.
    keyed.par_sort_unstable();
    keyed.into_iter().map(|(_, i)| i).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A Hilbert curve visits every cell of the 2^b grid once, moving one face step at a time.
    #[test]
    fn hilbert_visits_face_adjacent_cells() {
        let bits = 3;
        let side = 1u32 << bits;
        let mut cells: Vec<(u64, [u32; 3])> = Vec::new();
        for x in 0..side {
            for y in 0..side {
                for z in 0..side {
                    cells.push((hilbert_index([x, y, z], bits), [x, y, z]));
                }
            }
        }
        cells.sort();
        for (k, w) in cells.iter().enumerate() {
            assert_eq!(w.0, k as u64, "indices are a bijection onto 0..8^b");
        }
        for w in cells.windows(2) {
            let d: i64 = (0..3).map(|k| (w[0].1[k] as i64 - w[1].1[k] as i64).abs()).sum();
            assert_eq!(d, 1, "{:?} -> {:?}", w[0], w[1]);
        }
    }

    #[test]
    fn order_is_a_permutation_with_growing_rounds() {
        let pts: Vec<[f64; 3]> =
            (0..10_000).map(|i| [(i % 17) as f64, (i % 29) as f64 * 0.5, (i / 493) as f64]).collect();
        let order = insertion_order(&pts);
        let mut seen = vec![false; pts.len()];
        for &i in &order {
            assert!(!seen[i as usize]);
            seen[i as usize] = true;
        }
        assert!(seen.iter().all(|&s| s));
        // The last round holds about half of the points.
        let last_round: Vec<u32> =
            (0..pts.len() as u32).filter(|&i| point_hash(&pts[i as usize]) & 1 == 1).collect();
        assert!((4500..5500).contains(&last_round.len()));
        let tail: std::collections::HashSet<u32> = order[order.len() - last_round.len()..].iter().copied().collect();
        assert!(last_round.iter().all(|i| tail.contains(i)));
    }
}
