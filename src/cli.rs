//! Argument parsing (clap) and the subcommands. Thin: every computation is a library call.

use crate::files::{denoise_file, info_file, IoArgs};
use crate::resample::{resample_file, Job};
use crate::usage::{usage_bail, usage_ensure};
use anyhow::{Context, Result};
use clap::{CommandFactory, Parser, Subcommand, ValueEnum};
use pcresample::filter::Filter;
use pcresample::generate::{generate, Scene};
use pcresample::pipeline::Band;
use pcresample::sample::SamplerKind;
use pcresample::{DeviceChoice, Engine, GraphConfig, GraphKind, PointCloud, Sigma};
use serde_json::json;
use std::path::PathBuf;
use std::str::FromStr;
use std::time::Instant;

const EXAMPLES: &str = "Examples:
  pcresample demo                                                the main job on a built-in city block
  pcresample resample scan.laz -o kept.laz --ratio 0.05          5% by high-pass, LAZ records kept
  pcresample resample scan.ply -o kept.ply --attributes rgb:0.5  colour contrasts count too
  pcresample resample scan.ply -o k.ply --ratios 0.01,0.05,0.2   k-0.01.ply, k-0.05.ply, k-0.2.ply, nested
  pcresample resample scan.ply -o b.ply --count 10000 --filter bank:high-pass=0.7,low-pass=0.3
  pcresample score scan.pcd -o scored.ply                        every point with its score
  pcresample info scan.csv --columns x,y,z,intensity             count, box, attributes, spacing
  pcresample bench --stage graph                                 GPU vs CPU graph timings, 1M and 4M points
  pcresample bench --stage read big.ply                          reader throughput
  pcresample generate city --points 100000000 -o city.ply        streamed, in constant memory
  pcresample completions bash > /etc/bash_completion.d/pcresample
  pcresample man > pcresample.1

Exit codes: 0 success, 1 failure (bad input, no device, ...), 2 usage error, 130 interrupted.";

const DEMO_EXAMPLES: &str = "Examples:
  pcresample demo                                  300,000 points, 2% kept, PLY files in pcresample-demo/
  pcresample demo --points 1000000 --ratio 0.05    a larger block, 5% kept
  pcresample demo --device cpu --json              the CPU path, one JSON object on stdout";

const RESAMPLE_EXAMPLES: &str = "Examples:
  pcresample resample scan.laz -o kept.laz --ratio 0.05            5% by high-pass, LAZ records kept
  pcresample resample scan.ply -o kept.ply --count 10000 --sampler top
  pcresample resample scan.ply -o k.ply --ratios 0.01,0.05,0.2     k-0.01.ply, k-0.05.ply, k-0.2.ply, nested
  pcresample resample scan.pcd -o kept.ply --attributes rgb:0.5    colour contrasts count too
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

#[derive(clap::Args, Clone)]
pub(crate) struct GraphArgs {
    /// Neighbour graph: knn:K or radius:T[,MAX] (default knn:10; demo: knn:48).
    #[arg(long)]
    pub(crate) graph: Option<GraphKind>,
    /// Sigma of the weights: auto (mean edge length) or a positive number.
    #[arg(long, default_value = "auto", allow_negative_numbers = true)]
    pub(crate) sigma: Sigma,
    /// Where to run: auto (a hardware GPU when one opens, else the CPU), gpu (any adapter,
    /// lavapipe included) or cpu.
    #[arg(long, default_value = "auto")]
    pub(crate) device: DeviceChoice,
    /// Print one JSON object on stdout instead of text.
    #[arg(long)]
    pub(crate) json: bool,
}

/// `--filter`: one filter, or a filter bank `bank:FILTER=SHARE,FILTER=SHARE,...` whose
/// shares are each in (0, 1] and sum to 1.
#[derive(Clone, Debug)]
pub(crate) enum FilterSpec {
    /// One filter.
    One(Filter),
    /// A filter bank.
    Bank(Vec<Band>),
}

impl FromStr for FilterSpec {
    type Err = String;

    fn from_str(s: &str) -> std::result::Result<Self, String> {
        match s.strip_prefix("bank:") {
            Some(bank) => parse_bank(bank).map(Self::Bank),
            None => s.parse::<Filter>().map(Self::One).map_err(|e| e.to_string()),
        }
    }
}

/// A filter bank `FILTER=SHARE,FILTER=SHARE,...` (filters may hold commas).
fn parse_bank(spec: &str) -> std::result::Result<Vec<Band>, String> {
    const FORM: &str = "expected bank:FILTER=SHARE,FILTER=SHARE,... (e.g. bank:high-pass=0.7,low-pass=0.3)";
    let mut bands = Vec::new();
    let mut pending = String::new();
    for token in spec.split(',') {
        if !pending.is_empty() {
            pending.push(',');
        }
        pending.push_str(token);
        if let Some((f, share)) = pending.rsplit_once('=') {
            let filter: Filter = f.trim().parse().map_err(|e| format!("bank: {e}"))?;
            let share: f32 = share
                .trim()
                .parse()
                .ok()
                .filter(|v: &f32| *v > 0.0 && *v <= 1.0)
                .ok_or_else(|| format!("bank: the share `{share}` of `{f}` must be a number in (0, 1]"))?;
            bands.push(Band { filter, share });
            pending.clear();
        }
    }
    if !pending.is_empty() || bands.is_empty() {
        return Err(format!("bank: {FORM}"));
    }
    let total: f64 = bands.iter().map(|b| f64::from(b.share)).sum();
    if (total - 1.0).abs() > 1e-6 {
        return Err(format!(
            "bank: the shares sum to {total} (each band's share of M; they must sum to 1)"
        ));
    }
    Ok(bands)
}

/// A number in (0, 1]: `--ratio`.
fn parse_ratio(s: &str) -> std::result::Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(r) if r > 0.0 && r <= 1.0 => Ok(r),
        Ok(_) => Err(format!("`{s}` must be in (0, 1] (a share of the points)")),
        Err(_) => Err(format!("`{s}` is not a number (a share of the points in (0, 1])")),
    }
}

/// One of `--ratios`: its value and the text as given (the output's file name uses the text).
#[derive(Clone, Debug)]
pub(crate) struct RatioArg {
    /// As given, e.g. `0.10`.
    pub(crate) text: String,
    /// Its value.
    pub(crate) value: f64,
}

fn parse_ratio_arg(s: &str) -> std::result::Result<RatioArg, String> {
    Ok(RatioArg {
        text: s.trim().to_owned(),
        value: parse_ratio(s)?,
    })
}

/// A count of points, at least 1: `--count`.
fn parse_count(s: &str) -> std::result::Result<usize, String> {
    match s.trim().parse::<i128>() {
        Ok(m) if m >= 1 => usize::try_from(m).map_err(|_| format!("`{s}` is too large")),
        Ok(_) => Err(format!("`{s}` must be at least 1 (points to keep)")),
        Err(_) => Err(format!("`{s}` is not a whole number")),
    }
}

/// A number in [0, 1]: `--uniform-floor`.
fn parse_floor(s: &str) -> std::result::Result<f32, String> {
    match s.trim().parse::<f32>() {
        Ok(f) if (0.0..=1.0).contains(&f) => Ok(f),
        Ok(_) => Err(format!("`{s}` must be between 0 and 1 (the uniform share of pi)")),
        Err(_) => Err(format!("`{s}` is not a number")),
    }
}

/// A positive finite number: `--c`.
fn parse_positive(s: &str) -> std::result::Result<f32, String> {
    match s.trim().parse::<f32>() {
        Ok(v) if v > 0.0 && v.is_finite() => Ok(v),
        Ok(_) => Err(format!("`{s}` must be a positive number")),
        Err(_) => Err(format!("`{s}` is not a number")),
    }
}

/// A non-negative finite number: `--noise`.
fn parse_non_negative(s: &str) -> std::result::Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(v) if v >= 0.0 && v.is_finite() => Ok(v),
        Ok(_) => Err(format!("`{s}` must be a non-negative number")),
        Err(_) => Err(format!("`{s}` is not a number")),
    }
}

/// `--preset`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub(crate) enum Preset {
    /// The authors' published code: Laplacian, radius graph capped at 100, 20% uniform
    /// floor, distinct.
    Reference,
}

fn scene_names() -> clap::builder::PossibleValuesParser {
    clap::builder::PossibleValuesParser::new(Scene::ALL.iter().map(|(n, _)| *n))
}

/// Filter options shared by `resample` and `score`.
#[derive(clap::Args, Clone)]
struct FilterArgs {
    /// high-pass (default; the squared local variation), high-pass:1 (its norm), low-pass,
    /// all-pass, pairwise, reference, polynomial:h0,h1,..[@W|transition|normalized|laplacian],
    /// polynomial-rv:h0,h1,..[@op][#PROBES], ideal-low-pass:B[,ORDER[,PROBES[,SEED]]], or
    /// (resample) a bank: bank:FILTER=SHARE,FILTER=SHARE,... with shares summing to 1.
    #[arg(long, default_value = "high-pass")]
    filter: FilterSpec,
    /// Attribute signals with weights, e.g. rgb:0.5,intensity:2 (rgb: three channels in
    /// [0, 1]; any other name: that column's values as stored).
    #[arg(long)]
    attributes: Option<String>,
    /// The paper's c: the coordinates' scale against the attributes (default 1; positive).
    #[arg(long, value_parser = parse_positive, allow_negative_numbers = true)]
    c: Option<f32>,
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
        /// distinct (default), iid, systematic, top or uniform.
        #[arg(long)]
        sampler: Option<SamplerKind>,
        /// Mix this share of the uniform distribution into pi (0 to 1).
        #[arg(long, default_value_t = 0.0, value_parser = parse_floor, allow_negative_numbers = true)]
        uniform_floor: f32,
        /// Seed of the sampler.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// `reference`: the authors' published code (Laplacian, radius graph capped at 100,
        /// 20% uniform floor, distinct); needs --graph radius:T, takes --sigma, and refuses
        /// --filter, --sampler and --uniform-floor (the preset fixes them).
        #[arg(long, value_enum, conflicts_with_all = ["filter", "sampler", "uniform_floor"])]
        preset: Option<Preset>,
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
    /// Time pipeline stages, GPU and CPU paths side by side (chosen with --paths for the
    /// graph stage; filter and sample time both and need a GPU adapter; --device is refused).
    #[command(after_help = BENCH_EXAMPLES)]
    Bench {
        /// A point file in any format the readers take (.las, .laz, .ply, .pcd, .xyz, .csv,
        /// .txt, .f32), read with the project's reader: the file for --stage read, and the
        /// cloud of the graph and filter stages instead of the generated scenes (--points and
        /// --scene then unused). --stage sample refuses it (it times generated weights).
        input: Option<PathBuf>,
        /// Stage to time: read (INPUT against a plain copy of its bytes), graph, filter (on
        /// the --graph graph, default knn:10), sample (scans and samplers on generated weights
        /// of 1M and 10M points), job (graph, high-pass scores and 5% by the distinct sampler
        /// in one call, what `resample` runs after reading; the viewer's default recompute)
        /// or all.
        #[arg(long, default_value = "graph", value_parser = ["read", "graph", "filter", "sample", "job", "all"])]
        stage: String,
        /// Sizes of the generated scene, comma separated.
        #[arg(long, value_delimiter = ',', default_value = "1000000,4000000", value_parser = parse_count)]
        points: Vec<usize>,
        /// Generated scene.
        #[arg(long, default_value = "city", value_parser = scene_names())]
        scene: String,
        /// Repetitions (the best is reported; at least 1).
        #[arg(long, default_value_t = 3, value_parser = parse_count)]
        repeat: usize,
        /// Paths to time: both, gpu or cpu.
        #[arg(long, default_value = "both", value_parser = ["both", "gpu", "cpu"])]
        paths: String,
        /// Also write each generated cloud as raw f32 (for the peers script): a folder.
        #[arg(long)]
        write_points: Option<PathBuf>,
        #[command(flatten)]
        args: GraphArgs,
    },
    /// Write a deterministic test scene, streamed: binary PLY (float x y z) or raw
    /// little-endian f32 xyz triples, by the output's extension.
    #[command(after_help = GENERATE_EXAMPLES)]
    Generate {
        /// Scene.
        #[arg(value_parser = scene_names())]
        scene: String,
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
    match cli.command {
        Command::Demo {
            points,
            seed,
            ratio,
            out,
            args,
        } => demo(points, seed, ratio, &out, &args, cli.quiet),
        Command::Bench {
            input,
            stage,
            points,
            scene,
            repeat,
            paths,
            write_points,
            args,
        } => crate::bench::bench(
            input,
            &stage,
            &points,
            &scene,
            repeat,
            &paths,
            write_points,
            &args,
            cli.quiet,
        ),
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
            args,
            io,
        } => {
            let job = Job {
                input,
                output,
                filter: filter.filter,
                ratio,
                ratios: ratios.unwrap_or_default(),
                count,
                sampler,
                uniform_floor,
                seed,
                preset,
                attributes: filter.attributes,
                c: filter.c,
            };
            resample_file(&job, &args, &io, cli.quiet, false)
        }
        Command::Score {
            input,
            output,
            filter,
            args,
            io,
        } => {
            let job = Job {
                input,
                output,
                filter: filter.filter,
                ratio: Some(1.0),
                ratios: Vec::new(),
                count: None,
                sampler: None,
                uniform_floor: 0.0,
                seed: 0,
                preset: None,
                attributes: filter.attributes,
                c: filter.c,
            };
            resample_file(&job, &args, &io, cli.quiet, true)
        }
        Command::Denoise {
            input,
            output,
            args,
            io,
        } => denoise_file(&input, &output, &args, &io, cli.quiet),
        Command::Info { input, json, io } => {
            usage_ensure!(
                io.format.is_none(),
                "info writes no file: --format is for resample, score and denoise"
            );
            info_file(&input, &io, json, cli.quiet)
        }
        Command::Generate {
            scene,
            points,
            noise,
            seed,
            output,
            json,
        } => generate_file(&scene, points, noise, seed, &output, json, cli.quiet),
        Command::Completions { shell } => {
            clap_complete::generate(shell, &mut Cli::command(), "pcresample", &mut std::io::stdout());
            Ok(())
        }
        Command::Man => {
            let mut out = std::io::stdout().lock();
            clap_mangen::Man::new(Cli::command())
                .render(&mut out)
                .context("writing the manual page")?;
            // One section per subcommand after the main page, as `git help` pages list them.
            for sub in Cli::command().get_subcommands() {
                let name = format!("pcresample-{}", sub.get_name());
                let page = sub.clone().name(name);
                clap_mangen::Man::new(page)
                    .render(&mut out)
                    .context("writing the manual page")?;
            }
            Ok(())
        }
    }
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

fn generate_file(
    scene: &str,
    points: usize,
    noise: f64,
    seed: u64,
    output: &std::path::Path,
    json: bool,
    quiet: bool,
) -> Result<()> {
    let Some(s) = Scene::by_name(scene) else {
        usage_bail!("unknown scene `{scene}`");
    };
    crate::files::check_folder(output)?;
    let bar = crate::progress::Stage::start("generate", Some(points as u64), crate::progress::enabled(quiet));
    let t = Instant::now();
    pcresample::io::stream::write_points(
        output,
        points,
        pcresample::generate::stream(s, points, seed, noise),
        &mut |done| bar.set(done as u64),
    )?;
    bar.done();
    if json {
        println!(
            "{}",
            json!({ "command": "generate", "scene": scene, "points": points, "seed": seed, "noise": noise,
                    "output": output.display().to_string(), "seconds": t.elapsed().as_secs_f64() })
        );
    } else if !quiet {
        eprintln!(
            "wrote {points} points of `{scene}` (seed {seed}, noise {noise}) to {} in {:.2} s",
            output.display(),
            t.elapsed().as_secs_f64()
        );
    }
    Ok(())
}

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

fn demo(points: usize, seed: u64, ratio: f64, out: &std::path::Path, args: &GraphArgs, quiet: bool) -> Result<()> {
    use pcresample::pipeline::{resample, ResampleConfig};
    use pcresample::sample::SampleRequest;
    let engine = open_engine(args.device, quiet)?;
    let t0 = Instant::now();
    let world = generate(Scene::City, points, seed);
    let cloud = PointCloud::from_f64(&world)?;
    // Ground truth: points within 0.25 m of a building edge (the scene is ~100 m across).
    let tol = 0.25;
    let on_edge: Vec<bool> = world
        .iter()
        .map(|&p| pcresample::generate::city_edge_distance(p) < tol)
        .collect();
    let edge_share = on_edge.iter().filter(|&&e| e).count() as f64 / points.max(1) as f64;
    let t_gen = t0.elapsed().as_secs_f64();
    #[allow(
        clippy::cast_possible_truncation,
        clippy::cast_sign_loss,
        reason = "a positive count"
    )]
    let m = ((points as f64 * ratio).round() as usize).max(1);
    std::fs::create_dir_all(out).with_context(|| out.display().to_string())?;
    // Randomly placed points jitter the local variation of flat parts; 48 neighbours average
    // that out and let the edges stand out (10 do not), at any density.
    let graph = GraphConfig {
        kind: args.graph.unwrap_or(GraphKind::knn(48)),
        sigma: args.sigma,
    };
    let scene = pcresample::io::Table {
        xyz: world,
        columns: Vec::new(),
        format: pcresample::io::Format::Ply,
        skipped: 0,
    };
    let mut runs = Vec::new();
    for (name, kind, filter) in [
        ("uniform", SamplerKind::Uniform, Filter::AllPass),
        ("high-pass", SamplerKind::Distinct, Filter::HighPass { power: 2 }),
        ("high-pass-top", SamplerKind::Top, Filter::HighPass { power: 2 }),
    ] {
        let config = ResampleConfig {
            graph,
            filter,
            request: SampleRequest::new(kind, m, seed),
        };
        let r = resample(&engine, &cloud, &config)?;
        let hits = r.sample.indices.iter().filter(|&&i| on_edge[i as usize]).count();
        let file = out.join(format!("{name}.ply"));
        let extra = pcresample::io::ply_write::sample_columns(&r.sample, &r.scores);
        pcresample::io::ply_write::write(&file, &scene, &r.sample.indices, &extra)?;
        runs.push(json!({
            "name": name, "sampler": kind.to_string(), "filter": filter.to_string(), "points_out": m,
            "on_edges": hits, "on_edges_share": hits as f64 / m as f64, "sigma": r.sigma,
            "file": file.display().to_string(),
            "seconds": { "graph": r.seconds.graph, "filter": r.seconds.filter, "sample": r.seconds.sample },
        }));
    }
    let summary = json!({
        "command": "demo", "scene": "city", "points_in": cloud.len(), "points_out": m, "ratio": ratio,
        "seed": seed, "graph": graph.kind.to_string(), "sigma_rule": args.sigma.to_string(),
        "edge_tolerance_m": tol, "edge_share_of_scene": edge_share, "device": engine.describe(),
        "seconds_generate": t_gen, "runs": runs,
    });
    if args.json {
        println!("{summary}");
        return Ok(());
    }
    println!(
        "demo: city block, {} points (seed {seed}); {:.1}% of them lie within {tol} m of a building edge",
        cloud.len(),
        100.0 * edge_share
    );
    for r in &runs {
        println!(
            "  {:>9}: {} points kept, {} on edges ({:.1}%), graph {:.2} s, filter {:.2} s, sample {:.2} s -> {}",
            r["name"].as_str().unwrap_or(""),
            m,
            r["on_edges"],
            100.0 * r["on_edges_share"].as_f64().unwrap_or(0.0),
            r["seconds"]["graph"].as_f64().unwrap_or(0.0),
            r["seconds"]["filter"].as_f64().unwrap_or(0.0),
            r["seconds"]["sample"].as_f64().unwrap_or(0.0),
            r["file"].as_str().unwrap_or("")
        );
    }
    println!(
        "summary: {} in, {m} out, graph {}, filters all-pass / high-pass, samplers uniform / distinct / top, seed {seed}, device {}",
        cloud.len(),
        graph.kind,
        engine.describe()
    );
    Ok(())
}
