//! The elimination's own tests: evenness, densities, blocks.

use super::*;

fn grid(side: usize, step: f32) -> Vec<[f32; 3]> {
    let mut p = Vec::new();
    for y in 0..side {
        for x in 0..side {
            #[allow(clippy::cast_precision_loss, reason = "small grid")]
            p.push([x as f32 * step, y as f32 * step, 0.0]);
        }
    }
    p
}

/// Largest distance from any point of `all` to its nearest kept one.
fn cover(all: &[[f32; 3]], kept: &[[f32; 3]]) -> f32 {
    all.iter()
        .map(|a| {
            kept.iter()
                .map(|k| (0..3).map(|i| (a[i] - k[i]).powi(2)).sum::<f32>())
                .fold(f32::MAX, f32::min)
                .sqrt()
        })
        .fold(0.0, f32::max)
}

#[test]
fn equal_radii_on_a_grid_keep_an_even_subset() {
    // 32 x 32 grid thinned to 1/4: a blue-noise subset leaves no hole much larger
    // than its spacing (2 steps); the best of random quarters leaves holes of 3 or more.
    let points = grid(32, 1.0);
    let alive = eliminate(points.clone(), vec![4.0; points.len()], 256);
    let kept: Vec<[f32; 3]> = points.iter().zip(&alive).filter(|(_, &a)| a).map(|(p, _)| *p).collect();
    assert_eq!(kept.len(), 256);
    let hole = cover(&points, &kept);
    assert!(hole <= 2.3, "largest hole {hole}");
}

#[test]
fn small_radii_keep_their_points_dense() {
    // The left half asks for four times the density of the right (ratio 1 against 4
    // out of the same pool): it keeps about four times the points.
    let points = grid(40, 1.0);
    let ratio: Vec<f64> = points.iter().map(|p| if p[0] < 20.0 { 2.0 } else { 8.0 }).collect();
    let alive = eliminate(points.clone(), ratio, 400);
    let left = points.iter().zip(&alive).filter(|(p, &a)| a && p[0] < 20.0).count();
    let right = 400 - left;
    assert!(
        (2.5..6.0).contains(&(left as f64 / right as f64)),
        "{left} against {right}"
    );
}

/// Kept shares of the points within `band` of another block's box, and of the rest.
fn kept_near_edges(points: &[[f32; 3]], alive: &[bool], block_points: usize, band: f64) -> (f64, f64) {
    let tree = Buckets::new(points);
    let blocks = tree.blocks(block_points);
    assert!(blocks.len() >= 16, "{} blocks", blocks.len());
    let (mut near, mut far) = ([0usize; 2], [0usize; 2]);
    for slot in 0..points.len() {
        let p = tree.position(slot);
        let own = blocks.iter().position(|b| (b.start..b.end).contains(&slot)).unwrap();
        let edge = blocks
            .iter()
            .enumerate()
            .any(|(c, b)| c != own && b.gap(p) <= band * band);
        let count = if edge { &mut near } else { &mut far };
        count[0] += 1;
        count[1] += usize::from(alive[tree.ids[slot] as usize]);
    }
    #[allow(clippy::cast_precision_loss, reason = "small counts")]
    let share = |c: [usize; 2]| c[1] as f64 / c[0] as f64;
    (share(near), share(far))
}

#[test]
fn blocks_leave_no_seam_and_keep_the_whole_pools_evenness() {
    // 160 x 160 grid in 16 blocks of 1,600, thinned to a quarter: as even as the
    // whole pool's elimination, and the points near the blocks' edges are kept at the
    // same rate as the others (a block whose inner points counted the waiting edge's
    // full density kept 0.20 there against 0.26).
    let points = grid(160, 1.0);
    let m = points.len() / 4;
    let whole = eliminate_in_blocks(points.clone(), vec![4.0; points.len()], m, usize::MAX);
    let blocked = eliminate_in_blocks(points.clone(), vec![4.0; points.len()], m, 1024);
    assert_ne!(whole, blocked, "the blocks ran");
    for alive in [&whole, &blocked] {
        let kept: Vec<[f32; 3]> = points.iter().zip(alive).filter(|(_, &a)| a).map(|(p, _)| *p).collect();
        assert_eq!(kept.len(), m);
        let hole = cover(&points, &kept);
        assert!(hole <= 2.3, "largest hole {hole}");
    }
    for alive in [&whole, &blocked] {
        // 3 steps: the edge points and the first inner ones beside them.
        let (near, far) = kept_near_edges(&points, alive, 1024, 3.0);
        assert!(
            (near / far - 1.0).abs() < 0.08,
            "kept {near:.3} near the edges against {far:.3}"
        );
    }
    // The same on thinner blocks of a denser left half, as dense as the whole pool's run
    // keeps it: the left half asks for four times the density (ratio 2 against 8), 6,400
    // against 1,600 of the points.
    let ratio: Vec<f64> = points.iter().map(|p| if p[0] < 80.0 { 2.0 } else { 8.0 }).collect();
    let left_of = |block_points: usize| {
        let alive = eliminate_in_blocks(points.clone(), ratio.clone(), 8000, block_points);
        assert_eq!(alive.iter().filter(|&&a| a).count(), 8000);
        points.iter().zip(&alive).filter(|(p, &a)| a && p[0] < 80.0).count()
    };
    let (whole, blocked) = (left_of(usize::MAX), left_of(1024));
    #[allow(clippy::cast_precision_loss, reason = "small counts")]
    let share = |left: usize| left as f64 / (8000 - left) as f64;
    assert!(
        (3.0..5.0).contains(&share(blocked)),
        "{blocked} against {}",
        8000 - blocked
    );
    assert!(
        (share(blocked) / share(whole) - 1.0).abs() < 0.1,
        "{blocked} against {whole} on the left"
    );
}

#[test]
fn blocks_depend_on_the_points_not_on_the_threads() {
    let points = grid(100, 1.0);
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| eliminate_in_blocks(points.clone(), vec![4.0; points.len()], 2500, 512))
    };
    assert_eq!(run(1), run(3));
}

#[test]
fn duplicates_crowd_each_other() {
    let mut points = grid(10, 1.0);
    points.extend(std::iter::repeat_n([4.0, 4.0, 0.0], 20));
    let alive = eliminate(points.clone(), vec![4.0; points.len()], 25);
    let dups = alive[100..].iter().filter(|&&a| a).count();
    assert!(dups <= 1, "{dups} copies of one point kept");
}

#[test]
fn thousands_of_copies_leave_first_and_m_is_still_reached() {
    // A scanner's missing returns at its origin: 5,000 copies of one point in a grid.
    let mut points = grid(10, 1.0);
    points.extend(std::iter::repeat_n([4.0, 4.0, 0.0], 5_000));
    let n = points.len();
    let alive = eliminate(points.clone(), vec![4.0; n], 25);
    assert_eq!(alive.iter().filter(|&&a| a).count(), 25);
    let copies = alive[100..].iter().filter(|&&a| a).count();
    assert!(copies <= 1, "{copies} copies of one point kept");
    // When M needs copies, they stay: M = 90 of a 4-point grid and 100 copies.
    let mut points = grid(2, 1.0);
    points.extend(std::iter::repeat_n([0.5, 0.5, 0.0], 100));
    let alive = eliminate(points.clone(), vec![4.0; points.len()], 90);
    assert_eq!(alive.iter().filter(|&&a| a).count(), 90);
    // Without large groups nothing is flagged.
    let tree = Buckets::new(&grid(20, 1.0));
    assert!(tree.surplus_copies(COPIES_KEPT, 100).is_none());
    let mut points = grid(20, 1.0);
    points.extend(std::iter::repeat_n([3.0, 3.0, 0.0], 200));
    let surplus = Buckets::new(&points)
        .surplus_copies(COPIES_KEPT, usize::MAX)
        .expect("copies");
    let flagged = surplus.iter().filter(|&&f| f).count();
    assert!(
        (200 - COPIES_KEPT - 2 * 16..=200 - COPIES_KEPT).contains(&flagged),
        "{flagged}"
    );
    assert!(!surplus[..400].iter().any(|&f| f), "a grid point flagged");
}

#[test]
fn blocks_keep_m_when_the_edges_should_stay_and_the_rest_leave() {
    // Stays of 1 on the rows along the blocks' edges and of 1/16 elsewhere, and M = 0.9 n:
    // by the stays' shares the blocks would keep about a third of M inside, and the points
    // outside them (about a third of n) could not make up the rest.
    let points = grid(160, 1.0);
    let tree = Buckets::new(&points);
    let blocks = tree.blocks(1024);
    let mut ratio = vec![16.0; points.len()];
    for (slot, &id) in tree.ids.iter().enumerate() {
        let p = tree.position(slot);
        let own = blocks.iter().position(|b| (b.start..b.end).contains(&slot)).unwrap();
        if blocks.iter().enumerate().any(|(c, b)| c != own && b.gap(p) <= 1.0) {
            ratio[id as usize] = 1.0;
        }
    }
    let m = points.len() * 9 / 10;
    let alive = eliminate_in_blocks(points, ratio, m, 1024);
    assert_eq!(alive.iter().filter(|&&a| a).count(), m);
}

#[test]
fn the_levels_leave_only_the_roots_plane_at_full_density() {
    // 160 x 160 grid in 16 blocks, a quarter to stay: after the blocks and the levels above
    // them, only the band along the root's own plane waits at full density for the whole
    // pool's pass; along every deeper plane the points are as thin as inside the blocks
    // (after the blocks alone those bands stay whole, and this fails).
    let points = grid(160, 1.0);
    let (n, m) = (points.len(), points.len() / 4);
    let mut tree = Buckets::new(&points);
    let ratio = vec![4.0; n];
    let radius = tree.radii(&ratio);
    tree.set_radii(&radius, REACH);
    let depth = tree.block_depth(1024);
    assert_eq!(depth, 4);
    let mut alive = vec![true; n];
    blocks::Levels::new(&tree, &radius, &ratio, m).thin(depth, &mut alive);
    let halves = tree.nodes_at(1);
    let band = 2.0 * REACH * radius.iter().fold(0.0, |a: f64, &r| a.max(r)) * 1.01;
    let (mut far, mut far_kept, mut near) = (0usize, 0usize, 0usize);
    for (slot, &kept) in alive.iter().enumerate() {
        let p = tree.position(slot);
        let own = halves.iter().position(|h| (h.start..h.end).contains(&slot)).unwrap();
        if halves[1 - own].gap(p) <= band * band {
            near += 1;
        } else {
            far += 1;
            far_kept += usize::from(kept);
        }
    }
    #[allow(clippy::cast_precision_loss, reason = "small counts")]
    let share = far_kept as f64 / far as f64;
    // SLACK times the quarter, and a little for each part's rounding up.
    assert!(share < 0.25 * 1.25 * 1.05, "kept {share:.3} away from the root's plane");
    let left = alive.iter().filter(|&&a| a).count();
    assert!(left >= m, "{left} left for {m}");
    assert!(near < n / 4, "{near} points along the root's plane");
}
