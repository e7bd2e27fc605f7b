//! Sampling: turn a distribution π (non-negative weights, normalised here) into a resampled
//! set of M points, on the GPU ([`sample_gpu`]) or the CPU ([`sample_cpu`]), with identical
//! randoms on both from one `seed`: for the same f32 weights both paths return the same
//! points in the same order (the keys are integer arithmetic, see [`random::es_key`]). Each
//! chosen point carries a design weight ([`design`]).
//!
//! * `iid` — the paper's scheme: M independent draws with replacement; output the distinct
//!   points with their multiplicity and the reweighting 1 / (M π_i) per draw.
//! * `systematic` — one uniform offset, M evenly spaced positions in the CDF: every point is
//!   taken ⌊Mπ_i⌋ or ⌈Mπ_i⌉ times.
//! * `distinct` — M distinct points without replacement (Efraimidis–Spirakis keys
//!   -ln(u)/w, smallest first); the order is progressive: every prefix is itself a valid
//!   distinct sample of that size.
//! * `top` — the M highest weights (ties by index): a score rank, with no design weight.
//! * `uniform` — distinct sampling with equal weights, through the same machinery.
//! * `blue-noise` (the default) — M distinct points: a stratified pool of about 6 M, thinned
//!   by score-weighted sample elimination so that the kept points spread like a Poisson-disk
//!   set whose spacing follows the scores ([`blue_noise`]; the pipeline draws the pool on
//!   either device and thins it on the host, which needs the points' positions).
//! * `stratified` — M distinct points, point i kept with probability
//!   p_i = min(1, g v_i) (v the weights after the uniform floor, 0.6 by default), drawn
//!   systematically along the grid's Morton order so that the sample spreads over the
//!   surface ([`stratified`]; [`cpu::sample_cpu`] and [`sample_gpu`] use the input order,
//!   the pipeline passes the graph's).
//!
//! A uniform floor f mixes π with the uniform distribution: π' = (1 - f) π + f / N.
//! The CDF is hierarchical (the general scan's hierarchical mode, see `gpu::scan`): tiles
//! of 2048, their totals, and so on, so no f32 value resolves a weight against more than
//! one tile's total. On the GPU the per-point buffers are chunked past one storage binding
//! (`crate::gpu::chunks`), and the key-based samplers pick their M keys by a top-M radix select
//! ([`select`]) rather than a full sort.

pub mod blue_noise;
mod cdf;
mod coarse_key;
mod columns;
pub mod cpu;
pub mod design;
pub mod gpu;
mod inspect;
pub mod random;
pub mod select;
pub mod stratified;

use crate::error::{invalid, Result};
pub use columns::rank_column;
use design::Classes;
pub use design::Design;
use std::fmt;
use std::str::FromStr;
use std::sync::Arc;

pub use cpu::sample_cpu;
pub use gpu::{mark_on_gpu, sample_gpu, sample_gpu_in_order, sample_gpu_resident, sample_gpu_with, GpuSampleOptions};

/// How the M points are drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum SamplerKind {
    /// A stratified pool thinned by score-weighted sample elimination: distinct points
    /// spread like blue noise, denser where the scores are higher.
    #[default]
    BlueNoise,
    /// Without replacement, kept with probabilities proportional to the floored weights
    /// (capped at 1), systematically along a spatial order.
    Stratified,
    /// Independent draws with replacement.
    Iid,
    /// Evenly spaced positions in the CDF.
    Systematic,
    /// Without replacement, progressive order.
    Distinct,
    /// The M highest weights.
    Top,
    /// Distinct with equal weights.
    Uniform,
}

impl FromStr for SamplerKind {
    type Err = crate::Error;

    fn from_str(s: &str) -> Result<Self> {
        Ok(match s {
            "iid" => Self::Iid,
            "systematic" => Self::Systematic,
            "distinct" => Self::Distinct,
            "top" => Self::Top,
            "uniform" => Self::Uniform,
            "stratified" => Self::Stratified,
            "blue-noise" => Self::BlueNoise,
            _ => {
                return Err(invalid(
                    "sampler",
                    s,
                    "expected blue-noise, stratified, distinct, iid, systematic, top or uniform",
                ))
            }
        })
    }
}

impl fmt::Display for SamplerKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Self::Iid => "iid",
            Self::Systematic => "systematic",
            Self::Distinct => "distinct",
            Self::Top => "top",
            Self::Uniform => "uniform",
            Self::Stratified => "stratified",
            Self::BlueNoise => "blue-noise",
        })
    }
}

impl SamplerKind {
    /// The uniform floor this sampler uses unless told otherwise:
    /// [`blue_noise::DEFAULT_FLOOR`] for `blue-noise`, [`stratified::DEFAULT_FLOOR`] for
    /// `stratified`, none for the others.
    pub fn default_floor(self) -> f32 {
        match self {
            Self::BlueNoise => blue_noise::DEFAULT_FLOOR,
            Self::Stratified => stratified::DEFAULT_FLOOR,
            _ => 0.0,
        }
    }

    /// Whether its draw follows the grid's spatial order (stratified, and blue-noise's pool).
    pub fn in_spatial_order(self) -> bool {
        matches!(self, Self::Stratified | Self::BlueNoise)
    }

    /// Whether every prefix of its sample is itself a sample (distinct, top, uniform).
    pub fn is_progressive(self) -> bool {
        matches!(self, Self::Distinct | Self::Top | Self::Uniform)
    }

    /// Whether it returns M distinct points.
    pub fn is_distinct(self) -> bool {
        self.is_progressive() || self.in_spatial_order()
    }
}

/// What to sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SampleRequest {
    /// The sampler.
    pub kind: SamplerKind,
    /// M: draws (iid, systematic) or points (stratified, distinct, top, uniform).
    pub count: usize,
    /// Seed of every random number.
    pub seed: u64,
    /// Share of the uniform distribution mixed into π (0 to 1; not used by `top`).
    pub uniform_floor: f32,
}

impl SampleRequest {
    /// `count` points with `kind` from `seed`, no floor.
    pub fn new(kind: SamplerKind, count: usize, seed: u64) -> Self {
        Self {
            kind,
            count,
            seed,
            uniform_floor: 0.0,
        }
    }

    pub(crate) fn validate(&self, n: usize) -> Result<()> {
        if u32::try_from(n).is_err() {
            return Err(invalid("weights", n, "at most 2^32 - 1 points per sample"));
        }
        if !(0.0..=1.0).contains(&self.uniform_floor) {
            return Err(invalid("uniform floor", self.uniform_floor, "must be between 0 and 1"));
        }
        if self.kind.is_distinct() && self.count > n {
            return Err(invalid(
                "count",
                self.count,
                format!("a sample of distinct points needs at most N = {n}"),
            ));
        }
        if self.count >= 1 << 30 {
            return Err(invalid("count", self.count, "at most 2^30 - 1 draws"));
        }
        Ok(())
    }
}

/// A resampled set.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Sample {
    /// The distinct chosen points: ascending for iid, systematic, stratified and blue-noise, in rank
    /// order (the progressive order) for distinct, top and uniform.
    pub indices: Vec<u32>,
    /// How often each was drawn (1 for the distinct samplers; for stratified 1 but where
    /// f32 rounding puts two of the M positions in one point capped at p = 1: it then
    /// holds fewer than M points).
    pub multiplicity: Vec<u32>,
    /// π_i of each chosen point (after the uniform floor).
    pub probability: Vec<f32>,
    /// The design weight of each chosen point (see [`design`]): 1 / (M π_i) per draw for
    /// iid and systematic (multiply by the multiplicity), 1 / (inclusion probability) for
    /// distinct and uniform, 1 / p_i for stratified (exact) and blue-noise (the target p_i);
    /// empty where there is none (top, [`Sample::every_point`]).
    pub weight: Vec<f32>,
    /// M.
    pub draws: usize,
    /// How `weight` was computed, and what a prefix needs to recompute it.
    pub design: Design,
}

impl Sample {
    /// Builds the output from the chosen points and π (f64 normalisation of the weights the
    /// sampler used), with the design weights of `kind`.
    pub(crate) fn finish(
        indices: Vec<u32>,
        multiplicity: Vec<u32>,
        weights: &[f32],
        total: f64,
        draws: usize,
        kind: SamplerKind,
    ) -> Self {
        #[allow(clippy::cast_possible_truncation, reason = "probabilities are reported in f32")]
        let probability: Vec<f32> = indices
            .iter()
            .map(|&i| {
                if total > 0.0 {
                    (f64::from(weights[i as usize]) / total) as f32
                } else {
                    0.0
                }
            })
            .collect();
        let design = match kind {
            SamplerKind::Iid | SamplerKind::Systematic => Design::WithReplacement,
            // Replaced by the caller, who knows the gain (stratified::finish).
            SamplerKind::Stratified | SamplerKind::BlueNoise => Design::None,
            SamplerKind::Uniform => Design::Uniform { points: weights.len() },
            SamplerKind::Top => Design::None,
            SamplerKind::Distinct if draws == 0 => Design::Successive(Default::default()),
            SamplerKind::Distinct => Design::Successive(Arc::new(Classes::new(weights, total))),
        };
        let weight = design.weights(&probability, draws);
        Self {
            indices,
            multiplicity,
            probability,
            weight,
            draws,
            design,
        }
    }

    /// The first `m` points of a progressive sample (distinct, top, uniform), itself a
    /// sample of size m with its own design weights (for distinct: its own τ_m). Of
    /// another sampler's sample (points in index order) it is only a subset.
    pub fn prefix(&self, m: usize) -> Self {
        let m = m.min(self.indices.len());
        let probability = self.probability[..m].to_vec();
        Self {
            indices: self.indices[..m].to_vec(),
            multiplicity: self.multiplicity[..m].to_vec(),
            weight: self.design.weights(&probability, m),
            probability,
            draws: m,
            design: self.design.clone(),
        }
    }

    /// Every point in input order with its probability π_i = s_i / Σ s (uniform when every
    /// score is zero): a scoring, not a sample, so it has no design weight.
    pub fn every_point(scores: &[f32]) -> Self {
        let n = scores.len();
        Self {
            indices: (0..u32::try_from(n).unwrap_or(u32::MAX)).collect(),
            multiplicity: vec![1; n],
            probability: crate::filter::distribution(scores),
            weight: Vec::new(),
            draws: n,
            design: Design::None,
        }
    }
}

/// Checks weights the CPU holds: finite and non-negative, naming the first bad index.
pub(crate) fn check_weights(weights: &[f32]) -> Result<usize> {
    let mut bad = 0usize;
    let mut first = None;
    let mut positive = 0usize;
    for (i, &w) in weights.iter().enumerate() {
        if !(w >= 0.0 && w.is_finite()) {
            bad += 1;
            first.get_or_insert(i);
        } else if w > 0.0 {
            positive += 1;
        }
    }
    if let Some(i) = first {
        return Err(invalid(
            "weights",
            format!("{} at index {i}", weights[i]),
            format!("{bad} weight(s) are NaN, infinite or negative"),
        ));
    }
    let total: f64 = weights.iter().map(|&w| f64::from(w)).sum();
    if total > f64::from(f32::MAX) {
        return Err(overflow());
    }
    Ok(positive)
}

/// The error when the weights' sum overflows the f32 CDF (on either path).
pub(crate) fn overflow() -> crate::Error {
    invalid(
        "weights",
        "their sum",
        "overflows f32 (above 3.4e38): scale the weights down",
    )
}

/// The error when the blue-noise sampler is asked for without the points' positions.
pub(crate) fn needs_positions() -> crate::Error {
    invalid(
        "sampler",
        SamplerKind::BlueNoise,
        "thins its pool by the points' positions: run it through a Pipeline (or draw the pool \
         with blue_noise::pool_request and thin it with blue_noise::refine)",
    )
}

/// The error when a distinct sample asks for more points than have positive weight.
pub(crate) fn too_few_positive(count: usize, positive: usize) -> crate::Error {
    invalid(
        "count",
        count,
        format!("only {positive} point(s) have a positive weight; a distinct sample cannot hold more"),
    )
}
