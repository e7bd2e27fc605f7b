//! `lod`: one or many point files become one COPC file whose coarse levels are our samples
//! (read → score → quantise → octree → write; the library's [`pcresample::lod`] and
//! [`pcresample::io::copc_write`]). Inputs that would not fit `--memory` (or any with
//! `--tile-points`) are built out of core ([`pcresample::lod::Tiled`]): the same nodes.

use crate::args::{graph_for, parse_count, parse_ratio, GraphArgs, IoArgs, TileArgs};
use crate::commands::resample::budget::{by_memory_of, LOD};
use crate::commands::resample::tiled::{plan_and_split_many, refuse_gpu};
use crate::files::{check_folder, open_engine, read_table, watched};
use crate::progress::Stage;
use crate::usage::usage_ensure;
use anyhow::Result;
use pcresample::io::copc_write::{self, LasFrame};
use pcresample::io::staging::Scratch;
use pcresample::io::{self, Column, ScalarType, Table};
use pcresample::lod::{self, LodConfig};
use pcresample::{Config, Filter, Pipeline, PointCloud, SamplerKind};
use serde::Serialize;
use std::path::PathBuf;
use std::time::Instant;

/// `lod`'s arguments.
#[derive(clap::Args)]
pub(crate) struct LodArgs {
    /// Inputs (.las, .laz, .ply, .pcd, .xyz, .csv, .txt, .f32), one or many: every point of
    /// every input is written once.
    #[arg(required = true)]
    inputs: Vec<PathBuf>,
    /// Output, a `.copc.laz` file.
    #[arg(short, long)]
    output: PathBuf,
    /// Share of a subtree's points that its node keeps, in (0, 1] (at most --node-points).
    #[arg(long, default_value_t = 0.25, value_parser = parse_ratio, allow_negative_numbers = true)]
    ratio_per_level: f64,
    /// Points per node at most (one LAZ chunk); a subtree of at most this many is one leaf.
    #[arg(long, default_value_t = 1 << 16, value_parser = parse_count, allow_negative_numbers = true)]
    node_points: usize,
    /// The scores' filter (default: covariance, as `resample`).
    #[arg(long)]
    filter: Option<Filter>,
    /// The sampler that fills each node: blue-noise (the default), stratified, distinct, top,
    /// or uniform (random points per node, the usual COPC for comparison).
    #[arg(long, default_value = "blue-noise")]
    sampler: SamplerKind,
    /// Seed of the samplers.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    #[command(flatten)]
    args: GraphArgs,
    #[command(flatten)]
    tiling: TileArgs,
    #[command(flatten)]
    io: IoArgs,
}

/// The summary printed at the end.
#[derive(Serialize)]
struct Summary {
    command: &'static str,
    inputs: Vec<String>,
    output: String,
    points: usize,
    skipped_non_finite: usize,
    nodes: usize,
    depth: u32,
    points_per_level: Vec<usize>,
    point_format: u8,
    record_length: usize,
    extra_fields: Vec<String>,
    dropped_columns: Vec<String>,
    bytes: u64,
    scale: [f64; 3],
    offset: [f64; 3],
    filter: String,
    graph: String,
    /// Out of core: the buckets and the nodes filled above them (null in memory).
    tiled: Option<TiledSummary>,
    sampler: String,
    ratio_per_level: f64,
    node_points: usize,
    seed: u64,
    device: String,
    seconds: Seconds,
}

#[derive(Serialize)]
struct TiledSummary {
    tile_points: usize,
    buckets: usize,
    coarse_nodes: usize,
}

#[derive(Serialize)]
struct Seconds {
    read: f64,
    score: f64,
    octree: f64,
    write: f64,
}

/// Runs `lod`.
pub(crate) fn lod(a: &LodArgs, quiet: bool) -> Result<()> {
    let name = a
        .output
        .file_name()
        .map(|n| n.to_string_lossy().to_lowercase())
        .unwrap_or_default();
    usage_ensure!(
        name.ends_with(".copc.laz"),
        "{}: the output of lod is a COPC file, named NAME.copc.laz",
        a.output.display()
    );
    usage_ensure!(
        a.io.format.is_none(),
        "lod writes COPC (.copc.laz): --format is for resample, score and denoise"
    );
    usage_ensure!(
        a.sampler.is_distinct(),
        "--sampler {}: a node keeps distinct points (blue-noise, stratified, distinct, top or uniform)",
        a.sampler
    );
    for input in &a.inputs {
        if let (Ok(i), Ok(o)) = (input.canonicalize(), a.output.canonicalize()) {
            anyhow::ensure!(i != o, "{}: refusing to overwrite an input", a.output.display());
        }
    }
    check_folder(&a.output)?;
    let filter = a.filter.unwrap_or(Filter::default_for(false));
    let graph = graph_for(&a.args, filter);
    let config = LodConfig {
        ratio_per_level: a.ratio_per_level,
        node_points: a.node_points,
        sampler: a.sampler,
        seed: a.seed,
    };
    config.validate()?;
    let scoring = Config {
        graph,
        ..Config::default()
    }
    .filter(filter)
    .sampler(SamplerKind::Top)
    .count(1);
    let tile_points = match a.tiling.tile_points {
        Some(n) => Some(n),
        None if pcresample::tiles::supports(&scoring) => by_memory_of(&a.inputs, &a.tiling, LOD),
        None => None,
    };
    refuse_gpu(&a.inputs[0], &a.tiling, &a.args, tile_points.is_some())?;
    if let Some(points) = tile_points {
        return lod_tiled(a, (&config, &scoring), points, quiet);
    }
    let engine = open_engine(a.args.device, quiet)?;
    let show = crate::progress::enabled(quiet);

    let t = Instant::now();
    let (mut table, dropped) = read_all(&a.inputs, &a.io, show)?;
    let frames = a
        .inputs
        .iter()
        .map(|p| copc_write::las_frame(p))
        .collect::<pcresample::Result<Vec<_>>>()?;
    let t_read = t.elapsed().as_secs_f64();

    // Scored on the coordinates as read (as a tiled build scores them), then snapped to
    // the grid the file stores, on which the octree is built.
    let t = Instant::now();
    let stage = Stage::start("scores", None, show);
    let cloud = PointCloud::from_f64(&table.xyz)?;
    let out = Pipeline::new(&engine, scoring)?.run(&cloud)?;
    drop(cloud);
    stage.done();
    let t_score = t.elapsed().as_secs_f64();
    let q = copc_write::quantisation(&a.output, &table.xyz, shared_frame(&a.inputs, &frames))?;
    copc_write::snap(&mut table.xyz, &q);

    let t = Instant::now();
    let progress = io::Progress::watched();
    let tree = watched("octree", &progress, show, || {
        lod::build(&table.xyz, &out.scores, q.scale[0], &config, &progress)
    })?;
    let t_octree = t.elapsed().as_secs_f64();

    let t = Instant::now();
    let score = Column {
        name: "score".to_owned(),
        ty: ScalarType::F32,
        data: le_bytes(&out.scores),
    };
    let wkt = frames.into_iter().next().flatten().and_then(|f| f.wkt);
    let writing = io::Progress::watched();
    let written = watched("writing", &writing, show, || {
        copc_write::write(&a.output, &table, &tree, &q, &[score], wkt.as_deref(), &writing)
    })?;
    let t_write = t.elapsed().as_secs_f64();

    let summary = Summary {
        command: "lod",
        inputs: a.inputs.iter().map(|p| p.display().to_string()).collect(),
        output: a.output.display().to_string(),
        points: table.len(),
        skipped_non_finite: table.skipped,
        nodes: tree.nodes.len(),
        depth: tree.depth(),
        points_per_level: tree.points_per_level(),
        point_format: written.point_format,
        record_length: written.record_length,
        extra_fields: written.extra_fields,
        dropped_columns: dropped,
        bytes: written.bytes,
        scale: q.scale,
        offset: q.offset,
        filter: filter.to_string(),
        graph: out.graph.to_string(),
        tiled: None,
        sampler: a.sampler.to_string(),
        ratio_per_level: a.ratio_per_level,
        node_points: a.node_points,
        seed: a.seed,
        device: engine.describe(),
        seconds: Seconds {
            read: t_read,
            score: t_score,
            octree: t_octree,
            write: t_write,
        },
    };
    print(&summary, a.args.json, quiet)
}

/// `lod` out of core: the tiles' plan and scores, the buckets, the coarse nodes, then each
/// bucket's subtree written as it is grown.
fn lod_tiled(a: &LodArgs, (config, scoring): (&LodConfig, &Config), tile_points: usize, quiet: bool) -> Result<()> {
    let show = crate::progress::enabled(quiet);
    let (plan, split, t_plan) = plan_and_split_many((&a.inputs, &a.output), &a.io, scoring, tile_points, show)?;
    let t = Instant::now();
    let progress = io::Progress::watched();
    let scored = watched("scores", &progress, show, || pcresample::tiles::score(&plan, &progress))?;
    let t_score = t.elapsed().as_secs_f64();
    drop(split);
    let frames = a
        .inputs
        .iter()
        .map(|p| copc_write::las_frame(p))
        .collect::<pcresample::Result<Vec<_>>>()?;
    let own = shared_frame(&a.inputs, &frames);
    let t = Instant::now();
    let dir = Scratch::beside(&a.output, "lod");
    let progress = io::Progress::watched();
    let mut tiled = watched("buckets", &progress, show, || {
        pcresample::lod::Tiled::cut(
            &plan,
            scored.scores,
            (&a.output, own),
            config,
            (tile_points, dir.path()),
            &progress,
        )
    })?;
    let t_read = t_plan + t.elapsed().as_secs_f64();
    let t = Instant::now();
    let progress = io::Progress::watched();
    watched("coarse levels", &progress, show, || tiled.coarse(&progress))?;
    let (q, skipped, dropped) = (tiled.quantisation, tiled.skipped, tiled.dropped.clone());
    let wkt = frames.into_iter().next().flatten().and_then(|f| f.wkt);
    let progress = io::Progress::watched();
    let done = watched("octree and writing", &progress, show, || {
        tiled.write(&a.output, wkt.as_deref(), &progress)
    })?;
    let t_octree = t.elapsed().as_secs_f64();
    let depth = u32::try_from(done.points_per_level.len().saturating_sub(1))?;
    let summary = Summary {
        command: "lod",
        inputs: a.inputs.iter().map(|p| p.display().to_string()).collect(),
        output: a.output.display().to_string(),
        points: usize::try_from(plan.points)?,
        skipped_non_finite: skipped,
        nodes: done.nodes,
        depth,
        points_per_level: done.points_per_level,
        point_format: done.written.point_format,
        record_length: done.written.record_length,
        extra_fields: done.written.extra_fields,
        dropped_columns: dropped,
        bytes: done.written.bytes,
        scale: q.scale,
        offset: q.offset,
        filter: scoring.filter.to_string(),
        graph: scoring.graph.kind.to_string(),
        tiled: Some(TiledSummary {
            tile_points,
            buckets: done.buckets,
            coarse_nodes: done.coarse_nodes,
        }),
        sampler: a.sampler.to_string(),
        ratio_per_level: a.ratio_per_level,
        node_points: a.node_points,
        seed: a.seed,
        device: "CPU (tiles)".to_owned(),
        seconds: Seconds {
            read: t_read,
            score: t_score,
            octree: t_octree,
            write: 0.0,
        },
    };
    print(&summary, a.args.json, quiet)
}

/// The LAS scale and offset the COPC file keeps: the first input's when every input is
/// LAS/LAZ with the same scale (its offset then covers them all, widened if need be), else
/// none (the file gets a scale of its own, and LAS inputs are re-quantised, with a warning).
fn shared_frame(inputs: &[PathBuf], frames: &[Option<LasFrame>]) -> Option<copc_write::ScaleOffset> {
    let first = frames.first()?.as_ref()?;
    if frames
        .iter()
        .all(|f| f.as_ref().is_some_and(|g| g.scale == first.scale))
    {
        return Some((first.scale, first.offset));
    }
    if let Some(k) = frames.iter().position(Option::is_some) {
        log::warn!(
            "{}: the inputs do not share one LAS scale; the COPC file gets its own, and LAS coordinates are re-quantised",
            inputs[k].display()
        );
    }
    None
}

fn le_bytes(v: &[f32]) -> Vec<u8> {
    v.iter().flat_map(|x| x.to_le_bytes()).collect()
}

/// Every input read and joined: the coordinates of all, and the columns every input has
/// (same name and type); the names of the others, which are dropped with a warning.
fn read_all(inputs: &[PathBuf], iox: &IoArgs, show: bool) -> Result<(Table, Vec<String>)> {
    let mut tables = Vec::with_capacity(inputs.len());
    for input in inputs {
        tables.push(read_table(input, iox, show)?.0);
    }
    let shared = |c: &Column| tables.iter().all(|t| t.column(&c.name).is_some_and(|d| d.ty == c.ty));
    let mut dropped = Vec::new();
    for (t, input) in tables.iter().zip(inputs) {
        for c in &t.columns {
            if !shared(c) && !dropped.contains(&c.name) {
                log::warn!(
                    "{}: column {} is not in every input with the same type; not written",
                    input.display(),
                    c.name
                );
                dropped.push(c.name.clone());
            }
        }
    }
    let mut all = tables.remove(0);
    all.columns.retain(|c| !dropped.contains(&c.name));
    for t in tables {
        all.xyz.extend_from_slice(&t.xyz);
        all.skipped += t.skipped;
        for c in &mut all.columns {
            if let Some(d) = t.column(&c.name) {
                c.data.extend_from_slice(&d.data);
            }
        }
    }
    anyhow::ensure!(
        u32::try_from(all.len()).is_ok(),
        "{} points in all: lod builds in memory, at most 2^32 - 1 points",
        all.len()
    );
    Ok((all, dropped))
}

fn print(s: &Summary, json: bool, quiet: bool) -> Result<()> {
    if json {
        println!("{}", serde_json::to_string(s)?);
        return Ok(());
    }
    if quiet {
        return Ok(());
    }
    println!(
        "{}: {} points in {} nodes, {} levels (points per level {:?}), point format {}, {} bytes",
        s.output,
        s.points,
        s.nodes,
        s.depth + 1,
        s.points_per_level,
        s.point_format,
        s.bytes
    );
    println!(
        "  scores {} on {}, nodes by {} (ratio per level {}, at most {} points, seed {})",
        s.filter, s.graph, s.sampler, s.ratio_per_level, s.node_points, s.seed
    );
    if !s.extra_fields.is_empty() {
        println!("  extra bytes: {}", s.extra_fields.join(", "));
    }
    let t = &s.seconds;
    if let Some(tiled) = &s.tiled {
        println!(
            "  out of core: tiles and buckets of at most {} points, {} buckets, {} nodes filled above them",
            tiled.tile_points, tiled.buckets, tiled.coarse_nodes
        );
        println!(
            "  seconds: read and split {:.2}, scores {:.2}, octree and writing {:.2}",
            t.read, t.score, t.octree
        );
        return Ok(());
    }
    println!(
        "  seconds: read {:.2}, scores {:.2}, octree {:.2}, write {:.2}",
        t.read, t.score, t.octree, t.write
    );
    Ok(())
}
