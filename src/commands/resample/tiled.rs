//! `resample` in tiles (`--tile-points`, or an input that would not fit `--memory`): the
//! library's tiled run, the same sample as in memory, then the kept rows read in one more
//! streaming pass and written as `resample` writes them. `pcresample tiles finish` writes
//! its output here too.

use super::summary::{Seconds, Summary, Written};
use super::Job;
use crate::args::{GraphArgs, IoArgs};
use crate::files::{output_format, read_options, watched, write_output};
use crate::progress::Stage;
use crate::usage::{usage_bail, usage_ensure};
use anyhow::Result;
use pcresample::io::{Format, Progress};
use pcresample::tiles::{self, Merged, Plan};
use pcresample::{Config, Size};
use std::path::Path;
use std::time::Instant;

/// Bytes a point that the in-memory job takes per byte of input, by format (measured on
/// the default job: 66 to 78 bytes a point of a 12-byte PLY record, so about 6 times the
/// file; a LAZ file is some 5 times smaller than its records).
fn memory_per_file_byte(format: Format) -> u64 {
    match format {
        Format::Laz => 30,
        _ => 6,
    }
}

/// The machine's available memory (Linux: MemAvailable), if known.
fn available_memory() -> Option<u64> {
    let info = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = info.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib * 1024)
}

/// The tile size to run with: `--tile-points`, else tiles of about a quarter of the memory
/// budget when the in-memory job would not fit it, else `None` (in memory).
pub(super) fn tile_points(job: &Job, args: &GraphArgs) -> Result<Option<usize>> {
    let tiling = &job.tiling;
    if let Some(n) = tiling.tile_points {
        return Ok(Some(n));
    }
    // Only what a tiled run does is tiled unasked; the rest stays in memory.
    let config = config_for(job, args)?;
    if check(job, &config).is_err() || !matches!(job.filter, crate::args::FilterSpec::One(_)) {
        return Ok(None);
    }
    let Some(budget) = tiling.memory.or_else(available_memory) else {
        return Ok(None);
    };
    let Ok(format) = Format::of(&job.input) else {
        return Ok(None);
    };
    let bytes = std::fs::metadata(&job.input).map(|m| m.len()).unwrap_or(0);
    let need = bytes.saturating_mul(memory_per_file_byte(format));
    if need <= budget {
        return Ok(None);
    }
    // A tile takes about 150 bytes a point with its halo, and the merge 8 a point of the
    // whole input besides.
    let records = need / 70;
    let room = budget.saturating_sub(records * 8) / 4;
    let points = usize::try_from(room / 150).unwrap_or(usize::MAX).max(100_000);
    log::warn!(
        "{}: about {} MiB in memory, over the budget of {} MiB: running in tiles of {points} points (--tile-points sets the size)",
        job.input.display(),
        need >> 20,
        budget >> 20
    );
    Ok(Some(points))
}

/// Refuses what a tiled run does not do yet, as usage errors before any work.
pub(crate) fn check(job: &Job, config: &Config) -> Result<()> {
    usage_ensure!(
        job.ratios.is_empty(),
        "--ratios is not run in tiles yet: give one --ratio or --count with --tile-points"
    );
    usage_ensure!(
        job.attributes.is_none(),
        "--attributes is not run in tiles yet (drop --tile-points, or the attributes)"
    );
    if !tiles::supports(config) {
        usage_bail!(
            "--tile-points runs the high-pass, pairwise and covariance filters on a kNN graph; \
             --filter {} on --graph {} needs the whole cloud in memory",
            config.filter,
            config.graph.kind
        );
    }
    Ok(())
}

/// The job's configuration for a cloud whose count the plan finds: M as asked.
pub(crate) fn config_for(job: &Job, args: &GraphArgs) -> Result<Config> {
    let mut config = job.config(args, 0, false)?;
    config.size = match (job.count, job.ratio) {
        (Some(m), _) => Size::Count(m),
        (None, Some(r)) => Size::Ratio(r),
        (None, None) => Config::default().size,
    };
    Ok(config)
}

/// `resample` in tiles of about `tile_points` points.
pub(super) fn resample_tiled(job: &Job, args: &GraphArgs, iox: &IoArgs, quiet: bool, tile_points: usize) -> Result<()> {
    let config = config_for(job, args)?;
    check(job, &config)?;
    let show = crate::progress::enabled(quiet);
    let options = read_options(iox);
    let t = Instant::now();
    let mut plan = watched("planning", &options.progress, show, || {
        Plan::build(&job.input, &options, &config, tile_points)
    })?;
    // The buckets go beside the output (not to a temporary folder that may live in memory)
    // and are removed when the run ends, failed or not.
    let buckets = Buckets(hidden_beside(&job.output, "tiles"));
    plan.buckets = Some(buckets.0.clone());
    watched("splitting", &options.progress, show, || {
        tiles::split(&plan, &buckets.0, &options.progress)
    })?;
    let plan_seconds = t.elapsed().as_secs_f64();
    log::info!(
        "{}: {} points in {} tiles of at most {tile_points}",
        job.input.display(),
        plan.points,
        plan.tiles.len()
    );
    let progress = Progress::watched();
    let merged = watched("tiles", &progress, show, || tiles::run(&plan, &progress))?;
    write_tiled(&plan, &merged, &job.output, iox, args.json, quiet, plan_seconds)
}

/// A folder removed when dropped.
struct Buckets(std::path::PathBuf);

impl Drop for Buckets {
    fn drop(&mut self) {
        std::fs::remove_dir_all(&self.0).ok();
    }
}

/// `.NAME.WHAT-PID` beside `path`.
fn hidden_beside(path: &Path, what: &str) -> std::path::PathBuf {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    path.with_file_name(format!(".{name}.{what}-{}", std::process::id()))
}

/// Writes a tiled run's sample to `output` as `resample` writes it, and prints the
/// summary. `read`: the seconds of the plan's passes.
pub(crate) fn write_tiled(
    plan: &Plan,
    merged: &Merged,
    output: &Path,
    iox: &IoArgs,
    json: bool,
    quiet: bool,
    read: f64,
) -> Result<()> {
    let show = crate::progress::enabled(quiet);
    let t = Instant::now();
    let stage = Stage::start("writing", None, show);
    let sample = &merged.sample;
    let mut sorted = sample.indices.clone();
    sorted.sort_unstable();
    let kept = tiles::read_rows(plan, &sorted, &Progress::default())?;
    let format = output_format(output, iox, &kept)?;
    let mut extra = sample.columns(&merged.scores);
    if plan.config.sampler.is_progressive() {
        extra.push(pcresample::sample::rank_column(sample.indices.len()));
    }
    // LAS/LAZ copy the input's records by index; the other writers take the kept rows.
    let keep: Vec<u32> = if format.is_las() {
        sample.indices.clone()
    } else {
        #[allow(clippy::cast_possible_truncation, reason = "a position among the kept points")]
        let at = |i: &u32| sorted.binary_search(i).expect("kept") as u32;
        sample.indices.iter().map(at).collect()
    };
    write_output(&plan.input, output, format, &kept, &keep, &extra)?;
    stage.done();
    let config = &plan.config;
    let points_in = usize::try_from(plan.points).unwrap_or(usize::MAX);
    let summary = Summary {
        command: "resample",
        input: plan.input.display().to_string(),
        output: output.display().to_string(),
        format,
        outputs: vec![Written {
            file: output.display().to_string(),
            ratio: None,
            points: sample.indices.len(),
        }],
        points_in,
        points_out: sample.indices.len(),
        draws: Some(sample.draws),
        skipped_non_finite: kept.skipped,
        graph: config.graph.kind.to_string(),
        sigma_rule: config.graph.sigma.to_string(),
        sigma: merged.sigma,
        filter: config.filter.to_string(),
        sampler: Some(config.sampler.to_string()),
        uniform_floor: Some(config.uniform_floor),
        seed: Some(config.seed),
        c: 1.0,
        attributes: Vec::new(),
        device: format!("cpu, {} tiles", plan.tiles.len()),
        seconds: Seconds {
            read,
            graph: merged.seconds.graph,
            filter: merged.seconds.filter,
            sample: merged.seconds.sample,
            write: t.elapsed().as_secs_f64(),
        },
    };
    summary.print(json, quiet);
    Ok(())
}
