//! Orbit camera (pure math, glam): a target point, a distance, yaw and pitch; orbit rotates
//! about the target, pan moves it in the view plane, zoom scales the distance. Right-handed,
//! z up, wgpu's 0..1 depth range.

use glam::{Mat4, Vec3};

/// An orbit camera.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OrbitCamera {
    /// The point orbited about.
    pub target: Vec3,
    /// Distance from the target.
    pub distance: f32,
    /// Rotation about +z, radians.
    pub yaw: f32,
    /// Elevation above the xy plane, radians (within ±89°).
    pub pitch: f32,
    /// Vertical field of view, radians.
    pub fov_y: f32,
    /// Radius of the scene (sets the clip planes).
    pub scene_radius: f32,
}

impl Default for OrbitCamera {
    fn default() -> Self {
        Self {
            target: Vec3::ZERO,
            distance: 3.0,
            yaw: -0.8,
            pitch: 0.5,
            fov_y: 45f32.to_radians(),
            scene_radius: 1.0,
        }
    }
}

const PITCH_LIMIT: f32 = 89.0 * std::f32::consts::PI / 180.0;

impl OrbitCamera {
    /// A camera that frames the box `lo..hi` from the current direction in a viewport of
    /// aspect `w / h`.
    pub fn fit(&mut self, lo: Vec3, hi: Vec3, aspect: f32) {
        let centre = (lo + hi) * 0.5;
        let radius = ((hi - lo).length() * 0.5).max(1e-6);
        self.target = centre;
        self.scene_radius = radius;
        // The bounding sphere fits in the narrower of the two fields of view.
        let tan_y = (self.fov_y * 0.5).tan();
        let half = (self.fov_y * 0.5).min((aspect.max(0.1) * tan_y).atan());
        self.distance = radius / half.sin();
    }

    /// Unit vector from the target to the eye.
    pub fn back(&self) -> Vec3 {
        let (sy, cy) = self.yaw.sin_cos();
        let (sp, cp) = self.pitch.sin_cos();
        Vec3::new(cp * cy, cp * sy, sp)
    }

    /// Eye position.
    pub fn eye(&self) -> Vec3 {
        self.target + self.back() * self.distance
    }

    /// Rotates by `dx`, `dy` radians.
    pub fn orbit(&mut self, dx: f32, dy: f32) {
        self.yaw -= dx;
        self.pitch = (self.pitch + dy).clamp(-PITCH_LIMIT, PITCH_LIMIT);
    }

    /// Moves the target by `dx`, `dy` in units of the view height at the target.
    pub fn pan(&mut self, dx: f32, dy: f32) {
        let back = self.back();
        let right = Vec3::Z.cross(back).normalize_or_zero();
        let up = back.cross(right);
        let scale = 2.0 * self.distance * (self.fov_y * 0.5).tan();
        self.target += (-right * dx + up * dy) * scale;
    }

    /// Multiplies the distance by `factor` (kept within sane bounds of the scene).
    pub fn zoom(&mut self, factor: f32) {
        let r = self.scene_radius.max(1e-6);
        self.distance = (self.distance * factor).clamp(r * 1e-3, r * 1e3);
    }

    /// The clip planes: around the scene's sphere seen from the eye.
    pub fn near_far(&self) -> (f32, f32) {
        let r = self.scene_radius.max(1e-6);
        let far = self.distance + 2.0 * r;
        let near = (self.distance - 2.0 * r).max(far * 1e-4);
        (near, far)
    }

    /// View matrix.
    pub fn view(&self) -> Mat4 {
        Mat4::look_at_rh(self.eye(), self.target, Vec3::Z)
    }

    /// Projection times view for a viewport of aspect `w / h`.
    pub fn view_proj(&self, aspect: f32) -> Mat4 {
        let (near, far) = self.near_far();
        Mat4::perspective_rh(self.fov_y, aspect.max(1e-3), near, far) * self.view()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ndc(m: Mat4, p: Vec3) -> Vec3 {
        let c = m * p.extend(1.0);
        c.truncate() / c.w
    }

    #[test]
    fn fit_puts_every_box_corner_inside_the_view() {
        let (lo, hi) = (Vec3::new(-50.0, -20.0, 0.0), Vec3::new(50.0, 20.0, 30.0));
        for yaw in [0.0f32, 1.0, 2.5, 4.0] {
            for aspect in [0.7f32, 1.0, 1.6, 2.0] {
                let mut cam = OrbitCamera {
                    yaw,
                    ..Default::default()
                };
                cam.fit(lo, hi, aspect);
                let m = cam.view_proj(aspect);
                for i in 0..8 {
                    let p = Vec3::new(
                        if i & 1 == 0 { lo.x } else { hi.x },
                        if i & 2 == 0 { lo.y } else { hi.y },
                        if i & 4 == 0 { lo.z } else { hi.z },
                    );
                    let q = ndc(m, p);
                    assert!(
                        q.x.abs() <= 1.0 && q.y.abs() <= 1.0,
                        "corner {p} at {q} (yaw {yaw}, aspect {aspect})"
                    );
                    assert!((0.0..=1.0).contains(&q.z), "corner {p} depth {}", q.z);
                }
                // And the target projects to the centre.
                assert!(ndc(m, cam.target).truncate().length() < 1e-4);
            }
        }
    }

    #[test]
    fn orbit_keeps_distance_and_clamps_pitch() {
        let mut cam = OrbitCamera::default();
        let d = (cam.eye() - cam.target).length();
        cam.orbit(0.7, 10.0);
        assert!((cam.eye() - cam.target).length() - d < 1e-4);
        assert!(cam.pitch <= PITCH_LIMIT);
    }

    #[test]
    fn pan_moves_target_sideways_not_along_view() {
        let mut cam = OrbitCamera::default();
        let before = cam.target;
        cam.pan(0.1, 0.0);
        let moved = cam.target - before;
        assert!(moved.length() > 0.0);
        assert!(moved.dot(cam.back()).abs() < 1e-5);
    }

    #[test]
    fn zoom_scales_distance_within_bounds() {
        let mut cam = OrbitCamera::default();
        cam.zoom(0.5);
        assert!((cam.distance - 1.5).abs() < 1e-6);
        cam.zoom(1e-9);
        assert!(cam.distance >= cam.scene_radius * 1e-3);
    }
}
