//! Unit tests of the evaluation: the k-d tree against brute force, the eigensolver, ICP on
//! a known motion, each metric on clouds with known answers, the baselines' counts.

use super::baselines;
use super::icp::{horn, icp, register};
use super::kdtree::{dist2, KdTree};
use super::linalg::{rotation_degrees, sym_eigen, Rigid};
use super::metrics::{top_share, Reference};
use super::{evaluate, Method};
use crate::generate::{generate, Scene, SplitMix};
use crate::{Engine, PointCloud};

fn f32s(points: &[[f64; 3]]) -> Vec<[f32; 3]> {
    #[allow(clippy::cast_possible_truncation, reason = "test coordinates")]
    points.iter().map(|p| p.map(|v| v as f32)).collect()
}

#[test]
fn kd_tree_matches_brute_force() {
    let points = generate(Scene::UniformCube, 3_000, 5);
    let tree = KdTree::new(points.clone());
    let mut rng = SplitMix::new(9);
    for q in 0..300u32 {
        let query = if q % 2 == 0 {
            [rng.unit(), rng.unit(), rng.unit()]
        } else {
            points[q as usize]
        };
        let mut brute: Vec<(f64, u32)> = points.iter().zip(0u32..).map(|(p, i)| (dist2(*p, query), i)).collect();
        brute.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        let knn: Vec<(f64, u32)> = tree.knn(query, 20).iter().map(|n| (n.dist2, n.index)).collect();
        assert_eq!(knn, brute[..20].to_vec(), "query {q}");
        let excluded = tree.nearest(query, Some(brute[0].1)).expect("a point");
        assert_eq!(
            (excluded.dist2, excluded.index),
            brute[1],
            "query {q} without its nearest"
        );
    }
}

#[test]
fn jacobi_diagonalises_symmetric_matrices() {
    let mut rng = SplitMix::new(3);
    for _ in 0..50 {
        let mut a = [[0.0; 4]; 4];
        for (r, c) in (0..4).flat_map(|r| (r..4).map(move |c| (r, c))) {
            a[r][c] = rng.range(-1.0, 1.0);
            a[c][r] = a[r][c];
        }
        let (values, vectors) = sym_eigen(a);
        assert!(values.windows(2).all(|w| w[0] <= w[1]), "ascending: {values:?}");
        for (l, v) in values.iter().zip(&vectors) {
            for r in 0..4 {
                let av: f64 = (0..4).map(|c| a[r][c] * v[c]).sum();
                assert!((av - l * v[r]).abs() < 1e-10, "A v = λ v");
            }
            assert!((v.iter().map(|x| x * x).sum::<f64>() - 1.0).abs() < 1e-12);
        }
    }
}

#[test]
fn horn_and_icp_recover_a_known_motion() {
    let points = generate(Scene::Hinge, 4_000, 2);
    let truth = Rigid::about([0.0, 0.6, 0.8], 4f64.to_radians(), [0.3, 0.5, 0.1], [0.02, -0.01, 0.03]);
    let moved: Vec<[f64; 3]> = points.iter().map(|&p| truth.apply(p)).collect();
    let pairs: Vec<_> = points.iter().zip(&moved).map(|(p, q)| (0.0, *p, *q)).collect();
    let step = horn(&pairs);
    assert!(rotation_degrees(&step.after(&truth.inverse_for_test()).rotation) < 1e-9);
    // ICP from the moved points back to the originals: estimate after truth is the identity.
    let (estimate, iterations) = icp(&moved, &KdTree::new(points.clone()), 1.0, 0.01);
    let error = estimate.after(&truth);
    assert!(rotation_degrees(&error.rotation) < 1e-6, "rotation {error:?}");
    let c = error.apply([0.3, 0.5, 0.1]);
    let d = dist2(c, [0.3, 0.5, 0.1]).sqrt();
    assert!(d < 1e-8, "translation error {d} after {iterations} iterations");
}

#[test]
fn registration_of_every_point_is_exact_on_noiseless_data() {
    let points = generate(Scene::Cube, 6_000, 4);
    let reference = Reference::new(&f32s(&points)).expect("reference");
    #[allow(clippy::cast_possible_truncation, reason = "test sizes")]
    let all: Vec<u32> = (0..points.len() as u32).collect();
    let r = register(&reference.points, &all, reference.spacing, 5, 11).expect("registration");
    assert_eq!(r.trials, 5);
    assert!(r.translation_h.max < 1e-6, "{r:?}");
    assert!(r.rotation_deg.max < 1e-6, "{r:?}");
    assert!(r.iterations.max < 100.0, "converged: {r:?}");
}

/// A 21 × 21 grid of spacing 1 in the plane z = 0.
fn grid() -> Vec<[f32; 3]> {
    (0..21)
        .flat_map(|i| (0..21).map(move |j| [i as f32, j as f32, 0.0]))
        .collect()
}

#[test]
fn keeping_every_point_scores_zero() {
    let cloud = generate(Scene::Cube, 2_000, 1);
    let reference = Reference::new(&f32s(&cloud)).expect("reference");
    #[allow(clippy::cast_possible_truncation, reason = "test sizes")]
    let all: Vec<u32> = (0..cloud.len() as u32).rev().collect();
    let m = reference.metrics(&all).expect("metrics");
    assert_eq!(
        (m.kept, m.chamfer_h, m.hausdorff95_h, m.normal_deviation_deg),
        (2_000, 0.0, 0.0, 0.0)
    );
    assert!(
        (m.feature_share - 0.1).abs() < 1e-12 && (m.feature_ratio - 1.0).abs() < 1e-9,
        "{m:?}"
    );
}

#[test]
fn every_other_grid_point_has_known_distances() {
    let points = grid();
    let reference = Reference::new(&points).expect("reference");
    assert_eq!(reference.spacing, 1.0);
    assert!(
        reference.normals.iter().all(|n| n[2].abs() == 1.0),
        "a plane's normals are ±z"
    );
    let kept: Vec<u32> = (0..441u32).filter(|i| (i / 21) % 2 == 0 && (i % 21) % 2 == 0).collect();
    assert_eq!(kept.len(), 121);
    let m = reference.metrics(&kept).expect("metrics");
    // 121 kept at 0, 220 at 1 (one odd coordinate), 100 at √2 (both odd).
    let mean = (220.0 + 100.0 * 2f64.sqrt()) / 441.0;
    assert!((m.chamfer_h - mean / 2.0).abs() < 1e-12, "{m:?} vs {}", mean / 2.0);
    assert!(
        (m.hausdorff95_h - 2f64.sqrt()).abs() < 1e-12,
        "rank 419 of 441 is √2: {m:?}"
    );
    assert_eq!(m.normal_deviation_deg, 0.0);
    // Rows i even only: 231 at 0, 210 at 1; the 95th percentile is 1.
    let rows: Vec<u32> = (0..441u32).filter(|i| (i / 21) % 2 == 0).collect();
    let m = reference.metrics(&rows).expect("metrics");
    assert!((m.chamfer_h - 210.0 / 441.0 / 2.0).abs() < 1e-12, "{m:?}");
    assert_eq!(m.hausdorff95_h, 1.0);
}

#[test]
fn hausdorff_95_is_the_nearest_rank_percentile() {
    // 20 points on a line 1 apart, only the first kept: distances 0, 1, ..., 19; the
    // nearest rank of the 95th percentile is the 19th, 18.
    let line: Vec<[f32; 3]> = (0..20u8).map(|i| [f32::from(i), 0.0, 0.0]).collect();
    let m = Reference::new(&line)
        .expect("reference")
        .metrics(&[0])
        .expect("metrics");
    assert_eq!(m.hausdorff95_h, 18.0);
    assert!((m.chamfer_h - 9.5 / 2.0).abs() < 1e-12, "{m:?}");
}

#[test]
fn feature_share_counts_kept_features() {
    let reference = Reference::new(&f32s(&generate(Scene::Cube, 3_000, 2))).expect("reference");
    #[allow(clippy::cast_possible_truncation, reason = "test sizes")]
    let features: Vec<u32> = (0..3_000u32).filter(|&i| reference.features[i as usize]).collect();
    assert_eq!(features.len(), 300);
    let m = reference.metrics(&features).expect("metrics");
    assert_eq!((m.feature_share, m.feature_ratio), (1.0, 10.0));
    let flat: Vec<u32> = (0..3_000u32).filter(|&i| !reference.features[i as usize]).collect();
    assert_eq!(reference.metrics(&flat).expect("metrics").feature_share, 0.0);
    assert_eq!(top_share(&[3.0, 1.0, 3.0, 2.0], 0.5), vec![true, false, true, false]);
}

/// Distance from a point on the unit cube's surface to the nearest of its 12 edges.
fn edge_distance(p: [f64; 3]) -> f64 {
    let off = p.map(|v| v.min(1.0 - v).max(0.0));
    (0..3)
        .map(|free| {
            let (b, c) = ((free + 1) % 3, (free + 2) % 3);
            off[b].hypot(off[c])
        })
        .fold(f64::INFINITY, f64::min)
}

#[test]
fn surface_variation_features_of_a_cube_lie_on_its_edges() {
    let n = 20_000;
    let points = generate(Scene::Cube, n, 7);
    let reference = Reference::new(&f32s(&points)).expect("reference");
    // The 20-NN radius on 6 unit faces: sqrt(20 / (π n / 6)) ≈ 0.044. A point farther than
    // that from every edge has a flat neighbourhood (variation 0), so features lie within
    // it; a random surface point lies that close to an edge with probability ~ 0.33.
    let r20 = (20.0 / (std::f64::consts::PI * n as f64 / 6.0)).sqrt();
    let d: Vec<f64> = (0..n)
        .filter(|&i| reference.features[i])
        .map(|i| edge_distance(reference.points[i]))
        .collect();
    let near = d.iter().filter(|&&v| v <= r20).count() as f64 / d.len() as f64;
    let all_near = points.iter().filter(|&&p| edge_distance(p) <= r20).count() as f64 / n as f64;
    assert!(near > 0.98, "{near} of the features within {r20} of an edge");
    assert!(
        all_near < 0.5,
        "the test discriminates: {all_near} of all points are that close"
    );
}

#[test]
fn baselines_return_about_m_distinct_points() {
    let points = generate(Scene::Hinge, 5_000, 3);
    let distinct = |mut v: Vec<u32>| {
        let n = v.len();
        v.sort_unstable();
        v.dedup();
        assert_eq!(v.len(), n, "no repeats");
        assert!(v.iter().all(|&i| (i as usize) < points.len()));
        n
    };
    for m in [1, 250, 1_000] {
        assert_eq!(distinct(baselines::uniform(points.len(), m, 4)), m);
        assert_eq!(distinct(baselines::fps(&points, m, 4)), m);
        let voxel = distinct(baselines::voxel(&points, m));
        let poisson = distinct(baselines::poisson(&points, m, 4));
        for (name, got) in [("voxel", voxel), ("poisson", poisson)] {
            assert!(
                got.abs_diff(m) as f64 <= (0.02 * m as f64).max(1.0),
                "{name}: {got} for {m}"
            );
        }
    }
    assert_ne!(
        baselines::uniform(5_000, 100, 1),
        baselines::uniform(5_000, 100, 2),
        "seeded"
    );
}

#[test]
fn fps_takes_the_far_ends_of_a_line_first() {
    let line: Vec<[f64; 3]> = (0..101).map(|i| [f64::from(i), 0.0, 0.0]).collect();
    for seed in 0..5 {
        let s = baselines::fps(&line, 3, seed);
        let start = s[0];
        let far = if start <= 50 { 100 } else { 0 };
        assert_eq!(s[1], far, "the end farthest from {start}");
    }
    assert_eq!(
        baselines::fps(&line, 3, 0)[1..]
            .iter()
            .copied()
            .map(|i| i.min(100 - i))
            .min(),
        Some(0)
    );
}

#[test]
fn methods_run_end_to_end_and_order_as_designed() {
    let points = generate(Scene::Cube, 8_000, 5);
    let cloud = PointCloud::from_f64(&points).expect("cloud");
    let reference = Reference::new(cloud.positions()).expect("reference");
    let engine = Engine::cpu();
    let run = |m| evaluate(&cloud, &reference, m, 400, 1, 3, &engine).expect("evaluation");
    let results: Vec<_> = Method::ALL.iter().map(|&m| run(m)).collect();
    for r in &results {
        let n = r.metrics.kept;
        // Voxel and dart counts jump as their size crosses a value (a voxel grid aligned
        // with the cube's faces the most): within 5%.
        assert!(n.abs_diff(400) <= 20, "{}: {n}", r.method.name());
        assert!(r.metrics.chamfer_h.is_finite() && r.registration.rotation_deg.median.is_finite());
    }
    let by = |m: Method| results.iter().find(|r| r.method == m).expect("run").metrics;
    assert!(
        by(Method::Fps).hausdorff95_h < by(Method::Uniform).hausdorff95_h,
        "fps covers best"
    );
    assert!(
        by(Method::HighPass).feature_ratio > 2.0,
        "high-pass keeps edges: {:?}",
        by(Method::HighPass)
    );
    assert!(
        (by(Method::Uniform).feature_ratio - 1.0).abs() < 0.5,
        "uniform keeps ~10% features"
    );
}

#[test]
fn a_cloud_merged_with_itself_keeps_its_spacing() {
    // A 30 x 30 grid of spacing 0.01, every point twice (as room_scan1.pcd holds it).
    let grid: Vec<[f32; 3]> = (0..900)
        .map(|i| [(i % 30) as f32 * 0.01, (i / 30) as f32 * 0.01, 1.0])
        .collect();
    let twice: Vec<[f32; 3]> = grid.iter().chain(&grid).copied().collect();
    let r = Reference::new(&twice).expect("a unit from the points apart");
    assert!((r.spacing - 0.01).abs() < 1e-6, "h = {}", r.spacing);
    // Keeping one copy of every point covers the cloud exactly.
    let one: Vec<u32> = (0..900).collect();
    assert!(r.metrics(&one).expect("metrics").hausdorff95_h < 1e-9);
    let same = vec![[1.0f32, 2.0, 3.0]; 50];
    let err = Reference::new(&same).expect_err("no two positions");
    assert!(err.to_string().contains("no unit h"), "{err}");
}
