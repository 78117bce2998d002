//! The bake, as its stages: unwrap → kd-tree → photons → texels → direct → indirect (photon
//! density, or precompute + final gather) → caustics → images. Each stage is a function that
//! returns its product and fills its part of the report; [`bake`] runs them in order and
//! times each.

mod emitters;
pub mod report;

pub use report::{indexmap_like, CacheReport, MemoryReport, ObjectReport, PhotonReport, Report};

use crate::error::Result;
use crate::gather::cache::CacheParams;
use crate::gather::direct::{direct_irradiance, DirectScope};
use crate::gather::final_gather::{GatherContext, GatherParams};
use crate::gather::irradiance_points::IrradianceMap;
use crate::gather::photon_density::indirect_density;
use crate::gather::schedule::{indirect_cached, indirect_every_texel};
use crate::lightmap::{dilate::dilate, leak, raster, LightmapLayout};
use crate::lights::LightSet;
use crate::photon::estimate::{irradiance, Estimate, KindMask};
use crate::photon::trace::{trace_photons, PhotonMaps, TraceParams};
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
use std::time::Instant;

/// The baked maps of one object. Images are row-major, row 0 at the top, texel value E/π.
#[derive(Clone, Debug)]
pub struct ObjectMaps {
    pub object: u32,
    pub name: String,
    pub resolution: u32,
    pub lightmap: Vec<Vec3>,
    /// Present when caustic paths reach this object.
    pub caustics: Option<Vec<Vec3>>,
    /// Texels with at least one sample point.
    pub texels: usize,
    /// Lightmap UVs xatlas made for this object (it had none), per triangle corner, image
    /// convention; the scene's mesh was re-indexed to match.
    pub generated_uvs: Option<Vec<[glam::Vec2; 3]>>,
}

pub struct BakeOutput {
    pub maps: Vec<ObjectMaps>,
    pub report: Report,
}

struct Timer {
    start: Instant,
    phase: Instant,
}

impl Timer {
    fn lap(&mut self, report: &mut Report, name: &str) {
        report.phases.insert(name, self.phase.elapsed().as_secs_f64());
        self.phase = Instant::now();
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
        for m in &mut out.maps {
            m.lightmap.iter_mut().chain(m.caustics.iter_mut().flatten()).for_each(|v| *v *= norm);
        }
        for (i, m) in out.maps.iter().enumerate() {
            if m.lightmap.iter().chain(m.caustics.iter().flatten()).any(|v| !v.is_finite()) {
                return Err(crate::Error::Scene(format!("object '{}': its lighting exceeds the range of 32-bit floats (object {i})", m.name)));
            }
        }
    }
    Ok(out)
}

/// The density estimates of this bake, each built once from the settings and the scene's
/// radii.
struct Estimates {
    /// The global map, every kind of photon (the final gather's precompute and fallback).
    global: Estimate,
    /// The global map without the photons of direct light, which is computed exactly (photon
    /// density at the texels).
    indirect: Estimate,
    caustic: Estimate,
}

impl Estimates {
    fn new(settings: &BakeSettings, rs: &RenderScene) -> Estimates {
        let (max_dist, caustic_max_dist) = settings.resolve_radii(rs.surface_area, rs.bounds.diagonal());
        let global = Estimate { k: settings.num_nearest, max_dist, kinds: KindMask::ALL, cone_filter: false };
        Estimates {
            global,
            indirect: Estimate { kinds: KindMask::INDIRECT, ..global },
            caustic: Estimate { k: settings.caustic_num_nearest, max_dist: caustic_max_dist, kinds: KindMask::CAUSTIC, cone_filter: true },
        }
    }
}

fn run_stages(scene: &mut Scene, settings: &BakeSettings, progress: &Progress, warnings: Vec<String>, start: Instant) -> Result<BakeOutput> {
    let mut timer = Timer { start, phase: Instant::now() };
    let mut report = Report { settings: Some(settings.clone()), threads: rayon::current_num_threads(), warnings, ..Default::default() };
    report.memory = check_memory(scene, settings)?;
    progress.update("prepare", 0.0)?;
    let generated = unwrap_stage(scene, &mut report)?;
    if generated.iter().any(|g| *g) {
        timer.lap(&mut report, "unwrap");
    }
    let (rs, lights) = kdtree_stage(scene, &mut report);
    timer.lap(&mut report, "kdtree");
    let estimates = Estimates::new(settings, &rs);
    let maps = photon_stage(&rs, &lights, settings, &estimates, progress, &mut report)?;
    timer.lap(&mut report, "photons");
    let layout = texel_stage(scene, &rs, settings, &mut report);
    timer.lap(&mut report, "texels");
    let direct = direct_stage(&rs, &lights, &layout, settings, progress)?;
    timer.lap(&mut report, "direct");
    let indirect = match settings.indirect {
        IndirectMethod::PhotonDensity => {
            indirect_density(&maps.global, &layout, &estimates.indirect, &SurfaceBoundary { rs: &rs, edges: true }, progress)?.0
        }
        IndirectMethod::FinalGather => {
            let irradiance = IrradianceMap::build(&maps.global, &maps.global_traced, &estimates.global, &SurfaceBoundary { rs: &rs, edges: false });
            timer.lap(&mut report, "precompute");
            let (e, cache) = gather_stage(scene, &rs, &maps, &irradiance, &estimates, &layout, settings, progress)?;
            report.irradiance_cache = cache;
            e
        }
    };
    timer.lap(&mut report, "indirect");
    let caustic = caustic_stage(&maps, &estimates, &layout, progress)?;
    timer.lap(&mut report, "caustics");
    let out = image_stage(scene, &layout, &direct, &indirect, caustic.as_deref(), &generated, settings.dilation, &mut report)?;
    timer.lap(&mut report, "images");
    report.memory.peak_rss_bytes = crate::memory::peak_rss_bytes();
    report.seconds_total = timer.start.elapsed().as_secs_f64();
    progress.update("done", 1.0)?;
    Ok(BakeOutput { maps: out, report })
}

/// Refuses the bake before any work when its estimated peak exceeds `memory_limit`.
fn check_memory(scene: &Scene, settings: &BakeSettings) -> Result<MemoryReport> {
    let estimate = crate::memory::MemoryEstimate::of(scene, settings);
    estimate.check(settings.memory_limit)?;
    Ok(MemoryReport { estimate_bytes: estimate.total, estimate, limit_bytes: settings.memory_limit, peak_rss_bytes: None })
}

/// Gives the objects to light that have no lightmap UVs some from xatlas. Returns, per mesh,
/// whether it was unwrapped.
fn unwrap_stage(scene: &mut Scene, report: &mut Report) -> Result<Vec<bool>> {
    let diffuse: Vec<bool> = {
        let mut w = Vec::new();
        let models = crate::material::reduce_materials(scene, &mut w);
        scene.meshes.iter().map(|m| m.material_indices.iter().any(|&k| models[k as usize].is_diffuse())).collect()
    };
    let mut generated = vec![false; scene.meshes.len()];
    for (i, m) in scene.meshes.iter_mut().enumerate() {
        if m.bake && diffuse[i] && m.lightmap_uvs.is_none() && !m.indices.is_empty() {
            let charts = crate::lightmap::unwrap::unwrap_mesh(m)?;
            report.warnings.push(format!("mesh '{}': no lightmap UVs; unwrapped with xatlas into {charts} chart(s)", m.name));
            generated[i] = true;
        }
    }
    Ok(generated)
}

/// The render scene (per-triangle data and the kd-tree) and the emitters.
fn kdtree_stage(scene: &Scene, report: &mut Report) -> (RenderScene, LightSet) {
    let rs = RenderScene::build(scene, &Default::default(), &mut report.warnings);
    report.triangles = rs.tris.len();
    let lights = LightSet::build(scene, &rs);
    report.warnings.extend(crate::lights::enclosure_warnings(&lights, scene, &rs));
    (rs, lights)
}

/// Traces the global and caustic photon maps.
fn photon_stage(rs: &RenderScene, lights: &LightSet, settings: &BakeSettings, estimates: &Estimates, progress: &Progress, report: &mut Report) -> Result<PhotonMaps> {
    let trace = TraceParams {
        photons: settings.photons,
        caustic_photons: if rs.has_specular { settings.caustic_photons } else { 0 },
        max_depth: settings.max_depth,
        seed: settings.seed,
        direct_in_global_map: settings.indirect == IndirectMethod::FinalGather,
    };
    let maps = trace_photons(rs, lights, &trace, progress)?;
    report.warnings.extend(maps.warnings.iter().cloned());
    report.photons = PhotonReport {
        emitted: maps.global_stats.emitted,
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
fn texel_stage(scene: &Scene, rs: &RenderScene, settings: &BakeSettings, report: &mut Report) -> LightmapLayout {
    let mut layout = raster::rasterize(scene, rs, settings.supersampling, &mut report.warnings);
    if settings.leak_guard {
        report.leak_guard_moved = leak::guard(rs, &mut layout);
    }
    report.sample_points = layout.samples.len();
    report.texels = layout.objects.iter().map(|o| o.texels.len()).sum();
    layout
}

/// Direct irradiance per texel (its sample points share the strata).
fn direct_stage(rs: &RenderScene, lights: &LightSet, layout: &LightmapLayout, settings: &BakeSettings, progress: &Progress) -> Result<Vec<Vec3>> {
    let gather = settings.indirect == IndirectMethod::FinalGather;
    let scope = DirectScope { mesh_lights: settings.sample_emitters || !gather, world: !gather };
    let texels: Vec<(usize, usize)> = layout
        .objects
        .iter()
        .flat_map(|o| o.texels.iter().map(|t| (t.first as usize, t.count as usize)))
        .collect();
    for_items(texels.len(), progress, "direct", |i| {
        let (first, count) = texels[i];
        let mut rng = Rng::for_item(settings.seed, DOMAIN_DIRECT, i as u64);
        let points = &layout.samples[first..first + count];
        let open: Vec<_> = points.iter().filter(|s| !s.sealed).copied().collect();
        if open.is_empty() {
            return Vec3::ZERO;
        }
        // Sealed points are dark: the texel's mean counts them as zero.
        direct_irradiance(rs, lights, &open, settings.direct_samples, scope, &mut rng) * (open.len() as f32 / points.len() as f32)
    })
}

/// Indirect irradiance per sample point by final gathers, interpolated by the irradiance cache
/// (or at every point), and the cache's statistics.
#[allow(clippy::too_many_arguments)]
fn gather_stage(
    scene: &Scene,
    rs: &RenderScene,
    maps: &PhotonMaps,
    irradiance: &IrradianceMap,
    estimates: &Estimates,
    layout: &LightmapLayout,
    settings: &BakeSettings,
    progress: &Progress,
) -> Result<(Vec<Vec3>, CacheReport)> {
    let ctx = GatherContext {
        rs,
        irradiance,
        global: &maps.global,
        fallback: estimates.global,
        world: scene.world.map_or(Vec3::ZERO, |w| w.color),
        emission: !settings.sample_emitters,
        through_specular: maps.caustic.is_none(),
        max_depth: settings.max_depth,
    };
    let gp = GatherParams { rays_per_batch: settings.gather_rays, eps: settings.gather_eps, max_rays: settings.max_gather_rays };
    let (e, stats) = if settings.irradiance_cache {
        let cp = CacheParams { a: settings.max_cache_error, in_front_test: settings.in_front_test, gradients: settings.cache_gradients };
        let (e, stats, _cache) = indirect_cached(&ctx, layout, &gp, cp, settings.seed, progress)?;
        (e, stats)
    } else {
        indirect_every_texel(&ctx, layout, &gp, settings.seed, progress)?
    };
    Ok((e, CacheReport { records: stats.records, gathers: stats.gathers, gather_rays: stats.rays }))
}

/// Caustic irradiance per sample point, straight from the caustic map; `None` without one.
fn caustic_stage(maps: &PhotonMaps, estimates: &Estimates, layout: &LightmapLayout, progress: &Progress) -> Result<Option<Vec<Vec3>>> {
    match &maps.caustic {
        Some(cmap) if !cmap.is_empty() => {
            let est = &estimates.caustic;
            Ok(Some(for_samples_heap(layout, progress, "caustics", |s, heap| if s.sealed { Vec3::ZERO } else { irradiance(cmap, s.p, s.ns, est, heap) })?))
        }
        _ => Ok(None),
    }
}

/// The images: each texel the mean of its sample points, E/π, then dilation into the gutter;
/// the objects' entries of the report.
#[allow(clippy::too_many_arguments)]
fn image_stage(
    scene: &Scene,
    layout: &LightmapLayout,
    direct: &[Vec3],
    indirect: &[Vec3],
    caustic: Option<&[Vec3]>,
    generated: &[bool],
    dilation: u32,
    report: &mut Report,
) -> Result<Vec<ObjectMaps>> {
    let mut out = Vec::with_capacity(layout.objects.len());
    let mut texel_index = 0usize;
    for obj in &layout.objects {
        let n = obj.resolution as usize;
        let mut light = vec![Vec3::ZERO; n * n];
        let mut filled = vec![false; n * n];
        let mut caus = caustic.map(|_| vec![Vec3::ZERO; n * n]);
        for t in &obj.texels {
            let i = t.y as usize * n + t.x as usize;
            let range = t.first as usize..(t.first + t.count) as usize;
            let k = t.count.max(1) as f32;
            let sum: Vec3 = range.clone().map(|j| indirect[j]).sum();
            light[i] = (direct[texel_index] + sum / k) / PI;
            texel_index += 1;
            if let (Some(c), Some(cs)) = (caus.as_mut(), caustic) {
                c[i] = range.map(|j| cs[j]).sum::<Vec3>() / (k * PI);
            }
            filled[i] = true;
        }
        let mut cfilled = filled.clone();
        dilate(&mut light, &mut filled, n, dilation);
        if let Some(c) = caus.as_mut() {
            dilate(c, &mut cfilled, n, dilation);
        }
        let caus = caus.filter(|c| c.iter().any(|v| v.max_element() > 0.0));
        if light.iter().any(|v| !v.is_finite()) {
            return Err(crate::Error::Scene(format!("object '{}': the bake produced non-finite texels (object {})", obj.name, out.len())));
        }
        report.objects.insert(obj.name.clone(), ObjectReport { texels: obj.texels.len(), resolution: obj.resolution, file: None, caustics_file: None });
        let generated_uvs = generated[obj.object as usize].then(|| {
            let m = &scene.meshes[obj.object as usize];
            let uv = m.lightmap_uvs.as_ref().unwrap();
            m.indices.iter().map(|t| t.map(|i| uv[i as usize])).collect()
        });
        out.push(ObjectMaps {
            object: obj.object,
            name: obj.name.clone(),
            resolution: obj.resolution,
            lightmap: light,
            caustics: caus,
            texels: obj.texels.len(),
            generated_uvs,
        });
    }
    Ok(out)
}

/// Chunk of sample points between progress reports.
const CHUNK: usize = 8192;

fn for_items<F>(n: usize, progress: &Progress, phase: &str, f: F) -> Result<Vec<Vec3>>
where
    F: Fn(usize) -> Vec3 + Sync,
{
    let mut out = Vec::with_capacity(n);
    for start in (0..n).step_by(CHUNK) {
        let end = (start + CHUNK).min(n);
        let part: Vec<Vec3> = (start..end).into_par_iter().map(&f).collect();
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
