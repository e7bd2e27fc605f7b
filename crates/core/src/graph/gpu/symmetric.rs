//! A CPU graph on the GPU, in the cell order of an existing [`GpuGraph`]: how the
//! symmetrised graph of the spectral filters gets there.
//!
//! The union of a kNN graph's edges in both directions needs its transpose, a scatter
//! the GPU path does not have yet: the graph is read back once, symmetrised on the CPU
//! ([`Graph::symmetrised`], O(E)) and uploaded next to the original, sharing its points,
//! permutation and grid. Rows are split into edge chunks that each fit one binding.

use super::{BuildStats, EdgeChunk, GpuGraph};
use crate::error::{invalid, Error, Result};
use crate::gpu::buffers::owned;
use crate::gpu::readback::read_u32;
use crate::graph::Graph;

impl GpuGraph {
    /// The symmetrised graph (see [`Graph::symmetrised`]) on the same device and points.
    pub fn symmetrised(&self) -> Result<GpuGraph> {
        let g = self.read()?.symmetrised();
        self.with_edges(&g)
    }

    /// Rows with neighbours whose weights all underflowed (see [`Graph::underflowed_rows`]);
    /// reads the offsets and degrees back.
    pub fn underflowed_rows(&self) -> Result<usize> {
        if self.n == 0 {
            return Ok(0);
        }
        let n = u64::from(self.n);
        let b = crate::gpu::readback::read_slices(
            &self.ctx,
            &[
                crate::gpu::buffers::Slice::head(&self.offsets, (n + 1) * 4),
                crate::gpu::buffers::Slice::head(&self.degrees, n * 4),
            ],
        )?;
        let offsets: Vec<u32> = bytemuck::pod_collect_to_vec(&b[0]);
        let degrees: Vec<f32> = bytemuck::pod_collect_to_vec(&b[1]);
        Ok(crate::graph::csr::underflowed(&offsets, &degrees))
    }

    /// This graph's points with the edges of `graph` (input order, same points).
    pub fn with_edges(&self, graph: &Graph) -> Result<GpuGraph> {
        let ctx = &self.ctx;
        let n = self.n as usize;
        if graph.len() != n {
            return Err(invalid("graph", graph.len(), format!("rows for {n} points")));
        }
        let perm = if n == 0 {
            Vec::new()
        } else {
            read_u32(ctx, crate::gpu::buffers::Slice::head(&self.perm, self.n as u64 * 4))?
        };
        let mut cell_of = vec![0u32; n];
        for (s, &o) in perm.iter().enumerate() {
            #[allow(clippy::cast_possible_truncation, reason = "point indices are u32")]
            let s = s as u32;
            cell_of[o as usize] = s;
        }
        let cap = ctx.max_binding();
        let mut offsets = Vec::with_capacity(n + 1);
        let mut degrees = Vec::with_capacity(n);
        let mut chunks = Vec::new();
        let mut edges: Vec<u32> = Vec::new();
        let mut row0 = 0u32;
        offsets.push(0u32);
        let flush = |edges: &mut Vec<u32>, chunks: &mut Vec<EdgeChunk>, row0: u32, end: u32| {
            let buffer = owned(&ctx.device, "graph.sym.edges", (edges.len() as u64 * 4).max(8));
            if !edges.is_empty() {
                ctx.queue.write_buffer(&buffer, 0, bytemuck::cast_slice(edges));
            }
            chunks.push(EdgeChunk {
                row0,
                rows: end - row0,
                edges: edges.len() as u64 / 2,
                buffer,
            });
            edges.clear();
        };
        for (s, &o) in perm.iter().enumerate() {
            let row = graph.row(o as usize);
            if (edges.len() + 2 * row.neighbors.len()) as u64 * 4 > cap && !edges.is_empty() {
                #[allow(clippy::cast_possible_truncation, reason = "point indices are u32")]
                let end = s as u32;
                flush(&mut edges, &mut chunks, row0, end);
                row0 = end;
            }
            for (&j, &w) in row.neighbors.iter().zip(row.weights) {
                edges.push(cell_of[j as usize]);
                edges.push(w.to_bits());
            }
            let total = offsets[s] as u64 + row.neighbors.len() as u64;
            offsets.push(
                u32::try_from(total)
                    .map_err(|_| Error::TooLarge(format!("{total} edges: more than a u32 offset holds")))?,
            );
            degrees.push(graph.degrees[o as usize]);
        }
        if n > 0 {
            flush(&mut edges, &mut chunks, row0, self.n);
        }
        let offsets_buf = owned(&ctx.device, "graph.sym.offsets", offsets.len() as u64 * 4);
        ctx.queue.write_buffer(&offsets_buf, 0, bytemuck::cast_slice(&offsets));
        let degrees_buf = owned(&ctx.device, "graph.sym.degrees", degrees.len() as u64 * 4);
        if !degrees.is_empty() {
            ctx.queue.write_buffer(&degrees_buf, 0, bytemuck::cast_slice(&degrees));
        }
        Ok(GpuGraph {
            ctx: ctx.clone(),
            n: self.n,
            layout: self.layout,
            sorted: self.sorted.clone(),
            perm: self.perm.clone(),
            offsets: offsets_buf,
            stats: BuildStats {
                chunks: u32::try_from(chunks.len()).unwrap_or(u32::MAX),
                ..BuildStats::default()
            },
            chunks,
            degrees: degrees_buf,
            sigma: graph.sigma,
        })
    }
}
