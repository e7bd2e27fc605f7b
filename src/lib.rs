//! # pcresample
//!
//! GPU resampling of large 3D point clouds through graph signal processing (Chen et al.,
//! "Fast Resampling of 3D Point Clouds via Graphs", IEEE TSP 2018), in Rust on wgpu.
//!
//! This facade re-exports the public API of `pcresample-core`. The pipeline runs
//! read -> graph -> filter -> score -> sample ([`pipeline::resample`] does it in one call);
//! the graph on its own:
//!
//! ```
//! use pcresample::{build_graph, generate, DeviceChoice, Engine, GraphConfig, GraphKind, PointCloud};
//!
//! # fn main() -> pcresample::Result<()> {
//! let points = generate::generate(generate::Scene::Cube, 2_000, 1);
//! let cloud = PointCloud::from_f64(&points)?;
//! let engine = Engine::open(DeviceChoice::Cpu)?; // or DeviceChoice::Auto for a GPU
//! let config = GraphConfig { kind: GraphKind::knn(10), ..Default::default() };
//! let graph = build_graph(&engine, &cloud, &config)?;
//! assert_eq!(graph.row(0).neighbors.len(), 10);
//! println!("sigma = {}", graph.sigma);
//! # Ok(())
//! # }
//! ```

mod resampler;

pub use pcresample_core::cpu;
pub use pcresample_core::filter;
pub use pcresample_core::generate;
pub use pcresample_core::gpu;
pub use pcresample_core::graph;
pub use pcresample_core::io;
pub use pcresample_core::pipeline;
pub use pcresample_core::sample;
pub use pcresample_core::{
    build_graph, DeviceChoice, Engine, Error, GpuContext, GpuGraph, Graph, GraphConfig, GraphKind, PointCloud, Result,
    Sigma,
};
pub use resampler::{Resampler, Sampler};
