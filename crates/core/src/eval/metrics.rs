//! The cloud's reference geometry (spacing h, local covariances, normals, surface
//! variation) and the metrics of one kept subset against it.
//!
//! Every distance is in units of h, the median over the cloud's points of the distance to
//! the nearest other point (when over half the points have an exact duplicate, to the
//! nearest point at another position). The local geometry of a point comes from the covariance of its
//! [`NEIGHBOURS`] nearest points (itself included): the eigenvector of the smallest
//! eigenvalue is its normal (sign-free), λ0 / (λ0 + λ1 + λ2) its surface variation (Pauly,
//! Gross, Kobbelt, "Efficient simplification of point-sampled surfaces", 2002): 0 on a
//! plane, up to 1/3 for an isotropic spread, large on edges and corners.

use super::kdtree::{KdTree, Near};
use super::linalg::sym_eigen;
use crate::error::{invalid, Result};
use rayon::prelude::*;

/// Neighbours (the point itself included) of each point's covariance.
pub const NEIGHBOURS: usize = 20;

/// The share of the cloud, by surface variation, that counts as features.
pub const FEATURE_SHARE: f64 = 0.10;

/// The cloud as every method is measured against it.
#[derive(Debug, Clone)]
pub struct Reference {
    /// The cloud's coordinates (f64).
    pub points: Vec<[f64; 3]>,
    /// The unit h: the median nearest-neighbour distance (see the module).
    pub spacing: f64,
    /// Each point's surface variation λ0 / (λ0 + λ1 + λ2), 0 to 1/3.
    pub variation: Vec<f64>,
    /// Each point's unit normal (the smallest eigenvector; its sign is arbitrary).
    pub normals: Vec<[f64; 3]>,
    /// Whether each point is among the ⌈N × [`FEATURE_SHARE`]⌉ of largest variation (ties
    /// by smaller index).
    pub features: Vec<bool>,
    tree: KdTree,
}

/// How well a kept subset represents the cloud.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Metrics {
    /// Distinct kept points.
    pub kept: usize,
    /// (mean over cloud points of the distance to the nearest kept point + mean over kept
    /// points of the distance to the nearest cloud point) / 2, in h. The second term is 0
    /// for a subset of the cloud (each kept point is a cloud point); it is computed anyway,
    /// and it is not 0 for kept points given as coordinates ([`super::external`]).
    pub chamfer_h: f64,
    /// The 95th percentile (nearest rank) over cloud points of the distance to the nearest
    /// kept point, in h.
    pub hausdorff95_h: f64,
    /// The share of kept points that are features (see [`Reference::features`]).
    pub feature_share: f64,
    /// `feature_share` / [`FEATURE_SHARE`]: 1 is what a uniform sample expects.
    pub feature_ratio: f64,
    /// Mean angle in degrees between each cloud point's normal and the normal of its
    /// nearest kept point (sign-free: the angle of |cos|).
    pub normal_deviation_deg: f64,
}

impl Reference {
    /// Computes the spacing and the local geometry of `points` (at least 2 points).
    pub fn new(points: &[[f32; 3]]) -> Result<Self> {
        if points.len() < 2 {
            return Err(invalid("cloud", points.len(), "evaluation needs at least 2 points"));
        }
        let points: Vec<[f64; 3]> = points.iter().map(|p| p.map(f64::from)).collect();
        let tree = KdTree::new(points.clone());
        let spacing = spacing(&tree, &points);
        if spacing <= 0.0 {
            return Err(invalid(
                "cloud",
                "median spacing 0",
                "every point's nearest neighbours are at its own position: no unit h",
            ));
        }
        let (variation, normals): (Vec<f64>, Vec<[f64; 3]>) = points
            .par_iter()
            .map(|&p| local_shape(&tree.knn(p, NEIGHBOURS), &tree))
            .unzip();
        let features = top_share(&variation, FEATURE_SHARE);
        Ok(Self {
            points,
            spacing,
            variation,
            normals,
            features,
            tree,
        })
    }

    /// The distinct, in-range indices of `kept`, sorted; an error for none or one out of range.
    pub fn distinct(&self, kept: &[u32]) -> Result<Vec<u32>> {
        let mut k = kept.to_vec();
        k.sort_unstable();
        k.dedup();
        if k.is_empty() {
            return Err(invalid("kept points", 0, "evaluation needs at least one"));
        }
        if let Some(&bad) = k.last().filter(|&&i| i as usize >= self.points.len()) {
            return Err(invalid("kept index", bad, "past the cloud's last point"));
        }
        Ok(k)
    }

    /// The metrics of the subset `kept` (indices into the cloud; repeats count once).
    pub fn metrics(&self, kept: &[u32]) -> Result<Metrics> {
        let kept = self.distinct(kept)?;
        let set = KeptSet {
            points: kept.iter().map(|&i| self.points[i as usize]).collect(),
            normals: kept.iter().map(|&i| self.normals[i as usize]).collect(),
            on_features: kept.iter().filter(|&&i| self.features[i as usize]).count(),
        };
        let to_cloud = self.nearest_in_cloud(&set.points);
        Ok(self.measure(&set, &to_cloud))
    }

    /// The nearest cloud point of each of `points` (a cloud point finds itself, or an exact
    /// duplicate, at distance 0).
    pub(super) fn nearest_in_cloud(&self, points: &[[f64; 3]]) -> Vec<Near> {
        points
            .par_iter()
            .map(|&p| self.tree.nearest(p, None).expect("a reference holds at least 2 points"))
            .collect()
    }

    /// The metrics of a kept set (at least one point) whose points have the nearest cloud
    /// points `to_cloud`: shared by index subsets ([`Reference::metrics`]) and by kept sets
    /// given as coordinates ([`super::external`]).
    pub(super) fn measure(&self, kept: &KeptSet, to_cloud: &[Near]) -> Metrics {
        let kept_tree = KdTree::new(kept.points.clone());
        let nearest: Vec<Near> = self
            .points
            .par_iter()
            .map(|&p| kept_tree.nearest(p, None).expect("at least one kept point"))
            .collect();
        let mut dist: Vec<f64> = nearest.iter().map(|n| n.dist2.sqrt()).collect();
        let cloud_to_kept = dist.iter().sum::<f64>() / dist.len() as f64;
        let kept_to_cloud = to_cloud.iter().map(|n| n.dist2.sqrt()).sum::<f64>() / to_cloud.len() as f64;
        dist.sort_by(f64::total_cmp);
        #[allow(
            clippy::cast_possible_truncation,
            clippy::cast_sign_loss,
            reason = "a rank up to len"
        )]
        let rank = (0.95 * dist.len() as f64).ceil() as usize;
        let hausdorff95 = dist[rank.clamp(1, dist.len()) - 1];
        let count = kept.points.len();
        let feature_share = kept.on_features as f64 / count as f64;
        // Summed in order: a parallel sum's grouping (and so its last bits) depends on the
        // scheduling, and the same subset must always measure the same.
        let angles: Vec<f64> = nearest
            .par_iter()
            .zip(self.normals.par_iter())
            .map(|(n, &a)| angle_deg(a, kept.normals[n.index as usize]))
            .collect();
        let normal_deviation = angles.iter().sum::<f64>() / self.points.len() as f64;
        Metrics {
            kept: count,
            chamfer_h: (cloud_to_kept + kept_to_cloud) / 2.0 / self.spacing,
            hausdorff95_h: hausdorff95 / self.spacing,
            feature_share,
            feature_ratio: feature_share / FEATURE_SHARE,
            normal_deviation_deg: normal_deviation,
        }
    }
}

/// A kept set as [`Reference::measure`] sees it: its points, the normal each carries into
/// the normal deviation, and how many count as features.
pub(super) struct KeptSet {
    /// The kept points (at least one, distinct).
    pub(super) points: Vec<[f64; 3]>,
    /// One unit normal per kept point (sign-free).
    pub(super) normals: Vec<[f64; 3]>,
    /// How many kept points count as features.
    pub(super) on_features: usize,
}

/// The sign-free angle in degrees between unit vectors `a` and `b`.
fn angle_deg(a: [f64; 3], b: [f64; 3]) -> f64 {
    // atan2(|a × b|, |a · b|): exact 0 for equal normals, where acos of a rounded cosine
    // is not.
    let cos = (a[0] * b[0] + a[1] * b[1] + a[2] * b[2]).abs();
    let cross = [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ];
    let sin = cross.iter().map(|v| v * v).sum::<f64>().sqrt();
    sin.atan2(cos).to_degrees()
}

/// The median over `points` of the distance to the nearest other point, or, when that is
/// 0, to the nearest point at another position.
fn spacing(tree: &KdTree, points: &[[f64; 3]]) -> f64 {
    #[allow(clippy::cast_possible_truncation, reason = "clouds hold fewer than 2^32 points")]
    let d: Vec<f64> = points
        .par_iter()
        .enumerate()
        .map(|(i, &p)| tree.nearest(p, Some(i as u32)).map_or(0.0, |n| n.dist2.sqrt()))
        .collect();
    let h = median(d);
    if h > 0.0 {
        return h;
    }
    // Over half the points have an exact duplicate (a scan merged with itself): the unit is
    // then the median distance to the nearest point at another position, over the points
    // with one among their NEIGHBOURS nearest.
    let apart: Vec<f64> = points
        .par_iter()
        .filter_map(|&p| {
            tree.knn(p, NEIGHBOURS)
                .iter()
                .find(|n| n.dist2 > 0.0)
                .map(|n| n.dist2.sqrt())
        })
        .collect();
    if apart.is_empty() {
        0.0
    } else {
        median(apart)
    }
}

fn median(mut d: Vec<f64>) -> f64 {
    let mid = d.len() / 2;
    *d.select_nth_unstable_by(mid, f64::total_cmp).1
}

/// Surface variation and unit normal from the covariance of `near`.
fn local_shape(near: &[Near], tree: &KdTree) -> (f64, [f64; 3]) {
    let n = near.len() as f64;
    let mut mean = [0.0; 3];
    for q in near {
        let p = tree.point(q.index);
        (0..3).for_each(|a| mean[a] += p[a] / n);
    }
    let mut cov = [[0.0; 3]; 3];
    for q in near {
        let p = tree.point(q.index);
        let d = [0, 1, 2].map(|a| p[a] - mean[a]);
        for r in 0..3 {
            for c in 0..3 {
                cov[r][c] += d[r] * d[c] / n;
            }
        }
    }
    let (values, vectors) = sym_eigen(cov);
    let values = values.map(|v| v.max(0.0));
    let total: f64 = values.iter().sum();
    let variation = if total > 0.0 { values[0] / total } else { 0.0 };
    (variation, vectors[0])
}

/// Marks the ⌈len × share⌉ largest values (ties by smaller index).
pub fn top_share(values: &[f64], share: f64) -> Vec<bool> {
    #[allow(
        clippy::cast_possible_truncation,
        clippy::cast_sign_loss,
        reason = "a count up to len"
    )]
    let count = ((values.len() as f64 * share).ceil() as usize).min(values.len());
    let mut order: Vec<usize> = (0..values.len()).collect();
    order.sort_by(|&a, &b| values[b].total_cmp(&values[a]).then(a.cmp(&b)));
    let mut top = vec![false; values.len()];
    for &i in &order[..count] {
        top[i] = true;
    }
    top
}
