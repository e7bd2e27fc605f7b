//! Choosing where the work runs: `auto` (a GPU adapter when one opens, else the CPU),
//! `gpu` (fail without one) or `cpu`.

use crate::error::{invalid, Error, Result};
use crate::gpu::GpuContext;
use crate::graph::{Graph, GraphConfig};
use crate::points::PointCloud;
use crate::sample::{Sample, SampleRequest};
use std::fmt;
use std::str::FromStr;
use std::sync::Arc;
use std::time::Instant;

/// Where the user asked the work to run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum DeviceChoice {
    /// A hardware GPU adapter when one opens, else the CPU path (which beats a software
    /// adapter such as lavapipe).
    #[default]
    Auto,
    /// A GPU adapter (software ones included); an error without one.
    Gpu,
    /// The multithreaded CPU path.
    Cpu,
}

impl FromStr for DeviceChoice {
    type Err = Error;

    fn from_str(s: &str) -> Result<Self> {
        match s {
            "auto" => Ok(Self::Auto),
            "gpu" => Ok(Self::Gpu),
            "cpu" => Ok(Self::Cpu),
            _ => Err(invalid("device", s, "expected auto, gpu or cpu")),
        }
    }
}

impl fmt::Display for DeviceChoice {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Self::Auto => "auto",
            Self::Gpu => "gpu",
            Self::Cpu => "cpu",
        })
    }
}

/// Where the work actually runs.
#[derive(Debug, Clone)]
pub enum Engine {
    /// A GPU context.
    Gpu(Arc<GpuContext>),
    /// The CPU path, with this many threads.
    Cpu(usize),
}

impl Engine {
    /// Opens the engine the choice asks for. `Auto` falls back to the CPU when no hardware
    /// adapter opens and says so in the log.
    pub fn open(choice: DeviceChoice) -> Result<Self> {
        match choice {
            DeviceChoice::Cpu => Ok(Self::cpu()),
            DeviceChoice::Gpu => Ok(Self::Gpu(GpuContext::new_headless()?)),
            DeviceChoice::Auto => match GpuContext::new_headless_hardware() {
                Ok(ctx) => Ok(Self::Gpu(ctx)),
                Err(Error::NoAdapter(why)) => {
                    log::info!("no hardware GPU adapter{why}; using the CPU path");
                    Ok(Self::cpu())
                }
                Err(e) => {
                    log::info!("{e}; using the CPU path");
                    Ok(Self::cpu())
                }
            },
        }
    }

    /// The CPU path on rayon's threads.
    pub fn cpu() -> Self {
        Self::Cpu(rayon::current_num_threads())
    }

    /// The GPU context, when this is the GPU engine.
    pub fn gpu(&self) -> Option<&Arc<GpuContext>> {
        match self {
            Self::Gpu(ctx) => Some(ctx),
            Self::Cpu(_) => None,
        }
    }

    /// One line naming the engine.
    pub fn describe(&self) -> String {
        match self {
            Self::Gpu(ctx) => format!("GPU: {} ({:?})", ctx.info.name, ctx.info.backend),
            Self::Cpu(t) => format!("CPU: {t} threads"),
        }
    }

    /// Builds the graph and returns it in input order.
    pub fn build_graph(&self, cloud: &PointCloud, config: &GraphConfig) -> Result<Graph> {
        match self {
            Self::Gpu(ctx) => crate::graph::gpu::build_graph_gpu(ctx, cloud, config)?.read(),
            Self::Cpu(_) => crate::graph::cpu::build_graph(cloud, config),
        }
    }

    /// Draws a sample from `weights` (π_i = w_i / Σ w; see [`crate::sample`]).
    pub fn sample(&self, weights: &[f32], request: &SampleRequest) -> Result<Sample> {
        match self {
            Self::Gpu(ctx) => crate::sample::sample_gpu(ctx, weights, request),
            Self::Cpu(_) => crate::sample::sample_cpu(weights, request),
        }
    }

    /// The denoised cloud: every point moved by the Haar low-pass (I + D⁻¹W) X / 2 on the
    /// graph of `config` (positions relative to the cloud's origin), with sigma and the
    /// time of the graph and of the filter.
    pub fn denoise(&self, cloud: &PointCloud, config: &GraphConfig) -> Result<Denoised> {
        let t = Instant::now();
        // `auto` resolved here, so that the CPU path can denoise without a stored graph.
        let config = &config.resolve(cloud.positions());
        let (positions, sigma, graph) = match self {
            Self::Gpu(ctx) => {
                let g = crate::graph::gpu::build_graph_gpu(ctx, cloud, config)?;
                ctx.wait()?;
                let graph = t.elapsed().as_secs_f64();
                (crate::filter::gpu::denoise(&g)?, g.sigma, graph)
            }
            Self::Cpu(_) => {
                let none = crate::io::progress::Progress::default();
                if let Some(d) = crate::filter::local::denoise(cloud, config, &none)? {
                    return Ok(Denoised {
                        positions: d.positions,
                        sigma: d.sigma,
                        graph: config.kind,
                        graph_seconds: d.graph_seconds,
                        filter_seconds: d.filter_seconds,
                    });
                }
                let g = crate::graph::cpu::build_graph(cloud, config)?;
                let graph = t.elapsed().as_secs_f64();
                (crate::filter::cpu::denoise(cloud.positions(), &g), g.sigma, graph)
            }
        };
        Ok(Denoised {
            positions,
            sigma,
            graph: config.kind,
            graph_seconds: graph,
            filter_seconds: t.elapsed().as_secs_f64() - graph,
        })
    }
}

/// The result of [`Engine::denoise`].
#[derive(Debug, Clone, PartialEq)]
pub struct Denoised {
    /// Every point's new position, relative to the cloud's origin (input order).
    pub positions: Vec<[f32; 3]>,
    /// Sigma of the graph's weights.
    pub sigma: f32,
    /// The graph used (`auto` resolved to its k).
    pub graph: crate::graph::GraphKind,
    /// Seconds spent on the graph.
    pub graph_seconds: f64,
    /// Seconds spent on the filter.
    pub filter_seconds: f64,
}
