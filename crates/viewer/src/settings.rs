//! The user's choices (view, colours, pipeline parameters) as plain data, with the names the
//! command line and the panels use.

use crate::attributes::Weights;
use crate::compute::{Params, SampleMode};
use pcresample_core::filter::Filter;
use pcresample_core::sample::SamplerKind;
use pcresample_core::{GraphConfig, GraphKind, Sigma};

/// Which points the view shows.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ViewMode {
    /// Every point.
    All,
    /// Only the graph-based sample.
    Resampled,
    /// The sample highlighted over the faded rest.
    #[default]
    Highlight,
    /// Uniform (left) against graph-based (right) at the same M.
    SideBySide,
}

impl ViewMode {
    /// Every mode with its name.
    pub const ALL: [(ViewMode, &'static str); 4] = [
        (ViewMode::All, "all"),
        (ViewMode::Resampled, "resampled"),
        (ViewMode::Highlight, "highlight"),
        (ViewMode::SideBySide, "side-by-side"),
    ];
}

/// Filters offered in the panel.
pub const FILTERS: [(&str, Filter); 6] = [
    ("covariance (default)", Filter::Covariance { power: 2 }),
    ("high-pass (|.|²)", Filter::HighPass { power: 2 }),
    ("high-pass (|.|)", Filter::HighPass { power: 1 }),
    ("pairwise", Filter::Pairwise),
    ("low-pass", Filter::LowPass),
    ("reference (Laplacian)", Filter::Reference),
];

/// Samplers offered in the panel (`None`: the high/low-pass filter bank).
pub const SAMPLERS: [(&str, Option<SamplerKind>); 8] = [
    ("blue-noise (default)", Some(SamplerKind::BlueNoise)),
    ("stratified", Some(SamplerKind::Stratified)),
    ("distinct", Some(SamplerKind::Distinct)),
    ("iid", Some(SamplerKind::Iid)),
    ("systematic", Some(SamplerKind::Systematic)),
    ("top", Some(SamplerKind::Top)),
    ("uniform", Some(SamplerKind::Uniform)),
    ("filter bank", None),
];

/// The pipeline's parameters as the panel edits them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PipelineUi {
    /// kNN (else radius).
    pub knn: bool,
    /// k.
    pub k: u32,
    /// k chosen from the cloud (`--graph auto`) instead of `k`.
    pub k_auto: bool,
    /// Radius τ.
    pub radius: f32,
    /// Radius graph's neighbour cap.
    pub radius_cap: u32,
    /// Auto sigma (else `sigma`).
    pub sigma_auto: bool,
    /// Fixed sigma.
    pub sigma: f32,
    /// Index into [`FILTERS`].
    pub filter: usize,
    /// Index into [`SAMPLERS`].
    pub sampler: usize,
    /// M / N.
    pub ratio: f32,
    /// Seed.
    pub seed: u64,
    /// Uniform floor.
    pub floor: f32,
    /// The bank's share of the main filter.
    pub bank_share: f32,
    /// Attribute weights (0: geometry alone).
    pub weights: Weights,
}

impl Default for PipelineUi {
    fn default() -> Self {
        // The library's defaults (covariance on kNN k = 30, blue-noise with its floor).
        Self {
            knn: true,
            k: 30,
            k_auto: false,
            radius: 1.0,
            radius_cap: 32,
            sigma_auto: true,
            sigma: 1.0,
            filter: 0,
            sampler: 0,
            ratio: 0.05,
            seed: 1,
            floor: SamplerKind::BlueNoise.default_floor(),
            bank_share: 0.7,
            weights: Weights::default(),
        }
    }
}

impl PipelineUi {
    /// The recompute's parameters.
    pub fn params(&self) -> Params {
        let kind = if self.knn && self.k_auto {
            GraphKind::Auto
        } else if self.knn {
            GraphKind::knn(self.k)
        } else {
            GraphKind::Radius {
                radius: self.radius,
                max: Some(self.radius_cap),
            }
        };
        let sigma = if self.sigma_auto {
            Sigma::Auto
        } else {
            Sigma::Fixed(self.sigma)
        };
        let mode = match SAMPLERS[self.sampler.min(SAMPLERS.len() - 1)].1 {
            Some(k) => SampleMode::Single(k),
            None => SampleMode::Bank { share: self.bank_share },
        };
        Params {
            graph: GraphConfig { kind, sigma },
            filter: FILTERS[self.filter.min(FILTERS.len() - 1)].1,
            mode,
            ratio: self.ratio,
            seed: self.seed,
            floor: self.floor,
            weights: self.weights,
        }
    }

    /// True when every prefix of the sample is itself a sample (distinct, uniform, bank).
    pub fn progressive(&self) -> bool {
        matches!(
            SAMPLERS[self.sampler.min(SAMPLERS.len() - 1)].1,
            Some(SamplerKind::Distinct | SamplerKind::Uniform) | None
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_panel_maps_to_the_graph_kinds() {
        let p = PipelineUi::default();
        assert_eq!(p.params().graph.kind, GraphKind::knn(30), "the library's default");
        let auto = PipelineUi { k_auto: true, ..p };
        assert_eq!(auto.params().graph.kind, GraphKind::Auto);
        let radius = PipelineUi {
            knn: false,
            k_auto: true,
            ..p
        };
        assert!(
            matches!(radius.params().graph.kind, GraphKind::Radius { .. }),
            "auto is a kNN choice"
        );
    }
}
