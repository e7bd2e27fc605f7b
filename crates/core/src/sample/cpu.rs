//! CPU mirror of the CDF (the general scan's hierarchical mode), cdf.wgsl and sample.wgsl,
//! operation for operation, so that for the same seed the CPU path draws what the GPU
//! draws; also the CPU sampler itself (whose key-based samplers rank by a coarse key first
//! and compute the exact key only near the top M, with the same result: `coarse_key`).

#![allow(
    clippy::cast_possible_truncation,
    reason = "point indices are below 2^32: SampleRequest::validate checks n"
)]

use super::coarse_key::{Keys, SLACK};
use super::random::{es_key, log2_neg_ln, streams, KEY_BIAS};
use super::{check_weights, too_few_positive, Sample, SampleRequest, SamplerKind};
use crate::error::{invalid, Result};
use crate::gpu::random::{random_u32, stream_key, unit_open};
use crate::gpu::scan::cpu::hierarchical_scan_f32;
use pcresample_shaders::consts::TILE;
use rayon::prelude::*;

const TILE_US: usize = TILE as usize;

/// The hierarchical CDF, as `record_cdf` builds it: the general scan's hierarchical mode
/// (inclusive, [`hierarchical_scan_f32`], the mirror of `gscan_local`) over the weights,
/// with NaN, infinite and negative weights as 0 (level 0's validation). Level 0 scans each
/// tile of the weights, each next level the tile totals of the one below, up to one tile.
pub fn build_cdf(weights: &[f32]) -> Vec<Vec<f32>> {
    let ok = |w: f32| (0.0..=f32::MAX).contains(&w);
    if weights.par_iter().all(|&w| ok(w)) {
        // Nothing to zero: scan the weights in place of a copy.
        return hierarchical_scan_f32(weights, true);
    }
    let valid: Vec<f32> = weights.iter().map(|&w| if ok(w) { w } else { 0.0 }).collect();
    hierarchical_scan_f32(&valid, true)
}

/// [`build_cdf`] of owned weights, level 0 scanned in their place (one copy less).
pub fn build_cdf_owned(mut weights: Vec<f32>) -> Vec<Vec<f32>> {
    let ok = |w: f32| (0.0..=f32::MAX).contains(&w);
    weights.par_iter_mut().for_each(|w| {
        if !ok(*w) {
            *w = 0.0;
        }
    });
    crate::gpu::scan::cpu::hierarchical_scan_f32_owned(weights, true)
}

/// `cdf_total(&build_cdf(weights))` without holding the CDF's N floats.
pub fn cdf_total_of(weights: &[f32]) -> f32 {
    let ok = |w: f32| (0.0..=f32::MAX).contains(&w);
    if weights.par_iter().all(|&w| ok(w)) {
        return crate::gpu::scan::cpu::hierarchical_total_f32(weights);
    }
    cdf_total(&build_cdf(weights))
}

/// The total weight, as the kernels see it (the top tile's last value).
pub fn cdf_total(levels: &[Vec<f32>]) -> f32 {
    levels.last().and_then(|l| l.last()).copied().unwrap_or(0.0)
}

fn below(x: f32) -> f32 {
    f32::from_bits(x.to_bits() - 1)
}

fn search(level: &[f32], lo: usize, hi: usize, t: f32) -> usize {
    let (mut lo, mut hi) = (lo, hi - 1);
    while lo < hi {
        let mid = (lo + hi) / 2;
        if level[mid] > t {
            hi = mid;
        } else {
            lo = mid + 1;
        }
    }
    lo
}

/// Draw d of the iid sampler. Mirror of `draw_iid`.
pub fn draw_iid(levels: &[Vec<f32>], key: (u32, u32), d: u32) -> u32 {
    let mut e = 0usize;
    for level in (0..levels.len()).rev() {
        let lv = &levels[level];
        let lo = e * TILE_US;
        let hi = ((e + 1) * TILE_US).min(lv.len());
        let total = lv[hi - 1];
        let u = unit_open(random_u32(key, d * 4 + level as u32));
        let t = (u * total).min(below(total));
        e = search(lv, lo, hi, t);
    }
    e as u32
}

/// Draw d of the systematic sampler. Mirror of `draw_systematic`.
pub fn draw_systematic(levels: &[Vec<f32>], offset: f32, draws: u32, d: u32) -> u32 {
    #[allow(clippy::cast_precision_loss, reason = "as the kernel: exact below 2^24 draws")]
    let mut t = (d as f32 + offset) / draws as f32 * cdf_total(levels);
    let mut e = 0usize;
    for level in (0..levels.len()).rev() {
        let lv = &levels[level];
        let lo = e * TILE_US;
        let hi = ((e + 1) * TILE_US).min(lv.len());
        t = t.clamp(0.0, below(lv[hi - 1]));
        e = search(lv, lo, hi, t);
        if e > lo {
            t -= lv[e - 1];
        }
    }
    e as u32
}

/// Sort key of point i for the key-based samplers. Mirror of `draw_keys`: integer
/// arithmetic only ([`es_key`]), so the GPU computes the same bits on every device.
pub fn draw_key(kind: SamplerKind, key: (u32, u32), w: f32, i: u32) -> u32 {
    if kind == SamplerKind::Top {
        return !w.max(0.0).to_bits();
    }
    let bits = random_u32(key, i);
    if kind == SamplerKind::Uniform {
        log2_neg_ln(bits).wrapping_add(KEY_BIAS)
    } else if w > 0.0 {
        es_key(bits, w)
    } else {
        u32::MAX
    }
}

/// The weights after the uniform floor, as the kernel computes them (`apply_floor`).
pub fn apply_floor(weights: &[f32], floor: f32, total: f32) -> Vec<f32> {
    let (scale, offset) = floor_coefficients(floor, total, weights.len());
    weights.iter().map(|&w| w * scale + offset).collect()
}

/// (scale, offset) of the floor: w' = w (1 - f) / S + f / N.
pub(crate) fn floor_coefficients(floor: f32, total: f32, n: usize) -> (f32, f32) {
    #[allow(clippy::cast_precision_loss, reason = "N in f32, as the kernel uses it")]
    let n = n as f32;
    ((1.0 - floor) / total, floor / n)
}

/// Runs of sorted draws: (distinct indices, multiplicities).
pub(crate) fn runs(sorted: &[u32]) -> (Vec<u32>, Vec<u32>) {
    let mut idx: Vec<u32> = Vec::new();
    let mut mult: Vec<u32> = Vec::new();
    for &d in sorted {
        if idx.last() == Some(&d) {
            *mult.last_mut().expect("non-empty") += 1;
        } else {
            idx.push(d);
            mult.push(1);
        }
    }
    (idx, mult)
}

/// Samples on the CPU; for the same seed, the GPU draws the same points.
/// `stratified` runs along the input order here ([`super::stratified::sample_in_order`]
/// takes another); `blue-noise` needs the points and is an error here (see
/// [`super::blue_noise`]).
pub fn sample_cpu(weights: &[f32], request: &SampleRequest) -> Result<Sample> {
    let n = weights.len();
    if request.kind == SamplerKind::BlueNoise {
        return Err(super::needs_positions());
    }
    if request.kind == SamplerKind::Stratified {
        let order: Vec<u32> = (0..u32::try_from(n).unwrap_or(u32::MAX)).collect();
        return super::stratified::sample_in_order(weights, &order, request);
    }
    request.validate(n)?;
    let positive = check_weights(weights)?;
    let m = request.count;
    let kind = request.kind;
    let floored;
    let w: &[f32] = if request.uniform_floor > 0.0 && kind != SamplerKind::Top && kind != SamplerKind::Uniform && n > 0
    {
        let total = cdf_total(&build_cdf(weights));
        if total <= 0.0 {
            return Err(invalid(
                "weights",
                "all zero",
                "a uniform floor needs some positive weight",
            ));
        }
        floored = apply_floor(weights, request.uniform_floor, total);
        &floored
    } else {
        weights
    };
    let uniform_w;
    let w = if kind == SamplerKind::Uniform {
        uniform_w = vec![1f32; n];
        &uniform_w[..]
    } else {
        w
    };
    let total64: f64 = w.iter().map(|&v| f64::from(v)).sum();
    if m == 0 {
        return Ok(Sample::finish(Vec::new(), Vec::new(), w, total64, 0, kind));
    }
    let draws = u32::try_from(m).expect("validated");
    match kind {
        SamplerKind::Iid | SamplerKind::Systematic => {
            let levels = build_cdf(w);
            if cdf_total(&levels) <= 0.0 {
                return Err(invalid("weights", "all zero", "nothing can be drawn"));
            }
            let mut drawn: Vec<u32> = if kind == SamplerKind::Iid {
                let key = stream_key(request.seed, streams::IID);
                (0..draws).map(|d| draw_iid(&levels, key, d)).collect()
            } else {
                let offset = unit_open(random_u32(stream_key(request.seed, streams::SYSTEMATIC), 0));
                (0..draws).map(|d| draw_systematic(&levels, offset, draws, d)).collect()
            };
            drawn.sort_unstable();
            let (idx, mult) = runs(&drawn);
            Ok(Sample::finish(idx, mult, w, total64, m, kind))
        }
        SamplerKind::Stratified | SamplerKind::BlueNoise => unreachable!("returned above"),
        SamplerKind::Distinct | SamplerKind::Top | SamplerKind::Uniform => {
            // A uniform floor gives every point a positive weight.
            let floored = request.uniform_floor > 0.0;
            let positive = if kind == SamplerKind::Distinct && !floored {
                positive
            } else {
                n
            };
            if m > positive {
                return Err(too_few_positive(m, positive));
            }
            let key = stream_key(request.seed, streams::KEYS);
            let order = if kind == SamplerKind::Top {
                let keys = |i: usize| draw_key(kind, key, w[i], i as u32);
                smallest(n, m, &keys)
            } else {
                let keys = Keys::new(key, kind == SamplerKind::Uniform);
                smallest_by_coarse_keys(w, m, &keys)
            };
            let idx = order.iter().map(|&p| p as u32).collect();
            Ok(Sample::finish(idx, vec![1; m], w, total64, m, kind))
        }
    }
}

/// The M smallest (key, index) pairs of points 0..n, sorted: packed in one u64, their order
/// is the GPU's rank order. Selects the M smallest, then sorts only those.
fn smallest(n: usize, m: usize, key: &(dyn Fn(usize) -> u32 + Sync)) -> Vec<u64> {
    let mut order: Vec<u64> = (0..n)
        .into_par_iter()
        .map(|i| (u64::from(key(i)) << 32) | i as u64)
        .collect();
    if m < n {
        order.select_nth_unstable(m - 1);
        order.truncate(m);
    }
    order.sort_unstable();
    order
}

/// [`smallest`] of the exact Efraimidis–Spirakis keys, through the coarse ones. One pass
/// computes every coarse key with a histogram of their top 16 bits; the bin holding the
/// M-th smallest gives a bound B at or above it, and every point whose coarse key is at most
/// B + [`SLACK`] is a candidate (the exact top M are among them; a bin is a relative 0.5% of
/// -ln(u) / w, so about M of them). A second pass, in index order, computes the candidates'
/// exact keys.
fn smallest_by_coarse_keys(w: &[f32], m: usize, keys: &Keys) -> Vec<u64> {
    const CHUNK: usize = 1 << 18;
    let n = w.len();
    if m == n {
        return smallest(n, m, &|i| keys.exact(w[i], i as u32));
    }
    let mut coarse = vec![0u32; n];
    let hist = coarse
        .par_chunks_mut(CHUNK)
        .enumerate()
        .map(|(c, out)| {
            let mut hist = vec![0u32; 1 << 16];
            for (o, i) in out.iter_mut().zip(c * CHUNK..) {
                *o = keys.coarse(w[i], i as u32);
                hist[(*o >> 16) as usize] += 1;
            }
            hist
        })
        .reduce_with(|mut a, b| {
            a.iter_mut().zip(&b).for_each(|(x, y)| *x += y);
            a
        })
        .unwrap_or_default();
    let mut below = 0usize;
    let bin = hist
        .iter()
        .position(|&h| {
            below += h as usize;
            below >= m
        })
        .expect("m <= n");
    let bound = (((bin as u32) << 16) | 0xffff).saturating_add(SLACK);
    let mut order: Vec<u64> = coarse
        .par_chunks(CHUNK)
        .enumerate()
        .flat_map_iter(|(c, keys_c)| {
            keys_c
                .iter()
                .zip(c * CHUNK..)
                .filter(move |&(&k, _)| k <= bound)
                .map(|(_, i)| (u64::from(keys.exact(w[i], i as u32)) << 32) | i as u64)
        })
        .collect();
    drop(coarse);
    if m < order.len() {
        order.select_nth_unstable(m - 1);
        order.truncate(m);
    }
    order.sort_unstable();
    order
}

/// Sets flag `bit` of every point listed in `indices`. Mirror of `mark_indices`.
pub fn mark(flags: &mut [u32], indices: &[u32], bit: u32) {
    for &i in indices {
        flags[i as usize] |= bit;
    }
}
