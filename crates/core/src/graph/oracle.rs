//! The reference graph: exact neighbours from a kiddo k-d tree, with the project's tie rule
//! (equal distances go to the smaller index) and sigma rule. Slow and simple on purpose: it
//! is the oracle the GPU and CPU paths are tested against.

#![allow(clippy::cast_possible_truncation, reason = "kiddo items are indices below 2^32")]

use super::{Graph, GraphConfig, GraphKind, Sigma};
use crate::error::Result;
use crate::points::PointCloud;
use kiddo::{ImmutableKdTree, SquaredEuclidean};
use std::num::NonZero;

fn dist2(a: [f32; 3], b: [f32; 3]) -> f32 {
    let d = [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
    d[0] * d[0] + d[1] * d[1] + d[2] * d[2]
}

/// Builds the graph of `cloud` with kiddo.
pub fn reference_graph(cloud: &PointCloud, config: &GraphConfig) -> Result<Graph> {
    config.validate()?;
    let pts = cloud.positions();
    let config = &config.resolve(pts);
    let n = pts.len();
    let tree: ImmutableKdTree<f32, 3> = ImmutableKdTree::new_from_slice(pts);
    let rows: Vec<Vec<(u32, f32)>> = (0..n)
        .map(|i| {
            let q = pts[i];
            let mut row: Vec<(u32, f32)> = match config.kind {
                GraphKind::Knn { k } => nearest(&tree, pts, i, (k as usize).min(n - 1), f32::MAX),
                GraphKind::Auto => unreachable!("resolved above"),
                GraphKind::Radius { radius, max } => {
                    let r2 = radius * radius;
                    match max {
                        Some(m) => nearest(&tree, pts, i, (m as usize).min(n - 1), r2),
                        None => tree
                            .within_unsorted::<SquaredEuclidean>(&q, r2 * 1.0001 + f32::MIN_POSITIVE)
                            .into_iter()
                            .map(|nb| (nb.item as u32, dist2(q, pts[nb.item as usize])))
                            .filter(|&(j, d)| j as usize != i && d <= r2)
                            .collect(),
                    }
                }
            };
            super::csr::sort_row(&mut row);
            row
        })
        .collect();
    let sigma = match (config.kind, config.sigma) {
        (GraphKind::Knn { .. }, Sigma::Auto) => Sigma::Fixed(knn_sigma(pts, &rows)),
        (_, s) => s,
    };
    Ok(Graph::from_rows(rows, sigma))
}

/// Sigma of a kNN graph's rows (input order, each sorted): the rows in the grid's order,
/// sampled by [`super::sigma::knn_mean`].
fn knn_sigma(pts: &[[f32; 3]], rows: &[Vec<(u32, f32)>]) -> f32 {
    let k = rows.first().map_or(0, Vec::len);
    let order = super::cpu::sorted_grid(pts).perm;
    let d2: Vec<f32> = order
        .iter()
        .flat_map(|&i| rows[i as usize].iter().map(|e| e.1))
        .collect();
    super::sigma::knn_mean(&d2, k)
}

/// The k nearest other points within r2, ordered by (d2, index): asks kiddo for more until
/// the answer cannot hide a tie at the k-th distance.
fn nearest(tree: &ImmutableKdTree<f32, 3>, pts: &[[f32; 3]], i: usize, k: usize, r2: f32) -> Vec<(u32, f32)> {
    if k == 0 {
        return Vec::new();
    }
    let q = pts[i];
    let mut want = k + 2;
    loop {
        let got = tree.nearest_n::<SquaredEuclidean>(&q, NonZero::new(want.min(pts.len())).expect("non-zero"));
        let mut row: Vec<(u32, f32)> = got
            .iter()
            .map(|nb| (nb.item as u32, dist2(q, pts[nb.item as usize])))
            .filter(|&(j, d)| j as usize != i && d <= r2)
            .collect();
        super::csr::sort_row(&mut row);
        let exhausted = got.len() < want || got.iter().any(|nb| nb.distance > r2 * 1.0001);
        let kth = row.get(k.saturating_sub(1)).map(|e| e.1);
        let farthest = got.iter().map(|nb| nb.distance).fold(0.0f32, f32::max);
        // Enough when the farthest returned is clearly beyond the k-th (no tie hidden).
        let settled = match kth {
            Some(d) => farthest > d * 1.0001 + f32::MIN_POSITIVE,
            None => false,
        };
        if exhausted || settled {
            row.truncate(k);
            return row;
        }
        want *= 2;
    }
}
