//! `resample` and `score`: read, resample through the library ([`Resampler`], or a filter
//! bank), write the chosen points with their attributes and the added columns, print the
//! summary. Nested `--ratios` outputs are prefixes of one progressive sample.

use crate::files::{check_output, graph_config, output_format, read_table, write_output, IoArgs};
use crate::progress::Stage;
use anyhow::{Context, Result};
use pcresample::filter::{reference_preset, Filter};
use pcresample::io::{self, ply_write, Column, Table};
use pcresample::pipeline::{resample_bank, Band, Resampled};
use pcresample::sample::{Sample, SamplerKind};
use pcresample::{Engine, GraphKind, PointCloud, Resampler, Sampler};
use serde_json::{json, Value};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// What `resample` and `score` were asked to do.
pub(crate) struct Job {
    pub(crate) input: PathBuf,
    pub(crate) output: PathBuf,
    pub(crate) filter: String,
    pub(crate) ratio: Option<f64>,
    pub(crate) ratios: Option<Vec<f64>>,
    pub(crate) count: Option<usize>,
    pub(crate) sampler: String,
    pub(crate) uniform_floor: f32,
    pub(crate) seed: u64,
    pub(crate) preset: Option<String>,
    pub(crate) attributes: Option<String>,
    pub(crate) c: Option<f32>,
}

/// An attribute signal: its name, weight and channels (rgb: three).
type Signal = (String, f32, Vec<Vec<f32>>);

/// `--attributes rgb:0.5,intensity:2`: (name, weight) pairs, checked against the table.
fn attributes(spec: Option<&str>, table: &Table, input: &Path) -> Result<Vec<Signal>> {
    let Some(spec) = spec else { return Ok(Vec::new()) };
    let mut out = Vec::new();
    for item in spec.split(',').filter(|s| !s.is_empty()) {
        let (name, w) = item.split_once(':').unwrap_or((item, "1"));
        let weight: f32 = w
            .parse()
            .ok()
            .filter(|w: &f32| w.is_finite())
            .with_context(|| format!("--attributes: bad weight `{w}` for `{name}` (NAME:WEIGHT)"))?;
        let channels = table.signal(name).with_context(|| {
            let have: Vec<&str> = table.columns.iter().map(|c| c.name.as_str()).collect();
            format!(
                "--attributes: {} has no attribute `{name}` (it has: {}{})",
                input.display(),
                if have.is_empty() {
                    "none".into()
                } else {
                    have.join(", ")
                },
                if table.rgb().is_some() { ", rgb" } else { "" }
            )
        })?;
        out.push((name.to_owned(), weight, channels));
    }
    Ok(out)
}

/// `OUT.ply` with ratio `0.05` -> `OUT-0.05.ply`.
pub(crate) fn ratio_path(output: &Path, ratio: f64) -> PathBuf {
    let stem = output
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let name = match output.extension() {
        Some(e) => format!("{stem}-{ratio}.{}", e.to_string_lossy()),
        None => format!("{stem}-{ratio}"),
    };
    output.with_file_name(name)
}

#[allow(
    clippy::cast_possible_truncation,
    clippy::cast_sign_loss,
    reason = "a positive count"
)]
fn count_of(n: usize, r: f64) -> Result<usize> {
    anyhow::ensure!(r > 0.0 && r <= 1.0, "ratio {r} must be in (0, 1]");
    Ok(((n as f64 * r).round() as usize).max(1))
}

/// A filter bank `bank:FILTER=SHARE,FILTER=SHARE,...` (filters may hold commas).
fn parse_bank(spec: &str) -> Result<Vec<Band>> {
    let mut bands = Vec::new();
    let mut pending = String::new();
    for token in spec.split(',') {
        if !pending.is_empty() {
            pending.push(',');
        }
        pending.push_str(token);
        if let Some((f, share)) = pending.rsplit_once('=') {
            let filter: Filter = f.trim().parse()?;
            let share: f32 = share
                .trim()
                .parse()
                .with_context(|| format!("bank: bad share `{share}` for `{f}`"))?;
            bands.push(Band { filter, share });
            pending.clear();
        }
    }
    anyhow::ensure!(
        pending.is_empty() && !bands.is_empty(),
        "bank: expected bank:FILTER=SHARE,FILTER=SHARE,... (e.g. bank:high-pass=0.7,low-pass=0.3)"
    );
    Ok(bands)
}

/// `resample` (and `score`, which keeps every point in input order).
pub(crate) fn resample_file(
    job: &Job,
    args: &crate::cli::GraphArgs,
    iox: &IoArgs,
    quiet: bool,
    score_only: bool,
) -> Result<()> {
    check_output(&job.input, &job.output)?;
    let engine = crate::cli::open_engine(args.device, quiet)?;
    let show = crate::progress::enabled(quiet);
    let t = Instant::now();
    let (table, cloud) = read_table(&job.input, iox, show)?;
    let format = output_format(&job.output, iox, &table)?;
    let t_read = t.elapsed().as_secs_f64();
    let n = cloud.len();
    let ratios = job.ratios.clone().unwrap_or_default();
    let m = match (job.count, job.ratio, ratios.iter().copied().reduce(f64::max)) {
        (Some(m), _, _) => m,
        (None, Some(r), _) | (None, None, Some(r)) => count_of(n, r)?,
        (None, None, None) => count_of(n, 0.05)?,
    };
    // Every ratio's count and file are checked before any work.
    let files: Vec<PathBuf> = ratios.iter().map(|&r| ratio_path(&job.output, r)).collect();
    let mut counts = Vec::with_capacity(ratios.len());
    for (&ratio, file) in ratios.iter().zip(&files) {
        check_output(&job.input, file)?;
        counts.push(count_of(n, ratio)?);
    }
    let attrs = attributes(job.attributes.as_deref(), &table, &job.input)?;
    if let Some(bank) = job.filter.strip_prefix("bank:") {
        anyhow::ensure!(
            !score_only && ratios.is_empty(),
            "a filter bank works with `resample` and one --ratio or --count"
        );
        anyhow::ensure!(attrs.is_empty(), "a filter bank takes no --attributes yet");
        return bank_file(
            job,
            args,
            &engine,
            (&table, &cloud),
            parse_bank(bank)?,
            m,
            format,
            t_read,
            quiet,
        );
    }
    let mut config = match job.preset.as_deref() {
        Some("reference") => {
            let Some(GraphKind::Radius { radius, .. }) = args.graph else {
                anyhow::bail!("--preset reference needs --graph radius:T (the radius in the cloud's units)");
            };
            // The preset fixes the graph's kind (a radius capped at 100), not its sigma.
            let mut preset = reference_preset(radius, m, job.seed);
            preset.graph.sigma = args.sigma;
            preset
        }
        Some(other) => anyhow::bail!("unknown preset `{other}` (only `reference`)"),
        None => pcresample::pipeline::ResampleConfig {
            graph: graph_config(args),
            filter: job.filter.parse::<Filter>()?,
            request: pcresample::sample::SampleRequest {
                uniform_floor: job.uniform_floor,
                ..pcresample::sample::SampleRequest::new(job.sampler.parse::<SamplerKind>()?, m, job.seed)
            },
        },
    };
    if !ratios.is_empty() {
        anyhow::ensure!(
            matches!(
                config.request.kind,
                SamplerKind::Distinct | SamplerKind::Top | SamplerKind::Uniform
            ),
            "--ratios needs a progressive sampler (distinct, top or uniform): each output is a prefix of one sample"
        );
    }
    if score_only {
        config.request.kind = SamplerKind::Top;
    }
    // Distinct, top and uniform samples are in rank order: the output says each point's rank.
    let progressive = matches!(
        config.request.kind,
        SamplerKind::Distinct | SamplerKind::Top | SamplerKind::Uniform
    );
    let mut builder = Resampler::new(&engine)
        .graph(config.graph.kind)
        .sigma(config.graph.sigma)
        .filter(config.filter)
        .uniform_floor(config.request.uniform_floor);
    for (_, w, channels) in &attrs {
        for ch in channels {
            builder = builder.attribute(ch, *w);
        }
    }
    if let Some(c) = job.c {
        builder = builder.c(c);
    }
    let sampler = Sampler {
        kind: config.request.kind,
        count: config.request.count,
    };
    let stage = Stage::start("graph, filter and sample", None, show);
    let r = builder.sample(&cloud, sampler, config.request.seed)?;
    stage.done();
    let t = Instant::now();
    let stage = Stage::start("writing", None, show);
    let mut outputs = Vec::new();
    if score_only {
        let all = score_all(&r.scores);
        let keep = all.indices.clone();
        write_output(
            &job.input,
            &job.output,
            format,
            &table,
            &keep,
            &ply_write::sample_columns(&all, &r.scores),
        )?;
        outputs.push(json!({ "file": job.output.display().to_string(), "points": n }));
    } else if ratios.is_empty() {
        let mut extra = ply_write::sample_columns(&r.sample, &r.scores);
        if progressive {
            extra.push(ply_write::rank_column(r.sample.indices.len()));
        }
        write_output(&job.input, &job.output, format, &table, &r.sample.indices, &extra)?;
        outputs.push(json!({ "file": job.output.display().to_string(), "points": r.sample.indices.len() }));
    } else {
        // Each ratio is written to a staged file; only when all succeeded are they renamed
        // into place (a failure leaves existing files as they were).
        let written = crate::files::write_all_or_none(&files, |k, staged| {
            let prefix = prefix_sample(&r.sample, counts[k]);
            let mut extra = ply_write::sample_columns(&prefix, &r.scores);
            extra.push(ply_write::rank_column(prefix.indices.len()));
            write_output(&job.input, staged, format, &table, &prefix.indices, &extra)?;
            Ok(prefix.indices.len())
        })?;
        for ((file, ratio), m) in files.iter().zip(&ratios).zip(written) {
            outputs.push(json!({ "file": file.display().to_string(), "ratio": ratio, "points": m }));
        }
    }
    stage.done();
    let t_write = t.elapsed().as_secs_f64();
    let attr_json: Vec<Value> = attrs
        .iter()
        .map(|(name, w, ch)| json!({ "name": name, "weight": w, "channels": ch.len() }))
        .collect();
    let points_out: usize = if score_only { n } else { r.sample.indices.len() };
    let summary = json!({
        "command": if score_only { "score" } else { "resample" },
        "input": job.input.display().to_string(), "output": job.output.display().to_string(), "format": format,
        "outputs": outputs, "points_in": n, "points_out": points_out, "draws": r.sample.draws,
        "skipped_non_finite": table.skipped,
        "graph": config.graph.kind.to_string(), "sigma_rule": config.graph.sigma.to_string(), "sigma": r.sigma,
        "filter": config.filter.to_string(), "sampler": config.request.kind.to_string(),
        "uniform_floor": config.request.uniform_floor, "seed": config.request.seed, "c": job.c.unwrap_or(1.0),
        "attributes": attr_json, "device": engine.describe(),
        "seconds": { "read": t_read, "graph": r.seconds.graph, "filter": r.seconds.filter,
                     "sample": r.seconds.sample, "write": t_write },
    });
    print_summary(&summary, &r, args.json, quiet);
    Ok(())
}

fn print_summary(v: &Value, r: &Resampled, json_out: bool, quiet: bool) {
    if json_out {
        println!("{v}");
    } else if !quiet {
        let files: Vec<&str> = v["outputs"]
            .as_array()
            .map(|a| a.iter().filter_map(|o| o["file"].as_str()).collect())
            .unwrap_or_default();
        println!(
            "{} in, {} out, graph {} (sigma {}), filter {}, sampler {}, seed {}, device {}; read {:.2} s, graph {:.2} s, filter {:.2} s, sample {:.2} s, write {:.2} s -> {}",
            v["points_in"],
            v["points_out"],
            v["graph"].as_str().unwrap_or(""),
            r.sigma,
            v["filter"].as_str().unwrap_or(""),
            v["sampler"].as_str().unwrap_or(""),
            v["seed"],
            v["device"].as_str().unwrap_or(""),
            v["seconds"]["read"].as_f64().unwrap_or(0.0),
            r.seconds.graph,
            r.seconds.filter,
            r.seconds.sample,
            v["seconds"]["write"].as_f64().unwrap_or(0.0),
            files.join(", ")
        );
    }
}

/// Every point in input order, with its probability and weight for the whole cloud.
fn score_all(scores: &[f32]) -> Sample {
    let n = scores.len();
    let pi = pcresample::filter::distribution(scores);
    #[allow(clippy::cast_possible_truncation, reason = "weights in f32")]
    let weight = pi
        .iter()
        .map(|&p| {
            if p > 0.0 {
                (1.0 / (n as f64 * f64::from(p))) as f32
            } else {
                0.0
            }
        })
        .collect();
    Sample {
        indices: (0..u32::try_from(n).unwrap_or(u32::MAX)).collect(),
        multiplicity: vec![1; n],
        weight,
        probability: pi,
        draws: n,
    }
}

/// The first `m` points of a progressive sample, reweighted 1/(m π_i).
fn prefix_sample(s: &Sample, m: usize) -> Sample {
    let m = m.min(s.indices.len());
    #[allow(clippy::cast_possible_truncation, reason = "weights in f32")]
    let weight = s.probability[..m]
        .iter()
        .map(|&p| {
            if p > 0.0 {
                (1.0 / (m as f64 * f64::from(p))) as f32
            } else {
                0.0
            }
        })
        .collect();
    Sample {
        indices: s.indices[..m].to_vec(),
        multiplicity: s.multiplicity[..m].to_vec(),
        probability: s.probability[..m].to_vec(),
        weight,
        draws: m,
    }
}

#[allow(clippy::too_many_arguments, reason = "the resample job's parts")]
fn bank_file(
    job: &Job,
    args: &crate::cli::GraphArgs,
    engine: &Engine,
    (table, cloud): (&Table, &PointCloud),
    bands: Vec<Band>,
    m: usize,
    format: &str,
    t_read: f64,
    quiet: bool,
) -> Result<()> {
    let graph = graph_config(args);
    let t = Instant::now();
    let stage = Stage::start("filter bank", None, crate::progress::enabled(quiet));
    let b = resample_bank(engine, cloud, &graph, &bands, m, job.seed)?;
    stage.done();
    let t_run = t.elapsed().as_secs_f64();
    let t = Instant::now();
    let mut index = Column::with_capacity("index", io::ScalarType::U32, b.indices.len());
    for i in &b.indices {
        index.data.extend_from_slice(&i.to_le_bytes());
    }
    let extra = [ply_write::u8_column("band", &b.band), index];
    write_output(&job.input, &job.output, format, table, &b.indices, &extra)?;
    let t_write = t.elapsed().as_secs_f64();
    let per_band: Vec<Value> = bands
        .iter()
        .enumerate()
        .map(|(k, band)| {
            json!({ "filter": band.filter.to_string(), "share": band.share,
                    "points": b.band.iter().filter(|&&x| usize::from(x) == k).count() })
        })
        .collect();
    let v = json!({
        "command": "resample", "input": job.input.display().to_string(), "output": job.output.display().to_string(),
        "format": format, "points_in": cloud.len(), "points_out": b.indices.len(), "skipped_non_finite": table.skipped,
        "graph": graph.kind.to_string(), "sigma_rule": graph.sigma.to_string(), "sigma": b.sigma,
        "filter": "bank", "bands": per_band, "sampler": "distinct", "seed": job.seed, "device": engine.describe(),
        "seconds": { "read": t_read, "graph_filter_sample": t_run, "write": t_write },
    });
    if args.json {
        println!("{v}");
    } else if !quiet {
        println!(
            "{} in, {} out, graph {} (sigma {}), filter bank {}, sampler distinct, seed {}, device {}; read {t_read:.2} s, bank {t_run:.2} s, write {t_write:.2} s -> {}",
            cloud.len(),
            b.indices.len(),
            graph.kind,
            b.sigma,
            job.filter.trim_start_matches("bank:"),
            job.seed,
            engine.describe(),
            job.output.display()
        );
    }
    Ok(())
}
