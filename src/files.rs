//! What the file commands share (reading with attributes, choosing and writing the output
//! format: PLY by default, LAS/LAZ when the input was LAS/LAZ, XYZ/CSV text), and the
//! `denoise` and `info` commands. `resample` and `score` are in `resample.rs`.

use crate::progress::Stage;
use anyhow::{Context, Result};
use pcresample::io::{self, ply_write, Column, Format, ReadOptions, Table};
use pcresample::{cpu, Engine, GraphConfig, GraphKind, PointCloud, Sigma};
use serde_json::{json, Value};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Input and output options shared by the file commands.
#[derive(clap::Args, Clone, Default)]
pub(crate) struct IoArgs {
    /// Reject points with NaN or infinite coordinates (default: skip them, with a count).
    #[arg(long)]
    pub(crate) strict: bool,
    /// Column names of a text input without a header, e.g. x,y,z,intensity.
    #[arg(long, value_delimiter = ',')]
    pub(crate) columns: Option<Vec<String>>,
    /// Output format: ply, las, laz (input LAS/LAZ only), xyz or csv (default: by the
    /// output's extension).
    #[arg(long)]
    pub(crate) format: Option<String>,
}

/// Reads a file for a command: the table (attributes included) and its cloud, with a
/// progress bar on stderr when `show` and the read lasts over a second.
pub(crate) fn read_table(input: &Path, io: &IoArgs, show: bool) -> Result<(Table, PointCloud)> {
    let options = ReadOptions {
        strict: io.strict,
        columns: io.columns.clone(),
        progress: io::Progress::watched(),
    };
    let stage = Stage::start_percent("reading", show);
    let reading = std::sync::atomic::AtomicBool::new(true);
    let table = std::thread::scope(|s| {
        let poller = s.spawn(|| {
            while reading.load(std::sync::atomic::Ordering::Relaxed) {
                stage.set_fraction(options.progress.fraction());
                std::thread::park_timeout(std::time::Duration::from_millis(100));
            }
        });
        let table = io::read(input, &options);
        reading.store(false, std::sync::atomic::Ordering::Relaxed);
        poller.thread().unpark();
        table
    })?;
    stage.done();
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
pub(crate) fn output_format(output: &Path, io: &IoArgs, table: &Table) -> Result<&'static str> {
    let by_ext = output
        .extension()
        .and_then(|e| e.to_str())
        .unwrap_or("")
        .to_ascii_lowercase();
    let f = match io.format.as_deref().unwrap_or(by_ext.as_str()) {
        "ply" => "ply",
        "las" => "las",
        "laz" => "laz",
        "xyz" | "txt" => "xyz",
        "csv" => "csv",
        other => anyhow::bail!(
            "{}: unknown output format `{other}` (ply, las, laz, xyz or csv; by --format or the extension)",
            output.display()
        ),
    };
    if matches!(f, "las" | "laz") {
        anyhow::ensure!(
            matches!(table.format, Format::Las | Format::Laz),
            "{}: LAS/LAZ output needs a LAS/LAZ input (its header and records are kept)",
            output.display()
        );
    }
    Ok(f)
}

/// Writes the rows `keep` with the `extra` columns in the chosen format.
pub(crate) fn write_output(
    input: &Path,
    output: &Path,
    format: &str,
    table: &Table,
    keep: &[u32],
    extra: &[Column],
) -> Result<()> {
    match format {
        "ply" => ply_write::write(output, table, keep, extra)?,
        "las" => io::las::write_selected(input, output, keep, false, extra)?,
        "laz" => io::las::write_selected(input, output, keep, true, extra)?,
        "csv" => io::text::write(output, table, keep, extra, ',')?,
        _ => io::text::write(output, table, keep, extra, ' ')?,
    }
    Ok(())
}

/// An output must not be the input, and its folder must exist (checked before any work).
pub(crate) fn check_output(input: &Path, output: &Path) -> Result<()> {
    if let (Ok(a), Ok(b)) = (input.canonicalize(), output.canonicalize()) {
        anyhow::ensure!(a != b, "{}: refusing to overwrite the input", output.display());
    }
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
    let staged: Vec<PathBuf> = targets
        .iter()
        .map(|t| {
            let name = t
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default();
            t.with_file_name(format!(".{name}.staged-{}", std::process::id()))
        })
        .collect();
    let discard = |from: usize| {
        for s in &staged[from..] {
            let _ = std::fs::remove_file(s);
        }
    };
    let mut done = Vec::with_capacity(targets.len());
    for (k, (s, t)) in staged.iter().zip(targets).enumerate() {
        match write(k, s).with_context(|| format!("writing {}", t.display())) {
            Ok(v) => done.push(v),
            Err(e) => {
                discard(0);
                return Err(e);
            }
        }
    }
    for (k, (s, t)) in staged.iter().zip(targets).enumerate() {
        if let Err(e) = std::fs::rename(s, t) {
            discard(k);
            let renamed: Vec<String> = targets[..k].iter().map(|t| t.display().to_string()).collect();
            anyhow::bail!(
                "{}: cannot rename the written file into place: {e} (already in place: {renamed:?})",
                t.display()
            );
        }
    }
    Ok(done)
}

pub(crate) fn graph_config(args: &crate::cli::GraphArgs) -> GraphConfig {
    GraphConfig {
        kind: args.graph.unwrap_or_default(),
        sigma: args.sigma,
    }
}

/// `denoise`: the low-pass filtered cloud, every attribute kept.
pub(crate) fn denoise_file(
    input: &Path,
    output: &Path,
    args: &crate::cli::GraphArgs,
    iox: &IoArgs,
    quiet: bool,
) -> Result<()> {
    check_output(input, output)?;
    let engine = crate::cli::open_engine(args.device, quiet)?;
    let show = crate::progress::enabled(quiet);
    let t = Instant::now();
    let (mut table, cloud) = read_table(input, iox, show)?;
    let t_read = t.elapsed().as_secs_f64();
    let format = output_format(output, iox, &table)?;
    anyhow::ensure!(
        !matches!(format, "las" | "laz"),
        "{}: denoise moves points, so it writes PLY or text, not the input's LAS records",
        output.display()
    );
    let config = graph_config(args);
    let (t_graph, t_filter, sigma, local) = match &engine {
        Engine::Gpu(ctx) => {
            let t = Instant::now();
            let stage = Stage::start("graph", None, show);
            let g = pcresample::gpu::build_graph_gpu(ctx, &cloud, &config)?;
            ctx.wait()?;
            stage.done();
            let t_graph = t.elapsed().as_secs_f64();
            let t = Instant::now();
            let stage = Stage::start("denoising", None, show);
            let local = pcresample::filter::gpu::denoise(&g)?;
            stage.done();
            (t_graph, t.elapsed().as_secs_f64(), g.sigma, local)
        }
        Engine::Cpu(_) => {
            let t = Instant::now();
            let stage = Stage::start("graph", None, show);
            let g = cpu::build_graph(&cloud, &config)?;
            stage.done();
            let t_graph = t.elapsed().as_secs_f64();
            let t = Instant::now();
            let stage = Stage::start("denoising", None, show);
            let local = pcresample::filter::cpu::denoise(cloud.positions(), &g);
            stage.done();
            (t_graph, t.elapsed().as_secs_f64(), g.sigma, local)
        }
    };
    let t = Instant::now();
    let stage = Stage::start("writing", None, show);
    let o = cloud.origin();
    table.xyz = local
        .iter()
        .map(|p| [0, 1, 2].map(|a| o[a] + f64::from(p[a])))
        .collect();
    let n = table.len();
    let keep: Vec<u32> = (0..u32::try_from(n)?).collect();
    let mut index = Column::with_capacity("index", io::ScalarType::U32, n);
    for i in &keep {
        index.data.extend_from_slice(&i.to_le_bytes());
    }
    write_output(input, output, format, &table, &keep, &[index])?;
    stage.done();
    let t_write = t.elapsed().as_secs_f64();
    if args.json {
        println!(
            "{}",
            json!({ "command": "denoise", "input": input.display().to_string(), "output": output.display().to_string(),
                    "format": format, "points": n, "skipped_non_finite": table.skipped, "graph": config.kind.to_string(),
                    "sigma_rule": config.sigma.to_string(), "sigma": sigma, "device": engine.describe(),
                    "seconds": { "read": t_read, "graph": t_graph, "filter": t_filter, "write": t_write } })
        );
    } else if !quiet {
        println!(
            "{n} points denoised (low-pass (I + D^-1 W) / 2; graph {} (sigma {sigma}), device {}); read {t_read:.2} s, graph {t_graph:.2} s, filter {t_filter:.2} s, write {t_write:.2} s -> {}",
            config.kind,
            engine.describe(),
            output.display()
        );
    }
    Ok(())
}

/// `info`: count, box, attributes and spacing.
pub(crate) fn info_file(input: &Path, iox: &IoArgs, json_out: bool, quiet: bool) -> Result<()> {
    let t = Instant::now();
    let (table, cloud) = read_table(input, iox, crate::progress::enabled(quiet))?;
    let t_read = t.elapsed().as_secs_f64();
    let pts = &table.xyz;
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for p in pts {
        for a in 0..3 {
            lo[a] = lo[a].min(p[a]);
            hi[a] = hi[a].max(p[a]);
        }
    }
    // Spacing: the median nearest-neighbour distance of every point (kNN k = 1, CPU path).
    let g = cpu::build_graph(
        &cloud,
        &GraphConfig {
            kind: GraphKind::knn(1),
            sigma: Sigma::Auto,
        },
    )?;
    let mut d: Vec<f32> = g.dist2.iter().map(|v| v.sqrt()).collect();
    d.sort_by(f32::total_cmp);
    let median = d.get(d.len() / 2).copied().unwrap_or(0.0);
    let duplicates = d.iter().filter(|&&v| v == 0.0).count();
    let attrs: Vec<Value> = table
        .columns
        .iter()
        .map(|c| json!({ "name": c.name, "type": c.ty.ply_name() }))
        .collect();
    let v = json!({
        "input": input.display().to_string(), "points": pts.len(), "skipped_non_finite": table.skipped,
        "min": lo, "max": hi, "attributes": attrs, "rgb": table.rgb().is_some(),
        "median_spacing": median, "mean_spacing": g.sigma, "points_with_a_duplicate": duplicates,
        "seconds_read": t_read,
    });
    if json_out {
        println!("{v}");
    } else {
        let names: Vec<String> = table.columns.iter().map(|c| format!("{} ({})", c.name, c.ty)).collect();
        println!(
            "{}: {} points{}; x {:.3}..{:.3}, y {:.3}..{:.3}, z {:.3}..{:.3}; attributes: {}; nearest-neighbour spacing median {:.4}, mean {:.4}; {} points have an exact duplicate; read in {:.2} s",
            input.display(),
            pts.len(),
            if table.skipped > 0 { format!(" ({} non-finite skipped)", table.skipped) } else { String::new() },
            lo[0],
            hi[0],
            lo[1],
            hi[1],
            lo[2],
            hi[2],
            if names.is_empty() { "none".to_owned() } else { names.join(", ") },
            median,
            g.sigma,
            duplicates,
            t_read
        );
    }
    Ok(())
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
