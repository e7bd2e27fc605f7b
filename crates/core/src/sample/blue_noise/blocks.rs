//! Step 4 of the module notes: the pool thinned in spatial blocks, in parallel, before the
//! whole pool's last removals. The blocks are the nodes of the buckets' split some levels
//! down; each thins its inner points (those that crowd and are crowded only within it).
//! Its edge points wait at full density. Then the levels above, deepest first: each node
//! there (two nodes of the level below, merged) thins its freed points, those inner to it
//! that were not inner to either half: the band along the plane between its halves. What is
//! left for the whole pool's pass are the points along the root's own plane, and each
//! part's slack.

use super::buckets::{Block, Buckets};
use super::heap::Heap;
use super::{crowded, remove, REACH};
use rayon::prelude::*;

/// A squared reach widened well beyond the f32 rounding of the queries' own tests.
const MARGIN: f64 = 1.001;
/// A block thins its inner points to this many times its share of the sample, and
/// leaves the rest to the whole pool's pass.
const SLACK: f64 = 1.25;

/// What every level's pass reads: the buckets (before any removal), the radii and ratios
/// by slot, and the share of a point's expected stay that a part keeps.
pub(super) struct Levels<'a> {
    tree: &'a Buckets,
    radius: &'a [f64],
    ratio: &'a [f64],
    m: usize,
    share: f64,
}

impl<'a> Levels<'a> {
    pub(super) fn new(tree: &'a Buckets, radius: &'a [f64], ratio: &'a [f64], m: usize) -> Self {
        // Point i is expected to stay with probability p_i / q_i = 1 / ratio_i.
        let total: f64 = ratio.iter().map(|r| 1.0 / r).sum();
        #[allow(clippy::cast_precision_loss, reason = "a count of points")]
        let share = SLACK * m as f64 / total;
        Self {
            tree,
            radius,
            ratio,
            m,
            share,
        }
    }

    /// The blocks `depth` levels down, then every level above them but the root's, each
    /// level's nodes in parallel: `alive` (by slot) comes back as their removals left it.
    /// Such a removal only touches points of its own node, so the nodes run apart and the
    /// result does not depend on the number of threads.
    pub(super) fn thin(&self, depth: u32, alive: &mut [bool]) {
        // Whether a slot was inner at a deeper level (its removals are done there).
        let mut settled = vec![false; alive.len()];
        for level in (1..=depth).rev() {
            let nodes = self.tree.nodes_at(level);
            // The nodes' slot ranges follow each other from 0: each node takes its own.
            let mut parts = Vec::with_capacity(nodes.len());
            let (mut a, mut s) = (&mut alive[..], &mut settled[..]);
            let mut start = 0;
            for node in &nodes {
                debug_assert_eq!(node.start, start, "the nodes in slot order");
                let len = node.end - node.start;
                start += len;
                let (own_a, rest_a) = std::mem::take(&mut a).split_at_mut(len);
                let (own_s, rest_s) = std::mem::take(&mut s).split_at_mut(len);
                parts.push((own_a, own_s));
                (a, s) = (rest_a, rest_s);
            }
            parts
                .into_par_iter()
                .enumerate()
                .for_each(|(b, (a, s))| self.thin_node(&nodes, b, a, s));
        }
    }

    /// Node `b` of `nodes` (`alive` and `settled` its own slots'): its points inner to it
    /// (every neighbour within their reach, 2 · REACH · r, lies in it) that are left and
    /// not yet settled are eliminated, most crowded first, until [`SLACK`] times their
    /// share of M remain (never fewer than their count's share of M), counting every point
    /// left that is inner to the node; then all its inner points are settled. The edge
    /// points wait for a level above: meanwhile the inner points do not count them.
    /// (Counted, even scaled down to their share, a dense edge would crowd the inner points
    /// beside it until every one of them had left: a gap along the edge. Uncounted, the
    /// edge is like the cloud's own border to them.)
    fn thin_node(&self, nodes: &[Block], b: usize, alive: &mut [bool], settled: &mut [bool]) {
        let node = &nodes[b];
        let at = |l: usize| self.tree.position(node.start + l);
        let reach = |l: usize| 2.0 * REACH * self.radius[node.start + l];
        // The other nodes that any point of this one could reach.
        let most = (0..alive.len()).map(reach).fold(0.0, f64::max);
        let near: Vec<&Block> = nodes
            .iter()
            .enumerate()
            .filter(|&(c, other)| c != b && node.gap_to(other) <= most * most * MARGIN)
            .map(|(_, other)| other)
            .collect();
        let inner: Vec<u32> = (0..alive.len())
            .filter(|&l| {
                let r = reach(l);
                alive[l] && near.iter().all(|other| other.gap(at(l)) > r * r * MARGIN)
            })
            .map(|l| l as u32)
            .collect();
        let freed = |l: u32| !settled[l as usize];
        let (mut widest, mut count, mut stays) = (0f64, 0usize, 0f64);
        for &l in inner.iter().filter(|&&l| freed(l)) {
            widest = widest.max(reach(l as usize));
            count += 1;
            // Point i is expected to stay with probability p_i / q_i = 1 / ratio_i.
            stays += 1.0 / self.ratio[node.start + l as usize];
        }
        if count > 0 {
            // The points that can crowd a freed one lie within its reach: within the freed
            // points' box widened by the largest such reach.
            let band = Block::around(inner.iter().filter(|&&l| freed(l)).map(|&l| at(l as usize)));
            let counted: Vec<u32> = inner
                .iter()
                .copied()
                .filter(|&l| freed(l) || band.gap(at(l as usize)) <= widest * widest * MARGIN)
                .collect();
            let kept = thin_part(
                counted.iter().map(|&l| at(l as usize)).collect(),
                &counted
                    .iter()
                    .map(|&l| self.radius[node.start + l as usize])
                    .collect::<Vec<_>>(),
                &counted.iter().map(|&l| freed(l)).collect::<Vec<_>>(),
                self.keep(stays, count),
            );
            for (&l, k) in counted.iter().zip(kept) {
                if freed(l) {
                    alive[l as usize] = k;
                }
            }
        }
        for &l in &inner {
            settled[l as usize] = true;
        }
    }

    /// How many of `count` points whose stays sum to `stays` a part keeps: SLACK times
    /// their share, and never fewer than their count's share of M. Then the parts and the
    /// root's edge keep at least M together, whatever the stays (edges whose points all
    /// should stay, in a pool whose inner ones should nearly all leave, would otherwise
    /// leave fewer).
    fn keep(&self, stays: f64, count: usize) -> usize {
        #[allow(
            clippy::cast_possible_truncation,
            clippy::cast_sign_loss,
            reason = "at most the count"
        )]
        let by_stays = (self.share * stays).ceil() as usize;
        let n = self.ratio.len();
        // (In u128: m times a count may pass 2^64 for pools near 2^32 points.)
        #[allow(clippy::cast_possible_truncation, reason = "at most m")]
        let fair = (self.m as u128 * count as u128).div_ceil(n as u128) as usize;
        by_stays.max(fair)
    }
}

/// One part's pass: `points` and `radius` by the part's own order, each crowding the
/// others; the `candidate` ones are eliminated until `keep` of them remain. Returns
/// whether each point is kept, in the part's order.
fn thin_part(points: Vec<[f32; 3]>, radius: &[f64], candidate: &[bool], keep: usize) -> Vec<bool> {
    let mut tree = Buckets::new(&points);
    drop(points);
    let ids: Vec<usize> = tree.ids.iter().map(|&i| i as usize).collect();
    let r: Vec<f64> = ids.iter().map(|&i| radius[i]).collect();
    tree.set_radii(&r, REACH);
    let candidate: Vec<bool> = ids.iter().map(|&i| candidate[i]).collect();
    let mut w: Vec<f64> = (0..ids.len())
        .map(|s| if candidate[s] { crowded(&tree, &r, s) } else { 0.0 })
        .collect();
    let mut alive = vec![true; ids.len()];
    let mut left = candidate.iter().filter(|&&c| c).count();
    let mut heap = Heap::of(&w, (0..ids.len() as u32).filter(|&s| candidate[s as usize]));
    while left > keep {
        let Some(k) = heap.pop(&w) else { break };
        remove(&mut tree, &r, &mut w, k);
        alive[k] = false;
        left -= 1;
    }
    let mut out = vec![true; ids.len()];
    for (slot, &i) in ids.iter().enumerate() {
        out[i] = alive[slot];
    }
    out
}
