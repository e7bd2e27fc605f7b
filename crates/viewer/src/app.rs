//! The eframe app: state, background jobs, the central point view with its camera input,
//! level of detail, and the scripted screenshot mode the CLI and CI use. The panels live in
//! [`crate::ui`].

use crate::callback::{GpuState, PointsCallback};
use crate::camera::OrbitCamera;
use crate::colormap::ColorMap;
use crate::compute::{self, Computed, LoadedCloud, Message, Source};
use crate::lod::Lod;
use crate::render::{
    CloudBuffers, ColorMode, OrderSlot, ScoreScale, Selection, Style, ViewDraw, FLAG_GRAPH, FLAG_UNIFORM,
};
use crate::settings::{PipelineUi, ViewMode};
use crate::stats;
use pcresample_core::Engine;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, AtomicI32, Ordering};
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
    /// Compute on the CPU path instead of the viewer's GPU device.
    pub cpu: bool,
    /// Eye-dome lighting strength (0: off).
    pub edl: f32,
    /// Sprite diameter in pixels.
    pub point_size: f32,
    /// The cloud's up axis is +y (else +z).
    pub y_up: bool,
}

/// A running background job.
pub(crate) struct Job {
    pub(crate) id: u64,
    pub(crate) stage: &'static str,
    pub(crate) started: Instant,
}

/// Scripted-run state (screenshot mode).
struct Script {
    path: PathBuf,
    frames_left: u32,
    times_ms: Vec<f32>,
    requested: bool,
    done: Arc<AtomicBool>,
    exit_code: Arc<AtomicI32>,
}

/// The viewer.
pub struct ViewerApp {
    pub(crate) engine: Option<Engine>,
    pub(crate) adapter: String,
    tx: Sender<Message>,
    rx: Receiver<Message>,
    next_job: u64,
    pub(crate) loading: Option<Job>,
    pub(crate) computing: Option<Job>,
    pub(crate) scene: Option<LoadedCloud>,
    pub(crate) computed: Option<Computed>,
    submitted: Option<compute::Params>,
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
    moving_until: Instant,
    last_frame: Option<Instant>,
    pub(crate) frame_ms: f32,
    pub(crate) drawn: u32,
    orbit: bool,
    script: Option<Script>,
    pending_shot: Option<PathBuf>,
    inbox: Arc<std::sync::Mutex<Vec<String>>>,
    aspect: f32,
    pub(crate) y_up: bool,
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
        let (engine, adapter) = match cc.wgpu_render_state.as_ref() {
            Some(rs) => {
                crate::callback::install(rs);
                let info = rs.adapter.get_info();
                let cpu = Engine::Cpu(std::thread::available_parallelism().map_or(1, |n| n.get()));
                if opts.cpu {
                    (
                        Some(cpu),
                        format!("{} ({:?}); compute on the CPU path", info.name, info.backend),
                    )
                } else {
                    match pcresample_core::GpuContext::from_device(rs.device.clone(), rs.queue.clone(), info.clone()) {
                        Ok(ctx) => (
                            Some(Engine::Gpu(ctx)),
                            format!("{} ({:?}); compute on the same device", info.name, info.backend),
                        ),
                        Err(e) => {
                            errors.push(format!("GPU compute unavailable ({e}); using the CPU path"));
                            (
                                Some(cpu),
                                format!("{} ({:?}); compute on the CPU path", info.name, info.backend),
                            )
                        }
                    }
                }
            }
            None => {
                errors.push("no wgpu render state: the point view needs eframe's wgpu renderer".to_owned());
                (None, "none".to_owned())
            }
        };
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
            pipeline: PipelineUi::default(),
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
        }
        app.open(opts.source);
        app
    }

    fn job_id(&mut self) -> u64 {
        self.next_job += 1;
        self.next_job
    }

    /// Starts loading `source` in the background.
    pub(crate) fn open(&mut self, source: Source) {
        let id = self.job_id();
        self.loading = Some(Job {
            id,
            stage: "loading",
            started: Instant::now(),
        });
        compute::spawn_load(source, id, self.tx.clone());
    }

    fn start_compute(&mut self) {
        let (Some(engine), Some(cloud)) = (self.engine.clone(), self.scene.as_ref().map(|s| s.cloud.clone())) else {
            return;
        };
        let params = self.pipeline.params();
        if let Err(e) = params.graph.validate() {
            self.submitted = Some(params);
            self.errors.push(e.to_string());
            return;
        }
        let id = self.job_id();
        self.computing = Some(Job {
            id,
            stage: "starting",
            started: Instant::now(),
        });
        self.submitted = Some(params);
        compute::spawn_compute(engine, cloud, params, id, self.tx.clone());
    }

    fn with_gpu<R>(
        frame: &eframe::Frame,
        f: impl FnOnce(&wgpu::Device, &wgpu::Queue, &mut GpuState) -> R,
    ) -> Option<R> {
        let rs = frame.wgpu_render_state()?;
        let mut r = rs.renderer.write();
        let state = r.callback_resources.get_mut::<GpuState>()?;
        Some(f(&rs.device, &rs.queue, state))
    }

    fn poll_jobs(&mut self, frame: &eframe::Frame) {
        while let Ok(msg) = self.rx.try_recv() {
            match msg {
                Message::Stage(id, stage) => {
                    for job in [&mut self.loading, &mut self.computing].into_iter().flatten() {
                        if job.id == id {
                            job.stage = stage;
                        }
                    }
                }
                Message::Loaded(id, r) if self.loading.as_ref().is_some_and(|j| j.id == id) => {
                    self.loading = None;
                    match r {
                        Ok(scene) if !self.fits_gpu(scene.cloud.len(), frame) => {
                            self.errors.push(format!(
                                "{}: {} points need {} MiB of positions, more than this GPU's largest storage binding",
                                scene.name,
                                scene.cloud.len(),
                                (scene.cloud.len() * 12) >> 20
                            ));
                        }
                        Ok(scene) => {
                            let positions = scene.cloud.positions();
                            Self::with_gpu(frame, |device, _, state| {
                                state.cloud = Some(CloudBuffers::new(&state.renderer, device, positions, None));
                            });
                            let (lo, hi) = self.model_bounds(scene.bounds);
                            self.camera.fit(lo, hi, self.aspect);
                            self.computed = None;
                            self.histogram.clear();
                            self.threshold = None;
                            self.scene = Some(scene);
                            self.computing = None;
                            self.start_compute();
                        }
                        Err(e) => self.errors.push(e),
                    }
                }
                Message::Computed(id, r) if self.computing.as_ref().is_some_and(|j| j.id == id) => match r {
                    Ok(mut c) => {
                        c.shown_after = self
                            .computing
                            .as_ref()
                            .map_or(0.0, |j| j.started.elapsed().as_secs_f64());
                        self.install(frame, c);
                    }
                    Err(e) => {
                        self.computing = None;
                        self.errors.push(format!("recompute: {e}"));
                    }
                },
                Message::Extras(id, r) if self.computing.as_ref().is_some_and(|j| j.id == id) => {
                    self.computing = None;
                    match r {
                        Ok(e) => self.install_extras(frame, e),
                        Err(e) => self.errors.push(format!("recompute: {e}")),
                    }
                }
                _ => {} // a stale job's result
            }
        }
        // Parameters changed since the last submission: recompute once the current job ends.
        if self.scene.is_some()
            && self.computing.is_none()
            && self.loading.is_none()
            && self.submitted != Some(self.pipeline.params())
        {
            self.start_compute();
        }
    }

    /// True when `n` points' positions fit one storage binding of the render device.
    fn fits_gpu(&self, n: usize, frame: &eframe::Frame) -> bool {
        frame.wgpu_render_state().is_none_or(|rs| {
            let l = rs.device.limits();
            (n as u64) * 12 <= l.max_storage_buffer_binding_size.min(l.max_buffer_size)
        })
    }

    /// Uploads a recompute's scores, flags and orders (once per recompute).
    fn install(&mut self, frame: &eframe::Frame, c: Computed) {
        let n = c.scores.len();
        let flags = stats::flags(n, &c.sample.indices, &c.uniform, c.bands.as_deref());
        Self::with_gpu(frame, |device, queue, state| {
            if let Some(cloud) = state.cloud.as_mut() {
                cloud.set_scores(queue, &c.scores);
                cloud.set_flags(queue, &flags);
                cloud.set_order(&state.renderer, device, queue, OrderSlot::Graph, &c.sample.indices);
                cloud.set_order(&state.renderer, device, queue, OrderSlot::Uniform, &c.uniform);
                cloud.set_order(&state.renderer, device, queue, OrderSlot::Lod, &c.lod);
            }
        });
        self.threshold = stats::top_threshold(&c.scores, c.sample.indices.len());
        self.computed = Some(c);
        self.refresh_range();
    }

    /// Uploads the uniform sample and the LOD order once they arrive.
    fn install_extras(&mut self, frame: &eframe::Frame, e: compute::Extras) {
        let Some(c) = self.computed.as_mut() else { return };
        c.uniform = e.uniform;
        c.lod = e.lod;
        c.stages.extend(e.stages);
        let flags = stats::flags(c.scores.len(), &c.sample.indices, &c.uniform, c.bands.as_deref());
        Self::with_gpu(frame, |device, queue, state| {
            if let Some(cloud) = state.cloud.as_mut() {
                cloud.set_flags(queue, &flags);
                cloud.set_order(&state.renderer, device, queue, OrderSlot::Uniform, &c.uniform);
                cloud.set_order(&state.renderer, device, queue, OrderSlot::Lod, &c.lod);
            }
        });
    }

    /// Recomputes the colour range and the histogram (after a recompute or an axis change).
    pub(crate) fn refresh_range(&mut self) {
        if let Some(c) = &self.computed {
            self.range = stats::display_range(&c.scores, self.log_scale, self.robust_range);
            self.histogram = stats::histogram(&c.scores, self.range.0, self.range.1, self.log_scale, 64);
        }
    }

    /// Saves the resampled cloud with core's PLY writer.
    pub(crate) fn export(&mut self) {
        let (Some(scene), Some(c)) = (&self.scene, &self.computed) else {
            self.errors
                .push("nothing to export yet: wait for the recompute".to_owned());
            return;
        };
        let path = PathBuf::from(self.export_path.trim());
        match pcresample_core::io::ply::write_sample(&path, &scene.world, &c.sample, &c.scores) {
            Ok(()) => log::info!("wrote {} points to {}", c.sample.indices.len(), path.display()),
            Err(e) => self.errors.push(format!("export: {e}")),
        }
    }

    /// Saves the next frame as a PNG.
    pub(crate) fn screenshot(&mut self) {
        self.pending_shot = Some(PathBuf::from(self.shot_path.trim()));
    }

    pub(crate) fn busy(&self) -> bool {
        self.loading.is_some() || self.computing.is_some()
    }

    fn moving(&self) -> bool {
        self.orbit || Instant::now() < self.moving_until
    }

    fn central(&mut self, ui: &mut egui::Ui) {
        let rect = ui.available_rect_before_wrap();
        let response = ui.allocate_rect(rect, egui::Sense::click_and_drag());
        let mut moved = false;
        let d = response.drag_delta();
        let pan = ui.input(|i| i.modifiers.shift)
            || response.dragged_by(egui::PointerButton::Secondary)
            || response.dragged_by(egui::PointerButton::Middle);
        if d != egui::Vec2::ZERO {
            if pan {
                self.camera.pan(d.x / rect.height(), d.y / rect.height());
            } else {
                self.camera.orbit(d.x * 0.01, d.y * 0.01);
            }
            moved = true;
        }
        if response.hovered() {
            let scroll = ui.input(|i| i.smooth_scroll_delta.y);
            if scroll != 0.0 {
                self.camera.zoom((-scroll * 0.002).exp());
                moved = true;
            }
        }
        if response.double_clicked() {
            self.fit();
        }
        if self.orbit {
            self.camera.orbit(0.02, 0.0);
        }
        if moved {
            self.moving_until = Instant::now() + Duration::from_millis(200);
        }
        let ppp = ui.ctx().pixels_per_point();
        let px = |v: f32| (v * ppp).round();
        let origin = [px(rect.min.x), px(rect.min.y)];
        #[allow(
            clippy::cast_possible_truncation,
            clippy::cast_sign_loss,
            reason = "a window's size in pixels"
        )]
        let size = [
            (px(rect.max.x) - origin[0]).max(1.0) as u32,
            (px(rect.max.y) - origin[1]).max(1.0) as u32,
        ];
        self.aspect = match self.view {
            ViewMode::SideBySide => size[0] as f32 * 0.5 / size[1] as f32,
            _ => size[0] as f32 / size[1] as f32,
        };
        let views = self.views(size);
        self.drawn = views.iter().map(|v| self.count(v.selection)).max().unwrap_or(0);
        let style = Style {
            scale: ScoreScale {
                lo: self.range.0,
                hi: self.range.1,
                log: self.log_scale,
            },
            near_far: self.camera.near_far(),
            ..self.style
        };
        if self.scene.is_some() {
            let cb = PointsCallback {
                views,
                style,
                map: self.map,
                size_px: size,
                origin_px: origin,
            };
            ui.painter()
                .add(eframe::egui_wgpu::Callback::new_paint_callback(rect, cb));
        }
        if self.view == ViewMode::SideBySide {
            let m = self.computed.as_ref().map_or(0, |c| c.sample.indices.len());
            let font = egui::FontId::proportional(16.0);
            let c = egui::Color32::WHITE;
            ui.painter().text(
                rect.left_top() + egui::vec2(8.0, 8.0),
                egui::Align2::LEFT_TOP,
                format!("uniform, M = {m}"),
                font.clone(),
                c,
            );
            ui.painter().text(
                rect.center_top() + egui::vec2(8.0, 8.0),
                egui::Align2::LEFT_TOP,
                format!("graph-based, M = {m}"),
                font,
                c,
            );
        }
        crate::ui::legend(self, ui, rect);
    }

    fn count(&self, s: Selection) -> u32 {
        let n = self
            .scene
            .as_ref()
            .map_or(0, |s| u32::try_from(s.cloud.len()).unwrap_or(u32::MAX));
        match s {
            Selection::All => n,
            Selection::Order(slot, k) => {
                let len = self.computed.as_ref().map_or(0, |c| match slot {
                    OrderSlot::Graph => c.sample.indices.len(),
                    OrderSlot::Uniform => c.uniform.len(),
                    OrderSlot::Lod => c.lod.len(),
                });
                k.min(u32::try_from(len).unwrap_or(u32::MAX))
            }
            Selection::Stride(s) => n.div_ceil(s.max(1)),
        }
    }

    fn views(&self, size: [u32; 2]) -> Vec<ViewDraw> {
        let (w, h) = (size[0] as f32, size[1] as f32);
        // While a job runs, draw the cheap subset too: the frames share the GPU with it.
        let moving = self.moving() || self.busy();
        let n = self
            .scene
            .as_ref()
            .map_or(0, |s| u32::try_from(s.cloud.len()).unwrap_or(u32::MAX));
        let len = |v: &[u32]| u32::try_from(v.len()).unwrap_or(u32::MAX);
        let (m, lod_len, m_uniform) = self
            .computed
            .as_ref()
            .map_or((0, 0, 0), |c| (len(&c.sample.indices), len(&c.lod), len(&c.uniform)));
        // While a job shares the GPU, draw the smallest subset: frames then take little of it.
        let lod = if self.busy() && self.lod.enabled {
            Lod {
                budget: crate::lod::MIN_BUDGET,
                ..self.lod
            }
        } else {
            self.lod
        };
        let all = lod.all_points(moving, n, lod_len);
        let graph = lod.sample(moving, OrderSlot::Graph, m, self.pipeline.progressive());
        let view = |rect: [f32; 4], selection, highlight, sample_bit| ViewDraw {
            rect,
            view_proj: self.camera.view_proj(rect[2] / rect[3].max(1.0)) * self.model(),
            selection,
            highlight,
            sample_bit,
        };
        let full = [0.0, 0.0, w, h];
        let computed = self.computed.is_some();
        match self.view {
            ViewMode::All => vec![view(full, all, false, FLAG_GRAPH)],
            ViewMode::Resampled if computed => vec![view(full, graph, false, FLAG_GRAPH)],
            ViewMode::Highlight if computed => vec![view(full, all, true, FLAG_GRAPH)],
            ViewMode::SideBySide if computed => {
                let half = (w / 2.0).floor();
                let uniform = lod.sample(moving, OrderSlot::Uniform, m_uniform, true);
                vec![
                    view([0.0, 0.0, half, h], uniform, false, FLAG_UNIFORM),
                    view([half, 0.0, w - half, h], graph, false, FLAG_GRAPH),
                ]
            }
            // No sample yet: show every point.
            _ => vec![view(full, all, false, FLAG_GRAPH)],
        }
    }

    /// Frames the whole cloud.
    pub(crate) fn fit(&mut self) {
        if let Some(s) = &self.scene {
            let (lo, hi) = self.model_bounds(s.bounds);
            self.camera.fit(lo, hi, self.aspect);
        }
    }

    /// Display rotation: y-up clouds (most meshes' scans) turned so +y points up the screen.
    pub(crate) fn model(&self) -> glam::Mat4 {
        if self.y_up {
            glam::Mat4::from_rotation_x(std::f32::consts::FRAC_PI_2)
        } else {
            glam::Mat4::IDENTITY
        }
    }

    fn model_bounds(&self, (lo, hi): (glam::Vec3, glam::Vec3)) -> (glam::Vec3, glam::Vec3) {
        let m = self.model();
        let (mut a, mut b) = (glam::Vec3::splat(f32::MAX), glam::Vec3::splat(f32::MIN));
        for i in 0..8 {
            let c = glam::Vec3::new(
                if i & 1 == 0 { lo.x } else { hi.x },
                if i & 2 == 0 { lo.y } else { hi.y },
                if i & 4 == 0 { lo.z } else { hi.z },
            );
            let p = m.transform_point3(c);
            a = a.min(p);
            b = b.max(p);
        }
        (a, b)
    }

    fn keys(&mut self, ctx: &egui::Context) {
        if ctx.egui_wants_keyboard_input() {
            return;
        }
        use egui::Key;
        let pressed = |k| ctx.input(|i| i.key_pressed(k));
        if pressed(Key::F) {
            self.fit();
        }
        if pressed(Key::Y) {
            self.y_up = !self.y_up;
            self.fit();
        }
        for (k, (mode, _)) in [Key::Num1, Key::Num2, Key::Num3, Key::Num4]
            .into_iter()
            .zip(ViewMode::ALL)
        {
            if pressed(k) {
                self.view = mode;
            }
        }
        if pressed(Key::C) {
            self.style.color_mode = match self.style.color_mode {
                ColorMode::Score => ColorMode::Sampled,
                ColorMode::Sampled => ColorMode::Band,
                ColorMode::Band | ColorMode::Rgb => ColorMode::Score,
            };
        }
        if pressed(Key::L) {
            self.log_scale = !self.log_scale;
            self.refresh_range();
        }
        if pressed(Key::M) {
            self.map = if self.map == ColorMap::Turbo {
                ColorMap::Viridis
            } else {
                ColorMap::Turbo
            };
        }
        if pressed(Key::E) {
            self.style.edl = if self.style.edl > 0.0 { 0.0 } else { 1.0 };
        }
        if pressed(Key::D) {
            self.lod.enabled = !self.lod.enabled;
        }
        if pressed(Key::Plus) || pressed(Key::Equals) {
            self.style.point_size = (self.style.point_size + 1.0).min(16.0);
        }
        if pressed(Key::Minus) {
            self.style.point_size = (self.style.point_size - 1.0).max(1.0);
        }
        if pressed(Key::H) || pressed(Key::F1) {
            self.show_help = !self.show_help;
        }
        if pressed(Key::P) {
            self.screenshot();
        }
        let arrows = [
            (Key::ArrowLeft, -0.05, 0.0),
            (Key::ArrowRight, 0.05, 0.0),
            (Key::ArrowUp, 0.0, -0.05),
            (Key::ArrowDown, 0.0, 0.05),
        ];
        for (k, dx, dy) in arrows {
            if ctx.input(|i| i.key_down(k)) {
                self.camera.orbit(dx, dy);
                self.moving_until = Instant::now() + Duration::from_millis(200);
            }
        }
    }

    fn drop_files(&mut self, ctx: &egui::Context) {
        let dropped = ctx.input(|i| {
            i.raw
                .dropped_files
                .first()
                .map(|f| f.path().to_path_buf())
                .filter(|p| !p.as_os_str().is_empty())
        });
        if let Some(path) = dropped {
            self.open_path = path.display().to_string();
            self.open(Source::File(path));
        }
    }

    fn script_step(&mut self, ctx: &egui::Context) {
        let ready = self.scene.is_some() && !self.busy();
        let failed = !self.errors.is_empty() && !self.busy();
        let (ms, drawn, lod_on, moving) = (self.frame_ms, self.drawn, self.lod.enabled, self.moving());
        let n = self.scene.as_ref().map_or(0, |s| s.cloud.len());
        let errors = self.errors.join("; ");
        let stages = self.computed.as_ref().map(|c| {
            let v: Vec<String> = c.stages.iter().map(|(n, s)| format!("{n} {s:.3} s")).collect();
            format!("scores and sample shown after {:.3} s; {}", c.shown_after, v.join(", "))
        });
        let Some(s) = self.script.as_mut() else { return };
        if s.done.load(Ordering::SeqCst) {
            ctx.send_viewport_cmd(egui::ViewportCommand::Close);
            return;
        }
        if !ready && !failed {
            ctx.request_repaint_after(Duration::from_millis(500));
            return;
        }
        ctx.request_repaint();
        if failed && !s.requested {
            eprintln!("pcresample-viewer: {errors}");
            s.exit_code.store(1, Ordering::SeqCst);
        } else if !ready {
            return;
        }
        if s.frames_left > 0 && !failed {
            // The first frame after the data arrived uploads buffers: not timed.
            if ms > 0.0 && s.frames_left > 0 {
                s.times_ms.push(ms);
            }
            s.frames_left -= 1;
        } else if !s.requested {
            s.requested = true;
            let timed = &s.times_ms[s.times_ms.len().min(1)..];
            if !timed.is_empty() {
                let mean = |v: &[f32]| v.iter().sum::<f32>() / v.len().max(1) as f32;
                let avg = mean(timed);
                // The adaptive LOD budget settles within a few frames: the second half shows
                // the settled rate.
                let settled = mean(&timed[timed.len() / 2..]);
                println!(
                    "average frame time {avg:.2} ms ({:.1} fps) over {} frames, {settled:.2} ms over the last half; \
                     {n} points, {drawn} drawn per view; LOD {}; camera {}",
                    1000.0 / avg,
                    timed.len(),
                    if lod_on { "on" } else { "off" },
                    if moving { "moving" } else { "still" },
                );
            }
            if let Some(stages) = stages {
                println!("recompute: {stages}");
            }
            let (path, done) = (s.path.clone(), s.done.clone());
            let code = s.exit_code.clone();
            ctx.request_screenshot(move |image| {
                match crate::ui::save_png(&path, &image) {
                    Ok(()) => eprintln!("saved {}", path.display()),
                    Err(e) => {
                        eprintln!("pcresample-viewer: {e:#}");
                        code.store(1, Ordering::SeqCst);
                    }
                }
                done.store(true, Ordering::SeqCst);
            });
        }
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
