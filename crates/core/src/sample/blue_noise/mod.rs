//! The blue-noise sampler (the default): the stratified draw of a pool several times the
//! size of the sample, then score-weighted sample elimination (after Yuksel, "Sample
//! Elimination for Generating Poisson Disk Sample Sets", Computer Graphics Forum 2015)
//! thins the pool to M points. The scores set how close kept points may lie, so contours
//! stay dense while flat parts spread out evenly.
//!
//! 1. The pool: [`stratified`] sampling draws P = min(N, max(6 M, 2^13)) points
//!    with inclusion probabilities q_i = min(1, g_P v_i) (v the floored weights, floor
//!    [`DEFAULT_FLOOR`]). A small cloud is its own pool.
//! 2. The target: p_i = min(1, g_M v_i), the stratified sampler's inclusion probabilities
//!    for M. Kept at density p_i out of the pool's q_i, point i should lie about
//!    s_i √(q_i / p_i) from its kept neighbours, s_i the root mean square distance to its
//!    6 nearest pool points; its radius is r_i = ½ s_i √(q_i / p_i).
//! 3. Elimination: point i is crowded by j when d_ij < 2 min(r_i, 1.25 r_j), by the weight
//!    (1 − d_ij / 2r_i)^8 (its own radius: a contour point with a small radius is barely
//!    crowded by its flat neighbours, which are). The most crowded point leaves, its
//!    neighbours' weights drop, until M remain. Ties go by a fixed order (the buckets').
//! 4. Blocks: a pool of at least 2^17 points is cut into spatial blocks of 2^16 or more,
//!    thinned in parallel: each block eliminates its inner points (those that crowd and are
//!    crowded only within it) down to 1.25 times its share of M (never below its inner
//!    count's share). Then the levels of the split above the blocks, deepest first, each
//!    node's in parallel: a node thins the points freed by merging its two halves (inner
//!    to it, not to either half: the band along the plane between them) the same way,
//!    counting every point left inner to it. The whole pool's pass then finishes the band
//!    along the root's plane and the last removals (on the buckets narrowed to the points
//!    left, which answer every query as before). The result depends on the points alone,
//!    not on the threads; it keeps the whole pool's evenness (see the tests).
//! 5. Copies: a point with more than 32 exact copies in the pool (a scanner's missing
//!    returns at its origin) keeps 32; the others leave before the elimination, which would
//!    take them first anyway and would otherwise spend their count squared.
//!
//! Everything after the draw runs on the host in f64 with fixed summation orders, so from
//! the same scores the GPU's pool (its kernels mirror the CPU's draw) is thinned to the
//! CPU's sample. The GPU's scores themselves differ from the CPU's in the last bits; the
//! pipeline's two paths then keep nearly, not exactly, the same points. The
//! design weight of a kept point is 1 / p_i: the target probability, which elimination
//! follows in density but not exactly per point.

#![allow(
    clippy::cast_possible_truncation,
    reason = "point indices are below 2^32: SampleRequest::validate checks n"
)]

use super::cpu::cdf_total_of;
use super::stratified::{self, uniform_instead};
use super::{check_weights, Design, Sample, SampleRequest, SamplerKind};
use crate::error::Result;
use rayon::prelude::*;

mod blocks;
mod buckets;
mod heap;

use blocks::Levels;
use buckets::Buckets;
use heap::Heap;

/// The uniform floor that `blue-noise` uses unless told otherwise: half the target
/// inclusion probability follows the scores (elimination spreads the points, so the scores
/// can take a larger share than the stratified sampler's 40%; see EVALUATION.md).
pub const DEFAULT_FLOOR: f32 = 0.5;
/// The pool holds this many times M points (8 covers a little better at about 1.4 times the
/// time; 4 lost coverage on room_scan1.pcd in the trials)...
const POOL_FACTOR: usize = 6;
/// ...and at least this many (a smaller cloud is its own pool).
const POOL_MIN: usize = 1 << 13;
/// Pool neighbours that measure a point's spacing.
const SPACING_K: usize = 6;
/// How much farther than its own radius a point crowds a neighbour with a larger one.
const REACH: f64 = 1.25;

/// P, the pool's size for M of N points.
pub fn pool_size(n: usize, m: usize) -> usize {
    n.min(m.saturating_mul(POOL_FACTOR).max(POOL_MIN))
}

/// The stratified request that draws the pool for a blue-noise `request` on N points.
pub fn pool_request(request: &SampleRequest, n: usize) -> SampleRequest {
    SampleRequest {
        kind: SamplerKind::Stratified,
        count: pool_size(n, request.count),
        ..*request
    }
}

/// Thins `pool` (the stratified sample of [`pool_request`], indices ascending) to the
/// request's M points. `weights` are every point's weights as the pool was drawn from,
/// `positions` the pool's points in its order (taken, so that the elimination can free them
/// once its buckets hold their copy).
pub fn refine(pool: &Sample, positions: Vec<[f32; 3]>, weights: &[f32], request: &SampleRequest) -> Result<Sample> {
    let n = weights.len();
    request.validate(n)?;
    if positions.len() != pool.indices.len() {
        return Err(crate::error::invalid(
            "pool positions",
            positions.len(),
            format!("one per pool point ({})", pool.indices.len()),
        ));
    }
    if let Some(even) = uniform_instead(request) {
        return refine(pool, positions, &vec![1.0; n], &even);
    }
    let positive = check_weights(weights)?;
    let total = cdf_total_of(weights);
    if !total.is_finite() {
        return Err(super::overflow());
    }
    let m = request.count;
    let stratified_m = SampleRequest {
        kind: SamplerKind::Stratified,
        ..*request
    };
    let (plan, _) = stratified::plan(weights, total, positive, &stratified_m)?;
    let design = Design::Capped { scale: plan.scale };
    let pool_scale = match pool.design {
        Design::Capped { scale } => scale,
        _ => return Err(crate::error::invalid("pool", "its design", "a stratified sample")),
    };
    let chosen: Vec<usize> = if m >= pool.indices.len() {
        (0..pool.indices.len()).collect()
    } else {
        let pi = &pool.probability;
        let ratio: Vec<f64> = pi
            .iter()
            .map(|&p| {
                let p = f64::from(p);
                (pool_scale * p).min(1.0) / (plan.scale * p).min(1.0)
            })
            .collect();
        let alive = eliminate(positions, ratio, m);
        (0..alive.len()).filter(|&i| alive[i]).collect()
    };
    let indices: Vec<u32> = chosen.iter().map(|&i| pool.indices[i]).collect();
    let probability: Vec<f32> = chosen.iter().map(|&i| pool.probability[i]).collect();
    let weight = design.weights(&probability, m);
    Ok(Sample {
        multiplicity: vec![1; indices.len()],
        indices,
        probability,
        weight,
        draws: m,
        design,
    })
}

/// Which of `points` survive elimination down to `m`, point i's radius ½ s_i √`ratio[i]`
/// (see the module notes). Both are freed as soon as the buckets hold what they need.
///
/// A pool of at least 2^17 points is first thinned in spatial blocks of at least 2^16, and
/// then the levels above them, in parallel (step 4 of the module notes); the last removals,
/// and those of the points along the root's plane, are then made over the whole pool, so no
/// seam is left where the blocks meet.
pub fn eliminate(points: Vec<[f32; 3]>, ratio: Vec<f64>, m: usize) -> Vec<bool> {
    eliminate_in_blocks(points, ratio, m, BLOCK_POINTS)
}

/// Blocks of at least this many pool points are thinned on their own: large enough that
/// few points lie near an edge, small enough that a block's structures stay in a core's
/// cache and a 1M-point job's pool makes four of them.
const BLOCK_POINTS: usize = 1 << 16;
/// Copies of one point that stay in the elimination (the rest leave first).
const COPIES_KEPT: usize = 32;

/// [`eliminate`] with blocks of at least `block_points` (tests use small ones).
fn eliminate_in_blocks(points: Vec<[f32; 3]>, ratio: Vec<f64>, m: usize, block_points: usize) -> Vec<bool> {
    let n = points.len();
    let t = std::time::Instant::now();
    // Everything below runs in the buckets' order, so that neighbours' weights, radii and
    // flags lie close together in memory.
    let mut tree = Buckets::new(&points);
    if let Some(surplus) = tree.surplus_copies(COPIES_KEPT, n.saturating_sub(m)) {
        // Thousands of copies of one point (a scanner's missing returns at its origin)
        // would each crowd all the others: the elimination would take their count squared.
        // All but COPIES_KEPT of them leave first, as elimination would take them first.
        drop(tree);
        let rest: Vec<usize> = (0..n).filter(|&i| !surplus[i]).collect();
        log::debug!("elimination: {} copies of coincident points left first", n - rest.len());
        let kept = eliminate_in_blocks(
            rest.iter().map(|&i| points[i]).collect(),
            rest.iter().map(|&i| ratio[i]).collect(),
            m,
            block_points,
        );
        let mut out = vec![false; n];
        for (k, &i) in rest.iter().enumerate() {
            out[i] = kept[k];
        }
        return out;
    }
    drop(points);
    let t_tree = t.elapsed();
    let in_order: Vec<f64> = tree.ids.iter().map(|&i| ratio[i as usize]).collect();
    drop(ratio);
    let mut radius = tree.radii(&in_order);
    tree.set_radii(&radius, REACH);
    let t_radii = t.elapsed();
    let depth = tree.block_depth(block_points);
    if depth > 0 {
        let mut thinned = vec![true; n];
        Levels::new(&tree, &radius, &in_order, m).thin(depth, &mut thinned);
        // The points left, renumbered in their order: the same queries on shorter arrays.
        tree.keep(&thinned);
        radius = buckets::kept(&radius, &thinned);
    }
    drop(in_order);
    // Every slot from here on is a point left (the buckets hold no others).
    let slots = radius.len();
    let mut alive = vec![true; slots];
    let t_blocks = t.elapsed();
    // The weights of the points left, each a sum in the buckets' (fixed) order.
    let mut weight: Vec<f64> = (0..slots).into_par_iter().map(|i| crowded(&tree, &radius, i)).collect();
    let t_left = t.elapsed();
    let mut left = slots;
    let blocked = left;
    let mut heap = Heap::of(&weight, 0..slots as u32);
    while left > m {
        let Some(k) = heap.pop(&weight) else { break };
        remove(&mut tree, &radius, &mut weight, k);
        alive[k] = false;
        left -= 1;
    }
    log::debug!(
        "elimination of {n} to {m}: tree {:.3} s, radii {:.3} s, blocks {depth} level(s) down and the levels above {:.3} s ({blocked} left), weights {:.3} s, removals {:.3} s",
        t_tree.as_secs_f64(),
        (t_radii - t_tree).as_secs_f64(),
        (t_blocks - t_radii).as_secs_f64(),
        (t_left - t_blocks).as_secs_f64(),
        (t.elapsed() - t_left).as_secs_f64()
    );
    let mut out = vec![false; n];
    for (slot, &id) in tree.ids.iter().enumerate() {
        out[id as usize] = alive[slot];
    }
    out
}

/// How much the remaining points crowd the one at `slot` i; the sum runs in the buckets'
/// (fixed) order.
fn crowded(tree: &Buckets, radius: &[f64], i: usize) -> f64 {
    let mut w = 0.0;
    let ri = radius[i];
    // j counts only within 2 min(r_i, REACH r_j).
    let bound = |rj: f32| generous(2.0 * ri.min(REACH * f64::from(rj)));
    tree.within(i, 4.0 * ri * ri, bound, &mut |j, d2| {
        if j != i {
            w += crowding(d2.sqrt(), ri, radius[j]);
        }
    });
    w
}

/// Takes the point at `slot` k out: its neighbours' weights drop by its crowding. Only
/// the remaining points are met; the removed ones' weights are never read again.
fn remove(tree: &mut Buckets, radius: &[f64], weight: &mut [f64], k: usize) {
    let rk = radius[k];
    let reach = 2.0 * REACH * rk;
    // k crowds i only within 2 min(r_i, REACH r_k).
    let bound = |ri: f32| generous(2.0 * f64::from(ri).min(REACH * rk));
    tree.within(k, reach * reach, bound, &mut |i, d2| {
        let c = crowding(d2.sqrt(), radius[i], rk);
        if i != k && c > 0.0 {
            weight[i] -= c;
        }
    });
    // After its own query, which reads its coordinates from the buckets.
    tree.remove(k);
}

/// The squared `reach` in f32, a little larger than any rounding: a search bound that
/// keeps every pair [`crowding`] counts.
#[inline]
fn generous(reach: f64) -> f32 {
    #[allow(clippy::cast_possible_truncation, reason = "widened by far more than f32's rounding")]
    let r2 = (reach * reach * (1.0 + 1e-5)) as f32;
    r2
}

/// How much a neighbour of radius `rj` at distance `d` crowds a point of radius `ri`.
#[inline]
fn crowding(d: f64, ri: f64, rj: f64) -> f64 {
    let reach = 2.0 * ri.min(REACH * rj);
    if d < reach {
        (1.0 - d / (2.0 * ri)).powi(8)
    } else {
        0.0
    }
}

#[cfg(test)]
mod tests;
