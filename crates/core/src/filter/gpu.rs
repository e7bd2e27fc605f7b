//! Host side of graph_filter.wgsl: scores on the graph where it lives (cell order), then
//! finished into input order on the GPU ([`final_scores_on_gpu`], where a sampler or a
//! renderer can use them) and read back ([`scores`], [`scores_with`]).

use super::{ops, Filter, Finish, Signals};
use crate::error::Result;
use crate::gpu::buffers::{Slice, STORAGE};
use crate::gpu::dispatch::{grid_per_item, run_until_done};
use crate::gpu::readback::read_f32;
use crate::gpu::GpuContext;
use crate::graph::gpu::{EdgeChunk, GpuGraph, SEARCH_BUDGET};
use pcresample_shaders::bind::{graph_filter, graph_probes};
use pcresample_shaders::consts::{FILTER_HIGH_PASS, FILTER_PAIRWISE, OP_HIGH_PASS, OP_WEIGHTS};
use pcresample_shaders::layout::{
    FilterParams, COVARIANCE_STATE_ROW_BYTES, FILTER_STATE_ROW_BYTES, STATE_HEADER_BYTES,
};
use pcresample_shaders::Kernel;
use std::sync::Arc;

/// The storage bindings of graph_filter.wgsl's row kernels (`local_variation`,
/// `local_covariance`) over edge chunk `c`.
fn row_bindings(graph: &GpuGraph, c: &EdgeChunk, score: &Arc<wgpu::Buffer>, state: &Slice) -> Vec<(u32, Slice)> {
    let n = u64::from(graph.n);
    vec![
        (graph_filter::XS, Slice::head(&graph.sorted[0], n * 4)),
        (graph_filter::YS, Slice::head(&graph.sorted[1], n * 4)),
        (graph_filter::ZS, Slice::head(&graph.sorted[2], n * 4)),
        (graph_filter::OFFSETS, Slice::head(&graph.offsets, (n + 1) * 4)),
        (graph_filter::EDGES, Slice::head(&c.buffer, (c.edges * 8).max(8))),
        (graph_filter::DEGREES, Slice::head(&graph.degrees, n * 4)),
        (graph_filter::SCORE, Slice::head(score, n * 4)),
        (graph_filter::STATE, state.clone()),
    ]
}

/// Scores of every point on the GPU, in cell order, left in a GPU buffer (n f32), before
/// the final transform that [`scores`] applies: squared norms for high-pass, pairwise and
/// polynomial, covr² for covariance, |F_i|^2 for low-pass, ones for all-pass.
pub fn scores_on_gpu(graph: &GpuGraph, filter: Filter) -> Result<Arc<wgpu::Buffer>> {
    let ctx = graph.context();
    let n = u64::from(graph.n);
    match filter {
        Filter::LowPass => return ops::low_pass_row_norms_on_gpu(graph),
        Filter::PolynomialVariant { poly, probes } => {
            return super::probes::polynomial_row_norms_on_gpu(
                graph,
                &poly,
                probes,
                super::chebyshev::DEFAULT_PROBE_SEED,
            )
        }
        Filter::IdealLowPass(f) => return Ok(super::probes::leverage_scores_on_gpu(&graph.symmetrised()?, &f)?.0),
        Filter::Reference => return scores_on_gpu(graph, Filter::Polynomial(super::laplacian())),
        Filter::Covariance { .. } => {
            return Ok(local_covariance_on_gpu(graph, CovarianceLimits::for_adapter(graph.context()))?.0);
        }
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
    let mode = if filter == Filter::Pairwise {
        FILTER_PAIRWISE
    } else {
        FILTER_HIGH_PASS
    };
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
            budget: ctx.loop_budget(),
            mode,
            sigma: graph.sigma,
            ..Default::default()
        };
        let bindings = row_bindings(graph, c, &score, &state);
        run_until_done(ctx, Kernel::LocalVariation, &p, &bindings, &state, c.rows)?;
    }
    Ok(score)
}

/// Loop budget and state size of a `local_covariance` run. The defaults suit every device;
/// tests shrink both to reach the resumed passes and the split dispatches on small clouds.
#[derive(Debug, Clone, Copy)]
pub struct CovarianceLimits {
    /// Loop iterations per invocation and pass.
    pub budget: u32,
    /// Most rows one dispatch keeps state for (64 bytes each; also capped by the device's
    /// largest storage binding, rounded down to a multiple of 64).
    pub max_state_rows: u32,
}

impl Default for CovarianceLimits {
    fn default() -> Self {
        Self {
            budget: SEARCH_BUDGET,
            max_state_rows: u32::MAX,
        }
    }
}

impl CovarianceLimits {
    /// The defaults with the adapter's loop budget ([`GpuContext::loop_budget`]).
    pub fn for_adapter(ctx: &GpuContext) -> Self {
        Self {
            budget: ctx.loop_budget(),
            ..Self::default()
        }
    }
}

/// Every point's covr² ([`Filter::Covariance`] before its power) in cell order, left on the
/// GPU (n f32), and the number of passes it took. `local_covariance` keeps 4 vec4 of state
/// per row, twice the high-pass's, so a chunk of a sparse graph (few edges per row) may hold
/// more rows than one binding of state: its rows then run as several dispatches (`skip`),
/// each resumed until done.
pub fn local_covariance_on_gpu(graph: &GpuGraph, limits: CovarianceLimits) -> Result<(Arc<wgpu::Buffer>, u32)> {
    if limits.budget == 0 {
        return Err(crate::error::invalid("covariance budget", 0, "at least 1"));
    }
    let ctx = graph.context();
    let n = u64::from(graph.n);
    let score = ctx
        .pool
        .get(&ctx.device, "filter.score", (n * 4).max(16), STORAGE, ctx.max_binding());
    let by_binding = (ctx.max_binding() - STATE_HEADER_BYTES) / COVARIANCE_STATE_ROW_BYTES;
    let step = u32::try_from(by_binding.min(u64::from(limits.max_state_rows)) / 64 * 64)
        .unwrap_or(u32::MAX)
        .max(64);
    let mut passes = 0;
    for c in &graph.chunks {
        let mut skip = 0;
        while skip < c.rows {
            let rows = step.min(c.rows - skip);
            let size = STATE_HEADER_BYTES + u64::from(rows) * COVARIANCE_STATE_ROW_BYTES;
            let state = Slice::head(
                &ctx.pool
                    .get(&ctx.device, "filter.state", size, STORAGE, ctx.max_binding()),
                size,
            );
            let p = FilterParams {
                row0: c.row0,
                rows,
                groups_x: grid_per_item(u64::from(rows)).0,
                budget: limits.budget,
                sigma: graph.sigma,
                skip,
                ..Default::default()
            };
            let bindings = row_bindings(graph, c, &score, &state);
            passes += run_until_done(ctx, Kernel::LocalCovariance, &p, &bindings, &state, rows)?;
            skip += rows;
        }
    }
    Ok((score, passes))
}

/// Scores of every point, computed on the GPU and read back in input order.
pub fn scores(graph: &GpuGraph, filter: Filter) -> Result<Vec<f32>> {
    scores_with(graph, filter, &Signals::default())
}

/// Reads an input-order score buffer of `graph`'s points.
fn read_scores(graph: &GpuGraph, buf: &Arc<wgpu::Buffer>) -> Result<Vec<f32>> {
    let n = u64::from(graph.n);
    if n == 0 {
        return Ok(Vec::new());
    }
    read_f32(graph.context(), Slice::head(buf, n * 4))
}

/// The denoised coordinates (local frame of the cloud, input order): the Haar low-pass
/// ½ (I + A) with A = D⁻¹W, computed as x_i − ½ Σ_j A_ij (x_i − x_j).
///
/// The paper's low-pass I + D^-½WD^-½ (what [`Filter::LowPass`] samples by) has the same
/// eigenvalues (D⁻¹W = D^-½ (D^-½WD^-½) D^½), but it does not keep constant signals where
/// degrees vary, so as a smoother it would pull points toward the origin of the coordinates
/// (hundreds of feet on a LiDAR tile's edges). The transition form is an exact weighted
/// average: constants stay, isolated points stay, and nothing cancels in f32.
pub fn denoise(graph: &GpuGraph) -> Result<Vec<[f32; 3]>> {
    let status = ops::new_status(graph);
    let r = [0, 1, 2].map(|a| ops::polynomial_of(graph, OP_HIGH_PASS, &[1.0, -0.5], &graph.sorted[a], &status));
    ops::status_ok(graph, &status)?;
    let [x, y, z] = [&r[0], &r[1], &r[2]].map(|b| ops::to_input_order(graph, b));
    let (x, y, z) = (x?, y?, z?);
    Ok((0..x.len()).map(|i| [x[i], y[i], z[i]]).collect())
}

/// Scores with attribute signals (see [`super::signals`]), read back in input order.
pub fn scores_with(graph: &GpuGraph, filter: Filter, signals: &Signals<'_>) -> Result<Vec<f32>> {
    read_scores(graph, &final_scores_on_gpu(graph, filter, signals)?)
}

/// Every point's score with attribute `signals` (none: the geometry alone), left on the GPU
/// in input order (n f32): the values [`scores_with`] reads back, for callers that keep
/// working on the device (the sampler, a renderer). The coordinates' spectral norm comes
/// from a GPU reduction ([`spectral_norm_on_gpu`]).
pub fn final_scores_on_gpu(graph: &GpuGraph, filter: Filter, signals: &Signals<'_>) -> Result<Arc<wgpu::Buffer>> {
    signals.validate(graph.n as usize)?;
    if signals.attributes.is_empty() {
        let base = scores_on_gpu(graph, filter)?;
        return Ok(ops::finish_on_gpu(graph, &base, Finish::of(filter, 1.0)));
    }
    let (op, taps) = match filter {
        Filter::Pairwise => return Err(crate::error::invalid("filter", filter, "pairwise takes no attributes")),
        Filter::Covariance { .. } => {
            return Err(crate::error::invalid(
                "filter",
                filter,
                "covariance takes no attributes",
            ))
        }
        Filter::IdealLowPass(f) => return ideal_low_pass_with(graph, &f, signals),
        Filter::Polynomial(p) | Filter::PolynomialVariant { poly: p, .. } => {
            (p.operator.code(), p.coefficients().to_vec())
        }
        f => super::response_of(f).unwrap_or((OP_WEIGHTS, vec![1.0])),
    };
    let mut norm_error = None;
    let alpha = super::coordinate_factor_with(filter, signals, || {
        spectral_norm_on_gpu(graph).unwrap_or_else(|e| {
            norm_error = Some(e);
            0.0
        })
    });
    if let Some(e) = norm_error {
        return Err(e);
    }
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
    let refs: Vec<(&Arc<wgpu::Buffer>, f32)> = responses.iter().map(|(r, w)| (r, *w)).collect();
    ops::add_squares_into(graph, &base, &refs);
    Ok(ops::finish_on_gpu(graph, &base, Finish::of(filter, alpha)))
}

/// The spectral norm of the coordinates recentred on their mean (as
/// [`super::signals::spectral_norm`]): the coordinates' sums and products reduced per
/// workgroup on the GPU (`gram_partials`), the 3×3 Gram matrix summed in f64 on the host.
pub fn spectral_norm_on_gpu(graph: &GpuGraph) -> Result<f64> {
    use crate::gpu::dispatch::{grid, Batch};
    use pcresample_shaders::consts::{ITEMS_PER_THREAD, WORKGROUP_SIZE};
    let ctx = graph.context();
    let n = u64::from(graph.n);
    if n == 0 {
        return Ok(0.0);
    }
    let g = grid(n, u64::from(WORKGROUP_SIZE * ITEMS_PER_THREAD));
    let groups = g.0 * g.1;
    let size = u64::from(groups) * 9 * 4;
    let partials = ctx
        .pool
        .get(&ctx.device, "gram.partials", size, STORAGE, ctx.max_binding());
    let p = pcresample_shaders::layout::ProbeParams {
        n: graph.n,
        groups_x: g.0,
        groups,
        ..Default::default()
    };
    let mut batch = Batch::new(ctx);
    batch.dispatch(
        Kernel::GramPartials,
        &p,
        vec![
            (graph_probes::XS, Slice::head(&graph.sorted[0], n * 4)),
            (graph_probes::YS, Slice::head(&graph.sorted[1], n * 4)),
            (graph_probes::ZS, Slice::head(&graph.sorted[2], n * 4)),
            (graph_probes::PARTIALS, Slice::head(&partials, size)),
        ],
        g,
    );
    batch.submit();
    let v = crate::gpu::readback::read_f32(ctx, Slice::head(&partials, size))?;
    let mut t = [0f64; 9];
    for part in v.chunks(9) {
        for (a, &b) in t.iter_mut().zip(part) {
            *a += f64::from(b);
        }
    }
    #[allow(clippy::cast_precision_loss, reason = "a point count as f64")]
    let nf = n as f64;
    let m = [t[0] / nf, t[1] / nf, t[2] / nf];
    let s2 = [[t[3], t[4], t[5]], [t[4], t[6], t[7]], [t[5], t[7], t[8]]];
    let gram: [[f64; 3]; 3] = std::array::from_fn(|r| std::array::from_fn(|c| s2[r][c] - nf * m[r] * m[c]));
    Ok(super::signals::largest_eigenvalue_sym3(gram).max(0.0).sqrt())
}

/// The ideal low-pass with attributes: s_i = sqrt(c² ‖F_i‖² + Σ_a w_a² (F x_a)_i²).
fn ideal_low_pass_with(graph: &GpuGraph, f: &super::IdealLowPass, signals: &Signals<'_>) -> Result<Arc<wgpu::Buffer>> {
    let sym = graph.symmetrised()?;
    let inputs: Vec<_> = signals
        .attributes
        .iter()
        .map(|a| ops::upload_signal(&sym, a.values))
        .collect();
    let (base, responses, _) = super::probes::ideal_low_pass_on_gpu(&sym, f, &inputs)?;
    let alpha = super::coordinate_factor_with(Filter::IdealLowPass(*f), signals, || 1.0);
    #[allow(clippy::cast_possible_truncation, reason = "weights in f32")]
    let refs: Vec<(&Arc<wgpu::Buffer>, f32)> = responses
        .iter()
        .zip(&signals.attributes)
        .map(|(r, a)| (r, (f64::from(a.weight).powi(2) / alpha) as f32))
        .collect();
    ops::add_squares_into(&sym, &base, &refs);
    Ok(ops::finish_on_gpu(
        &sym,
        &base,
        Finish::of(Filter::IdealLowPass(*f), alpha),
    ))
}
