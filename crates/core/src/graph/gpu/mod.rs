//! The neighbour graph on the GPU: bounding box, grid hash, radix sort, search, weights.
//!
//! Data flow (all on the GPU; the host reads back only the bounding box, one counter per
//! search pass and each chunk's edge total):
//! 1. `bbox_points` / `bbox_partials` -> the box, which fixes the [`GridLayout`].
//! 2. `cell_keys` -> radix sort by code (stable) -> `gather_points` -> `build_directory`.
//! 3. Rows are split into chunks so that no buffer exceeds one storage binding (lavapipe:
//!    128 MiB); each chunk runs `knn_search` or `radius_search` in passes until no row is
//!    unfinished (a pass stops any row that would exceed the loop budget and resumes it).
//! 4. `row_counts` + exclusive scan -> CSR offsets; capped rows are compacted.
//! 5. `edge_length_sum` + `sum_partials` -> sigma (over the rows [`crate::graph::sigma`]
//!    takes); `edge_weights` -> W and degrees.
//!
//! The result stays on the GPU in cell order ([`GpuGraph`]); [`GpuGraph::read`] maps it
//! back to input order for tests and the CLI.

mod bbox;
mod grid_hash;
mod read;
mod search;
pub mod symmetric;
mod weights;

use crate::error::{Error, Result};
use crate::gpu::buffers::{owned, Slice, STORAGE};
use crate::gpu::context::GpuContext;
use crate::gpu::dispatch::Batch;
use crate::gpu::readback::read_f32;
use crate::gpu::scan::exclusive_scan;
use crate::graph::{GraphConfig, GridLayout};
use crate::points::PointCloud;
use std::sync::Arc;

/// The default loop budget of the options: a software adapter's
/// ([`crate::gpu::context::SOFTWARE_BUDGET`]), which suits every device.
pub const SEARCH_BUDGET: u32 = crate::gpu::context::SOFTWARE_BUDGET;

/// Tuning knobs of the GPU graph build (the default suits every device, [`Self::for_adapter`]
/// the one at hand; tests shrink them to force multi-pass searches and many chunks on small
/// clouds).
#[derive(Debug, Clone, Copy)]
pub struct GpuGraphOptions {
    /// Loop budget per invocation and pass.
    pub budget: u32,
    /// Largest number of rows per chunk (rounded down to a multiple of 64).
    pub max_chunk_rows: u32,
}

impl Default for GpuGraphOptions {
    fn default() -> Self {
        Self {
            budget: SEARCH_BUDGET,
            max_chunk_rows: u32::MAX,
        }
    }
}

impl GpuGraphOptions {
    /// The defaults with the adapter's loop budget ([`GpuContext::loop_budget`]).
    pub fn for_adapter(ctx: &GpuContext) -> Self {
        Self {
            budget: ctx.loop_budget(),
            ..Self::default()
        }
    }
}

/// The edges of a run of rows, in one buffer: (sorted neighbour index, bitcast weight).
#[derive(Debug, Clone)]
pub struct EdgeChunk {
    /// First row (cell order).
    pub row0: u32,
    /// Rows.
    pub rows: u32,
    /// Edges.
    pub edges: u64,
    /// `edges` pairs of u32.
    pub buffer: Arc<wgpu::Buffer>,
}

/// Counts of what the build did, for tests and benchmarks.
#[derive(Debug, Clone, Copy, Default)]
pub struct BuildStats {
    /// Search passes over all chunks (one per chunk when no row ran out of budget).
    pub search_passes: u32,
    /// Weight passes over all chunks.
    pub weight_passes: u32,
    /// Chunks.
    pub chunks: u32,
}

/// A weighted graph on the GPU, rows and neighbour indices in cell (sorted) order.
pub struct GpuGraph {
    pub(crate) ctx: Arc<GpuContext>,
    /// Points.
    pub n: u32,
    /// The grid.
    pub layout: GridLayout,
    /// Coordinates in cell order (x, y, z), n f32 each.
    pub sorted: [Arc<wgpu::Buffer>; 3],
    /// Cell order -> input index, n u32.
    pub perm: Arc<wgpu::Buffer>,
    /// Global CSR offsets in cell order, n + 1 u32.
    pub offsets: Arc<wgpu::Buffer>,
    /// Edge chunks, by row.
    pub chunks: Vec<EdgeChunk>,
    /// Degrees in cell order, n f32.
    pub degrees: Arc<wgpu::Buffer>,
    /// The sigma used.
    pub sigma: f32,
    /// What the build did.
    pub stats: BuildStats,
}

impl std::fmt::Debug for GpuGraph {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("GpuGraph")
            .field("n", &self.n)
            .field("chunks", &self.chunks.len())
            .field("sigma", &self.sigma)
            .finish_non_exhaustive()
    }
}

/// vec4s holding a work list of `rows` row indices.
fn list_vec4s(rows: u32) -> u64 {
    u64::from(rows).div_ceil(4)
}

/// A buffer of the graph's result: pooled by label, so a new build reuses the buffers of
/// a graph that was dropped (and gets fresh ones while an older graph still holds them).
fn out_buf(ctx: &GpuContext, label: &str, size: u64) -> Arc<wgpu::Buffer> {
    ctx.pool.get(&ctx.device, label, size, STORAGE, ctx.max_binding())
}

fn bytes_u32(n: u64) -> u64 {
    n * 4
}

fn head(buffer: &Arc<wgpu::Buffer>, size: u64) -> Slice {
    Slice::head(buffer, size)
}

/// Builds the graph of `cloud` on the GPU.
pub fn build_graph_gpu(ctx: &Arc<GpuContext>, cloud: &PointCloud, config: &GraphConfig) -> Result<GpuGraph> {
    build_graph_gpu_with(ctx, cloud, config, GpuGraphOptions::for_adapter(ctx))
}

/// [`build_graph_gpu`] with explicit options.
pub fn build_graph_gpu_with(
    ctx: &Arc<GpuContext>,
    cloud: &PointCloud,
    config: &GraphConfig,
    options: GpuGraphOptions,
) -> Result<GpuGraph> {
    config.validate()?;
    // `auto` is chosen on the host (a sort of the points; Pipeline resolves it once).
    let config = &config.resolve(cloud.positions());
    if options.budget < 400 {
        return Err(crate::error::invalid("search budget", options.budget, "at least 400"));
    }
    let cap = ctx.max_binding();
    let n64 = cloud.len() as u64;
    if bytes_u32(n64 + 1) > cap {
        return Err(Error::TooLarge(format!(
            "{n64} points: this device binds at most {} MiB per buffer, {} points; \
             use the CPU path (--device cpu)",
            cap >> 20,
            cap / 4 - 1
        )));
    }
    let n = u32::try_from(n64).expect("checked above");

    // 1. Upload and bounding box.
    let inputs = upload(ctx, cloud);
    if n == 0 {
        return empty_graph(ctx, GridLayout::new([0.0; 3], [0.0; 3], 0));
    }
    let (lo, hi) = bbox::gpu_bbox(ctx, &inputs, n64)?;
    let layout = GridLayout::new(lo, hi, cloud.len());

    // 2. Grid hash: codes, stable sort, reorder, directory.
    let cells = grid_hash::cell_order(ctx, &inputs, &layout, lo, n);

    // 3. Search, chunk by chunk.
    let search = search::Search {
        ctx,
        n,
        layout,
        options,
        points: cells.sorted.each_ref().map(|b| head(b, bytes_u32(n64))),
        codes: head(&cells.codes, bytes_u32(n64)),
        dir: head(&cells.dir, bytes_u32(cells.dir_len)),
        perm: head(&cells.perm, bytes_u32(n64)),
        counts: head(&cells.counts, bytes_u32(n64 + 1)),
    };
    let mut stats = BuildStats::default();
    let chunks = search.all_chunks(config.kind, &mut stats)?;
    stats.chunks = u32::try_from(chunks.len()).expect("chunk count fits");

    // 4. Global CSR offsets.
    let offsets = out_buf(ctx, "graph.offsets", bytes_u32(n64 + 1));
    let total: u64 = chunks.iter().map(|c| c.edges).sum();
    if total > u64::from(u32::MAX) {
        return Err(Error::TooLarge(format!("{total} edges: at most 2^32 - 1 per graph")));
    }
    let mut batch = Batch::new(ctx);
    batch.copy(
        head(&cells.counts, bytes_u32(n64 + 1)),
        head(&offsets, bytes_u32(n64 + 1)),
    );
    exclusive_scan(ctx, &mut batch, &head(&offsets, bytes_u32(n64 + 1)), n64 + 1);
    batch.submit();

    // 5. Sigma, weights, degrees.
    let sigma_buf = out_buf(ctx, "graph.sigma", 16);
    let knn = match config.kind {
        crate::graph::GraphKind::Knn { k } => Some(k.min(n - 1)),
        _ => None,
    };
    let scale = weights::sigma_sum(ctx, config.sigma, &chunks, (knn, n64), &sigma_buf);
    let degrees = out_buf(ctx, "graph.degrees", bytes_u32(n64));
    let inputs = weights::WeightInputs {
        offsets: &offsets,
        sigma: &sigma_buf,
        degrees: &degrees,
        scale,
        budget: options.budget,
        n: n64,
    };
    for c in &chunks {
        stats.weight_passes += weights::weigh_chunk(ctx, c, &inputs)?;
    }
    let sigma_sum = read_f32(ctx, head(&sigma_buf, 4))?[0];
    Ok(GpuGraph {
        ctx: ctx.clone(),
        n,
        layout,
        sorted: cells.sorted,
        perm: cells.perm,
        offsets,
        chunks,
        degrees,
        sigma: sigma_sum * scale,
        stats,
    })
}

/// The input coordinates, one buffer per axis.
fn upload(ctx: &GpuContext, cloud: &PointCloud) -> Vec<Slice> {
    let n64 = cloud.len() as u64;
    let mut inputs = Vec::with_capacity(3);
    for (a, name) in ["graph.input.x", "graph.input.y", "graph.input.z"].iter().enumerate() {
        let b = ctx
            .pool
            .get(&ctx.device, name, bytes_u32(n64), STORAGE, ctx.max_binding());
        let col: Vec<f32> = cloud.positions().iter().map(|p| p[a]).collect();
        if !col.is_empty() {
            ctx.queue.write_buffer(&b, 0, bytemuck::cast_slice(&col));
        }
        inputs.push(head(&b, bytes_u32(n64)));
    }
    inputs
}

fn empty_graph(ctx: &Arc<GpuContext>, layout: GridLayout) -> Result<GpuGraph> {
    let device = &ctx.device;
    let offsets = owned(device, "graph.offsets", 4);
    let mut batch = Batch::new(ctx);
    batch.clear(head(&offsets, 4));
    batch.submit();
    Ok(GpuGraph {
        ctx: ctx.clone(),
        n: 0,
        layout,
        sorted: ["graph.sorted.x", "graph.sorted.y", "graph.sorted.z"].map(|l| owned(device, l, 4)),
        perm: owned(device, "graph.perm", 4),
        offsets,
        chunks: Vec::new(),
        degrees: owned(device, "graph.degrees", 4),
        sigma: 0.0,
        stats: BuildStats::default(),
    })
}
