//! The streaming app's scripted run (`--screenshot`): load, time the empty scene, time the
//! stream, print both, save the frame.

use super::StreamApp;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, AtomicI32, Ordering};
use std::sync::Arc;

/// A scripted run's state.
pub(super) struct Script {
    pub(super) path: PathBuf,
    pub(super) frames: u32,
    pub(super) phase: Phase,
    /// Frame times with nothing drawn, then while streaming.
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
    /// Timing frames that draw nothing.
    Empty,
    /// Timing frames that stream.
    Streaming,
    /// Saving the screenshot.
    Shot,
}

impl StreamApp {
    /// Screenshot mode: once every wanted node is loaded, `frames` frames with nothing drawn
    /// (the empty scene's cost, loads and camera as usual), then `frames` frames streaming;
    /// prints both averages and their ratio, then saves the last frame.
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
        // The first frame of each phase is not timed (it still holds the last one's work).
        match s.phase {
            Phase::Settle if settled => s.phase = Phase::Empty,
            Phase::Settle => {}
            Phase::Empty => {
                s.empty_ms.push(ms);
                if s.empty_ms.len() > s.frames as usize {
                    s.phase = Phase::Streaming;
                }
            }
            Phase::Streaming => {
                s.times_ms.push(ms);
                if s.times_ms.len() > s.frames as usize {
                    s.phase = Phase::Shot;
                }
            }
            Phase::Shot if !s.requested => {
                s.requested = true;
                // The last half of each phase: the moving budget has adapted by then.
                let mean = |v: &[f32]| {
                    let v = &v[v.len() / 2..];
                    v.iter().sum::<f32>() / v.len().max(1) as f32
                };
                let (empty, avg) = (mean(&s.empty_ms), mean(&s.times_ms));
                if avg > 0.0 {
                    println!(
                        "average frame time {avg:.2} ms ({:.1} fps) over the last {} frames, {:.2}x the empty scene's \
                         {empty:.2} ms; {} points drawn in {} nodes, {} resident of a budget of {}; camera {}",
                        1000.0 / avg,
                        s.frames.div_ceil(2),
                        avg / empty.max(1e-3),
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
