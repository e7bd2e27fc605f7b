//! A panic inside the `las`/`laz` decoders turned into an [`Error::File`]. The `laz` crate
//! checks corrupted arithmetic-coder state with `debug_assert!` (so a flipped bit in a `.laz`
//! panics in debug and test builds, and gives an I/O error in release); [`guarded`] catches
//! such a panic and names the file and the point reached.
//!
//! While a guarded decode runs, a panic hook that drops messages from panics located in the
//! `las`/`laz` crates' sources (and passes every other panic to the hook it replaced) keeps
//! the caught panic off stderr; the replaced hook is put back when the last guarded decode
//! ends.

use super::bad;
use crate::error::{Error, Result};
use std::cell::Cell;
use std::panic::{self, AssertUnwindSafe, PanicHookInfo};
use std::path::Path;
use std::sync::{Arc, Mutex, PoisonError};

type Hook = Arc<dyn Fn(&PanicHookInfo<'_>) + Send + Sync + 'static>;

/// Guarded decodes running now, and the hook the quiet hook replaced.
static QUIET: Mutex<(usize, Option<Hook>)> = Mutex::new((0, None));

/// Runs `decode` on `path`; a panic inside becomes an [`Error::File`] naming the file, the
/// number of points `reached` holds (the decoder keeps it up to date) and the panic message.
pub(crate) fn guarded<T>(path: &Path, reached: &Cell<u64>, decode: impl FnOnce() -> Result<T>) -> Result<T> {
    let quiet = Quiet::enter();
    let result = panic::catch_unwind(AssertUnwindSafe(decode));
    drop(quiet);
    result.unwrap_or_else(|payload| Err(corrupt(path, reached.get(), &message(payload.as_ref()))))
}

/// The message of a caught panic.
pub(crate) fn message(payload: &(dyn std::any::Any + Send)) -> String {
    payload
        .downcast_ref::<&str>()
        .map(|s| (*s).to_owned())
        .or_else(|| payload.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "no message".to_owned())
}

fn corrupt(path: &Path, reached: u64, why: &str) -> Error {
    bad(
        path,
        format!("corrupted point data: the LAS/LAZ decoder failed after {reached} points ({why})"),
    )
}

/// Whether a panic comes from the `las` or `laz` crates' sources (`.../laz-0.12.2/src/...`).
fn from_decoder(info: &PanicHookInfo<'_>) -> bool {
    info.location().is_some_and(|l| {
        let parts: Vec<&str> = l.file().split(['/', '\\']).collect();
        parts
            .iter()
            .any(|part| part.starts_with("laz-") || part.starts_with("las-"))
    })
}

/// The quiet hook, installed while at least one `Quiet` lives.
struct Quiet;

impl Quiet {
    fn enter() -> Self {
        let mut state = QUIET.lock().unwrap_or_else(PoisonError::into_inner);
        if state.0 == 0 {
            let previous: Hook = Arc::from(panic::take_hook());
            let inner = Arc::clone(&previous);
            panic::set_hook(Box::new(move |info| {
                if !from_decoder(info) {
                    inner(info);
                }
            }));
            state.1 = Some(previous);
        }
        state.0 += 1;
        Quiet
    }
}

impl Drop for Quiet {
    fn drop(&mut self) {
        let mut state = QUIET.lock().unwrap_or_else(PoisonError::into_inner);
        state.0 -= 1;
        if state.0 == 0 {
            if let Some(previous) = state.1.take() {
                // `take_hook`/`set_hook` must not run while this thread panics.
                if !std::thread::panicking() {
                    drop(panic::take_hook());
                    panic::set_hook(Box::new(move |info| previous(info)));
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_panic_becomes_a_file_error_and_the_hook_returns() {
        let reached = Cell::new(0);
        let got: Result<()> = guarded(Path::new("x.laz"), &reached, || {
            reached.set(7);
            panic!("boom");
        });
        let e = got.expect_err("caught").to_string();
        assert!(
            e.contains("x.laz") && e.contains("after 7 points") && e.contains("boom"),
            "{e}"
        );
        assert_eq!(QUIET.lock().unwrap_or_else(PoisonError::into_inner).0, 0);
        let ok = guarded(Path::new("y.laz"), &reached, || Ok(3));
        assert_eq!(ok.ok(), Some(3));
    }
}
