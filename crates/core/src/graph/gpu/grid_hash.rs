//! The grid hash (grid_hash.wgsl): cell codes, a stable radix sort by code, the points
//! gathered into cell order, and the cell directory.

use super::{bytes_u32, head, out_buf};
use crate::gpu::buffers::{Slice, STORAGE};
use crate::gpu::context::GpuContext;
use crate::gpu::dispatch::{grid_per_item, Batch};
use crate::gpu::sort::radix_sort;
use crate::graph::GridLayout;
use pcresample_shaders::bind::grid_hash;
use pcresample_shaders::layout::GridParams;
use pcresample_shaders::Kernel;
use std::sync::Arc;

/// The points in cell order, with what the search needs to walk the cells.
pub(super) struct CellOrder {
    /// Coordinates in cell order (x, y, z), n f32 each.
    pub(super) sorted: [Arc<wgpu::Buffer>; 3],
    /// Cell order -> input index, n u32.
    pub(super) perm: Arc<wgpu::Buffer>,
    /// Cell codes in cell order, n u32.
    pub(super) codes: Arc<wgpu::Buffer>,
    /// The cell directory, `dir_len` u32.
    pub(super) dir: Arc<wgpu::Buffer>,
    /// Entries of `dir`.
    pub(super) dir_len: u64,
    /// Row counts, n + 1 u32, cleared (the search fills them).
    pub(super) counts: Arc<wgpu::Buffer>,
}

/// Sorts the `n` points of `inputs` into the cells of `layout` (box corner `lo`).
pub(super) fn cell_order(ctx: &GpuContext, inputs: &[Slice], layout: &GridLayout, lo: [f32; 3], n: u32) -> CellOrder {
    let n64 = u64::from(n);
    let device = &ctx.device;
    let pool = &ctx.pool;
    let cap = ctx.max_binding();
    let grid_params = GridParams {
        origin: [lo[0], lo[1], lo[2], layout.inv_h0],
        bits: [layout.bits[0], layout.bits[1], layout.bits[2], layout.total_bits()],
        order: [layout.order[0], layout.order[1], layout.order[2], 0],
        n,
        groups_x: grid_per_item(n64).0,
        dir_bits: layout.dir_bits,
        dir_shift: layout.dir_shift(),
    };
    let mut batch = Batch::new(ctx);
    let keys = head(
        &pool.get(device, "grid.keys", bytes_u32(n64), STORAGE, cap),
        bytes_u32(n64),
    );
    let vals = head(
        &pool.get(device, "grid.vals", bytes_u32(n64), STORAGE, cap),
        bytes_u32(n64),
    );
    batch.dispatch(
        Kernel::CellKeys,
        &grid_params,
        vec![
            (grid_hash::XS, inputs[0].clone()),
            (grid_hash::YS, inputs[1].clone()),
            (grid_hash::ZS, inputs[2].clone()),
            (grid_hash::KEYS, keys.clone()),
            (grid_hash::VALS, vals.clone()),
        ],
        grid_per_item(n64),
    );
    let (skeys, svals) = radix_sort(ctx, &mut batch, keys, vals, n64, layout.total_bits());
    let perm = out_buf(ctx, "graph.perm", bytes_u32(n64));
    let codes = out_buf(ctx, "graph.codes", bytes_u32(n64));
    batch.copy(skeys, head(&codes, bytes_u32(n64)));
    batch.copy(svals, head(&perm, bytes_u32(n64)));
    let sorted = ["graph.sorted.x", "graph.sorted.y", "graph.sorted.z"].map(|l| out_buf(ctx, l, bytes_u32(n64)));
    batch.dispatch(
        Kernel::GatherPoints,
        &grid_params,
        vec![
            (grid_hash::XS, inputs[0].clone()),
            (grid_hash::YS, inputs[1].clone()),
            (grid_hash::ZS, inputs[2].clone()),
            (grid_hash::VALS, head(&perm, bytes_u32(n64))),
            (grid_hash::SORTED_X, head(&sorted[0], bytes_u32(n64))),
            (grid_hash::SORTED_Y, head(&sorted[1], bytes_u32(n64))),
            (grid_hash::SORTED_Z, head(&sorted[2], bytes_u32(n64))),
        ],
        grid_per_item(n64),
    );
    let dir_len = (1u64 << layout.dir_bits) + 1;
    let dir = pool.get(device, "graph.dir", bytes_u32(dir_len), STORAGE, cap);
    batch.dispatch(
        Kernel::BuildDirectory,
        &grid_params,
        vec![
            (grid_hash::KEYS, head(&codes, bytes_u32(n64))),
            (grid_hash::DIR, head(&dir, bytes_u32(dir_len))),
        ],
        grid_per_item(dir_len),
    );
    let counts = pool.get(device, "graph.counts", bytes_u32(n64 + 1), STORAGE, cap);
    batch.clear(head(&counts, bytes_u32(n64 + 1)));
    batch.submit();

    CellOrder {
        sorted,
        perm,
        codes,
        dir,
        dir_len,
        counts,
    }
}
