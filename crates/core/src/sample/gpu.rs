//! Host side of cdf.wgsl and sample.wgsl: the hierarchical CDF and the draws on the GPU.
//! Reads back the weight statistics with the total (validation), then only what the
//! caller asked for: the M draws (iid, systematic: sorted on the GPU, runs counted here)
//! or the first M of the sorted keys (distinct, top, uniform).

#![allow(
    clippy::cast_possible_truncation,
    reason = "point indices are below 2^32: SampleRequest::validate checks n"
)]

use super::cpu::{apply_floor, floor_coefficients, runs};
use super::random::{random_u32, stream_key, streams, unit_open};
use super::{too_few_positive, Sample, SampleRequest, SamplerKind};
use crate::error::{invalid, Error, Result};
use crate::gpu::buffers::{Slice, STORAGE};
use crate::gpu::dispatch::{grid, grid_per_item, Batch};
use crate::gpu::readback::read_slices;
use crate::gpu::sort::radix_sort;
use crate::gpu::GpuContext;
use pcresample_shaders::consts::TILE;
use pcresample_shaders::layout::{CdfParams, SampleParams, WeightStats};
use std::sync::Arc;

/// Most CDF levels (2048^4 points).
const MAX_LEVELS: usize = 4;

/// A hierarchical CDF on the GPU.
pub(crate) struct GpuCdf {
    pub(crate) levels: Vec<Slice>,
    pub(crate) lens: Vec<u64>,
}

/// Records the CDF of the first `n` weights of `weights` (levels pooled under `label`).
pub(crate) fn record_cdf(
    ctx: &GpuContext,
    batch: &mut Batch<'_>,
    weights: &Slice,
    n: u64,
    stats: &Slice,
    label: &str,
) -> Result<GpuCdf> {
    let cap = ctx.max_binding();
    let mut levels = Vec::new();
    let mut lens = Vec::new();
    let mut input = weights.clone();
    let mut len = n;
    for level in 0..MAX_LEVELS {
        let bytes = len * 4;
        let cdf = Slice::head(
            &ctx.pool
                .get(&ctx.device, &format!("{label}.cdf{level}"), bytes, STORAGE, cap),
            bytes,
        );
        let tiles = len.div_ceil(u64::from(TILE)).max(1);
        let sums = Slice::head(
            &ctx.pool
                .get(&ctx.device, &format!("{label}.sums{level}"), tiles * 4, STORAGE, cap),
            tiles * 4,
        );
        let g = grid(len, u64::from(TILE));
        let params = CdfParams {
            n: u32::try_from(len).expect("checked by the caller"),
            groups_x: g.0,
            validate: u32::from(level == 0),
            ..Default::default()
        };
        batch.dispatch(
            "cdf_tiles",
            &params,
            vec![
                (1, input.clone()),
                (2, cdf.clone()),
                (3, sums.clone()),
                (4, stats.clone()),
            ],
            g,
        );
        levels.push(cdf);
        lens.push(len);
        if len <= u64::from(TILE) {
            return Ok(GpuCdf { levels, lens });
        }
        input = sums;
        len = tiles;
    }
    Err(Error::TooLarge(format!("{n} weights: at most 2048^4")))
}

/// Samples on the GPU; for the same seed, the CPU path ([`super::sample_cpu`]) draws the
/// same points.
pub fn sample_gpu(ctx: &Arc<GpuContext>, weights: &[f32], request: &SampleRequest) -> Result<Sample> {
    let n = weights.len();
    request.validate(n)?;
    let cap = ctx.max_binding();
    if (n as u64) * 4 > cap {
        return Err(Error::TooLarge(format!(
            "{n} weights: this device binds at most {} MiB per buffer; use the CPU path",
            cap >> 20
        )));
    }
    let kind = request.kind;
    let m = request.count;
    if n == 0 || m == 0 {
        super::check_weights(weights)?;
        return Ok(Sample::finish(Vec::new(), Vec::new(), weights, 0.0, 0));
    }
    let n64 = n as u64;
    let device = &ctx.device;
    let wbuf = Slice::head(&ctx.pool.get(device, "sample.weights", n64 * 4, STORAGE, cap), n64 * 4);
    let input: Vec<f32> = if kind == SamplerKind::Uniform {
        vec![1.0; n]
    } else {
        weights.to_vec()
    };
    ctx.queue.write_buffer(&wbuf.buffer, 0, bytemuck::cast_slice(&input));
    let stats = Slice::head(&ctx.pool.get(device, "sample.stats", 16, STORAGE, cap), 16);
    let none = WeightStats {
        first_bad: u32::MAX,
        ..Default::default()
    };
    ctx.queue.write_buffer(&stats.buffer, 0, bytemuck::bytes_of(&none));

    // The CDF of the weights, validation and the total in one round trip.
    let mut batch = Batch::new(ctx);
    let mut cdf = record_cdf(ctx, &mut batch, &wbuf, n64, &stats, "sample")?;
    batch.submit();
    let top = cdf.levels.last().expect("one level at least");
    let top_len = *cdf.lens.last().expect("one level");
    let back = read_slices(ctx, &[stats.clone(), Slice::range(&top.buffer, (top_len - 1) * 4, 4)])?;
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
    let positive = st.positive as usize;

    // The uniform floor: w' = w (1 - f) / S + f / N, then the CDF again.
    let mut w_host = input;
    let mut wslice = wbuf.clone();
    if request.uniform_floor > 0.0 && kind != SamplerKind::Top && kind != SamplerKind::Uniform {
        if total <= 0.0 {
            return Err(invalid(
                "weights",
                "all zero",
                "a uniform floor needs some positive weight",
            ));
        }
        let (scale, offset) = floor_coefficients(request.uniform_floor, total, n);
        let floored = Slice::head(&ctx.pool.get(device, "sample.floored", n64 * 4, STORAGE, cap), n64 * 4);
        let mut batch = Batch::new(ctx);
        let p = CdfParams {
            n: u32::try_from(n).expect("checked"),
            groups_x: grid_per_item(n64).0,
            scale,
            offset,
            ..Default::default()
        };
        batch.dispatch(
            "apply_floor",
            &p,
            vec![(1, wbuf.clone()), (5, floored.clone())],
            grid_per_item(n64),
        );
        cdf = record_cdf(ctx, &mut batch, &floored, n64, &stats, "sample.floor")?;
        batch.submit();
        w_host = apply_floor(&w_host, request.uniform_floor, total);
        wslice = floored;
    }
    let total64: f64 = w_host.iter().map(|&v| f64::from(v)).sum();
    let draws = u32::try_from(m).expect("validated");
    let mut params = SampleParams {
        n: u32::try_from(n).expect("checked"),
        draws,
        levels: u32::try_from(cdf.levels.len()).expect("at most 4"),
        ..Default::default()
    };
    for (l, &len) in cdf.lens.iter().enumerate() {
        params.len[l] = u32::try_from(len).expect("fits");
    }
    match kind {
        SamplerKind::Iid | SamplerKind::Systematic => {
            if total <= 0.0 {
                return Err(invalid("weights", "all zero", "nothing can be drawn"));
            }
            let drawn = Slice::head(
                &ctx.pool.get(device, "sample.drawn", u64::from(draws) * 4, STORAGE, cap),
                u64::from(draws) * 4,
            );
            let g = grid_per_item(u64::from(draws));
            params.groups_x = g.0;
            let entry = if kind == SamplerKind::Iid {
                let key = stream_key(request.seed, streams::IID);
                (params.key0, params.key1) = key;
                "draw_iid"
            } else {
                params.offset = unit_open(random_u32(stream_key(request.seed, streams::SYSTEMATIC), 0));
                "draw_systematic"
            };
            let mut bindings: Vec<(u32, Slice)> = (0..MAX_LEVELS)
                .map(|l| (l as u32 + 1, cdf.levels.get(l).unwrap_or(&cdf.levels[0]).clone()))
                .collect();
            bindings.push((5, drawn.clone()));
            let mut batch = Batch::new(ctx);
            batch.dispatch(entry, &params, bindings, g);
            let bits = u32::BITS - (n as u32).leading_zeros();
            // The payload is unused; it needs its own buffer (a pass writes keys and values).
            let payload = Slice::head(
                &ctx.pool
                    .get(device, "sample.payload", u64::from(draws) * 4, STORAGE, cap),
                u64::from(draws) * 4,
            );
            let (sorted, _) = radix_sort(ctx, &mut batch, drawn, payload, u64::from(draws), bits);
            batch.submit();
            let bytes = read_slices(ctx, &[Slice::head(&sorted.buffer, u64::from(draws) * 4)])?;
            let sorted: Vec<u32> = bytemuck::pod_collect_to_vec(&bytes[0]);
            let (idx, mult) = runs(&sorted);
            Ok(Sample::finish(idx, mult, &w_host, total64, m))
        }
        SamplerKind::Distinct | SamplerKind::Top | SamplerKind::Uniform => {
            let positive = if kind == SamplerKind::Distinct { positive } else { n };
            if m > positive {
                return Err(too_few_positive(m, positive));
            }
            let keys = Slice::head(&ctx.pool.get(device, "sample.keys", n64 * 4, STORAGE, cap), n64 * 4);
            let vals = Slice::head(&ctx.pool.get(device, "sample.vals", n64 * 4, STORAGE, cap), n64 * 4);
            let g = grid_per_item(n64);
            params.groups_x = g.0;
            params.mode = match kind {
                SamplerKind::Top => 1,
                SamplerKind::Uniform => 2,
                _ => 0,
            };
            (params.key0, params.key1) = stream_key(request.seed, streams::KEYS);
            let mut batch = Batch::new(ctx);
            batch.dispatch(
                "draw_keys",
                &params,
                vec![(6, wslice), (7, keys.clone()), (8, vals.clone())],
                g,
            );
            let (_, order) = radix_sort(ctx, &mut batch, keys, vals, n64, 32);
            batch.submit();
            let bytes = read_slices(ctx, &[Slice::head(&order.buffer, u64::from(draws) * 4)])?;
            let idx: Vec<u32> = bytemuck::pod_collect_to_vec(&bytes[0]);
            Ok(Sample::finish(idx, vec![1; m], &w_host, total64, m))
        }
    }
}

/// Benchmark helper: best wall time (after a device wait) of building the CDF of `n`
/// weights, and of `copy_f32` over the same buffer, over `repeat` runs.
pub fn time_cdf_and_copy(ctx: &Arc<GpuContext>, n: usize, repeat: usize) -> Result<(f64, f64)> {
    let cap = ctx.max_binding();
    let n64 = n as u64;
    if n64 * 4 > cap {
        return Err(Error::TooLarge(format!(
            "{n} elements exceed one binding ({} MiB)",
            cap >> 20
        )));
    }
    let device = &ctx.device;
    let wbuf = Slice::head(&ctx.pool.get(device, "bench.weights", n64 * 4, STORAGE, cap), n64 * 4);
    let out = Slice::head(&ctx.pool.get(device, "bench.copy", n64 * 4, STORAGE, cap), n64 * 4);
    let stats = Slice::head(&ctx.pool.get(device, "bench.stats", 16, STORAGE, cap), 16);
    let w: Vec<f32> = (0..n).map(|i| ((i % 7) + 1) as f32).collect();
    ctx.queue.write_buffer(&wbuf.buffer, 0, bytemuck::cast_slice(&w));
    ctx.wait()?;
    let mut best = (f64::INFINITY, f64::INFINITY);
    for _ in 0..repeat.max(1) {
        let t = std::time::Instant::now();
        let mut batch = Batch::new(ctx);
        record_cdf(ctx, &mut batch, &wbuf, n64, &stats, "bench")?;
        batch.submit();
        ctx.wait()?;
        best.0 = best.0.min(t.elapsed().as_secs_f64());
        let t = std::time::Instant::now();
        let mut batch = Batch::new(ctx);
        let p = CdfParams {
            n: u32::try_from(n).expect("checked"),
            groups_x: grid_per_item(n64).0,
            ..Default::default()
        };
        batch.dispatch(
            "copy_f32",
            &p,
            vec![(1, wbuf.clone()), (5, out.clone())],
            grid_per_item(n64),
        );
        batch.submit();
        ctx.wait()?;
        best.1 = best.1.min(t.elapsed().as_secs_f64());
    }
    Ok(best)
}

/// The hierarchical CDF of `weights` computed on the GPU, read back level by level
/// (mirror: `sample::cpu::build_cdf`; for tests and inspection).
pub fn cdf_levels_gpu(ctx: &Arc<GpuContext>, weights: &[f32]) -> Result<Vec<Vec<f32>>> {
    let cap = ctx.max_binding();
    let n64 = weights.len() as u64;
    let wbuf = Slice::head(
        &ctx.pool
            .get(&ctx.device, "stages.weights", (n64 * 4).max(4), STORAGE, cap),
        (n64 * 4).max(4),
    );
    ctx.queue.write_buffer(&wbuf.buffer, 0, bytemuck::cast_slice(weights));
    let stats = Slice::head(&ctx.pool.get(&ctx.device, "stages.stats", 16, STORAGE, cap), 16);
    let mut batch = Batch::new(ctx);
    let cdf = record_cdf(ctx, &mut batch, &wbuf, n64, &stats, "stages")?;
    batch.submit();
    let slices: Vec<Slice> = cdf
        .levels
        .iter()
        .zip(&cdf.lens)
        .map(|(l, &len)| Slice::head(&l.buffer, len * 4))
        .collect();
    Ok(read_slices(ctx, &slices)?
        .iter()
        .map(|b| bytemuck::pod_collect_to_vec(b))
        .collect())
}
