//! pcresample-core: resampling of 3D point clouds through graph signal processing
//! (Chen, Tian, Feng, Vetro, Kovačević, "Fast Resampling of 3D Point Clouds via Graphs",
//! IEEE TSP 2018), on the GPU with wgpu and on the CPU with rayon.
//!
//! A Rust app needs three calls: open an [`Engine`], bind a [`Config`] to it as a
//! [`Pipeline`], and [`Pipeline::run`] it on a [`PointCloud`]:
//!
//! ```
//! use pcresample_core::{generate, Config, DeviceChoice, Engine, GraphKind, Pipeline, PointCloud};
//!
//! # fn main() -> pcresample_core::Result<()> {
//! let cloud = PointCloud::from_f64(&generate::generate(generate::Scene::Cube, 4_000, 1))?;
//! let engine = Engine::open(DeviceChoice::Auto)?; // a hardware GPU when one opens, else the CPU
//! let pipeline = Pipeline::new(&engine, Config::default().graph(GraphKind::knn(20)).ratio(0.05))?;
//! let out = pipeline.run(&cloud)?;
//! assert_eq!(out.sample.indices.len(), 200); // 5% of 4,000, the contours first
//! # Ok(())
//! # }
//! ```
//!
//! Data flows one way: [`PointCloud`] ([`io`] reads it) -> [`graph`] -> [`filter`] scores
//! -> [`sample`] -> written by [`io`] or drawn by the viewer. Every WGSL kernel (crate
//! `pcresample-shaders`) has a CPU mirror here, and tests compare the two. After the
//! stages, [`eval`] measures a sample against its cloud (Chamfer, Hausdorff-95, features
//! kept, normals, ICP registration) for our filters and the classical samplers, on the CPU.

pub mod device;
pub mod error;
pub mod eval;
pub mod filter;
pub mod generate;
pub mod gpu;
pub mod graph;
pub mod io;
pub mod kdtree;
pub mod lod;
pub mod pipeline;
pub mod points;
pub mod sample;
pub mod tiles;

pub use device::{DeviceChoice, Engine};
pub use error::{Error, Result};
pub use filter::Filter;
pub use gpu::GpuContext;
pub use graph::gpu::GpuGraph;
pub use graph::{Graph, GraphConfig, GraphKind, Sigma};
pub use pipeline::{Band, Config, Output, Pipeline, Size};
pub use points::PointCloud;
pub use sample::{Sample, SamplerKind};
