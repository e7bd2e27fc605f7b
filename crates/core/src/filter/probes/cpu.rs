//! The CPU mirror of graph_probes.wgsl: the probe recurrences in f32, input order, in blocks.

use super::{probe_key, probe_sign, steps, to_f32, Step};
use crate::filter::chebyshev::{cutoff_for_band, damped_step, IdealLowPass, LeverageInfo};
use crate::filter::ops::{self, Polynomial};
use crate::graph::Graph;
use pcresample_shaders::consts::{OP_LAPLACIAN, OP_NORMALIZED, OP_TRANSITION};
use rayon::prelude::*;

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
                    OP_NORMALIZED => {
                        let a = w * inv_sqrt(graph.degrees[j]);
                        sum.iter_mut().zip(uj).for_each(|(t, &v)| *t += a * v);
                    }
                    OP_LAPLACIAN => sum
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
                    OP_TRANSITION if wsum > 0.0 => sum[r] / wsum,
                    OP_TRANSITION => 0.0,
                    OP_NORMALIZED => sum[r] * si,
                    _ => sum[r],
                };
                *out = s.alpha * au + s.beta * prev[i * b + r];
            }
        }
    });
    next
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
        count: crate::filter::chebyshev::count_above(theta, &m),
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
