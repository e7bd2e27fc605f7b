//! The samplers' randoms: their generator streams (the counter-based generator of
//! [`crate::gpu::random`]) and the integer logarithms of the Efraimidis–Spirakis keys
//! ([`es_key`], polynomials in integer arithmetic), exact on every device.

use pcresample_shaders::log2::{LOG2_POLY, PHI_POLY};

#[cfg(test)]
fn mul_high(y: i32, s: u32) -> i32 {
    #[allow(clippy::cast_possible_truncation, reason = "|y s / 2^32| < |y|")]
    let high = ((i64::from(y) * i64::from(s)) >> 32) as i32;
    high
}

/// `poly`'s coefficients by piece, [`LOG2_POLY`]'s four then [`PHI_POLY`]'s (the CPU reads
/// one piece's seven in a row, chosen by index rather than by a branch).
static BY_PIECE: [[i64; 7]; 8] = {
    let mut out = [[0i64; 7]; 8];
    let mut k = 0;
    while k < 7 {
        let mut p = 0;
        while p < 4 {
            out[p][k] = LOG2_POLY[k][p] as i64;
            out[p + 4][k] = PHI_POLY[k][p] as i64;
            p += 1;
        }
        k += 1;
    }
    out
};

/// The polynomial of piece p of log2(1 + t) (`phi` false, [`LOG2_POLY`]) or of φ
/// ([`PHI_POLY`]) at s / 2^32, in units of 2^-30 (Horner, each product floored). Mirror of
/// `poly`: the kernel's `mul_high` in i32, here in i64 (every partial sum is below 2^31 in
/// magnitude, so the two agree bit for bit; `poly_in_i32_is_poly`).
#[inline]
fn poly(p: usize, s: u32, phi: bool) -> i32 {
    let c = &BY_PIECE[(p & 3) | (usize::from(phi) << 2)];
    let s = i64::from(s);
    let mut y = c[6];
    for k in (0..6).rev() {
        y = c[k] + ((y * s) >> 32);
    }
    #[allow(clippy::cast_possible_truncation, reason = "the polynomials stay within i32")]
    let y = y as i32;
    y
}

/// log2(x / 2^31) in units of 2^-30, in [0, 2^30], for x ≥ 2^31 (top bit set): the
/// polynomial of the piece given by the two bits below the leading one, at the bits below
/// those (error about 4.5 units). Mirror of `log2_fix`.
#[inline]
pub fn log2_fix(x: u32) -> u32 {
    poly(((x >> 29) & 3) as usize, x << 3, false)
        .clamp(0, 1 << 30)
        .unsigned_abs()
}

/// log2(x / 2^31) in units of 2^-28 (rounded), for x ≥ 2^31.
#[inline]
pub fn log2_lin(x: u32) -> u32 {
    (log2_fix(x) + 2) >> 2
}

/// log2(x) in units of 2^-23 (rounded), for x > 0. Mirror of `log2_int`.
#[inline]
pub fn log2_int(x: u32) -> u32 {
    let z = x.leading_zeros();
    ((31 - z) << 23) + ((log2_fix(x << z) + 64) >> 7)
}

/// log2(ln 2) in units of 2^-23, as the two's complement of 4435614.
const LOG2_LN2: u32 = 0u32.wrapping_sub(4_435_614);

/// log2(-ln(u)) in units of 2^-23 (an i32 in two's complement) for u = `unit_open(bits)`.
/// Mirror of `log2_neg_ln`.
///
/// u = j 2^-24 with j odd. Below 1/2, -ln(u) = ln 2 · L with L = 24 - log2 j in (1, 24] (in
/// units of 2^-26), and the key is log2 L + log2(ln 2). Above 1/2, with v = 1 - u = k 2^-24,
/// log2(-ln(u)) = log2 k - 24 + φ(v), φ(v) = log2(-ln(1 - v) / v) (smooth on [0, 1/2],
/// [`PHI_POLY`]), so the smallest keys keep their relative precision. Both halves are one
/// polynomial after a first one of log2 j or log2 k, chosen by masks rather than branches
/// (u is random: a branch would be mispredicted half the time). Non-increasing in u, within
/// 2^-23 of the exact value.
#[inline]
pub fn log2_neg_ln(bits: u32) -> u32 {
    let j = ((bits >> 9) << 1) | 1;
    let k = (1 << 24) - j;
    let above_half = j > 1 << 23;
    // All ones above 1/2.
    let hi = 0u32.wrapping_sub(u32::from(above_half));
    let s = (k & hi) | (j & !hi);
    let zs = s.leading_zeros();
    // log2 of j (below 1/2) or of k (above), in units of 2^-26.
    let y = ((31 - zs) << 26) + ((log2_fix(s << zs) + 8) >> 4);
    let l = (24 << 26) - y;
    let zl = l.leading_zeros();
    let n = l << zl;
    let piece = ((k >> 21) & hi) | (((n >> 29) & 3) & !hi);
    let frac = ((k << 11) & hi) | ((n << 3) & !hi);
    let q = (poly(piece as usize, frac, above_half).max(0).unsigned_abs() + 64) >> 7;
    let above = ((y + 4) >> 3).wrapping_sub(24 << 23);
    let below = ((31 - zl) << 23).wrapping_sub(26 << 23).wrapping_add(LOG2_LN2);
    ((above & hi) | (below & !hi)).wrapping_add(q)
}

/// log2(w) in units of 2^-23 (an i32 in two's complement) for a positive finite w,
/// subnormals included. Mirror of `log2_weight`.
#[inline]
pub fn log2_weight(w: f32) -> u32 {
    let b = w.to_bits();
    let e = b >> 23;
    let m = b & 0x7f_ffff;
    if e == 0 {
        log2_int(m).wrapping_sub(149 << 23)
    } else {
        (e << 23)
            .wrapping_sub(127 << 23)
            .wrapping_add((log2_fix(0x8000_0000 | (m << 8)) + 64) >> 7)
    }
}

/// Offset of the Efraimidis–Spirakis keys: log2(-ln(u) / w) lies in (-152, 154) for every
/// u and positive f32 w, so key = (log2 of it) 2^23 + 160 · 2^23 is a u32 below `u32::MAX`.
pub const KEY_BIAS: u32 = 160 << 23;

/// Efraimidis–Spirakis key of a point with weight w > 0: log2(-ln(u) / w) in units of 2^-23,
/// offset by [`KEY_BIAS`]; its order is the order of -ln(u) / w. Mirror of `es_key`.
#[inline]
pub fn es_key(bits: u32, w: f32) -> u32 {
    log2_neg_ln(bits).wrapping_sub(log2_weight(w)).wrapping_add(KEY_BIAS)
}

/// Streams of the samplers (one generator key each).
pub(crate) mod streams {
    pub(crate) const IID: u32 = 1;
    pub(crate) const SYSTEMATIC: u32 = 2;
    pub(crate) const KEYS: u32 = 3;
}

/// Weights at the f32 extremes (subnormals, the largest normal) and in between, for the key
/// tests here and in `coarse_key`.
#[cfg(test)]
pub(crate) const TEST_WEIGHTS: [f32; 9] = [
    1.0,
    3.7e-5,
    123_456.7,
    1e-40,
    f32::MIN_POSITIVE,
    3e38,
    0.3,
    1e-45,
    1.999_999_9,
];

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gpu::random::{pcg_hash, unit_open};

    #[test]
    fn mul_high_is_the_floored_high_word() {
        // The 16-bit-halves form of sample.wgsl, written out here, against the i64 product.
        let halves = |y: i32, s: u32| -> i32 {
            let a = y as u32;
            let (a0, a1, s0, s1) = (a & 0xffff, a >> 16, s & 0xffff, s >> 16);
            let mid = a1 * s0 + ((a0 * s0) >> 16);
            let mid2 = a0 * s1 + (mid & 0xffff);
            let high = a1 * s1 + (mid >> 16) + (mid2 >> 16);
            high.wrapping_sub(if y < 0 { s } else { 0 }) as i32
        };
        let edges = [0, 1, 0xffff, 0x1_0000, 0x7fff_ffff, 0x8000_0000, u32::MAX];
        let mut r = 0x1234_5678u32;
        for i in 0..100_000u32 {
            r = pcg_hash(r ^ i);
            let y = if i < 49 {
                edges[(i / 7) as usize] as i32
            } else {
                r as i32
            };
            let s = if i < 49 { edges[(i % 7) as usize] } else { pcg_hash(r) };
            assert_eq!(halves(y, s), mul_high(y, s), "y = {y}, s = {s}");
        }
        assert_eq!(mul_high(-1, 1), -1, "floored, not truncated");
    }

    #[test]
    fn poly_in_i32_is_poly() {
        // The kernel's evaluation: i32 partial sums, each product by mul_high.
        let kernel = |p: usize, s: u32, phi: bool| -> i32 {
            let c = if phi { &PHI_POLY } else { &LOG2_POLY };
            let mut y = c[6][p];
            for k in (0..6).rev() {
                y = c[k][p].checked_add(mul_high(y, s)).expect("no i32 overflow");
            }
            y
        };
        for p in 0..4 {
            for phi in [false, true] {
                for i in 0..1u32 << 16 {
                    let s = (i << 16) | (pcg_hash(i) >> 16);
                    assert_eq!(poly(p, s, phi), kernel(p, s, phi), "piece {p}, phi {phi}, s {s}");
                }
                assert_eq!(poly(p, u32::MAX, phi), kernel(p, u32::MAX, phi));
            }
        }
    }

    #[test]
    fn polynomials_are_accurate_and_continuous() {
        // φ through log2_neg_ln's second polynomial, at every 2^9-th k of (0, 2^23).
        let scale = 2f64.powi(30);
        let mut worst = 0f64;
        for k in (1..1u32 << 23).step_by(509) {
            let v = f64::from(k) / 2f64.powi(24);
            let want = (-(-v).ln_1p() / v).log2() * scale;
            let got = poly((k >> 21) as usize, k << 11, true);
            worst = worst.max((f64::from(got) - want).abs());
        }
        assert!(worst < 8.0, "phi off by {worst} units of 2^-30");
        // Across the pieces' ends, both functions step by at most a few units.
        for phi in [false, true] {
            for p in 0..3 {
                let (end, start) = (poly(p, u32::MAX, phi), poly(p + 1, 0, phi));
                assert!((start - end).abs() < 16, "piece {p} (phi {phi}): {end} then {start}");
            }
        }
        assert!(log2_fix(0x8000_0000) < 8, "log2 1");
        assert!(log2_fix(u32::MAX) <= 1 << 30, "log2 of just below 2");
    }

    #[test]
    fn log2_lin_is_accurate() {
        let mut worst = 0f64;
        for k in 0..1u32 << 16 {
            let x = 0x8000_0000 | (k << 15) | (k.wrapping_mul(2_654_435_761) >> 17);
            let want = (f64::from(x) / 2f64.powi(31)).log2() * 2f64.powi(28);
            worst = worst.max((f64::from(log2_lin(x)) - want).abs());
        }
        // In units of 2^-28: the polynomial's 4.5 units of 2^-30, then the rounding.
        assert!(worst < 2.0, "log2_lin off by {worst} units of 2^-28");
    }

    #[test]
    fn es_keys_are_log2_of_the_exponential_keys() {
        // Every j near both ends of (0, 1) and a spread in between, against f64.
        let ws = TEST_WEIGHTS;
        let mut worst = 0f64;
        let mut check = |bits: u32| {
            let u = f64::from(unit_open(bits));
            for &w in &ws {
                let key = es_key(bits, w);
                #[allow(clippy::cast_possible_wrap, reason = "the key's two's complement log")]
                let got = f64::from(key.wrapping_sub(KEY_BIAS) as i32) / 2f64.powi(23);
                let want = (-u.ln() / f64::from(w)).log2();
                worst = worst.max((got - want).abs());
            }
        };
        for j in 0..1u32 << 12 {
            check(j << 9);
            check(u32::MAX - (j << 9));
            check(j.wrapping_mul(2_654_435_761));
            // Around u = 1/2, where log2_neg_ln changes polynomials.
            check((1 << 31) - (1 << 20) + (j << 9));
        }
        // 2^-23 is the key's resolution: a relative error of the key below 2e-7.
        assert!(worst < 2.0 / 8_388_608.0, "log2 of the key off by {worst}");
    }

    #[test]
    fn es_keys_keep_the_order_of_u() {
        // For one weight, a larger u gives a smaller key -ln(u) / w (never a larger one).
        let mut last = u32::MAX;
        for j in 0..1u32 << 23 {
            let key = es_key(j << 9, 0.7);
            assert!(key <= last, "key of u = {} above its predecessor's", unit_open(j << 9));
            last = key;
        }
    }
}
