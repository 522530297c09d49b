//! Exact orient3d / insphere on fixed-point coordinates with wide two's-complement integers:
//! the fallback for inputs that are not integers but share a bounded binary exponent range
//! (e.g. voxel lattices in physical units with a non-dyadic spacing, nearly degenerate
//! everywhere), where Shewchuk's adaptive stages end in their slow exact stage.
//!
//! Every finite `f64` is `m·2^e` with an integer `m < 2^53`. If every coordinate, multiplied by
//! one `2^s`, is an integer below `2^B` in magnitude ([`fixed_shift`]), differences are below
//! `2^(B+1)`, 2×2 minors below `2^(2B+3)`, 3×3 minors below `2^(3B+6)`, lifts below `2^(2B+4)`
//! and the in-sphere determinant below `2^(5B+12)`. So 384-bit integers suffice for
//! `B ≤ 74` ([`NARROW_BITS`]), 640-bit for `B ≤ 125` ([`MEDIUM_BITS`]) and 1280-bit for
//! `B ≤ 253` ([`MAX_BITS`]); the narrowest that fits is used, and for `B ≤ 62`
//! ([`SMALL_BITS`]) a specialised path on `i64`/`i128` with 256/384-bit products only at the
//! last two levels.
//! The expressions are those of the floating-point filter, so the signs agree with `robust`.

/// Largest number of magnitude bits of a scaled coordinate (1280-bit arithmetic).
pub const MAX_BITS: i32 = 253;

/// Largest number of magnitude bits for the specialised path: coordinate differences then fit
/// `i64`, 2×2 minors `i128`, lifts `u128`, 3×3 minors 256 bits and the determinant 384 bits.
pub const SMALL_BITS: i32 = 62;

/// Largest number of magnitude bits for 384-bit arithmetic: with `B`-bit coordinates the
/// in-sphere determinant is below `2^(5B + 12)`, which with its sign fits `64·N` bits when
/// `5B + 13 ≤ 64·N`.
pub const NARROW_BITS: i32 = 74;

/// Largest number of magnitude bits for 640-bit arithmetic.
pub const MEDIUM_BITS: i32 = 125;

/// A two's-complement integer of `LIMBS` 64-bit little-endian limbs.
#[derive(Clone, Copy)]
struct Wide<const LIMBS: usize>([u64; LIMBS]);

impl<const LIMBS: usize> Wide<LIMBS> {
    #[cfg(test)]
    fn from_i128(x: i128) -> Self {
        let mut l = [if x < 0 { u64::MAX } else { 0 }; LIMBS];
        l[0] = x as u64;
        l[1] = (x >> 64) as u64;
        Wide(l)
    }

    #[inline]
    fn is_negative(&self) -> bool {
        (self.0[LIMBS - 1] as i64) < 0
    }

    #[inline]
    fn neg(self) -> Self {
        let mut out = [0u64; LIMBS];
        let mut carry = 1u64;
        for (o, &x) in out.iter_mut().zip(&self.0) {
            let (v, c) = (!x).overflowing_add(carry);
            *o = v;
            carry = c as u64;
        }
        Wide(out)
    }

    #[inline]
    fn add(self, other: Self) -> Self {
        let mut out = [0u64; LIMBS];
        let mut carry = 0u64;
        for k in 0..LIMBS {
            let (v1, c1) = self.0[k].overflowing_add(other.0[k]);
            let (v2, c2) = v1.overflowing_add(carry);
            out[k] = v2;
            carry = (c1 | c2) as u64;
        }
        Wide(out)
    }

    #[inline]
    fn sub(self, other: Self) -> Self {
        self.add(other.neg())
    }

    /// Sign and magnitude limbs with the number of significant limbs.
    #[inline]
    fn magnitude(self) -> (bool, [u64; LIMBS], usize) {
        let negative = self.is_negative();
        let m = if negative { self.neg().0 } else { self.0 };
        let len = m.iter().rposition(|&x| x != 0).map_or(0, |p| p + 1);
        (negative, m, len)
    }

    /// Product, exact as long as it fits (guaranteed by the bit bounds in the module docs).
    #[inline]
    fn mul(self, other: Self) -> Self {
        let (na, a, la) = self.magnitude();
        let (nb, b, lb) = other.magnitude();
        let mut out = [0u64; LIMBS];
        for i in 0..la {
            let mut carry = 0u128;
            for j in 0..lb.min(LIMBS - i) {
                let t = a[i] as u128 * b[j] as u128 + out[i + j] as u128 + carry;
                out[i + j] = t as u64;
                carry = t >> 64;
            }
            if i + lb < LIMBS {
                out[i + lb] = carry as u64;
            }
        }
        let w = Wide(out);
        if na != nb { w.neg() } else { w }
    }

    #[inline]
    fn signum(self) -> f64 {
        if self.is_negative() {
            -1.0
        } else if self.0.iter().any(|&x| x != 0) {
            1.0
        } else {
            0.0
        }
    }
}

/// The shift `s` for which every coordinate times `2^s` is an integer of at most [`MAX_BITS`]
/// magnitude bits, if there is one (no subnormal coordinates), and that number of bits.
pub fn fixed_shift(points: &[[f64; 3]]) -> Option<(i32, i32)> {
    let mut s = 0i32;
    let mut top = i32::MIN; // largest binary exponent of a coordinate's leading bit + 1
    for p in points {
        for &x in p {
            if x == 0.0 {
                continue;
            }
            let bits = x.to_bits();
            let biased = ((bits >> 52) & 0x7ff) as i32;
            if biased == 0 {
                return None;
            }
            let mantissa = (bits & ((1u64 << 52) - 1)) | (1u64 << 52);
            let e = biased - 1075;
            s = s.max(-(e + mantissa.trailing_zeros() as i32));
            top = top.max(e + 53);
            if top.saturating_add(s) > MAX_BITS {
                return None;
            }
        }
    }
    Some((s, top.saturating_add(s).max(1)))
}

/// `x · 2^s` as an exact integer (precondition: [`fixed_shift`] returned `s` for a set holding
/// x, and the result fits `N` limbs).
#[inline]
fn to_fixed<const N: usize>(x: f64, s: i32) -> Wide<N> {
    let mut l = [0u64; N];
    if x == 0.0 {
        return Wide(l);
    }
    let bits = x.to_bits();
    let biased = ((bits >> 52) & 0x7ff) as i32;
    let mantissa = (bits & ((1u64 << 52) - 1)) | (1u64 << 52);
    let k = biased - 1075 + s;
    if k < 0 {
        l[0] = mantissa >> (-k); // exact: the low bits are zero by the choice of s
    } else {
        let (limb, off) = ((k / 64) as usize, k % 64);
        l[limb] = mantissa << off;
        if off > 0 && limb + 1 < N {
            l[limb + 1] = mantissa >> (64 - off);
        }
    }
    let w = Wide(l);
    if bits >> 63 == 1 { w.neg() } else { w }
}

#[inline]
fn fix<const N: usize>(p: &[f64; 3], s: i32) -> [Wide<N>; 3] {
    [to_fixed(p[0], s), to_fixed(p[1], s), to_fixed(p[2], s)]
}

/// Exact sign of orient3d (same convention as `robust`) for points representable with shift
/// `s` in `bits` magnitude bits ([`fixed_shift`]).
#[inline(never)]
pub fn orient3d_fixed(a: &[f64; 3], b: &[f64; 3], c: &[f64; 3], d: &[f64; 3], s: i32, bits: i32) -> f64 {
    if bits <= SMALL_BITS {
        orient3d_small(a, b, c, d, s)
    } else if bits <= NARROW_BITS {
        orient3d_wide::<6>(a, b, c, d, s)
    } else if bits <= MEDIUM_BITS {
        orient3d_wide::<10>(a, b, c, d, s)
    } else {
        orient3d_wide::<20>(a, b, c, d, s)
    }
}

/// Exact sign of insphere (same convention as `robust`) for points representable with shift
/// `s` in `bits` magnitude bits ([`fixed_shift`]).
#[inline(never)]
pub fn insphere_fixed(a: &[f64; 3], b: &[f64; 3], c: &[f64; 3], d: &[f64; 3], e: &[f64; 3], s: i32, bits: i32) -> f64 {
    if bits <= SMALL_BITS {
        insphere_small(a, b, c, d, e, s)
    } else if bits <= NARROW_BITS {
        insphere_wide::<6>(a, b, c, d, e, s)
    } else if bits <= MEDIUM_BITS {
        insphere_wide::<10>(a, b, c, d, e, s)
    } else {
        insphere_wide::<20>(a, b, c, d, e, s)
    }
}

/// `x · 2^s` as an `i64` (precondition: at most [`SMALL_BITS`] bits).
#[inline(always)]
fn to_i64(x: f64, s: i32) -> i64 {
    let w = to_fixed::<2>(x, s);
    w.0[0] as i64
}

/// `x · y` for `|x| < 2^63`, `|y| < 2^127`: a 192-bit product, sign-extended to 256 bits.
#[inline(always)]
fn mul_i64_i128(x: i64, y: i128) -> Wide<4> {
    let negative = (x < 0) != (y < 0);
    let xm = x.unsigned_abs() as u128;
    let ym = y.unsigned_abs();
    let lo = xm * (ym as u64 as u128);
    let hi = xm * (ym >> 64);
    let mid = (lo >> 64) + (hi as u64 as u128);
    let w = Wide([lo as u64, mid as u64, ((hi >> 64) + (mid >> 64)) as u64, 0]);
    if negative { w.neg() } else { w }
}

/// `x · y` for `x < 2^128`, `|y| < 2^255`, exact in 384 bits when the product fits.
#[inline(always)]
fn mul_u128_wide4(x: u128, y: Wide<4>) -> Wide<6> {
    let (negative, m, len) = y.magnitude();
    let xl = [x as u64, (x >> 64) as u64];
    let mut out = [0u64; 6];
    for (i, &xi) in xl.iter().enumerate() {
        let mut carry = 0u128;
        for j in 0..len {
            let t = xi as u128 * m[j] as u128 + out[i + j] as u128 + carry;
            out[i + j] = t as u64;
            carry = t >> 64;
        }
        if i + len < 6 {
            out[i + len] = carry as u64;
        }
    }
    let w = Wide(out);
    if negative { w.neg() } else { w }
}

fn orient3d_small(a: &[f64; 3], b: &[f64; 3], c: &[f64; 3], d: &[f64; 3], s: i32) -> f64 {
    let dp = [to_i64(d[0], s), to_i64(d[1], s), to_i64(d[2], s)];
    let dif = |p: &[f64; 3]| [to_i64(p[0], s) - dp[0], to_i64(p[1], s) - dp[1], to_i64(p[2], s) - dp[2]];
    let ([adx, ady, adz], [bdx, bdy, bdz], [cdx, cdy, cdz]) = (dif(a), dif(b), dif(c));
    let m2 = |p: i64, q: i64, r: i64, t: i64| p as i128 * q as i128 - r as i128 * t as i128;
    let t1 = mul_i64_i128(adz, m2(bdx, cdy, cdx, bdy));
    let t2 = mul_i64_i128(bdz, m2(cdx, ady, adx, cdy));
    let t3 = mul_i64_i128(cdz, m2(adx, bdy, bdx, ady));
    t1.add(t2).add(t3).signum()
}

fn insphere_small(a: &[f64; 3], b: &[f64; 3], c: &[f64; 3], d: &[f64; 3], e: &[f64; 3], s: i32) -> f64 {
    let ep = [to_i64(e[0], s), to_i64(e[1], s), to_i64(e[2], s)];
    let dif = |p: &[f64; 3]| [to_i64(p[0], s) - ep[0], to_i64(p[1], s) - ep[1], to_i64(p[2], s) - ep[2]];
    let ([aex, aey, aez], [bex, bey, bez], [cex, cey, cez], [dex, dey, dez]) = (dif(a), dif(b), dif(c), dif(d));
    let m2 = |p: i64, q: i64, r: i64, t: i64| p as i128 * q as i128 - r as i128 * t as i128;
    let ab = m2(aex, bey, bex, aey);
    let bc = m2(bex, cey, cex, bey);
    let cd = m2(cex, dey, dex, cey);
    let da = m2(dex, aey, aex, dey);
    let ac = m2(aex, cey, cex, aey);
    let bd = m2(bex, dey, dex, bey);
    let abc = mul_i64_i128(aez, bc).sub(mul_i64_i128(bez, ac)).add(mul_i64_i128(cez, ab));
    let bcd = mul_i64_i128(bez, cd).sub(mul_i64_i128(cez, bd)).add(mul_i64_i128(dez, bc));
    let cda = mul_i64_i128(cez, da).add(mul_i64_i128(dez, ac)).add(mul_i64_i128(aez, cd));
    let dab = mul_i64_i128(dez, ab).add(mul_i64_i128(aez, bd)).add(mul_i64_i128(bez, da));
    let lift = |x: i64, y: i64, z: i64| {
        let sq = |v: i64| (v.unsigned_abs() as u128) * (v.unsigned_abs() as u128);
        sq(x) + sq(y) + sq(z) // < 3·2^126 < 2^128
    };
    let alift = lift(aex, aey, aez);
    let blift = lift(bex, bey, bez);
    let clift = lift(cex, cey, cez);
    let dlift = lift(dex, dey, dez);
    let det = mul_u128_wide4(dlift, abc)
        .sub(mul_u128_wide4(clift, dab))
        .add(mul_u128_wide4(blift, cda).sub(mul_u128_wide4(alift, bcd)));
    det.signum()
}

fn orient3d_wide<const N: usize>(a: &[f64; 3], b: &[f64; 3], c: &[f64; 3], d: &[f64; 3], s: i32) -> f64 {
    let d = fix::<N>(d, s);
    let dif = |p: &[f64; 3]| {
        let p = fix::<N>(p, s);
        [p[0].sub(d[0]), p[1].sub(d[1]), p[2].sub(d[2])]
    };
    let ([adx, ady, adz], [bdx, bdy, bdz], [cdx, cdy, cdz]) = (dif(a), dif(b), dif(c));
    let t1 = adz.mul(bdx.mul(cdy).sub(cdx.mul(bdy)));
    let t2 = bdz.mul(cdx.mul(ady).sub(adx.mul(cdy)));
    let t3 = cdz.mul(adx.mul(bdy).sub(bdx.mul(ady)));
    t1.add(t2).add(t3).signum()
}

fn insphere_wide<const N: usize>(a: &[f64; 3], b: &[f64; 3], c: &[f64; 3], d: &[f64; 3], e: &[f64; 3], s: i32) -> f64 {
    let e = fix::<N>(e, s);
    let dif = |p: &[f64; 3]| {
        let p = fix::<N>(p, s);
        [p[0].sub(e[0]), p[1].sub(e[1]), p[2].sub(e[2])]
    };
    let ([aex, aey, aez], [bex, bey, bez], [cex, cey, cez], [dex, dey, dez]) = (dif(a), dif(b), dif(c), dif(d));
    let ab = aex.mul(bey).sub(bex.mul(aey));
    let bc = bex.mul(cey).sub(cex.mul(bey));
    let cd = cex.mul(dey).sub(dex.mul(cey));
    let da = dex.mul(aey).sub(aex.mul(dey));
    let ac = aex.mul(cey).sub(cex.mul(aey));
    let bd = bex.mul(dey).sub(dex.mul(bey));
    let abc = aez.mul(bc).sub(bez.mul(ac)).add(cez.mul(ab));
    let bcd = bez.mul(cd).sub(cez.mul(bd)).add(dez.mul(bc));
    let cda = cez.mul(da).add(dez.mul(ac)).add(aez.mul(cd));
    let dab = dez.mul(ab).add(aez.mul(bd)).add(bez.mul(da));
    let lift = |x: Wide<N>, y: Wide<N>, z: Wide<N>| x.mul(x).add(y.mul(y)).add(z.mul(z));
    let alift = lift(aex, aey, aez);
    let blift = lift(bex, bey, bez);
    let clift = lift(cex, cey, cez);
    let dlift = lift(dex, dey, dez);
    let det = dlift.mul(abc).sub(clift.mul(dab)).add(blift.mul(cda).sub(alift.mul(bcd)));
    det.signum()
}

#[cfg(test)]
mod tests {
    use super::*;
    use robust::Coord3D;

    fn c(p: &[f64; 3]) -> Coord3D<f64> {
        Coord3D { x: p[0], y: p[1], z: p[2] }
    }
    fn sign(x: f64) -> i32 {
        if x > 0.0 { 1 } else if x < 0.0 { -1 } else { 0 }
    }

    #[test]
    fn wide_arithmetic() {
        let x = Wide::<10>::from_i128(-(1i128 << 100) + 12345);
        let y = Wide::<10>::from_i128((1i128 << 90) - 7);
        let p = x.mul(y);
        // Check p = x·y against i128 pieces: (x·y) mod 2^128 and the sign.
        let expect_low = (-(1i128 << 100) + 12345).wrapping_mul((1i128 << 90) - 7);
        assert_eq!(p.0[0], expect_low as u64);
        assert_eq!(p.0[1], (expect_low >> 64) as u64);
        assert_eq!(p.signum(), -1.0);
        assert_eq!(p.sub(p).signum(), 0.0);
        assert_eq!(p.neg().add(p).signum(), 0.0);
        assert_eq!(x.mul(x).signum(), 1.0);
    }

    #[test]
    fn fixed_shift_detection() {
        assert_eq!(fixed_shift(&[[0.5, 0.25, 3.0]]), Some((2, 4)));
        assert!(fixed_shift(&[[0.3, 34.3, 0.7]]).is_some());
        assert_eq!(fixed_shift(&[[1e-70, 1.0, 0.0]]), None);
        assert_eq!(fixed_shift(&[[f64::MIN_POSITIVE / 2.0, 0.0, 0.0]]), None);
        let (s, _) = fixed_shift(&[[0.3, -34.3, 0.7]]).unwrap();
        let back = |w: Wide<6>| {
            let (neg, m, _) = w.magnitude();
            let v = (m[0] as f64 + m[1] as f64 * 2f64.powi(64)) * 2f64.powi(-s);
            if neg { -v } else { v }
        };
        assert_eq!(back(to_fixed(-34.3, s)), -34.3);
        assert_eq!(back(to_fixed(0.3, s)), 0.3);
        // A wide binary range still fits the 1280-bit arithmetic.
        let (_, bits) = fixed_shift(&[[1e-40, 1.0, 3e10]]).unwrap();
        assert!(bits > MEDIUM_BITS && bits <= MAX_BITS);
    }

    /// Differential test against robust on nearly and exactly degenerate configurations:
    /// lattice points in physical units (non-dyadic spacing) and random points.
    #[test]
    fn fixed_matches_robust() {
        let mut st = 12345u64;
        let mut next = || {
            st ^= st << 13;
            st ^= st >> 7;
            st ^= st << 17;
            st
        };
        let mut sets: Vec<Vec<[f64; 3]>> = Vec::new();
        for spacing in [[0.3, 0.3, 0.7], [0.173, 0.173, 0.5], [1.1, 0.1, 0.01], [0.3e20, 1e-30, 0.7]] {
            let pts: Vec<[f64; 3]> = (0..20_000)
                .map(|_| {
                    let mut k = |m: u64| (next() % m) as f64;
                    [k(5) * spacing[0] + 7.0, k(5) * spacing[1], k(5) * spacing[2] - 3.0]
                })
                .collect();
            sets.push(pts);
        }
        sets.push((0..20_000).map(|_| [(next() >> 11) as f64 / 2f64.powi(53), (next() >> 11) as f64 / 2f64.powi(40), -((next() >> 11) as f64)]).collect());
        let mut zeros = 0;
        let mut narrow = 0;
        let mut small = 0;
        for pts in &sets {
            let (s, bits) = fixed_shift(pts).expect("representable");
            for q in pts.windows(5).step_by(2) {
                let o = robust::orient3d(c(&q[0]), c(&q[1]), c(&q[2]), c(&q[3]));
                let i = robust::insphere(c(&q[0]), c(&q[1]), c(&q[2]), c(&q[3]), c(&q[4]));
                // Every width the bits allow, and the dispatching entry points.
                if bits <= MEDIUM_BITS {
                    assert_eq!(sign(o), sign(orient3d_wide::<10>(&q[0], &q[1], &q[2], &q[3], s)));
                    assert_eq!(sign(i), sign(insphere_wide::<10>(&q[0], &q[1], &q[2], &q[3], &q[4], s)), "{q:?}");
                }
                if bits <= SMALL_BITS {
                    assert_eq!(sign(o), sign(orient3d_small(&q[0], &q[1], &q[2], &q[3], s)));
                    assert_eq!(sign(i), sign(insphere_small(&q[0], &q[1], &q[2], &q[3], &q[4], s)), "{q:?}");
                    small += 1;
                }
                assert_eq!(sign(o), sign(orient3d_wide::<20>(&q[0], &q[1], &q[2], &q[3], s)));
                assert_eq!(sign(i), sign(insphere_wide::<20>(&q[0], &q[1], &q[2], &q[3], &q[4], s)), "{q:?}");
                assert_eq!(sign(o), sign(orient3d_fixed(&q[0], &q[1], &q[2], &q[3], s, bits)));
                assert_eq!(sign(i), sign(insphere_fixed(&q[0], &q[1], &q[2], &q[3], &q[4], s, bits)), "{q:?}");
                narrow += (bits <= NARROW_BITS) as usize;
                zeros += (i == 0.0) as usize;
            }
        }
        assert!(zeros > 100, "exact ties exercised: {zeros}");
        assert!(narrow > 0 && narrow < 5 * 9_999, "several widths exercised: {narrow}");
        assert!(fixed_shift(&sets[3]).unwrap().1 > MEDIUM_BITS);
        assert!(small > 9_999, "specialised path exercised: {small}");
    }
}
