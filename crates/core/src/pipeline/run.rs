//! One filter's run: graph -> scores -> sample, on the GPU (the scores stay on the device
//! for the sampler) or on the CPU. The sampler normalises the scores itself (π_i = s_i / Σ s),
//! on both paths alike.

use super::{OnGpu, Output, Timings};
use crate::error::Result;
use crate::filter::{self, Filter, Signals};
use crate::gpu::buffers::{owned, Slice};
use crate::gpu::readback::read_f32;
use crate::gpu::GpuContext;
use crate::graph::{GraphConfig, Sigma};
use crate::io::progress::Progress;
use crate::points::PointCloud;
use crate::sample::stratified::sample_in_order;
use crate::sample::{blue_noise, sample_cpu, sample_gpu_in_order, SampleRequest, SamplerKind};
use std::sync::Arc;
use std::time::Instant;

/// What one run does, resolved for its cloud.
pub(super) struct Job<'a> {
    pub(super) graph: &'a GraphConfig,
    pub(super) filter: Filter,
    pub(super) request: &'a SampleRequest,
    pub(super) signals: &'a Signals<'a>,
    /// Where the run reports how far it has come.
    pub(super) progress: &'a Progress,
}

impl Job<'_> {
    /// The `uniform` sampler, and the all-pass filter without attributes, need no graph;
    /// `stratified` and `blue-noise` always do (their order is the graph's grid order).
    fn needs_graph(&self) -> bool {
        let plain_all_pass = self.filter == Filter::AllPass && self.signals.attributes.is_empty();
        let ordered = self.request.kind.in_spatial_order();
        ordered || (self.request.kind != SamplerKind::Uniform && !plain_all_pass)
    }
}

/// The weights the sampler draws from: the scores themselves (π_i = s_i / Σ s, the sampler
/// normalises), or ones when every score is zero.
fn sampling_weights(scores: &[f32]) -> Option<Vec<f32>> {
    let total: f64 = scores.iter().map(|&s| f64::from(s)).sum();
    if total > 0.0 && !total.is_nan() {
        return None;
    }
    // The same fallback (and warning) as filter::distribution.
    Some(filter::distribution(scores))
}

/// On the GPU: graph, scores finished in input order, and the sampler drawing from that
/// buffer; the host reads back the scores and the sample once. `keep`: hand the device
/// buffers back too.
pub(super) fn on_gpu(ctx: &Arc<GpuContext>, cloud: &PointCloud, job: &Job<'_>, keep: bool) -> Result<Output> {
    let mut seconds = Timings::default();
    let t = Instant::now();
    let (buffer, scores, sigma, order) = if job.needs_graph() {
        let g = crate::graph::gpu::build_graph_gpu(ctx, cloud, job.graph)?;
        seconds.graph = t.elapsed().as_secs_f64();
        job.progress.at(1, 3);
        if matches!(job.graph.sigma, Sigma::Fixed(_)) {
            crate::graph::csr::warn_underflow(g.underflowed_rows()?, g.sigma);
        }
        let buffer = filter::gpu::final_scores_on_gpu(&g, job.filter, job.signals)?;
        let n = cloud.len() as u64;
        let scores = if n == 0 {
            Vec::new()
        } else {
            read_f32(ctx, Slice::head(&buffer, n * 4))?
        };
        let order = Slice::head(&g.perm, (n * 4).max(4));
        (Some(buffer), scores, g.sigma, Some(order))
    } else {
        (None, vec![1.0; cloud.len()], 0.0, None)
    };
    seconds.filter = t.elapsed().as_secs_f64() - seconds.graph;
    job.progress.check()?;
    job.progress.at(2, 3);
    let t = Instant::now();
    let fallback = sampling_weights(&scores);
    let (weights, device) = match &fallback {
        Some(w) => (w.as_slice(), None),
        None => (scores.as_slice(), buffer.as_ref()),
    };
    let blue = job.request.kind == SamplerKind::BlueNoise;
    let request = if blue {
        blue_noise::pool_request(job.request, weights.len())
    } else {
        *job.request
    };
    let (mut sample, mut indices) = match &order {
        Some(order) => sample_gpu_in_order(ctx, device, weights, order, &request)?,
        None => crate::sample::sample_gpu_resident(ctx, device, weights, &request)?,
    };
    if blue {
        // The pool's points are thinned on the host, as on the CPU path.
        sample = blue_noise::refine(&sample, gather(cloud, &sample.indices), weights, job.request)?;
        indices = crate::sample::gpu::upload_indices(ctx, &sample.indices);
    }
    seconds.sample = t.elapsed().as_secs_f64();
    let gpu = keep.then(|| OnGpu {
        scores: buffer.unwrap_or_else(|| upload_scores(ctx, &scores)),
        indices,
    });
    Ok(Output {
        sample,
        scores,
        bands: None,
        sigma,
        graph: job.graph.kind,
        seconds,
        gpu,
    })
}

/// The constant scores of a run without a graph, on the GPU.
fn upload_scores(ctx: &Arc<GpuContext>, scores: &[f32]) -> Arc<wgpu::Buffer> {
    let b = owned(&ctx.device, "pipeline.scores", scores.len() as u64 * 4);
    if !scores.is_empty() {
        ctx.queue.write_buffer(&b, 0, bytemuck::cast_slice(scores));
    }
    b
}

/// On the CPU, with rayon.
pub(super) fn on_cpu(cloud: &PointCloud, job: &Job<'_>) -> Result<Output> {
    let mut seconds = Timings::default();
    let t = Instant::now();
    let local = if job.needs_graph() && job.signals.attributes.is_empty() {
        filter::local::scores(cloud, job.graph, job.filter, job.progress)?
    } else {
        None
    };
    let (scores, sigma, order) = if let Some(l) = local {
        seconds.graph = l.graph_seconds;
        (l.scores, l.sigma, l.order)
    } else if job.needs_graph() {
        let (g, order) = crate::graph::cpu::build_graph_ordered(cloud, job.graph)?;
        seconds.graph = t.elapsed().as_secs_f64();
        job.progress.at(1, 3);
        if matches!(job.graph.sigma, Sigma::Fixed(_)) {
            crate::graph::csr::warn_underflow(g.underflowed_rows(), g.sigma);
        }
        let s = filter::cpu::scores_with(cloud.positions(), &g, job.filter, job.signals)?;
        (s, g.sigma, order)
    } else {
        (vec![1.0; cloud.len()], 0.0, Vec::new())
    };
    seconds.filter = t.elapsed().as_secs_f64() - seconds.graph;
    job.progress.check()?;
    job.progress.at(19, 20);
    let t = Instant::now();
    let sample = sample_scores(&scores, &order, job.request, &mut |pool| Ok(gather(cloud, pool)))?;
    seconds.sample = t.elapsed().as_secs_f64();
    Ok(Output {
        sample,
        scores,
        bands: None,
        sigma,
        graph: job.graph.kind,
        seconds,
        gpu: None,
    })
}

/// The positions of a blue-noise pool's points (its indices into the cloud).
pub(crate) type PoolPositions<'a> = dyn FnMut(&[u32]) -> Result<Vec<[f32; 3]>> + 'a;

/// The CPU sampler on finished scores (input order), `order` the grid's order for the
/// stratified sampler and blue-noise's pool, `positions` the pool's points for
/// blue-noise's elimination: what [`on_cpu`] draws, and the tiles' merge with it.
pub(crate) fn sample_scores(
    scores: &[f32],
    order: &[u32],
    request: &SampleRequest,
    positions: &mut PoolPositions<'_>,
) -> Result<crate::sample::Sample> {
    let fallback = sampling_weights(scores);
    let weights = fallback.as_deref().unwrap_or(scores);
    match request.kind {
        SamplerKind::Stratified => sample_in_order(weights, order, request),
        SamplerKind::BlueNoise => {
            let t = std::time::Instant::now();
            let pool = sample_in_order(weights, order, &blue_noise::pool_request(request, weights.len()))?;
            let drawn = t.elapsed().as_secs_f64();
            let points = positions(&pool.indices)?;
            log::debug!(
                "blue-noise: pool of {} drawn in {drawn:.3} s, its points gathered in {:.3} s",
                pool.indices.len(),
                t.elapsed().as_secs_f64() - drawn
            );
            blue_noise::refine(&pool, points, weights, request)
        }
        _ => sample_cpu(weights, request),
    }
}

/// The positions of `indices` in `cloud`.
fn gather(cloud: &PointCloud, indices: &[u32]) -> Vec<[f32; 3]> {
    let p = cloud.positions();
    indices.iter().map(|&i| p[i as usize]).collect()
}
