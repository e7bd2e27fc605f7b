//! The k smallest of a few dozen kNN keys, sorted: the last step of every row's search.
//!
//! A key is (squared distance bits << 32 | input index): unique, and below 2^63 because a
//! squared distance is never negative. With AVX2, k ≤ 32 and at most [`NETWORK_MOST`]
//! keys, they go through bitonic sorting networks in registers, 32 at a time (four keys a
//! register, eight registers): the first 32 are sorted, then each further 32 are sorted and
//! merged in, keeping the 32 smallest. Criterion (`benches/keys.rs`, k = 30, machine A):
//! 80 ns against 145 for `sort_unstable` on 30 keys, 222 against 433 on 60 (sorted whole);
//! from 80 keys, where the plain path selects first, the two take about the same time. The
//! rows' search spent about a seventh of the default job's time here. Sorting is exact, so
//! the result is the plain path's, which runs otherwise (and for a key at or above 2^63).

/// Keys up to which the networks are used: about even with selection from 80 keys to here,
/// behind it beyond (1,000 keys: 4.3 against 3.4 µs).
#[cfg(target_arch = "x86_64")]
const NETWORK_MOST: usize = 256;

/// Sorts `keys` ascending and keeps the `k` smallest (all of them when there are fewer).
#[inline]
pub(crate) fn keep_smallest_sorted(keys: &mut Vec<u64>, k: usize) {
    #[cfg(target_arch = "x86_64")]
    if k <= avx2::LANES && (2..=NETWORK_MOST).contains(&keys.len()) && std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2 (checked just above).
        if unsafe { avx2::keep_smallest_sorted(keys, k) } {
            return;
        }
    }
    plain(keys, k);
}

/// The same without SIMD: linear-time selection when there are many more than k keys,
/// then a sort.
pub(crate) fn plain(keys: &mut Vec<u64>, k: usize) {
    if k == 0 {
        keys.clear();
        return;
    }
    if keys.len() > 2 * k {
        keys.select_nth_unstable(k - 1);
        keys.truncate(k);
    }
    // A few more than k are sorted whole sooner than selected, then sorted.
    keys.sort_unstable();
    keys.truncate(k);
}

#[cfg(target_arch = "x86_64")]
mod avx2 {
    //! The helpers are `#[inline(always)]` without a target feature of their own, so that
    //! the whole network compiles into [`keep_smallest_sorted`] with AVX2, its 32 keys in
    //! registers throughout; each is called only from there.
    #![allow(
        unsafe_op_in_unsafe_fn,
        reason = "intrinsics only, on values (no memory) unless noted"
    )]

    use std::arch::x86_64::{
        __m256i, _mm256_blend_epi32, _mm256_blendv_epi8, _mm256_cmpgt_epi64, _mm256_loadu_si256, _mm256_maskload_epi64,
        _mm256_or_si256, _mm256_permute4x64_epi64, _mm256_set1_epi64x, _mm256_set_epi64x, _mm256_setzero_si256,
        _mm256_shuffle_epi32, _mm256_storeu_si256, _mm256_testz_si256,
    };

    /// Pads a network's unused places: above every key (keys are below 2^63, compared as
    /// signed numbers).
    const PAD: i64 = i64::MAX;

    type Net = [__m256i; 8];

    /// Keys a network holds: eight registers of four.
    pub(super) const LANES: usize = 32;

    /// [`super::keep_smallest_sorted`] for k ≤ 32; false (and `keys` untouched) when a key
    /// is at or above 2^63, which the signed comparisons would misorder.
    #[target_feature(enable = "avx2")]
    pub(super) fn keep_smallest_sorted(keys: &mut Vec<u64>, k: usize) -> bool {
        debug_assert!(k <= LANES);
        // SAFETY: AVX2 is enabled here; `load` reads only within each chunk and the store
        // writes within `out`.
        unsafe {
            let mut chunks = keys.chunks(LANES);
            let Some(first) = chunks.next() else { return true };
            let (mut best, mut top) = load(first);
            best = sort(best);
            for chunk in chunks {
                let (more, bits) = load(chunk);
                top = _mm256_or_si256(top, bits);
                best = merge_lower(best, sort(more));
            }
            // Only the top bit of the keys' OR matters: test it alone.
            let sign = _mm256_cmpgt_epi64(_mm256_setzero_si256(), top);
            if _mm256_testz_si256(sign, sign) == 0 {
                return false;
            }
            let kept = k.min(keys.len());
            let mut out = [0u64; LANES];
            for (r, reg) in best.iter().enumerate() {
                _mm256_storeu_si256(out.as_mut_ptr().add(4 * r).cast(), *reg);
            }
            keys.clear();
            keys.extend_from_slice(&out[..kept]);
        }
        true
    }

    /// Up to 32 keys into a network, padded, and the OR of the keys.
    ///
    /// # Safety
    /// AVX2; reads only `chunk`'s own memory.
    #[inline(always)]
    unsafe fn load(chunk: &[u64]) -> (Net, __m256i) {
        let mut net = [_mm256_set1_epi64x(PAD); 8];
        let mut top = _mm256_setzero_si256();
        let ptr = chunk.as_ptr();
        for (r, reg) in net.iter_mut().enumerate() {
            let at = 4 * r;
            if at + 4 <= chunk.len() {
                *reg = _mm256_loadu_si256(ptr.add(at).cast());
                top = _mm256_or_si256(top, *reg);
            } else if at < chunk.len() {
                // Lanes at..len are keys (a mask lane takes part when its top bit is set).
                let left = (chunk.len() - at) as i64;
                let mask = _mm256_cmpgt_epi64(_mm256_set1_epi64x(left), _mm256_set_epi64x(3, 2, 1, 0));
                let part = _mm256_maskload_epi64(ptr.add(at).cast(), mask);
                top = _mm256_or_si256(top, part);
                *reg = _mm256_blendv_epi8(*reg, part, mask);
            }
        }
        (net, top)
    }

    /// Lanewise (min, max).
    #[inline(always)]
    unsafe fn min_max(a: __m256i, b: __m256i) -> (__m256i, __m256i) {
        let a_above = _mm256_cmpgt_epi64(a, b);
        (_mm256_blendv_epi8(a, b, a_above), _mm256_blendv_epi8(b, a, a_above))
    }

    /// The lanes in reverse order.
    #[inline(always)]
    unsafe fn reversed(a: __m256i) -> __m256i {
        _mm256_permute4x64_epi64::<0b00_01_10_11>(a)
    }

    /// Within each register: lanes 0, 1 against 3, 2 (`flip`) or against 2, 3, the smaller
    /// of each pair to the low lanes.
    #[inline(always)]
    unsafe fn within_halves(a: __m256i, flip: bool) -> __m256i {
        let other = if flip {
            reversed(a)
        } else {
            _mm256_permute4x64_epi64::<0b01_00_11_10>(a)
        };
        let (lo, hi) = min_max(a, other);
        _mm256_blend_epi32::<0b1111_0000>(lo, hi)
    }

    /// Within each register: lane 0 against 1 and 2 against 3, the smaller to the even lane.
    #[inline(always)]
    unsafe fn within_pairs(a: __m256i) -> __m256i {
        let other = _mm256_shuffle_epi32::<0b01_00_11_10>(a);
        let (lo, hi) = min_max(a, other);
        _mm256_blend_epi32::<0b1100_1100>(lo, hi)
    }

    /// Key e against key e + 4D (register r against r + D, D registers apart, in blocks
    /// of 2D registers), the smaller to e.
    #[inline(always)]
    unsafe fn across<const D: usize>(net: &mut Net) {
        for r in 0..8 {
            if r % (2 * D) < D {
                (net[r], net[r + D]) = min_max(net[r], net[r + D]);
            }
        }
    }

    /// Key e against the key mirrored in its block of 4S keys (S registers, S ≥ 2): the
    /// first step of merging two sorted runs of 2S keys each.
    #[inline(always)]
    unsafe fn mirrored<const S: usize>(net: &mut Net) {
        for a in 0..8 {
            if a % S < S / 2 {
                let b = a - a % S + S - 1 - a % S;
                let (lo, hi) = min_max(net[a], reversed(net[b]));
                (net[a], net[b]) = (lo, reversed(hi));
            }
        }
    }

    /// The last half-cleaners of a bitonic merge, two keys apart, then one.
    #[inline(always)]
    unsafe fn clean_within(net: &mut Net) {
        for reg in net.iter_mut() {
            *reg = within_pairs(within_halves(*reg, false));
        }
    }

    /// The 32 keys sorted ascending (bitonic sort, each merge starting with the mirrored
    /// comparison so that every run is sorted the same way, then half-cleaners).
    #[inline(always)]
    unsafe fn sort(mut net: Net) -> Net {
        // Runs of 2, then 4, within each register.
        for reg in &mut net {
            *reg = within_pairs(within_halves(within_pairs(*reg), true));
        }
        // Runs of 8 keys (2 registers), 16 (4) and 32 (8).
        mirrored::<2>(&mut net);
        clean_within(&mut net);
        mirrored::<4>(&mut net);
        across::<1>(&mut net);
        clean_within(&mut net);
        mirrored::<8>(&mut net);
        across::<2>(&mut net);
        across::<1>(&mut net);
        clean_within(&mut net);
        net
    }

    /// The 32 smallest of `best` and `more` (both sorted), sorted: the smaller of key e and
    /// key 31 − e of the other is one of the 32 smallest, and those 32 form a bitonic run
    /// that half-cleaners sort.
    #[inline(always)]
    unsafe fn merge_lower(mut best: Net, more: Net) -> Net {
        for r in 0..8 {
            best[r] = min_max(best[r], reversed(more[7 - r])).0;
        }
        across::<4>(&mut best);
        across::<2>(&mut best);
        across::<1>(&mut best);
        clean_within(&mut best);
        best
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Unique keys below 2^63, the form of the search's keys, some with equal distances.
    fn keys(seed: u64, n: usize) -> Vec<u64> {
        let mut s = seed | 1;
        let mut next = move || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            s
        };
        (0..n as u64)
            .map(|i| {
                let d = (next() >> 40) as u32 & 0x7f80_00ff;
                (u64::from(d) << 32) | (i * 7919 % 1_000_003)
            })
            .collect()
    }

    #[test]
    fn the_networks_keep_the_k_smallest_in_order_as_the_plain_sort_does() {
        for n in [
            1, 2, 3, 5, 8, 17, 30, 31, 32, 33, 47, 64, 65, 96, 100, 255, 256, 257, 300,
        ] {
            for k in [1, 2, 6, 10, 24, 30, 31, 32] {
                for seed in 0..20 {
                    let input = keys(seed * 1000 + n as u64, n);
                    let mut want = input.clone();
                    plain(&mut want, k);
                    let mut got = input.clone();
                    keep_smallest_sorted(&mut got, k);
                    assert_eq!(got, want, "n {n}, k {k}, seed {seed}");
                    // The networks themselves, at every count (the dispatch above leaves
                    // the largest to selection).
                    #[cfg(target_arch = "x86_64")]
                    if std::arch::is_x86_feature_detected!("avx2") {
                        let mut net = input.clone();
                        // SAFETY: the CPU has AVX2 (checked just above).
                        assert!(unsafe { avx2::keep_smallest_sorted(&mut net, k) });
                        assert_eq!(net, want, "networks: n {n}, k {k}, seed {seed}");
                    }
                }
            }
        }
    }

    #[test]
    fn keys_in_any_order_come_out_the_same() {
        // Sorted and reversed: every comparison of the networks is met both ways.
        let mut sorted = keys(7, 90);
        sorted.sort_unstable();
        let mut reversed = sorted.clone();
        reversed.reverse();
        for input in [sorted.clone(), reversed] {
            let mut got = input;
            keep_smallest_sorted(&mut got, 30);
            assert_eq!(got, sorted[..30]);
        }
    }

    #[test]
    fn a_key_past_2_to_the_63_takes_the_plain_path_and_is_still_in_order() {
        let mut input = keys(3, 40);
        input[5] = u64::MAX;
        input[17] = 1 << 63;
        let mut want = input.clone();
        plain(&mut want, 32);
        keep_smallest_sorted(&mut input, 32);
        assert_eq!(input, want);
        assert!(input.windows(2).all(|w| w[0] < w[1]));
    }

    #[test]
    fn more_than_32_wanted_and_none_wanted() {
        let input = keys(11, 80);
        let mut want = input.clone();
        want.sort_unstable();
        let mut got = input.clone();
        keep_smallest_sorted(&mut got, 48);
        assert_eq!(got, want[..48]);
        let mut none = input;
        keep_smallest_sorted(&mut none, 0);
        assert!(none.is_empty());
    }
}
