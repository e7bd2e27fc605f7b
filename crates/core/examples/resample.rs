//! The three calls a Rust app needs: open an engine, bind a configuration, run it; then
//! write the kept points with every input attribute and the sample's columns.
//!
//! `cargo run -p pcresample-core --example resample [INPUT [OUTPUT.ply]]`: INPUT is any file
//! the readers take (default: a generated cube of 20,000 points); OUTPUT defaults to
//! `kept.ply` in the system's temporary folder.

use pcresample_core::{generate, io, Config, DeviceChoice, Engine, GraphKind, Pipeline};
use std::path::PathBuf;

fn main() -> pcresample_core::Result<()> {
    let mut args = std::env::args().skip(1);
    let table = match args.next() {
        Some(input) => io::read(input.as_ref(), &io::ReadOptions::default())?,
        None => io::Table {
            xyz: generate::generate(generate::Scene::Cube, 20_000, 1),
            columns: Vec::new(),
            format: io::Format::Ply,
            skipped: 0,
        },
    };
    let output = args
        .next()
        .map_or_else(|| std::env::temp_dir().join("kept.ply"), PathBuf::from);
    let cloud = table.cloud()?; // recentred f32 coordinates

    let engine = Engine::open(DeviceChoice::Auto)?; // a hardware GPU when one opens, else the CPU
    let config = Config::default().graph(GraphKind::knn(20)).ratio(0.05).seed(1);
    let kept = Pipeline::new(&engine, config)?.run(&cloud)?;

    let mut extra = kept.sample.columns(&kept.scores);
    extra.push(pcresample_core::sample::rank_column(kept.sample.indices.len()));
    io::ply_write::write(&output, &table, &kept.sample.indices, &extra)?;
    println!(
        "{} of {} points kept on {} (graph {:.3} s, filter {:.3} s, sample {:.3} s) -> {}",
        kept.sample.indices.len(),
        cloud.len(),
        engine.describe(),
        kept.seconds.graph,
        kept.seconds.filter,
        kept.seconds.sample,
        output.display()
    );
    Ok(())
}
