//! Inputs larger than one storage binding: the per-point arrays (weights, level 0 of the
//! CDF, keys) live in chunks of whole tiles, one buffer each, and every per-point kernel
//! runs once per chunk with the chunk's global `base` index and first tile `tile_base`.
//! Tiles never straddle chunks, so the level-0 tile totals of all chunks form one array
//! (level 1 of the CDF, 4 bytes per 2048 points) and everything above level 0 is
//! unchunked. The sampler's CDF (`sample::cdf`) and select run over such chunks.

use crate::gpu::buffers::{Slice, STORAGE};
use crate::gpu::scan::ScanBuffers;
use crate::gpu::GpuContext;
use pcresample_shaders::consts::TILE;

/// How `n` points are split into chunks.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct ChunkPlan {
    /// Points in all.
    pub(crate) n: u64,
    /// Points per chunk (a multiple of TILE; the last chunk may hold fewer).
    pub(crate) size: u64,
}

impl ChunkPlan {
    /// The general scan's view of `input` chunks of this plan scanned into `output` chunks.
    pub(crate) fn scan_buffers<'a>(&self, input: &'a [Slice], output: &'a [Slice]) -> ScanBuffers<'a> {
        ScanBuffers {
            input,
            output,
            chunk: self.size,
            n: self.n,
            in_place: false,
        }
    }

    /// Chunks of at most `requested` points (rounded down to whole tiles, at least one tile),
    /// and never more than one binding of f32 holds.
    pub(crate) fn new(ctx: &GpuContext, n: u64, requested: Option<usize>) -> Self {
        let tile = u64::from(TILE);
        let binding = (ctx.max_binding() / 4 / tile).max(1) * tile;
        let size = requested
            .map_or(binding, |r| (r as u64 / tile).max(1) * tile)
            .min(binding);
        Self { n, size }
    }

    /// Number of chunks (at least one).
    pub(crate) fn count(&self) -> usize {
        usize::try_from(self.n.div_ceil(self.size).max(1)).expect("chunk count fits")
    }

    /// (first point, points) of chunk `c`.
    pub(crate) fn range(&self, c: usize) -> (u64, u64) {
        let start = c as u64 * self.size;
        (start, self.size.min(self.n - start))
    }

    /// Global tile of chunk `c`'s first tile.
    pub(crate) fn tile_base(&self, c: usize) -> u32 {
        u32::try_from(c as u64 * self.size / u64::from(TILE)).expect("tiles fit u32")
    }

    /// Tiles of all chunks.
    pub(crate) fn tiles(&self) -> u64 {
        self.n.div_ceil(u64::from(TILE)).max(1)
    }

    /// One pooled buffer per chunk (`{label}.{c}`), `bytes_per` bytes per point.
    pub(crate) fn buffers(&self, ctx: &GpuContext, label: &str, bytes_per: u64) -> Vec<Slice> {
        (0..self.count())
            .map(|c| {
                let bytes = self.range(c).1 * bytes_per;
                let b = ctx
                    .pool
                    .get(&ctx.device, &format!("{label}.{c}"), bytes, STORAGE, ctx.max_binding());
                Slice::head(&b, bytes)
            })
            .collect()
    }

    /// Uploads `data` into chunk buffers labelled `label`.
    pub(crate) fn upload(&self, ctx: &GpuContext, label: &str, data: &[f32]) -> Vec<Slice> {
        let bufs = self.buffers(ctx, label, 4);
        for (c, b) in bufs.iter().enumerate() {
            let (start, len) = self.range(c);
            let (s, l) = (to_usize(start), to_usize(len));
            if l > 0 {
                ctx.queue
                    .write_buffer(&b.buffer, 0, bytemuck::cast_slice(&data[s..s + l]));
            }
        }
        bufs
    }
}

fn to_usize(v: u64) -> usize {
    usize::try_from(v).expect("fits usize")
}
