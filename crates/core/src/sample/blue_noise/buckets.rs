//! The blue-noise sampler's radius queries: the pool's points in buckets along a k-d split.

use super::SPACING_K;
use rayon::prelude::*;

/// Points in buckets of at most [`BUCKET`] along a k-d split, each node with its bounding
/// box and largest radius, for the elimination's radius queries: a query scans the
/// remaining points of the buckets its own bucket's list names, skipping those whose box
/// lies beyond its reach. (The spacing's nearest neighbours come from the graph's grid.)
pub(super) struct Buckets {
    /// The original index of each slot (slots are positions in bucket order).
    pub(super) ids: Vec<u32>,
    /// Nodes in depth-first order: (box low, box high, range start, range end, right child
    /// or 0 for a bucket). The left child follows its parent.
    nodes: Vec<Node>,
    /// The points still in the buckets (all until [`Buckets::remove`]): each bucket's range
    /// holds its remaining slots first, in ascending order, with their coordinates, so a
    /// query scans only those and meets them in the same order as before the removals.
    live: [Vec<f32>; 3],
    live_slot: Vec<u32>,
    /// The bucket (node index) of each slot.
    bucket_of: Vec<u32>,
    /// For each bucket (by node index), the buckets a query from one of its points may
    /// reach, ascending ([`Buckets::set_radii`]): CSR offsets by bucket node, then nodes.
    near_offsets: Vec<u32>,
    near: Vec<u32>,
    /// Whether the CPU has AVX2 ([`Buckets::within`] scans eight points at a time).
    avx2: bool,
}

/// A run of slots that is one node of the split, with the box of its points.
pub(super) struct Block {
    pub(super) start: usize,
    pub(super) end: usize,
    lo: [f32; 3],
    hi: [f32; 3],
}

impl Block {
    /// The box of `points`, as a block of no slots (for its gaps).
    pub(super) fn around(points: impl Iterator<Item = [f32; 3]>) -> Self {
        let (mut lo, mut hi) = ([f32::MAX; 3], [f32::MIN; 3]);
        for p in points {
            for a in 0..3 {
                lo[a] = lo[a].min(p[a]);
                hi[a] = hi[a].max(p[a]);
            }
        }
        Self {
            start: 0,
            end: 0,
            lo,
            hi,
        }
    }

    /// Squared distance (f64) from `q` to the block's box (0 inside): no point of the
    /// block lies nearer.
    pub(super) fn gap(&self, q: [f32; 3]) -> f64 {
        (0..3)
            .map(|a| {
                let (lo, hi, q) = (f64::from(self.lo[a]), f64::from(self.hi[a]), f64::from(q[a]));
                let d = (lo - q).max(q - hi).max(0.0);
                d * d
            })
            .sum()
    }

    /// Squared distance (f64) between the boxes of two blocks.
    pub(super) fn gap_to(&self, other: &Block) -> f64 {
        (0..3)
            .map(|a| {
                let d = (f64::from(other.lo[a]) - f64::from(self.hi[a]))
                    .max(f64::from(self.lo[a]) - f64::from(other.hi[a]))
                    .max(0.0);
                d * d
            })
            .sum()
    }
}

/// A point and its original index, as the build moves them.
type Item = ([f32; 3], u32);

/// Whether this CPU runs [`Buckets::within`]'s AVX2 scan.
fn has_avx2() -> bool {
    #[cfg(target_arch = "x86_64")]
    return std::arch::is_x86_feature_detected!("avx2");
    #[cfg(not(target_arch = "x86_64"))]
    false
}

/// Points per bucket at most.
const BUCKET: usize = 16;
/// Subtrees of at least this many points build their halves in parallel.
const PARALLEL_SPLIT: usize = 1 << 16;

struct Node {
    lo: [f32; 3],
    hi: [f32; 3],
    start: u32,
    end: u32,
    right: u32,
    /// End of the bucket's remaining points (`end` until a removal; buckets only).
    live_end: u32,
    /// The largest radius of its points ([`Buckets::set_radii`]; infinite before).
    max_radius: f32,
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
        // Each point travels with its index, so that the splits read contiguous memory
        // (through the indices alone, a 5M-point pool's build missed the cache on every
        // comparison).
        let mut items: Vec<Item> = (0..points.len() as u32).map(|i| (points[i as usize], i)).collect();
        let mut nodes = Vec::new();
        Self::split(&mut items, 0, &mut nodes, PARALLEL_SPLIT);
        let live: [Vec<f32>; 3] = [0, 1, 2].map(|a| items.iter().map(|(p, _)| p[a]).collect());
        let ids: Vec<u32> = items.iter().map(|&(_, i)| i).collect();
        drop(items);
        let mut bucket_of = vec![0u32; ids.len()];
        for (at, node) in nodes.iter().enumerate() {
            if node.right == 0 {
                bucket_of[node.start as usize..node.end as usize].fill(at as u32);
            }
        }
        Self {
            live,
            live_slot: (0..ids.len() as u32).collect(),
            ids,
            nodes,
            bucket_of,
            near_offsets: Vec::new(),
            near: Vec::new(),
            avx2: has_avx2(),
        }
    }

    /// Records each node's largest radius (`radius` in bucket order), then each bucket's
    /// list of the buckets its points' queries may reach, for [`Buckets::within`]: a point
    /// of radius r_i counts a neighbour j within 2 min(r_i, `reach` r_j) and is counted by
    /// it within 2 min(r_j, `reach` r_i).
    pub(super) fn set_radii(&mut self, radius: &[f64], reach: f64) {
        self.set_max_radii(radius);
        let buckets: Vec<u32> = (0..self.nodes.len() as u32)
            .filter(|&at| self.nodes[at as usize].right == 0)
            .collect();
        let lists: Vec<Vec<u32>> = buckets.par_iter().map(|&b| self.reachable(b, reach)).collect();
        let mut offsets = vec![0u32; self.nodes.len() + 1];
        let mut near = Vec::with_capacity(lists.iter().map(Vec::len).sum());
        let mut next = 0;
        for (at, slot) in offsets.iter_mut().enumerate().skip(1) {
            if next < buckets.len() && buckets[next] as usize == at - 1 {
                near.extend_from_slice(&lists[next]);
                next += 1;
            }
            *slot = near.len() as u32;
        }
        self.near_offsets = offsets;
        self.near = near;
    }

    /// The buckets (ascending) that a query from a point of bucket `b` may reach: a
    /// superset, by the boxes and the largest radii, of those whose own test in
    /// [`Buckets::within`] can pass.
    fn reachable(&self, b: u32, reach: f64) -> Vec<u32> {
        let from = &self.nodes[b as usize];
        let mb = f64::from(from.max_radius);
        let mut out = Vec::new();
        let mut stack = vec![0usize];
        while let Some(at) = stack.pop() {
            let node = &self.nodes[at];
            let mc = f64::from(node.max_radius);
            let d = 2.0 * mc.min(reach * mb).max(mb.min(reach * mc));
            let gap: f64 = (0..3)
                .map(|a| {
                    let g = f64::from((node.lo[a] - from.hi[a]).max(from.lo[a] - node.hi[a]).max(0.0));
                    g * g
                })
                .sum();
            // A margin well beyond f32's rounding of the queries' own tests.
            if gap > d * d * 1.001 {
                continue;
            }
            if node.right == 0 {
                out.push(at as u32);
            } else {
                stack.push(node.right as usize);
                stack.push(at + 1);
            }
        }
        out
    }

    fn set_max_radii(&mut self, radius: &[f64]) {
        // Children follow their parent: from the last node back, each is done before its
        // parent.
        for at in (0..self.nodes.len()).rev() {
            let node = &self.nodes[at];
            let most = if node.right == 0 {
                radius[node.start as usize..node.end as usize]
                    .iter()
                    .fold(0f64, |a, &r| a.max(r))
            } else {
                f64::from(
                    self.nodes[at + 1]
                        .max_radius
                        .max(self.nodes[node.right as usize].max_radius),
                )
            };
            // Rounded up, so that the f32 bound never falls below an f64 radius.
            #[allow(clippy::cast_possible_truncation, reason = "rounded up just below")]
            let r = most as f32;
            self.nodes[at].max_radius = if f64::from(r) < most { r.next_up() } else { r };
        }
    }

    /// The copies of coincident points beyond the first `keep` (by input index) of each
    /// point that has more, at most `spare` of them (the lowest indices kept first), as
    /// flags by input index; `None` when there are none. Only buckets whose points all
    /// coincide are read (a point with many copies fills such buckets), so a cloud
    /// without large groups of copies costs a pass over the buckets' boxes.
    pub(super) fn surplus_copies(&self, keep: usize, spare: usize) -> Option<Vec<bool>> {
        let mut flat: Vec<([u32; 3], u32)> = Vec::new();
        for node in self
            .nodes
            .iter()
            .filter(|n| n.right == 0 && n.lo == n.hi && n.end - n.start > 1)
        {
            let key = node.lo.map(f32::to_bits);
            flat.extend(
                self.ids[node.start as usize..node.end as usize]
                    .iter()
                    .map(|&id| (key, id)),
            );
        }
        if flat.len() <= keep {
            return None;
        }
        flat.sort_unstable();
        let mut surplus: Vec<u32> = Vec::new();
        for group in flat.chunk_by(|a, b| a.0 == b.0) {
            surplus.extend(group.iter().skip(keep).map(|&(_, id)| id));
        }
        if surplus.is_empty() || spare == 0 {
            return None;
        }
        // Within `spare`: the highest indices leave first.
        surplus.sort_unstable_by(|a, b| b.cmp(a));
        surplus.truncate(spare);
        let mut out = vec![false; self.ids.len()];
        for id in surplus {
            out[id as usize] = true;
        }
        Some(out)
    }

    /// Takes the point at `slot` out of later queries (the others keep their order).
    pub(super) fn remove(&mut self, slot: usize) {
        let node = &mut self.nodes[self.bucket_of[slot] as usize];
        let (start, end) = (node.start as usize, node.live_end as usize);
        let Some(at) = self.live_slot[start..end].iter().position(|&s| s as usize == slot) else {
            return;
        };
        let at = start + at;
        self.live_slot.copy_within(at + 1..end, at);
        for axis in &mut self.live {
            axis.copy_within(at + 1..end, at);
        }
        node.live_end -= 1;
    }

    /// Builds the subtree of `items`, points with their indices (slots from `start`), into
    /// `nodes` in preorder, each node's right child by index (0 for a bucket); subtrees of
    /// `parallel_from` points or more build their halves in parallel (the same nodes).
    fn split(items: &mut [Item], start: usize, nodes: &mut Vec<Node>, parallel_from: usize) {
        let Block { lo, hi, .. } = Block::around(items.iter().map(|&(p, _)| p));
        let at = nodes.len();
        nodes.push(Node {
            lo,
            hi,
            start: start as u32,
            end: (start + items.len()) as u32,
            right: 0,
            live_end: (start + items.len()) as u32,
            max_radius: f32::INFINITY,
        });
        if items.len() <= BUCKET {
            return;
        }
        let mid = items.len() / 2;
        crate::kdtree::median_split(items, lo.map(f64::from), hi.map(f64::from), |&(p, i), a| {
            (f64::from(p[a]), i)
        });
        let parallel = items.len() >= parallel_from;
        let (left, right) = items.split_at_mut(mid);
        if !parallel {
            Self::split(left, start, nodes, parallel_from);
            nodes[at].right = nodes.len() as u32;
            Self::split(right, start + mid, nodes, parallel_from);
            return;
        }
        // Large halves are built apart, in parallel, then appended in the same preorder.
        let subtree = |items: &mut [Item], start: usize| {
            let mut own = Vec::new();
            Self::split(items, start, &mut own, parallel_from);
            own
        };
        let (l, r) = rayon::join(|| subtree(left, start), || subtree(right, start + mid));
        // A subtree's right-child links are by its own indices: shifted by where it lands.
        let append = |nodes: &mut Vec<Node>, part: Vec<Node>| {
            let base = nodes.len() as u32;
            nodes.extend(part.into_iter().map(|mut n| {
                if n.right != 0 {
                    n.right += base;
                }
                n
            }));
        };
        append(nodes, l);
        nodes[at].right = nodes.len() as u32;
        append(nodes, r);
    }

    /// The slot ranges of the nodes `log2(n / min_points)` levels down (the whole set in
    /// one block below `2 min_points` points), ascending, each with its box: spatial blocks
    /// of about equal counts that depend on the points alone.
    #[cfg(test)]
    pub(super) fn blocks(&self, min_points: usize) -> Vec<Block> {
        self.nodes_at(self.block_depth(min_points))
    }

    /// The depth of [`Buckets::blocks`]: `log2(n / min_points)`, 0 below `2 min_points`.
    pub(super) fn block_depth(&self, min_points: usize) -> u32 {
        let n = self.ids.len();
        if min_points == 0 || n < min_points.saturating_mul(2) {
            0
        } else {
            (n / min_points).ilog2()
        }
    }

    /// The nodes `depth` levels down (or a bucket above them), ascending, each with its
    /// box: together every slot once.
    pub(super) fn nodes_at(&self, depth: u32) -> Vec<Block> {
        let mut out = Vec::new();
        let mut stack = vec![(0usize, 0u32)];
        while let Some((at, level)) = stack.pop() {
            let Some(node) = self.nodes.get(at) else { break };
            if level == depth || node.right == 0 {
                out.push(Block {
                    start: node.start as usize,
                    end: node.end as usize,
                    lo: node.lo,
                    hi: node.hi,
                });
            } else {
                stack.push((node.right as usize, level + 1));
                stack.push((at + 1, level + 1));
            }
        }
        out
    }

    /// The coordinates of `slot`, read before any removal.
    pub(super) fn position(&self, slot: usize) -> [f32; 3] {
        let [x, y, z] = &self.live;
        [x[slot], y[slot], z[slot]]
    }

    /// The point at `slot` while it is in the buckets (every point before the first
    /// removal), else `None`.
    pub(super) fn point(&self, slot: usize) -> Option<[f32; 3]> {
        let node = &self.nodes[*self.bucket_of.get(slot)? as usize];
        let j = (node.start as usize..node.live_end as usize).find(|&j| self.live_slot[j] as usize == slot)?;
        Some([self.live[0][j], self.live[1][j], self.live[2][j]])
    }
}

mod compact;
pub(super) use compact::kept;
mod spacing;
#[cfg(test)]
mod tests;
mod within;
