//! Constants shared by the kernels and the host. Each mirrors a `const` in the WGSL sources
//! (named the same); `tests/validate.rs` checks they agree.

/// Invocations per workgroup of every kernel.
pub const WORKGROUP_SIZE: u32 = 256;
/// Elements one invocation handles sequentially in the reduce, scan and sort kernels.
pub const ITEMS_PER_THREAD: u32 = 8;
/// Elements one workgroup handles in the reduce, scan and sort kernels.
pub const TILE: u32 = WORKGROUP_SIZE * ITEMS_PER_THREAD;
/// Marks an empty neighbour slot.
pub const NO_NEIGHBOR: u32 = u32::MAX;
/// Bits of the key sorted per radix pass.
pub const RADIX_BITS: u32 = 4;
/// Capacity of a search's private neighbour list (largest k, or radius cap).
pub const MAX_LIST: u32 = 128;
/// Most workgroups per dispatch dimension (WebGPU's default limit).
pub const MAX_GROUPS_PER_DIM: u32 = 65_535;
/// Key bits per pass of the top-M radix select (radix_select.wgsl).
pub const SELECT_BITS: u32 = 8;
