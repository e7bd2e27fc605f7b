//! [`Graph`]: the weighted neighbour graph in CSR form, rows in input order.

use super::Sigma;
use rayon::prelude::*;

/// A weighted graph in compressed sparse rows. Row i lists the neighbours of input point i
/// ordered by (squared distance, index); all arrays are in input order.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Graph {
    /// Row i is `offsets[i]..offsets[i + 1]`; N + 1 entries.
    pub offsets: Vec<u64>,
    /// Neighbour indices (input order).
    pub neighbors: Vec<u32>,
    /// Squared distances of the edges.
    pub dist2: Vec<f32>,
    /// Edge weights W_ij = exp(-dist2 / sigma^2).
    pub weights: Vec<f32>,
    /// Degrees d_i = sum_j W_ij.
    pub degrees: Vec<f32>,
    /// The sigma used (the mean edge length for `Sigma::Auto`, see [`super::sigma`]; 0 when
    /// all edges have length zero, in which case every weight is 1).
    pub sigma: f32,
}

/// One row of a [`Graph`].
#[derive(Debug, Clone, Copy)]
pub struct Row<'a> {
    /// Neighbour indices.
    pub neighbors: &'a [u32],
    /// Squared distances.
    pub dist2: &'a [f32],
    /// Weights.
    pub weights: &'a [f32],
}

impl Graph {
    /// Number of points (rows).
    pub fn len(&self) -> usize {
        self.offsets.len().saturating_sub(1)
    }

    /// True when the graph has no row.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Number of (directed) edges.
    pub fn edge_count(&self) -> usize {
        self.neighbors.len()
    }

    /// Row `i`.
    pub fn row(&self, i: usize) -> Row<'_> {
        let r = to_usize(self.offsets[i])..to_usize(self.offsets[i + 1]);
        Row {
            neighbors: &self.neighbors[r.clone()],
            dist2: &self.dist2[r.clone()],
            weights: &self.weights[r],
        }
    }

    /// Builds a graph from rows of (neighbour, squared distance), sorting each row by
    /// (distance, index) and computing sigma, weights and degrees.
    pub fn from_rows(rows: Vec<Vec<(u32, f32)>>, sigma: Sigma) -> Self {
        let mut offsets = Vec::with_capacity(rows.len() + 1);
        offsets.push(0u64);
        let mut neighbors = Vec::new();
        let mut dist2 = Vec::new();
        for mut row in rows {
            sort_row(&mut row);
            for (j, d) in row {
                neighbors.push(j);
                dist2.push(d);
            }
            offsets.push(neighbors.len() as u64);
        }
        let mut g = Self {
            offsets,
            neighbors,
            dist2,
            ..Self::default()
        };
        g.weigh(sigma);
        g
    }

    /// Computes sigma (for `Sigma::Auto`: the mean length of every edge, summed in f64; a
    /// kNN graph's builders pass [`super::sigma::knn_mean`] as a fixed sigma instead), the
    /// weights and the degrees from `dist2`.
    pub fn weigh(&mut self, sigma: Sigma) {
        let sigma = match sigma {
            Sigma::Fixed(v) => v,
            Sigma::Auto => mean_edge_length(&self.dist2),
        };
        let inv_s2 = inv_sigma2(sigma);
        self.weights = self.dist2.par_iter().map(|&d| (-d * inv_s2).exp()).collect();
        self.degrees = (0..self.len())
            .into_par_iter()
            .map(|i| {
                let r = to_usize(self.offsets[i])..to_usize(self.offsets[i + 1]);
                self.weights[r].iter().sum()
            })
            .collect();
        self.sigma = sigma;
    }
}

impl Graph {
    /// Rows that have neighbours but degree 0: every weight underflowed (a fixed sigma far
    /// below the spacing, or a far outlier).
    pub fn underflowed_rows(&self) -> usize {
        underflowed(&self.offsets, &self.degrees)
    }
}

/// Rows i with offsets[i] < offsets[i + 1] and degrees[i] == 0.
pub(crate) fn underflowed<O: Copy + PartialOrd>(offsets: &[O], degrees: &[f32]) -> usize {
    degrees
        .iter()
        .enumerate()
        .filter(|&(i, &d)| d <= 0.0 && offsets[i] < offsets[i + 1])
        .count()
}

/// Logs what a fixed sigma that underflows every weight of some rows does to the filters.
pub fn warn_underflow(rows: usize, sigma: f32) {
    if rows > 0 {
        log::warn!(
            "{rows} point(s) have neighbours but every weight exp(-d^2/sigma^2) underflowed to 0 \
             (sigma {sigma:e} is far below their spacing): the high-pass rescales such rows, the \
             other filters treat them as isolated points; `--sigma auto` avoids it"
        );
    }
}

/// Edges per partial sum of [`mean_edge_length`] (the graph-free path sums in the same
/// chunks, so both give the same sigma).
pub const SIGMA_CHUNK: usize = 1 << 16;

/// Mean of sqrt(d2), summed in f64; 0 for no edges.
pub fn mean_edge_length(dist2: &[f32]) -> f32 {
    if dist2.is_empty() {
        return 0.0;
    }
    // Fixed chunks summed in order: the same input always gives the same sigma.
    let partial: Vec<f64> = dist2
        .par_chunks(SIGMA_CHUNK)
        .map(|c| chunk_sum(c.iter().copied()))
        .collect();
    mean_of(&partial, dist2.len())
}

/// One chunk's Σ sqrt(d²) in f64, in edge order (every path that sums sigma sums a chunk
/// this way).
pub(crate) fn chunk_sum(d2: impl IntoIterator<Item = f32>) -> f64 {
    d2.into_iter().map(|d| f64::from(d.sqrt())).sum()
}

/// The mean edge length from the chunks' sums (in chunk order) over `edges` edges.
pub(crate) fn mean_of(partial: &[f64], edges: usize) -> f32 {
    let sum: f64 = partial.iter().sum();
    #[allow(
        clippy::cast_possible_truncation,
        reason = "a mean length in f32 is what the GPU uses"
    )]
    let mean = (sum / edges as f64) as f32;
    mean
}

/// 1 / sigma^2, or 1 when sigma is 0 or not finite (the GPU's rule too).
pub fn inv_sigma2(sigma: f32) -> f32 {
    let s2 = sigma * sigma;
    if sigma > 0.0 && sigma.is_finite() && s2 > 0.0 && s2.is_finite() {
        1.0 / s2
    } else {
        1.0
    }
}

/// Orders a row by (squared distance, index).
pub fn sort_row(row: &mut [(u32, f32)]) {
    row.sort_unstable_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)));
}

pub(crate) fn to_usize(v: u64) -> usize {
    usize::try_from(v).expect("offsets fit in memory")
}
