//! The stratified sampler on the GPU: the weights' CDF (validation and total, as for the
//! other samplers), the gain solved on the host, `cap_in_order` writing the inclusion
//! probabilities in the spatial order, their CDF, the systematic draws mapped through the
//! order (`map_draws`) and sorted. Reads back the weight statistics, then the M kept
//! indices. Needs the points in one storage binding (the graph that gives the order does).

#![allow(
    clippy::cast_possible_truncation,
    reason = "point indices are below 2^32: SampleRequest::validate checks n"
)]

use super::{finish, plan, uniform_instead};
use crate::error::{Error, Result};
use crate::gpu::buffers::{owned, Slice};
use crate::gpu::chunks::ChunkPlan;
use crate::gpu::dispatch::{grid_per_item, Batch};
use crate::gpu::GpuContext;
use crate::sample::cdf::record_cdf;
use crate::sample::gpu::{checked_total, draw_and_sort, new_stats, pooled, upload_indices, weight_slices};
use crate::sample::{Sample, SampleRequest};
use pcresample_shaders::bind::cdf;
use pcresample_shaders::consts::DRAW_SYSTEMATIC;
use pcresample_shaders::layout::{CdfParams, SampleParams};
use pcresample_shaders::Kernel;
use std::sync::Arc;

/// Samples `weights` (on the device in `device` when given) along `order` (the input
/// order when `None`). The same points as [`super::sample_in_order`].
pub(crate) fn sample(
    ctx: &Arc<GpuContext>,
    device: Option<&Arc<wgpu::Buffer>>,
    weights: &[f32],
    order: Option<&Slice>,
    request: &SampleRequest,
) -> Result<(Sample, Slice)> {
    let n = weights.len();
    request.validate(n)?;
    if let Some(even) = uniform_instead(request) {
        crate::sample::check_weights(weights)?;
        return sample(ctx, None, &vec![1.0; n], order, &even);
    }
    let m = request.count;
    if n == 0 {
        let (p, v) = plan(weights, 0.0, 0, request)?;
        return Ok((finish(&mut [], &v, &p, 0), pooled(ctx, "sample.none", 16)));
    }
    let chunks = ChunkPlan::new(ctx, n as u64, None);
    if chunks.count() > 1 {
        return Err(Error::TooLarge(format!(
            "{n} points: the stratified sampler on the GPU needs them in one storage binding ({} MiB here); use --device cpu",
            ctx.max_binding() >> 20
        )));
    }
    let wbufs = weight_slices(ctx, &chunks, device, weights);
    let stats = new_stats(ctx);
    let mut batch = Batch::new(ctx);
    let cdf = record_cdf(ctx, &mut batch, &chunks, &wbufs, &stats, "sample")?;
    let in_flight = batch.submit_held();
    let (total, positive) = checked_total(ctx, &stats, &cdf, weights)?;
    drop(in_flight);
    let (p, v) = plan(weights, total, positive, request)?;
    if m == 0 {
        return Ok((finish(&mut [], &v, &p, 0), pooled(ctx, "sample.none", 16)));
    }
    let identity;
    let order = match order {
        Some(o) => o.clone(),
        None => {
            identity = identity_order(ctx, n);
            identity
        }
    };

    let q = chunks.buffers(ctx, "sample.inclusion", 4);
    let mut batch = Batch::new(ctx);
    let g = grid_per_item(n as u64);
    let params = CdfParams {
        n: n as u32,
        groups_x: g.0,
        lift: p.beta,
        gain: p.gain,
        ..Default::default()
    };
    let bind = vec![
        (cdf::WEIGHTS, wbufs[0].clone()),
        (cdf::OUT, q[0].clone()),
        (cdf::ORDER, order.clone()),
    ];
    batch.dispatch(Kernel::CapInOrder, &params, bind, g);
    let qcdf = record_cdf(ctx, &mut batch, &chunks, &q, &stats, "sample.inclusion")?;
    let _held = batch.submit_held();

    let mut params = SampleParams {
        n: n as u32,
        draws: u32::try_from(m).expect("validated"),
        levels: u32::try_from(qcdf.levels()).expect("at most 4"),
        draw: DRAW_SYSTEMATIC,
        ..Default::default()
    };
    for (l, &len) in qcdf.lens.iter().enumerate() {
        params.len[l] = u32::try_from(len).expect("fits");
    }
    let mut kept = draw_and_sort(ctx, &chunks, &qcdf, params, request.seed, Some(&order))?;
    let sample = finish(&mut kept, &v, &p, m);
    let on_gpu = upload_indices(ctx, &sample.indices);
    Ok((sample, on_gpu))
}

/// 0..n on the GPU: the input order, for a caller without a spatial one.
fn identity_order(ctx: &GpuContext, n: usize) -> Slice {
    let ids: Vec<u32> = (0..n as u32).collect();
    let b = owned(&ctx.device, "sample.order", n as u64 * 4);
    ctx.queue.write_buffer(&b, 0, bytemuck::cast_slice(&ids));
    Slice::head(&b, n as u64 * 4)
}
