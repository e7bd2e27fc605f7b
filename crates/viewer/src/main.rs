//! pcresample-viewer: for now an empty eframe window on wgpu that opens the core's GPU
//! context on eframe's own device (the path the interactive viewer will use), shows which
//! adapter it got, and can save a screenshot and exit (`--screenshot OUT.png`) so it runs
//! under Xvfb in CI.

use anyhow::{Context, Result};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

struct ViewerApp {
    adapter: String,
    screenshot: Option<PathBuf>,
    frames_left: u32,
    requested: bool,
    done: Arc<AtomicBool>,
}

impl ViewerApp {
    fn new(cc: &eframe::CreationContext<'_>, screenshot: Option<PathBuf>, frames: u32) -> Self {
        let adapter = match cc.wgpu_render_state.as_ref() {
            Some(rs) => {
                let info = rs.adapter.get_info();
                match pcresample_core::GpuContext::from_device(rs.device.clone(), rs.queue.clone(), info.clone()) {
                    Ok(_) => format!("{} ({:?}) — compute pipelines ready", info.name, info.backend),
                    Err(e) => format!("{} ({:?}) — compute unavailable: {e}", info.name, info.backend),
                }
            }
            None => "no wgpu render state".to_owned(),
        };
        Self {
            adapter,
            screenshot,
            frames_left: frames,
            requested: false,
            done: Arc::new(AtomicBool::new(false)),
        }
    }
}

impl eframe::App for ViewerApp {
    fn ui(&mut self, ui: &mut egui::Ui, _frame: &mut eframe::Frame) {
        egui::Panel::left("controls").show(ui, |ui| {
            ui.heading("pcresample");
            ui.label("Graph-based resampling of point clouds.");
            ui.separator();
            ui.label(format!("GPU: {}", self.adapter));
        });
        egui::CentralPanel::default().show(ui, |ui| {
            ui.centered_and_justified(|ui| ui.label("The point view arrives with the viewer issue."));
        });
        let ctx = ui.ctx().clone();
        if self.done.load(Ordering::SeqCst) {
            ctx.send_viewport_cmd(egui::ViewportCommand::Close);
        } else if let Some(path) = self.screenshot.clone() {
            if self.frames_left > 0 {
                self.frames_left -= 1;
            } else if self.frames_left == 0 && !self.requested {
                self.requested = true;
                let done = self.done.clone();
                ctx.request_screenshot(move |image| {
                    match save_image(&path, &image) {
                        Ok(p) => eprintln!("saved {}", p.display()),
                        Err(e) => eprintln!("pcresample-viewer: {e:#}"),
                    }
                    done.store(true, Ordering::SeqCst);
                });
            }
            ctx.request_repaint();
        }
    }
}

/// Saves the frame as an RGB PNG.
fn save_image(path: &std::path::Path, image: &egui::ColorImage) -> Result<PathBuf> {
    let [w, h] = image.size;
    let mut rgb = Vec::with_capacity(w * h * 3);
    for p in &image.pixels {
        rgb.extend_from_slice(&[p.r(), p.g(), p.b()]);
    }
    let file = std::fs::File::create(path).with_context(|| path.display().to_string())?;
    let mut enc = png::Encoder::new(std::io::BufWriter::new(file), u32::try_from(w)?, u32::try_from(h)?);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    enc.write_header()?.write_image_data(&rgb)?;
    Ok(path.to_path_buf())
}

fn main() -> Result<()> {
    env_logger::init();
    let mut args = std::env::args().skip(1);
    let mut screenshot = None;
    let mut frames = 3;
    while let Some(a) = args.next() {
        match a.as_str() {
            "--screenshot" => screenshot = Some(PathBuf::from(args.next().context("--screenshot needs a path")?)),
            "--frames" => frames = args.next().context("--frames needs a number")?.parse()?,
            "-h" | "--help" => {
                println!("pcresample-viewer [--screenshot OUT] [--frames N]");
                return Ok(());
            }
            other => anyhow::bail!("unknown argument {other}"),
        }
    }
    let options = eframe::NativeOptions {
        renderer: eframe::Renderer::Wgpu,
        viewport: egui::ViewportBuilder::default()
            .with_inner_size([1280.0, 800.0])
            .with_title("pcresample viewer"),
        ..Default::default()
    };
    eframe::run_native(
        "pcresample viewer",
        options,
        Box::new(move |cc| Ok(Box::new(ViewerApp::new(cc, screenshot, frames)))),
    )
    .map_err(|e| anyhow::anyhow!("{e}"))
}
