//! Direct light, computed exactly with shadow rays: one ray for a delta light, stratified
//! samples for area, mesh, soft and distant lights.

use crate::lightmap::SamplePoint;
use crate::lights::mesh_importance::{self, MAX_IMPORTANCE_TRIANGLES};
use crate::lights::environment::{Environment, WorldPart};
use crate::lights::{Emitter, EmitterKind, LightSample, LightSet};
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

/// Whether `part` of an emitter (`world`: the environment) is the broad sky: the world less
/// its bright part.
fn is_broad_sky(world: bool, part: WorldPart) -> bool {
    world && part != WorldPart::Bright
}

impl DirectShare {
    fn takes(self, world: bool, part: WorldPart) -> bool {
        let broad_sky = is_broad_sky(world, part);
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

/// How many times more samples a texel gets from a light whose first shadow rays were partly
/// blocked: a penumbra. Its mean is then the visible share of the light over the texel, which
/// the first samples measure only coarsely (72 rays at `production` leave ±17 % on a texel a
/// tenth in the light), while a texel wholly lit or wholly in shadow has no such error.
pub const PENUMBRA_REFINE: u32 = 8;

/// Mean irradiance (W/m²) from the lights over the sample points of one texel, with about
/// `samples` shadow rays per non-delta light for the whole texel (at least one per point).
///
/// The strata of each light are shared by the texel's points in a shuffled order: the texel's
/// mean is stratified as a whole (the mesh-light triangle chosen by the first coordinate
/// included), however few samples each point gets. A light whose shadow rays were partly
/// blocked is sampled again, [`PENUMBRA_REFINE`] times as densely, and that second estimate
/// alone is kept: it is independent of the first, which only chose to take it, so the mean
/// stays unbiased. The broad sky is not refined: nearly every texel sees part of it.
pub fn direct_irradiance(rs: &RenderScene, lights: &LightSet, points: &[SamplePoint], samples: u32, scope: DirectScope, rng: &mut Rng) -> Vec3 {
    let k = points.len().max(1) as u32;
    let mut buffers = SourceBuffers::default();
    let mut total = Vec3::ZERO;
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
        let plan = SourcePlan::new(rs, e, part, points, &mut buffers.cdf);
        if e.is_delta() {
            total += sample_source(rs, &plan, points, k, rng, &mut buffers).irradiance;
            continue;
        }
        let n = samples.max(k).div_ceil(k) * k;
        let first = sample_source(rs, &plan, points, n, rng, &mut buffers);
        let broad_sky = is_broad_sky(matches!(e.kind, EmitterKind::World { .. }), part);
        total += if first.penumbra && !broad_sky {
            sample_source(rs, &plan, points, n * PENUMBRA_REFINE, rng, &mut buffers).irradiance
        } else {
            first.irradiance
        };
    }
    total
}

/// How one source is sampled over a texel's points, worked out once for all its passes.
struct SourcePlan<'a> {
    emitter: &'a Emitter,
    /// A part of the world, sampled by the environment; `None`: sampled as the emitter.
    world_part: Option<(&'a Environment, WorldPart)>,
    /// The points' mean unoccluded irradiance, W/m², where it is exact: then the samples only
    /// measure the visible fraction of the light.
    exact: Option<Vec3>,
    /// A mesh light picks its triangles by the importance table left in the buffers' `cdf`.
    by_importance: bool,
}

impl<'a> SourcePlan<'a> {
    fn new(rs: &RenderScene, e: &'a Emitter, part: WorldPart, points: &[SamplePoint], cdf: &mut Vec<f32>) -> SourcePlan<'a> {
        let world_part = match &e.kind {
            EmitterKind::World { env } if part != WorldPart::Whole => Some((env, part)),
            _ => None,
        };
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
                mesh_importance::importance_cdf(rs, tris, *orientation, c.p, c.ns, margin, shared_normal, cdf);
                true
            }
            _ => false,
        };
        SourcePlan { emitter: e, world_part, exact, by_importance }
    }
}

/// One source's estimate over a texel's points.
struct SourceEstimate {
    /// Mean irradiance, W/m².
    irradiance: Vec3,
    /// Some of its shadow rays were blocked and some were not.
    penumbra: bool,
}

/// Scratch space that the sources of one texel reuse.
#[derive(Default)]
struct SourceBuffers {
    order: Vec<u32>,
    cdf: Vec<f32>,
    /// (irradiance, weight, its shadow ray's index in `shadow`) per sample.
    drawn: Vec<(Vec3, f64, Option<usize>)>,
    shadow: Vec<ShadowRay>,
}

/// The mean irradiance from `plan`'s source over `points`, by `n` stratified samples (a
/// multiple of the points; one per point for a delta light).
fn sample_source(rs: &RenderScene, plan: &SourcePlan, points: &[SamplePoint], n: u32, rng: &mut Rng, buf: &mut SourceBuffers) -> SourceEstimate {
    let SourceBuffers { order, cdf, drawn, shadow } = buf;
    let SourcePlan { emitter: e, world_part, exact, by_importance } = *plan;
    let (nx, ny) = strata_dims(n);
    order.clear();
    order.extend(0..n);
    for i in (1..order.len()).rev() {
        let j = (rng.next_u32() as usize) % (i + 1);
        order.swap(i, j);
    }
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
            None if by_importance => e.sample_mesh_by(rs, s.p, s.ns, u, cdf),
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
    let blocked = trace_shadow_rays(rs, shadow, points.len());
    let (mut sum, mut unblocked_weight) = (Vec3::ZERO, 0.0f64);
    let mut unblocked = 0usize;
    for &(irradiance, w, shadow_ray) in drawn.iter() {
        if !shadow_ray.is_some_and(|k| blocked[k]) {
            sum += irradiance;
            unblocked_weight += w;
            unblocked += 1;
        }
    }
    let irradiance = match exact {
        Some(ex) if total_weight > 0.0 => ex * (unblocked_weight / total_weight) as f32,
        Some(_) => Vec3::ZERO,
        None => sum / n as f32,
    };
    SourceEstimate { irradiance, penumbra: unblocked > 0 && unblocked < drawn.len() }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::accel::KdTreeParams;
    use crate::scene::{Light, LightKind, Material, Mesh, Scene};

    /// A floor at y = 0 under a sun straight overhead, 10° across, and a roof at y = 1 over the
    /// half x < 0: a point at x = 0 sees exactly half of the sun's disc.
    fn half_roofed() -> (RenderScene, LightSet) {
        let mut s = Scene::new("test");
        s.materials.push(Material::default());
        let quad = |name: &str, y: f32, x0: f32, x1: f32| Mesh {
            name: name.into(),
            positions: vec![Vec3::new(x0, y, -4.0), Vec3::new(x1, y, -4.0), Vec3::new(x1, y, 4.0), Vec3::new(x0, y, 4.0)],
            indices: vec![[0, 2, 1], [0, 3, 2]],
            material_indices: vec![0, 0],
            resolution: 8,
            bake: true,
            ..Default::default()
        };
        s.meshes.push(quad("Floor", 0.0, -4.0, 4.0));
        s.meshes.push(quad("Roof", 1.0, -8.0, 0.0));
        s.lights.push(Light { name: "Sun".into(), kind: LightKind::Sun { direction: Vec3::NEG_Y, angle: 10f32.to_radians() }, color: Vec3::ONE, power: 3.0 });
        s.validate().unwrap();
        let rs = RenderScene::build(&s, &KdTreeParams::default(), &mut vec![]);
        let ls = LightSet::build(&s, &rs);
        (rs, ls)
    }

    /// Nine points of a texel around (x, 0, 0), symmetric about x.
    fn texel(x: f32) -> Vec<SamplePoint> {
        let mut v = Vec::new();
        for i in -1..=1 {
            for j in -1..=1 {
                let p = Vec3::new(x + 0.01 * i as f32, 0.0, 0.01 * j as f32);
                v.push(SamplePoint { p, ns: Vec3::Y, ng: Vec3::Y, offset: 1e-4, prim: 0, texel_world: 0.04, sealed: false });
            }
        }
        v
    }

    const SCOPE: DirectScope = DirectScope { mesh_lights: true, world: WorldPart::Whole, share: DirectShare::All };

    fn mean_and_spread(v: &[f32]) -> (f32, f32) {
        let m = v.iter().sum::<f32>() / v.len() as f32;
        (m, (v.iter().map(|x| (x - m).powi(2)).sum::<f32>() / (v.len() - 1) as f32).sqrt())
    }

    #[test]
    fn a_penumbra_is_sampled_again_more_densely() {
        let (rs, ls) = half_roofed();
        // Wholly lit: no ray is blocked, and the sun gives its irradiance (within the cosine's
        // spread over a 10° disc).
        let mut buffers = SourceBuffers::default();
        let sun = &ls.emitters[0];
        let lit_points = texel(2.0);
        let lit_plan = SourcePlan::new(&rs, sun, WorldPart::Whole, &lit_points, &mut buffers.cdf);
        let lit = sample_source(&rs, &lit_plan, &lit_points, 72, &mut Rng::new(1, 0), &mut buffers);
        assert!(!lit.penumbra && (lit.irradiance.x / 3.0 - 1.0).abs() < 0.01, "{:?}", lit.irradiance);
        let exact = lit.irradiance.x;
        let points = texel(0.0);
        let plan = SourcePlan::new(&rs, sun, WorldPart::Whole, &points, &mut buffers.cdf);
        let (mut refined, mut single) = (Vec::new(), Vec::new());
        for seed in 0..64 {
            refined.push(direct_irradiance(&rs, &ls, &points, 64, SCOPE, &mut Rng::new(seed, 0)).x / exact);
            let first = sample_source(&rs, &plan, &points, 72, &mut Rng::new(seed, 0), &mut buffers);
            assert!(first.penumbra);
            single.push(first.irradiance.x / exact);
        }
        let (m, s) = mean_and_spread(&refined);
        let (m1, s1) = mean_and_spread(&single);
        // Half the disc is seen: the mean stays 1/2 (within 4 of its standard errors).
        assert!((m - 0.5).abs() < 4.0 * s / 8.0 + 1e-4, "refined mean {m} ± {s}");
        assert!((m1 - 0.5).abs() < 4.0 * s1 / 8.0 + 1e-4, "single mean {m1} ± {s1}");
        // Eight times the samples: at most half the spread (1/√8 = 0.35 for independent ones).
        assert!(s < 0.5 * s1, "spread refined {s}, single pass {s1}");
    }
}
