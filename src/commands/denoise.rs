//! `denoise`: the low-pass filtered cloud, every attribute kept.

use crate::args::{graph_config, GraphArgs, IoArgs};
use crate::files::{check_output, open_engine, output_format, read_table, write_output};
use crate::progress::Stage;
use anyhow::Result;
use pcresample::io::{self, Column};
use pcresample::{cpu, Engine};
use serde_json::{json, Value};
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
    let (t_graph, t_filter, sigma, local) = match &engine {
        Engine::Gpu(ctx) => {
            let t = Instant::now();
            let stage = Stage::start("graph", None, show);
            let g = pcresample::gpu::build_graph_gpu(ctx, &cloud, &config)?;
            ctx.wait()?;
            stage.done();
            let t_graph = t.elapsed().as_secs_f64();
            let t = Instant::now();
            let stage = Stage::start("denoising", None, show);
            let local = pcresample::filter::gpu::denoise(&g)?;
            stage.done();
            (t_graph, t.elapsed().as_secs_f64(), g.sigma, local)
        }
        Engine::Cpu(_) => {
            let t = Instant::now();
            let stage = Stage::start("graph", None, show);
            let g = cpu::build_graph(&cloud, &config)?;
            stage.done();
            let t_graph = t.elapsed().as_secs_f64();
            let t = Instant::now();
            let stage = Stage::start("denoising", None, show);
            let local = pcresample::filter::cpu::denoise(cloud.positions(), &g);
            stage.done();
            (t_graph, t.elapsed().as_secs_f64(), g.sigma, local)
        }
    };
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
    let mut quantised = Value::Null;
    if matches!(format, "las" | "laz") {
        let q = io::las::write_moved(input, output, &table.xyz, format == "laz", &[index])?;
        quantised = json!({ "scale": q.scale, "offset": q.offset, "widened": q.widened });
    } else {
        write_output(input, output, format, &table, &keep, &[index])?;
    }
    stage.done();
    let t_write = t.elapsed().as_secs_f64();
    if args.json {
        let mut v = json!({ "command": "denoise", "input": input.display().to_string(), "output": output.display().to_string(),
                    "format": format, "points": n, "skipped_non_finite": table.skipped, "graph": config.kind.to_string(),
                    "sigma_rule": config.sigma.to_string(), "sigma": sigma, "device": engine.describe(),
                    "seconds": { "read": t_read, "graph": t_graph, "filter": t_filter, "write": t_write } });
        if !quantised.is_null() {
            v["quantisation"] = quantised;
        }
        println!("{v}");
    } else if !quiet {
        println!(
            "{n} points denoised (low-pass (I + D^-1 W) / 2; graph {} (sigma {sigma}), device {}); read {t_read:.2} s, graph {t_graph:.2} s, filter {t_filter:.2} s, write {t_write:.2} s -> {}",
            config.kind,
            engine.describe(),
            output.display()
        );
    }
    Ok(())
}
