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
//!
//! `cpu.rs` is the mirror, `gpu.rs` drives graph_probes.wgsl.

mod cpu;
mod gpu;

pub use cpu::{ideal_low_pass_cpu, leverage_scores_cpu, polynomial_row_norms_cpu};
pub use gpu::{ideal_low_pass_on_gpu, leverage_scores_on_gpu, polynomial_row_norms_on_gpu};

use crate::gpu::random::{pcg_hash, random_u32, stream_key};

/// Generator stream of the probes.
const PROBE_STREAM: u32 = 16;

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

fn to_f32(c: &[f64]) -> Vec<f32> {
    #[allow(clippy::cast_possible_truncation, reason = "coefficients in f32")]
    c.iter().map(|&v| v as f32).collect()
}
