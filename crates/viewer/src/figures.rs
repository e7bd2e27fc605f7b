//! The eval figures under the side-by-side view: Chamfer and Hausdorff-95 distances (in
//! units of the median spacing h) and the feature share of each side's sample, measured as
//! `pcresample eval` measures them (core's [`Reference`], computed once per cloud on first
//! use, on the CPU).

use pcresample_core::eval::{Metrics, Reference};
use pcresample_core::PointCloud;
use std::sync::{Arc, OnceLock};

/// Clouds above this many points get no figures: the reference geometry (20 neighbours'
/// covariance of every point) would take longer than the recompute itself.
pub const MAX_POINTS: usize = 2_000_000;

/// A cloud's reference geometry, computed once (on first use) and shared by recomputes.
pub type ReferenceCell = Arc<OnceLock<Result<Reference, String>>>;

/// The figures of both sides.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Figures {
    /// The sample drawn by the chosen filter and sampler.
    pub sample: Metrics,
    /// The uniform sample of the same M.
    pub uniform: Metrics,
}

/// Measures both samples of `cloud` against its reference (computed into `cell` if it is
/// not there yet); `Ok(None)` for a cloud too large to measure.
pub fn measure(
    cloud: &PointCloud,
    cell: &ReferenceCell,
    sample: &[u32],
    uniform: &[u32],
) -> Result<Option<Figures>, String> {
    if cloud.len() > MAX_POINTS || sample.is_empty() || uniform.is_empty() {
        return Ok(None);
    }
    let reference = cell
        .get_or_init(|| Reference::new(cloud.positions()).map_err(|e| format!("eval figures: {e}")))
        .as_ref()
        .map_err(Clone::clone)?;
    let m = |kept: &[u32]| reference.metrics(kept).map_err(|e| format!("eval figures: {e}"));
    Ok(Some(Figures {
        sample: m(sample)?,
        uniform: m(uniform)?,
    }))
}

/// One side's figures on one line: `Chamfer 1.31 h · Hausdorff-95 5.02 h · features 23.5%
/// (2.35× uniform's 10%)`.
pub fn line(m: &Metrics) -> String {
    lines(m).join(" · ")
}

/// One side's figures as drawn under its title: distances, then the feature share.
pub fn lines(m: &Metrics) -> [String; 2] {
    [
        format!("Chamfer {:.2} h · Hausdorff-95 {:.2} h", m.chamfer_h, m.hausdorff95_h),
        format!(
            "features {:.1}% ({:.2}× uniform's 10%)",
            m.feature_share * 100.0,
            m.feature_ratio
        ),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;
    use pcresample_core::generate::{generate, Scene};

    #[test]
    fn both_sides_are_measured_once_the_reference_is_there() {
        let cloud = PointCloud::from_f64(&generate(Scene::Cube, 4_000, 3)).expect("cloud");
        let cell = ReferenceCell::default();
        let every_other: Vec<u32> = (0..4_000).step_by(2).collect();
        let few: Vec<u32> = (0..40).collect();
        let f = measure(&cloud, &cell, &every_other, &few)
            .expect("measured")
            .expect("figures");
        assert!(cell.get().is_some(), "the reference is kept for the next recompute");
        // Half the points spread over the cube cover it far better than 40 in one corner.
        assert!(f.sample.hausdorff95_h < f.uniform.hausdorff95_h / 3.0, "{f:?}");
        assert!(line(&f.sample).contains("Chamfer"));
        assert_eq!(measure(&cloud, &cell, &[], &few), Ok(None));
    }
}
