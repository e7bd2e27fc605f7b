//! CPU mirror of graph_filter.wgsl on a [`Graph`] in input order (the same formulas in
//! f32), and an f64 oracle of the local variation straight from the coordinates.

use super::{apply_power, ops, Filter, Signals};
use crate::graph::Graph;
use pcresample_shaders::consts::{COVARIANCE_MIN_MINORS, OP_HIGH_PASS, OP_WEIGHTS};
use rayon::prelude::*;

/// Scores of every point (input order). Mirror of `local_variation`.
pub fn scores(points: &[[f32; 3]], graph: &Graph, filter: Filter) -> Vec<f32> {
    match filter {
        Filter::LowPass => return ops::low_pass_row_norms_cpu(graph).into_iter().map(f32::sqrt).collect(),
        Filter::Reference => {
            return scores(points, graph, Filter::Polynomial(super::laplacian()))
                .into_iter()
                .map(f32::sqrt)
                .collect();
        }
        Filter::PolynomialVariant { poly, probes } => {
            return super::probes::polynomial_row_norms_cpu(graph, &poly, probes, super::chebyshev::DEFAULT_PROBE_SEED)
                .into_iter()
                .map(f32::sqrt)
                .collect();
        }
        Filter::IdealLowPass(f) => {
            return super::probes::leverage_scores_cpu(&graph.symmetrised(), &f)
                .0
                .into_iter()
                .map(f32::sqrt)
                .collect();
        }
        Filter::Covariance { .. } => {
            let mut s = local_covariance(points, graph);
            apply_power(filter, &mut s);
            return s;
        }
        Filter::Polynomial(p) => {
            let r = ops::polynomial_cpu(points, graph, &p);
            return (0..points.len())
                .map(|i| r[0][i] * r[0][i] + r[1][i] * r[1][i] + r[2][i] * r[2][i])
                .collect();
        }
        _ => {}
    }
    if filter == Filter::AllPass {
        return vec![1.0; points.len()];
    }
    let pairwise = filter == Filter::Pairwise;
    let inv_s2 = crate::graph::csr::inv_sigma2(graph.sigma);
    let mut out: Vec<f32> = (0..graph.len())
        .into_par_iter()
        .map(|i| {
            let row = graph.row(i);
            variation_row(
                points[i],
                row.neighbors,
                row.weights,
                graph.degrees[i],
                pairwise,
                inv_s2,
                |j| points[j as usize],
            )
        })
        .collect();
    apply_power(filter, &mut out);
    out
}

/// Every point's squared local-covariance surface variation covr² (input order): the
/// weighted sums Σ w, Σ w d, Σ w d dᵀ over the row (d_j = x_j − x_i; weights shifted by the
/// row's smallest d² where every stored one underflowed, as in [`scores`]), then
/// [`covariance_score`]. Mirror of `local_covariance` (graph_filter.wgsl), same order of
/// operations in f32.
pub fn local_covariance(points: &[[f32; 3]], graph: &Graph) -> Vec<f32> {
    let inv_s2 = crate::graph::csr::inv_sigma2(graph.sigma);
    (0..graph.len())
        .into_par_iter()
        .map(|i| {
            let row = graph.row(i);
            covariance_row(points[i], row.neighbors, row.weights, graph.degrees[i], inv_s2, |j| {
                points[j as usize]
            })
        })
        .collect()
}

/// The high-pass's ‖x_i − Σ_j A_ij x_j‖² (or, `pairwise`, Σ_j W_ij ‖x_i − x_j‖²) of one row:
/// point `q`, its neighbours `nbr` (positions by `at`), their stored weights and the row's
/// degree. Where every stored weight underflowed (degree ≤ 0), the weights are recomputed
/// shifted by the row's smallest d². Shared by [`scores`] and the graph-free
/// [`super::local`] path, so both give the same bits.
pub(crate) fn variation_row(
    q: [f32; 3],
    nbr: &[u32],
    weights: &[f32],
    degree: f32,
    pairwise: bool,
    inv_s2: f32,
    at: impl Fn(u32) -> [f32; 3],
) -> f32 {
    let shifted = !pairwise && degree <= 0.0;
    let diff = |j: u32| {
        let p = at(j);
        [q[0] - p[0], q[1] - p[1], q[2] - p[2]]
    };
    let dmin = if shifted { min_d2(q, nbr, &at) } else { 0.0 };
    let mut sum = 0f32;
    let mut acc = [0f32; 3];
    for (t, &j) in nbr.iter().enumerate() {
        let d = diff(j);
        let d2 = dot(d);
        let w = if shifted {
            (-(d2 - dmin) * inv_s2).exp()
        } else {
            weights[t]
        };
        if pairwise {
            sum += w * d2;
        } else {
            sum += w;
            for a in 0..3 {
                acc[a] += w * d[a];
            }
        }
    }
    if pairwise {
        sum
    } else if sum > 0.0 {
        dot(acc.map(|v| v / sum))
    } else {
        0.0
    }
}

/// covr² of one row (see [`local_covariance`]; arguments as in [`variation_row`]).
pub(crate) fn covariance_row(
    q: [f32; 3],
    nbr: &[u32],
    weights: &[f32],
    degree: f32,
    inv_s2: f32,
    at: impl Fn(u32) -> [f32; 3],
) -> f32 {
    let shifted = degree <= 0.0;
    let diff = |j: u32| {
        let p = at(j);
        [p[0] - q[0], p[1] - q[1], p[2] - q[2]]
    };
    let dmin = if shifted { min_d2(q, nbr, &at) } else { 0.0 };
    let (mut w_sum, mut s1, mut sd, mut so) = (0f32, [0f32; 3], [0f32; 3], [0f32; 3]);
    for (t, &j) in nbr.iter().enumerate() {
        let d = diff(j);
        let w = if shifted {
            (-(dot(d) - dmin) * inv_s2).exp()
        } else {
            weights[t]
        };
        let wd = d.map(|v| w * v);
        w_sum += w;
        for a in 0..3 {
            s1[a] += wd[a];
            sd[a] += wd[a] * d[a];
        }
        so[0] += wd[0] * d[1];
        so[1] += wd[0] * d[2];
        so[2] += wd[1] * d[2];
    }
    covariance_score(w_sum, s1, sd, so)
}

/// The row's smallest squared distance (the shift of rows whose weights all underflowed;
/// ‖x_j − x_i‖² and ‖x_i − x_j‖² are the same bits).
fn min_d2(q: [f32; 3], nbr: &[u32], at: &impl Fn(u32) -> [f32; 3]) -> f32 {
    nbr.iter()
        .map(|&j| {
            let p = at(j);
            dot([q[0] - p[0], q[1] - p[1], q[2] - p[2]])
        })
        .fold(3.0e38f32, f32::min)
}

#[inline]
fn dot(d: [f32; 3]) -> f32 {
    d[0] * d[0] + d[1] * d[1] + d[2] * d[2]
}

/// covr² of one row from its sums: `w` = Σ w, `s1` = Σ w d, `sd` = Σ w (d_x², d_y², d_z²),
/// `so` = Σ w (d_x d_y, d_x d_z, d_y d_z). C = sd/w − m mᵀ (m = s1/w) is divided by its trace
/// first (covr is scale-invariant, and C / tr C keeps det and q away from f32's range ends);
/// then covr = det / q with q the sum of the 2×2 principal minors (the same value as
/// (t² − tr C²)/2, with less cancellation). 0 for an empty row, a point (tr C ≤ 0) or a line
/// (q below [`COVARIANCE_MIN_MINORS`], where det / q would be rounding noise over rounding
/// noise); clamped to 1/9, its largest value (det / q ≤ λ₀ ≤ tr / 3, an isotropic C), against
/// rounding. Mirror of `covariance_score` (graph_filter.wgsl).
pub fn covariance_score(w: f32, s1: [f32; 3], sd: [f32; 3], so: [f32; 3]) -> f32 {
    // NaN counts as not positive, as the shader's `!(x > 0.0)` has it.
    if w.is_nan() || w <= 0.0 {
        return 0.0;
    }
    let m = s1.map(|v| v / w);
    let dg = [0, 1, 2].map(|a| sd[a] / w - m[a] * m[a]);
    let od = [
        so[0] / w - m[0] * m[1],
        so[1] / w - m[0] * m[2],
        so[2] / w - m[1] * m[2],
    ];
    let t = dg[0] + dg[1] + dg[2];
    if t.is_nan() || t <= 0.0 {
        return 0.0;
    }
    let a = dg.map(|v| v / t);
    let b = od.map(|v| v / t);
    let q = a[0] * a[1] - b[0] * b[0] + a[0] * a[2] - b[1] * b[1] + a[1] * a[2] - b[2] * b[2];
    if q.is_nan() || q <= COVARIANCE_MIN_MINORS {
        return 0.0;
    }
    let det =
        a[0] * (a[1] * a[2] - b[2] * b[2]) - b[0] * (b[0] * a[2] - b[2] * b[1]) + b[1] * (b[0] * b[2] - a[1] * b[1]);
    let c = (det.max(0.0) / q).min(1.0 / 9.0);
    c * c
}

/// The local variation ‖Σ_j A_ij (x_i − x_j)‖² in f64 from the coordinates and the
/// graph's neighbour lists, with A = D⁻¹W recomputed in f64 (the precision reference).
pub fn local_variation_f64(points: &[[f64; 3]], graph: &Graph) -> Vec<f64> {
    let s2 = f64::from(graph.sigma).powi(2);
    let inv = if s2 > 0.0 { 1.0 / s2 } else { 1.0 };
    (0..graph.len())
        .into_par_iter()
        .map(|i| {
            let row = graph.row(i);
            let q = points[i];
            let d: Vec<[f64; 3]> = row
                .neighbors
                .iter()
                .map(|&j| {
                    let p = points[j as usize];
                    [q[0] - p[0], q[1] - p[1], q[2] - p[2]]
                })
                .collect();
            let d2: Vec<f64> = d.iter().map(|v| v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).collect();
            let dmin = d2.iter().copied().fold(f64::INFINITY, f64::min);
            let w: Vec<f64> = d2.iter().map(|&x| (-(x - dmin) * inv).exp()).collect();
            let total: f64 = w.iter().sum();
            if total == 0.0 || d.is_empty() {
                return 0.0;
            }
            let mut acc = [0.0; 3];
            for (v, wi) in d.iter().zip(&w) {
                for a in 0..3 {
                    acc[a] += wi * v[a];
                }
            }
            acc.iter().map(|a| (a / total).powi(2)).sum()
        })
        .collect()
}

/// The denoised coordinates (input order): ½ (I + D⁻¹W) X in the difference form
/// x_i − ½ Σ_j A_ij (x_i − x_j) (see [`super::gpu::denoise`], its mirror).
pub fn denoise(points: &[[f32; 3]], graph: &Graph) -> Vec<[f32; 3]> {
    let zero = vec![[0f32; 3]; points.len()];
    // Horner with the transition high-pass response (op 4): y = -x/2, then Op(y) + x.
    let y = ops::matvec3_cpu(graph, OP_WEIGHTS, Some((points, -0.5)), &zero);
    ops::matvec3_cpu(graph, OP_HIGH_PASS, Some((points, 1.0)), &y)
}

/// Scores with attribute signals on the CPU. Mirror of [`super::gpu::scores_with`].
pub fn scores_with(
    points: &[[f32; 3]],
    graph: &Graph,
    filter: Filter,
    signals: &Signals<'_>,
) -> crate::Result<Vec<f32>> {
    signals.validate(points.len())?;
    if signals.attributes.is_empty() {
        return Ok(scores(points, graph, filter));
    }
    let (op, taps) = match filter {
        Filter::Pairwise => return Err(crate::error::invalid("filter", filter, "pairwise takes no attributes")),
        Filter::Covariance { .. } => {
            return Err(crate::error::invalid(
                "filter",
                filter,
                "covariance takes no attributes",
            ))
        }
        Filter::IdealLowPass(f) => {
            let sym = graph.symmetrised();
            let values: Vec<&[f32]> = signals.attributes.iter().map(|a| a.values).collect();
            let (mut base, responses, _) = super::probes::ideal_low_pass_cpu(&sym, &f, &values);
            let alpha = super::coordinate_factor(filter, signals, points);
            for (a, r) in signals.attributes.iter().zip(responses) {
                #[allow(clippy::cast_possible_truncation, reason = "a weight in f32")]
                let w = (f64::from(a.weight).powi(2) / alpha) as f32;
                for (b, v) in base.iter_mut().zip(&r) {
                    *b += w * v * v;
                }
            }
            super::finish_with_attributes(filter, alpha, &mut base);
            return Ok(base);
        }
        Filter::Polynomial(p) | Filter::PolynomialVariant { poly: p, .. } => {
            (p.operator.code(), p.coefficients().to_vec())
        }
        f => super::response_of(f).unwrap_or((OP_WEIGHTS, vec![1.0])),
    };
    let alpha = super::coordinate_factor(filter, signals, points);
    // The kernels' pre-transform values: squared norms, |F_i|^2 or ones.
    let mut base = match filter {
        Filter::LowPass => ops::low_pass_row_norms_cpu(graph),
        Filter::AllPass => vec![1.0; points.len()],
        Filter::HighPass { .. } => scores(points, graph, Filter::HighPass { power: 2 }),
        Filter::Reference => scores(points, graph, Filter::Polynomial(super::laplacian())),
        Filter::PolynomialVariant { poly, probes } => {
            super::probes::polynomial_row_norms_cpu(graph, &poly, probes, super::chebyshev::DEFAULT_PROBE_SEED)
        }
        f => scores(points, graph, f),
    };
    for a in &signals.attributes {
        let r = if filter == Filter::AllPass {
            a.values.to_vec()
        } else {
            ops::polynomial_of_cpu(graph, op, &taps, a.values)
        };
        #[allow(clippy::cast_possible_truncation, reason = "a weight in f32")]
        let w = (f64::from(a.weight).powi(2) / alpha) as f32;
        for (b, v) in base.iter_mut().zip(&r) {
            *b += w * v * v;
        }
    }
    super::finish_with_attributes(filter, alpha, &mut base);
    Ok(base)
}
