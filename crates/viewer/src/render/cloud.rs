//! A cloud's GPU buffers for the renderer: positions, scores, flags and RGB (one bind
//! group), and three order buffers (graph sample, uniform sample, level-of-detail order),
//! each a list of point indices drawn as a prefix. Buffers are uploaded once per load or
//! recompute; drawing never touches the CPU copies.

use super::PointRenderer;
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
    buffer: wgpu::Buffer,
    group: wgpu::BindGroup,
    len: u32,
}

/// The GPU copy of one cloud.
pub struct CloudBuffers {
    /// Points.
    pub len: u32,
    positions: wgpu::Buffer,
    scores: wgpu::Buffer,
    flags: wgpu::Buffer,
    rgb: wgpu::Buffer,
    pub(crate) group: wgpu::BindGroup,
    orders: [Order; 3],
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

fn slot_index(slot: OrderSlot) -> usize {
    match slot {
        OrderSlot::Graph => 0,
        OrderSlot::Uniform => 1,
        OrderSlot::Lod => 2,
    }
}

impl CloudBuffers {
    /// Uploads positions (and RGB, packed RGBA8, when given); scores start at zero, flags
    /// empty, orders empty.
    pub fn new(renderer: &PointRenderer, device: &wgpu::Device, positions: &[[f32; 3]], rgb: Option<&[u32]>) -> Self {
        let n = positions.len();
        let len = u32::try_from(n).unwrap_or(u32::MAX);
        let positions = storage(device, "cloud.positions", bytemuck::cast_slice(positions));
        let zeros = vec![0u32; n];
        let scores = storage(device, "cloud.scores", bytemuck::cast_slice(&zeros));
        let flags = storage(device, "cloud.flags", bytemuck::cast_slice(&zeros));
        let grey = vec![0xffb0_b0b0u32; n];
        let rgb = storage(device, "cloud.rgb", bytemuck::cast_slice(rgb.unwrap_or(&grey)));
        let group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("cloud"),
            layout: &renderer.cloud_layout,
            entries: &[
                wgpu::BindGroupEntry {
                    binding: 0,
                    resource: positions.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 1,
                    resource: scores.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 2,
                    resource: flags.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 3,
                    resource: rgb.as_entire_binding(),
                },
            ],
        });
        let orders = ["cloud.order.graph", "cloud.order.uniform", "cloud.order.lod"]
            .map(|label| Self::make_order(renderer, device, label, &[]));
        Self {
            len,
            positions,
            scores,
            flags,
            rgb,
            group,
            orders,
        }
    }

    fn make_order(renderer: &PointRenderer, device: &wgpu::Device, label: &str, indices: &[u32]) -> Order {
        let buffer = storage(device, label, bytemuck::cast_slice(indices));
        let group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some(label),
            layout: &renderer.order_layout,
            entries: &[wgpu::BindGroupEntry {
                binding: 0,
                resource: buffer.as_entire_binding(),
            }],
        });
        Order {
            buffer,
            group,
            len: u32::try_from(indices.len()).unwrap_or(u32::MAX),
        }
    }

    /// Writes every point's score (length N).
    pub fn set_scores(&self, queue: &wgpu::Queue, scores: &[f32]) {
        if scores.len() == self.len as usize && !scores.is_empty() {
            queue.write_buffer(&self.scores, 0, bytemuck::cast_slice(scores));
        }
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

    /// Replaces an order buffer (indices below N); reuses the buffer when it is big enough.
    pub fn set_order(
        &mut self,
        renderer: &PointRenderer,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        slot: OrderSlot,
        indices: &[u32],
    ) {
        let k = slot_index(slot);
        let bytes = (indices.len() * 4) as u64;
        if bytes > self.orders[k].buffer.size() {
            self.orders[k] = Self::make_order(renderer, device, "cloud.order", indices);
        } else {
            if !indices.is_empty() {
                queue.write_buffer(&self.orders[k].buffer, 0, bytemuck::cast_slice(indices));
            }
            self.orders[k].len = u32::try_from(indices.len()).unwrap_or(u32::MAX);
        }
    }

    /// Length of an order buffer.
    pub fn order_len(&self, slot: OrderSlot) -> u32 {
        self.orders[slot_index(slot)].len
    }

    pub(crate) fn order_group(&self, slot: OrderSlot) -> &wgpu::BindGroup {
        &self.orders[slot_index(slot)].group
    }

    /// Bytes held on the GPU.
    pub fn gpu_bytes(&self) -> u64 {
        [&self.positions, &self.scores, &self.flags, &self.rgb]
            .iter()
            .map(|b| b.size())
            .chain(self.orders.iter().map(|o| o.buffer.size()))
            .sum()
    }
}
