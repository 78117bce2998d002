use glam::Vec3;

/// Orthonormal frame around a unit normal (Duff et al. 2017, branchless and continuous almost
/// everywhere). `to_world(v)` maps local `(x, y, z)` with `z` along the normal.
#[derive(Clone, Copy, Debug)]
pub struct Frame {
    pub t: Vec3,
    pub b: Vec3,
    pub n: Vec3,
}

impl Frame {
    pub fn from_normal(n: Vec3) -> Self {
        let sign = 1.0f32.copysign(n.z);
        let a = -1.0 / (sign + n.z);
        let b = n.x * n.y * a;
        let t = Vec3::new(1.0 + sign * n.x * n.x * a, sign * b, -sign * n.x);
        let bb = Vec3::new(b, sign + n.y * n.y * a, -n.y);
        Self { t, b: bb, n }
    }

    #[inline]
    pub fn to_world(&self, v: Vec3) -> Vec3 {
        self.t * v.x + self.b * v.y + self.n * v.z
    }

    #[inline]
    pub fn to_local(&self, v: Vec3) -> Vec3 {
        Vec3::new(v.dot(self.t), v.dot(self.b), v.dot(self.n))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frames_are_orthonormal_for_all_normals() {
        let mut rng = crate::sampling::Rng::new(7, 0);
        for i in 0..10_000 {
            let n = if i < 6 {
                [Vec3::X, Vec3::NEG_X, Vec3::Y, Vec3::NEG_Y, Vec3::Z, Vec3::NEG_Z][i]
            } else {
                crate::sampling::uniform_sphere(rng.next_2d())
            };
            let f = Frame::from_normal(n);
            for (a, b) in [(f.t, f.b), (f.b, f.n), (f.n, f.t)] {
                assert!(a.dot(b).abs() < 1e-5);
            }
            for v in [f.t, f.b, f.n] {
                assert!((v.length() - 1.0).abs() < 1e-5);
            }
            assert!((f.t.cross(f.b) - f.n).length() < 1e-4, "right-handed");
            let v = Vec3::new(0.3, -0.2, 0.9);
            assert!((f.to_local(f.to_world(v)) - v).length() < 1e-5);
        }
    }
}
