//! A point cloud as the pipeline sees it: f32 coordinates relative to an f64 origin.
//!
//! Scans in projected coordinates (UTM metres, state-plane feet) reach millions of units,
//! where f32 keeps only centimetres or worse. Every path therefore subtracts an f64 origin
//! (the centre of the bounding box) before converting to f32; `world` adds it back.

use crate::error::{Error, Result};

/// Coordinates of N points, recentred on an f64 origin.
#[derive(Debug, Clone, PartialEq)]
pub struct PointCloud {
    origin: [f64; 3],
    positions: Vec<[f32; 3]>,
}

fn check_finite<T: Copy>(points: &[[T; 3]], finite: impl Fn(T) -> bool) -> Result<()> {
    let mut count = 0;
    let mut first = usize::MAX;
    for (i, p) in points.iter().enumerate() {
        if !p.iter().all(|&c| finite(c)) {
            count += 1;
            first = first.min(i);
        }
    }
    if count > 0 {
        return Err(Error::NonFinite { count, first });
    }
    Ok(())
}

impl PointCloud {
    /// Recentres f64 coordinates on the centre of their bounding box. Rejects NaN and
    /// infinite coordinates with their count and the first index.
    pub fn from_f64(points: &[[f64; 3]]) -> Result<Self> {
        check_finite(points, f64::is_finite)?;
        let origin = centre(points.iter().copied());
        let positions = points
            .iter()
            .map(|p| {
                #[allow(
                    clippy::cast_possible_truncation,
                    reason = "f64 -> f32 after recentring is the point"
                )]
                [
                    (p[0] - origin[0]) as f32,
                    (p[1] - origin[1]) as f32,
                    (p[2] - origin[2]) as f32,
                ]
            })
            .collect::<Vec<[f32; 3]>>();
        // Recentred coordinates past f32's range (a span above ~3.4e38) cannot be graphed.
        if let Some(i) = positions.iter().position(|p| !p.iter().all(|v| v.is_finite())) {
            return Err(crate::error::invalid(
                "coordinates",
                format!("{:?} at index {i}", points[i]),
                "the cloud spans past f32's range (3.4e38) around its centre",
            ));
        }
        Ok(Self { origin, positions })
    }

    /// Recentres f32 coordinates (in f64) on the centre of their bounding box: the cloud
    /// [`PointCloud::from_f64`] makes of the same values widened, without a widened copy.
    pub fn from_f32(points: &[[f32; 3]]) -> Result<Self> {
        check_finite(points, f32::is_finite)?;
        let wide = |p: &[f32; 3]| p.map(f64::from);
        let origin = centre(points.iter().map(wide));
        #[allow(
            clippy::cast_possible_truncation,
            reason = "f64 -> f32 after recentring is the point"
        )]
        let positions = points
            .iter()
            .map(|p| {
                let w = wide(p);
                [0, 1, 2].map(|a| (w[a] - origin[a]) as f32)
            })
            .collect();
        // Finite f32 values recentred within their own range stay finite.
        Ok(Self { origin, positions })
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        self.positions.len()
    }

    /// True when the cloud has no point.
    pub fn is_empty(&self) -> bool {
        self.positions.is_empty()
    }

    /// The f64 origin subtracted from every point.
    pub fn origin(&self) -> [f64; 3] {
        self.origin
    }

    /// Recentred f32 coordinates.
    pub fn positions(&self) -> &[[f32; 3]] {
        &self.positions
    }

    /// Coordinates of point `i` in the input's frame.
    pub fn world(&self, i: usize) -> [f64; 3] {
        let p = self.positions[i];
        [
            self.origin[0] + f64::from(p[0]),
            self.origin[1] + f64::from(p[1]),
            self.origin[2] + f64::from(p[2]),
        ]
    }
}

fn centre(points: impl Iterator<Item = [f64; 3]>) -> [f64; 3] {
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for p in points {
        for a in 0..3 {
            lo[a] = lo[a].min(p[a]);
            hi[a] = hi[a].max(p[a]);
        }
    }
    if lo[0] > hi[0] {
        return [0.0; 3];
    }
    [0, 1, 2].map(|a| 0.5 * (lo[a] + hi[a]))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn f32_input_gives_the_cloud_of_its_widened_values() {
        let points: Vec<[f32; 3]> = (0..1000u16)
            .map(|i| {
                let t = f32::from(i);
                [5.0e5 + t * 0.37, -3.0e3 + (t * 0.11).sin(), t.sqrt() * 1e-3]
            })
            .collect();
        let wide: Vec<[f64; 3]> = points.iter().map(|p| p.map(f64::from)).collect();
        assert_eq!(
            PointCloud::from_f32(&points).unwrap(),
            PointCloud::from_f64(&wide).unwrap()
        );
        let extreme = [[f32::MAX, -f32::MAX, 0.0], [-f32::MAX, f32::MAX, 1.0]];
        let cloud = PointCloud::from_f32(&extreme).unwrap();
        assert!(cloud.positions().iter().flatten().all(|v| v.is_finite()));
        let bad = [[0.0, 1.0, 2.0], [f32::NAN, 0.0, 0.0]];
        assert!(matches!(
            PointCloud::from_f32(&bad),
            Err(Error::NonFinite { count: 1, first: 1 })
        ));
    }
}
