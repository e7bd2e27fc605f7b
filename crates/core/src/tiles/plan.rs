//! The plan of a tiled run: two streaming passes over the input find its count, bounds and
//! a histogram of the grid's coarse cells, and cut the grid's Morton order into tiles of
//! about `tile_points` points each. Everything a worker needs is in the plan, written as
//! JSON ([`Plan::to_json`]).

use super::region::coarse_level;
use crate::error::{invalid, Error, Result};
use crate::graph::cpu::check_count;
use crate::graph::cpu::grid_hash::{cell_key, level_shift};
use crate::graph::{GraphKind, GridLayout, Sigma};
use crate::io::progress::Progress;
use crate::io::scan::scan;
use crate::io::select::Bounds;
use crate::io::ReadOptions;
use crate::pipeline::Config;
use std::path::{Path, PathBuf};

/// How the input is read: the [`ReadOptions`] that a worker must repeat.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ReadSpec {
    /// Reject non-finite coordinates instead of skipping them.
    pub strict: bool,
    /// Column names of a text file without a header.
    pub columns: Option<Vec<String>>,
    /// Only the points inside this box.
    pub bounds: Option<Bounds>,
    /// COPC: the octree levels read.
    pub max_depth: Option<u32>,
}

impl ReadSpec {
    /// The spec of `options` (its progress is not part of it).
    pub fn of(options: &ReadOptions) -> Self {
        Self {
            strict: options.strict,
            columns: options.columns.clone(),
            bounds: options.bounds,
            max_depth: options.max_depth,
        }
    }

    /// Read options reporting to `progress`.
    pub fn options(&self, progress: &Progress) -> ReadOptions {
        ReadOptions {
            strict: self.strict,
            columns: self.columns.clone(),
            progress: progress.clone(),
            bounds: self.bounds,
            max_depth: self.max_depth,
        }
    }
}

/// One tile: a run of the grid's coarse cells in Morton order.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TileSpec {
    /// Its coarse cell codes, `start..end`.
    pub codes: [u32; 2],
    /// Points whose cell lies in the tile.
    pub points: u64,
    /// Grid-order position of its first point (the points of the tiles before it).
    pub first: u64,
}

/// The plan of a tiled run.
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    /// The input file.
    pub input: PathBuf,
    /// Further input files, read after `input` in this order as one cloud (`lod` of many
    /// files); usually none.
    pub more_inputs: Vec<PathBuf>,
    /// How it is read.
    pub read: ReadSpec,
    /// The job: a single-hop filter on a kNN graph, the sampler, the seed and the floor.
    pub config: Config,
    /// M, resolved for the input's count.
    pub count: usize,
    /// Points in the input (after skipped non-finite ones).
    pub points: u64,
    /// The f64 origin every point is recentred on (the centre of the bounding box).
    pub origin: [f64; 3],
    /// The recentred f32 bounding box the whole cloud's grid is laid over.
    pub lo: [f32; 3],
    /// Upper corner of that box.
    pub hi: [f32; 3],
    /// The grid level whose cells the tiles are cut from.
    pub level: u32,
    /// The first halo radius each tile is read with (recentred units); a tile widens its
    /// own where a point's k-th neighbour lies farther.
    pub halo: f32,
    /// The tiles, in Morton order.
    pub tiles: Vec<TileSpec>,
    /// The folder of the tiles' buckets ([`super::split`]), when cut: each tile pass then
    /// reads its bucket instead of the whole input.
    pub buckets: Option<PathBuf>,
}

/// True when `config` can run tiled: a single-hop filter (high-pass, pairwise, covariance)
/// on a kNN graph, no bank.
pub fn supports(config: &Config) -> bool {
    crate::filter::local::applies(config.filter, &config.graph) && config.bands.is_empty()
}

impl Plan {
    /// Plans `input` read with `options` for `config` in tiles of about `tile_points`
    /// points: two streaming passes, memory a few MiB besides the histogram.
    pub fn build(input: &Path, options: &ReadOptions, config: &Config, tile_points: usize) -> Result<Self> {
        Self::build_many(&[input.to_path_buf()], options, config, tile_points)
    }

    /// [`Plan::build`] for the points of several files read one after the other (at least
    /// one) as one cloud.
    pub fn build_many(inputs: &[PathBuf], options: &ReadOptions, config: &Config, tile_points: usize) -> Result<Self> {
        let (input, more) = inputs
            .split_first()
            .ok_or_else(|| invalid("tiles", "no input", "at least one file"))?;
        config.validate()?;
        if !supports(config) {
            return Err(invalid(
                "tiles",
                format!("--filter {} on --graph {}", config.filter, config.graph.kind),
                "a tiled run scores high-pass, pairwise or covariance on a kNN graph knn:K (no bank; `auto` chooses k in memory only)",
            ));
        }
        if tile_points == 0 {
            return Err(invalid("tile points", 0, "at least 1"));
        }
        let progress = options.progress.clone();
        let t = std::time::Instant::now();
        let (points, lo64, hi64) = bounds(inputs, options)?;
        log::debug!("planning: count and bounds in {:.2} s", t.elapsed().as_secs_f64());
        let n = usize::try_from(points).map_err(|_| Error::TooLarge(format!("{points} points")))?;
        check_count(n)?;
        let GraphKind::Knn { k } = config.graph.kind else {
            unreachable!("supports() checked the kNN graph")
        };
        if n <= k as usize {
            return Err(invalid(
                "tiles",
                format!("{n} points"),
                format!("a tiled run needs more points than k = {k} (run it in memory)"),
            ));
        }
        let origin = if points == 0 {
            [0.0; 3]
        } else {
            [0, 1, 2].map(|a| 0.5 * (lo64[a] + hi64[a]))
        };
        #[allow(clippy::cast_possible_truncation, reason = "recentred f32, as PointCloud::from_f64")]
        let (lo, hi) = (
            [0, 1, 2].map(|a| (lo64[a] - origin[a]) as f32),
            [0, 1, 2].map(|a| (hi64[a] - origin[a]) as f32),
        );
        let layout = GridLayout::new(lo, hi, n);
        let level = coarse_level(&layout);
        let shift = level_shift(level, layout.bits);
        let cells = 1usize << (layout.total_bits() - shift);
        let mut histogram = vec![0u64; cells];
        let t = std::time::Instant::now();
        scan_inputs(inputs.iter().map(PathBuf::as_path), options, &mut |t| {
            use rayon::prelude::*;
            let cells: Vec<u32> = t
                .xyz
                .par_iter()
                .map(|p| cell_key(recentre(p, origin), &layout) >> shift)
                .collect();
            for c in cells {
                histogram[c as usize] += 1;
            }
            Ok(())
        })?;
        log::debug!("planning: histogram in {:.2} s", t.elapsed().as_secs_f64());
        progress.at(1, 1);
        let occupied = histogram.iter().filter(|&&c| c > 0).count();
        let halo = first_halo(&layout, level, occupied, points, k as usize);
        // Tiles of cells about as wide as the halo: a point's halo test then looks at the
        // few cells around its own.
        let level = (level..=layout.max_level())
            .find(|&l| side(&layout, l) >= f64::from(halo))
            .unwrap_or(layout.max_level());
        let coarser = level_shift(level, layout.bits) - shift;
        let mut merged = vec![0u64; cells >> coarser];
        for (c, &h) in histogram.iter().enumerate() {
            merged[c >> coarser] += h;
        }
        let tiles = cut(&merged, tile_points as u64);
        let count = config.size.resolve(n);
        Ok(Self {
            input: input.to_path_buf(),
            more_inputs: more.to_vec(),
            read: ReadSpec::of(options),
            config: config.clone().count(count),
            count,
            points,
            origin,
            lo,
            hi,
            level,
            halo,
            tiles,
            buckets: None,
        })
    }

    /// Every input, in reading order.
    pub fn inputs(&self) -> impl Iterator<Item = &Path> {
        std::iter::once(self.input.as_path()).chain(self.more_inputs.iter().map(PathBuf::as_path))
    }

    /// Streams every input's batches to `sink`, the inputs one after the other.
    pub fn scan(&self, options: &ReadOptions, sink: &mut crate::io::scan::Sink<'_>) -> Result<()> {
        scan_inputs(self.inputs(), options, sink)
    }

    /// The whole cloud's grid.
    pub fn layout(&self) -> GridLayout {
        #[allow(clippy::cast_possible_truncation, reason = "checked below 2^32 when planned")]
        GridLayout::new(self.lo, self.hi, self.points as usize)
    }

    /// k of the graph, at most N - 1 (as the in-memory graph).
    pub fn k(&self) -> usize {
        let GraphKind::Knn { k } = self.config.graph.kind else {
            unreachable!("a plan is on a kNN graph")
        };
        #[allow(clippy::cast_possible_truncation, reason = "checked below 2^32 when planned")]
        (k as usize).min(self.points as usize - 1)
    }

    /// Whether the weights need the whole cloud's mean edge length (a sigma pass).
    pub fn needs_sigma(&self) -> bool {
        matches!(self.config.graph.sigma, Sigma::Auto)
    }
}

/// The recentred f32 point, as `PointCloud::from_f64` computes it.
#[inline]
pub(crate) fn recentre(p: &[f64; 3], origin: [f64; 3]) -> [f32; 3] {
    #[allow(clippy::cast_possible_truncation, reason = "f64 -> f32 after recentring")]
    let r = |a: usize| (p[a] - origin[a]) as f32;
    // Written out: the array map was left as a call in the passes' loops.
    [r(0), r(1), r(2)]
}

/// Count and f64 bounding box of the points `scan` gives.
fn bounds(inputs: &[PathBuf], options: &ReadOptions) -> Result<(u64, [f64; 3], [f64; 3])> {
    let (mut n, mut lo, mut hi) = (0u64, [f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
    scan_inputs(inputs.iter().map(PathBuf::as_path), options, &mut |t| {
        n += t.xyz.len() as u64;
        for p in &t.xyz {
            for a in 0..3 {
                lo[a] = lo[a].min(p[a]);
                hi[a] = hi[a].max(p[a]);
            }
        }
        Ok(())
    })?;
    Ok((n, lo, hi))
}

/// Streams the batches of `inputs`, one file after the other, to `sink`.
fn scan_inputs<'a>(
    inputs: impl Iterator<Item = &'a Path>,
    options: &ReadOptions,
    sink: &mut crate::io::scan::Sink<'_>,
) -> Result<()> {
    for path in inputs {
        scan(path, options, sink)?;
    }
    Ok(())
}

/// Consecutive runs of coarse cells holding at most `most` points each (a single cell with
/// more is a tile of its own), covering every cell.
fn cut(histogram: &[u64], most: u64) -> Vec<TileSpec> {
    let mut tiles = Vec::new();
    let (mut start, mut points, mut first) = (0usize, 0u64, 0u64);
    for (c, &h) in histogram.iter().enumerate() {
        if points > 0 && points + h > most {
            tiles.push(tile(start, c, points, first));
            first += points;
            (start, points) = (c, 0);
        }
        points += h;
    }
    tiles.push(tile(start, histogram.len(), points, first));
    tiles
}

fn tile(start: usize, end: usize, points: u64, first: u64) -> TileSpec {
    let code = |c: usize| u32::try_from(c).expect("coarse codes fit u32");
    TileSpec {
        codes: [code(start), code(end)],
        points,
        first,
    }
}

/// The side of a level-`level` cell (its widest axis).
fn side(layout: &GridLayout, level: u32) -> f64 {
    f64::from(layout.h0) * f64::from(1u32 << level.min(layout.max_level()))
}

/// A first guess of the k-th neighbour distance, with room: the larger of a surface's and
/// a volume's estimate from the occupied coarse cells' density, times 3 (a halo a little
/// wide costs a few points a tile; one too narrow costs the tile a pass over the input).
fn first_halo(layout: &GridLayout, level: u32, occupied: usize, points: u64, k: usize) -> f32 {
    let side = side(layout, level);
    #[allow(clippy::cast_precision_loss, reason = "a density estimate")]
    let per_cell = points as f64 / occupied.max(1) as f64;
    #[allow(clippy::cast_precision_loss, reason = "a density estimate")]
    let k = k as f64;
    let surface = side * (k / (std::f64::consts::PI * per_cell)).sqrt();
    let volume = side * (3.0 * k / (4.0 * std::f64::consts::PI * per_cell)).cbrt();
    #[allow(clippy::cast_possible_truncation, reason = "a radius in f32")]
    let h = (3.0 * surface.max(volume)) as f32;
    if h.is_finite() && h > 0.0 {
        h
    } else {
        layout.h0
    }
}
