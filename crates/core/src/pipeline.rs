//! The whole job in one call: graph -> filter scores -> distribution -> sample, on the
//! engine the caller opened (GPU or CPU), with the time of each stage. On the GPU the
//! scores stay on the device for the sampler ([`resample_on_gpu`] also hands them and the
//! sample's indices to callers that draw from them); the sampler normalises the scores
//! itself (π_i = s_i / Σ s), on both paths alike.

use crate::device::Engine;
use crate::error::Result;
use crate::filter::{self, Filter, Signals};
use crate::gpu::buffers::{owned, Slice};
use crate::gpu::readback::read_f32;
use crate::gpu::GpuContext;
use crate::graph::GraphConfig;
use crate::points::PointCloud;
use crate::sample::{sample_cpu, sample_gpu, sample_gpu_resident, Sample, SampleRequest, SamplerKind};
use std::sync::Arc;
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
    resample_with(engine, cloud, config, &Signals::default())
}

/// [`resample`] with attribute `signals` (colour, intensity, ... with their weights; see
/// [`filter::signals`]); without attributes exactly [`resample`].
pub fn resample_with(
    engine: &Engine,
    cloud: &PointCloud,
    config: &ResampleConfig,
    signals: &Signals<'_>,
) -> Result<Resampled> {
    match engine {
        Engine::Gpu(ctx) => Ok(resample_on_gpu(ctx, cloud, config, signals)?.0),
        Engine::Cpu(_) => resample_on_cpu(cloud, config, signals),
    }
}

/// What [`resample_on_gpu`] leaves on the device, for callers that keep working there (the
/// viewer draws from these buffers instead of uploading the results again).
#[derive(Debug, Clone)]
pub struct OnGpu {
    /// Every point's score in input order (n f32: the values of [`Resampled::scores`]).
    pub scores: Arc<wgpu::Buffer>,
    /// The sample's point indices (M u32, as [`Sample::indices`]).
    pub indices: Slice,
}

fn needs_graph(config: &ResampleConfig, signals: &Signals<'_>) -> bool {
    let plain_all_pass = config.filter == Filter::AllPass && signals.attributes.is_empty();
    config.request.kind != SamplerKind::Uniform && !plain_all_pass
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

/// [`resample_with`] on the GPU, keeping the scores and the sample's indices on the device
/// ([`OnGpu`]): graph, scores finished in input order, and the sampler drawing from that
/// buffer; the host reads back the scores and the sample once.
pub fn resample_on_gpu(
    ctx: &Arc<GpuContext>,
    cloud: &PointCloud,
    config: &ResampleConfig,
    signals: &Signals<'_>,
) -> Result<(Resampled, OnGpu)> {
    config.graph.validate()?;
    signals.validate(cloud.len())?;
    let mut seconds = Timings::default();
    let t = Instant::now();
    let (buffer, scores, sigma) = if needs_graph(config, signals) {
        let g = crate::gpu::build_graph_gpu(ctx, cloud, &config.graph)?;
        seconds.graph = t.elapsed().as_secs_f64();
        if matches!(config.graph.sigma, crate::graph::Sigma::Fixed(_)) {
            crate::graph::csr::warn_underflow(g.underflowed_rows()?, g.sigma);
        }
        let buffer = filter::gpu::final_scores_on_gpu(&g, config.filter, signals)?;
        let n = cloud.len() as u64;
        let scores = if n == 0 {
            Vec::new()
        } else {
            read_f32(ctx, Slice::head(&buffer, n * 4))?
        };
        (Some(buffer), scores, g.sigma)
    } else {
        (None, vec![1.0; cloud.len()], 0.0)
    };
    seconds.filter = t.elapsed().as_secs_f64() - seconds.graph;
    let t = Instant::now();
    let fallback = sampling_weights(&scores);
    let (weights, device) = match &fallback {
        Some(w) => (w.as_slice(), None),
        None => (scores.as_slice(), buffer.as_ref()),
    };
    let (sample, indices) = sample_gpu_resident(ctx, device, weights, &config.request)?;
    seconds.sample = t.elapsed().as_secs_f64();
    let scores_buf = match buffer {
        Some(b) => b,
        None => upload_scores(ctx, &scores),
    };
    let on_gpu = OnGpu {
        scores: scores_buf,
        indices,
    };
    Ok((
        Resampled {
            sample,
            scores,
            sigma,
            seconds,
        },
        on_gpu,
    ))
}

/// The constant scores of a run without a graph, on the GPU.
fn upload_scores(ctx: &Arc<GpuContext>, scores: &[f32]) -> Arc<wgpu::Buffer> {
    let b = owned(&ctx.device, "pipeline.scores", scores.len() as u64 * 4);
    if !scores.is_empty() {
        ctx.queue.write_buffer(&b, 0, bytemuck::cast_slice(scores));
    }
    b
}

fn resample_on_cpu(cloud: &PointCloud, config: &ResampleConfig, signals: &Signals<'_>) -> Result<Resampled> {
    config.graph.validate()?;
    let mut seconds = Timings::default();
    let t = Instant::now();
    let (scores, sigma) = if needs_graph(config, signals) {
        let g = crate::cpu::build_graph(cloud, &config.graph)?;
        seconds.graph = t.elapsed().as_secs_f64();
        if matches!(config.graph.sigma, crate::graph::Sigma::Fixed(_)) {
            crate::graph::csr::warn_underflow(g.underflowed_rows(), g.sigma);
        }
        let s = filter::cpu::scores_with(cloud.positions(), &g, config.filter, signals)?;
        (s, g.sigma)
    } else {
        (vec![1.0; cloud.len()], 0.0)
    };
    seconds.filter = t.elapsed().as_secs_f64() - seconds.graph;
    let t = Instant::now();
    let fallback = sampling_weights(&scores);
    let sample = sample_cpu(fallback.as_deref().unwrap_or(&scores), &config.request)?;
    seconds.sample = t.elapsed().as_secs_f64();
    Ok(Resampled {
        sample,
        scores,
        sigma,
        seconds,
    })
}

/// One band of a filter bank: a filter and its share of the M samples.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Band {
    /// The band's filter.
    pub filter: Filter,
    /// Its share of M (the shares are normalised to sum to 1).
    pub share: f32,
}

/// The result of [`resample_bank`].
#[derive(Debug, Clone, PartialEq)]
pub struct BankSample {
    /// The chosen points, band after band, each band in its progressive order.
    pub indices: Vec<u32>,
    /// Which band chose each point.
    pub band: Vec<u8>,
    /// The graph's sigma.
    pub sigma: f32,
}

/// A filter bank: one graph, then for each band its filter's distribution and its share of
/// the `count` points, drawn without replacement among the points no earlier band took.
pub fn resample_bank(
    engine: &Engine,
    cloud: &PointCloud,
    graph: &GraphConfig,
    bands: &[Band],
    count: usize,
    seed: u64,
) -> Result<BankSample> {
    use crate::error::invalid;
    if bands.is_empty() || bands.len() > 255 {
        return Err(invalid("filter bank", bands.len(), "1 to 255 bands"));
    }
    let total: f64 = bands.iter().map(|b| f64::from(b.share)).sum();
    if !(bands.iter().all(|b| b.share >= 0.0 && b.share.is_finite()) && total > 0.0) {
        return Err(invalid("filter bank", "shares", "non-negative and not all zero"));
    }
    if count > cloud.len() {
        return Err(invalid(
            "count",
            count,
            format!("a bank's sample holds at most N = {}", cloud.len()),
        ));
    }
    // Shares to counts, the last band taking the rounding remainder.
    let mut counts = Vec::with_capacity(bands.len());
    let mut left = count;
    for (b, band) in bands.iter().enumerate() {
        #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss, reason = "a count below N")]
        let c = if b + 1 == bands.len() {
            left
        } else {
            ((count as f64 * f64::from(band.share) / total).round() as usize).min(left)
        };
        counts.push(c);
        left -= c;
    }
    let scores: Vec<Vec<f32>>;
    let sigma;
    match engine {
        Engine::Gpu(ctx) => {
            let g = crate::gpu::build_graph_gpu(ctx, cloud, graph)?;
            sigma = g.sigma;
            scores = bands
                .iter()
                .map(|b| filter::gpu::scores(&g, b.filter))
                .collect::<Result<_>>()?;
        }
        Engine::Cpu(_) => {
            let g = crate::cpu::build_graph(cloud, graph)?;
            sigma = g.sigma;
            scores = bands
                .iter()
                .map(|b| filter::cpu::scores(cloud.positions(), &g, b.filter))
                .collect();
        }
    }
    let mut taken = vec![false; cloud.len()];
    let mut out = BankSample {
        indices: Vec::with_capacity(count),
        band: Vec::with_capacity(count),
        sigma,
    };
    for (b, (s, &m)) in scores.iter().zip(&counts).enumerate() {
        let mut pi = filter::distribution(s);
        for (p, &t) in pi.iter_mut().zip(&taken) {
            if t {
                *p = 0.0;
            }
        }
        // Bands whose filter gives no weight to the points left fall back to uniform.
        let positive = pi.iter().filter(|&&p| p > 0.0).count();
        if positive < m {
            for (p, &t) in pi.iter_mut().zip(&taken) {
                *p = if t { 0.0 } else { 1.0 };
            }
        }
        let request = SampleRequest::new(SamplerKind::Distinct, m, seed.wrapping_add(b as u64));
        let sample = match engine {
            Engine::Gpu(ctx) => sample_gpu(ctx, &pi, &request)?,
            Engine::Cpu(_) => sample_cpu(&pi, &request)?,
        };
        for &i in &sample.indices {
            taken[i as usize] = true;
            out.indices.push(i);
            #[allow(clippy::cast_possible_truncation, reason = "at most 255 bands")]
            out.band.push(b as u8);
        }
    }
    Ok(out)
}
