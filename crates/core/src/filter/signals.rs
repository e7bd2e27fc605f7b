//! Signals beyond the coordinates: attributes (colour channels, intensity, any scalar
//! field), each with a weight that says how much its contrasts count against geometry,
//! and the normalisation c of the paper (coordinates scaled so their spectral norm is c).
//!
//! With attributes, each filter's score combines the coordinates' and the attributes'
//! responses (the weight multiplies the attribute signal, so it enters squared):
//! * high-pass, polynomial: s_i = (c/‖X‖₂)² ‖(F X)_i‖² + Σ_a w_a² (F x_a)_i²;
//! * low-pass (rotation-variant, the paper's theorem): s_i = sqrt(c² ‖F_i‖² + Σ_a w_a² (F x_a)_i²);
//! * all-pass: s_i = sqrt(c² + Σ_a w_a² x_a,i²).
//!
//! ‖X‖₂ is the spectral norm of the recentred N×3 coordinate matrix: the square root of the
//! largest eigenvalue of its 3×3 Gram matrix.

use crate::error::{invalid, Result};

/// One attribute signal, in input order.
#[derive(Debug, Clone, Copy)]
pub struct Attribute<'a> {
    /// A value per point.
    pub values: &'a [f32],
    /// How much its contrasts count (multiplies the signal).
    pub weight: f32,
}

/// The signals of a cloud besides its coordinates.
#[derive(Debug, Clone, Default)]
pub struct Signals<'a> {
    /// Attributes with their weights.
    pub attributes: Vec<Attribute<'a>>,
    /// The paper's c (default 1).
    pub c: Option<f32>,
}

impl Signals<'_> {
    /// c, 1 by default.
    pub fn c(&self) -> f32 {
        self.c.unwrap_or(1.0)
    }

    /// Checks lengths and values.
    pub fn validate(&self, n: usize) -> Result<()> {
        if !(self.c() > 0.0 && self.c().is_finite()) {
            return Err(invalid("c", self.c(), "must be a positive number"));
        }
        for (k, a) in self.attributes.iter().enumerate() {
            if a.values.len() != n {
                return Err(invalid(
                    "attribute",
                    k,
                    format!("has {} values for {n} points", a.values.len()),
                ));
            }
            if !a.weight.is_finite() {
                return Err(invalid("attribute weight", a.weight, "must be finite"));
            }
            if let Some(i) = a.values.iter().position(|v| !v.is_finite()) {
                return Err(invalid("attribute", k, format!("value at index {i} is not finite")));
            }
        }
        Ok(())
    }
}

/// Spectral norm of the coordinates recentred on their mean (f64).
pub fn spectral_norm(points: &[[f32; 3]]) -> f64 {
    let n = points.len().max(1) as f64;
    let mut mean = [0.0f64; 3];
    for p in points {
        for a in 0..3 {
            mean[a] += f64::from(p[a]);
        }
    }
    mean.iter_mut().for_each(|m| *m /= n);
    let mut g = [[0.0f64; 3]; 3];
    for p in points {
        let d = [0, 1, 2].map(|a| f64::from(p[a]) - mean[a]);
        for r in 0..3 {
            for c in 0..3 {
                g[r][c] += d[r] * d[c];
            }
        }
    }
    largest_eigenvalue_sym3(g).max(0.0).sqrt()
}

/// Largest eigenvalue of a symmetric 3×3 matrix (closed form, trigonometric).
pub(crate) fn largest_eigenvalue_sym3(a: [[f64; 3]; 3]) -> f64 {
    let p1 = a[0][1].powi(2) + a[0][2].powi(2) + a[1][2].powi(2);
    let q = (a[0][0] + a[1][1] + a[2][2]) / 3.0;
    if p1 == 0.0 {
        return a[0][0].max(a[1][1]).max(a[2][2]);
    }
    let p2 = (a[0][0] - q).powi(2) + (a[1][1] - q).powi(2) + (a[2][2] - q).powi(2) + 2.0 * p1;
    let p = (p2 / 6.0).sqrt();
    let b = |r: usize, c: usize| (a[r][c] - if r == c { q } else { 0.0 }) / p;
    let det = b(0, 0) * (b(1, 1) * b(2, 2) - b(1, 2) * b(2, 1)) - b(0, 1) * (b(1, 0) * b(2, 2) - b(1, 2) * b(2, 0))
        + b(0, 2) * (b(1, 0) * b(2, 1) - b(1, 1) * b(2, 0));
    let r = (det / 2.0).clamp(-1.0, 1.0);
    let phi = r.acos() / 3.0;
    q + 2.0 * p * phi.cos()
}
