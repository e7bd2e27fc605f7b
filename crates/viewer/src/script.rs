//! Scripted runs (`--screenshot`): wait for the load and the recompute, time N frames,
//! print the average frame time, the recompute's stages, the eval figures of the sample and
//! of the uniform one, and the adapter line (where the compute ran), save the last frame,
//! exit.

use crate::app::ViewerApp;
use std::sync::atomic::Ordering;
use std::time::Duration;

impl ViewerApp {
    pub(crate) fn script_step(&mut self, ctx: &egui::Context) {
        let ready = self.scene.is_some() && !self.busy();
        let failed = !self.errors.is_empty() && !self.busy();
        let (ms, drawn, lod_on, moving) = (self.frame_ms, self.drawn, self.lod.enabled, self.moving());
        let n = self.scene.as_ref().map_or(0, |s| s.cloud.len());
        let errors = self.errors.join("; ");
        let stages = self.computed.as_ref().map(|c| {
            let v: Vec<String> = c.stages.iter().map(|(n, s)| format!("{n} {s:.3} s")).collect();
            format!("scores and sample shown after {:.3} s; {}", c.shown_after, v.join(", "))
        });
        let adapter = self.adapter.clone();
        let figures = self.computed.as_ref().and_then(|c| c.figures.clone()).map(|f| match f {
            Ok(f) => format!(
                "eval figures: uniform: {}; {}: {}",
                crate::figures::line(&f.uniform),
                crate::settings::SAMPLERS[self.pipeline.sampler.min(crate::settings::SAMPLERS.len() - 1)].0,
                crate::figures::line(&f.sample)
            ),
            Err(e) => e,
        });
        let Some(s) = self.script.as_mut() else { return };
        if s.done.load(Ordering::SeqCst) {
            ctx.send_viewport_cmd(egui::ViewportCommand::Close);
            return;
        }
        if !ready && !failed {
            ctx.request_repaint_after(Duration::from_millis(500));
            return;
        }
        ctx.request_repaint();
        if failed && !s.requested {
            eprintln!("pcresample-viewer: {errors}");
            s.exit_code.store(1, Ordering::SeqCst);
        } else if !ready {
            return;
        }
        if s.frames_left > 0 && !failed {
            // The first frame after the data arrived uploads buffers: not timed.
            if ms > 0.0 && s.frames_left > 0 {
                s.times_ms.push(ms);
            }
            s.frames_left -= 1;
        } else if !s.requested {
            s.requested = true;
            let timed = &s.times_ms[s.times_ms.len().min(1)..];
            if !timed.is_empty() {
                let mean = |v: &[f32]| v.iter().sum::<f32>() / v.len().max(1) as f32;
                let avg = mean(timed);
                // The adaptive LOD budget settles within a few frames: the second half shows
                // the settled rate.
                let settled = mean(&timed[timed.len() / 2..]);
                println!(
                    "average frame time {avg:.2} ms ({:.1} fps) over {} frames, {settled:.2} ms over the last half; \
                     {n} points, {drawn} drawn per view; LOD {}; camera {}",
                    1000.0 / avg,
                    timed.len(),
                    if lod_on { "on" } else { "off" },
                    if moving { "moving" } else { "still" },
                );
            }
            if let Some(stages) = stages {
                println!("recompute: {stages}");
            }
            if let Some(figures) = figures {
                println!("{figures}");
            }
            println!("adapter: {adapter}");
            save_and_finish(ctx, s.path.clone(), s.done.clone(), s.exit_code.clone());
        }
    }
}

/// Asks egui for this frame's pixels, saves them to `path` (a failure sets `code` to 1) and
/// then sets `done`, which closes a scripted run (both apps' screenshot mode).
pub(crate) fn save_and_finish(
    ctx: &egui::Context,
    path: std::path::PathBuf,
    done: std::sync::Arc<std::sync::atomic::AtomicBool>,
    code: std::sync::Arc<std::sync::atomic::AtomicI32>,
) {
    ctx.request_screenshot(move |image| {
        match crate::ui::save_png(&path, &image) {
            Ok(()) => eprintln!("saved {}", path.display()),
            Err(e) => {
                eprintln!("pcresample-viewer: {e:#}");
                code.store(1, Ordering::SeqCst);
            }
        }
        done.store(true, Ordering::SeqCst);
    });
}
