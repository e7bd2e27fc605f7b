//! Inputs larger than memory: the cloud cut into spatial tiles, each read with a halo wide
//! enough for its points' neighbourhoods, and one global sample, exactly the in-memory
//! run's.
//!
//! ```no_run
//! use pcresample_core::{io::ReadOptions, tiles, Config};
//! # fn main() -> pcresample_core::Result<()> {
//! let plan = tiles::Plan::build("city.ply".as_ref(), &ReadOptions::default(), &Config::default(), 4_000_000)?;
//! let out = tiles::run(&plan, &Default::default())?; // or each tile on its own worker
//! println!("kept {} of {} points", out.sample.indices.len(), plan.points);
//! # Ok(())
//! # }
//! ```
//!
//! 1. [`Plan::build`]: two streaming passes find the count, the bounding box (so the
//!    origin and the grid of the whole cloud) and a histogram of the grid's coarse cells;
//!    the tiles are runs of those cells in Morton order.
//! 2. [`sigma_part`] per tile: read the tile's points and every point within the halo
//!    radius of its cells; search the k nearest neighbours of the own rows sigma takes
//!    ([`crate::graph::sigma`]); where one lies beyond the halo, read again with a wider
//!    halo, so every such row is the in-memory graph's row. Those rows give sigma's chunk
//!    sums (the chunks a tile shares with its neighbours as pieces).
//! 3. [`sigma`]: the whole cloud's sigma from every tile's sums, in the in-memory order.
//! 4. [`scores`] per tile: every own row searched and scored with that sigma, read again
//!    with a wider halo where some row's k-th neighbour lies beyond the first pass's.
//! 5. [`Merger`]: every score in input order and the grid's order (the tiles' runs, one
//!    after the other), drawn by the in-memory sampler. This step holds 8 bytes a point;
//!    the tiles hold about 70 bytes a point of one tile.
//!
//! Each step is a function of the plan and files, so the tiles can run as independent
//! jobs (`pcresample tiles`); [`run`] does them all in one process. [`score`] runs the same
//! passes without the draw, and [`denoise_all`] the first passes then [`denoise`] per tile;
//! [`for_each_batch`] streams the input once more to write every point. Point counts are
//! u64 in the plan and the tiles' results; the sampler still takes at most 2^32 - 1
//! points.

mod bucket;
pub mod files;
mod merge;
mod plan;
mod plan_json;
mod region;
mod tile;

pub use bucket::{bucket_file, split};
pub use merge::{sigma, Merged, Merger};
pub use plan::{supports, Plan, ReadSpec, TileSpec};
pub use tile::{denoise, scores, sigma_part, SigmaPart, TileMoved, TileScores};

use crate::error::Result;
use crate::io::progress::Progress;
use std::time::Instant;

/// Every step of a tiled run in this process, the tiles one after the other (each uses
/// every core). `progress` moves tile by tile over both passes.
pub fn run(plan: &Plan, progress: &Progress) -> Result<Merged> {
    let (merger, sigma, seconds) = passes(plan, progress)?;
    let mut merged = merger.finish(sigma)?;
    merged.seconds.graph = seconds.graph;
    merged.seconds.filter = seconds.filter;
    progress.at(1, 1);
    Ok(merged)
}

/// Every point's score in tiles (what `score` writes): [`run`]'s passes without the draw.
pub fn score(plan: &Plan, progress: &Progress) -> Result<Scored> {
    let (merger, sigma, seconds) = passes(plan, progress)?;
    let scores = merger.into_scores(sigma)?;
    progress.at(1, 1);
    Ok(Scored { scores, sigma, seconds })
}

/// Every point denoised in tiles (what `denoise` writes): the first passes, sigma, then
/// each tile's [`denoise`] pass; 12 bytes a point of the whole cloud.
pub fn denoise_all(plan: &Plan, progress: &Progress) -> Result<Denoised> {
    let t_count = plan.tiles.len();
    let each = Progress::default();
    let t = Instant::now();
    let (parts, sigma) = first_passes(plan, progress)?;
    let graph = t.elapsed().as_secs_f64();
    let t = Instant::now();
    #[allow(clippy::cast_possible_truncation, reason = "counts checked below 2^32 when planned")]
    let n = plan.points as usize;
    let (mut positions, mut have) = (vec![[0f32; 3]; n], vec![false; n]);
    for (i, part) in parts.iter().enumerate() {
        log::info!("tile {} of {t_count}: denoising", i + 1);
        let moved = denoise(plan, i, sigma, part, &each)?;
        for (&g, &p) in moved.indices.iter().zip(&moved.positions) {
            #[allow(clippy::cast_possible_truncation, reason = "below the point count")]
            let g = g as usize;
            positions[g] = p;
            have[g] = true;
        }
        progress.at(t_count + i + 1, 2 * t_count + 1);
    }
    if let Some(i) = have.iter().position(|&h| !h) {
        return Err(crate::error::invalid("tiles", format!("point {i}"), "no tile holds it"));
    }
    progress.at(1, 1);
    Ok(Denoised {
        positions,
        sigma,
        seconds: crate::pipeline::Timings {
            graph,
            filter: t.elapsed().as_secs_f64(),
            sample: 0.0,
        },
    })
}

/// The result of [`denoise_all`].
#[derive(Debug, Clone)]
pub struct Denoised {
    /// Every point's denoised position relative to the plan's origin, input order.
    pub positions: Vec<[f32; 3]>,
    /// Sigma of the weights.
    pub sigma: f32,
    /// Seconds of the first passes (`graph`) and the denoising passes (`filter`).
    pub seconds: crate::pipeline::Timings,
}

/// The scores of a tiled [`score`] run.
#[derive(Debug, Clone)]
pub struct Scored {
    /// Every point's score, input order.
    pub scores: Vec<f32>,
    /// Sigma of the weights.
    pub sigma: f32,
    /// Seconds of the first passes (`graph`) and the scores (`filter`).
    pub seconds: crate::pipeline::Timings,
}

/// Both passes of every tile, the scores gathered.
fn passes<'a>(plan: &'a Plan, progress: &Progress) -> Result<(Merger<'a>, f32, crate::pipeline::Timings)> {
    let t_count = plan.tiles.len();
    let each = Progress::default();
    let t = Instant::now();
    let (parts, sigma) = first_passes(plan, progress)?;
    let graph = t.elapsed().as_secs_f64();
    let t = Instant::now();
    let mut merger = Merger::new(plan);
    for (i, part) in parts.iter().enumerate() {
        log::info!("tile {} of {t_count}: scores", i + 1);
        merger.add(&scores(plan, i, sigma, part, &each)?)?;
        progress.at(t_count + i + 1, 2 * t_count + 1);
    }
    let seconds = crate::pipeline::Timings {
        graph,
        filter: t.elapsed().as_secs_f64(),
        sample: 0.0,
    };
    Ok((merger, sigma, seconds))
}

/// Every tile's first pass (`progress` over the first half of both passes) and the whole
/// cloud's sigma; the parts keep their halos for the second pass.
fn first_passes(plan: &Plan, progress: &Progress) -> Result<(Vec<SigmaPart>, f32)> {
    let t_count = plan.tiles.len();
    let each = Progress::default();
    let mut parts = Vec::with_capacity(t_count);
    for i in 0..t_count {
        log::info!("tile {} of {t_count}: neighbourhoods and sigma", i + 1);
        parts.push(sigma_part(plan, i, &each)?);
        progress.at(i + 1, 2 * t_count + 1);
    }
    let sigma = sigma(plan, &parts)?;
    for p in &mut parts {
        p.parts = Vec::new();
    }
    Ok((parts, sigma))
}

/// Calls `each(batch, first)` for every batch of the plan's input in one streaming pass,
/// `first` the input index of the batch's first point (non-finite points skipped, as the
/// plan counts them): for writing every point of a tiled run.
pub fn for_each_batch(
    plan: &Plan,
    progress: &Progress,
    each: &mut dyn FnMut(&crate::io::Table, u64) -> Result<()>,
) -> Result<()> {
    for_each_file_batch(plan, progress, &mut |_, batch, first| each(batch, first))
}

/// [`for_each_batch`], `each` also given the file each batch comes from (a plan of several
/// inputs reads them one after the other).
pub fn for_each_file_batch(
    plan: &Plan,
    progress: &Progress,
    each: &mut dyn FnMut(&std::path::Path, &crate::io::Table, u64) -> Result<()>,
) -> Result<()> {
    let options = plan.read.options(progress);
    let mut base = 0u64;
    for path in plan.inputs() {
        crate::io::scan::scan(path, &options, &mut |batch| {
            each(path, &batch, base)?;
            base += batch.xyz.len() as u64;
            Ok(())
        })?;
    }
    if base != plan.points {
        return Err(crate::io::bad(
            &plan.input,
            format!(
                "{base} points read, {} planned: the file changed since the plan",
                plan.points
            ),
        ));
    }
    Ok(())
}

/// The rows `sorted` (ascending input indices) of the plan's input, every column, in one
/// streaming pass (for writing the sample), and the count of non-finite points skipped.
pub fn read_rows(plan: &Plan, sorted: &[u32], progress: &Progress) -> Result<crate::io::Table> {
    let options = plan.read.options(progress);
    let (mut out, mut first, mut base, mut at, mut skipped) = (None, None, 0u64, 0usize, 0usize);
    plan.scan(&options, &mut |batch| {
        skipped += batch.skipped;
        let end = base + batch.xyz.len() as u64;
        let from = at;
        while at < sorted.len() && u64::from(sorted[at]) < end {
            at += 1;
        }
        #[allow(clippy::cast_possible_truncation, reason = "a position inside the batch")]
        let keep: Vec<u32> = sorted[from..at].iter().map(|&i| (u64::from(i) - base) as u32).collect();
        base = end;
        if first.is_none() {
            first = Some(crate::io::select::empty_like(batch.clone()));
        }
        if !keep.is_empty() {
            let part = crate::io::Table {
                xyz: keep.iter().map(|&i| batch.xyz[i as usize]).collect(),
                columns: batch.columns.iter().map(|c| c.select(&keep)).collect(),
                skipped: 0,
                ..batch
            };
            crate::io::select::append(&mut out, part);
        }
        Ok(())
    })?;
    let mut table = out
        .or(first)
        .ok_or_else(|| crate::io::bad(&plan.input, "no points to read"))?;
    table.skipped = skipped;
    if table.len() != sorted.len() {
        return Err(crate::io::bad(
            &plan.input,
            format!(
                "changed since it was planned: {} of {} kept points found",
                table.len(),
                sorted.len()
            ),
        ));
    }
    Ok(table)
}
