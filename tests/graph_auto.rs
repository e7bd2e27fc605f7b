//! `--graph auto`: k chosen from the cloud (24 where curvature dominates, 30 where noise
//! does), the same run as the chosen knn:K on both paths, on generated and real scans, and
//! a clear refusal where a run cannot choose it (tiles).

use crate::common::{gpu, no_shared_data, run_pipeline, shared_data};
use pcresample::generate::{self, Scene};
use pcresample::graph::auto;
use pcresample::{Config, DeviceChoice, Engine, GraphKind, PointCloud};
use std::process::Command;

fn scene(kind: Scene, n: usize) -> PointCloud {
    PointCloud::from_f64(&generate::generate(kind, n, 7)).expect("cloud")
}

#[test]
fn auto_picks_by_the_cloud_and_runs_as_the_chosen_knn() {
    let smooth = scene(Scene::Sphere, 20_000);
    let noisy = scene(Scene::NoisySphere, 20_000);
    assert_eq!(auto::choose(smooth.positions()).kind, GraphKind::knn(auto::SMOOTH_K));
    assert_eq!(auto::choose(noisy.positions()).kind, GraphKind::knn(auto::NOISY_K));
    let cpu = Engine::open(DeviceChoice::Cpu).expect("cpu");
    let config = Config::default().count(1_000).seed(3);
    for (cloud, k) in [(&smooth, auto::SMOOTH_K), (&noisy, auto::NOISY_K)] {
        let chosen = run_pipeline(&cpu, config.clone().graph(GraphKind::Auto), cloud);
        let fixed = run_pipeline(&cpu, config.clone().graph(GraphKind::knn(k)), cloud);
        assert_eq!(chosen.graph, GraphKind::knn(k), "the output names the graph used");
        assert_eq!(fixed.graph, GraphKind::knn(k));
        assert_eq!(chosen.scores, fixed.scores);
        assert_eq!(chosen.sample.indices, fixed.sample.indices);
    }
    if let Some(ctx) = gpu() {
        let engine = Engine::Gpu(ctx);
        let chosen = run_pipeline(&engine, config.clone().graph(GraphKind::Auto), &smooth);
        let fixed = run_pipeline(&engine, config.clone().graph(GraphKind::knn(auto::SMOOTH_K)), &smooth);
        assert_eq!(
            chosen.graph,
            GraphKind::knn(auto::SMOOTH_K),
            "the GPU path resolves it too"
        );
        assert_eq!(chosen.scores, fixed.scores);
        assert_eq!(chosen.sample.indices, fixed.sample.indices);
        // The graph builders resolve it for library callers as well.
        let g = pcresample::graph::gpu::build_graph_gpu(
            engine.gpu().expect("gpu"),
            &smooth,
            &pcresample::GraphConfig {
                kind: GraphKind::Auto,
                ..Default::default()
            },
        )
        .expect("gpu graph")
        .read()
        .expect("read back");
        assert_eq!(g.offsets[1], u64::from(auto::SMOOTH_K));
    }
}

#[test]
fn auto_parses_and_the_cpu_graph_resolves_it() {
    assert_eq!("auto".parse::<GraphKind>().expect("parse"), GraphKind::Auto);
    assert_eq!(GraphKind::Auto.to_string(), "auto");
    assert!("auto:3".parse::<GraphKind>().is_err());
    let cloud = scene(Scene::NoisySphere, 5_000);
    let config = pcresample::GraphConfig {
        kind: GraphKind::Auto,
        ..Default::default()
    };
    let g = pcresample::graph::cpu::build_graph(&cloud, &config).expect("graph");
    assert_eq!(g.offsets[1], u64::from(auto::NOISY_K));
}

#[test]
fn real_scans_split_into_smooth_and_noisy() {
    if no_shared_data() {
        return;
    }
    // A laser-scanned mesh and a photogrammetric mesh against a Kinect frame and an
    // airborne city block (EVALUATION.md lists all 17).
    for (name, k) in [
        ("bun_zipper.ply", auto::SMOOTH_K),
        ("igea.ply", auto::SMOOTH_K),
        ("table_scene_mug_stereo_textured.pcd", auto::NOISY_K),
        ("zurich.laz", auto::NOISY_K),
    ] {
        let points = pcresample::io::read_points(&shared_data(name)).expect("read");
        let cloud = PointCloud::from_f64(&points).expect("cloud");
        let choice = auto::choose(cloud.positions());
        assert_eq!(choice.kind, GraphKind::knn(k), "{name}: {choice:?}");
        assert!(choice.probes > 1_000, "{name}: {choice:?}");
    }
}

#[test]
fn the_cli_reports_the_choice_and_tiles_refuse_it() {
    let dir = std::env::temp_dir().join(format!("pcresample-graph-auto-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("dir");
    let input = dir.join("sphere.ply");
    let bin = env!("CARGO_BIN_EXE_pcresample");
    let ok = Command::new(bin)
        .args(["-q", "generate", "sphere", "--points", "20000", "-o"])
        .arg(&input)
        .status()
        .expect("generate");
    assert!(ok.success());
    // resample and denoise both name the graph used and the rule asked for.
    for command in ["resample", "denoise"] {
        let out = Command::new(bin)
            .args([command, "--graph", "auto", "--json", "--device", "cpu", "-o"])
            .arg(dir.join(format!("{command}.ply")))
            .arg(&input)
            .output()
            .expect(command);
        assert!(
            out.status.success(),
            "{command}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        let json: serde_json::Value = serde_json::from_slice(&out.stdout).expect("json");
        assert_eq!(json["graph"], format!("knn:{}", auto::SMOOTH_K), "{command}");
        assert_eq!(json["graph_rule"], "auto", "{command}");
    }
    let tiled = Command::new(bin)
        .args(["-q", "resample", "--graph", "auto", "--tile-points", "5000", "-o"])
        .arg(dir.join("tiled.ply"))
        .arg(&input)
        .output()
        .expect("tiled");
    assert!(!tiled.status.success());
    let err = String::from_utf8_lossy(&tiled.stderr);
    assert!(err.contains("auto") && err.contains("in memory"), "{err}");
    assert!(!dir.join("tiled.ply").exists(), "nothing written");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn denoise_resolves_auto_as_the_chosen_knn() {
    let cloud = scene(Scene::NoisySphere, 5_000);
    let cpu = Engine::open(DeviceChoice::Cpu).expect("cpu");
    let with = |kind| {
        cpu.denoise(
            &cloud,
            &pcresample::GraphConfig {
                kind,
                ..Default::default()
            },
        )
        .expect("denoise")
    };
    let (chosen, fixed) = (with(GraphKind::Auto), with(GraphKind::knn(auto::NOISY_K)));
    assert_eq!(chosen.positions, fixed.positions);
    assert_eq!(chosen.sigma, fixed.sigma);
}
