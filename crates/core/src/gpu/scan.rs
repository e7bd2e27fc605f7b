//! Host side of the general scan (scan.wgsl / scan_subgroup.wgsl, [`record_scan`]): u32 or
//! f32, inclusive or exclusive, out of place over chunked buffers or in place over one,
//! recursing on the tile totals (TILE = 2048 elements per workgroup, so 2^32 elements need
//! three levels), with a subgroup fast path where the device has subgroups (forced off by
//! [`ScanOptions::portable`]). [`exclusive_scan`] (in place, u32) serves the radix sort and
//! the graph. CPU mirror: `sample::prefix_sum` (and `cpu::exclusive_scan` for u32).

use super::buffers::{Slice, STORAGE};
use super::context::GpuContext;
use super::dispatch::{grid, Batch};
use pcresample_shaders::consts::TILE;
use pcresample_shaders::layout::ScanTileParams;

/// Records an exclusive scan of the first `n` u32 of `data`, in place (the radix sort's
/// digit counts, the graph's CSR offsets): the general scan, subgroup path where offered.
pub(crate) fn exclusive_scan(ctx: &GpuContext, batch: &mut Batch<'_>, data: &Slice, n: u64) {
    let chunk = [data.clone()];
    let bufs = ScanBuffers {
        input: &chunk,
        output: &chunk,
        chunk: n.max(1),
        n,
        in_place: true,
    };
    record_scan(ctx, batch, bufs, ScanElement::U32, ScanOptions::default());
}

/// Element type of the general scan.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ScanElement {
    /// u32, sums wrapping.
    U32,
    /// f32.
    F32,
}

/// How the general scan runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ScanOptions {
    /// Inclusive (element i adds itself) rather than exclusive.
    pub inclusive: bool,
    /// Use the portable kernels even where the device has subgroups.
    pub portable: bool,
    /// Elements per chunk (whole tiles) of the host wrappers' buffers; `None`: as many as
    /// one storage binding holds.
    pub chunk_elements: Option<usize>,
}

/// The chunked buffers of one general scan: `n` elements in `input` chunks of `chunk`
/// elements each (a multiple of TILE, but the last), results into `output` (same sizes).
/// `in_place`: `output` is `input` (then read and written through one binding).
#[derive(Clone, Copy)]
pub(crate) struct ScanBuffers<'a> {
    pub(crate) input: &'a [Slice],
    pub(crate) output: &'a [Slice],
    pub(crate) chunk: u64,
    pub(crate) n: u64,
    pub(crate) in_place: bool,
}

/// Records the general scan (scan.wgsl / scan_subgroup.wgsl): tile totals, their exclusive
/// scan (recursively), then each tile scanned with its offset. Reduce-then-scan: no
/// workgroup waits on another.
pub(crate) fn record_scan(
    ctx: &GpuContext,
    batch: &mut Batch<'_>,
    bufs: ScanBuffers<'_>,
    element: ScanElement,
    options: ScanOptions,
) {
    record_scan_level(ctx, batch, bufs, element, options, 0);
}

fn record_scan_level(
    ctx: &GpuContext,
    batch: &mut Batch<'_>,
    bufs: ScanBuffers<'_>,
    element: ScanElement,
    options: ScanOptions,
    depth: usize,
) {
    let ScanBuffers {
        input,
        output,
        chunk,
        n,
        in_place,
    } = bufs;
    if n == 0 {
        return;
    }
    let tile = u64::from(TILE);
    let tiles = n.div_ceil(tile);
    let (totals, apply) = if !options.portable && ctx.has_subgroups() {
        ("gscan_totals_sg", "gscan_apply_sg")
    } else {
        ("gscan_totals", "gscan_apply")
    };
    let pooled = |label: String, bytes: u64| {
        Slice::head(
            &ctx.pool.get(&ctx.device, &label, bytes, STORAGE, ctx.max_binding()),
            bytes,
        )
    };
    let params = |c: usize| {
        let start = c as u64 * chunk;
        let len = chunk.min(n - start);
        let g = grid(len, tile);
        let p = ScanTileParams {
            n: u32::try_from(len).expect("a chunk fits one binding"),
            groups_x: g.0,
            tile_base: u32::try_from(start / tile).expect("tiles fit u32"),
            is_f32: u32::from(element == ScanElement::F32),
            inclusive: u32::from(options.inclusive),
            in_place: u32::from(in_place),
            ..Default::default()
        };
        (p, g)
    };
    let offsets = pooled(format!("gscan.offsets.{depth}"), tiles * 4);
    if tiles == 1 {
        batch.clear(Slice::head(&offsets.buffer, 4));
    } else {
        let sums = pooled(format!("gscan.sums.{depth}"), tiles * 4);
        for (c, inp) in input.iter().enumerate() {
            let (p, g) = params(c);
            batch.dispatch(totals, &p, vec![(1, inp.clone()), (3, sums.clone())], g);
        }
        let exclusive = ScanOptions {
            inclusive: false,
            ..options
        };
        let single = [offsets.clone()];
        let level = ScanBuffers {
            input: &[sums],
            output: &single,
            chunk: tiles,
            n: tiles,
            in_place: false,
        };
        record_scan_level(ctx, batch, level, element, exclusive, depth + 1);
    }
    // In place, binding 1 is a stand-in: one buffer may not be bound twice when written.
    let stand_in = in_place.then(|| pooled("gscan.stand_in".to_owned(), 16));
    for (c, (inp, out)) in input.iter().zip(output).enumerate() {
        let (p, g) = params(c);
        let read = stand_in.as_ref().unwrap_or(inp).clone();
        let bind = vec![(1, read), (2, out.clone()), (3, offsets.clone())];
        batch.dispatch(apply, &p, bind, g);
    }
}
