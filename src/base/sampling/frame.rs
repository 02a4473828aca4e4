//! Orthonormal shading frames. Twin of `frame_from_normal` in `shaders/lib/sampling.glsl`.
use glam::Vec3;

/// A right-handed orthonormal frame whose `normal` is local +z.
#[derive(Debug, Clone, Copy)]
pub struct Frame {
    pub tangent: Vec3,
    pub bitangent: Vec3,
    pub normal: Vec3,
}

impl Frame {
    /// Branchless construction of Duff et al. 2017 ("Building an Orthonormal Basis,
    /// Revisited"): continuous except at n.z = 0 sign flips, no normalisation needed.
    pub fn from_normal(n: Vec3) -> Frame {
        let sign = 1.0f32.copysign(n.z);
        let a = -1.0 / (sign + n.z);
        let b = n.x * n.y * a;
        Frame {
            tangent: Vec3::new(1.0 + sign * n.x * n.x * a, sign * b, -sign * n.x),
            bitangent: Vec3::new(b, sign + n.y * n.y * a, -n.y),
            normal: n,
        }
    }

    pub fn to_local(&self, v: Vec3) -> Vec3 {
        Vec3::new(v.dot(self.tangent), v.dot(self.bitangent), v.dot(self.normal))
    }

    pub fn to_world(&self, v: Vec3) -> Vec3 {
        self.tangent * v.x + self.bitangent * v.y + self.normal * v.z
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frames_are_orthonormal() {
        for n in
            [Vec3::Z, -Vec3::Z, Vec3::X, Vec3::new(0.3, -0.5, 0.8).normalize(), Vec3::new(1e-8, 0.0, -1.0).normalize()]
        {
            let f = Frame::from_normal(n);
            for (a, b) in [(f.tangent, f.bitangent), (f.tangent, f.normal), (f.bitangent, f.normal)] {
                assert!(a.dot(b).abs() < 1e-5);
            }
            for v in [f.tangent, f.bitangent] {
                assert!((v.length() - 1.0).abs() < 1e-5);
            }
            assert!((f.tangent.cross(f.bitangent) - n).length() < 1e-5, "right-handed");
            let w = Vec3::new(0.2, 0.4, -0.7);
            assert!((f.to_world(f.to_local(w)) - w).length() < 1e-5);
        }
    }
}
