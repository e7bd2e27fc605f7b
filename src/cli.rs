//! The command line (clap): its help, the subcommands' options, and the dispatch to one
//! module per subcommand under `commands/`. Thin: every computation is a library call.

use crate::args::{
    parse_count, parse_floor, parse_non_negative, parse_ratio, parse_ratio_arg, scene_parser, FilterArgs, GraphArgs,
    IoArgs, Preset, RatioArg, TileArgs,
};
use crate::commands::denoise::denoise_file;
use crate::commands::info::info_file;
use crate::commands::resample::{resample_file, Job};
use crate::commands::{bench, demo, eval, generate, lod, tiles};
use crate::usage::usage_ensure;
use anyhow::{Context, Result};
use clap::{CommandFactory, Parser, Subcommand};
use pcresample::generate::Scene;
use pcresample::sample::SamplerKind;
use std::path::PathBuf;

const EXAMPLES: &str = "Examples:
  pcresample demo                                                the main job on a built-in city block
  pcresample resample scan.laz -o kept.laz --ratio 0.05          5% by the defaults, LAZ records kept
  pcresample resample scan.ply -o kept.ply --attributes rgb:0.5  colour contrasts count too
  pcresample resample scan.ply -o k.ply --ratios 0.01,0.05,0.2   k-0.01.ply, k-0.05.ply, k-0.2.ply, nested
  pcresample resample scan.ply -o b.ply --count 10000 --filter bank:high-pass=0.7,low-pass=0.3
  pcresample resample big.laz -o kept.laz --tile-points 4000000  larger than memory: in tiles, the same sample
  pcresample tiles plan big.laz -o plan.json                     the same as tile jobs for a cluster (see tiles --help)
  pcresample score scan.pcd -o scored.ply                        every point with its score
  pcresample info scan.csv --columns x,y,z,intensity             count, box, attributes, spacing
  pcresample eval scan.ply --ratio 0.05                          our filters against uniform, voxel, FPS, Poisson
  pcresample bench --stage graph                                 GPU vs CPU graph timings, 1M and 4M points
  pcresample bench --stage read big.ply                          reader throughput
  pcresample lod scan.laz -o scan.copc.laz                       a COPC octree whose coarse levels keep the contours
  pcresample generate city --points 100000000 -o city.ply        streamed, in constant memory
  pcresample completions bash > /etc/bash_completion.d/pcresample
  pcresample man > pcresample.1

Exit codes: 0 success, 1 failure (bad input, no device, ...), 2 usage error, 130 interrupted.";

const LOD_EXAMPLES: &str = "Examples:
  pcresample lod scan.laz -o scan.copc.laz                       coarse levels by the default scores and sampler
  pcresample lod a.laz b.laz c.ply -o all.copc.laz               many files, one octree (shared columns kept)
  pcresample lod scan.laz -o random.copc.laz --sampler uniform   random points per node, for comparison
  pcresample lod city.ply -o city.copc.laz --memory 2G           larger than 2 GiB: out of core, the same nodes";

const DEMO_EXAMPLES: &str = "Examples:
  pcresample demo                                  300,000 points, 2% kept, PLY files in pcresample-demo/
  pcresample demo --points 1000000 --ratio 0.05    a larger block, 5% kept
  pcresample demo --device cpu --json              the CPU path, one JSON object on stdout";

const RESAMPLE_EXAMPLES: &str = "Examples:
  pcresample resample scan.laz -o kept.laz --ratio 0.05            5% by the defaults, LAZ records kept
  pcresample resample scan.ply -o kept.ply --count 10000 --sampler top
  pcresample resample scan.ply -o k.ply --ratios 0.01,0.05,0.2     k-0.01.ply, k-0.05.ply, k-0.2.ply, nested
  pcresample resample scan.pcd -o kept.ply --attributes rgb:0.5    colour contrasts count too
  pcresample resample big.ply -o kept.ply --tile-points 4000000    in tiles (larger than memory), the same sample
  pcresample resample scan.ply -o b.ply --filter bank:high-pass=0.7,low-pass=0.3
  pcresample resample scan.ply -o r.ply --preset reference --graph radius:0.01";

const SCORE_EXAMPLES: &str = "Examples:
  pcresample score scan.pcd -o scored.ply                      every point with its high-pass score
  pcresample score scan.las -o scored.laz --filter low-pass    LAS records kept, score as an extra byte";

const DENOISE_EXAMPLES: &str = "Examples:
  pcresample denoise noisy.ply -o smooth.ply
  pcresample denoise scan.laz -o smooth.laz --graph knn:16     every other LAS field kept";

const INFO_EXAMPLES: &str = "Examples:
  pcresample info scan.laz                          count, box, LAS header, attributes, spacing
  pcresample info scan.csv --columns x,y,z,intensity --json";

const EVAL_EXAMPLES: &str = "Examples:
  pcresample eval scan.ply                              5%, every method, 5 ICP trials, a text table
  pcresample eval scan.ply --methods uniform,fps,high-pass --ratio 0.02 --trials 9 --json
  pcresample eval scan.ply --extra open3d-voxel=voxel.ply@0.31    another tool's sample (and its seconds) as a row";

const BENCH_EXAMPLES: &str = "Examples:
  pcresample bench --stage graph                    GPU vs CPU graph timings, 1M and 4M points
  pcresample bench --stage read big.ply             reader throughput against a plain read
  pcresample bench --stage job scan.laz --json      the whole resample job on a file";

const GENERATE_EXAMPLES: &str = "Examples:
  pcresample generate city --points 100000000 -o city.ply    streamed, in constant memory
  pcresample generate noisy-sphere --noise 0.01 -o s.f32";

const COMPLETIONS_EXAMPLES: &str = "Examples:
  pcresample completions bash > ~/.local/share/bash-completion/completions/pcresample
  pcresample completions zsh > ~/.zfunc/_pcresample
  pcresample completions fish > ~/.config/fish/completions/pcresample.fish";

const MAN_EXAMPLES: &str = "Examples:
  pcresample man > pcresample.1 && man ./pcresample.1
  pcresample man | gzip > /usr/local/share/man/man1/pcresample.1.gz";

#[derive(Parser)]
#[command(name = "pcresample", version, about = "GPU resampling of large 3D point clouds through graph signal processing", after_help = EXAMPLES)]
pub(crate) struct Cli {
    /// Only errors on stderr.
    #[arg(short, long, global = true)]
    quiet: bool,
    /// More detail on stderr (-vv for everything).
    #[arg(short, long, global = true, action = clap::ArgAction::Count)]
    verbose: u8,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// The built-in default: resample a generated city block at 2% uniformly and with the
    /// high-pass graph filter, compare how many chosen points lie on building edges, and
    /// write both samples as PLY.
    #[command(after_help = DEMO_EXAMPLES)]
    Demo {
        /// Points of the generated scene (at least 1).
        #[arg(long, default_value_t = 300_000, value_parser = parse_count, allow_negative_numbers = true)]
        points: usize,
        /// Seed of the scene and of the sampler.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Share of the points to keep, in (0, 1].
        #[arg(long, default_value_t = 0.02, value_parser = parse_ratio, allow_negative_numbers = true)]
        ratio: f64,
        /// Folder for uniform.ply, high-pass.ply and high-pass-top.ply.
        #[arg(long, default_value = "pcresample-demo")]
        out: PathBuf,
        #[command(flatten)]
        args: GraphArgs,
    },
    /// Resample a point file: graph, filter scores, the paper's distribution, M points,
    /// written with every input attribute plus score, design weight, multiplicity and index.
    #[command(after_help = RESAMPLE_EXAMPLES)]
    Resample {
        /// Input (.las, .laz, .ply, .pcd, .xyz, .csv, .txt, .f32).
        input: PathBuf,
        /// Output (.ply, .las/.laz for a LAS/LAZ input, .xyz, .csv); written to a temporary
        /// file, then renamed.
        #[arg(short, long)]
        output: PathBuf,
        #[command(flatten)]
        filter: FilterArgs,
        /// Share of the points to keep, in (0, 1] (default 0.05 unless --count or --ratios).
        #[arg(long, conflicts_with_all = ["count", "ratios"], value_parser = parse_ratio, allow_negative_numbers = true)]
        ratio: Option<f64>,
        /// Several distinct shares in one pass, e.g. 0.01,0.05,0.2: OUT-0.01.ply,
        /// OUT-0.05.ply, ... (each named by the ratio as given), each a prefix of one
        /// progressive sample.
        #[arg(long, value_delimiter = ',', conflicts_with = "count", value_parser = parse_ratio_arg, allow_negative_numbers = true)]
        ratios: Option<Vec<RatioArg>>,
        /// Number of points (draws for iid and systematic) to keep, at least 1.
        #[arg(long, value_parser = parse_count, allow_negative_numbers = true)]
        count: Option<usize>,
        /// blue-noise (default; distinct with --ratios), stratified, distinct, iid,
        /// systematic, top or uniform.
        #[arg(long)]
        sampler: Option<SamplerKind>,
        /// Mix this share of the uniform distribution into pi (0 to 1; default 0.5 for
        /// blue-noise, 0.6 for stratified, 0 for the others).
        #[arg(long, value_parser = parse_floor, allow_negative_numbers = true)]
        uniform_floor: Option<f32>,
        /// Seed of the sampler.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// `reference`: the authors' published code (Laplacian, radius graph capped at 100,
        /// 20% uniform floor, distinct); needs --graph radius:T, takes --sigma, and refuses
        /// --filter, --sampler and --uniform-floor (the preset fixes them).
        #[arg(long, value_enum, conflicts_with_all = ["filter", "sampler", "uniform_floor"])]
        preset: Option<Preset>,
        #[command(flatten)]
        tiling: TileArgs,
        #[command(flatten)]
        args: GraphArgs,
        #[command(flatten)]
        io: IoArgs,
    },
    /// Score every point of a file (every point with its attributes, score and index).
    #[command(after_help = SCORE_EXAMPLES)]
    Score {
        /// Input (.las, .laz, .ply, .pcd, .xyz, .csv, .txt, .f32).
        input: PathBuf,
        /// Output (.ply, .las/.laz, .xyz, .csv).
        #[arg(short, long)]
        output: PathBuf,
        #[command(flatten)]
        filter: FilterArgs,
        #[command(flatten)]
        tiling: TileArgs,
        #[command(flatten)]
        args: GraphArgs,
        #[command(flatten)]
        io: IoArgs,
    },
    /// The low-pass filtered cloud ((I + D^-1 W) X / 2, which keeps constants), attributes kept.
    #[command(after_help = DENOISE_EXAMPLES)]
    Denoise {
        /// Input (.las, .laz, .ply, .pcd, .xyz, .csv, .txt, .f32).
        input: PathBuf,
        /// Output (.ply, .las/.laz for a LAS/LAZ input, .xyz, .csv).
        #[arg(short, long)]
        output: PathBuf,
        #[command(flatten)]
        tiling: TileArgs,
        #[command(flatten)]
        args: GraphArgs,
        #[command(flatten)]
        io: IoArgs,
    },
    /// Count, bounding box, attributes and spacing of a point file.
    #[command(after_help = INFO_EXAMPLES)]
    Info {
        /// Input (.las, .laz, .ply, .pcd, .xyz, .csv, .txt, .f32).
        input: PathBuf,
        /// Print one JSON object.
        #[arg(long)]
        json: bool,
        #[command(flatten)]
        io: IoArgs,
    },
    /// Measure samples against the whole cloud, on the CPU: each method keeps the same
    /// share, then Chamfer and Hausdorff-95 distances (in units of the median spacing h),
    /// the share of kept points among the top 10% by surface variation, normal deviation,
    /// ICP registration errors, and seconds.
    #[command(after_help = EVAL_EXAMPLES)]
    Eval(eval::EvalArgs),
    /// Time pipeline stages, GPU and CPU paths side by side (chosen with --paths for the
    /// graph stage; filter and sample time both and need a GPU adapter; --device is refused).
    #[command(after_help = BENCH_EXAMPLES)]
    Bench(bench::BenchArgs),
    /// A tiled resample as independent jobs for a cluster or a big machine: plan, then
    /// sigma and run for every tile, then finish (the same sample as `resample`).
    #[command(after_help = tiles::TILES_EXAMPLES)]
    Tiles {
        #[command(subcommand)]
        command: tiles::TilesCommand,
    },
    /// One or many point files as one COPC file (a level-of-detail octree, every point
    /// once) whose every node holds our sample of its subtree, so coarse levels keep the
    /// contours.
    #[command(after_help = LOD_EXAMPLES)]
    Lod(lod::LodArgs),
    /// Write a deterministic test scene, streamed: binary PLY (float x y z) or raw
    /// little-endian f32 xyz triples, by the output's extension.
    #[command(after_help = GENERATE_EXAMPLES)]
    Generate {
        /// Scene.
        #[arg(value_parser = scene_parser())]
        scene: Scene,
        /// Number of points (streamed: 10^8 take constant memory; at least 1).
        #[arg(long, default_value_t = 100_000, value_parser = parse_count, allow_negative_numbers = true)]
        points: usize,
        /// Gaussian noise added to every coordinate (standard deviation; noisy-sphere: 0.01).
        #[arg(long, default_value_t = 0.0, value_parser = parse_non_negative, allow_negative_numbers = true)]
        noise: f64,
        /// Seed.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Output file: .ply (binary, float x y z) or .f32 (raw little-endian triples).
        #[arg(short, long)]
        output: PathBuf,
        /// Print one JSON object on stdout instead of text.
        #[arg(long)]
        json: bool,
    },
    /// Print a shell completion script on stdout.
    #[command(after_help = COMPLETIONS_EXAMPLES)]
    Completions {
        /// The shell.
        shell: clap_complete::Shell,
    },
    /// Print the manual page (roff) on stdout.
    #[command(after_help = MAN_EXAMPLES)]
    Man,
}

pub(crate) fn try_main() -> Result<()> {
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            let usage = e.use_stderr();
            e.print().ok();
            std::process::exit(if usage { 2 } else { 0 });
        }
    };
    init_logging(cli.quiet, cli.verbose);
    if let Command::Resample { input, io, .. }
    | Command::Score { input, io, .. }
    | Command::Denoise { input, io, .. }
    | Command::Info { input, io, .. } = &cli.command
    {
        crate::files::check_read_args(input, io)?;
    }
    if let Command::Eval(a) = &cli.command {
        crate::files::check_read_args(&a.input, &a.io)?;
    }
    dispatch(cli.command, cli.quiet)
}

/// Runs one subcommand.
fn dispatch(command: Command, quiet: bool) -> Result<()> {
    match command {
        Command::Demo {
            points,
            seed,
            ratio,
            out,
            args,
        } => demo::demo(points, seed, ratio, &out, &args, quiet),
        Command::Bench(a) => bench::bench(&a, quiet),
        Command::Tiles { command } => tiles::tiles(command, quiet),
        Command::Resample {
            input,
            output,
            filter,
            ratio,
            ratios,
            count,
            sampler,
            uniform_floor,
            seed,
            preset,
            tiling,
            args,
            io,
        } => {
            let job = Job {
                input,
                output,
                filter: filter.spec(),
                ratio,
                ratios: ratios.unwrap_or_default(),
                count,
                sampler,
                uniform_floor,
                seed,
                preset,
                attributes: filter.attributes,
                c: filter.c,
                tiling,
            };
            resample_file(&job, &args, &io, quiet, false)
        }
        Command::Score {
            input,
            output,
            filter,
            tiling,
            args,
            io,
        } => resample_file(&Job::score(input, output, filter, tiling), &args, &io, quiet, true),
        Command::Denoise {
            input,
            output,
            tiling,
            args,
            io,
        } => denoise_file(&input, &output, (&args, &tiling), &io, quiet),
        Command::Info { input, json, io } => {
            usage_ensure!(
                io.format.is_none(),
                "info writes no file: --format is for resample, score and denoise"
            );
            info_file(&input, &io, json, quiet)
        }
        Command::Eval(a) => eval::eval(&a, quiet),
        Command::Lod(a) => lod::lod(&a, quiet),
        Command::Generate {
            scene,
            points,
            noise,
            seed,
            output,
            json,
        } => generate::generate_file(scene, points, noise, seed, &output, json, quiet),
        Command::Completions { shell } => {
            clap_complete::generate(shell, &mut Cli::command(), "pcresample", &mut std::io::stdout());
            Ok(())
        }
        Command::Man => man_page(),
    }
}

/// The manual page (roff) on stdout: the main page, then one section per subcommand, as
/// `git help` pages list them.
fn man_page() -> Result<()> {
    let mut out = std::io::stdout().lock();
    clap_mangen::Man::new(Cli::command())
        .render(&mut out)
        .context("writing the manual page")?;
    for sub in Cli::command().get_subcommands() {
        let name = format!("pcresample-{}", sub.get_name());
        let page = sub.clone().name(name);
        clap_mangen::Man::new(page)
            .render(&mut out)
            .context("writing the manual page")?;
    }
    Ok(())
}

/// Messages on stderr as the errors print them: `pcresample: warning: ...`; `-v` adds
/// `pcresample: ...` information lines, `-vv` debug lines with their module.
fn init_logging(quiet: bool, verbose: u8) {
    use std::io::Write as _;
    let level = match (quiet, verbose) {
        (true, _) => log::LevelFilter::Error,
        (false, 0) => log::LevelFilter::Warn,
        (false, 1) => log::LevelFilter::Info,
        _ => log::LevelFilter::Debug,
    };
    env_logger::Builder::new()
        .filter_level(log::LevelFilter::Error)
        .filter_module("pcresample", level)
        .filter_module("pcresample_core", level)
        .format(|f, r| match r.level() {
            log::Level::Error => writeln!(f, "pcresample: error: {}", r.args()),
            log::Level::Warn => writeln!(f, "pcresample: warning: {}", r.args()),
            log::Level::Info => writeln!(f, "pcresample: {}", r.args()),
            _ => writeln!(f, "pcresample: [{}] {}", r.target(), r.args()),
        })
        .init();
}
