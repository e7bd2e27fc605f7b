//! Criterion benchmarks of the graph stage: the CPU path and the GPU path (the first
//! adapter found; on machines without a GPU that is lavapipe, whose timings are CPU
//! timings: compare them as ratios with the CPU path of the same run).
//!
//! `cargo bench -p pcresample-core --bench graph` (sizes: PCRESAMPLE_BENCH_SIZES, default
//! "1000000").

use criterion::{criterion_main, BenchmarkId, Criterion, Throughput};
use pcresample_core::generate::{generate, Scene};
use pcresample_core::graph::cpu;
use pcresample_core::graph::gpu::build_graph_gpu;
use pcresample_core::{GpuContext, GraphConfig, PointCloud};

fn sizes() -> Vec<usize> {
    std::env::var("PCRESAMPLE_BENCH_SIZES")
        .unwrap_or_else(|_| "1000000".into())
        .split(',')
        .filter_map(|s| s.trim().parse().ok())
        .collect()
}

fn graph(c: &mut Criterion) {
    let config = GraphConfig::default();
    let gpu = GpuContext::new_headless().ok();
    let mut group = c.benchmark_group("graph_knn10_city");
    group.sample_size(10);
    for n in sizes() {
        let cloud = PointCloud::from_f64(&generate(Scene::City, n, 1)).expect("finite");
        group.throughput(Throughput::Elements(n as u64));
        group.bench_with_input(BenchmarkId::new("cpu", n), &cloud, |b, cloud| {
            b.iter(|| cpu::build_graph(cloud, &config).expect("cpu graph"))
        });
        if let Some(ctx) = &gpu {
            let name = format!("gpu {}", ctx.info.name);
            group.bench_with_input(BenchmarkId::new(name, n), &cloud, |b, cloud| {
                b.iter(|| {
                    let g = build_graph_gpu(ctx, cloud, &config).expect("gpu graph");
                    ctx.wait().expect("wait");
                    g
                })
            });
        }
    }
    group.finish();
}

#[allow(missing_docs, reason = "criterion generates the function")]
mod group {
    criterion::criterion_group!(benches, super::graph);
}
criterion_main!(group::benches);
