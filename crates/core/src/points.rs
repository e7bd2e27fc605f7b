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

    /// Recentres f32 coordinates (in f64) on the centre of their bounding box.
    pub fn from_f32(points: &[[f32; 3]]) -> Result<Self> {
        check_finite(points, f32::is_finite)?;
        let wide: Vec<[f64; 3]> = points
            .iter()
            .map(|p| [f64::from(p[0]), f64::from(p[1]), f64::from(p[2])])
            .collect();
        Self::from_f64(&wide)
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
