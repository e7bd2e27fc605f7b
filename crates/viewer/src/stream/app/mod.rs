//! The streaming app (eframe): camera input, each frame's node selection, loads and
//! uploads, the drawn ranges, picking and the panel; the moving budget in `moving.rs`, the
//! scripted screenshot mode in `script.rs`.

use super::loader::{Loaded, Loader};
use super::pool::Pool;
use super::select::{select, Eye, Tree};
use crate::callback::{GpuState, PointsCallback};
use crate::camera::OrbitCamera;
use crate::colormap::ColorMap;
use crate::render::{CloudBuffers, ColorMode, ScoreScale, Selection, Style, ViewDraw};
use moving::MovingBudget;
use pcresample_core::io::CopcFile;
use script::{Phase, Script};
use std::collections::{HashMap, HashSet};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, AtomicI32};
use std::sync::Arc;
use std::time::{Duration, Instant};

mod moving;
mod panel;
mod script;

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
            timed: 0,
            last: [false; 2],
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
        let empty = self.script.as_ref().is_some_and(Script::empty_now);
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

#[cfg(test)]
mod tests {
    #[test]
    fn ranges_and_counts_read_well() {
        assert_eq!(super::panel::fmt(1_234_567), "1,234,567");
        assert_eq!(super::panel::fmt(12), "12");
        let v: Vec<f32> = (0..=100).map(|i| i as f32).collect();
        assert_eq!(super::robust_range(&v), (2.0, 98.0));
        assert_eq!(super::robust_range(&[5.0; 4]), (5.0, 6.0));
    }
}
