//! The command line: `pcresample-viewer [FILE] [--screenshot OUT.png [--frames N]]
//! [--size WxH] [--view V] [--color C] [--points N] [--orbit] [--no-lod] [--device D] [--edl S]
//! [--point-size P] [--up y|z] [--rgb-weight W] [--intensity-weight W]`.

use crate::app::Options;
use crate::compute::Source;
use crate::render::ColorMode;
use crate::settings::ViewMode;
use clap::Parser;
use std::path::PathBuf;

/// Interactive viewer of pcresample's scores and resampled point clouds.
#[derive(Debug, Parser)]
#[command(name = "pcresample-viewer", version)]
pub struct Args {
    /// Cloud to open (.ply, .pcd, .las, .laz, .xyz/.csv/.txt, .f32); the demo city when absent.
    pub file: Option<PathBuf>,
    /// Render, save the last frame to this PNG and exit (prints the average frame time).
    #[arg(long, value_name = "OUT.png")]
    pub screenshot: Option<PathBuf>,
    /// Frames drawn (and timed) before the screenshot, after the data and scores are ready.
    #[arg(long, default_value_t = 3)]
    pub frames: u32,
    /// Window size in pixels.
    #[arg(long, default_value = "1280x800", value_parser = parse_size)]
    pub size: [u32; 2],
    /// View: all, resampled, highlight or side-by-side.
    #[arg(long, default_value = "highlight", value_parser = parse_view)]
    pub view: ViewMode,
    /// Colour: score, sampled, band or rgb (the file's colour, else its intensity as grey;
    /// score when it has neither).
    #[arg(long, default_value = "score", value_parser = parse_color)]
    pub color: ColorMode,
    /// Points of the demo city.
    #[arg(long, default_value_t = 200_000)]
    pub points: usize,
    /// Turn the camera every frame (frame times while moving, level of detail active).
    #[arg(long)]
    pub orbit: bool,
    /// Draw every point even while the camera moves.
    #[arg(long)]
    pub no_lod: bool,
    /// Where scores and samples are computed: auto (the viewer's GPU, unless it is a
    /// software adapter such as lavapipe, where the multithreaded CPU path is several times
    /// faster), gpu (the viewer's device, whatever it is) or cpu.
    #[arg(long, default_value = "auto")]
    pub device: pcresample_core::DeviceChoice,
    /// Same as --device cpu.
    #[arg(long)]
    pub cpu: bool,
    /// Eye-dome lighting strength (0: off).
    #[arg(long, default_value_t = 1.0)]
    pub edl: f32,
    /// Sprite diameter in pixels.
    #[arg(long, default_value_t = 2.0)]
    pub point_size: f32,
    /// The cloud's up axis: z (LiDAR, the demo) or y (most scanned meshes, e.g. the bunny).
    #[arg(long, default_value = "z", value_parser = ["y", "z"])]
    pub up: String,
    /// Weight of the file's colour in the scores (0: geometry alone).
    #[arg(long, default_value_t = 0.0)]
    pub rgb_weight: f32,
    /// Weight of the file's intensity (divided by its maximum) in the scores.
    #[arg(long, default_value_t = 0.0)]
    pub intensity_weight: f32,
    /// COPC files: points the GPU holds at most while streaming (default: what the
    /// adapter's storage binding allows, at most 16 million).
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..))]
    pub budget_points: Option<u64>,
    /// COPC files: refine a node while its points lie farther apart on screen than this, in
    /// pixels.
    #[arg(long, default_value_t = 1.5)]
    pub error_px: f32,
    /// COPC files: draw no level deeper than this (0: the root only).
    #[arg(long)]
    pub max_level: Option<i32>,
    /// COPC files: read the whole file and score it, as for any other file, instead of
    /// streaming its octree.
    #[arg(long)]
    pub whole: bool,
}

fn parse_size(s: &str) -> Result<[u32; 2], String> {
    let (w, h) = s
        .split_once(['x', 'X'])
        .ok_or_else(|| format!("{s}: expected WxH, e.g. 1280x800"))?;
    let p = |v: &str| v.trim().parse::<u32>().ok().filter(|&v| (64..=16384).contains(&v));
    match (p(w), p(h)) {
        (Some(w), Some(h)) => Ok([w, h]),
        _ => Err(format!("{s}: width and height must be 64 to 16384 pixels")),
    }
}

fn parse_view(s: &str) -> Result<ViewMode, String> {
    ViewMode::ALL
        .iter()
        .find(|(_, n)| *n == s)
        .map(|&(m, _)| m)
        .ok_or_else(|| format!("{s}: expected all, resampled, highlight or side-by-side"))
}

fn parse_color(s: &str) -> Result<ColorMode, String> {
    match s {
        "score" => Ok(ColorMode::Score),
        "sampled" => Ok(ColorMode::Sampled),
        "band" => Ok(ColorMode::Band),
        "rgb" => Ok(ColorMode::Rgb),
        _ => Err(format!("{s}: expected score, sampled, band or rgb")),
    }
}

impl Args {
    /// The streaming app's options, when the file is a COPC file to stream (named
    /// `*.copc.laz` and no `--whole`).
    pub fn stream_options(&self) -> Option<crate::stream::app::StreamOptions> {
        let path = self.file.clone()?;
        let copc = path.to_string_lossy().to_lowercase().ends_with(".copc.laz");
        (copc && !self.whole).then(|| crate::stream::app::StreamOptions {
            path,
            budget_points: self.budget_points,
            error_px: self.error_px.clamp(0.05, 64.0),
            max_level: self.max_level,
            screenshot: self.screenshot.clone(),
            frames: self.frames,
            orbit: self.orbit,
            color: if self.color == ColorMode::Rgb {
                ColorMode::Rgb
            } else {
                ColorMode::Score
            },
            point_size: self.point_size.clamp(1.0, 16.0),
            edl: self.edl.max(0.0),
            y_up: self.up == "y",
        })
    }

    /// The app's options.
    pub fn options(&self) -> Options {
        Options {
            source: self.file.clone().map_or(Source::Demo(self.points), Source::File),
            screenshot: self.screenshot.clone(),
            frames: self.frames,
            view: self.view,
            color: self.color,
            orbit: self.orbit,
            lod: !self.no_lod,
            device: if self.cpu {
                pcresample_core::DeviceChoice::Cpu
            } else {
                self.device
            },
            edl: self.edl.max(0.0),
            point_size: self.point_size.clamp(1.0, 16.0),
            y_up: self.up == "y",
            weights: crate::attributes::Weights {
                rgb: self.rgb_weight,
                intensity: self.intensity_weight,
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_the_documented_flags() {
        let a = Args::try_parse_from([
            "v",
            "scan.ply",
            "--screenshot",
            "o.png",
            "--frames",
            "9",
            "--size",
            "640x480",
            "--view",
            "side-by-side",
            "--color",
            "sampled",
            "--orbit",
            "--no-lod",
            "--up",
            "y",
            "--rgb-weight",
            "0.5",
        ])
        .expect("parses");
        let o = a.options();
        assert_eq!(o.source, Source::File("scan.ply".into()));
        assert_eq!(a.size, [640, 480]);
        assert!(o.y_up);
        assert_eq!((o.weights.rgb, o.weights.intensity), (0.5, 0.0));
        assert_eq!(
            (o.frames, o.view, o.color, o.orbit, o.lod),
            (9, ViewMode::SideBySide, ColorMode::Sampled, true, false)
        );
        let d = Args::try_parse_from(["v", "--points", "5000"])
            .expect("parses")
            .options();
        assert_eq!(d.source, Source::Demo(5000));
        assert!(Args::try_parse_from(["v", "--size", "12"]).is_err());
        assert!(Args::try_parse_from(["v", "--view", "sideways"]).is_err());
        let c = Args::try_parse_from(["v", "--color", "rgb"]).expect("parses");
        assert_eq!(c.options().color, ColorMode::Rgb);
        assert!(Args::try_parse_from(["v", "--color", "intensity"]).is_err());
        use pcresample_core::DeviceChoice;
        let device = |args: &[&str]| Args::try_parse_from(args).expect("parses").options().device;
        assert_eq!(device(&["v"]), DeviceChoice::Auto);
        assert_eq!(device(&["v", "--device", "gpu"]), DeviceChoice::Gpu);
        assert_eq!(device(&["v", "--cpu"]), DeviceChoice::Cpu);
        assert!(Args::try_parse_from(["v", "--device", "tpu"]).is_err());
    }

    #[test]
    fn a_copc_file_streams_unless_whole() {
        let s = Args::try_parse_from(["v", "city.copc.laz", "--budget-points", "500000", "--max-level", "1"])
            .expect("parses")
            .stream_options()
            .expect("streams");
        assert_eq!(
            (s.budget_points, s.max_level, s.error_px),
            (Some(500_000), Some(1), 1.5)
        );
        let whole = Args::try_parse_from(["v", "city.copc.laz", "--whole"]).expect("parses");
        assert!(whole.stream_options().is_none());
        assert!(Args::try_parse_from(["v", "city.laz"])
            .unwrap()
            .stream_options()
            .is_none());
        assert!(Args::try_parse_from(["v", "c.copc.laz", "--budget-points", "0"]).is_err());
    }
}
