//! Tiled runs (`tiles`): with the same seed, a run cut into small tiles keeps exactly the
//! points of the in-memory run, with the same scores, sigma, probabilities and weights, on
//! generated scenes and on real scans; a halo that starts too narrow is widened; bad plans
//! and tile results are refused by name.

use pcresample::generate::{generate, Scene};
use pcresample::io::{self, progress::Progress, ReadOptions};
use pcresample::tiles::{self, Plan};
use pcresample::{Config, Engine, Filter, GraphKind, Pipeline, SamplerKind, Sigma};
use std::path::Path;

/// Writes `points` as a binary PLY in a fresh temporary folder.
fn ply(points: &[[f64; 3]], name: &str) -> (std::path::PathBuf, std::path::PathBuf) {
    let dir = std::env::temp_dir().join(format!("pcresample-tiles-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let path = dir.join(format!("{name}.ply"));
    io::stream::write_points(&path, points.len(), points.iter().copied(), &mut |_| {}).expect("write");
    (dir, path)
}

/// Runs `config` on `input` in memory (CPU) and tiled, and asserts the same bits. An even
/// `tile_points` cuts the tiles' buckets first (the tiles read those), an odd one has each
/// tile read the input. Returns the number of tiles.
fn same_as_in_memory(input: &Path, config: &Config, tile_points: usize, narrow: bool, what: &str) -> usize {
    let options = ReadOptions::default();
    let table = io::read(input, &options).expect("read");
    let cloud = table.cloud().expect("cloud");
    let engine = Engine::open(pcresample::DeviceChoice::Cpu).expect("cpu");
    let want = Pipeline::new(&engine, config.clone())
        .expect("config")
        .run(&cloud)
        .expect("in memory");
    let mut plan = Plan::build(input, &options, config, tile_points).expect("plan");
    assert!(plan.tiles.len() > 1, "{what}: {} tile(s)", plan.tiles.len());
    let dir = input.with_extension("tiles");
    if narrow {
        // Start far too narrow: every tile must widen its halo to be exact (and, its
        // bucket too narrow, read the input).
        plan.halo *= 1e-3;
    }
    if tile_points.is_multiple_of(2) {
        plan.buckets = Some(dir.clone());
        tiles::split(&plan, &dir, &Progress::default()).expect("split");
    }
    let reread = Plan::from_json(Path::new("plan.json"), &plan.to_json()).expect("plan JSON reads back");
    assert_eq!(reread, plan, "{what}: the plan survives JSON");
    let got = tiles::run(&plan, &Progress::default()).expect("tiled");
    assert_eq!(got.sigma.to_bits(), want.sigma.to_bits(), "{what}: sigma");
    let differ = want
        .scores
        .iter()
        .zip(&got.scores)
        .filter(|(a, b)| a.to_bits() != b.to_bits())
        .count();
    assert_eq!(
        differ,
        0,
        "{what}: scores differ at {differ} of {} points",
        want.scores.len()
    );
    assert_eq!(got.sample.indices, want.sample.indices, "{what}: kept points");
    assert_eq!(
        got.sample.multiplicity, want.sample.multiplicity,
        "{what}: multiplicities"
    );
    let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(
        bits(&got.sample.probability),
        bits(&want.sample.probability),
        "{what}: pi"
    );
    assert_eq!(bits(&got.sample.weight), bits(&want.sample.weight), "{what}: weights");
    std::fs::remove_dir_all(dir).ok();
    plan.tiles.len()
}

#[test]
fn tiled_runs_keep_the_in_memory_sample_on_generated_scenes() {
    let pts = generate(Scene::City, 60_000, 5);
    let (dir, input) = ply(&pts, "city");
    let default = Config::default();
    let tiles = same_as_in_memory(&input, &default, 7_000, false, "city, the default job");
    assert!(tiles >= 8, "{tiles} tiles of at most 7,000 points");
    same_as_in_memory(&input, &default, 20_000, true, "city, halo widened");
    for (filter, sampler, sigma) in [
        (Filter::HighPass { power: 2 }, SamplerKind::Distinct, Sigma::Auto),
        (Filter::Pairwise, SamplerKind::Iid, Sigma::Fixed(0.5)),
        (Filter::Covariance { power: 1 }, SamplerKind::Systematic, Sigma::Auto),
    ] {
        let config = Config::default()
            .graph(GraphKind::knn(12))
            .sigma(sigma)
            .filter(filter)
            .sampler(sampler)
            .seed(9);
        same_as_in_memory(
            &input,
            &config,
            9_001,
            false,
            &format!("city, {filter} {sampler} {sigma}"),
        );
    }
    std::fs::remove_dir_all(dir).ok();
    // A scene of separate objects: tiles with empty cells between them, rows across tiles.
    let pts = generate(Scene::Hinge, 30_000, 2);
    let (dir, input) = ply(&pts, "hinge");
    same_as_in_memory(&input, &Config::default().ratio(0.02), 3_001, false, "hinge");
    std::fs::remove_dir_all(dir).ok();
}

/// The first pass checks the halo against the rows sigma takes; the second widens it on its
/// own where another row needs more. Started from a halo far too narrow, every tile's scores
/// and denoised points are those of its normal run (each would differ along the tile's
/// borders without the widening).
#[test]
fn the_second_pass_widens_a_narrow_halo_itself() {
    let pts = generate(Scene::City, 40_000, 8);
    let (dir, input) = ply(&pts, "narrow");
    let plan = Plan::build(&input, &ReadOptions::default(), &Config::default(), 6_001).expect("plan");
    assert!(plan.tiles.len() > 2, "{} tiles", plan.tiles.len());
    let p = Progress::default();
    let parts: Vec<_> = (0..plan.tiles.len())
        .map(|t| tiles::sigma_part(&plan, t, &p).expect("first pass"))
        .collect();
    let sigma = tiles::sigma(&plan, &parts).expect("sigma");
    for part in &parts {
        let t = part.tile;
        let mut narrow = part.clone();
        narrow.halo *= 1e-3;
        let want = tiles::scores(&plan, t, sigma, part, &p).expect("scores");
        let got = tiles::scores(&plan, t, sigma, &narrow, &p).expect("scores, narrow halo");
        assert_eq!(got, want, "tile {t}: scores from a narrow halo");
        let want = tiles::denoise(&plan, t, sigma, part, &p).expect("denoise");
        let got = tiles::denoise(&plan, t, sigma, &narrow, &p).expect("denoise, narrow halo");
        assert_eq!(got, want, "tile {t}: denoised from a narrow halo");
    }
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn tiled_runs_keep_the_in_memory_sample_on_real_scans() {
    if crate::common::no_shared_data() {
        return;
    }
    for (name, tile_points) in [("bun_zipper.ply", 8_000), ("autzen_trim.las", 2_000_000)] {
        let input = crate::common::shared_data(name);
        let n = io::read(&input, &ReadOptions::default()).expect("read").len();
        let tile_points = tile_points.min(n / 5);
        let tiles = same_as_in_memory(&input, &Config::default(), tile_points, false, name);
        eprintln!("{name}: {n} points in {tiles} tiles: the in-memory sample");
    }
}

#[test]
fn plans_and_tile_results_are_checked() {
    let pts = generate(Scene::Cube, 5_000, 1);
    let (dir, input) = ply(&pts, "cube");
    let options = ReadOptions::default();
    let plan = Plan::build(&input, &options, &Config::default(), 1_000).expect("plan");
    // Multi-hop filters and radius graphs are not tiled.
    let err = Plan::build(&input, &options, &Config::default().filter(Filter::LowPass), 1_000).unwrap_err();
    assert!(err.to_string().contains("tiled run"), "{err}");
    let radius = Config::default().graph(GraphKind::radius(0.1));
    assert!(Plan::build(&input, &options, &radius, 1_000).is_err());
    // A damaged plan names the file.
    let json = plan.to_json().replace("\"first\": 0", "\"first\": 7");
    let err = Plan::from_json(Path::new("p.json"), &json).unwrap_err().to_string();
    assert!(err.contains("p.json") && err.contains("tile 0"), "{err}");
    let err = Plan::from_json(Path::new("p.json"), "{}").unwrap_err().to_string();
    assert!(err.contains("not a pcresample tile plan"), "{err}");
    // A missing tile, a tile twice, a tile out of range.
    let each = Progress::default();
    let parts: Vec<_> = (0..plan.tiles.len())
        .map(|t| tiles::sigma_part(&plan, t, &each).expect("sigma part"))
        .collect();
    let err = tiles::sigma(&plan, &parts[1..]).unwrap_err().to_string();
    assert!(err.contains("tile") && err.contains('0'), "{err}");
    assert!(tiles::sigma_part(&plan, plan.tiles.len(), &each).is_err());
    let sigma = tiles::sigma(&plan, &parts).expect("sigma");
    let first = tiles::scores(&plan, 0, sigma, &parts[0], &each).expect("scores");
    let mut merger = tiles::Merger::new(&plan);
    merger.add(&first).expect("tile 0");
    assert!(merger.add(&first).is_err(), "tile 0 twice");
    let err = merger.finish(sigma).unwrap_err().to_string();
    assert!(err.contains("tile `1`") && err.contains("missing"), "{err}");
    // The input changed since it was planned.
    let (_, _) = ply(&generate(Scene::Cube, 4_000, 1), "cube");
    let err = tiles::sigma_part(&plan, 0, &each).unwrap_err().to_string();
    assert!(err.contains("changed since it was planned"), "{err}");
    std::fs::remove_dir_all(dir).ok();
}
