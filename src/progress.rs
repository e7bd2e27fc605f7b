//! Progress on stderr (indicatif) for stages that last over a second: a spinner with the
//! elapsed time, or a bar when the total is known. Shown only when stderr is a terminal and
//! not `-q`; a stage that ends within a second never draws.

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::io::IsTerminal as _;
use std::time::Duration;

/// One stage's indicator; call [`Stage::done`] (or drop it) when the stage ends.
pub(crate) struct Stage {
    bar: ProgressBar,
}

/// Whether indicators may draw: not quiet and stderr is a terminal.
pub(crate) fn enabled(quiet: bool) -> bool {
    !quiet && std::io::stderr().is_terminal()
}

impl Stage {
    /// A stage called `what`, with `total` steps when known.
    pub(crate) fn start(what: &str, total: Option<u64>, show: bool) -> Self {
        let bar = ProgressBar::with_draw_target(total, ProgressDrawTarget::hidden());
        let style = match total {
            Some(_) => ProgressStyle::with_template("{msg:>10} [{bar:40}] {human_pos}/{human_len} {per_sec} eta {eta}"),
            None => ProgressStyle::with_template("{spinner} {msg} {elapsed}"),
        };
        if let Ok(style) = style {
            bar.set_style(style.progress_chars("=> "));
        }
        bar.set_message(what.to_owned());
        if show {
            let b = bar.clone();
            std::thread::spawn(move || {
                std::thread::sleep(Duration::from_secs(1));
                if !b.is_finished() {
                    b.set_draw_target(ProgressDrawTarget::stderr());
                    b.enable_steady_tick(Duration::from_millis(120));
                }
            });
        }
        Self { bar }
    }

    /// A stage whose progress is a fraction, drawn as a percentage.
    pub(crate) fn start_percent(what: &str, show: bool) -> Self {
        let s = Self::start(what, Some(1000), show);
        if let Ok(style) = ProgressStyle::with_template("{msg:>10} [{bar:40}] {percent:>3}% eta {eta}") {
            s.bar.set_style(style.progress_chars("=> "));
        }
        s
    }

    /// Sets the position from a fraction done (0 to 1) of a [`Stage::start_percent`] stage.
    pub(crate) fn set_fraction(&self, f: f32) {
        #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss, reason = "permille")]
        self.bar.set_position((f.clamp(0.0, 1.0) * 1000.0) as u64);
    }

    /// Sets the position (steps done).
    pub(crate) fn set(&self, done: u64) {
        self.bar.set_position(done);
    }

    /// Ends the stage and clears its line.
    pub(crate) fn done(self) {
        self.bar.finish_and_clear();
    }
}

impl Drop for Stage {
    fn drop(&mut self) {
        if !self.bar.is_finished() {
            self.bar.finish_and_clear();
        }
    }
}
