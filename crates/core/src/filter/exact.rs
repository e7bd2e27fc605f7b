//! Exact leverage scores of the ideal low-pass for small clouds: the reference the
//! Chebyshev probe estimate ([`super::probes`]) is tested against.
//!
//! Builds the dense normalised adjacency D^-½ W D^-½ of a symmetric graph, takes its full
//! symmetric eigendecomposition (nalgebra, f64) and sums the squares of each row of the b
//! eigenvectors with the largest eigenvalues (the lowest graph frequencies). O(N³) time
//! and O(N²) memory: limited to [`MAX_EXACT_POINTS`].

use crate::error::{invalid, Result};
use crate::graph::Graph;

/// Most points of the dense reference.
pub const MAX_EXACT_POINTS: usize = 3000;

/// The eigendecomposition of a small graph's normalised adjacency.
#[derive(Debug, Clone)]
pub struct Spectrum {
    /// Eigenvalues, largest first (lowest graph frequency first).
    pub eigenvalues: Vec<f64>,
    /// Eigenvectors, column k for eigenvalue k.
    vectors: nalgebra::DMatrix<f64>,
}

impl Spectrum {
    /// Decomposes D^-½ W D^-½ of a symmetric graph of at most [`MAX_EXACT_POINTS`] points.
    pub fn new(graph: &Graph) -> Result<Self> {
        let n = graph.len();
        if n > MAX_EXACT_POINTS {
            return Err(invalid(
                "points",
                n,
                format!("the dense reference takes at most {MAX_EXACT_POINTS}"),
            ));
        }
        if !graph.is_symmetric() {
            return Err(invalid("graph", "directed", "symmetrise it first (Graph::symmetrised)"));
        }
        let inv_sqrt = |d: f32| if d > 0.0 { 1.0 / f64::from(d).sqrt() } else { 0.0 };
        let mut a = nalgebra::DMatrix::<f64>::zeros(n, n);
        for i in 0..n {
            let row = graph.row(i);
            for (&j, &w) in row.neighbors.iter().zip(row.weights) {
                let j = j as usize;
                a[(i, j)] = f64::from(w) * inv_sqrt(graph.degrees[i]) * inv_sqrt(graph.degrees[j]);
            }
        }
        let eig = nalgebra::SymmetricEigen::new(a);
        let mut order: Vec<usize> = (0..n).collect();
        order.sort_by(|&x, &y| eig.eigenvalues[y].total_cmp(&eig.eigenvalues[x]));
        let mut vectors = nalgebra::DMatrix::<f64>::zeros(n, n);
        for (k, &src) in order.iter().enumerate() {
            vectors.set_column(k, &eig.eigenvectors.column(src));
        }
        Ok(Self {
            eigenvalues: order.iter().map(|&k| eig.eigenvalues[k]).collect(),
            vectors,
        })
    }

    /// The exact leverage scores ‖V_b row i‖² of the b lowest frequencies and the b-th
    /// largest eigenvalue (the cutoff).
    pub fn leverage_scores(&self, band: usize) -> (Vec<f64>, f64) {
        let n = self.eigenvalues.len();
        let band = band.min(n);
        let mut scores = vec![0f64; n];
        for k in 0..band {
            for (s, x) in scores.iter_mut().zip(self.vectors.column(k).iter()) {
                *s += x * x;
            }
        }
        let cutoff = if band > 0 { self.eigenvalues[band - 1] } else { 1.0 };
        (scores, cutoff)
    }
}
