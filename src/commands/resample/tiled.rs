//! `resample` in tiles (`--tile-points`, or an input that would not fit `--memory`): the
//! library's tiled run, the same sample as in memory, then the kept rows read in one more
//! streaming pass and written as `resample` writes them. `pcresample tiles finish` writes
//! its output here too.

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

/// Tiles that fit the memory budget (`--memory`, else the machine's available memory) when
/// the in-memory job on `input` would not fit it, else `None`.
pub(crate) fn by_memory(input: &Path, tiling: &TileArgs, cost: TileCost) -> Option<usize> {
    by_memory_of(&[input.to_path_buf()], tiling, cost)
}

/// What a tiled job holds, for sizing its tiles from the memory budget: half the budget
/// left beside what the job holds for the whole cloud while its tiles run goes to one
/// tile pass.
#[derive(Debug, Clone, Copy)]
pub(crate) struct TileCost {
    /// How many times `resample`'s memory the job takes in memory (whether it fits).
    pub(crate) times: u64,
    /// Bytes a tile pass holds a point of its tile, halo included, with room to spare.
    pub(crate) tile: u64,
    /// Bytes a point of the whole cloud held beside the tile passes.
    pub(crate) beside: u64,
    /// Bytes a point of the whole cloud the job holds at its peak whatever the tiles (the
    /// merge, the draw, the moved points): a budget below that is warned of.
    pub(crate) whole: u64,
}

/// `resample` and `score`: a scores pass measured about 42 bytes a point read (10^8 points
/// in tiles of 8.8M, 9.7M read with the halo; BENCHMARKS.md), counted twice over, beside
/// the merge's 8 bytes a point. Larger tiles read fewer halo points: at 10^8 points under
/// 2 GiB, tiles of 8.8M took 94 s where tiles of 2.2M took 104 s, at the same peak (the
/// sampler's: 14 bytes a point at 10^8).
pub(crate) const SCORES: TileCost = TileCost {
    times: 1,
    tile: 90,
    beside: 8,
    whole: 14,
};
/// `denoise`: a denoising pass measured about 38 bytes a point read, beside 15 bytes a
/// point of the whole cloud (the moved coordinates, a flag each and what the first passes
/// left; 10^8 points in tiles of 8.8M, BENCHMARKS.md).
pub(crate) const MOVES: TileCost = TileCost {
    times: 1,
    tile: 90,
    beside: 15,
    whole: 15,
};
/// `lod`: its in-memory build takes about twice resample's memory (167 bytes a point at
/// 1M); its tiles keep the first sizing (150 bytes a point on a quarter of the room beside
/// the merge), not measured at scale.
pub(crate) const LOD: TileCost = TileCost {
    times: 2,
    tile: 300,
    beside: 8,
    whole: 8,
};

/// [`by_memory`] for a job on `inputs` (read as one cloud).
pub(crate) fn by_memory_of(inputs: &[std::path::PathBuf], tiling: &TileArgs, cost: TileCost) -> Option<usize> {
    let budget = tiling.memory.or_else(available_memory)?;
    let mut need = 0u64;
    for input in inputs {
        let format = Format::of(input).ok()?;
        let bytes = std::fs::metadata(input).map(|m| m.len()).unwrap_or(0);
        need = need.saturating_add(bytes.saturating_mul(memory_per_file_byte(format)));
    }
    let input = inputs.first()?;
    let need = need.saturating_mul(cost.times);
    if need <= budget {
        return None;
    }
    // About 70 bytes a point in memory: the points of the whole input.
    let records = need / cost.times / 70;
    let room = budget.saturating_sub(records.saturating_mul(cost.beside)) / 2;
    let points = usize::try_from(room / cost.tile).unwrap_or(usize::MAX).max(100_000);
    log::warn!(
        "{}: about {} MiB in memory, over the budget of {} MiB: running in tiles of {points} points (--tile-points sets the size)",
        input.display(),
        need >> 20,
        budget >> 20
    );
    if let Some(floor) = short_of(budget, records, points as u64, cost) {
        log::warn!(
            "{}: even in tiles the job holds at least {} MiB for the whole cloud (its scores, sample or moved points, beside one tile), over the budget of {} MiB: it will use more than --memory",
            input.display(),
            floor >> 20,
            budget >> 20
        );
    }
    Some(points)
}

/// The least a tiled job of `cost` on about `records` points in tiles of `points` holds
/// (its peak for the whole cloud, or its part beside one tile pass), when over `budget`.
fn short_of(budget: u64, records: u64, points: u64, cost: TileCost) -> Option<u64> {
    let whole = records.saturating_mul(cost.whole);
    let beside = records
        .saturating_mul(cost.beside)
        .saturating_add(points.saturating_mul(cost.tile) / 2);
    let floor = whole.max(beside);
    (floor > budget).then_some(floor)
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

#[cfg(test)]
mod tests {
    use super::*;

    /// The budget sizes the tiles: none when the job fits, else half the room beside what
    /// the job holds for the whole cloud goes to one tile pass at its bytes a point; `lod`
    /// as before.
    #[test]
    fn the_memory_budget_sizes_the_tiles_by_the_jobs_cost() {
        let dir = std::env::temp_dir().join(format!("pcresample-tile-cost-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("temp dir");
        let input = dir.join("cloud.ply");
        // A sparse file the size of 10^8 PLY points (12 bytes each): 6,866 MiB in memory.
        let file = std::fs::File::create(&input).expect("file");
        file.set_len(1_200_000_000).expect("size");
        let tiling = |memory: u64| TileArgs {
            tile_points: None,
            memory: Some(memory),
        };
        let gib = 1u64 << 30;
        assert_eq!(by_memory(&input, &tiling(8 * gib), SCORES), None, "fits 8 GiB");
        // 2 GiB: the merge holds 8 bytes of each of about 10^8 points.
        let room = (2 * gib - 1_200_000_000 * 6 / 70 * 8) / 2;
        let scores = by_memory(&input, &tiling(2 * gib), SCORES).expect("tiles");
        assert_eq!(scores as u64, room / 90);
        assert!((7_000_000..8_000_000).contains(&scores), "{scores}");
        // denoise holds 15 bytes a point beside its tiles.
        let moves = by_memory(&input, &tiling(2 * gib), MOVES).expect("tiles");
        assert_eq!(moves as u64, (2 * gib - 1_200_000_000 * 6 / 70 * 15) / 2 / 90);
        assert!((3_000_000..4_000_000).contains(&moves), "{moves}");
        // lod's build takes twice the memory: 8 GiB no longer fits; its tiles as first sized.
        let lod = by_memory_of(std::slice::from_ref(&input), &tiling(8 * gib), LOD).expect("tiles");
        assert_eq!(lod as u64, (8 * gib - 1_200_000_000 * 6 / 70 * 8) / 4 / 150);
        // Never tiles below 100,000 points, however small the budget.
        assert_eq!(by_memory(&input, &tiling(1 << 20), SCORES), Some(100_000));
        // Under 2 GiB no warning; a budget below what the whole cloud's part holds is one.
        let records = 1_200_000_000 * 6 / 70;
        assert_eq!(short_of(2 * gib, records, scores as u64, SCORES), None);
        assert_eq!(short_of(gib, records, scores as u64, SCORES), Some(records * 14));
        // The merge beside a tile of the least size (100,000 points) over a tiny budget.
        assert_eq!(short_of(1 << 20, 10_000, 100_000, SCORES), Some(80_000 + 4_500_000));
        assert_eq!(short_of(2 * gib, records, moves as u64, MOVES), None);
        std::fs::remove_dir_all(&dir).ok();
    }
}
