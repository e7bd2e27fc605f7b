//! `generate`: a deterministic test scene, streamed to a file.

use crate::args::scene_name;
use anyhow::Result;
use pcresample::generate::Scene;
use serde::Serialize;
use std::time::Instant;

/// What `generate` wrote: printed as JSON (`--json`) or as one line.
#[derive(Serialize)]
struct Summary {
    command: &'static str,
    scene: &'static str,
    points: usize,
    seed: u64,
    noise: f64,
    output: String,
    seconds: f64,
}

pub(crate) fn generate_file(
    scene: Scene,
    points: usize,
    noise: f64,
    seed: u64,
    output: &std::path::Path,
    json: bool,
    quiet: bool,
) -> Result<()> {
    crate::files::check_folder(output)?;
    let bar = crate::progress::Stage::start("generate", Some(points as u64), crate::progress::enabled(quiet));
    let t = Instant::now();
    pcresample::io::stream::write_points(
        output,
        points,
        pcresample::generate::stream(scene, points, seed, noise),
        &mut |done| bar.set(done as u64),
    )?;
    bar.done();
    let summary = Summary {
        command: "generate",
        scene: scene_name(scene),
        points,
        seed,
        noise,
        output: output.display().to_string(),
        seconds: t.elapsed().as_secs_f64(),
    };
    if json {
        println!("{}", serde_json::to_string(&summary)?);
    } else if !quiet {
        eprintln!(
            "wrote {points} points of `{}` (seed {seed}, noise {noise}) to {} in {:.2} s",
            summary.scene, summary.output, summary.seconds
        );
    }
    Ok(())
}
