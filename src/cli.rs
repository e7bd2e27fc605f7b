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
    /// Neighbour graph: knn:K or radius:T[,MAX] (default knn:10; demo: knn:48).
    #[arg(long)]
    graph: Option<GraphKind>,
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
    /// The built-in default: resample a generated city block at 2% uniformly and with the
    /// high-pass graph filter, compare how many chosen points lie on building edges, and
    /// write both samples as PLY.
    Demo {
        /// Points of the generated scene.
        #[arg(long, default_value_t = 300_000)]
        points: usize,
        /// Seed of the scene and of the sampler.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Share of the points to keep.
        #[arg(long, default_value_t = 0.02)]
        ratio: f64,
        /// Folder for uniform.ply and high-pass.ply.
        #[arg(long, default_value = "pcresample-demo")]
        out: PathBuf,
        #[command(flatten)]
        args: GraphArgs,
    },
    /// Resample a point file: graph, filter scores, the paper's distribution, M points,
    /// written as binary PLY (x y z as double, score, weight 1/(M pi), multiplicity, index).
    Resample {
        /// Input (.las, .laz, .ply, .f32).
        input: PathBuf,
        /// Output PLY (written to a temporary file, then renamed).
        #[arg(short, long)]
        output: PathBuf,
        /// high-pass, high-pass:1, low-pass, all-pass, pairwise, reference or
        /// polynomial:h0,h1,..[@W|transition|normalized|laplacian].
        #[arg(long, default_value = "high-pass")]
        filter: String,
        /// Share of the points to keep (default 0.05 unless --count).
        #[arg(long, conflicts_with = "count")]
        ratio: Option<f64>,
        /// Number of points (draws for iid and systematic) to keep.
        #[arg(long)]
        count: Option<usize>,
        /// distinct (default), iid, systematic, top or uniform.
        #[arg(long, default_value = "distinct")]
        sampler: String,
        /// Mix this share of the uniform distribution into pi (0 to 1).
        #[arg(long, default_value_t = 0.0)]
        uniform_floor: f32,
        /// Seed of the sampler.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// `reference`: the authors' published code (Laplacian, radius graph capped at 100,
        /// 20% uniform floor, distinct); needs --graph radius:T.
        #[arg(long)]
        preset: Option<String>,
        #[command(flatten)]
        args: GraphArgs,
    },
    /// Score every point of a file (PLY out: every point with its score and index).
    Score {
        /// Input (.las, .laz, .ply, .f32).
        input: PathBuf,
        /// Output PLY.
        #[arg(short, long)]
        output: PathBuf,
        /// The filter, as for `resample`.
        #[arg(long, default_value = "high-pass")]
        filter: String,
        #[command(flatten)]
        args: GraphArgs,
    },
    /// The low-pass filtered cloud (F X / 2 with F = I + D^-1/2 W D^-1/2), as PLY.
    Denoise {
        /// Input (.las, .laz, .ply, .f32).
        input: PathBuf,
        /// Output PLY.
        #[arg(short, long)]
        output: PathBuf,
        #[command(flatten)]
        args: GraphArgs,
    },
    /// Count, bounding box and spacing of a point file.
    Info {
        /// Input (.las, .laz, .ply, .f32).
        input: PathBuf,
        /// Print one JSON object.
        #[arg(long)]
        json: bool,
    },
    /// Time pipeline stages, GPU and CPU paths side by side.
    Bench {
        /// A point file (.las, .laz, .ply, .f32); default: generated scenes.
        input: Option<PathBuf>,
        /// Stage to time: graph, filter, sample or all.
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
        Command::Resample {
            input,
            output,
            filter,
            ratio,
            count,
            sampler,
            uniform_floor,
            seed,
            preset,
            args,
        } => {
            let job = Job {
                input,
                output,
                filter,
                ratio,
                count,
                sampler,
                uniform_floor,
                seed,
                preset,
            };
            resample_file(&job, &args, cli.quiet, false)
        }
        Command::Score {
            input,
            output,
            filter,
            args,
        } => {
            let job = Job {
                input,
                output,
                filter,
                ratio: Some(1.0),
                count: None,
                sampler: "top".into(),
                uniform_floor: 0.0,
                seed: 0,
                preset: None,
            };
            resample_file(&job, &args, cli.quiet, true)
        }
        Command::Denoise { input, output, args } => denoise_file(&input, &output, &args, cli.quiet),
        Command::Info { input, json } => info_file(&input, json),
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
        kind: args.graph.unwrap_or_default(),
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

fn demo(points: usize, seed: u64, ratio: f64, out: &std::path::Path, args: &GraphArgs, quiet: bool) -> Result<()> {
    use pcresample::filter::Filter;
    use pcresample::pipeline::{resample, ResampleConfig};
    use pcresample::sample::{SampleRequest, SamplerKind};
    anyhow::ensure!(ratio > 0.0 && ratio <= 1.0, "--ratio must be in (0, 1]");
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
        pcresample::io::ply::write_sample(&file, &world, &r.sample, &r.scores)?;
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
        "summary: {} in, {m} out, graph {}, filters all-pass / high-pass:2, samplers uniform / distinct / top, seed {seed}, device {}",
        cloud.len(),
        graph.kind,
        engine.describe()
    );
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
        matches!(stage, "graph" | "filter" | "sample" | "all"),
        "unknown stage `{stage}` (graph, filter, sample or all)"
    );
    if stage == "filter" || stage == "all" {
        bench_filter(sizes, scene, repeat, args.json, quiet)?;
        if stage == "filter" {
            return Ok(());
        }
    }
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
        let best = |f: &mut dyn FnMut() -> Result<()>| best_of(repeat, f);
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
        emit(&mut rows, row, quiet || args.json);
    }
    print_summary("graph", repeat, &rows, args.json);
    Ok(())
}

fn rayon_threads() -> usize {
    std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1)
}

/// Scan throughput against a copy kernel on the same device (2^20 .. 2^26 elements, chunked
/// past one storage binding): the hierarchical CDF and the general f32 scan on its portable
/// and (where the device has subgroups) subgroup paths. Then the samplers at M = 5% of 1M
/// and 10M points: GPU with the top-M radix select, GPU with the former full sort of all
/// keys (distinct, top), and the CPU path.
fn bench_sample(repeat: usize, json_out: bool, quiet: bool) -> Result<()> {
    use pcresample::sample::gpu::time_scans;
    use pcresample::sample::{sample_cpu, sample_gpu, sample_gpu_with, GpuSampleOptions, SampleRequest, SamplerKind};
    let ctx = pcresample::GpuContext::new_headless()?;
    let adapter = format!("{} ({:?}, {:?})", ctx.info.name, ctx.info.backend, ctx.info.device_type);
    let mut rows = Vec::new();
    for log2 in 20..=26u32 {
        let n = 1usize << log2;
        let row = match time_scans(&ctx, n, repeat) {
            Ok(t) => json!({
                "bench": "scan", "elements": n, "copy_seconds": t.copy,
                "cdf_seconds": t.cdf, "cdf_over_copy_throughput": t.copy / t.cdf,
                "scan_portable_seconds": t.scan_portable,
                "scan_portable_over_copy_throughput": t.copy / t.scan_portable,
                "scan_subgroup_seconds": t.scan_subgroup,
                "scan_subgroup_over_copy_throughput": t.scan_subgroup.map(|s| t.copy / s),
                "subgroups": ctx.has_subgroups(), "adapter": adapter,
            }),
            Err(e) => json!({ "bench": "scan", "elements": n, "skipped": e.to_string() }),
        };
        emit(&mut rows, row, quiet || json_out);
    }
    let full_sort = GpuSampleOptions {
        full_sort: true,
        ..Default::default()
    };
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
            let best = |f: &mut dyn FnMut() -> Result<()>| best_of(repeat, f);
            let gpu_s = best(&mut || sample_gpu(&ctx, &w, &req).map(|_| ()).map_err(Into::into))?;
            let sort_s = if matches!(kind, SamplerKind::Distinct | SamplerKind::Top) {
                Some(best(&mut || {
                    sample_gpu_with(&ctx, &w, &req, &full_sort)
                        .map(|_| ())
                        .map_err(Into::into)
                })?)
            } else {
                None
            };
            let cpu_s = best(&mut || sample_cpu(&w, &req).map(|_| ()).map_err(Into::into))?;
            let row = json!({
                "bench": "sampler", "points": n, "count": n / 20, "sampler": kind.to_string(),
                "gpu_seconds": gpu_s, "gpu_full_sort_seconds": sort_s,
                "full_sort_over_select": sort_s.map(|s| s / gpu_s),
                "cpu_seconds": cpu_s, "adapter": adapter,
            });
            emit(&mut rows, row, quiet || json_out);
        }
    }
    print_summary("sample", repeat, &rows, json_out);
    Ok(())
}

/// Best wall time of `repeat` runs of `f` (at least one).
fn best_of(repeat: usize, f: &mut dyn FnMut() -> Result<()>) -> Result<f64> {
    let mut best = f64::INFINITY;
    for _ in 0..repeat.max(1) {
        let t = Instant::now();
        f()?;
        best = best.min(t.elapsed().as_secs_f64());
    }
    Ok(best)
}

/// Filter scores on a graph built once (kNN k = 10): high-pass, low-pass and a polynomial
/// of degree 4, GPU and CPU paths.
fn bench_filter(sizes: &[usize], scene: &str, repeat: usize, json_out: bool, quiet: bool) -> Result<()> {
    use pcresample::filter::{self, Filter, Operator, Polynomial};
    let ctx = pcresample::GpuContext::new_headless()?;
    let adapter = format!("{} ({:?}, {:?})", ctx.info.name, ctx.info.backend, ctx.info.device_type);
    let s = Scene::by_name(scene).with_context(|| format!("unknown scene `{scene}`"))?;
    let mut rows = Vec::new();
    for (at, &n) in sizes.iter().enumerate() {
        let cloud = PointCloud::from_f64(&generate(s, n, 1))?;
        let input = format!("{scene} {n}");
        let config = GraphConfig::default();
        let g = build_graph_gpu(&ctx, &cloud, &config)?;
        let c = cpu::build_graph(&cloud, &config)?;
        let poly = Filter::Polynomial(Polynomial::new(
            &[1.0, -0.5, 0.25, -0.125, 0.0625],
            Operator::Transition,
        )?);
        let mut filters = vec![Filter::HighPass { power: 2 }, Filter::LowPass, poly];
        if at == 0 {
            // The ideal low-pass costs 2 x order mat-vecs per probe: timed once, small.
            filters.push("ideal-low-pass:100,20,4".parse()?);
        }
        for f in filters {
            // One run of the slow ideal low-pass is enough to see its cost.
            let repeat = if matches!(f, Filter::IdealLowPass(_)) {
                1
            } else {
                repeat
            };
            let gpu_s = best_of(repeat, &mut || {
                filter::gpu::scores_on_gpu(&g, f)?;
                ctx.wait()?;
                Ok(())
            })?;
            let cpu_s = best_of(repeat, &mut || {
                filter::cpu::scores(cloud.positions(), &c, f);
                Ok(())
            })?;
            let mut row = json!({
                "bench": "filter", "input": input, "points": n, "graph": "knn:10",
                "filter": f.to_string(), "gpu_seconds": gpu_s, "cpu_seconds": cpu_s, "adapter": adapter,
            });
            if f == (Filter::HighPass { power: 2 }) {
                row["max_rel_error_vs_f64"] = json!(precision_vs_f64(&cloud, &c, &filter::gpu::scores(&g, f)?));
            }
            emit(&mut rows, row, quiet || json_out);
        }
        // The sparse mat-vec: bandwidth against a copy (GPU), and D^-1 W X for the three
        // coordinates on the CPU (compare scripts/peers_matvec.py: scipy on the same cloud).
        let t = filter::timing::time_matvec_and_copy(&g, repeat)?;
        let cpu_s = best_of(repeat, &mut || {
            std::hint::black_box(filter::ops::matvec3_cpu(&c, 1, None, cloud.positions()));
            Ok(())
        })?;
        let row = json!({
            "bench": "matvec", "input": input, "points": n, "graph": "knn:10", "edges": c.edge_count(),
            "gpu_matvec_seconds": t.matvec_s, "gpu_copy_seconds": t.copy_s, "bytes": t.matvec_bytes,
            "gpu_bandwidth_ratio_to_copy": t.ratio(), "cpu_seconds_3_columns": cpu_s, "adapter": adapter,
        });
        emit(&mut rows, row, quiet || json_out);
    }
    print_summary("filter", repeat, &rows, json_out);
    Ok(())
}

/// Largest relative error of f32 high-pass scores against the f64 local variation on the
/// same graph (scores under 1e-3 of the mean ignored: near-zero variation is cancellation).
fn precision_vs_f64(cloud: &PointCloud, graph: &pcresample::Graph, scores: &[f32]) -> f64 {
    let local: Vec<[f64; 3]> = cloud.positions().iter().map(|p| p.map(f64::from)).collect();
    let exact = pcresample::filter::cpu::local_variation_f64(&local, graph);
    let floor = 1e-3 * exact.iter().sum::<f64>() / exact.len().max(1) as f64;
    scores
        .iter()
        .zip(&exact)
        .filter(|(_, &y)| y > floor)
        .map(|(&x, &y)| (f64::from(x) - y).abs() / y)
        .fold(0.0, f64::max)
}

/// What `resample` and `score` were asked to do.
struct Job {
    input: PathBuf,
    output: PathBuf,
    filter: String,
    ratio: Option<f64>,
    count: Option<usize>,
    sampler: String,
    uniform_floor: f32,
    seed: u64,
    preset: Option<String>,
}

fn resample_file(job: &Job, args: &GraphArgs, quiet: bool, score_only: bool) -> Result<()> {
    use pcresample::filter::{reference_preset, Filter};
    use pcresample::pipeline::{resample, ResampleConfig};
    use pcresample::sample::{SampleRequest, SamplerKind};
    check_output(&job.input, &job.output)?;
    let engine = open_engine(args.device, quiet)?;
    let t = Instant::now();
    let pts = pcresample::io::read_points(&job.input)?;
    let cloud = PointCloud::from_f64(&pts).with_context(|| job.input.display().to_string())?;
    anyhow::ensure!(!cloud.is_empty(), "{}: the file holds no point", job.input.display());
    let t_read = t.elapsed().as_secs_f64();
    let n = cloud.len();
    #[allow(
        clippy::cast_possible_truncation,
        clippy::cast_sign_loss,
        reason = "a positive count"
    )]
    let m = match (job.count, job.ratio) {
        (Some(m), _) => m,
        (None, Some(r)) => {
            anyhow::ensure!(r > 0.0 && r <= 1.0, "--ratio must be in (0, 1]");
            ((n as f64 * r).round() as usize).max(1)
        }
        (None, None) => ((n as f64 * 0.05).round() as usize).max(1),
    };
    let config = match job.preset.as_deref() {
        Some("reference") => {
            let Some(GraphKind::Radius { radius, .. }) = args.graph else {
                anyhow::bail!("--preset reference needs --graph radius:T (the radius in the cloud's units)");
            };
            reference_preset(radius, m, job.seed)
        }
        Some(other) => anyhow::bail!("unknown preset `{other}` (only `reference`)"),
        None => ResampleConfig {
            graph: config(args),
            filter: job.filter.parse::<Filter>()?,
            request: SampleRequest {
                uniform_floor: job.uniform_floor,
                ..SampleRequest::new(job.sampler.parse::<SamplerKind>()?, m, job.seed)
            },
        },
    };
    let r = resample(&engine, &cloud, &config)?;
    let t = Instant::now();
    let sample = if score_only {
        // Every point, in input order, with its probability and weight for the whole cloud.
        let pi = pcresample::filter::distribution(&r.scores);
        pcresample::sample::Sample {
            indices: (0..u32::try_from(n)?).collect(),
            multiplicity: vec![1; n],
            #[allow(clippy::cast_possible_truncation, reason = "weights in f32")]
            weight: pi
                .iter()
                .map(|&p| {
                    if p > 0.0 {
                        (1.0 / (n as f64 * f64::from(p))) as f32
                    } else {
                        0.0
                    }
                })
                .collect(),
            probability: pi,
            draws: n,
        }
    } else {
        r.sample.clone()
    };
    pcresample::io::ply::write_sample(&job.output, &pts, &sample, &r.scores)?;
    let t_write = t.elapsed().as_secs_f64();
    let summary = json!({
        "command": if score_only { "score" } else { "resample" },
        "input": job.input.display().to_string(), "output": job.output.display().to_string(),
        "points_in": n, "points_out": sample.indices.len(), "draws": sample.draws,
        "graph": config.graph.kind.to_string(), "sigma_rule": config.graph.sigma.to_string(), "sigma": r.sigma,
        "filter": config.filter.to_string(), "sampler": config.request.kind.to_string(),
        "uniform_floor": config.request.uniform_floor, "seed": config.request.seed, "c": 1.0,
        "device": engine.describe(),
        "seconds": { "read": t_read, "graph": r.seconds.graph, "filter": r.seconds.filter,
                     "sample": r.seconds.sample, "write": t_write },
    });
    if args.json {
        println!("{summary}");
    } else if !quiet {
        println!(
            "{} in, {} out, graph {} (sigma {:.4}), filter {}, sampler {}, seed {}, device {}; read {:.2} s, graph {:.2} s, filter {:.2} s, sample {:.2} s, write {:.2} s -> {}",
            n,
            sample.indices.len(),
            config.graph.kind,
            r.sigma,
            config.filter,
            config.request.kind,
            config.request.seed,
            engine.describe(),
            t_read,
            r.seconds.graph,
            r.seconds.filter,
            r.seconds.sample,
            t_write,
            job.output.display()
        );
    }
    Ok(())
}

fn read_cloud(input: &std::path::Path) -> Result<(Vec<[f64; 3]>, PointCloud)> {
    let pts = pcresample::io::read_points(input)?;
    let cloud = PointCloud::from_f64(&pts).with_context(|| input.display().to_string())?;
    anyhow::ensure!(!cloud.is_empty(), "{}: the file holds no point", input.display());
    Ok((pts, cloud))
}

fn denoise_file(input: &std::path::Path, output: &std::path::Path, args: &GraphArgs, quiet: bool) -> Result<()> {
    check_output(input, output)?;
    let engine = open_engine(args.device, quiet)?;
    let t = Instant::now();
    let (_, cloud) = read_cloud(input)?;
    let config = config(args);
    let local = match &engine {
        Engine::Gpu(ctx) => pcresample::filter::gpu::denoise(&build_graph_gpu(ctx, &cloud, &config)?)?,
        Engine::Cpu(_) => pcresample::filter::cpu::denoise(cloud.positions(), &cpu::build_graph(&cloud, &config)?),
    };
    let o = cloud.origin();
    let world: Vec<[f64; 3]> = local
        .iter()
        .map(|p| [0, 1, 2].map(|a| o[a] + f64::from(p[a])))
        .collect();
    let n = world.len();
    let all = pcresample::sample::Sample {
        indices: (0..u32::try_from(n)?).collect(),
        multiplicity: vec![1; n],
        probability: vec![0.0; n],
        weight: vec![0.0; n],
        draws: n,
    };
    pcresample::io::ply::write_sample(output, &world, &all, &vec![0.0; n])?;
    if args.json {
        println!(
            "{}",
            json!({ "command": "denoise", "input": input.display().to_string(), "output": output.display().to_string(),
                    "points": n, "graph": config.kind.to_string(), "sigma_rule": config.sigma.to_string(),
                    "device": engine.describe(), "seconds": t.elapsed().as_secs_f64() })
        );
    } else if !quiet {
        println!(
            "{n} points denoised (low-pass I + D^-1/2 W D^-1/2, halved; graph {}) in {:.2} s -> {}",
            config.kind,
            t.elapsed().as_secs_f64(),
            output.display()
        );
    }
    Ok(())
}

fn info_file(input: &std::path::Path, json_out: bool) -> Result<()> {
    let (pts, cloud) = read_cloud(input)?;
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for p in &pts {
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
    let v = json!({
        "input": input.display().to_string(), "points": pts.len(), "min": lo, "max": hi,
        "median_spacing": median, "mean_spacing": g.sigma, "points_with_a_duplicate": duplicates,
    });
    if json_out {
        println!("{v}");
    } else {
        println!(
            "{}: {} points; x {:.3}..{:.3}, y {:.3}..{:.3}, z {:.3}..{:.3}; nearest-neighbour spacing median {:.4}, mean {:.4}; {} points have an exact duplicate",
            input.display(),
            pts.len(),
            lo[0],
            hi[0],
            lo[1],
            hi[1],
            lo[2],
            hi[2],
            median,
            g.sigma,
            duplicates
        );
    }
    Ok(())
}

/// An output must be a PLY name and must not be the input.
fn check_output(input: &std::path::Path, output: &std::path::Path) -> Result<()> {
    if let (Ok(a), Ok(b)) = (input.canonicalize(), output.canonicalize()) {
        anyhow::ensure!(a != b, "{}: refusing to overwrite the input", output.display());
    }
    anyhow::ensure!(
        output.extension().and_then(|e| e.to_str()) == Some("ply"),
        "{}: only PLY output so far (use a .ply name)",
        output.display()
    );
    Ok(())
}

/// Prints a benchmark row unless quiet (or JSON, which prints them all at the end), and keeps it.
fn emit(rows: &mut Vec<serde_json::Value>, row: serde_json::Value, silent: bool) {
    if !silent {
        println!("{row}");
    }
    rows.push(row);
}

/// The JSON summary of one benchmark stage.
fn print_summary(stage: &str, repeat: usize, rows: &[serde_json::Value], json_out: bool) {
    if json_out {
        println!(
            "{}",
            json!({ "command": "bench", "stage": stage, "repeat": repeat, "results": rows })
        );
    }
}
