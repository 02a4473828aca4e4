use glam::Vec3;

/// A pinhole camera: `vfov` is the full vertical field of view in degrees.
#[derive(Debug, Clone, PartialEq)]
pub struct Camera {
    pub from: Vec3,
    pub to: Vec3,
    pub up: Vec3,
    pub vfov: f32,
}

impl Camera {
    /// Looks at the centre of `bounds` along −Z from in front of their +Z face, just far
    /// enough back that a 40° view (of a square image) holds the face's width and height.
    pub fn framing((lo, hi): (Vec3, Vec3)) -> Camera {
        let center = 0.5 * (lo + hi);
        let half = (0.5 * (hi - lo)).max(Vec3::splat(1e-3));
        let vfov = 40.0f32;
        let distance = half.x.max(half.y) / (0.5 * vfov.to_radians()).tan() + half.z;
        Camera { from: center + Vec3::new(0.0, 0.0, distance), to: center, up: Vec3::Y, vfov }
    }

    /// The unit direction of the camera ray through image position (x, y) in pixels of a
    /// width × height image (row 0 at the top). Twin of `camera_ray_direction` in
    /// `shaders/raygen.rgen.glsl`.
    pub fn ray_direction(&self, width: u32, height: u32, x: f32, y: f32) -> Option<Vec3> {
        let (forward, right, up) = self.basis()?;
        let t = (0.5 * self.vfov.to_radians()).tan();
        let aspect = width as f32 / height as f32;
        let nx = x / width as f32 * 2.0 - 1.0;
        let ny = y / height as f32 * 2.0 - 1.0;
        Some((forward + nx * aspect * t * right - ny * t * up).normalize())
    }

    /// Orthonormal (forward, right, up) of the camera, or `None` if `from == to` or `up` is
    /// parallel to the view direction.
    pub fn basis(&self) -> Option<(Vec3, Vec3, Vec3)> {
        let forward = (self.to - self.from).try_normalize()?;
        let right = forward.cross(self.up).try_normalize()?;
        let up = right.cross(forward);
        Some((forward, right, up))
    }
}
