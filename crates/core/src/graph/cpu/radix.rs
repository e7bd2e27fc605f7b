//! The stable sort of (code, index) keys that orders the points into their cells: a radix
//! sort on the code, 8 bits at a time. The most significant digit splits the keys into 256
//! runs in one pass; the runs are then sorted on the remaining digits in parallel. Ties
//! keep their order, so keys made in index order come out ordered by (code, index), as the
//! GPU's stable radix sort orders them.

use rayon::prelude::*;

/// Below this many keys a comparison sort is as fast.
const SMALL: usize = 1 << 12;

/// Sorts `keys` (`code << 32 | index`) by code, stably; `code_bits` bounds the codes
/// (every code is below `2^code_bits`).
pub fn sort_by_code(keys: &mut Vec<u64>, code_bits: u32) {
    let code_bits = code_bits.min(32);
    if keys.len() < SMALL || code_bits == 0 {
        // A stable sort on the code alone, as below: ties keep their (index) order.
        keys.sort_by_key(|k| k >> 32);
        return;
    }
    let digits = code_bits.div_ceil(8);
    let top = 32 + 8 * (digits - 1);
    let mut count = [0usize; 256];
    for &k in keys.iter() {
        count[digit(k, top)] += 1;
    }
    let mut start = [0usize; 256];
    let mut at = 0;
    for (s, &c) in start.iter_mut().zip(&count) {
        *s = at;
        at += c;
    }
    let mut out = super::memory::filled(keys.len(), 0u64);
    let mut next = start;
    for &k in keys.iter() {
        let d = digit(k, top);
        out[next[d]] = k;
        next[d] += 1;
    }
    // The runs of `out` and the same ranges of `keys` as scratch.
    let mut runs = Vec::with_capacity(256);
    let (mut rest_out, mut rest_keys) = (&mut out[..], &mut keys[..]);
    for &c in &count {
        let (a, b) = std::mem::take(&mut rest_out).split_at_mut(c);
        let (x, y) = std::mem::take(&mut rest_keys).split_at_mut(c);
        runs.push((a, x));
        (rest_out, rest_keys) = (b, y);
    }
    let lower = digits - 1;
    runs.into_par_iter().for_each(|(run, scratch)| {
        let (mut from, mut to) = (run, scratch);
        for d in 0..lower {
            scatter(from, to, 32 + 8 * d);
            std::mem::swap(&mut from, &mut to);
        }
        // An odd number of passes leaves the run in the scratch: copy it back.
        if lower % 2 == 1 {
            to.copy_from_slice(from);
        }
    });
    *keys = out;
}

#[inline]
fn digit(k: u64, shift: u32) -> usize {
    ((k >> shift) & 0xff) as usize
}

/// One stable counting pass of `from` into `to` on the digit at `shift`.
fn scatter(from: &[u64], to: &mut [u64], shift: u32) {
    let mut count = [0usize; 256];
    for &k in from {
        count[digit(k, shift)] += 1;
    }
    let mut at = 0;
    for c in &mut count {
        let n = *c;
        *c = at;
        at += n;
    }
    for &k in from {
        let d = digit(k, shift);
        to[count[d]] = k;
        count[d] += 1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Keys in index order with pseudo-random codes below `2^bits`.
    fn keys(n: usize, bits: u32, seed: u64) -> Vec<u64> {
        let mut s = seed;
        (0..n as u64)
            .map(|i| {
                s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                let code = (s >> 33) & ((1u64 << bits) - 1);
                (code << 32) | i
            })
            .collect()
    }

    #[test]
    fn orders_like_a_comparison_sort() {
        for (n, bits) in [
            (10, 5),
            (5000, 1),
            (5000, 8),
            (20_000, 9),
            (70_000, 17),
            (70_000, 24),
            (40_000, 32),
        ] {
            let mut a = keys(n, bits, n as u64 + u64::from(bits));
            let mut b = a.clone();
            sort_by_code(&mut a, bits);
            b.sort_unstable();
            assert_eq!(a, b, "{n} keys, {bits} bits");
        }
    }
}
