//! Design weights: what a chosen point's `weight` means, per sampler, so that Σ weight · x
//! over the sample estimates Σ x over the cloud (Horvitz–Thompson) and Σ weight estimates N.
//!
//! * `iid`, `systematic` (with replacement): 1 / (M π_i) per draw, counted `multiplicity`
//!   times — the Hansen–Hurwitz estimator Σ m_i x_i / (M π_i), unbiased for both (a point's
//!   expected number of draws is M π_i). The paper's reweighting.
//! * `uniform` (without replacement, equal probabilities): 1 / (M / N), exact.
//! * `distinct` (Efraimidis–Spirakis keys -ln(u)/w: successive sampling, i.e. Rosén's order
//!   sampling with exponential keys): 1 / π_i with Rosén's approximation of the inclusion
//!   probability, π_i ≈ 1 - exp(-p_i τ), τ solving Σ_j (1 - exp(-p_j τ)) = M (B. Rosén,
//!   "On sampling with probability proportional to size", J. Statist. Plann. Inference 62,
//!   1997; the conditional-Poisson / Poisson-approximation view of successive sampling, see
//!   also Rosén, "Asymptotic theory for order sampling", same journal, 1997). Each prefix of
//!   the progressive order (size m) is itself such a sample and gets its own τ_m
//!   ([`super::Sample::prefix`]).
//! * `stratified` (systematic πps along a spatial order, [`super::stratified`]): 1 / p_i,
//!   p_i = min(1, g Σv π_i) its exact inclusion probability (Madow's design).
//! * `top` and a scoring of every point: no design weight (the points are not drawn at
//!   random); `weight` is empty and no weight column is written.
//!
//! τ is solved in f64 on the host from the weights the sampler used (after the uniform
//! floor), the same function of the same f32 values on the GPU and CPU paths, so both give
//! the same weights. The N weights are first binned by their f32 bits (64 classes per octave,
//! each with its count and exact mean; within a class 1 - exp(-p τ) is replaced by its value
//! at the mean, an error of second order: below 1e-5 relative), one O(N) pass shared by
//! every prefix; Newton's method then runs over the classes only.

use rayon::prelude::*;
use std::sync::Arc;

/// How a sample's `weight` column reads.
#[derive(Debug, Clone, PartialEq, Default)]
#[non_exhaustive]
pub enum Design {
    /// No design weight (`top`, or every point scored): `weight` is empty.
    #[default]
    None,
    /// With replacement (`iid`, `systematic`): 1 / (M π_i) per draw, to be multiplied by
    /// the multiplicity.
    WithReplacement,
    /// Without replacement with equal probabilities of N points (`uniform`): N / M.
    Uniform {
        /// N.
        points: usize,
    },
    /// Successive sampling (`distinct`): 1 / π_i with Rosén's π_i ≈ 1 - exp(-p_i τ).
    Successive(Arc<Classes>),
    /// Systematic πps (`stratified`): 1 / min(1, `scale` π_i), the exact inclusion
    /// probability.
    Capped {
        /// g Σ v: the factor from π to the inclusion probability before the cap.
        scale: f64,
    },
}

/// The sampler's probabilities binned for the τ solve: (mean probability, count) per
/// occupied class, ascending.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Classes {
    classes: Vec<(f64, f64)>,
    positive: usize,
}

/// Classes per octave: 2^(23 - CLASS_SHIFT) (f32 bits >> CLASS_SHIFT).
const CLASS_SHIFT: u32 = 17;
/// Newton iterations at most (monotone from below; a handful suffice in practice).
const MAX_ITERATIONS: usize = 60;

impl Classes {
    /// Bins `weights` (finite, non-negative; normalised by `total`, their f64 sum).
    /// Deterministic: chunks depend only on N and merge in order.
    pub fn new(weights: &[f32], total: f64) -> Self {
        const BINS: usize = (0x7f80_0000u32 >> CLASS_SHIFT) as usize;
        let chunk = (weights.len().div_ceil(8)).max(1 << 16);
        let partial: Vec<(Vec<u32>, Vec<f64>)> = weights
            .par_chunks(chunk)
            .map(|c| {
                let mut count = vec![0u32; BINS];
                let mut sum = vec![0f64; BINS];
                for &w in c {
                    if w > 0.0 {
                        let b = (w.to_bits() >> CLASS_SHIFT) as usize;
                        count[b] += 1;
                        sum[b] += f64::from(w);
                    }
                }
                (count, sum)
            })
            .collect();
        let mut classes = Vec::new();
        let mut positive = 0usize;
        if total > 0.0 {
            for b in 0..BINS {
                let n: u64 = partial.iter().map(|(c, _)| u64::from(c[b])).sum();
                if n > 0 {
                    let s: f64 = partial.iter().map(|(_, s)| s[b]).sum();
                    #[allow(clippy::cast_precision_loss, reason = "counts below 2^32")]
                    let nf = n as f64;
                    classes.push((s / nf / total, nf));
                    positive += usize::try_from(n).expect("below 2^32 points");
                }
            }
        }
        Self { classes, positive }
    }

    /// Points with a positive probability.
    pub fn positive(&self) -> usize {
        self.positive
    }

    /// τ of a sample of size m: Σ_j (1 - exp(-p_j τ)) = m; infinite when m ≥ the positive
    /// points (each is then taken with certainty).
    pub fn tau(&self, m: usize) -> f64 {
        if m == 0 {
            return 0.0;
        }
        if m >= self.positive {
            return f64::INFINITY;
        }
        #[allow(clippy::cast_precision_loss, reason = "sample sizes below 2^30")]
        let target = m as f64;
        // f is concave and increasing and f(m) ≤ m (1 - e^-x ≤ x), so Newton's method from
        // τ = m rises monotonically to the root.
        let mut tau = target;
        for _ in 0..MAX_ITERATIONS {
            let (mut f, mut df) = (0.0, 0.0);
            for &(p, n) in &self.classes {
                let e = (-p * tau).exp();
                f += n * -(-p * tau).exp_m1();
                df += n * p * e;
            }
            let gap = target - f;
            if gap <= target * 1e-12 || df <= 0.0 {
                break;
            }
            tau += gap / df;
        }
        tau
    }
}

/// Rosén's inclusion probability 1 - exp(-p τ) (1 for τ infinite and p > 0).
pub fn inclusion(p: f64, tau: f64) -> f64 {
    if p <= 0.0 {
        0.0
    } else if tau.is_infinite() {
        1.0
    } else {
        -(-p * tau).exp_m1()
    }
}

impl Design {
    /// The design weights of the first `m` points of a sample of this design with
    /// probabilities `probability` (π_i after the floor). Empty for [`Design::None`].
    pub fn weights(&self, probability: &[f32], m: usize) -> Vec<f32> {
        let p = &probability[..m.min(probability.len())];
        #[allow(clippy::cast_possible_truncation, reason = "weights are reported in f32")]
        #[allow(clippy::cast_precision_loss, reason = "sizes below 2^32")]
        match self {
            Self::None => Vec::new(),
            Self::WithReplacement => p
                .iter()
                .map(|&q| {
                    if q > 0.0 {
                        (1.0 / (m as f64 * f64::from(q))) as f32
                    } else {
                        0.0
                    }
                })
                .collect(),
            Self::Uniform { points } => vec![(*points as f64 / m as f64) as f32; p.len()],
            Self::Capped { scale } => p
                .iter()
                .map(|&q| {
                    let pi = (scale * f64::from(q)).min(1.0);
                    if pi > 0.0 {
                        (1.0 / pi) as f32
                    } else {
                        0.0
                    }
                })
                .collect(),
            Self::Successive(classes) => {
                let tau = classes.tau(m);
                p.iter()
                    .map(|&q| {
                        let pi = inclusion(f64::from(q), tau);
                        if pi > 0.0 {
                            (1.0 / pi) as f32
                        } else {
                            0.0
                        }
                    })
                    .collect()
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tau_makes_the_inclusion_probabilities_sum_to_m() {
        let w: Vec<f32> = (0..10_000).map(|i| 1.0 + (i % 97) as f32 * (i % 13) as f32).collect();
        let total: f64 = w.iter().map(|&v| f64::from(v)).sum();
        let c = Classes::new(&w, total);
        for m in [1, 10, 1_000, 5_000, 9_000, 9_999] {
            let tau = c.tau(m);
            let s: f64 = w.iter().map(|&v| inclusion(f64::from(v) / total, tau)).sum();
            assert!((s - m as f64).abs() < 1e-4 * m as f64, "m {m}: Σ π = {s}");
        }
        assert!(c.tau(10_000).is_infinite());
    }
}
