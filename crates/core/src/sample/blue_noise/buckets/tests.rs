//! The buckets' own tests: the tree's build and the spacing's search.

use super::*;

/// The grid search gives every point the tree's spacing, bit for bit (copies included).
#[test]
fn the_spacing_on_the_grid_is_the_trees() {
    let mut s = 3u64;
    let mut next = || {
        s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (s >> 40) as f32 / (1u64 << 24) as f32
    };
    let mut points: Vec<[f32; 3]> = (0..20_000).map(|_| [next(), next(), next() * 0.05]).collect();
    // Copies: a few pairs, and one point eight times over (more than SPACING_K).
    points.extend_from_within(..100);
    points.extend(std::iter::repeat_n(points[7], 8));
    let mut tree = Buckets::new(&points);
    let rms = |near: &[f32]| (near.iter().map(|&d| f64::from(d)).sum::<f64>() / near.len() as f64).sqrt();
    let walked: Vec<f64> = (0..points.len()).map(|i| rms(&tree.nearest(i))).collect();
    let grid = tree.spacing_on_grid(rms);
    // The coordinates are back in the buckets, every one where it was.
    assert!((0..points.len()).all(|i| tree.point(i) == Some(points[tree.ids[i] as usize])));
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert!(bits(&grid) == bits(&walked), "the spacings differ");
    assert!(
        grid.iter().filter(|&&v| v == 0.0).count() >= 9,
        "the copies' spacing is 0"
    );
}

/// Halves built in parallel and appended give the serial build's preorder exactly.
#[test]
fn the_parallel_build_gives_the_serial_tree() {
    let mut s = 11u64;
    let mut next = || {
        s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (s >> 40) as f32 / (1u64 << 24) as f32
    };
    let points: Vec<[f32; 3]> = (0..20_000).map(|_| [next(), next(), next() * 0.1]).collect();
    let build = |parallel_from: usize| {
        let mut ids: Vec<u32> = (0..points.len() as u32).collect();
        let mut nodes = Vec::new();
        Buckets::split(&points, &mut ids, 0, &mut nodes, parallel_from);
        let nodes: Vec<_> = nodes.iter().map(|n| (n.lo, n.hi, n.start, n.end, n.right)).collect();
        (ids, nodes)
    };
    let serial = build(usize::MAX);
    assert!(serial.1.len() > 1000);
    for parallel_from in [64, 1000, 5000] {
        assert!(
            build(parallel_from) == serial,
            "halves in parallel from {parallel_from} points"
        );
    }
}
