//! `resample` and `score`: read, resample through the library's [`Pipeline`] (one filter or a
//! bank), write the chosen points with their attributes and the added columns, print the
//! summary. Nested `--ratios` outputs are prefixes of one progressive sample.

use crate::args::{
    graph_config, graph_for, AttributeArg, FilterArgs, FilterSpec, GraphArgs, IoArgs, OutputFormat, Preset, RatioArg,
    TileArgs,
};
use crate::files::{check_output, open_engine, output_format, read_table, write_output};
use crate::progress::Stage;
use crate::usage::{usage_bail, usage_ensure};
use anyhow::Result;
use pcresample::filter::{Attribute, Filter};
use pcresample::io::Table;
use pcresample::{Config, GraphKind, Output, Pipeline, PointCloud, Sample, SamplerKind, Size};
use std::path::{Path, PathBuf};
use std::time::Instant;
use summary::{AttributeSummary, Seconds, Summary, Written};

mod bank;
pub(crate) mod budget;
mod summary;
pub(crate) mod tiled;

/// What `resample` and `score` were asked to do.
pub(crate) struct Job {
    pub(crate) input: PathBuf,
    pub(crate) output: PathBuf,
    pub(crate) filter: FilterSpec,
    pub(crate) ratio: Option<f64>,
    /// `--ratios`, as given (empty when not given).
    pub(crate) ratios: Vec<RatioArg>,
    pub(crate) count: Option<usize>,
    /// `--sampler` when given (default blue-noise; distinct with `--ratios`).
    pub(crate) sampler: Option<SamplerKind>,
    /// `--uniform-floor` when given (default: the sampler's).
    pub(crate) uniform_floor: Option<f32>,
    pub(crate) seed: u64,
    pub(crate) preset: Option<Preset>,
    pub(crate) attributes: Option<Vec<AttributeArg>>,
    pub(crate) c: Option<f32>,
    /// `--tile-points` and `--memory`.
    pub(crate) tiling: TileArgs,
}

impl Job {
    /// `score`: every point scored, nothing drawn.
    pub(crate) fn score(input: PathBuf, output: PathBuf, filter: FilterArgs, tiling: TileArgs) -> Self {
        Self {
            input,
            output,
            filter: filter.spec(),
            ratio: Some(1.0),
            ratios: Vec::new(),
            count: None,
            sampler: None,
            uniform_floor: None,
            seed: 0,
            preset: None,
            attributes: filter.attributes,
            c: filter.c,
            tiling,
        }
    }

    /// The sampler asked for: blue-noise by default, distinct (the progressive sampler
    /// whose prefixes are samples) with `--ratios`.
    fn sampler_kind(&self) -> SamplerKind {
        let default = if self.ratios.is_empty() {
            SamplerKind::default()
        } else {
            SamplerKind::Distinct
        };
        self.sampler.unwrap_or(default)
    }

    /// The floor asked for, else the sampler's default.
    fn floor(&self) -> f32 {
        self.uniform_floor.unwrap_or(self.sampler_kind().default_floor())
    }

    /// Every check of the arguments that needs no input: contradictions are usage errors
    /// before any work. `score_only`: the `score` command.
    pub(crate) fn check(&self, args: &GraphArgs, score_only: bool) -> Result<()> {
        let progressive = self.sampler_kind().is_progressive();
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
            usage_ensure!(self.uniform_floor.is_none(), "a filter bank takes no --uniform-floor");
            usage_ensure!(self.attributes.is_none(), "a filter bank takes no --attributes yet");
            usage_ensure!(
                self.c.is_none(),
                "a filter bank takes no --c (it scores geometry alone)"
            );
        }
        if let FilterSpec::One(f @ (Filter::Covariance { .. } | Filter::Pairwise)) = self.filter {
            usage_ensure!(
                self.attributes.is_none(),
                "--filter {f} scores geometry alone and takes no --attributes (high-pass, low-pass or a polynomial take them)"
            );
        }
        usage_ensure!(
            self.c.is_none() || self.attributes.is_some(),
            "--c weighs the coordinates against the attribute signals: give --attributes too"
        );
        if !score_only {
            usage_ensure!(
                self.uniform_floor.unwrap_or(0.0) == 0.0
                    || !matches!(self.sampler, Some(SamplerKind::Top | SamplerKind::Uniform)),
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

/// The `--attributes` signals, each checked against the table.
fn attributes(args: Option<&[AttributeArg]>, table: &Table, input: &Path) -> Result<Vec<Signal>> {
    let mut out = Vec::new();
    for AttributeArg { name, weight } in args.unwrap_or_default() {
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
        out.push((name.clone(), *weight, channels));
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

/// `resample` (and `score`, which keeps every point in input order).
pub(crate) fn resample_file(job: &Job, args: &GraphArgs, iox: &IoArgs, quiet: bool, score_only: bool) -> Result<()> {
    job.check(args, score_only)?;
    let files: Vec<PathBuf> = job.ratios.iter().map(|r| ratio_path(&job.output, &r.text)).collect();
    for file in files.iter().chain([&job.output]) {
        check_output(&job.input, file)?;
        crate::files::check_output_format(&job.input, file, iox)?;
    }
    if let Some(points) = tiled::tile_points(job, args)? {
        return if score_only {
            tiled::score_tiled(job, args, iox, quiet, points)
        } else {
            tiled::resample_tiled(job, args, iox, quiet, points)
        };
    }
    let engine = open_engine(args.device, quiet)?;
    let show = crate::progress::enabled(quiet);
    let t = Instant::now();
    let (table, cloud) = read_table(&job.input, iox, show)?;
    let format = output_format(&job.output, iox, &table)?;
    let read = Read {
        table: &table,
        cloud: &cloud,
        format,
        seconds: t.elapsed().as_secs_f64(),
    };
    let m = job.count_for(cloud.len());
    let config = job.config(args, m, score_only)?;
    if config.sampler.is_distinct() {
        usage_ensure!(
            m <= cloud.len(),
            "--count {m}: {} holds {} points, and a sample of distinct points holds at most that many",
            job.input.display(),
            cloud.len()
        );
    }
    let attrs = attributes(job.attributes.as_deref(), &table, &job.input)?;
    if !config.bands.is_empty() {
        return bank::bank_file(job, args, &engine, &read, config, quiet);
    }
    let signals: Vec<Attribute<'_>> = attrs
        .iter()
        .flat_map(|(_, w, channels)| channels.iter().map(|ch| Attribute { values: ch, weight: *w }))
        .collect();
    let progress = pcresample::io::Progress::watched();
    let pipeline = Pipeline::new(&engine, config.clone())?.with_progress(progress.clone());
    let r = crate::files::watched("computing", &progress, show, || pipeline.run_with(&cloud, &signals))?;
    let t = Instant::now();
    let stage = Stage::start("writing", None, show);
    let outputs = write_outputs(job, &read, &files, &r, score_only)?;
    stage.done();
    let summary = Summary {
        command: if score_only { "score" } else { "resample" },
        input: job.input.display().to_string(),
        output: job.output.display().to_string(),
        format,
        outputs,
        points_in: cloud.len(),
        points_out: if score_only {
            cloud.len()
        } else {
            r.sample.indices.len()
        },
        // `score` draws nothing: no sampler, seed or floor.
        draws: (!score_only).then_some(r.sample.draws),
        skipped_non_finite: table.skipped,
        graph: r.graph.to_string(),
        graph_rule: config.graph.kind.to_string(),
        sigma_rule: config.graph.sigma.to_string(),
        sigma: r.sigma,
        filter: config.filter.to_string(),
        sampler: (!score_only).then(|| config.sampler.to_string()),
        uniform_floor: (!score_only).then_some(config.uniform_floor),
        seed: (!score_only).then_some(config.seed),
        c: job.c.unwrap_or(1.0),
        attributes: attrs
            .iter()
            .map(|(name, weight, ch)| AttributeSummary {
                name: name.clone(),
                weight: *weight,
                channels: ch.len(),
            })
            .collect(),
        device: engine.describe(),
        seconds: Seconds {
            read: read.seconds,
            graph: r.seconds.graph,
            filter: r.seconds.filter,
            sample: r.seconds.sample,
            write: t.elapsed().as_secs_f64(),
        },
    };
    summary.print(args.json, quiet);
    Ok(())
}

impl Job {
    /// M: `--count`, else `--ratio`, else the largest of `--ratios`, else 5%.
    fn count_for(&self, n: usize) -> usize {
        let largest = self.ratios.iter().map(|r| r.value).reduce(f64::max);
        match (self.count, self.ratio, largest) {
            (Some(m), _, _) => m,
            (None, Some(r), _) | (None, None, Some(r)) => Size::Ratio(r).resolve(n),
            (None, None, None) => Config::default().size.resolve(n),
        }
    }

    /// The pipeline's configuration: the `reference` preset, a bank or one filter; `score`
    /// ranks every point (the top sampler).
    pub(crate) fn config(&self, args: &GraphArgs, m: usize, score_only: bool) -> Result<Config> {
        let mut config = match (self.preset, &self.filter) {
            (Some(Preset::Reference), _) => {
                let Some(GraphKind::Radius { radius, .. }) = args.graph else {
                    usage_bail!("--preset reference needs --graph radius:T (the radius in the cloud's units)");
                };
                // The preset fixes the graph's kind (a radius capped at 100), not its sigma.
                Config::reference(radius).sigma(args.sigma)
            }
            (None, FilterSpec::Bank(bands)) => Config {
                graph: graph_config(args),
                ..Config::default()
            }
            .bank(bands.clone()),
            (None, FilterSpec::One(f)) => Config {
                graph: graph_for(args, *f),
                ..Config::default()
            }
            .filter(*f)
            .sampler(self.sampler_kind())
            .uniform_floor(self.floor()),
        };
        config = config.count(m).seed(self.seed);
        if let Some(c) = self.c {
            config = config.c(c);
        }
        if score_only {
            config.sampler = SamplerKind::Top;
        }
        Ok(config)
    }
}

/// Writes the sample (every ratio's prefix with `--ratios`; every point for `score`), and
/// says what went where.
fn write_outputs(job: &Job, read: &Read, files: &[PathBuf], r: &Output, score_only: bool) -> Result<Vec<Written>> {
    let (table, format) = (read.table, read.format);
    let file = job.output.display().to_string();
    if score_only {
        let all = Sample::every_point(&r.scores);
        let extra = all.columns(&r.scores);
        write_output(&job.input, &job.output, format, table, &all.indices, &extra)?;
        return Ok(vec![Written {
            file,
            ratio: None,
            points: all.indices.len(),
        }]);
    }
    // Distinct, top and uniform samples are in rank order: the output says each point's rank.
    let progressive = job.sampler_kind().is_progressive();
    if job.ratios.is_empty() {
        let mut extra = r.sample.columns(&r.scores);
        if progressive {
            extra.push(pcresample::sample::rank_column(r.sample.indices.len()));
        }
        write_output(&job.input, &job.output, format, table, &r.sample.indices, &extra)?;
        return Ok(vec![Written {
            file,
            ratio: None,
            points: r.sample.indices.len(),
        }]);
    }
    // Each ratio is written to a staged file; only when all succeeded are they renamed into
    // place (a failure leaves existing files as they were).
    let counts: Vec<usize> = job
        .ratios
        .iter()
        .map(|q| Size::Ratio(q.value).resolve(read.cloud.len()))
        .collect();
    let written = crate::files::write_all_or_none(files, |k, staged| {
        let prefix = r.sample.prefix(counts[k]);
        let mut extra = prefix.columns(&r.scores);
        extra.push(pcresample::sample::rank_column(prefix.indices.len()));
        write_output(&job.input, staged, format, table, &prefix.indices, &extra)?;
        Ok(prefix.indices.len())
    })?;
    Ok(files
        .iter()
        .zip(&job.ratios)
        .zip(written)
        .map(|((file, ratio), points)| Written {
            file: file.display().to_string(),
            ratio: Some(ratio.value),
            points,
        })
        .collect())
}

/// The input as read: the table of every column, the cloud, the output format and the read
/// time.
pub(super) struct Read<'a> {
    pub(super) table: &'a Table,
    pub(super) cloud: &'a PointCloud,
    pub(super) format: OutputFormat,
    pub(super) seconds: f64,
}
