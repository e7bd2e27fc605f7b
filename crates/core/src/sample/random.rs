//! The counter-based generator, mirrored from common.wgsl: PCG hash (Jarzynski and Olano,
//! JCGT 2020) keyed by the seed and a stream number, so GPU and CPU draw identical randoms;
//! and the integer logarithms of the Efraimidis–Spirakis keys ([`es_key`]), exact on every
//! device.

use pcresample_shaders::log2::{KEY_TABLES_LEN, LOG2_TABLE, PHI_OFFSET, PHI_TABLE};

/// [`LOG2_TABLE`] then [`PHI_TABLE`], as binding 12 of sample.wgsl holds them.
pub static KEY_TABLES: [u32; KEY_TABLES_LEN] = {
    let mut both = [0u32; KEY_TABLES_LEN];
    let mut i = 0;
    while i < LOG2_TABLE.len() {
        both[i] = LOG2_TABLE[i];
        i += 1;
    }
    let mut p = 0;
    while p < PHI_TABLE.len() {
        both[i + p] = PHI_TABLE[p];
        p += 1;
    }
    both
};

/// PCG hash. Mirror of `pcg_hash`.
pub fn pcg_hash(v: u32) -> u32 {
    let state = v.wrapping_mul(747_796_405).wrapping_add(2_891_336_453);
    let word = ((state >> ((state >> 28) + 4)) ^ state).wrapping_mul(277_803_737);
    (word >> 22) ^ word
}

/// Generator key of `stream` for `seed` (computed on the host for every dispatch).
pub fn stream_key(seed: u64, stream: u32) -> (u32, u32) {
    #[allow(clippy::cast_possible_truncation, reason = "splitting the seed into words")]
    let (lo, hi) = (seed as u32, (seed >> 32) as u32);
    let k0 = pcg_hash(lo ^ pcg_hash(stream.wrapping_add(0x9e37_79b9)));
    let k1 = pcg_hash(hi ^ pcg_hash(k0 ^ stream));
    (k0, k1)
}

/// 32 random bits for counter i. Mirror of `random_u32`.
pub fn random_u32(key: (u32, u32), i: u32) -> u32 {
    pcg_hash(pcg_hash(i ^ key.0) ^ key.1)
}

/// Uniform in (0, 1), an odd multiple of 2^-24. Mirror of `unit_open`.
pub fn unit_open(bits: u32) -> f32 {
    #[allow(clippy::cast_precision_loss, reason = "24-bit integer, exact in f32")]
    let v = (((bits >> 9) << 1) | 1) as f32;
    v * 5.960_464_5e-8
}

/// `tables[t] + (tables[t + 1] - tables[t]) · r / 2^15`: linear interpolation between two
/// table entries with a 15-bit fraction r (one u32 product: the steps are below 2^17).
/// Mirror of `interp`.
#[inline]
fn interp(t: usize, r: u32) -> u32 {
    let a = KEY_TABLES[t];
    a + (((KEY_TABLES[t + 1] - a) * r) >> 15)
}

/// log2(x / 2^31) in units of 2^-28 for x ≥ 2^31 (top bit set): [`LOG2_TABLE`] at the 12
/// bits below the leading one, interpolated over the next 15 (error below 2^-25; never above
/// 2^28, non-decreasing in x). Mirror of `log2_lin`.
#[inline]
pub fn log2_lin(x: u32) -> u32 {
    interp(((x >> 19) & 0xfff) as usize, (x >> 4) & 0x7fff)
}

/// log2(x) in units of 2^-23 (rounded), for x > 0. Mirror of `log2_int`.
#[inline]
pub fn log2_int(x: u32) -> u32 {
    let z = x.leading_zeros();
    ((31 - z) << 23) + ((log2_lin(x << z) + 16) >> 5)
}

/// log2(ln 2) in units of 2^-23, as the two's complement of 4435614.
const LOG2_LN2: u32 = 0u32.wrapping_sub(4_435_614);

/// log2(-ln(u)) in units of 2^-23 (an i32 in two's complement) for u = `unit_open(bits)`.
/// Mirror of `log2_neg_ln`.
///
/// u = j 2^-24 with j odd. Below 1/2, -ln(u) = ln 2 · L with L = 24 - log2 j in (1, 24] (in
/// units of 2^-26), and the key is log2 L + log2(ln 2). Above 1/2, with v = 1 - u = k 2^-24,
/// log2(-ln(u)) = log2 k - 24 + φ(v), φ(v) = log2(-ln(1 - v) / v) interpolated in
/// [`PHI_TABLE`] (smooth on [0, 1/2]), so the smallest keys keep their relative precision.
/// Both halves are one table interpolation after a first one of log2 j or log2 k, chosen by
/// masks rather than branches (u is random: a branch would be mispredicted half the time).
/// Non-increasing in u, within 2^-23 of the exact value.
#[inline]
pub fn log2_neg_ln(bits: u32) -> u32 {
    let j = ((bits >> 9) << 1) | 1;
    let k = (1 << 24) - j;
    // All ones above 1/2.
    let hi = 0u32.wrapping_sub(u32::from(j > 1 << 23));
    let s = (k & hi) | (j & !hi);
    let zs = s.leading_zeros();
    // log2 of j (below 1/2) or of k (above), in units of 2^-26.
    let y = ((31 - zs) << 26) + ((log2_lin(s << zs) + 2) >> 2);
    let l = (24 << 26) - y;
    let zl = l.leading_zeros();
    let n = l << zl;
    let t = ((PHI_OFFSET + (k >> 12)) & hi) | (((n >> 19) & 0xfff) & !hi);
    let r = (((k & 0xfff) << 3) & hi) | (((n >> 4) & 0x7fff) & !hi);
    let q = (interp(t as usize, r) + 16) >> 5;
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
            .wrapping_add((log2_lin(0x8000_0000 | (m << 8)) + 16) >> 5)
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tables_hold_what_they_say() {
        let scale = 2f64.powi(28);
        for (t, &got) in LOG2_TABLE.iter().enumerate() {
            let want = ((1.0 + t as f64 / 4096.0).log2() * scale).round();
            assert_eq!(f64::from(got), want, "LOG2_TABLE[{t}]");
        }
        assert_eq!(PHI_TABLE[0], 0, "PHI_TABLE[0]");
        for (t, &got) in PHI_TABLE.iter().enumerate().skip(1) {
            let v = t as f64 / 4096.0;
            let want = ((-(-v).ln_1p() / v).log2() * scale).round();
            assert_eq!(f64::from(got), want, "PHI_TABLE[{t}]");
        }
        assert_eq!(KEY_TABLES[PHI_OFFSET as usize..], PHI_TABLE[..]);
        // interp's product stays in a u32.
        for tab in [&LOG2_TABLE[..], &PHI_TABLE[..]] {
            assert!(tab.windows(2).all(|p| p[0] <= p[1] && (p[1] - p[0]) < 1 << 17));
        }
    }

    #[test]
    fn log2_lin_is_accurate() {
        let mut worst = 0f64;
        for k in 0..1u32 << 16 {
            let x = 0x8000_0000 | (k << 15) | (k.wrapping_mul(2_654_435_761) >> 17);
            let want = (f64::from(x) / 2f64.powi(31)).log2() * 2f64.powi(28);
            worst = worst.max((f64::from(log2_lin(x)) - want).abs());
        }
        // In units of 2^-28: below 2^-25 absolute (the bits below the 15 are dropped).
        assert!(worst < 8.0, "log2_lin off by {worst} units of 2^-28");
    }

    #[test]
    fn es_keys_are_log2_of_the_exponential_keys() {
        // Every j near both ends of (0, 1) and a spread in between, against f64.
        let ws = [
            1.0f32,
            3.7e-5,
            123_456.7,
            1e-40,
            f32::MIN_POSITIVE,
            3e38,
            0.3,
            1e-45,
            1.999_999_9,
        ];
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
            // Around u = 1/2, where log2_neg_ln changes tables.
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
