//! The symmetrised graph: the union of a graph's edges in both directions.
//!
//! A kNN graph is directed (j among i's nearest does not make i among j's). Spectral
//! filters such as the ideal low-pass need a symmetric W, so an edge kept in either
//! direction is kept in both, with the same weight (W_ij = W_ji: the Gaussian of the same
//! distance). Rows stay ordered by (squared distance, index); degrees are recomputed.
//! A radius graph without a cap is already symmetric and comes back unchanged.

use super::csr::{to_usize, Graph};
use rayon::prelude::*;

impl Graph {
    /// The union of the edges in both directions (see the module note).
    pub fn symmetrised(&self) -> Graph {
        let n = self.len();
        // Reverse edges, grouped by their new row (counting sort, input order kept).
        let mut count = vec![0u64; n + 1];
        for &j in &self.neighbors {
            count[j as usize + 1] += 1;
        }
        for i in 0..n {
            count[i + 1] += count[i];
        }
        let mut cursor = count.clone();
        let mut rev = vec![(0u32, 0f32, 0f32); self.neighbors.len()];
        for i in 0..n {
            let row = self.row(i);
            for ((&j, &d), &w) in row.neighbors.iter().zip(row.dist2).zip(row.weights) {
                let slot = &mut cursor[j as usize];
                #[allow(clippy::cast_possible_truncation, reason = "point indices are u32")]
                let src = i as u32;
                rev[to_usize(*slot)] = (src, d, w);
                *slot += 1;
            }
        }
        let rows: Vec<Vec<(u32, f32, f32)>> = (0..n)
            .into_par_iter()
            .map(|i| {
                let row = self.row(i);
                let mut out: Vec<(u32, f32, f32)> = row
                    .neighbors
                    .iter()
                    .zip(row.dist2)
                    .zip(row.weights)
                    .map(|((&j, &d), &w)| (j, d, w))
                    .collect();
                let extra = &rev[to_usize(count[i])..to_usize(count[i + 1])];
                out.extend(extra.iter().filter(|e| !row.neighbors.contains(&e.0)));
                out.sort_unstable_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)));
                out
            })
            .collect();
        let mut g = Graph {
            offsets: Vec::with_capacity(n + 1),
            sigma: self.sigma,
            ..Graph::default()
        };
        g.offsets.push(0);
        for row in &rows {
            for &(j, d, w) in row {
                g.neighbors.push(j);
                g.dist2.push(d);
                g.weights.push(w);
            }
            g.offsets.push(g.neighbors.len() as u64);
        }
        g.degrees = rows.iter().map(|r| r.iter().map(|e| e.2).sum()).collect();
        g
    }

    /// True when every edge (i, j) has its twin (j, i) with the same weight.
    pub fn is_symmetric(&self) -> bool {
        (0..self.len()).into_par_iter().all(|i| {
            let row = self.row(i);
            row.neighbors.iter().zip(row.weights).all(|(&j, &w)| {
                let back = self.row(j as usize);
                back.neighbors
                    .iter()
                    .position(|&k| k as usize == i)
                    .is_some_and(|p| back.weights[p] == w)
            })
        })
    }
}
