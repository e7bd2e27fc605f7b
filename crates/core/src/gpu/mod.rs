//! The shared GPU base the stages build on: context, pipelines, buffers, dispatch, chunks,
//! readback, and the primitives with their CPU mirrors (scan, sort, the random generator).
//! It uses no stage.

pub mod buffers;
pub(crate) mod chunks;
pub mod context;
pub(crate) mod dispatch;
pub(crate) mod pipelines;
pub mod random;
pub mod readback;
pub mod scan;
pub(crate) mod sort;
/// One primitive per call, for the tests that compare it with its mirror.
#[cfg(feature = "testing")]
pub mod stages;

pub use context::{quiet_device_select, GpuContext};
