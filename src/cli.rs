//! Argument parsing (clap) and the subcommands. Thin: every computation is a library call.

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use pcresample::generate::{generate, Scene};
use pcresample::gpu::build_graph_gpu;
use pcresample::{cpu, DeviceChoice, Engine, GraphConfig, GraphKind, PointCloud, Sigma};
use serde_json::json;
use std::path::PathBuf;
use std::time::Instant;

const EXAMPLES: &str = "Examples:
  pcresample demo                              graph of the built-in city scene
  pcresample demo --device cpu --json          the same on the CPU, as JSON
  pcresample bench --stage graph               GPU vs CPU graph timings, 1M and 4M points
  pcresample bench ../shared/data/zurich.laz   the same on a real scan
  pcresample generate city --points 1000000 -o city.f32

Exit codes: 0 success, 1 failure (bad input, no device, ...), 2 usage error.";

#[derive(Parser)]
#[command(name = "pcresample", version, about = "GPU resampling of large 3D point clouds through graph signal processing", after_help = EXAMPLES)]
struct Cli {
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
struct GraphArgs {
    /// Neighbour graph: knn:K (default knn:10) or radius:T[,MAX].
    #[arg(long, default_value = "knn:10")]
    graph: GraphKind,
    /// Sigma of the weights: auto (mean edge length) or a number.
    #[arg(long, default_value = "auto")]
    sigma: Sigma,
    /// Where to run: auto (a hardware GPU when one opens, else the CPU), gpu (any adapter,
    /// lavapipe included) or cpu.
    #[arg(long, default_value = "auto")]
    device: DeviceChoice,
    /// Print one JSON object on stdout instead of text.
    #[arg(long)]
    json: bool,
}

#[derive(Subcommand)]
enum Command {
    /// The built-in default: the neighbour graph of a generated city block.
    Demo {
        /// Points of the generated scene.
        #[arg(long, default_value_t = 300_000)]
        points: usize,
        /// Seed of the scene.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        #[command(flatten)]
        args: GraphArgs,
    },
    /// Time pipeline stages, GPU and CPU paths side by side.
    Bench {
        /// A point file (.las, .laz, .ply, .f32); default: generated scenes.
        input: Option<PathBuf>,
        /// Stage to time: graph, sample or all.
        #[arg(long, default_value = "graph")]
        stage: String,
        /// Sizes of the generated scene, comma separated.
        #[arg(long, value_delimiter = ',', default_value = "1000000,4000000")]
        points: Vec<usize>,
        /// Generated scene.
        #[arg(long, default_value = "city")]
        scene: String,
        /// Repetitions (the best is reported).
        #[arg(long, default_value_t = 3)]
        repeat: usize,
        /// Paths to time: both, gpu or cpu.
        #[arg(long, default_value = "both")]
        paths: String,
        /// Also write each generated cloud as raw f32 (for the peers script): a folder.
        #[arg(long)]
        write_points: Option<PathBuf>,
        #[command(flatten)]
        args: GraphArgs,
    },
    /// Write a deterministic test scene as raw little-endian f32 xyz triples.
    Generate {
        /// Scene: uniform-cube, cube, sphere, plane, line, city or hinge.
        scene: String,
        /// Number of points.
        #[arg(long, default_value_t = 100_000)]
        points: usize,
        /// Seed.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Output file (.f32).
        #[arg(short, long)]
        output: PathBuf,
    },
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
    let level = match (cli.quiet, cli.verbose) {
        (true, _) => log::LevelFilter::Error,
        (false, 0) => log::LevelFilter::Warn,
        (false, 1) => log::LevelFilter::Info,
        _ => log::LevelFilter::Debug,
    };
    env_logger::Builder::new()
        .filter_level(log::LevelFilter::Error)
        .filter_module("pcresample", level)
        .filter_module("pcresample_core", level)
        .format_timestamp(None)
        .init();
    match cli.command {
        Command::Demo { points, seed, args } => demo(points, seed, &args, cli.quiet),
        Command::Bench {
            input,
            stage,
            points,
            scene,
            repeat,
            paths,
            write_points,
            args,
        } => bench(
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
        Command::Generate {
            scene,
            points,
            seed,
            output,
        } => {
            let s = Scene::by_name(&scene).with_context(|| format!("unknown scene `{scene}`"))?;
            let cloud = PointCloud::from_f64(&generate(s, points, seed))?;
            pcresample::io::write_f32(&output, cloud.positions())?;
            if !cli.quiet {
                eprintln!("wrote {points} points of `{scene}` to {}", output.display());
            }
            Ok(())
        }
    }
}

fn config(args: &GraphArgs) -> GraphConfig {
    GraphConfig {
        kind: args.graph,
        sigma: args.sigma,
    }
}

fn open_engine(choice: DeviceChoice, quiet: bool) -> Result<Engine> {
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

fn demo(points: usize, seed: u64, args: &GraphArgs, quiet: bool) -> Result<()> {
    let engine = open_engine(args.device, quiet)?;
    let t0 = Instant::now();
    let cloud = PointCloud::from_f64(&generate(Scene::City, points, seed))?;
    let t_gen = t0.elapsed().as_secs_f64();
    let config = config(args);
    let t1 = Instant::now();
    let graph = pcresample::build_graph(&engine, &cloud, &config)?;
    let t_graph = t1.elapsed().as_secs_f64();
    let degrees = &graph.degrees;
    let mean_degree = degrees.iter().map(|&d| f64::from(d)).sum::<f64>() / degrees.len().max(1) as f64;
    let summary = json!({
        "command": "demo",
        "scene": "city",
        "points": cloud.len(),
        "seed": seed,
        "graph": config.kind.to_string(),
        "sigma_rule": config.sigma.to_string(),
        "sigma": graph.sigma,
        "edges": graph.edge_count(),
        "mean_weighted_degree": mean_degree,
        "device": engine.describe(),
        "seconds": { "generate": t_gen, "graph": t_graph },
    });
    if args.json {
        println!("{summary}");
    } else {
        println!(
            "demo: city scene, {} points (seed {seed}) -> {} graph: {} edges, sigma {:.4} (auto = mean edge length), \
             mean weighted degree {:.3}; device {}; generate {:.2} s, graph {:.2} s",
            cloud.len(),
            config.kind,
            graph.edge_count(),
            graph.sigma,
            mean_degree,
            engine.describe(),
            t_gen,
            t_graph
        );
        println!("(filters, sampling and PLY output of the resampled scene arrive with the next pipeline stages)");
    }
    Ok(())
}

#[allow(clippy::too_many_arguments, reason = "mirrors the subcommand's flags")]
fn bench(
    input: Option<PathBuf>,
    stage: &str,
    sizes: &[usize],
    scene: &str,
    repeat: usize,
    paths: &str,
    write_points: Option<PathBuf>,
    args: &GraphArgs,
    quiet: bool,
) -> Result<()> {
    anyhow::ensure!(
        matches!(stage, "graph" | "sample" | "all"),
        "unknown stage `{stage}` (graph, sample or all)"
    );
    if stage == "sample" || stage == "all" {
        bench_sample(repeat, args.json, quiet)?;
        if stage == "sample" {
            return Ok(());
        }
    }
    let config = config(args);
    let (run_gpu, run_cpu) = match paths {
        "both" => (true, true),
        "gpu" => (true, false),
        "cpu" => (false, true),
        _ => anyhow::bail!("--paths must be both, gpu or cpu"),
    };
    let gpu = if run_gpu {
        Some(pcresample::GpuContext::new_headless()?)
    } else {
        None
    };
    let mut clouds = Vec::new();
    if let Some(path) = &input {
        let pts = pcresample::io::read_points(path)?;
        clouds.push((
            path.display().to_string(),
            PointCloud::from_f64(&pts).with_context(|| path.display().to_string())?,
        ));
    } else {
        let s = Scene::by_name(scene).with_context(|| format!("unknown scene `{scene}`"))?;
        for &n in sizes {
            clouds.push((format!("{scene} {n}"), PointCloud::from_f64(&generate(s, n, 1))?));
        }
    }
    let mut rows = Vec::new();
    for (name, cloud) in &clouds {
        if let Some(dir) = &write_points {
            std::fs::create_dir_all(dir)?;
            let file = dir.join(format!("{}.f32", name.replace([' ', '/'], "_")));
            pcresample::io::write_f32(&file, cloud.positions())?;
        }
        let n = cloud.len();
        let mut row = json!({ "input": name, "points": n, "graph": config.kind.to_string() });
        let best = |f: &mut dyn FnMut() -> Result<()>| -> Result<f64> {
            let mut best = f64::INFINITY;
            for _ in 0..repeat.max(1) {
                let t = Instant::now();
                f()?;
                best = best.min(t.elapsed().as_secs_f64());
            }
            Ok(best)
        };
        if run_cpu {
            let t = best(&mut || cpu::build_graph(cloud, &config).map(|_| ()).map_err(Into::into))?;
            row["cpu_seconds"] = json!(t);
            row["cpu_points_per_s"] = json!(n as f64 / t);
            row["cpu_threads"] = json!(rayon_threads());
        }
        if let Some(ctx) = &gpu {
            let t = best(&mut || {
                let g = build_graph_gpu(ctx, cloud, &config)?;
                ctx.wait()?;
                drop(g);
                Ok(())
            })?;
            row["gpu_seconds"] = json!(t);
            row["gpu_points_per_s"] = json!(n as f64 / t);
            row["gpu_adapter"] = json!(format!(
                "{} ({:?}, {:?})",
                ctx.info.name, ctx.info.backend, ctx.info.device_type
            ));
        }
        if let (Some(c), Some(g)) = (
            row.get("cpu_seconds").and_then(|v| v.as_f64()),
            row.get("gpu_seconds").and_then(|v| v.as_f64()),
        ) {
            row["gpu_over_cpu_time"] = json!(g / c);
        }
        if !quiet && !args.json {
            println!("{row}");
        }
        rows.push(row);
    }
    if args.json {
        println!(
            "{}",
            json!({ "command": "bench", "stage": "graph", "repeat": repeat, "results": rows })
        );
    }
    Ok(())
}

fn rayon_threads() -> usize {
    std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1)
}

/// Scan throughput against a copy kernel (2^20 .. 2^26 elements, as far as one binding
/// holds), and the samplers at M = 5% of 1M and 10M points, GPU and CPU.
fn bench_sample(repeat: usize, json_out: bool, quiet: bool) -> Result<()> {
    use pcresample::sample::{gpu::time_cdf_and_copy, sample_cpu, sample_gpu, SampleRequest, SamplerKind};
    let ctx = pcresample::GpuContext::new_headless()?;
    let adapter = format!("{} ({:?}, {:?})", ctx.info.name, ctx.info.backend, ctx.info.device_type);
    let mut rows = Vec::new();
    for log2 in 20..=26u32 {
        let n = 1usize << log2;
        let row = match time_cdf_and_copy(&ctx, n, repeat) {
            Ok((scan, copy)) => json!({
                "bench": "scan", "elements": n, "scan_seconds": scan, "copy_seconds": copy,
                "scan_over_copy_throughput": copy / scan, "adapter": adapter,
            }),
            Err(e) => json!({ "bench": "scan", "elements": n, "skipped": e.to_string() }),
        };
        if !quiet && !json_out {
            println!("{row}");
        }
        rows.push(row);
    }
    for n in [1_000_000usize, 10_000_000] {
        let mut r = pcresample::generate::SplitMix::new(5);
        #[allow(clippy::cast_possible_truncation, reason = "random weights in f32")]
        let w: Vec<f32> = (0..n).map(|_| r.unit() as f32).collect();
        for kind in [
            SamplerKind::Distinct,
            SamplerKind::Iid,
            SamplerKind::Systematic,
            SamplerKind::Top,
        ] {
            let req = SampleRequest::new(kind, n / 20, 1);
            let best = |f: &mut dyn FnMut() -> Result<()>| -> Result<f64> {
                let mut best = f64::INFINITY;
                for _ in 0..repeat.max(1) {
                    let t = Instant::now();
                    f()?;
                    best = best.min(t.elapsed().as_secs_f64());
                }
                Ok(best)
            };
            let gpu_s = best(&mut || sample_gpu(&ctx, &w, &req).map(|_| ()).map_err(Into::into))?;
            let cpu_s = best(&mut || sample_cpu(&w, &req).map(|_| ()).map_err(Into::into))?;
            let row = json!({
                "bench": "sampler", "points": n, "count": n / 20, "sampler": kind.to_string(),
                "gpu_seconds": gpu_s, "cpu_seconds": cpu_s, "adapter": adapter,
            });
            if !quiet && !json_out {
                println!("{row}");
            }
            rows.push(row);
        }
    }
    if json_out {
        println!(
            "{}",
            json!({ "command": "bench", "stage": "sample", "repeat": repeat, "results": rows })
        );
    }
    Ok(())
}
