//! The streaming passes of the out-of-core build: the bounds and the columns, the counting
//! grid, the buckets cut from it, every point written into its bucket, each bucket sorted.

use super::{u64_at, xyz_of, Bucket, Coarse, Tiled, FIXED};
use crate::error::Result;
use crate::io::copc_write::{snap, unit_colours};
use crate::io::las::Quantisation;
use crate::io::{bad, Column, Progress, ScalarType, Table};
use crate::lod::{cell, morton, Cube, DEPTH};
use crate::tiles::{self, Plan};
use rayon::prelude::*;
use std::io::Write;

/// Level of the counting grid (8^7 cells, 16 MiB of counts).
const GRID: u32 = 7;
/// Buckets written by one pass over the input (open files).
const BUCKETS_PER_PASS: usize = 256;

impl Tiled<'_> {
    /// The third pass: every point's record into its bucket's file, in input order.
    pub(super) fn split(&self, scores: &[f32], progress: &Progress) -> Result<()> {
        let mut owner = vec![u32::MAX; 1 << (3 * GRID)];
        for (b, bucket) in self.buckets.iter().enumerate() {
            let shift = 3 * (GRID - bucket.level);
            let m = morton(bucket.xyz) as usize;
            owner[m << shift..(m + 1) << shift].fill(b as u32);
        }
        let passes = self.buckets.len().div_ceil(BUCKETS_PER_PASS);
        for (pass, first) in (0..self.buckets.len()).step_by(BUCKETS_PER_PASS).enumerate() {
            let last = (first + BUCKETS_PER_PASS).min(self.buckets.len());
            let buffer = ((64usize << 20) / (last - first)).clamp(16 << 10, 1 << 20);
            let mut out = Vec::with_capacity(last - first);
            for b in first..last {
                let path = self.rows_file(b);
                let file = std::fs::File::create(&path).map_err(|e| bad(&path, e))?;
                out.push((path, std::io::BufWriter::with_capacity(buffer, file)));
            }
            let each = Progress::default();
            tiles::for_each_batch(self.plan, &each, &mut |batch, base| {
                let mut xyz = batch.xyz.clone();
                snap(&mut xyz, &self.quantisation);
                let cells: Vec<u32> = xyz.par_iter().map(|p| owner[grid_cell(&self.cube, p)]).collect();
                let mut rec = vec![0u8; self.record];
                // The schema's columns in this batch (every input has them: the first pass).
                let columns: Vec<usize> = (self.schema.columns.iter())
                    .map(|s| batch.columns.iter().position(|c| c.name == s.name && c.ty == s.ty))
                    .collect::<Option<_>>()
                    .ok_or_else(|| bad(&self.plan.input, "an input lost a column since the first pass"))?;
                for (i, (&b, p)) in cells.iter().zip(&xyz).enumerate() {
                    let b = b as usize;
                    if !(first..last).contains(&b) {
                        continue;
                    }
                    let index = base + i as u64;
                    rec[..8].copy_from_slice(&index.to_le_bytes());
                    for a in 0..3 {
                        rec[8 + 8 * a..16 + 8 * a].copy_from_slice(&p[a].to_le_bytes());
                    }
                    rec[32..36].copy_from_slice(&scores[index as usize].to_le_bytes());
                    let mut at = FIXED;
                    for &c in &columns {
                        let v = batch.columns[c].bytes(i);
                        rec[at..at + v.len()].copy_from_slice(v);
                        at += v.len();
                    }
                    let (path, w) = &mut out[b - first];
                    w.write_all(&rec).map_err(|e| bad(path, e))?;
                }
                Ok(())
            })?;
            for (path, w) in out {
                w.into_inner()
                    .map_err(|e| bad(&path, e.error()))?
                    .sync_all()
                    .map_err(|e| bad(&path, e))?;
            }
            progress.at(pass + 1, passes);
        }
        Ok(())
    }

    /// Sorts each bucket's records by Morton code and input index, and writes its scores
    /// in that order beside them.
    pub(super) fn sort_buckets(&self, progress: &Progress) -> Result<()> {
        for (b, bucket) in self.buckets.iter().enumerate() {
            progress.check()?;
            let path = self.rows_file(b);
            let rows = self.read_bucket(&path, b, self.record)?;
            let r = self.record;
            let keys: Vec<(u64, u64)> = rows
                .par_chunks_exact(r)
                .map(|rec| (morton(cell(&self.cube, &xyz_of(rec))), u64_at(rec, 0)))
                .collect();
            let mut order: Vec<u32> = (0..bucket.count as u32).collect();
            order.par_sort_unstable_by_key(|&i| keys[i as usize]);
            let mut sorted = vec![0u8; rows.len()];
            sorted.par_chunks_exact_mut(r).zip(&order).for_each(|(dst, &i)| {
                let i = i as usize;
                dst.copy_from_slice(&rows[i * r..(i + 1) * r]);
            });
            drop(rows);
            std::fs::write(&path, &sorted).map_err(|e| bad(&path, e))?;
            let scores: Vec<u8> = sorted.chunks_exact(r).flat_map(|rec| rec[32..36].to_vec()).collect();
            std::fs::write(self.weights_file(b), scores).map_err(|e| bad(&self.weights_file(b), e))?;
            progress.at(b + 1, self.buckets.len());
        }
        Ok(())
    }
}

/// The counting grid's cell of `p` (a Morton code of [`GRID`] bits per axis).
pub(super) fn grid_cell(cube: &Cube, p: &[f64; 3]) -> usize {
    morton(cell(cube, p).map(|c| c >> (DEPTH - GRID))) as usize
}

/// What the first pass finds: the bounds, the columns every input has, the float colours
/// in [0, 1], the points skipped and the columns dropped.
pub(super) struct FirstPass {
    pub(super) lo: [f64; 3],
    pub(super) hi: [f64; 3],
    pub(super) schema: Table,
    pub(super) unit: Vec<String>,
    pub(super) skipped: usize,
    pub(super) dropped: Vec<String>,
}

/// The first pass: the bounds, the columns every batch of every input has with the same
/// type (the others are dropped with a warning, as in memory), the float colours in
/// [0, 1] and the points the reader skipped.
pub(super) fn first_pass(plan: &Plan, progress: &Progress) -> Result<FirstPass> {
    let mut skipped = 0;
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    let mut shared: Option<Vec<(String, ScalarType)>> = None;
    let mut dropped: Vec<String> = Vec::new();
    let mut unit: Option<Vec<String>> = None;
    let mut format = None;
    tiles::for_each_file_batch(plan, progress, &mut |path, batch, _| {
        skipped += batch.skipped;
        for p in &batch.xyz {
            for a in 0..3 {
                lo[a] = lo[a].min(p[a]);
                hi[a] = hi[a].max(p[a]);
            }
        }
        format.get_or_insert(batch.format);
        let here: Vec<(String, ScalarType)> = batch.columns.iter().map(|c| (c.name.clone(), c.ty)).collect();
        let keep = shared.get_or_insert_with(|| here.clone());
        let mut lost = Vec::new();
        keep.retain(|c| {
            here.contains(c) || {
                lost.push(c.0.clone());
                false
            }
        });
        for (name, _) in here.iter().filter(|c| !keep.contains(c)) {
            lost.push(name.clone());
        }
        for name in lost {
            if !dropped.contains(&name) {
                log::warn!(
                    "{}: column {name} is not in every input with the same type; not written",
                    path.display()
                );
                dropped.push(name);
            }
        }
        let u = unit_colours(batch);
        unit = Some(match unit.take() {
            None => u,
            Some(prev) => prev.into_iter().filter(|n| u.contains(n)).collect(),
        });
        Ok(())
    })?;
    let shared = shared.ok_or_else(|| bad(&plan.input, "no points"))?;
    let schema = Table {
        xyz: Vec::new(),
        columns: shared
            .iter()
            .filter(|(name, _)| !dropped.contains(name))
            .map(|(name, ty)| Column::with_capacity(name, *ty, 0))
            .collect(),
        format: format.unwrap_or(crate::io::Format::Ply),
        skipped: 0,
    };
    Ok(FirstPass {
        lo,
        hi,
        schema,
        unit: unit.unwrap_or_default(),
        skipped,
        dropped,
    })
}

/// The second pass: points per cell of the counting grid.
pub(super) fn count_cells(plan: &Plan, q: &Quantisation, cube: &Cube, progress: &Progress) -> Result<Vec<u64>> {
    let mut counts = vec![0u64; 1 << (3 * GRID)];
    tiles::for_each_batch(plan, progress, &mut |batch, _| {
        let mut xyz = batch.xyz.clone();
        snap(&mut xyz, q);
        let cells: Vec<usize> = xyz.par_iter().map(|p| grid_cell(cube, p)).collect();
        for c in cells {
            counts[c] += 1;
        }
        Ok(())
    })?;
    Ok(counts)
}

/// The buckets (Morton order) and the coarse nodes above them (parents first) from the
/// grid's counts: a node of at most `limit` points, or a grid cell, is a bucket.
pub(super) fn cut_tree(counts: &[u64], limit: u64) -> (Vec<Bucket>, Vec<Coarse>) {
    let mut before = Vec::with_capacity(counts.len() + 1);
    before.push(0u64);
    for &c in counts {
        before.push(before[before.len() - 1] + c);
    }
    let mut buckets = Vec::new();
    let mut coarse = Vec::new();
    let mut stack = vec![(0u32, [0u32; 3], 0usize, None::<usize>)];
    // Depth first, children in octant order, so buckets come in Morton order; each coarse
    // node's `last` is set when its subtree is done (a marker entry).
    while let Some((level, xyz, m, done)) = stack.pop() {
        if let Some(c) = done {
            let nodes: &mut Vec<Coarse> = &mut coarse;
            nodes[c].last = buckets.len();
            continue;
        }
        let shift = 3 * (GRID - level);
        let (a, z) = (m << shift, (m + 1) << shift);
        let count = before[z] - before[a];
        if count == 0 {
            continue;
        }
        if count <= limit || level == GRID {
            buckets.push(Bucket {
                level,
                xyz,
                start: before[a],
                count,
            });
            continue;
        }
        coarse.push(Coarse {
            level,
            xyz,
            first: buckets.len(),
            last: buckets.len(),
        });
        stack.push((level, xyz, m, Some(coarse.len() - 1)));
        for o in (0..8u32).rev() {
            let child = [0, 1, 2].map(|k| 2 * xyz[k] + ((o >> k) & 1));
            stack.push((level + 1, child, m * 8 + o as usize, None));
        }
    }
    // Parents first, level by level (the order the in-memory build fills them in).
    coarse.sort_by_key(|c| (c.level, c.first));
    (buckets, coarse)
}
