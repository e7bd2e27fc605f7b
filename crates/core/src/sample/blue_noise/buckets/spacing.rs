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
        let spacing = self.spacing_on_grid(rms);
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

    /// `rms` of each slot's [`SPACING_K`] nearest squared distances (all the others' in a
    /// smaller set) by the graph's grid search, several times faster than a walk down the
    /// tree: the same f32 distances (itself left out, its copies in), ascending.
    pub(super) fn spacing_on_grid(&mut self, rms: impl Fn(&[f32]) -> f64 + Sync) -> Vec<f64> {
        const ROWS: usize = 2048;
        let n = self.ids.len();
        if n < 2 {
            return vec![rms(&[]); n];
        }
        let k = SPACING_K.min(n - 1);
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
                grid.knn_rows_grouped(rows, k, &mut nbr[..len], &mut d2[..len]);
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
}
