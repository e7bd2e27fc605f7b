//! The streaming app's scripted run (`--screenshot`): load, then time blocks of frames that
//! draw nothing (the empty scene) alternating with blocks that stream, print both, save the
//! frame. Alternating blocks compare the two under the same conditions (a slow spell of the
//! machine falls on both), and each block's first frame, which still holds the other
//! block's work, is not counted.

use super::StreamApp;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, AtomicI32, Ordering};
use std::sync::Arc;

/// A scripted run's state.
pub(super) struct Script {
    pub(super) path: PathBuf,
    pub(super) frames: u32,
    pub(super) phase: Phase,
    /// Frames timed so far (both kinds).
    pub(super) timed: u32,
    /// Whether the last two frames drew nothing.
    pub(super) last: [bool; 2],
    /// Frame times with nothing drawn, and while streaming.
    pub(super) empty_ms: Vec<f32>,
    pub(super) times_ms: Vec<f32>,
    pub(super) requested: bool,
    pub(super) done: Arc<AtomicBool>,
    pub(super) code: Arc<AtomicI32>,
}

/// Where a scripted run is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Phase {
    /// Loading until every wanted node is resident.
    Settle,
    /// Timing blocks of frames that draw nothing and blocks that stream, alternately.
    Timing,
    /// Saving the screenshot.
    Shot,
}

/// Frames per block of one kind.
const BLOCK: u32 = 6;

impl Script {
    /// Whether this frame draws nothing (a block of the empty scene).
    pub(super) fn empty_now(&self) -> bool {
        self.phase == Phase::Timing && (self.timed / BLOCK).is_multiple_of(2)
    }
}

/// The mean and the median of the last half of `v` (the moving budget has adapted by then).
fn last_half(v: &[f32]) -> (f32, f32) {
    let mut h = v[v.len() / 2..].to_vec();
    if h.is_empty() {
        return (0.0, 0.0);
    }
    let mean = h.iter().sum::<f32>() / h.len() as f32;
    h.sort_unstable_by(f32::total_cmp);
    (mean, h[h.len() / 2])
}

impl StreamApp {
    /// Screenshot mode: once every wanted node is loaded, blocks of frames with nothing
    /// drawn (the empty scene's cost, loads and camera as usual) alternating with blocks
    /// streaming, until each kind has `frames` timed frames; prints both means and medians
    /// and their ratios, then saves the last frame.
    pub(super) fn script_step(&mut self, ctx: &egui::Context) {
        let settled = self.loader.pending() == 0
            && self
                .wanted
                .iter()
                .all(|w| self.pool.is_resident(w.0) || self.failed.contains(&w.0))
            && self.frame > 2;
        let (ms, drawn, resident, budget) = (self.frame_ms, self.drawn, self.pool.resident_points(), self.budget);
        let moving = self.moving();
        let errors = self.errors.join("; ");
        let Some(s) = self.script.as_mut() else { return };
        if s.done.load(Ordering::SeqCst) {
            ctx.send_viewport_cmd(egui::ViewportCommand::Close);
            return;
        }
        ctx.request_repaint();
        if !errors.is_empty() && !s.requested {
            eprintln!("pcresample-viewer: {errors}");
            s.code.store(1, Ordering::SeqCst);
            s.phase = Phase::Shot;
        }
        match s.phase {
            Phase::Settle if settled => s.phase = Phase::Timing,
            Phase::Settle => {}
            Phase::Timing => {
                // `ms` is the time since the last frame: the last frame's. Counted when the
                // frame before it was of the same kind (not a block's first).
                let empty = s.empty_now();
                if s.timed >= 2 && s.last[0] == s.last[1] {
                    if s.last[1] {
                        s.empty_ms.push(ms);
                    } else {
                        s.times_ms.push(ms);
                    }
                }
                s.last = [s.last[1], empty];
                s.timed += 1;
                if s.empty_ms.len() >= s.frames as usize && s.times_ms.len() >= s.frames as usize {
                    s.phase = Phase::Shot;
                }
            }
            Phase::Shot if !s.requested => {
                s.requested = true;
                let ((empty, empty_median), (avg, median)) = (last_half(&s.empty_ms), last_half(&s.times_ms));
                if avg > 0.0 {
                    println!(
                        "average frame time {avg:.2} ms ({:.1} fps) over the last {} frames, {:.2}x the empty scene's \
                         {empty:.2} ms; median {median:.2} ms, {:.2}x the empty scene's {empty_median:.2} ms; \
                         {} points drawn in {} nodes, {} resident of a budget of {}; camera {}",
                        1000.0 / avg,
                        s.times_ms.len() - s.times_ms.len() / 2,
                        avg / empty.max(1e-3),
                        median / empty_median.max(1e-3),
                        drawn.1,
                        drawn.0,
                        resident,
                        budget,
                        if moving { "moving" } else { "still" }
                    );
                }
                crate::script::save_and_finish(ctx, s.path.clone(), s.done.clone(), s.code.clone());
            }
            Phase::Shot => {}
        }
    }
}
