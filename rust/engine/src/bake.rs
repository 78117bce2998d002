//! The bake: validate → kd-tree → photons → texels → direct + indirect + caustics → images.
//! Each stage is timed for the report.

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
use crate::photon::trace::{trace_photons, TraceParams};
use crate::photon::NearestHeap;
use crate::progress::Progress;
use crate::render_scene::{RenderScene, SurfaceBoundary};
use crate::sampling::Rng;
use crate::scene::Scene;
use crate::settings::{BakeSettings, IndirectMethod};
use glam::Vec3;
use rayon::prelude::*;
use serde::Serialize;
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

#[derive(Clone, Debug, Default, Serialize)]
pub struct PhotonReport {
    pub emitted: u64,
    pub global_stored: u64,
    pub caustic_emitted: u64,
    pub caustic_stored: u64,
    pub bytes_per_photon: usize,
    pub max_dist: f32,
    pub caustic_max_dist: f32,
}

#[derive(Clone, Debug, Default, Serialize)]
pub struct CacheReport {
    pub records: usize,
    pub gathers: usize,
    pub gather_rays: u64,
}

#[derive(Clone, Debug, Serialize)]
pub struct ObjectReport {
    pub texels: usize,
    pub resolution: u32,
    /// Output file name (set by the writer).
    pub file: Option<String>,
    pub caustics_file: Option<String>,
}

/// What `report.json` holds.
#[derive(Clone, Debug, Default, Serialize)]
pub struct Report {
    pub seconds_total: f64,
    /// Phase name → seconds, in the order the phases ran.
    pub phases: indexmap_like::OrderedMap<f64>,
    pub photons: PhotonReport,
    pub irradiance_cache: CacheReport,
    pub objects: indexmap_like::OrderedMap<ObjectReport>,
    pub warnings: Vec<String>,
    pub settings: Option<BakeSettings>,
    pub triangles: usize,
    pub threads: usize,
    pub texels: usize,
    pub sample_points: usize,
    pub leak_guard_moved: usize,
    pub memory: MemoryReport,
}

/// The memory estimate made before the bake, and what the process actually held.
#[derive(Clone, Debug, Default, Serialize)]
pub struct MemoryReport {
    pub estimate_bytes: u64,
    pub estimate: crate::memory::MemoryEstimate,
    /// `memory_limit` (0: none).
    pub limit_bytes: u64,
    /// Peak resident set of the whole process at the end of the bake (Linux only).
    pub peak_rss_bytes: Option<u64>,
}

/// A small insertion-ordered string map that serialises as a JSON object.
pub mod indexmap_like {
    use serde::ser::{Serialize, SerializeMap, Serializer};

    #[derive(Clone, Debug)]
    pub struct OrderedMap<V>(pub Vec<(String, V)>);

    impl<V> Default for OrderedMap<V> {
        fn default() -> Self {
            Self(Vec::new())
        }
    }

    impl<V> OrderedMap<V> {
        pub fn insert(&mut self, k: impl Into<String>, v: V) {
            let k = k.into();
            if let Some(e) = self.0.iter_mut().find(|e| e.0 == k) {
                e.1 = v;
            } else {
                self.0.push((k, v));
            }
        }
        pub fn get(&self, k: &str) -> Option<&V> {
            self.0.iter().find(|e| e.0 == k).map(|e| &e.1)
        }
        pub fn get_mut(&mut self, k: &str) -> Option<&mut V> {
            self.0.iter_mut().find(|e| e.0 == k).map(|e| &mut e.1)
        }
    }

    impl<V: Serialize> Serialize for OrderedMap<V> {
        fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
            let mut m = s.serialize_map(Some(self.0.len()))?;
            for (k, v) in &self.0 {
                m.serialize_entry(k, v)?;
            }
            m.end()
        }
    }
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
    let result = bake_validated(scene, settings, progress, v.warnings, start);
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

/// The emitted quantities of a scene: light powers, material emission, the world colour.
struct EmitterValues {
    lights: Vec<f32>,
    emission: Vec<Vec3>,
    world: Option<Vec3>,
}

impl EmitterValues {
    fn of(scene: &Scene) -> Self {
        Self {
            lights: scene.lights.iter().map(|l| l.power).collect(),
            emission: scene.materials.iter().map(|m| m.emission).collect(),
            world: scene.world.map(|w| w.color),
        }
    }

    /// The largest emitted value (in whatever unit each emitter has), 1 when there is none.
    fn brightest(&self) -> f32 {
        let m = self
            .lights
            .iter()
            .copied()
            .chain(self.emission.iter().map(|e| e.max_element()))
            .chain(self.world.map(|w| w.max_element()))
            .fold(0.0f32, f32::max);
        if m > 0.0 && m.is_finite() {
            m
        } else {
            1.0
        }
    }

    fn scaled(&self, k: f32) -> Self {
        Self { lights: self.lights.iter().map(|p| p * k).collect(), emission: self.emission.iter().map(|e| *e * k).collect(), world: self.world.map(|w| w * k) }
    }

    fn apply(&self, scene: &mut Scene) {
        scene.lights.iter_mut().zip(&self.lights).for_each(|(l, p)| l.power = *p);
        scene.materials.iter_mut().zip(&self.emission).for_each(|(m, e)| m.emission = *e);
        if let (Some(w), Some(c)) = (scene.world.as_mut(), self.world) {
            w.color = c;
        }
    }
}

fn bake_validated(scene: &mut Scene, settings: &BakeSettings, progress: &Progress, warnings: Vec<String>, start: Instant) -> Result<BakeOutput> {
    let mut timer = Timer { start, phase: Instant::now() };
    let mut report = Report { settings: Some(settings.clone()), threads: rayon::current_num_threads(), warnings, ..Default::default() };
    // Refused before any work when it would not fit.
    let estimate = crate::memory::MemoryEstimate::of(scene, settings);
    estimate.check(settings.memory_limit)?;
    report.memory = MemoryReport { estimate_bytes: estimate.total, estimate, limit_bytes: settings.memory_limit, peak_rss_bytes: None };
    progress.update("prepare", 0.0)?;
    // Objects to light but without lightmap UVs are unwrapped with xatlas.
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
    if generated.iter().any(|g| *g) {
        timer.lap(&mut report, "unwrap");
    }
    let rs = RenderScene::build(scene, &Default::default(), &mut report.warnings);
    report.triangles = rs.tris.len();
    let lights = LightSet::build(scene, &rs);
    report.warnings.extend(crate::lights::enclosure_warnings(&lights, scene, &rs));
    timer.lap(&mut report, "kdtree");

    let (max_dist, caustic_max_dist) = settings.resolve_radii(rs.surface_area, rs.bounds.diagonal());
    let trace = TraceParams {
        photons: settings.photons,
        caustic_photons: if rs.has_specular { settings.caustic_photons } else { 0 },
        max_depth: settings.max_depth,
        seed: settings.seed,
        direct_in_global_map: settings.indirect == IndirectMethod::FinalGather,
    };
    let maps = trace_photons(&rs, &lights, &trace, progress)?;
    report.warnings.extend(maps.warnings.iter().cloned());
    report.photons = PhotonReport {
        emitted: maps.global_stats.emitted,
        global_stored: maps.global_stats.stored,
        caustic_emitted: maps.caustic_stats.emitted,
        caustic_stored: maps.caustic_stats.stored,
        bytes_per_photon: maps.global.bytes_per_photon(),
        max_dist,
        caustic_max_dist,
    };
    timer.lap(&mut report, "photons");

    let mut layout: LightmapLayout = raster::rasterize(scene, &rs, settings.supersampling, &mut report.warnings);
    if settings.leak_guard {
        report.leak_guard_moved = leak::guard(&rs, &mut layout);
    }
    report.sample_points = layout.samples.len();
    report.texels = layout.objects.iter().map(|o| o.texels.len()).sum();
    timer.lap(&mut report, "texels");

    // Direct light, per texel (its points share the strata).
    let gather = settings.indirect == IndirectMethod::FinalGather;
    let scope = DirectScope { mesh_lights: settings.sample_emitters || !gather, world: !gather };
    let texels: Vec<(usize, usize)> = layout
        .objects
        .iter()
        .flat_map(|o| o.texels.iter().map(|t| (t.first as usize, t.count as usize)))
        .collect();
    let direct = for_items(texels.len(), progress, "direct", |i| {
        let (first, count) = texels[i];
        let mut rng = Rng::for_item(settings.seed, DOMAIN_DIRECT, i as u64);
        let points = &layout.samples[first..first + count];
        let open: Vec<_> = points.iter().filter(|s| !s.sealed).copied().collect();
        if open.is_empty() {
            return Vec3::ZERO;
        }
        // Sealed points are dark: the texel's mean counts them as zero.
        direct_irradiance(&rs, &lights, &open, settings.direct_samples, scope, &mut rng) * (open.len() as f32 / points.len() as f32)
    })?;
    timer.lap(&mut report, "direct");

    // Indirect light.
    let indirect: Vec<Vec3> = match settings.indirect {
        IndirectMethod::PhotonDensity => {
            let est = Estimate { k: settings.num_nearest, max_dist, kinds: KindMask::INDIRECT, cone_filter: false };
            indirect_density(&maps.global, &layout, &est, &SurfaceBoundary { rs: &rs, edges: true }, progress)?.0
        }
        IndirectMethod::FinalGather => {
            let irr = IrradianceMap::build(&maps.global, &maps.global_traced, settings.num_nearest, max_dist, &SurfaceBoundary { rs: &rs, edges: false });
            timer.lap(&mut report, "precompute");
            let world = scene.world.map_or(Vec3::ZERO, |w| w.color);
            let ctx = GatherContext {
                rs: &rs,
                irradiance: &irr,
                global: &maps.global,
                fallback: Estimate { k: settings.num_nearest, max_dist, kinds: KindMask::ALL, cone_filter: false },
                world,
                emission: !settings.sample_emitters,
                through_specular: maps.caustic.is_none(),
                max_depth: settings.max_depth,
            };
            let gp = GatherParams { rays_per_batch: settings.gather_rays, eps: settings.gather_eps, max_rays: settings.max_gather_rays };
            let (e, stats) = if settings.irradiance_cache {
                let cp = CacheParams { a: settings.max_cache_error, in_front_test: settings.in_front_test, gradients: settings.cache_gradients };
                let (e, stats, _cache) = indirect_cached(&ctx, &layout, &gp, cp, settings.seed, progress)?;
                (e, stats)
            } else {
                indirect_every_texel(&ctx, &layout, &gp, settings.seed, progress)?
            };
            report.irradiance_cache = CacheReport { records: stats.records, gathers: stats.gathers, gather_rays: stats.rays };
            e
        }
    };
    timer.lap(&mut report, "indirect");

    // Caustics straight from the caustic map.
    let caustic: Option<Vec<Vec3>> = match &maps.caustic {
        Some(cmap) if !cmap.is_empty() => {
            let est = Estimate { k: settings.caustic_num_nearest, max_dist: caustic_max_dist, kinds: KindMask::CAUSTIC, cone_filter: true };
            Some(for_samples_heap(&layout, progress, "caustics", |s, heap| if s.sealed { Vec3::ZERO } else { irradiance(cmap, s.p, s.ns, &est, heap) })?)
        }
        _ => None,
    };
    timer.lap(&mut report, "caustics");

    // Texels: the mean of their sample points, E/π, then dilation into the gutter.
    let mut out = Vec::with_capacity(layout.objects.len());
    let mut texel_index = 0usize;
    for obj in &layout.objects {
        let n = obj.resolution as usize;
        let mut light = vec![Vec3::ZERO; n * n];
        let mut filled = vec![false; n * n];
        let mut caus = caustic.as_ref().map(|_| vec![Vec3::ZERO; n * n]);
        for t in &obj.texels {
            let i = t.y as usize * n + t.x as usize;
            let range = t.first as usize..(t.first + t.count) as usize;
            let k = t.count.max(1) as f32;
            let sum: Vec3 = range.clone().map(|j| indirect[j]).sum();
            light[i] = (direct[texel_index] + sum / k) / PI;
            texel_index += 1;
            if let (Some(c), Some(cs)) = (caus.as_mut(), caustic.as_ref()) {
                c[i] = range.map(|j| cs[j]).sum::<Vec3>() / (k * PI);
            }
            filled[i] = true;
        }
        let mut cfilled = filled.clone();
        dilate(&mut light, &mut filled, n, settings.dilation);
        if let Some(c) = caus.as_mut() {
            dilate(c, &mut cfilled, n, settings.dilation);
        }
        let caus = caus.filter(|c| c.iter().any(|v| v.max_element() > 0.0));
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
    for (i, m) in out.iter().enumerate() {
        if m.lightmap.iter().any(|v| !v.is_finite()) {
            return Err(crate::Error::Scene(format!("object '{}': the bake produced non-finite texels (object {i})", m.name)));
        }
    }
    timer.lap(&mut report, "images");
    report.memory.peak_rss_bytes = crate::memory::peak_rss_bytes();
    report.seconds_total = timer.start.elapsed().as_secs_f64();
    progress.update("done", 1.0)?;
    Ok(BakeOutput { maps: out, report })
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
