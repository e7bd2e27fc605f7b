//! Single-hop scores on the CPU without a stored graph. The high-pass, the pairwise
//! variation and the covariance each read one row of the kNN graph, so each point's score
//! can be computed straight from its neighbour query: the rows are searched a block at a
//! time in the grid's order, scored and dropped. Memory stays a few bytes a point (the
//! sorted grid and the scores) instead of the graph's 20 bytes an edge.
//!
//! With `Sigma::Auto` the weights need the mean edge length of the whole graph first, so
//! the rows are searched twice: once for sigma, once for the scores. Both passes give the
//! bits of [`crate::graph::cpu::build_graph_ordered`] followed by [`super::cpu::scores`]:
//! the same search, sigma summed in the same chunks, the same row functions.

use super::cpu::{covariance_row, variation_row};
use super::{apply_power, Filter};
use crate::error::Result;
use crate::graph::cpu::{bbox, grid_hash::SortedGrid};
use crate::graph::csr::{inv_sigma2, warn_underflow};
use crate::graph::{GraphConfig, GraphKind, GridLayout, Sigma};
use crate::io::progress::Progress;
use crate::points::PointCloud;
use rayon::prelude::*;
use std::time::Instant;

/// Rows searched and scored per task.
const ROWS_PER_TASK: usize = 2048;
/// Edges per partial sum of sigma ([`crate::graph::csr::mean_edge_length`]'s chunk).
const SIGMA_CHUNK: usize = 1 << 16;

/// Scores in input order, with what the sampler and the report need.
#[derive(Debug, Clone)]
pub struct LocalScores {
    /// One score per point, input order (the filter's power applied).
    pub scores: Vec<f32>,
    /// Sigma of the weights.
    pub sigma: f32,
    /// The grid's order (position -> input index), as [`crate::graph::cpu::build_graph_ordered`].
    pub order: Vec<u32>,
    /// Seconds of the grid and the sigma pass.
    pub graph_seconds: f64,
    /// Seconds of the scoring pass.
    pub filter_seconds: f64,
}

/// True when `filter` on `graph` is scored here: a single-hop filter on a kNN graph.
pub fn applies(filter: Filter, graph: &GraphConfig) -> bool {
    let single_hop = matches!(
        filter,
        Filter::HighPass { .. } | Filter::Pairwise | Filter::Covariance { .. }
    );
    single_hop && matches!(graph.kind, GraphKind::Knn { .. })
}

/// The scores of `filter` on the kNN graph of `config`, without building the graph; `None`
/// where [`applies`] is false or the cloud has fewer than two points (the graph path
/// handles those).
/// `progress` goes from 0 to 0.95 over the rows of both passes (the sampler takes the rest).
pub fn scores(
    cloud: &PointCloud,
    config: &GraphConfig,
    filter: Filter,
    progress: &Progress,
) -> Result<Option<LocalScores>> {
    config.validate()?;
    let n = cloud.len();
    let GraphKind::Knn { k } = config.kind else {
        return Ok(None);
    };
    if !applies(filter, config) || n < 2 {
        return Ok(None);
    }
    if u32::try_from(n).is_err() {
        return Err(crate::error::Error::TooLarge(format!(
            "{n} points: at most 2^32 - 1 per graph"
        )));
    }
    let k = (k as usize).min(n - 1);
    let t = Instant::now();
    let points = cloud.positions();
    let (lo, hi) = bbox(points);
    let grid = SortedGrid::build(points, GridLayout::new(lo, hi, n));
    // Each row's k-th squared distance from the sigma pass, then its score, in grid order.
    let mut sorted = vec![0f32; n];
    let passes = if matches!(config.sigma, Sigma::Auto) { 2 } else { 1 };
    let rows = Rows::new(progress, passes * n);
    let (sigma, kth_known) = match config.sigma {
        Sigma::Fixed(v) => (v, false),
        Sigma::Auto => (mean_edge_length(&grid, k, &mut sorted, &rows), true),
    };
    let graph_seconds = t.elapsed().as_secs_f64();
    let t = Instant::now();
    let underflowed = score_rows(&grid, points, (k, kth_known), sigma, filter, (&mut sorted, &rows));
    // Only the order is kept; the rest of the grid goes before the input-order copy.
    let order = grid.into_order();
    let mut scores = vec![0f32; n];
    for (&o, &s) in order.iter().zip(&sorted) {
        scores[o as usize] = s;
    }
    drop(sorted);
    if matches!(config.sigma, Sigma::Fixed(_)) {
        warn_underflow(underflowed, sigma);
    }
    apply_power(filter, &mut scores);
    Ok(Some(LocalScores {
        scores,
        sigma,
        order,
        graph_seconds,
        filter_seconds: t.elapsed().as_secs_f64(),
    }))
}

/// Mean kNN edge length: the sorted-order rows' sqrt(d²) in f64, in chunks of
/// [`SIGMA_CHUNK`] edges summed in order, as the graph's flat `dist2` gives it. A task
/// takes one chunk and searches the rows it touches (a row across a chunk border is
/// searched by both of its tasks). Each row's k-th squared distance goes to `kth` (written
/// by the task where the row starts), for the scoring pass.
fn mean_edge_length(grid: &SortedGrid, k: usize, kth: &mut [f32], done: &Rows<'_>) -> f32 {
    let n = grid.len();
    let edges = n * k;
    let chunks = edges.div_ceil(SIGMA_CHUNK);
    // The rows starting in chunk c: ceil(c C / k) .. ceil((c + 1) C / k).
    let first_row = |c: usize| (c * SIGMA_CHUNK).div_ceil(k).min(n);
    let mut owned = Vec::with_capacity(chunks);
    let mut rest = kth;
    for c in 0..chunks {
        let (head, tail) = rest.split_at_mut(first_row(c + 1) - first_row(c));
        owned.push(head);
        rest = tail;
    }
    let partial: Vec<f64> = owned
        .into_par_iter()
        .enumerate()
        .map_init(
            || (Vec::new(), Vec::new()),
            |(nbr, d2): &mut (Vec<u32>, Vec<f32>), (c, own)| {
                let (e0, e1) = (c * SIGMA_CHUNK, ((c + 1) * SIGMA_CHUNK).min(edges));
                let rows = e0 / k..e1.div_ceil(k);
                nbr.resize(rows.len() * k, 0);
                d2.resize(rows.len() * k, 0.0);
                grid.knn_rows_grouped(rows.clone(), k, None, nbr, d2);
                let at = first_row(c) - rows.start;
                for (r, v) in own.iter_mut().enumerate() {
                    *v = d2[(at + r) * k + k - 1];
                }
                done.add(own.len());
                let skip = e0 - rows.start * k;
                d2[skip..skip + (e1 - e0)].iter().map(|&d| f64::from(d.sqrt())).sum()
            },
        )
        .collect();
    let sum: f64 = partial.iter().sum();
    #[allow(clippy::cast_possible_truncation, reason = "a mean length in f32, as the graph's")]
    let mean = (sum / edges as f64) as f32;
    mean
}

/// Every point's score before the power into `sorted` (grid order; on entry each row's
/// k-th squared distance when `kth_known`), and the number of rows whose weights all
/// underflowed.
fn score_rows(
    grid: &SortedGrid,
    points: &[[f32; 3]],
    (k, kth_known): (usize, bool),
    sigma: f32,
    filter: Filter,
    (sorted, done): (&mut [f32], &Rows<'_>),
) -> usize {
    let inv_s2 = inv_sigma2(sigma);
    let pairwise = filter == Filter::Pairwise;
    let covariance = matches!(filter, Filter::Covariance { .. });
    sorted
        .par_chunks_mut(ROWS_PER_TASK)
        .enumerate()
        .map_init(
            || (Vec::new(), Vec::new(), Vec::new(), Vec::new()),
            |(nbr, d2, w, kth): &mut (Vec<u32>, Vec<f32>, Vec<f32>, Vec<f32>), (task, out)| {
                let start = task * ROWS_PER_TASK;
                nbr.resize(out.len() * k, 0);
                d2.resize(out.len() * k, 0.0);
                w.resize(k, 0.0);
                kth.clear();
                kth.extend_from_slice(out);
                let known = kth_known.then_some(&kth[..]);
                grid.knn_rows_grouped(start..start + out.len(), k, known, nbr, d2);
                let mut underflowed = 0;
                for (r, score) in out.iter_mut().enumerate() {
                    let row = r * k..(r + 1) * k;
                    let mut degree = 0f32;
                    for (wt, &d) in w.iter_mut().zip(&d2[row.clone()]) {
                        *wt = (-d * inv_s2).exp();
                        degree += *wt;
                    }
                    underflowed += usize::from(degree == 0.0);
                    let q = grid.point(start + r);
                    let at = |j: u32| points[j as usize];
                    *score = if covariance {
                        covariance_row(q, &nbr[row], w, degree, inv_s2, at)
                    } else {
                        variation_row(q, &nbr[row], w, degree, pairwise, inv_s2, at)
                    };
                }
                done.add(out.len());
                underflowed
            },
        )
        .sum()
}

/// Rows done of all passes, reported to a [`Progress`] as a share of 0.95.
struct Rows<'a> {
    progress: &'a Progress,
    done: std::sync::atomic::AtomicUsize,
    total: usize,
}

impl<'a> Rows<'a> {
    fn new(progress: &'a Progress, total: usize) -> Self {
        Self {
            progress,
            done: std::sync::atomic::AtomicUsize::new(0),
            total,
        }
    }

    fn add(&self, rows: usize) {
        let done = self.done.fetch_add(rows, std::sync::atomic::Ordering::Relaxed) + rows;
        self.progress.at(done * 19, self.total * 20);
    }
}
