//! Work off the GIL: the core runs on a worker thread while the calling thread, which
//! holds the GIL only between waits, reports progress to an optional callback and checks
//! for Ctrl-C. An interrupt cancels the core's run ([`core::io::Progress::cancel`]), waits
//! for the worker to stop (the CPU path's searches skip their remaining rows), and raises
//! the `KeyboardInterrupt`.

use crate::errors::to_py;
use pcresample_core as core;
use pyo3::exceptions::PyRuntimeError;
use pyo3::prelude::*;
use std::sync::mpsc::{self, RecvTimeoutError};
use std::time::Duration;

/// How often the calling thread wakes for signals and progress.
const TICK: Duration = Duration::from_millis(50);

/// What the worker sends back: the core's result, or its panic's message.
type Outcome<T> = Result<core::Result<T>, String>;

/// Runs `work` on a worker thread, its progress watched; `callback(fraction)` is called
/// every [`TICK`] while it runs and with 1.0 at its end.
pub(crate) fn detached<T: Send>(
    py: Python<'_>,
    callback: Option<&Bound<'_, PyAny>>,
    work: impl FnOnce(&core::io::Progress) -> core::Result<T> + Send,
) -> PyResult<T> {
    let progress = core::io::Progress::watched();
    let (tx, rx) = mpsc::channel::<Outcome<T>>();
    std::thread::scope(|s| {
        let watched = progress.clone();
        s.spawn(move || {
            let outcome = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| work(&watched)))
                .map_err(|p| panic_message(p.as_ref()));
            // The receiver is gone only if the caller stopped waiting, which it never does.
            let _ = tx.send(outcome);
        });
        let mut rx = rx;
        loop {
            let (back, got) = py.detach(move || {
                let got = rx.recv_timeout(TICK);
                (rx, got)
            });
            rx = back;
            match got {
                Ok(Ok(result)) => {
                    if let (Ok(_), Some(cb)) = (&result, callback) {
                        cb.call1((1.0f32,))?;
                    }
                    return result.map_err(|e| to_py(py, e));
                }
                Ok(Err(panic)) => {
                    return Err(PyRuntimeError::new_err(format!("pcresample: internal error: {panic}")));
                }
                Err(RecvTimeoutError::Disconnected) => {
                    return Err(PyRuntimeError::new_err(
                        "pcresample: the worker thread ended without a result",
                    ));
                }
                Err(RecvTimeoutError::Timeout) => {}
            }
            let checked = py
                .check_signals()
                .and_then(|()| callback.map_or(Ok(()), |cb| cb.call1((progress.fraction(),)).map(drop)));
            if let Err(e) = checked {
                progress.cancel();
                // The worker ends at its next check; its result (Cancelled) is dropped.
                drop(py.detach(move || rx.recv()));
                return Err(e);
            }
        }
    })
}

fn panic_message(p: &(dyn std::any::Any + Send)) -> String {
    p.downcast_ref::<&str>()
        .map(|s| (*s).to_owned())
        .or_else(|| p.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "a panic".to_owned())
}
