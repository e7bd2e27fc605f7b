//! Integration tests of pcresample (one test binary; see the modules).

#![allow(clippy::cast_possible_truncation, reason = "test arithmetic on small, known values")]

mod blue_noise;
mod cli;
mod cli_eval;
mod cli_lod;
mod cli_tiles;
mod cli_usage;
mod common;
mod copc;
mod covariance;
mod facade;
mod filters;
mod golden;
mod gpu_vs_cpu;
mod graph_auto;
mod io;
mod kernels;
mod las_variants;
mod lavapipe_limits;
mod local_scores;
mod lod_tiled;
mod properties;
mod resident;
mod sampler;
mod spectral;
mod stratified;
mod tiles;
mod writers;
