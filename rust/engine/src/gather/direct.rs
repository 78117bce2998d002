//! Direct light, computed exactly with shadow rays: one ray for a delta light, stratified
//! samples for area, mesh, soft and distant lights.

use crate::lightmap::SamplePoint;
use crate::material::bump_shadowing;
use crate::lights::mesh_importance::{self, MAX_IMPORTANCE_TRIANGLES};
use crate::lights::environment::{Environment, WorldPart};
use crate::lights::{Emitter, EmitterKind, LightSample, LightSet};
use crate::accel::BUNDLE_LANES;
use crate::geometry::Ray;
use crate::render_scene::RenderScene;
use crate::sampling::{strata_dims, stratified, Rng};
use glam::{Vec2, Vec3};

/// Which emitters direct lighting covers (the rest reach the texel through the gather or the
/// global map).
#[derive(Clone, Copy, Debug)]
pub struct DirectScope {
    pub mesh_lights: bool,
    pub world: WorldPart,
    /// With photon-density estimates of `num_nearest` photons at hand for the broad sky (see
    /// [`SkyChoice`]), a texel whose shadow rays see little of it takes it from them instead.
    pub sky_photons: Option<usize>,
}

/// Whether `part` of an emitter (`world`: the environment) is the broad sky: the world less
/// its bright part.
fn is_broad_sky(world: bool, part: WorldPart) -> bool {
    world && part != WorldPart::Bright
}

/// A texel's direct light.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DirectLight {
    /// From every source but the broad sky, W/m².
    pub sources: Vec3,
    pub broad_sky: BroadSky,
    /// What the first shadow rays to each source found.
    pub shadowing: Shadowing,
}

impl DirectLight {
    /// No light, no rays.
    pub const DARK: DirectLight = DirectLight { sources: Vec3::ZERO, broad_sky: BroadSky::Rays(Vec3::ZERO), shadowing: Shadowing::NONE };
}

/// Per source of [`direct_irradiance`] (bit `i` for the `i`-th, the first 64 but the broad
/// sky), whether some of a texel's first shadow rays reached it (`lit`) and whether some were
/// blocked (`dark`): both in a penumbra, neither where the texel faces away from it.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Shadowing {
    pub lit: u64,
    pub dark: u64,
}

impl Shadowing {
    pub const NONE: Shadowing = Shadowing { lit: 0, dark: 0 };

    /// The sources this texel's first rays found wholly lit or wholly blocked where those of
    /// `neighbour` found the other (some of them, at least): a shadow's edge passes between
    /// the two texels' points, maybe through this texel.
    pub fn edges_towards(&self, neighbour: &Shadowing) -> u64 {
        let (lit_only, dark_only) = (self.lit & !self.dark, self.dark & !self.lit);
        (lit_only & neighbour.dark) | (dark_only & neighbour.lit)
    }
}

/// Where a texel's penumbrae are sampled again.
pub struct Refinement<'a> {
    /// The texel's sample points on a finer grid ([`PENUMBRA_POINTS_SIDE`]), made when a light
    /// first needs them.
    pub fine: &'a dyn Fn() -> Vec<SamplePoint>,
    /// Sources (by their [`Shadowing`] bit) sampled again though the texel's own first rays
    /// agreed: a neighbouring texel's found the other side of a shadow's edge.
    pub also: u64,
}

/// A texel's light from the broad sky, as the direct stage leaves it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum BroadSky {
    /// From shadow rays (or none), W/m².
    Rays(Vec3),
    /// To be read from the global map's photons (see [`SkyChoice`]), unless they claim more of
    /// the sky than the first rays allow: then the rays of a second pass, `fallback` (W/m²).
    Photons {
        /// The broad sky's irradiance on the texel were nothing in the way, W/m².
        unoccluded: Vec3,
        /// The first pass: the share of the sky its rays saw, and how many rays it cast (for
        /// [`SkyChoice::visible_bound`], over the texel and its neighbours).
        visible: f32,
        rays: u32,
        fallback: Vec3,
    },
}

impl BroadSky {
    /// Scaled by `share` (of the texel's points that are open).
    pub fn scaled(self, share: f32) -> BroadSky {
        match self {
            BroadSky::Rays(e) => BroadSky::Rays(e * share),
            BroadSky::Photons { unoccluded, visible, rays, fallback } => BroadSky::Photons { unoccluded: unoccluded * share, visible, rays, fallback: fallback * share },
        }
    }

    /// The rays' estimate, W/m²; zero where the photons are to give it.
    pub fn rays(self) -> Vec3 {
        match self {
            BroadSky::Rays(e) => e,
            BroadSky::Photons { .. } => Vec3::ZERO,
        }
    }
}

/// How a texel's broad sky is estimated where photon-density estimates can stand in for its
/// shadow rays. A sky seen through a window or an arch is a small, bright part of the
/// hemisphere that a few cosine-distributed rays rarely find: each one that does adds a
/// spike, and most texels read none (a room lit through one window read 51 % off Cycles at
/// `draft`, nearly all of it from its 4 sky rays). Photons come in through the opening.
/// With n rays over a visible share V, the rays' relative variance is (1 − V)/(V n) and a
/// k-nearest estimate's about 1/k: rays are kept where V > k/(k + n). V is measured by a first
/// pass of a quarter of the rays ([`SkyChoice::first_pass`]), and the estimate is then made
/// afresh by the estimator it chose (a pass of all the rays, or photons), independent of the
/// first, so the choice biases neither.
///
/// A density estimate cannot see an overhang: under a bench, a car or a low lid beside open
/// ground its disc reaches out into the open ground's sky photons, and the covered surface
/// reads as open. The first rays bound that: where the photons claim a larger share of the
/// sky than [`SkyChoice::visible_bound`] leaves likely, the texel takes its pass of rays
/// instead. Four rays bound little (0.58 when none saw the sky), so the bound pools the first
/// rays of the texel's neighbours that also left the sky to photons: a leak covers an area,
/// not one texel (with each texel's own rays alone, Sponza's pot read 4.4 times Cycles' mean).
pub struct SkyChoice;

impl SkyChoice {
    /// One-sided normal quantile of the bound (99 %).
    const Z: f32 = 2.326;

    /// Rays of the first pass for a texel of `points` points that will cast `n`: a quarter of
    /// them (the Wilson bound pools its neighbours' too), at least 4 and whole rounds of points.
    pub fn first_pass(n: u32, points: u32) -> u32 {
        (n / 4).max(4.min(n)).div_ceil(points) * points
    }

    /// Whether `n` rays that measured the visible share `visible` beat a density estimate of
    /// `num_nearest` photons.
    pub fn rays_win(visible: f32, n: u32, num_nearest: usize) -> bool {
        visible * (num_nearest as f32 + n as f32) > num_nearest as f32
    }

    /// The upper end of the Wilson score interval of a visible share measured as `visible` by
    /// `n` rays: the largest share of the sky those rays leave likely (0.58 when 4 rays saw
    /// none, 0.08 when 64 did).
    pub fn visible_bound(visible: f32, n: u32) -> f32 {
        let (n, z2) = (n as f32, Self::Z * Self::Z);
        let centre = visible + z2 / (2.0 * n);
        let spread = Self::Z * (visible * (1.0 - visible) / n + z2 / (4.0 * n * n)).max(0.0).sqrt();
        ((centre + spread) / (1.0 + z2 / n)).min(1.0)
    }
}

/// Draws after the first of a sample that brings no light, where the exact irradiance is known
/// (see [`sample_source`]): a light half below the horizon is missed by all 17 draws once in
/// 131 072.
pub(crate) const MAX_REDRAWS: u32 = 16;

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

/// How many times as many sample points per side a penumbra's second samples are spread over
/// ([`crate::lightmap::raster::FineTexels`]): the lit share of a texel is a share of its
/// footprint, which 3 × 3 points measure to a ninth however many rays each casts (Sponza's floor
/// at `production`: 28 % from Cycles, 21 % with 8 × 8 points, the reference's noise included).
pub const PENUMBRA_POINTS_SIDE: u32 = 3;

/// Mean irradiance (W/m²) from the lights over the sample points of one texel, with about
/// `samples` shadow rays per non-delta light for the whole texel (at least one per point).
///
/// The strata of each light are shared by the texel's points in a shuffled order: the texel's
/// mean is stratified as a whole (the mesh-light triangle chosen by the first coordinate
/// included), however few samples each point gets. A light whose shadow rays were partly
/// blocked is sampled again (and so is each source in `refine.also`), over the texel's finer
/// points where `refine` gives them (sealed ones left out) and [`PENUMBRA_REFINE`] times as
/// densely for a light with area (once per fine point for a delta light), and that second
/// estimate alone is kept: it is independent of the first, which only chose to take it, so the mean
/// stays unbiased. The broad sky is kept apart, and chosen between rays and photons by
/// [`SkyChoice`] where the scope has photons for it.
pub fn direct_irradiance(
    rs: &RenderScene,
    lights: &LightSet,
    points: &[SamplePoint],
    refine: Option<&Refinement>,
    samples: u32,
    scope: DirectScope,
    rng: &mut Rng,
) -> DirectLight {
    let mapped = facing_mapped(std::borrow::Cow::Borrowed(points));
    let (points, smooth): (&[SamplePoint], &[Vec3]) = (&mapped.points, &mapped.smooth);
    // The finer points of a penumbra, made once for the texel, when a light first needs them;
    // none where `refine` gives none, or only sealed ones.
    let fine_points = std::cell::OnceCell::new();
    let penumbra_points = || -> Option<(&[SamplePoint], &[Vec3])> {
        let fine: &(Vec<SamplePoint>, Vec<Vec3>) = fine_points.get_or_init(|| {
            let fine: Vec<SamplePoint> = refine.map_or(Vec::new(), |r| (r.fine)().into_iter().filter(|s| !s.sealed).collect());
            let FacingMapped { points, smooth } = facing_mapped(std::borrow::Cow::Owned(fine));
            (points.into_owned(), smooth)
        });
        (!fine.0.is_empty()).then_some((&fine.0[..], &fine.1[..]))
    };
    let k = points.len().max(1) as u32;
    let mut buffers = SourceBuffers::default();
    let mut light = DirectLight::DARK;
    // Each emitter once; an image world split in its bright part and the rest, each sampled
    // by what suits it (by its brightness; by the cosine), when direct light covers both.
    let sources = lights.emitters.iter().flat_map(|e| {
        let parts: &[WorldPart] = match &e.kind {
            EmitterKind::Mesh { .. } if !scope.mesh_lights => &[],
            EmitterKind::World { env } => env.direct_parts(scope.world),
            _ => &[WorldPart::Whole],
        };
        parts.iter().map(move |&part| (e, part))
    });
    for (index, (e, part)) in sources.enumerate() {
        let plan = SourcePlan::new(rs, e, part, points, &mut buffers.cdf);
        let broad_sky = is_broad_sky(matches!(e.kind, EmitterKind::World { .. }), part);
        let n = if e.is_delta() { k } else { samples.max(k).div_ceil(k) * k };
        // Photons may stand in for the broad sky's rays where those see little of it, but not
        // on a surface with cut-outs: a density estimate there divides by the holes' area too.
        let sky_photons = scope.sky_photons.filter(|_| broad_sky && !points.iter().any(|s| rs.cut_away_somewhere(s.prim)));
        if let Some(num_nearest) = sky_photons {
            // A first pass of a quarter of the rays only chooses (and bounds the photons); the
            // chosen estimator then makes the estimate afresh.
            let first = sample_source(rs, &plan, points, smooth, SkyChoice::first_pass(n, k), rng, &mut buffers);
            let second = sample_source(rs, &plan, points, smooth, n, rng, &mut buffers).irradiance;
            light.broad_sky = if SkyChoice::rays_win(first.visible, n, num_nearest) {
                BroadSky::Rays(second)
            } else {
                BroadSky::Photons { unoccluded: first.unoccluded, visible: first.visible, rays: SkyChoice::first_pass(n, k), fallback: second }
            };
            continue;
        }
        let first = sample_source(rs, &plan, points, smooth, n, rng, &mut buffers);
        if broad_sky {
            // Not refined as a penumbra: nearly every texel sees part of the broad sky.
            light.broad_sky = BroadSky::Rays(first.irradiance);
            continue;
        }
        let bit = if index < 64 { 1u64 << index } else { 0 };
        light.shadowing.lit |= if first.any_lit { bit } else { 0 };
        light.shadowing.dark |= if first.any_dark { bit } else { 0 };
        let again = first.penumbra() || refine.is_some_and(|r| r.also & bit != 0);
        light.sources += match if again { penumbra_points() } else { None } {
            Some((fine, fine_smooth)) => {
                let plan = SourcePlan::new(rs, e, part, fine, &mut buffers.cdf);
                sample_source(rs, &plan, fine, fine_smooth, refined_samples(e, n, fine.len()), rng, &mut buffers).irradiance
            }
            // Without finer points a light with area is sampled again at the same ones; a
            // delta light's rays there would find the same.
            None if again && !e.is_delta() => sample_source(rs, &plan, points, smooth, refined_samples(e, n, points.len()), rng, &mut buffers).irradiance,
            None => first.irradiance,
        };
    }
    light
}

/// Samples of a source's second pass over `points` sample points, after a first pass of `n`:
/// one per point for a delta light, else [`PENUMBRA_REFINE`] times the first pass, at least
/// one per point, a multiple of the points.
fn refined_samples(e: &Emitter, n: u32, points: usize) -> u32 {
    let m = points.max(1) as u32;
    if e.is_delta() { m } else { (n * PENUMBRA_REFINE).max(m).div_ceil(m) * m }
}

/// Sample points as direct light sees them: each facing its normal map's mean direction, with
/// its smooth shading normal beside it for the map's shadowing term ([`bump_shadowing`]).
struct FacingMapped<'a> {
    points: std::borrow::Cow<'a, [SamplePoint]>,
    /// Each point's smooth normal; empty where no point is mapped.
    smooth: Vec<Vec3>,
}

/// `points` facing their normal map's mean direction: a normal-mapped point is lit as if its
/// shading normal were that direction, and drawn by it (drawn by the smooth normal and turned,
/// a sample near that normal's horizon would weigh without bound).
fn facing_mapped(points: std::borrow::Cow<'_, [SamplePoint]>) -> FacingMapped<'_> {
    if points.iter().any(|s| s.is_mapped()) {
        let smooth = points.iter().map(|s| s.ns).collect();
        let mut points = points.into_owned();
        for s in &mut points {
            *s = facing_mapped_point(*s);
        }
        FacingMapped { points: std::borrow::Cow::Owned(points), smooth }
    } else {
        FacingMapped { points, smooth: Vec::new() }
    }
}

fn facing_mapped_point(s: SamplePoint) -> SamplePoint {
    SamplePoint { ns: s.mapped_direction().0, ..s }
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
    /// Some of its shadow rays were not blocked (or needed none).
    any_lit: bool,
    /// Some of its shadow rays were blocked.
    any_dark: bool,
    /// The share of the samples' weight whose shadow rays were not blocked (1 without samples).
    visible: f32,
    /// The irradiance were nothing in the way (exact where known), W/m².
    unoccluded: Vec3,
}

impl SourceEstimate {
    /// Some of its shadow rays were blocked and some were not.
    fn penumbra(&self) -> bool {
        self.any_lit && self.any_dark
    }
}

/// Scratch space that the sources of one texel reuse.
#[derive(Default)]
struct SourceBuffers {
    order: Vec<u32>,
    cdf: Vec<f32>,
    /// (irradiance, weight, the weight turned by the normal map, its shadow ray's index in
    /// `shadow`) per sample.
    drawn: Vec<(Vec3, f64, f64, Option<usize>)>,
    shadow: Vec<ShadowRay>,
}

/// The mean irradiance from `plan`'s source over `points`, by `n` stratified samples (a
/// multiple of the points; one per point for a delta light). `smooth`: the points' smooth
/// normals where a normal map turned them (see [`FacingMapped`]), else empty.
fn sample_source(rs: &RenderScene, plan: &SourcePlan, points: &[SamplePoint], smooth: &[Vec3], n: u32, rng: &mut Rng, buf: &mut SourceBuffers) -> SourceEstimate {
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
    let draw = |s: &SamplePoint, u: Vec2, cdf: &[f32]| match world_part {
        Some((env, part)) => env.direct_sample(part, s.ns, u).map(|(wi, irradiance)| LightSample { wi, target: None, target_surface: None, irradiance }),
        None if by_importance => e.sample_mesh_by(rs, s.p, s.ns, u, cdf),
        None => e.sample(rs, s.p, s.ns, u),
    };
    // Where the exact irradiance is known, the samples only measure the share of it that is
    // visible, weighted by what each brings. One that brings nothing measures nothing: below
    // the surface (part of a sun or a bright patch of sky under the horizon), or on a black
    // pixel of an image's sampling ring (an image pixel is drawn by the brightest of its 3×3
    // neighbours, so eight of the nine pixels drawn around a one-pixel sun read near zero).
    // It is drawn again. Kept, it left a texel whose four draft samples all measured nothing
    // without any of that light (hdr_court's sunlit floor had dark speckles at half its value).
    let redraw = exact.is_some_and(|ex| ex.max_element() > 0.0);
    for (j, &stratum) in order.iter().enumerate() {
        let point = j % points.len();
        let s = &points[point];
        let mut sample = draw(s, stratified(stratum, nx, ny, rng.next_2d()), cdf);
        for _ in 0..if redraw { MAX_REDRAWS } else { 0 } {
            if sample.is_some_and(|ls| ls.irradiance.element_sum() > 0.0) {
                break;
            }
            sample = draw(s, rng.next_2d(), cdf);
        }
        let Some(ls) = sample else { continue };
        let w = ls.irradiance.element_sum() as f64;
        total_weight += w;
        // Light below the geometric surface cannot reach it.
        if ls.wi.dot(s.ng) <= 0.0 {
            continue;
        }
        let ray = ls.shadow_ray(s.p, s.ng, s.offset);
        // The points face their normal map's mean direction (see `direct_irradiance`); the
        // spread of the map's normals scales what each sample brings, and light grazing the
        // smooth surface is shadowed by the map's tilt.
        let mut length = s.mapped_length();
        if let Some(&n) = smooth.get(point).filter(|&&n| n != s.ns) {
            length *= bump_shadowing(n, s.ns, ls.wi);
        }
        let (irradiance, turned) = (ls.irradiance * length, w * length as f64);
        // A ray whose ends meet is not blocked.
        drawn.push((irradiance, w, turned, ray.map(|_| shadow.len())));
        if let Some(ray) = ray {
            shadow.push(ShadowRay { point, ray });
        }
    }
    let blocked = trace_shadow_rays(rs, shadow, points.len());
    let (mut sum, mut unblocked_weight, mut unblocked_turned) = (Vec3::ZERO, 0.0f64, 0.0f64);
    let mut unblocked = 0usize;
    let mut drawn_sum = Vec3::ZERO;
    for &(irradiance, w, turned, shadow_ray) in drawn.iter() {
        drawn_sum += irradiance;
        if !shadow_ray.is_some_and(|k| blocked[k]) {
            sum += irradiance;
            unblocked_weight += w;
            unblocked_turned += turned;
            unblocked += 1;
        }
    }
    let irradiance = match exact {
        Some(ex) if total_weight > 0.0 => ex * (unblocked_turned / total_weight) as f32,
        Some(_) => Vec3::ZERO,
        None => sum / n as f32,
    };
    let visible = if total_weight > 0.0 { (unblocked_weight / total_weight) as f32 } else { 1.0 };
    let unoccluded = exact.unwrap_or(drawn_sum / n as f32);
    SourceEstimate { irradiance, any_lit: unblocked > 0, any_dark: unblocked < drawn.len(), visible, unoccluded }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::accel::KdTreeParams;
    use crate::scene::{Light, LightKind, Material, Mesh, Scene};
    use crate::testing::horizontal_quad;

    /// A floor at y = 0 under a sun straight overhead, 10° across, and a roof at y = 1 over the
    /// half x < 0: a point at x = 0 sees exactly half of the sun's disc.
    fn half_roofed() -> (RenderScene, LightSet) {
        half_roofed_with(None, Material::default())
    }

    /// [`half_roofed`] with a uniform world of radiance `sky` too, and the floor of `floor`.
    fn half_roofed_with(sky: Option<f32>, floor: Material) -> (RenderScene, LightSet) {
        let mut s = Scene::new("test");
        s.materials.push(Material::default());
        s.materials.push(floor);
        s.world = sky.map(|l| crate::scene::World::uniform(Vec3::splat(l)));
        s.meshes.push(Mesh { material_indices: vec![1, 1], ..horizontal_quad("Floor", 0.0, -4.0, 4.0) });
        s.meshes.push(horizontal_quad("Roof", 1.0, -8.0, 0.0));
        s.lights.push(Light { name: "Sun".into(), kind: LightKind::Sun { direction: Vec3::NEG_Y, angle: 10f32.to_radians() }, color: Vec3::ONE, power: 3.0 });
        built(&mut s)
    }

    /// Validates a test scene and builds its render scene and lights.
    fn built(s: &mut Scene) -> (RenderScene, LightSet) {
        s.validate().unwrap();
        let rs = RenderScene::build(s, &KdTreeParams::default(), &mut vec![]);
        let ls = LightSet::build(s, &rs);
        (rs, ls)
    }

    /// Nine points of a texel around (x, 0, 0), symmetric about x.
    fn texel(x: f32) -> Vec<SamplePoint> {
        let mut v = Vec::new();
        for i in -1..=1 {
            for j in -1..=1 {
                let p = Vec3::new(x + 0.01 * i as f32, 0.0, 0.01 * j as f32);
                v.push(SamplePoint { p, ns: Vec3::Y, nm: Vec3::Y, ng: Vec3::Y, offset: 1e-4, prim: 0, texel_world: 0.04, sealed: false });
            }
        }
        v
    }

    const SCOPE: DirectScope = DirectScope { mesh_lights: true, world: WorldPart::Whole, sky_photons: None };

    fn mean_and_spread(v: &[f32]) -> (f32, f32) {
        let m = v.iter().sum::<f32>() / v.len() as f32;
        (m, (v.iter().map(|x| (x - m).powi(2)).sum::<f32>() / (v.len() - 1) as f32).sqrt())
    }

    /// A texel wholly lit or wholly dark for a source meets an edge towards a neighbour that saw
    /// the other side (or both); one in a penumbra, or facing away (neither), has none.
    #[test]
    fn an_edge_lies_towards_a_neighbour_that_saw_the_other_side() {
        let state = |lit: u64, dark: u64| Shadowing { lit, dark };
        // Sources 0–3: lit only, dark only, both, neither.
        let own = state(0b0101, 0b0110);
        assert_eq!(own.edges_towards(&state(0b1111, 0)), 0b0010, "a lit neighbour: the dark source");
        assert_eq!(own.edges_towards(&state(0, 0b1111)), 0b0001, "a dark neighbour: the lit source");
        assert_eq!(own.edges_towards(&state(0b1111, 0b1111)), 0b0011, "a neighbour in every penumbra");
        assert_eq!(own.edges_towards(&own), 0, "the same states");
        assert_eq!(own.edges_towards(&Shadowing::NONE), 0, "a neighbour facing away");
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
        let lit = sample_source(&rs, &lit_plan, &lit_points, &[], 72, &mut Rng::new(1, 0), &mut buffers);
        assert!(!lit.penumbra() && (lit.irradiance.x / 3.0 - 1.0).abs() < 0.01, "{:?}", lit.irradiance);
        let exact = lit.irradiance.x;
        let points = texel(0.0);
        let plan = SourcePlan::new(&rs, sun, WorldPart::Whole, &points, &mut buffers.cdf);
        let (mut refined, mut single) = (Vec::new(), Vec::new());
        for seed in 0..64 {
            refined.push(direct_irradiance(&rs, &ls, &points, None, 64, SCOPE, &mut Rng::new(seed, 0)).sources.x / exact);
            let first = sample_source(&rs, &plan, &points, &[], 72, &mut Rng::new(seed, 0), &mut buffers);
            assert!(first.penumbra());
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

    /// Under a uniform sky, the texels of [`half_roofed`]'s floor: one under the roof, 3 m in,
    /// sees the sky only low down between floor and roof; one 3 m out from under it sees all
    /// but the roof's few per cent.
    #[test]
    fn a_sky_the_rays_see_little_of_is_left_to_photons() {
        let (rs, ls) = half_roofed_with(Some(0.5), Material::default());
        let with_photons = DirectScope { sky_photons: Some(300), ..SCOPE };
        let (mut open, mut rays) = (Vec::new(), Vec::new());
        for seed in 0..16 {
            let light = direct_irradiance(&rs, &ls, &texel(-3.0), None, 64, with_photons, &mut Rng::new(seed, 0));
            assert!(matches!(light.broad_sky, BroadSky::Photons { .. }), "under the roof, seed {seed}");
            // The sun is not the broad sky: it keeps its rays.
            assert!(light.sources.x == 0.0, "the roofed texel is in the sun's shadow");
            let light = direct_irradiance(&rs, &ls, &texel(3.0), None, 64, with_photons, &mut Rng::new(seed, 0));
            let BroadSky::Rays(e) = light.broad_sky else { panic!("in the open, the rays win") };
            open.push(e.x);
            assert!((light.sources.x / 3.0 - 1.0).abs() < 0.02, "the sun: {}", light.sources.x);
            let light = direct_irradiance(&rs, &ls, &texel(3.0), None, 64, SCOPE, &mut Rng::new(seed, 0));
            let BroadSky::Rays(e) = light.broad_sky else { panic!("without photons, always rays") };
            rays.push(e.x);
        }
        // Both are unbiased estimates of the open texel's sky (at most its π·0.5 unoccluded).
        let ((m, s), (m1, s1)) = (mean_and_spread(&open), mean_and_spread(&rays));
        assert!(m < std::f32::consts::PI * 0.5 && m > 0.85 * std::f32::consts::PI * 0.5, "open sky {m}");
        assert!((m - m1).abs() < 4.0 * (s * s + s1 * s1).sqrt() / 4.0 + 1e-4, "second pass {m} ± {s} against one pass {m1} ± {s1}");
        // A floor with cut-outs keeps its rays: a density estimate over it would count its holes.
        let cut = Material { alpha: 0.3, alpha_mode: crate::scene::AlphaMode::Mask { cutoff: 0.5 }, ..Default::default() };
        let (rs, ls) = half_roofed_with(Some(0.5), cut);
        let light = direct_irradiance(&rs, &ls, &texel(-3.0), None, 64, with_photons, &mut Rng::new(0, 0));
        assert!(matches!(light.broad_sky, BroadSky::Rays(_)));
    }

    /// An open floor under a black world with a one-pixel sun high over it: the image's
    /// sampling draws that pixel's eight neighbours as often as the pixel itself (see
    /// `lights::environment`), and most of those draws read nearly nothing.
    #[test]
    fn an_open_texel_gets_all_of_a_one_pixel_sun_from_four_samples() {
        let (width, height) = (64usize, 32usize);
        let mut texels = vec![Vec3::splat(0.01); width * height];
        // Column 16 is Blender's +Y (u = 0.25), the floor's normal; row 15 is just above the
        // image's horizon.
        texels[15 * width + 16] = Vec3::splat(1e4);
        let mut s = Scene::new("test");
        s.materials.push(Material::default());
        s.world = Some(crate::scene::World { color: Vec3::ONE, image: Some(std::sync::Arc::new(crate::scene::EnvironmentImage { width: width as u32, height: height as u32, texels })), y_up: false });
        s.meshes.push(horizontal_quad("Floor", 0.0, -4.0, 4.0));
        let (rs, ls) = built(&mut s);
        let exact = ls.environment().unwrap().direct_irradiance(WorldPart::Bright, Vec3::Y).x;
        assert!(exact > 0.0);
        let point = [SamplePoint { p: Vec3::ZERO, ns: Vec3::Y, nm: Vec3::Y, ng: Vec3::Y, offset: 1e-4, prim: 0, texel_world: 0.04, sealed: false }];
        // Nothing blocks the sun, so every estimate is the exact irradiance times a visible
        // share of 1. Samples that read nothing used to count as the whole measurement when all
        // four did: one seed in ten read no sun at all.
        for seed in 0..400 {
            let got = direct_irradiance(&rs, &ls, &point, None, 4, SCOPE, &mut Rng::new(seed, 0)).sources.x;
            assert!((got / exact - 1.0).abs() < 1e-4, "seed {seed}: {got} of {exact}");
        }
    }

    #[test]
    fn rays_win_where_their_variance_is_below_a_density_estimates() {
        // (1 − V)/(V n) = 1/k at V = k/(k + n).
        assert!(SkyChoice::rays_win(1.0, 4, 60) && !SkyChoice::rays_win(0.75, 4, 60));
        assert!(SkyChoice::rays_win(0.83, 64, 300) && !SkyChoice::rays_win(0.82, 64, 300));
        assert!(!SkyChoice::rays_win(0.0, 4096, 1));
        // Wilson's bound: none of 4 rays saw the sky leaves up to 0.58 of it likely, none of 64
        // 0.078; it holds the measured share and never passes 1.
        assert!((SkyChoice::visible_bound(0.0, 4) - 0.575).abs() < 0.01, "{}", SkyChoice::visible_bound(0.0, 4));
        assert!((SkyChoice::visible_bound(0.0, 64) - 0.078).abs() < 0.005, "{}", SkyChoice::visible_bound(0.0, 64));
        for (v, n) in [(0.3f32, 16u32), (0.9, 64), (1.0, 4)] {
            let b = SkyChoice::visible_bound(v, n);
            assert!(b >= v && b <= 1.0, "{v} of {n}: {b}");
        }
    }
}
