//! `pcresample bench`: per-stage timings (read, graph, filter, sample) and the whole job
//! (graph, scores and sample in one call, what `resample` runs after reading), GPU and CPU
//! paths side by side, best of `--repeat`, as JSON rows.

use crate::args::{graph_config, parse_count, scene_name, scene_parser, GraphArgs};
use crate::usage::usage_ensure;
use anyhow::{Context, Result};
use pcresample::generate::{generate, Scene};
use pcresample::graph::cpu;
use pcresample::graph::gpu::build_graph_gpu;
use pcresample::{GraphConfig, PointCloud};
use serde_json::json;
use std::path::PathBuf;
use std::time::Instant;

/// The stage `bench` times.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub(crate) enum Stage {
    Read,
    Graph,
    Filter,
    Sample,
    Job,
    All,
}

/// The paths the graph stage times.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub(crate) enum Paths {
    Both,
    Gpu,
    Cpu,
}

/// The flags of `pcresample bench`.
#[derive(clap::Args)]
pub(crate) struct BenchArgs {
    /// A point file in any format the readers take (.las, .laz, .ply, .pcd, .xyz, .csv,
    /// .txt, .f32), read with the project's reader: the file for --stage read, and the
    /// cloud of the graph and filter stages instead of the generated scenes (--points and
    /// --scene then unused). --stage sample refuses it (it times generated weights).
    pub(crate) input: Option<PathBuf>,
    /// Stage to time: read (INPUT against a plain copy of its bytes), graph, filter (on
    /// the --graph graph, default knn:10), sample (scans and samplers on generated weights
    /// of 1M and 10M points), job (what `resample` runs after reading, with its defaults:
    /// the covariance filter on its graph, knn:30 unless --graph, and 5% by the blue-noise
    /// sampler, in one call; the viewer's default recompute) or all.
    #[arg(long, value_enum, default_value_t = Stage::Graph)]
    pub(crate) stage: Stage,
    /// Sizes of the generated scene, comma separated.
    #[arg(long, value_delimiter = ',', default_value = "1000000,4000000", value_parser = parse_count)]
    pub(crate) points: Vec<usize>,
    /// Generated scene.
    #[arg(long, default_value = "city", value_parser = scene_parser())]
    pub(crate) scene: Scene,
    /// Repetitions (the best is reported; at least 1).
    #[arg(long, default_value_t = 3, value_parser = parse_count)]
    pub(crate) repeat: usize,
    /// Paths to time: both, gpu or cpu.
    #[arg(long, value_enum, default_value_t = Paths::Both)]
    pub(crate) paths: Paths,
    /// Also write each generated cloud as raw f32 (for the peers script): a folder.
    #[arg(long)]
    pub(crate) write_points: Option<PathBuf>,
    #[command(flatten)]
    pub(crate) args: GraphArgs,
}

pub(crate) fn bench(a: &BenchArgs, quiet: bool) -> Result<()> {
    let (input, stage, sizes, scene, repeat, args) = (&a.input, a.stage, &a.points, &a.scene, a.repeat, &a.args);
    if stage == Stage::Read {
        let Some(input) = input else {
            crate::usage::usage_bail!("--stage read needs an INPUT file");
        };
        return bench_read(input, repeat, args.json, quiet);
    }
    usage_ensure!(
        args.device == pcresample::DeviceChoice::Auto,
        "bench picks its paths with --paths both|gpu|cpu, not --device"
    );
    if stage == Stage::Sample {
        usage_ensure!(
            input.is_none() && args.graph.is_none(),
            "--stage sample times the scans and samplers on generated weights (1M and 10M); it takes no INPUT or --graph"
        );
    }
    let config = graph_config(args);
    // INPUT (read with the project's reader), else the generated scenes.
    let clouds = || -> Result<Vec<(String, PointCloud)>> {
        if let Some(path) = input {
            let pts = pcresample::io::read_points(path)?;
            let cloud = PointCloud::from_f64(&pts).with_context(|| path.display().to_string())?;
            return Ok(vec![(path.display().to_string(), cloud)]);
        }
        let (s, name) = (*scene, scene_name(*scene));
        sizes
            .iter()
            .map(|&n| Ok((format!("{name} {n}"), PointCloud::from_f64(&generate(s, n, 1))?)))
            .collect()
    };
    if matches!(stage, Stage::Filter | Stage::All) {
        bench_filter(&clouds()?, &config, repeat, args.json, quiet)?;
        if stage == Stage::Filter {
            return Ok(());
        }
    }
    if matches!(stage, Stage::Sample | Stage::All) {
        bench_sample(repeat, args.json, quiet)?;
        if stage == Stage::Sample {
            return Ok(());
        }
    }
    let (run_gpu, run_cpu) = (a.paths != Paths::Cpu, a.paths != Paths::Gpu);
    let gpu = if run_gpu {
        Some(pcresample::GpuContext::new_headless()?)
    } else {
        None
    };
    let clouds = clouds()?;
    if matches!(stage, Stage::Job | Stage::All) {
        // The job's graph is resample's: --graph, else the default filter's graph.
        let job_graph = crate::args::graph_for(args, pcresample::Config::default().filter);
        bench_job(&clouds, &job_graph, repeat, gpu.as_ref(), run_cpu, args.json, quiet)?;
        if stage == Stage::Job {
            return Ok(());
        }
    }
    let mut rows = Vec::new();
    for (name, cloud) in &clouds {
        if let Some(dir) = &a.write_points {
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
            let (t, stamps) = best_gpu(ctx, repeat, &mut || {
                let g = build_graph_gpu(ctx, cloud, &config)?;
                ctx.wait()?;
                drop(g);
                Ok(())
            })?;
            row["gpu_seconds"] = json!(t);
            row["gpu_timestamp_seconds"] = json!(stamps);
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
            SamplerKind::Stratified,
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

/// The reader on one file (best of `repeat`, attributes included) against a plain read of
/// the file's bytes into memory in the same run (the I/O floor).
fn bench_read(input: &std::path::Path, repeat: usize, json_out: bool, quiet: bool) -> Result<()> {
    let mut n = 0;
    let read_s = best_of(repeat, &mut || {
        n = pcresample::io::read(input, &Default::default())?.len();
        Ok(())
    })?;
    let mut bytes = 0;
    let copy_s = best_of(repeat, &mut || {
        bytes = std::fs::read(input).with_context(|| input.display().to_string())?.len();
        Ok(())
    })?;
    let mut row = json!({
        "bench": "read", "input": input.display().to_string(), "points": n, "bytes": bytes,
        "read_seconds": read_s, "points_per_s": n as f64 / read_s, "copy_seconds": copy_s,
        "read_over_copy_time": read_s / copy_s,
    });
    if pcresample::io::Format::of(input)? == pcresample::io::Format::Las {
        // The las crate's point iterator on the same file: the peer baseline.
        let crate_s = best_of(repeat, &mut || {
            pcresample::io::las::read_with_las_crate(input, &pcresample::io::Progress::default())?;
            Ok(())
        })?;
        row["las_crate_seconds"] = json!(crate_s);
        row["las_crate_over_read_time"] = json!(crate_s / read_s);
    }
    let mut rows = Vec::new();
    emit(&mut rows, row, quiet || json_out);
    print_summary("read", repeat, &rows, json_out);
    Ok(())
}

/// Best wall time of `repeat` runs of GPU work `f` (it waits for the device itself), and the
/// GPU's own time of that run from timestamp queries where the adapter has them.
fn best_gpu(
    ctx: &pcresample::GpuContext,
    repeat: usize,
    f: &mut dyn FnMut() -> Result<()>,
) -> Result<(f64, Option<f64>)> {
    let mut best = (f64::INFINITY, None);
    for _ in 0..repeat.max(1) {
        ctx.start_gpu_timer();
        let t = Instant::now();
        let run = f();
        let wall = t.elapsed().as_secs_f64();
        let gpu = ctx.stop_gpu_timer()?;
        run?;
        if wall < best.0 {
            best = (wall, gpu);
        }
    }
    Ok(best)
}

/// The whole job after reading, as `resample` runs it with its defaults (the default
/// filter on `config`, 5% by the default sampler, seed 1): wall time of
/// `Pipeline::run` from the cloud to the chosen indices, and its stages, per path.
fn bench_job(
    clouds: &[(String, PointCloud)],
    config: &GraphConfig,
    repeat: usize,
    gpu: Option<&std::sync::Arc<pcresample::GpuContext>>,
    run_cpu: bool,
    json_out: bool,
    quiet: bool,
) -> Result<()> {
    let mut rows = Vec::new();
    for (name, cloud) in clouds {
        let n = cloud.len();
        let job = pcresample::Config {
            graph: *config,
            ..pcresample::Config::default()
        };
        let m = job.size.resolve(n);
        let mut row = json!({
            "stage": "job", "input": name, "points": n, "graph": config.kind.to_string(),
            "filter": job.filter.to_string(), "sampler": job.sampler.to_string(), "count": m,
        });
        let mut engines = Vec::new();
        if let Some(ctx) = gpu {
            engines.push(("gpu", pcresample::Engine::Gpu(ctx.clone())));
        }
        if run_cpu {
            engines.push(("cpu", pcresample::Engine::Cpu(rayon_threads())));
        }
        for (path, engine) in &engines {
            let pipeline = pcresample::Pipeline::new(engine, job.clone())?;
            let mut stages = None;
            let mut best_wall = f64::INFINITY;
            for _ in 0..repeat.max(1) {
                let t = Instant::now();
                let r = pipeline.run(cloud)?;
                let wall = t.elapsed().as_secs_f64();
                if wall < best_wall {
                    best_wall = wall;
                    stages = Some(r.seconds);
                }
            }
            let s = stages.unwrap_or_default();
            row[format!("{path}_seconds")] = json!(best_wall);
            row[format!("{path}_stage_seconds")] = json!({ "graph": s.graph, "filter": s.filter, "sample": s.sample });
        }
        if let Some(ctx) = gpu {
            row["gpu_adapter"] = json!(format!("{} ({:?})", ctx.info.name, ctx.info.backend));
        }
        emit(&mut rows, row, quiet || json_out);
    }
    print_summary("job", repeat, &rows, json_out);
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

/// Filter scores on a graph built once (`--graph`, default kNN k = 10) of each cloud:
/// high-pass, low-pass and a polynomial of degree 4, GPU and CPU paths.
fn bench_filter(
    clouds: &[(String, PointCloud)],
    config: &GraphConfig,
    repeat: usize,
    json_out: bool,
    quiet: bool,
) -> Result<()> {
    use pcresample::filter::{self, Filter, Operator, Polynomial};
    let ctx = pcresample::GpuContext::new_headless()?;
    let adapter = format!("{} ({:?}, {:?})", ctx.info.name, ctx.info.backend, ctx.info.device_type);
    let graph = config.kind.to_string();
    let mut rows = Vec::new();
    for (at, (input, cloud)) in clouds.iter().enumerate() {
        let n = cloud.len();
        let g = build_graph_gpu(&ctx, cloud, config)?;
        let c = cpu::build_graph(cloud, config)?;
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
            let (gpu_s, stamps) = best_gpu(&ctx, repeat, &mut || {
                filter::gpu::scores_on_gpu(&g, f)?;
                ctx.wait()?;
                Ok(())
            })?;
            let cpu_s = best_of(repeat, &mut || {
                filter::cpu::scores(cloud.positions(), &c, f);
                Ok(())
            })?;
            let mut row = json!({
                "bench": "filter", "input": input, "points": n, "graph": graph,
                "filter": f.to_string(), "gpu_seconds": gpu_s, "gpu_timestamp_seconds": stamps,
                "cpu_seconds": cpu_s, "adapter": adapter,
            });
            if f == (Filter::HighPass { power: 2 }) {
                row["max_rel_error_vs_f64"] = json!(precision_vs_f64(cloud, &c, &filter::gpu::scores(&g, f)?));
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
            "bench": "matvec", "input": input, "points": n, "graph": graph, "edges": c.edge_count(),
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
    // NaN-aware: a NaN score or reference makes the figure NaN, not a silent 0.
    let floor = if floor.is_finite() { floor } else { f64::NAN };
    scores
        .iter()
        .zip(&exact)
        .filter(|(_, &y)| y > floor || y.is_nan() || floor.is_nan())
        .map(|(&x, &y)| (f64::from(x) - y).abs() / y)
        .fold(
            0.0,
            |a: f64, e| if e.is_nan() || a.is_nan() { f64::NAN } else { a.max(e) },
        )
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
