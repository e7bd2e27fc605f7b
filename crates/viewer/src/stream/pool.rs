//! GPU residency of streamed nodes: the point buffers hold `slots` slots of `slot_points`
//! points each (a node fills one); a node is placed in a free slot, else over the least
//! recently drawn node that the frame does not want.

use std::collections::{HashMap, HashSet};
use std::ops::Range;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Resident {
    slot: u32,
    points: u32,
    last_used: u64,
}

/// Which node lies in which slot.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Pool {
    slot_points: u32,
    free: Vec<u32>,
    resident: HashMap<usize, Resident>,
}

impl Pool {
    /// A pool of `capacity` points in slots of `slot_points` (at least one slot).
    pub fn new(capacity: u64, slot_points: u32) -> Self {
        let slot_points = slot_points.max(1);
        let slots = u32::try_from((capacity / u64::from(slot_points)).max(1)).unwrap_or(u32::MAX);
        Self {
            slot_points,
            free: (0..slots).rev().collect(),
            resident: HashMap::new(),
        }
    }

    /// Points per slot.
    pub fn slot_points(&self) -> u32 {
        self.slot_points
    }

    /// Slots in all.
    pub fn slots(&self) -> usize {
        self.free.len() + self.resident.len()
    }

    /// Points the buffers must hold.
    pub fn capacity(&self) -> u64 {
        self.slots() as u64 * u64::from(self.slot_points)
    }

    /// Whether `node` is on the GPU.
    pub fn is_resident(&self, node: usize) -> bool {
        self.resident.contains_key(&node)
    }

    /// Nodes on the GPU.
    pub fn resident_nodes(&self) -> usize {
        self.resident.len()
    }

    /// Points on the GPU.
    pub fn resident_points(&self) -> u64 {
        self.resident.values().map(|r| u64::from(r.points)).sum()
    }

    /// Marks `nodes` as drawn in frame `frame`.
    pub fn touch(&mut self, nodes: &[usize], frame: u64) {
        for n in nodes {
            if let Some(r) = self.resident.get_mut(n) {
                r.last_used = frame;
            }
        }
    }

    /// The first point of a slot for `node` (`points` of at most a slot): a free slot, else
    /// the slot of the least recently drawn resident node outside `keep`, which leaves (it is
    /// returned too). `None` when every slot holds a node in `keep`.
    pub fn place(
        &mut self,
        node: usize,
        points: u32,
        frame: u64,
        keep: &HashSet<usize>,
    ) -> Option<(u32, Option<usize>)> {
        if points > self.slot_points {
            return None;
        }
        if let Some(r) = self.resident.get(&node) {
            return Some((r.slot * self.slot_points, None));
        }
        let (slot, evicted) = match self.free.pop() {
            Some(s) => (s, None),
            None => {
                let (&old, r) = self
                    .resident
                    .iter()
                    .filter(|(n, _)| !keep.contains(n))
                    .min_by_key(|(n, r)| (r.last_used, **n))?;
                let slot = r.slot;
                self.resident.remove(&old);
                (slot, Some(old))
            }
        };
        self.resident.insert(
            node,
            Resident {
                slot,
                points,
                last_used: frame,
            },
        );
        Some((slot * self.slot_points, evicted))
    }

    /// The points of `node` in the buffers, if resident.
    pub fn range(&self, node: usize) -> Option<Range<u32>> {
        self.resident.get(&node).map(|r| {
            let a = r.slot * self.slot_points;
            a..a + r.points
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn free_slots_first_then_the_least_recently_drawn_node_outside_the_frame() {
        let mut p = Pool::new(3_000, 1_000);
        assert_eq!(p.slots(), 3);
        let none = HashSet::new();
        let a = p.place(10, 900, 1, &none).unwrap();
        let b = p.place(11, 1_000, 2, &none).unwrap();
        let c = p.place(12, 5, 3, &none).unwrap();
        let mut starts = [a.0, b.0, c.0];
        starts.sort_unstable();
        assert_eq!(starts, [0, 1_000, 2_000]);
        assert_eq!(p.resident_points(), 1_905);
        p.touch(&[10], 9);
        // Full: node 11 (frame 2) is the oldest outside the wanted set.
        let (start, evicted) = p.place(13, 10, 10, &HashSet::from([12])).unwrap();
        assert_eq!((start, evicted), (b.0, Some(11)));
        assert!(!p.is_resident(11) && p.is_resident(13));
        assert_eq!(p.range(13), Some(b.0..b.0 + 10));
        // Everything wanted: nothing leaves, nothing is placed.
        assert_eq!(p.place(14, 10, 11, &HashSet::from([10, 12, 13])), None);
        assert_eq!(p.place(15, 1_001, 11, &none), None, "larger than a slot");
        assert_eq!(p.place(10, 900, 12, &none), Some((a.0, None)), "already resident");
    }
}
