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
//!    radius of its cells; search each own point's k nearest neighbours; where one lies
//!    beyond the halo, read again with a wider halo, so every row is the in-memory graph's
//!    row. The rows give sigma's chunk sums (the chunks a tile shares with its neighbours
//!    as pieces).
//! 3. [`sigma`]: the whole cloud's sigma from every tile's sums, in the in-memory order.
//! 4. [`scores`] per tile: the own points' scores with that sigma.
//! 5. [`Merger`]: every score in input order and the grid's order (the tiles' runs, one
//!    after the other), drawn by the in-memory sampler. This step holds 8 bytes a point;
//!    the tiles hold about 70 bytes a point of one tile.
//!
//! Each step is a function of the plan and files, so the tiles can run as independent
//! jobs (`pcresample tiles`); [`run`] does them all in one process. Point counts are
//! u64 in the plan and the tiles' results; the sampler still takes at most 2^32 - 1
//! points.

mod merge;
mod plan;
mod region;
mod tile;

pub use merge::{sigma, Merged, Merger};
pub use plan::{supports, Plan, ReadSpec, TileSpec};
pub use tile::{scores, sigma_part, SigmaPart, TileScores};

use crate::error::Result;
use crate::io::progress::Progress;

/// Every step of a tiled run in this process, the tiles one after the other (each uses
/// every core). `progress` moves tile by tile over both passes.
pub fn run(plan: &Plan, progress: &Progress) -> Result<Merged> {
    let t_count = plan.tiles.len();
    let each = Progress::default();
    let mut parts = Vec::with_capacity(t_count);
    for t in 0..t_count {
        log::info!("tile {} of {t_count}: neighbourhoods and sigma", t + 1);
        parts.push(sigma_part(plan, t, &each)?);
        progress.at(t + 1, 2 * t_count + 1);
    }
    let sigma = sigma(plan, &parts)?;
    let halos: Vec<f32> = parts.iter().map(|p| p.halo).collect();
    drop(parts);
    let mut merger = Merger::new(plan);
    for (t, &halo) in halos.iter().enumerate() {
        log::info!("tile {} of {t_count}: scores", t + 1);
        merger.add(&scores(plan, t, sigma, halo, &each)?)?;
        progress.at(t_count + t + 1, 2 * t_count + 1);
    }
    let merged = merger.finish(sigma)?;
    progress.at(1, 1);
    Ok(merged)
}
