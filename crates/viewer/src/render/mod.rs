//! The point renderer: a wgpu render pipeline that draws a cloud as screen-space sprites
//! into its own colour + depth target ([`Target`]), with eye-dome lighting as a
//! depth-tested pass in that target (covered pixels only), then a composite pass
//! (background where no point is) into any colour attachment. The same two calls serve the
//! egui paint callback ([`crate::callback`]: points in `prepare`, composite in `paint`) and
//! the headless path ([`offscreen`]: composite into a texture, read back).

pub mod cloud;
pub mod offscreen;
mod pipelines;
pub mod target;
pub mod uniforms;

pub use cloud::{CloudBuffers, OrderSlot, FLAG_BAND_SHIFT, FLAG_GRAPH, FLAG_UNIFORM};
pub use target::Target;

use crate::colormap::ColorMap;
use uniforms::{CompositeUniform, ViewUniform};

/// Format of the point pass's colour target.
pub const COLOR_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8Unorm;
/// Format of the point pass's depth target.
pub const DEPTH_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;
/// Most views per frame (side by side: two).
pub const MAX_VIEWS: usize = 2;
const VIEW_STRIDE: u64 = 256;

/// What colours a point.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ColorMode {
    /// Its score through the colour map.
    #[default]
    Score,
    /// Its own RGB.
    Rgb,
    /// Orange when in the view's sample, grey otherwise.
    Sampled,
    /// The filter-bank band that chose it.
    Band,
}

/// How the score maps to the colour map.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScoreScale {
    /// Score at the low end.
    pub lo: f32,
    /// Score at the high end.
    pub hi: f32,
    /// Map log(score) (lo and hi are still plain scores).
    pub log: bool,
}

impl ScoreScale {
    fn ends(&self) -> (f32, f32) {
        if self.log {
            (self.lo.max(1e-30).ln(), self.hi.max(1e-30).ln())
        } else {
            (self.lo, self.hi)
        }
    }
}

/// Which points a view draws.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Selection {
    /// Every point.
    All,
    /// The first `count` indices of an order buffer.
    Order(OrderSlot, u32),
    /// Every `stride`-th point.
    Stride(u32),
    /// The cloud's ranges of points ([`CloudBuffers::ranges`]: a streaming pool's nodes).
    Ranges,
}

/// What one frame draws: the views, the style, and where the composite's rectangle starts
/// in its attachment, in pixels (0, 0 offscreen).
#[derive(Clone, Copy)]
pub struct Frame<'a> {
    /// The views, side by side.
    pub views: &'a [ViewDraw],
    /// Colours, point size and lighting.
    pub style: &'a Style,
    /// Top-left corner of the composite, in pixels.
    pub origin: [f32; 2],
}

/// One view of the frame: where in the target, from where, which points.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ViewDraw {
    /// x, y, width, height in target pixels.
    pub rect: [f32; 4],
    /// Projection times view.
    pub view_proj: glam::Mat4,
    /// Which points.
    pub selection: Selection,
    /// Fade the points outside the sample (`sample_bit`).
    pub highlight: bool,
    /// Flag bit of the view's sample ([`FLAG_GRAPH`] or [`FLAG_UNIFORM`]).
    pub sample_bit: u32,
}

/// Everything else a frame needs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Style {
    /// Sprite diameter in pixels.
    pub point_size: f32,
    /// Colour source.
    pub color_mode: ColorMode,
    /// Score range.
    pub scale: ScoreScale,
    /// Round sprites shaded as spheres.
    pub round: bool,
    /// Eye-dome lighting strength (0: off).
    pub edl: f32,
    /// Background (sRGB).
    pub background: [f32; 3],
    /// Near and far clip planes of the camera (for EDL's linear depth).
    pub near_far: (f32, f32),
}

impl Default for Style {
    fn default() -> Self {
        Self {
            point_size: 2.0,
            color_mode: ColorMode::Score,
            scale: ScoreScale {
                lo: 0.0,
                hi: 1.0,
                log: false,
            },
            round: false,
            edl: 1.0,
            background: [0.08, 0.08, 0.1],
            near_far: (0.1, 100.0),
        }
    }
}

/// Pipelines, layouts, the colour-map table and the uniform buffers (built once).
pub struct PointRenderer {
    points: wgpu::RenderPipeline,
    composite: wgpu::RenderPipeline,
    edl: wgpu::RenderPipeline,
    pub(crate) cloud_layout: wgpu::BindGroupLayout,
    pub(crate) order_layout: wgpu::BindGroupLayout,
    composite_layout: wgpu::BindGroupLayout,
    edl_layout: wgpu::BindGroupLayout,
    view_buffer: wgpu::Buffer,
    view_group: wgpu::BindGroup,
    lut: wgpu::Buffer,
    composite_buffer: wgpu::Buffer,
    map: ColorMap,
    output_format: wgpu::TextureFormat,
}

impl PointRenderer {
    /// The format the composite writes.
    pub fn output_format(&self) -> wgpu::TextureFormat {
        self.output_format
    }

    /// Switches the colour map (rewrites the 4 KiB table when it changes).
    pub fn set_color_map(&mut self, queue: &wgpu::Queue, map: ColorMap) {
        if map != self.map {
            self.map = map;
            queue.write_buffer(&self.lut, 0, bytemuck::cast_slice(&map.lut()));
        }
    }

    /// A target of `size` pixels with its composite bind group; reuse it while the size holds.
    pub fn target(&self, device: &wgpu::Device, size: [u32; 2]) -> Target {
        Target::new(
            device,
            size,
            [&self.composite_layout, &self.edl_layout],
            &self.composite_buffer,
        )
    }

    /// Writes each view's uniform and the composite's for `frame`.
    fn write_uniforms(&self, queue: &wgpu::Queue, target: &Target, frame: &Frame) {
        let Frame { views, style, origin } = *frame;
        let (lo, hi) = style.scale.ends();
        for (k, v) in views.iter().take(MAX_VIEWS).enumerate() {
            let (select, stride) = match v.selection {
                Selection::All | Selection::Ranges => (0, 1),
                Selection::Order(..) => (1, 1),
                Selection::Stride(s) => (2, s.max(1)),
            };
            let u = ViewUniform {
                view_proj: v.view_proj.to_cols_array_2d(),
                viewport: [v.rect[2].max(1.0), v.rect[3].max(1.0)],
                point_size: style.point_size,
                color_mode: style.color_mode as u32,
                score_lo: lo,
                score_hi: hi,
                log_scale: u32::from(style.scale.log),
                select,
                stride,
                highlight: u32::from(v.highlight),
                sample_bit: v.sample_bit,
                round: u32::from(style.round),
            };
            queue.write_buffer(&self.view_buffer, k as u64 * VIEW_STRIDE, bytemuck::bytes_of(&u));
        }
        let bg = style.background;
        let c = CompositeUniform {
            background: [bg[0], bg[1], bg[2], 1.0],
            near: style.near_far.0,
            far: style.near_far.1,
            edl_strength: style.edl,
            edl_radius: 1.5,
            size: target.size,
            origin,
        };
        queue.write_buffer(&self.composite_buffer, 0, bytemuck::bytes_of(&c));
    }

    /// Records the point pass (clears `target`, draws each view of `frame` of `cloud`) and, with
    /// eye-dome lighting on, the eye-dome pass; writes the uniforms (the composite's too) to
    /// `queue`. `origin` is where the composite's
    /// rectangle starts in its attachment, in pixels (0, 0 offscreen).
    pub fn draw_points(
        &self,
        queue: &wgpu::Queue,
        encoder: &mut wgpu::CommandEncoder,
        target: &Target,
        cloud: &CloudBuffers,
        frame: &Frame,
    ) {
        self.write_uniforms(queue, target, frame);
        let Frame { views, style, .. } = *frame;
        let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
            label: Some("points"),
            color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                view: &target.color_view,
                depth_slice: None,
                resolve_target: None,
                ops: wgpu::Operations {
                    // Alpha 0 marks the background for the composite.
                    load: wgpu::LoadOp::Clear(wgpu::Color::TRANSPARENT),
                    store: wgpu::StoreOp::Store,
                },
            })],
            depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                view: &target.depth_view,
                depth_ops: Some(wgpu::Operations {
                    load: wgpu::LoadOp::Clear(1.0),
                    store: wgpu::StoreOp::Store,
                }),
                stencil_ops: None,
            }),
            timestamp_writes: None,
            occlusion_query_set: None,
            multiview_mask: None,
        });
        pass.set_pipeline(&self.points);
        pass.set_bind_group(1, &cloud.group, &[]);
        for (k, v) in views.iter().take(MAX_VIEWS).enumerate() {
            let [x, y, w, h] = v.rect;
            let (tw, th) = (target.size[0] as f32, target.size[1] as f32);
            let (x0, y0) = (x.clamp(0.0, tw), y.clamp(0.0, th));
            let (w, h) = ((x + w).min(tw) - x0, (y + h).min(th) - y0);
            if w < 1.0 || h < 1.0 {
                continue;
            }
            pass.set_viewport(x0, y0, w, h, 0.0, 1.0);
            // Sprites straddling the view's edge stay inside it (side by side).
            #[allow(
                clippy::cast_possible_truncation,
                clippy::cast_sign_loss,
                reason = "clamped to the target"
            )]
            pass.set_scissor_rect(x0 as u32, y0 as u32, (w as u32).max(1), (h as u32).max(1));
            #[allow(clippy::cast_possible_truncation, reason = "two views")]
            pass.set_bind_group(0, &self.view_group, &[(k as u64 * VIEW_STRIDE) as u32]);
            if v.selection == Selection::Ranges {
                // Sprite k is vertices 3k..3k+2 and the shader reads point k: each range
                // is one draw of its vertices (the order group is bound, unused).
                pass.set_bind_group(2, cloud.order_group(OrderSlot::Graph), &[]);
                for r in &cloud.ranges {
                    let (a, b) = (r.start.min(cloud.len), r.end.min(cloud.len));
                    if b > a {
                        pass.draw(a.saturating_mul(3)..b.saturating_mul(3), 0..1);
                    }
                }
                continue;
            }
            let (slot, count) = match v.selection {
                Selection::All | Selection::Ranges => (OrderSlot::Graph, cloud.len),
                Selection::Order(slot, n) => (slot, n.min(cloud.order_len(slot))),
                Selection::Stride(s) => (OrderSlot::Graph, cloud.len.div_ceil(s.max(1))),
            };
            pass.set_bind_group(2, cloud.order_group(slot), &[]);
            // 3 vertices per sprite, within u32 for any cloud below 2^32 / 3 points.
            let vertices = count.saturating_mul(3);
            if vertices > 0 {
                pass.draw(0..vertices, 0..1);
            }
        }
        drop(pass);
        if style.edl > 0.0 {
            self.eye_dome(encoder, target);
        }
    }

    /// Records the eye-dome pass into `target`: shaded where a point is (depth test against
    /// the point pass's depth, read only), the factor multiplied into the colour.
    fn eye_dome(&self, encoder: &mut wgpu::CommandEncoder, target: &Target) {
        let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
            label: Some("edl"),
            color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                view: &target.color_view,
                depth_slice: None,
                resolve_target: None,
                ops: wgpu::Operations {
                    load: wgpu::LoadOp::Load,
                    store: wgpu::StoreOp::Store,
                },
            })],
            depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                view: &target.depth_view,
                depth_ops: None,
                stencil_ops: None,
            }),
            timestamp_writes: None,
            occlusion_query_set: None,
            multiview_mask: None,
        });
        pass.set_pipeline(&self.edl);
        pass.set_bind_group(0, &target.edl_group, &[]);
        pass.draw(0..3, 0..1);
    }

    /// Draws the composite (one full-screen triangle) into `pass`, whose viewport the
    /// caller has set to the target's rectangle.
    pub fn composite(&self, pass: &mut wgpu::RenderPass<'_>, target: &Target) {
        pass.set_pipeline(&self.composite);
        pass.set_bind_group(0, &target.composite_group, &[]);
        pass.draw(0..3, 0..1);
    }
}
