//! Camera controls of the inspector: orbit around the look-at point, pan, zoom (dolly), WASD
//! fly, frame the scene. The state *is* the camera (from, to, up, vfov): a camera nobody has
//! touched stays bit-identical to the scene's, so the inspector renders exactly what
//! `neelab render` renders.
use crate::scene::Camera;
use glam::{Quat, Vec3};

/// Radians per pixel of mouse drag for orbiting.
const ORBIT_RADIANS_PER_PIXEL: f32 = 0.005;
/// Distance factor per scroll step.
const ZOOM_PER_STEP: f32 = 0.9;
/// The closest an orbit gets to the up axis, in radians.
const POLE_MARGIN: f32 = 0.01;

#[derive(Debug, Clone, PartialEq)]
pub struct CameraControl {
    pub camera: Camera,
    /// Fly speed in world units per second (half the scene's bounding-box diagonal).
    pub fly_speed: f32,
}

impl CameraControl {
    pub fn new(camera: Camera, scene_bounds: (Vec3, Vec3)) -> CameraControl {
        let diagonal = (scene_bounds.1 - scene_bounds.0).length();
        CameraControl { camera, fly_speed: 0.5 * diagonal.max(1e-3) }
    }

    fn up_axis(&self) -> Vec3 {
        self.camera.up.try_normalize().unwrap_or(Vec3::Y)
    }

    /// Rotates the eye around the look-at point: `dx` pixels around the up axis, `dy` pixels
    /// over the top (stopping short of the poles).
    pub fn orbit(&mut self, dx: f32, dy: f32) {
        let up = self.up_axis();
        let offset = self.camera.from - self.camera.to;
        let yawed = Quat::from_axis_angle(up, -dx * ORBIT_RADIANS_PER_PIXEL) * offset;
        let Some(right) = up.cross(yawed).try_normalize() else { return };
        let angle = yawed.angle_between(up);
        // A positive rotation about `right` moves the eye away from `up`; dragging down lifts
        // the eye (the view looks down on the scene).
        let pitch =
            (-dy * ORBIT_RADIANS_PER_PIXEL).clamp(POLE_MARGIN - angle, std::f32::consts::PI - POLE_MARGIN - angle);
        let rotated = Quat::from_axis_angle(right, pitch) * yawed;
        self.camera.from = self.camera.to + rotated;
    }

    /// World units per pixel at the look-at distance, for a viewport `height` pixels tall.
    fn units_per_pixel(&self, height: f32) -> f32 {
        let distance = (self.camera.to - self.camera.from).length();
        2.0 * distance * (0.5 * self.camera.vfov.to_radians()).tan() / height.max(1.0)
    }

    /// Moves eye and look-at point with the image: the point under the cursor follows it.
    pub fn pan(&mut self, dx: f32, dy: f32, viewport_height: f32) {
        let Some((_, right, up)) = self.camera.basis() else { return };
        let k = self.units_per_pixel(viewport_height);
        let shift = (-dx * right + dy * up) * k;
        self.camera.from += shift;
        self.camera.to += shift;
    }

    /// Moves the eye towards the look-at point (`steps` > 0) or away from it.
    pub fn zoom(&mut self, steps: f32) {
        let offset = self.camera.from - self.camera.to;
        let scaled = offset * ZOOM_PER_STEP.powf(steps);
        if scaled.length() > 1e-6 * self.fly_speed {
            self.camera.from = self.camera.to + scaled;
        }
    }

    /// Flies: `forward`, `right`, `upward` in [−1, 1] for `seconds`.
    pub fn fly(&mut self, forward: f32, right: f32, upward: f32, seconds: f32) {
        let Some((f, r, _)) = self.camera.basis() else { return };
        let shift = (forward * f + right * r + upward * self.up_axis()) * self.fly_speed * seconds;
        self.camera.from += shift;
        self.camera.to += shift;
    }

    /// Frames `bounds` as the automatic camera does (`Camera::framing`).
    pub fn frame(&mut self, bounds: (Vec3, Vec3)) {
        self.camera = Camera::framing(bounds);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn control() -> CameraControl {
        let cam = Camera { from: Vec3::new(0.0, 1.0, 4.0), to: Vec3::new(0.0, 1.0, 0.0), up: Vec3::Y, vfov: 40.0 };
        CameraControl::new(cam, (Vec3::ZERO, Vec3::new(2.0, 2.0, 2.0)))
    }

    #[test]
    fn orbit_keeps_distance_and_stops_at_the_pole() {
        let mut c = control();
        c.orbit(100.0, 0.0);
        assert!(((c.camera.from - c.camera.to).length() - 4.0).abs() < 1e-5);
        assert!(c.camera.from.x < 0.0, "dragging right turns the eye left around the target");
        c.orbit(0.0, 1e5);
        let angle = (c.camera.from - c.camera.to).angle_between(Vec3::Y);
        assert!((angle - POLE_MARGIN).abs() < 1e-4, "{angle}");
        assert!(c.camera.basis().is_some(), "still a valid view at the pole");
    }

    #[test]
    fn pan_zoom_fly_frame() {
        let mut c = control();
        c.pan(10.0, 0.0, 100.0);
        let k = 2.0 * 4.0 * (20.0f32).to_radians().tan() / 100.0;
        assert!((c.camera.to.x + 10.0 * k).abs() < 1e-5, "the image follows the cursor");
        c.zoom(1.0);
        assert!(((c.camera.from - c.camera.to).length() - 3.6).abs() < 1e-5);
        let before = c.camera.from;
        c.fly(1.0, 0.0, 0.0, 1.0);
        assert!(((before - c.camera.from).length() - c.fly_speed).abs() < 1e-4);
        c.frame((Vec3::ZERO, Vec3::ONE));
        assert_eq!(c.camera, Camera::framing((Vec3::ZERO, Vec3::ONE)));
    }
}
