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
/// `positions` the pool's points in its order.
pub fn refine(pool: &Sample, positions: &[[f32; 3]], weights: &[f32], request: &SampleRequest) -> Result<Sample> {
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
        let alive = eliminate(positions, &ratio, m);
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
/// (see the module notes).
pub fn eliminate(points: &[[f32; 3]], ratio: &[f64], m: usize) -> Vec<bool> {
    let n = points.len();
    // Everything below runs in the buckets' order, so that neighbours' weights, radii and
    // flags lie close together in memory.
    let tree = Buckets::new(points);
    let radius = tree.radii(&tree.ids.iter().map(|&i| ratio[i as usize]).collect::<Vec<_>>());
    // Initial weights, each a sum in the buckets' (fixed) order.
    let mut weight: Vec<f64> = (0..n)
        .into_par_iter()
        .map(|i| {
            let mut w = 0.0;
            let ri = radius[i];
            tree.within(tree.point(i), 4.0 * ri * ri, &mut |j, d2| {
                if j != i {
                    w += crowding(d2.sqrt(), ri, radius[j]);
                }
            });
            w
        })
        .collect();
    let mut heap = Heap::new(&weight);
    let mut alive = vec![true; n];
    for _ in m..n {
        let Some(k) = heap.pop(&weight) else { break };
        alive[k] = false;
        let rk = radius[k];
        let reach = 2.0 * REACH * rk;
        tree.within(tree.point(k), reach * reach, &mut |i, d2| {
            if alive[i] {
                let c = crowding(d2.sqrt(), radius[i], rk);
                if c > 0.0 {
                    weight[i] -= c;
                }
            }
        });
    }
    let mut out = vec![false; n];
    for (slot, &id) in tree.ids.iter().enumerate() {
        out[id as usize] = alive[slot];
    }
    out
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

/// Points in buckets of at most [`BUCKET`] along a k-d split, each node with its bounding
/// box, for radius queries: a query scans whole buckets of contiguous coordinates and skips
/// every node whose box lies beyond the radius.
struct Buckets {
    /// Coordinates in bucket order, one array per axis.
    axes: [Vec<f32>; 3],
    /// The original index of each.
    ids: Vec<u32>,
    /// Nodes in depth-first order: (box low, box high, range start, range end, right child
    /// or 0 for a bucket). The left child follows its parent.
    nodes: Vec<Node>,
}

/// Points per bucket at most.
const BUCKET: usize = 16;

struct Node {
    lo: [f32; 3],
    hi: [f32; 3],
    start: u32,
    end: u32,
    right: u32,
}

impl Node {
    /// Squared distance from `q` to the node's box (0 inside).
    #[inline]
    fn gap(&self, q: [f32; 3]) -> f32 {
        (0..3)
            .map(|a| {
                let d = (self.lo[a] - q[a]).max(q[a] - self.hi[a]).max(0.0);
                d * d
            })
            .sum()
    }
}

impl Buckets {
    fn new(points: &[[f32; 3]]) -> Self {
        let mut ids: Vec<u32> = (0..points.len() as u32).collect();
        let mut nodes = Vec::new();
        Self::split(points, &mut ids, 0, &mut nodes);
        let axes = [0, 1, 2].map(|a| ids.iter().map(|&i| points[i as usize][a]).collect());
        Self { axes, ids, nodes }
    }

    fn split(points: &[[f32; 3]], ids: &mut [u32], start: usize, nodes: &mut Vec<Node>) {
        let (mut lo, mut hi) = ([f32::MAX; 3], [f32::MIN; 3]);
        for &i in ids.iter() {
            let p = points[i as usize];
            for a in 0..3 {
                lo[a] = lo[a].min(p[a]);
                hi[a] = hi[a].max(p[a]);
            }
        }
        let at = nodes.len();
        nodes.push(Node {
            lo,
            hi,
            start: start as u32,
            end: (start + ids.len()) as u32,
            right: 0,
        });
        if ids.len() <= BUCKET {
            return;
        }
        let mid = ids.len() / 2;
        crate::kdtree::median_split(ids, lo.map(f64::from), hi.map(f64::from), |i, a| {
            f64::from(points[i as usize][a])
        });
        let (left, right) = ids.split_at_mut(mid);
        Self::split(points, left, start, nodes);
        nodes[at].right = nodes.len() as u32;
        Self::split(points, right, start + mid, nodes);
    }

    /// The point at bucket position `slot`.
    fn point(&self, slot: usize) -> [f32; 3] {
        [self.axes[0][slot], self.axes[1][slot], self.axes[2][slot]]
    }

    /// r = ½ s √ratio for every point (bucket order), s the RMS distance to the
    /// [`SPACING_K`] nearest other points; a point with that many duplicates takes a
    /// thousandth of the median spacing, so that duplicates still crowd each other.
    fn radii(&self, ratio: &[f64]) -> Vec<f64> {
        let n = self.ids.len();
        let spacing: Vec<f64> = (0..n)
            .into_par_iter()
            .map(|i| {
                let near = self.nearest(i);
                #[allow(clippy::cast_precision_loss, reason = "a handful of neighbours")]
                let count = near.len().max(1) as f64;
                (near.iter().map(|&d| f64::from(d)).sum::<f64>() / count).sqrt()
            })
            .collect();
        let mut sorted = spacing.clone();
        let median = if n == 0 {
            0.0
        } else {
            *sorted.select_nth_unstable_by(n / 2, f64::total_cmp).1
        };
        let least = (median * 1e-3).max(f64::MIN_POSITIVE);
        spacing
            .iter()
            .zip(ratio)
            .map(|(&s, &r)| 0.5 * s.max(least) * r.sqrt())
            .collect()
    }

    /// The squared distances (f32) from the point at `slot` to its [`SPACING_K`] nearest
    /// others (fewer in a smaller set), ascending.
    fn nearest(&self, slot: usize) -> Vec<f32> {
        let q = self.point(slot);
        let mut best: Vec<f32> = Vec::with_capacity(SPACING_K + 1);
        let mut stack = vec![0usize];
        while let Some(at) = stack.pop() {
            let node = &self.nodes[at];
            let bound = if best.len() < SPACING_K {
                f32::INFINITY
            } else {
                best[SPACING_K - 1]
            };
            if node.gap(q) > bound {
                continue;
            }
            if node.right == 0 {
                for j in node.start as usize..node.end as usize {
                    if j == slot {
                        continue;
                    }
                    let d2 = self.dist2(j, q);
                    if best.len() < SPACING_K || d2 < best[SPACING_K - 1] {
                        let at = best.partition_point(|&b| b <= d2);
                        best.insert(at, d2);
                        best.truncate(SPACING_K);
                    }
                }
            } else {
                // The nearer child last, so it is searched first.
                let (l, r) = (at + 1, node.right as usize);
                if self.nodes[l].gap(q) <= self.nodes[r].gap(q) {
                    stack.extend([r, l]);
                } else {
                    stack.extend([l, r]);
                }
            }
        }
        best
    }

    #[inline]
    fn dist2(&self, j: usize, q: [f32; 3]) -> f32 {
        let [x, y, z] = &self.axes;
        let (dx, dy, dz) = (x[j] - q[0], y[j] - q[1], z[j] - q[2]);
        dx * dx + dy * dy + dz * dz
    }

    /// Calls `each(slot, squared distance)` for every point within `radius2` of `q`, in
    /// bucket order; distances in f32, widened.
    fn within(&self, q: [f32; 3], radius2: f64, each: &mut impl FnMut(usize, f64)) {
        if self.nodes.is_empty() {
            return;
        }
        #[allow(clippy::cast_possible_truncation, reason = "compared in f32, as the distances")]
        let r2 = radius2 as f32;
        let mut stack = vec![0usize];
        while let Some(at) = stack.pop() {
            let node = &self.nodes[at];
            if node.gap(q) > r2 {
                continue;
            }
            if node.right == 0 {
                for j in node.start as usize..node.end as usize {
                    let d2 = self.dist2(j, q);
                    if d2 <= r2 {
                        each(j, f64::from(d2));
                    }
                }
            } else {
                stack.push(node.right as usize);
                stack.push(at + 1);
            }
        }
    }
}

/// A binary max-heap of (weight, point), larger index first on ties. Weights only drop,
/// so an entry's key may be stale (too high): [`Heap::pop`] refreshes the top until it is
/// current, which returns exactly the point an eagerly updated heap would, without sifting
/// on every drop.
struct Heap {
    items: Vec<(f64, u32)>,
}

impl Heap {
    fn new(weight: &[f64]) -> Self {
        let mut h = Self {
            items: weight.iter().enumerate().map(|(i, &w)| (w, i as u32)).collect(),
        };
        for i in (0..h.items.len() / 2).rev() {
            h.down(i);
        }
        h
    }

    /// Whether entry `a` goes above entry `b`.
    fn above(a: (f64, u32), b: (f64, u32)) -> bool {
        match a.0.total_cmp(&b.0) {
            std::cmp::Ordering::Equal => a.1 > b.1,
            o => o.is_gt(),
        }
    }

    fn down(&mut self, mut slot: usize) {
        let len = self.items.len();
        let item = self.items[slot];
        loop {
            let l = 2 * slot + 1;
            if l >= len {
                break;
            }
            let r = l + 1;
            let child = if r < len && Self::above(self.items[r], self.items[l]) {
                r
            } else {
                l
            };
            if !Self::above(self.items[child], item) {
                break;
            }
            self.items[slot] = self.items[child];
            slot = child;
        }
        self.items[slot] = item;
    }

    /// Removes and returns the point of largest current weight.
    fn pop(&mut self, weight: &[f64]) -> Option<usize> {
        loop {
            let (key, i) = *self.items.first()?;
            let now = weight[i as usize];
            if key.to_bits() == now.to_bits() {
                let last = self.items.pop()?;
                if !self.items.is_empty() {
                    self.items[0] = last;
                    self.down(0);
                }
                return Some(i as usize);
            }
            self.items[0].0 = now;
            self.down(0);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grid(side: usize, step: f32) -> Vec<[f32; 3]> {
        let mut p = Vec::new();
        for y in 0..side {
            for x in 0..side {
                #[allow(clippy::cast_precision_loss, reason = "small grid")]
                p.push([x as f32 * step, y as f32 * step, 0.0]);
            }
        }
        p
    }

    /// Largest distance from any point of `all` to its nearest kept one.
    fn cover(all: &[[f32; 3]], kept: &[[f32; 3]]) -> f32 {
        all.iter()
            .map(|a| {
                kept.iter()
                    .map(|k| (0..3).map(|i| (a[i] - k[i]).powi(2)).sum::<f32>())
                    .fold(f32::MAX, f32::min)
                    .sqrt()
            })
            .fold(0.0, f32::max)
    }

    #[test]
    fn heap_pops_largest_first_and_follows_lowered_weights() {
        let mut w = vec![3.0, 1.0, 5.0, 5.0, 2.0];
        let mut h = Heap::new(&w);
        assert_eq!(h.pop(&w), Some(3), "ties go to the larger index");
        w[2] = 0.5;
        let order: Vec<usize> = std::iter::from_fn(|| h.pop(&w)).collect();
        assert_eq!(order, vec![0, 4, 1, 2]);
    }

    #[test]
    fn equal_radii_on_a_grid_keep_an_even_subset() {
        // 32 x 32 grid thinned to 1/4: a blue-noise subset leaves no hole much larger
        // than its spacing (2 steps); the best of random quarters leaves holes of 3 or more.
        let points = grid(32, 1.0);
        let alive = eliminate(&points, &vec![4.0; points.len()], 256);
        let kept: Vec<[f32; 3]> = points.iter().zip(&alive).filter(|(_, &a)| a).map(|(p, _)| *p).collect();
        assert_eq!(kept.len(), 256);
        let hole = cover(&points, &kept);
        assert!(hole <= 2.3, "largest hole {hole}");
    }

    #[test]
    fn small_radii_keep_their_points_dense() {
        // The left half asks for four times the density of the right (ratio 1 against 4
        // out of the same pool): it keeps about four times the points.
        let points = grid(40, 1.0);
        let ratio: Vec<f64> = points.iter().map(|p| if p[0] < 20.0 { 2.0 } else { 8.0 }).collect();
        let alive = eliminate(&points, &ratio, 400);
        let left = points.iter().zip(&alive).filter(|(p, &a)| a && p[0] < 20.0).count();
        let right = 400 - left;
        assert!(
            (2.5..6.0).contains(&(left as f64 / right as f64)),
            "{left} against {right}"
        );
    }

    #[test]
    fn duplicates_crowd_each_other() {
        let mut points = grid(10, 1.0);
        points.extend(std::iter::repeat_n([4.0, 4.0, 0.0], 20));
        let alive = eliminate(&points, &vec![4.0; points.len()], 25);
        let dups = alive[100..].iter().filter(|&&a| a).count();
        assert!(dups <= 1, "{dups} copies of one point kept");
    }
}
