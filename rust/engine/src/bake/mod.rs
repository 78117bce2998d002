//! The bake, as its stages: unwrap → kd-tree → photons → texels → direct → indirect (photon
//! density, or precompute + final gather) → caustics → images. Each stage is a function that
//! returns its product and fills its part of the report; [`bake`] runs them in order and
//! times each.

mod emitters;
pub mod report;

pub use report::{indexmap_like, AtlasReport, CacheReport, MemoryReport, ObjectReport, PageReport, PhotonReport, Report, SeamReport};

use crate::error::Result;
use crate::gather::cache::CacheParams;
use crate::gather::direct::{direct_irradiance, BroadSky, DirectLight, DirectScope, Refinement, PENUMBRA_POINTS_SIDE};
use crate::gather::hit_light::HitLights;
use crate::gather::final_gather::{GatherContext, GatherParams};
use crate::gather::irradiance_points::IrradianceMap;
use crate::gather::photon_density::indirect_density;
use crate::gather::schedule::{indirect_cached, indirect_every_texel};
use crate::lightmap::maps::MapPlan;
use crate::lightmap::denoise::{denoise_indirect, DenoiseParams};
use crate::lightmap::seams::{self, Seam, TexelKind};
use crate::lightmap::{dilate::dilate, leak, raster, raster::FineTexels, LightmapLayout};
use crate::lights::environment::WorldPart;
use crate::lights::LightSet;
use crate::photon::estimate::{irradiance, Estimate, KindMask};
use crate::photon::trace::{trace_photons, DirectPhotons, PhotonMaps, Readers, TraceParams};
use crate::photon::NearestHeap;
use crate::progress::Progress;
use crate::render_scene::{RenderScene, SurfaceBoundary};
use crate::sampling::Rng;
use crate::scene::Scene;
use crate::settings::{BakeSettings, IndirectMethod};
use emitters::EmitterValues;
use glam::Vec3;
use rayon::prelude::*;
use std::f32::consts::PI;
use crate::accel::ray_count;
use std::time::Instant;

/// One baked image: an object's lightmap, or an atlas page shared by several objects.
/// Row-major, row 0 at the top, texel value E/π.
#[derive(Clone, Debug)]
pub struct LightmapImage {
    /// The object's name, or `atlas_<k>` for a page.
    pub name: String,
    pub resolution: u32,
    pub lightmap: Vec<Vec3>,
    /// Present when caustic paths reach this image.
    pub caustics: Option<Vec<Vec3>>,
    /// Texels with at least one sample point.
    pub texels: usize,
    /// The page number, for an atlas page.
    pub page: Option<u32>,
}

/// An object that got lightmap texels, and where they are.
#[derive(Clone, Debug)]
pub struct BakedObject {
    /// Index into `Scene::meshes`.
    pub object: u32,
    pub name: String,
    /// Index into [`BakeOutput::images`].
    pub image: usize,
    /// Texels with at least one sample point.
    pub texels: usize,
    /// Where it went on the atlas pages.
    pub atlas: Option<crate::lightmap::atlas::AtlasPlacement>,
    /// Its lightmap UVs per triangle corner (image convention, in its image), when the bake
    /// made or moved them: xatlas unwrapped it (the scene's mesh was re-indexed to match), or
    /// the atlas placed it. `None`: the mesh's own UVs, unchanged.
    pub written_uvs: Option<Vec<[glam::Vec2; 3]>>,
    /// Whether its UVs were made by xatlas (and its vertices split).
    pub unwrapped: bool,
}

pub struct BakeOutput {
    pub images: Vec<LightmapImage>,
    /// In scene order.
    pub objects: Vec<BakedObject>,
    pub report: Report,
}

impl BakeOutput {
    /// The image of object `name`.
    pub fn image_of(&self, name: &str) -> Option<&LightmapImage> {
        self.objects.iter().find(|o| o.name == name).map(|o| &self.images[o.image])
    }
}

struct Timer {
    start: Instant,
    phase: Instant,
    /// [`ray_count::total`] when the phase began.
    phase_rays: u64,
}

impl Timer {
    fn lap(&mut self, report: &mut Report, name: &str) {
        report.phases.insert(name, self.phase.elapsed().as_secs_f64());
        let rays = ray_count::total();
        report.phase_rays.insert(name, rays.saturating_sub(self.phase_rays));
        self.phase = Instant::now();
        self.phase_rays = rays;
    }
}

const DOMAIN_DIRECT: u64 = 0xD1EC;

/// Bakes `scene` with `settings`. The scene is validated (and repaired) first.
pub fn bake(scene: &mut Scene, settings: &BakeSettings, progress: &Progress) -> Result<BakeOutput> {
    let start = Instant::now();
    settings.validate()?;
    let v = scene.validate()?;
    // The bake runs with every emitter divided by the brightest one, and the maps are scaled
    // back at the end: no threshold inside ever sees an absolute power, so a 1e-6 W and a
    // 1e9 W version of a scene make the same decisions and maps that differ by the factor alone.
    let emitters = EmitterValues::of(scene);
    let norm = emitters.brightest();
    emitters.scaled(1.0 / norm).apply(scene);
    let result = run_stages(scene, settings, progress, v.warnings, start);
    emitters.apply(scene);
    let mut out = result?;
    if norm != 1.0 {
        for m in &mut out.images {
            m.lightmap.iter_mut().chain(m.caustics.iter_mut().flatten()).for_each(|v| *v *= norm);
        }
        for (i, m) in out.images.iter().enumerate() {
            if m.lightmap.iter().chain(m.caustics.iter().flatten()).any(|v| !v.is_finite()) {
                return Err(crate::Error::Scene(format!("lightmap '{}': its lighting exceeds the range of 32-bit floats (image {i})", m.name)));
            }
        }
    }
    Ok(out)
}

/// The density estimates of this bake, each built once from the settings and the scene's
/// radii.
struct Estimates {
    /// The global map, every kind of photon (the final gather's precomputed irradiance).
    global: Estimate,
    /// Indirect light alone, from the photon-density presets' global map (direct light is
    /// computed exactly, but for the broad sky where its shadow rays see little of it).
    indirect: Estimate,
    /// The broad sky's direct photons in that map (see [`DirectPhotons::BroadSky`]).
    sky: Estimate,
    caustic: Estimate,
}

impl Estimates {
    fn new(settings: &BakeSettings, rs: &RenderScene) -> Estimates {
        let (max_dist, caustic_max_dist) = settings.resolve_radii(rs.surface_area, rs.bounds.diagonal());
        let global = Estimate { k: settings.num_nearest, max_dist, kinds: KindMask::ALL, cone_filter: false };
        Estimates {
            global,
            indirect: Estimate { kinds: KindMask::INDIRECT, ..global },
            sky: Estimate { kinds: KindMask::DIRECT, ..global },
            caustic: Estimate { k: settings.caustic_num_nearest, max_dist: caustic_max_dist, kinds: KindMask::CAUSTIC, cone_filter: true },
        }
    }
}

fn run_stages(scene: &mut Scene, settings: &BakeSettings, progress: &Progress, warnings: Vec<String>, start: Instant) -> Result<BakeOutput> {
    let mut timer = Timer { start, phase: Instant::now(), phase_rays: ray_count::total() };
    let mut report = Report { settings: Some(settings.clone()), threads: rayon::current_num_threads(), warnings, ..Default::default() };
    report.memory = check_memory(scene, settings)?;
    progress.update("prepare", 0.0)?;
    let plan = plan_stage(scene, settings, progress, &mut report)?;
    if plan.objects.iter().any(|o| o.generated) {
        timer.lap(&mut report, "unwrap");
    }
    let (rs, lights) = kdtree_stage(scene, progress, &mut report)?;
    timer.lap(&mut report, "kdtree");
    let estimates = Estimates::new(settings, &rs);
    let maps = photon_stage(&rs, &lights, settings, &estimates, progress, &mut report)?;
    timer.lap(&mut report, "photons");
    let layout = texel_stage(scene, &rs, &plan, settings, progress, &mut report)?;
    timer.lap(&mut report, "texels");
    let mut direct = direct_stage(&rs, &lights, &layout, settings, progress)?;
    timer.lap(&mut report, "direct");
    let mut indirect = match settings.indirect {
        IndirectMethod::PhotonDensity => {
            let e = density_stage(&rs, &maps, &layout, &estimates, &mut direct, progress)?;
            e.into_iter().zip(&layout.samples).map(|(e, s)| mapped(s, e)).collect()
        }
        IndirectMethod::FinalGather => {
            let irradiance = IrradianceMap::build(&maps.global, &maps.global_traced, &estimates.global, &SurfaceBoundary { rs: &rs, edges: false });
            timer.lap(&mut report, "precompute");
            let (e, cache) = gather_stage(&rs, &lights, &maps, &irradiance, &layout, settings, progress)?;
            report.irradiance_cache = cache;
            e
        }
    };
    timer.lap(&mut report, "indirect");
    // With the denoiser, the broad sky's rays join the light that is filtered.
    let denoise = settings.denoises();
    if denoise {
        spread_over_open_points(&layout, &direct, |d| d.broad_sky.rays(), &mut indirect);
        denoise_stage(scene, &rs, &layout, &mut indirect, settings);
        timer.lap(&mut report, "denoise");
    }
    let direct: Vec<Vec3> = direct.iter().map(|d| d.sources + if denoise { Vec3::ZERO } else { d.broad_sky.rays() }).collect();
    let caustic = caustic_stage(&maps, &estimates, &layout, progress)?;
    timer.lap(&mut report, "caustics");
    let texel_values = TexelValues { direct: &direct, indirect: &indirect, caustic: caustic.as_deref() };
    let (images, objects) = image_stage(scene, &rs.mesh_offsets, &plan, &layout, &texel_values, ImageOptions { dilation: settings.dilation, stitch_seams: settings.stitch_seams }, &mut report)?;
    timer.lap(&mut report, "images");
    report.memory.peak_rss_bytes = crate::memory::peak_rss_bytes();
    let all = std::mem::take(&mut report.warnings);
    report.add_warnings(all, false);
    report.seconds_total = timer.start.elapsed().as_secs_f64();
    progress.update("done", 1.0)?;
    Ok(BakeOutput { images, objects, report })
}

/// Refuses the bake before any work when its estimated peak exceeds `memory_limit`.
fn check_memory(scene: &Scene, settings: &BakeSettings) -> Result<MemoryReport> {
    let estimate = crate::memory::MemoryEstimate::of(scene, settings);
    estimate.check(settings.memory_limit)?;
    Ok(MemoryReport { estimate_bytes: estimate.total, estimate, limit_bytes: settings.memory_limit, peak_rss_bytes: None })
}

/// Plans every lightmap image: which objects get texels, each map's size (texel density or
/// forced), xatlas for meshes without lightmap UVs, and the atlas pages.
fn plan_stage(scene: &mut Scene, settings: &BakeSettings, progress: &Progress, report: &mut Report) -> Result<MapPlan> {
    let lit: Vec<bool> = {
        let mut w = Vec::new();
        let models = crate::material::reduce_materials(scene, &mut w);
        scene.meshes.iter().map(|m| m.material_indices.iter().any(|&k| models[k as usize].is_diffuse())).collect()
    };
    crate::lightmap::maps::plan(scene, &lit, settings, progress, &mut report.warnings)
}

/// The render scene (per-triangle data and the kd-tree) and the emitters.
fn kdtree_stage(scene: &Scene, progress: &Progress, report: &mut Report) -> Result<(RenderScene, LightSet)> {
    progress.update("kdtree", 0.0)?;
    // The build cannot stop midway; a cancel during it shows in the update after it.
    let tree_progress = |f: f32| {
        let _ = progress.update("kdtree", f);
    };
    let rs = RenderScene::build_reporting(scene, &Default::default(), &mut report.warnings, &tree_progress);
    report.triangles = rs.tris.len();
    let lights = LightSet::build(scene, &rs);
    report.warnings.extend(crate::lights::enclosure_warnings(&lights, scene, &rs));
    Ok((rs, lights))
}

/// Traces the global and caustic photon maps.
fn photon_stage(rs: &RenderScene, lights: &LightSet, settings: &BakeSettings, estimates: &Estimates, progress: &Progress, report: &mut Report) -> Result<PhotonMaps> {
    let gather = settings.indirect == IndirectMethod::FinalGather;
    let trace = TraceParams {
        photons: settings.photons,
        caustic_photons: if rs.has_specular { settings.caustic_photons } else { 0 },
        max_depth: settings.max_depth,
        seed: settings.seed,
        direct_photons: match (gather, settings.gather_shadow_rays) {
            (true, true) => DirectPhotons::Positions,
            (true, false) => DirectPhotons::All,
            (false, _) => DirectPhotons::BroadSky,
        },
        readers: if gather { Readers::Anywhere } else { Readers::FrontSides },
    };
    let maps = trace_photons(rs, lights, &trace, progress)?;
    report.warnings.extend(maps.warnings.iter().cloned());
    report.photons = PhotonReport {
        emitted: maps.global_stats.emitted,
        global_counted: maps.global_stats.counted,
        global_stored: maps.global_stats.stored,
        caustic_emitted: maps.caustic_stats.emitted,
        caustic_stored: maps.caustic_stats.stored,
        bytes_per_photon: maps.global.bytes_per_photon(),
        max_dist: estimates.global.max_dist,
        caustic_max_dist: estimates.caustic.max_dist,
    };
    Ok(maps)
}

/// The texels of every lightmap and their sample points, moved out of geometry they are
/// buried in.
fn texel_stage(scene: &Scene, rs: &RenderScene, plan: &MapPlan, settings: &BakeSettings, progress: &Progress, report: &mut Report) -> Result<LightmapLayout> {
    let mut layout = raster::rasterize(scene, rs, plan, settings.supersampling, progress, &mut report.warnings)?;
    if settings.leak_guard {
        report.leak_guard_moved = leak::guard(rs, &mut layout);
    }
    report.sample_points = layout.samples.len();
    report.texels = layout.objects.iter().map(|o| o.texels.len()).sum();
    Ok(layout)
}

/// Direct light per texel (its sample points share the strata). With the final gather, only
/// the bright part of an image world is sampled (the gather sees the rest); the
/// photon-density presets sample the broad sky too, or leave it to its photons where their
/// rays see little of it (see [`crate::gather::direct::SkyChoice`]). A light's penumbrae are
/// sampled again over finer points: where a texel's own first rays disagree, and then where a
/// neighbouring texel's found the other side of the shadow's edge (an edge that grazes a
/// texel's footprint can pass between its points).
fn direct_stage(rs: &RenderScene, lights: &LightSet, layout: &LightmapLayout, settings: &BakeSettings, progress: &Progress) -> Result<Vec<DirectLight>> {
    let gather = settings.indirect == IndirectMethod::FinalGather;
    let scope = DirectScope {
        mesh_lights: settings.sample_emitters || !gather,
        world: if gather { WorldPart::Bright } else { WorldPart::Whole },
        sky_photons: (!gather).then_some(settings.num_nearest),
    };
    // (object, texel) of every texel, in layout order, and each object's first.
    let texels: Vec<(usize, usize)> = layout.objects.iter().enumerate().flat_map(|(o, ob)| (0..ob.texels.len()).map(move |t| (o, t))).collect();
    let object_first: Vec<usize> = layout.objects.iter().scan(0, |n, o| Some(std::mem::replace(n, *n + o.texels.len()))).collect();
    let fine = FineTexels::new(rs, layout, settings.leak_guard);
    let fine_side = (settings.supersampling * PENUMBRA_POINTS_SIDE) as usize;
    // The same texel's stream in both passes: a second pass repeats the first's draws up to
    // the first source it samples again.
    let texel_light = |i: usize, also: u64| {
        let (object, texel) = texels[i];
        let t = &layout.objects[object].texels[texel];
        let mut rng = Rng::for_item(settings.seed, DOMAIN_DIRECT, i as u64);
        let points = &layout.samples[t.first as usize..(t.first + t.count) as usize];
        let open: Vec<_> = points.iter().filter(|s| !s.sealed).copied().collect();
        if open.is_empty() {
            return DirectLight::DARK;
        }
        // Sealed points are dark: the texel's mean counts them as zero.
        let share = open.len() as f32 / points.len() as f32;
        let penumbra_points = || fine.points(object, texel, fine_side);
        let refine = Refinement { fine: &penumbra_points, also };
        let light = direct_irradiance(rs, lights, &open, Some(&refine), settings.direct_samples, scope, &mut rng);
        DirectLight { sources: light.sources * share, broad_sky: light.broad_sky.scaled(share), shadowing: light.shadowing }
    };
    let mut direct = for_items(texels.len(), progress, "direct", |i| texel_light(i, 0))?;
    // Sources whose first rays a texel's four neighbours (in its image) found otherwise.
    let edges: Vec<u64> = (0..texels.len())
        .into_par_iter()
        .map(|i| {
            let (object, texel) = texels[i];
            let o = &layout.objects[object];
            let t = &o.texels[texel];
            let own = &direct[i].shadowing;
            let neighbours = [(-1i64, 0i64), (1, 0), (0, -1), (0, 1)].into_iter().filter_map(|(dx, dy)| {
                let (x, y) = (t.x as i64 + dx, t.y as i64 + dy);
                let inside = (0..o.resolution as i64).contains(&x) && (0..o.resolution as i64).contains(&y);
                inside.then(|| o.texel_at(x as u32, y as u32)).flatten()
            });
            neighbours.fold(0, |bits, n| bits | own.edges_towards(&direct[object_first[object] + n].shadowing))
        })
        .collect();
    let again: Vec<usize> = (0..texels.len()).filter(|&i| edges[i] != 0).collect();
    let refined: Vec<DirectLight> = again.par_iter().map(|&i| texel_light(i, edges[i])).collect();
    for (&i, light) in again.iter().zip(refined) {
        direct[i] = light;
    }
    progress.update("direct", 1.0)?;
    Ok(direct)
}

/// Indirect irradiance per sample point from the density of the global map, with the broad
/// sky's photons at the texels whose direct stage left the sky to them and whose first rays
/// allow what those photons claim; the others' sky becomes their second rays'.
fn density_stage(rs: &RenderScene, maps: &PhotonMaps, layout: &LightmapLayout, estimates: &Estimates, direct: &mut [DirectLight], progress: &Progress) -> Result<Vec<Vec3>> {
    let boundary = SurfaceBoundary { rs, edges: true };
    let mut indirect = indirect_density(&maps.global, layout, &estimates.indirect, &boundary, None, "indirect", progress)?.0;
    let wanted: Vec<bool> = direct.iter().map(|d| matches!(d.broad_sky, BroadSky::Photons { .. })).collect();
    if !wanted.contains(&true) {
        return Ok(indirect);
    }
    let sky = indirect_density(&maps.global, layout, &estimates.sky, &boundary, Some(&wanted), "sky", progress)?.0;
    let bounds = pooled_visible_bounds(layout, direct);
    for ((t, d), visible_max) in layout.objects.iter().flat_map(|o| o.texels.iter()).zip(direct.iter_mut()).zip(bounds) {
        let BroadSky::Photons { unoccluded, fallback, .. } = d.broad_sky else { continue };
        let range = t.first as usize..(t.first + t.count) as usize;
        let photons = sky[range.clone()].iter().sum::<Vec3>() / t.count as f32;
        let sum = |v: Vec3| v.x + v.y + v.z;
        d.broad_sky = if sum(photons) <= visible_max * sum(unoccluded) {
            for (e, s) in indirect[range.clone()].iter_mut().zip(&sky[range]) {
                *e += *s;
            }
            BroadSky::Rays(Vec3::ZERO)
        } else {
            BroadSky::Rays(fallback)
        };
    }
    Ok(indirect)
}

/// Texels on each side of a texel whose first sky rays [`pooled_visible_bounds`] pools.
const SKY_POOL_REACH: i64 = 2;

/// Per texel that leaves its broad sky to photons, the Wilson bound
/// ([`crate::gather::direct::SkyChoice::visible_bound`]) on the share of the sky seen by its
/// first rays and those of the texels within [`SKY_POOL_REACH`] of it in its map that do so too
/// (1 for the other texels).
fn pooled_visible_bounds(layout: &LightmapLayout, direct: &[DirectLight]) -> Vec<f32> {
    let mut bounds = vec![1.0; direct.len()];
    let mut base = 0usize;
    for o in &layout.objects {
        let n = o.resolution as i64;
        let first_pass = |i: usize| match direct[i].broad_sky {
            BroadSky::Photons { visible, rays, .. } => Some((visible * rays as f32, rays)),
            BroadSky::Rays(_) => None,
        };
        for (i, t) in o.texels.iter().enumerate() {
            if first_pass(base + i).is_none() {
                continue;
            }
            let (mut seen, mut rays) = (0.0f32, 0u32);
            for y in (t.y as i64 - SKY_POOL_REACH).max(0)..=(t.y as i64 + SKY_POOL_REACH).min(n - 1) {
                for x in (t.x as i64 - SKY_POOL_REACH).max(0)..=(t.x as i64 + SKY_POOL_REACH).min(n - 1) {
                    if let Some((s, r)) = o.texel_at(x as u32, y as u32).and_then(|j| first_pass(base + j)) {
                        seen += s;
                        rays += r;
                    }
                }
            }
            bounds[base + i] = crate::gather::direct::SkyChoice::visible_bound(seen / rays as f32, rays);
        }
        base += o.texels.len();
    }
    bounds
}

/// Adds each texel's `value(direct light)` to `per_point` at its open points, spread so that
/// the texel's mean over all its points gains exactly that.
fn spread_over_open_points(layout: &LightmapLayout, direct: &[DirectLight], value: impl Fn(&DirectLight) -> Vec3, per_point: &mut [Vec3]) {
    for (t, d) in layout.objects.iter().flat_map(|o| o.texels.iter()).zip(direct) {
        let range = t.first as usize..(t.first + t.count) as usize;
        let open = layout.samples[range.clone()].iter().filter(|s| !s.sealed).count();
        if open == 0 {
            continue;
        }
        let share = value(d) * (t.count as f32 / open as f32);
        for i in range.filter(|&i| !layout.samples[i].sealed) {
            per_point[i] += share;
        }
    }
}

/// With the denoiser: the indirect light, with the broad sky's, is filtered over each smooth
/// piece of surface.
fn denoise_stage(scene: &Scene, rs: &RenderScene, layout: &LightmapLayout, indirect: &mut [Vec3], settings: &BakeSettings) {
    let params = DenoiseParams::for_photon_density(settings.mean_density_radius(rs.surface_area), settings.stitch_seams);
    denoise_indirect(scene, rs, layout, indirect, &params);
}

/// Indirect irradiance per sample point by final gathers, interpolated by the irradiance cache
/// (or at every point), and the cache's statistics.
#[allow(clippy::too_many_arguments)]
fn gather_stage(
    rs: &RenderScene,
    lights: &LightSet,
    maps: &PhotonMaps,
    irradiance: &IrradianceMap,
    layout: &LightmapLayout,
    settings: &BakeSettings,
    progress: &Progress,
) -> Result<(Vec<Vec3>, CacheReport)> {
    let ctx = GatherContext {
        rs,
        irradiance,
        world: lights.environment(),
        emission: !settings.sample_emitters,
        through_specular: maps.caustic.is_none(),
        max_depth: settings.max_depth,
        hit_lights: settings.gather_shadow_rays.then(|| HitLights::new(lights, rs)),
    };
    let gp = GatherParams { rays_per_batch: settings.gather_rays, eps: settings.gather_eps, max_rays: settings.max_gather_rays };
    let (e, stats) = if settings.irradiance_cache {
        let cp = CacheParams { a: settings.max_cache_error, in_front_test: settings.in_front_test, gradients: settings.cache_gradients };
        let (e, stats, _cache) = indirect_cached(&ctx, layout, &gp, cp, settings.seed, progress)?;
        (e, stats)
    } else {
        indirect_every_texel(&ctx, layout, &gp, settings.seed, progress)?
    };
    Ok((e, CacheReport { records: stats.records, gathers: stats.gathers, gather_rays: stats.rays, passes: stats.passes }))
}

/// Caustic irradiance per sample point, straight from the caustic map; `None` without one.
fn caustic_stage(maps: &PhotonMaps, estimates: &Estimates, layout: &LightmapLayout, progress: &Progress) -> Result<Option<Vec<Vec3>>> {
    match &maps.caustic {
        Some(cmap) if !cmap.is_empty() => {
            let est = &estimates.caustic;
            Ok(Some(for_samples_heap(layout, progress, "caustics", |s, heap| if s.sealed { Vec3::ZERO } else { mapped(s, irradiance(cmap, s.p, s.ns, est, heap)) })?))
        }
        _ => Ok(None),
    }
}

/// A photon-density estimate `e` at point `s`, which has no direction to turn to a normal
/// map: scaled by the length of the map's mean normal (the share of light its spread takes).
fn mapped(s: &crate::lightmap::SamplePoint, e: Vec3) -> Vec3 {
    e * s.mapped_length()
}

/// What every texel (direct light) and sample point (indirect, caustics) received.
struct TexelValues<'a> {
    direct: &'a [Vec3],
    indirect: &'a [Vec3],
    caustic: Option<&'a [Vec3]>,
}

/// The images: each texel the mean of its sample points, E/π, every object's texels written
/// into its image (its own, or its atlas page), then dilation into the gutter; and the objects
/// with where their texels went, with their entries of the report. (`mesh_offsets`: each
/// object's first render-scene triangle, which also numbers its charts apart from the others'
/// on a shared page.)
fn image_stage(scene: &Scene, mesh_offsets: &[u32], plan: &MapPlan, layout: &LightmapLayout, values: &TexelValues, options: ImageOptions, report: &mut Report) -> Result<(Vec<LightmapImage>, Vec<BakedObject>)> {
    let mut images: Vec<(LightmapImage, ImageTexels, Option<Vec<Vec3>>)> = plan
        .images
        .iter()
        .map(|spec| {
            let n = spec.resolution as usize;
            let image = LightmapImage { name: spec.name.clone(), resolution: spec.resolution, lightmap: vec![Vec3::ZERO; n * n], caustics: None, texels: 0, page: spec.page };
            (image, ImageTexels { kinds: vec![TexelKind::Gutter; n * n], charts: vec![seams::NO_CHART; n * n] }, values.caustic.map(|_| vec![Vec3::ZERO; n * n]))
        })
        .collect();
    let mut objects = Vec::with_capacity(layout.objects.len());
    let mut seams: Vec<Vec<Seam>> = Vec::with_capacity(layout.objects.len());
    let mut texel_index = 0usize;
    for (obj, planned) in layout.objects.iter().zip(&plan.objects) {
        let (image, texels, caus) = &mut images[obj.image as usize];
        let n = obj.resolution as usize;
        let m = &scene.meshes[obj.object as usize];
        let base = mesh_offsets[obj.object as usize];
        let global = |c: u32| if c == seams::NO_CHART { c } else { base + c };
        seams.push(seams::find(m, obj.resolution, &obj.charts).into_iter().map(|s| Seam { charts: s.charts.map(global), ..s }).collect());
        for t in &obj.texels {
            let i = t.y as usize * n + t.x as usize;
            let range = t.first as usize..(t.first + t.count) as usize;
            texels.charts[i] = layout.samples[range.clone()].first().map_or(seams::NO_CHART, |s| global(obj.charts[(s.prim - base) as usize]));
            texels.kinds[i] = if layout.samples[range.clone()].iter().all(|s| s.sealed) {
                TexelKind::Sealed
            } else if t.covered {
                TexelKind::Covered
            } else {
                TexelKind::Partial
            };
            let k = t.count.max(1) as f32;
            let sum: Vec3 = range.clone().map(|j| values.indirect[j]).sum();
            image.lightmap[i] = (values.direct[texel_index] + sum / k) / PI;
            texel_index += 1;
            if let (Some(c), Some(cs)) = (caus.as_mut(), values.caustic) {
                c[i] = range.map(|j| cs[j]).sum::<Vec3>() / (k * PI);
            }
        }
        image.texels += obj.texels.len();
        let moved = planned.generated || planned.atlas.is_some();
        let written_uvs = moved.then(|| {
            let uv = m.lightmap_uvs.as_ref().unwrap();
            m.indices.iter().map(|t| t.map(|i| uv[i as usize])).collect()
        });
        objects.push(BakedObject { object: obj.object, name: obj.name.clone(), image: obj.image as usize, texels: obj.texels.len(), atlas: planned.atlas, written_uvs, unwrapped: planned.generated });
        report.objects.insert(
            obj.name.clone(),
            ObjectReport {
                texels: obj.texels.len(),
                resolution: planned.resolution,
                texel_density: planned.texel_density,
                page: planned.atlas.map(|a| a.page),
                uv_scale: planned.atlas.and_then(|a| a.transform).map(|t| t.scale),
                uv_offset: planned.atlas.and_then(|a| a.transform).map(|t| t.offset.to_array()),
                file: None,
                caustics_file: None,
                seams: SeamReport::default(),
            },
        );
    }
    let finished: Vec<(LightmapImage, Vec<(usize, SeamReport)>)> = images
        .into_par_iter()
        .enumerate()
        .map(|(k, (image, texels, caus))| {
            let on_page: Vec<(usize, &[Seam])> = layout.objects.iter().enumerate().filter(|(_, o)| o.image as usize == k).map(|(i, _)| (i, seams[i].as_slice())).collect();
            finish_image(image, texels.view(), caus, &on_page, options)
        })
        .collect();
    let mut out = Vec::with_capacity(finished.len());
    for (image, seam_reports) in finished {
        if image.lightmap.iter().any(|v| !v.is_finite()) {
            return Err(crate::Error::Scene(format!("lightmap '{}': the bake produced non-finite texels (image {})", image.name, out.len())));
        }
        for (i, r) in seam_reports {
            if let Some(o) = report.objects.get_mut(&layout.objects[i].name) {
                o.seams = r;
            }
        }
        out.push(image);
    }
    if let Some(size) = out.iter().find(|i| i.page.is_some()).map(|i| i.resolution) {
        let pages = out
            .iter()
            .enumerate()
            .map(|(k, image)| PageReport {
                name: image.name.clone(),
                file: None,
                caustics_file: None,
                fill_rate: image.texels as f64 / (image.resolution as f64).powi(2),
                objects: objects.iter().filter(|o| o.image == k).map(|o| o.name.clone()).collect(),
            })
            .collect();
        report.atlas = Some(AtlasReport { size, pages });
    }
    Ok((out, objects))
}

/// An image's texels as the seams see them (see [`seams::Texels`]).
struct ImageTexels {
    kinds: Vec<TexelKind>,
    charts: Vec<u32>,
}

impl ImageTexels {
    fn view(&self) -> seams::Texels<'_> {
        seams::Texels { kinds: &self.kinds, charts: &self.charts }
    }
}

/// What the image stage does to a filled image.
#[derive(Clone, Copy)]
struct ImageOptions {
    /// Gutter texels around each chart.
    dilation: u32,
    stitch_seams: bool,
}

/// One image's gutter and seams: dilation, then (when asked) stitching of its objects' seams
/// (`on_page`: object index and seams), with each object's seam step before and after.
fn finish_image(mut image: LightmapImage, texels: seams::Texels, caustics: Option<Vec<Vec3>>, on_page: &[(usize, &[Seam])], options: ImageOptions) -> (LightmapImage, Vec<(usize, SeamReport)>) {
    let n = image.resolution as usize;
    let baked: Vec<bool> = texels.kinds.iter().map(|k| *k != TexelKind::Gutter).collect();
    dilate(&mut image.lightmap, &mut baked.clone(), n, options.dilation);
    let before: Vec<f64> = on_page.iter().map(|(_, s)| seams::discontinuity(&image.lightmap, n, texels, s)).collect();
    let all: Vec<Seam> = on_page.iter().flat_map(|(_, s)| s.iter().copied()).collect();
    if options.stitch_seams {
        seams::stitch(&mut image.lightmap, n, texels, &all);
    }
    if let Some(mut c) = caustics {
        dilate(&mut c, &mut baked.clone(), n, options.dilation);
        if options.stitch_seams {
            seams::stitch(&mut c, n, texels, &all);
        }
        image.caustics = Some(c).filter(|c| c.iter().any(|v| v.max_element() > 0.0));
    }
    let reports = on_page
        .iter()
        .zip(before)
        .map(|((i, s), before)| {
            let after = seams::discontinuity(&image.lightmap, n, texels, s);
            (*i, SeamReport { seams: s.len(), discontinuity_before: before, discontinuity_after: after })
        })
        .collect();
    (image, reports)
}

/// Chunk of sample points between progress reports.
const CHUNK: usize = 8192;

fn for_items<T, F>(n: usize, progress: &Progress, phase: &str, f: F) -> Result<Vec<T>>
where
    T: Send,
    F: Fn(usize) -> T + Sync,
{
    let mut out = Vec::with_capacity(n);
    for start in (0..n).step_by(CHUNK) {
        let end = (start + CHUNK).min(n);
        let part: Vec<T> = (start..end).into_par_iter().map(&f).collect();
        out.extend(part);
        progress.update(phase, end as f32 / n.max(1) as f32)?;
    }
    Ok(out)
}

fn for_samples_heap<F>(layout: &LightmapLayout, progress: &Progress, phase: &str, f: F) -> Result<Vec<Vec3>>
where
    F: Fn(&crate::lightmap::SamplePoint, &mut NearestHeap) -> Vec3 + Sync,
{
    let n = layout.samples.len();
    let mut out = Vec::with_capacity(n);
    for start in (0..n).step_by(CHUNK) {
        let end = (start + CHUNK).min(n);
        let part: Vec<Vec3> = layout.samples[start..end]
            .par_iter()
            .map_init(NearestHeap::new, |heap, s| f(s, heap))
            .collect();
        out.extend(part);
        progress.update(phase, end as f32 / n.max(1) as f32)?;
    }
    Ok(out)
}
