//! The graph read back to the host, in input order.

use super::{head, GpuGraph};
use crate::error::Result;
use crate::gpu::context::GpuContext;
use crate::gpu::readback::read_slices;
use crate::graph::Graph;
use std::sync::Arc;

impl GpuGraph {
    /// The context the graph lives on.
    pub fn context(&self) -> &Arc<GpuContext> {
        &self.ctx
    }

    /// Reads the graph back, in input order (rows by (distance, index)).
    pub fn read(&self) -> Result<Graph> {
        let ctx = &*self.ctx;
        let n = u64::from(self.n);
        if n == 0 {
            return Ok(Graph {
                offsets: vec![0],
                ..Graph::default()
            });
        }
        let mut slices = vec![
            head(&self.perm, n * 4),
            head(&self.offsets, (n + 1) * 4),
            head(&self.degrees, n * 4),
            head(&self.sorted[0], n * 4),
            head(&self.sorted[1], n * 4),
            head(&self.sorted[2], n * 4),
        ];
        slices.extend(self.chunks.iter().map(|c| head(&c.buffer, (c.edges * 8).max(8))));
        let mut bytes = read_slices(ctx, &slices)?.into_iter();
        let mut next_u32 = || -> Vec<u32> { bytemuck::pod_collect_to_vec(&bytes.next().unwrap_or_default()) };
        let perm = next_u32();
        let offsets = next_u32();
        let degrees_sorted: Vec<f32> = bytemuck::cast_vec(next_u32());
        let xs: Vec<f32> = bytemuck::cast_vec(next_u32());
        let ys: Vec<f32> = bytemuck::cast_vec(next_u32());
        let zs: Vec<f32> = bytemuck::cast_vec(next_u32());
        let chunk_edges: Vec<Vec<u32>> = self.chunks.iter().map(|_| next_u32()).collect();
        let nu = self.n as usize;
        let mut inv = vec![0usize; nu];
        for (s, &o) in perm.iter().enumerate() {
            inv[o as usize] = s;
        }
        let mut chunk_of = vec![0usize; nu];
        for (ci, c) in self.chunks.iter().enumerate() {
            chunk_of[c.row0 as usize..(c.row0 + c.rows) as usize].fill(ci);
        }
        let mut g = Graph {
            offsets: Vec::with_capacity(nu + 1),
            ..Graph::default()
        };
        g.offsets.push(0);
        let mut row: Vec<(u32, f32, f32)> = Vec::new();
        for &s in &inv {
            let c = &self.chunks[chunk_of[s]];
            let base = offsets[c.row0 as usize];
            let (a, b) = ((offsets[s] - base) as usize, (offsets[s + 1] - base) as usize);
            let e = &chunk_edges[chunk_of[s]];
            row.clear();
            for t in a..b {
                let j = e[2 * t] as usize;
                let d = [xs[s] - xs[j], ys[s] - ys[j], zs[s] - zs[j]];
                let d2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
                row.push((perm[j], d2, f32::from_bits(e[2 * t + 1])));
            }
            row.sort_unstable_by(|x, y| x.1.total_cmp(&y.1).then(x.0.cmp(&y.0)));
            for &(j, d2, w) in &row {
                g.neighbors.push(j);
                g.dist2.push(d2);
                g.weights.push(w);
            }
            g.offsets.push(g.neighbors.len() as u64);
        }
        g.degrees = inv.iter().map(|&s| degrees_sorted[s]).collect();
        g.sigma = self.sigma;
        Ok(g)
    }
}
