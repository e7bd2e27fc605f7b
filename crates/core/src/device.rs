//! Choosing where the work runs: `auto` (a GPU adapter when one opens, else the CPU),
//! `gpu` (fail without one) or `cpu`.

use crate::error::{invalid, Error, Result};
use crate::gpu::GpuContext;
use crate::graph::{Graph, GraphConfig};
use crate::points::PointCloud;
use std::fmt;
use std::str::FromStr;
use std::sync::Arc;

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

    fn cpu() -> Self {
        Self::Cpu(rayon::current_num_threads())
    }

    /// One line naming the engine.
    pub fn describe(&self) -> String {
        match self {
            Self::Gpu(ctx) => format!("GPU: {} ({:?})", ctx.info.name, ctx.info.backend),
            Self::Cpu(t) => format!("CPU: {t} threads"),
        }
    }
}

/// Builds the graph on `engine` and returns it in input order.
pub fn build_graph(engine: &Engine, cloud: &PointCloud, config: &GraphConfig) -> Result<Graph> {
    match engine {
        Engine::Gpu(ctx) => crate::gpu::build_graph_gpu(ctx, cloud, config)?.read(),
        Engine::Cpu(_) => crate::cpu::build_graph(cloud, config),
    }
}
