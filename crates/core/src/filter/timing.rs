//! Benchmark helpers of the filter stage: the sparse mat-vec's effective bandwidth against
//! a compute-shader copy moving the same number of bytes on the same device.
//!
//! Bytes of one mat-vec y = A x: the CSR offsets (4(n+1)), the edges (8 per edge), the
//! degrees, x, y and the output (4n each); a gathered x_j counts once (the cache's best
//! case, so the ratio is conservative). The copy reads and writes 4 bytes per element.

use super::ops::{self, Operator};
use crate::error::Result;
use crate::gpu::buffers::{Slice, STORAGE};
use crate::gpu::dispatch::{grid_per_item, Batch};
use crate::graph::gpu::GpuGraph;
use pcresample_shaders::bind::cdf;
use pcresample_shaders::layout::CdfParams;
use pcresample_shaders::Kernel;
use std::time::Instant;

/// Mat-vecs (and copies) per timed submit, so submit overhead does not dominate.
const PER_SUBMIT: usize = 8;

/// What [`time_matvec_and_copy`] measured (best of the repeats, seconds per operation).
#[derive(Debug, Clone, Copy)]
pub struct MatvecTiming {
    /// One mat-vec of one signal.
    pub matvec_s: f64,
    /// Bytes one mat-vec moves.
    pub matvec_bytes: u64,
    /// One copy.
    pub copy_s: f64,
    /// Bytes one copy moves.
    pub copy_bytes: u64,
}

impl MatvecTiming {
    /// Effective bandwidth of the mat-vec as a fraction of the copy's.
    pub fn ratio(&self) -> f64 {
        (self.matvec_bytes as f64 / self.matvec_s) / (self.copy_bytes as f64 / self.copy_s)
    }
}

/// Times the transition-matrix mat-vec of one coordinate and a copy of as many bytes.
pub fn time_matvec_and_copy(graph: &GpuGraph, repeat: usize) -> Result<MatvecTiming> {
    let ctx = graph.context();
    let n = u64::from(graph.n);
    let edges: u64 = graph.chunks.iter().map(|c| c.edges).sum();
    let matvec_bytes = 4 * (n + 1) + 8 * edges + 4 * 4 * n;
    let cap = ctx.max_binding();
    let elems = (matvec_bytes / 8).min(cap / 4).max(1);
    let src = ctx.pool.get(&ctx.device, "bench.copy.src", elems * 4, STORAGE, cap);
    let dst = ctx.pool.get(&ctx.device, "bench.copy.dst", elems * 4, STORAGE, cap);
    let mut clear = Batch::new(ctx);
    clear.clear(Slice::head(&src, elems * 4));
    clear.submit();
    ctx.wait()?;
    let p = CdfParams {
        n: u32::try_from(elems).unwrap_or(u32::MAX),
        groups_x: grid_per_item(elems).0,
        ..Default::default()
    };
    let mut best = (f64::INFINITY, f64::INFINITY);
    for _ in 0..repeat.max(1) {
        let t = Instant::now();
        ops::submit_matvecs(graph, Operator::Transition, PER_SUBMIT);
        ctx.wait()?;
        best.0 = best.0.min(t.elapsed().as_secs_f64() / PER_SUBMIT as f64);
        let t = Instant::now();
        let mut batch = Batch::new(ctx);
        for _ in 0..PER_SUBMIT {
            batch.dispatch(
                Kernel::CopyF32,
                &p,
                vec![
                    (cdf::WEIGHTS, Slice::head(&src, elems * 4)),
                    (cdf::OUT, Slice::head(&dst, elems * 4)),
                ],
                grid_per_item(elems),
            );
        }
        batch.submit();
        ctx.wait()?;
        best.1 = best.1.min(t.elapsed().as_secs_f64() / PER_SUBMIT as f64);
    }
    Ok(MatvecTiming {
        matvec_s: best.0,
        matvec_bytes,
        copy_s: best.1,
        copy_bytes: elems * 8,
    })
}
