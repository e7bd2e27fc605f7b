//! One-shot wrappers around single GPU stages (upload, run, read back): for the tests that
//! compare each kernel with its CPU mirror, and for callers who want just one stage.

use super::buffers::{Slice, STORAGE};
use super::context::GpuContext;
use super::dispatch::Batch;
use super::readback::read_slices;
use super::scan::{exclusive_scan, record_hierarchical_scan, record_scan, ScanElement, ScanOptions};
use super::sort::radix_sort;
use crate::error::Result;

fn upload(ctx: &GpuContext, label: &str, data: &[u32]) -> Slice {
    let bytes = (data.len() as u64 * 4).max(4);
    let b = ctx.pool.get(&ctx.device, label, bytes, STORAGE, ctx.max_binding());
    if !data.is_empty() {
        ctx.queue.write_buffer(&b, 0, bytemuck::cast_slice(data));
    }
    Slice::head(&b, bytes)
}

/// Exclusive prefix sum of u32 (wrapping) on the GPU. Mirror: `cpu::exclusive_scan`.
pub fn exclusive_scan_u32(ctx: &GpuContext, data: &[u32]) -> Result<Vec<u32>> {
    if data.is_empty() {
        return Ok(Vec::new());
    }
    let s = upload(ctx, "stages.scan", data);
    let mut batch = Batch::new(ctx);
    exclusive_scan(ctx, &mut batch, &s, data.len() as u64);
    batch.submit();
    let out = read_slices(ctx, &[Slice::head(&s.buffer, data.len() as u64 * 4)])?;
    Ok(bytemuck::pod_collect_to_vec(&out[0]))
}

/// Stable sort of (key, value) pairs by the low `bits` bits of the keys, on the GPU.
pub fn radix_sort_u32(ctx: &GpuContext, keys: &[u32], vals: &[u32], bits: u32) -> Result<(Vec<u32>, Vec<u32>)> {
    assert_eq!(keys.len(), vals.len(), "one value per key");
    let k = upload(ctx, "stages.keys", keys);
    let v = upload(ctx, "stages.vals", vals);
    let mut batch = Batch::new(ctx);
    let (sk, sv) = radix_sort(ctx, &mut batch, k, v, keys.len() as u64, bits);
    batch.submit();
    let n = keys.len() as u64 * 4;
    let out = read_slices(ctx, &[Slice::head(&sk.buffer, n), Slice::head(&sv.buffer, n)])?;
    Ok((
        bytemuck::pod_collect_to_vec(&out[0]),
        bytemuck::pod_collect_to_vec(&out[1]),
    ))
}

/// The general scan of u32 (wrapping) on the GPU, chunked past one binding.
/// Mirror: `gpu::scan::cpu::scan_u32`.
pub fn scan_u32(ctx: &GpuContext, data: &[u32], options: &ScanOptions) -> Result<Vec<u32>> {
    scan_bits(ctx, data, ScanElement::U32, options)
}

/// The general scan of f32 on the GPU, chunked past one binding.
/// Mirror: `gpu::scan::cpu::scan_f32` (bit for bit on the portable path).
pub fn scan_f32(ctx: &GpuContext, data: &[f32], options: &ScanOptions) -> Result<Vec<f32>> {
    let bits: &[u32] = bytemuck::cast_slice(data);
    Ok(bytemuck::cast_vec(scan_bits(ctx, bits, ScanElement::F32, options)?))
}

/// `data` uploaded in chunks of `options.chunk_elements` (`label.in`) and output chunks
/// of the same sizes (`label.out`).
fn staged(
    ctx: &GpuContext,
    data: &[u32],
    options: &ScanOptions,
    label: &str,
) -> (crate::gpu::chunks::ChunkPlan, Vec<Slice>, Vec<Slice>) {
    let plan = crate::gpu::chunks::ChunkPlan::new(ctx, data.len() as u64, options.chunk_elements);
    let input = plan.upload(ctx, &format!("{label}.in"), bytemuck::cast_slice(data));
    let output = plan.buffers(ctx, &format!("{label}.out"), 4);
    (plan, input, output)
}

fn scan_bits(ctx: &GpuContext, data: &[u32], element: ScanElement, options: &ScanOptions) -> Result<Vec<u32>> {
    if data.is_empty() {
        return Ok(Vec::new());
    }
    let (plan, input, output) = staged(ctx, data, options, "stages.gscan");
    let mut batch = Batch::new(ctx);
    record_scan(ctx, &mut batch, plan.scan_buffers(&input, &output), element, *options);
    let _in_flight = batch.submit_held();
    let back = read_slices(ctx, &output)?;
    Ok(back
        .iter()
        .flat_map(|b| bytemuck::pod_collect_to_vec::<u8, u32>(b))
        .collect())
}

/// The general scan's hierarchical mode of u32 (wrapping) on the GPU, level 0 chunked
/// past one binding: every level read back. Mirror: `gpu::scan::cpu::hierarchical_scan_u32`.
pub fn hierarchical_scan_u32(ctx: &GpuContext, data: &[u32], options: &ScanOptions) -> Result<Vec<Vec<u32>>> {
    hierarchical_bits(ctx, data, ScanElement::U32, options)
}

/// The general scan's hierarchical mode of f32 on the GPU, level 0 chunked past one
/// binding: every level read back. Mirror: `gpu::scan::cpu::hierarchical_scan_f32` (bit
/// for bit).
pub fn hierarchical_scan_f32(ctx: &GpuContext, data: &[f32], options: &ScanOptions) -> Result<Vec<Vec<f32>>> {
    let bits: &[u32] = bytemuck::cast_slice(data);
    let levels = hierarchical_bits(ctx, bits, ScanElement::F32, options)?;
    Ok(levels.into_iter().map(bytemuck::cast_vec).collect())
}

fn hierarchical_bits(
    ctx: &GpuContext,
    data: &[u32],
    element: ScanElement,
    options: &ScanOptions,
) -> Result<Vec<Vec<u32>>> {
    if data.is_empty() {
        return Ok(vec![Vec::new()]);
    }
    let (plan, input, output) = staged(ctx, data, options, "stages.hscan");
    let mut batch = Batch::new(ctx);
    let bufs = plan.scan_buffers(&input, &output);
    let levels = record_hierarchical_scan(ctx, &mut batch, bufs, element, *options, None, "stages.hscan")?;
    let _in_flight = batch.submit_held();
    let mut slices = output.clone();
    slices.extend(
        levels
            .upper
            .iter()
            .zip(&levels.lens[1..])
            .map(|(l, &len)| Slice::head(&l.buffer, len * 4)),
    );
    let back = read_slices(ctx, &slices)?;
    let level0 = back[..output.len()]
        .iter()
        .flat_map(|b| bytemuck::pod_collect_to_vec::<u8, u32>(b))
        .collect();
    let mut out = vec![level0];
    out.extend(back[output.len()..].iter().map(|b| bytemuck::pod_collect_to_vec(b)));
    Ok(out)
}
