//! An emitter in Cycles' units and its direct-lighting samplers: a light sample seen from a
//! surface point (stratified by the caller), and for area and small mesh lights the exact
//! unoccluded irradiance.

use super::spherical::{polygon_irradiance, spherical_triangle_sample};
use super::environment::WorldPart;
use super::luminance;
use crate::geometry::Frame;
use crate::render_scene::RenderScene;
use crate::sampling::{concentric_disk, sample_prefix_sum, uniform_cone, uniform_cone_pdf, uniform_triangle};
use glam::{Vec2, Vec3};
use std::f32::consts::PI;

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
    /// The environment: uniform, or an importance-sampled image.
    World { env: super::environment::Environment },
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

impl LightSample {
    /// The shadow ray of this sample from `p` on a surface of geometric normal `ng` and ray
    /// offset `offset` (metres): to the point on the light, or along `wi` for a distant light;
    /// `None` where the ray's ends meet (nothing can block it).
    pub fn shadow_ray(&self, p: Vec3, ng: Vec3, offset: f32) -> Option<crate::geometry::Ray> {
        match self.target {
            Some(q) => RenderScene::shadow_ray_to(p, ng, offset, q, self.target_surface),
            None => Some(RenderScene::spawn(p, ng, offset, self.wi)),
        }
    }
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

impl Emitter {
    /// Whether direct lighting needs a single sample (a delta light).
    pub fn is_delta(&self) -> bool {
        match &self.kind {
            EmitterKind::Point { radius, .. } | EmitterKind::Spot { radius, .. } => *radius == 0.0,
            EmitterKind::Sun { cos_half, .. } => *cos_half >= 1.0,
            _ => false,
        }
    }

    /// The radius (metres) of a point or spot light's disk, 0 for every other light. Blender's
    /// soft falloff lights a point at distance d from the centre with a disk of that radius
    /// facing it, I·cos θ/(d² + r²) where a point of the same power gives I·cos θ/d².
    pub fn falloff_radius(&self) -> f32 {
        match &self.kind {
            EmitterKind::Point { radius, .. } | EmitterKind::Spot { radius, .. } => *radius,
            _ => 0.0,
        }
    }

    /// Whether a final-gather hit can take this emitter's direct light by one shadow ray
    /// without the light's shape adding noise: a delta light, a sun's narrow cone, an area
    /// light or a mesh light of few triangles (whose unoccluded irradiance is exact, so the
    /// ray only says whether it is seen), an image's bright part. Not a larger mesh light,
    /// whose single samples mostly land on its far side and whose exact irradiance costs too
    /// much at every hit: its direct photons serve the hits.
    pub fn direct_at_gather_hits(&self) -> bool {
        match &self.kind {
            EmitterKind::Mesh { tris, .. } => tris.len() <= MAX_GATHER_HIT_TRIANGLES,
            EmitterKind::World { env } => env.has_bright_part(),
            _ => true,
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
            // An image world's, from its table: the samples then measure only what is hidden.
            EmitterKind::World { env } if !env.is_uniform() => Some(env.direct_irradiance(WorldPart::Whole, n)),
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
            EmitterKind::World { env } => {
                let (wi, irradiance) = env.direct_sample(WorldPart::Whole, n, u)?;
                Some(LightSample { wi, target: None, target_surface: None, irradiance })
            }
        }
    }

    /// [`Emitter::sample`], but a mesh light's point drawn by area alone: cheaper where only the
    /// sample's direction matters (its light known exactly otherwise).
    pub fn sample_by_area(&self, rs: &RenderScene, p: Vec3, n: Vec3, u: Vec2) -> Option<LightSample> {
        match &self.kind {
            EmitterKind::Mesh { tris, cdf, area, .. } => {
                let (k, rem) = sample_prefix_sum(cdf, u.x);
                let p_tri = rs.tris[tris[k] as usize].area / area;
                (p_tri > 0.0).then(|| mesh_triangle_by_area(rs, p, n, tris[k], *area, Vec2::new(rem, u.y)))?
            }
            _ => self.sample(rs, p, n, u),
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
}

/// Mesh lights with at most this many triangles are taken at final-gather hits by a shadow ray
/// ([`Emitter::direct_at_gather_hits`]): their exact irradiance there has no more edges than
/// a disc light's 48-sided polygon.
pub const MAX_GATHER_HIT_TRIANGLES: usize = 16;
/// Mesh lights with at most this many triangles get their unoccluded irradiance exactly.
pub const MAX_ANALYTIC_TRIANGLES: usize = 64;
/// Disks and ellipses are integrated as polygons of this many sides (area-preserving).
const ROUND_SIDES: usize = 48;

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
    mesh_triangle_by_area(rs, p, n, t, area_per_p, u)
}

/// A direct-light sample of mesh-light triangle `t` at a point drawn uniformly by area
/// (`area_per_p` as for [`sample_mesh_triangle`]).
fn mesh_triangle_by_area(rs: &RenderScene, p: Vec3, n: Vec3, t: u32, area_per_p: f32, u: Vec2) -> Option<LightSample> {
    let v = rs.tree.triangle(t);
    let a = &rs.tris[t as usize];
    let radiance = rs.materials[a.material as usize].emission;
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

pub(super) fn area_point(axis_x: Vec3, axis_y: Vec3, half: Vec2, round: bool, u: Vec2) -> Vec3 {
    let l = if round { concentric_disk(u) } else { u * 2.0 - Vec2::ONE };
    axis_x * (l.x * half.x) + axis_y * (l.y * half.y)
}
