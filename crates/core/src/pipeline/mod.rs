//! The front door: one [`Config`] that says what to do, one [`Pipeline`] that does it on an
//! opened [`Engine`], one [`Output`] with named fields.
//!
//! ```
//! use pcresample_core::{generate, Config, DeviceChoice, Engine, Pipeline, PointCloud};
//!
//! # fn main() -> pcresample_core::Result<()> {
//! let points = generate::generate(generate::Scene::Cube, 4_000, 1); // or your f64 xyz
//! let cloud = PointCloud::from_f64(&points)?; // recentred on an f64 origin
//! let engine = Engine::open(DeviceChoice::Cpu)?; // Auto: a hardware GPU when one opens
//! let pipeline = Pipeline::new(&engine, Config::default().count(200).seed(7))?;
//! let out = pipeline.run(&cloud)?;
//! assert_eq!(out.sample.indices.len(), 200);
//! assert_eq!(out.scores.len(), cloud.len());
//! # Ok(())
//! # }
//! ```
//!
//! A run is graph -> filter scores -> distribution (π_i = s_i / Σ s) -> sample, with the
//! time of each stage. On the GPU the sampler draws from the scores on the device; where the
//! host waits for the device, and why, is said on [`Pipeline::run_with`].

mod bank;
mod run;

pub(crate) use run::{sample_scores, PoolPositions};

pub use bank::Band;

use crate::device::Engine;
use crate::error::{invalid, Result};
use crate::filter::{Attribute, Filter, Signals};
use crate::gpu::buffers::Slice;
use crate::graph::{GraphConfig, GraphKind, Sigma};
use crate::io::progress::Progress;
use crate::points::PointCloud;
use crate::sample::{Sample, SampleRequest, SamplerKind};
use std::sync::Arc;

/// How many points to keep.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Size {
    /// M points (draws for iid and systematic).
    Count(usize),
    /// A share of the cloud's points, in (0, 1]: M = round(N × ratio), at least 1.
    Ratio(f64),
}

impl Size {
    /// M for a cloud of `n` points.
    pub fn resolve(self, n: usize) -> usize {
        match self {
            Self::Count(m) => m,
            #[allow(
                clippy::cast_possible_truncation,
                clippy::cast_sign_loss,
                reason = "a positive count"
            )]
            Self::Ratio(r) => ((n as f64 * r).round() as usize).max(1),
        }
    }
}

/// What a [`Pipeline`] does. Build it from [`Config::default`] with the setters below; the
/// defaults are those of `pcresample resample`.
#[derive(Debug, Clone, PartialEq)]
pub struct Config {
    /// The graph (default: the filter's, [`Filter::default_graph`]: kNN with k = 30 for
    /// the default covariance filter; sigma the mean edge length).
    pub graph: GraphConfig,
    /// The filter that scores the points (default: the local covariance's squared surface
    /// variation, [`Filter::Covariance`]).
    pub filter: Filter,
    /// A filter bank instead of one filter, when not empty: each band draws its share of M
    /// by the distinct sampler among the points no earlier band took.
    pub bands: Vec<Band>,
    /// The sampler (default: blue-noise, its pool drawn along the grid's order).
    pub sampler: SamplerKind,
    /// How many points (default: 5% of the cloud).
    pub size: Size,
    /// The seed of every random number (default 1).
    pub seed: u64,
    /// The share of the uniform distribution mixed into π, 0 to 1 (default: the
    /// sampler's, [`SamplerKind::default_floor`]: 0.5 for blue-noise, 0.6 for stratified, 0 for
    /// the others).
    pub uniform_floor: f32,
    /// The paper's normalisation c of the coordinates against attribute signals (default 1).
    pub c: Option<f32>,
    /// On the GPU, also hand back the scores and the sample's indices as device buffers
    /// ([`Output::gpu`]) for a caller that keeps working there, such as the viewer.
    pub keep_on_gpu: bool,
}

impl Default for Config {
    fn default() -> Self {
        let filter = Filter::default_for(false);
        Self {
            graph: GraphConfig {
                kind: filter.default_graph(),
                ..GraphConfig::default()
            },
            filter,
            bands: Vec::new(),
            sampler: SamplerKind::default(),
            size: Size::Ratio(0.05),
            seed: 1,
            uniform_floor: SamplerKind::default().default_floor(),
            c: None,
            keep_on_gpu: false,
        }
    }
}

impl Config {
    /// The authors' published code: the Laplacian filter with the norm as score, a radius
    /// graph of this radius (in the cloud's units) capped at 100 neighbours, a 20% uniform
    /// floor, the distinct sampler. Their unit-dependent radius rule is not reproduced.
    pub fn reference(radius: f32) -> Self {
        Self {
            graph: GraphConfig {
                kind: GraphKind::Radius { radius, max: Some(100) },
                sigma: Sigma::Auto,
            },
            filter: Filter::Reference,
            sampler: SamplerKind::Distinct,
            uniform_floor: 0.2,
            ..Self::default()
        }
    }

    /// The neighbour graph: `GraphKind::knn(k)` or `GraphKind::radius(t)`.
    #[must_use]
    pub fn graph(mut self, kind: GraphKind) -> Self {
        self.graph.kind = kind;
        self
    }

    /// Sigma of the graph's weights.
    #[must_use]
    pub fn sigma(mut self, sigma: Sigma) -> Self {
        self.graph.sigma = sigma;
        self
    }

    /// The filter that scores the points (and no bank). The graph stays as it is (the
    /// default's kNN k = 30; [`Filter::default_graph`] says what suits a filter).
    #[must_use]
    pub fn filter(mut self, filter: Filter) -> Self {
        self.filter = filter;
        self.bands.clear();
        self
    }

    /// A filter bank: the bands with their shares of M, each drawn by the distinct
    /// sampler with no floor (which this sets).
    #[must_use]
    pub fn bank(mut self, bands: Vec<Band>) -> Self {
        self.bands = bands;
        self.sampler = SamplerKind::Distinct;
        self.uniform_floor = 0.0;
        self
    }

    /// The sampler, with its default floor ([`SamplerKind::default_floor`]; set
    /// [`Config::uniform_floor`] after this to change it).
    #[must_use]
    pub fn sampler(mut self, kind: SamplerKind) -> Self {
        self.sampler = kind;
        self.uniform_floor = kind.default_floor();
        self
    }

    /// Keep M points (draws for iid and systematic).
    #[must_use]
    pub fn count(mut self, m: usize) -> Self {
        self.size = Size::Count(m);
        self
    }

    /// Keep this share of the points, in (0, 1].
    #[must_use]
    pub fn ratio(mut self, ratio: f64) -> Self {
        self.size = Size::Ratio(ratio);
        self
    }

    /// The seed.
    #[must_use]
    pub fn seed(mut self, seed: u64) -> Self {
        self.seed = seed;
        self
    }

    /// Mix this share (0 to 1) of the uniform distribution into π.
    #[must_use]
    pub fn uniform_floor(mut self, floor: f32) -> Self {
        self.uniform_floor = floor;
        self
    }

    /// The paper's c: how much the coordinates count against attribute signals.
    #[must_use]
    pub fn c(mut self, c: f32) -> Self {
        self.c = Some(c);
        self
    }

    /// Keep the scores and the sample's indices on the GPU as well ([`Output::gpu`]).
    #[must_use]
    pub fn keep_on_gpu(mut self, keep: bool) -> Self {
        self.keep_on_gpu = keep;
        self
    }

    /// Checks every parameter that needs no cloud.
    pub fn validate(&self) -> Result<()> {
        self.graph.validate()?;
        if let Size::Ratio(r) = self.size {
            if !(r > 0.0 && r <= 1.0) {
                return Err(invalid("ratio", r, "must be in (0, 1]"));
            }
        }
        if !(0.0..=1.0).contains(&self.uniform_floor) {
            return Err(invalid("uniform floor", self.uniform_floor, "must be between 0 and 1"));
        }
        if !self.bands.is_empty() {
            bank::validate(&self.bands)?;
            if self.sampler != SamplerKind::Distinct || self.uniform_floor != 0.0 {
                return Err(invalid(
                    "filter bank",
                    self.sampler,
                    "a bank draws each band by the distinct sampler, with no uniform floor",
                ));
            }
        }
        Ok(())
    }

    /// The sampler's request for a cloud of `n` points.
    pub(crate) fn request(&self, n: usize) -> SampleRequest {
        SampleRequest {
            uniform_floor: self.uniform_floor,
            ..SampleRequest::new(self.sampler, self.size.resolve(n), self.seed)
        }
    }
}

/// Seconds spent per stage.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Timings {
    /// Graph construction.
    pub graph: f64,
    /// Filter scores and the distribution.
    pub filter: f64,
    /// Sampling.
    pub sample: f64,
}

/// What a filter bank adds to an [`Output`].
#[derive(Debug, Clone, PartialEq)]
pub struct Bands {
    /// The band that chose each point of [`Output::sample`] (same order).
    pub of_point: Vec<u8>,
    /// Every point's score under each band's filter (input order), band after band.
    pub scores: Vec<Vec<f32>>,
}

/// What [`Pipeline::run`] leaves on the device when [`Config::keep_on_gpu`] is set (the
/// viewer draws from these buffers instead of uploading the results again).
#[derive(Debug, Clone)]
pub struct OnGpu {
    /// Every point's score in input order (N f32: the values of [`Output::scores`]).
    pub scores: Arc<wgpu::Buffer>,
    /// The sample's point indices (M u32, as [`Sample::indices`]).
    pub indices: Slice,
}

/// The result of a run.
#[derive(Debug, Clone)]
pub struct Output {
    /// The chosen points: indices in the sampler's order, multiplicities, π and design
    /// weights. A bank's points come band after band and carry no design weight.
    pub sample: Sample,
    /// Every point's score (input order); for a bank, the first band's.
    pub scores: Vec<f32>,
    /// A bank's bands, when [`Config::bands`] is not empty.
    pub bands: Option<Bands>,
    /// Sigma of the graph's weights (0 when no graph was needed).
    pub sigma: f32,
    /// The graph the scores were computed on ([`GraphKind::Auto`] resolved to its k).
    pub graph: GraphKind,
    /// Time per stage.
    pub seconds: Timings,
    /// The device buffers of [`Config::keep_on_gpu`] (single-filter runs on the GPU only).
    pub gpu: Option<OnGpu>,
}

/// A configured job on an opened engine. It holds the engine (the GPU context caches its
/// compiled kernels, so later runs compile nothing) and can run on many clouds.
#[derive(Debug, Clone)]
pub struct Pipeline {
    engine: Engine,
    config: Config,
    progress: Progress,
}

impl Pipeline {
    /// Checks `config` and binds it to `engine`.
    pub fn new(engine: &Engine, config: Config) -> Result<Self> {
        config.validate()?;
        Ok(Self {
            engine: engine.clone(),
            config,
            progress: Progress::default(),
        })
    }

    /// Reports how far each run has come to `progress` (another thread reads
    /// [`Progress::fraction`]): row by row where the CPU path scores without a graph, else
    /// at the ends of the graph, the filter and the sample. Each run starts from 0.
    pub fn with_progress(mut self, progress: Progress) -> Self {
        self.progress = progress;
        self
    }

    /// The configuration.
    pub fn config(&self) -> &Config {
        &self.config
    }

    /// The engine it runs on.
    pub fn engine(&self) -> &Engine {
        &self.engine
    }

    /// Resamples `cloud` from its coordinates alone.
    pub fn run(&self, cloud: &PointCloud) -> Result<Output> {
        self.run_with(cloud, &[])
    }

    /// Resamples `cloud` with attribute signals (colour channels, intensity, ... one value
    /// per point in input order, each with its weight; see [`crate::filter::signals`]).
    ///
    /// Where a GPU run waits for the device, and why: the graph build reads back the
    /// bounding box (to size the grid), the searches' progress under the loop budget and
    /// their edge counts (to size the CSR), and the sigma sum; the scores are read back once (the output carries them,
    /// and an all-zero set falls back to uniform weights); the sampler reads back its
    /// weights' statistics and total (a NaN names its index, the uniform floor needs the
    /// total) before it draws from the scores still on the device; then the sample. A bank
    /// also waits once per band.
    pub fn run_with(&self, cloud: &PointCloud, attributes: &[Attribute<'_>]) -> Result<Output> {
        let signals = Signals {
            attributes: attributes.to_vec(),
            c: self.config.c,
        };
        signals.validate(cloud.len())?;
        let request = self.config.request(cloud.len());
        let t = std::time::Instant::now();
        let graph = self.config.graph.resolve(cloud.positions());
        let choosing = t.elapsed().as_secs_f64();
        if !self.config.bands.is_empty() {
            if !attributes.is_empty() || self.config.c.is_some() {
                return Err(invalid(
                    "filter bank",
                    "attributes",
                    "a bank scores geometry alone (no attributes, no c)",
                ));
            }
            let mut out = bank::run(&self.engine, cloud, &graph, &self.config.bands, &request)?;
            out.seconds.graph += choosing;
            self.progress.at(1, 1);
            return Ok(out);
        }
        let job = run::Job {
            graph: &graph,
            filter: self.config.filter,
            request: &request,
            signals: &signals,
            progress: &self.progress,
        };
        self.progress.at(0, 1);
        let mut out = match self.engine.gpu() {
            Some(ctx) => run::on_gpu(ctx, cloud, &job, self.config.keep_on_gpu),
            None => run::on_cpu(cloud, &job),
        }?;
        out.seconds.graph += choosing;
        self.progress.check()?;
        self.progress.at(1, 1);
        Ok(out)
    }
}
