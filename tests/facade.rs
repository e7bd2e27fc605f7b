//! The front door, `Pipeline`: attributes change the scores, weight 0 changes nothing, and
//! the GPU and CPU paths agree.

use pcresample::filter::{Attribute, Filter};
use pcresample::{generate, Config, Engine, GraphKind, Output, Pipeline, PointCloud};

fn scene() -> (Vec<[f64; 3]>, PointCloud) {
    let points = generate::generate(generate::Scene::Plane, 3_000, 3);
    let cloud = PointCloud::from_f64(&points).expect("cloud");
    (points, cloud)
}

#[test]
fn attributes_steer_the_scores_on_cpu_and_gpu() {
    let (points, cloud) = scene();
    // A colour edge across a flat plane: geometry alone sees nothing there.
    let colour: Vec<f32> = points.iter().map(|p| if p[0] < 0.5 { 0.0 } else { 1.0 }).collect();
    let cpu = Engine::open(pcresample::DeviceChoice::Cpu).expect("cpu");
    let run = |engine: &Engine, w: Option<f32>| {
        let config = Config::default()
            .graph(GraphKind::knn(12))
            .filter(Filter::HighPass { power: 2 })
            .count(150)
            .seed(5);
        let attributes: Vec<Attribute<'_>> = w
            .map(|weight| Attribute {
                values: &colour,
                weight,
            })
            .into_iter()
            .collect();
        Pipeline::new(engine, config)
            .and_then(|p| p.run_with(&cloud, &attributes))
            .expect("sample")
    };
    let plain = run(&cpu, None);
    let zero = run(&cpu, Some(0.0));
    let with = run(&cpu, Some(1.0));
    assert_eq!(plain.sample.indices.len(), 150);
    let near_edge = |r: &Output| {
        r.sample
            .indices
            .iter()
            .filter(|&&i| (points[i as usize][0] - 0.5).abs() < 0.05)
            .count()
    };
    assert!(
        near_edge(&with) > 3 * near_edge(&plain).max(5),
        "the colour edge draws the sample: {} vs {}",
        near_edge(&with),
        near_edge(&plain)
    );
    // Weight 0: the same distribution up to the attribute normalisation (c / |X|).
    let top = |r: &Output| {
        let mut v: Vec<(f32, usize)> = r.scores.iter().copied().zip(0..).collect();
        v.sort_by(|a, b| b.0.total_cmp(&a.0));
        v.iter()
            .take(50)
            .map(|&(_, i)| i)
            .collect::<std::collections::BTreeSet<_>>()
    };
    assert_eq!(top(&zero), top(&plain), "weight 0 ranks points as no attribute does");
    if let Some(ctx) = crate::common::gpu() {
        let gpu = Engine::Gpu(ctx);
        let g = run(&gpu, Some(1.0));
        let max = with.scores.iter().fold(0.0f32, |m, &s| m.max(s));
        for (a, b) in g.scores.iter().zip(&with.scores) {
            assert!((a - b).abs() <= 1e-3 * max, "GPU {a} vs CPU {b}");
        }
        assert_eq!(g.sample.indices.len(), 150);
    }
}

#[test]
fn a_cancelled_run_stops_with_cancelled_and_the_pipeline_runs_again() {
    let (_, cloud) = scene();
    let cpu = Engine::open(pcresample::DeviceChoice::Cpu).expect("cpu");
    let progress = pcresample::io::Progress::watched();
    let pipeline = Pipeline::new(&cpu, Config::default().count(100))
        .expect("pipeline")
        .with_progress(progress.clone());
    let whole = pipeline.run(&cloud).expect("a run");
    progress.cancel();
    assert!(matches!(pipeline.run(&cloud), Err(pcresample::Error::Cancelled)));
    // The denoising and tile passes check the same flag; a fresh progress runs in full.
    let again = pipeline
        .with_progress(pcresample::io::Progress::watched())
        .run(&cloud)
        .expect("a run after the cancel");
    assert_eq!(again.sample.indices, whole.sample.indices);
}
