//! The point view: camera input (orbit, pan, zoom, keys), dropped files, and each frame's
//! views (selection, level of detail, side by side) handed to the paint callback.

use crate::app::ViewerApp;
use crate::callback::PointsCallback;
use crate::colormap::ColorMap;
use crate::compute::Source;
use crate::lod::Lod;
use crate::render::{ColorMode, OrderSlot, ScoreScale, Selection, Style, ViewDraw, FLAG_GRAPH, FLAG_UNIFORM};
use crate::settings::ViewMode;
use std::time::{Duration, Instant};

/// Drag to orbit (shift, right or middle drag to pan), scroll to zoom, and a turn per frame
/// when `orbit`: true when the camera moved (both apps' point views).
pub(crate) fn camera_input(
    ui: &egui::Ui,
    response: &egui::Response,
    rect: egui::Rect,
    camera: &mut crate::camera::OrbitCamera,
    orbit: bool,
) -> bool {
    let mut moved = false;
    let d = response.drag_delta();
    let pan = ui.input(|i| i.modifiers.shift)
        || response.dragged_by(egui::PointerButton::Secondary)
        || response.dragged_by(egui::PointerButton::Middle);
    if d != egui::Vec2::ZERO {
        if pan {
            camera.pan(d.x / rect.height(), d.y / rect.height());
        } else {
            camera.orbit(d.x * 0.01, d.y * 0.01);
        }
        moved = true;
    }
    if response.hovered() {
        let scroll = ui.input(|i| i.smooth_scroll_delta.y);
        if scroll != 0.0 {
            camera.zoom((-scroll * 0.002).exp());
            moved = true;
        }
    }
    if orbit {
        camera.orbit(0.02, 0.0);
    }
    moved
}

/// The view rectangle in physical pixels: its top-left corner and its size.
pub(crate) fn pixels(ui: &egui::Ui, rect: egui::Rect) -> ([f32; 2], [u32; 2]) {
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
    (origin, size)
}

impl ViewerApp {
    pub(crate) fn central(&mut self, ui: &mut egui::Ui) {
        let rect = ui.available_rect_before_wrap();
        let response = ui.allocate_rect(rect, egui::Sense::click_and_drag());
        if response.double_clicked() {
            self.fit();
        }
        if camera_input(ui, &response, rect, &mut self.camera, self.orbit) {
            self.moving_until = Instant::now() + Duration::from_millis(200);
        }
        let (origin, size) = pixels(ui, rect);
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
            let sampler = crate::settings::SAMPLERS[self.pipeline.sampler.min(crate::settings::SAMPLERS.len() - 1)].0;
            ui.painter().text(
                rect.center_top() + egui::vec2(8.0, 8.0),
                egui::Align2::LEFT_TOP,
                format!("graph-based · {sampler}, M = {m}"),
                font,
                c,
            );
            self.figure_lines(ui, rect);
        }
        crate::ui::legend(self, ui, rect);
    }

    /// The eval figures under each half's title in the side-by-side view (or why there are
    /// none).
    fn figure_lines(&self, ui: &egui::Ui, rect: egui::Rect) {
        let Some(c) = &self.computed else { return };
        let (left, right) = match &c.figures {
            Some(Ok(f)) => (
                crate::figures::lines(&f.uniform).join("\n"),
                crate::figures::lines(&f.sample).join("\n"),
            ),
            Some(Err(e)) => (e.clone(), String::new()),
            None if c.uniform.is_empty() => return,
            None => (
                format!("no eval figures above {} points", crate::figures::MAX_POINTS),
                String::new(),
            ),
        };
        let font = egui::FontId::proportional(13.0);
        let painter = ui.painter();
        for (text, x) in [(left, rect.left()), (right, rect.center().x)] {
            if text.is_empty() {
                continue;
            }
            let at = egui::pos2(x + 8.0, rect.top() + 34.0);
            let galley = painter.layout_no_wrap(text, font.clone(), egui::Color32::WHITE);
            let r = egui::Align2::LEFT_TOP.anchor_size(at, galley.size()).expand(3.0);
            painter.rect_filled(r, 3.0, egui::Color32::from_black_alpha(160));
            painter.galley(r.min + egui::vec2(3.0, 3.0), galley, egui::Color32::WHITE);
        }
    }

    pub(crate) fn count(&self, s: Selection) -> u32 {
        let n = self
            .scene
            .as_ref()
            .map_or(0, |s| u32::try_from(s.cloud.len()).unwrap_or(u32::MAX));
        match s {
            // The whole-cloud app draws no ranges (the streaming app counts its own).
            Selection::All | Selection::Ranges => n,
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

    pub(crate) fn views(&self, size: [u32; 2]) -> Vec<ViewDraw> {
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

    pub(crate) fn model_bounds(&self, (lo, hi): (glam::Vec3, glam::Vec3)) -> (glam::Vec3, glam::Vec3) {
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

    pub(crate) fn keys(&mut self, ctx: &egui::Context) {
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
            let has_rgb = self.scene.as_ref().is_some_and(|s| s.rgb.is_some());
            self.style.color_mode = match self.style.color_mode {
                ColorMode::Score => ColorMode::Sampled,
                ColorMode::Sampled => ColorMode::Band,
                ColorMode::Band if has_rgb => ColorMode::Rgb,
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

    pub(crate) fn drop_files(&mut self, ctx: &egui::Context) {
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
}
