//! pcresample-viewer's library: the point renderer (egui paint callback and offscreen), the
//! orbit camera, colour maps, level of detail and the app itself; `main.rs` only parses the
//! command line and starts eframe.

pub mod camera;
pub mod colormap;
pub mod render;
