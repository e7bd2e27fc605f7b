//! The GPU side: context, pipelines, buffers, dispatch, readback and the graph build.

pub mod buffers;
pub mod context;
pub(crate) mod dispatch;
pub mod graph;
pub(crate) mod pipelines;
pub mod readback;
pub mod scan;
pub(crate) mod sort;
pub mod stages;
pub mod symmetric;

pub use context::GpuContext;
pub use graph::{build_graph_gpu, build_graph_gpu_with, GpuGraph, GpuGraphOptions};
