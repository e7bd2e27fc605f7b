//! CPU mirrors of the WGSL kernels, written in the kernels' shape, and the multithreaded
//! CPU path (`--device cpu`) built from them with rayon.
//!
//! | kernel file | mirror |
//! |---|---|
//! | bbox.wgsl | [`bbox`] |
//! | scan.wgsl, scan_subgroup.wgsl (u32, exclusive) | [`exclusive_scan`] |
//! | radix_sort.wgsl, grid_hash.wgsl | [`grid_hash`] |
//! | search_common.wgsl, knn_search.wgsl, radius_search.wgsl | [`search`] |
//! | graph_weights.wgsl | [`crate::graph::Graph::weigh`] |

#![allow(
    clippy::cast_possible_truncation,
    reason = "point and edge indices are below 2^32: build_graph checks n first"
)]

pub mod grid_hash;
pub mod knn_groups;
pub mod memory;
pub mod radix;
pub mod search;
mod smallest;

/// Each kNN row's last step, the k smallest keys kept sorted, for the criterion benchmark
/// (`benches/keys.rs`): as the search runs it, and by selection and sort alone.
#[cfg(feature = "bench")]
pub mod keys {
    /// Sorts `keys` ascending and keeps the `k` smallest, as each row's search does
    /// (sorting networks where they apply).
    pub fn keep_smallest_sorted(keys: &mut Vec<u64>, k: usize) {
        super::smallest::keep_smallest_sorted(keys, k);
    }

    /// The same by linear-time selection and `sort_unstable` only.
    pub fn select_and_sort(keys: &mut Vec<u64>, k: usize) {
        super::smallest::plain(keys, k);
    }
}

use crate::error::{Error, Result};
use crate::graph::{csr::to_usize, Graph, GraphConfig, GraphKind, GridLayout};
use crate::points::PointCloud;
use grid_hash::SortedGrid;
use rayon::prelude::*;
use search::Neighbor;

/// Bounding box (min, max). Mirror of `bbox_points` / `bbox_partials`.
pub fn bbox(points: &[[f32; 3]]) -> ([f32; 3], [f32; 3]) {
    points
        .par_iter()
        .fold(
            || ([f32::MAX; 3], [f32::MIN; 3]),
            |(lo, hi), p| ([0, 1, 2].map(|a| lo[a].min(p[a])), [0, 1, 2].map(|a| hi[a].max(p[a]))),
        )
        .reduce(
            || ([f32::MAX; 3], [f32::MIN; 3]),
            |a, b| {
                (
                    [0, 1, 2].map(|i| a.0[i].min(b.0[i])),
                    [0, 1, 2].map(|i| a.1[i].max(b.1[i])),
                )
            },
        )
}

/// Exclusive prefix sum. Mirror of the general scan's u32 exclusive mode (`gscan_totals` +
/// `gscan_apply`; `gpu::scan::cpu` mirrors it in kernel shape).
pub fn exclusive_scan(data: &[u32]) -> Vec<u32> {
    let mut sum = 0u32;
    data.iter()
        .map(|&v| {
            let out = sum;
            sum = sum.wrapping_add(v);
            out
        })
        .collect()
}

/// Builds the graph on the CPU with all cores: the same grid and search as the GPU.
pub fn build_graph(cloud: &PointCloud, config: &GraphConfig) -> Result<Graph> {
    Ok(build_graph_ordered(cloud, config)?.0)
}

/// [`build_graph`] and the grid's order (position -> input index: the points sorted by
/// Morton code of their fine cell, ties by index), the same as the GPU graph's `perm`: the
/// spatial order of the stratified sampler.
pub fn build_graph_ordered(cloud: &PointCloud, config: &GraphConfig) -> Result<(Graph, Vec<u32>)> {
    config.validate()?;
    let n = cloud.len();
    check_count(n)?;
    if n == 0 {
        let empty = Graph {
            offsets: vec![0],
            ..Graph::default()
        };
        return Ok((empty, Vec::new()));
    }
    let t = std::time::Instant::now();
    let grid = sorted_grid(cloud.positions());
    let t_grid = t.elapsed();
    let rows = sorted_rows(&grid, config.kind);
    let t_search = t.elapsed();
    let g = to_input_order(&grid, rows, config);
    let order = grid.perm;
    log::debug!(
        "cpu graph: grid {:.3} s, search {:.3} s, reorder + weights {:.3} s",
        t_grid.as_secs_f64(),
        (t_search - t_grid).as_secs_f64(),
        (t.elapsed() - t_search).as_secs_f64()
    );
    Ok((g, order))
}

/// A graph's indices are u32: refuses clouds of 2^32 points or more.
pub fn check_count(n: usize) -> Result<()> {
    if u32::try_from(n).is_err() {
        return Err(Error::TooLarge(format!("{n} points: at most 2^32 - 1 per graph")));
    }
    Ok(())
}

/// The points sorted into the grid of their bounding box, the grid every search uses.
pub fn sorted_grid(points: &[[f32; 3]]) -> SortedGrid {
    let (lo, hi) = bbox(points);
    SortedGrid::build(points, GridLayout::new(lo, hi, points.len()))
}

/// Neighbour rows in sorted order: (offsets, neighbours, d2). Neighbours are input indices
/// when `stride` is set (kNN), sorted indices otherwise.
struct SortedRows {
    /// Every row has this many entries (kNN).
    stride: Option<usize>,
    /// Rows already ordered by (distance, input index) (kNN and capped radius).
    ordered: bool,
    offsets: Vec<u64>,
    nbr: Vec<u32>,
    d2: Vec<f32>,
}

const ROWS_PER_TASK: usize = 2048;

fn sorted_rows(grid: &SortedGrid, kind: GraphKind) -> SortedRows {
    let n = grid.len();
    match kind {
        GraphKind::Auto => sorted_rows(grid, super::auto::choose_on(grid).kind),
        GraphKind::Knn { k } => {
            let k = (k as usize).min(n - 1);
            let mut nbr = memory::filled(n * k, 0u32);
            let mut d2 = memory::filled(n * k, 0f32);
            if k > 0 {
                nbr.par_chunks_mut(ROWS_PER_TASK * k)
                    .zip(d2.par_chunks_mut(ROWS_PER_TASK * k))
                    .enumerate()
                    .for_each(|(t, (nb, dd))| {
                        let start = t * ROWS_PER_TASK;
                        grid.knn_rows_grouped(start..start + nb.len() / k, k, nb, dd);
                    });
            }
            let offsets = (0..=n as u64).map(|i| i * k as u64).collect();
            SortedRows {
                stride: Some(k),
                ordered: true,
                offsets,
                nbr,
                d2,
            }
        }
        GraphKind::Radius { radius, max } => {
            let r2 = radius * radius;
            let level = grid.layout.level_at_least(2.0 * radius);
            let m = max.map(|m| (m as usize).min(n - 1));
            let rows: Vec<Vec<Neighbor>> = (0..n)
                .into_par_iter()
                .map_init(
                    || (Vec::new(), None),
                    |(out, hint), i| {
                        match m {
                            Some(m) => grid.knn_row(i, m, r2, level, hint, out),
                            None => grid.radius_row(i, r2, level, out),
                        }
                        out.clone()
                    },
                )
                .collect();
            let mut offsets = Vec::with_capacity(n + 1);
            offsets.push(0u64);
            for r in &rows {
                offsets.push(offsets.last().copied().unwrap_or(0) + r.len() as u64);
            }
            let nbr = rows.iter().flatten().map(|e| e.sorted).collect();
            let d2 = rows.iter().flatten().map(|e| e.dist2).collect();
            SortedRows {
                stride: None,
                ordered: max.is_some(),
                offsets,
                nbr,
                d2,
            }
        }
    }
}

/// Maps sorted rows back to input order, orders each row by (distance, index) and weighs.
fn to_input_order(grid: &SortedGrid, rows: SortedRows, config: &GraphConfig) -> Graph {
    let n = grid.len();
    let mut inv = vec![0u32; n];
    for (s, &o) in grid.perm.iter().enumerate() {
        inv[o as usize] = s as u32;
    }
    if let Some(k) = rows.stride {
        return to_input_order_fixed(grid, &rows, k, config);
    }
    let len = |o: usize| {
        let s = inv[o] as usize;
        rows.offsets[s + 1] - rows.offsets[s]
    };
    let mut offsets = Vec::with_capacity(n + 1);
    offsets.push(0u64);
    for o in 0..n {
        offsets.push(offsets[o] + len(o));
    }
    let edges = to_usize(offsets[n]);
    let mut neighbors = vec![0u32; edges];
    let mut dist2 = vec![0f32; edges];
    let mut slices_n = split_rows(&mut neighbors, &offsets);
    let mut slices_d = split_rows(&mut dist2, &offsets);
    slices_n
        .par_iter_mut()
        .zip(slices_d.par_iter_mut())
        .enumerate()
        .for_each(|(o, (nb, dd))| {
            let s = inv[o] as usize;
            let r = to_usize(rows.offsets[s])..to_usize(rows.offsets[s + 1]);
            for (t, (&j, &d)) in rows.nbr[r.clone()].iter().zip(&rows.d2[r]).enumerate() {
                nb[t] = grid.perm[j as usize];
                dd[t] = d;
            }
            if !rows.ordered {
                let mut row: Vec<(u32, f32)> = nb.iter().copied().zip(dd.iter().copied()).collect();
                crate::graph::csr::sort_row(&mut row);
                for (t, (j, d)) in row.into_iter().enumerate() {
                    nb[t] = j;
                    dd[t] = d;
                }
            }
        });
    drop(slices_n);
    drop(slices_d);
    let mut g = Graph {
        offsets,
        neighbors,
        dist2,
        ..Graph::default()
    };
    g.weigh(config.sigma);
    g
}

fn split_rows<'a, T>(mut data: &'a mut [T], offsets: &[u64]) -> Vec<&'a mut [T]> {
    let mut out = Vec::with_capacity(offsets.len().saturating_sub(1));
    for w in offsets.windows(2) {
        let (row, rest) = data.split_at_mut(to_usize(w[1] - w[0]));
        out.push(row);
        data = rest;
    }
    out
}

/// The kNN case of [`to_input_order`]: every row has k entries, already ordered; one
/// parallel pass writes neighbours, distances, weights and degrees.
fn to_input_order_fixed(grid: &SortedGrid, rows: &SortedRows, k: usize, config: &GraphConfig) -> Graph {
    let n = grid.len();
    let sigma = match config.sigma {
        crate::graph::Sigma::Fixed(v) => v,
        crate::graph::Sigma::Auto => crate::graph::sigma::knn_mean(&rows.d2, k),
    };
    let inv_s2 = crate::graph::csr::inv_sigma2(sigma);
    let mut inv = vec![0u32; n];
    for (s, &o) in grid.perm.iter().enumerate() {
        inv[o as usize] = s as u32;
    }
    let mut neighbors = memory::filled(n * k, 0u32);
    let mut dist2 = memory::filled(n * k, 0f32);
    let mut weights = memory::filled(n * k, 0f32);
    let mut degrees = memory::filled(n, 0f32);
    if k > 0 {
        neighbors
            .par_chunks_mut(k)
            .zip(dist2.par_chunks_mut(k))
            .zip(weights.par_chunks_mut(k))
            .zip(degrees.par_iter_mut())
            .enumerate()
            .for_each(|(o, (((nb, dd), ww), deg))| {
                let s = inv[o] as usize * k;
                let mut sum = 0.0;
                for t in 0..k {
                    nb[t] = rows.nbr[s + t];
                    let d = rows.d2[s + t];
                    dd[t] = d;
                    let w = (-d * inv_s2).exp();
                    ww[t] = w;
                    sum += w;
                }
                *deg = sum;
            });
    }
    Graph {
        offsets: (0..=n as u64).map(|i| i * k as u64).collect(),
        neighbors,
        dist2,
        weights,
        degrees,
        sigma,
    }
}
