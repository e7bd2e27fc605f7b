//! The ideal low-pass filter without an eigendecomposition: a Chebyshev approximation of
//! the band-limiting step of the normalised adjacency A = D^-½ W D^-½ (symmetrised graph).
//!
//! A's eigenvalues μ lie in [-1, 1]; graph frequency 1 − μ, so the b lowest frequencies are
//! the b largest μ. The projector onto them is the step g(μ) = [μ ≥ μ_c]; with μ = cos θ its
//! Chebyshev series is c_0 = θ_c/π, c_k = 2 sin(kθ_c)/(kπ), damped by Jackson's factors so
//! the truncated series has no Gibbs ripples and stays within [0, 1] (Di Napoli, Polizzi and
//! Saad, "Efficient estimation of eigenvalue counts in an interval", NLAA 2016).
//!
//! The cutoff μ_c comes from the same probes: the moments m_k = mean_r z_rᵀ T_k(A) z_r give
//! the eigenvalue count above μ, Σ_k g_k c_k(θ) m_k, which grows with θ (the moments are
//! those of a non-negative measure), so bisection finds the θ_c where it equals b.
//! The leverage score of point i is ‖V_b row i‖² = P_ii = Σ_j P_ij² (P a projector),
//! estimated as mean_r ((P̃ z_r)_i)² with random ±1 probes z_r.

use crate::error::{invalid, Result};
use std::f64::consts::PI;
use std::fmt;

/// Default Chebyshev order of the ideal low-pass.
pub const DEFAULT_ORDER: u32 = 60;
/// Default number of probe vectors of the ideal low-pass and of probe row norms.
pub const DEFAULT_PROBES: u32 = 128;
/// Default seed of the probe vectors.
pub const DEFAULT_PROBE_SEED: u64 = 0x5eed;
/// Highest Chebyshev order.
pub const MAX_ORDER: u32 = 1000;

/// Parameters of the ideal low-pass.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct IdealLowPass {
    /// The bandwidth b: how many of the lowest graph frequencies the band keeps.
    pub band: u32,
    /// Chebyshev order of the step approximation.
    pub order: u32,
    /// Random ±1 probe vectors.
    pub probes: u32,
    /// Seed of the probes.
    pub seed: u64,
}

impl IdealLowPass {
    /// Bandwidth `band` with the default order, probes and seed.
    pub fn new(band: u32) -> Self {
        Self {
            band,
            order: DEFAULT_ORDER,
            probes: DEFAULT_PROBES,
            seed: DEFAULT_PROBE_SEED,
        }
    }

    /// Checks the ranges.
    pub fn validate(&self) -> Result<()> {
        if self.band == 0 {
            return Err(invalid("bandwidth", self.band, "must be at least 1"));
        }
        if !(1..=MAX_ORDER).contains(&self.order) {
            return Err(invalid(
                "Chebyshev order",
                self.order,
                format!("must be 1 to {MAX_ORDER}"),
            ));
        }
        if self.probes == 0 {
            return Err(invalid("probes", self.probes, "must be at least 1"));
        }
        Ok(())
    }

    /// Parses `B[,ORDER[,PROBES[,SEED]]]`.
    pub fn parse(spec: &str) -> Result<Self> {
        let bad = || {
            invalid(
                "filter",
                format!("ideal-low-pass:{spec}"),
                "expected ideal-low-pass:B[,ORDER[,PROBES[,SEED]]]",
            )
        };
        let parts: Vec<&str> = spec.split(',').map(str::trim).collect();
        if parts.is_empty() || parts.len() > 4 {
            return Err(bad());
        }
        let num = |s: &str| s.parse::<u64>().map_err(|_| bad());
        let small = |s: &str| u32::try_from(num(s)?).map_err(|_| bad());
        let mut f = Self::new(small(parts[0])?);
        if let Some(o) = parts.get(1) {
            f.order = small(o)?;
        }
        if let Some(p) = parts.get(2) {
            f.probes = small(p)?;
        }
        if let Some(s) = parts.get(3) {
            f.seed = num(s)?;
        }
        f.validate()?;
        Ok(f)
    }
}

impl fmt::Display for IdealLowPass {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "ideal-low-pass:{},{},{},{}",
            self.band, self.order, self.probes, self.seed
        )
    }
}

/// Jackson damping factors g_0 .. g_K of a Chebyshev series of order K.
pub fn jackson(order: u32) -> Vec<f64> {
    let k1 = f64::from(order) + 1.0;
    let a = PI / k1;
    (0..=order)
        .map(|k| {
            let k = f64::from(k);
            ((k1 - k) * (a * k).cos() + (a * k).sin() / a.tan()) / k1
        })
        .collect()
}

/// Chebyshev coefficients c_0 .. c_K of the step [μ ≥ cos θ_c] on [-1, 1].
pub fn step_coefficients(theta_c: f64, order: u32) -> Vec<f64> {
    (0..=order)
        .map(|k| {
            if k == 0 {
                theta_c / PI
            } else {
                let k = f64::from(k);
                2.0 * (k * theta_c).sin() / (k * PI)
            }
        })
        .collect()
}

/// The damped coefficients g_k c_k of the step at θ_c.
pub fn damped_step(theta_c: f64, order: u32) -> Vec<f64> {
    jackson(order)
        .iter()
        .zip(step_coefficients(theta_c, order))
        .map(|(g, c)| g * c)
        .collect()
}

/// Estimated number of eigenvalues μ ≥ cos θ from the moments m_k.
pub fn count_above(theta: f64, moments: &[f64]) -> f64 {
    let order = u32::try_from(moments.len().saturating_sub(1)).unwrap_or(u32::MAX);
    damped_step(theta, order).iter().zip(moments).map(|(c, m)| c * m).sum()
}

/// The θ_c whose estimated count is `band` (bisection; the count grows with θ).
pub fn cutoff_for_band(moments: &[f64], band: f64) -> f64 {
    let (mut lo, mut hi) = (0.0f64, PI);
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if count_above(mid, moments) < band {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// What a leverage-score estimate found besides the scores.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LeverageInfo {
    /// The cutoff μ_c = cos θ_c of the normalised adjacency.
    pub cutoff: f64,
    /// The eigenvalue count the moments give at the cutoff (≈ b).
    pub count: f64,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_damped_step_is_a_step() {
        let c = damped_step(1.0, 200);
        let at = |mu: f64| {
            let t = mu.acos();
            c.iter()
                .enumerate()
                .map(|(k, ck)| ck * (k as f64 * t).cos())
                .sum::<f64>()
        };
        assert!((at(0.9) - 1.0).abs() < 0.02, "{}", at(0.9));
        assert!(at(0.2).abs() < 0.02, "{}", at(0.2));
        assert!((at(1.0f64.cos()) - 0.5).abs() < 0.05);
    }

    #[test]
    fn bisection_counts_a_known_spectrum() {
        // Moments of 10 eigenvalues at 0.95 and 90 at -0.5 (one unit probe each).
        let order = 80;
        let moments: Vec<f64> = (0..=order)
            .map(|k| {
                let k = f64::from(k);
                10.0 * (k * 0.95f64.acos()).cos() + 90.0 * (k * (-0.5f64).acos()).cos()
            })
            .collect();
        let theta = cutoff_for_band(&moments, 10.0);
        assert!(theta.cos() < 0.95 && theta.cos() > -0.5, "cutoff {}", theta.cos());
    }
}
