//! The global steps between and after the tiles: sigma from every tile's chunk sums, and
//! the sample from every tile's scores, drawn by the in-memory sampler itself over the
//! scores in input order and the grid's order (the tiles, in Morton order, are that
//! order's runs; blue-noise reads its pool's points back from the input for the
//! elimination). So the tiled run keeps exactly the points the in-memory run keeps, with
//! the same weights.

use super::plan::Plan;
use super::tile::{SigmaPart, TileScores};
use crate::error::{invalid, Result};
use crate::filter::local::ChunkPart;
use crate::graph::csr::{chunk_sum, mean_of, SIGMA_CHUNK};
use crate::graph::sigma::SigmaRows;
use crate::graph::Sigma;
use crate::sample::Sample;

/// Sigma of the weights: the plan's fixed value, or the whole cloud's mean kNN edge length
/// from every tile's first pass (`parts`, one per tile in any order), summed in the chunks
/// and the order of the in-memory graph.
pub fn sigma(plan: &Plan, parts: &[SigmaPart]) -> Result<f32> {
    if let Sigma::Fixed(v) = plan.config.graph.sigma {
        return Ok(v);
    }
    let mut have = vec![false; plan.tiles.len()];
    for p in parts {
        if p.tile >= have.len() || std::mem::replace(&mut have[p.tile], true) {
            return Err(invalid("tile", p.tile, "given twice, or not in the plan"));
        }
    }
    if let Some(t) = have.iter().position(|&h| !h) {
        return Err(invalid("tile", t, "its first pass (sigma) is missing"));
    }
    #[allow(clippy::cast_possible_truncation, reason = "counts checked below 2^32 when planned")]
    let n = plan.points as usize;
    let edges = SigmaRows::of(n).before(n) * plan.k();
    let chunks = edges.div_ceil(SIGMA_CHUNK);
    let mut sums: Vec<Option<f64>> = vec![None; chunks];
    let mut pieces: Vec<Vec<(u64, &[f32])>> = vec![Vec::new(); chunks];
    for part in parts.iter().flat_map(|p| &p.parts) {
        match part {
            ChunkPart::Whole { chunk, sum } => {
                let slot = usize::try_from(*chunk).ok().and_then(|c| sums.get_mut(c));
                let slot = slot.ok_or_else(|| out_of_range(*chunk))?;
                *slot = Some(*sum);
            }
            ChunkPart::Piece { chunk, first, d2 } => {
                let slot = usize::try_from(*chunk).ok().and_then(|c| pieces.get_mut(c));
                let slot = slot.ok_or_else(|| out_of_range(*chunk))?;
                slot.push((*first, d2.as_slice()));
            }
        }
    }
    let mut partial = Vec::with_capacity(chunks);
    for (c, (sum, mut pieces)) in sums.into_iter().zip(pieces).enumerate() {
        if let Some(s) = sum {
            partial.push(s);
            continue;
        }
        pieces.sort_by_key(|p| p.0);
        let (start, end) = (c * SIGMA_CHUNK, ((c + 1) * SIGMA_CHUNK).min(edges));
        let mut d2 = Vec::with_capacity(end - start);
        for (first, piece) in pieces {
            if first != (start + d2.len()) as u64 {
                return Err(invalid("sigma chunk", c, "its pieces from the tiles do not join"));
            }
            d2.extend_from_slice(piece);
        }
        if d2.len() != end - start {
            return Err(invalid("sigma chunk", c, "the tiles' pieces do not cover it"));
        }
        partial.push(chunk_sum(d2));
    }
    Ok(mean_of(&partial, edges))
}

fn out_of_range(chunk: u64) -> crate::Error {
    invalid("sigma chunk", chunk, "past the cloud's edges")
}

/// Gathers the tiles' scores (in any order) and draws the sample.
pub struct Merger<'a> {
    plan: &'a Plan,
    scores: Vec<f32>,
    order: Vec<u32>,
    have: Vec<bool>,
    underflowed: u64,
}

/// The merged run: what [`crate::Output`] holds for an in-memory run.
#[derive(Debug, Clone)]
pub struct Merged {
    /// The sample, as the in-memory run draws it.
    pub sample: Sample,
    /// Every point's score, input order.
    pub scores: Vec<f32>,
    /// Sigma of the weights.
    pub sigma: f32,
    /// Seconds: `graph` the tiles' first passes (neighbourhoods and sigma), `filter` their
    /// scores, `sample` the merge and the draw ([`run`](super::run) times the passes;
    /// jobs run apart leave them 0).
    pub seconds: crate::pipeline::Timings,
    /// Rows whose weights all underflowed (a fixed sigma far below the spacing).
    pub underflowed: u64,
}

impl<'a> Merger<'a> {
    /// Room for every point of `plan` (8 bytes a point).
    pub fn new(plan: &'a Plan) -> Self {
        #[allow(clippy::cast_possible_truncation, reason = "counts checked below 2^32 when planned")]
        let n = plan.points as usize;
        Self {
            plan,
            scores: vec![0.0; n],
            order: vec![0; n],
            have: vec![false; plan.tiles.len()],
            underflowed: 0,
        }
    }

    /// Adds one tile's scores; an error if it is not the plan's or came already.
    pub fn add(&mut self, tile: &TileScores) -> Result<()> {
        let t = tile.tile;
        let Some(spec) = self.plan.tiles.get(t) else {
            return Err(invalid("tile", t, "not in the plan"));
        };
        if std::mem::replace(&mut self.have[t], true) {
            return Err(invalid("tile", t, "given twice"));
        }
        if tile.indices.len() as u64 != spec.points || tile.scores.len() != tile.indices.len() {
            return Err(invalid(
                "tile",
                t,
                format!("{} points in its result, {} planned", tile.indices.len(), spec.points),
            ));
        }
        #[allow(clippy::cast_possible_truncation, reason = "counts checked below 2^32 when planned")]
        let first = spec.first as usize;
        for (j, (&i, &s)) in tile.indices.iter().zip(&tile.scores).enumerate() {
            if i >= self.plan.points {
                return Err(invalid("tile", t, format!("point {i} is past the input's points")));
            }
            #[allow(clippy::cast_possible_truncation, reason = "below the point count")]
            let i = i as u32;
            self.order[first + j] = i;
            self.scores[i as usize] = s;
        }
        self.underflowed += tile.underflowed;
        Ok(())
    }

    /// An error naming the first tile not added; the underflow warning of a fixed sigma.
    fn complete(&self, sigma: f32) -> Result<()> {
        if let Some(t) = self.have.iter().position(|&h| !h) {
            return Err(invalid("tile", t, "its scores are missing"));
        }
        if matches!(self.plan.config.graph.sigma, Sigma::Fixed(_)) {
            #[allow(clippy::cast_possible_truncation, reason = "below the point count")]
            crate::graph::csr::warn_underflow(self.underflowed as usize, sigma);
        }
        Ok(())
    }

    /// Every point's score in input order, once every tile is in (`score` in tiles: no
    /// sample is drawn).
    pub fn into_scores(self, sigma: f32) -> Result<Vec<f32>> {
        self.complete(sigma)?;
        Ok(self.scores)
    }

    /// Draws the sample once every tile is in (`sigma`: the tiles' sigma, reported).
    pub fn finish(self, sigma: f32) -> Result<Merged> {
        let t = std::time::Instant::now();
        self.complete(sigma)?;
        let request = self.plan.config.request(self.scores.len());
        let plan = self.plan;
        // Blue-noise's pool: its points read back from the input, in the in-memory frame.
        let mut positions = |pool: &[u32]| -> Result<Vec<[f32; 3]>> {
            let table = super::read_rows(plan, pool, &crate::io::progress::Progress::default())?;
            Ok(table
                .xyz
                .iter()
                .map(|p| super::plan::recentre(p, plan.origin))
                .collect())
        };
        let sample = crate::pipeline::sample_scores(&self.scores, &self.order, &request, &mut positions)?;
        Ok(Merged {
            sample,
            scores: self.scores,
            sigma,
            seconds: crate::pipeline::Timings {
                sample: t.elapsed().as_secs_f64(),
                ..Default::default()
            },
            underflowed: self.underflowed,
        })
    }
}
