//! Kept sets given as coordinates: another tool's sample of the same cloud (Open3D's voxel
//! centroids or its farthest points, read back from a file) measured against the
//! [`Reference`] by the same metrics and the same registration as an index subset.
//!
//! A peer's points need not be points of the cloud (a voxel centroid is the mean of the
//! points in its voxel), so each kept point is tied to its nearest cloud point:
//!
//! - its normal, for the normal deviation, is that cloud point's reference normal. The
//!   alternative, a PCA of the kept point's own 20 nearest cloud points, would share most
//!   of those neighbours with its nearest cloud point and so give nearly the same normal;
//!   the chosen rule gives exactly an index subset's metrics when the kept points are cloud
//!   points (a test checks it), and costs one query per kept point instead of 20.
//! - it counts as a feature when that cloud point is one (the top 10% by surface variation,
//!   [`Reference::features`]), by the same argument.
//! - Chamfer keeps both terms: the mean distance from kept points to the cloud is 0 for a
//!   subset and not in general here (a centroid on a curved patch lies off the surface).
//! - registration needs no indices: the split by x takes coordinates, so the kept points
//!   go through [`icp::register_points`] with the same split, motions and ICP.
//!
//! Kept points are f32 in the frame of the positions the [`Reference`] was built from: a
//! [`PointCloud`](crate::PointCloud) recentres its file's coordinates on an f64 origin, so
//! a peer's file goes through [`in_frame`] with that origin (which maps a point of the file
//! to exactly the cloud's f32 point). Repeated coordinates count once, as repeated indices do. [`External::on_cloud`] counts
//! the kept points within [`ON_CLOUD_H`] h of a cloud point, so a report can say whether a
//! sample is made of original points.

use super::icp::{self, Registration};
use super::metrics::{KeptSet, Metrics, Reference};
use crate::error::{invalid, Result};

/// A kept point this close to a cloud point, in h, counts as that point. Not 0: a peer may
/// parse the same file otherwise (Open3D reads a PLY `float` written as a decimal into an
/// f64, the readers here into an f32, some 1e-5 h apart on the bunny) or write decimals.
pub const ON_CLOUD_H: f64 = 1e-3;

/// The evaluation of a kept set given as coordinates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct External {
    /// The metrics (`kept` counts distinct coordinates).
    pub metrics: Metrics,
    /// ICP on the kept points.
    pub registration: Registration,
    /// Kept points within [`ON_CLOUD_H`] h of a cloud point: `metrics.kept` for a subset of
    /// the cloud, about 0 for centroids.
    pub on_cloud: usize,
}

/// `points` (a peer's file coordinates) in the frame of a cloud recentred on `origin`
/// ([`PointCloud::origin`](crate::PointCloud::origin)), rounded to f32 as the cloud's own
/// points are; a point too far for f32 becomes infinite (an error of [`evaluate`]).
pub fn in_frame(points: &[[f64; 3]], origin: [f64; 3]) -> Vec<[f32; 3]> {
    #[allow(clippy::cast_possible_truncation, reason = "the cloud's own f64 -> f32 rounding")]
    points
        .iter()
        .map(|p| [0, 1, 2].map(|a| (p[a] - origin[a]) as f32))
        .collect()
}

/// The distinct points of `kept` as f64 (repeats dropped, first occurrence kept); an error
/// for none or for a non-finite coordinate.
pub fn distinct(kept: &[[f32; 3]]) -> Result<Vec<[f64; 3]>> {
    if let Some(i) = kept.iter().position(|p| p.iter().any(|v| !v.is_finite())) {
        return Err(invalid(
            "kept point",
            format!("#{}", i + 1),
            "has a NaN or infinite coordinate",
        ));
    }
    let mut seen = std::collections::HashSet::with_capacity(kept.len());
    // -0.0 and 0.0 are the same point: compare the bits of v + 0.0 (which maps -0.0 to 0.0).
    let out: Vec<[f64; 3]> = kept
        .iter()
        .filter(|p| seen.insert(p.map(|v| (v + 0.0).to_bits())))
        .map(|p| p.map(f64::from))
        .collect();
    if out.is_empty() {
        return Err(invalid("kept points", 0, "evaluation needs at least one"));
    }
    Ok(out)
}

/// The metrics of `kept` (coordinates, repeats count once) against `reference`, and how many
/// kept points lie on the cloud (see the module notes).
pub fn metrics(reference: &Reference, kept: &[[f32; 3]]) -> Result<(Metrics, usize)> {
    let points = distinct(kept)?;
    Ok(measure(reference, points))
}

/// [`metrics`] of distinct f64 points.
fn measure(reference: &Reference, points: Vec<[f64; 3]>) -> (Metrics, usize) {
    let to_cloud = reference.nearest_in_cloud(&points);
    let on = ON_CLOUD_H * reference.spacing;
    let on_cloud = to_cloud.iter().filter(|n| n.dist2 <= on * on).count();
    let set = KeptSet {
        normals: to_cloud.iter().map(|n| reference.normals[n.index as usize]).collect(),
        on_features: to_cloud.iter().filter(|n| reference.features[n.index as usize]).count(),
        points,
    };
    (reference.measure(&set, &to_cloud), on_cloud)
}

/// Measures `kept` (coordinates) against `reference`: the metrics and `trials` ICP trials
/// with motions drawn from `seed` (the same as an index subset's of the same seed).
pub fn evaluate(reference: &Reference, kept: &[[f32; 3]], trials: usize, seed: u64) -> Result<External> {
    let points = distinct(kept)?;
    let registration = icp::register_points(&reference.points, &points, reference.spacing, trials, seed)?;
    let (metrics, on_cloud) = measure(reference, points);
    Ok(External {
        metrics,
        registration,
        on_cloud,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::generate::{generate, Scene};

    fn f32s(points: &[[f64; 3]]) -> Vec<[f32; 3]> {
        #[allow(clippy::cast_possible_truncation, reason = "test coordinates")]
        points.iter().map(|p| p.map(|v| v as f32)).collect()
    }

    /// A 21 × 21 grid of spacing 1 in the plane z = 0, shifted by `d`.
    fn grid(d: [f32; 3]) -> Vec<[f32; 3]> {
        (0..21u8)
            .flat_map(|i| (0..21u8).map(move |j| [f32::from(i) + d[0], f32::from(j) + d[1], d[2]]))
            .collect()
    }

    #[test]
    fn coordinates_of_a_subset_measure_as_the_subset() {
        let points = f32s(&generate(Scene::Cube, 3_000, 3));
        let reference = Reference::new(&points).expect("reference");
        #[allow(clippy::cast_possible_truncation, reason = "test sizes")]
        let every: Vec<u32> = (0..points.len() as u32).collect();
        let every_third: Vec<u32> = every.iter().copied().filter(|i| i % 3 == 0).collect();
        for kept in [every, every_third] {
            let coords: Vec<[f32; 3]> = kept.iter().map(|&i| points[i as usize]).collect();
            let e = evaluate(&reference, &coords, 3, 7).expect("external");
            assert_eq!(e.metrics, reference.metrics(&kept).expect("metrics"));
            let r = icp::register(&reference.points, &kept, reference.spacing, 3, 7).expect("icp");
            assert_eq!(e.registration, r);
            assert_eq!(e.on_cloud, kept.len(), "every kept point is a cloud point");
        }
        let all = evaluate(&reference, &points, 1, 1).expect("external").metrics;
        assert_eq!(
            (all.chamfer_h, all.hausdorff95_h, all.normal_deviation_deg),
            (0.0, 0.0, 0.0)
        );
    }

    #[test]
    fn a_shifted_copy_is_off_by_the_shift() {
        let reference = Reference::new(&grid([0.0; 3])).expect("reference");
        assert_eq!(reference.spacing, 1.0);
        // Off the plane by 0.25 h: every point of either set is 0.25 from its twin.
        let (m, on_cloud) = metrics(&reference, &grid([0.0, 0.0, 0.25])).expect("metrics");
        assert_eq!((m.kept, on_cloud), (441, 0));
        assert_eq!(
            (m.chamfer_h, m.hausdorff95_h, m.normal_deviation_deg),
            (0.25, 0.25, 0.0)
        );
        // Each kept point inherits its twin's feature flag: the cloud's own share, 45 of 441.
        assert_eq!(m.feature_share, 45.0 / 441.0);
    }

    #[test]
    fn cell_centres_are_half_a_diagonal_from_the_grid_both_ways() {
        let reference = Reference::new(&grid([0.0; 3])).expect("reference");
        // The 20 × 20 cell centres: every grid point, corners included, and every centre lie
        // √2 / 2 from the nearest point of the other set, so both Chamfer terms are √2 / 2.
        let centres: Vec<[f32; 3]> = grid([0.5, 0.5, 0.0])
            .into_iter()
            .filter(|p| p[0] < 20.0 && p[1] < 20.0)
            .collect();
        let e = evaluate(&reference, &centres, 2, 3).expect("external");
        let half = 0.5f64.sqrt();
        assert_eq!((e.metrics.kept, e.on_cloud), (400, 0));
        assert!((e.metrics.chamfer_h - half).abs() < 1e-12, "{e:?}");
        assert!((e.metrics.hausdorff95_h - half).abs() < 1e-12, "{e:?}");
        assert_eq!(e.metrics.normal_deviation_deg, 0.0);
        assert!(e.registration.rotation_deg.median.is_finite(), "{e:?}");
    }

    #[test]
    fn file_coordinates_in_the_cloud_frame_are_its_points() {
        // Far from 0, as LAS coordinates are: only recentring keeps them apart in f32.
        let file: Vec<[f64; 3]> = generate(Scene::Hinge, 2_000, 5)
            .iter()
            .map(|p| [636_000.0 + 50.0 * p[0], 848_900.0 + 50.0 * p[1], 400.0 + 50.0 * p[2]])
            .collect();
        let cloud = crate::PointCloud::from_f64(&file).expect("cloud");
        let reference = Reference::new(cloud.positions()).expect("reference");
        let peer: Vec<[f64; 3]> = file.iter().step_by(7).copied().collect();
        let (m, on_cloud) = metrics(&reference, &in_frame(&peer, cloud.origin())).expect("metrics");
        assert_eq!((m.kept, on_cloud), (peer.len(), peer.len()));
        let far = in_frame(&[[1e300, 0.0, 0.0]], cloud.origin());
        assert!(far[0][0].is_infinite() && metrics(&reference, &far).is_err());
    }

    #[test]
    fn repeats_count_once_and_bad_sets_are_errors() {
        let reference = Reference::new(&grid([0.0; 3])).expect("reference");
        let twice = [[1.0, 2.0, 0.0], [1.0, 2.0, 0.0], [3.0, 4.0, -0.0], [3.0, 4.0, 0.0]];
        assert_eq!(metrics(&reference, &twice).expect("metrics").0.kept, 2);
        let empty = metrics(&reference, &[]).expect_err("no point").to_string();
        assert!(empty.contains("at least one"), "{empty}");
        let nan = metrics(&reference, &[[0.0, 0.0, 0.0], [f32::NAN, 0.0, 0.0]])
            .expect_err("NaN")
            .to_string();
        assert!(nan.contains("kept point `#2`"), "{nan}");
        let few = evaluate(&reference, &twice, 1, 1)
            .expect_err("too few to register")
            .to_string();
        assert!(few.contains("at least 3"), "{few}");
    }
}
