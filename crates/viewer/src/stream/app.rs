//! The streaming app (eframe): camera input, each frame's node selection, loads and
//! uploads, the drawn ranges, picking, the panel, and the scripted screenshot mode.

use super::loader::{Loaded, Loader};
use super::pool::Pool;
use super::select::{select, Eye, Tree};
use crate::callback::{GpuState, PointsCallback};
use crate::camera::OrbitCamera;
use crate::colormap::ColorMap;
use crate::render::{CloudBuffers, ColorMode, ScoreScale, Selection, Style, ViewDraw};
use pcresample_core::io::CopcFile;
use std::collections::{HashMap, HashSet};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, AtomicI32, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// How the streaming viewer was started.
#[derive(Debug, Clone, PartialEq)]
pub struct StreamOptions {
    /// The COPC file.
    pub path: PathBuf,
    /// Points the GPU holds at most (default: [`super::default_budget`]).
    pub budget_points: Option<u64>,
    /// Refine a node while its points lie farther apart than this on screen, pixels.
    pub error_px: f32,
    /// Draw no deeper than this level.
    pub max_level: Option<i32>,
    /// Save the frame here after `frames` frames once every wanted node is loaded, then exit.
    pub screenshot: Option<PathBuf>,
    /// Frames timed before the screenshot.
    pub frames: u32,
    /// Turn the camera every frame.
    pub orbit: bool,
    /// Colour by score or by the file's RGB.
    pub color: ColorMode,
    /// Sprite diameter in pixels.
    pub point_size: f32,
    /// Eye-dome lighting strength.
    pub edl: f32,
    /// The cloud's up axis is +y.
    pub y_up: bool,
}

/// A scripted run's state.
struct Script {
    path: PathBuf,
    frames: u32,
    phase: Phase,
    /// Frame times with nothing drawn, then while streaming.
    empty_ms: Vec<f32>,
    times_ms: Vec<f32>,
    requested: bool,
    done: Arc<AtomicBool>,
    code: Arc<AtomicI32>,
}

/// The streaming viewer.
pub struct StreamApp {
    file: Arc<CopcFile>,
    tree: Tree,
    loader: Loader,
    pool: Pool,
    /// Resident nodes' points, for picking.
    resident: HashMap<usize, Loaded>,
    budget: u64,
    moving_budget: MovingBudget,
    error_px: f32,
    max_level: i32,
    camera: OrbitCamera,
    style: Style,
    map: ColorMap,
    range: Option<(f32, f32)>,
    frame: u64,
    moving_until: Instant,
    last_frame: Option<Instant>,
    frame_ms: f32,
    drawn: (usize, u64),
    wanted: Vec<(usize, u32)>,
    picked: Option<(usize, usize)>,
    /// Nodes that failed to decode: reported once, not asked for again.
    failed: HashSet<usize>,
    errors: Vec<String>,
    orbit: bool,
    y_up: bool,
    fitted: bool,
    script: Option<Script>,
    /// GPU errors reported by the device.
    inbox: Arc<std::sync::Mutex<Vec<String>>>,
}

impl StreamApp {
    /// Opens the file, starts the loader and sizes the pool from the adapter's limits.
    pub fn new(
        cc: &eframe::CreationContext<'_>,
        opts: StreamOptions,
        done: Arc<AtomicBool>,
        code: Arc<AtomicI32>,
    ) -> anyhow::Result<Self> {
        let file = Arc::new(CopcFile::open(&opts.path)?);
        let (centre, halfsize) = file.cube();
        let tree = Tree::new(file.nodes(), centre, halfsize, centre);
        let rs = cc
            .wgpu_render_state
            .as_ref()
            .ok_or_else(|| anyhow::anyhow!("the viewer needs its wgpu renderer"))?;
        crate::callback::install(rs);
        // GPU errors (out of memory, validation) go to the panel instead of aborting.
        let inbox: Arc<std::sync::Mutex<Vec<String>>> = Arc::default();
        let sink = inbox.clone();
        rs.device.on_uncaptured_error(Arc::new(move |e: wgpu::Error| {
            log::error!("GPU error: {e}");
            if let Ok(mut v) = sink.lock() {
                v.push(format!("GPU error: {e}"));
            }
        }));
        let adapter = rs.adapter.get_info();
        eprintln!("adapter: {} ({:?})", adapter.name, adapter.backend);
        let limit = super::default_budget(&rs.device.limits());
        let budget = opts.budget_points.unwrap_or(limit).min(limit).max(1);
        let slot = file
            .nodes()
            .iter()
            .map(|n| n.points)
            .max()
            .unwrap_or(super::DEFAULT_SLOT);
        let pool = Pool::new(budget.max(u64::from(slot)), slot);
        let capacity = u32::try_from(pool.capacity()).unwrap_or(u32::MAX);
        {
            let mut r = rs.renderer.write();
            if let Some(state) = r.callback_resources.get_mut::<GpuState>() {
                state.cloud = Some(CloudBuffers::with_capacity(&state.renderer, &rs.device, capacity));
            }
        }
        let ctx = cc.egui_ctx.clone();
        let threads = std::thread::available_parallelism().map_or(2, |n| n.get().clamp(1, 4));
        let loader = Loader::start(file.clone(), centre, threads, move || ctx.request_repaint());
        let script = opts.screenshot.map(|path| Script {
            path,
            frames: opts.frames.max(1),
            phase: Phase::Settle,
            empty_ms: Vec::new(),
            times_ms: Vec::new(),
            requested: false,
            done,
            code,
        });
        Ok(Self {
            file,
            tree,
            loader,
            pool,
            resident: HashMap::new(),
            budget,
            moving_budget: MovingBudget::new(budget),
            error_px: opts.error_px,
            max_level: opts.max_level.unwrap_or(i32::MAX),
            camera: OrbitCamera::default(),
            style: Style {
                color_mode: opts.color,
                point_size: opts.point_size,
                edl: opts.edl,
                ..Style::default()
            },
            map: ColorMap::default(),
            range: None,
            frame: 0,
            moving_until: Instant::now(),
            last_frame: None,
            frame_ms: 0.0,
            drawn: (0, 0),
            wanted: Vec::new(),
            picked: None,
            failed: HashSet::new(),
            errors: Vec::new(),
            orbit: opts.orbit,
            y_up: opts.y_up,
            fitted: false,
            script,
            inbox,
        })
    }

    fn model(&self) -> glam::Mat4 {
        if self.y_up {
            glam::Mat4::from_rotation_x(std::f32::consts::FRAC_PI_2)
        } else {
            glam::Mat4::IDENTITY
        }
    }

    fn moving(&self) -> bool {
        self.orbit || Instant::now() < self.moving_until
    }

    /// Uploads what the loader decoded into free (or least recently drawn) slots.
    fn receive(&mut self, frame: &eframe::Frame) {
        let done = self.loader.poll();
        if done.is_empty() {
            return;
        }
        let Some(rs) = frame.wgpu_render_state() else { return };
        let mut r = rs.renderer.write();
        let Some(cloud) = r
            .callback_resources
            .get_mut::<GpuState>()
            .and_then(|s| s.cloud.as_mut())
        else {
            return;
        };
        let keep: HashSet<usize> = self.wanted.iter().map(|w| w.0).collect();
        for (node, result) in done {
            let loaded = match result {
                Ok(l) => l,
                Err(e) => {
                    if self.failed.insert(node) {
                        self.errors.push(e);
                    }
                    continue;
                }
            };
            if self.range.is_none() && node == self.tree.root.unwrap_or(usize::MAX) {
                self.range = Some(robust_range(&loaded.scores));
            }
            let points = u32::try_from(loaded.positions.len()).unwrap_or(u32::MAX);
            if let Some((start, evicted)) = self.pool.place(node, points, self.frame, &keep) {
                cloud.write_points(&rs.queue, start, &loaded.positions, &loaded.scores, &loaded.rgb);
                if let Some(old) = evicted {
                    self.resident.remove(&old);
                    if self.picked.is_some_and(|(n, _)| n == old) {
                        self.picked = None;
                    }
                }
                self.resident.insert(node, loaded);
            }
        }
    }

    /// This frame's wanted nodes, the requests for the missing ones, and the drawn ranges
    /// (none while a scripted run times the empty scene).
    fn plan(&mut self, eye: &Eye, frame: &eframe::Frame) {
        let budget = if self.moving() {
            self.budget.min(self.moving_budget.points)
        } else {
            self.budget
        };
        self.wanted = select(
            &self.tree,
            eye,
            budget,
            self.pool.slots(),
            self.error_px,
            self.max_level,
        );
        let missing: Vec<usize> = self
            .wanted
            .iter()
            .map(|w| w.0)
            .filter(|&n| !self.pool.is_resident(n) && !self.failed.contains(&n))
            .collect();
        self.loader.want(&missing);
        let drawn: Vec<(usize, u32)> = self
            .wanted
            .iter()
            .copied()
            .filter(|w| self.pool.is_resident(w.0))
            .collect();
        self.pool
            .touch(&drawn.iter().map(|w| w.0).collect::<Vec<_>>(), self.frame);
        let empty = self.script.as_ref().is_some_and(|s| s.phase == Phase::Empty);
        let ranges: Vec<std::ops::Range<u32>> = if empty {
            Vec::new()
        } else {
            drawn
                .iter()
                .filter_map(|&(n, k)| self.pool.range(n).map(|r| r.start..r.end.min(r.start + k)))
                .collect()
        };
        self.drawn = (ranges.len(), ranges.iter().map(|r| u64::from(r.end - r.start)).sum());
        if let Some(rs) = frame.wgpu_render_state() {
            let mut r = rs.renderer.write();
            if let Some(cloud) = r
                .callback_resources
                .get_mut::<GpuState>()
                .and_then(|s| s.cloud.as_mut())
            {
                cloud.ranges = ranges;
            }
        }
    }

    fn central(&mut self, ui: &mut egui::Ui, frame: &eframe::Frame) {
        let rect = ui.available_rect_before_wrap();
        let response = ui.allocate_rect(rect, egui::Sense::click_and_drag());
        if response.double_clicked() {
            self.fitted = false;
        }
        if crate::view::camera_input(ui, &response, rect, &mut self.camera, self.orbit) {
            self.moving_until = Instant::now() + Duration::from_millis(200);
        }
        let ppp = ui.ctx().pixels_per_point();
        let (origin, size) = crate::view::pixels(ui, rect);
        let aspect = size[0] as f32 / size[1] as f32;
        if !self.fitted {
            // The header's box of the points, in the render frame (the cube's centre at 0).
            let ((centre, _), (lo, hi)) = (self.file.cube(), self.file.bounds());
            #[allow(clippy::cast_possible_truncation, reason = "render-frame coordinates")]
            let v = |p: [f64; 3]| {
                glam::Vec3::new(
                    (p[0] - centre[0]) as f32,
                    (p[1] - centre[1]) as f32,
                    (p[2] - centre[2]) as f32,
                )
            };
            let (a, b) = (
                self.model().transform_point3(v(lo)),
                self.model().transform_point3(v(hi)),
            );
            self.camera.fit(a.min(b), a.max(b), aspect);
            self.fitted = true;
        }
        let view_proj = self.camera.view_proj(aspect) * self.model();
        let eye = Eye {
            view_proj,
            position: self.model().inverse().transform_point3(self.camera.eye()),
            focal_px: size[1] as f32 / (2.0 * (self.camera.fov_y * 0.5).tan()),
        };
        self.plan(&eye, frame);
        if response.clicked() {
            if let Some(at) = response.interact_pointer_pos() {
                self.picked = self.nearest(view_proj, ((at - rect.min) * ppp).to_pos2(), size);
            }
        }
        let (lo, hi) = self.range.unwrap_or((0.0, 1.0));
        let style = Style {
            scale: ScoreScale { lo, hi, log: false },
            near_far: self.camera.near_far(),
            ..self.style
        };
        let view = ViewDraw {
            rect: [0.0, 0.0, size[0] as f32, size[1] as f32],
            view_proj,
            selection: Selection::Ranges,
            highlight: false,
            sample_bit: 0,
        };
        let cb = PointsCallback {
            views: vec![view],
            style,
            map: self.map,
            size_px: size,
            origin_px: origin,
        };
        ui.painter()
            .add(eframe::egui_wgpu::Callback::new_paint_callback(rect, cb));
        if let Some((node, row)) = self.picked {
            if let Some(l) = self.resident.get(&node) {
                let p = view_proj * glam::Vec3::from(l.positions[row]).extend(1.0);
                if p.w > 0.0 {
                    let s = egui::pos2(
                        (p.x / p.w * 0.5 + 0.5) * rect.width(),
                        (0.5 - p.y / p.w * 0.5) * rect.height(),
                    );
                    ui.painter().circle_stroke(
                        rect.min + s.to_vec2(),
                        6.0,
                        egui::Stroke::new(2.0, egui::Color32::WHITE),
                    );
                }
            }
        }
    }

    /// The drawn point nearest `at` (target pixels) within 8 pixels, nearest the eye first.
    fn nearest(&self, view_proj: glam::Mat4, at: egui::Pos2, size: [u32; 2]) -> Option<(usize, usize)> {
        let (w, h) = (size[0] as f32, size[1] as f32);
        let mut best: Option<(f32, f32, usize, usize)> = None;
        for &(node, count) in &self.wanted {
            let Some(l) = self.resident.get(&node) else { continue };
            for (row, p) in l.positions.iter().enumerate().take(count as usize) {
                let c = view_proj * glam::Vec3::from(*p).extend(1.0);
                if c.w <= 0.0 {
                    continue;
                }
                let (x, y) = ((c.x / c.w * 0.5 + 0.5) * w, (0.5 - c.y / c.w * 0.5) * h);
                let d2 = (x - at.x).powi(2) + (y - at.y).powi(2);
                if d2 <= 64.0 && best.is_none_or(|b| (c.z / c.w, d2) < (b.0, b.1)) {
                    best = Some((c.z / c.w, d2, node, row));
                }
            }
        }
        best.map(|b| (b.2, b.3))
    }

    fn panel(&mut self, ui: &mut egui::Ui) {
        ui.heading("COPC stream");
        let name = self
            .file
            .path()
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        ui.label(name);
        let levels = self.tree.nodes.iter().map(|n| n.node.level).max().unwrap_or(0) + 1;
        ui.label(format!(
            "{} points in {} nodes, {levels} levels",
            fmt(self.file.points()),
            self.tree.nodes.len()
        ));
        ui.separator();
        ui.label(format!(
            "resident: {} nodes, {} points",
            self.pool.resident_nodes(),
            fmt(self.pool.resident_points())
        ));
        ui.label(format!("drawn: {} nodes, {} points", self.drawn.0, fmt(self.drawn.1)));
        ui.label(format!("loading: {} nodes", self.loader.pending()));
        ui.label(format!(
            "GPU budget: {} points ({} slots)",
            fmt(self.budget),
            self.pool.slots()
        ));
        ui.label(format!(
            "frame: {:.1} ms; while moving at most {} points",
            self.frame_ms,
            fmt(self.moving_budget.points)
        ));
        ui.separator();
        ui.add(
            egui::Slider::new(&mut self.error_px, 0.25..=16.0)
                .logarithmic(true)
                .text("error px"),
        );
        ui.add(egui::Slider::new(&mut self.style.point_size, 1.0..=8.0).text("point size"));
        ui.add(egui::Slider::new(&mut self.style.edl, 0.0..=3.0).text("EDL"));
        ui.horizontal(|ui| {
            ui.radio_value(&mut self.style.color_mode, ColorMode::Score, "score");
            ui.radio_value(&mut self.style.color_mode, ColorMode::Rgb, "rgb");
        });
        ui.checkbox(&mut self.orbit, "orbit");
        ui.separator();
        match self
            .picked
            .and_then(|(n, row)| self.resident.get(&n).map(|l| (n, l, row)))
        {
            Some((n, l, k)) => {
                let node = &self.tree.nodes[n].node;
                let row = l.rows[k] as usize;
                ui.label(format!("picked: node {}-{:?}, point {row}", node.level, node.xyz));
                let p = l.table.xyz[row];
                ui.monospace(format!("x {:.3}\ny {:.3}\nz {:.3}", p[0], p[1], p[2]));
                for c in &l.table.columns {
                    ui.monospace(format!("{} {}", c.name, c.get(row)));
                }
            }
            None => {
                ui.label("click a point to see its attributes and score");
            }
        }
        for e in self.errors.iter().rev().take(3) {
            ui.colored_label(egui::Color32::LIGHT_RED, e);
        }
    }

    /// Screenshot mode: once every wanted node is loaded, `frames` frames with nothing drawn
    /// (the empty scene's cost, loads and camera as usual), then `frames` frames streaming;
    /// prints both averages and their ratio, then saves the last frame.
    fn script_step(&mut self, ctx: &egui::Context) {
        let settled = self.loader.pending() == 0
            && self
                .wanted
                .iter()
                .all(|w| self.pool.is_resident(w.0) || self.failed.contains(&w.0))
            && self.frame > 2;
        let (ms, drawn, resident, budget) = (self.frame_ms, self.drawn, self.pool.resident_points(), self.budget);
        let moving = self.moving();
        let errors = self.errors.join("; ");
        let Some(s) = self.script.as_mut() else { return };
        if s.done.load(Ordering::SeqCst) {
            ctx.send_viewport_cmd(egui::ViewportCommand::Close);
            return;
        }
        ctx.request_repaint();
        if !errors.is_empty() && !s.requested {
            eprintln!("pcresample-viewer: {errors}");
            s.code.store(1, Ordering::SeqCst);
            s.phase = Phase::Shot;
        }
        // The first frame of each phase is not timed (it still holds the last one's work).
        match s.phase {
            Phase::Settle if settled => s.phase = Phase::Empty,
            Phase::Settle => {}
            Phase::Empty => {
                s.empty_ms.push(ms);
                if s.empty_ms.len() > s.frames as usize {
                    s.phase = Phase::Streaming;
                }
            }
            Phase::Streaming => {
                s.times_ms.push(ms);
                if s.times_ms.len() > s.frames as usize {
                    s.phase = Phase::Shot;
                }
            }
            Phase::Shot if !s.requested => {
                s.requested = true;
                // The last half of each phase: the moving budget has adapted by then.
                let mean = |v: &[f32]| {
                    let v = &v[v.len() / 2..];
                    v.iter().sum::<f32>() / v.len().max(1) as f32
                };
                let (empty, avg) = (mean(&s.empty_ms), mean(&s.times_ms));
                if avg > 0.0 {
                    println!(
                        "average frame time {avg:.2} ms ({:.1} fps) over the last {} frames, {:.2}x the empty scene's \
                         {empty:.2} ms; {} points drawn in {} nodes, {} resident of a budget of {}; camera {}",
                        1000.0 / avg,
                        s.frames.div_ceil(2),
                        avg / empty.max(1e-3),
                        drawn.1,
                        drawn.0,
                        resident,
                        budget,
                        if moving { "moving" } else { "still" }
                    );
                }
                crate::script::save_and_finish(ctx, s.path.clone(), s.done.clone(), s.code.clone());
            }
            Phase::Shot => {}
        }
    }
}

/// Where a scripted run is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Phase {
    /// Loading until every wanted node is resident.
    Settle,
    /// Timing frames that draw nothing.
    Empty,
    /// Timing frames that stream.
    Streaming,
    /// Saving the screenshot.
    Shot,
}

/// The points drawn while the camera moves: adapted so that a frame costs about
/// [`MOVING_COST`] times a frame that draws nothing (measured whenever nothing is drawn,
/// else assumed [`EMPTY_MS`]).
#[derive(Debug, Clone, PartialEq)]
struct MovingBudget {
    points: u64,
    most: u64,
    empty_ms: Vec<f32>,
}

/// A moving frame's cost against the empty scene's that the budget aims for.
const MOVING_COST: f32 = 1.2;
/// The empty scene's frame time assumed before one is measured, milliseconds.
const EMPTY_MS: f32 = 25.0;
/// Fewest points drawn while moving.
const MOVING_MIN: u64 = 2_000;

impl MovingBudget {
    fn new(most: u64) -> Self {
        Self {
            points: most.min(20_000),
            most,
            empty_ms: Vec::new(),
        }
    }

    /// After a frame of `ms` that drew `drawn` points (moving or not).
    fn update(&mut self, moving: bool, drawn: u64, ms: f32) {
        if !(ms.is_finite() && ms > 0.0) {
            return;
        }
        if drawn == 0 {
            if self.empty_ms.len() < 64 {
                self.empty_ms.push(ms);
            }
            return;
        }
        if !moving {
            return;
        }
        let mut e = self.empty_ms.clone();
        e.sort_unstable_by(f32::total_cmp);
        let empty = e.get(e.len() / 2).copied().unwrap_or(EMPTY_MS);
        let ratio = MOVING_COST * empty / ms;
        let factor = if ratio < 0.95 {
            ratio.max(0.5)
        } else if ratio > 1.1 {
            ratio.min(1.2)
        } else {
            1.0
        };
        #[allow(
            clippy::cast_possible_truncation,
            clippy::cast_sign_loss,
            clippy::cast_precision_loss,
            reason = "a count"
        )]
        let p = (self.points as f64 * f64::from(factor)).round() as u64;
        self.points = p.clamp(MOVING_MIN, self.most.max(MOVING_MIN));
    }
}

impl eframe::App for StreamApp {
    fn ui(&mut self, ui: &mut egui::Ui, frame: &mut eframe::Frame) {
        let ctx = ui.ctx().clone();
        let now = Instant::now();
        if let Some(t) = self.last_frame {
            self.frame_ms = (now - t).as_secs_f32() * 1000.0;
            self.moving_budget.update(self.moving(), self.drawn.1, self.frame_ms);
        }
        self.last_frame = Some(now);
        self.frame += 1;
        self.receive(frame);
        if let Ok(mut v) = self.inbox.lock() {
            self.errors.append(&mut v);
        }
        let t = Instant::now();
        egui::Panel::left("stream")
            .default_size(300.0)
            .show(ui, |ui| self.panel(ui));
        egui::CentralPanel::default()
            .frame(egui::Frame::NONE)
            .show(ui, |ui| self.central(ui, frame));
        log::debug!(
            "frame {}: {:.2} ms since the last, {:.2} ms in the panel and view; {} points drawn, {} nodes wanted, {} loading, moving budget {}",
            self.frame,
            self.frame_ms,
            t.elapsed().as_secs_f64() * 1e3,
            self.drawn.1,
            self.wanted.len(),
            self.loader.pending(),
            self.moving_budget.points
        );
        if self.script.is_some() {
            self.script_step(&ctx);
        } else if self.moving() || self.loader.pending() > 0 {
            ctx.request_repaint();
        }
    }
}

/// The 2nd and 98th percentiles of `v` (a colour range that outliers do not stretch).
fn robust_range(v: &[f32]) -> (f32, f32) {
    let mut s: Vec<f32> = v.iter().copied().filter(|x| x.is_finite()).collect();
    if s.is_empty() {
        return (0.0, 1.0);
    }
    s.sort_unstable_by(f32::total_cmp);
    let at = |q: f64| {
        #[allow(
            clippy::cast_possible_truncation,
            clippy::cast_sign_loss,
            clippy::cast_precision_loss,
            reason = "an index"
        )]
        let k = ((s.len() - 1) as f64 * q).round() as usize;
        s[k]
    };
    let (lo, hi) = (at(0.02), at(0.98));
    if hi > lo {
        (lo, hi)
    } else {
        (lo, lo + 1.0)
    }
}

fn fmt(n: u64) -> String {
    let s = n.to_string();
    let mut out = String::new();
    for (k, c) in s.chars().enumerate() {
        if k > 0 && (s.len() - k).is_multiple_of(3) {
            out.push(',');
        }
        out.push(c);
    }
    out
}

#[cfg(test)]
mod tests {
    #[test]
    fn ranges_and_counts_read_well() {
        assert_eq!(super::fmt(1_234_567), "1,234,567");
        assert_eq!(super::fmt(12), "12");
        let v: Vec<f32> = (0..=100).map(|i| i as f32).collect();
        assert_eq!(super::robust_range(&v), (2.0, 98.0));
        assert_eq!(super::robust_range(&[5.0; 4]), (5.0, 6.0));
    }

    #[test]
    fn the_moving_budget_aims_at_the_empty_scenes_cost() {
        let mut b = super::MovingBudget::new(1_000_000);
        assert_eq!(b.points, 20_000);
        b.points = 200_000;
        for _ in 0..5 {
            b.update(true, 0, 20.0);
        }
        // 60 ms against a target of 1.2 x 20 ms: halve (the largest step down).
        b.update(true, 200_000, 60.0);
        assert_eq!(b.points, 100_000);
        b.update(true, 100_000, 24.0);
        assert_eq!(b.points, 100_000, "on target");
        b.update(false, 100_000, 200.0);
        assert_eq!(b.points, 100_000, "still frames leave it alone");
        for _ in 0..50 {
            b.update(true, 5, 1_000.0);
        }
        assert_eq!(b.points, super::MOVING_MIN);
        for _ in 0..200 {
            b.update(true, 5, 1.0);
        }
        assert_eq!(b.points, 1_000_000);
    }
}
