//! Host side of the scans. prefix_sum.wgsl: an exclusive scan of u32 in place, recursing on
//! the block sums (TILE = 2048 elements per workgroup, so 2^32 elements need three levels),
//! used by the radix sort and the graph. scan.wgsl / scan_subgroup.wgsl: the general scan
//! ([`record_scan`]): u32 or f32, inclusive or exclusive, over chunked buffers, with a
//! subgroup fast path where the device has subgroups (forced off by
//! [`ScanOptions::portable`]). CPU mirror: `sample::prefix_sum`.

use super::buffers::{Slice, STORAGE};
use super::context::GpuContext;
use super::dispatch::{grid, Batch};
use pcresample_shaders::consts::TILE;
use pcresample_shaders::layout::{ScanParams, ScanTileParams};

/// Records an exclusive scan of the first `n` u32 of `data`.
pub(crate) fn exclusive_scan(ctx: &GpuContext, batch: &mut Batch<'_>, data: &Slice, n: u64) {
    scan_level(ctx, batch, data, n, 0);
}

fn scan_level(ctx: &GpuContext, batch: &mut Batch<'_>, data: &Slice, n: u64, depth: usize) {
    if n == 0 {
        return;
    }
    let blocks = n.div_ceil(u64::from(TILE));
    let sums = Slice::head(
        &ctx.pool.get(
            &ctx.device,
            &format!("scan.sums.{depth}"),
            blocks * 4,
            STORAGE,
            ctx.max_binding(),
        ),
        blocks * 4,
    );
    let groups = grid(n, u64::from(TILE));
    let params = ScanParams {
        n: u32::try_from(n).expect("scan length fits u32"),
        groups_x: groups.0,
        ..Default::default()
    };
    if blocks == 1 {
        batch.clear(Slice::head(&sums.buffer, 4));
    } else {
        batch.dispatch(
            "scan_reduce",
            &params,
            vec![(1, data.clone()), (2, sums.clone())],
            groups,
        );
        scan_level(ctx, batch, &sums, blocks, depth + 1);
    }
    batch.dispatch("scan_apply", &params, vec![(1, data.clone()), (2, sums)], groups);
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
#[derive(Clone, Copy)]
pub(crate) struct ScanBuffers<'a> {
    pub(crate) input: &'a [Slice],
    pub(crate) output: &'a [Slice],
    pub(crate) chunk: u64,
    pub(crate) n: u64,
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
        };
        record_scan_level(ctx, batch, level, element, exclusive, depth + 1);
    }
    for (c, (inp, out)) in input.iter().zip(output).enumerate() {
        let (p, g) = params(c);
        let bind = vec![(1, inp.clone()), (2, out.clone()), (3, offsets.clone())];
        batch.dispatch(apply, &p, bind, g);
    }
}
