//! Buffers: a pool of scratch buffers that only grow (to the next power of two, within the
//! binding limit) and are handed out again only when no result still holds them, plus
//! [`Slice`], a bindable range of a buffer.

use std::collections::HashMap;
use std::sync::{Arc, Mutex};

/// A range of a buffer, as bound to a kernel.
#[derive(Debug, Clone)]
pub struct Slice {
    /// The buffer.
    pub buffer: Arc<wgpu::Buffer>,
    /// Byte offset (a multiple of 256 when bound as storage).
    pub offset: u64,
    /// Byte size (> 0).
    pub size: u64,
}

impl Slice {
    /// The whole buffer.
    pub fn whole(buffer: &Arc<wgpu::Buffer>) -> Self {
        Self {
            buffer: buffer.clone(),
            offset: 0,
            size: buffer.size(),
        }
    }

    /// The first `size` bytes (at least 4, so an empty array still binds).
    pub fn head(buffer: &Arc<wgpu::Buffer>, size: u64) -> Self {
        Self {
            buffer: buffer.clone(),
            offset: 0,
            size: size.max(4).min(buffer.size()),
        }
    }

    /// `size` bytes from `offset`.
    pub fn range(buffer: &Arc<wgpu::Buffer>, offset: u64, size: u64) -> Self {
        Self {
            buffer: buffer.clone(),
            offset,
            size,
        }
    }
}

/// Usage of every storage buffer: bound to kernels, copied, read back and (for the viewer)
/// drawn as vertices.
pub(crate) const STORAGE: wgpu::BufferUsages = wgpu::BufferUsages::STORAGE
    .union(wgpu::BufferUsages::COPY_SRC)
    .union(wgpu::BufferUsages::COPY_DST)
    .union(wgpu::BufferUsages::VERTEX);

/// Scratch buffers by label.
#[derive(Default)]
pub(crate) struct BufferPool {
    buffers: Mutex<HashMap<String, Arc<wgpu::Buffer>>>,
}

impl BufferPool {
    /// A buffer of at least `size` bytes labelled `label`: the pooled one when it is big
    /// enough and no one else holds it, else a new one (rounded up to a power of two, but
    /// not past `limit`).
    pub(crate) fn get(
        &self,
        device: &wgpu::Device,
        label: &str,
        size: u64,
        usage: wgpu::BufferUsages,
        limit: u64,
    ) -> Arc<wgpu::Buffer> {
        let size = size.max(16).next_multiple_of(4);
        let mut map = self.buffers.lock().expect("buffer pool lock");
        if let Some(b) = map.get(label) {
            if b.size() >= size && b.usage().contains(usage) && Arc::strong_count(b) == 1 {
                return b.clone();
            }
        }
        let grown = size.next_power_of_two().min(limit.max(size));
        let buffer = Arc::new(device.create_buffer(&wgpu::BufferDescriptor {
            label: Some(label),
            size: grown,
            usage,
            mapped_at_creation: false,
        }));
        map.insert(label.to_owned(), buffer.clone());
        buffer
    }
}

/// A new buffer owned by a result (not pooled).
pub(crate) fn owned(device: &wgpu::Device, label: &str, size: u64) -> Arc<wgpu::Buffer> {
    Arc::new(device.create_buffer(&wgpu::BufferDescriptor {
        label: Some(label),
        size: size.max(16).next_multiple_of(4),
        usage: STORAGE,
        mapped_at_creation: false,
    }))
}
