//! The whole job in one call: graph -> filter scores -> distribution -> sample, on the
//! engine the caller opened (GPU or CPU), with the time of each stage.

use crate::device::Engine;
use crate::error::Result;
use crate::filter::{self, Filter};
use crate::graph::GraphConfig;
use crate::points::PointCloud;
use crate::sample::{sample_cpu, sample_gpu, Sample, SampleRequest, SamplerKind};
use std::time::Instant;

/// What to do.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ResampleConfig {
    /// The graph.
    pub graph: GraphConfig,
    /// The filter that scores the points.
    pub filter: Filter,
    /// The sampler, M, seed and uniform floor.
    pub request: SampleRequest,
}

/// Seconds spent per stage.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Timings {
    /// Graph construction.
    pub graph: f64,
    /// Filter scores and the distribution.
    pub filter: f64,
    /// Sampling.
    pub sample: f64,
}

/// The result of [`resample`].
#[derive(Debug, Clone, PartialEq)]
pub struct Resampled {
    /// The chosen points.
    pub sample: Sample,
    /// Every point's score (input order).
    pub scores: Vec<f32>,
    /// Sigma of the graph's weights (0 when no graph was needed).
    pub sigma: f32,
    /// Time per stage.
    pub seconds: Timings,
}

/// Resamples `cloud`. The `uniform` sampler needs no graph and skips it.
pub fn resample(engine: &Engine, cloud: &PointCloud, config: &ResampleConfig) -> Result<Resampled> {
    config.graph.validate()?;
    let mut seconds = Timings::default();
    let needs_graph = config.request.kind != SamplerKind::Uniform && config.filter != Filter::AllPass;
    let t = Instant::now();
    let (scores, sigma) = if !needs_graph {
        (vec![1.0; cloud.len()], 0.0)
    } else {
        match engine {
            Engine::Gpu(ctx) => {
                let g = crate::gpu::build_graph_gpu(ctx, cloud, &config.graph)?;
                seconds.graph = t.elapsed().as_secs_f64();
                (filter::gpu::scores(&g, config.filter)?, g.sigma)
            }
            Engine::Cpu(_) => {
                let g = crate::cpu::build_graph(cloud, &config.graph)?;
                seconds.graph = t.elapsed().as_secs_f64();
                (filter::cpu::scores(cloud.positions(), &g, config.filter), g.sigma)
            }
        }
    };
    let pi = filter::distribution(&scores);
    seconds.filter = t.elapsed().as_secs_f64() - seconds.graph;
    let t = Instant::now();
    let sample = match engine {
        Engine::Gpu(ctx) => sample_gpu(ctx, &pi, &config.request)?,
        Engine::Cpu(_) => sample_cpu(&pi, &config.request)?,
    };
    seconds.sample = t.elapsed().as_secs_f64();
    Ok(Resampled {
        sample,
        scores,
        sigma,
        seconds,
    })
}
