//! `--graph auto`: the kNN graph's k chosen from the cloud.
//!
//! A neighbourhood's surface variation λ₀ / (λ₀ + λ₁ + λ₂) (unweighted covariance of the
//! point and its k nearest) has two sources. Where noise dominates, λ₀ stays at the noise's
//! variance while λ₁ and λ₂ grow with the neighbourhood, so the variation falls as k grows;
//! where the surface's curvature dominates, λ₀ grows faster than λ₁ and λ₂ (with the
//! fourth power of the radius against the second), so it rises. The median over a few
//! thousand probe points at [`SMALL`] and [`LARGE`] neighbours tells which holds: a smooth,
//! curvature-dominated cloud gets the smaller [`SMOOTH_K`] (its contours stay sharper), a
//! noisy one [`NOISY_K`] (the larger neighbourhood averages the noise).
//!
//! The probes are the points whose coordinates hash below a threshold, so the choice does
//! not depend on the order of the points in the file. EVALUATION.md has the measurements
//! that set the two values.

use super::cpu::grid_hash::SortedGrid;
use super::cpu::sorted_grid;
use super::GraphKind;
use rayon::prelude::*;

/// k where curvature dominates.
pub const SMOOTH_K: u32 = 24;
/// k where noise dominates (and for clouds too small to tell).
pub const NOISY_K: u32 = 30;
/// About this many probe points.
const PROBES: u64 = 4096;
/// The smaller of the two neighbourhoods compared...
pub const SMALL: usize = 16;
/// ...and the larger.
pub const LARGE: usize = 48;

/// What [`choose`] found.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Choice {
    /// The chosen graph: `knn:`[`SMOOTH_K`] or `knn:`[`NOISY_K`].
    pub kind: GraphKind,
    /// Median surface variation of the probes with [`SMALL`] neighbours...
    pub small: f64,
    /// ...and with [`LARGE`] (0 for both when the cloud is too small to tell).
    pub large: f64,
    /// Probe points measured.
    pub probes: usize,
}

/// Chooses k for `points` (see the module notes). A cloud of at most 2 × [`LARGE`] points
/// gets [`NOISY_K`].
pub fn choose(points: &[[f32; 3]]) -> Choice {
    if points.len() <= 2 * LARGE {
        return TOO_SMALL;
    }
    choose_on(&sorted_grid(points))
}

/// The choice for a cloud too small to tell.
const TOO_SMALL: Choice = Choice {
    kind: GraphKind::Knn { k: NOISY_K },
    small: 0.0,
    large: 0.0,
    probes: 0,
};

/// [`choose`] on the points already sorted into their grid.
pub fn choose_on(grid: &SortedGrid) -> Choice {
    let n = grid.len();
    if n <= 2 * LARGE {
        return TOO_SMALL;
    }
    let threshold = (u64::MAX / n as u64).saturating_mul(PROBES);
    let probes: Vec<usize> = (0..n)
        .into_par_iter()
        .filter(|&i| hash(grid.point(i)) <= threshold)
        .collect();
    let max_level = grid.layout.max_level();
    let variation: Vec<(f64, f64)> = probes
        .par_iter()
        .map_init(
            || (Vec::new(), None),
            |(out, hint), &i| {
                grid.knn_row(i, LARGE, f32::MAX, max_level, hint, out);
                let mut near = vec![grid.point(i)];
                near.extend(out.iter().map(|e| grid.point(e.sorted as usize)));
                (
                    surface_variation(&near[..(SMALL + 1).min(near.len())]),
                    surface_variation(&near),
                )
            },
        )
        .collect();
    if variation.is_empty() {
        return TOO_SMALL;
    }
    let small = median(variation.iter().map(|v| v.0).collect());
    let large = median(variation.iter().map(|v| v.1).collect());
    Choice {
        kind: GraphKind::knn(if large >= small { SMOOTH_K } else { NOISY_K }),
        small,
        large,
        probes: probes.len(),
    }
}

/// λ₀ / (λ₀ + λ₁ + λ₂) of the points' covariance (0 when they all coincide).
fn surface_variation(points: &[[f32; 3]]) -> f64 {
    #[allow(clippy::cast_precision_loss, reason = "a few dozen points")]
    let count = points.len() as f64;
    let mut mean = [0f64; 3];
    for p in points {
        for a in 0..3 {
            mean[a] += f64::from(p[a]) / count;
        }
    }
    let mut c = [[0f64; 3]; 3];
    for p in points {
        let d = [0, 1, 2].map(|a| f64::from(p[a]) - mean[a]);
        for r in 0..3 {
            for s in 0..3 {
                c[r][s] += d[r] * d[s] / count;
            }
        }
    }
    let trace = c[0][0] + c[1][1] + c[2][2];
    if !trace.is_finite() || trace <= 0.0 {
        return 0.0;
    }
    (smallest_eigenvalue(&c) / trace).clamp(0.0, 1.0)
}

/// The smallest eigenvalue of a symmetric 3 × 3 matrix (the trigonometric closed form).
fn smallest_eigenvalue(a: &[[f64; 3]; 3]) -> f64 {
    let q = (a[0][0] + a[1][1] + a[2][2]) / 3.0;
    let off = a[0][1] * a[0][1] + a[0][2] * a[0][2] + a[1][2] * a[1][2];
    let p2 = (0..3).map(|i| (a[i][i] - q).powi(2)).sum::<f64>() + 2.0 * off;
    if !p2.is_finite() || p2 <= 0.0 {
        return q;
    }
    let p = (p2 / 6.0).sqrt();
    let b = |r: usize, s: usize| (a[r][s] - if r == s { q } else { 0.0 }) / p;
    let det = b(0, 0) * (b(1, 1) * b(2, 2) - b(1, 2) * b(2, 1)) - b(0, 1) * (b(1, 0) * b(2, 2) - b(1, 2) * b(2, 0))
        + b(0, 2) * (b(1, 0) * b(2, 1) - b(1, 1) * b(2, 0));
    let phi = (det / 2.0).clamp(-1.0, 1.0).acos() / 3.0;
    q + 2.0 * p * (phi + 2.0 * std::f64::consts::FRAC_PI_3).cos()
}

fn median(mut v: Vec<f64>) -> f64 {
    let mid = v.len() / 2;
    *v.select_nth_unstable_by(mid, f64::total_cmp).1
}

/// A mix of the coordinates' bits (splitmix64's finaliser), the same for a point wherever
/// it lies in the file.
fn hash(p: [f32; 3]) -> u64 {
    let mut h = u64::from(p[0].to_bits()) | (u64::from(p[1].to_bits()) << 32);
    h ^= u64::from(p[2].to_bits()).wrapping_mul(0x9e37_79b9_7f4a_7c15);
    h = (h ^ (h >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    h = (h ^ (h >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    h ^ (h >> 31)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A sphere of radius 1 sampled on a golden-angle spiral, each point moved along the
    /// normal by up to ± `noise`.
    fn sphere(n: usize, noise: f32) -> Vec<[f32; 3]> {
        let golden = std::f32::consts::PI * (3.0 - 5f32.sqrt());
        (0..n)
            .map(|i| {
                #[allow(clippy::cast_precision_loss, reason = "small test cloud")]
                let (t, fi) = ((i as f32 + 0.5) / n as f32, i as f32);
                let z = 1.0 - 2.0 * t;
                let r = (1.0 - z * z).sqrt();
                let jitter = (hash([fi, 0.0, 0.0]) % 2001) as f32 / 1000.0 - 1.0;
                let s = 1.0 + noise * jitter;
                [s * r * (golden * fi).cos(), s * r * (golden * fi).sin(), s * z]
            })
            .collect()
    }

    #[test]
    fn a_smooth_sphere_gets_the_small_k_and_a_noisy_one_the_large() {
        let smooth = choose(&sphere(20_000, 0.0));
        assert_eq!(smooth.kind, GraphKind::knn(SMOOTH_K), "{smooth:?}");
        assert!(smooth.probes > 1000, "{smooth:?}");
        // Spacing about 0.025: noise of ± 0.02 dominates the curvature at these scales.
        let noisy = choose(&sphere(20_000, 0.02));
        assert_eq!(noisy.kind, GraphKind::knn(NOISY_K), "{noisy:?}");
    }

    #[test]
    fn smallest_eigenvalue_of_known_matrices() {
        let d = smallest_eigenvalue(&[[3.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 2.0]]);
        assert!((d - 1.0).abs() < 1e-12, "{d}");
        // Eigenvalues 1, 1 and 4 (the all-ones matrix plus the identity).
        let m = smallest_eigenvalue(&[[2.0, 1.0, 1.0], [1.0, 2.0, 1.0], [1.0, 1.0, 2.0]]);
        assert!((m - 1.0).abs() < 1e-12, "{m}");
        assert_eq!(
            smallest_eigenvalue(&[[5.0, 0.0, 0.0], [0.0, 5.0, 0.0], [0.0, 0.0, 5.0]]),
            5.0
        );
    }

    #[test]
    fn the_choice_ignores_point_order_and_small_clouds() {
        let mut points = sphere(5_000, 0.005);
        let a = choose(&points);
        points.reverse();
        assert_eq!(choose(&points), a);
        let tiny = choose(&points[..50]);
        assert_eq!((tiny.kind, tiny.probes), (GraphKind::knn(NOISY_K), 0));
    }
}
