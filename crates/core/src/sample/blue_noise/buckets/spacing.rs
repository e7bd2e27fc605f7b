//! The pool points' spacing: the RMS distance to their nearest neighbours, and the radii
//! it gives.

use super::{Buckets, SPACING_K};
use rayon::prelude::*;

impl Buckets {
    /// r = ½ s √ratio for every point (bucket order), s the RMS distance to the
    /// [`SPACING_K`] nearest other points; a point with that many duplicates takes a
    /// thousandth of the median spacing, so that duplicates still crowd each other.
    pub(in super::super) fn radii(&mut self, ratio: &[f64]) -> Vec<f64> {
        let n = self.ids.len();
        // The RMS of ascending squared distances, summed in f64 in that order.
        let rms = |near: &[f32]| {
            #[allow(clippy::cast_precision_loss, reason = "a handful of neighbours")]
            let count = near.len().max(1) as f64;
            (near.iter().map(|&d| f64::from(d)).sum::<f64>() / count).sqrt()
        };
        let spacing: Vec<f64> = if n > SPACING_K {
            self.spacing_on_grid(rms)
        } else {
            (0..n).into_par_iter().map(|i| rms(&self.nearest(i))).collect()
        };
        let median = if n == 0 {
            0.0
        } else {
            *spacing.clone().select_nth_unstable_by(n / 2, f64::total_cmp).1
        };
        let least = (median * 1e-3).max(f64::MIN_POSITIVE);
        spacing
            .iter()
            .zip(ratio)
            .map(|(&s, &r)| 0.5 * s.max(least) * r.sqrt())
            .collect()
    }

    /// `rms` of each slot's [`SPACING_K`] nearest squared distances (more than that many
    /// points) by the graph's grid search, several times faster than the tree's: the same
    /// distances (the same f32 arithmetic, itself left out, its copies in), ascending.
    pub(super) fn spacing_on_grid(&mut self, rms: impl Fn(&[f32]) -> f64 + Sync) -> Vec<f64> {
        const ROWS: usize = 2048;
        let (n, k) = (self.ids.len(), SPACING_K);
        // The coordinates leave the buckets while the grid holds them (the pool's peak
        // memory), and come back from its copy. Before any removal, position j is slot j.
        let [x, y, z] = std::mem::take(&mut self.live);
        let points: Vec<[f32; 3]> = (0..n).map(|j| [x[j], y[j], z[j]]).collect();
        drop((x, y, z));
        let grid = crate::graph::cpu::sorted_grid(&points);
        drop(points);
        let mut sorted = vec![0f64; n];
        sorted.par_chunks_mut(ROWS).enumerate().for_each_init(
            || (vec![0u32; ROWS * k], vec![0f32; ROWS * k]),
            |(nbr, d2), (c, out)| {
                let rows = c * ROWS..c * ROWS + out.len();
                let len = rows.len() * k;
                grid.knn_rows_grouped(rows, k, None, &mut nbr[..len], &mut d2[..len]);
                for (v, near) in out.iter_mut().zip(d2.chunks_exact(k)) {
                    *v = rms(near);
                }
            },
        );
        // Back in slot order: the coordinates first, each array freed once it is not needed.
        let crate::graph::cpu::grid_hash::SortedGrid { xs, ys, zs, perm, .. } = grid;
        let mut live = [vec![0f32; n], vec![0f32; n], vec![0f32; n]];
        for (s, &slot) in perm.iter().enumerate() {
            let slot = slot as usize;
            (live[0][slot], live[1][slot], live[2][slot]) = (xs[s], ys[s], zs[s]);
        }
        drop((xs, ys, zs));
        self.live = live;
        let mut spacing = vec![0f64; n];
        for (&slot, &v) in perm.iter().zip(&sorted) {
            spacing[slot as usize] = v;
        }
        spacing
    }

    /// The squared distances (f32) from the point at `slot` to its [`SPACING_K`] nearest
    /// others (fewer in a smaller set), ascending.
    pub(super) fn nearest(&self, slot: usize) -> Vec<f32> {
        let Some(q) = self.point(slot) else {
            return Vec::new();
        };
        let mut best: Vec<f32> = Vec::with_capacity(SPACING_K + 1);
        let mut stack = vec![0usize];
        while let Some(at) = stack.pop() {
            let node = &self.nodes[at];
            let bound = if best.len() < SPACING_K {
                f32::INFINITY
            } else {
                best[SPACING_K - 1]
            };
            if node.gap(q) > bound {
                continue;
            }
            if node.right == 0 {
                for j in node.start as usize..node.end as usize {
                    if j == slot {
                        continue;
                    }
                    let d2 = self.dist2(j, q);
                    if best.len() < SPACING_K || d2 < best[SPACING_K - 1] {
                        let at = best.partition_point(|&b| b <= d2);
                        best.insert(at, d2);
                        best.truncate(SPACING_K);
                    }
                }
            } else {
                // The nearer child last, so it is searched first.
                let (l, r) = (at + 1, node.right as usize);
                if self.nodes[l].gap(q) <= self.nodes[r].gap(q) {
                    stack.extend([r, l]);
                } else {
                    stack.extend([l, r]);
                }
            }
        }
        best
    }

    #[inline]
    fn dist2(&self, j: usize, q: [f32; 3]) -> f32 {
        // Before any removal: position j holds slot j.
        let [x, y, z] = &self.live;
        let (dx, dy, dz) = (x[j] - q[0], y[j] - q[1], z[j] - q[2]);
        dx * dx + dy * dy + dz * dz
    }
}
