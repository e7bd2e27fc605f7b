//! Graph filters and the resampling distributions they give (Chen et al. 2018, §III–IV).
//!
//! Implemented so far, on the GPU (`graph_filter.wgsl`) and the CPU:
//! * `high-pass` — the Haar high-pass I − A with the transition matrix A = D⁻¹W: the local
//!   variation s_i = ‖Σ_j A_ij (x_i − x_j)‖² (power 2, the paper's) or its norm (power 1).
//!   Shift and rotation invariant; with auto sigma also scale invariant. Highlights contours.
//! * `pairwise` — the baseline s_i = Σ_j W_ij ‖x_i − x_j‖².
//! * `covariance` — the graph-weighted local covariance C_i = Σ_j A_ij d_j d_jᵀ − e_i e_iᵀ
//!   (d_j = x_j − x_i, e_i = Σ_j A_ij d_j: the high-pass response, a second-order graph
//!   filter of the coordinates) scored by its surface variation without an eigen-solve:
//!   covr = λ₀ / tr C with λ₀ ≈ det C / q (q the sum of C's 2×2 principal minors), and
//!   s_i = covr² (power 2) or covr (power 1). Shift and rotation invariant; with auto sigma
//!   also scale invariant. ~0 on planes and lines, highest at a surface's corners and
//!   creases. See [`cpu::local_covariance`].
//! * `all-pass` — h(A) = I: with coordinates only, the uniform distribution.
//! * `low-pass` — Haar low-pass I + D^-½WD^-½: π_i ∝ ‖F_i‖ (rotation-variant features); the
//!   denoised cloud is its similar transition form (I + D⁻¹W) X / 2, which keeps constants
//!   ([`gpu::denoise`], [`cpu::denoise`]).
//! * `polynomial-rv:..` and `ideal-low-pass:B` — filters of h(A) itself (row norms and
//!   leverage scores from random probes: [`probes`], [`chebyshev`]).
//! * `polynomial:h0,h1,..[@operator]` — h(A) = Σ h_l A^l by Horner's scheme, score
//!   ‖(h(A) X)_i‖², A one of W, transition (default), normalized, laplacian.
//!
//! The distribution is π_i = s_i / Σ s. When every score is zero (a perfect line or plane
//! interior) the distribution falls back to uniform, with a warning; never a NaN.

pub mod chebyshev;
pub mod cpu;
#[cfg(feature = "testing")]
pub mod exact;
pub mod gpu;
pub mod local;
pub mod ops;
pub mod probes;
pub mod signals;
#[cfg(feature = "bench")]
pub mod timing;

pub use chebyshev::IdealLowPass;
pub use ops::{Operator, Polynomial};
pub use signals::{Attribute, Signals};

use crate::error::{invalid, Result};
use pcresample_shaders::consts::{OP_HIGH_PASS, OP_LAPLACIAN, OP_NORMALIZED};
use std::fmt;
use std::str::FromStr;

/// Which filter scores the points (default: high-pass, power 2).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Filter {
    /// h(A) = I.
    AllPass,
    /// Haar high-pass I − D⁻¹W; `power` 2 (the paper's squared norm) or 1 (the norm).
    HighPass {
        /// 1 or 2.
        power: u32,
    },
    /// The pairwise local variation baseline.
    Pairwise,
    /// The local covariance's surface variation covr = λ₀ / tr C ∈ [0, 1/9] (λ₀ ≈ det C / q,
    /// see the module notes); `power` 2 (covr², like the high-pass) or 1 (covr).
    Covariance {
        /// 1 or 2.
        power: u32,
    },
    /// Haar low-pass I + D^-½WD^-½ (rotation-variant): π_i ∝ c ‖F_i‖ with c = 1 and
    /// coordinates only (Theorem of the paper); the denoised cloud is (I + D⁻¹W) X / 2.
    LowPass,
    /// h(A) = Σ_l h_l A^l applied to the coordinates; score ‖(h(A) X)_i‖².
    Polynomial(Polynomial),
    /// The authors' published code: the combinatorial Laplacian D − W as the filter and
    /// the norm ‖(L X)_i‖ as the score (see [`crate::Config::reference`]).
    Reference,
    /// A polynomial as a rotation-variant filter (the paper's theorem): π_i ∝ c ‖h(A)_i‖,
    /// the row norms exact for one or two taps, else estimated from `probes` random ±1
    /// probe vectors (see [`probes`]).
    PolynomialVariant {
        /// The polynomial.
        poly: Polynomial,
        /// Probe vectors (when it has three taps or more).
        probes: u32,
    },
    /// The ideal low-pass of bandwidth b on the symmetrised graph: π_i ∝ ‖V_b row i‖, the
    /// square root of the leverage score, estimated by a Chebyshev step on random probes
    /// (see [`chebyshev`]).
    IdealLowPass(IdealLowPass),
}

impl Default for Filter {
    fn default() -> Self {
        Self::HighPass { power: 2 }
    }
}

impl Filter {
    /// The filter a job scores with unless told otherwise (`resample` and `score` without
    /// `--filter`, [`crate::Config::default`]): the covariance's squared surface variation,
    /// or, when attribute signals are given, the squared high-pass (the covariance scores
    /// geometry alone).
    pub fn default_for(with_attributes: bool) -> Self {
        if with_attributes {
            Self::HighPass { power: 2 }
        } else {
            Self::Covariance { power: 2 }
        }
    }

    /// The neighbour graph this filter is scored on unless told otherwise: kNN with
    /// k = 30 for the covariance (a 3×3 covariance from 10 neighbours is mostly noise; 30
    /// keeps its effective neighbour count 1/Σ A_ij² near 25, and measured best of 10, 20
    /// and 30 on the real scans), the default kNN k = 10 for the others.
    pub fn default_graph(self) -> crate::graph::GraphKind {
        match self {
            Self::Covariance { .. } => crate::graph::GraphKind::knn(30),
            _ => crate::graph::GraphKind::default(),
        }
    }
}

impl FromStr for Filter {
    type Err = crate::Error;

    fn from_str(s: &str) -> Result<Self> {
        if let Some(rest) = s.strip_prefix("ideal-low-pass:") {
            return Ok(Self::IdealLowPass(IdealLowPass::parse(rest)?));
        }
        if let Some(rest) = s.strip_prefix("polynomial-rv:") {
            let (rest, probes) = match rest.split_once('#') {
                Some((r, p)) => (
                    r,
                    p.trim()
                        .parse::<u32>()
                        .ok()
                        .filter(|&p| p > 0)
                        .ok_or_else(|| invalid("probes", p, "a positive number after #"))?,
                ),
                None => (rest, chebyshev::DEFAULT_PROBES),
            };
            let Self::Polynomial(poly) = format!("polynomial:{rest}").parse()? else {
                unreachable!("polynomial: parses to a polynomial")
            };
            return Ok(Self::PolynomialVariant { poly, probes });
        }
        if let Some(rest) = s.strip_prefix("polynomial:") {
            let (taps, op) = rest.split_once('@').unwrap_or((rest, "transition"));
            let taps: Vec<f32> = taps
                .split(',')
                .map(|t| {
                    t.trim()
                        .parse::<f32>()
                        .map_err(|_| invalid("filter", s, "polynomial:h0,h1,...[@operator]"))
                })
                .collect::<Result<_>>()?;
            return Ok(Self::Polynomial(Polynomial::new(&taps, op.parse()?)?));
        }
        Ok(match s {
            "low-pass" => Self::LowPass,
            "reference" => Self::Reference,
            "high-pass" => Self::HighPass { power: 2 },
            "high-pass:1" => Self::HighPass { power: 1 },
            "high-pass:2" => Self::HighPass { power: 2 },
            "pairwise" => Self::Pairwise,
            "covariance" | "covariance:2" => Self::Covariance { power: 2 },
            "covariance:1" => Self::Covariance { power: 1 },
            "all-pass" => Self::AllPass,
            _ => {
                return Err(invalid(
                    "filter",
                    s,
                    "expected high-pass[:1|:2], covariance[:1|:2], pairwise, low-pass, all-pass, polynomial:h0,h1,..[@operator], \
                     polynomial-rv:h0,h1,..[@operator][#probes], ideal-low-pass:B[,order[,probes[,seed]]] or reference",
                ))
            }
        })
    }
}

impl fmt::Display for Filter {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::AllPass => f.write_str("all-pass"),
            // The default (the paper's squared norm) prints as the name the help offers.
            Self::HighPass { power: 2 } => f.write_str("high-pass"),
            Self::HighPass { power } => write!(f, "high-pass:{power}"),
            Self::Pairwise => f.write_str("pairwise"),
            Self::Covariance { power: 2 } => f.write_str("covariance"),
            Self::Covariance { power } => write!(f, "covariance:{power}"),
            Self::LowPass => f.write_str("low-pass"),
            Self::Polynomial(p) => {
                let taps: Vec<String> = p.coefficients().iter().map(ToString::to_string).collect();
                write!(f, "polynomial:{}@{}", taps.join(","), p.operator)
            }
            Self::Reference => f.write_str("reference"),
            Self::PolynomialVariant { poly, probes } => {
                let taps: Vec<String> = poly.coefficients().iter().map(ToString::to_string).collect();
                write!(f, "polynomial-rv:{}@{}#{probes}", taps.join(","), poly.operator)
            }
            Self::IdealLowPass(p) => write!(f, "{p}"),
        }
    }
}

/// Scores to a distribution: π_i = s_i / Σ s (summed in f64), uniform when all are zero.
pub fn distribution(scores: &[f32]) -> Vec<f32> {
    let total: f64 = scores.iter().map(|&s| f64::from(s)).sum();
    if total <= 0.0 || total.is_nan() {
        if !scores.is_empty() {
            log::warn!("every score is zero (no contour, e.g. a plane's interior): using the uniform distribution");
        }
        #[allow(clippy::cast_possible_truncation, reason = "probabilities in f32")]
        let u = (1.0 / scores.len().max(1) as f64) as f32;
        return vec![u; scores.len()];
    }
    #[allow(clippy::cast_possible_truncation, reason = "probabilities in f32")]
    scores.iter().map(|&s| (f64::from(s) / total) as f32).collect()
}

/// The paper's expected reconstruction error of sampling M points i.i.d. from π for a
/// feature whose per-point norms are `feature_norm2` (‖f_i‖²): Σ_i (1/π_i − 1) ‖f_i‖² / M
/// (infinite when a point with a non-zero feature has π_i = 0).
pub fn expected_error(pi: &[f32], feature_norm2: &[f32], m: usize) -> f64 {
    let mut e = 0.0;
    for (&p, &f) in pi.iter().zip(feature_norm2) {
        if f > 0.0 {
            if p > 0.0 {
                e += (1.0 / f64::from(p) - 1.0) * f64::from(f);
            } else {
                return f64::INFINITY;
            }
        }
    }
    e / m.max(1) as f64
}

/// Applies the power of the high-pass and covariance scores (the kernels produce squares).
pub(crate) fn apply_power(filter: Filter, scores: &mut [f32]) {
    if let Filter::HighPass { power: 1 } | Filter::Covariance { power: 1 } = filter {
        let root = Finish { alpha: 1.0, root: true };
        scores.iter_mut().for_each(|s| *s = root.value(*s));
    }
}

/// The last step from the kernels' accumulated values to scores: t = alpha v, then sqrt(t)
/// for the filters scored by a norm rather than a squared norm. The same arithmetic on
/// both paths: [`Finish::value`] on the CPU, `finish_scores` (graph_matvec.wgsl) on the GPU.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Finish {
    /// The scale (1 without attributes; see [`coordinate_factor`]).
    pub(crate) alpha: f32,
    /// Take the square root.
    pub(crate) root: bool,
}

impl Finish {
    /// Filter `f`'s finish with scale `alpha` (1 without attributes: a product with 1 is
    /// exact, so the scores are the plain (rooted) values).
    pub(crate) fn of(f: Filter, alpha: f64) -> Self {
        #[allow(clippy::cast_possible_truncation, reason = "scores in f32")]
        let alpha = alpha as f32;
        let root = matches!(
            f,
            Filter::LowPass
                | Filter::AllPass
                | Filter::Reference
                | Filter::HighPass { power: 1 }
                | Filter::Covariance { power: 1 }
                | Filter::PolynomialVariant { .. }
                | Filter::IdealLowPass(_)
        );
        Self { alpha, root }
    }

    /// One value's score.
    pub(crate) fn value(self, v: f32) -> f32 {
        let t = v * self.alpha;
        if self.root {
            t.sqrt()
        } else {
            t
        }
    }
}

/// The operator code (graph_matvec.wgsl) that gives filter `f`'s response to one signal,
/// and its Horner coefficients; None for the filters that take no graph response.
pub(crate) fn response_of(f: Filter) -> Option<(u32, Vec<f32>)> {
    match f {
        // The high-pass response of the transition matrix, in difference form.
        // (As Horner taps: y = x, then y = Op(y) + h_0 x.)
        Filter::HighPass { .. } => Some((OP_HIGH_PASS, vec![0.0, 1.0])),
        // F a = a + D^-1/2 W D^-1/2 a.
        Filter::LowPass => Some((OP_NORMALIZED, vec![1.0, 1.0])),
        Filter::Polynomial(p) | Filter::PolynomialVariant { poly: p, .. } => {
            Some((p.operator.code(), p.coefficients().to_vec()))
        }
        Filter::Reference => Some((OP_LAPLACIAN, vec![0.0, 1.0])),
        Filter::AllPass | Filter::Pairwise | Filter::Covariance { .. } | Filter::IdealLowPass(_) => None,
    }
}

/// The factor of the coordinates' part with attributes present: (c / |X|_2)^2 for the
/// rotation-invariant filters, c^2 for the rotation-variant ones.
pub(crate) fn coordinate_factor(f: Filter, signals: &Signals<'_>, points: &[[f32; 3]]) -> f64 {
    coordinate_factor_with(f, signals, || signals::spectral_norm(points))
}

/// [`coordinate_factor`] with the spectral norm from `norm` (computed only when needed).
pub(crate) fn coordinate_factor_with(f: Filter, signals: &Signals<'_>, norm: impl FnOnce() -> f64) -> f64 {
    let c = f64::from(signals.c());
    match f {
        Filter::LowPass | Filter::AllPass | Filter::PolynomialVariant { .. } | Filter::IdealLowPass(_) => c * c,
        _ => {
            let norm = norm();
            if norm > 0.0 {
                (c / norm).powi(2)
            } else {
                1.0
            }
        }
    }
}

/// From the kernels' accumulated values to scores: scale back by alpha, then the filter's
/// transform (sqrt for low-pass and all-pass, the power for high-pass); see [`Finish`].
pub(crate) fn finish_with_attributes(f: Filter, alpha: f64, values: &mut [f32]) {
    let finish = Finish::of(f, alpha);
    values.iter_mut().for_each(|v| *v = finish.value(*v));
}

/// The Laplacian polynomial behind [`Filter::Reference`]: L X = (D − W) X.
pub(crate) fn laplacian() -> Polynomial {
    Polynomial::new(&[0.0, 1.0], Operator::Laplacian).expect("valid taps")
}
