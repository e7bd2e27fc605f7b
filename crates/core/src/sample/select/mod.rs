//! Host side of radix_select.wgsl: the M smallest of N u32 keys (chunked like the weights)
//! with their global indices, then a radix sort of only those M pairs. Replaces sorting all
//! N keys in the key-based samplers (distinct, top, uniform): 32 / SELECT_BITS histogram
//! passes, one count pass and one compaction pass over N, and a sort over M.
//! Mirror: [`cpu::select_smallest`].

use crate::gpu::chunks::ChunkPlan;
use pcresample_shaders::bind::radix_select;
use pcresample_shaders::Kernel;
pub mod cpu;

use crate::error::{Error, Result};
use crate::gpu::buffers::{Slice, STORAGE};
use crate::gpu::dispatch::{grid, Batch};
use crate::gpu::readback::read_slices;
use crate::gpu::scan::exclusive_scan;
use crate::gpu::sort::radix_sort;
use crate::gpu::GpuContext;
use pcresample_shaders::consts::{SELECT_BITS, TILE};
use pcresample_shaders::layout::{SelectParams, SelectState};

const BINS: u64 = 1 << SELECT_BITS;
const ROUNDS: u32 = u32::BITS / SELECT_BITS;

/// Records the selection of the `m` smallest keys of the chunked `keys` (ties: lower global
/// index first) and their rank-order sort. Returns the slice of the `m` sorted indices.
pub(crate) fn record_select(
    ctx: &GpuContext,
    batch: &mut Batch<'_>,
    plan: &ChunkPlan,
    keys: &[Slice],
    m: u64,
) -> Result<Slice> {
    let cap = ctx.max_binding();
    if m * 4 > cap {
        return Err(Error::TooLarge(format!(
            "a distinct sample of {m} points: the selected keys exceed one binding ({} MiB)",
            cap >> 20
        )));
    }
    let pool = |label: &str, bytes: u64| Slice::head(&ctx.pool.get(&ctx.device, label, bytes, STORAGE, cap), bytes);
    let hist = pool("select.hist", u64::from(ROUNDS) * BINS * 4);
    let state = pool("select.state", 16);
    let tiles = plan.tiles();
    let counts = pool("select.counts", (2 * tiles + 1) * 4);
    let out_keys = pool("select.keys", m * 4);
    let out_vals = pool("select.vals", m * 4);
    let start = SelectState {
        rank: u32::try_from(m - 1).expect("m >= 1 fits u32"),
        ..Default::default()
    };
    ctx.queue.write_buffer(&state.buffer, 0, bytemuck::bytes_of(&start));
    batch.clear(hist.clone());
    batch.clear(counts.clone());
    let params = |c: usize, round: u32| {
        let (base, len) = plan.range(c);
        SelectParams {
            n: u32::try_from(len).expect("a chunk fits one binding"),
            groups_x: grid(len, u64::from(TILE)).0,
            base: u32::try_from(base).expect("indices fit u32"),
            tile_base: plan.tile_base(c),
            tiles: u32::try_from(tiles).expect("tiles fit u32"),
            shift: u32::BITS - SELECT_BITS * (round + 1),
            count: u32::try_from(m).expect("m fits u32"),
            round,
        }
    };
    let chunk_groups = |c: usize| grid(plan.range(c).1, u64::from(TILE));
    for round in 0..ROUNDS {
        for (c, k) in keys.iter().enumerate() {
            let bind = vec![
                (radix_select::KEYS, k.clone()),
                (radix_select::HIST, hist.clone()),
                (radix_select::STATE, state.clone()),
            ];
            batch.dispatch(Kernel::SelectHistogram, &params(c, round), bind, chunk_groups(c));
        }
        let bind = vec![(radix_select::HIST, hist.clone()), (radix_select::STATE, state.clone())];
        batch.dispatch(Kernel::SelectPick, &params(0, round), bind, (1, 1));
    }
    for (c, k) in keys.iter().enumerate() {
        let bind = vec![
            (radix_select::KEYS, k.clone()),
            (radix_select::STATE, state.clone()),
            (radix_select::COUNTS, counts.clone()),
        ];
        batch.dispatch(Kernel::SelectCount, &params(c, 0), bind, chunk_groups(c));
    }
    exclusive_scan(ctx, batch, &counts, 2 * tiles + 1);
    for (c, k) in keys.iter().enumerate() {
        let bind = vec![
            (radix_select::KEYS, k.clone()),
            (radix_select::STATE, state.clone()),
            (radix_select::COUNTS, counts.clone()),
            (radix_select::OUT_KEYS, out_keys.clone()),
            (radix_select::OUT_VALS, out_vals.clone()),
        ];
        batch.dispatch(Kernel::SelectScatter, &params(c, 0), bind, chunk_groups(c));
    }
    let (_, order) = radix_sort(ctx, batch, out_keys, out_vals, m, 32);
    Ok(Slice::head(&order.buffer, m * 4))
}

/// The `m` smallest keys' indices in (key, index) order, on the GPU, keys given on the host
/// in chunks of `chunk` keys (for tests; mirror: [`cpu::select_smallest`]).
pub fn select_smallest_gpu(ctx: &GpuContext, keys: &[u32], m: usize, chunk: Option<usize>) -> Result<Vec<u32>> {
    if m == 0 || keys.is_empty() {
        return Ok(Vec::new());
    }
    let m = m.min(keys.len());
    let plan = ChunkPlan::new(ctx, keys.len() as u64, chunk);
    let floats: &[f32] = bytemuck::cast_slice(keys);
    let bufs = plan.upload(ctx, "stages.select", floats);
    let mut batch = Batch::new(ctx);
    let order = record_select(ctx, &mut batch, &plan, &bufs, m as u64)?;
    let _in_flight = batch.submit_held();
    Ok(bytemuck::pod_collect_to_vec(&read_slices(ctx, &[order])?[0]))
}
