//! Sigma and the Gaussian weights with degrees: `edge_length_sum` + `sum_partials`, then
//! `edge_weights` (graph_weights.wgsl) chunk by chunk.

use super::{bytes_u32, head, EdgeChunk};
use crate::error::Result;
use crate::gpu::buffers::STORAGE;
use crate::gpu::context::GpuContext;
use crate::gpu::dispatch::{grid, grid_per_item, run_until_done, Batch};
use crate::graph::sigma::{SigmaRows, BLOCK};
use crate::graph::Sigma;
use pcresample_shaders::bind::graph_weights;
use pcresample_shaders::consts::TILE;
use pcresample_shaders::layout::{EdgeParams, STATE_HEADER_BYTES, WEIGHT_STATE_ROW_BYTES};
use pcresample_shaders::Kernel;
use std::sync::Arc;

/// Records and runs the sigma reduction into `out[0]`; returns the scale (sigma =
/// out[0] * scale). `knn`: the edges per row of a kNN graph of `n` points, whose sampled
/// rows alone count ([`SigmaRows`]); `None`: every edge counts.
pub(super) fn sigma_sum(
    ctx: &GpuContext,
    sigma: Sigma,
    chunks: &[EdgeChunk],
    (knn, n): (Option<u32>, u64),
    out: &Arc<wgpu::Buffer>,
) -> f32 {
    let n = usize::try_from(n).expect("counts fit usize");
    let rows = SigmaRows::of(n);
    let total = match knn {
        Some(k) => rows.before(n) as u64 * u64::from(k),
        None => chunks.iter().map(|c| c.edges).sum(),
    };
    match sigma {
        Sigma::Fixed(v) => {
            ctx.queue.write_buffer(out, 0, bytemuck::bytes_of(&v));
            return 1.0;
        }
        Sigma::Auto if total == 0 => {
            ctx.queue.write_buffer(out, 0, bytemuck::bytes_of(&0f32));
            return 1.0;
        }
        Sigma::Auto => {}
    }
    let cap = ctx.max_binding();
    let groups: u64 = chunks
        .iter()
        .filter(|c| c.edges > 0)
        .map(|c| {
            let g = grid(c.edges, u64::from(TILE));
            u64::from(g.0) * u64::from(g.1)
        })
        .sum();
    let a = head(
        &ctx.pool.get(&ctx.device, "sigma.partials.a", groups * 4, STORAGE, cap),
        groups * 4,
    );
    let b = head(
        &ctx.pool.get(&ctx.device, "sigma.partials.b", groups * 4, STORAGE, cap),
        groups * 4,
    );
    let mut batch = Batch::new(ctx);
    let mut base = 0u64;
    for c in chunks.iter().filter(|c| c.edges > 0) {
        let g = grid(c.edges, u64::from(TILE));
        if let Some(k) = knn {
            debug_assert_eq!(
                c.edges,
                u64::from(c.rows) * u64::from(k),
                "a kNN chunk has k edges a row"
            );
        }
        let p = EdgeParams {
            row0: c.row0,
            edges: u32::try_from(c.edges).expect("chunk edges fit u32"),
            groups_x: g.0,
            out_base: u32::try_from(base).expect("fits"),
            sample_k: knn.unwrap_or(0),
            sample_block: u32::try_from(BLOCK).expect("a small constant"),
            sample_stride: u32::try_from(rows.stride()).expect("1 or 16"),
            ..Default::default()
        };
        batch.dispatch(
            Kernel::EdgeLengthSum,
            &p,
            vec![
                (graph_weights::EDGES, head(&c.buffer, c.edges * 8)),
                (graph_weights::SUMS_OUT, a.clone()),
            ],
            g,
        );
        base += u64::from(g.0) * u64::from(g.1);
    }
    let (mut src, mut dst) = (a, b);
    let mut m = base;
    while m > 1 {
        let g = grid(m, u64::from(TILE));
        let p = EdgeParams {
            sums: u32::try_from(m).expect("fits"),
            groups_x: g.0,
            ..Default::default()
        };
        batch.dispatch(
            Kernel::SumPartials,
            &p,
            vec![
                (graph_weights::SUMS_IN, src.clone()),
                (graph_weights::SUMS_OUT, dst.clone()),
            ],
            g,
        );
        std::mem::swap(&mut src, &mut dst);
        m = u64::from(g.0) * u64::from(g.1);
    }
    batch.copy(head(&src.buffer, 4), head(out, 4));
    batch.submit();
    #[allow(
        clippy::cast_possible_truncation,
        reason = "1 / edge count in f32, as the kernel uses it"
    )]
    let scale = (1.0 / total as f64) as f32;
    scale
}

/// What every chunk's `edge_weights` binds besides its edges.
pub(super) struct WeightInputs<'a> {
    /// Global CSR offsets, n + 1 u32.
    pub(super) offsets: &'a Arc<wgpu::Buffer>,
    /// The sigma sum (one f32; sigma = it times `scale`).
    pub(super) sigma: &'a Arc<wgpu::Buffer>,
    /// Degrees, n f32 (written).
    pub(super) degrees: &'a Arc<wgpu::Buffer>,
    /// See `sigma`.
    pub(super) scale: f32,
    /// Loop budget per invocation and pass.
    pub(super) budget: u32,
    /// Points.
    pub(super) n: u64,
}

/// Weights and degree contributions of chunk `c`, in passes; returns the passes.
pub(super) fn weigh_chunk(ctx: &GpuContext, c: &EdgeChunk, w: &WeightInputs) -> Result<u32> {
    let size = STATE_HEADER_BYTES + u64::from(c.rows) * WEIGHT_STATE_ROW_BYTES;
    let state = head(
        &ctx.pool
            .get(&ctx.device, "weights.state", size, STORAGE, ctx.max_binding()),
        size,
    );
    let p = EdgeParams {
        row0: c.row0,
        rows: c.rows,
        groups_x: grid_per_item(u64::from(c.rows)).0,
        budget: w.budget,
        sigma_scale: w.scale,
        ..Default::default()
    };
    let bindings = vec![
        (graph_weights::OFFSETS, head(w.offsets, bytes_u32(w.n + 1))),
        (graph_weights::EDGES, head(&c.buffer, (c.edges * 8).max(8))),
        (graph_weights::SUMS_IN, head(w.sigma, 4)),
        (graph_weights::DEGREES, head(w.degrees, bytes_u32(w.n))),
        (graph_weights::WSTATE, state.clone()),
    ];
    run_until_done(ctx, Kernel::EdgeWeights, &p, &bindings, &state, c.rows)
}
