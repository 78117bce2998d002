//! Every emitter of a scene, and the power tables photons are distributed by.

use super::emitter::{spot_attenuation, Emitter, EmitterKind};
use super::environment::Environment;
use super::mesh_importance;
use crate::render_scene::RenderScene;
use crate::scene::{AreaShape, Light, LightKind, Scene};
use glam::{Vec2, Vec3};
use std::f32::consts::PI;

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
    /// The world's light, when it emits.
    pub fn environment(&self) -> Option<&Environment> {
        self.emitters.iter().find_map(|e| match &e.kind {
            EmitterKind::World { env } => Some(env),
            _ => None,
        })
    }

    /// Collects the analytic lights, one mesh light per object with emissive triangles, and
    /// the world. Lights of zero power are left out (they light nothing).
    pub fn build(scene: &Scene, rs: &RenderScene) -> LightSet {
        let mut emitters: Vec<Emitter> = scene.lights.iter().map(|l| analytic(l, rs)).filter(|e| e.power() > 0.0).collect();
        emitters.extend(mesh_lights(scene, rs));
        emitters.extend(world(scene, rs));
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

/// An analytic light in the render scene's local frame, with its flux.
fn analytic(l: &Light, rs: &RenderScene) -> Emitter {
    let c = l.color * l.power;
    let mut kind = l.kind.clone();
    match &mut kind {
        LightKind::Point { position, .. } | LightKind::Spot { position, .. } | LightKind::Area { position, .. } => *position -= rs.origin,
        LightKind::Sun { .. } => {}
    }
    match &kind {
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
    }
}

/// One mesh light per object with emissive triangles: its triangles and their area prefix sum.
fn mesh_lights(scene: &Scene, rs: &RenderScene) -> Vec<Emitter> {
    let mut emitters = Vec::new();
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
    emitters
}

/// The uniform environment, when it emits.
fn world(scene: &Scene, rs: &RenderScene) -> Option<Emitter> {
    let w = scene.world.as_ref().filter(|w| w.peak() > 0.0)?;
    let env = Environment::new(w);
    let r = rs.sphere_radius;
    let flux = env.integral() * (PI * r * r);
    Some(Emitter { name: "World".into(), kind: EmitterKind::World { env }, flux })
}
