//! Level of detail: while the camera moves, draw only a prefix of a progressive order (the
//! graph-based distinct sample with a uniform floor: every prefix is itself a valid sample,
//! denser at contours), sized so frames stay within a time budget; draw everything when
//! still. The budget adapts to measured frame times.

use crate::render::{OrderSlot, Selection};

/// Level-of-detail state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Lod {
    /// Off: always draw everything.
    pub enabled: bool,
    /// Points drawn per view while moving.
    pub budget: u32,
    /// Frame time to aim for while moving, milliseconds.
    pub target_ms: f32,
    /// Adapt the budget to frame times.
    pub adaptive: bool,
}

/// Fewest points the budget shrinks to.
pub const MIN_BUDGET: u32 = 20_000;

impl Default for Lod {
    fn default() -> Self {
        Self {
            enabled: true,
            budget: 300_000,
            target_ms: 33.0,
            adaptive: true,
        }
    }
}

impl Lod {
    /// What a view of every point draws: everything when still (or LOD off, or few points),
    /// else the first `budget` points of the LOD order, or every k-th point before an order
    /// exists.
    pub fn all_points(&self, moving: bool, n: u32, lod_len: u32) -> Selection {
        if !self.enabled || !moving || n <= self.budget {
            Selection::All
        } else if lod_len >= self.budget {
            Selection::Order(OrderSlot::Lod, self.budget)
        } else {
            Selection::Stride(n.div_ceil(self.budget.max(1)))
        }
    }

    /// What a view of a sample (`slot`, `m` points) draws: a prefix of at most `budget`
    /// when moving and the sample is progressive (every prefix a valid sample), else all m.
    pub fn sample(&self, moving: bool, slot: OrderSlot, m: u32, progressive: bool) -> Selection {
        if self.enabled && moving && progressive && m > self.budget {
            Selection::Order(slot, self.budget)
        } else {
            Selection::Order(slot, m)
        }
    }

    /// Adapts the budget after a frame drawn while moving that took `frame_ms`.
    pub fn update(&mut self, moving: bool, frame_ms: f32, n: u32) {
        if !(self.enabled && self.adaptive && moving && frame_ms.is_finite() && frame_ms > 0.0) {
            return;
        }
        let ratio = self.target_ms / frame_ms;
        let factor = if ratio < 0.9 {
            ratio.max(0.5)
        } else if ratio > 1.25 {
            1.2
        } else {
            1.0
        };
        #[allow(
            clippy::cast_possible_truncation,
            clippy::cast_sign_loss,
            reason = "clamped to u32 below"
        )]
        let b = (f64::from(self.budget) * f64::from(factor))
            .round()
            .min(f64::from(u32::MAX)) as u32;
        self.budget = b.clamp(MIN_BUDGET, n.max(MIN_BUDGET));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn draws_everything_when_still_and_a_prefix_when_moving() {
        let lod = Lod {
            budget: 1000,
            ..Default::default()
        };
        assert_eq!(lod.all_points(false, 10_000, 5000), Selection::All);
        assert_eq!(
            lod.all_points(true, 10_000, 5000),
            Selection::Order(OrderSlot::Lod, 1000)
        );
        assert_eq!(lod.all_points(true, 10_000, 0), Selection::Stride(10));
        assert_eq!(lod.all_points(true, 800, 800), Selection::All);
        let off = Lod { enabled: false, ..lod };
        assert_eq!(off.all_points(true, 10_000, 5000), Selection::All);
        assert_eq!(
            lod.sample(true, OrderSlot::Graph, 5000, true),
            Selection::Order(OrderSlot::Graph, 1000)
        );
        assert_eq!(
            lod.sample(true, OrderSlot::Graph, 5000, false),
            Selection::Order(OrderSlot::Graph, 5000)
        );
        assert_eq!(
            lod.sample(false, OrderSlot::Graph, 5000, true),
            Selection::Order(OrderSlot::Graph, 5000)
        );
    }

    #[test]
    fn budget_shrinks_on_slow_frames_grows_on_fast_ones_and_stays_bounded() {
        let mut lod = Lod {
            budget: 100_000,
            ..Default::default()
        };
        lod.update(true, 66.0, 1_000_000);
        assert_eq!(lod.budget, 50_000);
        lod.update(true, 10.0, 1_000_000);
        assert_eq!(lod.budget, 60_000);
        lod.update(false, 1000.0, 1_000_000);
        assert_eq!(lod.budget, 60_000, "still frames leave the budget alone");
        for _ in 0..100 {
            lod.update(true, 1000.0, 1_000_000);
        }
        assert_eq!(lod.budget, MIN_BUDGET);
        for _ in 0..200 {
            lod.update(true, 1.0, 1_000_000);
        }
        assert_eq!(lod.budget, 1_000_000);
    }
}
