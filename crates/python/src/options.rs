//! The keyword arguments of `resample`, `score`, `denoise` and `graph` as the core's
//! [`Config`], with the command line's defaults: the filter's default graph, the
//! covariance filter (the high-pass with attributes), 5% of the points, seed 1.

use pcresample_core::{self as core, Config, Filter, GraphConfig, GraphKind};
use pyo3::prelude::*;

/// The options, from a dict the package's Python layer fills with every key (None where
/// the caller gave nothing).
#[derive(FromPyObject)]
#[pyo3(from_item_all)]
pub(crate) struct Options {
    ratio: Option<f64>,
    count: Option<usize>,
    filter: Option<String>,
    graph: Option<String>,
    sigma: Option<String>,
    sampler: Option<String>,
    seed: u64,
    uniform_floor: Option<f32>,
    c: Option<f32>,
}

impl Options {
    /// The filter asked for, or the default.
    fn filter(&self, with_attributes: bool) -> core::Result<Filter> {
        match &self.filter {
            Some(f) => f.parse(),
            None => Ok(Filter::default_for(with_attributes)),
        }
    }

    /// The graph: `None` is `default`, what the command line builds without `--graph` (the
    /// filter's default graph for `resample` and `score`, kNN k = 10 for `denoise`); "auto"
    /// chooses k from the cloud, as `--graph auto`.
    pub(crate) fn graph_config(&self, default: GraphKind) -> core::Result<GraphConfig> {
        let kind = match self.graph.as_deref() {
            None => default,
            Some(g) => g.parse::<GraphKind>()?,
        };
        let sigma = match &self.sigma {
            Some(s) => s.parse()?,
            None => core::Sigma::Auto,
        };
        let config = GraphConfig { kind, sigma };
        config.validate()?;
        Ok(config)
    }

    /// The whole job.
    pub(crate) fn config(&self, with_attributes: bool) -> core::Result<Config> {
        let filter = self.filter(with_attributes)?;
        let graph = self.graph_config(filter.default_graph())?;
        let mut config = Config::default().filter(filter).graph(graph.kind).sigma(graph.sigma);
        if let Some(s) = &self.sampler {
            config = config.sampler(s.parse()?);
        }
        config = match (self.ratio, self.count) {
            (Some(_), Some(_)) => {
                return Err(core::Error::InvalidParameter {
                    what: "size",
                    value: "ratio and count".into(),
                    why: "give one of ratio and count".into(),
                })
            }
            (Some(r), None) => config.ratio(r),
            (None, Some(m)) => config.count(m),
            (None, None) => config,
        };
        config = config.seed(self.seed);
        if let Some(f) = self.uniform_floor {
            config = config.uniform_floor(f);
        }
        if let Some(c) = self.c {
            config = config.c(c);
        }
        config.validate()?;
        Ok(config)
    }
}
