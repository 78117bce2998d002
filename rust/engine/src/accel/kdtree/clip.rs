//! Bounds of a triangle clipped to a box, for the "perfect splits" of Wald and Havran: a
//! triangle that straddles a split plane is re-bounded on each side by the part of it that
//! really lies there, not by its bounding box cut in two.

use crate::geometry::Aabb;
use glam::Vec3;

const MAX_POLY: usize = 9; // a triangle clipped by 6 planes has at most 9 vertices

/// The polygon `tri ∩ b` (Sutherland–Hodgman), its vertex count (0 when they do not overlap).
fn clip_polygon(tri: &[Vec3; 3], b: &Aabb) -> ([Vec3; MAX_POLY], usize) {
    let mut poly = [Vec3::ZERO; MAX_POLY];
    let mut n = 3;
    poly[..3].copy_from_slice(tri);
    let mut next = [Vec3::ZERO; MAX_POLY];
    for axis in 0..3 {
        for (bound, keep_above) in [(b.min[axis], true), (b.max[axis], false)] {
            let inside = |p: &Vec3| if keep_above { p[axis] >= bound } else { p[axis] <= bound };
            // Most planes of a node's box cut none of its triangles: nothing to clip.
            if poly[..n].iter().all(inside) {
                continue;
            }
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
                    next[m] = on_plane(a, c, axis, bound);
                    m += 1;
                }
            }
            n = m;
            if n == 0 {
                return (poly, 0);
            }
            poly[..n].copy_from_slice(&next[..n]);
        }
    }
    (poly, n)
}

/// Where the segment `a`–`c` crosses `x[axis] = bound`, exactly on the plane whatever the
/// rounding.
#[inline]
fn on_plane(a: Vec3, c: Vec3, axis: usize, bound: f32) -> Vec3 {
    let t = (bound - a[axis]) / (c[axis] - a[axis]);
    let mut p = a + (c - a) * t;
    p[axis] = bound;
    p
}

/// Bounds of `tri ∩ b`; empty when they do not overlap.
pub fn clipped_triangle_bounds(tri: &[Vec3; 3], b: &Aabb) -> Aabb {
    let (poly, n) = clip_polygon(tri, b);
    let mut out = Aabb::EMPTY;
    for p in &poly[..n] {
        out.grow(*p);
    }
    // Rounding in the interpolation must not leak outside the box.
    out.intersection(b)
}

/// The bounds of `tri ∩ b` below and above the plane `x[axis] = pos` that splits `b`, each cut
/// to its half of `b`, from one clip: the polygon clipped to `b` is cut by the plane only to
/// bound its two parts. Vertices of the triangle that lie in a part are its bounds' exact
/// values; see [`widen`] for the rounding of the others.
pub fn split_parts(tri: &[Vec3; 3], b: &Aabb, axis: usize, pos: f32) -> [Aabb; 2] {
    let (poly, n) = clip_polygon(tri, b);
    let (mut below, mut above) = (Aabb::EMPTY, Aabb::EMPTY);
    for i in 0..n {
        let (a, c) = (poly[i], poly[(i + 1) % n]);
        if a[axis] <= pos {
            below.grow(a);
        }
        if a[axis] >= pos {
            above.grow(a);
        }
        if (a[axis] < pos && c[axis] > pos) || (a[axis] > pos && c[axis] < pos) {
            let p = on_plane(a, c, axis, pos);
            below.grow(p);
            above.grow(p);
        }
    }
    let [lb, rb] = split_box(b, axis, pos);
    [below.intersection(&lb), above.intersection(&rb)]
}

/// The halves of `b` below and above `x[axis] = pos`.
pub fn split_box(b: &Aabb, axis: usize, pos: f32) -> [Aabb; 2] {
    let (mut lb, mut rb) = (*b, *b);
    lb.max[axis] = pos;
    rb.min[axis] = pos;
    [lb, rb]
}

/// [`split_parts`], each part [`widen`]ed: bounds no clipping error can escape.
#[cfg(test)]
pub fn conservative_split_bounds(tri: &[Vec3; 3], b: &Aabb, axis: usize, pos: f32) -> (Aabb, Aabb) {
    let [l, r] = split_parts(tri, b, axis, pos);
    let [lb, rb] = split_box(b, axis, pos);
    (widen(l, tri, &lb), widen(r, tri, &rb))
}

/// Bounds grown by a few ulps of the triangle's coordinates and cut back to `b`: each clip
/// rounds by about an ulp of the coordinates it interpolates between, and a builder that
/// trusted bounds shrunk by that could drop a triangle from a leaf that a ray then crosses.
pub fn widen(c: Aabb, tri: &[Vec3; 3], b: &Aabb) -> Aabb {
    if c.is_empty() {
        return c;
    }
    let magnitude = tri[0].abs().max(tri[1].abs()).max(tri[2].abs()).max(c.min.abs()).max(c.max.abs());
    let slack = magnitude * (16.0 * f32::EPSILON);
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

    #[test]
    fn split_bounds_hold_what_clipping_to_each_half_holds() {
        let mut r = crate::sampling::Rng::new(3, 3);
        let mut v = || Vec3::new(r.next_f32(), r.next_f32(), r.next_f32()) * 4.0 - 2.0;
        for _ in 0..20_000 {
            let tri = [v(), v(), v()];
            let (p, q) = (v(), v());
            let b = Aabb::new(p.min(q), p.max(q));
            let axis = (tri[0].x.to_bits() % 3) as usize;
            let pos = b.min[axis] + (b.max[axis] - b.min[axis]) * 0.37;
            let (mut lb, mut rb) = (b, b);
            lb.max[axis] = pos;
            rb.min[axis] = pos;
            let (below, above) = conservative_split_bounds(&tri, &b, axis, pos);
            for (got, half) in [(below, lb), (above, rb)] {
                let want = clipped_triangle_bounds(&tri, &half);
                if want.is_empty() {
                    continue;
                }
                // At least the clip of that half (itself rounded by an ulp or so); inside it.
                let slack = tri[0].abs().max(tri[1].abs()).max(tri[2].abs()) * (2.0 * f32::EPSILON);
                assert!(!got.is_empty(), "{tri:?} {half:?}");
                assert!(got.min.cmple(want.min + slack).all() && got.max.cmpge(want.max - slack).all(), "{got:?} vs {want:?}");
                assert!(got.min.cmpge(half.min).all() && got.max.cmple(half.max).all());
            }
        }
    }
}
