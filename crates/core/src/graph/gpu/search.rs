//! The neighbour search of one chunk of rows after another: `knn_search` or
//! `radius_search` (knn_search.wgsl, radius_search.wgsl) in passes until no row is
//! unfinished, then the rows' edge lists (`row_counts`, `compact_rows` of graph_weights.wgsl).

use super::{bytes_u32, head, list_vec4s, out_buf, BuildStats, EdgeChunk, GpuGraphOptions};
use crate::error::{Error, Result};
use crate::gpu::buffers::{owned, Slice, STORAGE};
use crate::gpu::context::GpuContext;
use crate::gpu::dispatch::{grid_per_item, Batch};
use crate::gpu::readback::read_u32;
use crate::gpu::scan::exclusive_scan;
use crate::graph::{GraphKind, GridLayout};
use pcresample_shaders::bind::{graph_weights, knn_search, radius_search};
use pcresample_shaders::consts::{RADIUS_COUNT, RADIUS_FILL, ROWS_ALL, ROWS_LISTED};
use pcresample_shaders::layout::{EdgeParams, SearchParams, SEARCH_STATE_ROW_BYTES, STATE_HEADER_BYTES};
use pcresample_shaders::Kernel;
use std::sync::Arc;

/// Everything a chunk's search binds.
/// What every chunk of a capped search shares: the row stride (k or the cap), the squared
/// radius (f32::MAX for kNN), the level the search starts at, and whether every row is full
/// (kNN: no compaction).
#[derive(Clone, Copy)]
struct CappedQuery {
    stride: u32,
    radius2: f32,
    start: u32,
    full_rows: bool,
}

pub(super) struct Search<'a> {
    pub(super) ctx: &'a Arc<GpuContext>,
    pub(super) n: u32,
    pub(super) layout: GridLayout,
    pub(super) options: GpuGraphOptions,
    pub(super) points: [Slice; 3],
    pub(super) codes: Slice,
    pub(super) dir: Slice,
    pub(super) perm: Slice,
    pub(super) counts: Slice,
}

impl Search<'_> {
    /// The fields both searches read; each search sets its own on top (knn: `k`,
    /// `start_level`; radius: `block_level`, `mode`).
    fn params(&self, radius2: f32, row0: u32, rows: u32) -> SearchParams {
        let l = &self.layout;
        SearchParams {
            origin: [l.origin[0], l.origin[1], l.origin[2], l.inv_h0],
            extra: [l.h0, l.coverage_eps, radius2, 0.0],
            bits: [l.bits[0], l.bits[1], l.bits[2], l.total_bits()],
            order: [l.order[0], l.order[1], l.order[2], 0],
            n: self.n,
            row0,
            rows,
            groups_x: grid_per_item(u64::from(rows)).0,
            budget: self.options.budget,
            dir_bits: l.dir_bits,
            dir_shift: l.dir_shift(),
            max_level: l.max_level(),
            ..Default::default()
        }
    }

    /// The bindings search_common.wgsl declares for both searches (the same slots in
    /// `bind::knn_search` and `bind::radius_search`).
    fn common_bindings(&self, state: &Slice) -> Vec<(u32, Slice)> {
        vec![
            (knn_search::XS, self.points[0].clone()),
            (knn_search::YS, self.points[1].clone()),
            (knn_search::ZS, self.points[2].clone()),
            (knn_search::CODES, self.codes.clone()),
            (knn_search::DIR, self.dir.clone()),
            (knn_search::STATE, state.clone()),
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

    pub(super) fn all_chunks(&self, kind: GraphKind, stats: &mut BuildStats) -> Result<Vec<EdgeChunk>> {
        let (stride, radius2, start, capped) = match kind {
            GraphKind::Auto => {
                return Err(crate::error::invalid("graph", kind, "resolved before the search"));
            }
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
                let q = CappedQuery {
                    stride,
                    radius2,
                    start,
                    full_rows,
                };
                self.capped_chunk(&q, row0, rows, stats)?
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
        entry: Kernel,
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
        p.list_mode = ROWS_ALL;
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
            p.list_mode = ROWS_LISTED;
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
            Kernel::RowCounts,
            &p,
            vec![
                (graph_weights::SEARCH_STATE, state.clone()),
                (graph_weights::COUNTS, self.counts.clone()),
            ],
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

    /// The rows row0..row0 + rows of a capped search (kNN, or a radius graph with a cap).
    fn capped_chunk(&self, q: &CappedQuery, row0: u32, rows: u32, stats: &mut BuildStats) -> Result<EdgeChunk> {
        let CappedQuery {
            stride,
            radius2,
            start,
            full_rows,
        } = *q;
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
        let params = SearchParams {
            k: stride,
            start_level: start,
            ..self.params(radius2, row0, rows)
        };
        let mut bindings = self.common_bindings(&state);
        bindings.push((knn_search::PERM, self.perm.clone()));
        bindings.push((knn_search::EDGES, head(&list, list_bytes)));
        self.run_passes(Kernel::KnnSearch, &params, bindings, &state, stats)?;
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
            Kernel::CompactRows,
            &p,
            vec![
                (graph_weights::OFFSETS, loff),
                (graph_weights::LIST, head(&list, list_bytes)),
                (graph_weights::EDGES, head(&buffer, (edges * 8).max(8))),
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
        let count = SearchParams {
            block_level: level,
            mode: RADIUS_COUNT,
            ..self.params(radius2, row0, rows)
        };
        let mut bindings = self.common_bindings(&state);
        bindings.push((radius_search::OFFSETS, self.counts.clone()));
        bindings.push((radius_search::EDGES, head(&dummy, 8)));
        self.run_passes(Kernel::RadiusSearch, &count, bindings, &state, stats)?;
        self.copy_counts(&state, row0, rows);
        let (loff, edges) = self.local_offsets(row0, rows)?;
        let buffer = self.edge_buffer(row0, edges)?;
        let fill = SearchParams {
            mode: RADIUS_FILL,
            ..count
        };
        let mut bindings = self.common_bindings(&state);
        bindings.push((radius_search::OFFSETS, loff));
        bindings.push((radius_search::EDGES, head(&buffer, (edges * 8).max(8))));
        self.run_passes(Kernel::RadiusSearch, &fill, bindings, &state, stats)?;
        Ok(EdgeChunk {
            row0,
            rows,
            edges,
            buffer,
        })
    }
}
