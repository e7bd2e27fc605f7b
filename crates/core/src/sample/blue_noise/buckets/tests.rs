//! The buckets' own tests: the tree's build and the spacing's search.

use super::*;

/// The grid search gives every point the tree's spacing, bit for bit (copies included).
#[test]
fn the_spacing_on_the_grid_is_the_trees() {
    let mut points = crate::generate::box_points(20_000, 3, 0.05);
    // Copies: a few pairs, and one point eight times over (more than SPACING_K).
    points.extend_from_within(..100);
    points.extend(std::iter::repeat_n(points[7], 8));
    let rms = |near: &[f32]| (near.iter().map(|&d| f64::from(d)).sum::<f64>() / near.len().max(1) as f64).sqrt();
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    let mut tree = Buckets::new(&points);
    let walked: Vec<f64> = (0..points.len()).map(|i| rms(&walk(&tree, i))).collect();
    let grid = tree.spacing_on_grid(rms);
    // The coordinates are back in the buckets, every one where it was.
    assert!((0..points.len()).all(|i| tree.point(i) == Some(points[tree.ids[i] as usize])));
    assert!(bits(&grid) == bits(&walked), "the spacings differ");
    assert!(
        grid.iter().filter(|&&v| v == 0.0).count() >= 9,
        "the copies' spacing is 0"
    );
    // Sets of at most SPACING_K + 1 points: each point's spacing over all the others.
    for n in 1..=SPACING_K + 1 {
        let mut tree = Buckets::new(&points[..n]);
        let walked: Vec<f64> = (0..n).map(|i| rms(&walk(&tree, i))).collect();
        assert!(bits(&tree.spacing_on_grid(rms)) == bits(&walked), "{n} points");
    }
}

/// The reference: the squared distances (f32) from the point at `slot` to its
/// [`SPACING_K`] nearest others (fewer in a smaller set), ascending, by a walk down the tree.
fn walk(tree: &Buckets, slot: usize) -> Vec<f32> {
    let q = tree.point(slot).expect("before any removal");
    let [x, y, z] = &tree.live;
    let mut best: Vec<f32> = Vec::with_capacity(SPACING_K + 1);
    let mut stack = vec![0usize];
    while let Some(at) = stack.pop() {
        let node = &tree.nodes[at];
        let bound = if best.len() < SPACING_K {
            f32::INFINITY
        } else {
            best[SPACING_K - 1]
        };
        if node.gap(q) > bound {
            continue;
        }
        if node.right == 0 {
            // Before any removal, position j holds slot j.
            for j in (node.start as usize..node.end as usize).filter(|&j| j != slot) {
                let (dx, dy, dz) = (x[j] - q[0], y[j] - q[1], z[j] - q[2]);
                let d2 = dx * dx + dy * dy + dz * dz;
                if best.len() < SPACING_K || d2 < best[SPACING_K - 1] {
                    let at = best.partition_point(|&b| b <= d2);
                    best.insert(at, d2);
                    best.truncate(SPACING_K);
                }
            }
        } else {
            stack.extend([node.right as usize, at + 1]);
        }
    }
    best
}

/// Halves built in parallel and appended give the serial build's preorder exactly.
#[test]
fn the_parallel_build_gives_the_serial_tree() {
    let points = crate::generate::box_points(20_000, 11, 0.1);
    let build = |parallel_from: usize| {
        let mut ids: Vec<Item> = points.iter().zip(0..).map(|(&p, i)| (p, i)).collect();
        let mut nodes = Vec::new();
        Buckets::split(&mut ids, 0, &mut nodes, parallel_from);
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

/// The AVX2 scan meets the same points at the same squared distances, in the same order,
/// as the plain one, before and after removals (removed points' old coordinates still lie
/// past a bucket's remaining ones, in the lanes the scan must ignore).
#[test]
fn the_avx2_scan_is_the_plain_one() {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        assert!(
            Buckets::new(&[[0.0; 3]; 2]).avx2,
            "AVX2 is there, so the scan must use it"
        );
    }
    let points = crate::generate::box_points(20_000, 5, 0.05);
    let mut tree = Buckets::new(&points);
    // Radii of a few sizes, by slot, so that the bounds differ from bucket to bucket.
    let radius: Vec<f64> = (0..points.len()).map(|s| 0.004 * (1 + s % 5) as f64).collect();
    tree.set_radii(&radius, 1.25);
    let calls = |tree: &Buckets, plain: bool| {
        let mut met: Vec<(usize, usize, u64)> = Vec::new();
        for from in (0..points.len()).step_by(7) {
            let r = 2.5 * radius[from];
            let bound = |rj: f32| (2.0 * rj).powi(2);
            let each = &mut |j: usize, d2: f64| met.push((from, j, d2.to_bits()));
            if plain {
                tree.within_plain(from, r * r, bound, each);
            } else {
                tree.within(from, r * r, bound, each);
            }
        }
        met
    };
    let before = calls(&tree, true);
    assert!(
        before.len() > 20 * points.len() / 7,
        "the queries meet a few neighbours each"
    );
    assert!(calls(&tree, false) == before, "before any removal");
    for slot in (0..points.len()).filter(|s| s % 3 != 1) {
        tree.remove(slot);
    }
    let after = calls(&tree, true);
    assert!(!after.is_empty() && after.len() < before.len() / 2);
    assert!(calls(&tree, false) == after, "after removals");
}

#[test]
fn kept_buckets_answer_as_the_buckets_with_the_rest_removed() {
    let points = crate::generate::box_points(20_000, 9, 0.05);
    let radius: Vec<f64> = (0..points.len()).map(|s| 0.004 * (1 + s % 4) as f64).collect();
    // A third of the points kept, more densely in some buckets than in others.
    let keep: Vec<bool> = (0..points.len()).map(|s| s % 3 == 0 || s % 64 < 5).collect();
    let (mut removed, mut kept) = (Buckets::new(&points), Buckets::new(&points));
    removed.set_radii(&radius, 1.25);
    kept.set_radii(&radius, 1.25);
    for slot in (0..points.len()).filter(|&s| !keep[s]) {
        removed.remove(slot);
    }
    kept.keep(&keep);
    let old: Vec<usize> = (0..points.len()).filter(|&s| keep[s]).collect();
    let mut new_of = vec![usize::MAX; points.len()];
    for (t, &s) in old.iter().enumerate() {
        new_of[s] = t;
    }
    assert_eq!(kept.ids, old.iter().map(|&s| removed.ids[s]).collect::<Vec<_>>());
    let mut met = 0;
    for (t, &s) in old.iter().enumerate().step_by(5) {
        let r = 2.5 * radius[s];
        let bound = |rj: f32| (2.0 * rj).powi(2);
        let (mut a, mut b) = (Vec::new(), Vec::new());
        removed.within(s, r * r, bound, &mut |j, d2| a.push((new_of[j], d2.to_bits())));
        kept.within(t, r * r, bound, &mut |j, d2| b.push((j, d2.to_bits())));
        assert_eq!(a, b, "the query from slot {s} (now {t})");
        met += a.len();
    }
    assert!(met > 4 * old.len() / 5, "the queries meet a few neighbours each");
    // And removals go on as before.
    removed.remove(old[10]);
    kept.remove(10);
    let (mut a, mut b) = (Vec::new(), Vec::new());
    removed.within(old[11], 1.0, |_| 1.0, &mut |j, d2| a.push((new_of[j], d2.to_bits())));
    kept.within(11, 1.0, |_| 1.0, &mut |j, d2| b.push((j, d2.to_bits())));
    assert!(a == b && !a.is_empty());
}
