//! The CPU mirror of graph_matvec.wgsl: the operators' mat-vecs, Horner's scheme and the
//! exact row norms of one- and two-tap filters, on a graph in input order.

use super::{linear_taps, low_pass, Polynomial};
use crate::graph::Graph;
use pcresample_shaders::consts::{OP_HIGH_PASS, OP_LAPLACIAN, OP_NORMALIZED, OP_TRANSITION, OP_WEIGHTS};
use rayon::prelude::*;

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
                    OP_NORMALIZED => w * inv_sqrt(graph.degrees[j]) * y[j],
                    OP_LAPLACIAN | OP_HIGH_PASS => w * (yi - y[j]),
                    _ => w * y[j],
                };
                wsum += w;
            }
            let r = match op {
                OP_TRANSITION | OP_HIGH_PASS => {
                    if wsum > 0.0 {
                        acc / wsum
                    } else {
                        0.0
                    }
                }
                OP_NORMALIZED => acc * inv_sqrt(graph.degrees[i]),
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
                    OP_NORMALIZED => {
                        let a = w * inv_sqrt(graph.degrees[j]);
                        for d in 0..3 {
                            acc[d] += a * yj[d];
                        }
                    }
                    OP_LAPLACIAN | OP_HIGH_PASS => {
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
                OP_TRANSITION | OP_HIGH_PASS if wsum > 0.0 => acc.map(|a| a / wsum),
                OP_TRANSITION | OP_HIGH_PASS => [0.0; 3],
                OP_NORMALIZED => acc.map(|a| a * inv_sqrt(graph.degrees[i])),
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
    let mut y = matvec3_cpu(graph, OP_WEIGHTS, Some((points, taps[taps.len() - 1])), &zero);
    for &h in taps[..taps.len() - 1].iter().rev() {
        y = matvec3_cpu(graph, op, Some((points, h)), &y);
    }
    [0, 1, 2].map(|a| y.iter().map(|v| v[a]).collect())
}

/// Horner's scheme for one signal on the CPU. Mirror of `polynomial_of`.
pub fn polynomial_of_cpu(graph: &Graph, op: u32, taps: &[f32], x: &[f32]) -> Vec<f32> {
    // y = h_L x as (W 0) + h_L x, exactly what the kernel computes.
    let zero = vec![0f32; x.len()];
    let mut y = matvec_cpu(graph, OP_WEIGHTS, x, &zero, taps[taps.len() - 1]);
    for &h in taps[..taps.len() - 1].iter().rev() {
        y = matvec_cpu(graph, op, x, &y, h);
    }
    y
}

/// |F_i|^2 of the low-pass F = I + D^-½ W D^-½ on the CPU: the two-tap row norms.
pub fn low_pass_row_norms_cpu(graph: &Graph) -> Vec<f32> {
    linear_row_norms_cpu(graph, &low_pass())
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
                OP_TRANSITION if wsum > 0.0 => (wsq / (wsum * wsum), 0.0),
                OP_TRANSITION => (0.0, 0.0),
                OP_NORMALIZED => (norm2, 0.0),
                OP_LAPLACIAN => (wsq, wsum),
                _ => (wsq, 0.0),
            };
            let d = h0 + h1 * diag;
            d * d + h1 * h1 * off
        })
        .collect()
}
