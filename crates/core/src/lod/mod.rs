//! Level of detail: an octree whose every node holds a sample of its subtree, chosen by our
//! sampler over the points' scores, for a COPC file ([`crate::io::copc_write`]) whose coarse
//! levels keep the contours.
//!
//! The cube is the points' bounding cube. Every point gets the Morton code of its cell at
//! [`DEPTH`] bits per axis, and the points are sorted by it once: every node's subtree is then
//! a run of that order, and its remaining points split into the eight children as eight
//! consecutive runs. Top down, a node whose subtree holds more than `node_points` points
//! keeps `ceil(ratio_per_level · n)` of them (at most `node_points`), drawn by the sampler
//! from the scores of the subtree's remaining points in Morton order; the rest pass to its
//! children. A subtree of at most `node_points` points (or a node at the deepest level) keeps
//! them all. So every point is in exactly one node, the root holds the best sample of the
//! whole cloud and each child the best sample of what remains in its octant.
//!
//! The nodes of one level are independent and run in parallel; each draws from its own seed
//! (the run's seed mixed with the node's key), so the result does not depend on the threads.
//! [`Tiled`] builds the same nodes out of core, a bucket of the Morton order at a time.

#![allow(
    clippy::cast_possible_truncation,
    reason = "point counts are below 2^32 (build checks) and cells below 2^21"
)]

use crate::error::{invalid, Result};
use crate::io::Progress;
use crate::pipeline::sample_scores;
use crate::sample::{SampleRequest, SamplerKind};
use rayon::prelude::*;

/// Bits per axis of the Morton codes, and so the deepest level.
pub const DEPTH: u32 = 21;

/// How the octree is filled.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LodConfig {
    /// Share of a subtree's remaining points that its node keeps (0 < r ≤ 1).
    pub ratio_per_level: f64,
    /// At most this many points per node (a COPC chunk); a subtree of at most this many is
    /// one leaf.
    pub node_points: usize,
    /// The sampler that chooses each node's points (one that returns distinct points).
    pub sampler: SamplerKind,
    /// Seed of every random number.
    pub seed: u64,
}

impl Default for LodConfig {
    /// A quarter per level, nodes of at most 65,536 points, the default sampler, seed 0.
    fn default() -> Self {
        Self {
            ratio_per_level: 0.25,
            node_points: 1 << 16,
            sampler: SamplerKind::default(),
            seed: 0,
        }
    }
}

impl LodConfig {
    /// Checks the ratio, the node size and the sampler.
    pub fn validate(&self) -> Result<()> {
        if !(self.ratio_per_level > 0.0 && self.ratio_per_level <= 1.0) {
            return Err(invalid(
                "ratio per level",
                self.ratio_per_level,
                "must be above 0 and at most 1",
            ));
        }
        if self.node_points == 0 || self.node_points > i32::MAX as usize {
            return Err(invalid("node points", self.node_points, "must be 1 to 2^31 - 1"));
        }
        if !self.sampler.is_distinct() {
            return Err(invalid(
                "sampler",
                self.sampler,
                "a node keeps distinct points: blue-noise, stratified, distinct, top or uniform",
            ));
        }
        Ok(())
    }
}

pub use crate::io::copc_write::{morton, Cube, Octree as Lod, OctreeNode as LodNode};

/// The bounding cube of `xyz` (a hair larger, so the highest point is inside; a side of at
/// least `min_side`).
pub fn cube_around(xyz: &[[f64; 3]], min_side: f64) -> Cube {
    let lo = [0, 1, 2].map(|a| xyz.iter().fold(f64::INFINITY, |m, p| m.min(p[a])));
    let hi = [0, 1, 2].map(|a| xyz.iter().fold(f64::NEG_INFINITY, |m, p| m.max(p[a])));
    let centre = [0, 1, 2].map(|a| 0.5 * (lo[a] + hi[a]));
    let half = (0..3).map(|a| 0.5 * (hi[a] - lo[a])).fold(0.5 * min_side, f64::max);
    Cube {
        centre,
        halfsize: half * (1.0 + 1e-9),
    }
}

/// The cell of `p` in `cube` at [`DEPTH`] bits per axis.
pub fn cell(cube: &Cube, p: &[f64; 3]) -> [u32; 3] {
    let cells = f64::from(1u32 << DEPTH);
    [0, 1, 2].map(|a| {
        let t = (p[a] - (cube.centre[a] - cube.halfsize)) / (2.0 * cube.halfsize);
        #[allow(clippy::cast_sign_loss, reason = "clamped to 0..2^21")]
        let c = (t * cells).floor().clamp(0.0, cells - 1.0) as u32;
        c
    })
}

/// A node still to fill: its key and its subtree's remaining points (positions in the
/// Morton order, ascending).
pub(crate) struct Work {
    pub(crate) level: u32,
    pub(crate) xyz: [u32; 3],
    pub(crate) rest: Vec<u32>,
}

/// What [`build`] works on: the points sorted by Morton code.
pub(crate) struct Sorted<'a> {
    order: Vec<u32>,
    codes: Vec<u64>,
    scores: &'a [f32],
    local: Vec<[f32; 3]>,
    config: &'a LodConfig,
}

/// Fills the octree of the cube around `xyz` with every point once (see the module's
/// notes); `scores` are the points' sampling scores (non-negative, one per point).
pub fn build(xyz: &[[f64; 3]], scores: &[f32], min_side: f64, config: &LodConfig, progress: &Progress) -> Result<Lod> {
    config.validate()?;
    let n = xyz.len();
    if scores.len() != n {
        return Err(invalid("scores", scores.len(), format!("one per point ({n})")));
    }
    if u32::try_from(n).is_err() {
        return Err(invalid("points", n, "at most 2^32 - 1 in one level-of-detail build"));
    }
    let cube = cube_around(xyz, min_side);
    let sorted = Sorted::new(xyz, scores, &cube, config);
    let root = (n > 0).then(|| Work {
        level: 0,
        xyz: [0; 3],
        rest: (0..n as u32).collect(),
    });
    let nodes = sorted.grow(root.into_iter().collect(), progress)?;
    Ok(Lod { cube, nodes })
}

impl<'a> Sorted<'a> {
    /// `xyz` (inside `cube`) sorted by Morton code, ties by index; `scores` one per point.
    pub(crate) fn new(xyz: &[[f64; 3]], scores: &'a [f32], cube: &Cube, config: &'a LodConfig) -> Self {
        let n = xyz.len();
        let codes: Vec<u64> = xyz.par_iter().map(|p| morton(cell(cube, p))).collect();
        let mut order: Vec<u32> = (0..n as u32).collect();
        order.par_sort_unstable_by_key(|&i| (codes[i as usize], i));
        Sorted {
            codes: order.par_iter().map(|&i| codes[i as usize]).collect(),
            local: order.par_iter().map(|&i| local(cube, &xyz[i as usize])).collect(),
            order,
            scores,
            config,
        }
    }

    /// Fills the nodes of `level` (one level's work) and of every level below, level by
    /// level; `progress` counts the points placed.
    pub(crate) fn grow(&self, mut level: Vec<Work>, progress: &Progress) -> Result<Vec<LodNode>> {
        let n: usize = level.iter().map(|w| w.rest.len()).sum();
        let mut nodes = Vec::new();
        let mut placed = 0;
        while !level.is_empty() {
            progress.check()?;
            let filled: Vec<(LodNode, Vec<Work>)> =
                level.into_par_iter().map(|w| self.fill(w)).collect::<Result<_>>()?;
            level = Vec::new();
            for (node, children) in filled {
                placed += node.points.len();
                nodes.push(node);
                level.extend(children);
            }
            progress.at(placed, n);
        }
        Ok(nodes)
    }

    /// The node of `w` and the children its remaining points pass to.
    fn fill(&self, w: Work) -> Result<(LodNode, Vec<Work>)> {
        let points = |rest: &[u32]| rest.iter().map(|&p| self.order[p as usize]).collect();
        if keeps_all(self.config, w.level, w.rest.len()) {
            let node = LodNode {
                level: w.level,
                xyz: w.xyz,
                points: points(&w.rest),
            };
            return Ok((node, Vec::new()));
        }
        let weights: Vec<f32> = w
            .rest
            .iter()
            .map(|&p| self.scores[self.order[p as usize] as usize])
            .collect();
        let rest = &w.rest;
        let chosen = choose(self.config, w.level, w.xyz, weights, &mut |pool| {
            Ok(pool.iter().map(|&j| self.local[rest[j as usize] as usize]).collect())
        })?;
        let Some(chosen) = chosen else {
            let node = LodNode {
                level: w.level,
                xyz: w.xyz,
                points: points(&w.rest),
            };
            return Ok((node, Vec::new()));
        };
        let n = w.rest.len();
        let mut keep = Vec::with_capacity(chosen.len());
        let mut pass = Vec::with_capacity(n - chosen.len());
        let mut next = chosen.iter().peekable();
        for (j, &p) in w.rest.iter().enumerate() {
            if next.peek() == Some(&&(j as u32)) {
                next.next();
                keep.push(p);
            } else {
                pass.push(p);
            }
        }
        let node = LodNode {
            level: w.level,
            xyz: w.xyz,
            points: points(&keep),
        };
        Ok((node, self.children(&w, pass)))
    }

    /// Splits a node's passed points (Morton order) into its children's runs.
    fn children(&self, w: &Work, pass: Vec<u32>) -> Vec<Work> {
        let shift = 3 * (DEPTH - w.level - 1);
        let octant = |p: u32| ((self.codes[p as usize] >> shift) & 7) as u32;
        let mut out: Vec<Work> = Vec::new();
        for p in pass {
            let o = octant(p);
            let xyz = [0, 1, 2].map(|a| 2 * w.xyz[a] + ((o >> a) & 1));
            match out.last_mut() {
                Some(last) if last.xyz == xyz => last.rest.push(p),
                _ => out.push(Work {
                    level: w.level + 1,
                    xyz,
                    rest: vec![p],
                }),
            }
        }
        out
    }
}

/// `p` relative to the cube's centre, in f32 (what the samplers measure distances in).
pub(crate) fn local(cube: &Cube, p: &[f64; 3]) -> [f32; 3] {
    [0, 1, 2].map(|a| (p[a] - cube.centre[a]) as f32)
}

/// Whether a node of `level` whose subtree has `n` remaining points keeps them all: at most
/// `node_points`, or the deepest level.
fn keeps_all(config: &LodConfig, level: u32, n: usize) -> bool {
    n <= config.node_points || level == DEPTH
}

/// The points that node `level, xyz` keeps of its subtree's remaining points, whose
/// `weights` (scores) are given in Morton order: `None` when it keeps them all (at most
/// `node_points`, or the deepest level), else the positions chosen (ascending) by the
/// sampler, `positions` giving the pool's points for blue-noise.
pub(crate) fn choose(
    config: &LodConfig,
    level: u32,
    xyz: [u32; 3],
    mut weights: Vec<f32>,
    positions: &mut crate::pipeline::PoolPositions<'_>,
) -> Result<Option<Vec<u32>>> {
    let n = weights.len();
    if keeps_all(config, level, n) {
        return Ok(None);
    }
    #[allow(clippy::cast_sign_loss, clippy::cast_precision_loss, reason = "a count, clamped")]
    let k = ((config.ratio_per_level * n as f64).ceil() as usize).clamp(1, config.node_points);
    // A subtree without contours (a flat roof: every score zero) is sampled uniformly,
    // silently (the samplers would warn once per node).
    if weights.iter().all(|&v| v == 0.0) {
        weights.fill(1.0);
    }
    let in_order: Vec<u32> = (0..n as u32).collect();
    let request = SampleRequest {
        kind: config.sampler,
        count: k,
        seed: node_seed(config.seed, level, xyz),
        uniform_floor: config.sampler.default_floor(),
    };
    let mut chosen = sample_scores(&weights, &in_order, &request, positions)?.indices;
    chosen.sort_unstable();
    Ok(Some(chosen))
}

/// The seed of node `level, xyz`: the run's seed mixed with the key (splitmix64 steps).
fn node_seed(seed: u64, level: u32, xyz: [u32; 3]) -> u64 {
    let mix = |mut z: u64| {
        z = z.wrapping_add(0x9e37_79b9_7f4a_7c15);
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    };
    [
        u64::from(level),
        u64::from(xyz[0]),
        u64::from(xyz[1]),
        u64::from(xyz[2]),
    ]
    .into_iter()
    .fold(mix(seed), |h, v| mix(h ^ v))
}

mod tiled;
pub use tiled::{Tiled, TiledLod};

#[cfg(test)]
mod tests;
