//! CPU mirror of radix_select.wgsl, in kernel shape: the digit histograms of the keys that
//! match the prefix so far, the pick of the digit holding rank M - 1, then the ordered
//! compaction (keys < T in index order, then the first keys == T) and a stable sort of the
//! M by key. Equal to the first M of a stable sort of all keys by key (tested).

use pcresample_shaders::consts::SELECT_BITS;

const BINS: usize = 1 << SELECT_BITS;
const DIGIT_MASK: u32 = (1 << SELECT_BITS) - 1;

/// The threshold: (T = the m-th smallest key, rank of it among the keys equal to T).
/// Mirror of the select_histogram / select_pick passes. `m` is in 1..=keys.len().
pub fn select_threshold(keys: &[u32], m: usize) -> (u32, usize) {
    assert!(m >= 1 && m <= keys.len(), "1 <= m <= n");
    let (mut prefix, mut mask, mut rank) = (0u32, 0u32, m - 1);
    for round in 0..u32::BITS / SELECT_BITS {
        let shift = u32::BITS - SELECT_BITS * (round + 1);
        let mut hist = [0usize; BINS];
        for &k in keys.iter().filter(|&&k| k & mask == prefix) {
            hist[((k >> shift) as usize) & (BINS - 1)] += 1;
        }
        let mut acc = 0;
        for (b, &c) in (0u32..).zip(hist.iter()) {
            if acc + c > rank {
                prefix |= b << shift;
                mask |= DIGIT_MASK << shift;
                rank -= acc;
                break;
            }
            acc += c;
        }
    }
    (prefix, rank)
}

/// Indices of the `m` smallest keys in (key, index) order. Mirror of the whole select.
pub fn select_smallest(keys: &[u32], m: usize) -> Vec<u32> {
    let m = m.min(keys.len());
    if m == 0 {
        return Vec::new();
    }
    let (t, _) = select_threshold(keys, m);
    #[allow(clippy::cast_possible_truncation, reason = "indices below 2^32, as on the GPU")]
    let mut chosen: Vec<u32> = (0..keys.len() as u32).filter(|&i| keys[i as usize] < t).collect();
    #[allow(clippy::cast_possible_truncation, reason = "indices below 2^32, as on the GPU")]
    chosen.extend(
        (0..keys.len() as u32)
            .filter(|&i| keys[i as usize] == t)
            .take(m - chosen.len()),
    );
    chosen.sort_by_key(|&i| keys[i as usize]);
    chosen
}
