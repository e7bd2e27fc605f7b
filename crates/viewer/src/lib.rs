//! pcresample-viewer's library: the point renderer (egui paint callback and offscreen), the
//! orbit camera, colour maps, the file's attributes (colour, export), level of detail, background recomputes, COPC streaming, the side-by-side view's eval figures and the app itself;
//! `main.rs` only parses the command line and starts eframe.

pub mod app;
pub mod attributes;
pub mod callback;
pub mod camera;
pub mod cli;
pub mod colormap;
pub mod compute;
pub mod figures;
pub mod lod;
pub mod render;
pub mod script;
pub mod settings;
pub mod stats;
pub mod stream;
pub mod ui;
pub mod view;
