//! Host side of graph_filter.wgsl: scores on the graph where it lives (cell order), then
//! read back in input order.

use super::{apply_power, Filter};
use crate::error::Result;
use crate::gpu::buffers::{owned, Slice, STORAGE};
use crate::gpu::dispatch::{grid_per_item, Batch};
use crate::gpu::graph::{GpuGraph, SEARCH_BUDGET};
use crate::gpu::readback::read_u32;
use pcresample_shaders::layout::{FilterParams, FILTER_STATE_ROW_BYTES, STATE_HEADER_BYTES};

/// Scores of every point on the GPU, in cell order, left in a GPU buffer (n f32).
pub fn scores_on_gpu(graph: &GpuGraph, filter: Filter) -> Result<std::sync::Arc<wgpu::Buffer>> {
    let ctx = graph.context();
    let n = u64::from(graph.n);
    let score = owned(&ctx.device, "filter.score", n * 4);
    if filter == Filter::AllPass || n == 0 {
        let ones = vec![1f32; graph.n as usize];
        ctx.queue.write_buffer(&score, 0, bytemuck::cast_slice(&ones));
        return Ok(score);
    }
    let mode = u32::from(filter == Filter::Pairwise);
    for c in &graph.chunks {
        let size = STATE_HEADER_BYTES + u64::from(c.rows) * FILTER_STATE_ROW_BYTES;
        let state = Slice::head(
            &ctx.pool
                .get(&ctx.device, "filter.state", size, STORAGE, ctx.max_binding()),
            size,
        );
        let p = FilterParams {
            row0: c.row0,
            rows: c.rows,
            groups_x: grid_per_item(u64::from(c.rows)).0,
            budget: SEARCH_BUDGET,
            mode,
            sigma: graph.sigma,
            ..Default::default()
        };
        let bindings = vec![
            (1, Slice::head(&graph.sorted[0], n * 4)),
            (2, Slice::head(&graph.sorted[1], n * 4)),
            (3, Slice::head(&graph.sorted[2], n * 4)),
            (4, Slice::head(&graph.offsets, (n + 1) * 4)),
            (5, Slice::head(&c.buffer, (c.edges * 8).max(8))),
            (6, Slice::head(&graph.degrees, n * 4)),
            (7, Slice::head(&score, n * 4)),
            (8, state.clone()),
        ];
        let mut first = true;
        loop {
            let mut batch = Batch::new(ctx);
            batch.clear(if first {
                state.clone()
            } else {
                Slice::head(&state.buffer, 4)
            });
            batch.dispatch(
                "local_variation",
                &p,
                bindings.clone(),
                grid_per_item(u64::from(c.rows)),
            );
            batch.submit();
            first = false;
            if read_u32(ctx, Slice::head(&state.buffer, 4))?[0] == 0 {
                break;
            }
        }
    }
    Ok(score)
}

/// Scores of every point, computed on the GPU and read back in input order.
pub fn scores(graph: &GpuGraph, filter: Filter) -> Result<Vec<f32>> {
    let ctx = graph.context();
    let n = u64::from(graph.n);
    let score = scores_on_gpu(graph, filter)?;
    if n == 0 {
        return Ok(Vec::new());
    }
    let bytes = crate::gpu::readback::read_slices(ctx, &[Slice::head(&score, n * 4), Slice::head(&graph.perm, n * 4)])?;
    let sorted: Vec<f32> = bytemuck::pod_collect_to_vec(&bytes[0]);
    let perm: Vec<u32> = bytemuck::pod_collect_to_vec(&bytes[1]);
    let mut out = vec![0f32; sorted.len()];
    for (s, &o) in perm.iter().enumerate() {
        out[o as usize] = sorted[s];
    }
    apply_power(filter, &mut out);
    Ok(out)
}
