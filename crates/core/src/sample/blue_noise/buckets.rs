//! The blue-noise sampler's radius queries: the pool's points in buckets along a k-d split.

use super::SPACING_K;
use rayon::prelude::*;

/// Points in buckets of at most [`BUCKET`] along a k-d split, each node with its bounding
/// box, for radius queries: a query scans whole buckets of contiguous coordinates and skips
/// every node whose box lies beyond the radius.
pub(super) struct Buckets {
    /// Coordinates in bucket order, one array per axis.
    axes: [Vec<f32>; 3],
    /// The original index of each.
    pub(super) ids: Vec<u32>,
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
    pub(super) fn new(points: &[[f32; 3]]) -> Self {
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
    pub(super) fn point(&self, slot: usize) -> [f32; 3] {
        [self.axes[0][slot], self.axes[1][slot], self.axes[2][slot]]
    }

    /// r = ½ s √ratio for every point (bucket order), s the RMS distance to the
    /// [`SPACING_K`] nearest other points; a point with that many duplicates takes a
    /// thousandth of the median spacing, so that duplicates still crowd each other.
    pub(super) fn radii(&self, ratio: &[f64]) -> Vec<f64> {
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
    pub(super) fn within(&self, q: [f32; 3], radius2: f64, each: &mut impl FnMut(usize, f64)) {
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
