//! Watertight ray–triangle intersection (Woop, Benthin and Wald, JCGT 2013): a ray through a
//! shared edge or vertex hits at least one of the triangles that share it, never zero.

use glam::Vec3;

/// Per-ray constants of the watertight test: the dominant axis `KZ` (a const parameter of the
/// test, so the permutation costs nothing per triangle) and the shear that maps the ray onto
/// the +z axis.
#[derive(Clone, Copy, Debug)]
pub struct RayPrecomp {
    pub kz: usize,
    pub sx: f32,
    pub sy: f32,
    pub sz: f32,
}

/// The dominant axis of a direction.
#[inline]
pub fn dominant_axis(dir: Vec3) -> usize {
    let a = dir.abs();
    if a.x >= a.y && a.x >= a.z {
        0
    } else if a.y >= a.z {
        1
    } else {
        2
    }
}

impl RayPrecomp {
    #[inline]
    pub fn new(dir: Vec3) -> Self {
        let kz = dominant_axis(dir);
        let (kx, ky) = ((kz + 1) % 3, (kz + 2) % 3);
        let d = dir.to_array();
        Self { kz, sx: d[kx] / d[kz], sy: d[ky] / d[kz], sz: 1.0 / d[kz] }
    }
}

/// Hit distance and barycentric coordinates `(u, v)` of vertices 1 and 2.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TriangleHit {
    pub t: f32,
    pub u: f32,
    pub v: f32,
}

#[inline(always)]
fn perm<const KZ: usize>(p: Vec3) -> (f32, f32, f32) {
    match KZ {
        0 => (p.y, p.z, p.x),
        1 => (p.z, p.x, p.y),
        _ => (p.x, p.y, p.z),
    }
}

/// Returns the hit with `0 < t < t_max`, if any. Both faces are hit (the caller decides what a
/// back face means). `KZ` must equal `pre.kz`.
///
/// The original test swaps the two minor axes when the ray points down its dominant axis, to
/// keep the winding; accepting both faces makes that unnecessary (a swap only flips the sign of
/// all three edge functions).
#[inline(always)]
pub fn intersect_triangle_kz<const KZ: usize>(
    origin: Vec3,
    pre: &RayPrecomp,
    t_max: f32,
    v0: Vec3,
    v1: Vec3,
    v2: Vec3,
) -> Option<TriangleHit> {
    let (ax0, ay0, az0) = perm::<KZ>(v0 - origin);
    let (bx0, by0, bz0) = perm::<KZ>(v1 - origin);
    let (cx0, cy0, cz0) = perm::<KZ>(v2 - origin);
    let ax = ax0 - pre.sx * az0;
    let ay = ay0 - pre.sy * az0;
    let bx = bx0 - pre.sx * bz0;
    let by = by0 - pre.sy * bz0;
    let cx = cx0 - pre.sx * cz0;
    let cy = cy0 - pre.sy * cz0;
    let mut u = cx * by - cy * bx;
    let mut v = ax * cy - ay * cx;
    let mut w = bx * ay - by * ax;
    // An edge function that rounds to exactly zero is recomputed in double precision, which is
    // what makes the test watertight.
    if u == 0.0 || v == 0.0 || w == 0.0 {
        u = (cx as f64 * by as f64 - cy as f64 * bx as f64) as f32;
        v = (ax as f64 * cy as f64 - ay as f64 * cx as f64) as f32;
        w = (bx as f64 * ay as f64 - by as f64 * ax as f64) as f32;
    }
    hit_from_edge_functions(u, v, w, [az0, bz0, cz0], pre.sz, t_max)
}

/// The rest of the watertight test once its edge functions `u, v, w` are known: the sign test,
/// the hit distance from the vertices' offsets from the origin along the dominant axis (`z`)
/// and the ray's `sz`, and its range `0 < t < t_max`.
#[inline(always)]
pub(crate) fn hit_from_edge_functions(u: f32, v: f32, w: f32, z: [f32; 3], sz: f32, t_max: f32) -> Option<TriangleHit> {
    if (u < 0.0 || v < 0.0 || w < 0.0) && (u > 0.0 || v > 0.0 || w > 0.0) {
        return None;
    }
    let det = u + v + w;
    if det == 0.0 {
        return None;
    }
    let t_scaled = (u * z[0] + v * z[1] + w * z[2]) * sz;
    // Compare t against (0, t_max) without dividing: the sign of det decides the direction.
    if det < 0.0 {
        if t_scaled >= 0.0 || t_scaled < t_max * det {
            return None;
        }
    } else if t_scaled <= 0.0 || t_scaled > t_max * det {
        return None;
    }
    let inv = 1.0 / det;
    let t = t_scaled * inv;
    if !(t < t_max) {
        return None;
    }
    Some(TriangleHit { t, u: v * inv, v: w * inv })
}

/// [`intersect_triangle_kz`] with the axis chosen at run time.
#[inline]
pub fn intersect_triangle(origin: Vec3, pre: &RayPrecomp, t_max: f32, v0: Vec3, v1: Vec3, v2: Vec3) -> Option<TriangleHit> {
    match pre.kz {
        0 => intersect_triangle_kz::<0>(origin, pre, t_max, v0, v1, v2),
        1 => intersect_triangle_kz::<1>(origin, pre, t_max, v0, v1, v2),
        _ => intersect_triangle_kz::<2>(origin, pre, t_max, v0, v1, v2),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn hit(o: Vec3, d: Vec3, v: [Vec3; 3]) -> Option<TriangleHit> {
        intersect_triangle(o, &RayPrecomp::new(d), f32::INFINITY, v[0], v[1], v[2])
    }

    #[test]
    fn centre_hit_has_expected_distance_and_barycentrics() {
        let tri = [Vec3::new(0.0, 0.0, 0.0), Vec3::new(1.0, 0.0, 0.0), Vec3::new(0.0, 1.0, 0.0)];
        for (o, d) in [(Vec3::new(0.25, 0.25, 2.0), Vec3::NEG_Z), (Vec3::new(0.25, 0.25, -2.0), Vec3::Z)] {
            let h = hit(o, d, tri).unwrap();
            assert!((h.t - 2.0).abs() < 1e-6);
            assert!((h.u - 0.25).abs() < 1e-6 && (h.v - 0.25).abs() < 1e-6);
        }
        // Oblique rays along every dominant axis, both signs.
        for d in [Vec3::new(-0.9, 0.1, -0.2), Vec3::new(0.2, 0.9, -0.3), Vec3::new(0.1, -0.95, -0.2)] {
            let d = d.normalize();
            let target = Vec3::new(0.2, 0.3, 0.0);
            let h = hit(target - d * 3.0, d, tri).unwrap();
            assert!((h.t - 3.0).abs() < 1e-5, "{d:?}");
            assert!((h.u - 0.2).abs() < 1e-5 && (h.v - 0.3).abs() < 1e-5, "{d:?} {h:?}");
        }
        assert!(hit(Vec3::new(0.25, 0.25, 2.0), Vec3::Z, tri).is_none());
        assert!(hit(Vec3::new(1.25, 0.25, 2.0), Vec3::NEG_Z, tri).is_none());
        let short = intersect_triangle(Vec3::new(0.25, 0.25, 2.0), &RayPrecomp::new(Vec3::NEG_Z), 1.5, tri[0], tri[1], tri[2]);
        assert!(short.is_none(), "t_max is exclusive of hits beyond it");
    }

    #[test]
    fn shared_edges_and_vertices_are_never_missed() {
        // A fan of triangles around a vertex, and rays through the vertex and the shared edges.
        let c = Vec3::new(0.1, 0.2, 0.0);
        let n = 7;
        let ring: Vec<Vec3> = (0..n)
            .map(|i| {
                let a = i as f32 / n as f32 * std::f32::consts::TAU + 0.3;
                c + Vec3::new(a.cos(), a.sin(), 0.0) * (1.0 + 0.1 * i as f32)
            })
            .collect();
        let tris: Vec<[Vec3; 3]> = (0..n).map(|i| [c, ring[i], ring[(i + 1) % n]]).collect();
        let mut targets = vec![c];
        for i in 0..n {
            for s in [0.1f32, 0.37, 0.5, 0.81] {
                targets.push(c + (ring[i] - c) * s);
            }
        }
        let mut rng = crate::sampling::Rng::new(1, 2);
        for target in targets {
            for _ in 0..50 {
                let o = target + crate::sampling::uniform_sphere(rng.next_2d()) * 3.0;
                let d = (target - o).normalize();
                // Watertight: a ray through a shared edge or vertex is never missed by all of
                // the triangles that share it (rounding may let two report it).
                let hits = tris.iter().filter(|t| hit(o, d, **t).is_some()).count();
                assert!(hits >= 1, "target {target:?} from {o:?} slipped through");
                if target != c {
                    assert!(hits <= 2, "target {target:?} hit {hits} times");
                }
            }
        }
    }
}
