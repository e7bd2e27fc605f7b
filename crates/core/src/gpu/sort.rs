//! Host side of radix_sort.wgsl: an LSD radix sort of (key, value) u32 pairs, RADIX_BITS
//! per pass, stable, so equal keys keep their input (point-index) order.

use super::buffers::{Slice, STORAGE};
use super::context::GpuContext;
use super::dispatch::{grid, Batch};
use super::scan::exclusive_scan;
use pcresample_shaders::bind::radix_sort;
use pcresample_shaders::consts::{RADIX_BITS, TILE};
use pcresample_shaders::layout::SortParams;
use pcresample_shaders::Kernel;

/// Records a sort of the first `n` pairs by the low `bits` bits of the keys. Returns where
/// the sorted keys and values are (the inputs or the pooled ping-pong buffers).
pub(crate) fn radix_sort(
    ctx: &GpuContext,
    batch: &mut Batch<'_>,
    keys: Slice,
    vals: Slice,
    n: u64,
    bits: u32,
) -> (Slice, Slice) {
    let limit = ctx.max_binding();
    let bytes = n * 4;
    let keys_b = Slice::head(&ctx.pool.get(&ctx.device, "sort.keys", bytes, STORAGE, limit), bytes);
    let vals_b = Slice::head(&ctx.pool.get(&ctx.device, "sort.vals", bytes, STORAGE, limit), bytes);
    let tiles = n.div_ceil(u64::from(TILE)).max(1);
    let radix = 1u64 << RADIX_BITS;
    let counts = Slice::head(
        &ctx.pool
            .get(&ctx.device, "sort.counts", radix * tiles * 4, STORAGE, limit),
        radix * tiles * 4,
    );
    let groups = grid(n, u64::from(TILE));
    let (mut src, mut dst) = ((keys, vals), (keys_b, vals_b));
    for pass in 0..bits.div_ceil(RADIX_BITS) {
        let params = SortParams {
            n: u32::try_from(n).expect("sort length fits u32"),
            groups_x: groups.0,
            shift: pass * RADIX_BITS,
            tiles: u32::try_from(tiles).expect("tiles fit u32"),
        };
        batch.dispatch(
            Kernel::RadixCount,
            &params,
            vec![
                (radix_sort::KEYS_IN, src.0.clone()),
                (radix_sort::COUNTS, counts.clone()),
            ],
            groups,
        );
        exclusive_scan(ctx, batch, &counts, radix * tiles);
        batch.dispatch(
            Kernel::RadixScatter,
            &params,
            vec![
                (radix_sort::KEYS_IN, src.0.clone()),
                (radix_sort::VALS_IN, src.1.clone()),
                (radix_sort::COUNTS, counts.clone()),
                (radix_sort::KEYS_OUT, dst.0.clone()),
                (radix_sort::VALS_OUT, dst.1.clone()),
            ],
            groups,
        );
        std::mem::swap(&mut src, &mut dst);
    }
    src
}
