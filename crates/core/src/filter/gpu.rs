//! Host side of graph_filter.wgsl: scores on the graph where it lives (cell order), then
//! read back in input order.

use super::{apply_power, ops, Filter, Operator, Polynomial, Signals};
use crate::error::Result;
use crate::gpu::buffers::{Slice, STORAGE};
use crate::gpu::dispatch::{grid_per_item, run_until_done};
use crate::gpu::graph::{GpuGraph, SEARCH_BUDGET};
use pcresample_shaders::layout::{FilterParams, FILTER_STATE_ROW_BYTES, STATE_HEADER_BYTES};

/// Scores of every point on the GPU, in cell order, left in a GPU buffer (n f32), before
/// the final transform that [`scores`] applies: squared norms for high-pass, pairwise and
/// polynomial, |F_i|^2 for low-pass, ones for all-pass.
pub fn scores_on_gpu(graph: &GpuGraph, filter: Filter) -> Result<std::sync::Arc<wgpu::Buffer>> {
    let ctx = graph.context();
    let n = u64::from(graph.n);
    match filter {
        Filter::LowPass => return ops::low_pass_row_norms_on_gpu(graph),
        Filter::Reference => return scores_on_gpu(graph, Filter::Polynomial(super::laplacian())),
        Filter::Polynomial(p) => {
            let r = ops::polynomial_on_gpu(graph, &p)?;
            return Ok(ops::squared_norms_on_gpu(
                graph,
                &[(&r[0], 1.0), (&r[1], 1.0), (&r[2], 1.0)],
            ));
        }
        _ => {}
    }
    let score = ctx
        .pool
        .get(&ctx.device, "filter.score", (n * 4).max(16), STORAGE, ctx.max_binding());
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
        run_until_done(ctx, "local_variation", &p, &bindings, &state, c.rows)?;
    }
    Ok(score)
}

/// Scores of every point, computed on the GPU and read back in input order.
pub fn scores(graph: &GpuGraph, filter: Filter) -> Result<Vec<f32>> {
    let score = scores_on_gpu(graph, filter)?;
    let mut out = ops::to_input_order(graph, &score)?;
    if matches!(filter, Filter::LowPass | Filter::Reference) {
        out.iter_mut().for_each(|v| *v = v.sqrt());
    }
    apply_power(filter, &mut out);
    Ok(out)
}

/// The low-pass response F X / 2 (F = I + D^-½WD^-½), the denoised coordinates (local
/// frame of the cloud, input order).
pub fn denoise(graph: &GpuGraph) -> Result<Vec<[f32; 3]>> {
    let p = Polynomial::new(&[0.5, 0.5], Operator::Normalized)?;
    let r = ops::polynomial_on_gpu(graph, &p)?;
    let [x, y, z] = [&r[0], &r[1], &r[2]].map(|b| ops::to_input_order(graph, b));
    let (x, y, z) = (x?, y?, z?);
    Ok((0..x.len()).map(|i| [x[i], y[i], z[i]]).collect())
}

/// Scores with attribute signals (see [`super::signals`]); `points` are the cloud's
/// coordinates (for the spectral norm).
pub fn scores_with(graph: &GpuGraph, filter: Filter, signals: &Signals<'_>, points: &[[f32; 3]]) -> Result<Vec<f32>> {
    signals.validate(graph.n as usize)?;
    if signals.attributes.is_empty() {
        return scores(graph, filter);
    }
    let (op, taps) = match filter {
        Filter::Pairwise => return Err(crate::error::invalid("filter", filter, "pairwise takes no attributes")),
        Filter::Polynomial(p) => (p.operator.code(), p.coefficients().to_vec()),
        f => super::response_of(f).unwrap_or((0, vec![1.0])),
    };
    let alpha = super::coordinate_factor(filter, signals, points);
    let base = scores_on_gpu(graph, filter)?;
    let status = ops::new_status(graph);
    let mut responses = Vec::new();
    for a in &signals.attributes {
        let x = ops::upload_signal(graph, a.values);
        let r = if filter == Filter::AllPass {
            x
        } else {
            ops::polynomial_of(graph, op, &taps, &x, &status)
        };
        #[allow(clippy::cast_possible_truncation, reason = "a weight in f32")]
        let w = (f64::from(a.weight).powi(2) / alpha) as f32;
        responses.push((r, w));
    }
    ops::status_ok(graph, &status)?;
    let refs: Vec<(&std::sync::Arc<wgpu::Buffer>, f32)> = responses.iter().map(|(r, w)| (r, *w)).collect();
    ops::add_squares_into(graph, &base, &refs);
    let mut out = ops::to_input_order(graph, &base)?;
    super::finish_with_attributes(filter, alpha, &mut out);
    Ok(out)
}
