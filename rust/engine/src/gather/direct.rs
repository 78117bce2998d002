//! Direct light, computed exactly with shadow rays: one ray for a delta light, stratified
//! samples for area, mesh, soft and distant lights.

use crate::lightmap::SamplePoint;
use crate::lights::mesh_importance::{self, MAX_IMPORTANCE_TRIANGLES};
use crate::lights::environment::WorldPart;
use crate::lights::{EmitterKind, LightSample, LightSet};
use crate::accel::BUNDLE_LANES;
use crate::geometry::Ray;
use crate::render_scene::RenderScene;
use crate::sampling::{strata_dims, stratified, Rng};
use glam::Vec3;

/// Which emitters direct lighting covers (the rest reach the texel through the gather).
#[derive(Clone, Copy, Debug)]
pub struct DirectScope {
    pub mesh_lights: bool,
    pub world: WorldPart,
    pub share: DirectShare,
}

/// Which of the covered sources one call takes. The broad sky (the world less its bright
/// part) varies slowly over a surface, like indirect light, and the denoiser may filter it
/// with that; every other source casts shadows that must stay sharp.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DirectShare {
    All,
    WithoutBroadSky,
    BroadSky,
}

impl DirectShare {
    fn takes(self, world: bool, part: WorldPart) -> bool {
        let broad_sky = world && part != WorldPart::Bright;
        match self {
            DirectShare::All => true,
            DirectShare::WithoutBroadSky => !broad_sky,
            DirectShare::BroadSky => broad_sky,
        }
    }
}

/// A shadow ray from one of the texel's points.
struct ShadowRay {
    point: usize,
    ray: Ray,
}

/// Whether each shadow ray is blocked, in the order of `rays`. The rays of one point that
/// leave from the same origin are traced in bundles of [`BUNDLE_LANES`]
/// ([`RenderScene::occluded_bundle`]); the answers are the single rays' answers.
fn trace_shadow_rays(rs: &RenderScene, rays: &[ShadowRay], points: usize) -> Vec<bool> {
    let mut blocked = vec![false; rays.len()];
    let mut lanes: Vec<usize> = Vec::with_capacity(BUNDLE_LANES);
    let flush = |lanes: &mut Vec<usize>, blocked: &mut [bool], rays: &[ShadowRay]| {
        if lanes.is_empty() {
            return;
        }
        let origin = rays[lanes[0]].ray.origin;
        let mut dirs = [Vec3::ZERO; BUNDLE_LANES];
        let mut t_max = [0.0f32; BUNDLE_LANES];
        for (l, &i) in lanes.iter().enumerate() {
            (dirs[l], t_max[l]) = (rays[i].ray.dir, rays[i].ray.t_max);
        }
        let mask = rs.occluded_bundle(origin, &dirs[..lanes.len()], &t_max[..lanes.len()]);
        for (l, &i) in lanes.iter().enumerate() {
            blocked[i] = mask >> l & 1 == 1;
        }
        lanes.clear();
    };
    for point in 0..points {
        for i in (0..rays.len()).filter(|&i| rays[i].point == point) {
            if lanes.len() == BUNDLE_LANES || lanes.first().is_some_and(|&f| rays[f].ray.origin != rays[i].ray.origin) {
                flush(&mut lanes, &mut blocked, rays);
            }
            lanes.push(i);
        }
        flush(&mut lanes, &mut blocked, rays);
    }
    blocked
}

/// Mean irradiance (W/m²) from the lights over the sample points of one texel, with about
/// `samples` shadow rays per non-delta light for the whole texel (at least one per point).
///
/// The strata of each light are shared by the texel's points in a shuffled order: the texel's
/// mean is stratified as a whole (the mesh-light triangle chosen by the first coordinate
/// included), however few samples each point gets.
pub fn direct_irradiance(rs: &RenderScene, lights: &LightSet, points: &[SamplePoint], samples: u32, scope: DirectScope, rng: &mut Rng) -> Vec3 {
    let k = points.len().max(1) as u32;
    let mut total = Vec3::ZERO;
    let mut order: Vec<u32> = Vec::new();
    let mut cdf: Vec<f32> = Vec::new();
    // (irradiance, weight, its shadow ray's index in `shadow`) per sample, and the shadow rays.
    let mut drawn: Vec<(Vec3, f64, Option<usize>)> = Vec::new();
    let mut shadow: Vec<ShadowRay> = Vec::new();
    // Each emitter once; an image world split in its bright part and the rest, each sampled
    // by what suits it (by its brightness; by the cosine), when direct light covers both.
    let sources = lights.emitters.iter().flat_map(|e| {
        let parts: &[WorldPart] = match &e.kind {
            EmitterKind::Mesh { .. } if !scope.mesh_lights => &[],
            EmitterKind::World { env } => env.direct_parts(scope.world),
            _ => &[WorldPart::Whole],
        };
        let world = matches!(e.kind, EmitterKind::World { .. });
        parts.iter().filter(move |&&part| scope.share.takes(world, part)).map(move |&part| (e, part))
    });
    for (e, part) in sources {
        // A part of the world is sampled by the environment; the rest as the emitter.
        let world_part = match &e.kind {
            EmitterKind::World { env } if part != WorldPart::Whole => Some((env, part)),
            _ => None,
        };
        let n = if e.is_delta() { k } else { samples.max(k).div_ceil(k) * k };
        let (nx, ny) = strata_dims(n);
        order.clear();
        order.extend(0..n);
        for i in (1..order.len()).rev() {
            let j = (rng.next_u32() as usize) % (i + 1);
            order.swap(i, j);
        }
        // Exact unoccluded irradiance where available: then the samples only measure the
        // visible fraction of the light.
        let exact: Option<Vec3> = points
            .iter()
            .map(|s| match world_part {
                Some((env, part)) => Some(env.direct_irradiance(part, s.ns)),
                None => e.unoccluded_irradiance(rs, s.p, s.ns),
            })
            .try_fold(Vec3::ZERO, |acc, x| x.map(|v| acc + v))
            .map(|sum| sum / points.len() as f32);
        // A mesh light too large for the exact irradiance picks its triangles by what each
        // sends to this texel, not by area.
        let by_importance = match &e.kind {
            EmitterKind::Mesh { tris, orientation, .. } if exact.is_none() && tris.len() <= MAX_IMPORTANCE_TRIANGLES => {
                let c = &points[points.len() / 2];
                let margin = points.iter().map(|s| (s.p - c.p).length() + s.offset).fold(0.0f32, f32::max) * 1.01;
                let shared_normal = points.iter().all(|s| s.ns.dot(c.ns) > 0.9999);
                mesh_importance::importance_cdf(rs, tris, *orientation, c.p, c.ns, margin, shared_normal, &mut cdf);
                true
            }
            _ => false,
        };
        // The samples in stratum order, and the shadow rays of those above the surface.
        drawn.clear();
        shadow.clear();
        let mut total_weight = 0.0f64;
        for (j, &stratum) in order.iter().enumerate() {
            let point = j % points.len();
            let s = &points[point];
            let u = stratified(stratum, nx, ny, rng.next_2d());
            let sample = match world_part {
                Some((env, part)) => env.direct_sample(part, s.ns, u).map(|(wi, irradiance)| LightSample { wi, target: None, target_surface: None, irradiance }),
                None if by_importance => e.sample_mesh_by(rs, s.p, s.ns, u, &cdf),
                None => e.sample(rs, s.p, s.ns, u),
            };
            let Some(ls) = sample else { continue };
            let w = (ls.irradiance.x + ls.irradiance.y + ls.irradiance.z) as f64;
            total_weight += w;
            // Light below the geometric surface cannot reach it.
            if ls.wi.dot(s.ng) <= 0.0 {
                continue;
            }
            let ray = match ls.target {
                Some(q) => RenderScene::shadow_ray_to(s.p, s.ng, s.offset, q, ls.target_surface),
                None => Some(RenderScene::spawn(s.p, s.ng, s.offset, ls.wi)),
            };
            // A ray whose ends meet is not blocked.
            drawn.push((ls.irradiance, w, ray.map(|_| shadow.len())));
            if let Some(ray) = ray {
                shadow.push(ShadowRay { point, ray });
            }
        }
        let blocked = trace_shadow_rays(rs, &shadow, points.len());
        let (mut sum, mut unblocked_weight) = (Vec3::ZERO, 0.0f64);
        for &(irradiance, w, shadow_ray) in &drawn {
            if !shadow_ray.is_some_and(|k| blocked[k]) {
                sum += irradiance;
                unblocked_weight += w;
            }
        }
        total += match exact {
            Some(ex) if total_weight > 0.0 => ex * (unblocked_weight / total_weight) as f32,
            Some(_) => Vec3::ZERO,
            None => sum / n as f32,
        };
    }
    total
}
