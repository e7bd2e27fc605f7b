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
    /// Output format: ply, las, laz (input LAS/LAZ only), xyz (or txt) or csv (default: by
    /// the output's extension).
    #[arg(long, value_parser = ["ply", "las", "laz", "xyz", "txt", "csv"])]
    pub(crate) format: Option<String>,
    /// Read only the points inside the box minx,miny,minz,maxx,maxy,maxz (any format; a COPC
    /// file decodes only the octree nodes that meet it).
    #[arg(long, value_parser = parse_bounds, allow_hyphen_values = true)]
    pub(crate) bounds: Option<io::Bounds>,
    /// COPC files only: read the octree nodes down to this depth (0: the root node).
    #[arg(long)]
    pub(crate) max_depth: Option<u32>,
}

fn parse_bounds(s: &str) -> std::result::Result<io::Bounds, String> {
    io::Bounds::parse(s)
}

/// The read options of a command's input.
fn read_options(io: &IoArgs) -> ReadOptions {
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
fn with_progress<T>(options: &ReadOptions, show: bool, read: impl FnOnce() -> T + Send) -> T
where
    T: Send,
{
    let stage = Stage::start_percent("reading", show);
    let reading = std::sync::atomic::AtomicBool::new(true);
    let out = std::thread::scope(|s| {
        let poller = s.spawn(|| {
            while reading.load(std::sync::atomic::Ordering::Relaxed) {
                stage.set_fraction(options.progress.fraction());
                std::thread::park_timeout(std::time::Duration::from_millis(100));
            }
        });
        let out = read();
        reading.store(false, std::sync::atomic::Ordering::Relaxed);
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
    let by_ext = output
        .extension()
        .and_then(|e| e.to_str())
        .unwrap_or("")
        .to_ascii_lowercase();
    let f = io.format.as_deref().unwrap_or(by_ext.as_str());
    crate::usage::usage_ensure!(
        matches!(f, "ply" | "las" | "laz" | "xyz" | "txt" | "csv"),
        "{}: unknown output format `{f}` (ply, las, laz, xyz or csv; by --format or the extension)",
        output.display()
    );
    if matches!(f, "las" | "laz") {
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

pub(crate) fn graph_config(args: &crate::cli::GraphArgs) -> GraphConfig {
    GraphConfig {
        kind: args.graph.unwrap_or_default(),
        sigma: args.sigma,
    }
}

/// `denoise`: the low-pass filtered cloud, every attribute kept (LAS/LAZ: every record with
/// its X, Y, Z re-quantised).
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
    // LAS/LAZ: the input's records with X, Y, Z re-quantised (the scale and offset widened,
    // with a warning, only if a moved point leaves their range).
    let mut quantised = Value::Null;
    if matches!(format, "las" | "laz") {
        let q = io::las::write_moved(input, output, &table.xyz, format == "laz", &[index])?;
        quantised = json!({ "scale": q.scale, "offset": q.offset, "widened": q.widened });
    } else {
        write_output(input, output, format, &table, &keep, &[index])?;
    }
    stage.done();
    let t_write = t.elapsed().as_secs_f64();
    if args.json {
        let mut v = json!({ "command": "denoise", "input": input.display().to_string(), "output": output.display().to_string(),
                    "format": format, "points": n, "skipped_non_finite": table.skipped, "graph": config.kind.to_string(),
                    "sigma_rule": config.sigma.to_string(), "sigma": sigma, "device": engine.describe(),
                    "seconds": { "read": t_read, "graph": t_graph, "filter": t_filter, "write": t_write } });
        if !quantised.is_null() {
            v["quantisation"] = quantised;
        }
        println!("{v}");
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

/// Points `info` keeps for the spacing: every point of a file this size or smaller, a
/// regular subsample (every 2nd, 4th, ... point) of a larger one, so memory stays bounded.
const INFO_SAMPLE: usize = 1 << 21;

/// Reads a file for `info` batch by batch (`io::scan::summarize`: nothing per point kept
/// but the spacing sample), with the progress bar of [`read_table`].
fn summarize_input(input: &Path, io: &IoArgs, show: bool) -> Result<io::scan::Summary> {
    let options = read_options(io);
    let summary = with_progress(&options, show, || io::scan::summarize(input, &options, INFO_SAMPLE))?;
    anyhow::ensure!(
        summary.points > 0,
        "{}: the file holds no point{}",
        input.display(),
        if summary.skipped > 0 {
            format!(" with finite coordinates ({} skipped)", summary.skipped)
        } else {
            String::new()
        }
    );
    Ok(summary)
}

/// `info`: count, box, attributes and spacing, read as a stream (bounded memory); for
/// LAS/LAZ also the header (version, point format, scale, offset, CRS, VLRs, point fields).
pub(crate) fn info_file(input: &Path, iox: &IoArgs, json_out: bool, quiet: bool) -> Result<()> {
    let t = Instant::now();
    let summary = summarize_input(input, iox, crate::progress::enabled(quiet))?;
    let cloud = PointCloud::from_f64(&summary.sample).with_context(|| input.display().to_string())?;
    let t_read = t.elapsed().as_secs_f64();
    let (lo, hi) = (summary.min, summary.max);
    // Spacing: the median nearest-neighbour distance of every point (kNN k = 1, CPU path),
    // of the sample's points in a file over INFO_SAMPLE points.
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
    let attrs: Vec<Value> = summary
        .columns
        .iter()
        .map(|(name, ty)| json!({ "name": name, "type": ty.ply_name() }))
        .collect();
    let las = match Format::of(input) {
        Ok(Format::Las | Format::Laz) => Some(io::las::info(input)?),
        _ => None,
    };
    let mut v = json!({
        "input": input.display().to_string(), "points": summary.points, "skipped_non_finite": summary.skipped,
        "min": lo, "max": hi, "attributes": attrs, "rgb": summary.rgb,
        "median_spacing": median, "mean_spacing": g.sigma, "points_with_a_duplicate": duplicates,
        "spacing_points": summary.sample.len(), "spacing_every": summary.sample_every,
        "bounds": iox.bounds.map(|b| [b.min, b.max]), "max_depth": iox.max_depth,
        "seconds_read": t_read,
    });
    if let Some(h) = &las {
        v["las"] = json!({
            "version": format!("{}.{}", h.version.0, h.version.1), "point_format": h.point_format,
            "compressed": h.compressed, "record_length": h.record_length, "points": h.points,
            "scale": h.scale, "offset": h.offset, "crs": h.crs,
            "vlrs": h.vlrs.iter().map(|r| json!({ "user_id": r.user_id, "record_id": r.record_id,
                "description": r.description, "length": r.length, "extended": r.extended })).collect::<Vec<_>>(),
            "fields": h.fields.iter().map(|(n, t)| json!({ "name": n, "type": t.ply_name() })).collect::<Vec<_>>(),
        });
    }
    if json_out {
        println!("{v}");
    } else {
        let names: Vec<String> = summary
            .columns
            .iter()
            .map(|(name, ty)| format!("{name} ({ty})"))
            .collect();
        println!(
            "{}: {} points{}; x {:.3}..{:.3}, y {:.3}..{:.3}, z {:.3}..{:.3}; attributes: {}; nearest-neighbour spacing median {}, mean {}; {} points have an exact duplicate; read in {:.2} s",
            input.display(),
            summary.points,
            if summary.skipped > 0 { format!(" ({} non-finite skipped)", summary.skipped) } else { String::new() },
            lo[0],
            hi[0],
            lo[1],
            hi[1],
            lo[2],
            hi[2],
            if names.is_empty() { "none".to_owned() } else { names.join(", ") },
            significant(f64::from(median)),
            significant(f64::from(g.sigma)),
            duplicates,
            t_read
        );
        if summary.sample_every > 1 {
            println!(
                "  (spacing and duplicates of every {}th point: {} of the {} points; memory stays bounded)",
                summary.sample_every,
                summary.sample.len(),
                summary.points
            );
        }
        if let Some(h) = &las {
            let g = |v: [f64; 3]| v.map(|x| x.to_string()).join(" ");
            let records: Vec<String> = h
                .vlrs
                .iter()
                .map(|r| {
                    let kind = if r.extended { "EVLR " } else { "" };
                    format!(
                        "{kind}{}/{} \"{}\" ({} B)",
                        r.user_id, r.record_id, r.description, r.length
                    )
                })
                .collect();
            let fields: Vec<String> = h.fields.iter().map(|(n, t)| format!("{n} ({t})")).collect();
            println!(
                "{}LAS {}.{}, point format {} ({}-byte records, {} points declared); scale {}, offset {}; CRS: {}; records: {}; point fields: x, y, z, {}",
                if h.compressed { "LAZ: " } else { "" },
                h.version.0,
                h.version.1,
                h.point_format,
                h.record_length,
                h.points,
                g(h.scale),
                g(h.offset),
                h.crs.as_deref().unwrap_or("none"),
                if records.is_empty() { "none".to_owned() } else { records.join(", ") },
                fields.join(", ")
            );
        }
    }
    Ok(())
}

/// `v` to 4 significant digits: plain from 0.001 to 99999, else in exponent notation
/// (`1.234e-5`); 0 as `0`.
fn significant(v: f64) -> String {
    if v == 0.0 || !v.is_finite() {
        return if v == 0.0 { "0".to_owned() } else { v.to_string() };
    }
    #[allow(clippy::cast_possible_truncation, reason = "a decimal exponent of a finite f64")]
    let e = v.abs().log10().floor() as i32;
    if (-3..5).contains(&e) {
        format!("{v:.*}", usize::try_from(3 - e).unwrap_or(0))
    } else {
        format!("{v:.3e}")
    }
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
