//! The blue-noise sampler's queue: the most crowded pool point first.

/// A binary max-heap of (weight, point), larger index first on ties. Weights only drop,
/// so an entry's key may be stale (too high): [`Heap::pop`] refreshes the top until it is
/// current, which returns exactly the point an eagerly updated heap would, without sifting
/// on every drop.
pub(super) struct Heap {
    items: Vec<(f64, u32)>,
}

impl Heap {
    /// A heap of only the points `which` (the others are never popped).
    pub(super) fn of(weight: &[f64], which: impl IntoIterator<Item = u32>) -> Self {
        let mut h = Self {
            items: which.into_iter().map(|i| (weight[i as usize], i)).collect(),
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
    pub(super) fn pop(&mut self, weight: &[f64]) -> Option<usize> {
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

    #[test]
    fn heap_pops_largest_first_and_follows_lowered_weights() {
        let mut w = vec![3.0, 1.0, 5.0, 5.0, 2.0];
        let mut h = Heap::of(&w, 0..5);
        assert_eq!(h.pop(&w), Some(3), "ties go to the larger index");
        w[2] = 0.5;
        let order: Vec<usize> = std::iter::from_fn(|| h.pop(&w)).collect();
        assert_eq!(order, vec![0, 4, 1, 2]);
    }
}
