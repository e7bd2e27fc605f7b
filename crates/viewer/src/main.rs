//! pcresample-viewer: parses the command line and runs the eframe app on wgpu (see the
//! library for everything else). `--screenshot OUT.png` renders, saves and exits, so the
//! viewer runs under Xvfb in CI.

use clap::Parser as _;
use pcresample_viewer::app::ViewerApp;
use pcresample_viewer::cli::Args;
use pcresample_viewer::stream::app::StreamApp;
use std::sync::atomic::{AtomicBool, AtomicI32, Ordering};
use std::sync::Arc;

fn main() -> std::process::ExitCode {
    env_logger::Builder::from_env(env_logger::Env::default().default_filter_or("warn")).init();
    let args = Args::parse();
    let opts = args.options();
    let scripted = opts.screenshot.is_some();
    let mut wgpu_options = eframe::egui_wgpu::WgpuConfiguration::default();
    if let eframe::egui_wgpu::WgpuSetup::CreateNew(create) = &mut wgpu_options.wgpu_setup {
        // The adapter's own limits (as core's headless context requests), not WebGPU's
        // defaults: the recomputes run on this device.
        create.device_descriptor = Arc::new(|adapter| wgpu::DeviceDescriptor {
            label: Some("pcresample viewer"),
            required_features: adapter.features() & wgpu::Features::TIMESTAMP_QUERY,
            required_limits: adapter.limits(),
            ..Default::default()
        });
    }
    if scripted {
        // Frame times, not the display's refresh rate.
        wgpu_options.surface.present_mode = wgpu::PresentMode::AutoNoVsync;
    }
    #[allow(clippy::cast_precision_loss, reason = "window sizes are small")]
    let size = [args.size[0] as f32, args.size[1] as f32];
    let options = eframe::NativeOptions {
        renderer: eframe::Renderer::Wgpu,
        viewport: egui::ViewportBuilder::default()
            .with_inner_size(size)
            .with_resizable(!scripted)
            .with_title("pcresample viewer")
            .with_drag_and_drop(true),
        wgpu_options,
        ..Default::default()
    };
    let done = Arc::new(AtomicBool::new(false));
    let code = Arc::new(AtomicI32::new(0));
    let (d, c) = (done.clone(), code.clone());
    let stream = args.stream_options();
    let run = eframe::run_native(
        "pcresample viewer",
        options,
        Box::new(move |cc| match stream {
            Some(s) => match StreamApp::new(cc, s, d, c) {
                Ok(app) => Ok(Box::new(app) as Box<dyn eframe::App>),
                Err(e) => Err(format!("{e:#}").into()),
            },
            None => Ok(Box::new(ViewerApp::new(cc, opts, d, c))),
        }),
    );
    if let Err(e) = run {
        eprintln!("pcresample-viewer: {e}");
        return std::process::ExitCode::FAILURE;
    }
    if scripted && !done.load(Ordering::SeqCst) {
        eprintln!("pcresample-viewer: the window closed before the screenshot was saved");
        return std::process::ExitCode::FAILURE;
    }
    match code.load(Ordering::SeqCst) {
        0 => std::process::ExitCode::SUCCESS,
        _ => std::process::ExitCode::FAILURE,
    }
}
