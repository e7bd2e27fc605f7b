//! `resample` and `score`: read, resample through the library ([`Resampler`], or a filter
//! bank), write the chosen points with their attributes and the added columns, print the
//! summary. Nested `--ratios` outputs are prefixes of one progressive sample.

use crate::args::{graph_config, FilterSpec, GraphArgs, IoArgs, Preset, RatioArg};
use crate::files::{check_output, open_engine, output_format, read_table, write_output};
use crate::progress::Stage;
use crate::usage::{usage_bail, usage_ensure};
use anyhow::Result;
use pcresample::filter::reference_preset;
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
    pub(crate) filter: FilterSpec,
    pub(crate) ratio: Option<f64>,
    /// `--ratios`, as given (empty when not given).
    pub(crate) ratios: Vec<RatioArg>,
    pub(crate) count: Option<usize>,
    /// `--sampler` when given (default distinct).
    pub(crate) sampler: Option<SamplerKind>,
    pub(crate) uniform_floor: f32,
    pub(crate) seed: u64,
    pub(crate) preset: Option<Preset>,
    pub(crate) attributes: Option<String>,
    pub(crate) c: Option<f32>,
}

impl Job {
    /// The sampler asked for (distinct by default).
    fn sampler_kind(&self) -> SamplerKind {
        self.sampler.unwrap_or_default()
    }

    /// Every check of the arguments that needs no input: contradictions are usage errors
    /// before any work. `score_only`: the `score` command.
    fn check(&self, args: &GraphArgs, score_only: bool) -> Result<()> {
        let progressive = matches!(
            self.sampler_kind(),
            SamplerKind::Distinct | SamplerKind::Top | SamplerKind::Uniform
        );
        for (k, r) in self.ratios.iter().enumerate() {
            if let Some(same) = self.ratios[..k].iter().find(|q| q.value == r.value) {
                usage_bail!(
                    "--ratios: `{}` and `{}` are the same ratio (each ratio writes its own file)",
                    same.text,
                    r.text
                );
            }
        }
        usage_ensure!(
            self.ratios.is_empty() || progressive,
            "--ratios needs a progressive sampler (distinct, top or uniform): each output is a prefix of one sample"
        );
        if let FilterSpec::Bank(_) = self.filter {
            usage_ensure!(!score_only, "score takes one filter, not a bank");
            usage_ensure!(
                self.sampler.is_none(),
                "a filter bank draws each band by the distinct sampler: --sampler is not honoured with --filter bank:"
            );
            usage_ensure!(
                self.ratios.is_empty(),
                "a filter bank takes one --ratio or --count, not --ratios"
            );
            usage_ensure!(self.uniform_floor == 0.0, "a filter bank takes no --uniform-floor");
            usage_ensure!(self.attributes.is_none(), "a filter bank takes no --attributes yet");
            usage_ensure!(
                self.c.is_none(),
                "a filter bank takes no --c (it scores geometry alone)"
            );
        }
        usage_ensure!(
            self.c.is_none() || self.attributes.is_some(),
            "--c weighs the coordinates against the attribute signals: give --attributes too"
        );
        if !score_only {
            usage_ensure!(
                self.uniform_floor == 0.0 || !matches!(self.sampler, Some(SamplerKind::Top | SamplerKind::Uniform)),
                "--uniform-floor mixes the uniform distribution into pi: `top` ranks the scores and `uniform` ignores them, so neither uses it"
            );
        }
        if self.preset == Some(Preset::Reference) {
            usage_ensure!(
                matches!(args.graph, Some(GraphKind::Radius { .. })),
                "--preset reference needs --graph radius:T (the radius in the cloud's units)"
            );
        }
        Ok(())
    }
}

/// An attribute signal: its name, weight and channels (rgb: three).
type Signal = (String, f32, Vec<Vec<f32>>);

/// `--attributes rgb:0.5,intensity:2`: (name, weight) pairs, checked against the table.
fn attributes(spec: Option<&str>, table: &Table, input: &Path) -> Result<Vec<Signal>> {
    let Some(spec) = spec else { return Ok(Vec::new()) };
    let mut out = Vec::new();
    for item in spec.split(',').filter(|s| !s.is_empty()) {
        let (name, w) = item.split_once(':').unwrap_or((item, "1"));
        let weight: f32 =
            w.parse().ok().filter(|w: &f32| w.is_finite()).ok_or_else(|| {
                crate::usage::Usage(format!("--attributes: bad weight `{w}` for `{name}` (NAME:WEIGHT)"))
            })?;
        let channels = table.signal(name).ok_or_else(|| {
            let have: Vec<&str> = table.columns.iter().map(|c| c.name.as_str()).collect();
            crate::usage::Usage(format!(
                "--attributes: {} has no attribute `{name}` (it has: {}{})",
                input.display(),
                if have.is_empty() {
                    "none".into()
                } else {
                    have.join(", ")
                },
                if table.rgb().is_some() { ", rgb" } else { "" }
            ))
        })?;
        out.push((name.to_owned(), weight, channels));
    }
    Ok(out)
}

/// `OUT.ply` with ratio `0.05` -> `OUT-0.05.ply` (the ratio as given).
pub(crate) fn ratio_path(output: &Path, ratio: &str) -> PathBuf {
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
fn count_of(n: usize, r: f64) -> usize {
    ((n as f64 * r).round() as usize).max(1)
}

/// `resample` (and `score`, which keeps every point in input order).
pub(crate) fn resample_file(job: &Job, args: &GraphArgs, iox: &IoArgs, quiet: bool, score_only: bool) -> Result<()> {
    job.check(args, score_only)?;
    let files: Vec<PathBuf> = job.ratios.iter().map(|r| ratio_path(&job.output, &r.text)).collect();
    for file in files.iter().chain([&job.output]) {
        check_output(&job.input, file)?;
        crate::files::check_output_format(&job.input, file, iox)?;
    }
    let engine = open_engine(args.device, quiet)?;
    let show = crate::progress::enabled(quiet);
    let t = Instant::now();
    let (table, cloud) = read_table(&job.input, iox, show)?;
    let format = output_format(&job.output, iox, &table)?;
    let t_read = t.elapsed().as_secs_f64();
    let n = cloud.len();
    let largest = job.ratios.iter().map(|r| r.value).reduce(f64::max);
    let m = match (job.count, job.ratio, largest) {
        (Some(m), _, _) => m,
        (None, Some(r), _) | (None, None, Some(r)) => count_of(n, r),
        (None, None, None) => count_of(n, 0.05),
    };
    let counts: Vec<usize> = job.ratios.iter().map(|r| count_of(n, r.value)).collect();
    let kind = if job.preset.is_some() {
        SamplerKind::Distinct
    } else {
        job.sampler_kind()
    };
    if matches!(kind, SamplerKind::Distinct | SamplerKind::Top | SamplerKind::Uniform)
        || matches!(job.filter, FilterSpec::Bank(_))
    {
        usage_ensure!(
            m <= n,
            "--count {m}: {} holds {n} points, and a sample of distinct points holds at most that many",
            job.input.display()
        );
    }
    let attrs = attributes(job.attributes.as_deref(), &table, &job.input)?;
    let filter = match &job.filter {
        FilterSpec::Bank(bands) => {
            let read = Read {
                table: &table,
                cloud: &cloud,
                format,
                seconds: t_read,
            };
            return bank_file(job, args, &engine, &read, bands.clone(), m, quiet);
        }
        FilterSpec::One(f) => *f,
    };
    let mut config = match job.preset {
        Some(Preset::Reference) => {
            let Some(GraphKind::Radius { radius, .. }) = args.graph else {
                usage_bail!("--preset reference needs --graph radius:T (the radius in the cloud's units)");
            };
            // The preset fixes the graph's kind (a radius capped at 100), not its sigma.
            let mut preset = reference_preset(radius, m, job.seed);
            preset.graph.sigma = args.sigma;
            preset
        }
        None => pcresample::pipeline::ResampleConfig {
            graph: graph_config(args),
            filter,
            request: pcresample::sample::SampleRequest {
                uniform_floor: job.uniform_floor,
                ..pcresample::sample::SampleRequest::new(kind, m, job.seed)
            },
        },
    };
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
        let all = Sample::every_point(&r.scores);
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
    } else if job.ratios.is_empty() {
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
            let prefix = r.sample.prefix(counts[k]);
            let mut extra = ply_write::sample_columns(&prefix, &r.scores);
            extra.push(ply_write::rank_column(prefix.indices.len()));
            write_output(&job.input, staged, format, &table, &prefix.indices, &extra)?;
            Ok(prefix.indices.len())
        })?;
        for ((file, ratio), m) in files.iter().zip(&job.ratios).zip(written) {
            outputs.push(json!({ "file": file.display().to_string(), "ratio": ratio.value, "points": m }));
        }
    }
    stage.done();
    let t_write = t.elapsed().as_secs_f64();
    let attr_json: Vec<Value> = attrs
        .iter()
        .map(|(name, w, ch)| json!({ "name": name, "weight": w, "channels": ch.len() }))
        .collect();
    let points_out: usize = if score_only { n } else { r.sample.indices.len() };
    let mut summary = json!({
        "command": if score_only { "score" } else { "resample" },
        "input": job.input.display().to_string(), "output": job.output.display().to_string(), "format": format,
        "outputs": outputs, "points_in": n, "points_out": points_out, "draws": r.sample.draws,
        "skipped_non_finite": table.skipped,
        "graph": config.graph.kind.to_string(), "sigma_rule": config.graph.sigma.to_string(), "sigma": r.sigma,
        "filter": config.filter.to_string(),
        // `score` draws nothing: no sampler, seed or floor.
        "sampler": config.request.kind.to_string(),
        "uniform_floor": config.request.uniform_floor, "seed": config.request.seed, "c": job.c.unwrap_or(1.0),
        "attributes": attr_json, "device": engine.describe(),
        "seconds": { "read": t_read, "graph": r.seconds.graph, "filter": r.seconds.filter,
                     "sample": r.seconds.sample, "write": t_write },
    });
    if score_only {
        // Every point is kept in input order: no sampler, seed or draw took part.
        if let Some(o) = summary.as_object_mut() {
            for key in ["sampler", "seed", "uniform_floor", "draws"] {
                o.remove(key);
            }
        }
    }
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
        let sampled = match v["sampler"].as_str() {
            Some(kind) => format!("{} out, sampler {kind}, seed {}", v["points_out"], v["seed"]),
            None => format!("{} scored", v["points_out"]),
        };
        println!(
            "{} in, {sampled}, graph {} (sigma {}), filter {}, device {}; read {:.2} s, graph {:.2} s, filter {:.2} s, sample {:.2} s, write {:.2} s -> {}",
            v["points_in"],
            v["graph"].as_str().unwrap_or(""),
            r.sigma,
            v["filter"].as_str().unwrap_or(""),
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

/// The input as read: the table of every column, the cloud, the output format and the read
/// time.
struct Read<'a> {
    table: &'a Table,
    cloud: &'a PointCloud,
    format: &'a str,
    seconds: f64,
}

fn bank_file(
    job: &Job,
    args: &GraphArgs,
    engine: &Engine,
    read: &Read,
    bands: Vec<Band>,
    m: usize,
    quiet: bool,
) -> Result<()> {
    let (table, cloud, format, t_read) = (read.table, read.cloud, read.format, read.seconds);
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
            bands
                .iter()
                .map(|b| format!("{}={}", b.filter, b.share))
                .collect::<Vec<_>>()
                .join(","),
            job.seed,
            engine.describe(),
            job.output.display()
        );
    }
    Ok(())
}
