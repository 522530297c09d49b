//! Exact orientation and in-sphere predicates — a floating-point filter (Shewchuk's stage-A
//! error bound) in front of an exact fallback chosen per input ([`Exact`]: integer, fixed-point
//! or `robust`'s adaptive arithmetic) — and the symbolic perturbation that turns the in-sphere
//! test into a strict decision on cospherical input.
//!
//! Sign conventions (those of `robust`):
//! - [`orient3d`]`(a, b, c, d) > 0` when `d` lies below the plane `abc`, i.e. on the side opposite
//!   to the normal `(b − a) × (c − a)`. A tetrahedron `(a, b, c, d)` with `orient3d > 0` is called
//!   *positively oriented*; its face `(a, b, c)` is then wound with the outward normal.
//! - [`insphere`]`(a, b, c, d, e) > 0` when `e` is strictly inside the sphere through the
//!   positively oriented `a, b, c, d`.
//!
//! # Symbolic perturbation
//! The in-sphere test is the sign of the 5 × 5 determinant with rows `(x, y, z, |x|², 1)`. We
//! perturb the lifted coordinate of point `i` to `|x_i|² + ε^(N − i)` for an infinitesimal
//! `ε > 0` (point indices `i < N`), which is a regular triangulation with infinitesimal weights.
//! The determinant is linear in the lifted column, so the perturbed value is
//! `D + Σ_k ε^(N − i_k) · C_k`, where `C_k` is the cofactor of row `k`:
//! `C_k = orient3d(the tetrahedron with its k-th point replaced by e)` for the four tetrahedron
//! points and `C_e = −orient3d(a, b, c, d)` for the query point. When `D = 0` the sign is that of
//! the non-zero `C_k` whose point has the **largest index**. Since `orient3d(a, b, c, d) ≠ 0` for
//! a real tetrahedron, such a term always exists, so the perturbed test never returns "on".

use robust::Coord3D;

/// A point in 3D, `[x, y, z]`.
pub type Point = [f64; 3];

#[inline(always)]
fn coord(p: &Point) -> Coord3D<f64> {
    Coord3D { x: p[0], y: p[1], z: p[2] }
}

const EPSILON: f64 = f64::EPSILON * 0.5;
/// Shewchuk's stage-A error bound for orient3d: `(7 + 56ε)ε`.
const O3D_ERRBOUND_A: f64 = (7.0 + 56.0 * EPSILON) * EPSILON;
/// Shewchuk's stage-A error bound for insphere: `(16 + 224ε)ε`.
const ISP_ERRBOUND_A: f64 = (16.0 + 224.0 * EPSILON) * EPSILON;
/// The error bounds assume no underflow; below this permanent the filter defers to the exact
/// fallback (whose integer modes do not underflow).
const UNDERFLOW_GUARD: f64 = 1e-250;

/// Exact sign of the orientation determinant (see module docs for the convention); the value is
/// an approximation of `det[a − d; b − d; c − d]` with the exact sign.
///
/// The fast floating-point evaluation with Shewchuk's a-priori error bound decides almost every
/// call; only the uncertain ones go to `robust`'s adaptive-precision evaluation.
#[inline(always)]
pub fn orient3d(a: &Point, b: &Point, c: &Point, d: &Point) -> f64 {
    orient3d_k(a, b, c, d, Exact::Adaptive)
}

/// How the predicates settle the cases their floating-point filter cannot.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Exact {
    /// Shewchuk's adaptive-precision arithmetic (`robust`): any finite input.
    Adaptive,
    /// Fixed-width integer arithmetic (`i128`): valid only when every coordinate is an integer
    /// and every coordinate difference is below `2^24` in magnitude (see [`integer_scale`]).
    Integer,
    /// Plain `f64` evaluation, which is exact (every intermediate is an integer below `2^53`)
    /// when every coordinate is an integer and every difference is below [`SMALL_RANGE`]`= 2^9`:
    /// the in-sphere determinant is then below `2^(5·9+7) = 2^52`. No filter is needed.
    SmallInteger,
    /// Fixed-width integer arithmetic (64/128-bit up to 62 bits, else 384/640/1280-bit) on the
    /// coordinates times `2^shift`, which must all be integers of at most `bits ≤ 253`
    /// magnitude bits ([`super::fixed::fixed_shift`]).
    FixedPoint {
        /// The coordinates are multiplied by `2^shift` to make them integers.
        shift: i32,
        /// Magnitude bits of the largest scaled coordinate (≤ 253): picks the integer width.
        bits: i32,
    },
}

/// Coordinate differences must stay below this for [`Exact::SmallInteger`].
pub const SMALL_RANGE: f64 = 512.0;

/// The exact mode for `points` and the power-of-two factor that makes them integers
/// ([`integer_scale`]); for other points `FixedPoint` with factor 1 when their binary exponent
/// range allows it, else `Adaptive`.
pub fn exact_mode(points: &[Point]) -> (Exact, f64) {
    let Some(scale) = integer_scale(points) else {
        return match super::fixed::fixed_shift(points) {
            Some((shift, bits)) => (Exact::FixedPoint { shift, bits }, 1.0),
            None => (Exact::Adaptive, 1.0),
        };
    };
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for p in points {
        for k in 0..3 {
            lo[k] = lo[k].min(p[k] * scale);
            hi[k] = hi[k].max(p[k] * scale);
        }
    }
    if (0..3).all(|k| hi[k] - lo[k] < SMALL_RANGE) {
        (Exact::SmallInteger, scale)
    } else {
        (Exact::Integer, scale)
    }
}

/// Coordinate differences must stay below this for [`Exact::Integer`]: the in-sphere
/// determinant is then below `2^(5·24+7) = 2^127`.
pub const INTEGER_RANGE: f64 = (1u64 << 24) as f64;

/// If all coordinates become integers after multiplying by one power of two `2^s` (`s ≥ 0`),
/// with every scaled coordinate below `2^52` in magnitude and every axis range below
/// [`INTEGER_RANGE`], returns that factor. Scaling by a power of two is exact and preserves
/// every predicate sign, so the scaled points can use [`Exact::Integer`].
pub fn integer_scale(points: &[Point]) -> Option<f64> {
    // Fractional bits of x: x = m·2^e with m odd ⇒ max(0, −e).
    let frac_bits = |x: f64| -> Option<i32> {
        if x == 0.0 {
            return Some(0);
        }
        let bits = x.to_bits();
        let biased = ((bits >> 52) & 0x7ff) as i32;
        if biased == 0 {
            return None; // subnormal
        }
        let mantissa = (bits & ((1u64 << 52) - 1)) | (1u64 << 52);
        let e = biased - 1075 + mantissa.trailing_zeros() as i32;
        Some((-e).max(0))
    };
    let mut s = 0;
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for p in points {
        for k in 0..3 {
            s = s.max(frac_bits(p[k])?);
            if s > 60 {
                return None;
            }
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    }
    let scale = (2.0f64).powi(s);
    let fits = (0..3).all(|k| {
        (hi[k] - lo[k]) * scale < INTEGER_RANGE
            && (hi[k] * scale).abs() < (1u64 << 52) as f64
            && (lo[k] * scale).abs() < (1u64 << 52) as f64
    });
    fits.then_some(scale)
}

/// [`orient3d`] with a choice of exact fallback.
#[inline(always)]
pub fn orient3d_k(a: &Point, b: &Point, c: &Point, d: &Point, exact: Exact) -> f64 {
    let adx = a[0] - d[0];
    let bdx = b[0] - d[0];
    let cdx = c[0] - d[0];
    let ady = a[1] - d[1];
    let bdy = b[1] - d[1];
    let cdy = c[1] - d[1];
    let adz = a[2] - d[2];
    let bdz = b[2] - d[2];
    let cdz = c[2] - d[2];
    let bdxcdy = bdx * cdy;
    let cdxbdy = cdx * bdy;
    let cdxady = cdx * ady;
    let adxcdy = adx * cdy;
    let adxbdy = adx * bdy;
    let bdxady = bdx * ady;
    let det = adz * (bdxcdy - cdxbdy) + bdz * (cdxady - adxcdy) + cdz * (adxbdy - bdxady);
    if exact == Exact::SmallInteger {
        return det;
    }
    let permanent = (bdxcdy.abs() + cdxbdy.abs()) * adz.abs()
        + (cdxady.abs() + adxcdy.abs()) * bdz.abs()
        + (adxbdy.abs() + bdxady.abs()) * cdz.abs();
    let errbound = O3D_ERRBOUND_A * permanent;
    if (det > errbound || -det > errbound) && permanent > UNDERFLOW_GUARD {
        return det;
    }
    match exact {
        Exact::Adaptive => orient3d_slow(a, b, c, d),
        Exact::Integer | Exact::SmallInteger => orient3d_int(a, b, c, d),
        Exact::FixedPoint { shift, bits } => super::fixed::orient3d_fixed(a, b, c, d, shift, bits),
    }
}

/// Exact orient3d of integer points (same expression as the filter, in `i128`).
#[inline(never)]
fn orient3d_int(a: &Point, b: &Point, c: &Point, d: &Point) -> f64 {
    let dif = |p: &Point| [(p[0] - d[0]) as i64 as i128, (p[1] - d[1]) as i64 as i128, (p[2] - d[2]) as i64 as i128];
    let (a, b, c) = (dif(a), dif(b), dif(c));
    let det = a[2] * (b[0] * c[1] - c[0] * b[1]) + b[2] * (c[0] * a[1] - a[0] * c[1])
        + c[2] * (a[0] * b[1] - b[0] * a[1]);
    det.signum() as f64
}

#[cold]
#[inline(never)]
fn orient3d_slow(a: &Point, b: &Point, c: &Point, d: &Point) -> f64 {
    robust::orient3d(coord(a), coord(b), coord(c), coord(d))
}

/// Exact sign of the in-sphere determinant: `> 0` if `e` is strictly inside the sphere through
/// the positively oriented `a, b, c, d`, `< 0` outside, `0` on it.
#[inline(always)]
pub fn insphere(a: &Point, b: &Point, c: &Point, d: &Point, e: &Point) -> f64 {
    insphere_k(a, b, c, d, e, Exact::Adaptive)
}

/// [`insphere`] with a choice of exact fallback.
#[inline(always)]
pub fn insphere_k(a: &Point, b: &Point, c: &Point, d: &Point, e: &Point, exact: Exact) -> f64 {
    let aex = a[0] - e[0];
    let bex = b[0] - e[0];
    let cex = c[0] - e[0];
    let dex = d[0] - e[0];
    let aey = a[1] - e[1];
    let bey = b[1] - e[1];
    let cey = c[1] - e[1];
    let dey = d[1] - e[1];
    let aez = a[2] - e[2];
    let bez = b[2] - e[2];
    let cez = c[2] - e[2];
    let dez = d[2] - e[2];

    let aexbey = aex * bey;
    let bexaey = bex * aey;
    let ab = aexbey - bexaey;
    let bexcey = bex * cey;
    let cexbey = cex * bey;
    let bc = bexcey - cexbey;
    let cexdey = cex * dey;
    let dexcey = dex * cey;
    let cd = cexdey - dexcey;
    let dexaey = dex * aey;
    let aexdey = aex * dey;
    let da = dexaey - aexdey;
    let aexcey = aex * cey;
    let cexaey = cex * aey;
    let ac = aexcey - cexaey;
    let bexdey = bex * dey;
    let dexbey = dex * bey;
    let bd = bexdey - dexbey;

    let abc = aez * bc - bez * ac + cez * ab;
    let bcd = bez * cd - cez * bd + dez * bc;
    let cda = cez * da + dez * ac + aez * cd;
    let dab = dez * ab + aez * bd + bez * da;

    let alift = aex * aex + aey * aey + aez * aez;
    let blift = bex * bex + bey * bey + bez * bez;
    let clift = cex * cex + cey * cey + cez * cez;
    let dlift = dex * dex + dey * dey + dez * dez;

    let det = (dlift * abc - clift * dab) + (blift * cda - alift * bcd);
    if exact == Exact::SmallInteger {
        return det;
    }

    let aezp = aez.abs();
    let bezp = bez.abs();
    let cezp = cez.abs();
    let dezp = dez.abs();
    let aexbeyp = aexbey.abs();
    let bexaeyp = bexaey.abs();
    let bexceyp = bexcey.abs();
    let cexbeyp = cexbey.abs();
    let cexdeyp = cexdey.abs();
    let dexceyp = dexcey.abs();
    let dexaeyp = dexaey.abs();
    let aexdeyp = aexdey.abs();
    let aexceyp = aexcey.abs();
    let cexaeyp = cexaey.abs();
    let bexdeyp = bexdey.abs();
    let dexbeyp = dexbey.abs();
    let permanent = ((cexdeyp + dexceyp) * bezp
        + (dexbeyp + bexdeyp) * cezp
        + (bexceyp + cexbeyp) * dezp)
        * alift
        + ((dexaeyp + aexdeyp) * cezp + (aexceyp + cexaeyp) * dezp + (cexdeyp + dexceyp) * aezp)
            * blift
        + ((aexbeyp + bexaeyp) * dezp + (bexdeyp + dexbeyp) * aezp + (dexaeyp + aexdeyp) * bezp)
            * clift
        + ((bexceyp + cexbeyp) * aezp + (cexaeyp + aexceyp) * bezp + (aexbeyp + bexaeyp) * cezp)
            * dlift;
    let errbound = ISP_ERRBOUND_A * permanent;
    if (det > errbound || -det > errbound) && permanent > UNDERFLOW_GUARD {
        return det;
    }
    match exact {
        Exact::Adaptive => insphere_slow(a, b, c, d, e),
        Exact::Integer | Exact::SmallInteger => insphere_int(a, b, c, d, e),
        Exact::FixedPoint { shift, bits } => super::fixed::insphere_fixed(a, b, c, d, e, shift, bits),
    }
}

/// Exact insphere of integer points with differences below `2^24` (same expression as the
/// filter): 2×2 minors `< 2^49` in `i64`, 3×3 minors `< 2^75` and the result `< 2^127` in `i128`.
#[inline(never)]
fn insphere_int(a: &Point, b: &Point, c: &Point, d: &Point, e: &Point) -> f64 {
    let dif = |p: &Point| [(p[0] - e[0]) as i64, (p[1] - e[1]) as i64, (p[2] - e[2]) as i64];
    let ([aex, aey, aez], [bex, bey, bez], [cex, cey, cez], [dex, dey, dez]) = (dif(a), dif(b), dif(c), dif(d));
    let ab = (aex * bey - bex * aey) as i128;
    let bc = (bex * cey - cex * bey) as i128;
    let cd = (cex * dey - dex * cey) as i128;
    let da = (dex * aey - aex * dey) as i128;
    let ac = (aex * cey - cex * aey) as i128;
    let bd = (bex * dey - dex * bey) as i128;
    let (aez, bez, cez, dez) = (aez as i128, bez as i128, cez as i128, dez as i128);
    let abc = aez * bc - bez * ac + cez * ab;
    let bcd = bez * cd - cez * bd + dez * bc;
    let cda = cez * da + dez * ac + aez * cd;
    let dab = dez * ab + aez * bd + bez * da;
    let lift = |x: i64, y: i64, z: i128| (x * x + y * y) as i128 + z * z;
    let alift = lift(aex, aey, aez);
    let blift = lift(bex, bey, bez);
    let clift = lift(cex, cey, cez);
    let dlift = lift(dex, dey, dez);
    let det = (dlift * abc - clift * dab) + (blift * cda - alift * bcd);
    det.signum() as f64
}

#[cold]
#[inline(never)]
fn insphere_slow(a: &Point, b: &Point, c: &Point, d: &Point, e: &Point) -> f64 {
    robust::insphere(coord(a), coord(b), coord(c), coord(d), coord(e))
}

/// Symbolically perturbed in-sphere test (module docs): `true` if point `e` (index `ie`) is
/// inside the perturbed sphere through the positively oriented tetrahedron `tet` (indices into
/// `points`). Never undecided as long as `orient3d(tet) > 0`.
#[inline(always)]
pub fn insphere_perturbed(points: &[Point], tet: [u32; 4], ie: u32) -> bool {
    insphere_perturbed_k(points, tet, ie, Exact::Adaptive, &[])
}

/// [`insphere_perturbed`] with a choice of exact fallback, on points stored in another order:
/// `original[i]` is the index that sets the perturbation of stored point `i` (empty: `i`).
#[inline(always)]
pub fn insphere_perturbed_k(points: &[Point], tet: [u32; 4], ie: u32, exact: Exact, original: &[u32]) -> bool {
    let p = |i: u32| &points[i as usize];
    let det = insphere_k(p(tet[0]), p(tet[1]), p(tet[2]), p(tet[3]), p(ie), exact);
    if det != 0.0 {
        return det > 0.0;
    }
    perturbed_tie_break(points, tet, ie, exact, original)
}

/// The sign of the leading perturbation term when the in-sphere determinant is exactly zero.
#[cold]
#[inline(never)]
fn perturbed_tie_break(points: &[Point], tet: [u32; 4], ie: u32, exact: Exact, original: &[u32]) -> bool {
    let rank = |i: u32| if original.is_empty() { i } else { original[i as usize] };
    // Rows in decreasing index order: the largest index has the dominant ε-power.
    let mut rows: [(u32, usize); 5] =
        [(rank(tet[0]), 0), (rank(tet[1]), 1), (rank(tet[2]), 2), (rank(tet[3]), 3), (rank(ie), 4)];
    rows.sort_unstable_by(|x, y| y.0.cmp(&x.0));
    for &(_, slot) in &rows {
        let cofactor = if slot == 4 {
            // Raising the query point's lift moves it outside.
            return false;
        } else {
            let mut t = tet;
            t[slot] = ie;
            orient3d_k(p(points, t[0]), p(points, t[1]), p(points, t[2]), p(points, t[3]), exact)
        };
        if cofactor != 0.0 {
            return cofactor > 0.0;
        }
    }
    // Unreachable for a non-flat tetrahedron: the query row's cofactor is −orient3d(tet) ≠ 0.
    false
}

#[inline(always)]
fn p(points: &[Point], i: u32) -> &Point {
    &points[i as usize]
}

/// `true` if the three points are collinear (exactly): all three coordinate-plane projections
/// of the triangle have zero signed area.
pub fn collinear(a: &Point, b: &Point, c: &Point) -> bool {
    use robust::Coord;
    let proj = |p: &Point, i: usize, j: usize| Coord { x: p[i], y: p[j] };
    [(0, 1), (1, 2), (2, 0)]
        .iter()
        .all(|&(i, j)| robust::orient2d(proj(a, i, j), proj(b, i, j), proj(c, i, j)) == 0.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Exact 4×4 determinant of small integers by Laplace expansion (independent of `robust`).
    fn det4(m: [[i128; 4]; 4]) -> i128 {
        let det3 = |r: [[i128; 3]; 3]| {
            r[0][0] * (r[1][1] * r[2][2] - r[1][2] * r[2][1])
                - r[0][1] * (r[1][0] * r[2][2] - r[1][2] * r[2][0])
                + r[0][2] * (r[1][0] * r[2][1] - r[1][1] * r[2][0])
        };
        let mut total = 0;
        for col in 0..4 {
            let mut minor = [[0i128; 3]; 3];
            for r in 1..4 {
                let mut cc = 0;
                for c in 0..4 {
                    if c != col {
                        minor[r - 1][cc] = m[r][c];
                        cc += 1;
                    }
                }
            }
            let sign = if col % 2 == 0 { 1 } else { -1 };
            total += sign * m[0][col] * det3(minor);
        }
        total
    }

    fn det5(m: [[i128; 5]; 5]) -> i128 {
        let mut total = 0;
        for col in 0..5 {
            let mut minor = [[0i128; 4]; 4];
            for r in 1..5 {
                let mut cc = 0;
                for c in 0..5 {
                    if c != col {
                        minor[r - 1][cc] = m[r][c];
                        cc += 1;
                    }
                }
            }
            let sign = if col % 2 == 0 { 1 } else { -1 };
            total += sign * m[0][col] * det4(minor);
        }
        total
    }

    fn int_points(seed: u64, n: usize, range: i64) -> Vec<[i64; 3]> {
        let mut s = seed;
        let mut next = || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s % (range as u64)) as i64
        };
        (0..n).map(|_| [next(), next(), next()]).collect()
    }

    fn to_f(p: [i64; 3]) -> Point {
        [p[0] as f64, p[1] as f64, p[2] as f64]
    }

    /// orient3d sign against the exact integer determinant of rows (a−d, b−d, c−d), with the
    /// sign fixed by robust's documented example (d below the ccw triangle ⇒ positive).
    #[test]
    fn orient3d_matches_exact_integer_determinant() {
        let pts = int_points(7, 4000, 5);
        for q in pts.chunks_exact(4) {
            let m = |i: usize| [q[i][0] - q[3][0], q[i][1] - q[3][1], q[i][2] - q[3][2]];
            let (a, b, c) = (m(0), m(1), m(2));
            let det = a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0])
                + a[2] * (b[0] * c[1] - b[1] * c[0]);
            let got = orient3d(&to_f(q[0]), &to_f(q[1]), &to_f(q[2]), &to_f(q[3]));
            // Reference configuration: a=0, b=x̂, c=ŷ, d=−ẑ has det[a−d; b−d; c−d] = +1 and
            // robust documents it as positive (d below the ccw triangle abc).
            let got_sign = if got > 0.0 { 1 } else if got < 0.0 { -1 } else { 0 };
            assert_eq!(got_sign, det.signum(), "{q:?}");
        }
    }

    /// The perturbed in-sphere decision equals the sign of `D + Σ ε^(N−i) C_i` for ε → 0, with
    /// `D` and every cofactor `C_i` computed as exact integer 5×5 / 4×4 determinants.
    #[test]
    fn perturbed_insphere_matches_integer_expansion() {
        // A 3×3×3 integer grid: massively cospherical.
        let pts_i = int_points(11, 50_000, 3);
        let pts: Vec<Point> = pts_i.iter().map(|&p| to_f(p)).collect();
        let n = pts.len() as u32;
        let mut ties = 0;
        let mut checked = 0;
        for base in (0..n - 5).step_by(5) {
            let tet = [base, base + 1, base + 2, base + 3];
            let e = base + 4;
            let o = orient3d(&pts[tet[0] as usize], &pts[tet[1] as usize], &pts[tet[2] as usize], &pts[tet[3] as usize]);
            if o == 0.0 {
                continue;
            }
            let tet = if o > 0.0 { tet } else { [tet[1], tet[0], tet[2], tet[3]] };
            let ids = [tet[0], tet[1], tet[2], tet[3], e];
            if ids.iter().enumerate().any(|(k, &i)| ids[..k].iter().any(|&j| pts_i[j as usize] == pts_i[i as usize])) {
                continue; // a repeated point is not a valid query (duplicates are merged upstream)
            }
            let row = |i: u32, w_extra: i128| {
                let q = pts_i[i as usize];
                let (x, y, z) = (q[0] as i128, q[1] as i128, q[2] as i128);
                [x, y, z, x * x + y * y + z * z + w_extra, 1]
            };
            let d = det5([row(ids[0], 0), row(ids[1], 0), row(ids[2], 0), row(ids[3], 0), row(ids[4], 0)]);
            // Sign convention of det5 relative to insphere: calibrate with the unit example
            // (e at the centre of a sphere through a positive tet is inside).
            // Sign convention of det5 relative to insphere, calibrated on a positive tet scaled
            // by 4, (0,0,0),(4,0,0),(0,4,0),(0,0,−4), and the interior point (1,1,−1).
            let sign_conv = {
                let r = |x: i128, y: i128, z: i128| [x, y, z, x * x + y * y + z * z, 1];
                det5([r(0, 0, 0), r(4, 0, 0), r(0, 4, 0), r(0, 0, -4), r(1, 1, -1)]).signum()
            };
            let expected = if d != 0 {
                d * sign_conv > 0
            } else {
                ties += 1;
                // Cofactor of row k = derivative of det5 w.r.t. the lift of row k: evaluate as
                // det5 with that lift increased by 1 minus det5 (exact, linear in the lift).
                let mut order: Vec<usize> = (0..5).collect();
                order.sort_by(|&x, &y| ids[y].cmp(&ids[x]));
                let mut decided = None;
                for k in order {
                    let mut rows = [row(ids[0], 0), row(ids[1], 0), row(ids[2], 0), row(ids[3], 0), row(ids[4], 0)];
                    rows[k][3] += 1;
                    let c = det5(rows) - d;
                    if c != 0 {
                        decided = Some(c * sign_conv > 0);
                        break;
                    }
                }
                decided.expect("non-flat tetrahedron always decides")
            };
            assert_eq!(insphere_perturbed(&pts, tet, e), expected, "tet {tet:?} e {e}");
            checked += 1;
        }
        assert!(checked > 5000 && ties > 500, "checked {checked}, ties {ties}");
    }

    /// The i128 fallback agrees with robust's adaptive predicates, on small degenerate integer
    /// sets and on nearly-degenerate ones with differences close to 2^24.
    #[test]
    fn integer_fallback_matches_adaptive() {
        let sign = |x: f64| if x > 0.0 { 1 } else if x < 0.0 { -1 } else { 0 };
        for (range, offset) in [(4i64, 0i64), (512, -300), (1 << 23, 0), (1 << 23, (1 << 50) - (1 << 24))] {
            let mut pts: Vec<Point> = int_points(range as u64, 20_000, range).into_iter().map(|p| {
                [(p[0] + offset) as f64, (p[1] + offset) as f64, (p[2] + offset) as f64]
            }).collect();
            // Exactly cospherical/coplanar quintuples at full range: the 8 corners of a box.
            for k in 0..8 {
                let r = (range - 1) as f64;
                pts.push([(k & 1) as f64 * r + offset as f64, ((k >> 1) & 1) as f64 * r + offset as f64, (k >> 2) as f64 * r + offset as f64]);
            }
            let small = range <= SMALL_RANGE as i64; // values in [0, range): differences < range
            let (mut zeros_o, mut zeros_s) = (0, 0);
            for q in pts.windows(5).step_by(3).chain(pts[pts.len() - 8..].windows(5)) {
                let o_a = orient3d_k(&q[0], &q[1], &q[2], &q[3], Exact::Adaptive);
                let o_i = orient3d_int(&q[0], &q[1], &q[2], &q[3]);
                assert_eq!(sign(o_a), sign(o_i));
                let s_a = insphere_k(&q[0], &q[1], &q[2], &q[3], &q[4], Exact::Adaptive);
                let s_i = insphere_int(&q[0], &q[1], &q[2], &q[3], &q[4]);
                assert_eq!(sign(s_a), sign(s_i));
                if small {
                    let o_s = orient3d_k(&q[0], &q[1], &q[2], &q[3], Exact::SmallInteger);
                    let s_s = insphere_k(&q[0], &q[1], &q[2], &q[3], &q[4], Exact::SmallInteger);
                    assert_eq!((sign(o_a), sign(s_a)), (sign(o_s), sign(s_s)));
                }
                zeros_o += (o_a == 0.0) as usize;
                zeros_s += (s_a == 0.0) as usize;
            }
            assert!(zeros_o > 0 && zeros_s > 0);
        }
    }

    #[test]
    fn integer_scale_detection() {
        assert_eq!(integer_scale(&[[0.25, -3.0, 0.0], [1.5, 2.0, -0.0]]), Some(4.0));
        assert_eq!(integer_scale(&[[0.1, 0.0, 0.0], [1.0, 0.0, 0.0]]), None);
        assert_eq!(integer_scale(&[[0.0, 0.0, 0.0], [INTEGER_RANGE, 0.0, 0.0]]), None);
        assert_eq!(integer_scale(&[[0.0, 0.0, 0.0], [INTEGER_RANGE - 1.0, 0.0, 0.0]]), Some(1.0));
        assert_eq!(integer_scale(&[[1e300, 0.0, 0.0]]), None);
    }

    #[test]
    fn collinear_exact() {
        assert!(collinear(&[0., 0., 0.], &[1., 2., 3.], &[2., 4., 6.]));
        assert!(!collinear(&[0., 0., 0.], &[1., 2., 3.], &[2., 4., 6.000001]));
        assert!(collinear(&[0.1, 0.2, 0.3], &[0.1, 0.2, 0.3], &[5., 5., 5.]));
    }
}
