use glam::Vec3;

/// A ray `origin + t * dir` for `t` in `[0, t_max)`. `dir` need not be normalized, but every
/// stage of photonbake passes unit directions so that `t` is a distance in metres.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ray {
    pub origin: Vec3,
    pub dir: Vec3,
    /// Exclusive upper bound of the hit distance, in units of `dir`'s length.
    pub t_max: f32,
}

impl Ray {
    pub fn new(origin: Vec3, dir: Vec3) -> Self {
        Self { origin, dir, t_max: f32::INFINITY }
    }

    pub fn segment(origin: Vec3, dir: Vec3, t_max: f32) -> Self {
        Self { origin, dir, t_max }
    }

    #[inline]
    pub fn at(&self, t: f32) -> Vec3 {
        self.origin + self.dir * t
    }
}
