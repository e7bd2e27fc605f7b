//! Host side of cdf.wgsl, sample.wgsl and radix_select.wgsl: the hierarchical CDF (the
//! general scan's hierarchical mode, `sample::cdf`) and the draws on the
//! GPU, over per-point buffers chunked to fit the device's storage binding (see
//! `gpu::chunks`). Reads back the weight statistics with the total (validation), then
//! only what the caller asked for: the M draws (iid, systematic: sorted on the GPU, runs
//! counted here) or the M selected keys' indices in rank order (distinct, top, uniform: a
//! top-M radix select, then a sort of those M).

#![allow(
    clippy::cast_possible_truncation,
    reason = "point indices are below 2^32: SampleRequest::validate checks n"
)]

use super::cdf::{record_cdf, GpuCdf};
use super::cpu::{apply_floor, floor_coefficients, runs};
use super::random::streams;
use super::select::record_select;
use super::{too_few_positive, Sample, SampleRequest, SamplerKind};
use crate::error::{invalid, Error, Result};
use crate::gpu::buffers::{Slice, STORAGE};
use crate::gpu::chunks::ChunkPlan;
use crate::gpu::dispatch::{grid_per_item, Batch};
use crate::gpu::random::{random_u32, stream_key, unit_open};
use crate::gpu::readback::read_slices;
use crate::gpu::sort::radix_sort;
use crate::gpu::GpuContext;
use pcresample_shaders::bind::{cdf, sample};
use pcresample_shaders::consts::{DRAW_SYSTEMATIC, KEYS_DISTINCT, KEYS_TOP, KEYS_UNIFORM, KEYS_WITH_INDICES};
use pcresample_shaders::layout::{CdfParams, SampleParams, WeightStats};
use pcresample_shaders::Kernel;
use std::borrow::Cow;
use std::sync::Arc;

/// Options of the GPU sampler; the defaults are what production uses.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct GpuSampleOptions {
    /// Points per chunk of the per-point buffers (rounded down to whole tiles of 2048).
    /// `None`: as many as one storage binding holds. Lower it to exercise the chunking on
    /// small inputs.
    pub chunk_points: Option<usize>,
    /// Sort all N keys (the former path of distinct, top and uniform) instead of the top-M
    /// radix select; needs the keys in one chunk. For benchmarks and tests.
    pub full_sort: bool,
}

/// Samples on the GPU; for the same seed, the CPU path ([`super::sample_cpu`]) draws the
/// same points.
pub fn sample_gpu(ctx: &Arc<GpuContext>, weights: &[f32], request: &SampleRequest) -> Result<Sample> {
    sample_gpu_with(ctx, weights, request, &GpuSampleOptions::default())
}

pub(super) fn pooled(ctx: &GpuContext, label: &str, bytes: u64) -> Slice {
    Slice::head(
        &ctx.pool.get(&ctx.device, label, bytes, STORAGE, ctx.max_binding()),
        bytes,
    )
}

/// [`sample_gpu`] with explicit options.
pub fn sample_gpu_with(
    ctx: &Arc<GpuContext>,
    weights: &[f32],
    request: &SampleRequest,
    options: &GpuSampleOptions,
) -> Result<Sample> {
    Ok(sample_weights(ctx, None, weights, request, options)?.0)
}

/// Samples from weights already on the GPU, e.g. the scores of
/// [`crate::filter::gpu::final_scores_on_gpu`]: `buffer` holds `host.len()` f32 equal to
/// `host` (the caller's copy, for the reported probabilities and error messages; nothing
/// is uploaded; `None`: `host` is uploaded). Returns the sample and its indices left on the
/// GPU (M u32, in the order of [`Sample::indices`]), for a caller that keeps working there
/// (the viewer draws them). The same points as [`sample_gpu`] on `host`.
pub fn sample_gpu_resident(
    ctx: &Arc<GpuContext>,
    buffer: Option<&Arc<wgpu::Buffer>>,
    host: &[f32],
    request: &SampleRequest,
) -> Result<(Sample, Slice)> {
    let Some(buffer) = buffer else {
        return sample_weights(ctx, None, host, request, &GpuSampleOptions::default());
    };
    if buffer.size() < host.len() as u64 * 4 {
        return Err(invalid(
            "weights buffer",
            format!("{} bytes", buffer.size()),
            format!("at least {} bytes for {} weights", host.len() * 4, host.len()),
        ));
    }
    sample_weights(ctx, Some(buffer), host, request, &GpuSampleOptions::default())
}

/// [`sample_gpu_resident`] with the spatial order of the stratified sampler: `order` holds
/// `host.len()` u32, position -> point (the graph's [`crate::graph::gpu::GpuGraph::perm`]).
/// The other samplers ignore it. The same points as
/// [`super::stratified::sample_in_order`] on the CPU.
pub fn sample_gpu_in_order(
    ctx: &Arc<GpuContext>,
    buffer: Option<&Arc<wgpu::Buffer>>,
    host: &[f32],
    order: &Slice,
    request: &SampleRequest,
) -> Result<(Sample, Slice)> {
    if request.kind != SamplerKind::Stratified {
        return sample_gpu_resident(ctx, buffer, host, request);
    }
    if order.size < host.len() as u64 * 4 {
        return Err(invalid(
            "order buffer",
            format!("{} bytes", order.size),
            format!("at least {} bytes for {} points", host.len() * 4, host.len()),
        ));
    }
    super::stratified::gpu::sample(ctx, buffer, host, Some(order), request)
}

/// The sampler: `device` holds the weights when given (else `weights` is uploaded).
fn sample_weights(
    ctx: &Arc<GpuContext>,
    device: Option<&Arc<wgpu::Buffer>>,
    weights: &[f32],
    request: &SampleRequest,
    options: &GpuSampleOptions,
) -> Result<(Sample, Slice)> {
    let n = weights.len();
    request.validate(n)?;
    let kind = request.kind;
    if kind == SamplerKind::BlueNoise {
        return Err(super::needs_positions());
    }
    if kind == SamplerKind::Stratified {
        // Without an order: the input order.
        return super::stratified::gpu::sample(ctx, device, weights, None, request);
    }
    let m = request.count;
    if n == 0 || m == 0 {
        super::check_weights(weights)?;
        let empty = pooled(ctx, "sample.none", 16);
        return Ok((Sample::finish(Vec::new(), Vec::new(), weights, 0.0, 0, kind), empty));
    }
    let n64 = n as u64;
    let plan = ChunkPlan::new(ctx, n64, options.chunk_points);
    if options.full_sort && plan.count() > 1 {
        return Err(Error::TooLarge(format!(
            "{n} weights: the full sort needs all keys in one binding ({} chunks here)",
            plan.count()
        )));
    }
    let input: Cow<'_, [f32]> = if kind == SamplerKind::Uniform {
        // Drawn without the weights, but they are checked as on the CPU path.
        super::check_weights(weights)?;
        Cow::Owned(vec![1.0; n])
    } else {
        Cow::Borrowed(weights)
    };
    let wbufs = weight_slices(ctx, &plan, device.filter(|_| kind != SamplerKind::Uniform), &input);
    let stats = new_stats(ctx);

    // The CDF of the weights, validation and the total in one round trip.
    let mut batch = Batch::new(ctx);
    let mut cdf = record_cdf(ctx, &mut batch, &plan, &wbufs, &stats, "sample")?;
    // Buffers of submitted work are held until a readback has waited for the device.
    let mut in_flight = batch.submit_held();
    let (total, positive) = checked_total(ctx, &stats, &cdf, weights)?;

    // The uniform floor: w' = w (1 - f) / S + f / N, then the CDF again.
    let mut w_host = input;
    let mut wslices = wbufs;
    if request.uniform_floor > 0.0 && kind != SamplerKind::Top && kind != SamplerKind::Uniform {
        if total <= 0.0 {
            return Err(invalid(
                "weights",
                "all zero",
                "a uniform floor needs some positive weight",
            ));
        }
        let floored = floor_on_gpu(ctx, &plan, &wslices, &stats, request.uniform_floor, total)?;
        (cdf, in_flight, wslices) = (floored.cdf, floored.in_flight, floored.weights);
        w_host = Cow::Owned(apply_floor(&w_host, request.uniform_floor, total));
    }
    let total64: f64 = w_host.iter().map(|&v| f64::from(v)).sum();
    let draws = u32::try_from(m).expect("validated");
    let mut params = SampleParams {
        n: u32::try_from(n).expect("checked"),
        draws,
        levels: u32::try_from(cdf.levels()).expect("at most 4"),
        ..Default::default()
    };
    for (l, &len) in cdf.lens.iter().enumerate() {
        params.len[l] = u32::try_from(len).expect("fits");
    }
    if kind == SamplerKind::Systematic {
        params.draw = DRAW_SYSTEMATIC;
    }
    let idx = match kind {
        SamplerKind::Iid | SamplerKind::Systematic => {
            if total <= 0.0 {
                return Err(invalid("weights", "all zero", "nothing can be drawn"));
            }
            let sorted = draw_and_sort(ctx, &plan, &cdf, params, request.seed, None)?;
            let (idx, mult) = runs(&sorted);
            // The distinct indices are counted here; the GPU copy is uploaded (M u32).
            let on_gpu = upload_indices(ctx, &idx);
            return Ok((Sample::finish(idx, mult, &w_host, total64, m, kind), on_gpu));
        }
        SamplerKind::Stratified | SamplerKind::BlueNoise => {
            return Err(invalid(
                "sampler",
                kind,
                "is drawn by sample::stratified::gpu (a bug if seen)",
            ));
        }
        SamplerKind::Distinct | SamplerKind::Top | SamplerKind::Uniform => {
            // A uniform floor gives every point a positive weight.
            let floored = request.uniform_floor > 0.0;
            let positive = if kind == SamplerKind::Distinct && !floored {
                positive
            } else {
                n
            };
            if m > positive {
                return Err(too_few_positive(m, positive));
            }
            select_keys(ctx, &plan, &wslices, params, kind, request.seed, options.full_sort)?
        }
    };
    drop(in_flight);
    let (idx, on_gpu) = idx;
    Ok((Sample::finish(idx, vec![1; m], &w_host, total64, m, kind), on_gpu))
}

/// The weights chunk by chunk: slices of `device` when the weights are there already
/// (chunks start at whole tiles, 8 KiB apart, aligned for a storage binding), else `host`
/// uploaded.
pub(super) fn weight_slices(
    ctx: &GpuContext,
    plan: &ChunkPlan,
    device: Option<&Arc<wgpu::Buffer>>,
    host: &[f32],
) -> Vec<Slice> {
    match device {
        Some(buf) => (0..plan.count())
            .map(|c| {
                let (start, len) = plan.range(c);
                Slice::range(buf, start * 4, len * 4)
            })
            .collect(),
        None => plan.upload(ctx, "sample.weights", host),
    }
}

/// The distinct indices of iid and systematic draws (counted on the host) on the GPU.
pub(crate) fn upload_indices(ctx: &GpuContext, idx: &[u32]) -> Slice {
    let bytes = (idx.len() as u64 * 4).max(4);
    let on_gpu = pooled(ctx, "sample.indices", bytes);
    if !idx.is_empty() {
        ctx.queue.write_buffer(&on_gpu.buffer, 0, bytemuck::cast_slice(idx));
    }
    Slice::head(&on_gpu.buffer, bytes)
}

/// The weight statistics, cleared: no bad weight yet.
pub(super) fn new_stats(ctx: &GpuContext) -> Slice {
    let stats = pooled(ctx, "sample.stats", 16);
    let none = WeightStats {
        first_bad: u32::MAX,
        ..Default::default()
    };
    ctx.queue.write_buffer(&stats.buffer, 0, bytemuck::bytes_of(&none));
    stats
}

/// The one wait before the draws: the weights' statistics and total (the floor and the
/// errors need them). Fails on a NaN, infinite or negative weight (naming the first) and on
/// a total past f32's range; returns the total and the count of positive weights.
pub(super) fn checked_total(ctx: &GpuContext, stats: &Slice, cdf: &GpuCdf, weights: &[f32]) -> Result<(f32, usize)> {
    let back = read_slices(ctx, &[stats.clone(), cdf.total_slice()])?;
    let st: WeightStats = bytemuck::pod_read_unaligned(&back[0]);
    let total = f32::from_le_bytes([back[1][0], back[1][1], back[1][2], back[1][3]]);
    if st.bad > 0 {
        let i = st.first_bad as usize;
        return Err(invalid(
            "weights",
            format!("{} at index {i}", weights[i]),
            format!("{} weight(s) are NaN, infinite or negative", st.bad),
        ));
    }
    if !total.is_finite() {
        return Err(super::overflow());
    }
    Ok((total, st.positive as usize))
}

/// The floored weights on the GPU, their CDF, and the buffers of the submitted work.
struct Floored {
    weights: Vec<Slice>,
    cdf: GpuCdf,
    in_flight: Vec<Arc<wgpu::Buffer>>,
}

/// The uniform floor on the GPU: w' = w (1 - f) / S + f / N chunk by chunk, then the CDF
/// of w', submitted without a wait.
fn floor_on_gpu(
    ctx: &GpuContext,
    plan: &ChunkPlan,
    weights: &[Slice],
    stats: &Slice,
    floor: f32,
    total: f32,
) -> Result<Floored> {
    let n = usize::try_from(plan.n).expect("fits usize");
    let (scale, offset) = floor_coefficients(floor, total, n);
    let floored = plan.buffers(ctx, "sample.floored", 4);
    let mut batch = Batch::new(ctx);
    for (c, (w, f)) in weights.iter().zip(&floored).enumerate() {
        let len = plan.range(c).1;
        let p = CdfParams {
            n: u32::try_from(len).expect("a chunk fits"),
            groups_x: grid_per_item(len).0,
            scale,
            offset,
            ..Default::default()
        };
        let bind = vec![(cdf::WEIGHTS, w.clone()), (cdf::OUT, f.clone())];
        batch.dispatch(Kernel::ApplyFloor, &p, bind, grid_per_item(len));
    }
    let cdf = record_cdf(ctx, &mut batch, plan, &floored, stats, "sample.floor")?;
    Ok(Floored {
        weights: floored,
        cdf,
        in_flight: batch.submit_held(),
    })
}

/// iid and systematic (`params.draw`: DRAW_SYSTEMATIC): every draw's level-0 tile from the
/// upper levels, then the points chunk by chunk, then a sort of the M draws. With `order`
/// (stratified: the CDF is in that order) each draw is mapped to its point before the sort.
pub(super) fn draw_and_sort(
    ctx: &GpuContext,
    plan: &ChunkPlan,
    cdf: &GpuCdf,
    mut params: SampleParams,
    seed: u64,
    order: Option<&Slice>,
) -> Result<Vec<u32>> {
    let draws = u64::from(params.draws);
    if draws * 4 > ctx.max_binding() {
        return Err(Error::TooLarge(format!(
            "{draws} draws exceed one binding ({} MiB) of this device",
            ctx.max_binding() >> 20
        )));
    }
    let drawn = pooled(ctx, "sample.drawn", draws * 4);
    let tile_of = pooled(ctx, "sample.tile_of", draws * 4);
    let resid = pooled(ctx, "sample.resid", draws * 4);
    let g = grid_per_item(draws);
    params.groups_x = g.0;
    if params.draw == DRAW_SYSTEMATIC {
        params.offset = unit_open(random_u32(stream_key(seed, streams::SYSTEMATIC), 0));
    } else {
        (params.key0, params.key1) = stream_key(seed, streams::IID);
    }
    let mut batch = Batch::new(ctx);
    let mut bind = cdf.bindings(0);
    bind.extend([(sample::TILE_OF, tile_of.clone()), (sample::RESID, resid.clone())]);
    batch.dispatch(Kernel::DrawTiles, &params, bind, g);
    for c in 0..plan.count() {
        let (base, len) = plan.range(c);
        params.base = u32::try_from(base).expect("fits");
        params.tile_base = plan.tile_base(c);
        params.chunk_len = u32::try_from(len).expect("fits");
        let mut bind = cdf.bindings(c);
        bind.extend([
            (sample::DRAWN, drawn.clone()),
            (sample::TILE_OF, tile_of.clone()),
            (sample::RESID, resid.clone()),
        ]);
        batch.dispatch(Kernel::DrawPoints, &params, bind, g);
    }
    if let Some(order) = order {
        let bind = vec![(sample::DRAWN, drawn.clone()), (sample::ORDER, order.clone())];
        batch.dispatch(Kernel::MapDraws, &params, bind, g);
    }
    let bits = u32::BITS - params.n.leading_zeros();
    // The payload is unused; it needs its own buffer (a pass writes keys and values).
    let payload = pooled(ctx, "sample.payload", draws * 4);
    let (sorted, _) = radix_sort(ctx, &mut batch, drawn, payload, draws, bits);
    let _in_flight = batch.submit_held();
    let bytes = read_slices(ctx, &[Slice::head(&sorted.buffer, draws * 4)])?;
    Ok(bytemuck::pod_collect_to_vec(&bytes[0]))
}

/// distinct, top and uniform: a key per point, then the M smallest in rank order (read
/// back, and left on the GPU).
fn select_keys(
    ctx: &GpuContext,
    plan: &ChunkPlan,
    weights: &[Slice],
    mut params: SampleParams,
    kind: SamplerKind,
    seed: u64,
    full_sort: bool,
) -> Result<(Vec<u32>, Slice)> {
    let m = u64::from(params.draws);
    let keys = plan.buffers(ctx, "sample.keys", 4);
    let vals = if full_sort {
        pooled(ctx, "sample.vals", plan.n * 4)
    } else {
        pooled(ctx, "sample.vals_unused", 16)
    };
    params.mode = match kind {
        SamplerKind::Top => KEYS_TOP,
        SamplerKind::Uniform => KEYS_UNIFORM,
        _ => KEYS_DISTINCT,
    };
    params.keys_out = if full_sort { KEYS_WITH_INDICES } else { 0 };
    (params.key0, params.key1) = stream_key(seed, streams::KEYS);
    let mut batch = Batch::new(ctx);
    for (c, (w, k)) in weights.iter().zip(&keys).enumerate() {
        let (base, len) = plan.range(c);
        let g = grid_per_item(len);
        params.n = u32::try_from(len).expect("fits");
        params.groups_x = g.0;
        params.base = u32::try_from(base).expect("fits");
        let bind = vec![
            (sample::WEIGHTS, w.clone()),
            (sample::KEYS, k.clone()),
            (sample::VALS, vals.clone()),
        ];
        batch.dispatch(Kernel::DrawKeys, &params, bind, g);
    }
    let order = if full_sort {
        let (_, order) = radix_sort(ctx, &mut batch, keys[0].clone(), vals, plan.n, 32);
        Slice::head(&order.buffer, m * 4)
    } else {
        record_select(ctx, &mut batch, plan, &keys, m)?
    };
    let _in_flight = batch.submit_held();
    let bytes = read_slices(ctx, std::slice::from_ref(&order))?;
    Ok((bytemuck::pod_collect_to_vec(&bytes[0]), order))
}

/// Sets flag `bit` in `flags` (one u32 per point) for the points of the first `count`
/// entries of `indices` (u32 point indices, e.g. a sample's [`sample_gpu_resident`]
/// left on the GPU), without reading anything back: how a renderer marks a sample.
/// CPU mirror: [`super::cpu::mark`].
pub fn mark_on_gpu(ctx: &Arc<GpuContext>, flags: &Slice, indices: &Slice, count: u32, bit: u32) -> Result<()> {
    if u64::from(count) * 4 > indices.size {
        return Err(invalid(
            "mark",
            format!("{count} indices"),
            format!("at most {} in the given buffer", indices.size / 4),
        ));
    }
    if count == 0 {
        return Ok(());
    }
    let g = grid_per_item(u64::from(count));
    let params = SampleParams {
        draws: count,
        groups_x: g.0,
        mark_bit: bit,
        ..Default::default()
    };
    let mut batch = Batch::new(ctx);
    batch.dispatch(
        Kernel::MarkIndices,
        &params,
        vec![(sample::DRAWN, indices.clone()), (sample::MARKS, flags.clone())],
        g,
    );
    batch.submit();
    Ok(())
}

pub use super::inspect::{cdf_levels_gpu, cdf_levels_gpu_chunked, time_scans, ScanTimes};
