//! Integration tests of pcresample (one test binary; see the modules).

mod common;
mod gpu_vs_cpu;
mod lavapipe_limits;
mod properties;
