//! `demo`: the built-in default job on a generated city block.

use crate::args::GraphArgs;
use crate::files::open_engine;
use anyhow::{Context, Result};
use pcresample::filter::Filter;
use pcresample::generate::{generate, Scene};
use pcresample::pipeline::Timings;
use pcresample::sample::{SampleRequest, SamplerKind};
use pcresample::{Config, GraphConfig, GraphKind, Pipeline, PointCloud, Size};
use serde::Serialize;
use std::time::Instant;

pub(crate) fn demo(
    points: usize,
    seed: u64,
    ratio: f64,
    out: &std::path::Path,
    args: &GraphArgs,
    quiet: bool,
) -> Result<()> {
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
    let m = Size::Ratio(ratio).resolve(points);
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
    let runs = sample_three(&engine, &cloud, graph, m, seed)?
        .into_iter()
        .map(|shown| write_run(out, &scene, &on_edge, &shown))
        .collect::<Result<Vec<Run>>>()?;
    let summary = Summary {
        command: "demo",
        scene: "city",
        points_in: cloud.len(),
        points_out: m,
        ratio,
        seed,
        graph: graph.kind.to_string(),
        sigma_rule: args.sigma.to_string(),
        edge_tolerance_m: tol,
        edge_share_of_scene: edge_share,
        device: engine.describe(),
        seconds_generate: t_gen,
        runs,
    };
    if args.json {
        println!("{}", serde_json::to_string(&summary)?);
    } else {
        summary.print();
    }
    Ok(())
}

/// What `demo` reports: printed as one JSON object (`--json`) or as text.
#[derive(Serialize)]
struct Summary {
    command: &'static str,
    scene: &'static str,
    points_in: usize,
    points_out: usize,
    ratio: f64,
    seed: u64,
    graph: String,
    sigma_rule: String,
    edge_tolerance_m: f64,
    edge_share_of_scene: f64,
    device: String,
    seconds_generate: f64,
    runs: Vec<Run>,
}

/// One sampler's run.
#[derive(Serialize)]
struct Run {
    name: &'static str,
    sampler: String,
    filter: String,
    points_out: usize,
    on_edges: usize,
    on_edges_share: f64,
    sigma: f32,
    file: String,
    seconds: Seconds,
}

/// Wall time per pipeline stage.
#[derive(Serialize)]
struct Seconds {
    graph: f64,
    filter: f64,
    sample: f64,
}

impl Summary {
    /// The text form.
    fn print(&self) {
        println!(
            "demo: city block, {} points (seed {}); {:.1}% of them lie within {} m of a building edge",
            self.points_in,
            self.seed,
            100.0 * self.edge_share_of_scene,
            self.edge_tolerance_m
        );
        for r in &self.runs {
            println!(
                "  {:>9}: {} points kept, {} on edges ({:.1}%), graph {:.2} s, filter {:.2} s, sample {:.2} s -> {}",
                r.name,
                r.points_out,
                r.on_edges,
                100.0 * r.on_edges_share,
                r.seconds.graph,
                r.seconds.filter,
                r.seconds.sample,
                r.file
            );
        }
        println!(
            "summary: {} in, {} out, graph {}, filters all-pass / {f} / {f}, samplers uniform / {} / top, seed {}, device {}",
            self.points_in,
            self.points_out,
            self.graph,
            pcresample::SamplerKind::default(),
            self.seed,
            self.device,
            f = Config::default().filter
        );
    }
}

/// One of the demo's three samples, before it is written.
struct Shown {
    name: &'static str,
    kind: SamplerKind,
    filter: Filter,
    sample: pcresample::Sample,
    scores: std::sync::Arc<Vec<f32>>,
    sigma: f32,
    seconds: Timings,
}

/// Uniform, default (covariance filter, blue-noise sampler) and top-M-by-that-score samples of M points. The uniform
/// sample needs no graph; the top M reuse the default run's scores (one graph for both).
fn sample_three(
    engine: &pcresample::Engine,
    cloud: &PointCloud,
    graph: GraphConfig,
    m: usize,
    seed: u64,
) -> Result<Vec<Shown>> {
    let uniform = Config::default().sampler(SamplerKind::Uniform).count(m).seed(seed);
    let uniform = Pipeline::new(engine, uniform)?.run(cloud)?;
    let default_run = Config {
        graph,
        ..Config::default()
    };
    let default_run = Pipeline::new(engine, default_run.count(m).seed(seed))?.run(cloud)?;
    let t = Instant::now();
    let top = engine.sample(&default_run.scores, &SampleRequest::new(SamplerKind::Top, m, seed))?;
    let top_seconds = Timings {
        sample: t.elapsed().as_secs_f64(),
        ..Timings::default()
    };
    let scores = std::sync::Arc::new(default_run.scores);
    Ok(vec![
        Shown {
            name: "uniform",
            kind: SamplerKind::Uniform,
            filter: Filter::AllPass,
            sample: uniform.sample,
            scores: std::sync::Arc::new(uniform.scores),
            sigma: uniform.sigma,
            seconds: uniform.seconds,
        },
        Shown {
            name: "default",
            kind: SamplerKind::default(),
            filter: Config::default().filter,
            sample: default_run.sample,
            scores: scores.clone(),
            sigma: default_run.sigma,
            seconds: default_run.seconds,
        },
        Shown {
            name: "top",
            kind: SamplerKind::Top,
            filter: Config::default().filter,
            sample: top,
            scores,
            sigma: default_run.sigma,
            seconds: top_seconds,
        },
    ])
}

/// Writes `shown` to `out/NAME.ply` and counts its points on the buildings' edges.
fn write_run(out: &std::path::Path, scene: &pcresample::io::Table, on_edge: &[bool], shown: &Shown) -> Result<Run> {
    let sample = &shown.sample;
    let m = sample.indices.len();
    let hits = sample.indices.iter().filter(|&&i| on_edge[i as usize]).count();
    let file = out.join(format!("{}.ply", shown.name));
    let extra = sample.columns(&shown.scores);
    pcresample::io::ply_write::write(&file, scene, &sample.indices, &extra)?;
    Ok(Run {
        name: shown.name,
        sampler: shown.kind.to_string(),
        filter: shown.filter.to_string(),
        points_out: m,
        on_edges: hits,
        on_edges_share: hits as f64 / m as f64,
        sigma: shown.sigma,
        file: file.display().to_string(),
        seconds: Seconds {
            graph: shown.seconds.graph,
            filter: shown.seconds.filter,
            sample: shown.seconds.sample,
        },
    })
}
