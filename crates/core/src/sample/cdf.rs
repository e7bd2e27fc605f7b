//! The sampler's CDF on the GPU over the chunks of a [`ChunkPlan`]: the general scan's
//! hierarchical mode (`gscan_local` in scan.wgsl), level 0 in chunks and the levels above
//! in one buffer each.

use crate::error::Result;
use crate::gpu::buffers::Slice;
use crate::gpu::chunks::ChunkPlan;
use crate::gpu::dispatch::Batch;
use crate::gpu::scan::{record_hierarchical_scan, ScanElement, ScanLevels, ScanOptions, MAX_LEVELS};
use crate::gpu::GpuContext;
use pcresample_shaders::bind::sample;

/// A hierarchical CDF on the GPU: level 0 in chunks, the levels above in one buffer each.
pub(crate) struct GpuCdf {
    /// Level 0, one slice per chunk.
    pub(crate) chunks: Vec<Slice>,
    /// Levels 1 and up.
    pub(crate) upper: Vec<Slice>,
    /// Elements of every level (level 0: all chunks).
    pub(crate) lens: Vec<u64>,
}

impl GpuCdf {
    /// Levels in all.
    pub(crate) fn levels(&self) -> usize {
        self.lens.len()
    }

    /// The 4-byte slice holding the total weight (the top tile's last value).
    pub(crate) fn total_slice(&self) -> Slice {
        let len = *self.lens.last().expect("one level");
        match self.upper.last() {
            Some(top) => Slice::range(&top.buffer, (len - 1) * 4, 4),
            None => Slice::range(&self.chunks[0].buffer, (len - 1) * 4, 4),
        }
    }

    /// The level bindings of sample.wgsl (`cdf0` to `cdf3`): level 0 = `chunk`, then the
    /// upper levels (unused slots repeat level 0).
    pub(crate) fn bindings(&self, chunk: usize) -> Vec<(u32, Slice)> {
        let slots = [sample::CDF0, sample::CDF1, sample::CDF2, sample::CDF3];
        debug_assert_eq!(slots.len(), MAX_LEVELS);
        slots
            .iter()
            .enumerate()
            .map(|(l, &slot)| {
                let s = if l == 0 {
                    &self.chunks[chunk]
                } else {
                    self.upper.get(l - 1).unwrap_or(&self.chunks[chunk])
                };
                (slot, s.clone())
            })
            .collect()
    }
}

/// Records the CDF of the chunked `weights`: the general scan's hierarchical mode (f32,
/// inclusive, portable, so the CPU mirror [`super::cpu::build_cdf`] matches it bit for
/// bit), level 0 into chunk buffers under `label` and validating the weights into `stats`.
pub(crate) fn record_cdf(
    ctx: &GpuContext,
    batch: &mut Batch<'_>,
    plan: &ChunkPlan,
    weights: &[Slice],
    stats: &Slice,
    label: &str,
) -> Result<GpuCdf> {
    let chunks = plan.buffers(ctx, &format!("{label}.cdf0"), 4);
    let bufs = plan.scan_buffers(weights, &chunks);
    let options = ScanOptions {
        inclusive: true,
        portable: true,
        chunk_elements: None,
    };
    let ScanLevels { upper, lens } =
        record_hierarchical_scan(ctx, batch, bufs, ScanElement::F32, options, Some(stats), label)?;
    Ok(GpuCdf { chunks, upper, lens })
}
