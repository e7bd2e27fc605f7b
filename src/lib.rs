//! # pcresample
//!
//! GPU resampling of large 3D point clouds through graph signal processing (Chen et al.,
//! "Fast Resampling of 3D Point Clouds via Graphs", IEEE TSP 2018), in Rust on wgpu.
//!
//! This facade re-exports the public API of `pcresample-core`, whose front door is
//! [`Pipeline`]: open an [`Engine`], bind a [`Config`], run it on a [`PointCloud`].
//!
//! ```
//! use pcresample::filter::{Attribute, Filter};
//! use pcresample::{generate, Config, DeviceChoice, Engine, Pipeline, PointCloud};
//!
//! # fn main() -> pcresample::Result<()> {
//! let points = generate::generate(generate::Scene::Cube, 4_000, 1); // or your f64 xyz
//! let cloud = PointCloud::from_f64(&points)?; // recentred on an f64 origin
//! let engine = Engine::open(DeviceChoice::Cpu)?; // DeviceChoice::Auto: a GPU when one opens
//! // The defaults: the covariance filter on kNN k = 30, the blue-noise sampler.
//! let config = Config::default().count(200).seed(7);
//! let kept = Pipeline::new(&engine, config)?.run(&cloud)?;
//! assert_eq!(kept.sample.indices.len(), 200);
//! // Design weights 1/pi_i (inclusion probabilities), and every point's score.
//! assert!(kept.sample.weight.iter().all(|&w| w > 0.0));
//! assert_eq!(kept.scores.len(), cloud.len());
//! // The default prefers the cube's edges and still spreads: 19% of the points lie within
//! // 0.05 of one (38 of 200 if uniform).
//! let near = |c: f64| c < 0.05 || c > 0.95;
//! let on_edge = |i: u32| points[i as usize].iter().filter(|&&c| near(c)).count() >= 2;
//! let hits = kept.sample.indices.iter().filter(|&&i| on_edge(i)).count();
//! assert!(hits > 2 * 38, "{hits} of 200 near an edge");
//!
//! // Attributes join as signals (here a made-up one that marks half the points).
//! let marks: Vec<f32> = (0..cloud.len()).map(|i| (i % 2) as f32).collect();
//! // (The covariance scores geometry alone; the high-pass takes signals.)
//! let linear = Config::default().filter(Filter::HighPass { power: 2 });
//! let iid = Pipeline::new(&engine, linear.sampler(pcresample::SamplerKind::Iid).count(100))?;
//! let coloured = iid.run_with(&cloud, &[Attribute { values: &marks, weight: 0.5 }])?;
//! assert_eq!(coloured.sample.draws, 100);
//!
//! // Files: every attribute read as a typed column, written back byte for byte.
//! let err = pcresample::io::read(std::path::Path::new("missing.ply"), &Default::default()).unwrap_err();
//! assert!(matches!(err, pcresample::Error::File { .. }));
//! # Ok(())
//! # }
//! ```
//!
//! Errors are one typed enum, [`Error`] (thiserror): bad input names the file and what is
//! wrong (`Error::File`), never a panic.

pub use pcresample_core::eval;
pub use pcresample_core::filter;
pub use pcresample_core::generate;
pub use pcresample_core::gpu;
pub use pcresample_core::graph;
pub use pcresample_core::io;
pub use pcresample_core::lod;
pub use pcresample_core::pipeline;
pub use pcresample_core::sample;
pub use pcresample_core::tiles;
pub use pcresample_core::{
    Band, Config, DeviceChoice, Engine, Error, Filter, GpuContext, GpuGraph, Graph, GraphConfig, GraphKind, Output,
    Pipeline, PointCloud, Result, Sample, SamplerKind, Sigma, Size,
};
