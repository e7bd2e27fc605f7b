//! Single-hop scores on the CPU without a stored graph. The high-pass, the pairwise
//! variation and the covariance each read one row of the kNN graph, so each point's score
//! can be computed straight from its neighbour query: the rows are searched a block at a
//! time in the grid's order, scored and dropped. Memory stays a few bytes a point (the
//! sorted grid and the scores) instead of the graph's 20 bytes an edge. The low-pass
//! denoising step is one row too ([`denoise`]).
//!
//! With `Sigma::Auto` the weights need the mean edge length of the graph first, so the
//! rows sigma is taken over (a sixteenth of them on large clouds, see
//! [`crate::graph::sigma`]) are searched before the scoring pass. Both passes give the
//! bits of [`crate::graph::cpu::build_graph_ordered`] followed by [`super::cpu::scores`]
//! (or [`super::cpu::denoise`]): the same search, sigma summed in the same chunks, the same
//! row arithmetic.

use super::cpu::{covariance_row, variation_row};
use super::{apply_power, Filter};
use crate::error::Result;
use crate::graph::cpu::{check_count, grid_hash::SortedGrid, sorted_grid};
use crate::graph::csr::{chunk_sum, inv_sigma2, mean_of, warn_underflow, SIGMA_CHUNK};
use crate::graph::sigma::SigmaRows;
use crate::graph::{GraphConfig, GraphKind, Sigma};
use crate::io::progress::Progress;
use crate::points::PointCloud;
use rayon::prelude::*;
use std::time::Instant;

/// Rows searched and scored per task.
const ROWS_PER_TASK: usize = 2048;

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
    if !applies(filter, config) {
        config.validate()?;
        return Ok(None);
    }
    let Some(job) = Setup::new(cloud, config, progress)? else {
        return Ok(None);
    };
    let (points, t) = (cloud.positions(), Instant::now());
    let Setup {
        k,
        grid,
        sigma,
        rows,
        graph_seconds,
    } = job;
    let mut sorted = vec![0f32; cloud.len()];
    let (underflowed, _) = score_rows(&grid, points, k, (sigma, filter), (0, &mut sorted, &rows));
    rows.check()?;
    // Only the order is kept; the rest of the grid goes before the input-order copy.
    let order = grid.into_order();
    let mut scores = to_input_order(&order, &sorted);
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

/// The denoised cloud of [`denoise`].
#[derive(Debug, Clone)]
pub struct LocalDenoised {
    /// Every point moved by ½ (I + D⁻¹W) X (input order, relative to the cloud's origin).
    pub positions: Vec<[f32; 3]>,
    /// Sigma of the weights.
    pub sigma: f32,
    /// Seconds of the grid and the sigma pass.
    pub graph_seconds: f64,
    /// Seconds of the filter pass.
    pub filter_seconds: f64,
}

/// The Haar low-pass denoising ½ (I + D⁻¹W) X on the kNN graph of `config`, without
/// building the graph: the bits of [`super::cpu::denoise`] on the stored graph (the same
/// two steps per row: y = −x/2, then x_i + Σ_j W_ij (y_i − y_j) / d_i). `None` for a radius
/// graph or fewer than two points.
pub fn denoise(cloud: &PointCloud, config: &GraphConfig, progress: &Progress) -> Result<Option<LocalDenoised>> {
    let Some(job) = Setup::new(cloud, config, progress)? else {
        return Ok(None);
    };
    let (n, points, t) = (cloud.len(), cloud.positions(), Instant::now());
    let Setup {
        k,
        grid,
        sigma,
        rows,
        graph_seconds,
    } = job;
    let mut moved = vec![[0f32; 3]; n];
    denoise_rows(&grid, points, k, sigma, (0, &mut moved, &rows));
    rows.check()?;
    let order = grid.into_order();
    let positions = to_input_order(&order, &moved);
    Ok(Some(LocalDenoised {
        positions,
        sigma,
        graph_seconds,
        filter_seconds: t.elapsed().as_secs_f64(),
    }))
}

/// Values in grid order (`order`: position -> input index) put in input order.
fn to_input_order<T: Copy + Default>(order: &[u32], sorted: &[T]) -> Vec<T> {
    let mut out = vec![T::default(); sorted.len()];
    for (&o, &v) in order.iter().zip(sorted) {
        out[o as usize] = v;
    }
    out
}

/// What both graph-free jobs share: the sorted grid, sigma and the progress of every row of
/// both passes.
struct Setup<'a> {
    k: usize,
    grid: SortedGrid,
    sigma: f32,
    rows: Rows<'a>,
    graph_seconds: f64,
}

impl<'a> Setup<'a> {
    /// `None` for a radius graph or fewer than two points.
    fn new(cloud: &PointCloud, config: &GraphConfig, progress: &'a Progress) -> Result<Option<Self>> {
        config.validate()?;
        let n = cloud.len();
        let GraphKind::Knn { k } = config.kind else {
            return Ok(None);
        };
        if n < 2 {
            return Ok(None);
        }
        check_count(n)?;
        let k = (k as usize).min(n - 1);
        let t = Instant::now();
        let grid = sorted_grid(cloud.positions());
        let first_pass = match config.sigma {
            Sigma::Fixed(_) => 0,
            Sigma::Auto => SigmaRows::of(n).before(n),
        };
        let rows = Rows::new(progress, first_pass + n);
        let sigma = match config.sigma {
            Sigma::Fixed(v) => v,
            Sigma::Auto => mean_edge_length(&grid, k, &rows),
        };
        rows.check()?;
        Ok(Some(Self {
            k,
            grid,
            sigma,
            rows,
            graph_seconds: t.elapsed().as_secs_f64(),
        }))
    }
}

/// Sigma: the mean length of the sampled rows' edges ([`SigmaRows`]), in chunks of
/// [`SIGMA_CHUNK`] of those edges summed in order, as [`crate::graph::sigma::knn_mean`]
/// gives it on the stored graph (see [`sigma_parts`]).
fn mean_edge_length(grid: &SortedGrid, k: usize, done: &Rows<'_>) -> f32 {
    let n = grid.len();
    let sums: Vec<f64> = sigma_parts(grid, k, (0..n, n), 0, done)
        .0
        .into_iter()
        .map(|p| match p {
            ChunkPart::Whole { sum, .. } => sum,
            ChunkPart::Piece { .. } => unreachable!("every chunk of the whole cloud is whole"),
        })
        .collect();
    mean_of(&sums, SigmaRows::of(n).before(n) * k)
}

/// Sigma's sum over one chunk of the sampled edges ([`SigmaRows`]: sampled edge e is edge
/// e mod k of sampled row e / k, the rows in grid order), or the part of it that a window of
/// rows holds.
#[derive(Debug, Clone, PartialEq)]
pub enum ChunkPart {
    /// Every edge of chunk `chunk`: Σ sqrt(d²) of them, in order.
    Whole {
        /// The chunk.
        chunk: u64,
        /// Σ sqrt(d²) of its edges, in order.
        sum: f64,
    },
    /// Edges `first..first + d2.len()` (global) of chunk `chunk`: the rest lie outside
    /// the window, and the chunk is summed once every piece is in.
    Piece {
        /// The chunk.
        chunk: u64,
        /// Its first edge here (global).
        first: u64,
        /// Their squared lengths, in order.
        d2: Vec<f32>,
    },
}

/// Sigma's chunks over the global rows `window` of a cloud of `n` points, the window's first
/// row being sorted row `local0` of `grid` (the whole cloud: `0..n` at 0; a tile: its core
/// rows). A task takes one chunk and searches the window's sampled rows it touches (a row
/// across a chunk border is searched by both of its tasks). Also returns those rows'
/// largest k-th squared distance (a tile's halo check).
pub(crate) fn sigma_parts(
    grid: &SortedGrid,
    k: usize,
    (window, n): (std::ops::Range<usize>, usize),
    local0: usize,
    done: &Rows<'_>,
) -> (Vec<ChunkPart>, f32) {
    let sampled = SigmaRows::of(n);
    let edges = sampled.before(n) * k;
    let (g0, g1) = (sampled.before(window.start) * k, sampled.before(window.end) * k);
    (g0 / SIGMA_CHUNK..g1.div_ceil(SIGMA_CHUNK))
        .into_par_iter()
        .map_init(
            || (Vec::new(), Vec::new(), Vec::new()),
            |(nbr, d2, mine): &mut (Vec<u32>, Vec<f32>, Vec<f32>), c| {
                let (whole0, whole1) = (c * SIGMA_CHUNK, ((c + 1) * SIGMA_CHUNK).min(edges));
                let (e0, e1) = (whole0.max(g0), whole1.min(g1));
                let (s0, s1) = (e0 / k, e1.div_ceil(k));
                mine.clear();
                for run in sampled.runs(sampled.row(s0)..sampled.row(s1 - 1) + 1) {
                    nbr.resize(run.len() * k, 0);
                    d2.resize(run.len() * k, 0.0);
                    let local = run.start - window.start + local0;
                    if !done.cancelled() {
                        grid.knn_rows_grouped(local..local + run.len(), k, nbr, d2);
                    }
                    mine.extend_from_slice(d2);
                }
                let far = mine.chunks_exact(k).map(|row| row[k - 1]).fold(0f32, f32::max);
                // The rows that start in this chunk.
                done.add(s1 - e0.div_ceil(k));
                let mine = &mine[e0 - s0 * k..e1 - s0 * k];
                let part = if (e0, e1) == (whole0, whole1) {
                    ChunkPart::Whole {
                        chunk: c as u64,
                        sum: chunk_sum(mine.iter().copied()),
                    }
                } else {
                    ChunkPart::Piece {
                        chunk: c as u64,
                        first: e0 as u64,
                        d2: mine.to_vec(),
                    }
                };
                (part, far)
            },
        )
        .collect::<Vec<_>>()
        .into_iter()
        .fold((Vec::new(), 0f32), |(mut parts, f), (p, far)| {
            parts.push(p);
            (parts, f.max(far))
        })
}

/// The scores before the power of sorted rows `first..first + sorted.len()` into `sorted`,
/// the number of rows whose weights all underflowed, and the rows' largest k-th squared
/// distance (a tile's halo check). `points` are the grid's points in input order.
pub(crate) fn score_rows(
    grid: &SortedGrid,
    points: &[[f32; 3]],
    k: usize,
    (sigma, filter): (f32, Filter),
    (first, sorted, done): (usize, &mut [f32], &Rows<'_>),
) -> (usize, f32) {
    let inv_s2 = inv_sigma2(sigma);
    let pairwise = filter == Filter::Pairwise;
    let covariance = matches!(filter, Filter::Covariance { .. });
    sorted
        .par_chunks_mut(ROWS_PER_TASK)
        .enumerate()
        .map_init(Block::default, |block, (task, out)| {
            if done.cancelled() {
                return (0, 0.0);
            }
            let start = first + task * ROWS_PER_TASK;
            let found = block.search(grid, start..start + out.len(), k, inv_s2, |r, q, nbr, w, degree| {
                let at = |j: u32| points[j as usize];
                out[r] = if covariance {
                    covariance_row(q, nbr, w, degree, inv_s2, at)
                } else {
                    variation_row(q, nbr, w, degree, pairwise, inv_s2, at)
                };
            });
            done.add(out.len());
            found
        })
        .reduce(|| (0, 0.0), |a, b| (a.0 + b.0, a.1.max(b.1)))
}

/// The denoised positions ½ (I + D⁻¹W) X of sorted rows `first..first + out.len()` into
/// `out`, and the rows' largest k-th squared distance: the same two steps per row as the
/// stored graph's path, y = −x/2, then x_i + Σ_j W_ij (y_i − y_j) / d_i. `points` are the
/// grid's points in input order.
pub(crate) fn denoise_rows(
    grid: &SortedGrid,
    points: &[[f32; 3]],
    k: usize,
    sigma: f32,
    (first, out, done): (usize, &mut [[f32; 3]], &Rows<'_>),
) -> f32 {
    let inv_s2 = inv_sigma2(sigma);
    // y = W 0 + (−½) x, as the graph path's first mat-vec computes it.
    let half = |p: [f32; 3]| p.map(|v| 0.0 + -0.5 * v);
    out.par_chunks_mut(ROWS_PER_TASK)
        .enumerate()
        .map_init(Block::default, |block, (task, out)| {
            if done.cancelled() {
                return 0.0;
            }
            let start = first + task * ROWS_PER_TASK;
            let (_, far) = block.search(grid, start..start + out.len(), k, inv_s2, |r, q, nbr, w, _| {
                let yi = half(q);
                let (mut acc, mut wsum) = ([0f32; 3], 0f32);
                for (&j, &wj) in nbr.iter().zip(w) {
                    let yj = half(points[j as usize]);
                    for d in 0..3 {
                        acc[d] += wj * (yi[d] - yj[d]);
                    }
                    wsum += wj;
                }
                let step = if wsum > 0.0 { acc.map(|a| a / wsum) } else { [0.0; 3] };
                // x_i + step (the graph path's `r + h x` with h = 1, exact).
                out[r] = [0, 1, 2].map(|d| step[d] + q[d]);
            });
            done.add(out.len());
            far
        })
        .reduce(|| 0.0, f32::max)
}

/// One task's buffers: a block of rows' neighbours and squared distances, one row's
/// weights.
#[derive(Default)]
struct Block {
    nbr: Vec<u32>,
    d2: Vec<f32>,
    w: Vec<f32>,
}

impl Block {
    /// Searches the sorted rows `rows`, weighs each row as the graph does (w = exp(−d² /
    /// σ²), degree summed in row order) and hands `each` its position in the block, point,
    /// neighbours (input indices), weights and degree. Returns the rows whose weights all
    /// underflowed and their largest k-th squared distance.
    fn search(
        &mut self,
        grid: &SortedGrid,
        rows: std::ops::Range<usize>,
        k: usize,
        inv_s2: f32,
        mut each: impl FnMut(usize, [f32; 3], &[u32], &[f32], f32),
    ) -> (usize, f32) {
        let len = rows.len();
        self.nbr.resize(len * k, 0);
        self.d2.resize(len * k, 0.0);
        self.w.resize(k, 0.0);
        grid.knn_rows_grouped(rows.clone(), k, &mut self.nbr, &mut self.d2);
        let (mut underflowed, mut far) = (0, 0f32);
        for r in 0..len {
            let row = r * k..(r + 1) * k;
            let mut degree = 0f32;
            for (wt, &d) in self.w.iter_mut().zip(&self.d2[row.clone()]) {
                *wt = (-d * inv_s2).exp();
                degree += *wt;
            }
            far = far.max(self.d2[row.end - 1]);
            underflowed += usize::from(degree == 0.0);
            each(r, grid.point(rows.start + r), &self.nbr[row], &self.w, degree);
        }
        (underflowed, far)
    }
}

/// Rows done of all passes, reported to a [`Progress`] as a share of 0.95.
pub(crate) struct Rows<'a> {
    progress: &'a Progress,
    done: std::sync::atomic::AtomicUsize,
    total: usize,
}

impl<'a> Rows<'a> {
    pub(crate) fn new(progress: &'a Progress, total: usize) -> Self {
        Self {
            progress,
            done: std::sync::atomic::AtomicUsize::new(0),
            total,
        }
    }

    /// True once the run was cancelled: a task then skips its rows (its caller's next
    /// [`Progress`] check returns the error).
    pub(crate) fn cancelled(&self) -> bool {
        self.progress.cancelled()
    }

    /// [`crate::Error::Cancelled`] once cancelled: after a pass whose tasks may have
    /// skipped rows.
    pub(crate) fn check(&self) -> Result<()> {
        self.progress.check()
    }

    pub(crate) fn add(&self, rows: usize) {
        let done = self.done.fetch_add(rows, std::sync::atomic::Ordering::Relaxed) + rows;
        self.progress.at(done * 19, self.total * 20);
    }
}
