//! The level-of-detail build out of core: the same octree as [`super::build`], point for
//! point, for inputs larger than memory.
//!
//! 1. Scores: the tiles' two passes ([`crate::tiles::score`]), exactly the in-memory ones.
//! 2. [`Tiled::cut`]: three streaming passes over the input. The first finds the bounds
//!    (so the quantisation and the cube, as in memory), the second counts the points of
//!    each cell of a 128³ grid inside the cube, and the third writes every point (its
//!    index, snapped coordinates, score and every column) into its bucket: the octree
//!    nodes of at most `bucket_points` points (the coarsest such node over each point) are
//!    the buckets, each a run of the global Morton order. Each bucket is then sorted by
//!    Morton code and index, so its points stand in the global order's rank.
//! 3. [`Tiled::coarse`]: the nodes above the buckets (their subtrees hold more than a
//!    bucket) are filled top down as in memory, each from its subtree's remaining scores
//!    read bucket by bucket in Morton order (4 bytes a point of the subtree while it
//!    draws), blue-noise's pool points read back from the buckets; a bit per point marks
//!    what they keep.
//! 4. [`Tiled::write`]: each bucket is loaded, its remaining points grown into their
//!    subtree exactly as in memory (the same nodes, seeds and order), and written as COPC
//!    chunks at once; the coarse nodes' points are gathered on the way and written last.
//!
//! The nodes are those of the in-memory build on the same scores and coordinates (tested),
//! so a tiled `lod` writes the same nodes with the same points.

#![allow(
    clippy::cast_possible_truncation,
    reason = "point counts are below 2^32 (the plan checks) and grid cells below 2^21"
)]

use super::{choose, cube_around, Cube, LodConfig, LodNode, Sorted, Work};
use crate::error::{invalid, Result};
use crate::io::copc_write::{self, snap, CopcWritten, ScaleOffset, Writer};
use crate::io::las::Quantisation;
use crate::io::{bad, Column, Progress, ScalarType, Table};
use crate::tiles::Plan;
use std::io::{Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};

mod passes;
use passes::{count_cells, cut_tree, first_pass, FirstPass};

/// A record's fixed part: the input index (u64), x, y, z (f64), the score (f32).
const FIXED: usize = 36;

/// A node whose subtree holds at most the bucket size: loaded whole when written.
#[derive(Debug, Clone)]
struct Bucket {
    level: u32,
    xyz: [u32; 3],
    /// Its points' first rank in the global Morton order.
    start: u64,
    count: u64,
}

/// A node above the buckets: filled from its subtree's buckets `first..last`.
#[derive(Debug, Clone)]
struct Coarse {
    level: u32,
    xyz: [u32; 3],
    first: usize,
    last: usize,
}

/// A level-of-detail build in progress out of core (see the module's notes); its buckets
/// live in `dir`, which the caller removes.
pub struct Tiled<'a> {
    plan: &'a Plan,
    config: &'a LodConfig,
    dir: PathBuf,
    /// The columns (no rows) of every point, and the float colours in [0, 1].
    schema: Table,
    unit: Vec<String>,
    /// The stored coordinates' scale and offset, and the octree's cube.
    pub quantisation: Quantisation,
    /// The root cube.
    pub cube: Cube,
    /// Points the reader skipped (a coordinate not finite).
    pub skipped: usize,
    /// Columns not written: not in every input with the same type.
    pub dropped: Vec<String>,
    buckets: Vec<Bucket>,
    coarse: Vec<Coarse>,
    record: usize,
    /// A bit per rank: kept by a coarse node.
    taken: Vec<u64>,
    /// The ranks each coarse node keeps (ascending).
    kept: Vec<Vec<u64>>,
}

/// What [`Tiled::write`] wrote.
#[derive(Debug, Clone, PartialEq)]
pub struct TiledLod {
    /// Nodes written.
    pub nodes: usize,
    /// Points per level, root first.
    pub points_per_level: Vec<usize>,
    /// Buckets the cloud was cut into, and the nodes above them.
    pub buckets: usize,
    /// Nodes filled from more than a bucket.
    pub coarse_nodes: usize,
    /// The file.
    pub written: CopcWritten,
}

impl<'a> Tiled<'a> {
    /// Cuts the plan's input into buckets of at most `bucket_points` points in `dir`, each
    /// point with its score (`scores`, input order, one per point; freed here), on the grid
    /// of the quantisation that `output` gets (`own`: a LAS input's scale and offset, as
    /// [`copc_write::quantisation`] takes them).
    pub fn cut(
        plan: &'a Plan,
        scores: Vec<f32>,
        (output, own): (&Path, Option<ScaleOffset>),
        config: &'a LodConfig,
        (bucket_points, dir): (usize, &Path),
        progress: &Progress,
    ) -> Result<Self> {
        config.validate()?;
        if bucket_points == 0 {
            return Err(invalid("bucket points", 0, "at least 1"));
        }
        if scores.len() as u64 != plan.points {
            return Err(invalid(
                "scores",
                scores.len(),
                format!("one per point ({})", plan.points),
            ));
        }
        std::fs::create_dir_all(dir).map_err(|e| bad(dir, e))?;
        let FirstPass {
            lo,
            hi,
            schema,
            unit,
            skipped,
            dropped,
        } = first_pass(plan, progress)?;
        let quantisation = copc_write::quantisation(output, &[lo, hi], own)?;
        let mut corners = [lo, hi];
        snap(&mut corners, &quantisation);
        let cube = cube_around(&corners, quantisation.scale[0]);
        let counts = count_cells(plan, &quantisation, &cube, progress)?;
        let (buckets, coarse) = cut_tree(&counts, bucket_points as u64);
        drop(counts);
        let record = FIXED + schema.columns.iter().map(|c| c.ty.size()).sum::<usize>();
        let me = Self {
            plan,
            config,
            dir: dir.to_path_buf(),
            schema,
            unit,
            quantisation,
            cube,
            skipped,
            dropped,
            taken: vec![0; (plan.points as usize).div_ceil(64)],
            kept: vec![Vec::new(); coarse.len()],
            buckets,
            coarse,
            record,
        };
        me.split(&scores, progress)?;
        drop(scores);
        me.sort_buckets(progress)?;
        Ok(me)
    }

    /// Fills the nodes above the buckets, top down (see the module's notes).
    pub fn coarse(&mut self, progress: &Progress) -> Result<()> {
        for c in 0..self.coarse.len() {
            progress.check()?;
            let node = self.coarse[c].clone();
            let most: u64 = self.buckets[node.first..node.last].iter().map(|b| b.count).sum();
            let mut weights = Vec::with_capacity(most as usize);
            for b in node.first..node.last {
                let w = read_f32s(&self.read_bucket(&self.weights_file(b), b, 4)?);
                let start = self.buckets[b].start;
                weights.extend(
                    w.iter()
                        .enumerate()
                        .filter(|(p, _)| !self.is_taken(start + *p as u64))
                        .map(|(_, &v)| v),
                );
            }
            if weights.is_empty() {
                continue;
            }
            let n = weights.len();
            let chosen = choose(self.config, node.level, node.xyz, weights, &mut |pool| {
                let ranks = self.ranks_of(&node, Some(pool));
                self.positions(&ranks)
            })?;
            let ranks = match chosen {
                Some(js) => self.ranks_of(&node, Some(&js)),
                None => self.ranks_of(&node, None),
            };
            debug_assert!(ranks.len() <= n);
            for &r in &ranks {
                self.taken[(r / 64) as usize] |= 1 << (r % 64);
            }
            self.kept[c] = ranks;
            progress.at(c + 1, self.coarse.len());
        }
        Ok(())
    }

    /// Grows every bucket's remaining points into its subtree and writes the COPC file at
    /// `output` (`wkt`: its CRS), the coarse nodes last; `progress` counts the points.
    pub fn write(self, output: &Path, wkt: Option<&[u8]>, progress: &Progress) -> Result<TiledLod> {
        let score_schema = [Column::with_capacity("score", ScalarType::F32, 0)];
        let mut w = Writer::create(
            output,
            &self.schema,
            &score_schema,
            &self.unit,
            &self.quantisation,
            wkt,
            self.cube,
        )?;
        let mut owners: Vec<(u64, u32)> = (self.kept.iter().enumerate())
            .flat_map(|(c, ranks)| ranks.iter().map(move |&r| (r, c as u32)))
            .collect();
        owners.sort_unstable();
        let mut gathered: Vec<(Table, Vec<f32>)> = vec![(self.empty(), Vec::new()); self.coarse.len()];
        let mut per_level = Vec::new();
        let mut count = |level: u32, n: usize| {
            let l = level as usize;
            if per_level.len() <= l {
                per_level.resize(l + 1, 0);
            }
            per_level[l] += n;
        };
        let (mut nodes_written, mut o, mut done) = (0, 0, 0usize);
        let total = self.plan.points as usize;
        for (b, bucket) in self.buckets.iter().enumerate() {
            progress.check()?;
            let rows = self.read_bucket(&self.rows_file(b), b, self.record)?;
            let (table, scores) = self.table_of(&rows);
            while o < owners.len() && owners[o].0 < bucket.start + bucket.count {
                let (r, c) = owners[o];
                let (t, s) = &mut gathered[c as usize];
                push_row(t, &table, (r - bucket.start) as usize);
                s.push(scores[(r - bucket.start) as usize]);
                o += 1;
            }
            let rest: Vec<u32> = (0..bucket.count as u32)
                .filter(|&p| !self.is_taken(bucket.start + u64::from(p)))
                .collect();
            if rest.is_empty() {
                continue;
            }
            let sorted = Sorted::new(&table.xyz, &scores, &self.cube, self.config);
            let work = Work {
                level: bucket.level,
                xyz: bucket.xyz,
                rest,
            };
            let nodes = sorted.grow(vec![work], &Progress::default())?;
            w.nodes(&table, &[score_column(&scores)], &nodes, &Progress::default())?;
            for n in &nodes {
                count(n.level, n.points.len());
                done += n.points.len();
            }
            nodes_written += nodes.len();
            progress.at(done, total);
        }
        for (c, (table, scores)) in gathered.into_iter().enumerate() {
            if table.is_empty() {
                continue;
            }
            let node = LodNode {
                level: self.coarse[c].level,
                xyz: self.coarse[c].xyz,
                points: (0..table.len() as u32).collect(),
            };
            count(node.level, node.points.len());
            done += node.points.len();
            w.nodes(&table, &[score_column(&scores)], &[node], &Progress::default())?;
            nodes_written += 1;
        }
        if done != total {
            return Err(invalid(
                "level of detail",
                done,
                format!("every one of the {total} points once"),
            ));
        }
        let written = w.finish()?;
        progress.at(1, 1);
        Ok(TiledLod {
            nodes: nodes_written,
            points_per_level: per_level,
            buckets: self.buckets.len(),
            coarse_nodes: self.coarse.len(),
            written,
        })
    }

    /// The file `path` of bucket `b` (its rows, or its scores), checked to hold one
    /// `record` of bytes per point.
    fn read_bucket(&self, path: &Path, b: usize, record: usize) -> Result<Vec<u8>> {
        let bytes = std::fs::read(path).map_err(|e| bad(path, e))?;
        let count = self.buckets[b].count;
        if bytes.len() as u64 != count * record as u64 {
            return Err(bad(
                path,
                format!(
                    "{} bytes, {count} points of {record} bytes expected (the bucket was changed or cut short)",
                    bytes.len()
                ),
            ));
        }
        Ok(bytes)
    }

    fn rows_file(&self, b: usize) -> PathBuf {
        self.dir.join(format!("bucket-{b:06}.rows"))
    }

    fn weights_file(&self, b: usize) -> PathBuf {
        self.dir.join(format!("bucket-{b:06}.scores"))
    }

    fn is_taken(&self, rank: u64) -> bool {
        self.taken[(rank / 64) as usize] >> (rank % 64) & 1 == 1
    }

    fn empty(&self) -> Table {
        Table {
            xyz: Vec::new(),
            columns: self.schema.columns.clone(),
            format: self.schema.format,
            skipped: 0,
        }
    }

    /// The ranks of coarse node `node`'s remaining points at positions `js` (ascending) of
    /// its remaining points in Morton order; every remaining one when `None`.
    fn ranks_of(&self, node: &Coarse, js: Option<&[u32]>) -> Vec<u64> {
        let mut out = Vec::with_capacity(js.map_or(0, <[u32]>::len));
        let mut next = js.map(|s| s.iter().peekable());
        let mut j = 0u32;
        for b in &self.buckets[node.first..node.last] {
            for r in b.start..b.start + b.count {
                if self.is_taken(r) {
                    continue;
                }
                match &mut next {
                    None => out.push(r),
                    Some(it) => {
                        if it.peek() == Some(&&j) {
                            out.push(r);
                            it.next();
                        }
                    }
                }
                j += 1;
            }
            if next.as_mut().is_some_and(|it| it.peek().is_none()) {
                break;
            }
        }
        out
    }

    /// The points at `ranks` (ascending), relative to the cube's centre as in memory.
    fn positions(&self, ranks: &[u64]) -> Result<Vec<[f32; 3]>> {
        let mut out = Vec::with_capacity(ranks.len());
        let mut at = 0;
        while at < ranks.len() {
            let b = self.buckets.partition_point(|k| k.start + k.count <= ranks[at]);
            let bucket = &self.buckets[b];
            let path = self.rows_file(b);
            let mut file = std::fs::File::open(&path).map_err(|e| bad(&path, e))?;
            // A record's index and coordinates.
            let mut rec = [0u8; 32];
            while at < ranks.len() && ranks[at] < bucket.start + bucket.count {
                let p = ranks[at] - bucket.start;
                file.seek(SeekFrom::Start(p * self.record as u64))
                    .and_then(|_| file.read_exact(&mut rec))
                    .map_err(|e| bad(&path, e))?;
                out.push(super::local(&self.cube, &xyz_of(&rec)));
                at += 1;
            }
        }
        Ok(out)
    }

    /// A bucket's records as a table, and their scores.
    fn table_of(&self, recs: &[u8]) -> (Table, Vec<f32>) {
        let r = self.record;
        let mut t = self.empty();
        t.xyz = recs.chunks_exact(r).map(xyz_of).collect();
        let scores = recs.chunks_exact(r).map(|rec| f32_at(rec, 32)).collect();
        let mut at = FIXED;
        for c in &mut t.columns {
            let size = c.ty.size();
            c.data = recs
                .chunks_exact(r)
                .flat_map(|rec| rec[at..at + size].to_vec())
                .collect();
            at += size;
        }
        (t, scores)
    }
}

/// Appends row `i` of `from` (the same columns) to `to`.
fn push_row(to: &mut Table, from: &Table, i: usize) {
    to.xyz.push(from.xyz[i]);
    for (c, d) in to.columns.iter_mut().zip(&from.columns) {
        c.data.extend_from_slice(d.bytes(i));
    }
}

fn score_column(scores: &[f32]) -> Column {
    Column {
        name: "score".to_owned(),
        ty: ScalarType::F32,
        data: scores.iter().flat_map(|v| v.to_le_bytes()).collect(),
    }
}

fn u64_at(rec: &[u8], at: usize) -> u64 {
    u64::from_le_bytes(rec[at..at + 8].try_into().unwrap_or_default())
}

fn f32_at(rec: &[u8], at: usize) -> f32 {
    f32::from_le_bytes(rec[at..at + 4].try_into().unwrap_or_default())
}

fn xyz_of(rec: &[u8]) -> [f64; 3] {
    [0, 1, 2].map(|a| f64::from_bits(u64_at(rec, 8 + 8 * a)))
}

/// Little-endian f32s.
fn read_f32s(bytes: &[u8]) -> Vec<f32> {
    bytes
        .chunks_exact(4)
        .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
        .collect()
}
