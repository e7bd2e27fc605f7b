//! `resample --bank`: one draw per band of a filter bank, the band of each point written
//! as a column.

use super::summary::Seconds;
use super::{Job, Read};
use crate::args::{GraphArgs, OutputFormat};
use crate::files::write_output;
use crate::progress::Stage;
use anyhow::Result;
use pcresample::io::{self, ply_write, Column};
use pcresample::{Config, Engine, Pipeline};
use serde::Serialize;
use std::time::Instant;

/// A filter bank's run, file and summary.
pub(super) fn bank_file(
    job: &Job,
    args: &GraphArgs,
    engine: &Engine,
    read: &Read,
    config: Config,
    quiet: bool,
) -> Result<()> {
    let (table, cloud, format, t_read) = (read.table, read.cloud, read.format, read.seconds);
    let stage = Stage::start("filter bank", None, crate::progress::enabled(quiet));
    let r = Pipeline::new(engine, config.clone())?.run(cloud)?;
    stage.done();
    let band = r.bands.map(|b| b.of_point).unwrap_or_default();
    let indices = &r.sample.indices;
    let t = Instant::now();
    let mut index = Column::with_capacity("index", io::ScalarType::U32, indices.len());
    for i in indices {
        index.data.extend_from_slice(&i.to_le_bytes());
    }
    let extra = [ply_write::u8_column("band", &band), index];
    write_output(&job.input, &job.output, format, table, indices, &extra)?;
    let summary = BankSummary {
        command: "resample",
        input: job.input.display().to_string(),
        output: job.output.display().to_string(),
        format,
        points_in: cloud.len(),
        points_out: indices.len(),
        skipped_non_finite: table.skipped,
        graph: r.graph.to_string(),
        graph_rule: config.graph.kind.to_string(),
        sigma_rule: config.graph.sigma.to_string(),
        sigma: r.sigma,
        filter: "bank",
        bands: config
            .bands
            .iter()
            .enumerate()
            .map(|(k, b)| BandSummary {
                filter: b.filter.to_string(),
                share: b.share,
                points: band.iter().filter(|&&x| usize::from(x) == k).count(),
            })
            .collect(),
        sampler: "distinct",
        seed: config.seed,
        device: engine.describe(),
        seconds: Seconds {
            read: t_read,
            graph: r.seconds.graph,
            filter: r.seconds.filter,
            sample: r.seconds.sample,
            write: t.elapsed().as_secs_f64(),
        },
    };
    if args.json {
        println!("{}", serde_json::to_string(&summary).unwrap_or_default());
    } else if !quiet {
        let s = &summary.seconds;
        println!(
            "{} in, {} out, graph {} (sigma {}), filter bank {}, sampler distinct, seed {}, device {}; read {:.2} s, graph {:.2} s, filter {:.2} s, sample {:.2} s, write {:.2} s -> {}",
            summary.points_in,
            summary.points_out,
            summary.graph,
            summary.sigma,
            config
                .bands
                .iter()
                .map(|b| format!("{}={}", b.filter, b.share))
                .collect::<Vec<_>>()
                .join(","),
            summary.seed,
            summary.device,
            s.read,
            s.graph,
            s.filter,
            s.sample,
            s.write,
            summary.output
        );
    }
    Ok(())
}

/// One band as drawn.
#[derive(Serialize)]
struct BandSummary {
    filter: String,
    share: f32,
    points: usize,
}

/// What a filter bank's `resample` did.
#[derive(Serialize)]
struct BankSummary {
    command: &'static str,
    input: String,
    output: String,
    format: OutputFormat,
    points_in: usize,
    points_out: usize,
    skipped_non_finite: usize,
    graph: String,
    graph_rule: String,
    sigma_rule: String,
    sigma: f32,
    filter: &'static str,
    bands: Vec<BandSummary>,
    sampler: &'static str,
    seed: u64,
    device: String,
    seconds: Seconds,
}
