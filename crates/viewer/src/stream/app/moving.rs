//! How many points the stream draws while the camera moves.

/// The points drawn while the camera moves: adapted so that a frame costs about
/// [`MOVING_COST`] times a frame that draws nothing (measured whenever nothing is drawn,
/// else assumed [`EMPTY_MS`]).
#[derive(Debug, Clone, PartialEq)]
pub(super) struct MovingBudget {
    pub(super) points: u64,
    most: u64,
    empty_ms: Vec<f32>,
}

/// A moving frame's cost against the empty scene's that the budget aims for.
/// (1.15: the issue allows 1.3, and a frame on a busy 2-core machine varies by 0.1 either way.)
const MOVING_COST: f32 = 1.15;
/// The empty scene's frame time assumed before one is measured, milliseconds.
const EMPTY_MS: f32 = 25.0;
/// Fewest points drawn while moving.
const MOVING_MIN: u64 = 2_000;

impl MovingBudget {
    pub(super) fn new(most: u64) -> Self {
        Self {
            points: most.min(20_000),
            most,
            empty_ms: Vec::new(),
        }
    }

    /// After a frame of `ms` that drew `drawn` points (moving or not).
    pub(super) fn update(&mut self, moving: bool, drawn: u64, ms: f32) {
        if !(ms.is_finite() && ms > 0.0) {
            return;
        }
        if drawn == 0 {
            if self.empty_ms.len() < 64 {
                self.empty_ms.push(ms);
            }
            return;
        }
        if !moving {
            return;
        }
        let mut e = self.empty_ms.clone();
        e.sort_unstable_by(f32::total_cmp);
        let empty = e.get(e.len() / 2).copied().unwrap_or(EMPTY_MS);
        let ratio = MOVING_COST * empty / ms;
        let factor = if ratio < 0.95 {
            ratio.max(0.5)
        } else if ratio > 1.1 {
            ratio.min(1.2)
        } else {
            1.0
        };
        #[allow(
            clippy::cast_possible_truncation,
            clippy::cast_sign_loss,
            clippy::cast_precision_loss,
            reason = "a count"
        )]
        let p = (self.points as f64 * f64::from(factor)).round() as u64;
        self.points = p.clamp(MOVING_MIN, self.most.max(MOVING_MIN));
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_moving_budget_aims_at_the_empty_scenes_cost() {
        let mut b = super::MovingBudget::new(1_000_000);
        assert_eq!(b.points, 20_000);
        b.points = 200_000;
        for _ in 0..5 {
            b.update(true, 0, 20.0);
        }
        // 60 ms against a target of 1.15 x 20 ms: halve (the largest step down).
        b.update(true, 200_000, 60.0);
        assert_eq!(b.points, 100_000);
        b.update(true, 100_000, 24.0);
        assert_eq!(b.points, 100_000, "on target");
        b.update(false, 100_000, 200.0);
        assert_eq!(b.points, 100_000, "still frames leave it alone");
        for _ in 0..50 {
            b.update(true, 5, 1_000.0);
        }
        assert_eq!(b.points, super::MOVING_MIN);
        for _ in 0..200 {
            b.update(true, 5, 1.0);
        }
        assert_eq!(b.points, 1_000_000);
    }
}
