//! Background work: loading a file (or generating the demo city) and recomputing scores and
//! samples, each on its own thread so the UI never blocks. Results come back over a channel
//! tagged with the job number; stale ones are dropped by the app.
//!
//! A recompute runs core's pipeline on the engine the viewer opened (the GPU context built
//! on eframe's own device, or the CPU path): graph, filter scores and the chosen sampler
//! (or a filter bank), then a uniform sample of the same M (for the side-by-side view) and
//! the level-of-detail order (a distinct sample of the score distribution with a uniform
//! floor, whose every prefix is itself a valid sample). On the GPU engine core also leaves
//! the scores and every sample's indices on the device ([`OnGpu`]) and the renderer binds
//! those buffers; the host copies serve the histogram, the legend and the export. On the
//! CPU path (and for a filter bank) the app uploads them once per recompute.

use crate::attributes::{AttrSignals, Weights};
use crate::figures::{Figures, ReferenceCell};
use glam::Vec3;
use pcresample_core::filter::Filter;
use pcresample_core::generate::{generate, Scene};
use pcresample_core::gpu::buffers::Slice;
use pcresample_core::io::{self, Format, ReadOptions, Table};
use pcresample_core::pipeline::OnGpu;
use pcresample_core::sample::{sample_cpu, sample_gpu_resident, Sample, SampleRequest, SamplerKind};
use pcresample_core::{Band, Config, Engine, GraphConfig, GraphKind, Pipeline, PointCloud};
use std::path::PathBuf;
use std::sync::mpsc::Sender;
use std::time::Instant;

/// Largest level-of-detail order (points drawn while moving never exceed it).
pub const LOD_MAX: u32 = 1_000_000;
/// Uniform share mixed into the LOD distribution, so flat regions stay visible.
pub const LOD_FLOOR: f32 = 0.5;

/// Where a cloud comes from.
#[derive(Debug, Clone, PartialEq)]
pub enum Source {
    /// The built-in city block with this many points.
    Demo(usize),
    /// A file (any format core reads).
    File(PathBuf),
}

/// A loaded cloud.
pub struct LoadedCloud {
    /// A short name for the title.
    pub name: String,
    /// The input as read: its own coordinates and every attribute (what an export writes);
    /// the demo's has coordinates only.
    pub table: Table,
    /// Colour packed RGBA8 for the renderer, when the file has colour or intensity.
    pub rgb: Option<Vec<u32>>,
    /// What `rgb` shows: `"rgb"` or `"intensity"` (grey).
    pub rgb_from: &'static str,
    /// Colour and intensity as filter signals.
    pub signals: std::sync::Arc<AttrSignals>,
    /// Recentred f32 coordinates (what is drawn and computed on).
    pub cloud: std::sync::Arc<PointCloud>,
    /// Bounding box of the recentred coordinates.
    pub bounds: (Vec3, Vec3),
    /// Seconds spent reading.
    pub seconds: f64,
    /// The reference geometry of the eval figures, computed on first use.
    pub reference: ReferenceCell,
}

/// How the sample is drawn.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SampleMode {
    /// One filter and a sampler.
    Single(SamplerKind),
    /// A filter bank: the filter with `share` of M, the low-pass filter with the rest.
    Bank {
        /// Share of the main filter, 0 to 1.
        share: f32,
    },
}

/// Everything a recompute needs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Params {
    /// The graph.
    pub graph: GraphConfig,
    /// The filter.
    pub filter: Filter,
    /// Sampler or bank.
    pub mode: SampleMode,
    /// M / N.
    pub ratio: f32,
    /// Seed of every random number.
    pub seed: u64,
    /// Uniform floor of the sampler.
    pub floor: f32,
    /// Attribute weights (single filter only; a filter bank scores geometry alone).
    pub weights: Weights,
}

/// What a recompute produces.
pub struct Computed {
    /// Every point's score.
    pub scores: Vec<f32>,
    /// The graph-based sample.
    pub sample: Sample,
    /// Band of each sample point (filter bank only).
    pub bands: Option<Vec<u8>>,
    /// A uniform sample of the same size (empty until the extras arrive).
    pub uniform: Vec<u32>,
    /// Level-of-detail order: a progressive distinct sample (empty until the extras arrive).
    pub lod: Vec<u32>,
    /// Named stage times in seconds.
    pub stages: Vec<(&'static str, f64)>,
    /// The graph's sigma.
    pub sigma: f32,
    /// The graph used (`auto` resolved to its k).
    pub graph: GraphKind,
    /// Seconds from the recompute's start until its scores and sample were shown.
    pub shown_after: f64,
    /// The scores and the sample's indices on the compute device (GPU engine, one filter).
    pub gpu: Option<OnGpu>,
    /// Eval figures of the sample and of the uniform one (with the extras; none for a
    /// cloud past [`crate::figures::MAX_POINTS`]), or why they could not be measured.
    pub figures: Option<Result<Figures, String>>,
}

/// A message from a worker.
pub enum Message {
    /// A recompute's extras finished (after its [`Message::Computed`]).
    Extras(u64, Result<Extras, String>),
    /// A stage started (job, stage name).
    Stage(u64, &'static str),
    /// A load finished.
    Loaded(u64, Result<LoadedCloud, String>),
    /// A recompute finished.
    Computed(u64, Result<Computed, String>),
}

/// Reads or generates a cloud.
pub fn load(source: &Source) -> Result<LoadedCloud, String> {
    load_with(source, &io::Progress::default())
}

/// [`load`], reporting how far the reader has come to `progress`.
pub fn load_with(source: &Source, progress: &io::Progress) -> Result<LoadedCloud, String> {
    let t = Instant::now();
    let (name, table) = match source {
        Source::Demo(n) => (
            format!("demo city ({n} points)"),
            Table {
                xyz: generate(Scene::City, *n, 1),
                columns: Vec::new(),
                format: Format::Ply,
                skipped: 0,
            },
        ),
        Source::File(path) => {
            let options = ReadOptions {
                progress: progress.clone(),
                ..ReadOptions::default()
            };
            let table = io::read(path, &options).map_err(|e| e.to_string())?;
            let name = path
                .file_name()
                .map_or_else(|| path.display().to_string(), |f| f.to_string_lossy().into_owned());
            (name, table)
        }
    };
    let world = &table.xyz;
    if world.is_empty() {
        return Err(format!("{name}: no points"));
    }
    if u32::try_from(world.len()).is_err() {
        return Err(format!(
            "{name}: {} points, the viewer draws at most 2^32 - 1",
            world.len()
        ));
    }
    let cloud = PointCloud::from_f64(world).map_err(|e| format!("{name}: {e}"))?;
    let (rgb, rgb_from) = crate::attributes::table_rgb(&table).map_or((None, "rgb"), |(c, f)| (Some(c), f));
    let signals = std::sync::Arc::new(AttrSignals::of(&table));
    let (mut lo, mut hi) = (Vec3::splat(f32::MAX), Vec3::splat(f32::MIN));
    for p in cloud.positions() {
        lo = lo.min(Vec3::from(*p));
        hi = hi.max(Vec3::from(*p));
    }
    Ok(LoadedCloud {
        name,
        table,
        rgb,
        rgb_from,
        signals,
        cloud: std::sync::Arc::new(cloud),
        bounds: (lo, hi),
        seconds: t.elapsed().as_secs_f64(),
        reference: ReferenceCell::default(),
    })
}

/// M for a ratio of N points (at least 1, at most N).
pub fn sample_size(n: usize, ratio: f32) -> usize {
    #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss, reason = "a count below N")]
    let m = (n as f64 * f64::from(ratio)).round() as usize;
    m.clamp(1, n.max(1))
}

/// Draws on `engine`; on the GPU the indices also stay there, and `device` (when given)
/// holds the weights already.
fn draw(
    engine: &Engine,
    device: Option<&OnGpu>,
    weights: &[f32],
    req: &SampleRequest,
) -> Result<(Sample, Option<Slice>), String> {
    match engine.gpu() {
        Some(ctx) => sample_gpu_resident(ctx, device.map(|g| &g.scores), weights, req).map(|(s, i)| (s, Some(i))),
        None => sample_cpu(weights, req).map(|s| (s, None)),
    }
    .map_err(|e| e.to_string())
}

/// Runs one recompute with the cloud's attribute signals, reporting each stage as it starts.
pub fn compute(
    engine: &Engine,
    cloud: &PointCloud,
    attrs: &AttrSignals,
    p: &Params,
    job: u64,
    tx: &Sender<Message>,
) -> Result<Computed, String> {
    let n = cloud.len();
    let m = sample_size(n, p.ratio);
    let stage = |s| {
        let _ = tx.send(Message::Stage(job, s));
    };
    let mut stages = Vec::new();
    stage("graph, filter and sample");
    let base = Config {
        graph: p.graph,
        ..Config::default()
    }
    .count(m)
    .seed(p.seed);
    let r = match p.mode {
        SampleMode::Single(kind) => {
            let config = base
                .filter(p.filter)
                .sampler(kind)
                .uniform_floor(p.floor)
                .keep_on_gpu(true);
            let signals = attrs.with(p.weights);
            Pipeline::new(engine, config)
                .and_then(|pipe| pipe.run_with(cloud, &signals.attributes))
                .map_err(|e| e.to_string())?
        }
        SampleMode::Bank { share } => {
            stage("filter bank");
            let share = share.clamp(0.0, 1.0);
            let bands = vec![
                Band {
                    filter: p.filter,
                    share,
                },
                Band {
                    filter: Filter::LowPass,
                    share: 1.0 - share,
                },
            ];
            Pipeline::new(engine, base.bank(bands))
                .and_then(|pipe| pipe.run(cloud))
                .map_err(|e| e.to_string())?
        }
    };
    stages.push(("graph", r.seconds.graph));
    stages.push(("filter", r.seconds.filter));
    stages.push(("sample", r.seconds.sample));
    let bands = r.bands.map(|b| b.of_point);
    Ok(Computed {
        scores: r.scores,
        sample: r.sample,
        bands,
        uniform: Vec::new(),
        lod: Vec::new(),
        stages,
        sigma: r.sigma,
        graph: r.graph,
        shown_after: 0.0,
        gpu: r.gpu,
        figures: None,
    })
}

/// The viewer's extras after the main result is shown: a uniform sample of the same M (side
/// by side) and the level-of-detail order.
pub struct Extras {
    /// The uniform sample's indices.
    pub uniform: Vec<u32>,
    /// The LOD order.
    pub lod: Vec<u32>,
    /// Named stage times in seconds.
    pub stages: Vec<(&'static str, f64)>,
    /// The uniform sample's and the LOD order's indices on the GPU (GPU engine).
    pub gpu: Option<[Slice; 2]>,
    /// Eval figures of both samples (see [`Computed::figures`]).
    pub figures: Option<Result<Figures, String>>,
}

/// What the extras are computed from: the main result's scores (every point's; on the GPU
/// engine also `on_gpu`, the same scores there) and sample, on `cloud`.
pub struct Main<'a> {
    /// The cloud.
    pub cloud: &'a PointCloud,
    /// Its reference geometry for the figures.
    pub reference: &'a ReferenceCell,
    /// Every point's score.
    pub scores: &'a [f32],
    /// The scores on the GPU (GPU engine, one filter).
    pub on_gpu: Option<&'a OnGpu>,
    /// The main sample's indices (M of them).
    pub sample: &'a [u32],
}

/// Computes the extras for the main result `main`.
pub fn extras(engine: &Engine, main: &Main<'_>, seed: u64, job: u64, tx: &Sender<Message>) -> Result<Extras, String> {
    let (scores, on_gpu, m) = (main.scores, main.on_gpu, main.sample.len());
    let n = scores.len();
    let mut stages = Vec::new();
    let _ = tx.send(Message::Stage(job, "uniform sample"));
    let t = Instant::now();
    let flat = vec![1.0f32; n];
    let (uniform, uniform_gpu) = draw(
        engine,
        None,
        &flat,
        &SampleRequest::new(SamplerKind::Uniform, m.min(n), seed ^ 0x5eed),
    )?;
    stages.push(("uniform sample", t.elapsed().as_secs_f64()));
    let _ = tx.send(Message::Stage(job, "level-of-detail order"));
    let t = Instant::now();
    // Core's distinct sampler holds at most the points of positive score (the uniform floor
    // aside): zero-score points (exact duplicates) stay out of the moving view. It draws
    // from the scores themselves (π_i = s_i / Σ s).
    let positive = scores.iter().filter(|&&p| p > 0.0).count();
    let mut lod_req = SampleRequest::new(
        SamplerKind::Distinct,
        n.min(LOD_MAX as usize).min(positive),
        seed ^ 0x10d,
    );
    lod_req.uniform_floor = LOD_FLOOR;
    let (lod, lod_gpu) = if positive == 0 {
        (Vec::new(), None)
    } else {
        let (s, g) = draw(engine, on_gpu, scores, &lod_req)?;
        (s.indices, g)
    };
    stages.push(("LOD order", t.elapsed().as_secs_f64()));
    let _ = tx.send(Message::Stage(job, "eval figures"));
    let t = Instant::now();
    let figures = crate::figures::measure(main.cloud, main.reference, main.sample, &uniform.indices).transpose();
    stages.push(("eval figures", t.elapsed().as_secs_f64()));
    let gpu = match (uniform_gpu, lod_gpu) {
        (Some(u), Some(l)) => Some([u, l]),
        _ => None,
    };
    Ok(Extras {
        uniform: uniform.indices,
        lod,
        stages,
        gpu,
        figures,
    })
}

/// Spawns a load on its own thread, reporting to `progress`; `ui` is woken when it ends.
pub fn spawn_load(source: Source, progress: io::Progress, job: u64, tx: Sender<Message>, ui: egui::Context) {
    std::thread::spawn(move || {
        let _ = tx.send(Message::Stage(job, "loading"));
        let r = load_with(&source, &progress);
        let _ = tx.send(Message::Loaded(job, r));
        ui.request_repaint();
    });
}

/// Spawns a recompute on its own thread; `ui` is woken as soon as the result and the
/// extras are ready (while busy the UI otherwise redraws only twice a second).
#[allow(clippy::too_many_arguments, reason = "one worker's inputs, passed once")]
pub fn spawn_compute(
    engine: Engine,
    cloud: std::sync::Arc<PointCloud>,
    reference: ReferenceCell,
    attrs: std::sync::Arc<AttrSignals>,
    params: Params,
    job: u64,
    tx: Sender<Message>,
    ui: egui::Context,
) {
    std::thread::spawn(move || {
        let failed = || "the recompute failed unexpectedly (see the log)".to_owned();
        let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            compute(&engine, &cloud, &attrs, &params, job, &tx)
        }))
        .unwrap_or_else(|_| Err(failed()));
        // The main result is shown first; the extras follow.
        let next = r
            .as_ref()
            .ok()
            .map(|c| (c.scores.clone(), c.gpu.clone(), c.sample.indices.clone()));
        let _ = tx.send(Message::Computed(job, r));
        ui.request_repaint();
        if let Some((scores, on_gpu, sample)) = next {
            let main = Main {
                cloud: &cloud,
                reference: &reference,
                scores: &scores,
                on_gpu: on_gpu.as_ref(),
                sample: &sample,
            };
            let e = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                extras(&engine, &main, params.seed, job, &tx)
            }))
            .unwrap_or_else(|_| Err(failed()));
            let _ = tx.send(Message::Extras(job, e));
            ui.request_repaint();
        }
    });
}
