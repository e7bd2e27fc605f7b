//! Quantities of h(A) itself, estimated from random ±1 probe vectors z: since
//! E[((F z)_i)²] = Σ_j F_ij² = ‖F_i‖², the mean of ((F z_r)_i)² over R probes estimates the
//! row norms of any filter F. Used for the rotation-variant distribution of polynomial
//! filters (exact formula instead for one or two taps) and for the leverage scores of the
//! ideal low-pass (F the Chebyshev step, see [`super::chebyshev`]).
//!
//! GPU: graph_probes.wgsl processes a block of probes at once (probe-major, cell order;
//! the block is as large as one binding allows, at most 64), so the number of dispatches
//! does not grow with R. CPU: the same recurrences in f32 in input order (the mirror).
//! Probe r at input point i is ±1 from the PCG hash of (seed, r, i): both paths use the
//! identical probes.

use super::chebyshev::{cutoff_for_band, damped_step, IdealLowPass, LeverageInfo};
use super::ops::{self, Polynomial};
use crate::error::Result;
use crate::gpu::buffers::{Slice, STORAGE};
use crate::gpu::dispatch::{grid, grid_per_item, Batch};
use crate::gpu::graph::{GpuGraph, SEARCH_BUDGET};
use crate::gpu::readback::read_f32;
use crate::graph::Graph;
use crate::sample::random::{pcg_hash, random_u32, stream_key};
use pcresample_shaders::consts::{ITEMS_PER_THREAD, WORKGROUP_SIZE};
use pcresample_shaders::layout::ProbeParams;
use rayon::prelude::*;
use std::sync::Arc;

/// Generator stream of the probes.
const PROBE_STREAM: u32 = 16;
/// Most probes per GPU block.
const MAX_BLOCK: u32 = 64;

/// ±1 of probe `r` at input point `i`. Mirror of `probe_sign`.
pub fn probe_sign(key: (u32, u32), r: u32, i: u32) -> f32 {
    if random_u32((key.0 ^ pcg_hash(r), key.1), i) >> 31 == 1 {
        1.0
    } else {
        -1.0
    }
}

fn probe_key(seed: u64) -> (u32, u32) {
    stream_key(seed, PROBE_STREAM)
}

/// Probes per CPU block (point-major, so each edge reads a run of contiguous values).
const CPU_BLOCK: u32 = 16;

/// One step for a block of `b` signals stored point-major (entry i * b + r): alpha (A u) +
/// beta prev, with A from `op` (0 W, 1 D⁻¹W, 2 D^-½WD^-½, 3 D − W). Per signal exactly
/// the arithmetic of `probe_step`.
fn step_block_cpu(graph: &Graph, op: u32, b: usize, cur: &[f32], prev: &[f32], s: Step) -> Vec<f32> {
    const ROWS: usize = 256;
    let inv_sqrt = |d: f32| if d > 0.0 { 1.0 / d.sqrt() } else { 0.0 };
    let mut next = vec![0f32; cur.len()];
    next.par_chunks_mut(b * ROWS).enumerate().for_each(|(c, chunk)| {
        let mut sum = vec![0f32; b];
        for (k, o) in chunk.chunks_mut(b).enumerate() {
            let i = c * ROWS + k;
            let row = graph.row(i);
            let ui = &cur[i * b..(i + 1) * b];
            sum.fill(0.0);
            let mut wsum = 0f32;
            for (&j, &w) in row.neighbors.iter().zip(row.weights) {
                let j = j as usize;
                let uj = &cur[j * b..(j + 1) * b];
                match op {
                    2 => {
                        let a = w * inv_sqrt(graph.degrees[j]);
                        sum.iter_mut().zip(uj).for_each(|(t, &v)| *t += a * v);
                    }
                    3 => sum
                        .iter_mut()
                        .zip(ui.iter().zip(uj))
                        .for_each(|(t, (&x, &y))| *t += w * (x - y)),
                    _ => sum.iter_mut().zip(uj).for_each(|(t, &v)| *t += w * v),
                }
                wsum += w;
            }
            let si = inv_sqrt(graph.degrees[i]);
            for (r, out) in o.iter_mut().enumerate() {
                let au = match op {
                    1 if wsum > 0.0 => sum[r] / wsum,
                    1 => 0.0,
                    2 => sum[r] * si,
                    _ => sum[r],
                };
                *out = s.alpha * au + s.beta * prev[i * b + r];
            }
        }
    });
    next
}

/// One recurrence step: what `probe_step` does to a block, as (alpha, beta, gamma).
#[derive(Debug, Clone, Copy)]
struct Step {
    alpha: f32,
    beta: f32,
    gamma: f32,
}

/// The steps of a recurrence after u_0 = z, acc = gamma_0 z: a power series (u_l = A u_l-1)
/// or the Chebyshev recurrence (u_1 = A z, u_k = 2 A u_k-1 − u_k-2).
fn steps(coefficients: &[f32], chebyshev: bool) -> Vec<Step> {
    coefficients[1..]
        .iter()
        .enumerate()
        .map(|(k, &gamma)| {
            if chebyshev && k > 0 {
                Step {
                    alpha: 2.0,
                    beta: -1.0,
                    gamma,
                }
            } else {
                Step {
                    alpha: 1.0,
                    beta: 0.0,
                    gamma,
                }
            }
        })
        .collect()
}

/// The probes first..first+b at every point, point-major.
fn probe_block(n: usize, key: (u32, u32), first: u32, b: u32) -> Vec<f32> {
    let mut z = Vec::with_capacity(n * b as usize);
    for i in 0..n {
        #[allow(clippy::cast_possible_truncation, reason = "point indices are u32")]
        z.extend((first..first + b).map(|r| probe_sign(key, r, i as u32)));
    }
    z
}

/// The recurrence from a block z of `b` signals (point-major) on the CPU: acc = Σ_k c_k
/// p_k(A) z, and the moments z · p_k(A) z summed over the block when asked.
fn run_cpu(
    graph: &Graph,
    op: u32,
    b: usize,
    z: Vec<f32>,
    c: &[f32],
    chebyshev: bool,
    moments: bool,
) -> (Vec<f32>, Vec<f64>) {
    let dot = |u: &[f32]| z.iter().zip(u).map(|(&a, &b)| f64::from(a * b)).sum::<f64>();
    let mut m = Vec::new();
    let mut acc: Vec<f32> = z.iter().map(|&v| c[0] * v).collect();
    let mut prev = vec![0f32; z.len()];
    let mut cur = z.clone();
    if moments {
        m.push(dot(&cur));
    }
    for s in steps(c, chebyshev) {
        let next = step_block_cpu(graph, op, b, &cur, &prev, s);
        for (a, &v) in acc.iter_mut().zip(&next) {
            *a += s.gamma * v;
        }
        if moments {
            m.push(dot(&next));
        }
        prev = cur;
        cur = next;
    }
    (acc, m)
}

/// Mean over the probes of ((F z_r)_i)² on the CPU, F = Σ_k c_k p_k(A) (a power series or
/// a Chebyshev series), and the mean moments.
fn probe_norms_cpu(graph: &Graph, op: u32, probes: u32, seed: u64, c: &[f32], chebyshev: bool) -> Vec<f32> {
    let key = probe_key(seed);
    let inv = 1.0 / probes as f32;
    let mut score = vec![0f32; graph.len()];
    for first in (0..probes).step_by(CPU_BLOCK as usize) {
        let b = CPU_BLOCK.min(probes - first);
        let z = probe_block(graph.len(), key, first, b);
        let (acc, _) = run_cpu(graph, op, b as usize, z, c, chebyshev, false);
        for (s, a) in score.iter_mut().zip(acc.chunks(b as usize)) {
            *s += inv * a.iter().map(|v| v * v).sum::<f32>();
        }
    }
    score
}

fn moments_cpu(graph: &Graph, probes: u32, seed: u64, order: u32) -> Vec<f64> {
    let key = probe_key(seed);
    let c = vec![0f32; order as usize + 1];
    let mut m = vec![0f64; order as usize + 1];
    for first in (0..probes).step_by(CPU_BLOCK as usize) {
        let b = CPU_BLOCK.min(probes - first);
        let z = probe_block(graph.len(), key, first, b);
        let (_, mr) = run_cpu(graph, 2, b as usize, z, &c, true, true);
        for (a, b) in m.iter_mut().zip(mr) {
            *a += b;
        }
    }
    m.iter_mut().for_each(|v| *v /= f64::from(probes));
    m
}

fn to_f32(c: &[f64]) -> Vec<f32> {
    #[allow(clippy::cast_possible_truncation, reason = "coefficients in f32")]
    c.iter().map(|&v| v as f32).collect()
}

/// Leverage scores of the ideal low-pass on the CPU (`graph` symmetrised, input order).
pub fn leverage_scores_cpu(graph: &Graph, f: &IdealLowPass) -> (Vec<f32>, LeverageInfo) {
    let (scores, _, info) = ideal_low_pass_cpu(graph, f, &[]);
    (scores, info)
}

/// The ideal low-pass on the CPU (`graph` symmetrised, input order): the leverage scores,
/// the band-limited responses F x of the `signals`, and the cutoff.
pub fn ideal_low_pass_cpu(
    graph: &Graph,
    f: &IdealLowPass,
    signals: &[&[f32]],
) -> (Vec<f32>, Vec<Vec<f32>>, LeverageInfo) {
    if f.band as usize >= graph.len() {
        let all = LeverageInfo {
            cutoff: -1.0,
            count: graph.len() as f64,
        };
        return (
            vec![1.0; graph.len()],
            signals.iter().map(|x| x.to_vec()).collect(),
            all,
        );
    }
    let m = moments_cpu(graph, f.probes, f.seed, f.order);
    let theta = cutoff_for_band(&m, f64::from(f.band));
    let c = to_f32(&damped_step(theta, f.order));
    let info = LeverageInfo {
        cutoff: theta.cos(),
        count: super::chebyshev::count_above(theta, &m),
    };
    let responses = signals
        .iter()
        .map(|x| run_cpu(graph, 2, 1, x.to_vec(), &c, true, false).0)
        .collect();
    (probe_norms_cpu(graph, 2, f.probes, f.seed, &c, true), responses, info)
}

/// ‖h(A)_i‖² on the CPU: exact for one or two taps, else from `probes` probes.
pub fn polynomial_row_norms_cpu(graph: &Graph, p: &Polynomial, probes: u32, seed: u64) -> Vec<f32> {
    let taps = p.coefficients();
    if taps.len() <= 2 {
        return ops::linear_row_norms_cpu(graph, p);
    }
    probe_norms_cpu(graph, p.operator.code(), probes, seed, taps, false)
}

/// Probes per GPU block for n points.
fn block_size(graph: &GpuGraph, probes: u32) -> u32 {
    let per_probe = u64::from(graph.n.max(1)) * 4;
    let fit = u32::try_from(graph.context().max_binding() / per_probe).unwrap_or(u32::MAX);
    probes.min(MAX_BLOCK).min(fit.max(1))
}

/// The block buffers of the GPU recurrences.
struct Blocks {
    p: Arc<wgpu::Buffer>,
    q: Arc<wgpu::Buffer>,
    acc: Arc<wgpu::Buffer>,
    block: u32,
}

impl Blocks {
    fn new(graph: &GpuGraph, probes: u32) -> Self {
        let ctx = graph.context();
        let block = block_size(graph, probes);
        let size = (u64::from(block) * u64::from(graph.n) * 4).max(16);
        let get = |l: &str| ctx.pool.get(&ctx.device, l, size, STORAGE, ctx.max_binding());
        Self {
            p: get("probes.p"),
            q: get("probes.q"),
            acc: get("probes.acc"),
            block,
        }
    }
}

/// Records the recurrence for probes first..first+block of one block: returns the buffer
/// that holds the last u after each step (for moments, called with `moment`).
#[allow(clippy::too_many_arguments, reason = "one recurrence's parameters")]
fn record_block(
    graph: &GpuGraph,
    batch: &mut Batch<'_>,
    b: &Blocks,
    base: ProbeParams,
    c: &[f32],
    chebyshev: bool,
    status: &Slice,
    start: Option<&Arc<wgpu::Buffer>>,
    mut moment: impl FnMut(&mut Batch<'_>, &Arc<wgpu::Buffer>, u32),
) {
    let n = u64::from(graph.n);
    let items = n * u64::from(base.block);
    let bytes = items * 4;
    let init = ProbeParams {
        groups_x: grid_per_item(items).0,
        gamma: c[0],
        slot: u32::from(start.is_some()),
        ..base
    };
    // The random mode reads no signal: the permutation stands in for the unused binding.
    let signal = match start {
        Some(x) => Slice::head(x, bytes),
        None => Slice::head(&graph.perm, n * 4),
    };
    batch.dispatch(
        "probe_init",
        &init,
        vec![
            (4, signal),
            (5, Slice::head(&b.p, bytes)),
            (6, Slice::head(&b.acc, bytes)),
            (8, Slice::head(&graph.perm, n * 4)),
        ],
        grid_per_item(items),
    );
    batch.clear(Slice::head(&b.q, bytes));
    moment(batch, &b.p, 0);
    let (mut cur, mut other) = (&b.p, &b.q);
    for (k, s) in steps(c, chebyshev).into_iter().enumerate() {
        for ch in &graph.chunks {
            let rows_items = u64::from(ch.rows) * u64::from(base.block);
            let p = ProbeParams {
                row0: ch.row0,
                rows: ch.rows,
                groups_x: grid_per_item(rows_items).0,
                alpha: s.alpha,
                beta: s.beta,
                gamma: s.gamma,
                ..base
            };
            batch.dispatch(
                "probe_step",
                &p,
                vec![
                    (1, Slice::head(&graph.offsets, (n + 1) * 4)),
                    (2, Slice::head(&ch.buffer, (ch.edges * 8).max(8))),
                    (3, Slice::head(&graph.degrees, n * 4)),
                    (4, Slice::head(cur, bytes)),
                    (5, Slice::head(other, bytes)),
                    (6, Slice::head(&b.acc, bytes)),
                    (7, status.clone()),
                ],
                grid_per_item(rows_items),
            );
        }
        #[allow(clippy::cast_possible_truncation, reason = "order <= 1000")]
        moment(batch, other, k as u32 + 1);
        std::mem::swap(&mut cur, &mut other);
    }
}

fn base_params(graph: &GpuGraph, op: u32, key: (u32, u32), first: u32, block: u32) -> ProbeParams {
    ProbeParams {
        n: graph.n,
        block,
        op,
        first_probe: first,
        k0: key.0,
        k1: key.1,
        budget: SEARCH_BUDGET,
        ..Default::default()
    }
}

/// Mean ((F z_r)_i)² on the GPU into a new n-f32 buffer (cell order).
fn probe_norms_gpu(
    graph: &GpuGraph,
    op: u32,
    probes: u32,
    seed: u64,
    c: &[f32],
    chebyshev: bool,
) -> Result<Arc<wgpu::Buffer>> {
    let ctx = graph.context();
    let n = u64::from(graph.n);
    let key = probe_key(seed);
    let b = Blocks::new(graph, probes);
    let score = ctx
        .pool
        .get(&ctx.device, "probes.score", (n * 4).max(16), STORAGE, ctx.max_binding());
    let status = ops::new_status(graph);
    let mut clear = Batch::new(ctx);
    clear.clear(Slice::head(&score, (n * 4).max(4)));
    clear.submit();
    let mut first = 0;
    while first < probes && n > 0 {
        let block = b.block.min(probes - first);
        let base = base_params(graph, op, key, first, block);
        let mut batch = Batch::new(ctx);
        record_block(graph, &mut batch, &b, base, c, chebyshev, &status, None, |_, _, _| {});
        let sq = ProbeParams {
            groups_x: grid_per_item(n).0,
            inv_probes: 1.0 / probes as f32,
            ..base
        };
        batch.dispatch(
            "probe_square",
            &sq,
            vec![
                (6, Slice::head(&b.acc, n * u64::from(block) * 4)),
                (10, Slice::head(&score, n * 4)),
            ],
            grid_per_item(n),
        );
        batch.submit();
        first += block;
    }
    ops::status_ok(graph, &status)?;
    Ok(score)
}

fn moments_gpu(graph: &GpuGraph, probes: u32, seed: u64, order: u32) -> Result<Vec<f64>> {
    let ctx = graph.context();
    let n = u64::from(graph.n);
    let key = probe_key(seed);
    let b = Blocks::new(graph, probes);
    let per_group = u64::from(WORKGROUP_SIZE) * u64::from(ITEMS_PER_THREAD);
    let groups = u32::try_from((n * u64::from(b.block)).div_ceil(per_group).max(1)).unwrap_or(u32::MAX);
    let slots = u64::from(order) + 1;
    let size = slots * u64::from(groups) * 4;
    let partials = ctx
        .pool
        .get(&ctx.device, "probes.moments", size, STORAGE, ctx.max_binding());
    let status = ops::new_status(graph);
    let mut clear = Batch::new(ctx);
    clear.clear(Slice::head(&partials, size));
    clear.submit();
    let zeros = vec![0f32; order as usize + 1];
    let mut first = 0;
    while first < probes {
        let block = b.block.min(probes - first);
        let base = ProbeParams {
            groups,
            ..base_params(graph, 2, key, first, block)
        };
        let items = n * u64::from(block);
        let mut batch = Batch::new(ctx);
        let acc = b.acc.clone();
        let part = partials.clone();
        record_block(
            graph,
            &mut batch,
            &b,
            ProbeParams { gamma: 1.0, ..base },
            &with_first_one(&zeros),
            true,
            &status,
            None,
            |batch, u, slot| {
                let g = grid(items, per_group);
                let p = ProbeParams {
                    slot,
                    groups_x: g.0,
                    ..base
                };
                batch.dispatch(
                    "probe_moment",
                    &p,
                    vec![
                        (4, Slice::head(u, items * 4)),
                        (6, Slice::head(&acc, items * 4)),
                        (9, Slice::head(&part, size)),
                    ],
                    g,
                );
            },
        );
        batch.submit();
        first += block;
    }
    ops::status_ok(graph, &status)?;
    let v = read_f32(ctx, Slice::head(&partials, size))?;
    Ok(v.chunks(groups as usize)
        .map(|c| c.iter().map(|&x| f64::from(x)).sum::<f64>() / f64::from(probes))
        .collect())
}

/// Coefficients (1, 0, 0, ...): acc keeps z itself (the moments pass reads it back as z).
fn with_first_one(zeros: &[f32]) -> Vec<f32> {
    let mut c = zeros.to_vec();
    c[0] = 1.0;
    c
}

/// Leverage scores of the ideal low-pass on the GPU (`graph` symmetrised), cell order.
pub fn leverage_scores_on_gpu(graph: &GpuGraph, f: &IdealLowPass) -> Result<(Arc<wgpu::Buffer>, LeverageInfo)> {
    let (scores, _, info) = ideal_low_pass_on_gpu(graph, f, &[])?;
    Ok((scores, info))
}

/// The ideal low-pass on the GPU (`graph` symmetrised, cell order): the leverage scores,
/// the band-limited responses F x of the `signals` (n f32 each, cell order) and the cutoff.
pub fn ideal_low_pass_on_gpu(
    graph: &GpuGraph,
    f: &IdealLowPass,
    signals: &[Arc<wgpu::Buffer>],
) -> Result<(Arc<wgpu::Buffer>, Vec<Arc<wgpu::Buffer>>, LeverageInfo)> {
    f.validate()?;
    let ctx = graph.context();
    if f.band >= graph.n {
        let ones = vec![1f32; graph.n as usize];
        let b = ctx.pool.get(
            &ctx.device,
            "probes.score",
            (u64::from(graph.n) * 4).max(16),
            STORAGE,
            ctx.max_binding(),
        );
        ctx.queue.write_buffer(&b, 0, bytemuck::cast_slice(&ones));
        return Ok((
            b,
            signals.to_vec(),
            LeverageInfo {
                cutoff: -1.0,
                count: f64::from(graph.n),
            },
        ));
    }
    let m = moments_gpu(graph, f.probes, f.seed, f.order)?;
    let theta = cutoff_for_band(&m, f64::from(f.band));
    let c = to_f32(&damped_step(theta, f.order));
    let info = LeverageInfo {
        cutoff: theta.cos(),
        count: super::chebyshev::count_above(theta, &m),
    };
    let mut responses = Vec::new();
    let status = ops::new_status(graph);
    for x in signals {
        // One block of one "probe": the signal itself; its accumulator is the response.
        let b = Blocks::new(graph, 1);
        let mut batch = Batch::new(ctx);
        let base = base_params(graph, 2, (0, 0), 0, 1);
        record_block(graph, &mut batch, &b, base, &c, true, &status, Some(x), |_, _, _| {});
        batch.submit();
        responses.push(b.acc);
    }
    ops::status_ok(graph, &status)?;
    Ok((probe_norms_gpu(graph, 2, f.probes, f.seed, &c, true)?, responses, info))
}

/// ‖h(A)_i‖² on the GPU (cell order): exact for one or two taps, else from probes.
pub fn polynomial_row_norms_on_gpu(
    graph: &GpuGraph,
    p: &Polynomial,
    probes: u32,
    seed: u64,
) -> Result<Arc<wgpu::Buffer>> {
    let taps = p.coefficients();
    if taps.len() <= 2 {
        return ops::linear_row_norms_on_gpu(graph, p);
    }
    probe_norms_gpu(graph, p.operator.code(), probes, seed, taps, false)
}
