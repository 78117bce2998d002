//! Bounds of a triangle clipped to a box, for the "perfect splits" of Wald and Havran: a
//! triangle that straddles a split plane is re-bounded on each side by the part of it that
//! really lies there, not by its bounding box cut in two.

use crate::geometry::Aabb;
use glam::Vec3;

const MAX_POLY: usize = 9; // a triangle clipped by 6 planes has at most 9 vertices

/// Bounds of `tri ∩ b`; empty when they do not overlap.
pub fn clipped_triangle_bounds(tri: &[Vec3; 3], b: &Aabb) -> Aabb {
    let mut poly = [Vec3::ZERO; MAX_POLY];
    let mut n = 3;
    poly[..3].copy_from_slice(tri);
    let mut next = [Vec3::ZERO; MAX_POLY];
    for axis in 0..3 {
        for (bound, keep_above) in [(b.min[axis], true), (b.max[axis], false)] {
            let inside = |p: &Vec3| if keep_above { p[axis] >= bound } else { p[axis] <= bound };
            let mut m = 0;
            for i in 0..n {
                let a = poly[i];
                let c = poly[(i + 1) % n];
                let ia = inside(&a);
                let ic = inside(&c);
                if ia {
                    next[m] = a;
                    m += 1;
                }
                if ia != ic && m < MAX_POLY {
                    let t = (bound - a[axis]) / (c[axis] - a[axis]);
                    let mut p = a + (c - a) * t;
                    p[axis] = bound; // exactly on the plane, whatever the rounding
                    next[m] = p;
                    m += 1;
                }
            }
            n = m;
            if n == 0 {
                return Aabb::EMPTY;
            }
            poly[..n].copy_from_slice(&next[..n]);
        }
    }
    let mut out = Aabb::EMPTY;
    for p in &poly[..n] {
        out.grow(*p);
    }
    // Rounding in the interpolation must not leak outside the box.
    out.intersection(b)
}

/// [`clipped_triangle_bounds`] grown by a few ulps and cut back to `b`: the clip's rounding can
/// shrink the true bounds by an ulp, and a builder that trusted them could drop a triangle from
/// a leaf that a ray then crosses.
pub fn conservative_clipped_bounds(tri: &[Vec3; 3], b: &Aabb) -> Aabb {
    let c = clipped_triangle_bounds(tri, b);
    if c.is_empty() {
        return c;
    }
    let slack = (c.min.abs().max(c.max.abs())) * (8.0 * f32::EPSILON);
    Aabb::new(c.min - slack, c.max + slack).intersection(b)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clipping_keeps_only_the_part_inside() {
        let tri = [Vec3::new(0.0, 0.0, 0.0), Vec3::new(2.0, 0.0, 0.0), Vec3::new(0.0, 2.0, 0.0)];
        let b = Aabb::new(Vec3::new(1.0, -1.0, -1.0), Vec3::new(3.0, 3.0, 1.0));
        let c = clipped_triangle_bounds(&tri, &b);
        assert_eq!(c.min, Vec3::new(1.0, 0.0, 0.0));
        assert!((c.max - Vec3::new(2.0, 1.0, 0.0)).length() < 1e-6);
        let far = Aabb::new(Vec3::splat(5.0), Vec3::splat(6.0));
        assert!(clipped_triangle_bounds(&tri, &far).is_empty());
    }
}
