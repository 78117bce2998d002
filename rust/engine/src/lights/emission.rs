//! Photon emission: a photon leaving an emitter with flux proportional to its power, or aimed
//! at the specular objects for the caustic map (weighted by the aiming's mixture pdf).

use super::emitter::{area_point, spot_attenuation, Emitter, EmitterKind, PhotonRay, Target};
use crate::geometry::Frame;
use crate::render_scene::RenderScene;
use crate::sampling::{concentric_disk, cosine_hemisphere, sample_prefix_sum, uniform_cone, uniform_cone_pdf, uniform_sphere, uniform_triangle};
use glam::{Vec2, Vec3};
use std::f32::consts::PI;

impl Emitter {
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
            EmitterKind::World { env } => {
                // From a direction drawn by the radiance, across the disk of the scene's bounding
                // sphere that faces it: L / pdf · πr² (the uniform world: 4π L · πr², its flux).
                let s = env.sample(u0)?;
                let dir = -s.wi;
                let origin = disk_origin(rs.sphere_center, rs.sphere_radius, dir, u1);
                Some(PhotonRay { origin, dir, power: s.radiance * (PI * rs.sphere_radius * rs.sphere_radius / s.pdf), surface: None })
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
            EmitterKind::World { env } => {
                let s = env.sample(uv)?;
                let dir = -s.wi;
                let (origin, pdf_area) = disks_origin(targets, dir, u[0], Vec2::new(u[3], u[4]), rs)?;
                Some(PhotonRay { origin, dir, power: s.radiance / (s.pdf * pdf_area), surface: None })
            }
        }
    }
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
