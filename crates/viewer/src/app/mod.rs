//! The eframe app: state, export and screenshots; its background jobs (load, recompute)
//! and their results handed to the renderer are in `app/jobs.rs`. The point view and its
//! input live in [`crate::view`], the scripted screenshot mode in [`crate::script`], the
//! panels in [`crate::ui`].

mod jobs;

use crate::camera::OrbitCamera;
use crate::colormap::ColorMap;
use crate::compute::{self, Computed, LoadedCloud, Message, Source};
use crate::lod::Lod;
use crate::render::{ColorMode, Style};
use crate::settings::{PipelineUi, ViewMode};
use crate::stats;
use pcresample_core::{DeviceChoice, Engine};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, AtomicI32};
use std::sync::mpsc::{channel, Receiver, Sender};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// How the app was started.
#[derive(Debug, Clone, PartialEq)]
pub struct Options {
    /// What to show first.
    pub source: Source,
    /// Save the frame here after `frames` frames, then exit.
    pub screenshot: Option<PathBuf>,
    /// Frames drawn (and timed) before the screenshot.
    pub frames: u32,
    /// Initial view.
    pub view: ViewMode,
    /// Initial colour mode.
    pub color: ColorMode,
    /// Turn the camera a little every frame (frame times while moving).
    pub orbit: bool,
    /// Level of detail on.
    pub lod: bool,
    /// Where scores and samples are computed (auto: the viewer's device unless it is a
    /// software adapter, see [`computes_on_cpu`]).
    pub device: DeviceChoice,
    /// Eye-dome lighting strength (0: off).
    pub edl: f32,
    /// Sprite diameter in pixels.
    pub point_size: f32,
    /// The cloud's up axis is +y (else +z).
    pub y_up: bool,
    /// Initial attribute weights (colour, intensity).
    pub weights: crate::attributes::Weights,
}

/// A running background job.
pub(crate) struct Job {
    pub(crate) id: u64,
    pub(crate) stage: &'static str,
    pub(crate) started: Instant,
    /// How far a file's reader has come (loads of a file only).
    pub(crate) progress: Option<pcresample_core::io::Progress>,
}

/// Scripted-run state (screenshot mode).
pub(crate) struct Script {
    pub(crate) path: PathBuf,
    pub(crate) frames_left: u32,
    pub(crate) times_ms: Vec<f32>,
    pub(crate) requested: bool,
    pub(crate) done: Arc<AtomicBool>,
    pub(crate) exit_code: Arc<AtomicI32>,
}

/// The viewer.
pub struct ViewerApp {
    pub(crate) engine: Option<Engine>,
    pub(crate) adapter: String,
    pub(crate) tx: Sender<Message>,
    pub(crate) rx: Receiver<Message>,
    pub(crate) next_job: u64,
    pub(crate) loading: Option<Job>,
    pub(crate) computing: Option<Job>,
    pub(crate) scene: Option<LoadedCloud>,
    pub(crate) computed: Option<Computed>,
    pub(crate) submitted: Option<compute::Params>,
    pub(crate) pipeline: PipelineUi,
    pub(crate) camera: OrbitCamera,
    pub(crate) style: Style,
    pub(crate) map: ColorMap,
    pub(crate) view: ViewMode,
    pub(crate) lod: Lod,
    pub(crate) log_scale: bool,
    pub(crate) robust_range: bool,
    pub(crate) range: (f32, f32),
    pub(crate) histogram: Vec<(f64, usize)>,
    pub(crate) threshold: Option<f32>,
    pub(crate) errors: Vec<String>,
    pub(crate) open_path: String,
    pub(crate) export_path: String,
    pub(crate) shot_path: String,
    pub(crate) show_help: bool,
    pub(crate) demo_points: usize,
    pub(crate) moving_until: Instant,
    pub(crate) last_frame: Option<Instant>,
    pub(crate) frame_ms: f32,
    pub(crate) drawn: u32,
    pub(crate) orbit: bool,
    pub(crate) script: Option<Script>,
    pub(crate) pending_shot: Option<PathBuf>,
    pub(crate) inbox: Arc<std::sync::Mutex<Vec<String>>>,
    pub(crate) aspect: f32,
    pub(crate) y_up: bool,
    /// Woken by the background jobs when they finish.
    pub(crate) ui: egui::Context,
}

impl ViewerApp {
    /// Builds the app on eframe's wgpu device; `done`/`exit_code` report a scripted run.
    pub fn new(
        cc: &eframe::CreationContext<'_>,
        opts: Options,
        done: Arc<AtomicBool>,
        exit_code: Arc<AtomicI32>,
    ) -> Self {
        let (tx, rx) = channel();
        let mut errors = Vec::new();
        let (engine, adapter) = open_engine(cc, opts.device, &mut errors);
        let demo_points = match opts.source {
            Source::Demo(n) => n,
            Source::File(_) => 200_000,
        };
        let open_path = match &opts.source {
            Source::File(p) => p.display().to_string(),
            Source::Demo(_) => String::new(),
        };
        let style = Style {
            color_mode: opts.color,
            edl: opts.edl,
            point_size: opts.point_size,
            ..Style::default()
        };
        let script = opts.screenshot.clone().map(|path| Script {
            path,
            frames_left: opts.frames.max(1),
            times_ms: Vec::new(),
            requested: false,
            done,
            exit_code,
        });
        let mut app = Self {
            engine,
            adapter,
            tx,
            rx,
            next_job: 1,
            loading: None,
            computing: None,
            scene: None,
            computed: None,
            submitted: None,
            pipeline: PipelineUi {
                weights: opts.weights,
                ..PipelineUi::default()
            },
            camera: OrbitCamera::default(),
            style,
            map: ColorMap::default(),
            view: opts.view,
            lod: Lod {
                enabled: opts.lod,
                ..Lod::default()
            },
            log_scale: false,
            robust_range: true,
            range: (0.0, 1.0),
            histogram: Vec::new(),
            threshold: None,
            errors,
            open_path,
            export_path: "resampled.ply".to_owned(),
            shot_path: "viewer.png".to_owned(),
            show_help: false,
            demo_points,
            moving_until: Instant::now(),
            last_frame: None,
            frame_ms: 0.0,
            drawn: 0,
            orbit: opts.orbit,
            script,
            pending_shot: None,
            inbox: Arc::default(),
            aspect: 1.3,
            y_up: opts.y_up,
            ui: cc.egui_ctx.clone(),
        };
        if let Some(rs) = cc.wgpu_render_state.as_ref() {
            // GPU errors (out of memory, validation) go to the panel instead of aborting.
            let inbox = app.inbox.clone();
            rs.device.on_uncaptured_error(Arc::new(move |e: wgpu::Error| {
                log::error!("GPU error: {e}");
                if let Ok(mut v) = inbox.lock() {
                    v.push(format!("GPU error: {e}"));
                }
            }));
            let inbox = app.inbox.clone();
            rs.device.set_device_lost_callback(move |reason, msg| {
                log::error!("GPU device lost ({reason:?}): {msg}");
                if let Ok(mut v) = inbox.lock() {
                    v.push(format!("GPU device lost ({reason:?}): {msg}; restart the viewer"));
                }
            });
        }
        app.open(opts.source);
        app
    }

    /// Recomputes the colour range and the histogram (after a recompute or an axis change).
    pub(crate) fn refresh_range(&mut self) {
        if let Some(c) = &self.computed {
            self.range = stats::display_range(&c.scores, self.log_scale, self.robust_range);
            self.histogram = stats::histogram(&c.scores, self.range.0, self.range.1, self.log_scale, 64);
        }
    }

    /// Saves the resampled cloud with core's PLY writer, keeping the input's attributes.
    pub(crate) fn export(&mut self) {
        let (Some(scene), Some(c)) = (&self.scene, &self.computed) else {
            self.errors
                .push("nothing to export yet: wait for the recompute".to_owned());
            return;
        };
        let path = PathBuf::from(self.export_path.trim());
        match crate::attributes::export(&path, scene, c) {
            Ok(()) => log::info!("wrote {} points to {}", c.sample.indices.len(), path.display()),
            Err(e) => self.errors.push(e),
        }
    }

    /// Saves the next frame as a PNG.
    pub(crate) fn screenshot(&mut self) {
        self.pending_shot = Some(PathBuf::from(self.shot_path.trim()));
    }

    pub(crate) fn busy(&self) -> bool {
        self.loading.is_some() || self.computing.is_some()
    }

    pub(crate) fn moving(&self) -> bool {
        self.orbit || Instant::now() < self.moving_until
    }
}

impl eframe::App for ViewerApp {
    fn ui(&mut self, ui: &mut egui::Ui, frame: &mut eframe::Frame) {
        let now = Instant::now();
        if let Some(last) = self.last_frame {
            self.frame_ms = (now - last).as_secs_f32() * 1000.0;
            let n = self
                .scene
                .as_ref()
                .map_or(0, |s| u32::try_from(s.cloud.len()).unwrap_or(u32::MAX));
            self.lod.update(self.moving(), self.frame_ms, n);
        }
        self.last_frame = Some(now);
        let ctx = ui.ctx().clone();
        self.poll_jobs(frame);
        self.keys(&ctx);
        self.drop_files(&ctx);
        crate::ui::side_panel(self, ui);
        egui::CentralPanel::default()
            .frame(egui::Frame::NONE)
            .show(ui, |ui| self.central(ui));
        crate::ui::help(self, &ctx);
        if let Some(path) = self.pending_shot.take() {
            let inbox = self.inbox.clone();
            ctx.request_screenshot(move |image| {
                let msg = match crate::ui::save_png(&path, &image) {
                    Ok(()) => format!("saved {}", path.display()),
                    Err(err) => format!("screenshot: {err:#}"),
                };
                if let Ok(mut v) = inbox.lock() {
                    v.push(msg);
                }
            });
        }
        if let Ok(mut v) = self.inbox.lock() {
            for m in v.drain(..) {
                if m.starts_with("saved ") {
                    log::info!("{m}");
                } else {
                    self.errors.push(m);
                }
            }
        }
        if self.moving() {
            ctx.request_repaint_after(Duration::from_millis(16));
        } else if self.busy() {
            // Two frames a second for the spinner: on a software GPU every frame takes
            // cores from the recompute.
            ctx.request_repaint_after(Duration::from_millis(500));
        }
        self.script_step(&ctx);
    }
}

/// Whether the viewer computes on the CPU path: when asked to, and under `auto` when the
/// adapter is a software rasteriser (lavapipe, llvmpipe, WARP), where the multithreaded CPU
/// path is several times faster; it still renders on that adapter.
pub fn computes_on_cpu(choice: DeviceChoice, adapter: wgpu::DeviceType) -> bool {
    match choice {
        DeviceChoice::Cpu => true,
        DeviceChoice::Gpu => false,
        DeviceChoice::Auto => adapter == wgpu::DeviceType::Cpu,
    }
}

/// The compute engine on eframe's own wgpu device, or the CPU path (see [`computes_on_cpu`],
/// and when the device cannot run compute), with a line naming the adapter; failures go to
/// `errors`.
fn open_engine(
    cc: &eframe::CreationContext<'_>,
    choice: DeviceChoice,
    errors: &mut Vec<String>,
) -> (Option<Engine>, String) {
    match cc.wgpu_render_state.as_ref() {
        Some(rs) => {
            crate::callback::install(rs);
            let info = rs.adapter.get_info();
            let cpu = Engine::Cpu(std::thread::available_parallelism().map_or(1, |n| n.get()));
            let on_cpu = |why: &str| format!("{} ({:?}); compute on the CPU path{why}", info.name, info.backend);
            if computes_on_cpu(choice, info.device_type) {
                let why = if choice == DeviceChoice::Auto {
                    " (a software adapter; --device gpu computes on it)"
                } else {
                    ""
                };
                (Some(cpu), on_cpu(why))
            } else {
                match pcresample_core::GpuContext::from_device(rs.device.clone(), rs.queue.clone(), info.clone()) {
                    Ok(ctx) => (
                        Some(Engine::Gpu(ctx)),
                        format!("{} ({:?}); compute on the same device", info.name, info.backend),
                    ),
                    Err(e) => {
                        errors.push(format!("GPU compute unavailable ({e}); using the CPU path"));
                        (Some(cpu), on_cpu(""))
                    }
                }
            }
        }
        None => {
            errors.push("no wgpu render state: the point view needs eframe's wgpu renderer".to_owned());
            (None, "none".to_owned())
        }
    }
}

#[cfg(test)]
mod tests {
    use super::computes_on_cpu;
    use pcresample_core::DeviceChoice;
    use wgpu::DeviceType;

    #[test]
    fn auto_computes_on_the_cpu_only_beside_a_software_adapter() {
        assert!(computes_on_cpu(DeviceChoice::Auto, DeviceType::Cpu));
        for hardware in [
            DeviceType::DiscreteGpu,
            DeviceType::IntegratedGpu,
            DeviceType::VirtualGpu,
        ] {
            assert!(!computes_on_cpu(DeviceChoice::Auto, hardware), "{hardware:?}");
            assert!(computes_on_cpu(DeviceChoice::Cpu, hardware), "{hardware:?}");
        }
        assert!(!computes_on_cpu(DeviceChoice::Gpu, DeviceType::Cpu));
    }
}
