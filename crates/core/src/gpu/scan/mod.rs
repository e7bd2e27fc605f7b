//! Host side of the general scan (scan.wgsl / scan_subgroup.wgsl, `record_scan`): u32 or
//! f32, inclusive or exclusive, out of place over chunked buffers or in place over one,
//! recursing on the tile totals (TILE = 2048 elements per workgroup, so 2^32 elements need
//! three levels), with a subgroup fast path where the device has subgroups (forced off by
//! [`ScanOptions::portable`]). `exclusive_scan` (in place, u32) serves the radix sort and
//! the graph.
//!
//! The hierarchical mode (`record_hierarchical_scan`, what the sampler's CDF uses) stops
//! short of a global scan: one pass of `gscan_local` scans each tile on its own and writes
//! the tile totals, which are the next level's input, until one tile is left (at most
//! `MAX_LEVELS`). One read and one write per element, and an f32 value never resolves an
//! element against more than one tile's total. It can validate f32 input on the way.
//! CPU mirror: `gpu::scan::cpu` (and `cpu::exclusive_scan` for u32).

pub mod cpu;

use super::buffers::{Slice, STORAGE};
use super::context::GpuContext;
use super::dispatch::{grid, Batch};
use crate::error::{Error, Result};
use pcresample_shaders::bind::scan;
use pcresample_shaders::consts::TILE;
use pcresample_shaders::layout::ScanTileParams;
use pcresample_shaders::Kernel;

/// Most levels of the hierarchical mode (2048^4 elements).
pub(crate) const MAX_LEVELS: usize = 4;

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
        (Kernel::GscanTotalsSg, Kernel::GscanApplySg)
    } else {
        (Kernel::GscanTotals, Kernel::GscanApply)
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
            batch.dispatch(
                totals,
                &p,
                vec![(scan::SCAN_IN, inp.clone()), (scan::SCAN_SUMS, sums.clone())],
                g,
            );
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
        let bind = vec![
            (scan::SCAN_IN, read),
            (scan::SCAN_OUT, out.clone()),
            (scan::SCAN_SUMS, offsets.clone()),
        ];
        batch.dispatch(apply, &p, bind, g);
    }
}

/// The levels of a hierarchical scan. Level 0 is the caller's output chunks.
pub(crate) struct ScanLevels {
    /// Levels 1 and up, one buffer each: level l + 1 is the tile-local scan of level l's
    /// tile totals.
    pub(crate) upper: Vec<Slice>,
    /// Elements of every level (level 0: all chunks).
    pub(crate) lens: Vec<u64>,
}

/// Records the general scan's hierarchical mode (`gscan_local`, scan.wgsl): every tile of
/// the chunked input scanned on its own into `output` (inclusive or exclusive per
/// `options`), then the same over the tile totals, level by level (pooled under `label`),
/// until one tile is left. The kernel is portable only ([`ScanOptions::portable`] changes
/// nothing), so f32 results equal the CPU mirror bit for bit. With `validate_stats`
/// (f32 only) level 0 counts NaN, infinite and negative elements into that
/// [`WeightStats`](pcresample_shaders::layout::WeightStats) binding, which the caller
/// initialises, and scans them as 0. Out of place only.
pub(crate) fn record_hierarchical_scan(
    ctx: &GpuContext,
    batch: &mut Batch<'_>,
    bufs: ScanBuffers<'_>,
    element: ScanElement,
    options: ScanOptions,
    validate_stats: Option<&Slice>,
    label: &str,
) -> Result<ScanLevels> {
    let ScanBuffers {
        input,
        output,
        chunk,
        n,
        in_place,
    } = bufs;
    assert!(!in_place, "the hierarchical scan runs out of place");
    assert!(
        validate_stats.is_none() || element == ScanElement::F32,
        "only f32 input is validated"
    );
    let tile = u64::from(TILE);
    let mut lens = vec![n];
    while *lens.last().expect("level 0") > tile {
        let below = *lens.last().expect("level 0");
        lens.push(below.div_ceil(tile));
    }
    if lens.len() > MAX_LEVELS {
        return Err(Error::TooLarge(format!("{n} elements: at most 2048^{MAX_LEVELS}")));
    }
    let mut upper = Vec::new();
    if n == 0 {
        return Ok(ScanLevels { upper, lens });
    }
    let pooled = |label: String, len: u64| {
        Slice::head(
            &ctx.pool.get(&ctx.device, &label, len * 4, STORAGE, ctx.max_binding()),
            len * 4,
        )
    };
    // gscan_local binds the stats at every level; only a validating one touches them.
    let stats = validate_stats
        .cloned()
        .unwrap_or_else(|| pooled(format!("{label}.stats_unused"), 4)); // 16 bytes: one WeightStats
    let params = |len: u64, tile_base: u64, base: Option<u64>| {
        let g = grid(len, tile);
        let p = ScanTileParams {
            n: u32::try_from(len).expect("a chunk fits one binding"),
            groups_x: g.0,
            tile_base: u32::try_from(tile_base).expect("tiles fit u32"),
            is_f32: u32::from(element == ScanElement::F32),
            inclusive: u32::from(options.inclusive),
            validate: u32::from(base.is_some()),
            base: u32::try_from(base.unwrap_or(0)).expect("validated input has u32 indices"),
            ..Default::default()
        };
        (p, g)
    };
    let mut sums = pooled(format!("{label}.sums0"), n.div_ceil(tile));
    for (c, (inp, out)) in input.iter().zip(output).enumerate() {
        let start = c as u64 * chunk;
        let base = validate_stats.map(|_| start);
        let (p, g) = params(chunk.min(n - start), start / tile, base);
        let bind = vec![
            (scan::SCAN_IN, inp.clone()),
            (scan::SCAN_OUT, out.clone()),
            (scan::SCAN_SUMS, sums.clone()),
            (scan::SCAN_STATS, stats.clone()),
        ];
        batch.dispatch(Kernel::GscanLocal, &p, bind, g);
    }
    for (level, &len) in lens.iter().enumerate().skip(1) {
        let out = pooled(format!("{label}.level{level}"), len);
        let next = pooled(format!("{label}.sums{level}"), len.div_ceil(tile));
        let (p, g) = params(len, 0, None);
        let bind = vec![
            (scan::SCAN_IN, sums),
            (scan::SCAN_OUT, out.clone()),
            (scan::SCAN_SUMS, next.clone()),
            (scan::SCAN_STATS, stats.clone()),
        ];
        batch.dispatch(Kernel::GscanLocal, &p, bind, g);
        upper.push(out);
        sums = next;
    }
    Ok(ScanLevels { upper, lens })
}
