//! CPU mirror of the general scan (scan_common.wgsl, scan.wgsl), in kernel shape: each tile
//! of TILE elements is split into WORKGROUP_SIZE runs of ITEMS_PER_THREAD added in order;
//! invocation 0's sequential pass over the run totals gives each run its offset; the tile
//! totals are scanned (exclusive) by the same algorithm, recursively; an element's result
//! is (tile offset + run offset) + its running sum inside the run. For f32 that is the
//! portable GPU path bit for bit; the subgroup path groups the run totals differently and
//! agrees to rounding. u32 sums wrap, as on the GPU. The hierarchical mode (`gscan_local`)
//! scans each tile without a tile offset (an element's result is run offset + running sum)
//! and takes the tile totals as the next level, up to one tile.

use pcresample_shaders::consts::{ITEMS_PER_THREAD, TILE, WORKGROUP_SIZE};

const TILE_US: usize = TILE as usize;
const ITEMS: usize = ITEMS_PER_THREAD as usize;
const RUNS: usize = WORKGROUP_SIZE as usize;

/// Inclusive or exclusive scan of u32 (wrapping), as the portable kernels compute it.
pub fn scan_u32(data: &[u32], inclusive: bool) -> Vec<u32> {
    scan(data, inclusive, 0, u32::wrapping_add)
}

/// Inclusive or exclusive scan of f32, as the portable kernels compute it (bit for bit).
pub fn scan_f32(data: &[f32], inclusive: bool) -> Vec<f32> {
    scan(data, inclusive, 0.0, |a, b| a + b)
}

/// The hierarchical mode of u32 (wrapping): level 0 scans each tile of `data` on its own,
/// each next level the tile totals of the one below, up to a single tile.
pub fn hierarchical_scan_u32(data: &[u32], inclusive: bool) -> Vec<Vec<u32>> {
    hierarchical(data, inclusive, 0, u32::wrapping_add)
}

/// The hierarchical mode of f32, as `gscan_local` computes it (bit for bit).
pub fn hierarchical_scan_f32(data: &[f32], inclusive: bool) -> Vec<Vec<f32>> {
    hierarchical(data, inclusive, 0.0, |a, b| a + b)
}

/// [`hierarchical_scan_f32`] with level 0 scanned in place of `data` (the same bits, one
/// copy of the input less).
pub fn hierarchical_scan_f32_owned(mut data: Vec<f32>, inclusive: bool) -> Vec<Vec<f32>> {
    let add = |a: f32, b: f32| a + b;
    let (mut tile, mut out) = (Vec::with_capacity(TILE_US), Vec::with_capacity(TILE_US));
    let totals: Vec<f32> = data
        .chunks_mut(TILE_US)
        .map(|chunk| {
            tile.clear();
            tile.extend_from_slice(chunk);
            out.clear();
            let total = scan_tile(&tile, inclusive, None, 0.0, add, &mut out);
            chunk.copy_from_slice(&out);
            total
        })
        .collect();
    if data.len() <= TILE_US {
        return vec![data];
    }
    let mut levels = vec![data];
    levels.extend(hierarchical(&totals, inclusive, 0.0, add));
    levels
}

/// The last value of the top level of [`hierarchical_scan_f32`] (inclusive): the total as
/// the kernels see it, without holding level 0 (each tile is scanned into a scratch buffer
/// for its total; the levels above are scanned as usual).
pub fn hierarchical_total_f32(data: &[f32]) -> f32 {
    if data.len() <= TILE_US {
        return hierarchical_scan_f32(data, true)[0].last().copied().unwrap_or(0.0);
    }
    let add = |a: f32, b: f32| a + b;
    let mut out = Vec::with_capacity(TILE_US);
    let totals: Vec<f32> = data
        .chunks(TILE_US)
        .map(|tile| {
            out.clear();
            scan_tile(tile, true, None, 0.0, add, &mut out)
        })
        .collect();
    let upper = hierarchical(&totals, true, 0.0, add);
    upper.last().and_then(|l| l.last()).copied().unwrap_or(0.0)
}

fn hierarchical<T: Copy>(data: &[T], inclusive: bool, zero: T, add: fn(T, T) -> T) -> Vec<Vec<T>> {
    let mut levels = Vec::new();
    // Level 0 reads `data` itself (no copy); the levels above, the totals below them.
    let mut totals = Vec::new();
    loop {
        let input = if levels.is_empty() { data } else { &totals[..] };
        let mut out = Vec::with_capacity(input.len());
        let next: Vec<T> = input
            .chunks(TILE_US)
            .map(|tile| scan_tile(tile, inclusive, None, zero, add, &mut out))
            .collect();
        let single = input.len() <= TILE_US;
        levels.push(out);
        if single {
            return levels;
        }
        totals = next;
    }
}

/// Totals of every run of one tile (mirror of `thread_total`).
fn run_totals<T: Copy>(tile: &[T], zero: T, add: fn(T, T) -> T) -> [T; RUNS] {
    let mut totals = [zero; RUNS];
    for (t, total) in totals.iter_mut().enumerate() {
        let run = tile.get(t * ITEMS..tile.len().min((t + 1) * ITEMS)).unwrap_or(&[]);
        *total = run.iter().fold(zero, |s, &v| add(s, v));
    }
    totals
}

fn scan<T: Copy>(data: &[T], inclusive: bool, zero: T, add: fn(T, T) -> T) -> Vec<T> {
    if data.is_empty() {
        return Vec::new();
    }
    // gscan_totals: each tile's total, then their exclusive scan.
    let offsets: Vec<T> = if data.len() <= TILE_US {
        vec![zero]
    } else {
        let totals: Vec<T> = data
            .chunks(TILE_US)
            .map(|tile| run_totals(tile, zero, add).iter().fold(zero, |a, &b| add(a, b)))
            .collect();
        scan(&totals, false, zero, add)
    };
    // gscan_apply.
    let mut out = Vec::with_capacity(data.len());
    for (tile, &tile_offset) in data.chunks(TILE_US).zip(&offsets) {
        scan_tile(tile, inclusive, Some(tile_offset), zero, add, &mut out);
    }
    out
}

/// One tile as gscan_apply (with `tile_offset`) or gscan_local (without) scans it: each
/// element is (tile offset + run offset) + its running sum, or run offset + running sum.
/// Returns the tile's total (gscan_local's scan_sums entry).
fn scan_tile<T: Copy>(
    tile: &[T],
    inclusive: bool,
    tile_offset: Option<T>,
    zero: T,
    add: fn(T, T) -> T,
    out: &mut Vec<T>,
) -> T {
    let totals = run_totals(tile, zero, add);
    let mut acc = zero;
    for (t, &total) in totals.iter().enumerate() {
        let offset = tile_offset.map_or(acc, |o| add(o, acc));
        acc = add(acc, total);
        let run = tile.get(t * ITEMS..tile.len().min((t + 1) * ITEMS)).unwrap_or(&[]);
        let mut s = zero;
        for &v in run {
            if inclusive {
                s = add(s, v);
                out.push(add(offset, s));
            } else {
                out.push(add(offset, s));
                s = add(s, v);
            }
        }
    }
    acc
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_owned_scan_gives_the_same_bits() {
        for n in [0, 1, 7, TILE_US - 1, TILE_US, TILE_US + 1, 3 * TILE_US * TILE_US + 5] {
            #[allow(clippy::cast_precision_loss, reason = "test values")]
            let data: Vec<f32> = (0..n).map(|i| ((i * 7919) % 1013) as f32 * 0.37 + 0.01).collect();
            for inclusive in [true, false] {
                let want = hierarchical_scan_f32(&data, inclusive);
                let got = hierarchical_scan_f32_owned(data.clone(), inclusive);
                if inclusive {
                    let last = want.last().and_then(|l| l.last()).copied().unwrap_or(0.0);
                    assert_eq!(hierarchical_total_f32(&data).to_bits(), last.to_bits(), "total of {n}");
                }
                let bits = |l: &Vec<Vec<f32>>| {
                    l.iter()
                        .map(|v| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>())
                        .collect::<Vec<_>>()
                };
                assert_eq!(bits(&got), bits(&want), "n {n}, inclusive {inclusive}");
            }
        }
    }
}
