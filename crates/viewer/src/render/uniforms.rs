//! `repr(C)` mirrors of the shaders' uniform structs (`View` in points.wgsl, `Composite`
//! in composite.wgsl), with their sizes asserted at compile time.

use bytemuck::{Pod, Zeroable};

/// Mirror of `View` (points.wgsl).
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
pub struct ViewUniform {
    /// Projection times view, column-major.
    pub view_proj: [[f32; 4]; 4],
    /// This view's size in pixels.
    pub viewport: [f32; 2],
    /// Sprite diameter in pixels.
    pub point_size: f32,
    /// 0 score, 1 rgb, 2 sampled, 3 band.
    pub color_mode: u32,
    /// Score (or log score) at table entry 0.
    pub score_lo: f32,
    /// Score (or log score) at table entry 255.
    pub score_hi: f32,
    /// 1: map log(score).
    pub log_scale: u32,
    /// 0 all, 1 order buffer, 2 stride.
    pub select: u32,
    /// Stride of select 2.
    pub stride: u32,
    /// 1: fade points outside the sample.
    pub highlight: u32,
    /// Flag bit of this view's sample.
    pub sample_bit: u32,
    /// 1: round, sphere-shaded sprites.
    pub round: u32,
}

/// Mirror of `Composite` (composite.wgsl).
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
pub struct CompositeUniform {
    /// Background colour (sRGB, alpha 1).
    pub background: [f32; 4],
    /// Near clip plane.
    pub near: f32,
    /// Far clip plane.
    pub far: f32,
    /// Eye-dome lighting strength (0: off).
    pub edl_strength: f32,
    /// Eye-dome lighting radius in pixels.
    pub edl_radius: f32,
    /// Target size in pixels.
    pub size: [u32; 2],
    /// Top-left of the composite's rectangle in its attachment, pixels.
    pub origin: [f32; 2],
}

const _: () = assert!(std::mem::size_of::<ViewUniform>() == 112);
const _: () = assert!(std::mem::size_of::<CompositeUniform>() == 48);
