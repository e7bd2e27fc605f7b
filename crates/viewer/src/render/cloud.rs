//! A cloud's GPU buffers for the renderer: positions, scores, flags and RGB (one bind
//! group), and three order buffers (graph sample, uniform sample, level-of-detail order),
//! each a list of point indices drawn as a prefix. Positions and RGB are uploaded once per
//! load. After a recompute on the same device the renderer binds core's own buffers (the
//! scores and the samples' indices, [`CloudBuffers::bind_scores`], [`CloudBuffers::bind_order`])
//! and the flags are set on the GPU; the upload setters serve the CPU path. Drawing never
//! touches the CPU copies.

use super::PointRenderer;
use pcresample_core::gpu::buffers::Slice;
use pcresample_core::pipeline::OnGpu;
use pcresample_core::sample::mark_on_gpu;
use pcresample_core::GpuContext;
use std::sync::Arc;
use wgpu::util::DeviceExt as _;

/// Flag bit: in the graph-based sample.
pub const FLAG_GRAPH: u32 = 1;
/// Flag bit: in the uniform sample of the same M.
pub const FLAG_UNIFORM: u32 = 2;
/// Bits 8..15 hold the filter-bank band + 1 (0: no band).
pub const FLAG_BAND_SHIFT: u32 = 8;

/// Which order buffer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OrderSlot {
    /// The graph-based sample's indices.
    Graph,
    /// The uniform sample's indices.
    Uniform,
    /// The progressive level-of-detail order.
    Lod,
}

struct Order {
    /// The indices (a buffer of its own, or core's, from `offset`).
    buffer: Arc<wgpu::Buffer>,
    /// Whether `buffer` is the renderer's own (rewritten in place by uploads).
    own: bool,
    group: wgpu::BindGroup,
    len: u32,
}

/// The GPU copy of one cloud.
pub struct CloudBuffers {
    /// Points.
    pub len: u32,
    positions: wgpu::Buffer,
    /// The renderer's own scores (CPU path).
    own_scores: Arc<wgpu::Buffer>,
    /// What is bound: `own_scores` or core's buffer.
    scores: Arc<wgpu::Buffer>,
    flags: Arc<wgpu::Buffer>,
    rgb: wgpu::Buffer,
    pub(crate) group: wgpu::BindGroup,
    orders: [Order; 3],
    /// What [`super::Selection::Ranges`] draws: ranges of points (a streaming pool's
    /// resident nodes), each one draw.
    pub ranges: Vec<std::ops::Range<u32>>,
}

fn storage(device: &wgpu::Device, label: &str, bytes: &[u8]) -> wgpu::Buffer {
    // Never empty: a binding needs at least 4 bytes.
    let zero = [0u8; 4];
    device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
        label: Some(label),
        contents: if bytes.is_empty() { &zero } else { bytes },
        usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST,
    })
}

fn cloud_group(
    renderer: &PointRenderer,
    device: &wgpu::Device,
    [positions, scores, flags, rgb]: [&wgpu::Buffer; 4],
) -> wgpu::BindGroup {
    let entries: Vec<wgpu::BindGroupEntry<'_>> = [positions, scores, flags, rgb]
        .iter()
        .zip(0..)
        .map(|(b, binding)| wgpu::BindGroupEntry {
            binding,
            resource: b.as_entire_binding(),
        })
        .collect();
    device.create_bind_group(&wgpu::BindGroupDescriptor {
        label: Some("cloud"),
        layout: &renderer.cloud_layout,
        entries: &entries,
    })
}

fn slot_index(slot: OrderSlot) -> usize {
    match slot {
        OrderSlot::Graph => 0,
        OrderSlot::Uniform => 1,
        OrderSlot::Lod => 2,
    }
}

impl CloudBuffers {
    /// Buffers for `n` points, all zero (a streaming pool, filled by
    /// [`CloudBuffers::write_points`]); orders empty, no range drawn.
    pub fn with_capacity(renderer: &PointRenderer, device: &wgpu::Device, n: u32) -> Self {
        let zeroed = |label: &str, bytes: u64| {
            device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                size: bytes.max(4),
                usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            })
        };
        let k = u64::from(n);
        let positions = zeroed("pool.positions", 12 * k);
        let scores = Arc::new(zeroed("pool.scores", 4 * k));
        let flags = Arc::new(zeroed("pool.flags", 4 * k));
        let rgb = zeroed("pool.rgb", 4 * k);
        Self::assemble(renderer, device, n, [positions, rgb], [scores, flags])
    }

    /// The bind group and empty orders around `len` points' buffers.
    fn assemble(
        renderer: &PointRenderer,
        device: &wgpu::Device,
        len: u32,
        [positions, rgb]: [wgpu::Buffer; 2],
        [scores, flags]: [Arc<wgpu::Buffer>; 2],
    ) -> Self {
        let group = cloud_group(renderer, device, [&positions, &scores, &flags, &rgb]);
        let orders = ["cloud.order.graph", "cloud.order.uniform", "cloud.order.lod"].map(|label| {
            let buffer = Arc::new(storage(device, label, &[]));
            Self::make_order(renderer, device, buffer, true, 0, 0)
        });
        Self {
            len,
            positions,
            own_scores: scores.clone(),
            scores,
            flags,
            rgb,
            group,
            orders,
            ranges: Vec::new(),
        }
    }

    /// Uploads positions (and RGB, packed RGBA8, when given); scores start at zero, flags
    /// empty, orders empty.
    pub fn new(renderer: &PointRenderer, device: &wgpu::Device, positions: &[[f32; 3]], rgb: Option<&[u32]>) -> Self {
        let n = positions.len();
        let len = u32::try_from(n).unwrap_or(u32::MAX);
        let positions = storage(device, "cloud.positions", bytemuck::cast_slice(positions));
        let zeros = vec![0u32; n];
        let scores = Arc::new(storage(device, "cloud.scores", bytemuck::cast_slice(&zeros)));
        let flags = Arc::new(storage(device, "cloud.flags", bytemuck::cast_slice(&zeros)));
        let grey = vec![0xffb0_b0b0u32; n];
        let rgb = storage(device, "cloud.rgb", bytemuck::cast_slice(rgb.unwrap_or(&grey)));
        Self::assemble(renderer, device, len, [positions, rgb], [scores, flags])
    }

    /// An order over `len` u32 of `buffer` from byte `offset`.
    fn make_order(
        renderer: &PointRenderer,
        device: &wgpu::Device,
        buffer: Arc<wgpu::Buffer>,
        own: bool,
        offset: u64,
        len: u32,
    ) -> Order {
        let size = wgpu::BufferSize::new((u64::from(len) * 4).max(4));
        let group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("cloud.order"),
            layout: &renderer.order_layout,
            entries: &[wgpu::BindGroupEntry {
                binding: 0,
                resource: wgpu::BindingResource::Buffer(wgpu::BufferBinding {
                    buffer: &buffer,
                    offset,
                    size,
                }),
            }],
        });
        Order {
            buffer,
            own,
            group,
            len,
        }
    }

    /// Binds core's score buffer (N f32 in input order, on this device) instead of
    /// uploading the scores.
    pub fn bind_scores(&mut self, renderer: &PointRenderer, device: &wgpu::Device, scores: Arc<wgpu::Buffer>) {
        if scores.size() < u64::from(self.len) * 4 {
            log::error!(
                "a score buffer of {} bytes for {} points: not bound",
                scores.size(),
                self.len
            );
            return;
        }
        self.scores = scores;
        self.group = cloud_group(
            renderer,
            device,
            [&self.positions, &self.scores, &self.flags, &self.rgb],
        );
    }

    /// Binds `len` point indices of core's `indices` (on this device) as the order `slot`
    /// instead of uploading them.
    pub fn bind_order(
        &mut self,
        renderer: &PointRenderer,
        device: &wgpu::Device,
        slot: OrderSlot,
        indices: &Slice,
        len: u32,
    ) {
        let len = len.min(u32::try_from(indices.size / 4).unwrap_or(u32::MAX));
        let k = slot_index(slot);
        self.orders[k] = Self::make_order(renderer, device, indices.buffer.clone(), false, indices.offset, len);
    }

    /// The flags (N u32), for marking samples on the GPU.
    pub fn flags_slice(&self) -> Slice {
        Slice::head(&self.flags, (u64::from(self.len) * 4).max(4))
    }

    /// Shows a recompute that ran on this device: binds core's scores and the sample's
    /// `m` indices, clears the flags and marks the sample's on the GPU; the uniform sample
    /// and the LOD order are emptied until [`Self::show_extras_from_gpu`].
    pub fn show_from_gpu(
        &mut self,
        renderer: &PointRenderer,
        ctx: &Arc<GpuContext>,
        on_gpu: &OnGpu,
        m: u32,
    ) -> pcresample_core::Result<()> {
        let (device, queue) = (&ctx.device, &ctx.queue);
        self.bind_scores(renderer, device, on_gpu.scores.clone());
        self.bind_order(renderer, device, OrderSlot::Graph, &on_gpu.indices, m);
        self.set_order(renderer, device, queue, OrderSlot::Uniform, &[]);
        self.set_order(renderer, device, queue, OrderSlot::Lod, &[]);
        let mut enc = device.create_command_encoder(&Default::default());
        enc.clear_buffer(&self.flags, 0, None);
        queue.submit([enc.finish()]);
        mark_on_gpu(ctx, &self.flags_slice(), &on_gpu.indices, m, FLAG_GRAPH)
    }

    /// Shows the extras of a recompute on this device: binds the uniform sample's and the
    /// LOD order's indices (with their lengths) and marks the uniform sample's flags.
    pub fn show_extras_from_gpu(
        &mut self,
        renderer: &PointRenderer,
        ctx: &Arc<GpuContext>,
        (uniform, uniform_len): (&Slice, u32),
        (lod, lod_len): (&Slice, u32),
    ) -> pcresample_core::Result<()> {
        self.bind_order(renderer, &ctx.device, OrderSlot::Uniform, uniform, uniform_len);
        self.bind_order(renderer, &ctx.device, OrderSlot::Lod, lod, lod_len);
        mark_on_gpu(ctx, &self.flags_slice(), uniform, uniform_len, FLAG_UNIFORM)
    }

    /// Writes every point's score (length N) into the renderer's own buffer and binds it.
    pub fn set_scores(&mut self, renderer: &PointRenderer, device: &wgpu::Device, queue: &wgpu::Queue, scores: &[f32]) {
        if scores.len() == self.len as usize && !scores.is_empty() {
            queue.write_buffer(&self.own_scores, 0, bytemuck::cast_slice(scores));
        }
        if !Arc::ptr_eq(&self.scores, &self.own_scores) {
            self.bind_scores(renderer, device, self.own_scores.clone());
        }
    }

    /// Writes the points `start..start + positions.len()` (positions, scores, packed RGBA8
    /// colours, one each; flags cleared): a streaming pool's node. Ignored past the end.
    pub fn write_points(&self, queue: &wgpu::Queue, start: u32, positions: &[[f32; 3]], scores: &[f32], rgb: &[u32]) {
        let n = positions.len();
        if n == 0 || scores.len() != n || rgb.len() != n || u64::from(start) + n as u64 > u64::from(self.len) {
            return;
        }
        let at = u64::from(start);
        queue.write_buffer(&self.positions, at * 12, bytemuck::cast_slice(positions));
        queue.write_buffer(&self.own_scores, at * 4, bytemuck::cast_slice(scores));
        queue.write_buffer(&self.rgb, at * 4, bytemuck::cast_slice(rgb));
        queue.write_buffer(&self.flags, at * 4, bytemuck::cast_slice(&vec![0u32; n]));
    }

    /// Writes every point's flags (length N).
    pub fn set_flags(&self, queue: &wgpu::Queue, flags: &[u32]) {
        if flags.len() == self.len as usize && !flags.is_empty() {
            queue.write_buffer(&self.flags, 0, bytemuck::cast_slice(flags));
        }
    }

    /// Writes every point's packed RGBA8 colour (length N).
    pub fn set_rgb(&self, queue: &wgpu::Queue, rgb: &[u32]) {
        if rgb.len() == self.len as usize && !rgb.is_empty() {
            queue.write_buffer(&self.rgb, 0, bytemuck::cast_slice(rgb));
        }
    }

    /// Uploads an order (indices below N) into the renderer's own buffer for `slot`,
    /// reusing it when it is big enough.
    pub fn set_order(
        &mut self,
        renderer: &PointRenderer,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        slot: OrderSlot,
        indices: &[u32],
    ) {
        let k = slot_index(slot);
        let len = u32::try_from(indices.len()).unwrap_or(u32::MAX);
        let bytes = (indices.len() * 4) as u64;
        let old = &self.orders[k];
        if old.own && bytes <= old.buffer.size() {
            if !indices.is_empty() {
                queue.write_buffer(&old.buffer, 0, bytemuck::cast_slice(indices));
            }
            let buffer = old.buffer.clone();
            self.orders[k] = Self::make_order(renderer, device, buffer, true, 0, len);
        } else {
            let buffer = Arc::new(storage(device, "cloud.order", bytemuck::cast_slice(indices)));
            self.orders[k] = Self::make_order(renderer, device, buffer, true, 0, len);
        }
    }

    /// Length of an order buffer.
    pub fn order_len(&self, slot: OrderSlot) -> u32 {
        self.orders[slot_index(slot)].len
    }

    pub(crate) fn order_group(&self, slot: OrderSlot) -> &wgpu::BindGroup {
        &self.orders[slot_index(slot)].group
    }

    /// Bytes of the renderer's own buffers on the GPU (core's bound buffers not counted).
    pub fn gpu_bytes(&self) -> u64 {
        [&self.positions, &*self.own_scores, &*self.flags, &self.rgb]
            .iter()
            .map(|b| b.size())
            .chain(self.orders.iter().filter(|o| o.own).map(|o| o.buffer.size()))
            .sum()
    }
}
