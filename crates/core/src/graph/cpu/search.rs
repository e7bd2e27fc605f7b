//! CPU mirror of search_common.wgsl, knn_search.wgsl and radius_search.wgsl: the same
//! levels, blocks, coverage test and list order, without the loop budget (the CPU has no
//! iteration limit, so a row is always finished in one go).

use super::grid_hash::{fine_cell, grid_coord, level_shift, morton, SortedGrid};

/// A neighbour found by a search: sorted index and squared distance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Neighbor {
    /// Index into the sorted arrays.
    pub sorted: u32,
    /// Squared distance to the query.
    pub dist2: f32,
}

#[inline]
fn dist2(a: [f32; 3], b: [f32; 3]) -> f32 {
    let d = [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
    d[0] * d[0] + d[1] * d[1] + d[2] * d[2]
}

impl SortedGrid {
    /// First sorted index whose code is >= c (`beyond`: past every code). Mirror of
    /// `lower_bound`.
    #[inline]
    fn lower_bound(&self, c: u32, beyond: bool) -> u32 {
        if beyond {
            return self.codes.len() as u32;
        }
        let shift = self.layout.dir_shift();
        let p = (c >> shift) as usize;
        let lo = self.dir[p] as usize;
        if c & ((1u32 << shift) - 1) == 0 {
            return lo as u32;
        }
        let hi = self.dir[p + 1] as usize;
        (lo + self.codes[lo..hi].partition_point(|&x| x < c)) as u32
    }

    /// Sorted range of the level-l cell c. Mirror of `cell_range`.
    pub fn cell_range(&self, c: [i32; 3], l: u32) -> (u32, u32) {
        let bits = self.layout.bits;
        if c.iter().any(|&v| v < 0) {
            return (0, 0);
        }
        let cu = c.map(|v| v as u32);
        if (0..3).any(|a| cu[a] > ((1u32 << bits[a]) - 1) >> l) {
            return (0, 0);
        }
        let first = cu.map(|v| v << l);
        let lo = morton(first, bits, self.layout.order);
        let shift = level_shift(l, bits);
        let total = self.layout.total_bits();
        let (hi, beyond) = if shift >= 32 {
            (0, true)
        } else {
            let span = 1u32 << shift;
            if lo > u32::MAX - span || (total < 32 && lo + span >= (1u32 << total)) {
                (0, true)
            } else {
                (lo + span, false)
            }
        };
        (self.lower_bound(lo, false), self.lower_bound(hi, beyond))
    }

    fn coverage(&self, b: [i32; 3], g: [f32; 3], l: u32) -> f32 {
        let mut cov = 3.0e38f32;
        let w = (1u32 << l) as f32;
        for a in 0..3 {
            let cells = (1u32 << self.layout.bits[a]) as f32;
            let lo = b[a] as f32 * w;
            let hi = (b[a] + 2) as f32 * w;
            if lo > 0.0 {
                cov = cov.min((g[a] - lo) * self.layout.h0);
            }
            if hi < cells {
                cov = cov.min((hi - g[a]) * self.layout.h0);
            }
        }
        if cov >= 3.0e38 {
            return cov;
        }
        (cov - self.layout.coverage_eps).max(0.0)
    }

    fn own_count(&self, g: [f32; 3], l: u32) -> u32 {
        let c = fine_cell(g, self.layout.bits).map(|v| (v >> l) as i32);
        let (a, b) = self.cell_range(c, l);
        b - a
    }

    /// The k nearest other points of sorted point `i` (within `radius2` when finite),
    /// ordered by (distance, input index). `start_cap` caps the start level (the radius
    /// graph's block level). Mirror of `knn_search`.
    ///
    /// `hint` (the CPU path passes the previous row's level) only changes where the search
    /// for the start level begins, never the result.
    pub fn knn_row(
        &self,
        i: usize,
        k: usize,
        radius2: f32,
        start_cap: u32,
        hint: &mut Option<u32>,
        out: &mut Vec<Neighbor>,
    ) {
        out.clear();
        if k == 0 {
            return;
        }
        let layout = &self.layout;
        let q = self.point(i);
        let g = grid_coord(q, layout);
        let max_level = layout.max_level();
        // Smallest level whose own cell holds more than k points.
        let lo = match *hint {
            Some(h) => {
                let mut l = h.min(max_level);
                if self.own_count(g, l) as usize > k {
                    while l > 0 && self.own_count(g, l - 1) as usize > k {
                        l -= 1;
                    }
                } else {
                    while l < max_level && self.own_count(g, l) as usize <= k {
                        l += 1;
                    }
                }
                l
            }
            None => {
                let (mut lo, mut hi) = (0, max_level);
                while lo < hi {
                    let mid = (lo + hi) / 2;
                    if self.own_count(g, mid) as usize > k {
                        hi = mid;
                    } else {
                        lo = mid + 1;
                    }
                }
                lo
            }
        };
        *hint = Some(lo);
        let mut level = lo.min(start_cap).saturating_sub(1);
        let mut b = first_block(g, level);
        // (d2, input index, sorted index), sorted.
        let mut best: Vec<(f32, u32, u32)> = Vec::with_capacity(k + 1);
        let before = |d: f32, o: u32, e: &(f32, u32, u32)| d < e.0 || (d == e.0 && o < e.1);
        'search: loop {
            for cell in 0..8u32 {
                let c = [0, 1, 2].map(|a| b[a] + ((cell >> a) & 1) as i32);
                let (start, end) = self.cell_range(c, level);
                for j in start as usize..end as usize {
                    if j == i {
                        continue;
                    }
                    let d = dist2(q, self.point(j));
                    if d > radius2 {
                        continue;
                    }
                    if best.len() == k && d > best[k - 1].0 {
                        continue;
                    }
                    let o = self.perm[j];
                    if best.len() == k && !before(d, o, &best[k - 1]) {
                        continue;
                    }
                    let slot = best.partition_point(|e| !before(d, o, e));
                    if slot > 0 && best[slot - 1].1 == o {
                        continue;
                    }
                    if best.len() == k {
                        best.pop();
                    }
                    best.insert(slot, (d, o, j as u32));
                    if best.len() == k && best[k - 1].0 == 0.0 {
                        break 'search;
                    }
                }
            }
            let cov = self.coverage(b, g, level);
            let cov2 = cov * cov;
            let full = best.len() == k && best[k - 1].0 < cov2;
            if full || radius2 < cov2 || cov >= 3.0e38 || level >= max_level {
                break;
            }
            b = next_block(b, g, level);
            level += 1;
        }
        out.extend(best.iter().map(|&(d, _, j)| Neighbor { sorted: j, dist2: d }));
    }

    /// Every other point within `radius2` of sorted point `i`, scanning the block at
    /// `level`, in scan order. Mirror of `radius_search`.
    pub fn radius_row(&self, i: usize, radius2: f32, level: u32, out: &mut Vec<Neighbor>) {
        out.clear();
        let q = self.point(i);
        let g = grid_coord(q, &self.layout);
        let b = first_block(g, level);
        for cell in 0..8u32 {
            let c = [0, 1, 2].map(|a| b[a] + ((cell >> a) & 1) as i32);
            let (start, end) = self.cell_range(c, level);
            for j in start as usize..end as usize {
                if j == i {
                    continue;
                }
                let d = dist2(q, self.point(j));
                if d <= radius2 {
                    out.push(Neighbor {
                        sorted: j as u32,
                        dist2: d,
                    });
                }
            }
        }
    }
}

/// Lower corner of the nearest 2x2x2 block of level-l cells. Mirror of `first_block`.
pub fn first_block(g: [f32; 3], l: u32) -> [i32; 3] {
    [0, 1, 2].map(|a| {
        let s = ldexp(g[a], -(l as i32));
        let c = s.floor();
        #[allow(clippy::cast_possible_truncation, reason = "cell index below 2^24")]
        let ci = c as i32;
        if s - c >= 0.5 {
            ci
        } else {
            ci - 1
        }
    })
}

/// The level-(l+1) block containing the level-l block b. Mirror of `next_block`.
pub fn next_block(b: [i32; 3], g: [f32; 3], l: u32) -> [i32; 3] {
    [0, 1, 2].map(|a| {
        let bv = b[a];
        if bv & 1 != 0 {
            (bv - 1) / 2
        } else {
            let parent = bv / 2;
            let s = ldexp(g[a], -((l + 1) as i32));
            if s - parent as f32 >= 0.5 {
                parent
            } else {
                parent - 1
            }
        }
    })
}

/// x * 2^e, exactly (e small).
fn ldexp(x: f32, e: i32) -> f32 {
    x * 2f32.powi(e)
}
