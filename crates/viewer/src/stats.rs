//! Score statistics for the legend and the histogram: robust display ranges (quantiles),
//! histogram bins on a linear or log axis, the top-M score threshold and the per-point flags
//! the CPU path uploads to the renderer (on the GPU they are marked by core's
//! `sample::mark_on_gpu`, which core tests against its CPU mirror). Pure CPU code, unit tested.

use crate::render::{FLAG_BAND_SHIFT, FLAG_GRAPH, FLAG_UNIFORM};

/// The `q` quantile (0..=1) of the finite values of `v`, from a strided subsample of at most
/// 200,000 values (exact below that); `None` when there are none.
pub fn quantile(v: &[f32], q: f64) -> Option<f32> {
    let step = (v.len() / 200_000).max(1);
    let mut s: Vec<f32> = v.iter().step_by(step).copied().filter(|x| x.is_finite()).collect();
    if s.is_empty() {
        return None;
    }
    s.sort_unstable_by(f32::total_cmp);
    #[allow(
        clippy::cast_possible_truncation,
        clippy::cast_sign_loss,
        reason = "an index below len"
    )]
    let i = ((s.len() - 1) as f64 * q.clamp(0.0, 1.0)).round() as usize;
    Some(s[i])
}

/// The display range of `scores`: the 1st to 99th percentile (`robust`) or min to max; on a
/// log axis only positive scores count. Never empty: hi > lo.
pub fn display_range(scores: &[f32], log: bool, robust: bool) -> (f32, f32) {
    let pos: Vec<f32>;
    let v = if log {
        pos = scores.iter().copied().filter(|&s| s > 0.0).collect();
        &pos[..]
    } else {
        scores
    };
    let (qa, qb) = if robust { (0.01, 0.99) } else { (0.0, 1.0) };
    let lo = quantile(v, qa).unwrap_or(if log { 1e-6 } else { 0.0 });
    let hi = quantile(v, qb).unwrap_or(lo + 1.0);
    if hi > lo {
        (lo, hi)
    } else if log {
        (lo, lo * 10.0)
    } else {
        (lo, lo + lo.abs().max(1e-6))
    }
}

/// `bins` counts of the scores within lo..=hi (outside values go to the end bins), on a
/// linear or log axis; returns the bin centres (in score units) and counts.
pub fn histogram(scores: &[f32], lo: f32, hi: f32, log: bool, bins: usize) -> Vec<(f64, usize)> {
    let bins = bins.max(1);
    let f = |s: f32| {
        if log {
            f64::from(s.max(1e-30)).ln()
        } else {
            f64::from(s)
        }
    };
    let (a, b) = (f(lo), f(hi));
    let width = (b - a).max(1e-300) / bins as f64;
    let mut counts = vec![0usize; bins];
    for &s in scores {
        if !s.is_finite() {
            continue;
        }
        #[allow(
            clippy::cast_possible_truncation,
            clippy::cast_sign_loss,
            reason = "clamped to the bins"
        )]
        let k = (((f(s) - a) / width).floor().max(0.0) as usize).min(bins - 1);
        counts[k] += 1;
    }
    counts
        .into_iter()
        .enumerate()
        .map(|(k, c)| {
            let x = a + (k as f64 + 0.5) * width;
            (if log { x.exp() } else { x }, c)
        })
        .collect()
}

/// The M-th largest score: the threshold a top-M sampler cuts at.
pub fn top_threshold(scores: &[f32], m: usize) -> Option<f32> {
    if m == 0 || m > scores.len() {
        return None;
    }
    let mut s: Vec<f32> = scores.to_vec();
    let (_, x, _) = s.select_nth_unstable_by(m - 1, |a, b| b.total_cmp(a));
    Some(*x)
}

/// Per-point flags: [`FLAG_GRAPH`] for the graph sample, [`FLAG_UNIFORM`] for the uniform
/// one, band + 1 in bits 8..15 for a filter bank's points.
pub fn flags(n: usize, graph: &[u32], uniform: &[u32], bands: Option<&[u8]>) -> Vec<u32> {
    let mut f = vec![0u32; n];
    for (k, &i) in graph.iter().enumerate() {
        if let Some(x) = f.get_mut(i as usize) {
            *x |= FLAG_GRAPH;
            if let Some(b) = bands.and_then(|b| b.get(k)) {
                *x |= (u32::from(*b) + 1).min(255) << FLAG_BAND_SHIFT;
            }
        }
    }
    for &i in uniform {
        if let Some(x) = f.get_mut(i as usize) {
            *x |= FLAG_UNIFORM;
        }
    }
    f
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_and_ranges() {
        let v: Vec<f32> = (0..=100).map(|i| i as f32).collect();
        assert_eq!(quantile(&v, 0.0), Some(0.0));
        assert_eq!(quantile(&v, 0.5), Some(50.0));
        assert_eq!(quantile(&v, 1.0), Some(100.0));
        assert_eq!(display_range(&v, false, true), (1.0, 99.0));
        assert_eq!(display_range(&v, false, false), (0.0, 100.0));
        // Log ignores zeros; constant input still gives hi > lo.
        assert_eq!(display_range(&v, true, false).0, 1.0);
        let (a, b) = display_range(&[3.0; 10], false, true);
        assert!(b > a);
        assert!(quantile(&[f32::NAN], 0.5).is_none());
    }

    #[test]
    fn histogram_counts_every_finite_score_once() {
        let v: Vec<f32> = (0..1000)
            .map(|i| i as f32 / 10.0)
            .chain([f32::NAN, -5.0, 1e9])
            .collect();
        for log in [false, true] {
            let h = histogram(&v, 1.0, 50.0, log, 16);
            assert_eq!(h.len(), 16);
            assert_eq!(h.iter().map(|b| b.1).sum::<usize>(), 1002);
            assert!(h.windows(2).all(|w| w[1].0 > w[0].0));
        }
    }

    #[test]
    fn threshold_and_flags() {
        let s = [0.5, 3.0, 1.0, 2.0];
        assert_eq!(top_threshold(&s, 1), Some(3.0));
        assert_eq!(top_threshold(&s, 3), Some(1.0));
        assert_eq!(top_threshold(&s, 5), None);
        let f = flags(4, &[1, 3], &[0, 3], Some(&[0, 1]));
        assert_eq!(f[0], FLAG_UNIFORM);
        assert_eq!(f[1], FLAG_GRAPH | (1 << FLAG_BAND_SHIFT));
        assert_eq!(f[2], 0);
        assert_eq!(f[3], FLAG_GRAPH | FLAG_UNIFORM | (2 << FLAG_BAND_SHIFT));
    }
}
