//! How far a read or a run has come, for a progress bar: the working thread records records
//! done of the total (every 65,536 records), a watching thread reads the fraction and may
//! ask the work to stop ([`Progress::cancel`]). The default watches nothing and costs a
//! branch per record.

use crate::error::{Error, Result};
use std::sync::atomic::{AtomicBool, AtomicU32, Ordering};
use std::sync::Arc;

/// Records between updates.
const EVERY: usize = 1 << 16;

/// A read's or a run's progress (clones share it).
#[derive(Debug, Clone, Default)]
pub struct Progress(Option<Arc<Shared>>);

#[derive(Debug, Default)]
struct Shared {
    millionths: AtomicU32,
    cancelled: AtomicBool,
}

impl Progress {
    /// A progress another thread can watch with [`Progress::fraction`].
    pub fn watched() -> Self {
        Self(Some(Arc::default()))
    }

    /// The fraction done, 0 to 1 (0 when nothing is watched).
    pub fn fraction(&self) -> f32 {
        #[allow(clippy::cast_precision_loss, reason = "millionths")]
        self.0
            .as_ref()
            .map_or(0.0, |a| a.millionths.load(Ordering::Relaxed) as f32 / 1e6)
    }

    /// Sets `done` of `total`.
    pub fn at(&self, done: usize, total: usize) {
        if let Some(a) = &self.0 {
            #[allow(
                clippy::cast_possible_truncation,
                clippy::cast_sign_loss,
                clippy::cast_precision_loss,
                reason = "millionths, clamped"
            )]
            let m = (done as f64 / total.max(1) as f64 * 1e6).clamp(0.0, 1e6) as u32;
            a.millionths.store(m, Ordering::Relaxed);
        }
    }

    /// Asks the work to stop: the CPU path's searches skip their remaining rows and the run
    /// returns [`Error::Cancelled`] at its next check (between passes and stages). Nothing
    /// happens to an unwatched progress.
    pub fn cancel(&self) {
        if let Some(a) = &self.0 {
            a.cancelled.store(true, Ordering::Relaxed);
        }
    }

    /// True once [`Progress::cancel`] was called.
    pub fn cancelled(&self) -> bool {
        self.0.as_ref().is_some_and(|a| a.cancelled.load(Ordering::Relaxed))
    }

    /// [`Error::Cancelled`] once cancelled.
    pub(crate) fn check(&self) -> Result<()> {
        if self.cancelled() {
            return Err(Error::Cancelled);
        }
        Ok(())
    }

    /// [`Progress::at`] every 65,536 records: call it once per record.
    pub(crate) fn tick(&self, done: usize, total: usize) {
        if done.is_multiple_of(EVERY) {
            self.at(done, total);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fractions_are_shared_clamped_and_zero_unwatched() {
        let p = Progress::watched();
        let q = p.clone();
        q.at(1, 4);
        assert!((p.fraction() - 0.25).abs() < 1e-6);
        q.at(9, 4);
        assert_eq!(p.fraction(), 1.0);
        q.tick(3, 4);
        assert_eq!(p.fraction(), 1.0, "tick updates every 65,536 records only");
        q.tick(65_536, 131_072);
        assert!((p.fraction() - 0.5).abs() < 1e-6);
        let none = Progress::default();
        none.at(1, 2);
        assert_eq!(none.fraction(), 0.0);
    }

    #[test]
    fn a_cancel_is_shared_and_checked() {
        let p = Progress::watched();
        let q = p.clone();
        assert!(p.check().is_ok());
        q.cancel();
        assert!(p.cancelled());
        assert!(matches!(p.check(), Err(Error::Cancelled)));
        let none = Progress::default();
        none.cancel();
        assert!(!none.cancelled(), "an unwatched progress cannot be cancelled");
    }
}
