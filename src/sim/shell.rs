//! The rigid shell of SN §B.2.2 (eq. 15–17): an axis-aligned ellipsoid
//! `Σ ((x_i − c_i)/a_i)² ≤ 1` with stiffness κ. A vertex outside it pays the penalty
//! `κ/2 · |x − x_S(x)|²`, `x_S` its orthogonal projection on the ellipsoid (eq. 16), whose
//! gradient `κ (x − x_S)` is the elastic force of eq. 15 (directed along the shell normal at
//! `x_S`). Eq. 15 as printed multiplies the squared distance by the normal; we use the energy of
//! eq. 16 and its exact gradient, so the descent minimises a consistent energy.

use crate::core::vector::*;

/// An axis-aligned ellipsoid with centre `centre` and semi-axes `semi_axes` (all > 0).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ellipsoid {
    /// Centre `(x, y, z)`.
    pub centre: [f64; 3],
    /// Semi-axes along x, y, z, each > 0.
    pub semi_axes: [f64; 3],
}

/// Default κ for scenes, in units of the mean tension: at equilibrium a vertex sits outside
/// by about `p A_α / κ` (its share of the pressure force over κ), ≈ 1e-3 cell radii at the
/// default resolution; stiffer shells slow the descent (condition number ∝ κ).
pub const DEFAULT_SHELL_STIFFNESS: f64 = 30.0;

/// A rigid shell: the ellipsoid and its stiffness κ (energy per squared length per vertex).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Shell {
    /// The ellipsoid the cells are held in.
    pub ellipsoid: Ellipsoid,
    /// Penalty stiffness κ, energy per squared length per vertex, > 0 (default
    /// [`DEFAULT_SHELL_STIFFNESS`]).
    pub stiffness: f64,
}

impl Ellipsoid {
    /// `Σ ((x_i − c_i)/a_i)² − 1`: negative inside, zero on the surface, positive outside.
    pub fn level(&self, x: [f64; 3]) -> f64 {
        (0..3).map(|i| ((x[i] - self.centre[i]) / self.semi_axes[i]).powi(2)).sum::<f64>() - 1.0
    }

    /// Whether `x` is inside or on the ellipsoid.
    pub fn contains(&self, x: [f64; 3]) -> bool {
        self.level(x) <= 0.0
    }

    /// Closest point of the ellipsoid surface to an outside point `x` (for an inside point,
    /// `x` itself is returned: the penalty only acts outside). The closest point is
    /// `y_i = a_i² z_i / (a_i² + t)` (z = x − c) with `t > 0` the root of
    /// `f(t) = Σ (a_i z_i / (a_i² + t))² − 1`; `f` is decreasing and convex on `t ≥ 0`, so Newton
    /// from `t = 0` converges monotonically.
    pub fn project_outside(&self, x: [f64; 3]) -> [f64; 3] {
        if self.contains(x) {
            return x;
        }
        let z = sub(x, self.centre);
        let a2 = self.semi_axes.map(|a| a * a);
        let mut t = 0.0f64;
        for _ in 0..100 {
            let mut f = -1.0;
            let mut df = 0.0;
            for i in 0..3 {
                let q = self.semi_axes[i] * z[i] / (a2[i] + t);
                f += q * q;
                df -= 2.0 * q * q / (a2[i] + t);
            }
            if df >= 0.0 {
                break;
            }
            let step = f / df;
            t -= step;
            if step.abs() <= 1e-15 * (1.0 + t.abs()) {
                break;
            }
        }
        let y = [0, 1, 2].map(|i| a2[i] * z[i] / (a2[i] + t));
        add(self.centre, y)
    }

    /// Distance from `x` to the ellipsoid when outside, 0 inside.
    pub fn outside_distance(&self, x: [f64; 3]) -> f64 {
        norm(sub(x, self.project_outside(x)))
    }

    /// Volume `4/3 π a b c`.
    pub fn volume(&self) -> f64 {
        4.0 / 3.0 * std::f64::consts::PI * self.semi_axes.iter().product::<f64>()
    }
}

impl Shell {
    /// Penalty energy `κ/2 d²` of one vertex and its gradient `κ (x − x_S)` (zero inside).
    #[inline]
    pub fn penalty(&self, x: [f64; 3]) -> (f64, [f64; 3]) {
        if self.ellipsoid.contains(x) {
            return (0.0, [0.0; 3]);
        }
        let d = sub(x, self.ellipsoid.project_outside(x));
        (0.5 * self.stiffness * dot(d, d), scale(d, self.stiffness))
    }

    /// Checks that the shell is well formed.
    pub fn check(&self) -> Result<(), super::SimError> {
        let e = &self.ellipsoid;
        if !e.semi_axes.iter().all(|a| a.is_finite() && *a > 0.0) {
            return Err(super::SimError::Shell(format!("semi-axes {:?} must be finite and > 0", e.semi_axes)));
        }
        if !e.centre.iter().all(|c| c.is_finite()) {
            return Err(super::SimError::Shell(format!("centre {:?} must be finite", e.centre)));
        }
        if !(self.stiffness.is_finite() && self.stiffness > 0.0) {
            return Err(super::SimError::Shell(format!("stiffness {} must be finite and > 0", self.stiffness)));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The projection lies on the ellipsoid and `x − x_S` is along the surface normal there.
    #[test]
    fn projection_is_orthogonal() {
        let e = Ellipsoid { centre: [0.5, -1.0, 2.0], semi_axes: [3.0, 1.0, 2.0] };
        for x in [[5.0, 0.3, 2.2], [0.5, 3.0, 2.0], [-4.0, -3.0, 6.0], [0.6, -1.0, 4.5]] {
            let y = e.project_outside(x);
            assert!(e.level(y).abs() < 1e-12);
            let n = [0, 1, 2].map(|i| (y[i] - e.centre[i]) / (e.semi_axes[i] * e.semi_axes[i]));
            let d = sub(x, y);
            assert!(norm(cross(normalize(n), normalize(d))) < 1e-9);
            assert!(dot(n, d) > 0.0);
        }
        let inside = [0.5, -1.0, 2.5];
        assert_eq!(e.project_outside(inside), inside);
        assert_eq!(Shell { ellipsoid: e, stiffness: 10.0 }.penalty(inside).0, 0.0);
    }
}
