//! The one-call library API: `Resampler::new(&engine).graph(..).filter(..).sample(&cloud,
//! Sampler::distinct(m), seed)`, with optional attribute signals (colour, intensity, ...).

use pcresample_core::filter::{Attribute, Filter, Signals};
use pcresample_core::pipeline::{resample_with, ResampleConfig, Resampled};
use pcresample_core::sample::{SampleRequest, SamplerKind};
use pcresample_core::{Engine, GraphConfig, GraphKind, PointCloud, Result, Sigma};

/// Which sampler draws how many points.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Sampler {
    /// The sampler.
    pub kind: SamplerKind,
    /// M: points (distinct, top, uniform) or draws (iid, systematic).
    pub count: usize,
}

impl Sampler {
    /// M distinct points, drawn without replacement in progressive order (every prefix is a
    /// sample).
    pub fn distinct(count: usize) -> Self {
        Self {
            kind: SamplerKind::Distinct,
            count,
        }
    }
    /// M independent draws with replacement (points returned once, with multiplicity).
    pub fn iid(count: usize) -> Self {
        Self {
            kind: SamplerKind::Iid,
            count,
        }
    }
    /// M evenly spaced positions of the CDF.
    pub fn systematic(count: usize) -> Self {
        Self {
            kind: SamplerKind::Systematic,
            count,
        }
    }
    /// The M highest scores.
    pub fn top(count: usize) -> Self {
        Self {
            kind: SamplerKind::Top,
            count,
        }
    }
    /// M points uniformly at random (no graph is built).
    pub fn uniform(count: usize) -> Self {
        Self {
            kind: SamplerKind::Uniform,
            count,
        }
    }
}

/// Builder of one resampling job on an opened [`Engine`].
#[derive(Debug, Clone)]
pub struct Resampler<'a> {
    engine: &'a Engine,
    graph: GraphConfig,
    filter: Filter,
    signals: Signals<'a>,
    uniform_floor: f32,
}

impl<'a> Resampler<'a> {
    /// Defaults: kNN graph with k = 10, auto sigma, the high-pass filter, no attributes.
    pub fn new(engine: &'a Engine) -> Self {
        Self {
            engine,
            graph: GraphConfig::default(),
            filter: Filter::default(),
            signals: Signals::default(),
            uniform_floor: 0.0,
        }
    }

    /// The neighbour graph (`GraphKind::knn(k)` or `GraphKind::radius(t)`).
    pub fn graph(mut self, kind: GraphKind) -> Self {
        self.graph.kind = kind;
        self
    }

    /// Sigma of the graph weights.
    pub fn sigma(mut self, sigma: Sigma) -> Self {
        self.graph.sigma = sigma;
        self
    }

    /// The filter that scores the points.
    pub fn filter(mut self, filter: Filter) -> Self {
        self.filter = filter;
        self
    }

    /// Adds an attribute signal (one value per point, input order) with its weight.
    pub fn attribute(mut self, values: &'a [f32], weight: f32) -> Self {
        self.signals.attributes.push(Attribute { values, weight });
        self
    }

    /// The paper's normalisation c of the coordinates against the attributes (default 1).
    pub fn c(mut self, c: f32) -> Self {
        self.signals.c = Some(c);
        self
    }

    /// Mixes this share (0 to 1) of the uniform distribution into π.
    pub fn uniform_floor(mut self, floor: f32) -> Self {
        self.uniform_floor = floor;
        self
    }

    /// Scores `cloud`, builds the distribution and draws the sample: indices, design
    /// weights (`sample::design`), every point's score and the time per stage.
    pub fn sample(&self, cloud: &PointCloud, sampler: Sampler, seed: u64) -> Result<Resampled> {
        let request = SampleRequest {
            uniform_floor: self.uniform_floor,
            ..SampleRequest::new(sampler.kind, sampler.count, seed)
        };
        let config = ResampleConfig {
            graph: self.graph,
            filter: self.filter,
            request,
        };
        resample_with(self.engine, cloud, &config, &self.signals)
    }
}
