//! Evidence on real scans: how well a kept subset of a cloud represents it, for our graph
//! filters and for the classical samplers, all on the CPU.
//!
//! [`Reference::new`] computes, once per cloud, the unit h (the median nearest-neighbour
//! spacing) and each point's normal and surface variation from its 20 nearest neighbours;
//! [`Reference::metrics`] then measures a subset: Chamfer and 95th-percentile Hausdorff
//! distances (in h), the share of kept points among the cloud's top 10% by surface
//! variation (its features), and the mean angle between each point's normal and that of
//! its nearest kept point. [`icp::register`] measures a downstream task: trimmed ICP of two
//! overlapping parts of the sample after a known motion. [`Method`] names the samplers:
//! the baselines of [`baselines`] and the library's own [`Pipeline`] runs.
//!
//! Nearest-neighbour queries go through the crate's k-d tree ([`kdtree`]): the graph's grid
//! search answers queries of the cloud's own points, and these also ask from kept subsets
//! and moved parts. Eigenvalues come from a cyclic Jacobi solver ([`linalg`]).

pub mod baselines;
pub mod external;
pub mod icp;
pub use crate::kdtree;
pub mod linalg;
pub mod metrics;
#[cfg(test)]
mod tests;

pub use icp::{Registration, Spread};
pub use metrics::{Metrics, Reference};

use crate::device::Engine;
use crate::error::Result;
use crate::filter::Filter;
use crate::graph::GraphKind;
use crate::pipeline::{Config, Pipeline};
use crate::points::PointCloud;
use crate::sample::SamplerKind;
use std::time::Instant;

/// A sampler to evaluate.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Method {
    /// M of N uniformly without replacement.
    Uniform,
    /// One point per voxel, the voxel size bisected for M.
    Voxel,
    /// Farthest point sampling.
    Fps,
    /// Dart throwing (Poisson disk), the radius bisected for M.
    Poisson,
    /// The library's defaults ([`Config::default`]: the covariance filter, power 2, on a
    /// kNN graph with k = 30, the blue-noise sampler with a uniform floor of 0.5).
    Default,
    /// The defaults on `--graph auto` (k chosen from the cloud, [`crate::graph::auto`]).
    GraphAuto,
    /// The defaults with the stratified sampler and its floor of 0.6 (the library's
    /// default before `blue-noise`).
    Stratified,
    /// The high-pass filter (power 2) on a kNN graph with k = 10, stratified sampler with
    /// its default floor.
    HighPassStratified,
    /// The high-pass filter on k = 10 drawn by the distinct sampler with no floor (the
    /// paper's sampling without replacement; the library's default before `stratified`).
    Distinct,
    /// The high-pass filter (power 2) on a kNN graph with k = 48, distinct sampler (a few
    /// dozen neighbours keep flat parts from jittering).
    HighPass,
    /// The pairwise local variation on the default kNN graph (k = 10).
    Pairwise,
}

impl Method {
    /// Every method, baselines first.
    pub const ALL: [Self; 11] = [
        Self::Uniform,
        Self::Voxel,
        Self::Fps,
        Self::Poisson,
        Self::Default,
        Self::GraphAuto,
        Self::Stratified,
        Self::HighPassStratified,
        Self::Distinct,
        Self::HighPass,
        Self::Pairwise,
    ];

    /// Its name on the command line and in reports.
    pub fn name(self) -> &'static str {
        match self {
            Self::Uniform => "uniform",
            Self::Voxel => "voxel",
            Self::Fps => "fps",
            Self::Poisson => "poisson",
            Self::Default => "default",
            Self::GraphAuto => "graph-auto",
            Self::Stratified => "stratified",
            Self::HighPassStratified => "high-pass-stratified",
            Self::Distinct => "distinct",
            Self::HighPass => "high-pass",
            Self::Pairwise => "pairwise",
        }
    }

    /// The pipeline configuration of a library method (`None` for a baseline), for `m`
    /// points and `seed`.
    pub fn config(self, m: usize, seed: u64) -> Option<Config> {
        let base = Config::default().count(m).seed(seed);
        match self {
            Self::Uniform | Self::Voxel | Self::Fps | Self::Poisson => None,
            Self::Default => Some(base),
            Self::GraphAuto => Some(base.graph(GraphKind::Auto)),
            Self::Stratified => Some(base.sampler(SamplerKind::Stratified)),
            Self::HighPassStratified => Some(
                base.filter(Filter::default())
                    .graph(GraphKind::knn(10))
                    .sampler(SamplerKind::Stratified),
            ),
            Self::Distinct => Some(
                base.filter(Filter::default())
                    .graph(GraphKind::knn(10))
                    .sampler(SamplerKind::Distinct),
            ),
            Self::HighPass => Some(
                base.filter(Filter::default())
                    .graph(GraphKind::knn(48))
                    .sampler(SamplerKind::Distinct),
            ),
            Self::Pairwise => Some(
                base.filter(Filter::Pairwise)
                    .graph(GraphKind::knn(10))
                    .sampler(SamplerKind::Distinct),
            ),
        }
    }

    /// The indices this method keeps of `cloud` (whose f64 coordinates `reference` holds),
    /// about `m` of them, with `seed`; library methods run on `engine`.
    pub fn select(
        self,
        cloud: &PointCloud,
        reference: &Reference,
        m: usize,
        seed: u64,
        engine: &Engine,
    ) -> Result<Vec<u32>> {
        let points = &reference.points;
        Ok(match self {
            Self::Uniform => baselines::uniform(points.len(), m, seed),
            Self::Voxel => baselines::voxel(points, m),
            Self::Fps => baselines::fps(points, m, seed),
            Self::Poisson => baselines::poisson(points, m, seed),
            _ => {
                let config = self.config(m, seed).expect("a library method");
                Pipeline::new(engine, config)?.run(cloud)?.sample.indices
            }
        })
    }
}

/// One method's evaluation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Evaluation {
    /// The method.
    pub method: Method,
    /// Seconds to choose the points (bisections included).
    pub seconds: f64,
    /// The subset's metrics.
    pub metrics: Metrics,
    /// ICP on the subset.
    pub registration: Registration,
}

/// Runs `method` for `m` points on `cloud` and measures the result, with `trials` ICP
/// trials (motions drawn from `seed`, the same for every method).
pub fn evaluate(
    cloud: &PointCloud,
    reference: &Reference,
    method: Method,
    m: usize,
    seed: u64,
    trials: usize,
    engine: &Engine,
) -> Result<Evaluation> {
    let t = Instant::now();
    let kept = method.select(cloud, reference, m, seed, engine)?;
    let seconds = t.elapsed().as_secs_f64();
    let distinct = reference.distinct(&kept)?;
    Ok(Evaluation {
        method,
        seconds,
        metrics: reference.metrics(&distinct)?,
        registration: icp::register(&reference.points, &distinct, reference.spacing, trials, seed)?,
    })
}
