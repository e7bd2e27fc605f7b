//! What the file commands share: reading with attributes and a progress bar, choosing and
//! writing the output format (PLY by default, LAS/LAZ when the input was LAS/LAZ, XYZ/CSV
//! text), the checks made before any work, all-or-none writes, and opening the engine.

use crate::args::{IoArgs, OutputFormat};
use crate::progress::Stage;
use anyhow::{Context, Result};
use pcresample::io::{self, ply_write, Column, Format, ReadOptions, Table};
use pcresample::DeviceChoice;
use pcresample::{Engine, PointCloud};
use std::path::{Path, PathBuf};

/// The read options of a command's input.
pub(crate) fn read_options(io: &IoArgs) -> ReadOptions {
    ReadOptions {
        strict: io.strict,
        columns: io.columns.clone(),
        progress: io::Progress::watched(),
        bounds: io.bounds,
        max_depth: io.max_depth,
    }
}

/// Runs `read` (a reader given `options`) with a percentage bar on stderr fed from the
/// reader's progress, shown when `show` and the read lasts over a second.
pub(crate) fn with_progress<T>(options: &ReadOptions, show: bool, read: impl FnOnce() -> T + Send) -> T
where
    T: Send,
{
    watched("reading", &options.progress, show, read)
}

/// Runs `work` with a percentage bar called `what` on stderr fed from `progress`, shown when
/// `show` and the work lasts over a second.
pub(crate) fn watched<T>(what: &str, progress: &io::Progress, show: bool, work: impl FnOnce() -> T + Send) -> T
where
    T: Send,
{
    let stage = Stage::start_percent(what, show);
    let running = std::sync::atomic::AtomicBool::new(true);
    let out = std::thread::scope(|s| {
        let poller = s.spawn(|| {
            while running.load(std::sync::atomic::Ordering::Relaxed) {
                stage.set_fraction(progress.fraction());
                std::thread::park_timeout(std::time::Duration::from_millis(100));
            }
        });
        let out = work();
        running.store(false, std::sync::atomic::Ordering::Relaxed);
        poller.thread().unpark();
        out
    });
    stage.done();
    out
}

/// Reads a file for a command: the table (attributes included) and its cloud, with a
/// progress bar on stderr when `show` and the read lasts over a second.
pub(crate) fn read_table(input: &Path, io: &IoArgs, show: bool) -> Result<(Table, PointCloud)> {
    let options = read_options(io);
    let table = with_progress(&options, show, || io::read(input, &options))?;
    anyhow::ensure!(
        !table.is_empty(),
        "{}: the file holds no point{}",
        input.display(),
        if table.skipped > 0 {
            format!(" with finite coordinates ({} skipped)", table.skipped)
        } else {
            String::new()
        }
    );
    let cloud = table.cloud().with_context(|| input.display().to_string())?;
    Ok((table, cloud))
}

/// The output format, from `--format` or the extension.
pub(crate) fn output_format(output: &Path, io: &IoArgs, table: &Table) -> Result<OutputFormat> {
    let Some(f) = OutputFormat::of(output, io.format) else {
        anyhow::bail!(
            "{}: unknown output format (ply, las, laz, xyz or csv; by --format or the extension)",
            output.display()
        )
    };
    if f.is_las() {
        anyhow::ensure!(
            matches!(table.format, Format::Las | Format::Laz),
            "{}: LAS/LAZ output needs a LAS/LAZ input (its header and records are kept)",
            output.display()
        );
        // The LAS writer copies the input's records by their index in the file, and a box or
        // depth keeps only some of them.
        anyhow::ensure!(
            io.bounds.is_none() && io.max_depth.is_none(),
            "{}: LAS/LAZ output copies the input's records by index, so it needs the whole input: \
             drop --bounds/--max-depth, or write PLY or text",
            output.display()
        );
    }
    Ok(f)
}

/// Read options that the input cannot honour, as usage errors before any work: `--columns`
/// names the columns of a text file without a header and means nothing for other formats.
pub(crate) fn check_read_args(input: &Path, io: &IoArgs) -> Result<()> {
    if io.columns.is_some() {
        crate::usage::usage_ensure!(
            matches!(Format::of(input), Ok(Format::Text)),
            "{}: --columns names the columns of a text input (.xyz, .csv, .txt); this file's format names its own",
            input.display()
        );
    }
    Ok(())
}

/// The output format's checks that need no reading, as usage errors before any work: a
/// known format (by `--format` or the extension), and LAS/LAZ output only from LAS/LAZ input.
pub(crate) fn check_output_format(input: &Path, output: &Path, io: &IoArgs) -> Result<()> {
    let f = OutputFormat::of(output, io.format);
    crate::usage::usage_ensure!(
        f.is_some(),
        "{}: unknown output format (ply, las, laz, xyz or csv; by --format or the extension)",
        output.display()
    );
    if f.is_some_and(OutputFormat::is_las) {
        crate::usage::usage_ensure!(
            matches!(Format::of(input), Ok(Format::Las | Format::Laz)),
            "{}: LAS/LAZ output needs a LAS/LAZ input (its header and records are kept)",
            output.display()
        );
    }
    Ok(())
}

/// Writes the rows `keep` with the `extra` columns in the chosen format.
pub(crate) fn write_output(
    input: &Path,
    output: &Path,
    format: OutputFormat,
    table: &Table,
    keep: &[u32],
    extra: &[Column],
) -> Result<()> {
    match format {
        OutputFormat::Ply => ply_write::write(output, table, keep, extra)?,
        OutputFormat::Las => io::las::write_selected(input, output, keep, false, extra)?,
        OutputFormat::Laz => io::las::write_selected(input, output, keep, true, extra)?,
        OutputFormat::Csv => io::text::write(output, table, keep, extra, ',')?,
        OutputFormat::Xyz => io::text::write(output, table, keep, extra, ' ')?,
    }
    Ok(())
}

/// An output must not be the input, and its folder must exist (checked before any work).
pub(crate) fn check_output(input: &Path, output: &Path) -> Result<()> {
    if let (Ok(a), Ok(b)) = (input.canonicalize(), output.canonicalize()) {
        anyhow::ensure!(a != b, "{}: refusing to overwrite the input", output.display());
    }
    check_folder(output)
}

/// The folder an output goes into must exist.
pub(crate) fn check_folder(output: &Path) -> Result<()> {
    if let Some(dir) = output.parent().filter(|d| !d.as_os_str().is_empty()) {
        anyhow::ensure!(
            dir.is_dir(),
            "{}: the folder {} does not exist",
            output.display(),
            dir.display()
        );
    }
    Ok(())
}

/// Writes several outputs all or none: `write(k, staged)` writes output `k` to a hidden
/// name beside `targets[k]`, and only when every write succeeded are the staged files
/// renamed over their targets. A failed write removes the staged files (never a target), so
/// files that existed before the run stay as they were.
pub(crate) fn write_all_or_none<T>(
    targets: &[PathBuf],
    mut write: impl FnMut(usize, &Path) -> Result<T>,
) -> Result<Vec<T>> {
    for t in targets {
        anyhow::ensure!(!t.is_dir(), "{}: is a folder, not a file", t.display());
    }
    // Registered staged files: removed on failure, on drop and by the signal handler.
    let staged: Vec<io::staging::Staged> = targets
        .iter()
        .map(|t| io::staging::Staged::with_tag(t, "staged"))
        .collect();
    let mut done = Vec::with_capacity(targets.len());
    for (k, (s, t)) in staged.iter().zip(targets).enumerate() {
        done.push(write(k, s.path()).with_context(|| format!("writing {}", t.display()))?);
    }
    for (k, (s, t)) in staged.into_iter().zip(targets).enumerate() {
        if let Err(e) = s.commit(t) {
            let renamed: Vec<String> = targets[..k].iter().map(|t| t.display().to_string()).collect();
            anyhow::bail!(
                "{}: cannot rename the written file into place: {e} (already in place: {renamed:?})",
                t.display()
            );
        }
    }
    Ok(done)
}

/// Opens the engine `choice` asks for and says which device it runs on.
pub(crate) fn open_engine(choice: DeviceChoice, quiet: bool) -> Result<Engine> {
    let engine = Engine::open(choice)?;
    if !quiet {
        let why = match (&engine, choice) {
            (Engine::Cpu(_), DeviceChoice::Auto) => " (no hardware GPU adapter; --device gpu runs on a software one)",
            _ => "",
        };
        eprintln!("device: {}{why}", engine.describe());
    }
    Ok(engine)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A failure at the second output leaves the first target (which existed) untouched and
    /// no staged file behind; a full success replaces both.
    #[test]
    fn all_or_none_keeps_existing_files_on_failure() {
        let dir = std::env::temp_dir().join(format!("pcresample-staged-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).expect("dir");
        let targets = vec![dir.join("a.txt"), dir.join("b.txt")];
        std::fs::write(&targets[0], "old").expect("write");
        let got = write_all_or_none(&targets, |k, p| {
            anyhow::ensure!(k == 0, "disk full");
            std::fs::write(p, "new").map_err(Into::into)
        });
        let e = format!("{:#}", got.expect_err("second fails"));
        assert!(e.contains("b.txt") && e.contains("disk full"), "{e}");
        assert_eq!(std::fs::read_to_string(&targets[0]).expect("a"), "old");
        let left: Vec<_> = std::fs::read_dir(&dir)
            .expect("dir")
            .map(|e| e.expect("entry").file_name())
            .collect();
        assert_eq!(left, vec![std::ffi::OsString::from("a.txt")]);
        write_all_or_none(&targets, |_, p| std::fs::write(p, "new").map_err(Into::into)).expect("both");
        for t in &targets {
            assert_eq!(std::fs::read_to_string(t).expect("t"), "new");
        }
        let _ = std::fs::remove_dir_all(&dir);
    }
}
