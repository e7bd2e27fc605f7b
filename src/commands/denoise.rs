//! `denoise`: the low-pass filtered cloud, every attribute kept.

use crate::args::{graph_config, GraphArgs, IoArgs, OutputFormat, TileArgs};
use crate::commands::resample::budget::{by_memory, MOVES};
use crate::commands::resample::tiled::{batch_rows, every_point_format, index_column, plan_and_split, refuse_gpu};
use crate::files::{check_output, open_engine, output_format, read_table, watched, write_output};
use crate::progress::Stage;
use crate::usage::usage_ensure;
use anyhow::Result;
use pcresample::io;
use pcresample::tiles;
use pcresample::{Config, Filter, GraphKind};
use serde::Serialize;
use std::path::Path;
use std::time::Instant;

/// `denoise`: the low-pass filtered cloud, every attribute kept (LAS/LAZ: every record with
/// its X, Y, Z re-quantised).
pub(crate) fn denoise_file(
    input: &Path,
    output: &Path,
    (args, tiling): (&GraphArgs, &TileArgs),
    iox: &IoArgs,
    quiet: bool,
) -> Result<()> {
    check_output(input, output)?;
    let config = graph_config(args);
    let tile_points = match tiling.tile_points {
        Some(n) => Some(n),
        // Only a kNN graph is denoised in tiles; anything else stays in memory.
        None if matches!(config.kind, GraphKind::Knn { .. }) => by_memory(input, tiling, MOVES),
        None => None,
    };
    refuse_gpu(input, tiling, args, tile_points.is_some())?;
    if let Some(points) = tile_points {
        return denoise_tiled(input, output, args, iox, quiet, points);
    }
    let engine = open_engine(args.device, quiet)?;
    let show = crate::progress::enabled(quiet);
    let t = Instant::now();
    let (mut table, cloud) = read_table(input, iox, show)?;
    let t_read = t.elapsed().as_secs_f64();
    let format = output_format(output, iox, &table)?;
    let config = graph_config(args);
    let stage = Stage::start("graph and denoising", None, show);
    let d = engine.denoise(&cloud, &config)?;
    stage.done();
    let (t_graph, t_filter, sigma, used, local) = (d.graph_seconds, d.filter_seconds, d.sigma, d.graph, d.positions);
    let t = Instant::now();
    let stage = Stage::start("writing", None, show);
    let o = cloud.origin();
    table.xyz = local
        .iter()
        .map(|p| [0, 1, 2].map(|a| o[a] + f64::from(p[a])))
        .collect();
    let n = table.len();
    let keep: Vec<u32> = (0..u32::try_from(n)?).collect();
    let index = index_column(0..u32::try_from(n)?);
    // LAS/LAZ: the input's records with X, Y, Z re-quantised (the scale and offset widened,
    // with a warning, only if a moved point leaves their range).
    let quantisation = if format.is_las() {
        let q = io::las::write_moved(input, output, &table.xyz, format == OutputFormat::Laz, &[index])?;
        Some(Quantisation {
            scale: q.scale,
            offset: q.offset,
            widened: q.widened,
        })
    } else {
        write_output(input, output, format, &table, &keep, &[index])?;
        None
    };
    stage.done();
    let summary = Summary {
        command: "denoise",
        input: input.display().to_string(),
        output: output.display().to_string(),
        format,
        points: n,
        skipped_non_finite: table.skipped,
        graph: used.to_string(),
        graph_rule: config.kind.to_string(),
        sigma_rule: config.sigma.to_string(),
        sigma,
        device: engine.describe(),
        seconds: Seconds {
            read: t_read,
            graph: t_graph,
            filter: t_filter,
            write: t.elapsed().as_secs_f64(),
        },
        quantisation,
    };
    summary.print(args.json, quiet)
}

/// `denoise` in tiles (`--tile-points`, or an input that would not fit `--memory`): every
/// tile's neighbourhoods and sigma, then every tile's own points moved, then every point
/// written with its attributes in one more streaming pass, as `denoise` writes them in
/// memory. PLY is written batch by batch; LAS/LAZ hold every new coordinate (24 bytes a
/// point) for their re-quantisation; text is refused.
fn denoise_tiled(
    input: &Path,
    output: &Path,
    args: &GraphArgs,
    iox: &IoArgs,
    quiet: bool,
    tile_points: usize,
) -> Result<()> {
    let graph = graph_config(args);
    // The plan's filter only says which neighbourhoods the passes need: one hop on kNN.
    let config = Config::default()
        .filter(Filter::HighPass { power: 2 })
        .graph(graph.kind)
        .sigma(graph.sigma);
    usage_ensure!(
        tiles::supports(&config),
        "--tile-points denoises on a kNN graph; --graph {} needs the whole cloud in memory",
        graph.kind
    );
    let format = every_point_format("denoise", input, output, iox)?;
    let show = crate::progress::enabled(quiet);
    let (plan, buckets, t_read) = plan_and_split((input, output), iox, &config, tile_points, show)?;
    let progress = io::Progress::watched();
    let moved = watched("tiles", &progress, show, || tiles::denoise_all(&plan, &progress))?;
    drop(buckets);
    let t = Instant::now();
    let o = plan.origin;
    let world = |p: &[f32; 3]| [0, 1, 2].map(|a| o[a] + f64::from(p[a]));
    let writing = io::Progress::watched();
    let (skipped, quantisation) = watched("writing", &writing, show, || -> Result<_> {
        if format.is_las() {
            let xyz: Vec<[f64; 3]> = moved.positions.iter().map(world).collect();
            let n = u32::try_from(xyz.len())?;
            let q = io::las::write_moved(input, output, &xyz, format == OutputFormat::Laz, &[index_column(0..n)])?;
            return Ok((
                0,
                Some(Quantisation {
                    scale: q.scale,
                    offset: q.offset,
                    widened: q.widened,
                }),
            ));
        }
        let mut skipped = 0usize;
        io::ply_write::write_batches(output, plan.points, &mut |emit| {
            tiles::for_each_batch(&plan, &writing, &mut |batch, first| {
                skipped += batch.skipped;
                let rows = batch_rows(&plan, first, batch.len())?;
                let mut table = batch.clone();
                table.xyz = moved.positions[rows.start as usize..rows.end as usize]
                    .iter()
                    .map(world)
                    .collect();
                emit(&table, &[index_column(rows)])
            })
        })?;
        Ok((skipped, None))
    })?;
    let summary = Summary {
        command: "denoise",
        input: input.display().to_string(),
        output: output.display().to_string(),
        format,
        points: moved.positions.len(),
        skipped_non_finite: skipped,
        graph: graph.kind.to_string(),
        graph_rule: graph.kind.to_string(),
        sigma_rule: graph.sigma.to_string(),
        sigma: moved.sigma,
        device: format!("cpu, {} tiles", plan.tiles.len()),
        seconds: Seconds {
            read: t_read,
            graph: moved.seconds.graph,
            filter: moved.seconds.filter,
            write: t.elapsed().as_secs_f64(),
        },
        quantisation,
    };
    summary.print(args.json, quiet)
}

/// What `denoise` reports: printed as one JSON object (`--json`) or as one line.
#[derive(Serialize)]
struct Summary {
    command: &'static str,
    input: String,
    output: String,
    format: OutputFormat,
    points: usize,
    skipped_non_finite: usize,
    /// The graph used (`auto` resolved to its k)...
    graph: String,
    /// ...and as asked.
    graph_rule: String,
    sigma_rule: String,
    sigma: f32,
    device: String,
    seconds: Seconds,
    /// LAS/LAZ output only.
    #[serde(skip_serializing_if = "Option::is_none")]
    quantisation: Option<Quantisation>,
}

/// Wall time per stage.
#[derive(Serialize)]
struct Seconds {
    read: f64,
    graph: f64,
    filter: f64,
    write: f64,
}

/// The scale and offset of LAS/LAZ output, and whether they had to widen.
#[derive(Serialize)]
struct Quantisation {
    scale: [f64; 3],
    offset: [f64; 3],
    widened: bool,
}

impl Summary {
    /// Prints the summary as JSON (`json`) or as a line (unless `quiet`).
    fn print(&self, json: bool, quiet: bool) -> Result<()> {
        if json {
            println!("{}", serde_json::to_string(self)?);
        } else if !quiet {
            println!("{}", self.line());
        }
        Ok(())
    }

    /// The text form.
    fn line(&self) -> String {
        let s = &self.seconds;
        let chosen = if self.graph_rule == self.graph {
            ""
        } else {
            ", chosen by auto"
        };
        format!(
            "{} points denoised (low-pass (I + D^-1 W) / 2; graph {}{chosen} (sigma {}), device {}); read {:.2} s, graph {:.2} s, filter {:.2} s, write {:.2} s -> {}",
            self.points, self.graph, self.sigma, self.device, s.read, s.graph, s.filter, s.write, self.output
        )
    }
}
