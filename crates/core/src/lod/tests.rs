use super::*;
use crate::generate::{generate, Scene};

fn config(node_points: usize, sampler: SamplerKind) -> LodConfig {
    LodConfig {
        node_points,
        sampler,
        ..LodConfig::default()
    }
}

fn cloud(n: usize) -> (Vec<[f64; 3]>, Vec<f32>) {
    let xyz = generate(Scene::Cube, n, 3);
    // Scores that vary over the cloud: the distance from the centre's plane.
    let scores = xyz.iter().map(|p| (p[0] as f32).abs() + 0.01).collect();
    (xyz, scores)
}

#[test]
fn morton_interleaves_x_y_z_from_bit_zero() {
    let naive = |c: [u32; 3]| {
        let mut m = 0u64;
        for b in 0..DEPTH {
            for (a, v) in c.iter().enumerate() {
                m |= u64::from((v >> b) & 1) << (3 * b + a as u32);
            }
        }
        m
    };
    for c in [
        [0, 0, 0],
        [1, 0, 0],
        [0, 1, 0],
        [0, 0, 1],
        [0x1f_ffff, 0, 0x15_5555],
        [12345, 678_901, 2_000_000],
    ] {
        assert_eq!(morton(c), naive(c), "{c:?}");
    }
}

#[test]
fn every_point_lies_once_in_a_node_whose_cube_holds_it() {
    let (xyz, scores) = cloud(20_000);
    for sampler in [SamplerKind::BlueNoise, SamplerKind::Uniform, SamplerKind::Distinct] {
        let lod = build(&xyz, &scores, 0.0, &config(1_000, sampler), &Progress::default()).unwrap();
        let mut seen = vec![0u8; xyz.len()];
        for node in &lod.nodes {
            assert!(!node.points.is_empty() && node.points.len() <= 1_000);
            for &i in &node.points {
                seen[i as usize] += 1;
                let cell = cell(&lod.cube, &xyz[i as usize]);
                let shift = DEPTH - node.level;
                assert_eq!(
                    cell.map(|c| c >> shift),
                    node.xyz,
                    "{sampler}: point {i} outside its node"
                );
            }
        }
        assert!(seen.iter().all(|&s| s == 1), "{sampler}: a point missing or twice");
        assert!(
            lod.depth() >= 2,
            "{sampler}: 20,000 points in nodes of 1,000 need several levels"
        );
    }
}

#[test]
fn a_node_keeps_its_share_and_a_small_subtree_is_one_leaf() {
    let (xyz, scores) = cloud(20_000);
    let lod = build(
        &xyz,
        &scores,
        0.0,
        &config(1_000, SamplerKind::BlueNoise),
        &Progress::default(),
    )
    .unwrap();
    assert_eq!(lod.nodes[0].level, 0);
    assert_eq!(lod.nodes[0].points.len(), 1_000, "ceil(0.25 n) capped at node_points");
    // Subtree sizes, bottom up: a node with children had more than node_points below it,
    // and kept ceil(r n) of them capped; a childless node kept its whole subtree.
    let key = |n: &LodNode| (n.level, n.xyz);
    let mut subtree: std::collections::HashMap<(u32, [u32; 3]), usize> = std::collections::HashMap::new();
    for node in lod.nodes.iter().rev() {
        let own = node.points.len();
        let below = subtree.get(&key(node)).copied().unwrap_or(0);
        let n = own + below;
        if below == 0 {
            assert!(n <= 1_000, "a leaf of {n} points");
        } else {
            let k = (0.25 * n as f64).ceil().min(1_000.0) as usize;
            assert_eq!(own, k, "node {:?} of a subtree of {n}", key(node));
        }
        if node.level > 0 {
            let parent = (node.level - 1, node.xyz.map(|c| c / 2));
            *subtree.entry(parent).or_default() += n;
        }
    }
}

#[test]
fn the_top_sampler_puts_the_highest_scores_in_the_root() {
    let (xyz, _) = cloud(5_000);
    // Distinct scores (no ties to break).
    let scores: Vec<f32> = (0..5_000u32).map(|i| ((i * 7919) % 5_000) as f32 + 1.0).collect();
    let lod = build(&xyz, &scores, 0.0, &config(500, SamplerKind::Top), &Progress::default()).unwrap();
    let mut ranked: Vec<u32> = (0..5_000).collect();
    ranked.sort_by(|&a, &b| scores[b as usize].total_cmp(&scores[a as usize]).then(a.cmp(&b)));
    let mut root = lod.nodes[0].points.clone();
    root.sort_unstable();
    let mut best = ranked[..500].to_vec();
    best.sort_unstable();
    assert_eq!(root, best);
}

#[test]
fn same_seed_same_octree_and_another_seed_another() {
    let (xyz, scores) = cloud(30_000);
    let at = |seed| {
        let c = LodConfig {
            seed,
            ..config(600, SamplerKind::BlueNoise)
        };
        build(&xyz, &scores, 0.0, &c, &Progress::default()).unwrap()
    };
    assert_eq!(at(4), at(4));
    assert_ne!(at(4).nodes[0].points, at(5).nodes[0].points);
}

#[test]
fn identical_points_stop_at_the_deepest_level() {
    let xyz = vec![[1.0, 2.0, 3.0]; 300];
    let lod = build(
        &xyz,
        &[1.0; 300],
        1e-3,
        &config(10, SamplerKind::Uniform),
        &Progress::default(),
    )
    .unwrap();
    assert_eq!(lod.nodes.iter().map(|n| n.points.len()).sum::<usize>(), 300);
    assert!(lod.depth() <= DEPTH);
    assert!(lod.cube.halfsize > 0.0);
}

#[test]
fn bad_settings_are_errors() {
    let (xyz, scores) = cloud(100);
    for c in [
        LodConfig {
            ratio_per_level: 0.0,
            ..LodConfig::default()
        },
        LodConfig {
            ratio_per_level: 1.5,
            ..LodConfig::default()
        },
        LodConfig {
            node_points: 0,
            ..LodConfig::default()
        },
        config(10, SamplerKind::Iid),
    ] {
        assert!(build(&xyz, &scores, 0.0, &c, &Progress::default()).is_err(), "{c:?}");
    }
    assert!(build(&xyz, &scores[..50], 0.0, &LodConfig::default(), &Progress::default()).is_err());
}
