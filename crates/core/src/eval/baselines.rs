//! The classical samplers the graph filters are compared with, each returning M distinct
//! indices (or as close to M as its parameter allows):
//!
//! - [`uniform`]: M of N without replacement (a seeded partial Fisher–Yates shuffle), exactly M.
//! - [`voxel`]: the point nearest the centroid of each occupied voxel (nearest among the
//!   voxel's own points, so no point is chosen twice); the voxel size is bisected (in log
//!   scale) until the count is M or 60 steps have passed, and the closest count wins.
//! - [`fps`]: farthest point sampling from a seeded start, exactly M: each step takes the
//!   point farthest from those chosen (ties to the smaller index), O(N·M) time, O(N)
//!   memory, the distance update parallel over the points.
//! - [`poisson`]: dart throwing in a seeded random order: a point is kept when no kept point
//!   lies within r (a hash grid of cell r); r is bisected like the voxel size.
//!
//! Bisection needs the count to fall as the size grows, which holds nearly everywhere but
//! not strictly (a voxel grid shifts with its size), so the best count seen is kept.

use crate::generate::SplitMix;
use rayon::prelude::*;
use std::collections::HashMap;

/// Steps of the bisections at most.
const BISECTION_STEPS: usize = 60;

/// M indices of 0..n, uniformly without replacement (all of them when m ≥ n).
pub fn uniform(n: usize, m: usize, seed: u64) -> Vec<u32> {
    #[allow(clippy::cast_possible_truncation, reason = "clouds hold fewer than 2^32 points")]
    let mut all: Vec<u32> = (0..n as u32).collect();
    let m = m.min(n);
    let mut rng = SplitMix::new(seed);
    for i in 0..m {
        #[allow(clippy::cast_possible_truncation, reason = "below n")]
        let j = i + rng.below((n - i) as u64) as usize;
        all.swap(i, j);
    }
    all.truncate(m);
    all
}

/// The voxel-grid sample closest to M points (see the module notes).
pub fn voxel(points: &[[f64; 3]], m: usize) -> Vec<u32> {
    let (lo, hi) = bounds(points);
    let guess = typical_size(lo, hi, points.len(), m);
    bisect(m, guess, |size| voxel_at(points, lo, size))
}

/// Farthest point sampling of M points from a seeded start (see the module notes).
pub fn fps(points: &[[f64; 3]], m: usize, seed: u64) -> Vec<u32> {
    let n = points.len();
    let m = m.min(n);
    if m == 0 {
        return Vec::new();
    }
    let mut min_d2 = vec![f64::INFINITY; n];
    #[allow(clippy::cast_possible_truncation, reason = "below n")]
    let mut current = SplitMix::new(seed).below(n as u64) as usize;
    let mut out = Vec::with_capacity(m);
    for _ in 0..m {
        #[allow(clippy::cast_possible_truncation, reason = "clouds hold fewer than 2^32 points")]
        out.push(current as u32);
        let c = points[current];
        let (far, _) = min_d2
            .par_iter_mut()
            .zip(points.par_iter())
            .enumerate()
            .map(|(i, (d, p))| {
                *d = d.min(super::kdtree::dist2(*p, c));
                (i, *d)
            })
            .reduce(
                || (usize::MAX, f64::NEG_INFINITY),
                |a, b| if b.1 > a.1 || (b.1 == a.1 && b.0 < a.0) { b } else { a },
            );
        current = far;
    }
    out
}

/// The dart-throwing sample closest to M points (see the module notes).
pub fn poisson(points: &[[f64; 3]], m: usize, seed: u64) -> Vec<u32> {
    let order = uniform(points.len(), points.len(), seed);
    let (lo, hi) = bounds(points);
    let guess = typical_size(lo, hi, points.len(), m);
    bisect(m, guess, |r| darts(points, &order, lo, r))
}

/// Bisects a size (log scale) for a selection of `m` points; `select(size)` must keep
/// fewer points as the size grows (mostly). Returns the selection whose count is closest
/// to `m` (the larger on a tie).
fn bisect(m: usize, guess: f64, select: impl Fn(f64) -> Vec<u32>) -> Vec<u32> {
    let mut best: Vec<u32> = Vec::new();
    let consider = |best: &mut Vec<u32>, s: Vec<u32>| {
        let (d, db) = (s.len().abs_diff(m), best.len().abs_diff(m));
        if best.is_empty() || d < db || (d == db && s.len() > best.len()) {
            *best = s;
        }
    };
    let (mut small, mut large) = (guess, guess);
    for _ in 0..BISECTION_STEPS {
        let s = select(small);
        let done = s.len() >= m;
        consider(&mut best, s);
        if done {
            break;
        }
        small /= 2.0;
    }
    for _ in 0..BISECTION_STEPS {
        let s = select(large);
        let done = s.len() <= m;
        consider(&mut best, s);
        if done {
            break;
        }
        large *= 2.0;
    }
    for _ in 0..BISECTION_STEPS {
        if best.len() == m {
            break;
        }
        let mid = (small * large).sqrt();
        let s = select(mid);
        if s.len() > m {
            small = mid;
        } else {
            large = mid;
        }
        consider(&mut best, s);
    }
    best
}

/// The bounding box.
fn bounds(points: &[[f64; 3]]) -> ([f64; 3], [f64; 3]) {
    points.iter().fold(([f64::MAX; 3], [f64::MIN; 3]), |(lo, hi), p| {
        ([0, 1, 2].map(|a| lo[a].min(p[a])), [0, 1, 2].map(|a| hi[a].max(p[a])))
    })
}

/// A first size for `m` of `n` points on a surface filling the box: its area over m, rooted.
fn typical_size(lo: [f64; 3], hi: [f64; 3], n: usize, m: usize) -> f64 {
    let e = [0, 1, 2].map(|a| (hi[a] - lo[a]).max(1e-12));
    let area = 2.0 * (e[0] * e[1] + e[1] * e[2] + e[0] * e[2]);
    (area / m.clamp(1, n.max(1)) as f64).sqrt()
}

/// The cell of `p` in a grid of cell `size` from `lo`.
fn cell(p: [f64; 3], lo: [f64; 3], size: f64) -> [i64; 3] {
    #[allow(clippy::cast_possible_truncation, reason = "cells of a finite box")]
    [0, 1, 2].map(|a| ((p[a] - lo[a]) / size).floor() as i64)
}

/// One point per occupied voxel of `size`: the nearest to the voxel's centroid.
fn voxel_at(points: &[[f64; 3]], lo: [f64; 3], size: f64) -> Vec<u32> {
    let mut cells: HashMap<[i64; 3], ([f64; 3], usize, u32, f64)> = HashMap::new();
    for p in points {
        let e = cells
            .entry(cell(*p, lo, size))
            .or_insert(([0.0; 3], 0, 0, f64::INFINITY));
        (0..3).for_each(|a| e.0[a] += p[a]);
        e.1 += 1;
    }
    for (i, p) in points.iter().enumerate() {
        let e = cells.get_mut(&cell(*p, lo, size)).expect("every point's cell");
        let centroid = e.0.map(|s| s / e.1 as f64);
        let d = super::kdtree::dist2(*p, centroid);
        if d < e.3 {
            #[allow(clippy::cast_possible_truncation, reason = "clouds hold fewer than 2^32 points")]
            let i = i as u32;
            (e.2, e.3) = (i, d);
        }
    }
    let mut out: Vec<u32> = cells.values().map(|e| e.2).collect();
    out.sort_unstable();
    out
}

/// Points of `order` kept when no earlier kept point lies within `r`.
fn darts(points: &[[f64; 3]], order: &[u32], lo: [f64; 3], r: f64) -> Vec<u32> {
    let mut grid: HashMap<[i64; 3], Vec<u32>> = HashMap::new();
    let mut out = Vec::new();
    let r2 = r * r;
    for &i in order {
        let p = points[i as usize];
        let c = cell(p, lo, r);
        let blocked = (-1..=1).any(|dx| {
            (-1..=1).any(|dy| {
                (-1..=1).any(|dz| {
                    grid.get(&[c[0] + dx, c[1] + dy, c[2] + dz])
                        .is_some_and(|v| v.iter().any(|&j| super::kdtree::dist2(points[j as usize], p) < r2))
                })
            })
        });
        if !blocked {
            grid.entry(c).or_default().push(i);
            out.push(i);
        }
    }
    out
}
