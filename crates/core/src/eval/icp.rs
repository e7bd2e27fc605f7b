//! Registration as a downstream task: how well a sample still lets two overlapping scans be
//! aligned by ICP.
//!
//! The cloud is split by x into A = [min, 60%] and B = [40%, max] of its x range (20% of
//! the range in common). B's kept points are moved by a known rigid motion (a rotation of
//! [`ROTATION_DEGREES`] about a random axis through their centroid, then a shift of
//! [`SHIFT_H`] h in a random direction; seeded), and point-to-point ICP aligns them back
//! to A's kept points. Each iteration pairs every moving point with its nearest target
//! point, keeps the closest pairs in the share of B's kept points that lie in the overlap
//! (trimmed ICP with the overlap known, D. Chetverikov et al., ICPR 2002: the pairs beyond
//! the overlap have no true partner) and solves the closed form of B. K. P. Horn (JOSA A 4,
//! 1987): the rotation is the quaternion of the largest eigenvalue of a 4 × 4 symmetric
//! matrix. The errors are those of the composed motion (estimate after truth, the identity
//! when exact): its rotation angle in degrees and the displacement of B's centroid in h.
//! In the overlap both parts hold the same kept points, so the errors measure whether ICP
//! finds the right basin on the sample's shape, not sensor noise.

use super::kdtree::KdTree;
use super::linalg::{quaternion, rotation_degrees, sym_eigen, Rigid};
use crate::error::{invalid, Result};
use crate::generate::SplitMix;
use rayon::prelude::*;

/// The rotation of each trial's motion, in degrees.
pub const ROTATION_DEGREES: f64 = 3.0;
/// The shift of each trial's motion, in units of h.
pub const SHIFT_H: f64 = 3.0;
/// Iterations at most.
pub const MAX_ITERATIONS: usize = 100;

/// Median, smallest and largest of a set of values.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Spread {
    /// The median (the mean of the middle two for an even count).
    pub median: f64,
    /// The smallest.
    pub min: f64,
    /// The largest.
    pub max: f64,
}

impl Spread {
    /// The spread of `values` (all NaN when empty).
    pub fn of(values: &[f64]) -> Self {
        let mut v = values.to_vec();
        v.sort_by(f64::total_cmp);
        let n = v.len();
        if n == 0 {
            return Self {
                median: f64::NAN,
                min: f64::NAN,
                max: f64::NAN,
            };
        }
        Self {
            median: (v[(n - 1) / 2] + v[n / 2]) / 2.0,
            min: v[0],
            max: v[n - 1],
        }
    }
}

/// Registration errors over the trials.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Registration {
    /// Trials run.
    pub trials: usize,
    /// Displacement error of B's kept centroid, in h.
    pub translation_h: Spread,
    /// Rotation error, in degrees.
    pub rotation_deg: Spread,
    /// ICP iterations per trial.
    pub iterations: Spread,
}

/// The two parts' kept points and the overlap share of B's.
pub(crate) struct Split {
    pub(crate) target: Vec<[f64; 3]>,
    pub(crate) source: Vec<[f64; 3]>,
    pub(crate) overlap: f64,
}

/// Splits `kept` (coordinates) into A and B by the x range of the whole cloud `points`
/// (see the module notes).
pub(crate) fn split(points: &[[f64; 3]], kept: &[[f64; 3]]) -> Result<Split> {
    let (lo, hi) = points
        .iter()
        .fold((f64::MAX, f64::MIN), |(lo, hi), p| (lo.min(p[0]), hi.max(p[0])));
    let (a_max, b_min) = (lo + 0.6 * (hi - lo), lo + 0.4 * (hi - lo));
    let pick = |keep: &dyn Fn(f64) -> bool| -> Vec<[f64; 3]> { kept.iter().copied().filter(|p| keep(p[0])).collect() };
    let target = pick(&|x| x <= a_max);
    let source = pick(&|x| x >= b_min);
    if target.len() < 3 || source.len() < 3 {
        return Err(invalid(
            "kept points",
            kept.len(),
            "registration needs at least 3 kept points in each part",
        ));
    }
    let shared = source.iter().filter(|p| p[0] <= a_max).count();
    let overlap = shared as f64 / source.len() as f64;
    Ok(Split {
        target,
        source,
        overlap,
    })
}

/// Runs `trials` registrations of the kept points of `points` (indices; unit `h`), with
/// motions drawn from `seed` (the same motions for every sample of the same seed).
pub fn register(points: &[[f64; 3]], kept: &[u32], h: f64, trials: usize, seed: u64) -> Result<Registration> {
    let kept: Vec<[f64; 3]> = kept.iter().map(|&i| points[i as usize]).collect();
    register_points(points, &kept, h, trials, seed)
}

/// [`register`] for kept points given as coordinates (not necessarily points of the cloud
/// `points`, whose x range still sets the split): the same split, motions and ICP.
pub fn register_points(
    points: &[[f64; 3]],
    kept: &[[f64; 3]],
    h: f64,
    trials: usize,
    seed: u64,
) -> Result<Registration> {
    let parts = split(points, kept)?;
    let tree = KdTree::new(parts.target.clone());
    let n = parts.source.len() as f64;
    let centre = [0, 1, 2].map(|a| parts.source.iter().map(|p| p[a]).sum::<f64>() / n);
    let mut rng = SplitMix::new(seed);
    let (mut t_err, mut r_err, mut iters) = (Vec::new(), Vec::new(), Vec::new());
    for _ in 0..trials {
        let axis = unit_vector(&mut rng);
        let shift = unit_vector(&mut rng).map(|v| v * SHIFT_H * h);
        let truth = Rigid::about(axis, ROTATION_DEGREES.to_radians(), centre, shift);
        let moved: Vec<[f64; 3]> = parts.source.iter().map(|&p| truth.apply(p)).collect();
        let (estimate, iterations) = icp(&moved, &tree, parts.overlap, h);
        let error = estimate.after(&truth);
        let c = error.apply(centre);
        let d = ((0..3).map(|a| (c[a] - centre[a]).powi(2)).sum::<f64>()).sqrt();
        t_err.push(d / h);
        r_err.push(rotation_degrees(&error.rotation));
        iters.push(iterations as f64);
    }
    Ok(Registration {
        trials,
        translation_h: Spread::of(&t_err),
        rotation_deg: Spread::of(&r_err),
        iterations: Spread::of(&iters),
    })
}

/// A random unit vector, uniform on the sphere (normalised Gaussians).
fn unit_vector(rng: &mut SplitMix) -> [f64; 3] {
    loop {
        let v = [rng.normal(), rng.normal(), rng.normal()];
        let n = v.iter().map(|x| x * x).sum::<f64>().sqrt();
        if n > 1e-9 {
            return v.map(|x| x / n);
        }
    }
}

/// Trimmed point-to-point ICP of `source` onto the points of `target`, keeping the
/// `overlap` share of closest pairs; stops when a step moves by less than 1e-9 h and 1e-9
/// degrees, or after [`MAX_ITERATIONS`]. Returns the motion source -> target and the
/// iterations run.
pub fn icp(source: &[[f64; 3]], target: &KdTree, overlap: f64, h: f64) -> (Rigid, usize) {
    #[allow(
        clippy::cast_possible_truncation,
        clippy::cast_sign_loss,
        reason = "a count up to len"
    )]
    let keep = ((overlap * source.len() as f64).ceil() as usize).clamp(3.min(source.len()), source.len());
    let mut estimate = Rigid::IDENTITY;
    for iteration in 1..=MAX_ITERATIONS {
        let mut pairs: Vec<(f64, [f64; 3], [f64; 3])> = source
            .par_iter()
            .map(|&p| {
                let s = estimate.apply(p);
                let n = target.nearest(s, None).expect("a target point");
                (n.dist2, s, target.point(n.index))
            })
            .collect();
        if keep < pairs.len() {
            pairs.select_nth_unstable_by(keep, |a, b| a.0.total_cmp(&b.0));
            pairs.truncate(keep);
        }
        let step = horn(&pairs);
        estimate = step.after(&estimate);
        let moved = step.translation.iter().map(|t| t * t).sum::<f64>().sqrt();
        if moved < 1e-9 * h && rotation_degrees(&step.rotation) < 1e-9 {
            return (estimate, iteration);
        }
    }
    (estimate, MAX_ITERATIONS)
}

/// The rigid motion that best maps each pair's first point onto its second (least
/// squares), by Horn's quaternion method.
pub fn horn(pairs: &[(f64, [f64; 3], [f64; 3])]) -> Rigid {
    let n = pairs.len() as f64;
    let sc = [0, 1, 2].map(|a| pairs.iter().map(|p| p.1[a]).sum::<f64>() / n);
    let tc = [0, 1, 2].map(|a| pairs.iter().map(|p| p.2[a]).sum::<f64>() / n);
    let mut m = [[0.0; 3]; 3];
    for (_, s, t) in pairs {
        for r in 0..3 {
            for c in 0..3 {
                m[r][c] += (s[r] - sc[r]) * (t[c] - tc[c]);
            }
        }
    }
    let [[sxx, sxy, sxz], [syx, syy, syz], [szx, szy, szz]] = m;
    let k = [
        [sxx + syy + szz, syz - szy, szx - sxz, sxy - syx],
        [syz - szy, sxx - syy - szz, sxy + syx, szx + sxz],
        [szx - sxz, sxy + syx, -sxx + syy - szz, syz + szy],
        [sxy - syx, szx + sxz, syz + szy, -sxx - syy + szz],
    ];
    let (_, vectors) = sym_eigen(k);
    let q = vectors[3];
    let norm = q.iter().map(|v| v * v).sum::<f64>().sqrt();
    let rotation = quaternion(q.map(|v| v / norm));
    let rs = super::linalg::mat_vec(&rotation, sc);
    Rigid {
        rotation,
        translation: [0, 1, 2].map(|a| tc[a] - rs[a]),
    }
}
