//! The crate's one small deterministic random number generator, SplitMix64 (Steele, Lea &
//! Flood 2014): the foam simulator's scene generation, the noise streams of synthetic microscopy
//! and the insertion order of the Delaunay triangulation all draw from it, so the same seed gives
//! the same numbers on every platform and thread count, with no dependency.

/// The Weyl increment of SplitMix64: ⌊2⁶⁴/φ⌋ (odd), φ the golden ratio.
pub const GOLDEN_GAMMA: u64 = 0x9E37_79B9_7F4A_7C15;

/// The SplitMix64 output finaliser (a bijection of `u64`, MurmurHash3-style variant 13):
/// `z ← (z ⊕ z≫30)·0xBF58476D1CE4E5B9`, `z ← (z ⊕ z≫27)·0x94D049BB133111EB`, `z ⊕ z≫31`.
#[inline]
pub fn mix64(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// SplitMix64: state `sₙ₊₁ = sₙ + γ` ([`GOLDEN_GAMMA`]), output [`mix64`]`(sₙ₊₁)`.
#[derive(Debug, Clone)]
pub struct SplitMix64 {
    state: u64,
}

impl SplitMix64 {
    /// The stream whose state starts at `seed`.
    pub fn new(seed: u64) -> Self {
        Self { state: seed }
    }
    /// Next 64 random bits.
    #[inline]
    pub fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(GOLDEN_GAMMA);
        mix64(self.state)
    }
    /// Uniform in `[0, 1)` with 53 random bits.
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
    /// Uniform in `[lo, hi)`.
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.uniform()
    }
    /// Log-uniform in `[lo, hi)` (`lo, hi > 0`): `exp(U(ln lo, ln hi))`.
    pub fn log_uniform(&mut self, lo: f64, hi: f64) -> f64 {
        self.range(lo.ln(), hi.ln()).exp()
    }
    /// A uniformly distributed unit vector (Marsaglia's rejection in the square).
    pub fn unit_vector(&mut self) -> [f64; 3] {
        loop {
            let (a, b) = (self.range(-1.0, 1.0), self.range(-1.0, 1.0));
            let s = a * a + b * b;
            if s < 1.0 && s > 0.0 {
                let f = 2.0 * (1.0 - s).sqrt();
                return [a * f, b * f, 1.0 - 2.0 * s];
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The reference SplitMix64 stream of seed 1234567 (first outputs of Vigna's `splitmix64.c`).
    #[test]
    fn matches_the_reference_stream() {
        let mut r = SplitMix64::new(1234567);
        let expected = [6457827717110365317u64, 3203168211198807973, 9817491932198370423, 4593380528125082431];
        for e in expected {
            assert_eq!(r.next_u64(), e);
        }
    }
}
