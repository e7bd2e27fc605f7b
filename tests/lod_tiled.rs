//! The level-of-detail build out of core (`lod::Tiled`) writes the nodes of the in-memory
//! build: the same keys, the same points in the same order, every column and score, on a
//! generated city and on a real LAS scan with colour and LAS fields.

use crate::common::{no_shared_data, shared_data};
use pcresample::generate::{generate, Scene};
use pcresample::io::copc_write::{self, las_frame};
use pcresample::io::{self, progress::Progress, Column, CopcFile, ReadOptions, ScalarType};
use pcresample::lod::{self, LodConfig, Tiled};
use pcresample::tiles::{self, Plan};
use pcresample::{Config, SamplerKind};
use std::collections::BTreeMap;
use std::path::Path;

/// Builds `input`'s octree out of core (tiles of `tile_points`, buckets of `bucket_points`)
/// and in memory on the same scores, and asserts the same nodes, points and columns.
fn same_as_in_memory(input: &Path, dir: &Path, config: &LodConfig, (tile_points, bucket_points): (usize, usize)) {
    let what = input.display();
    let options = ReadOptions::default();
    let plan = Plan::build(input, &options, &scoring(), tile_points).expect("plan");
    let scores = tiles::score(&plan, &Progress::default()).expect("scores").scores;
    let frame = las_frame(input).expect("frame");

    let tiled = dir.join("tiled.copc.laz");
    let work = dir.join("buckets");
    let mut t = Tiled::cut(
        &plan,
        scores.clone(),
        (&tiled, frame.as_ref().map(|f| (f.scale, f.offset))),
        config,
        (bucket_points, &work),
        &Progress::default(),
    )
    .expect("cut");
    t.coarse(&Progress::default()).expect("coarse nodes");
    let summary = t.write(&tiled, None, &Progress::default()).expect("write");
    assert!(summary.buckets > 1 && summary.coarse_nodes > 1, "{what}: {summary:?}");

    let memory = dir.join("memory.copc.laz");
    let mut table = io::read(input, &options).expect("read");
    let own = frame.as_ref().map(|f| (f.scale, f.offset));
    let q = copc_write::quantisation(&memory, &table.xyz, own).expect("quantisation");
    copc_write::snap(&mut table.xyz, &q);
    let tree = lod::build(&table.xyz, &scores, q.scale[0], config, &Progress::default()).expect("build");
    let score = Column {
        name: "score".to_owned(),
        ty: ScalarType::F32,
        data: scores.iter().flat_map(|v| v.to_le_bytes()).collect(),
    };
    copc_write::write(&memory, &table, &tree, &q, &[score], None, &Progress::default()).expect("write");
    assert_eq!(summary.nodes, tree.nodes.len(), "{what}: nodes");
    assert_eq!(
        summary.points_per_level,
        tree.points_per_level(),
        "{what}: points per level"
    );

    let (a, b) = (
        CopcFile::open(&tiled).expect("tiled"),
        CopcFile::open(&memory).expect("memory"),
    );
    assert_eq!(a.cube(), b.cube(), "{what}: cube");
    assert_eq!(a.bounds(), b.bounds(), "{what}: bounds");
    let by_key = |f: &CopcFile| -> BTreeMap<(i32, [i32; 3]), io::Table> {
        f.nodes()
            .iter()
            .map(|n| ((n.level, n.xyz), f.read_node(n).expect("node")))
            .collect()
    };
    let (got, want) = (by_key(&a), by_key(&b));
    assert_eq!(
        got.keys().collect::<Vec<_>>(),
        want.keys().collect::<Vec<_>>(),
        "{what}: node keys"
    );
    for (key, w) in &want {
        let g = &got[key];
        assert_eq!(g.xyz, w.xyz, "{what}: points of node {key:?}");
        let cols = |t: &io::Table| {
            t.columns
                .iter()
                .map(|c| (c.name.clone(), c.data.clone()))
                .collect::<Vec<_>>()
        };
        assert_eq!(cols(g), cols(w), "{what}: columns of node {key:?}");
    }
    std::fs::remove_dir_all(&work).ok();
}

/// Writes a generated city of `n` points as a binary PLY at `path`.
fn city(path: &Path, n: usize, seed: u64) {
    let points = generate(Scene::City, n, seed);
    io::stream::write_points(path, points.len(), points.iter().copied(), &mut |_| {}).expect("write");
}

/// The scores' job: the default filter, one point drawn (only the scores are used).
fn scoring() -> Config {
    Config::default().sampler(SamplerKind::Top).count(1)
}

fn temp(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("pcresample-lod-tiled-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    dir
}

#[test]
fn a_generated_city_out_of_core_is_the_in_memory_octree() {
    let dir = temp("city");
    let input = dir.join("city.ply");
    city(&input, 60_000, 4);
    for sampler in [SamplerKind::BlueNoise, SamplerKind::Uniform] {
        let config = LodConfig {
            node_points: 1_500,
            sampler,
            seed: 3,
            ..LodConfig::default()
        };
        same_as_in_memory(&input, &dir, &config, (9_000, 6_000));
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_real_las_scan_out_of_core_is_the_in_memory_octree() {
    if no_shared_data() {
        return;
    }
    let dir = temp("autzen");
    let config = LodConfig {
        node_points: 4_000,
        ..LodConfig::default()
    };
    same_as_in_memory(&shared_data("autzen_trim.las"), &dir, &config, (30_000, 20_000));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_plan_of_two_inputs_reads_both_and_survives_json() {
    let dir = temp("two");
    let (a, b) = (dir.join("a.ply"), dir.join("b.ply"));
    city(&a, 3_000, 1);
    city(&b, 2_000, 2);
    let plan = Plan::build_many(&[a.clone(), b.clone()], &ReadOptions::default(), &scoring(), 1_000).expect("plan");
    assert_eq!(plan.points, 5_000);
    assert_eq!(plan.inputs().collect::<Vec<_>>(), [a.as_path(), b.as_path()]);
    let back = Plan::from_json(Path::new("plan.json"), &plan.to_json()).expect("reads back");
    assert_eq!(back, plan);
    let mut seen = 0;
    tiles::for_each_file_batch(&plan, &Progress::default(), &mut |path, batch, first| {
        assert_eq!(first, seen, "{}", path.display());
        seen += batch.len() as u64;
        Ok(())
    })
    .expect("batches");
    assert_eq!(seen, 5_000);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_damaged_bucket_is_an_error_naming_it() {
    let dir = temp("damaged");
    let input = dir.join("city.ply");
    city(&input, 30_000, 6);
    let plan = Plan::build(&input, &ReadOptions::default(), &scoring(), 8_000).expect("plan");
    let scores = tiles::score(&plan, &Progress::default()).expect("scores").scores;
    let config = LodConfig {
        node_points: 1_000,
        ..LodConfig::default()
    };
    let (out, work) = (dir.join("out.copc.laz"), dir.join("buckets"));
    let cut = |scores: Vec<f32>| {
        Tiled::cut(
            &plan,
            scores,
            (&out, None),
            &config,
            (4_000, &work),
            &Progress::default(),
        )
        .expect("cut")
    };
    let shorten = |name: &str| {
        let path = work.join(name);
        let len = std::fs::metadata(&path).expect("bucket").len();
        std::fs::OpenOptions::new()
            .write(true)
            .open(&path)
            .expect("open")
            .set_len(len - 4)
            .expect("cut short");
    };
    let mut t = cut(scores.clone());
    shorten("bucket-000000.scores");
    let err = t
        .coarse(&Progress::default())
        .expect_err("a short scores file")
        .to_string();
    assert!(
        err.contains("bucket-000000.scores") && err.contains("cut short"),
        "{err}"
    );
    let mut t = cut(scores);
    t.coarse(&Progress::default()).expect("coarse nodes");
    shorten("bucket-000001.rows");
    let err = t
        .write(&out, None, &Progress::default())
        .expect_err("a short rows file")
        .to_string();
    assert!(err.contains("bucket-000001.rows"), "{err}");
    assert!(!out.exists(), "a partial file left behind");
    std::fs::remove_dir_all(&dir).ok();
}
