//! Graph shift operators and polynomial filters h(A) = Σ_l h_l A^l, applied to the
//! coordinates by sparse matrix-vector products (Horner's scheme) on the GPU
//! (`graph_matvec.wgsl`) or the CPU (the mirror, on a [`Graph`] in input order).

use crate::error::{invalid, Error, Result};
use crate::gpu::buffers::{Slice, STORAGE};
use crate::gpu::dispatch::{grid_per_item, Batch};
use crate::gpu::graph::{GpuGraph, SEARCH_BUDGET};
use crate::gpu::readback::{read_slices, read_u32};
use crate::graph::Graph;
use pcresample_shaders::layout::MatvecParams;
use rayon::prelude::*;
use std::fmt;
use std::str::FromStr;
use std::sync::Arc;

/// A graph shift operator.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Operator {
    /// W.
    Weights,
    /// D⁻¹W (the default).
    #[default]
    Transition,
    /// D^-½ W D^-½.
    Normalized,
    /// D − W.
    Laplacian,
}

impl Operator {
    /// The operator's code in graph_matvec.wgsl and graph_probes.wgsl.
    pub fn code(self) -> u32 {
        match self {
            Self::Weights => 0,
            Self::Transition => 1,
            Self::Normalized => 2,
            Self::Laplacian => 3,
        }
    }
}

impl FromStr for Operator {
    type Err = Error;

    fn from_str(s: &str) -> Result<Self> {
        Ok(match s {
            "W" | "weights" => Self::Weights,
            "transition" => Self::Transition,
            "normalized" => Self::Normalized,
            "laplacian" => Self::Laplacian,
            _ => {
                return Err(invalid(
                    "operator",
                    s,
                    "expected W, transition, normalized or laplacian",
                ))
            }
        })
    }
}

impl fmt::Display for Operator {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Self::Weights => "W",
            Self::Transition => "transition",
            Self::Normalized => "normalized",
            Self::Laplacian => "laplacian",
        })
    }
}

/// Most coefficients of a polynomial filter.
pub const MAX_TAPS: usize = 16;

/// h(A) = Σ_l h_l A^l with up to [`MAX_TAPS`] coefficients.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Polynomial {
    taps: [f32; MAX_TAPS],
    len: usize,
    /// The shift operator A.
    pub operator: Operator,
}

impl Polynomial {
    /// The polynomial with coefficients h_0, h_1, ... (1 to 16 of them, finite).
    pub fn new(coefficients: &[f32], operator: Operator) -> Result<Self> {
        if coefficients.is_empty() || coefficients.len() > MAX_TAPS || !coefficients.iter().all(|c| c.is_finite()) {
            return Err(invalid(
                "polynomial",
                format!("{coefficients:?}"),
                format!("1 to {MAX_TAPS} finite coefficients"),
            ));
        }
        let mut taps = [0.0; MAX_TAPS];
        taps[..coefficients.len()].copy_from_slice(coefficients);
        Ok(Self {
            taps,
            len: coefficients.len(),
            operator,
        })
    }

    /// h_0, h_1, ...
    pub fn coefficients(&self) -> &[f32] {
        &self.taps[..self.len]
    }
}

/// (A y)_i + h x_i for every row, on the CPU. Mirror of `matvec`.
pub fn matvec_cpu(graph: &Graph, op: u32, x: &[f32], y: &[f32], h: f32) -> Vec<f32> {
    let inv_sqrt = |d: f32| if d > 0.0 { 1.0 / d.sqrt() } else { 0.0 };
    (0..graph.len())
        .into_par_iter()
        .map(|i| {
            let row = graph.row(i);
            let yi = y[i];
            let mut acc = 0f32;
            let mut wsum = 0f32;
            for (&j, &w) in row.neighbors.iter().zip(row.weights) {
                let j = j as usize;
                acc += match op {
                    2 => w * inv_sqrt(graph.degrees[j]) * y[j],
                    3 | 4 => w * (yi - y[j]),
                    _ => w * y[j],
                };
                wsum += w;
            }
            let r = match op {
                1 | 4 => {
                    if wsum > 0.0 {
                        acc / wsum
                    } else {
                        0.0
                    }
                }
                2 => acc * inv_sqrt(graph.degrees[i]),
                _ => acc,
            };
            r + h * x[i]
        })
        .collect()
}

/// (A y)_i + h x_i for three signals at once (each edge read once), on the CPU; per
/// column exactly [`matvec_cpu`]'s arithmetic. `x` None means no h x term (A y alone).
pub fn matvec3_cpu(graph: &Graph, op: u32, x: Option<(&[[f32; 3]], f32)>, y: &[[f32; 3]]) -> Vec<[f32; 3]> {
    let inv_sqrt = |d: f32| if d > 0.0 { 1.0 / d.sqrt() } else { 0.0 };
    let mut out = vec![[0f32; 3]; graph.len()];
    out.par_chunks_mut(4096).enumerate().for_each(|(c, chunk)| {
        for (k, o) in chunk.iter_mut().enumerate() {
            let i = c * 4096 + k;
            let row = graph.row(i);
            let yi = y[i];
            let mut acc = [0f32; 3];
            let mut wsum = 0f32;
            for (&j, &w) in row.neighbors.iter().zip(row.weights) {
                let j = j as usize;
                let yj = y[j];
                match op {
                    2 => {
                        let a = w * inv_sqrt(graph.degrees[j]);
                        for d in 0..3 {
                            acc[d] += a * yj[d];
                        }
                    }
                    3 | 4 => {
                        for d in 0..3 {
                            acc[d] += w * (yi[d] - yj[d]);
                        }
                    }
                    _ => {
                        for d in 0..3 {
                            acc[d] += w * yj[d];
                        }
                    }
                }
                wsum += w;
            }
            let r = match op {
                1 | 4 if wsum > 0.0 => acc.map(|a| a / wsum),
                1 | 4 => [0.0; 3],
                2 => acc.map(|a| a * inv_sqrt(graph.degrees[i])),
                _ => acc,
            };
            *o = match x {
                Some((x, h)) => [r[0] + h * x[i][0], r[1] + h * x[i][1], r[2] + h * x[i][2]],
                None => r,
            };
        }
    });
    out
}

/// h(A) applied to each coordinate on the CPU (input order): Horner's scheme as
/// [`polynomial_of_cpu`], the three coordinates in one pass over the edges.
pub fn polynomial_cpu(points: &[[f32; 3]], graph: &Graph, p: &Polynomial) -> [Vec<f32>; 3] {
    let taps = p.coefficients();
    let op = p.operator.code();
    let zero = vec![[0f32; 3]; points.len()];
    let mut y = matvec3_cpu(graph, 0, Some((points, taps[taps.len() - 1])), &zero);
    for &h in taps[..taps.len() - 1].iter().rev() {
        y = matvec3_cpu(graph, op, Some((points, h)), &y);
    }
    [0, 1, 2].map(|a| y.iter().map(|v| v[a]).collect())
}

/// Horner's scheme for one signal on the CPU. Mirror of `polynomial_of`.
pub fn polynomial_of_cpu(graph: &Graph, op: u32, taps: &[f32], x: &[f32]) -> Vec<f32> {
    // y = h_L x as (W 0) + h_L x, exactly what the kernel computes.
    let zero = vec![0f32; x.len()];
    let mut y = matvec_cpu(graph, 0, x, &zero, taps[taps.len() - 1]);
    for &h in taps[..taps.len() - 1].iter().rev() {
        y = matvec_cpu(graph, op, x, &y, h);
    }
    y
}

/// |F_i|^2 of the low-pass F = I + D^-½ W D^-½ on the CPU: the two-tap row norms.
pub fn low_pass_row_norms_cpu(graph: &Graph) -> Vec<f32> {
    linear_row_norms_cpu(graph, &low_pass())
}

/// The Haar low-pass I + D^-½ W D^-½ as a polynomial.
fn low_pass() -> Polynomial {
    Polynomial::new(&[1.0, 1.0], Operator::Normalized).expect("valid taps")
}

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

/// Records out = A y + h x over every chunk.
#[allow(clippy::too_many_arguments, reason = "one kernel's bindings")]
fn record_matvec(
    graph: &GpuGraph,
    batch: &mut Batch<'_>,
    entry: &'static str,
    op: u32,
    x: &Arc<wgpu::Buffer>,
    y: &Arc<wgpu::Buffer>,
    out: &Arc<wgpu::Buffer>,
    h: f32,
    status: &Slice,
) {
    let n = u64::from(graph.n);
    for c in &graph.chunks {
        let p = MatvecParams {
            row0: c.row0,
            rows: c.rows,
            groups_x: grid_per_item(u64::from(c.rows)).0,
            budget: SEARCH_BUDGET,
            op,
            h,
            ..Default::default()
        };
        let mut bindings = vec![
            (1, Slice::head(&graph.offsets, (n + 1) * 4)),
            (2, Slice::head(&c.buffer, (c.edges * 8).max(8))),
            (3, Slice::head(&graph.degrees, n * 4)),
            (6, Slice::head(out, n * 4)),
            (7, status.clone()),
        ];
        if entry == "matvec" {
            bindings.push((4, Slice::head(x, n * 4)));
            bindings.push((5, Slice::head(y, n * 4)));
        }
        batch.dispatch(entry, &p, bindings, grid_per_item(u64::from(c.rows)));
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
            "{long} graph rows have more than {SEARCH_BUDGET} neighbours, more than one filter pass handles; \
             cap the radius graph (radius:T,MAX)"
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
        record_matvec(graph, &mut batch, "matvec", op, x, &ping, &pong, h, status);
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
        "gather",
        &p,
        vec![
            (4, Slice::head(&input, n * 4)),
            (6, Slice::head(&out, n * 4)),
            (8, Slice::head(&graph.perm, n * 4)),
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
            "add_squares",
            &p,
            vec![(4, Slice::head(v, n * 4)), (6, Slice::head(acc, n * 4))],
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
    record_matvec(graph, batch, "matvec", 0, x, &zero, out, s, status);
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
pub(crate) fn finish_on_gpu(graph: &GpuGraph, values: &Arc<wgpu::Buffer>, finish: super::Finish) -> Arc<wgpu::Buffer> {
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
        op: u32::from(finish.root),
        weight: finish.alpha,
        ..Default::default()
    };
    let mut batch = Batch::new(ctx);
    batch.dispatch(
        "finish_scores",
        &p,
        vec![
            (4, Slice::head(values, n * 4)),
            (6, Slice::head(&out, n * 4)),
            (8, Slice::head(&graph.perm, n * 4)),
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

/// The two taps (h0, h1) of a one- or two-tap polynomial.
fn linear_taps(p: &Polynomial) -> (f32, f32) {
    let t = p.coefficients();
    (t[0], t.get(1).copied().unwrap_or(0.0))
}

/// ‖(h0 I + h1 A)_i‖² exactly, on the CPU. Mirror of `row_norms_linear`.
pub fn linear_row_norms_cpu(graph: &Graph, p: &Polynomial) -> Vec<f32> {
    let (h0, h1) = linear_taps(p);
    let op = p.operator.code();
    let inv_sqrt = |d: f32| if d > 0.0 { 1.0 / d.sqrt() } else { 0.0 };
    (0..graph.len())
        .into_par_iter()
        .map(|i| {
            let row = graph.row(i);
            let si = inv_sqrt(graph.degrees[i]);
            let (mut norm2, mut wsq, mut wsum) = (0f32, 0f32, 0f32);
            for (&j, &w) in row.neighbors.iter().zip(row.weights) {
                let a = w * si * inv_sqrt(graph.degrees[j as usize]);
                norm2 += a * a;
                wsq += w * w;
                wsum += w;
            }
            let (off, diag) = match op {
                1 if wsum > 0.0 => (wsq / (wsum * wsum), 0.0),
                1 => (0.0, 0.0),
                2 => (norm2, 0.0),
                3 => (wsq, wsum),
                _ => (wsq, 0.0),
            };
            let d = h0 + h1 * diag;
            d * d + h1 * h1 * off
        })
        .collect()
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
            budget: SEARCH_BUDGET,
            op: p.operator.code(),
            h: h0,
            weight: h1,
            ..Default::default()
        };
        let bindings = vec![
            (1, Slice::head(&graph.offsets, (n + 1) * 4)),
            (2, Slice::head(&c.buffer, (c.edges * 8).max(8))),
            (3, Slice::head(&graph.degrees, n * 4)),
            (6, Slice::head(&out, n * 4)),
            (7, status.clone()),
        ];
        batch.dispatch("row_norms_linear", &params, bindings, grid_per_item(u64::from(c.rows)));
    }
    batch.submit();
    check_status(graph, &status)?;
    Ok(out)
}

/// Records and submits `count` mat-vecs A x of the first coordinate in one batch (for
/// benchmarks; the caller waits).
pub(crate) fn submit_matvecs(graph: &GpuGraph, op: Operator, count: usize) {
    let status = status_buffer(graph);
    let out = signal(graph, "bench.matvec.out");
    let zero = signal(graph, "filter.zero");
    let mut batch = Batch::new(graph.context());
    batch.clear(Slice::head(&zero, u64::from(graph.n).max(1) * 4));
    for _ in 0..count {
        record_matvec(
            graph,
            &mut batch,
            "matvec",
            op.code(),
            &zero,
            &graph.sorted[0],
            &out,
            0.0,
            &status,
        );
    }
    batch.submit();
}
