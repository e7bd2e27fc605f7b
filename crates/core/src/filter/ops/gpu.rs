//! The mat-vecs on the GPU (graph_matvec.wgsl): Horner's scheme over the edge chunks in
//! cell order, squared norms, the filters' finishing step and the exact row norms of one-
//! and two-tap filters. Mirror: [`super::cpu`].

use super::{linear_taps, low_pass, Polynomial};
use crate::error::{Error, Result};
use crate::gpu::buffers::{Slice, STORAGE};
use crate::gpu::dispatch::{grid_per_item, Batch};
use crate::gpu::readback::{read_slices, read_u32};
use crate::graph::gpu::GpuGraph;
use pcresample_shaders::bind::graph_matvec;
use pcresample_shaders::consts::{FINISH_ROOT, OP_WEIGHTS};
use pcresample_shaders::layout::MatvecParams;
use pcresample_shaders::Kernel;
use std::sync::Arc;

/// One signal on the GPU (n f32, cell order), pooled: reused once nobody holds it.
fn signal(graph: &GpuGraph, label: &str) -> Arc<wgpu::Buffer> {
    let ctx = graph.context();
    ctx.pool.get(
        &ctx.device,
        label,
        (u64::from(graph.n) * 4).max(16),
        STORAGE,
        ctx.max_binding(),
    )
}

/// One mat-vec's operands: out = A y + h x, A the operator with code `op`.
struct Matvec<'a> {
    op: u32,
    x: &'a Arc<wgpu::Buffer>,
    y: &'a Arc<wgpu::Buffer>,
    h: f32,
}

/// Records out = A y + h x over every chunk (`matvec` of graph_matvec.wgsl).
fn record_matvec(graph: &GpuGraph, batch: &mut Batch<'_>, m: &Matvec, out: &Arc<wgpu::Buffer>, status: &Slice) {
    let n = u64::from(graph.n);
    for c in &graph.chunks {
        let p = MatvecParams {
            row0: c.row0,
            rows: c.rows,
            groups_x: grid_per_item(u64::from(c.rows)).0,
            budget: graph.context().loop_budget(),
            op: m.op,
            h: m.h,
            ..Default::default()
        };
        let bindings = vec![
            (graph_matvec::OFFSETS, Slice::head(&graph.offsets, (n + 1) * 4)),
            (graph_matvec::EDGES, Slice::head(&c.buffer, (c.edges * 8).max(8))),
            (graph_matvec::DEGREES, Slice::head(&graph.degrees, n * 4)),
            (graph_matvec::X, Slice::head(m.x, n * 4)),
            (graph_matvec::Y, Slice::head(m.y, n * 4)),
            (graph_matvec::OUT, Slice::head(out, n * 4)),
            (graph_matvec::STATUS, status.clone()),
        ];
        batch.dispatch(Kernel::Matvec, &p, bindings, grid_per_item(u64::from(c.rows)));
    }
}

fn status_buffer(graph: &GpuGraph) -> Slice {
    let ctx = graph.context();
    let s = ctx
        .pool
        .get(&ctx.device, "matvec.status", 16, STORAGE, ctx.max_binding());
    ctx.queue.write_buffer(&s, 0, &[0u8; 16]);
    Slice::head(&s, 16)
}

fn check_status(graph: &GpuGraph, status: &Slice) -> Result<()> {
    let long = read_u32(graph.context(), Slice::head(&status.buffer, 4))?[0];
    if long > 0 {
        return Err(Error::TooLarge(format!(
            "{long} graph rows have more than {} neighbours, more than one filter pass handles on this adapter; \
             cap the radius graph (radius:T,MAX)",
            graph.context().loop_budget()
        )));
    }
    Ok(())
}

/// h(A) applied to each coordinate on the GPU, left there (cell order).
pub fn polynomial_on_gpu(graph: &GpuGraph, p: &Polynomial) -> Result<[Arc<wgpu::Buffer>; 3]> {
    let status = status_buffer(graph);
    let out = [0, 1, 2].map(|a| polynomial_of(graph, p.operator.code(), p.coefficients(), &graph.sorted[a], &status));
    check_status(graph, &status)?;
    Ok(out)
}

/// Records and runs Horner's scheme for one signal x (cell order): y = h_L x, then
/// y = A y + h_l x for l = L-1 .. 0.
pub(crate) fn polynomial_of(
    graph: &GpuGraph,
    op: u32,
    taps: &[f32],
    x: &Arc<wgpu::Buffer>,
    status: &Slice,
) -> Arc<wgpu::Buffer> {
    let mut ping = signal(graph, "filter.poly.a");
    let mut pong = signal(graph, "filter.poly.b");
    let mut batch = Batch::new(graph.context());
    record_scale(graph, &mut batch, x, &ping, taps[taps.len() - 1], status);
    for &h in taps[..taps.len() - 1].iter().rev() {
        let m = Matvec { op, x, y: &ping, h };
        record_matvec(graph, &mut batch, &m, &pong, status);
        std::mem::swap(&mut ping, &mut pong);
    }
    batch.submit();
    ping
}

/// A signal given in input order, uploaded and put into cell order.
pub(crate) fn upload_signal(graph: &GpuGraph, values: &[f32]) -> Arc<wgpu::Buffer> {
    let ctx = graph.context();
    let n = u64::from(graph.n);
    let input = ctx
        .pool
        .get(&ctx.device, "filter.signal.in", n * 4, STORAGE, ctx.max_binding());
    ctx.queue.write_buffer(&input, 0, bytemuck::cast_slice(values));
    let out = signal(graph, "filter.signal");
    let mut batch = Batch::new(ctx);
    let p = MatvecParams {
        rows: graph.n,
        groups_x: grid_per_item(n).0,
        ..Default::default()
    };
    batch.dispatch(
        Kernel::Gather,
        &p,
        vec![
            (graph_matvec::X, Slice::head(&input, n * 4)),
            (graph_matvec::OUT, Slice::head(&out, n * 4)),
            (graph_matvec::PERM, Slice::head(&graph.perm, n * 4)),
        ],
        grid_per_item(n),
    );
    batch.submit();
    out
}

/// Adds w * v_i^2 of each signal into `acc` (cell order).
pub(crate) fn add_squares_into(graph: &GpuGraph, acc: &Arc<wgpu::Buffer>, signals: &[(&Arc<wgpu::Buffer>, f32)]) {
    let n = u64::from(graph.n);
    let mut batch = Batch::new(graph.context());
    for (v, w) in signals {
        let p = MatvecParams {
            rows: graph.n,
            groups_x: grid_per_item(n).0,
            weight: *w,
            ..Default::default()
        };
        batch.dispatch(
            Kernel::AddSquares,
            &p,
            vec![
                (graph_matvec::X, Slice::head(v, n * 4)),
                (graph_matvec::OUT, Slice::head(acc, n * 4)),
            ],
            grid_per_item(n),
        );
    }
    batch.submit();
}

pub(crate) fn new_status(graph: &GpuGraph) -> Slice {
    status_buffer(graph)
}

pub(crate) fn status_ok(graph: &GpuGraph, status: &Slice) -> Result<()> {
    check_status(graph, status)
}

/// Records out = s x, as (W 0) + s x (exact: the product with zeros adds only zeros).
fn record_scale(
    graph: &GpuGraph,
    batch: &mut Batch<'_>,
    x: &Arc<wgpu::Buffer>,
    out: &Arc<wgpu::Buffer>,
    s: f32,
    status: &Slice,
) {
    let zero = signal(graph, "filter.zero");
    batch.clear(Slice::head(&zero, u64::from(graph.n) * 4));
    let m = Matvec {
        op: OP_WEIGHTS,
        x,
        y: &zero,
        h: s,
    };
    record_matvec(graph, batch, &m, out, status);
}

/// Σ_a w_a v_a,i² for the given signals (cell order, on the GPU).
pub fn squared_norms_on_gpu(graph: &GpuGraph, signals: &[(&Arc<wgpu::Buffer>, f32)]) -> Arc<wgpu::Buffer> {
    let acc = signal(graph, "filter.norms");
    let mut batch = Batch::new(graph.context());
    batch.clear(Slice::head(&acc, u64::from(graph.n) * 4));
    batch.submit();
    add_squares_into(graph, &acc, signals);
    acc
}

/// Scores from a cell-order buffer of accumulated values (`finish_scores`): a new n-f32
/// buffer in input order, which stays on the GPU for callers that keep working there.
pub(crate) fn finish_on_gpu(
    graph: &GpuGraph,
    values: &Arc<wgpu::Buffer>,
    finish: crate::filter::Finish,
) -> Arc<wgpu::Buffer> {
    let ctx = graph.context();
    let n = u64::from(graph.n);
    let out = ctx
        .pool
        .get(&ctx.device, "filter.final", (n * 4).max(16), STORAGE, ctx.max_binding());
    if n == 0 {
        return out;
    }
    let p = MatvecParams {
        rows: graph.n,
        groups_x: grid_per_item(n).0,
        op: if finish.root { FINISH_ROOT } else { 0 },
        weight: finish.alpha,
        ..Default::default()
    };
    let mut batch = Batch::new(ctx);
    batch.dispatch(
        Kernel::FinishScores,
        &p,
        vec![
            (graph_matvec::X, Slice::head(values, n * 4)),
            (graph_matvec::OUT, Slice::head(&out, n * 4)),
            (graph_matvec::PERM, Slice::head(&graph.perm, n * 4)),
        ],
        grid_per_item(n),
    );
    batch.submit();
    out
}

/// Reads an n-f32 buffer in cell order back in input order.
pub fn to_input_order(graph: &GpuGraph, buf: &Arc<wgpu::Buffer>) -> Result<Vec<f32>> {
    let n = u64::from(graph.n);
    if n == 0 {
        return Ok(Vec::new());
    }
    let b = read_slices(
        graph.context(),
        &[Slice::head(buf, n * 4), Slice::head(&graph.perm, n * 4)],
    )?;
    let v: Vec<f32> = bytemuck::pod_collect_to_vec(&b[0]);
    let perm: Vec<u32> = bytemuck::pod_collect_to_vec(&b[1]);
    let mut out = vec![0f32; v.len()];
    for (s, &o) in perm.iter().enumerate() {
        out[o as usize] = v[s];
    }
    Ok(out)
}

/// |F_i|^2 of the low-pass filter on the GPU (cell order): the two-tap row norms.
pub fn low_pass_row_norms_on_gpu(graph: &GpuGraph) -> Result<Arc<wgpu::Buffer>> {
    linear_row_norms_on_gpu(graph, &low_pass())
}

/// ‖(h0 I + h1 A)_i‖² exactly, on the GPU (cell order).
pub fn linear_row_norms_on_gpu(graph: &GpuGraph, p: &Polynomial) -> Result<Arc<wgpu::Buffer>> {
    let (h0, h1) = linear_taps(p);
    let out = signal(graph, "filter.rownorms");
    let status = status_buffer(graph);
    let mut batch = Batch::new(graph.context());
    let n = u64::from(graph.n);
    for c in &graph.chunks {
        let params = MatvecParams {
            row0: c.row0,
            rows: c.rows,
            groups_x: grid_per_item(u64::from(c.rows)).0,
            budget: graph.context().loop_budget(),
            op: p.operator.code(),
            h: h0,
            weight: h1,
            ..Default::default()
        };
        let bindings = vec![
            (graph_matvec::OFFSETS, Slice::head(&graph.offsets, (n + 1) * 4)),
            (graph_matvec::EDGES, Slice::head(&c.buffer, (c.edges * 8).max(8))),
            (graph_matvec::DEGREES, Slice::head(&graph.degrees, n * 4)),
            (graph_matvec::OUT, Slice::head(&out, n * 4)),
            (graph_matvec::STATUS, status.clone()),
        ];
        batch.dispatch(
            Kernel::RowNormsLinear,
            &params,
            bindings,
            grid_per_item(u64::from(c.rows)),
        );
    }
    batch.submit();
    check_status(graph, &status)?;
    Ok(out)
}

/// Records and submits `count` mat-vecs A x of the first coordinate in one batch (for
/// benchmarks; the caller waits).
#[cfg(feature = "bench")]
pub(crate) fn submit_matvecs(graph: &GpuGraph, op: super::Operator, count: usize) {
    let status = status_buffer(graph);
    let out = signal(graph, "bench.matvec.out");
    let zero = signal(graph, "filter.zero");
    let mut batch = Batch::new(graph.context());
    batch.clear(Slice::head(&zero, u64::from(graph.n).max(1) * 4));
    for _ in 0..count {
        let m = Matvec {
            op: op.code(),
            x: &zero,
            y: &graph.sorted[0],
            h: 0.0,
        };
        record_matvec(graph, &mut batch, &m, &out, &status);
    }
    batch.submit();
}
