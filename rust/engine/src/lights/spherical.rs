//! What a polygon looks like from a point: uniform directions over the spherical triangle a
//! triangle subtends (Arvo), and the exact irradiance of a uniformly emitting polygon
//! (Lambert's formula).

use glam::{Vec2, Vec3};

/// Smallest solid angle (sr) sampled as a spherical triangle; below it Arvo's construction
/// loses precision and area sampling is as good.
pub const MIN_SPHERICAL_TRIANGLE: f32 = 1e-4;

/// A direction uniformly distributed over the spherical triangle that `tri` subtends from `p`
/// (Arvo 1995), with that solid angle; `None` when it is below [`MIN_SPHERICAL_TRIANGLE`].
/// Computed in double precision: thin triangles seen at grazing angles lose everything to
/// cancellation in single precision.
pub fn spherical_triangle_sample(p: Vec3, tri: &[Vec3; 3], u: Vec2) -> Option<(Vec3, f32)> {
    use glam::DVec3;
    let pd = p.as_dvec3();
    // A point in (or next to) the triangle's plane sees it edge-on: the spherical triangle
    // degenerates (a point on the triangle itself would see "half the sphere").
    let e1 = tri[1].as_dvec3() - tri[0].as_dvec3();
    let e2 = tri[2].as_dvec3() - tri[0].as_dvec3();
    let nrm = e1.cross(e2);
    let size = nrm.length().sqrt();
    if size == 0.0 || (pd - tri[0].as_dvec3()).dot(nrm / (size * size)).abs() < 1e-4 * size {
        return None;
    }
    let a = (tri[0].as_dvec3() - pd).normalize_or_zero();
    let b = (tri[1].as_dvec3() - pd).normalize_or_zero();
    let c = (tri[2].as_dvec3() - pd).normalize_or_zero();
    if a == DVec3::ZERO || b == DVec3::ZERO || c == DVec3::ZERO {
        return None;
    }
    // Solid angle (Van Oosterom and Strackee), robust for small triangles.
    let num = a.dot(b.cross(c)).abs();
    let den = 1.0 + a.dot(b) + b.dot(c) + c.dot(a);
    let mut omega = 2.0 * num.atan2(den);
    if omega < 0.0 {
        omega += 2.0 * std::f64::consts::PI;
    }
    if !(omega >= MIN_SPHERICAL_TRIANGLE as f64) {
        return None;
    }
    // Interior angle at `a` from the normals of the great circles through its edges.
    let nab = a.cross(b).normalize_or_zero();
    let nca = c.cross(a).normalize_or_zero();
    if nab == DVec3::ZERO || nca == DVec3::ZERO {
        return None;
    }
    let alpha = (-nab.dot(nca)).clamp(-1.0, 1.0).acos();
    let cos_c = a.dot(b);
    let area_hat = u.x as f64 * omega;
    let (s, t) = (area_hat - alpha).sin_cos();
    let (sin_a, cos_a) = alpha.sin_cos();
    let uu = t - cos_a;
    let vv = s + sin_a * cos_c;
    let q_den = (vv * s + uu * t) * sin_a;
    if q_den == 0.0 {
        return None;
    }
    let q = (((vv * t - uu * s) * cos_a - vv) / q_den).clamp(-1.0, 1.0);
    let perp = (c - a * c.dot(a)).normalize_or_zero();
    let c_hat = a * q + perp * (1.0 - q * q).max(0.0).sqrt();
    let z = 1.0 - u.y as f64 * (1.0 - c_hat.dot(b));
    let perp_b = (c_hat - b * c_hat.dot(b)).normalize_or_zero();
    let dir = (b * z + perp_b * (1.0 - z * z).max(0.0).sqrt()).normalize_or_zero();
    if dir == DVec3::ZERO || !dir.is_finite() {
        return None;
    }
    Some((dir.as_vec3(), omega as f32))
}

/// Irradiance at `p` (normal `n`) from a polygon of uniform radiance `l` (Lambert's formula),
/// clipped to the hemisphere above `p` first. Double precision: the formula sums angles of
/// nearly parallel edges.
pub fn polygon_irradiance(p: Vec3, n: Vec3, poly: &[Vec3], l: Vec3) -> Vec3 {
    use glam::DVec3;
    let pd = p.as_dvec3();
    let nd = n.as_dvec3();
    // Sutherland–Hodgman against the tangent plane.
    let mut clipped: Vec<DVec3> = Vec::with_capacity(poly.len() + 2);
    let verts: Vec<DVec3> = poly.iter().map(|v| v.as_dvec3() - pd).collect();
    let eps = 1e-9 * verts.iter().fold(0.0f64, |a, v| a.max(v.length())).max(1e-30);
    for i in 0..verts.len() {
        let a = verts[i];
        let b = verts[(i + 1) % verts.len()];
        let (da, db) = (a.dot(nd) - eps, b.dot(nd) - eps);
        if da >= 0.0 {
            clipped.push(a);
        }
        if (da >= 0.0) != (db >= 0.0) {
            clipped.push(a + (b - a) * (da / (da - db)));
        }
    }
    if clipped.len() < 3 {
        return Vec3::ZERO;
    }
    let mut sum = 0.0f64;
    for i in 0..clipped.len() {
        let a = clipped[i].normalize();
        let b = clipped[(i + 1) % clipped.len()].normalize();
        let c = a.cross(b);
        let len = c.length();
        if len <= 0.0 {
            continue;
        }
        let angle = len.atan2(a.dot(b));
        sum += angle * nd.dot(c / len);
    }
    l * (0.5 * sum.abs()) as f32
}
