//! `resample` in tiles (`--tile-points`, or an input that would not fit `--memory`): the
//! library's tiled run, the same sample as in memory, then the kept rows read in one more
//! streaming pass and written as `resample` writes them. `pcresample tiles finish` writes
//! its output here too.

use super::budget::{by_memory, SCORES};
use super::summary::{Seconds, Summary, Written};
use super::Job;
use crate::args::{GraphArgs, IoArgs, OutputFormat, TileArgs};
use crate::files::{output_format, read_options, watched, write_output};
use crate::progress::Stage;
use crate::usage::{usage_bail, usage_ensure};
use anyhow::Result;
use pcresample::io::staging::Scratch as Buckets;
use pcresample::io::{Format, Progress};
use pcresample::tiles::{self, Merged, Plan};
use pcresample::{Config, Size};
use std::path::Path;
use std::time::Instant;

/// The tile size to run with: `--tile-points`, else tiles sized by the memory budget when
/// the in-memory job would not fit it ([`SCORES`]), else `None` (in memory).
pub(super) fn tile_points(job: &Job, args: &GraphArgs) -> Result<Option<usize>> {
    let points = choose_tile_points(job, args)?;
    refuse_gpu(&job.input, &job.tiling, args, points.is_some())?;
    Ok(points)
}

/// `--device gpu` with a run in tiles (`tiled`) is a usage error: tiles run on the CPU path.
pub(crate) fn refuse_gpu(input: &Path, tiling: &TileArgs, args: &GraphArgs, tiled: bool) -> Result<()> {
    let forced = tiling.tile_points.is_some();
    usage_ensure!(
        !tiled || args.device != pcresample::DeviceChoice::Gpu,
        "--device gpu runs in memory, and {} runs in tiles on the CPU path ({}): drop --device gpu{}",
        input.display(),
        if forced {
            "--tile-points"
        } else {
            "it would not fit --memory"
        },
        if forced {
            " or --tile-points"
        } else {
            ", or give a larger --memory"
        }
    );
    Ok(())
}

fn choose_tile_points(job: &Job, args: &GraphArgs) -> Result<Option<usize>> {
    if let Some(n) = job.tiling.tile_points {
        return Ok(Some(n));
    }
    // Only what a tiled run does is tiled unasked; the rest stays in memory.
    let config = config_for(job, args)?;
    if check(job, &config).is_err() || !matches!(job.filter, crate::args::FilterSpec::One(_)) {
        return Ok(None);
    }
    Ok(by_memory(&job.input, &job.tiling, SCORES))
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
    let (plan, _buckets, plan_seconds) = plan_and_split((&job.input, &job.output), iox, &config, tile_points, show)?;
    let progress = Progress::watched();
    let merged = watched("tiles", &progress, show, || tiles::run(&plan, &progress))?;
    write_tiled(&plan, &merged, &job.output, iox, args.json, quiet, plan_seconds)
}

/// `score` in tiles: every point's score from the tiles' two passes (no draw), then every
/// point written with its attributes, score, multiplicity and index in one more streaming
/// pass, as `score` writes them in memory. PLY is written batch by batch; LAS/LAZ copy the
/// input's records (holding the added columns, 12 bytes a point); text is refused.
pub(super) fn score_tiled(job: &Job, args: &GraphArgs, iox: &IoArgs, quiet: bool, tile_points: usize) -> Result<()> {
    let config = config_for(job, args)?;
    check(job, &config)?;
    let format = every_point_format("score", &job.input, &job.output, iox)?;
    let show = crate::progress::enabled(quiet);
    let (plan, buckets, plan_seconds) = plan_and_split((&job.input, &job.output), iox, &config, tile_points, show)?;
    let progress = Progress::watched();
    let scored = watched("tiles", &progress, show, || tiles::score(&plan, &progress))?;
    drop(buckets);
    let t = Instant::now();
    let writing = Progress::watched();
    let skipped = watched("writing", &writing, show, || {
        write_scored(&plan, &scored.scores, &job.output, format, &writing)
    })?;
    let points = scored.scores.len();
    let summary = Summary {
        command: "score",
        input: plan.input.display().to_string(),
        output: job.output.display().to_string(),
        format,
        outputs: vec![Written {
            file: job.output.display().to_string(),
            ratio: None,
            points,
        }],
        points_in: points,
        points_out: points,
        draws: None,
        skipped_non_finite: skipped,
        graph: config.graph.kind.to_string(),
        graph_rule: config.graph.kind.to_string(),
        sigma_rule: config.graph.sigma.to_string(),
        sigma: scored.sigma,
        filter: config.filter.to_string(),
        sampler: None,
        uniform_floor: None,
        seed: None,
        c: 1.0,
        attributes: Vec::new(),
        device: format!("cpu, {} tiles", plan.tiles.len()),
        seconds: Seconds {
            read: plan_seconds,
            graph: scored.seconds.graph,
            filter: scored.seconds.filter,
            sample: 0.0,
            write: t.elapsed().as_secs_f64(),
        },
    };
    summary.print(args.json, quiet);
    Ok(())
}

/// Every point of the plan's input with `scores`: the columns of
/// [`pcresample::Sample::every_point`]. Returns the non-finite points skipped.
fn write_scored(
    plan: &Plan,
    scores: &[f32],
    output: &Path,
    format: OutputFormat,
    progress: &Progress,
) -> Result<usize> {
    let mut skipped = 0usize;
    if format.is_las() {
        let all = 0..u32::try_from(scores.len())?;
        let extra = score_columns(scores, all.clone());
        let keep: Vec<u32> = all.collect();
        pcresample::io::las::write_selected(&plan.input, output, &keep, format == OutputFormat::Laz, &extra)?;
        return Ok(0);
    }
    pcresample::io::ply_write::write_batches(output, plan.points, &mut |emit| {
        tiles::for_each_batch(plan, progress, &mut |batch, first| {
            skipped += batch.skipped;
            let rows = batch_rows(plan, first, batch.len())?;
            emit(
                batch,
                &score_columns(&scores[rows.start as usize..rows.end as usize], rows),
            )
        })
    })?;
    Ok(skipped)
}

/// The input indices of a batch of `len` points from input index `first`, checked against
/// the plan (a file grown since the plan is an error, not a panic or a wrong file).
pub(crate) fn batch_rows(plan: &Plan, first: u64, len: usize) -> pcresample::Result<std::ops::Range<u32>> {
    let end = first + len as u64;
    if end > plan.points {
        return Err(pcresample::Error::File {
            path: plan.input.clone(),
            what: format!(
                "more than the {} points planned: the file changed since the plan",
                plan.points
            ),
        });
    }
    // The plan holds at most 2^32 - 1 points (checked when planned).
    let index = |i: u64| u32::try_from(i).map_err(|_| pcresample::Error::TooLarge("2^32 points or more".into()));
    Ok(index(first)?..index(end)?)
}

/// The columns `score` adds to the points `rows` (`scores` theirs): score, multiplicity (1)
/// and index, as [`pcresample::Sample::columns`] of every point.
fn score_columns(scores: &[f32], rows: std::ops::Range<u32>) -> Vec<pcresample::io::Column> {
    use pcresample::io::{Column, ScalarType};
    let n = scores.len();
    let mut score = Column::with_capacity("score", ScalarType::F32, n);
    let mut mult = Column::with_capacity("multiplicity", ScalarType::U32, n);
    for s in scores {
        score.data.extend_from_slice(&s.to_le_bytes());
        mult.data.extend_from_slice(&1u32.to_le_bytes());
    }
    vec![score, mult, index_column(rows)]
}

/// The u32 `index` column of the points `rows`.
pub(crate) fn index_column(rows: std::ops::Range<u32>) -> pcresample::io::Column {
    let mut index = pcresample::io::Column::with_capacity("index", pcresample::io::ScalarType::U32, rows.len());
    for i in rows {
        index.data.extend_from_slice(&i.to_le_bytes());
    }
    index
}

/// The plan of `input` in tiles of about `tile_points` points and its split into buckets
/// beside `output` (not in a temporary folder that may live in memory; removed when the
/// returned guard drops, failed run or not), with the seconds both took.
pub(crate) fn plan_and_split(
    (input, output): (&Path, &Path),
    iox: &IoArgs,
    config: &Config,
    tile_points: usize,
    show: bool,
) -> Result<(Plan, Buckets, f64)> {
    plan_and_split_many((&[input.to_path_buf()], output), iox, config, tile_points, show)
}

/// [`plan_and_split`] of several inputs read as one cloud (`lod` of many files).
pub(crate) fn plan_and_split_many(
    (inputs, output): (&[std::path::PathBuf], &Path),
    iox: &IoArgs,
    config: &Config,
    tile_points: usize,
    show: bool,
) -> Result<(Plan, Buckets, f64)> {
    let options = read_options(iox);
    let t = Instant::now();
    let mut plan = watched("planning", &options.progress, show, || {
        Plan::build_many(inputs, &options, config, tile_points)
    })?;
    let input = &plan.input;
    let buckets = Buckets::beside(output, "tiles");
    plan.buckets = Some(buckets.path().to_path_buf());
    watched("splitting", &options.progress, show, || {
        tiles::split(&plan, buckets.path(), &options.progress)
    })?;
    log::info!(
        "{}: {} points in {} tiles of at most {tile_points}",
        input.display(),
        plan.points,
        plan.tiles.len()
    );
    Ok((plan, buckets, t.elapsed().as_secs_f64()))
}

/// The output format of `command` in tiles, which writes every point batch by batch: PLY or
/// LAS/LAZ (a usage error for text, which needs the cloud in memory).
pub(crate) fn every_point_format(command: &str, input: &Path, output: &Path, iox: &IoArgs) -> Result<OutputFormat> {
    let empty = pcresample::io::Table {
        xyz: Vec::new(),
        columns: Vec::new(),
        format: Format::of(input)?,
        skipped: 0,
    };
    let format = output_format(output, iox, &empty)?;
    usage_ensure!(
        matches!(format, OutputFormat::Ply | OutputFormat::Las | OutputFormat::Laz),
        "{}: `{command}` in tiles writes PLY or LAS/LAZ (every point, batch by batch); text output needs the cloud in memory",
        output.display()
    );
    Ok(format)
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
        graph_rule: config.graph.kind.to_string(),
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
