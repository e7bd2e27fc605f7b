//! One tile's work: read its points and a halo around them, check that the halo holds
//! every own point's k nearest neighbours (widening it where not), then either sigma's
//! chunk sums of its rows or its scores. Each own point's row is the in-memory graph's
//! row: the same neighbours in the same order (rows are ordered by distance, ties by
//! input index, and the tile keeps its points in input order), so the same bits.

use super::plan::{recentre, Plan};
use super::region::Region;
use crate::error::Result;
use crate::filter::local::{denoise_rows, kth_rows, score_rows, sigma_parts, ChunkPart, Rows};
use crate::graph::cpu::grid_hash::{level_shift, SortedGrid};
use crate::graph::sigma::SigmaRows;
use crate::io::progress::Progress;
use rayon::prelude::*;
use std::ops::Range;

/// What a tile's first pass leaves: its halo radius and sigma's sums over its rows.
#[derive(Debug, Clone, PartialEq)]
pub struct SigmaPart {
    /// The tile.
    pub tile: usize,
    /// The halo radius that held every own point's neighbours (the scores pass reads
    /// with it).
    pub halo: f32,
    /// Sigma's chunks over the tile's rows (the whole chunks' sums, the border chunks'
    /// pieces).
    pub parts: Vec<ChunkPart>,
    /// Each own point's k-th squared neighbour distance, grid order (it narrows the
    /// scores pass's search; the rows are the same without it).
    pub kth: Vec<f32>,
}

/// What a tile's second pass leaves: its own points' scores in grid order.
#[derive(Debug, Clone, PartialEq)]
pub struct TileScores {
    /// The tile.
    pub tile: usize,
    /// Input indices of its points, in grid order.
    pub indices: Vec<u64>,
    /// Their scores (the filter's power applied).
    pub scores: Vec<f32>,
    /// Rows whose weights all underflowed (a fixed sigma far below the spacing).
    pub underflowed: u64,
}

/// A tile's points (own and halo) in input order, sorted into the whole cloud's grid.
struct TileGrid {
    grid: SortedGrid,
    points: Vec<[f32; 3]>,
    global: Vec<u64>,
    /// Sorted rows of the own points (contiguous: their codes are the tile's).
    own: Range<usize>,
}

/// Reads tile `t` of `plan` with halo radius `h`: every point whose cell is the tile's,
/// and every other point within `h` of the tile's cells (from the tile's bucket when the
/// plan has buckets cut with a halo at least `h` wide, else from the input). A second
/// pass (`again`) takes the grid's order from the first pass's file where there is one.
fn read(plan: &Plan, t: usize, h: f32, again: bool, progress: &Progress) -> Result<TileGrid> {
    let layout = plan.layout();
    let clock = std::time::Instant::now();
    let bucket = match &plan.buckets {
        Some(dir) => super::bucket::read_bucket(dir, plan, t)?,
        None => None,
    };
    let (points, global) = match bucket {
        Some((points, global, cut)) if cut >= h => (points, global),
        other => {
            if plan.buckets.is_some() {
                let why = if other.is_some() {
                    "its bucket's halo is too narrow"
                } else {
                    "it has no bucket"
                };
                log::info!("tile {t}: {why}: reading the input");
            }
            scan_tile(plan, t, h, progress)?
        }
    };
    let spec = plan.tiles[t];
    let read = clock.elapsed().as_secs_f64();
    let layout = layout.with_points(points.len());
    let kept = match &plan.buckets {
        Some(dir) if again => super::bucket::read_order(dir, plan, t, points.len()),
        _ => None,
    };
    let grid = match kept.and_then(|perm| SortedGrid::with_order(&points, layout, perm)) {
        Some(grid) => grid,
        None => {
            if again && plan.buckets.is_some() {
                log::debug!("tile {t}: no order kept from its first pass: sorting again");
            }
            SortedGrid::build(&points, layout)
        }
    };
    log::debug!(
        "tile {t}: {} points read in {read:.3} s, sorted into the grid in {:.3} s",
        points.len(),
        clock.elapsed().as_secs_f64() - read
    );
    let shift = level_shift(plan.level, layout.bits);
    let start = grid.codes.partition_point(|&c| (c >> shift) < spec.codes[0]);
    let end = grid.codes.partition_point(|&c| (c >> shift) < spec.codes[1]);
    if (end - start) as u64 != spec.points {
        return Err(crate::io::bad(
            &plan.input,
            format!(
                "changed since it was planned: tile {t} holds {} points (planned {})",
                end - start,
                spec.points
            ),
        ));
    }
    Ok(TileGrid {
        grid,
        points,
        global,
        own: start..end,
    })
}

/// Tile `t`'s points and halo within `h`, from a pass over the whole input.
fn scan_tile(plan: &Plan, t: usize, h: f32, progress: &Progress) -> Result<(Vec<[f32; 3]>, Vec<u64>)> {
    let region = Region::new(plan.layout(), plan.level, &plan.tiles);
    let halo = region.halo(t, h);
    let (mut points, mut global) = (Vec::new(), Vec::new());
    let mut base = 0u64;
    let options = plan.read.options(progress);
    plan.scan(&options, &mut |batch| {
        let kept: Vec<([f32; 3], u64)> = batch
            .xyz
            .par_iter()
            .enumerate()
            .filter_map(|(i, p)| {
                let q = recentre(p, plan.origin);
                region.place(&halo, q, t).map(|_| (q, base + i as u64))
            })
            .collect();
        base += batch.xyz.len() as u64;
        for (q, g) in kept {
            points.push(q);
            global.push(g);
        }
        Ok(())
    })?;
    if base != plan.points {
        return Err(crate::io::bad(
            &plan.input,
            format!("changed since it was planned: {base} points (planned {})", plan.points),
        ));
    }
    Ok((points, global))
}

/// The radius to read again with when some own point's k-th neighbour lies beyond `h`
/// (its distance, with room), else `None`.
fn wider(kth: &[f32], h: f32) -> Option<f32> {
    let far = kth.par_iter().map(|&d| d.sqrt()).reduce(|| 0.0, f32::max);
    // The k-th distance rounds in f32: ask for a little more than it.
    let need = far * (1.0 + 1e-5) + f32::MIN_POSITIVE;
    (need > h).then(|| (need * 1.01).max(h * 1.01))
}

/// The first pass of tile `t`: the halo that holds every own point's k nearest
/// neighbours, and sigma's chunk sums over the tile's rows.
pub fn sigma_part(plan: &Plan, t: usize, progress: &Progress) -> Result<SigmaPart> {
    check_tile(plan, t)?;
    let k = plan.k();
    let spec = plan.tiles[t];
    #[allow(clippy::cast_possible_truncation, reason = "counts checked below 2^32 when planned")]
    let (first, count, n) = (spec.first as usize, spec.points as usize, plan.points as usize);
    let mut h = plan.halo;
    loop {
        let g = read(plan, t, h, false, progress)?;
        if g.points.len() <= k && (g.points.len() as u64) < plan.points {
            // Too few points to search k neighbours: a wider halo.
            h *= 2.0;
            continue;
        }
        let sampled = SigmaRows::of(n);
        let rows = Rows::new(progress, count + sampled.before(first + count) - sampled.before(first));
        let mut kth = vec![0f32; count];
        kth_rows(&g.grid, k, g.own.start, &mut kth, &rows);
        rows.check()?;
        let parts = sigma_parts(&g.grid, k, (first..first + count, n), g.own.start, &rows);
        rows.check()?;
        match wider(&kth, h) {
            Some(more) => {
                log::debug!("tile {t}: halo {h} too narrow, reading again with {more}");
                h = more;
            }
            None => {
                if let Some(dir) = &plan.buckets {
                    // Only a cache: the second pass sorts again without it.
                    if let Err(e) = super::bucket::write_order(dir, plan, t, &g.grid.perm) {
                        log::warn!("tile {t}: its grid order not kept ({e})");
                    }
                }
                return Ok(SigmaPart {
                    tile: t,
                    halo: h,
                    parts,
                    kth,
                });
            }
        }
    }
}

/// The second pass of tile `t`: its own points' scores with the whole cloud's `sigma`,
/// read with the halo its first pass (`first`) found.
pub fn scores(plan: &Plan, t: usize, sigma: f32, first: &SigmaPart, progress: &Progress) -> Result<TileScores> {
    check_tile(plan, t)?;
    let g = read(plan, t, first.halo, true, progress)?;
    let k = plan.k();
    let rows = Rows::new(progress, g.own.len());
    check_first(t, first, g.own.len())?;
    // The k-th distances go in first: the scores overwrite them row by row.
    let mut out = first.kth.clone();
    let filter = plan.config.filter;
    let own = (g.own.start, &mut out[..], &rows);
    let underflowed = score_rows(&g.grid, &g.points, (k, true), sigma, filter, own);
    rows.check()?;
    crate::filter::apply_power(filter, &mut out);
    Ok(TileScores {
        tile: t,
        indices: own_indices(&g),
        scores: out,
        underflowed: underflowed as u64,
    })
}

/// What a tile's denoising pass leaves: its own points moved, in grid order.
#[derive(Debug, Clone, PartialEq)]
pub struct TileMoved {
    /// The tile.
    pub tile: usize,
    /// Input indices of its points, in grid order.
    pub indices: Vec<u64>,
    /// Their denoised positions ½ (I + D⁻¹W) X, relative to the plan's origin.
    pub positions: Vec<[f32; 3]>,
}

/// The denoising pass of tile `t` (instead of [`scores`]): its own points moved by the
/// Haar low-pass with the whole cloud's `sigma`, as [`crate::Engine::denoise`] moves them
/// in memory, read with the halo its first pass (`first`) found.
pub fn denoise(plan: &Plan, t: usize, sigma: f32, first: &SigmaPart, progress: &Progress) -> Result<TileMoved> {
    check_tile(plan, t)?;
    let g = read(plan, t, first.halo, true, progress)?;
    check_first(t, first, g.own.len())?;
    let rows = Rows::new(progress, g.own.len());
    let mut out = vec![[0f32; 3]; g.own.len()];
    denoise_rows(
        &g.grid,
        &g.points,
        (plan.k(), true),
        sigma,
        (g.own.start, &first.kth, &mut out, &rows),
    );
    rows.check()?;
    Ok(TileMoved {
        tile: t,
        indices: own_indices(&g),
        positions: out,
    })
}

/// The first pass must be this tile's, with a row per own point.
fn check_first(t: usize, first: &SigmaPart, own: usize) -> Result<()> {
    if first.tile != t || first.kth.len() != own {
        return Err(crate::error::invalid(
            "tile",
            t,
            format!("its first pass holds {} rows of tile {}", first.kth.len(), first.tile),
        ));
    }
    Ok(())
}

/// The input indices of the tile's own points, grid order.
fn own_indices(g: &TileGrid) -> Vec<u64> {
    g.grid.perm[g.own.clone()]
        .iter()
        .map(|&i| g.global[i as usize])
        .collect()
}

fn check_tile(plan: &Plan, t: usize) -> Result<()> {
    if t >= plan.tiles.len() {
        return Err(crate::error::invalid(
            "tile",
            t,
            format!("the plan has tiles 0 to {}", plan.tiles.len().saturating_sub(1)),
        ));
    }
    Ok(())
}
