//! A filter bank: one graph, then for each band its filter's distribution and its share of
//! the M points, drawn without replacement among the points no earlier band took.

use super::{Bands, Output, Timings};
use crate::device::Engine;
use crate::error::{invalid, Result};
use crate::filter::{self, Filter};
use crate::graph::GraphConfig;
use crate::points::PointCloud;
use crate::sample::{Design, Sample, SampleRequest, SamplerKind};
use std::time::Instant;

/// One band of a filter bank: a filter and its share of the M samples.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Band {
    /// The band's filter.
    pub filter: Filter,
    /// Its share of M (the shares are normalised to sum to 1).
    pub share: f32,
}

/// 1 to 255 bands with non-negative shares, not all zero.
pub(super) fn validate(bands: &[Band]) -> Result<()> {
    if bands.is_empty() || bands.len() > 255 {
        return Err(invalid("filter bank", bands.len(), "1 to 255 bands"));
    }
    let total: f64 = bands.iter().map(|b| f64::from(b.share)).sum();
    if !(bands.iter().all(|b| b.share >= 0.0 && b.share.is_finite()) && total > 0.0) {
        return Err(invalid("filter bank", "shares", "non-negative and not all zero"));
    }
    Ok(())
}

/// Shares to counts, the last band taking the rounding remainder.
fn counts(bands: &[Band], count: usize) -> Vec<usize> {
    let total: f64 = bands.iter().map(|b| f64::from(b.share)).sum();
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
    counts
}

/// Runs the bank; band b draws with seed `request.seed + b`.
pub(super) fn run(
    engine: &Engine,
    cloud: &PointCloud,
    graph: &GraphConfig,
    bands: &[Band],
    request: &SampleRequest,
) -> Result<Output> {
    let count = request.count;
    if count > cloud.len() {
        return Err(invalid(
            "count",
            count,
            format!("a bank's sample holds at most N = {}", cloud.len()),
        ));
    }
    let mut seconds = Timings::default();
    let t = Instant::now();
    let (scores, sigma): (Vec<Vec<f32>>, f32) = match engine.gpu() {
        Some(ctx) => {
            let g = crate::graph::gpu::build_graph_gpu(ctx, cloud, graph)?;
            seconds.graph = t.elapsed().as_secs_f64();
            let s = bands
                .iter()
                .map(|b| filter::gpu::scores(&g, b.filter))
                .collect::<Result<_>>()?;
            (s, g.sigma)
        }
        None => {
            let g = crate::graph::cpu::build_graph(cloud, graph)?;
            seconds.graph = t.elapsed().as_secs_f64();
            let s = bands
                .iter()
                .map(|b| filter::cpu::scores(cloud.positions(), &g, b.filter))
                .collect();
            (s, g.sigma)
        }
    };
    seconds.filter = t.elapsed().as_secs_f64() - seconds.graph;
    let t = Instant::now();
    let mut taken = vec![false; cloud.len()];
    let mut indices = Vec::with_capacity(count);
    let mut of_point = Vec::with_capacity(count);
    for (b, (s, &m)) in scores.iter().zip(&counts(bands, count)).enumerate() {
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
        let band_request = SampleRequest::new(SamplerKind::Distinct, m, request.seed.wrapping_add(b as u64));
        for &i in &engine.sample(&pi, &band_request)?.indices {
            taken[i as usize] = true;
            indices.push(i);
            #[allow(clippy::cast_possible_truncation, reason = "at most 255 bands")]
            of_point.push(b as u8);
        }
    }
    seconds.sample = t.elapsed().as_secs_f64();
    let m = indices.len();
    let sample = Sample {
        indices,
        multiplicity: vec![1; m],
        probability: vec![0.0; m],
        // A bank's points carry no design weight.
        weight: Vec::new(),
        draws: m,
        design: Design::None,
    };
    Ok(Output {
        sample,
        scores: scores.first().cloned().unwrap_or_default(),
        bands: Some(Bands { of_point, scores }),
        sigma,
        graph: graph.kind,
        seconds,
        gpu: None,
    })
}
