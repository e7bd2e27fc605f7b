//! Staged files: every writer writes into a hidden temporary file beside its target
//! (`dir/.name.partial-PID`, same file system, so the rename is atomic) and renames it into
//! place only when the whole file is written.
//!
//! Each staged name is registered here while it exists, so that an interrupted run can
//! remove what it left half written: the command line's SIGINT/SIGTERM handler calls
//! [`remove_all_and_hold`] before it exits. A [`Staged`] guard removes its file when dropped
//! without [`Staged::commit`] (errors, panics), and unregisters it either way.

use std::path::{Path, PathBuf};
use std::sync::{Mutex, MutexGuard};

static STAGED: Mutex<Vec<PathBuf>> = Mutex::new(Vec::new());

fn registry() -> MutexGuard<'static, Vec<PathBuf>> {
    // A writer that panicked while holding the lock left the list itself intact.
    STAGED.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
}

/// `dir/.name.partial-PID` for `target`.
pub fn temp_name(target: &Path) -> PathBuf {
    temp_name_with(target, "partial")
}

/// `dir/.name.TAG-PID` for `target`.
fn temp_name_with(target: &Path, tag: &str) -> PathBuf {
    let name = target
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    target.with_file_name(format!(".{name}.{tag}-{}", std::process::id()))
}

/// A registered temporary file for one target. The file itself is created by the caller
/// at [`Staged::path`]; the guard only names, tracks and removes it.
#[derive(Debug)]
pub struct Staged {
    path: PathBuf,
    committed: bool,
}

impl Staged {
    /// Registers `dir/.name.partial-PID` for `target` (before the caller creates it, so an
    /// interruption between the two cannot leave an unregistered file).
    pub fn new(target: &Path) -> Self {
        Self::register(temp_name(target))
    }

    /// Registers `dir/.name.TAG-PID` (several outputs staged side by side use their own tag).
    pub fn with_tag(target: &Path, tag: &str) -> Self {
        Self::register(temp_name_with(target, tag))
    }

    fn register(path: PathBuf) -> Self {
        registry().push(path.clone());
        Self { path, committed: false }
    }

    /// Where the caller writes.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Renames the staged file over `target`; on failure the staged file is removed.
    pub fn commit(mut self, target: &Path) -> std::io::Result<()> {
        let renamed = std::fs::rename(&self.path, target);
        self.committed = renamed.is_ok();
        renamed
    }
}

impl Drop for Staged {
    fn drop(&mut self) {
        if !self.committed {
            let _ = std::fs::remove_file(&self.path);
        }
        let mut list = registry();
        if let Some(k) = list.iter().position(|p| *p == self.path) {
            list.swap_remove(k);
        }
    }
}

/// A registered scratch folder (a tiled run's buckets): removed with everything in it when
/// the guard drops, or by [`remove_all_and_hold`] when the run is interrupted.
#[derive(Debug)]
pub struct Scratch {
    path: PathBuf,
}

impl Scratch {
    /// Registers the folder `dir/.name.TAG-PID` beside `target` (created by the caller).
    pub fn beside(target: &Path, tag: &str) -> Self {
        let path = temp_name_with(target, tag);
        registry().push(path.clone());
        Self { path }
    }

    /// The folder.
    pub fn path(&self) -> &Path {
        &self.path
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.path);
        let mut list = registry();
        if let Some(k) = list.iter().position(|p| *p == self.path) {
            list.swap_remove(k);
        }
    }
}

/// The staged files and scratch folders that exist now (for tests and diagnostics).
pub fn in_flight() -> Vec<PathBuf> {
    registry().clone()
}

/// Removes every staged file and keeps the registry locked until the process exits, so no
/// writer can stage a new file afterwards (scratch folders go too). Returns how many files
/// and folders were removed. Call this
/// only on the way out (a signal handler's thread, right before `exit`): any writer that
/// then tries to stage or finish a file blocks.
pub fn remove_all_and_hold() -> usize {
    let list = registry();
    let remove = |p: &PathBuf| {
        if p.is_dir() {
            std::fs::remove_dir_all(p).is_ok()
        } else {
            std::fs::remove_file(p).is_ok()
        }
    };
    let removed = list.iter().filter(|p| remove(p)).count();
    std::mem::forget(list);
    removed
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_dropped_guard_removes_its_file_and_a_committed_one_renames() {
        let dir = std::env::temp_dir().join(format!("pcresample-staging-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("dir");
        let target = dir.join("out.ply");
        {
            let s = Staged::new(&target);
            std::fs::write(s.path(), b"half").expect("write");
            assert!(in_flight().contains(&s.path().to_path_buf()));
        }
        assert!(!temp_name(&target).exists(), "dropped guard left its file");
        assert!(!in_flight().contains(&temp_name(&target)));
        let s = Staged::with_tag(&target, "staged");
        std::fs::write(s.path(), b"whole").expect("write");
        let staged = s.path().to_path_buf();
        s.commit(&target).expect("rename");
        assert!(!staged.exists() && !in_flight().contains(&staged));
        assert_eq!(std::fs::read(&target).expect("target"), b"whole");
        let _ = std::fs::remove_dir_all(&dir);
    }

    /// The writers' common path stages through the registry: while `atomic_write` writes,
    /// its temporary file is in flight, so the signal handler would remove it.
    #[test]
    fn atomic_write_registers_its_temporary_file() {
        let dir = std::env::temp_dir().join(format!("pcresample-staging-aw-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("dir");
        let target = dir.join("out.xyz");
        let tmp = temp_name(&target);
        crate::io::atomic_write(&target, |w| {
            w.write_all(b"1 2 3\n").expect("write");
            assert!(in_flight().contains(&tmp), "not registered while writing");
            Ok(())
        })
        .expect("write");
        assert!(!in_flight().contains(&tmp) && !tmp.exists());
        let failed = crate::io::atomic_write(&dir.join("bad.xyz"), |_| Err(crate::io::bad(&target, "disk full")));
        assert!(failed.is_err());
        assert!(
            !temp_name(&dir.join("bad.xyz")).exists(),
            "a failed write left its file"
        );
        let _ = std::fs::remove_dir_all(&dir);
    }
}
