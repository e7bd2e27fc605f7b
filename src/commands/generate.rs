//! `generate`: a deterministic test scene, streamed to a file.

use crate::usage::usage_bail;
use anyhow::Result;
use pcresample::generate::Scene;
use serde_json::json;
use std::time::Instant;

pub(crate) fn generate_file(
    scene: &str,
    points: usize,
    noise: f64,
    seed: u64,
    output: &std::path::Path,
    json: bool,
    quiet: bool,
) -> Result<()> {
    let Some(s) = Scene::by_name(scene) else {
        usage_bail!("unknown scene `{scene}`");
    };
    crate::files::check_folder(output)?;
    let bar = crate::progress::Stage::start("generate", Some(points as u64), crate::progress::enabled(quiet));
    let t = Instant::now();
    pcresample::io::stream::write_points(
        output,
        points,
        pcresample::generate::stream(s, points, seed, noise),
        &mut |done| bar.set(done as u64),
    )?;
    bar.done();
    if json {
        println!(
            "{}",
            json!({ "command": "generate", "scene": scene, "points": points, "seed": seed, "noise": noise,
                    "output": output.display().to_string(), "seconds": t.elapsed().as_secs_f64() })
        );
    } else if !quiet {
        eprintln!(
            "wrote {points} points of `{scene}` (seed {seed}, noise {noise}) to {} in {:.2} s",
            output.display(),
            t.elapsed().as_secs_f64()
        );
    }
    Ok(())
}
