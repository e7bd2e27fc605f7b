//! What the GPU pipeline leaves on the device for callers that draw from it (the viewer):
//! scores finished in input order, the sample's indices and sample flags set on the GPU,
//! against what is read back and against the CPU mirrors.

use crate::common::gpu;
use pcresample::filter::{self, ops, Filter, Signals};
use pcresample::generate::{generate, Scene, SplitMix};
use pcresample::gpu::buffers::Slice;
use pcresample::gpu::readback::{read_f32, read_u32};
use pcresample::gpu::GpuContext;
use pcresample::graph::gpu::build_graph_gpu;
use pcresample::sample::{cpu, mark_on_gpu, sample_gpu, sample_gpu_resident, SampleRequest, SamplerKind};
use pcresample::{Config, Engine, GraphConfig, Pipeline, PointCloud};
use std::sync::Arc;

fn city(n: usize) -> PointCloud {
    PointCloud::from_f64(&generate(Scene::City, n, 3)).expect("finite")
}

fn upload_u32(ctx: &GpuContext, values: &[u32]) -> Arc<wgpu::Buffer> {
    let b = ctx.device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("test"),
        size: (values.len() as u64 * 4).max(16),
        usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::COPY_SRC,
        mapped_at_creation: false,
    });
    ctx.queue.write_buffer(&b, 0, bytemuck::cast_slice(values));
    Arc::new(b)
}

#[test]
fn finished_scores_are_the_kernels_values_rooted_in_input_order() {
    let Some(ctx) = gpu() else { return };
    let cloud = city(20_000);
    let g = build_graph_gpu(&ctx, &cloud, &GraphConfig::default()).expect("graph");
    let n = cloud.len() as u64;
    for (f, root) in [
        (Filter::HighPass { power: 1 }, true),
        (Filter::HighPass { power: 2 }, false),
        (Filter::Pairwise, false),
        (Filter::LowPass, true),
    ] {
        let raw = ops::to_input_order(&g, &filter::gpu::scores_on_gpu(&g, f).expect("raw")).expect("read");
        let buf = filter::gpu::final_scores_on_gpu(&g, f, &Signals::default()).expect("final");
        let got = read_f32(&ctx, Slice::head(&buf, n * 4)).expect("read");
        assert_eq!(got.len(), raw.len());
        let mut worst = 0f32;
        for (&v, &s) in raw.iter().zip(&got) {
            let want = if root { v.sqrt() } else { v };
            worst = worst.max((want - s).abs() / want.abs().max(f32::MIN_POSITIVE));
        }
        // WGSL's sqrt may be off by an ulp on some GPUs; lavapipe rounds it exactly.
        assert!(worst <= 2.4e-7, "{f}: relative difference {worst:e}");
        assert_eq!(
            filter::gpu::scores(&g, f).expect("scores"),
            got,
            "{f}: scores() reads the same buffer"
        );
    }
}

#[test]
fn sampling_from_weights_on_the_gpu_equals_uploading_them() {
    let Some(ctx) = gpu() else { return };
    let mut r = SplitMix::new(11);
    let host: Vec<f32> = (0..30_000)
        .map(|i| if i % 7 == 0 { 0.0 } else { (r.unit() * r.unit()) as f32 })
        .collect();
    let buf = upload_u32(&ctx, bytemuck::cast_slice(&host));
    for kind in [
        SamplerKind::Iid,
        SamplerKind::Systematic,
        SamplerKind::Distinct,
        SamplerKind::Top,
        SamplerKind::Uniform,
    ] {
        for floor in [0.0, 0.3] {
            let mut req = SampleRequest::new(kind, 1_500, 5);
            req.uniform_floor = floor;
            let uploaded = sample_gpu(&ctx, &host, &req).expect("sample");
            let (resident, idx) = sample_gpu_resident(&ctx, Some(&buf), &host, &req).expect("resident");
            assert_eq!(uploaded, resident, "{kind:?} floor {floor}");
            let on_gpu = read_u32(&ctx, Slice::head(&idx.buffer, resident.indices.len() as u64 * 4)).expect("read");
            assert_eq!(
                on_gpu, resident.indices,
                "{kind:?} floor {floor}: indices left on the GPU"
            );
        }
    }
    let short = upload_u32(&ctx, &[1, 2, 3]);
    let err = sample_gpu_resident(
        &ctx,
        Some(&short),
        &host,
        &SampleRequest::new(SamplerKind::Distinct, 10, 1),
    )
    .expect_err("a buffer shorter than the weights");
    assert!(err.to_string().contains("weights buffer"), "{err}");
}

#[test]
fn marks_set_on_the_gpu_match_the_cpu_mirror() {
    let Some(ctx) = gpu() else { return };
    let n = 10_000usize;
    let mut r = SplitMix::new(3);
    let first: Vec<u32> = (0..700).map(|_| r.below(n as u64) as u32).collect();
    let second: Vec<u32> = (0..900).map(|_| r.below(n as u64) as u32).collect();
    let start: Vec<u32> = (0..n as u32).map(|i| (i % 3) << 8).collect();
    let flags = upload_u32(&ctx, &start);
    let flags_slice = Slice::head(&flags, n as u64 * 4);
    let a = upload_u32(&ctx, &first);
    let b = upload_u32(&ctx, &second);
    // Only the first 500 of `first` count.
    mark_on_gpu(&ctx, &flags_slice, &Slice::head(&a, 700 * 4), 500, 1).expect("mark");
    mark_on_gpu(&ctx, &flags_slice, &Slice::head(&b, 900 * 4), 900, 2).expect("mark");
    let got = read_u32(&ctx, flags_slice.clone()).expect("read");
    let mut want = start;
    cpu::mark(&mut want, &first[..500], 1);
    cpu::mark(&mut want, &second, 2);
    assert_eq!(got, want);
    assert!(want.iter().any(|f| f & 3 == 3), "the two lists overlap somewhere");
    assert!(mark_on_gpu(&ctx, &flags_slice, &Slice::head(&a, 700 * 4), 701, 1).is_err());
}

#[test]
fn the_gpu_pipeline_leaves_what_it_returns_and_samples_like_the_cpu_on_the_same_scores() {
    let Some(ctx) = gpu() else { return };
    let cloud = city(30_000);
    let n = cloud.len() as u64;
    for kind in [SamplerKind::Distinct, SamplerKind::Iid, SamplerKind::Uniform] {
        let config = Config::default().sampler(kind).count(1_500).seed(9);
        let engine = Engine::Gpu(ctx.clone());
        let r = Pipeline::new(&engine, config.clone().keep_on_gpu(true))
            .and_then(|p| p.run(&cloud))
            .expect("resample");
        let on_gpu = r.gpu.clone().expect("kept on the GPU");
        let scores = read_f32(&ctx, Slice::head(&on_gpu.scores, n * 4)).expect("read");
        assert_eq!(scores, r.scores, "{kind:?}");
        let m = r.sample.indices.len() as u64;
        let idx = read_u32(&ctx, Slice::head(&on_gpu.indices.buffer, m * 4)).expect("read");
        assert_eq!(idx, r.sample.indices, "{kind:?}");
        // The sampler draws from the scores themselves: the CPU mirror on the same scores
        // takes the same points.
        let request = SampleRequest::new(kind, 1_500, 9);
        let mirror = pcresample::sample::sample_cpu(&r.scores, &request).expect("cpu");
        assert_eq!(mirror.indices, r.sample.indices, "{kind:?}");
        let plain = Pipeline::new(&engine, config)
            .and_then(|p| p.run(&cloud))
            .expect("plain");
        assert!(plain.gpu.is_none(), "nothing kept unless asked");
        assert_eq!(
            (plain.sample, plain.scores),
            (r.sample, r.scores),
            "{kind:?}: keeping the buffers changes nothing else"
        );
    }
}
