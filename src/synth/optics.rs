//! Image formation: Gaussian point-spread function convolution in Fourier space, then camera
//! noise (Poisson shot noise plus Gaussian read noise), deterministic for a seed; 16-bit output.
//!
//! **PSF.** The PSF is the sampled Gaussian `h(m) = exp(−m² h_a²/(2σ_a²))` on each axis `a`
//! (`m` integer offset, `h_a` the voxel spacing, `σ_a` physical), truncated at
//! `|m| ≤ R_a = ⌈4σ_a/h_a⌉` and normalised to unit sum per axis; the 3D PSF is the product of the
//! three. Its discrete Fourier transform is therefore the product of the three 1D transforms,
//! and the 3D product in Fourier space factorises into three passes of 1D transforms — which is
//! how it is computed (`realfft` real-to-complex transforms of every line, multiplied by the
//! transformed kernel, transformed back): the same result as a 3D FFT product at the memory cost
//! of one line per worker. Each line is zero-padded to a length `L ≥ n + R` with small prime
//! factors, which makes the circular convolution equal the linear one on the image (no wrap):
//! the image is treated as 0 outside its box, as fluorescence beyond a margin is.
//!
//! **Noise.** With the blurred image `b` and its maximum `b_max`, the expected photon count at a
//! voxel is `λ = photons · b/b_max + background`; the recorded value is
//! `offset + Poisson(λ) + read_noise · N(0, 1)` (camera units, gain 1). Random numbers come from
//! [`super::rng::CounterRng`], one stream per voxel, so the output is a pure function of the
//! image, the parameters and the seed. Since a sum of independent Poisson variates is Poisson
//! with the summed mean, the count is drawn as `Poisson(background) + Poisson(photons·b/b_max)`
//! when the background is below 10: the first from one precomputed table, the second mostly 0
//! without evaluating an exponential (far from membranes `b ≈ 0`). [`to_u16`] rounds and
//! clamps to `0..=65535`.

use super::lines::map_lines;
use super::rng::{CounterRng, PoissonTable, Ziggurat};
use super::{Image3, SynthError, check_memory, check_spacing};
use rayon::prelude::*;
use realfft::RealFftPlanner;
use realfft::num_complex::Complex;
use std::sync::Arc;

/// Truncation radius of the Gaussian kernel, in standard deviations.
pub(crate) const TRUNCATE: f64 = 4.0;

/// Microscope and camera parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct OpticsSpec {
    /// Standard deviation of the Gaussian PSF per axis `(σ_z, σ_y, σ_x)`, physical units, each
    /// finite and > 0. Default `(2, 1, 1)`: the axial blur of a confocal microscope is about
    /// twice the lateral one.
    pub psf_sigma: [f64; 3],
    /// Expected photon count at the brightest voxel of the blurred image (finite, > 0).
    /// Default 200.
    pub photons: f64,
    /// Expected background photons at every voxel (finite, ≥ 0). Default 5.
    pub background: f64,
    /// Standard deviation of the Gaussian read noise, camera units (finite, ≥ 0). Default 2.
    pub read_noise: f64,
    /// Camera baseline added to every voxel, so read noise is not clipped at 0 (finite, ≥ 0).
    /// Default 100.
    pub offset: f64,
    /// Seed of the noise streams. Default 0.
    pub seed: u64,
    /// Largest number of bytes the blur may allocate beyond the image (default
    /// [`super::DEFAULT_MEMORY_LIMIT`]).
    pub memory_limit: u64,
}

impl Default for OpticsSpec {
    fn default() -> Self {
        Self {
            psf_sigma: [2.0, 1.0, 1.0],
            photons: 200.0,
            background: 5.0,
            read_noise: 2.0,
            offset: 100.0,
            seed: 0,
            memory_limit: super::DEFAULT_MEMORY_LIMIT,
        }
    }
}

impl OpticsSpec {
    /// Checks every parameter (see the field documentation for what is accepted).
    pub fn validate(&self) -> Result<(), SynthError> {
        check_sigma(self.psf_sigma)?;
        let checks: [(&'static str, f64, bool, &'static str); 4] = [
            ("photons", self.photons, self.photons > 0.0, "the photon count must be a finite number > 0"),
            (
                "background",
                self.background,
                self.background >= 0.0,
                "the background must be a finite number ≥ 0 (photons)",
            ),
            (
                "read noise",
                self.read_noise,
                self.read_noise >= 0.0,
                "the read noise must be a finite number ≥ 0 (camera units)",
            ),
            ("offset", self.offset, self.offset >= 0.0, "the offset must be a finite number ≥ 0 (camera units)"),
        ];
        for (name, value, ok, accepted) in checks {
            if !(ok && value.is_finite()) {
                return Err(SynthError::InvalidParameter { name, value, accepted });
            }
        }
        Ok(())
    }
}

fn check_sigma(sigma: [f64; 3]) -> Result<(), SynthError> {
    if sigma.iter().all(|s| s.is_finite() && *s > 0.0) { Ok(()) } else { Err(SynthError::InvalidPsfSigma { sigma }) }
}

/// Refuses a Gaussian of σ `sigma_voxels` (per axis `(z, y, x)`, in voxels) wider than an image
/// of `shape`: along every axis longer than one voxel, `σ ≤ n` voxels. (A wider kernel blurs the
/// image to a constant, and its truncated kernel of ~8σ taps grows without bound.)
pub(crate) fn check_width(what: &'static str, sigma_voxels: [f64; 3], shape: [usize; 3], accepted: &'static str) -> Result<(), SynthError> {
    for (axis, name) in [(0, "z"), (1, "y"), (2, "x")] {
        let (s, n) = (sigma_voxels[axis], shape[axis]);
        if n > 1 && !(s <= n as f64) {
            return Err(SynthError::WiderThanImage { what, axis: name, sigma_voxels: s, length: n, accepted });
        }
    }
    Ok(())
}

impl OpticsSpec {
    /// [`OpticsSpec::validate`], and the PSF no wider than an image of `shape` and `spacing`
    /// (`σ/spacing ≤ n` voxels along every axis longer than one voxel). [`apply_optics`] checks
    /// this; callers check it before rasterising to refuse the work before it starts.
    pub fn validate_for(&self, shape: [usize; 3], spacing: [f64; 3]) -> Result<(), SynthError> {
        self.validate()?;
        check_spacing(spacing)?;
        let voxels = [0, 1, 2].map(|a| self.psf_sigma[a] / spacing[a]);
        check_width("the PSF", voxels, shape, "--psf-sigma is in mesh units: σ/spacing voxels")
    }
}

/// Blurs `image` by the PSF of `spec.psf_sigma`, then adds noise ([`add_noise`]). The values
/// become camera units (float); [`to_u16`] makes the 16-bit stack. All parameters are checked
/// first; on error the image is unchanged.
pub fn apply_optics(image: &mut Image3<f32>, spec: &OpticsSpec) -> Result<(), SynthError> {
    spec.validate_for(image.shape, image.spacing)?;
    gaussian_blur(image, spec.psf_sigma, spec.memory_limit)?;
    add_noise(image, spec)
}

/// Convolves `image` in place with the truncated, normalised sampled Gaussian of standard
/// deviations `sigma = (σ_z, σ_y, σ_x)` (physical units) with zero boundary — in Fourier space,
/// axis by axis (see the module documentation). Refuses a σ that is not finite and > 0, and a
/// blur whose temporary buffers would exceed `memory_limit` bytes.
pub fn gaussian_blur(image: &mut Image3<f32>, sigma: [f64; 3], memory_limit: u64) -> Result<(), SynthError> {
    check_sigma(sigma)?;
    check_spacing(image.spacing)?;
    let expected = image.shape.iter().map(|&n| n as u128).product::<u128>();
    if expected != image.data.len() as u128 {
        return Err(SynthError::ShapeMismatch { len: image.data.len(), shape: image.shape, expected });
    }
    // The z pass holds one f64 copy of the volume.
    check_memory("blur buffer", image.shape.map(|n| n as u128), 8, memory_limit)?;
    if let Some(index) = image.data.iter().position(|v| !v.is_finite()) {
        return Err(SynthError::NonFiniteIntensity { index });
    }
    for axis in 0..3 {
        let n = image.shape[axis];
        let s = sigma[axis] / image.spacing[axis];
        let kernel = gaussian_kernel(s);
        let radius = kernel.len() / 2;
        let len = fft_length(n + radius);
        let mut planner = RealFftPlanner::<f64>::new();
        let forward = planner.plan_fft_forward(len);
        let inverse = planner.plan_fft_inverse(len);
        // Kernel spectrum: the kernel wrapped around index 0 of a length-L signal.
        let mut wrapped = vec![0.0f64; len];
        for (m, &h) in kernel.iter().enumerate() {
            let offset = m as isize - radius as isize;
            wrapped[offset.rem_euclid(len as isize) as usize] += h;
        }
        let mut spectrum = forward.make_output_vec();
        forward.process(&mut wrapped, &mut spectrum).map_err(|_| fft_failure())?;
        let scale = 1.0 / len as f64;
        let spectrum: Arc<Vec<Complex<f64>>> = Arc::new(spectrum.iter().map(|c| c * scale).collect());
        let (fwd, inv) = (forward.clone(), inverse.clone());
        map_lines(
            &mut image.data,
            image.shape,
            axis,
            || (fwd.make_input_vec(), fwd.make_output_vec(), fwd.make_scratch_vec(), inv.make_scratch_vec()),
            |(buf, freq, scratch_f, scratch_i), line| {
                // A blank line stays blank (exactly: the transforms of 0 are 0).
                if line.iter().all(|&v| v == 0.0) {
                    return false;
                }
                buf[..n].copy_from_slice(line);
                buf[n..].fill(0.0);
                // Lengths are fixed by construction, so the transforms cannot fail.
                let _ = fwd.process_with_scratch(buf, freq, scratch_f);
                for (f, h) in freq.iter_mut().zip(spectrum.iter()) {
                    *f *= h;
                }
                // The inverse of a real signal's spectrum needs exactly real end bins.
                freq[0].im = 0.0;
                if len % 2 == 0 {
                    freq[len / 2].im = 0.0;
                }
                let _ = inv.process_with_scratch(freq, buf, scratch_i);
                line.copy_from_slice(&buf[..n]);
                true
            },
        );
    }
    Ok(())
}

fn fft_failure() -> SynthError {
    SynthError::InvalidParameter { name: "FFT length", value: f64::NAN, accepted: "internal FFT buffer sizes" }
}

/// The sampled Gaussian of standard deviation `s` voxels on `−R..=R`, `R = ⌈4s⌉ ≥ 1`, unit sum.
pub fn gaussian_kernel(s: f64) -> Vec<f64> {
    let radius = ((TRUNCATE * s).ceil() as usize).max(1);
    let mut k: Vec<f64> = (0..=2 * radius)
        .map(|m| {
            let d = m as f64 - radius as f64;
            (-d * d / (2.0 * s * s)).exp()
        })
        .collect();
    let sum: f64 = k.iter().sum();
    for v in &mut k {
        *v /= sum;
    }
    k
}

/// The smallest length ≥ `n` whose prime factors are 2, 3, 5 and 7 (fast FFT sizes).
pub(crate) fn fft_length(n: usize) -> usize {
    let mut m = n.max(1);
    loop {
        let mut r = m;
        for p in [2, 3, 5, 7] {
            while r % p == 0 {
                r /= p;
            }
        }
        if r == 1 {
            return m;
        }
        m += 1;
    }
}

/// Replaces every value `b` by `offset + Poisson(photons · b/b_max + background) +
/// read_noise · N(0, 1)` (see the module documentation); negative blurred values (FFT rounding)
/// count as 0. A blank image (`b_max ≤ 0`) gets background only. Deterministic for
/// `spec.seed`: voxel `n` draws from stream `n`.
pub fn add_noise(image: &mut Image3<f32>, spec: &OpticsSpec) -> Result<(), SynthError> {
    spec.validate()?;
    if let Some(index) = image.data.iter().position(|v| !v.is_finite()) {
        return Err(SynthError::NonFiniteIntensity { index });
    }
    let peak = image.data.par_iter().cloned().reduce(|| 0.0f32, f32::max) as f64;
    let gain = if peak > 0.0 { spec.photons / peak } else { 0.0 };
    let background = PoissonTable::new(spec.background);
    let ziggurat = Ziggurat::new();
    const CHUNK: usize = 1 << 14;
    image.data.par_chunks_mut(CHUNK).enumerate().for_each(|(c, chunk)| {
        for (m, v) in chunk.iter_mut().enumerate() {
            let n = (c * CHUNK + m) as u64;
            let mut rng = CounterRng::new(spec.seed, n);
            let signal = gain * (*v as f64).max(0.0);
            let counts = match &background {
                Some(table) => table.sample(&mut rng) + rng.poisson_mostly_small(signal),
                None => rng.poisson(signal + spec.background),
            } as f64;
            let read = if spec.read_noise > 0.0 { spec.read_noise * rng.normal(&ziggurat) } else { 0.0 };
            *v = (spec.offset + counts + read) as f32;
        }
    });
    Ok(())
}

/// The 16-bit stack of a camera image: each value rounded to the nearest integer and clamped to
/// `0..=65535`; shape and spacing kept.
pub fn to_u16(image: &Image3<f32>) -> Image3<u16> {
    let data =
        image.data.par_iter().map(|&v| if v.is_nan() { 0 } else { v.round().clamp(0.0, 65535.0) as u16 }).collect();
    Image3 { data, shape: image.shape, spacing: image.spacing }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fft_lengths_are_smooth_and_minimal() {
        assert_eq!(fft_length(1), 1);
        assert_eq!(fft_length(11), 12);
        assert_eq!(fft_length(263), 270);
        assert_eq!(fft_length(17), 18);
    }

    #[test]
    fn kernel_is_normalised_and_symmetric() {
        for s in [0.05, 0.7, 2.3] {
            let k = gaussian_kernel(s);
            assert!((k.iter().sum::<f64>() - 1.0).abs() < 1e-14);
            for m in 0..k.len() {
                assert_eq!(k[m], k[k.len() - 1 - m]);
            }
        }
    }
}
