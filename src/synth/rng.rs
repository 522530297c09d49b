//! A small counter-based random number generator for the noise model: every voxel draws from its
//! own stream, a pure function of `(seed, voxel index)`, so the noisy image is identical for a
//! given seed whatever the thread count or the order voxels are visited in.
//!
//! Streams are the crate's SplitMix64 ([`crate::core::rng`]) started at state
//! `s₀ = mix(seed ⊕ mix(index + γ))`: then `sₙ₊₁ = sₙ + γ` (γ = 0x9E3779B97F4A7C15) and output
//! `mix(sₙ₊₁)` with the MurmurHash3-style finaliser. Poisson variates use inversion (sequential
//! search of the CDF) for means below 10 and Hörmann's PTRS transformed rejection (1993) above,
//! or a precomputed guided CDF table
//! ([`PoissonTable`]) for a mean used at every voxel; normal variates use the ziggurat method of
//! Marsaglia & Tsang (2000) with 128 layers ([`Ziggurat`]).

use crate::core::rng::{GOLDEN_GAMMA, SplitMix64, mix64};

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

/// The random stream of one counter value (a voxel index) under one seed.
#[derive(Debug, Clone)]
pub struct CounterRng {
    stream: SplitMix64,
}

impl CounterRng {
    /// Stream number `counter` of `seed`.
    pub fn new(seed: u64, counter: u64) -> Self {
        Self { stream: SplitMix64::new(mix64(seed ^ mix64(counter.wrapping_add(GOLDEN_GAMMA)))) }
    }

    /// Next 64 random bits.
    #[inline]
    pub fn next_u64(&mut self) -> u64 {
        self.stream.next_u64()
    }

    /// Uniform in the open interval (0, 1): 53 random bits, offset by half a unit so neither end
    /// is reached (both `ln u` and `ln(1 − u)` stay finite).
    #[inline]
    pub fn uniform(&mut self) -> f64 {
        ((self.next_u64() >> 11) as f64 + 0.5) * (1.0 / (1u64 << 53) as f64)
    }

    /// Standard normal variate by the ziggurat method (see [`Ziggurat`]): one 64-bit draw picks
    /// the layer `i` (its low 7 bits) and a signed uniform `u ∈ (−1, 1)` (its high 53 bits);
    /// `x = u·X_i` is accepted at once when `|x| < X_{i+1}` (≈ 99 % of draws), otherwise by
    /// comparing a uniform height in the layer with `exp(−x²/2)`, or, in the base layer, replaced
    /// by a draw from the tail beyond `r` (Marsaglia 1964: `a = −ln U₁/r`, `b = −ln U₂`, accepted
    /// when `2b > a²`, giving `r + a`).
    pub fn normal(&mut self, z: &Ziggurat) -> f64 {
        loop {
            let bits = self.next_u64();
            let i = (bits & 127) as usize;
            let u = ((bits >> 11) as f64 + 0.5) * (2.0 / (1u64 << 53) as f64) - 1.0;
            let x = u * z.x[i];
            if x.abs() < z.x[i + 1] {
                return x;
            }
            if i == 0 {
                loop {
                    let a = -self.uniform().ln() / ZIGGURAT_R;
                    let b = -self.uniform().ln();
                    if 2.0 * b > a * a {
                        return if u < 0.0 { -(ZIGGURAT_R + a) } else { ZIGGURAT_R + a };
                    }
                }
            }
            let y = z.f[i] + self.uniform() * (z.f[i + 1] - z.f[i]);
            if y < (-0.5 * x * x).exp() {
                return x;
            }
        }
    }

    /// Poisson variate of mean `mu` (≥ 0, finite) for means that are mostly tiny: a draw
    /// `u ≤ 1 − μ ≤ e^{−μ}` is 0 without evaluating the exponential (exact: the same inversion
    /// as [`CounterRng::poisson`]); otherwise [`CounterRng::poisson`]'s rule.
    pub fn poisson_mostly_small(&mut self, mu: f64) -> u64 {
        if !(mu > 0.0) {
            return 0;
        }
        if mu >= 10.0 {
            return self.poisson(mu);
        }
        let u = self.uniform();
        if u <= 1.0 - mu {
            return 0;
        }
        inversion(u, mu)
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
            return inversion(self.uniform(), lambda);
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

/// The smallest `k` with `F(k) ≥ u` for the Poisson law of mean `lambda < 10`, accumulating
/// `p(k) = p(k−1)·λ/k` from `p(0) = e^{−λ}`.
fn inversion(u: f64, lambda: f64) -> u64 {
    let mut p = (-lambda).exp();
    let mut cdf = p;
    let mut k = 0u64;
    // The tail beyond 100 has probability < 1e-60 for λ < 10; the cap only guards rounding of
    // the accumulated CDF.
    while u > cdf && k < 100 {
        k += 1;
        p *= lambda * RECIPROCALS[k as usize];
        cdf += p;
    }
    k
}

/// Largest mean a [`PoissonTable`] accepts (its CDF then needs at most 60 entries).
pub const POISSON_TABLE_MAX_MEAN: f64 = 10.0;

/// Inversion sampling of one fixed Poisson law of mean `λ < 10` from a table: the CDF
/// `F(0..=K)` (accumulated as in [`CounterRng::poisson`], `K` where `1 − F < 10⁻¹⁷` or 100) and a
/// guide `g[m]` = the smallest `k` with `F(k) ≥ m/G` (`G` = 64), so the search for the smallest
/// `k` with `F(k) ≥ u` starts at `g[⌊u·G⌋]` and takes about one step.
#[derive(Debug, Clone)]
pub struct PoissonTable {
    cdf: Vec<f64>,
    guide: [u32; 64],
}

impl PoissonTable {
    /// The table of mean `lambda`, or `None` unless `0 ≤ lambda < POISSON_TABLE_MAX_MEAN`.
    pub fn new(lambda: f64) -> Option<Self> {
        if !(lambda >= 0.0 && lambda < POISSON_TABLE_MAX_MEAN) {
            return None;
        }
        let mut p = (-lambda).exp();
        let mut cdf = vec![p];
        let mut k = 0usize;
        while 1.0 - cdf[k] > 1e-17 && k < 100 {
            k += 1;
            p *= lambda * RECIPROCALS[k];
            cdf.push(cdf[k - 1] + p);
        }
        let mut guide = [0u32; 64];
        let mut k = 0usize;
        for (m, g) in guide.iter_mut().enumerate() {
            while k + 1 < cdf.len() && cdf[k] < m as f64 / 64.0 {
                k += 1;
            }
            *g = k as u32;
        }
        Some(Self { cdf, guide })
    }

    /// The smallest `k` with `F(k) ≥ u` for one uniform draw of `rng` (the last entry when
    /// rounding left `F(K) < u`).
    #[inline]
    pub fn sample(&self, rng: &mut CounterRng) -> u64 {
        let u = rng.uniform();
        let mut k = self.guide[((u * 64.0) as usize).min(63)] as usize;
        while u > self.cdf[k] && k + 1 < self.cdf.len() {
            k += 1;
        }
        k as u64
    }
}

/// Edge of the base layer of the 128-layer normal ziggurat (Marsaglia & Tsang 2000).
pub const ZIGGURAT_R: f64 = 3.442619855899;
/// Area of each layer of the 128-layer normal ziggurat (for `f(x) = exp(−x²/2)`).
pub const ZIGGURAT_V: f64 = 9.91256303526217e-3;

/// Tables of the 128-layer ziggurat of `f(x) = exp(−x²/2)`: layer edges `X₀ = v/f(r)` (the
/// base strip's width, tail included), `X₁ = r`, `X_{i+1} = f⁻¹(v/X_i + f(X_i))`, `X₁₂₈ = 0`,
/// and `f_i = f(X_i)`; layer `i ≥ 1` is the rectangle `[0, X_i] × [f_i, f_{i+1}]`, every layer
/// (and the base strip `[0, X₀] × [0, f(r)]`) of area `v`.
#[derive(Debug, Clone)]
pub struct Ziggurat {
    x: [f64; 129],
    f: [f64; 129],
}

impl Default for Ziggurat {
    fn default() -> Self {
        Self::new()
    }
}

impl Ziggurat {
    /// Builds the tables described on the type: layer edges `X_i` and heights `f_i` of the 128
    /// layers.
    pub fn new() -> Self {
        let f = |x: f64| (-0.5 * x * x).exp();
        let mut x = [0.0; 129];
        x[0] = ZIGGURAT_V / f(ZIGGURAT_R);
        x[1] = ZIGGURAT_R;
        for i in 1..127 {
            x[i + 1] = (-2.0 * (ZIGGURAT_V / x[i] + f(x[i])).ln()).sqrt();
        }
        x[128] = 0.0;
        Self { x, f: x.map(f) }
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
        let z = Ziggurat::new();
        let n = 200_000u64;
        let (mut s, mut s2) = (0.0, 0.0);
        for c in 0..n {
            let x = CounterRng::new(1, c).normal(&z);
            s += x;
            s2 += x * x;
        }
        let mean = s / n as f64;
        let var = s2 / n as f64 - mean * mean;
        assert!(mean.abs() < 6.0 / (n as f64).sqrt());
        assert!((var - 1.0).abs() < 6.0 * (2.0 / n as f64).sqrt());
    }

    /// The layers close: the top one, `[0, X₁₂₇] × [f(X₁₂₇), 1]`, has the area `v` of the others.
    #[test]
    fn ziggurat_layers_close() {
        let z = Ziggurat::new();
        let top = z.x[127] * (1.0 - z.f[127]);
        assert!((top / ZIGGURAT_V - 1.0).abs() < 1e-6, "top layer area {top}");
        assert!(z.x.windows(2).all(|w| w[0] > w[1]));
    }

    /// Tail and body probabilities of the normal law against the exact values
    /// `P(|X| > 1) = 0.31731050786`, `P(|X| > 2) = 0.04550026390`, `P(|X| > 3) = 0.00269979606`,
    /// `P(|X| > 3.5) = 0.00046525816` (the last beyond the base layer's edge r = 3.44: the tail
    /// sampler), `P(0 < X < 0.5) = 0.19146246127`, at 6 standard errors.
    #[test]
    fn normal_probabilities() {
        let z = Ziggurat::new();
        let n = 2_000_000u64;
        let mut hits = [0u64; 5];
        for c in 0..n {
            let x = CounterRng::new(3, c).normal(&z);
            for (h, t) in hits.iter_mut().zip([1.0, 2.0, 3.0, 3.5]) {
                if x.abs() > t {
                    *h += 1;
                }
            }
            if x > 0.0 && x < 0.5 {
                hits[4] += 1;
            }
        }
        for (h, p) in hits.iter().zip([0.31731050786, 0.04550026390, 0.00269979606, 0.00046525816, 0.19146246127]) {
            let se = (p * (1.0 - p) / n as f64).sqrt();
            let found = *h as f64 / n as f64;
            assert!((found - p).abs() < 6.0 * se, "expected {p}, found {found}");
        }
    }

    /// The table's variates follow the pmf `e^{−λ} λ^k / k!` (every k up to 12, λ = 5 and
    /// 0.3), and the mostly-small sampler that of its mean (λ = 0.02, 0.7, 4, 25).
    #[test]
    fn poisson_table_and_small_mean_pmfs() {
        let n = 400_000u64;
        let check = |lambda: f64, draw: &dyn Fn(u64) -> u64| {
            let mut hist = [0u64; 13];
            for c in 0..n {
                let k = draw(c);
                if k < 13 {
                    hist[k as usize] += 1;
                }
            }
            for k in 0..13 {
                let p = (-lambda + k as f64 * lambda.ln() - ln_factorial(k as f64)).exp();
                let se = (p * (1.0 - p) / n as f64).sqrt().max(1e-9);
                let found = hist[k] as f64 / n as f64;
                assert!((found - p).abs() < 6.0 * se + 1e-6, "λ = {lambda}, k = {k}: expected {p}, found {found}");
            }
        };
        for lambda in [5.0, 0.3] {
            let table = PoissonTable::new(lambda).unwrap();
            check(lambda, &|c| table.sample(&mut CounterRng::new(8, c)));
        }
        for lambda in [0.02, 0.7, 4.0, 25.0] {
            check(lambda, &|c| CounterRng::new(9, c).poisson_mostly_small(lambda));
        }
        assert!(PoissonTable::new(10.0).is_none() && PoissonTable::new(-1.0).is_none());
    }
}
