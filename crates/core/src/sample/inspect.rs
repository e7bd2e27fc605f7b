//! The CDF stage on its own, for tests and benchmarks: the levels read back (mirror:
//! [`super::cpu::build_cdf`]), and the wall times of the CDF and of the general scan
//! against a copy kernel over the same (chunked) buffers.

use super::cdf::record_cdf;
use crate::error::Result;
use crate::gpu::buffers::{Slice, STORAGE};
use crate::gpu::chunks::ChunkPlan;
use crate::gpu::dispatch::{grid_per_item, Batch};
use crate::gpu::readback::read_slices;
use crate::gpu::scan::{record_scan, ScanElement, ScanOptions};
use crate::gpu::GpuContext;
use pcresample_shaders::bind::cdf;
use pcresample_shaders::layout::CdfParams;
use pcresample_shaders::Kernel;
use std::sync::Arc;

fn stats(ctx: &GpuContext, label: &str) -> Slice {
    Slice::head(&ctx.pool.get(&ctx.device, label, 16, STORAGE, ctx.max_binding()), 16)
}

/// The hierarchical CDF of `weights` computed on the GPU, read back level by level (level
/// 0 joined across chunks).
pub fn cdf_levels_gpu(ctx: &Arc<GpuContext>, weights: &[f32]) -> Result<Vec<Vec<f32>>> {
    cdf_levels_gpu_chunked(ctx, weights, None)
}

/// [`cdf_levels_gpu`] with level 0 in chunks of `chunk_points` (None: one binding's worth).
pub fn cdf_levels_gpu_chunked(
    ctx: &Arc<GpuContext>,
    weights: &[f32],
    chunk_points: Option<usize>,
) -> Result<Vec<Vec<f32>>> {
    if weights.is_empty() {
        return Ok(vec![Vec::new()]);
    }
    let plan = ChunkPlan::new(ctx, weights.len() as u64, chunk_points);
    let wbufs = plan.upload(ctx, "stages.weights", weights);
    let st = stats(ctx, "stages.stats");
    let mut batch = Batch::new(ctx);
    let cdf = record_cdf(ctx, &mut batch, &plan, &wbufs, &st, "stages")?;
    let _in_flight = batch.submit_held();
    let mut slices: Vec<Slice> = (0..plan.count())
        .map(|c| Slice::head(&cdf.chunks[c].buffer, plan.range(c).1 * 4))
        .collect();
    slices.extend(
        cdf.upper
            .iter()
            .zip(&cdf.lens[1..])
            .map(|(l, &len)| Slice::head(&l.buffer, len * 4)),
    );
    let back = read_slices(ctx, &slices)?;
    let mut level0: Vec<f32> = Vec::with_capacity(weights.len());
    for b in &back[..plan.count()] {
        level0.extend_from_slice(&bytemuck::pod_collect_to_vec::<u8, f32>(b));
    }
    let mut levels = vec![level0];
    levels.extend(back[plan.count()..].iter().map(|b| bytemuck::pod_collect_to_vec(b)));
    Ok(levels)
}

/// Best wall times (seconds, after a device wait) of the scans of one buffer and of a
/// copy kernel over the same buffer.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScanTimes {
    /// The hierarchical CDF (every level, with validation).
    pub cdf: f64,
    /// The general scan (f32, inclusive), portable kernels.
    pub scan_portable: f64,
    /// The general scan on the subgroup path, where the device has subgroups.
    pub scan_subgroup: Option<f64>,
    /// `copy_f32`: one read and one write of every element.
    pub copy: f64,
}

fn best(repeat: usize, ctx: &GpuContext, f: &mut dyn FnMut(&mut Batch<'_>) -> Result<()>) -> Result<f64> {
    let mut best = f64::INFINITY;
    for _ in 0..repeat.max(1) {
        let t = std::time::Instant::now();
        let mut batch = Batch::new(ctx);
        f(&mut batch)?;
        let held = batch.submit_held();
        ctx.wait()?;
        drop(held);
        best = best.min(t.elapsed().as_secs_f64());
    }
    Ok(best)
}

/// Benchmark helper: [`ScanTimes`] of `n` f32 over `repeat` runs. Inputs past one binding
/// are chunked for every kernel.
pub fn time_scans(ctx: &Arc<GpuContext>, n: usize, repeat: usize) -> Result<ScanTimes> {
    let plan = ChunkPlan::new(ctx, n as u64, None);
    let w: Vec<f32> = (0..n).map(|i| ((i % 7) + 1) as f32).collect();
    let wbufs = plan.upload(ctx, "bench.weights", &w);
    drop(w);
    let outs = plan.buffers(ctx, "bench.copy", 4);
    let st = stats(ctx, "bench.stats");
    ctx.wait()?;
    let cdf = best(repeat, ctx, &mut |batch| {
        record_cdf(ctx, batch, &plan, &wbufs, &st, "bench").map(|_| ())
    })?;
    let scan = |portable: bool| {
        best(repeat, ctx, &mut |batch| {
            let bufs = plan.scan_buffers(&wbufs, &outs);
            let options = ScanOptions {
                inclusive: true,
                portable,
                chunk_elements: None,
            };
            record_scan(ctx, batch, bufs, ScanElement::F32, options);
            Ok(())
        })
    };
    let scan_portable = scan(true)?;
    let scan_subgroup = if ctx.has_subgroups() { Some(scan(false)?) } else { None };
    let copy = best(repeat, ctx, &mut |batch| {
        for (c, (w, o)) in wbufs.iter().zip(&outs).enumerate() {
            let len = plan.range(c).1;
            let p = CdfParams {
                n: u32::try_from(len).expect("a chunk fits"),
                groups_x: grid_per_item(len).0,
                ..Default::default()
            };
            batch.dispatch(
                Kernel::CopyF32,
                &p,
                vec![(cdf::WEIGHTS, w.clone()), (cdf::OUT, o.clone())],
                grid_per_item(len),
            );
        }
        Ok(())
    })?;
    Ok(ScanTimes {
        cdf,
        scan_portable,
        scan_subgroup,
        copy,
    })
}
