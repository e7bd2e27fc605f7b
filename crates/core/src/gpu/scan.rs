//! Host side of prefix_sum.wgsl: an exclusive scan of u32 in place, recursing on the block
//! sums (TILE = 2048 elements per workgroup, so 2^32 elements need three levels).

use super::buffers::{Slice, STORAGE};
use super::context::GpuContext;
use super::dispatch::{grid, Batch};
use pcresample_shaders::consts::TILE;
use pcresample_shaders::layout::ScanParams;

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
