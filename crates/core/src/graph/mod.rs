//! The weighted neighbour graph of a point cloud: what to build ([`GraphConfig`]) and the
//! result read back to the CPU ([`Graph`]).
//!
//! Edges (i, j) join a point to its k nearest other points (`knn:k`) or to every other
//! point within a radius (`radius:t`, optionally capped to the `max` nearest). Weights are
//! W_ij = exp(-|x_i - x_j|^2 / sigma^2) and degrees d_i = sum_j W_ij. The default sigma is
//! the mean length of the directed edges (i, j): all of them on a radius graph and on a
//! kNN graph of up to 2^18 points, those of a sixteenth of the rows on a larger kNN graph
//! ([`sigma`] says which).
//!
//! Degenerate inputs have fixed outcomes: a cloud of N <= k points gives every point its
//! N - 1 others; an isolated point of a radius graph has an empty row and degree 0; when
//! every edge has length zero (all points identical) sigma is reported as 0 and every
//! weight is 1. No path produces a NaN.

pub mod auto;
pub mod cpu;
pub mod csr;
pub mod gpu;
pub mod grid;
#[cfg(feature = "testing")]
pub mod oracle;
pub mod sigma;
pub mod symmetric;

pub use csr::Graph;
pub use grid::GridLayout;

use crate::error::{invalid, Result};
use std::fmt;
use std::str::FromStr;

/// Largest k of a kNN graph.
pub const MAX_K: u32 = 64;
/// Largest neighbour cap of a radius graph.
pub const MAX_RADIUS_CAP: u32 = pcresample_shaders::consts::MAX_LIST;

/// Which neighbours make the edges.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum GraphKind {
    /// The k nearest other points (ties at equal distance go to the smaller index).
    Knn {
        /// Neighbours per point, 1 to [`MAX_K`].
        k: u32,
    },
    /// Every other point within `radius`, optionally only the `max` nearest of them.
    Radius {
        /// The radius τ, in the cloud's units.
        radius: f32,
        /// Keep at most this many (the nearest), 1 to [`MAX_RADIUS_CAP`].
        max: Option<u32>,
    },
    /// A kNN graph whose k is chosen from the cloud ([`auto::choose`]); every run resolves
    /// it ([`GraphConfig::resolve`]) before building.
    Auto,
}

impl GraphKind {
    /// The kNN graph with k neighbours.
    pub fn knn(k: u32) -> Self {
        Self::Knn { k }
    }

    /// The radius graph, uncapped.
    pub fn radius(radius: f32) -> Self {
        Self::Radius { radius, max: None }
    }

    /// Checks the parameters' ranges.
    pub fn validate(&self) -> Result<()> {
        match *self {
            Self::Knn { k } if !(1..=MAX_K).contains(&k) => Err(invalid("k", k, format!("k must be 1 to {MAX_K}"))),
            Self::Radius { radius, .. } if !(radius.is_finite() && radius > 0.0) => {
                Err(invalid("radius", radius, "the radius must be a positive number"))
            }
            Self::Radius { max: Some(m), .. } if !(1..=MAX_RADIUS_CAP).contains(&m) => Err(invalid(
                "radius cap",
                m,
                format!("the neighbour cap must be 1 to {MAX_RADIUS_CAP}"),
            )),
            _ => Ok(()),
        }
    }
}

impl Default for GraphKind {
    fn default() -> Self {
        Self::Knn { k: 10 }
    }
}

impl fmt::Display for GraphKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Knn { k } => write!(f, "knn:{k}"),
            Self::Radius { radius, max: None } => write!(f, "radius:{radius}"),
            Self::Radius { radius, max: Some(m) } => write!(f, "radius:{radius},{m}"),
            Self::Auto => f.write_str("auto"),
        }
    }
}

impl FromStr for GraphKind {
    type Err = crate::Error;

    /// Parses `knn`, `knn:K`, `radius:T`, `radius:T,MAX` or `auto`.
    fn from_str(s: &str) -> Result<Self> {
        let bad = |why: &str| invalid("graph", s, why);
        let (name, args) = s.split_once(':').unwrap_or((s, ""));
        let kind = match name.trim() {
            "auto" if args.is_empty() => Self::Auto,
            "knn" if args.is_empty() => Self::default(),
            "knn" => Self::Knn {
                k: args
                    .trim()
                    .parse()
                    .map_err(|_| bad("expected knn:K with K an integer"))?,
            },
            "radius" => {
                let (t, m) = args.split_once(',').unwrap_or((args, ""));
                let radius = t
                    .trim()
                    .parse()
                    .map_err(|_| bad("expected radius:T[,MAX] with T a number"))?;
                let max = if m.trim().is_empty() {
                    None
                } else {
                    Some(m.trim().parse().map_err(|_| bad("MAX must be an integer"))?)
                };
                Self::Radius { radius, max }
            }
            _ => return Err(bad("expected knn:K, radius:T[,MAX] or auto")),
        };
        kind.validate()?;
        Ok(kind)
    }
}

/// How sigma of the Gaussian weights is chosen.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum Sigma {
    /// The mean edge length: of every edge on a radius graph, of a sixteenth of the rows
    /// on a kNN graph of more than 2^18 points (see [`sigma`]).
    #[default]
    Auto,
    /// A fixed value, in the cloud's units.
    Fixed(f32),
}

impl FromStr for Sigma {
    type Err = crate::Error;

    /// Parses `auto` or a positive number.
    fn from_str(s: &str) -> Result<Self> {
        if s.trim() == "auto" {
            return Ok(Self::Auto);
        }
        match s.trim().parse::<f32>() {
            Ok(v) if v.is_finite() && v > 0.0 => Ok(Self::Fixed(v)),
            _ => Err(invalid("sigma", s, "expected `auto` or a positive number")),
        }
    }
}

impl fmt::Display for Sigma {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Auto => f.write_str("auto"),
            Self::Fixed(v) => write!(f, "{v}"),
        }
    }
}

/// What graph to build.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct GraphConfig {
    /// kNN or radius.
    pub kind: GraphKind,
    /// Sigma of the weights.
    pub sigma: Sigma,
}

impl GraphConfig {
    /// Checks every parameter.
    pub fn validate(&self) -> Result<()> {
        self.kind.validate()?;
        if let Sigma::Fixed(v) = self.sigma {
            if !(v.is_finite() && v > 0.0) {
                return Err(invalid("sigma", v, "sigma must be a positive number"));
            }
        }
        Ok(())
    }

    /// The configuration with [`GraphKind::Auto`] replaced by the kNN graph chosen for
    /// `points` (any other kind is returned as it is).
    pub fn resolve(&self, points: &[[f32; 3]]) -> Self {
        match self.kind {
            GraphKind::Auto => Self {
                kind: auto::choose(points).kind,
                ..*self
            },
            _ => *self,
        }
    }
}
