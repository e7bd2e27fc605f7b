//! `pcresample tiles`: a tiled `resample` as independent jobs that any engine can run
//! (Dask, GNU parallel, a SLURM array): `plan` once, then `sigma` for every tile, `run`
//! for every tile, and `finish` once. Each job reads the plan and the input and writes one
//! small result file beside the plan (`PLAN.tiles/`), so a job can be retried or run on
//! another machine that sees the same files; `finish` writes exactly what `resample` writes.

use super::resample::{tiled, Job};
use crate::args::{parse_count, parse_floor, parse_ratio, FilterArgs, GraphArgs, IoArgs, OutputFormat, TileArgs};
use crate::files::{check_output, read_options, watched};
use anyhow::{Context, Result};
use pcresample::io::Progress;
use pcresample::sample::SamplerKind;
use pcresample::tiles::{self, files, Plan};
use std::path::{Path, PathBuf};
use std::time::Instant;

pub(crate) const TILES_EXAMPLES: &str = "Examples:
  pcresample tiles plan city.ply -o plan.json --tile-points 4000000 --ratio 0.01
  pcresample tiles sigma plan.json --tile 0          each tile, on any worker, in any order
  pcresample tiles run plan.json --tile 0            each tile, once every sigma pass is done
  pcresample tiles finish plan.json -o kept.ply      the same points as `resample city.ply -o kept.ply --ratio 0.01`

  With GNU parallel on one big machine (`tiles list` prints the tiles, one a line):
  pcresample tiles list plan.json | parallel pcresample -q tiles sigma plan.json --tile {}
  pcresample tiles list plan.json | parallel pcresample -q tiles run plan.json --tile {}
  On Dask distributed (a local cluster, or SLURM/Kubernetes through dask-jobqueue/dask-kubernetes):
  python3 scripts/dask_tiles.py city.ply -o kept.ply --tile-points 4000000 -- --ratio 0.01";

/// The `tiles` subcommands.
#[derive(clap::Subcommand)]
pub(crate) enum TilesCommand {
    /// Plan a tiled resample of INPUT: two streaming passes (count and bounds, then a
    /// histogram of the grid's cells), then the tiles written to the plan (JSON).
    Plan(Box<PlanArgs>),
    /// Print the plan's tiles, one number a line (for `parallel` or a job array).
    List {
        /// The plan.
        plan: PathBuf,
    },
    /// Tile I's first pass: its points' neighbourhoods (the halo widened where needed) and
    /// its share of sigma, to PLAN.tiles/tile-I.sigma.
    Sigma {
        /// The plan.
        plan: PathBuf,
        /// The tile (0 to the plan's count - 1).
        #[arg(long)]
        tile: usize,
    },
    /// Tile I's scores, to PLAN.tiles/tile-I.scores (needs every tile's sigma pass).
    Run {
        /// The plan.
        plan: PathBuf,
        /// The tile.
        #[arg(long)]
        tile: usize,
    },
    /// Merge every tile's scores into the global sample and write it as `resample` does.
    Finish {
        /// The plan.
        plan: PathBuf,
        /// Output (.ply, .las/.laz for a LAS/LAZ input, .xyz, .csv).
        #[arg(short, long)]
        output: PathBuf,
        /// Output format (default: by the extension).
        #[arg(long, value_enum)]
        format: Option<OutputFormat>,
        /// Print one JSON object on stdout instead of text.
        #[arg(long)]
        json: bool,
    },
}

/// `tiles plan`'s options: `resample`'s, and the tile size.
#[derive(clap::Args)]
pub(crate) struct PlanArgs {
    /// Input (.las, .laz, .ply, .pcd, .xyz, .csv, .txt, .f32).
    input: PathBuf,
    /// The plan (JSON); the tiles' results go to a folder beside it (PLAN.tiles/).
    #[arg(short, long)]
    output: PathBuf,
    /// Points per tile, about.
    #[arg(long, default_value_t = 4_000_000, value_parser = parse_count)]
    tile_points: usize,
    /// Do not sort the points into the tiles' buckets (PLAN.tiles/tile-I.points, 16 bytes
    /// a point and its halo): each tile job then reads the whole input.
    #[arg(long)]
    no_split: bool,
    #[command(flatten)]
    filter: FilterArgs,
    /// Share of the points to keep, in (0, 1] (default 0.05).
    #[arg(long, conflicts_with = "count", value_parser = parse_ratio, allow_negative_numbers = true)]
    ratio: Option<f64>,
    /// Number of points (draws for iid and systematic) to keep.
    #[arg(long, value_parser = parse_count, allow_negative_numbers = true)]
    count: Option<usize>,
    /// blue-noise (default), stratified, distinct, iid, systematic, top or uniform.
    #[arg(long)]
    sampler: Option<SamplerKind>,
    /// Mix this share of the uniform distribution into pi (default: the sampler's).
    #[arg(long, value_parser = parse_floor, allow_negative_numbers = true)]
    uniform_floor: Option<f32>,
    /// Seed of the sampler.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    #[command(flatten)]
    args: GraphArgs,
    #[command(flatten)]
    io: IoArgs,
}

/// Runs one `tiles` subcommand.
pub(crate) fn tiles(command: TilesCommand, quiet: bool) -> Result<()> {
    match command {
        TilesCommand::Plan(a) => {
            let PlanArgs {
                input,
                output,
                tile_points,
                no_split,
                filter,
                ratio,
                count,
                sampler,
                uniform_floor,
                seed,
                args,
                io,
            } = *a;
            crate::files::check_read_args(&input, &io)?;
            check_output(&input, &output)?;
            // Absolute paths in the plan: a worker may start in another folder.
            let absolute =
                |p: &Path| std::path::absolute(p).with_context(|| format!("{}: no absolute path", p.display()));
            let (input, output) = (absolute(&input)?, absolute(&output)?);
            let job = Job {
                ratio,
                count,
                sampler,
                uniform_floor,
                seed,
                attributes: filter.attributes.clone(),
                c: filter.c,
                ..Job::score(input, output.clone(), filter, TileArgs::default())
            };
            job.check(&args, false)?;
            crate::usage::usage_ensure!(
                args.device != pcresample::DeviceChoice::Gpu,
                "tile jobs run on the CPU path: drop --device gpu"
            );
            let config = tiled::config_for(&job, &args)?;
            tiled::check(&job, &config)?;
            let options = read_options(&io);
            let show = crate::progress::enabled(quiet);
            let mut plan = watched("planning", &options.progress, show, || {
                Plan::build(&job.input, &options, &config, tile_points)
            })?;
            if !no_split {
                let dir = files::folder(&output);
                plan.buckets = Some(dir.clone());
                watched("splitting", &options.progress, show, || {
                    tiles::split(&plan, &dir, &options.progress)
                })?;
            }
            let json = plan.to_json();
            pcresample::io::atomic_write(&output, |w| {
                w.write_all(json.as_bytes()).map_err(|e| pcresample::Error::File {
                    path: output.clone(),
                    what: e.to_string(),
                })
            })?;
            if !quiet {
                println!(
                    "{} points in {} tiles (0 to {}), {} to keep -> {} (results in {})",
                    plan.points,
                    plan.tiles.len(),
                    plan.tiles.len() - 1,
                    plan.count,
                    output.display(),
                    files::folder(&output).display()
                );
            }
            Ok(())
        }
        TilesCommand::List { plan: path } => {
            let plan = read_plan(&path)?;
            let lines: String = (0..plan.tiles.len()).map(|t| format!("{t}\n")).collect();
            print!("{lines}");
            Ok(())
        }
        TilesCommand::Sigma { plan: path, tile } => {
            let plan = read_plan(&path)?;
            let t = Instant::now();
            let part = tiles::sigma_part(&plan, tile, &Progress::default())?;
            let file = files::sigma_file(&path, tile);
            files::write_sigma(&file, &plan, &part)?;
            if !quiet {
                println!(
                    "tile {tile}: halo {}, {:.2} s -> {}",
                    part.halo,
                    t.elapsed().as_secs_f64(),
                    file.display()
                );
            }
            Ok(())
        }
        TilesCommand::Run { plan: path, tile } => {
            let plan = read_plan(&path)?;
            let t = Instant::now();
            let own = files::read_sigma(&files::sigma_file(&path, tile), &plan, tile)?;
            let sigma = plan_sigma(&path, &plan)?;
            let scores = tiles::scores(&plan, tile, sigma, &own, &Progress::default())?;
            let file = files::scores_file(&path, tile);
            files::write_scores(&file, &plan, &scores)?;
            if !quiet {
                println!(
                    "tile {tile}: {} points scored (sigma {sigma}), {:.2} s -> {}",
                    scores.indices.len(),
                    t.elapsed().as_secs_f64(),
                    file.display()
                );
            }
            Ok(())
        }
        TilesCommand::Finish {
            plan: path,
            output,
            format,
            json,
        } => {
            let plan = read_plan(&path)?;
            check_output(&plan.input, &output)?;
            let io = IoArgs {
                strict: plan.read.strict,
                columns: plan.read.columns.clone(),
                format,
                bounds: plan.read.bounds,
                max_depth: plan.read.max_depth,
            };
            crate::files::check_output_format(&plan.input, &output, &io)?;
            let t = Instant::now();
            let sigma = plan_sigma(&path, &plan)?;
            let mut merger = tiles::Merger::new(&plan);
            for i in 0..plan.tiles.len() {
                merger.add(&files::read_scores(&files::scores_file(&path, i), &plan, i)?)?;
            }
            let merged = merger.finish(sigma)?;
            tiled::write_tiled(&plan, &merged, &output, &io, json, quiet, t.elapsed().as_secs_f64())
        }
    }
}

fn read_plan(path: &Path) -> Result<Plan> {
    let text = std::fs::read_to_string(path).with_context(|| format!("{}: cannot read the plan", path.display()))?;
    Ok(Plan::from_json(path, &text)?)
}

/// The whole cloud's sigma from every tile's first pass (the plan's own when fixed).
fn plan_sigma(path: &Path, plan: &Plan) -> Result<f32> {
    if !plan.needs_sigma() {
        return Ok(tiles::sigma(plan, &[])?);
    }
    let parts = (0..plan.tiles.len())
        .map(|i| files::read_sigma(&files::sigma_file(path, i), plan, i))
        .collect::<pcresample::Result<Vec<_>>>()?;
    Ok(tiles::sigma(plan, &parts)?)
}
