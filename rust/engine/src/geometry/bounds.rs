use glam::Vec3;

/// Axis-aligned bounding box. The empty box has `min = +inf`, `max = -inf`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Aabb {
    pub min: Vec3,
    pub max: Vec3,
}

impl Default for Aabb {
    fn default() -> Self {
        Self::EMPTY
    }
}

impl Aabb {
    pub const EMPTY: Aabb = Aabb { min: Vec3::splat(f32::INFINITY), max: Vec3::splat(f32::NEG_INFINITY) };

    pub fn new(min: Vec3, max: Vec3) -> Self {
        Self { min, max }
    }

    pub fn from_points<'a>(points: impl IntoIterator<Item = &'a Vec3>) -> Self {
        let mut b = Self::EMPTY;
        for p in points {
            b.grow(*p);
        }
        b
    }

    #[inline]
    pub fn grow(&mut self, p: Vec3) {
        self.min = self.min.min(p);
        self.max = self.max.max(p);
    }

    #[inline]
    pub fn union(&self, o: &Aabb) -> Aabb {
        Aabb { min: self.min.min(o.min), max: self.max.max(o.max) }
    }

    #[inline]
    pub fn intersection(&self, o: &Aabb) -> Aabb {
        Aabb { min: self.min.max(o.min), max: self.max.min(o.max) }
    }

    pub fn is_empty(&self) -> bool {
        self.min.x > self.max.x || self.min.y > self.max.y || self.min.z > self.max.z
    }

    pub fn extent(&self) -> Vec3 {
        if self.is_empty() {
            Vec3::ZERO
        } else {
            self.max - self.min
        }
    }

    pub fn center(&self) -> Vec3 {
        (self.min + self.max) * 0.5
    }

    /// Length of the diagonal in metres (0 for an empty box).
    pub fn diagonal(&self) -> f32 {
        self.extent().length()
    }

    /// Surface area in m² (0 for an empty box); the SAH's probability measure.
    pub fn surface_area(&self) -> f32 {
        let e = self.extent();
        2.0 * (e.x * e.y + e.y * e.z + e.z * e.x)
    }

    pub fn max_axis(&self) -> usize {
        let e = self.extent();
        if e.x >= e.y && e.x >= e.z {
            0
        } else if e.y >= e.z {
            1
        } else {
            2
        }
    }

    pub fn contains(&self, p: Vec3) -> bool {
        p.cmpge(self.min).all() && p.cmple(self.max).all()
    }

    /// [`Aabb::clip_ray`] with the box grown by a few ulps, so that rounding never drops a ray
    /// that grazes the box (a hit on the box's own faces, as a scene's outer wall is).
    #[inline]
    pub fn clip_ray_conservative(&self, origin: Vec3, inv_dir: Vec3, t_max: f32) -> Option<(f32, f32)> {
        let slack = (self.min.abs().max(self.max.abs())) * (16.0 * f32::EPSILON);
        Aabb::new(self.min - slack, self.max + slack).clip_ray(origin, inv_dir, t_max)
    }

    /// Slab test; returns the parametric interval of the ray inside the box, if any.
    #[inline]
    pub fn clip_ray(&self, origin: Vec3, inv_dir: Vec3, t_max: f32) -> Option<(f32, f32)> {
        let t0 = (self.min - origin) * inv_dir;
        let t1 = (self.max - origin) * inv_dir;
        // NaN (0 * inf, a ray in the slab's plane) is dropped by min/max below.
        let tn = t0.min(t1);
        let tf = t0.max(t1);
        let t_near = tn.x.max(tn.y).max(tn.z).max(0.0);
        let t_far = tf.x.min(tf.y).min(tf.z).min(t_max);
        if t_near <= t_far {
            Some((t_near, t_far))
        } else {
            None
        }
    }
}
