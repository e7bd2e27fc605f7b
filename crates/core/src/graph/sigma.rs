//! Which rows `Sigma::Auto` takes on a kNN graph. A sixteenth of a large cloud's rows gives
//! its mean edge length to about a part in a thousand (0.14% on zurich.laz, 0.03-0.04% on
//! generated cities of 1M to 16M points), and the graph-free scores would otherwise search
//! every row twice (once for sigma, once for the scores).
//! So on more than [`ALL_ROWS`] points sigma is the mean over the rows of every
//! [`STRIDE`]-th block of [`BLOCK`] rows in the grid's order (blocks, so that a search
//! still serves a run of neighbouring rows); on smaller clouds it is every row's.
//! Radius graphs, whose rows the graph stores anyway, keep the mean over all edges.
//!
//! Every path sums the same sampled edges in the same chunks: the CPU graph
//! ([`knn_mean`]), the graph-free scores and the tiles
//! (`filter::local::sigma_parts`), and the GPU (`edge_length_sum`).

use super::csr::{chunk_sum, mean_of, SIGMA_CHUNK};
use rayon::prelude::*;
use std::ops::Range;

/// Clouds of at most this many points take sigma over every row.
pub const ALL_ROWS: usize = 1 << 18;
/// Rows in a block of consecutive sorted rows.
pub const BLOCK: usize = 64;
/// Larger clouds take one block in this many.
pub const STRIDE: usize = 16;

/// The sampled rows of a cloud of `n` points (sorted row r is taken when
/// `(r / BLOCK) % stride == 0`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SigmaRows {
    stride: usize,
}

impl SigmaRows {
    /// The rule for a cloud of `n` points.
    pub fn of(n: usize) -> Self {
        Self {
            stride: if n <= ALL_ROWS { 1 } else { STRIDE },
        }
    }

    /// 1 (every row) or [`STRIDE`].
    pub fn stride(self) -> usize {
        self.stride
    }

    /// Sampled rows before sorted row `r`.
    pub fn before(self, r: usize) -> usize {
        let span = BLOCK * self.stride;
        (r / span) * BLOCK + (r % span).min(BLOCK)
    }

    /// The sorted row of sampled row `s`.
    pub fn row(self, s: usize) -> usize {
        (s / BLOCK) * BLOCK * self.stride + s % BLOCK
    }

    /// The runs of consecutive sampled rows inside `rows`, in order (one run when every
    /// row is sampled).
    pub fn runs(self, rows: Range<usize>) -> Vec<Range<usize>> {
        if self.stride == 1 {
            return if rows.is_empty() { Vec::new() } else { vec![rows] };
        }
        let (s0, s1) = (self.before(rows.start), self.before(rows.end));
        (s0 / BLOCK..s1.div_ceil(BLOCK))
            .map(|b| {
                let (a, z) = ((b * BLOCK).max(s0), ((b + 1) * BLOCK).min(s1));
                self.row(a)..self.row(z - 1) + 1
            })
            .collect()
    }
}

/// Sigma of a kNN graph from its rows in sorted order (`k` squared distances each, `n`
/// rows): the mean sqrt(d²) over the sampled rows' edges, summed in f64 in chunks of
/// [`SIGMA_CHUNK`] of those edges, in order.
pub fn knn_mean(d2: &[f32], k: usize) -> f32 {
    if k == 0 || d2.is_empty() {
        return 0.0;
    }
    let n = d2.len() / k;
    let rows = SigmaRows::of(n);
    let edges = rows.before(n) * k;
    let partial: Vec<f64> = (0..edges.div_ceil(SIGMA_CHUNK))
        .into_par_iter()
        .map(|c| {
            let (e0, e1) = (c * SIGMA_CHUNK, ((c + 1) * SIGMA_CHUNK).min(edges));
            chunk_sum(sampled_edges(d2, k, rows, e0..e1))
        })
        .collect();
    mean_of(&partial, edges)
}

/// The squared lengths of sampled edges `edges` (numbered over the sampled rows, `k` a
/// row) from all rows' `d2`, in order.
fn sampled_edges(d2: &[f32], k: usize, rows: SigmaRows, edges: Range<usize>) -> impl Iterator<Item = f32> + '_ {
    edges.map(move |e| d2[rows.row(e / k) * k + e % k])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn small_clouds_take_every_row() {
        let r = SigmaRows::of(ALL_ROWS);
        assert_eq!(r.stride(), 1);
        assert_eq!(r.before(1000), 1000);
        assert_eq!(r.row(777), 777);
        assert_eq!(r.runs(5..300), vec![5..300]);
        assert!(r.runs(7..7).is_empty());
    }

    #[test]
    fn large_clouds_take_one_block_in_sixteen() {
        let r = SigmaRows::of(ALL_ROWS + 1);
        assert_eq!(r.stride(), STRIDE);
        let taken: Vec<usize> = (0..5000).filter(|&i| (i / BLOCK).is_multiple_of(STRIDE)).collect();
        for (s, &row) in taken.iter().enumerate() {
            assert_eq!(r.row(s), row);
            assert_eq!(r.before(row), s);
        }
        assert_eq!(r.before(5000), taken.len());
        for (a, b) in [(0, 5000), (10, 64), (63, 1100), (64, 1024), (1000, 2100), (2049, 2050)] {
            let runs: Vec<usize> = r.runs(a..b).into_iter().flatten().collect();
            let want: Vec<usize> = taken.iter().copied().filter(|i| (a..b).contains(i)).collect();
            assert_eq!(runs, want, "{a}..{b}");
        }
    }

    #[test]
    fn the_knn_mean_is_the_sampled_rows_mean() {
        let (n, k) = (ALL_ROWS + 3000, 3);
        let d2: Vec<f32> = (0..n * k).map(|e| (((e / k) % 1024) as f32 + 1.0).powi(2)).collect();
        let rows = SigmaRows::of(n);
        let (mut sum, mut count) = (0f64, 0usize);
        for r in (0..n).filter(|&r| (r / BLOCK).is_multiple_of(STRIDE)) {
            for &d in &d2[r * k..r * k + k] {
                sum += f64::from(d.sqrt());
                count += 1;
            }
        }
        assert_eq!(count, rows.before(n) * k);
        let got = f64::from(knn_mean(&d2, k));
        assert!(
            (got - sum / count as f64).abs() < 1e-5 * got,
            "{got} vs {}",
            sum / count as f64
        );
        // Over every row it would differ: the sampled rows are the short ones here.
        let all: f64 = d2.iter().map(|&d| f64::from(d.sqrt())).sum::<f64>() / d2.len() as f64;
        assert!((got - all).abs() > 1e-4 * got, "{got} vs {all}");
    }
}
