//! The buckets narrowed to the points that the blocks' passes left, in the same order.

use super::Buckets;

impl Buckets {
    /// Keeps only the slots flagged in `keep` (before any removal), renumbered in their
    /// order: the kept slot s becomes the number of kept slots below it. Nodes keep their
    /// boxes, largest radii and lists, and each bucket its points in their order, so every
    /// query meets the same points, in the same order and at the same distances, as on the
    /// buckets with the others removed; its arrays are only shorter, which the whole pool's
    /// last removals, spread over all of it, read far faster.
    pub(in super::super) fn keep(&mut self, keep: &[bool]) {
        let n = self.ids.len();
        assert_eq!(keep.len(), n, "one flag a slot");
        debug_assert!(
            self.nodes.iter().all(|node| node.live_end == node.end),
            "only before any removal: then position j holds slot j"
        );
        // below[s]: kept slots below s (n + 1 of them, for the nodes' ends).
        let mut below = Vec::with_capacity(n + 1);
        let mut count = 0u32;
        for &k in keep {
            below.push(count);
            count += u32::from(k);
        }
        below.push(count);
        self.ids = kept(&self.ids, keep);
        self.bucket_of = kept(&self.bucket_of, keep);
        for axis in &mut self.live {
            *axis = kept(axis, keep);
        }
        self.live_slot = (0..count).collect();
        for node in &mut self.nodes {
            node.start = below[node.start as usize];
            node.end = below[node.end as usize];
            node.live_end = node.end;
        }
    }
}

/// The entries of `v` (one a slot) whose slots are flagged in `keep`, in order: a per-slot
/// array after [`Buckets::keep`].
pub(in super::super) fn kept<T: Copy>(v: &[T], keep: &[bool]) -> Vec<T> {
    v.iter().zip(keep).filter(|(_, &k)| k).map(|(&x, _)| x).collect()
}
