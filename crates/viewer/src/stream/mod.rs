//! Streaming a COPC file (`pcresample lod`'s output, or any COPC 1.0 file): the octree's
//! hierarchy is read at start, and every frame asks for the nodes its camera needs by
//! screen-space error ([`select`]) within a GPU budget of points. Worker threads decode
//! them ([`loader`]); the UI thread uploads each into a slot of one set of point buffers
//! ([`pool`], least recently drawn nodes leave first) and draws the wanted nodes that are
//! resident, coarse first, so a missing node's ancestors stand in for it. Nothing waits for
//! a node: the UI never blocks. While the camera moves the budget follows the frame time
//! ([`crate::lod::Lod`]). A click picks the nearest drawn point and shows its attributes.

pub mod app;
pub mod loader;
pub mod pool;
pub mod select;

/// Points of a node at most, when the file does not say (its largest node is used).
pub const DEFAULT_SLOT: u32 = 1 << 16;
/// Most points the GPU holds by default, whatever the adapter allows.
pub const MAX_DEFAULT_BUDGET: u64 = 16_000_000;

/// The default GPU budget in points: what one storage binding of positions (12 bytes a
/// point) allows on this adapter, at most [`MAX_DEFAULT_BUDGET`].
pub fn default_budget(limits: &wgpu::Limits) -> u64 {
    let binding = limits.max_storage_buffer_binding_size.min(limits.max_buffer_size);
    (binding / 12).min(MAX_DEFAULT_BUDGET)
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_default_budget_follows_the_binding_limit() {
        let lavapipe = wgpu::Limits {
            max_storage_buffer_binding_size: 128 << 20,
            ..wgpu::Limits::default()
        };
        assert_eq!(super::default_budget(&lavapipe), (128 << 20) / 12);
        let big = wgpu::Limits {
            max_storage_buffer_binding_size: u64::MAX,
            max_buffer_size: u64::MAX,
            ..wgpu::Limits::default()
        };
        assert_eq!(super::default_budget(&big), super::MAX_DEFAULT_BUDGET);
    }
}
