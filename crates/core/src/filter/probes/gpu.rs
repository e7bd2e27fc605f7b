//! The probe recurrences on the GPU (graph_probes.wgsl), a block of probes per dispatch.
//! Mirror: [`super::cpu`].

use super::{probe_key, steps, to_f32};
use crate::error::Result;
use crate::filter::chebyshev::{cutoff_for_band, damped_step, IdealLowPass, LeverageInfo};
use crate::filter::ops::{self, Polynomial};
use crate::gpu::buffers::{Slice, STORAGE};
use crate::gpu::dispatch::{grid, grid_per_item, Batch};
use crate::gpu::readback::read_f32;
use crate::graph::gpu::GpuGraph;
use pcresample_shaders::bind::graph_probes;
use pcresample_shaders::consts::{ITEMS_PER_THREAD, WORKGROUP_SIZE};
use pcresample_shaders::consts::{PROBE_RANDOM, PROBE_SIGNAL};
use pcresample_shaders::layout::ProbeParams;
use pcresample_shaders::Kernel;
use std::sync::Arc;

/// Most probes per GPU block.
const MAX_BLOCK: u32 = 64;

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

/// The polynomial a block's recurrence applies: coefficients `c` (Chebyshev when
/// `chebyshev`), to the probes or, with `start`, to that signal.
#[derive(Clone, Copy)]
struct Recurrence<'a> {
    c: &'a [f32],
    chebyshev: bool,
    start: Option<&'a Arc<wgpu::Buffer>>,
}

/// Records the recurrence for probes first..first+block of one block: returns the buffer
/// that holds the last u after each step (for moments, called with `moment`).
fn record_block(
    graph: &GpuGraph,
    batch: &mut Batch<'_>,
    b: &Blocks,
    base: ProbeParams,
    r: &Recurrence,
    status: &Slice,
    mut moment: impl FnMut(&mut Batch<'_>, &Arc<wgpu::Buffer>, u32),
) {
    let Recurrence { c, chebyshev, start } = *r;
    let n = u64::from(graph.n);
    let items = n * u64::from(base.block);
    let bytes = items * 4;
    let init = ProbeParams {
        groups_x: grid_per_item(items).0,
        gamma: c[0],
        source: if start.is_some() { PROBE_SIGNAL } else { PROBE_RANDOM },
        ..base
    };
    // The random mode reads no signal: the permutation stands in for the unused binding.
    let signal = match start {
        Some(x) => Slice::head(x, bytes),
        None => Slice::head(&graph.perm, n * 4),
    };
    batch.dispatch(
        Kernel::ProbeInit,
        &init,
        vec![
            (graph_probes::U, signal),
            (graph_probes::OUT, Slice::head(&b.p, bytes)),
            (graph_probes::ACC, Slice::head(&b.acc, bytes)),
            (graph_probes::PERM, Slice::head(&graph.perm, n * 4)),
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
                Kernel::ProbeStep,
                &p,
                vec![
                    (graph_probes::OFFSETS, Slice::head(&graph.offsets, (n + 1) * 4)),
                    (graph_probes::EDGES, Slice::head(&ch.buffer, (ch.edges * 8).max(8))),
                    (graph_probes::DEGREES, Slice::head(&graph.degrees, n * 4)),
                    (graph_probes::U, Slice::head(cur, bytes)),
                    (graph_probes::OUT, Slice::head(other, bytes)),
                    (graph_probes::ACC, Slice::head(&b.acc, bytes)),
                    (graph_probes::STATUS, status.clone()),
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
        budget: graph.context().loop_budget(),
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
        let r = Recurrence {
            c,
            chebyshev,
            start: None,
        };
        record_block(graph, &mut batch, &b, base, &r, &status, |_, _, _| {});
        let sq = ProbeParams {
            groups_x: grid_per_item(n).0,
            inv_probes: 1.0 / probes as f32,
            ..base
        };
        batch.dispatch(
            Kernel::ProbeSquare,
            &sq,
            vec![
                (graph_probes::ACC, Slice::head(&b.acc, n * u64::from(block) * 4)),
                (graph_probes::SCORE, Slice::head(&score, n * 4)),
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
            &Recurrence {
                c: &with_first_one(&zeros),
                chebyshev: true,
                start: None,
            },
            &status,
            |batch, u, slot| {
                let g = grid(items, per_group);
                let p = ProbeParams {
                    slot,
                    groups_x: g.0,
                    ..base
                };
                batch.dispatch(
                    Kernel::ProbeMoment,
                    &p,
                    vec![
                        (graph_probes::U, Slice::head(u, items * 4)),
                        (graph_probes::ACC, Slice::head(&acc, items * 4)),
                        (graph_probes::PARTIALS, Slice::head(&part, size)),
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
        count: crate::filter::chebyshev::count_above(theta, &m),
    };
    let mut responses = Vec::new();
    let status = ops::new_status(graph);
    for x in signals {
        // One block of one "probe": the signal itself; its accumulator is the response.
        let b = Blocks::new(graph, 1);
        let mut batch = Batch::new(ctx);
        let base = base_params(graph, 2, (0, 0), 0, 1);
        let r = Recurrence {
            c: &c,
            chebyshev: true,
            start: Some(x),
        };
        record_block(graph, &mut batch, &b, base, &r, &status, |_, _, _| {});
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
