//! A small counter-based random number generator for the noise model: every voxel draws from its
//! own stream, a pure function of `(seed, voxel index)`, so the noisy image is identical for a
//! given seed whatever the thread count or the order voxels are visited in.
//!
//! Streams are SplitMix64 (Steele, Lea & Flood 2014): state `s₀ = mix(seed ⊕ mix(index))`, then
//! `sₙ₊₁ = sₙ + γ` (γ = 0x9E3779B97F4A7C15) and output `mix(sₙ₊₁)` with the MurmurHash3-style
//! finaliser. Poisson variates use inversion (sequential search of the CDF) for means below 10
//! and Hörmann's PTRS transformed rejection (1993) above; normal variates use Marsaglia's polar
//! method.

const GAMMA: u64 = 0x9E37_79B9_7F4A_7C15;

/// `1/k` for `k = 0..=100` (entry 0 unused): the inversion loop multiplies instead of dividing.
const RECIPROCALS: [f64; 101] = {
    let mut t = [0.0; 101];
    let mut k = 1;
    while k <= 100 {
        t[k] = 1.0 / k as f64;
        k += 1;
    }
    t
};

#[inline]
fn mix(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The random stream of one counter value (a voxel index) under one seed.
#[derive(Debug, Clone)]
pub struct CounterRng {
    state: u64,
}

impl CounterRng {
    /// Stream number `counter` of `seed`.
    pub fn new(seed: u64, counter: u64) -> Self {
        Self { state: mix(seed ^ mix(counter.wrapping_add(GAMMA))) }
    }

    /// Next 64 random bits.
    #[inline]
    pub fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(GAMMA);
        mix(self.state)
    }

    /// Uniform in the open interval (0, 1): 53 random bits, offset by half a unit so neither end
    /// is reached (both `ln u` and `ln(1 − u)` stay finite).
    #[inline]
    pub fn uniform(&mut self) -> f64 {
        ((self.next_u64() >> 11) as f64 + 0.5) * (1.0 / (1u64 << 53) as f64)
    }

    /// Standard normal variate (Marsaglia's polar form of Box–Muller: a uniform point of the
    /// unit disc, `u·√(−2 ln s / s)` with `s = u² + v²`; one of the pair is used).
    pub fn normal(&mut self) -> f64 {
        loop {
            let u = 2.0 * self.uniform() - 1.0;
            let v = 2.0 * self.uniform() - 1.0;
            let s = u * u + v * v;
            if s > 0.0 && s < 1.0 {
                return u * (-2.0 * s.ln() / s).sqrt();
            }
        }
    }

    /// Poisson variate of mean `lambda` (≥ 0, finite; 0 returns 0).
    ///
    /// `λ < 10`: inversion — draw `u` and return the smallest `k` with `F(k) ≥ u`, accumulating
    /// `p(k) = p(k−1)·λ/k` from `p(0) = e^{−λ}` (exact up to rounding; at most a few dozen steps).
    /// `λ ≥ 10`: PTRS, Hörmann's transformed rejection with squeeze, exact, ~1.1 tries per sample.
    pub fn poisson(&mut self, lambda: f64) -> u64 {
        if !(lambda > 0.0) {
            return 0;
        }
        if lambda < 10.0 {
            let u = self.uniform();
            let mut p = (-lambda).exp();
            let mut cdf = p;
            let mut k = 0u64;
            // The tail beyond 100 has probability < 1e-60 for λ < 10; the cap only guards
            // rounding of the accumulated CDF.
            while u > cdf && k < 100 {
                k += 1;
                p *= lambda * RECIPROCALS[k as usize];
                cdf += p;
            }
            return k;
        }
        let slam = lambda.sqrt();
        let loglam = lambda.ln();
        let b = 0.931 + 2.53 * slam;
        let a = -0.059 + 0.02483 * b;
        let inv_alpha = 1.1239 + 1.1328 / (b - 3.4);
        let v_r = 0.9277 - 3.6224 / (b - 2.0);
        loop {
            let u = self.uniform() - 0.5;
            let v = self.uniform();
            let us = 0.5 - u.abs();
            let k = ((2.0 * a / us + b) * u + lambda + 0.43).floor();
            if us >= 0.07 && v <= v_r {
                return k as u64;
            }
            if k < 0.0 || (us < 0.013 && v > us) {
                continue;
            }
            let lhs = v.ln() + inv_alpha.ln() - (a / (us * us) + b).ln();
            let rhs = -lambda + k * loglam - ln_factorial(k);
            if lhs <= rhs {
                return k as u64;
            }
        }
    }
}

/// `ln k!` for integer-valued `k ≥ 0`: exact sum below 20, Stirling's series (error < 1e-14)
/// above.
pub fn ln_factorial(k: f64) -> f64 {
    if k < 20.0 {
        let mut s = 0.0;
        let mut i = 2.0;
        while i <= k {
            s += f64::ln(i);
            i += 1.0;
        }
        return s;
    }
    let inv = 1.0 / k;
    let inv2 = inv * inv;
    k * k.ln() - k
        + 0.5 * (2.0 * std::f64::consts::PI * k).ln()
        + inv * (1.0 / 12.0 - inv2 * (1.0 / 360.0 - inv2 * (1.0 / 1260.0)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ln_factorial_matches_direct_sum() {
        for k in 0..200u32 {
            let direct: f64 = (2..=k).map(|i| (i as f64).ln()).sum();
            assert!((ln_factorial(k as f64) - direct).abs() < 1e-10 * direct.max(1.0), "k = {k}");
        }
    }

    #[test]
    fn streams_are_pure_functions_of_seed_and_counter() {
        let a: Vec<u64> = (0..4).map(|_| 0).scan(CounterRng::new(7, 3), |r, _: u64| Some(r.next_u64())).collect();
        let b: Vec<u64> = (0..4).map(|_| 0).scan(CounterRng::new(7, 3), |r, _: u64| Some(r.next_u64())).collect();
        let c: Vec<u64> = (0..4).map(|_| 0).scan(CounterRng::new(7, 4), |r, _: u64| Some(r.next_u64())).collect();
        assert_eq!(a, b);
        assert_ne!(a, c);
    }

    /// Sample mean and variance of Poisson(λ) both equal λ; checked at 6 standard errors.
    #[test]
    fn poisson_mean_and_variance() {
        for &lambda in &[0.3, 2.5, 9.9, 10.0, 37.0, 1500.0] {
            let n = 200_000u64;
            let (mut s, mut s2) = (0.0, 0.0);
            for c in 0..n {
                let x = CounterRng::new(11, c).poisson(lambda) as f64;
                s += x;
                s2 += x * x;
            }
            let mean = s / n as f64;
            let var = s2 / n as f64 - mean * mean;
            let se_mean = (lambda / n as f64).sqrt();
            // Var of the sample variance ≈ (μ4 − σ⁴)/n with μ4 = λ(1 + 3λ) for a Poisson law.
            let se_var = ((lambda * (1.0 + 3.0 * lambda) - lambda * lambda) / n as f64).sqrt();
            assert!((mean - lambda).abs() < 6.0 * se_mean, "λ = {lambda}: mean {mean}");
            assert!((var - lambda).abs() < 6.0 * se_var, "λ = {lambda}: variance {var}");
        }
    }

    /// P(X = 20) and P(X = 10) at λ = 20 agree with the exact pmf `e^{−λ} λ^k / k!` (PTRS branch).
    #[test]
    fn poisson_point_probabilities() {
        let lambda = 20.0;
        let n = 400_000u64;
        let mut hits = [0u64; 2];
        for c in 0..n {
            let x = CounterRng::new(5, c).poisson(lambda);
            if x == 20 {
                hits[0] += 1;
            }
            if x == 10 {
                hits[1] += 1;
            }
        }
        for (h, k) in hits.iter().zip([20.0, 10.0]) {
            let p = (-lambda + k * f64::ln(lambda) - ln_factorial(k)).exp();
            let se = (p * (1.0 - p) / n as f64).sqrt();
            assert!((*h as f64 / n as f64 - p).abs() < 6.0 * se, "P(X = {k}) = {p}, found {}", *h as f64 / n as f64);
        }
    }

    #[test]
    fn normal_moments() {
        let n = 200_000u64;
        let (mut s, mut s2) = (0.0, 0.0);
        for c in 0..n {
            let x = CounterRng::new(1, c).normal();
            s += x;
            s2 += x * x;
        }
        let mean = s / n as f64;
        let var = s2 / n as f64 - mean * mean;
        assert!(mean.abs() < 6.0 / (n as f64).sqrt());
        assert!((var - 1.0).abs() < 6.0 * (2.0 / n as f64).sqrt());
    }
}
