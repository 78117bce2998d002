//! Direct light, computed exactly with shadow rays: one ray for a delta light, stratified
//! samples for area, mesh, soft and distant lights.

use crate::lightmap::SamplePoint;
use crate::lights::{EmitterKind, LightSet};
use crate::render_scene::RenderScene;
use crate::sampling::{strata_dims, stratified, Rng};
use glam::Vec3;

/// Which emitters direct lighting covers (the rest reach the texel through the gather).
#[derive(Clone, Copy, Debug)]
pub struct DirectScope {
    pub mesh_lights: bool,
    pub world: bool,
}

/// Irradiance (W/m²) from the lights at `s`, `samples` shadow rays per non-delta light.
pub fn direct_irradiance(rs: &RenderScene, lights: &LightSet, s: &SamplePoint, samples: u32, scope: DirectScope, rng: &mut Rng) -> Vec3 {
    let mut total = Vec3::ZERO;
    for e in &lights.emitters {
        match e.kind {
            EmitterKind::Mesh { .. } if !scope.mesh_lights => continue,
            EmitterKind::World { .. } if !scope.world => continue,
            _ => {}
        }
        let n = if e.is_delta() { 1 } else { samples.max(1) };
        let (nx, ny) = strata_dims(n);
        let mut sum = Vec3::ZERO;
        for i in 0..n {
            let u = stratified(i, nx, ny, rng.next_2d());
            let Some(ls) = e.sample(rs, s.p, s.ns, u) else { continue };
            // Light below the geometric surface cannot reach it.
            if ls.wi.dot(s.ng) <= 0.0 {
                continue;
            }
            let blocked = match ls.target {
                Some(q) => rs.occluded_segment(s.p, s.ng, s.offset, q, ls.target_surface),
                None => rs.occluded_direction(s.p, s.ng, s.offset, ls.wi),
            };
            if !blocked {
                sum += ls.irradiance;
            }
        }
        total += sum / n as f32;
    }
    total
}
