//! Every emitter in Cycles' units, with the two samplers each needs: light samples for direct
//! lighting at a surface point (stratified by the caller), and photon emission (flux
//! proportional to the emitter's power, optionally aimed at the specular objects for caustics).

use crate::geometry::Frame;
use crate::render_scene::RenderScene;
use crate::sampling::{
    concentric_disk, cosine_hemisphere, sample_prefix_sum, uniform_cone, uniform_cone_pdf, uniform_sphere, uniform_triangle,
};
use crate::scene::{AreaShape, LightKind, Scene};
use glam::{Vec2, Vec3};
use std::f32::consts::PI;

pub mod mesh_importance;

/// Blender's spot mask: `smoothstep((cos φ − cos(size/2)) / ((1 − cos(size/2)) · blend))`,
/// a hard edge when `blend` is 0.
pub fn spot_attenuation(cos_phi: f32, cos_half: f32, blend: f32) -> f32 {
    if cos_phi <= cos_half {
        return 0.0;
    }
    if blend <= 0.0 {
        return 1.0;
    }
    let x = ((cos_phi - cos_half) / ((1.0 - cos_half) * blend)).clamp(0.0, 1.0);
    x * x * (3.0 - 2.0 * x)
}

#[derive(Clone, Debug)]
pub enum EmitterKind {
    /// Intensity `intensity` W/sr; a radius > 0 is a disk facing the lit point.
    Point { position: Vec3, intensity: Vec3, radius: f32 },
    Spot { position: Vec3, axis: Vec3, cos_half: f32, blend: f32, intensity: Vec3, radius: f32 },
    /// `to_light` is the unit direction towards the sun; `cos_half` of its angular radius;
    /// `irradiance` W/m² on a surface facing it.
    Sun { to_light: Vec3, cos_half: f32, irradiance: Vec3 },
    /// One-sided, emitting along `normal`; `half` are half extents along the axes (radii for
    /// disks and ellipses).
    Area { center: Vec3, axis_x: Vec3, axis_y: Vec3, normal: Vec3, half: Vec2, round: bool, radiance: Vec3, area: f32 },
    /// The emissive triangles of one object, sampled by area through a prefix sum (for direct
    /// light, by [`mesh_importance`] where it has few enough triangles). `orientation` is +1 or -1
    /// when they form a closed surface wound outwards or inwards, 0 when they do not.
    Mesh { object: u32, tris: Vec<u32>, cdf: Vec<f32>, area: f32, orientation: f32 },
    /// Uniform environment radiance.
    World { radiance: Vec3 },
}

#[derive(Clone, Debug)]
pub struct Emitter {
    pub name: String,
    pub kind: EmitterKind,
    /// Total emitted flux, W per channel (what photons are shared by).
    pub flux: Vec3,
}

/// One light sample seen from a surface point.
#[derive(Clone, Copy, Debug)]
pub struct LightSample {
    pub wi: Vec3,
    /// Point on the light (for the shadow ray), or `None` for distant lights.
    pub target: Option<Vec3>,
    /// Normal and offset of the emitting surface at `target` when it is scene geometry (a mesh
    /// light): the shadow ray must end just off it.
    pub target_surface: Option<(Vec3, f32)>,
    /// Irradiance estimate `L · cos θ / pdf` without visibility, W/m².
    pub irradiance: Vec3,
}

/// A photon leaving a light: it carries `power` (to be divided by the light's emitted count).
#[derive(Clone, Copy, Debug)]
pub struct PhotonRay {
    pub origin: Vec3,
    pub dir: Vec3,
    pub power: Vec3,
    /// For surface emitters, the emitting triangle or plane normal (to offset the origin).
    pub surface: Option<(Vec3, f32)>,
}

/// A sphere that caustic photons are aimed at (a specular object's bounds).
#[derive(Clone, Copy, Debug)]
pub struct Target {
    pub center: Vec3,
    pub radius: f32,
    /// Mixture weight (sums to 1 over all targets).
    pub weight: f32,
}

fn luminance(c: Vec3) -> f32 {
    0.2126 * c.x + 0.7152 * c.y + 0.0722 * c.z
}

impl Emitter {
    /// Whether direct lighting needs a single sample (a delta light).
    pub fn is_delta(&self) -> bool {
        match &self.kind {
            EmitterKind::Point { radius, .. } | EmitterKind::Spot { radius, .. } => *radius == 0.0,
            EmitterKind::Sun { cos_half, .. } => *cos_half >= 1.0,
            _ => false,
        }
    }

    /// Luminance of the flux, the share of photons this emitter gets.
    pub fn power(&self) -> f32 {
        luminance(self.flux).max(0.0)
    }

    /// The irradiance at `(p, n)` ignoring occlusion, computed exactly, for emitters where that
    /// is cheap (area lights, mesh lights of few triangles); `None` for the others. Direct
    /// lighting then estimates only the visible fraction by shadow rays (a ratio estimator):
    /// exact where nothing is in the way, and no noise from the light's shape.
    pub fn unoccluded_irradiance(&self, rs: &RenderScene, p: Vec3, n: Vec3) -> Option<Vec3> {
        match &self.kind {
            EmitterKind::Area { center, axis_x, axis_y, normal, half, round, radiance, .. } => {
                // One-sided: nothing reaches a point behind the emitting face.
                if (p - *center).dot(*normal) <= 0.0 {
                    return Some(Vec3::ZERO);
                }
                let poly: Vec<Vec3> = if *round {
                    let k = ROUND_SIDES as f32;
                    // Radii scaled so that the polygon has the ellipse's area.
                    let scale = (PI / (0.5 * k * (2.0 * PI / k).sin())).sqrt();
                    (0..ROUND_SIDES)
                        .map(|i| {
                            let a = i as f32 / k * 2.0 * PI;
                            *center + *axis_x * (a.cos() * half.x * scale) + *axis_y * (a.sin() * half.y * scale)
                        })
                        .collect()
                } else {
                    [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)]
                        .iter()
                        .map(|(sx, sy)| *center + *axis_x * (sx * half.x) + *axis_y * (sy * half.y))
                        .collect()
                };
                Some(polygon_irradiance(p, n, &poly, *radiance))
            }
            EmitterKind::Mesh { tris, .. } if tris.len() <= MAX_ANALYTIC_TRIANGLES => {
                let mut e = Vec3::ZERO;
                for &t in tris {
                    let v = rs.tree.triangle(t);
                    e += polygon_irradiance(p, n, v, rs.materials[rs.tris[t as usize].material as usize].emission);
                }
                Some(e)
            }
            _ => None,
        }
    }

    /// A direct-lighting sample at point `p` with normal `n`, from `u ∈ [0,1)²`.
    pub fn sample(&self, rs: &RenderScene, p: Vec3, n: Vec3, u: Vec2) -> Option<LightSample> {
        match &self.kind {
            EmitterKind::Point { position, intensity, radius } => point_like(p, n, *position, *intensity, *radius, u, 1.0),
            EmitterKind::Spot { position, axis, cos_half, blend, intensity, radius } => {
                let to_p = (p - *position).normalize_or_zero();
                let att = spot_attenuation(to_p.dot(*axis), *cos_half, *blend);
                if att <= 0.0 {
                    return None;
                }
                point_like(p, n, *position, *intensity, *radius, u, att)
            }
            EmitterKind::Sun { to_light, cos_half, irradiance } => {
                if *cos_half >= 1.0 {
                    let c = n.dot(*to_light);
                    if c <= 0.0 {
                        return None;
                    }
                    return Some(LightSample { wi: *to_light, target: None, target_surface: None, irradiance: *irradiance * c });
                }
                // Radiance of the disc: irradiance / (π sin² of its angular radius).
                let sin2 = 1.0 - cos_half * cos_half;
                let radiance = *irradiance / (PI * sin2);
                let wi = Frame::from_normal(*to_light).to_world(uniform_cone(u, *cos_half));
                let c = n.dot(wi);
                if c <= 0.0 {
                    return None;
                }
                Some(LightSample { wi, target: None, target_surface: None, irradiance: radiance * (c / uniform_cone_pdf(*cos_half)) })
            }
            EmitterKind::Area { center, axis_x, axis_y, normal, half, round, radiance, area } => {
                let q = *center + area_point(*axis_x, *axis_y, *half, *round, u);
                let d = q - p;
                let dist2 = d.length_squared();
                if dist2 <= 0.0 {
                    return None;
                }
                let wi = d / dist2.sqrt();
                let cos_l = -wi.dot(*normal);
                let cos_r = n.dot(wi);
                if cos_l <= 0.0 || cos_r <= 0.0 {
                    return None;
                }
                Some(LightSample { wi, target: Some(q), target_surface: None, irradiance: *radiance * (cos_r * cos_l * area / dist2) })
            }
            EmitterKind::Mesh { tris, cdf, area, .. } => {
                // The triangle by area (prefix sum), then a point of it.
                let (k, rem) = sample_prefix_sum(cdf, u.x);
                let p_tri = rs.tris[tris[k] as usize].area / area;
                sample_mesh_triangle(rs, p, n, tris[k], p_tri, *area, Vec2::new(rem, u.y))
            }
            EmitterKind::World { radiance } => {
                // Cosine-weighted: L cos θ / (cos θ / π) = π L.
                let wi = Frame::from_normal(n).to_world(cosine_hemisphere(u));
                Some(LightSample { wi, target: None, target_surface: None, irradiance: *radiance * PI })
            }
        }
    }

    /// A direct-lighting sample of a mesh light with its triangles picked by `cdf`, the prefix
    /// sum [`mesh_importance::importance_cdf`] made for the point's texel; `None` for other
    /// emitters.
    pub fn sample_mesh_by(&self, rs: &RenderScene, p: Vec3, n: Vec3, u: Vec2, cdf: &[f32]) -> Option<LightSample> {
        let EmitterKind::Mesh { tris, .. } = &self.kind else { return None };
        let total = *cdf.last()?;
        if !(total > 0.0) {
            return None;
        }
        let (k, rem) = sample_prefix_sum(cdf, u.x);
        let w = cdf[k] - if k == 0 { 0.0 } else { cdf[k - 1] };
        let p_tri = w / total;
        sample_mesh_triangle(rs, p, n, tris[k], p_tri, rs.tris[tris[k] as usize].area / p_tri, Vec2::new(rem, u.y))
    }

    /// A photon from this emitter; `u` five uniform numbers. `rs` gives the scene's bounding
    /// sphere for distant lights.
    pub fn emit(&self, rs: &RenderScene, u: [f32; 5]) -> Option<PhotonRay> {
        let u0 = Vec2::new(u[0], u[1]);
        let u1 = Vec2::new(u[2], u[3]);
        match &self.kind {
            EmitterKind::Point { position, .. } => {
                Some(PhotonRay { origin: *position, dir: uniform_sphere(u0), power: self.flux, surface: None })
            }
            EmitterKind::Spot { position, axis, cos_half, blend, intensity, .. } => {
                // Uniform in the cone, weighted by the mask: intensity · att / pdf.
                let local = uniform_cone(u0, *cos_half);
                let att = spot_attenuation(local.z, *cos_half, *blend);
                if att <= 0.0 {
                    return None;
                }
                let dir = Frame::from_normal(*axis).to_world(local);
                Some(PhotonRay { origin: *position, dir, power: *intensity * (att / uniform_cone_pdf(*cos_half)), surface: None })
            }
            EmitterKind::Sun { to_light, cos_half, .. } => {
                let travel = -*to_light;
                let dir = if *cos_half < 1.0 { Frame::from_normal(travel).to_world(uniform_cone(u1, *cos_half)) } else { travel };
                let origin = disk_origin(rs.sphere_center, rs.sphere_radius, travel, u0);
                Some(PhotonRay { origin, dir, power: self.flux, surface: None })
            }
            EmitterKind::Area { center, axis_x, axis_y, normal, half, round, .. } => {
                let origin = *center + area_point(*axis_x, *axis_y, *half, *round, u0);
                let dir = Frame::from_normal(*normal).to_world(cosine_hemisphere(u1));
                Some(PhotonRay { origin, dir, power: self.flux, surface: Some((*normal, 0.0)) })
            }
            EmitterKind::Mesh { tris, cdf, .. } => {
                let (k, rem) = sample_prefix_sum(cdf, u[0]);
                let t = tris[k] as usize;
                let v = rs.tree.triangle(t as u32);
                let b = uniform_triangle(Vec2::new(rem, u[1]));
                let origin = v[0] * (1.0 - b.x - b.y) + v[1] * b.x + v[2] * b.y;
                let a = &rs.tris[t];
                // Two-sided: either face with equal probability.
                let n = if u[4] < 0.5 { a.ng } else { -a.ng };
                let dir = Frame::from_normal(n).to_world(cosine_hemisphere(u1));
                // Each triangle's share of the flux is its own L·π·A·2; the pick was by area.
                let l = rs.materials[a.material as usize].emission;
                let EmitterKind::Mesh { area, .. } = &self.kind else { unreachable!() };
                Some(PhotonRay { origin, dir, power: l * (2.0 * PI * area), surface: Some((n, a.offset)) })
            }
            EmitterKind::World { .. } => {
                let dir = uniform_sphere(u0);
                let origin = disk_origin(rs.sphere_center, rs.sphere_radius, dir, u1);
                Some(PhotonRay { origin, dir, power: self.flux, surface: None })
            }
        }
    }

    /// A photon aimed at the `targets` (specular objects), for the caustic map. The power is
    /// weighted by the mixture pdf of the aiming, so the estimate stays unbiased for every path
    /// whose first segment reaches a target.
    pub fn emit_towards(&self, rs: &RenderScene, targets: &[Target], u: [f32; 6]) -> Option<PhotonRay> {
        if targets.is_empty() {
            return None;
        }
        let pick = |x: f32| -> (usize, f32) {
            let mut acc = 0.0;
            for (i, t) in targets.iter().enumerate() {
                if x < acc + t.weight || i + 1 == targets.len() {
                    return (i, ((x - acc) / t.weight.max(1e-12)).clamp(0.0, 0.999_999));
                }
                acc += t.weight;
            }
            (targets.len() - 1, 0.5)
        };
        // Mixture pdf (solid angle) of aiming from `from` along `dir`.
        let cone_pdf = |from: Vec3, dir: Vec3| -> f32 {
            let mut pdf = 0.0;
            for t in targets {
                let d = t.center - from;
                let dist2 = d.length_squared();
                if dist2 <= t.radius * t.radius {
                    pdf += t.weight / (4.0 * PI);
                    continue;
                }
                let cos_max = (1.0 - t.radius * t.radius / dist2).max(0.0).sqrt();
                if dir.dot(d / dist2.sqrt()) >= cos_max {
                    pdf += t.weight * uniform_cone_pdf(cos_max);
                }
            }
            pdf
        };
        let aim = |from: Vec3, x: f32, uv: Vec2| -> Vec3 {
            let (i, _) = pick(x);
            let t = &targets[i];
            let d = t.center - from;
            let dist2 = d.length_squared();
            if dist2 <= t.radius * t.radius {
                return uniform_sphere(uv);
            }
            let cos_max = (1.0 - t.radius * t.radius / dist2).max(0.0).sqrt();
            Frame::from_normal(d / dist2.sqrt()).to_world(uniform_cone(uv, cos_max))
        };
        let uv = Vec2::new(u[1], u[2]);
        match &self.kind {
            EmitterKind::Point { position, intensity, .. } | EmitterKind::Spot { position, intensity, .. } => {
                let dir = aim(*position, u[0], uv);
                let att = match &self.kind {
                    EmitterKind::Spot { axis, cos_half, blend, .. } => spot_attenuation(dir.dot(*axis), *cos_half, *blend),
                    _ => 1.0,
                };
                let pdf = cone_pdf(*position, dir);
                if att <= 0.0 || pdf <= 0.0 {
                    return None;
                }
                Some(PhotonRay { origin: *position, dir, power: *intensity * (att / pdf), surface: None })
            }
            EmitterKind::Area { center, axis_x, axis_y, normal, half, round, radiance, area } => {
                let origin = *center + area_point(*axis_x, *axis_y, *half, *round, Vec2::new(u[3], u[4]));
                let dir = aim(origin, u[0], uv);
                let cos_l = dir.dot(*normal);
                let pdf = cone_pdf(origin, dir);
                if cos_l <= 0.0 || pdf <= 0.0 {
                    return None;
                }
                Some(PhotonRay { origin, dir, power: *radiance * (cos_l * area / pdf), surface: Some((*normal, 0.0)) })
            }
            EmitterKind::Mesh { tris, cdf, area, .. } => {
                let (k, rem) = sample_prefix_sum(cdf, u[3]);
                let t = tris[k] as usize;
                let v = rs.tree.triangle(t as u32);
                let b = uniform_triangle(Vec2::new(rem, u[4]));
                let origin = v[0] * (1.0 - b.x - b.y) + v[1] * b.x + v[2] * b.y;
                let a = &rs.tris[t];
                let dir = aim(origin, u[0], uv);
                let cos_l = dir.dot(a.ng);
                let pdf = cone_pdf(origin, dir);
                if pdf <= 0.0 || cos_l == 0.0 {
                    return None;
                }
                let n = if cos_l > 0.0 { a.ng } else { -a.ng };
                let l = rs.materials[a.material as usize].emission;
                Some(PhotonRay { origin, dir, power: l * (cos_l.abs() * area / pdf), surface: Some((n, a.offset)) })
            }
            EmitterKind::Sun { to_light, cos_half, irradiance } => {
                let travel = -*to_light;
                let dir = if *cos_half < 1.0 { Frame::from_normal(travel).to_world(uniform_cone(uv, *cos_half)) } else { travel };
                let (origin, pdf_area) = disks_origin(targets, dir, u[0], Vec2::new(u[3], u[4]), rs)?;
                Some(PhotonRay { origin, dir, power: *irradiance / pdf_area, surface: None })
            }
            EmitterKind::World { radiance } => {
                let dir = uniform_sphere(uv);
                let (origin, pdf_area) = disks_origin(targets, dir, u[0], Vec2::new(u[3], u[4]), rs)?;
                Some(PhotonRay { origin, dir, power: *radiance * (4.0 * PI / pdf_area), surface: None })
            }
        }
    }
}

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

/// A direct-light sample of mesh-light triangle `t`, picked with probability `p_tri`
/// (`area_per_p` = its area / `p_tri`, m²): a point of it by solid angle when it subtends enough
/// of the sphere (no 1/d² noise near the light), else by area; `u` is uniform in [0,1)².
fn sample_mesh_triangle(rs: &RenderScene, p: Vec3, n: Vec3, t: u32, p_tri: f32, area_per_p: f32, u: Vec2) -> Option<LightSample> {
    if !(p_tri > 0.0) {
        return None;
    }
    let v = rs.tree.triangle(t);
    let a = &rs.tris[t as usize];
    let radiance = rs.materials[a.material as usize].emission;
    if let Some((wi, solid_angle)) = spherical_triangle_sample(p, v, u) {
        let cos_r = n.dot(wi);
        if cos_r <= 0.0 {
            return None;
        }
        // Where the direction meets the triangle's plane: the shadow ray's end.
        let denom = wi.dot(a.ng);
        if denom.abs() < 1e-12 {
            return None;
        }
        let dist = (v[0] - p).dot(a.ng) / denom;
        if !(dist > 0.0) {
            return None;
        }
        let q = p + wi * dist;
        return Some(LightSample { wi, target: Some(q), target_surface: Some((a.ng, a.offset)), irradiance: radiance * (cos_r * solid_angle / p_tri) });
    }
    let b = uniform_triangle(u);
    let q = v[0] * (1.0 - b.x - b.y) + v[1] * b.x + v[2] * b.y;
    let d = q - p;
    let dist2 = d.length_squared();
    if dist2 <= 0.0 {
        return None;
    }
    let wi = d / dist2.sqrt();
    let cos_l = wi.dot(a.ng).abs();
    let cos_r = n.dot(wi);
    if cos_r <= 0.0 || cos_l <= 0.0 {
        return None;
    }
    Some(LightSample { wi, target: Some(q), target_surface: Some((a.ng, a.offset)), irradiance: radiance * (cos_r * cos_l * area_per_p / dist2) })
}

/// Mesh lights with at most this many triangles get their unoccluded irradiance exactly.
pub const MAX_ANALYTIC_TRIANGLES: usize = 64;
/// Disks and ellipses are integrated as polygons of this many sides (area-preserving).
const ROUND_SIDES: usize = 48;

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

/// Point light (or the disk of a soft one) seen from `p`.
fn point_like(p: Vec3, n: Vec3, position: Vec3, intensity: Vec3, radius: f32, u: Vec2, att: f32) -> Option<LightSample> {
    let to_light = position - p;
    let dist2 = to_light.length_squared();
    if dist2 <= 0.0 {
        return None;
    }
    if radius == 0.0 {
        let wi = to_light / dist2.sqrt();
        let c = n.dot(wi);
        if c <= 0.0 {
            return None;
        }
        return Some(LightSample { wi, target: Some(position), target_surface: None, irradiance: intensity * (att * c / dist2) });
    }
    // A disk of radius r facing p with radiance I / (π r²): on axis it gives I / (d² + r²),
    // Blender's soft falloff.
    let axis = -to_light / dist2.sqrt();
    let f = Frame::from_normal(axis);
    let d = concentric_disk(u) * radius;
    let q = position + f.t * d.x + f.b * d.y;
    let dq = q - p;
    let l2 = dq.length_squared();
    let wi = dq / l2.sqrt();
    let cos_r = n.dot(wi);
    let cos_l = -wi.dot(axis);
    if cos_r <= 0.0 || cos_l <= 0.0 {
        return None;
    }
    let radiance = intensity / (PI * radius * radius);
    let area = PI * radius * radius;
    Some(LightSample { wi, target: Some(q), target_surface: None, irradiance: radiance * (att * cos_r * cos_l * area / l2) })
}

fn area_point(axis_x: Vec3, axis_y: Vec3, half: Vec2, round: bool, u: Vec2) -> Vec3 {
    let l = if round { concentric_disk(u) } else { u * 2.0 - Vec2::ONE };
    axis_x * (l.x * half.x) + axis_y * (l.y * half.y)
}

/// A point on the disk of the scene's bounding sphere perpendicular to `dir`, upstream.
fn disk_origin(center: Vec3, radius: f32, dir: Vec3, u: Vec2) -> Vec3 {
    let f = Frame::from_normal(dir);
    let d = concentric_disk(u) * radius;
    center + f.t * d.x + f.b * d.y - dir * (radius * 1.01)
}

/// An origin on the union of the targets' disks perpendicular to `dir` (mixture of uniform
/// disks), upstream of the scene; returns it with its mixture pdf per unit area.
fn disks_origin(targets: &[Target], dir: Vec3, x: f32, u: Vec2, rs: &RenderScene) -> Option<(Vec3, f32)> {
    let f = Frame::from_normal(dir);
    let mut acc = 0.0;
    let mut chosen = targets.len() - 1;
    for (i, t) in targets.iter().enumerate() {
        if x < acc + t.weight {
            chosen = i;
            break;
        }
        acc += t.weight;
    }
    let t = &targets[chosen];
    let d = concentric_disk(u) * t.radius;
    let on_plane = t.center + f.t * d.x + f.b * d.y;
    // Mixture pdf: the disks overlap where targets overlap as seen along dir.
    let mut pdf = 0.0;
    for o in targets {
        let off = on_plane - o.center;
        let lateral = off - dir * off.dot(dir);
        if lateral.length_squared() <= o.radius * o.radius {
            pdf += o.weight / (PI * o.radius * o.radius);
        }
    }
    if pdf <= 0.0 {
        return None;
    }
    // Start outside the scene, on the line through the chosen point.
    let back = (on_plane - rs.sphere_center).dot(dir) + rs.sphere_radius * 1.01;
    Some((on_plane - dir * back, pdf))
}

/// All emitters of a scene, with the power table photons are distributed by.
pub struct LightSet {
    pub emitters: Vec<Emitter>,
    /// Prefix sum of `power()`.
    pub power_cdf: Vec<f32>,
    /// Prefix sum of `power()` over the lights that can make caustics (not of zero size); all
    /// zero when none can.
    pub caustic_power_cdf: Vec<f32>,
}

impl LightSet {
    /// Collects the analytic lights, one mesh light per object with emissive triangles, and
    /// the world. Lights of zero power are left out (they light nothing).
    pub fn build(scene: &Scene, rs: &RenderScene) -> LightSet {
        let mut emitters = Vec::new();
        for l in &scene.lights {
            let c = l.color * l.power;
            let mut kind = l.kind.clone();
            // In the render scene's local frame.
            match &mut kind {
                LightKind::Point { position, .. } | LightKind::Spot { position, .. } | LightKind::Area { position, .. } => *position -= rs.origin,
                LightKind::Sun { .. } => {}
            }
            let e = match &kind {
                LightKind::Point { position, radius } => {
                    Emitter { name: l.name.clone(), kind: EmitterKind::Point { position: *position, intensity: c / (4.0 * PI), radius: *radius }, flux: c }
                }
                LightKind::Spot { position, direction, spot_size, spot_blend, radius } => {
                    let cos_half = (spot_size * 0.5).cos();
                    // Flux = intensity × ∫ mask dω, integrated in cos φ (midpoint rule).
                    let steps = 4096;
                    let mut solid = 0.0f64;
                    for i in 0..steps {
                        let mu = cos_half + (1.0 - cos_half) * (i as f32 + 0.5) / steps as f32;
                        solid += spot_attenuation(mu, cos_half, *spot_blend) as f64;
                    }
                    let solid = (solid / steps as f64 * (1.0 - cos_half) as f64 * 2.0 * std::f64::consts::PI) as f32;
                    let intensity = c / (4.0 * PI);
                    Emitter {
                        name: l.name.clone(),
                        kind: EmitterKind::Spot {
                            position: *position,
                            axis: direction.normalize(),
                            cos_half,
                            blend: *spot_blend,
                            intensity,
                            radius: *radius,
                        },
                        flux: intensity * solid,
                    }
                }
                LightKind::Sun { direction, angle } => {
                    let r = rs.sphere_radius;
                    Emitter {
                        name: l.name.clone(),
                        kind: EmitterKind::Sun { to_light: -direction.normalize(), cos_half: (angle * 0.5).cos(), irradiance: c },
                        flux: c * (PI * r * r),
                    }
                }
                LightKind::Area { position, axis_x, axis_y, shape, size_x, size_y } => {
                    let (sx, sy) = match shape {
                        AreaShape::Square | AreaShape::Disk => (*size_x, *size_x),
                        AreaShape::Rectangle | AreaShape::Ellipse => (*size_x, *size_y),
                    };
                    let round = matches!(shape, AreaShape::Disk | AreaShape::Ellipse);
                    let area = if round { PI * sx * sy * 0.25 } else { sx * sy };
                    let ax = axis_x.normalize();
                    let ay = axis_y.normalize();
                    let normal = -ax.cross(ay).normalize();
                    Emitter {
                        name: l.name.clone(),
                        kind: EmitterKind::Area {
                            center: *position,
                            axis_x: ax,
                            axis_y: ay,
                            normal,
                            half: Vec2::new(sx * 0.5, sy * 0.5),
                            round,
                            radiance: c / (PI * area),
                            area,
                        },
                        flux: c,
                    }
                }
            };
            if e.power() > 0.0 {
                emitters.push(e);
            }
        }
        // Mesh lights: per object, its emissive triangles.
        let mut per_object: Vec<Vec<u32>> = vec![Vec::new(); scene.meshes.len()];
        for (i, t) in rs.tris.iter().enumerate() {
            if rs.materials[t.material as usize].is_emissive() && t.area > 0.0 {
                per_object[t.mesh as usize].push(i as u32);
            }
        }
        for (obj, tris) in per_object.into_iter().enumerate() {
            if tris.is_empty() {
                continue;
            }
            let mut cdf = Vec::with_capacity(tris.len());
            let mut acc = 0.0f32;
            let mut flux = Vec3::ZERO;
            for &t in &tris {
                let a = &rs.tris[t as usize];
                acc += a.area;
                cdf.push(acc);
                flux += rs.materials[a.material as usize].emission * (2.0 * PI * a.area);
            }
            emitters.push(Emitter {
                name: scene.meshes[obj].name.clone(),
                kind: EmitterKind::Mesh { object: obj as u32, orientation: mesh_importance::closed_orientation(rs, &tris), tris, cdf, area: acc },
                flux,
            });
        }
        if let Some(w) = &scene.world {
            if w.color.max_element() > 0.0 {
                let r = rs.sphere_radius;
                emitters.push(Emitter {
                    name: "World".into(),
                    kind: EmitterKind::World { radiance: w.color },
                    flux: w.color * (4.0 * PI * PI * r * r),
                });
            }
        }
        let prefix_sum = |weight: &dyn Fn(&Emitter) -> f32| -> Vec<f32> {
            emitters
                .iter()
                .scan(0.0f32, |acc, e| {
                    *acc += weight(e);
                    Some(*acc)
                })
                .collect()
        };
        let power_cdf = prefix_sum(&|e| e.power());
        let caustic_power_cdf = prefix_sum(&|e| if e.is_delta() { 0.0 } else { e.power() });
        LightSet { emitters, power_cdf, caustic_power_cdf }
    }

    pub fn total_power(&self) -> f32 {
        self.power_cdf.last().copied().unwrap_or(0.0)
    }

    /// The power of the lights that can make caustics (see `caustic_power_cdf`).
    pub fn caustic_power(&self) -> f32 {
        self.caustic_power_cdf.last().copied().unwrap_or(0.0)
    }
}

#[cfg(test)]
mod tests;

/// Directions probed around a light to find out whether it is enclosed.
const ENCLOSURE_PROBES: usize = 64;

/// One warning per point, spot or area light that sits inside a closed mesh: every probe ray
/// from it hits the back face of one and the same mesh, so its light stays inside that mesh
/// (a bulb modelled inside a solid lamp shade, a light left inside a wall).
pub fn enclosure_warnings(lights: &LightSet, scene: &Scene, rs: &RenderScene) -> Vec<String> {
    let mut warnings = Vec::new();
    // The light set's emitters: already in the render scene's frame, lights of no power left out.
    for e in &lights.emitters {
        let (p, facing) = match &e.kind {
            EmitterKind::Point { position, .. } => (*position, None),
            EmitterKind::Spot { position, axis, .. } => (*position, Some(*axis)),
            EmitterKind::Area { center, normal, .. } => (*center, Some(*normal)),
            EmitterKind::Sun { .. } | EmitterKind::Mesh { .. } | EmitterKind::World { .. } => continue,
        };
        let mut enclosing: Option<u32> = None;
        let mut enclosed = true;
        for i in 0..ENCLOSURE_PROBES {
            // A Fibonacci sphere: even, deterministic directions.
            let z = 1.0 - (2.0 * i as f32 + 1.0) / ENCLOSURE_PROBES as f32;
            let phi = i as f32 * 2.399_963;
            let r = (1.0 - z * z).max(0.0).sqrt();
            let mut dir = Vec3::new(r * phi.cos(), r * phi.sin(), z);
            if let Some(f) = facing {
                if dir.dot(f) < 0.0 {
                    dir = -dir;
                }
            }
            let hit = rs.trace(&crate::geometry::Ray::new(p, dir));
            match hit {
                Some(h) if h.backface && enclosing.is_none_or(|m| m == rs.tris[h.prim as usize].mesh) => {
                    enclosing = Some(rs.tris[h.prim as usize].mesh);
                }
                _ => {
                    enclosed = false;
                    break;
                }
            }
        }
        if let (true, Some(m)) = (enclosed, enclosing) {
            warnings.push(format!(
                "light '{}' is inside the closed mesh '{}' (it sees only the inside of its surfaces); its light stays inside",
                e.name, scene.meshes[m as usize].name
            ));
        }
    }
    warnings
}

#[cfg(test)]
mod enclosure_tests {
    use super::*;
    use crate::scene::Light;
    use crate::testing::{closed_box, soup_mesh, uv_sphere};

    #[test]
    fn a_light_inside_a_closed_solid_is_warned_about_and_one_in_a_room_is_not() {
        let mut scene = Scene::new("t");
        scene.materials.push(Default::default());
        // The room's faces point inwards (a room); the ball's outwards (a solid).
        scene.meshes.push(soup_mesh("Room", &closed_box(Vec3::splat(-5.0), Vec3::splat(5.0), 2), 0, 16));
        scene.meshes.push(soup_mesh("Ball", &uv_sphere(Vec3::new(2.0, 0.0, 0.0), 0.5, 8, 16, false), 0, 16));
        let light = |name: &str, x: f32| Light { name: name.into(), kind: LightKind::Point { position: Vec3::new(x, 0.0, 0.0), radius: 0.0 }, color: Vec3::ONE, power: 10.0 };
        scene.lights = vec![light("InRoom", -2.0), light("InBall", 2.0)];
        let rs = RenderScene::build(&scene, &Default::default(), &mut Vec::new());
        let w = enclosure_warnings(&LightSet::build(&scene, &rs), &scene, &rs);
        assert_eq!(w.len(), 1, "{w:?}");
        assert!(w[0].contains("'InBall'") && w[0].contains("'Ball'"), "{w:?}");
    }
}
