//! The stratified sampler: probability-proportional-to-size sampling without replacement,
//! drawn systematically along a spatial order, so that the sample follows the scores and
//! still spreads over the surface like a blue-noise sample.
//!
//! 1. The uniform floor f lifts every weight: v_i = w_i + β with β = f S / ((1 - f) N), S =
//!    Σ w (the same distribution as the other samplers' π' = (1 - f) π + f / N).
//! 2. Inclusion probabilities p_i = min(1, g v_i), the gain g solved on the host so that
//!    Σ p = M ([`solve_gain`]: the largest weights are capped at 1, the rest scaled up).
//! 3. The points are laid out along the grid's Morton order (the graph's cell order), the
//!    CDF of p built in that order, and M positions (k + u) T / M, k = 0..M with one uniform
//!    u, taken from it (systematic sampling: [`super::cpu::draw_systematic`]). Each point
//!    spans at most one step, so it is taken at most once, with probability exactly p_i
//!    (Madow's systematic πps design), and neighbours along the curve share the steps:
//!    no region of the order receives more or fewer points than its Σ p, give or take one.
//!
//! The design weight of a kept point is 1 / p_i ([`super::Design::Capped`]). Both paths
//! compute v, g and p with the same f32 operations (an add, then a product: no fused
//! multiply-add can change a bit), g in f64 on the host from the same f32 values, and draw
//! with the systematic sampler's mirrored kernels, so the GPU keeps what the CPU keeps.

#![allow(
    clippy::cast_possible_truncation,
    reason = "point indices are below 2^32: SampleRequest::validate checks n"
)]

pub(crate) mod gpu;

use super::cpu::{build_cdf_owned, cdf_total_of, draw_systematic, runs};
use super::random::streams;
use super::{check_weights, too_few_positive, Sample, SampleRequest};
use crate::error::{invalid, Result};
use crate::gpu::random::{random_u32, stream_key, unit_open};
use rayon::prelude::*;

/// The uniform floor that `stratified` uses unless told otherwise: 40% of the inclusion
/// probability follows the scores, 60% is even (measured on the real scans with the
/// covariance filter: 0.55 loses coverage on several, see EVALUATION.md).
pub const DEFAULT_FLOOR: f32 = 0.6;

/// Capping iterations before the exact sort-based solve takes over.
const MAX_ROUNDS: usize = 64;

/// β of the floor f for weights summing to `total` (f32, as the kernels hold it) over `n`
/// points: v = w + β. A floor of 1 never reaches here: both paths sample ones with no floor
/// instead (`uniform_instead`).
pub fn lift(floor: f32, total: f32, n: usize) -> f32 {
    if floor <= 0.0 || n == 0 || total <= 0.0 {
        return 0.0;
    }
    #[allow(clippy::cast_precision_loss, reason = "N in f64")]
    let beta = f64::from(floor) * f64::from(total) / ((1.0 - f64::from(floor)) * n as f64);
    beta as f32
}

/// A floor of 1 ignores the scores: the request becomes one over equal weights with no
/// floor (`Some(request)`), on both paths.
pub(crate) fn uniform_instead(request: &SampleRequest) -> Option<SampleRequest> {
    (request.uniform_floor >= 1.0).then_some(SampleRequest {
        uniform_floor: 0.0,
        ..*request
    })
}

/// The lifted weights v_i = w_i + β.
pub fn lifted(weights: &[f32], beta: f32) -> Vec<f32> {
    weights.par_iter().map(|&w| w + beta).collect()
}

/// The lifted weights v_i = w_i + β as a view, each computed where it is read (the same f32
/// add as [`lifted`]), so the sampler holds no copy of N floats.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Lifted<'a> {
    /// The weights w.
    pub(crate) weights: &'a [f32],
    /// β.
    pub(crate) beta: f32,
}

impl Lifted<'_> {
    /// v_i.
    #[inline]
    fn at(&self, i: usize) -> f32 {
        self.weights[i] + self.beta
    }

    fn len(&self) -> usize {
        self.weights.len()
    }

    /// Σ v in f64, deterministically: fixed chunks of [`SUM_CHUNK`] summed in order.
    fn sum64(&self) -> f64 {
        let beta = self.beta;
        let parts: Vec<f64> = self
            .weights
            .par_chunks(SUM_CHUNK)
            .map(|c| c.iter().map(|&w| f64::from(w + beta)).sum::<f64>())
            .collect();
        parts.iter().sum()
    }
}

/// The gain g with Σ min(1, g v_i) = M, in f64, for `positive` points with v_i > 0 and
/// 0 < M ≤ positive. Caps the points whose g v reaches 1 and rescales the rest until the
/// capped set stops growing (g only grows, so it converges; exact once stable); a sort
/// settles the rare case that needs many rounds.
pub fn solve_gain(v: &[f32], m: usize) -> f64 {
    solve_gain_lifted(Lifted { weights: v, beta: 0.0 }, m)
}

/// [`solve_gain`] on lifted weights.
fn solve_gain_lifted(v: Lifted<'_>, m: usize) -> f64 {
    #[allow(clippy::cast_precision_loss, reason = "M in f64")]
    let mf = m as f64;
    let mut gain = mf / v.sum64();
    let mut capped = 0usize;
    for _ in 0..MAX_ROUNDS {
        let (count, rest) = below_gain(v, gain);
        if count == capped || rest <= 0.0 {
            return gain;
        }
        capped = count;
        #[allow(clippy::cast_precision_loss, reason = "counts in f64")]
        let next = (mf - count as f64) / rest;
        gain = next;
    }
    solve_gain_sorted(v, m)
}

/// Points per chunk of the host's parallel sums: fixed, and the chunks' sums added in order,
/// so a sum never depends on how the threads were scheduled (a plain parallel sum groups
/// its terms by the work stealing, which moves the last bits from run to run).
const SUM_CHUNK: usize = 1 << 16;

/// (how many points have g v ≥ 1, Σ v of the others), deterministically.
fn below_gain(v: Lifted<'_>, gain: f64) -> (usize, f64) {
    let beta = v.beta;
    let parts: Vec<(usize, f64)> = v
        .weights
        .par_chunks(SUM_CHUNK)
        .map(|c| {
            c.iter().fold((0, 0.0), |(n, s), &w| {
                let x = f64::from(w + beta);
                if gain * x >= 1.0 {
                    (n + 1, s)
                } else {
                    (n, s + x)
                }
            })
        })
        .collect();
    parts.iter().fold((0, 0.0), |a, b| (a.0 + b.0, a.1 + b.1))
}

/// [`solve_gain`] by sorting: the smallest k with (M - k) v_(k) ≤ Σ_{j ≥ k} v_(j), the
/// weights in descending order.
fn solve_gain_sorted(v: Lifted<'_>, m: usize) -> f64 {
    let mut sorted: Vec<f32> = (0..v.len()).into_par_iter().map(|i| v.at(i)).collect();
    sorted.par_sort_unstable_by(|a, b| b.total_cmp(a));
    let mut suffix = vec![0f64; sorted.len() + 1];
    for k in (0..sorted.len()).rev() {
        suffix[k] = suffix[k + 1] + f64::from(sorted[k]);
    }
    #[allow(clippy::cast_precision_loss, reason = "counts in f64")]
    for k in 0..m {
        let left = (m - k) as f64;
        if left * f64::from(sorted[k]) <= suffix[k] {
            return left / suffix[k];
        }
    }
    f64::INFINITY
}

/// The inclusion probabilities in the spatial order: `q[j] = min(1, (w[order[j]] + β) g)`.
/// Mirror of `cap_in_order`.
pub fn cap_in_order(weights: &[f32], order: &[u32], beta: f32, gain: f32) -> Vec<f32> {
    order
        .par_iter()
        .map(|&i| (1f32).min((weights[i as usize] + beta) * gain))
        .collect()
}

/// Checks `order`: a permutation of 0..n.
pub(crate) fn check_order(order: &[u32], n: usize) -> Result<()> {
    if order.len() != n {
        return Err(invalid(
            "order",
            format!("{} entries", order.len()),
            format!("a permutation of the {n} points"),
        ));
    }
    // A bit a point: at 10^8 points the table (12.5 MB) stays in the cache where a byte a
    // point (100 MB) does not, and the order's random reach into it costs half as much.
    let mut seen = vec![0u64; n.div_ceil(64)];
    for &i in order {
        let i = i as usize;
        let bit = 1u64 << (i % 64);
        match seen.get_mut(i / 64) {
            Some(word) if i < n && *word & bit == 0 => *word |= bit,
            _ => return Err(invalid("order", i, "not a permutation of the points")),
        }
    }
    Ok(())
}

/// What both paths settle on the host before drawing: β, the gain, and the design.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Plan {
    /// The floor's lift β.
    pub beta: f32,
    /// The gain g in f32, as the kernel multiplies.
    pub gain: f32,
    /// g Σ v (f64): p = min(1, this × π) for the design weights.
    pub scale: f64,
}

/// Validates the request for the stratified sampler on `weights` (whose f32 total as the
/// CDF sums it is `total`) and solves the plan (a gain of 0 when M = 0); returns it with
/// the lifted weights (the sampler's π numerators).
pub(crate) fn plan<'a>(
    weights: &'a [f32],
    total: f32,
    positive: usize,
    request: &SampleRequest,
) -> Result<(Plan, Lifted<'a>)> {
    let n = weights.len();
    let floor = request.uniform_floor;
    if total <= 0.0 && request.count > 0 {
        return Err(invalid("weights", "all zero", "nothing can be drawn"));
    }
    let beta = lift(floor, total, n);
    let v = Lifted { weights, beta };
    let positive = if beta > 0.0 { n } else { positive };
    if request.count > positive {
        return Err(too_few_positive(request.count, positive));
    }
    let gain = if request.count == 0 {
        0.0
    } else {
        solve_gain_lifted(v, request.count)
    };
    let sum = v.sum64();
    Ok((
        Plan {
            beta,
            gain: gain as f32,
            scale: f64::from(gain as f32) * sum,
        },
        v,
    ))
}

/// The kept points from the draws mapped through the order: sorted, each once. f32
/// rounding can put two of the M positions in one point (p near 1, or M past 2^20 where an
/// f32 position resolves less than a point's width); each draw so lost goes to the point of
/// largest p not kept (ties by index), so the sample always holds M distinct points. The
/// same on both paths (the same draws, the same f32 p).
pub(crate) fn finish(mapped: &mut [u32], v: &Lifted<'_>, plan: &Plan, m: usize) -> Sample {
    mapped.sort_unstable();
    let (mut idx, _) = runs(mapped);
    let missing = m.saturating_sub(idx.len());
    if missing > 0 {
        top_up(&mut idx, v, plan.gain, missing);
    }
    let total = v.sum64();
    let count = idx.len();
    // π of the kept points as `Sample::finish` computes it, from v read in place.
    #[allow(clippy::cast_possible_truncation, reason = "probabilities are reported in f32")]
    let probability: Vec<f32> = idx
        .iter()
        .map(|&i| {
            if total > 0.0 {
                (f64::from(v.at(i as usize)) / total) as f32
            } else {
                0.0
            }
        })
        .collect();
    let design = super::Design::Capped { scale: plan.scale };
    let weight = design.weights(&probability, m);
    Sample {
        indices: idx,
        multiplicity: vec![1; count],
        probability,
        weight,
        draws: m,
        design,
    }
}

/// Adds the `missing` points of largest p = min(1, v g) that `idx` (sorted) lacks.
fn top_up(idx: &mut Vec<u32>, v: &Lifted<'_>, gain: f32, missing: usize) {
    log::debug!("stratified: {missing} draw(s) fell on a point already kept; topped up");
    let mut kept = vec![false; v.len()];
    for &i in idx.iter() {
        kept[i as usize] = true;
    }
    // Largest p first, then smallest index: one u64 key, ascending. Each chunk of points
    // offers its `missing` smallest keys (the keys are distinct, so the smallest of those
    // are the smallest of all), without a key for every point at once.
    const CHUNK: usize = 1 << 20;
    let key = |i: usize| {
        let p = (1f32).min(v.at(i) * gain);
        (u64::from(!p.to_bits()) << 32) | i as u64
    };
    let mut rest: Vec<u64> = (0..v.len().div_ceil(CHUNK))
        .into_par_iter()
        .flat_map_iter(|c| {
            let chunk = c * CHUNK..((c + 1) * CHUNK).min(v.len());
            let mut keys: Vec<u64> = chunk.filter(|&i| !kept[i]).map(key).collect();
            if keys.len() > missing {
                keys.select_nth_unstable(missing - 1);
                keys.truncate(missing);
            }
            keys
        })
        .collect();
    let missing = missing.min(rest.len());
    if missing == 0 {
        return;
    }
    rest.select_nth_unstable(missing - 1);
    idx.extend(rest[..missing].iter().map(|&k| k as u32));
    idx.sort_unstable();
}

/// The stratified sample on the CPU along `order` (cell order -> input index; the graph's
/// grid order in the pipeline). The same points as the GPU for the same seed.
pub fn sample_in_order(weights: &[f32], order: &[u32], request: &SampleRequest) -> Result<Sample> {
    let n = weights.len();
    let clock = std::time::Instant::now();
    let lap = |what: &str| log::debug!("stratified: {what} at {:.3} s", clock.elapsed().as_secs_f64());
    request.validate(n)?;
    check_order(order, n)?;
    let positive = check_weights(weights)?;
    if let Some(even) = uniform_instead(request) {
        return sample_in_order(&vec![1.0; n], order, &even);
    }
    let total = cdf_total_of(weights);
    if !total.is_finite() {
        return Err(super::overflow());
    }
    lap("checks and total");
    let (plan, v) = plan(weights, total, positive, request)?;
    lap("plan");
    let m = request.count;
    if m == 0 {
        return Ok(finish(&mut [], &v, &plan, 0));
    }
    let levels = build_cdf_owned(cap_in_order(weights, order, plan.beta, plan.gain));
    lap("CDF");
    let draws = u32::try_from(m).expect("validated");
    let offset = unit_open(random_u32(stream_key(request.seed, streams::SYSTEMATIC), 0));
    let mut mapped: Vec<u32> = (0..draws)
        .into_par_iter()
        .map(|d| order[draw_systematic(&levels, offset, draws, d) as usize])
        .collect();
    lap("draws");
    let out = finish(&mut mapped, &v, &plan, m);
    lap("finish");
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The top-up's chunked selection adds the points a whole sort of every key would.
    #[test]
    fn the_top_up_adds_the_largest_missing_p_across_chunks() {
        let n = 3 * (1 << 20) + 12_345;
        // Pseudo-random weights with many ties (a few distinct values), so the index breaks
        // most of them.
        let mut s = 7u64;
        let weights: Vec<f32> = (0..n)
            .map(|_| {
                s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                ((s >> 60) as f32) * 0.25
            })
            .collect();
        let v = Lifted {
            weights: &weights,
            beta: 0.5,
        };
        let gain = 0.01;
        let kept: Vec<u32> = (0..n as u32).step_by(7).collect();
        for missing in [1, 500, 40_000] {
            let mut idx = kept.clone();
            top_up(&mut idx, &v, gain, missing);
            let mut want: Vec<(std::cmp::Reverse<u32>, u32)> = (0..n as u32)
                .filter(|i| i % 7 != 0)
                .map(|i| (std::cmp::Reverse((1f32).min(v.at(i as usize) * gain).to_bits()), i))
                .collect();
            want.sort_unstable();
            let mut expect: Vec<u32> = kept
                .iter()
                .copied()
                .chain(want[..missing].iter().map(|w| w.1))
                .collect();
            expect.sort_unstable();
            assert_eq!(idx, expect, "{missing} missing");
        }
    }
}
