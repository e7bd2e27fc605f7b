//! pcresample-core: resampling of 3D point clouds through graph signal processing
//! (Chen, Tian, Feng, Vetro, Kovačević, "Fast Resampling of 3D Point Clouds via Graphs",
//! IEEE TSP 2018), on the GPU with wgpu and on the CPU with rayon.
//!
//! Data flows one way: [`PointCloud`] -> graph ([`graph`]) -> filter -> score -> sample.
//! Every WGSL kernel (crate `pcresample-shaders`) has a CPU mirror in [`cpu`], and tests
//! compare the two; [`graph::oracle`] is an independent k-d tree reference (kiddo).

pub mod cpu;
pub mod device;
pub mod error;
pub mod filter;
pub mod generate;
pub mod gpu;
pub mod graph;
pub mod io;
pub mod pipeline;
pub mod points;
pub mod sample;

pub use device::{build_graph, DeviceChoice, Engine};
pub use error::{Error, Result};
pub use gpu::{GpuContext, GpuGraph};
pub use graph::{Graph, GraphConfig, GraphKind, Sigma};
pub use points::PointCloud;
