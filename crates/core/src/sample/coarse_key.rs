//! A fast stand-in for the Efraimidis–Spirakis key on the CPU, used to find the candidates
//! of a top-M selection before the exact keys decide.
//!
//! The exact key ([`es_key`]) is a pair of degree-6 integer polynomials, chosen because the
//! GPU evaluates them without table loads (lavapipe runs each lane's load on its own). On a
//! CPU, table lookups are cheap and the polynomials' chains of dependent multiplies are not:
//! one thread computes an exact key in about twice the time of a table-interpolated one.
//! So the CPU sampler ranks all N points by the coarse key (tables of log2(1 + t) and
//! φ(v) = log2(-ln(1 - v) / v), 4,096 steps each, interpolated linearly), keeps every point
//! whose coarse key is at most [`SLACK`] above a bound at or above the M-th smallest coarse
//! key (`sample::cpu`), and computes the exact key for those only (about M of them). Both
//! keys are within 2 units of 2^-23 of
//! log2(-ln(u) / w), so every point of the exact top M is a candidate, and the result is
//! bit for bit what ranking all N exact keys gives (and what the GPU gives).

use super::random::{es_key, log2_neg_ln, KEY_BIAS};
use crate::gpu::random::random_u32;
use std::sync::OnceLock;

/// How far above the M-th smallest coarse key a candidate may lie, in units of 2^-23 (a
/// relative 1e-5 of -ln(u) / w; both keys' errors add to below 4 units).
pub(crate) const SLACK: u32 = 128;

/// Entry t of the first table is round(log2(1 + t / 4096) 2^28), t ∈ 0..=4096; entry 4097 + t
/// is round(φ(t / 4096) 2^28), t ∈ 0..=2048.
const PHI_OFFSET: u32 = 4097;

/// Entries of both tables.
const TABLES_LEN: usize = PHI_OFFSET as usize + 2049;

/// The tables, built on first use (f64 logarithms; an entry off by one unit would only
/// move a coarse key within its slack).
fn tables() -> &'static [u32; TABLES_LEN] {
    static TABLES: OnceLock<[u32; TABLES_LEN]> = OnceLock::new();
    TABLES.get_or_init(|| {
        let scale = 2f64.powi(28);
        #[allow(clippy::cast_possible_truncation, reason = "values in [0, 2^28]")]
        let fixed = |v: f64| (v * scale).round() as u32;
        let log2 = (0..=4096).map(|t| fixed((1.0 + f64::from(t) / 4096.0).log2()));
        let phi = (0..=2048).map(|t| {
            let v = f64::from(t) / 4096.0;
            if t == 0 {
                0
            } else {
                fixed((-(-v).ln_1p() / v).log2())
            }
        });
        let mut out = [0u32; TABLES_LEN];
        for (o, v) in out.iter_mut().zip(log2.chain(phi)) {
            *o = v;
        }
        out
    })
}

/// Linear interpolation between entries t and t + 1 with a 15-bit fraction r.
#[inline]
fn interp(tab: &[u32; TABLES_LEN], t: usize, r: u32) -> u32 {
    let a = tab[t];
    a + (((tab[t + 1] - a) * r) >> 15)
}

/// log2(x / 2^31) in units of 2^-28 for x ≥ 2^31.
#[inline]
fn log2_lin(tab: &[u32; TABLES_LEN], x: u32) -> u32 {
    interp(tab, ((x >> 19) & 0xfff) as usize, (x >> 4) & 0x7fff)
}

/// log2(-ln(u)) in units of 2^-23, as [`log2_neg_ln`] but from the tables.
#[inline]
fn coarse_neg_ln(tab: &[u32; TABLES_LEN], bits: u32) -> u32 {
    let j = ((bits >> 9) << 1) | 1;
    let k = (1 << 24) - j;
    let hi = 0u32.wrapping_sub(u32::from(j > 1 << 23));
    let s = (k & hi) | (j & !hi);
    let zs = s.leading_zeros();
    let y = ((31 - zs) << 26) + ((log2_lin(tab, s << zs) + 2) >> 2);
    let l = (24 << 26) - y;
    let zl = l.leading_zeros();
    let n = l << zl;
    let t = ((PHI_OFFSET + (k >> 12)) & hi) | (((n >> 19) & 0xfff) & !hi);
    let r = (((k & 0xfff) << 3) & hi) | (((n >> 4) & 0x7fff) & !hi);
    let q = (interp(tab, t as usize, r) + 16) >> 5;
    let above = ((y + 4) >> 3).wrapping_sub(24 << 23);
    // log2(ln 2) in units of 2^-23 is -4435614.
    let below = ((31 - zl) << 23).wrapping_sub(26 << 23).wrapping_sub(4_435_614);
    ((above & hi) | (below & !hi)).wrapping_add(q)
}

/// log2(w) in units of 2^-23 for a positive finite w, subnormals included.
#[inline]
fn coarse_weight(tab: &[u32; TABLES_LEN], w: f32) -> u32 {
    let b = w.to_bits();
    let (e, m) = (b >> 23, b & 0x7f_ffff);
    if e == 0 {
        let z = m.leading_zeros();
        let log2_m = ((31 - z) << 23) + ((log2_lin(tab, m << z) + 16) >> 5);
        log2_m.wrapping_sub(149 << 23)
    } else {
        (e << 23)
            .wrapping_sub(127 << 23)
            .wrapping_add((log2_lin(tab, 0x8000_0000 | (m << 8)) + 16) >> 5)
    }
}

/// The keys of one sampling run: coarse for every point, exact for the candidates.
pub(crate) struct Keys {
    tab: &'static [u32; TABLES_LEN],
    key: (u32, u32),
    /// `uniform`: every weight is 1 (log2 w = 0).
    uniform: bool,
}

impl Keys {
    pub(crate) fn new(key: (u32, u32), uniform: bool) -> Self {
        Keys {
            tab: tables(),
            key,
            uniform,
        }
    }

    /// The coarse key of point i with weight w > 0 (`u32::MAX` for w ≤ 0, as the exact one).
    #[inline]
    pub(crate) fn coarse(&self, w: f32, i: u32) -> u32 {
        let e = coarse_neg_ln(self.tab, random_u32(self.key, i));
        if self.uniform {
            e.wrapping_add(KEY_BIAS)
        } else if w > 0.0 {
            e.wrapping_sub(coarse_weight(self.tab, w)).wrapping_add(KEY_BIAS)
        } else {
            u32::MAX
        }
    }

    /// The exact key ([`es_key`], what the GPU computes).
    #[inline]
    pub(crate) fn exact(&self, w: f32, i: u32) -> u32 {
        let bits = random_u32(self.key, i);
        if self.uniform {
            log2_neg_ln(bits).wrapping_add(KEY_BIAS)
        } else if w > 0.0 {
            es_key(bits, w)
        } else {
            u32::MAX
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gpu::random::pcg_hash;
    use crate::sample::random::TEST_WEIGHTS;

    #[test]
    fn coarse_keys_stay_within_the_slack_of_the_exact_ones() {
        let ws = TEST_WEIGHTS;
        for uniform in [false, true] {
            let keys = Keys::new((0x1234, 0x5678), uniform);
            let mut worst = 0u32;
            for i in 0..200_000u32 {
                let w = if i < 9 {
                    ws[i as usize]
                } else {
                    f32::from_bits(pcg_hash(i) & 0x7f7f_ffff)
                };
                let (c, e) = (keys.coarse(w, i), keys.exact(w, i));
                worst = worst.max(c.abs_diff(e));
            }
            // Both are within 2 units of the true value; the slack is far above that.
            assert!(
                worst <= 4,
                "coarse and exact keys {worst} units apart (uniform {uniform})"
            );
            assert!(worst < SLACK);
        }
    }
}
