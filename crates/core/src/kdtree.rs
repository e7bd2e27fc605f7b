//! A static k-d tree over f64 points: the k nearest points of any query point (not only of
//! the tree's own points, which the graph's grid search answers), optionally excluding one
//! index, and every point within a radius. The evaluation measures with it and the
//! blue-noise sampler thins its pool with it.
//!
//! The tree is implicit: a permutation of the indices where the median of every range
//! `lo..hi` sits at `lo + (hi - lo) / 2`, with its split axis (the widest of the range's
//! bounding box) stored beside it; ranges of at most `LEAF` points are scanned. Building
//! is O(N log N) (one `select_nth_unstable` per level); a query visits O(log N) ranges on
//! a surface. Ties in distance are broken by the smaller index, so results never depend on
//! the thread that asks.

/// Ranges this small are scanned instead of split.
const LEAF: usize = 8;

/// One neighbour: its index into the tree's points and its squared distance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Near {
    /// Index into the points the tree was built from.
    pub index: u32,
    /// Squared Euclidean distance to the query.
    pub dist2: f64,
}

/// The k-d tree (see the module notes).
#[derive(Debug, Clone)]
pub struct KdTree {
    points: Vec<[f64; 3]>,
    order: Vec<u32>,
    axis: Vec<u8>,
}

impl KdTree {
    /// Builds the tree over `points` (indices are positions in `points`).
    pub fn new(points: Vec<[f64; 3]>) -> Self {
        #[allow(clippy::cast_possible_truncation, reason = "clouds hold fewer than 2^32 points")]
        let mut order: Vec<u32> = (0..points.len() as u32).collect();
        let mut axis = vec![0u8; points.len()];
        split(&points, &mut order, &mut axis);
        Self { points, order, axis }
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// Whether the tree holds no point.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// The point at `index`.
    pub fn point(&self, index: u32) -> [f64; 3] {
        self.points[index as usize]
    }

    /// The nearest point to `q` other than `exclude`, or `None` when there is none.
    pub fn nearest(&self, q: [f64; 3], exclude: Option<u32>) -> Option<Near> {
        let mut best = Best::new(1, exclude);
        self.search(0, self.order.len(), q, &mut best);
        best.items.first().copied()
    }

    /// The `k` nearest points to `q` (fewer when the tree is smaller), ordered by
    /// (distance, index).
    pub fn knn(&self, q: [f64; 3], k: usize) -> Vec<Near> {
        let mut best = Best::new(k, None);
        self.search(0, self.order.len(), q, &mut best);
        best.items
    }

    /// Calls `each(index, squared distance)` for every point within `radius2` (squared) of
    /// `q`, in the tree's order (the same order for the same tree and query).
    pub fn within(&self, q: [f64; 3], radius2: f64, each: &mut impl FnMut(u32, f64)) {
        self.visit(0, self.order.len(), q, radius2, each);
    }

    fn visit(&self, lo: usize, hi: usize, q: [f64; 3], radius2: f64, each: &mut impl FnMut(u32, f64)) {
        if hi - lo <= LEAF {
            for &i in &self.order[lo..hi] {
                let d = dist2(q, self.points[i as usize]);
                if d <= radius2 {
                    each(i, d);
                }
            }
            return;
        }
        let mid = lo + (hi - lo) / 2;
        let p = self.order[mid];
        let d = dist2(q, self.points[p as usize]);
        if d <= radius2 {
            each(p, d);
        }
        let ax = usize::from(self.axis[mid]);
        let diff = q[ax] - self.points[p as usize][ax];
        if diff <= 0.0 || diff * diff <= radius2 {
            self.visit(lo, mid, q, radius2, each);
        }
        if diff >= 0.0 || diff * diff <= radius2 {
            self.visit(mid + 1, hi, q, radius2, each);
        }
    }

    fn search(&self, lo: usize, hi: usize, q: [f64; 3], best: &mut Best) {
        if hi - lo <= LEAF {
            for &i in &self.order[lo..hi] {
                best.offer(i, dist2(q, self.points[i as usize]));
            }
            return;
        }
        let mid = lo + (hi - lo) / 2;
        let p = self.order[mid];
        best.offer(p, dist2(q, self.points[p as usize]));
        let ax = usize::from(self.axis[mid]);
        let diff = q[ax] - self.points[p as usize][ax];
        let (near, far) = if diff < 0.0 {
            ((lo, mid), (mid + 1, hi))
        } else {
            ((mid + 1, hi), (lo, mid))
        };
        self.search(near.0, near.1, q, best);
        if diff * diff <= best.bound() {
            self.search(far.0, far.1, q, best);
        }
    }
}

/// Squared distance.
pub fn dist2(a: [f64; 3], b: [f64; 3]) -> f64 {
    (0..3).map(|i| (a[i] - b[i]) * (a[i] - b[i])).sum()
}

/// Orders `order` in place into the implicit tree, writing each median's axis.
fn split(points: &[[f64; 3]], order: &mut [u32], axis: &mut [u8]) {
    if order.len() <= LEAF {
        return;
    }
    let mut lo = [f64::MAX; 3];
    let mut hi = [f64::MIN; 3];
    for &i in order.iter() {
        let p = points[i as usize];
        for a in 0..3 {
            lo[a] = lo[a].min(p[a]);
            hi[a] = hi[a].max(p[a]);
        }
    }
    let mid = order.len() / 2;
    let ax = median_split(order, lo, hi, |&i, a| (points[i as usize][a], i));
    #[allow(clippy::cast_possible_truncation, reason = "an axis, 0 to 2")]
    let ax = ax as u8;
    axis[mid] = ax;
    let (left, right) = order.split_at_mut(mid);
    let (left_axis, right_axis) = axis.split_at_mut(mid);
    split(points, left, left_axis);
    split(points, &mut right[1..], &mut right_axis[1..]);
}

/// Moves the median of `items` along the widest axis of the box `lo..hi` to the middle
/// (`items.len() / 2`; ties by index), the smaller coordinates before it, and returns the
/// axis. `key(item, axis)` is an item's coordinate and index: items that carry their
/// coordinates are compared without reading another array.
pub(crate) fn median_split<T>(
    items: &mut [T],
    lo: [f64; 3],
    hi: [f64; 3],
    key: impl Fn(&T, usize) -> (f64, u32),
) -> usize {
    let ax = (0..3)
        .max_by(|&a, &b| (hi[a] - lo[a]).total_cmp(&(hi[b] - lo[b])))
        .unwrap_or(0);
    let mid = items.len() / 2;
    items.select_nth_unstable_by(mid, |a, b| {
        let (a, b) = (key(a, ax), key(b, ax));
        a.0.total_cmp(&b.0).then(a.1.cmp(&b.1))
    });
    ax
}

/// The k best candidates so far, sorted by (distance, index).
struct Best {
    k: usize,
    exclude: Option<u32>,
    items: Vec<Near>,
}

impl Best {
    fn new(k: usize, exclude: Option<u32>) -> Self {
        Self {
            k,
            exclude,
            items: Vec::with_capacity(k + 1),
        }
    }

    /// The squared distance a candidate must not exceed to matter.
    fn bound(&self) -> f64 {
        if self.items.len() < self.k {
            f64::INFINITY
        } else {
            self.items.last().map_or(f64::INFINITY, |n| n.dist2)
        }
    }

    fn offer(&mut self, index: u32, dist2: f64) {
        if self.k == 0 || Some(index) == self.exclude {
            return;
        }
        let key = |n: &Near| (n.dist2, n.index);
        if self.items.len() == self.k && key(&Near { index, dist2 }) >= key(&self.items[self.k - 1]) {
            return;
        }
        let at = self
            .items
            .partition_point(|n| n.dist2 < dist2 || (n.dist2 == dist2 && n.index < index));
        self.items.insert(at, Near { index, dist2 });
        self.items.truncate(self.k);
    }
}
