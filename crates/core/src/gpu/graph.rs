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
//! 5. `edge_length_sum` + `sum_partials` -> sigma; `edge_weights` -> W and degrees.
//!
//! The result stays on the GPU in cell order ([`GpuGraph`]); [`GpuGraph::read`] maps it
//! back to input order for tests and the CLI.

use super::buffers::{owned, Slice, STORAGE};
use super::context::GpuContext;
use super::dispatch::{grid, grid_per_item, run_until_done, Batch};
use super::readback::{read_f32, read_slices, read_u32};
use super::scan::exclusive_scan;
use super::sort::radix_sort;
use crate::error::{Error, Result};
use crate::graph::{Graph, GraphConfig, GraphKind, GridLayout, Sigma};
use crate::points::PointCloud;
use pcresample_shaders::consts::TILE;
use pcresample_shaders::layout::{
    EdgeParams, GridParams, ReduceParams, SearchParams, SEARCH_STATE_ROW_BYTES, STATE_HEADER_BYTES,
    WEIGHT_STATE_ROW_BYTES,
};
use std::sync::Arc;

/// Loop iterations one invocation may spend per pass. Lavapipe stops a SIMD group of 8
/// invocations after 65,535 loop iterations in total; 8 x (4,096 + the few hundred
/// uncharged iterations of setup and write-out) stays below that.
pub const SEARCH_BUDGET: u32 = 4096;

/// Tuning knobs of the GPU graph build (defaults suit every device; tests shrink them to
/// force multi-pass searches and many chunks on small clouds).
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
    build_graph_gpu_with(ctx, cloud, config, GpuGraphOptions::default())
}

/// [`build_graph_gpu`] with explicit options.
pub fn build_graph_gpu_with(
    ctx: &Arc<GpuContext>,
    cloud: &PointCloud,
    config: &GraphConfig,
    options: GpuGraphOptions,
) -> Result<GpuGraph> {
    config.validate()?;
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
    let device = &ctx.device;
    let pool = &ctx.pool;
    let pts = cloud.positions();

    // 1. Upload and bounding box.
    let mut inputs = Vec::with_capacity(3);
    for (a, name) in ["graph.input.x", "graph.input.y", "graph.input.z"].iter().enumerate() {
        let b = pool.get(device, name, bytes_u32(n64), STORAGE, cap);
        let col: Vec<f32> = pts.iter().map(|p| p[a]).collect();
        if !col.is_empty() {
            ctx.queue.write_buffer(&b, 0, bytemuck::cast_slice(&col));
        }
        inputs.push(head(&b, bytes_u32(n64)));
    }
    if n == 0 {
        return empty_graph(ctx, GridLayout::new([0.0; 3], [0.0; 3], 0));
    }
    let (lo, hi) = gpu_bbox(ctx, &inputs, n64)?;
    let layout = GridLayout::new(lo, hi, cloud.len());

    // 2. Grid hash: codes, stable sort, reorder, directory.
    let grid_params = GridParams {
        origin: [lo[0], lo[1], lo[2], layout.inv_h0],
        bits: [layout.bits[0], layout.bits[1], layout.bits[2], layout.total_bits()],
        order: [layout.order[0], layout.order[1], layout.order[2], 0],
        n,
        groups_x: grid_per_item(n64).0,
        dir_bits: layout.dir_bits,
        dir_shift: layout.dir_shift(),
    };
    let mut batch = Batch::new(ctx);
    let keys = head(
        &pool.get(device, "grid.keys", bytes_u32(n64), STORAGE, cap),
        bytes_u32(n64),
    );
    let vals = head(
        &pool.get(device, "grid.vals", bytes_u32(n64), STORAGE, cap),
        bytes_u32(n64),
    );
    batch.dispatch(
        "cell_keys",
        &grid_params,
        vec![
            (1, inputs[0].clone()),
            (2, inputs[1].clone()),
            (3, inputs[2].clone()),
            (4, keys.clone()),
            (5, vals.clone()),
        ],
        grid_per_item(n64),
    );
    let (skeys, svals) = radix_sort(ctx, &mut batch, keys, vals, n64, layout.total_bits());
    let perm = out_buf(ctx, "graph.perm", bytes_u32(n64));
    let codes = out_buf(ctx, "graph.codes", bytes_u32(n64));
    batch.copy(skeys, head(&codes, bytes_u32(n64)));
    batch.copy(svals, head(&perm, bytes_u32(n64)));
    let sorted = ["graph.sorted.x", "graph.sorted.y", "graph.sorted.z"].map(|l| out_buf(ctx, l, bytes_u32(n64)));
    batch.dispatch(
        "gather_points",
        &grid_params,
        vec![
            (1, inputs[0].clone()),
            (2, inputs[1].clone()),
            (3, inputs[2].clone()),
            (5, head(&perm, bytes_u32(n64))),
            (6, head(&sorted[0], bytes_u32(n64))),
            (7, head(&sorted[1], bytes_u32(n64))),
            (8, head(&sorted[2], bytes_u32(n64))),
        ],
        grid_per_item(n64),
    );
    let dir_len = (1u64 << layout.dir_bits) + 1;
    let dir = pool.get(device, "graph.dir", bytes_u32(dir_len), STORAGE, cap);
    batch.dispatch(
        "build_directory",
        &grid_params,
        vec![(4, head(&codes, bytes_u32(n64))), (9, head(&dir, bytes_u32(dir_len)))],
        grid_per_item(dir_len),
    );
    let counts = pool.get(device, "graph.counts", bytes_u32(n64 + 1), STORAGE, cap);
    batch.clear(head(&counts, bytes_u32(n64 + 1)));
    batch.submit();

    // 3. Search, chunk by chunk.
    let search = Search {
        ctx,
        n,
        layout,
        options,
        points: [
            head(&sorted[0], bytes_u32(n64)),
            head(&sorted[1], bytes_u32(n64)),
            head(&sorted[2], bytes_u32(n64)),
        ],
        codes: head(&codes, bytes_u32(n64)),
        dir: head(&dir, bytes_u32(dir_len)),
        perm: head(&perm, bytes_u32(n64)),
        counts: head(&counts, bytes_u32(n64 + 1)),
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
    batch.copy(head(&counts, bytes_u32(n64 + 1)), head(&offsets, bytes_u32(n64 + 1)));
    exclusive_scan(ctx, &mut batch, &head(&offsets, bytes_u32(n64 + 1)), n64 + 1);
    batch.submit();

    // 5. Sigma, weights, degrees.
    let sigma_buf = out_buf(ctx, "graph.sigma", 16);
    let scale = sigma_sum(ctx, config.sigma, &chunks, total, &sigma_buf);
    let degrees = out_buf(ctx, "graph.degrees", bytes_u32(n64));
    for c in &chunks {
        stats.weight_passes += weigh_chunk(ctx, c, &offsets, &sigma_buf, &degrees, scale, options, n64)?;
    }
    let sigma_sum = read_f32(ctx, head(&sigma_buf, 4))?[0];
    Ok(GpuGraph {
        ctx: ctx.clone(),
        n,
        layout,
        sorted,
        perm,
        offsets,
        chunks,
        degrees,
        sigma: sigma_sum * scale,
        stats,
    })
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

/// Reduces the box on the GPU and reads back (min, max).
fn gpu_bbox(ctx: &GpuContext, inputs: &[Slice], n: u64) -> Result<([f32; 3], [f32; 3])> {
    let cap = ctx.max_binding();
    let g0 = grid(n, u64::from(TILE));
    let groups = u64::from(g0.0) * u64::from(g0.1);
    let size = groups * 32;
    let a = head(&ctx.pool.get(&ctx.device, "bbox.partials.a", size, STORAGE, cap), size);
    let b = head(&ctx.pool.get(&ctx.device, "bbox.partials.b", size, STORAGE, cap), size);
    let mut batch = Batch::new(ctx);
    batch.dispatch(
        "bbox_points",
        &ReduceParams {
            n: u32::try_from(n).expect("fits"),
            groups_x: g0.0,
            ..Default::default()
        },
        vec![
            (1, inputs[0].clone()),
            (2, inputs[1].clone()),
            (3, inputs[2].clone()),
            (5, a.clone()),
        ],
        g0,
    );
    let (mut src, mut dst) = (a, b);
    let mut m = groups;
    while m > 1 {
        let g = grid(m, u64::from(TILE));
        batch.dispatch(
            "bbox_partials",
            &ReduceParams {
                n: u32::try_from(m).expect("fits"),
                groups_x: g.0,
                ..Default::default()
            },
            vec![(4, src.clone()), (5, dst.clone())],
            g,
        );
        std::mem::swap(&mut src, &mut dst);
        m = u64::from(g.0) * u64::from(g.1);
    }
    batch.submit();
    let v = read_f32(ctx, head(&src.buffer, 32))?;
    Ok(([v[0], v[1], v[2]], [v[4], v[5], v[6]]))
}

/// Everything a chunk's search binds.
struct Search<'a> {
    ctx: &'a Arc<GpuContext>,
    n: u32,
    layout: GridLayout,
    options: GpuGraphOptions,
    points: [Slice; 3],
    codes: Slice,
    dir: Slice,
    perm: Slice,
    counts: Slice,
}

impl Search<'_> {
    fn params(&self, k: u32, radius2: f32, row0: u32, rows: u32, start_level: u32, mode: u32) -> SearchParams {
        let l = &self.layout;
        SearchParams {
            origin: [l.origin[0], l.origin[1], l.origin[2], l.inv_h0],
            extra: [l.h0, l.coverage_eps, radius2, 0.0],
            bits: [l.bits[0], l.bits[1], l.bits[2], l.total_bits()],
            order: [l.order[0], l.order[1], l.order[2], 0],
            n: self.n,
            k,
            row0,
            rows,
            groups_x: grid_per_item(u64::from(rows)).0,
            budget: self.options.budget,
            dir_bits: l.dir_bits,
            dir_shift: l.dir_shift(),
            max_level: l.max_level(),
            start_level,
            mode,
            ..Default::default()
        }
    }

    fn common_bindings(&self, state: &Slice) -> Vec<(u32, Slice)> {
        vec![
            (1, self.points[0].clone()),
            (2, self.points[1].clone()),
            (3, self.points[2].clone()),
            (4, self.codes.clone()),
            (5, self.dir.clone()),
            (6, state.clone()),
        ]
    }

    /// Rows per chunk: a multiple of 64 (so chunk offsets into u32 arrays are 256-byte
    /// aligned) that keeps the list and the state within one binding.
    fn chunk_rows(&self, stride: u32) -> u32 {
        let cap = self.ctx.max_binding();
        let by_list = cap / (u64::from(stride.max(1)) * 8);
        let by_state = (cap - STATE_HEADER_BYTES - 32) / (SEARCH_STATE_ROW_BYTES + 8);
        let rows = by_list
            .min(by_state)
            .min(u64::from(self.options.max_chunk_rows))
            .min(u64::from(self.n).next_multiple_of(64));
        u32::try_from((rows / 64 * 64).max(64)).expect("fits")
    }

    fn all_chunks(&self, kind: GraphKind, stats: &mut BuildStats) -> Result<Vec<EdgeChunk>> {
        let (stride, radius2, start, capped) = match kind {
            GraphKind::Knn { k } => (k.min(self.n - 1), f32::MAX, self.layout.max_level(), true),
            GraphKind::Radius { radius, max } => {
                let level = self.layout.level_at_least(2.0 * radius);
                match max {
                    Some(m) => (m.min(self.n - 1), radius * radius, level, true),
                    None => (1, radius * radius, level, false),
                }
            }
        };
        let full_rows = matches!(kind, GraphKind::Knn { .. });
        let rows_per_chunk = if capped {
            self.chunk_rows(stride)
        } else {
            self.chunk_rows(1).min(1 << 20)
        };
        let mut chunks = Vec::new();
        let mut row0 = 0u32;
        while row0 < self.n {
            let rows = rows_per_chunk.min(self.n - row0);
            let chunk = if capped && stride == 0 {
                self.row_counts_zero(row0, rows)
            } else if capped {
                self.capped_chunk(stride, radius2, start, row0, rows, full_rows, stats)?
            } else {
                self.radius_chunk(radius2, start, row0, rows, stats)?
            };
            chunks.push(chunk);
            row0 += rows;
        }
        Ok(chunks)
    }

    fn row_counts_zero(&self, row0: u32, rows: u32) -> EdgeChunk {
        EdgeChunk {
            row0,
            rows,
            edges: 0,
            buffer: owned(&self.ctx.device, "graph.edges", 8),
        }
    }

    /// Search state of `rows` rows: their resume records, then two work lists.
    fn state(&self, rows: u32) -> Slice {
        let size = STATE_HEADER_BYTES + u64::from(rows) * SEARCH_STATE_ROW_BYTES + 2 * list_vec4s(rows) * 16;
        head(
            &self
                .ctx
                .pool
                .get(&self.ctx.device, "search.state", size, STORAGE, self.ctx.max_binding()),
            size,
        )
    }

    /// Runs `entry` over the chunk in passes until no row is unfinished; after the first,
    /// a pass serves only the rows the previous one left unfinished (a work list).
    fn run_passes(
        &self,
        entry: &'static str,
        params: &SearchParams,
        bindings: Vec<(u32, Slice)>,
        state: &Slice,
        stats: &mut BuildStats,
    ) -> Result<()> {
        let chunk_rows = params.rows;
        let lists = [
            2 * u64::from(chunk_rows),
            2 * u64::from(chunk_rows) + list_vec4s(chunk_rows),
        ]
        .map(|v| u32::try_from(v).expect("state fits a binding"));
        let mut p = *params;
        p.list_mode = 0;
        p.list_out = lists[0];
        let mut first = true;
        loop {
            let mut batch = Batch::new(self.ctx);
            if first {
                batch.clear(state.clone());
            } else {
                batch.clear(head(&state.buffer, 4));
            }
            p.groups_x = grid_per_item(u64::from(p.rows)).0;
            batch.dispatch(entry, &p, bindings.clone(), grid_per_item(u64::from(p.rows)));
            batch.submit();
            stats.search_passes += 1;
            first = false;
            let unfinished = read_u32(self.ctx, head(&state.buffer, 4))?[0];
            if unfinished == 0 {
                return Ok(());
            }
            log::debug!(
                "{entry}: {unfinished} rows of chunk at {} continue in another pass",
                params.row0
            );
            p.list_mode = 1;
            p.rows = unfinished;
            p.list_in = p.list_out;
            p.list_out = if p.list_in == lists[0] { lists[1] } else { lists[0] };
        }
    }

    fn copy_counts(&self, state: &Slice, row0: u32, rows: u32) {
        let mut batch = Batch::new(self.ctx);
        let p = EdgeParams {
            row0,
            rows,
            groups_x: grid_per_item(u64::from(rows)).0,
            ..Default::default()
        };
        batch.dispatch(
            "row_counts",
            &p,
            vec![(1, state.clone()), (2, self.counts.clone())],
            grid_per_item(u64::from(rows)),
        );
        batch.submit();
    }

    /// Local exclusive offsets of the chunk's rows (rows + 1 entries) and their total.
    fn local_offsets(&self, row0: u32, rows: u32) -> Result<(Slice, u64)> {
        let len = u64::from(rows) + 1;
        let loff = head(
            &self.ctx.pool.get(
                &self.ctx.device,
                "graph.local_offsets",
                bytes_u32(len),
                STORAGE,
                self.ctx.max_binding(),
            ),
            bytes_u32(len),
        );
        let mut batch = Batch::new(self.ctx);
        batch.clear(loff.clone());
        batch.copy(
            Slice::range(
                &self.counts.buffer,
                bytes_u32(u64::from(row0)),
                bytes_u32(u64::from(rows)),
            ),
            Slice::range(&loff.buffer, 0, bytes_u32(u64::from(rows))),
        );
        exclusive_scan(self.ctx, &mut batch, &loff, len);
        batch.submit();
        let total = read_u32(self.ctx, Slice::range(&loff.buffer, bytes_u32(u64::from(rows)), 4))?[0];
        Ok((loff, u64::from(total)))
    }

    fn edge_buffer(&self, row0: u32, edges: u64) -> Result<Arc<wgpu::Buffer>> {
        let bytes = edges * 8;
        if bytes > self.ctx.max_binding() {
            return Err(Error::TooLarge(format!(
                "a chunk of the radius graph has {edges} edges, more than one GPU binding holds \
                 ({} MiB); use a smaller radius or cap it (radius:T,MAX)",
                self.ctx.max_binding() >> 20
            )));
        }
        Ok(out_buf(self.ctx, &format!("graph.edges.{row0}"), bytes))
    }

    #[allow(
        clippy::too_many_arguments,
        reason = "one call site; the arguments are the chunk's geometry"
    )]
    fn capped_chunk(
        &self,
        stride: u32,
        radius2: f32,
        start: u32,
        row0: u32,
        rows: u32,
        full_rows: bool,
        stats: &mut BuildStats,
    ) -> Result<EdgeChunk> {
        let list_bytes = u64::from(rows) * u64::from(stride) * 8;
        let list = if full_rows {
            out_buf(self.ctx, &format!("graph.edges.{row0}"), list_bytes)
        } else {
            self.ctx.pool.get(
                &self.ctx.device,
                "search.list",
                list_bytes,
                STORAGE,
                self.ctx.max_binding(),
            )
        };
        let state = self.state(rows);
        let params = self.params(stride, radius2, row0, rows, start, 0);
        let mut bindings = self.common_bindings(&state);
        bindings.push((7, self.perm.clone()));
        bindings.push((8, head(&list, list_bytes)));
        self.run_passes("knn_search", &params, bindings, &state, stats)?;
        self.copy_counts(&state, row0, rows);
        if full_rows {
            return Ok(EdgeChunk {
                row0,
                rows,
                edges: u64::from(rows) * u64::from(stride),
                buffer: list,
            });
        }
        let (loff, edges) = self.local_offsets(row0, rows)?;
        let buffer = self.edge_buffer(row0, edges)?;
        let mut batch = Batch::new(self.ctx);
        let p = EdgeParams {
            row0: 0,
            rows,
            groups_x: grid_per_item(u64::from(rows)).0,
            stride,
            ..Default::default()
        };
        batch.dispatch(
            "compact_rows",
            &p,
            vec![
                (3, loff),
                (4, head(&list, list_bytes)),
                (5, head(&buffer, (edges * 8).max(8))),
            ],
            grid_per_item(u64::from(rows)),
        );
        batch.submit();
        Ok(EdgeChunk {
            row0,
            rows,
            edges,
            buffer,
        })
    }

    fn radius_chunk(
        &self,
        radius2: f32,
        level: u32,
        row0: u32,
        rows: u32,
        stats: &mut BuildStats,
    ) -> Result<EdgeChunk> {
        let state = self.state(rows);
        let dummy = owned(&self.ctx.device, "graph.edges", 8);
        let count = self.params(0, radius2, row0, rows, level, 0);
        let mut bindings = self.common_bindings(&state);
        bindings.push((7, self.counts.clone()));
        bindings.push((8, head(&dummy, 8)));
        self.run_passes("radius_search", &count, bindings, &state, stats)?;
        self.copy_counts(&state, row0, rows);
        let (loff, edges) = self.local_offsets(row0, rows)?;
        let buffer = self.edge_buffer(row0, edges)?;
        let fill = self.params(0, radius2, row0, rows, level, 1);
        let mut bindings = self.common_bindings(&state);
        bindings.push((7, loff));
        bindings.push((8, head(&buffer, (edges * 8).max(8))));
        self.run_passes("radius_search", &fill, bindings, &state, stats)?;
        Ok(EdgeChunk {
            row0,
            rows,
            edges,
            buffer,
        })
    }
}

/// Records and runs the sigma reduction into `out[0]`; returns the scale (sigma =
/// out[0] * scale).
fn sigma_sum(ctx: &GpuContext, sigma: Sigma, chunks: &[EdgeChunk], total: u64, out: &Arc<wgpu::Buffer>) -> f32 {
    match sigma {
        Sigma::Fixed(v) => {
            ctx.queue.write_buffer(out, 0, bytemuck::bytes_of(&v));
            return 1.0;
        }
        Sigma::Auto if total == 0 => {
            ctx.queue.write_buffer(out, 0, bytemuck::bytes_of(&0f32));
            return 1.0;
        }
        Sigma::Auto => {}
    }
    let cap = ctx.max_binding();
    let groups: u64 = chunks
        .iter()
        .filter(|c| c.edges > 0)
        .map(|c| {
            let g = grid(c.edges, u64::from(TILE));
            u64::from(g.0) * u64::from(g.1)
        })
        .sum();
    let a = head(
        &ctx.pool.get(&ctx.device, "sigma.partials.a", groups * 4, STORAGE, cap),
        groups * 4,
    );
    let b = head(
        &ctx.pool.get(&ctx.device, "sigma.partials.b", groups * 4, STORAGE, cap),
        groups * 4,
    );
    let mut batch = Batch::new(ctx);
    let mut base = 0u64;
    for c in chunks.iter().filter(|c| c.edges > 0) {
        let g = grid(c.edges, u64::from(TILE));
        let p = EdgeParams {
            edges: u32::try_from(c.edges).expect("chunk edges fit u32"),
            groups_x: g.0,
            out_base: u32::try_from(base).expect("fits"),
            ..Default::default()
        };
        batch.dispatch(
            "edge_length_sum",
            &p,
            vec![(5, head(&c.buffer, c.edges * 8)), (7, a.clone())],
            g,
        );
        base += u64::from(g.0) * u64::from(g.1);
    }
    let (mut src, mut dst) = (a, b);
    let mut m = base;
    while m > 1 {
        let g = grid(m, u64::from(TILE));
        let p = EdgeParams {
            edges: u32::try_from(m).expect("fits"),
            groups_x: g.0,
            ..Default::default()
        };
        batch.dispatch("sum_partials", &p, vec![(6, src.clone()), (7, dst.clone())], g);
        std::mem::swap(&mut src, &mut dst);
        m = u64::from(g.0) * u64::from(g.1);
    }
    batch.copy(head(&src.buffer, 4), head(out, 4));
    batch.submit();
    #[allow(
        clippy::cast_possible_truncation,
        reason = "1 / edge count in f32, as the kernel uses it"
    )]
    let scale = (1.0 / total as f64) as f32;
    scale
}

#[allow(clippy::too_many_arguments, reason = "one call site")]
fn weigh_chunk(
    ctx: &GpuContext,
    c: &EdgeChunk,
    offsets: &Arc<wgpu::Buffer>,
    sigma: &Arc<wgpu::Buffer>,
    degrees: &Arc<wgpu::Buffer>,
    scale: f32,
    options: GpuGraphOptions,
    n: u64,
) -> Result<u32> {
    let size = STATE_HEADER_BYTES + u64::from(c.rows) * WEIGHT_STATE_ROW_BYTES;
    let state = head(
        &ctx.pool
            .get(&ctx.device, "weights.state", size, STORAGE, ctx.max_binding()),
        size,
    );
    let p = EdgeParams {
        row0: c.row0,
        rows: c.rows,
        groups_x: grid_per_item(u64::from(c.rows)).0,
        budget: options.budget,
        sigma_scale: scale,
        ..Default::default()
    };
    let bindings = vec![
        (3, head(offsets, bytes_u32(n + 1))),
        (5, head(&c.buffer, (c.edges * 8).max(8))),
        (6, head(sigma, 4)),
        (8, head(degrees, bytes_u32(n))),
        (9, state.clone()),
    ];
    run_until_done(ctx, "edge_weights", &p, &bindings, &state, c.rows)
}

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
