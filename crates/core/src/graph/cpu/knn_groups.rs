//! The CPU path's kNN: queries taken a grid cell at a time. For a cell C of the level
//! where it holds at least `k / 2` points (or one level finer, when that level's block
//! still holds 5k points), the points of the 3x3x3 cells around C are gathered once;
//! every query in C scans them (C's own points first, in sorted order, so a full list at
//! distance 0 ends the scan as in the kernel). Queries whose k-th distance is not below
//! their distance to the gathered block's boundary are retried together one level up,
//! and the rare rest fall back to the kernel mirror (`knn_row`). Each cell's sorted range
//! comes from a small cache, since consecutive groups share most of their blocks. Results
//! are identical to the mirror's: the same squared distances, the same (distance, index)
//! order; only the work is shared.

use super::grid_hash::{fine_cell, grid_coord, SortedGrid};
use std::ops::Range;

/// Earlier queries kept as bounds for the next one (the previous query alone: a loose
/// bound after each jump of the grid's order, and a scoring pass about 8% slower at 4M).
const PREV: usize = 8;

/// The k best of one query, as (distance bits, input index) keys.
struct Top {
    keys: Vec<u64>,
    dist: Vec<f32>,
    /// The last [`PREV`] queries' points and k-th squared distances (bounds for the next
    /// one; an infinite distance: none yet).
    prev: [([f32; 3], f32); PREV],
    prev_at: usize,
}

impl Default for Top {
    fn default() -> Self {
        Self {
            keys: Vec::new(),
            dist: Vec::new(),
            prev: [([0.0; 3], f32::INFINITY); PREV],
            prev_at: 0,
        }
    }
}

impl Top {
    /// Writes the list as (input index, squared distance).
    fn write(&self, k: usize, nbr: &mut [u32], d2: &mut [f32]) {
        for (s, &key) in self.keys[..k].iter().enumerate() {
            nbr[s] = (key & 0xffff_ffff) as u32;
            d2[s] = f32::from_bits((key >> 32) as u32);
        }
    }
}

/// The sorted ranges of the cells met lately, direct-mapped: consecutive groups in the
/// grid's order share most of their 3x3x3 blocks, so most of a block's cells were looked
/// up for the group before (each lookup is a Morton code and two binary searches).
struct CellCache {
    /// (cell, level, its range); level `u32::MAX` marks an empty slot.
    slots: Vec<([i32; 3], u32, (u32, u32))>,
}

impl CellCache {
    /// Slots, a power of two.
    const SLOTS: usize = 256;

    fn new() -> Self {
        Self {
            slots: vec![([0; 3], u32::MAX, (0, 0)); Self::SLOTS],
        }
    }

    /// `grid.cell_range(c, l)`, from the cache when it holds it.
    #[inline(always)]
    fn range(&mut self, grid: &SortedGrid, c: [i32; 3], l: u32) -> (u32, u32) {
        let h = (c[0] as u32).wrapping_mul(0x9E37_79B1)
            ^ (c[1] as u32).wrapping_mul(0x85EB_CA77)
            ^ (c[2] as u32).wrapping_mul(0xC2B2_AE3D)
            ^ l.wrapping_mul(0x27D4_EB2F);
        let slot = &mut self.slots[(h >> (32 - Self::SLOTS.trailing_zeros())) as usize];
        if slot.0 == c && slot.1 == l {
            return slot.2;
        }
        let r = grid.cell_range(c, l);
        *slot = (c, l, r);
        r
    }
}

/// Candidate points of one group, structure of arrays.
#[derive(Default)]
struct Candidates {
    x: Vec<f32>,
    y: Vec<f32>,
    z: Vec<f32>,
    input: Vec<u32>,
    /// The block's centre cell and level (set by `gather`).
    cell: [i32; 3],
    level: u32,
}

impl SortedGrid {
    /// kNN rows of the sorted points `rows` (1 <= k <= 64), written to `nbr` (input indices)
    /// and `d2` with stride k.
    pub fn knn_rows_grouped(&self, rows: std::ops::Range<usize>, k: usize, nbr: &mut [u32], d2: &mut [f32]) {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2 (checked just above).
            unsafe { self.knn_rows_avx2(rows, k, nbr, d2) };
            return;
        }
        self.knn_rows(rows, k, nbr, d2);
    }

    /// [`Self::knn_rows_grouped`] compiled for AVX2: the candidates' distances and masks
    /// take 8 lanes instead of SSE2's 2 to 4. The same operations in the same order, so the
    /// same bits (no fused multiply-adds: Rust never contracts `a * b + c`).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn knn_rows_avx2(&self, rows: Range<usize>, k: usize, nbr: &mut [u32], d2: &mut [f32]) {
        self.knn_rows(rows, k, nbr, d2);
    }

    #[inline(always)]
    fn knn_rows(&self, rows: Range<usize>, k: usize, nbr: &mut [u32], d2: &mut [f32]) {
        let layout = &self.layout;
        let max_level = layout.max_level();
        let target = (k / 2).max(1) as u32;
        let mut cand = Candidates::default();
        let mut cells = CellCache::new();
        let mut top = Top::default();
        let (mut failed, mut retry) = (Vec::new(), Vec::new());
        let mut fallback = Vec::with_capacity(k);
        let mut hint = None;
        let mut level_hint = 0u32;
        let mut i = rows.start;
        while i < rows.end {
            let g0 = grid_coord(self.point(i), layout);
            let fine = fine_cell(g0, layout.bits);
            // Smallest level whose cell around point i holds `target` points.
            // (The previous group's level is the guess; walk down or up from it.)
            let at = |cells: &mut CellCache, l: u32| cells.range(self, fine.map(|v| (v >> l) as i32), l);
            let mut level = level_hint.min(max_level);
            let mut range = at(&mut cells, level);
            if range.1 - range.0 >= target {
                while level > 0 {
                    let finer = at(&mut cells, level - 1);
                    if finer.1 - finer.0 < target {
                        break;
                    }
                    level -= 1;
                    range = finer;
                }
            } else {
                while level < max_level && range.1 - range.0 < target {
                    level += 1;
                    range = at(&mut cells, level);
                }
            }
            // One level finer still, when its 3x3x3 block alone holds enough candidates
            // (on surfaces a level holds 4x fewer points than the next).
            let mut cell = fine.map(|v| (v >> level) as i32);
            let mut gathered = false;
            // Worth a look only when this level's own cell is well past the target.
            if level > 0 && range.1 - range.0 >= 4 * target {
                let finer = at(&mut cells, level - 1);
                let finer_cell = fine.map(|v| (v >> (level - 1)) as i32);
                self.gather(finer_cell, level - 1, finer, &mut cand, &mut cells);
                if cand.x.len() >= 5 * k {
                    level -= 1;
                    range = finer;
                    cell = finer_cell;
                    gathered = true;
                }
            }
            level_hint = level;
            let group_end = (range.1 as usize).min(rows.end).max(i + 1);
            if !gathered {
                self.gather(cell, level, range, &mut cand, &mut cells);
            }

            failed.clear();
            for q_i in i..group_end {
                let own_at = q_i - range.0 as usize;
                if !self.scan_candidates(&cand, q_i, Some(own_at), k, &mut top) {
                    failed.push(q_i);
                    continue;
                }
                let at = (q_i - rows.start) * k;
                top.write(k, &mut nbr[at..at + k], &mut d2[at..at + k]);
            }
            if !failed.is_empty() && level < max_level {
                // Retry the stragglers together one level up (the block around the parent).
                let up = level + 1;
                let parent = fine.map(|v| (v >> up) as i32);
                let prange = at(&mut cells, up);
                self.gather(parent, up, prange, &mut cand, &mut cells);
                retry.clear();
                for &q_i in &failed {
                    if self.scan_candidates(&cand, q_i, Some(q_i - prange.0 as usize), k, &mut top) {
                        let at = (q_i - rows.start) * k;
                        top.write(k, &mut nbr[at..at + k], &mut d2[at..at + k]);
                    } else {
                        retry.push(q_i);
                    }
                }
                std::mem::swap(&mut failed, &mut retry);
            }
            for &q_i in &failed {
                self.knn_row(q_i, k, f32::MAX, u32::MAX, &mut hint, &mut fallback);
                let at = (q_i - rows.start) * k;
                for (s, e) in fallback.iter().enumerate() {
                    nbr[at + s] = self.perm[e.sorted as usize];
                    d2[at + s] = e.dist2;
                }
            }
            i = group_end;
        }
    }

    #[inline(always)]
    /// Scans the gathered candidates for query `q_i` (at `own_at` among them) into `top`;
    /// true when the list is provably exact (its k-th distance is below the distance to
    /// the block's outside).
    fn scan_candidates(&self, cand: &Candidates, q_i: usize, own_at: Option<usize>, k: usize, top: &mut Top) -> bool {
        let q = self.point(q_i);
        top.dist.clear();
        top.dist
            .extend(cand.x.iter().zip(&cand.y).zip(&cand.z).map(|((&x, &y), &z)| {
                let (dx, dy, dz) = (q[0] - x, q[1] - y, q[2] - z);
                dx * dx + dy * dy + dz * dz
            }));
        if let Some(t) = own_at {
            top.dist[t] = f32::INFINITY;
        }
        // Keys (squared distance bits << 32 | input index) order like (distance, index):
        // distances are >= 0, so their bits compare as the floats do. The k smallest keys
        // are kept, sorted (by sorting networks or by selection, see `smallest`; an
        // insertion list costs k moves for every candidate that enters it). Only
        // candidates within a bound enter: each of the last PREV queries p had k points
        // within r_p, so q has k points other than itself within the least r_p + |q − p|.
        // When fewer than k candidates pass (those points were not gathered here), all of
        // them enter; either way the k smallest keys are the same.
        let key = |t: usize| (u64::from(top.dist[t].to_bits()) << 32) | u64::from(cand.input[t]);
        let best = &mut top.keys;
        best.clear();
        let mut best_r = f32::INFINITY;
        for &(p, kth) in &top.prev {
            let dq = ((q[0] - p[0]).powi(2) + (q[1] - p[1]).powi(2) + (q[2] - p[2]).powi(2)).sqrt();
            best_r = best_r.min(kth.sqrt() + dq);
        }
        let bound = best_r.is_finite().then_some(best_r * best_r * (1.0 + 1e-4));
        if let Some(bound) = bound {
            keys_within(&top.dist, bound, key, best);
            if best.len() < k {
                best.clear();
            }
        }
        if best.is_empty() {
            best.extend((0..top.dist.len()).map(key));
        }
        if best.len() < k {
            return false;
        }
        super::smallest::keep_smallest_sorted(best, k);
        let kth = f32::from_bits((best[k - 1] >> 32) as u32);
        if kth.is_finite() {
            top.prev[top.prev_at % PREV] = (q, kth);
            top.prev_at += 1;
        }
        let w = (1u32 << cand.level) as f32;
        best[k - 1] != u64::MAX
            && (kth == 0.0 || kth < self.block3_coverage2(cand.cell, grid_coord(q, &self.layout), w))
    }

    /// Points of the 3x3x3 level-l cells around `cell`, the centre cell (`own`) first.
    #[inline(always)]
    fn gather(&self, cell: [i32; 3], l: u32, own: (u32, u32), out: &mut Candidates, cells: &mut CellCache) {
        out.x.clear();
        out.y.clear();
        out.z.clear();
        out.input.clear();
        (out.cell, out.level) = (cell, l);
        let mut push = |r: (u32, u32)| {
            let r = r.0 as usize..r.1 as usize;
            out.x.extend_from_slice(&self.xs[r.clone()]);
            out.y.extend_from_slice(&self.ys[r.clone()]);
            out.z.extend_from_slice(&self.zs[r.clone()]);
            out.input.extend_from_slice(&self.perm[r]);
        };
        push(own);
        // Nearer cells first (faces, edges, corners), so the list fills with close points
        // and later candidates fail the k-th distance test at once.
        for d in NEIGHBOURS_BY_DISTANCE {
            push(cells.range(self, [cell[0] + d[0], cell[1] + d[1], cell[2] + d[2]], l));
        }
    }

    /// Squared distance from grid coordinate g (inside `cell`) to the outside of the 3x3x3
    /// block of cells `w` fine cells wide around it (f32 max past the grid's edges).
    fn block3_coverage2(&self, cell: [i32; 3], g: [f32; 3], w: f32) -> f32 {
        let mut cov = f32::MAX;
        for a in 0..3 {
            let cells = (1u32 << self.layout.bits[a]) as f32;
            let lo = (cell[a] - 1) as f32 * w;
            let hi = (cell[a] + 2) as f32 * w;
            if lo > 0.0 {
                cov = cov.min((g[a] - lo) * self.layout.h0);
            }
            if hi < cells {
                cov = cov.min((hi - g[a]) * self.layout.h0);
            }
        }
        if cov == f32::MAX {
            return f32::MAX;
        }
        let c = (cov - self.layout.coverage_eps).max(0.0);
        c * c
    }
}

/// Appends to `out` the keys of the candidates within `bound`, in candidate order: a mask
/// of 64 comparisons at a time (vectorisable), then its set bits.
#[inline(always)]
fn keys_within(dist: &[f32], bound: f32, key: impl Fn(usize) -> u64, out: &mut Vec<u64>) {
    let mask_of = |block: &[f32]| {
        let mut mask = 0u64;
        for (b, &d) in block.iter().enumerate() {
            mask |= u64::from(d <= bound) << b;
        }
        mask
    };
    let full = dist.len() / 64;
    for c in 0..=full {
        let mut mask = if c < full {
            let block: &[f32; 64] = dist[c * 64..c * 64 + 64].try_into().expect("64 entries");
            mask_of(block)
        } else {
            mask_of(&dist[c * 64..])
        };
        while mask != 0 {
            out.push(key(c * 64 + mask.trailing_zeros() as usize));
            mask &= mask - 1;
        }
    }
}

/// The 26 neighbour offsets, faces first, then edges, then corners.
const NEIGHBOURS_BY_DISTANCE: [[i32; 3]; 26] = {
    let mut out = [[0; 3]; 26];
    let mut n = 0;
    let mut manhattan = 1;
    while manhattan <= 3 {
        let mut i: i32 = 0;
        while i < 27 {
            let d = [i % 3 - 1, (i / 3) % 3 - 1, i / 9 - 1];
            if d[0].abs() + d[1].abs() + d[2].abs() == manhattan {
                out[n] = d;
                n += 1;
            }
            i += 1;
        }
        manhattan += 1;
    }
    out
};

#[cfg(test)]
mod tests {
    use super::*;
    use crate::graph::cpu::bbox;
    use crate::graph::GridLayout;

    /// The run-time choice (AVX2 where the CPU has it) and the portable build give the same
    /// rows.
    #[test]
    fn the_avx2_and_portable_builds_agree() {
        let pts: Vec<[f32; 3]> = crate::generate::generate(crate::generate::Scene::City, 20_000, 5)
            .iter()
            .map(|p| p.map(|v| v as f32))
            .collect();
        let (lo, hi) = bbox(&pts);
        let grid = SortedGrid::build(&pts, GridLayout::new(lo, hi, pts.len()));
        let (n, k) = (grid.len(), 30);
        let run = |portable: bool| {
            let (mut nbr, mut d2) = (vec![0u32; n * k], vec![0f32; n * k]);
            if portable {
                grid.knn_rows(0..n, k, &mut nbr, &mut d2);
            } else {
                grid.knn_rows_grouped(0..n, k, &mut nbr, &mut d2);
            }
            (nbr, d2)
        };
        let (nbr, d2) = run(true);
        let (b, e) = run(false);
        assert!(b == nbr && e.iter().zip(&d2).all(|(x, y)| x.to_bits() == y.to_bits()));
    }

    /// The grouped rows are the kernel mirror's (`knn_row`), point by point, on scenes of
    /// several shapes, on a quantised grid full of equal distances and on clusters far
    /// apart, for several k.
    #[test]
    fn the_grouped_rows_are_the_mirrors() {
        use crate::generate::{generate, Scene};
        let f32s = |v: Vec<[f64; 3]>| -> Vec<[f32; 3]> { v.iter().map(|p| p.map(|c| c as f32)).collect() };
        let mut clouds: Vec<(&str, Vec<[f32; 3]>)> = [
            ("city", Scene::City),
            ("plane", Scene::Plane),
            ("noisy sphere", Scene::NoisySphere),
            ("line", Scene::Line),
        ]
        .iter()
        .map(|&(name, scene)| (name, f32s(generate(scene, 6_000, 3))))
        .collect();
        let quantised: Vec<[f32; 3]> = f32s(generate(Scene::UniformCube, 6_000, 4))
            .iter()
            .map(|p| p.map(|c| (c * 12.0).round() / 12.0))
            .collect();
        clouds.push(("quantised", quantised));
        let mut clusters = f32s(generate(Scene::Sphere, 3_000, 5));
        let far = f32s(generate(Scene::UniformCube, 3_000, 6));
        clusters.extend(far.iter().map(|p| [p[0] * 0.01 + 40.0, p[1] * 0.01, p[2]]));
        clouds.push(("clusters", clusters));
        for (name, pts) in &clouds {
            let (lo, hi) = bbox(pts);
            let grid = SortedGrid::build(pts, GridLayout::new(lo, hi, pts.len()));
            let n = grid.len();
            for k in [1, 6, 30] {
                let (mut nbr, mut d2) = (vec![0u32; n * k], vec![0f32; n * k]);
                grid.knn_rows_grouped(0..n, k, &mut nbr, &mut d2);
                let (mut hint, mut row) = (None, Vec::new());
                for i in 0..n {
                    grid.knn_row(i, k, f32::MAX, u32::MAX, &mut hint, &mut row);
                    let mirror: Vec<(u32, u32)> = row
                        .iter()
                        .map(|e| (grid.perm[e.sorted as usize], e.dist2.to_bits()))
                        .collect();
                    let grouped: Vec<(u32, u32)> = (i * k..(i + 1) * k).map(|e| (nbr[e], d2[e].to_bits())).collect();
                    assert!(grouped == mirror, "{name}, k = {k}, row {i}");
                }
            }
        }
    }
}
