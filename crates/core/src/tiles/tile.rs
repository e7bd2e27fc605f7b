//! One tile's work: read its points and a halo around them, then either sigma's chunk
//! sums of its sampled rows or its scores, each pass checking that the halo holds the k
//! nearest neighbours of the rows it searched (and reading again, wider, where not). Each
//! own point's row is the in-memory graph's row: the same neighbours in the same order
//! (rows are ordered by distance, ties by input index, and the tile keeps its points in
//! input order), so the same bits.

use super::plan::{recentre, Plan};
use super::region::Region;
use crate::error::Result;
use crate::filter::local::{denoise_rows, score_rows, sigma_parts, ChunkPart, Rows};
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
    /// The halo radius that held the neighbours of every own row sigma takes (the scores
    /// pass starts with it and widens it where another row needs more).
    pub halo: f32,
    /// Sigma's chunks over the tile's sampled rows (the whole chunks' sums, the border
    /// chunks' pieces).
    pub parts: Vec<ChunkPart>,
    /// The tile's own points (rows).
    pub rows: u64,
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

/// The radius to read again with when some row's k-th neighbour (`far`, the largest k-th
/// squared distance) lies beyond `h` (that distance, with room), else `None`.
fn wider(far: f32, h: f32) -> Option<f32> {
    // The k-th distance rounds in f32: ask for a little more than it.
    let need = far.sqrt() * (1.0 + 1e-5) + f32::MIN_POSITIVE;
    (need > h).then(|| (need * 1.01).max(h * 1.01))
}

/// The first pass of tile `t`: sigma's chunk sums over the tile's sampled rows
/// ([`SigmaRows`]), read with a halo that holds those rows' k nearest neighbours.
pub fn sigma_part(plan: &Plan, t: usize, progress: &Progress) -> Result<SigmaPart> {
    check_tile(plan, t)?;
    let k = plan.k();
    let spec = plan.tiles[t];
    #[allow(clippy::cast_possible_truncation, reason = "counts checked below 2^32 when planned")]
    let (first, count, n) = (spec.first as usize, spec.points as usize, plan.points as usize);
    let sampled = SigmaRows::of(n);
    let mut h = plan.halo;
    loop {
        let g = read(plan, t, h, false, progress)?;
        if g.points.len() <= k && (g.points.len() as u64) < plan.points {
            // Too few points to search k neighbours: a wider halo.
            h *= 2.0;
            continue;
        }
        let rows = Rows::new(progress, sampled.before(first + count) - sampled.before(first));
        let (parts, far) = sigma_parts(&g.grid, k, (first..first + count, n), g.own.start, &rows);
        rows.check()?;
        match wider(far, h) {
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
                    rows: count as u64,
                });
            }
        }
    }
}

/// The second pass of tile `t`: its own points' scores with the whole cloud's `sigma`,
/// read with the halo its first pass (`first`) found, and again with a wider one where
/// some own row's k-th neighbour lies beyond it.
pub fn scores(plan: &Plan, t: usize, sigma: f32, first: &SigmaPart, progress: &Progress) -> Result<TileScores> {
    check_tile(plan, t)?;
    let (k, filter) = (plan.k(), plan.config.filter);
    let mut h = first.halo;
    loop {
        let g = read(plan, t, h, true, progress)?;
        check_first(t, first, g.own.len())?;
        let rows = Rows::new(progress, g.own.len());
        let mut out = vec![0f32; g.own.len()];
        let own = (g.own.start, &mut out[..], &rows);
        let (underflowed, far) = score_rows(&g.grid, &g.points, k, (sigma, filter), own);
        rows.check()?;
        if let Some(more) = wider(far, h) {
            log::debug!("tile {t}: halo {h} too narrow for its scores, reading again with {more}");
            h = more;
            continue;
        }
        crate::filter::apply_power(filter, &mut out);
        return Ok(TileScores {
            tile: t,
            indices: own_indices(&g),
            scores: out,
            underflowed: underflowed as u64,
        });
    }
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
/// in memory, read with the halo its first pass (`first`) found (wider where a row needs
/// it, as [`scores`]).
pub fn denoise(plan: &Plan, t: usize, sigma: f32, first: &SigmaPart, progress: &Progress) -> Result<TileMoved> {
    check_tile(plan, t)?;
    let mut h = first.halo;
    loop {
        let g = read(plan, t, h, true, progress)?;
        check_first(t, first, g.own.len())?;
        let rows = Rows::new(progress, g.own.len());
        let mut out = vec![[0f32; 3]; g.own.len()];
        let far = denoise_rows(&g.grid, &g.points, plan.k(), sigma, (g.own.start, &mut out, &rows));
        rows.check()?;
        if let Some(more) = wider(far, h) {
            log::debug!("tile {t}: halo {h} too narrow for its rows, reading again with {more}");
            h = more;
            continue;
        }
        return Ok(TileMoved {
            tile: t,
            indices: own_indices(&g),
            positions: out,
        });
    }
}

/// The first pass must be this tile's, with a row per own point.
fn check_first(t: usize, first: &SigmaPart, own: usize) -> Result<()> {
    if first.tile != t || first.rows != own as u64 {
        return Err(crate::error::invalid(
            "tile",
            t,
            format!("its first pass holds {} rows of tile {}", first.rows, first.tile),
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
