//! `denoise`: the low-pass filtered cloud, every attribute kept.

use crate::args::{graph_config, GraphArgs, IoArgs, OutputFormat};
use crate::files::{check_output, open_engine, output_format, read_table, write_output};
use crate::progress::Stage;
use anyhow::Result;
use pcresample::io::{self, Column};
use serde::Serialize;
use std::path::Path;
use std::time::Instant;

/// `denoise`: the low-pass filtered cloud, every attribute kept (LAS/LAZ: every record with
/// its X, Y, Z re-quantised).
pub(crate) fn denoise_file(input: &Path, output: &Path, args: &GraphArgs, iox: &IoArgs, quiet: bool) -> Result<()> {
    check_output(input, output)?;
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
    let (t_graph, t_filter, sigma, local) = (d.graph_seconds, d.filter_seconds, d.sigma, d.positions);
    let t = Instant::now();
    let stage = Stage::start("writing", None, show);
    let o = cloud.origin();
    table.xyz = local
        .iter()
        .map(|p| [0, 1, 2].map(|a| o[a] + f64::from(p[a])))
        .collect();
    let n = table.len();
    let keep: Vec<u32> = (0..u32::try_from(n)?).collect();
    let mut index = Column::with_capacity("index", io::ScalarType::U32, n);
    for i in &keep {
        index.data.extend_from_slice(&i.to_le_bytes());
    }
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
        graph: config.kind.to_string(),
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
    if args.json {
        println!("{}", serde_json::to_string(&summary)?);
    } else if !quiet {
        println!("{}", summary.line());
    }
    Ok(())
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
    graph: String,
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
    /// The text form.
    fn line(&self) -> String {
        let s = &self.seconds;
        format!(
            "{} points denoised (low-pass (I + D^-1 W) / 2; graph {} (sigma {}), device {}); read {:.2} s, graph {:.2} s, filter {:.2} s, write {:.2} s -> {}",
            self.points, self.graph, self.sigma, self.device, s.read, s.graph, s.filter, s.write, self.output
        )
    }
}
