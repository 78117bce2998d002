//! Photon tracing. Photons are traced in fixed batches, each with its own random stream
//! (seeded by the batch index), in parallel; batches are concatenated in index order, so the
//! maps are the same bytes on any number of threads. Each photon's power is divided by the
//! number of photons its light emitted once tracing ends (photons remember their light), and
//! where emission is steered ([`EmissionGuide`]), by its cell's density in the rounds' draws.

use super::guide::{CellCounts, EmissionGuide};
use super::map::PhotonMap;
use super::photon::{oct_decode, oct_encode, PathKind, Photon};
use crate::geometry::offset_ray_origin;
use crate::lights::environment::Environment;
use crate::lights::{EmitterKind, LightSet, PhotonRay, Target};
use crate::material::{reflect, refract};
use crate::progress::Progress;
use crate::render_scene::RenderScene;
use crate::sampling::{cosine_hemisphere, sample_prefix_sum, Rng};
use crate::{error::Result, geometry::Frame, geometry::Ray};
use glam::{Vec2, Vec3};
use rayon::prelude::*;

/// Light paths per batch (the unit of parallel work and of determinism).
pub const BATCH_PATHS: usize = 2048;
/// Batches of the first round, which measures how many photons a path stores.
const PILOT_BATCHES: usize = 8;
/// Tracing gives up after this many emitted paths per wanted photon (lights that light nothing).
const MAX_PATHS_PER_PHOTON: usize = 200;

/// What to trace.
#[derive(Clone, Debug)]
pub struct TraceParams {
    /// Photons to count for the global map: those landing where it is read ([`Readers`]).
    pub photons: usize,
    /// Photons to store in the caustic map (0: no caustic map).
    pub caustic_photons: usize,
    /// Bounces per path.
    pub max_depth: u32,
    pub seed: u64,
    /// Which photons that came straight from a light the global map keeps.
    pub direct_photons: DirectPhotons,
    /// Where the global map is read. Only photons landing there count towards `photons`.
    pub readers: Readers,
}

/// Where the global map's photons are read.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Readers {
    /// Anywhere: the final gather's rays read it at whatever they hit.
    Anywhere,
    /// Only at the texels, which show the front of their surfaces: the photon-density
    /// presets. Photons on the back of a surface are neither stored nor counted (a texel's
    /// estimate would refuse them for their normal), and emission is guided away from the
    /// paths that land none on a front ([`EmissionGuide`]). Photons on surfaces that are not
    /// baked are kept: a baked neighbour in the same plane reads them. In a room lit
    /// through one window, most photons land on the outside of its walls and roof, which no
    /// texel shows: counted, they left `draft` 11 500 indirect photons inside of 200 000.
    FrontSides,
}

/// Which of the photons that came straight from a light the global map keeps.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DirectPhotons {
    /// All of them: the final gather's irradiance estimates read the whole light at a hit.
    All,
    /// Only the broad sky's (the world less the bright part of its image, each photon's power
    /// reduced to the broad part's share of the radiance it left): the photon-density presets
    /// take it from the map with the indirect light, as it varies as slowly over a surface,
    /// while shadow rays take every other light. A few shadow rays cannot find the sky through
    /// a window or an arch (a room lit through one window read 51 % off Cycles at `draft`,
    /// nearly all from its 4 sky rays); its photons do come in through it. Without the other
    /// direct photons the searches visit about half as many.
    BroadSky,
    /// All of them, the broad sky's as for [`DirectPhotons::BroadSky`] and the large mesh
    /// lights' with their power, the other lights' without: the final gather takes those
    /// lights at its rays' hits by shadow rays ([`crate::gather::hit_light`],
    /// [`crate::lights::Emitter::direct_at_gather_hits`]), and their photons only say where the
    /// precomputed irradiance points sit and how far each point's disc reaches (as far as
    /// with their power). Taken from photons, a light's direct share leaked across the edges
    /// of its shadows, as far as a disc: under Sponza's pots, the gathers from under the bowl
    /// read the floor in its shadow as lit as the sunlit floor beside (a chart 4 times
    /// Cycles, and the pot 1.34 times).
    Positions,
}

/// A photon while tracing: full-precision power (scaled once tracing ends) and the normal of the
/// surface on the side it arrived from (for irradiance precomputation, and the stored photon).
#[derive(Clone, Copy, Debug)]
pub struct TracedPhoton {
    pub pos: Vec3,
    pub power: Vec3,
    normal: [i16; 2],
    pub light: u16,
    pub kind: PathKind,
}

fn pack_oct(d: Vec3) -> [i16; 2] {
    let o = oct_encode(d);
    [(o.x * 32767.0).round() as i16, (o.y * 32767.0).round() as i16]
}

fn unpack_oct(o: [i16; 2]) -> Vec3 {
    oct_decode(Vec2::new(o[0] as f32 / 32767.0, o[1] as f32 / 32767.0))
}

impl TracedPhoton {
    /// A photon of `power` (W) at `pos` on a surface facing `normal` (unit), from light `light`.
    pub fn new(pos: Vec3, power: Vec3, normal: Vec3, light: u16, kind: PathKind) -> Self {
        TracedPhoton { pos, power, normal: pack_oct(normal), light, kind }
    }
    pub fn normal(&self) -> Vec3 {
        unpack_oct(self.normal)
    }
    pub fn to_photon(&self) -> Photon {
        Photon::new(self.pos, self.power, self.normal(), self.kind, self.light as usize)
    }
}

/// Figures of a tracing pass.
#[derive(Clone, Debug, Default)]
pub struct PassStats {
    pub emitted: u64,
    /// Photons in the map.
    pub stored: u64,
    /// Photons that landed where the map is read, which `photons` counts: the stored ones,
    /// and the direct light's that a photon-density map leaves out.
    pub counted: u64,
    pub emitted_per_light: Vec<u64>,
}

/// The maps and how they were made.
pub struct PhotonMaps {
    pub global: PhotonMap,
    /// Traced global photons (scaled power, with normals), kept for irradiance precomputation;
    /// empty for [`DirectPhotons::BroadSky`].
    pub global_traced: Vec<TracedPhoton>,
    pub caustic: Option<PhotonMap>,
    pub global_stats: PassStats,
    pub caustic_stats: PassStats,
    pub warnings: Vec<String>,
}

#[derive(Clone, Copy, PartialEq, Eq)]
enum Pass {
    Global,
    Caustic,
}

struct Batch {
    photons: Vec<TracedPhoton>,
    emitted: Vec<u64>,
    /// Photons that landed where the map is read (the kept ones, and the direct light's
    /// that a photon-density map leaves out).
    counted: usize,
    /// Per path of a guided pass: its light, its emission cell, and the photons it counted.
    paths: Vec<(u16, u16, u32)>,
    /// Per photon of a guided pass: its path's emission cell.
    cells: Vec<u16>,
}

/// The specular objects caustic photons are aimed at: one bounding sphere per object with
/// specular triangles, weighted by projected area.
pub fn caustic_targets(rs: &RenderScene) -> Vec<Target> {
    let mut per_mesh: std::collections::BTreeMap<u32, crate::geometry::Aabb> = Default::default();
    for (i, t) in rs.tris.iter().enumerate() {
        if rs.materials[t.material as usize].is_specular() {
            let b = per_mesh.entry(t.mesh).or_default();
            for v in rs.tree.triangle(i as u32) {
                b.grow(*v);
            }
        }
    }
    let mut targets: Vec<Target> = per_mesh
        .values()
        .map(|b| Target { center: b.center(), radius: (b.diagonal() * 0.5).max(1e-6), weight: 0.0 })
        .collect();
    let total: f32 = targets.iter().map(|t| t.radius * t.radius).sum();
    for t in &mut targets {
        t.weight = t.radius * t.radius / total;
    }
    targets
}

/// Traces both maps.
pub fn trace_photons(rs: &RenderScene, lights: &LightSet, params: &TraceParams, progress: &Progress) -> Result<PhotonMaps> {
    let mut warnings = Vec::new();
    let (global, global_stats) = run_pass(rs, lights, params, Pass::Global, params.photons, &[], progress, &mut warnings)?;
    let targets = caustic_targets(rs);
    // Lights of zero size make no caustics (see `trace_path`): no caustic pass without others.
    let (caustic, caustic_stats) = if params.caustic_photons > 0 && rs.has_specular && !targets.is_empty() && lights.caustic_power() > 0.0 {
        let (c, s) = run_pass(rs, lights, params, Pass::Caustic, params.caustic_photons, &targets, progress, &mut warnings)?;
        (Some(c), s)
    } else {
        (None, PassStats::default())
    };
    // Side by side: the top of each balance is serial work that the other map's can overlap.
    let (global_map, caustic_map) = rayon::join(
        || PhotonMap::build(global.par_iter().map(TracedPhoton::to_photon).collect()),
        || caustic.map(|c| PhotonMap::build(c.par_iter().map(TracedPhoton::to_photon).collect())),
    );
    // The traced photons (with their normals) only serve the gather's irradiance precomputation.
    let global_traced = if params.direct_photons == DirectPhotons::BroadSky { Vec::new() } else { global };
    Ok(PhotonMaps { global: global_map, global_traced, caustic: caustic_map, global_stats, caustic_stats, warnings })
}

#[allow(clippy::too_many_arguments)]
fn run_pass(
    rs: &RenderScene,
    lights: &LightSet,
    params: &TraceParams,
    pass: Pass,
    target: usize,
    targets: &[Target],
    progress: &Progress,
    warnings: &mut Vec<String>,
) -> Result<(Vec<TracedPhoton>, PassStats)> {
    let n_lights = lights.emitters.len();
    let mut stats = PassStats { emitted_per_light: vec![0; n_lights], ..Default::default() };
    let mut out: Vec<TracedPhoton> = Vec::new();
    if target == 0 || n_lights == 0 || lights.total_power() <= 0.0 {
        return Ok((out, stats));
    }
    let phase = if pass == Pass::Global { "photons" } else { "caustic photons" };
    let mut next_batch = 0usize;
    // Rounds aim 2 % past what is still missing, so the list ends a little above `target`:
    // reserved once instead of grown by doubling.
    out.reserve(target + target / 8);
    let max_batches = (target * MAX_PATHS_PER_PHOTON).div_ceil(BATCH_PATHS).max(PILOT_BATCHES);
    let guided = steered(pass, params);
    let mut guide = EmissionGuide::uniform(n_lights);
    let mut cells = CellCounts::new(if guided { n_lights } else { 0 });
    let mut photon_cells: Vec<u16> = Vec::new();
    let mut counted = 0usize;
    while counted < target && next_batch < max_batches {
        // Round size from what the batches so far counted: deterministic, thread-independent.
        // A guided pass predicts what a path drawn by its current guide lands, and at most
        // doubles its rounds, so the guide learns before most paths are cast.
        let round = if next_batch == 0 {
            PILOT_BATCHES
        } else {
            let per_batch = if guided {
                let emitted: u64 = stats.emitted_per_light.iter().sum();
                let per_path: f64 = (0..n_lights).map(|l| stats.emitted_per_light[l] as f64 / emitted as f64 * cells.predicted_yield(&guide, l)).sum();
                per_path * BATCH_PATHS as f64
            } else {
                counted as f64 / next_batch as f64
            };
            if per_batch <= 0.0 {
                break;
            }
            let needed = ((target - counted) as f64 / per_batch * 1.02).ceil() as usize;
            let most = if guided { 256.min(2 * next_batch) } else { 256 };
            needed.clamp(1, most).min(max_batches - next_batch)
        };
        let batches: Vec<Batch> = (next_batch..next_batch + round)
            .into_par_iter()
            .map(|b| trace_batch(rs, lights, params, pass, targets, &guide, b))
            .collect();
        let mut round_emitted = vec![0u64; n_lights];
        for b in &batches {
            for (l, e) in b.emitted.iter().enumerate() {
                round_emitted[l] += e;
                stats.emitted_per_light[l] += e;
            }
            for &(light, cell, stored) in &b.paths {
                cells.add(light as usize, cell, stored);
            }
            photon_cells.extend_from_slice(&b.cells);
        }
        counted += batches.iter().map(|b| b.counted).sum::<usize>();
        append_in_parallel(&mut out, batches);
        if guided {
            cells.add_round(&guide, &round_emitted);
            guide = EmissionGuide::from_counts(&cells);
        }
        next_batch += round;
        progress.update(phase, (counted as f32 / target as f32).min(1.0))?;
    }
    stats.emitted = stats.emitted_per_light.iter().sum();
    stats.stored = out.len() as u64;
    stats.counted = counted as u64;
    if out.is_empty() {
        if pass == Pass::Global {
            warnings.push("no photon reached a diffuse surface: indirect light is zero".to_string());
        }
    } else if counted < target {
        warnings.push(format!("{phase}: only {counted} of {target} photons reached a surface the map is read on, after {} paths", stats.emitted));
    }
    // Photons remember their light: divide by what that light emitted.
    let scale: Vec<f32> = stats.emitted_per_light.iter().map(|&e| if e > 0 { 1.0 / e as f32 } else { 0.0 }).collect();
    if guided {
        out.par_iter_mut().zip(photon_cells.par_iter()).for_each(|(p, &c)| {
            let l = p.light as usize;
            p.power *= cells.weight(l, c, stats.emitted_per_light[l]) * scale[l];
        });
    } else {
        out.par_iter_mut().for_each(|p| p.power *= scale[p.light as usize]);
    }
    Ok((out, stats))
}

/// Appends the batches' photons in batch order, each batch copied by whichever thread is free:
/// a serial copy (and its first touch of fresh pages) was a tenth of the tracing's time on two
/// threads.
fn append_in_parallel(out: &mut Vec<TracedPhoton>, batches: Vec<Batch>) {
    let total: usize = batches.iter().map(|b| b.photons.len()).sum();
    let base = out.len();
    out.reserve(total);
    let mut chunks = Vec::with_capacity(batches.len());
    let mut rest = &mut out.spare_capacity_mut()[..total];
    for b in &batches {
        let (chunk, tail) = rest.split_at_mut(b.photons.len());
        chunks.push(chunk);
        rest = tail;
    }
    chunks.into_par_iter().zip(batches).for_each(|(chunk, b)| {
        for (dst, src) in chunk.iter_mut().zip(&b.photons) {
            dst.write(*src);
        }
    });
    // SAFETY: the chunks cover `base..base + total` exactly, and every element was written.
    unsafe { out.set_len(base + total) };
}

/// Whether `pass` steers its emission ([`EmissionGuide`]): the global map of a bake that reads
/// it at texels only.
fn steered(pass: Pass, params: &TraceParams) -> bool {
    pass == Pass::Global && params.readers == Readers::FrontSides
}

/// Domain bits that separate per-path streams from the batch's light-selection stream.
const PATH_STREAMS: u64 = 0x9A7_0000;

fn trace_batch(rs: &RenderScene, lights: &LightSet, params: &TraceParams, pass: Pass, targets: &[Target], guide: &EmissionGuide, batch: usize) -> Batch {
    let domain = if pass == Pass::Global { 0x9107 } else { 0xCA05 };
    let mut rng = Rng::for_item(params.seed, domain, batch as u64);
    let mut emitted = vec![0u64; lights.emitters.len()];
    let mut photons = Vec::with_capacity(BATCH_PATHS * 2);
    let record = steered(pass, params);
    let mut paths = Vec::with_capacity(if record { BATCH_PATHS } else { 0 });
    let mut cells = Vec::new();
    let mut counted = 0;
    for j in 0..BATCH_PATHS {
        // Lights by power, stratified over the batch.
        let u = (j as f32 + rng.next_f32()) / BATCH_PATHS as f32;
        let cdf = if pass == Pass::Global { &lights.power_cdf } else { &lights.caustic_power_cdf };
        let (li, _) = sample_prefix_sum(cdf, u.min(0.999_999_9));
        emitted[li] += 1;
        let e = &lights.emitters[li];
        // Each path draws from its own stream, so a path that rounds differently (a scaled or
        // moved scene) changes only itself, not the rest of its batch.
        let mut path_rng = Rng::for_item(params.seed, domain ^ PATH_STREAMS, (batch * BATCH_PATHS + j) as u64);
        let (ray, cell) = match pass {
            Pass::Global => {
                let mut u = [0; 5].map(|_| path_rng.next_f32());
                let cell = guide.place(li, &mut u, || path_rng.next_f32());
                (e.emit(rs, u), cell)
            }
            Pass::Caustic => (e.emit_towards(rs, targets, [0; 6].map(|_| path_rng.next_f32())), 0),
        };
        // The broad sky's share of a photon from an image world with a bright part, for a map
        // that leaves the bright part to shadow rays.
        let sky = match &e.kind {
            EmitterKind::World { env } if params.direct_photons != DirectPhotons::All && env.has_bright_part() => Some(env),
            _ => None,
        };
        let before = photons.len();
        let counts = match ray {
            Some(ray) => {
                let world = matches!(e.kind, EmitterKind::World { .. });
                trace_path(rs, params, pass, Source { light: li as u16, delta: e.is_delta(), falloff_radius: e.falloff_radius(), world, sky, at_hits: e.direct_at_gather_hits() }, ray, &mut path_rng, &mut photons)
            }
            None => 0,
        };
        counted += counts as usize;
        if record {
            paths.push((li as u16, cell, counts));
            cells.extend(std::iter::repeat_n(cell, photons.len() - before));
        }
    }
    Batch { photons, emitted, counted, paths, cells }
}

fn avg(c: Vec3) -> f32 {
    (c.x + c.y + c.z) / 3.0
}

/// The light a path leaves.
struct Source<'a> {
    light: u16,
    /// A light of zero size: a point or spot without radius, a sun without angle (see
    /// [`trace_path`]).
    delta: bool,
    /// A point or spot light's disk radius ([`crate::lights::Emitter::falloff_radius`]), 0 for other lights.
    falloff_radius: f32,
    /// An image world whose direct photons keep only the broad sky's share of their power
    /// ([`DirectPhotons::BroadSky`] and [`DirectPhotons::Positions`]).
    sky: Option<&'a Environment>,
    /// The world light (whose direct photons [`DirectPhotons::BroadSky`] keeps).
    world: bool,
    /// The gather takes this light's direct light at its hits by shadow rays
    /// ([`crate::lights::Emitter::direct_at_gather_hits`]), under [`DirectPhotons::Positions`].
    at_hits: bool,
}

/// The broad sky's share (per channel) of the radiance that a photon travelling along `dir`
/// left the world with.
fn broad_share(env: &Environment, dir: Vec3) -> Vec3 {
    let full = env.radiance(-dir);
    let broad = env.gathered_radiance(-dir);
    Vec3::select(full.cmpgt(Vec3::ZERO), broad / full, Vec3::ZERO)
}

/// Traces one photon path. A path from a light of zero size (`source.delta`) ends at its first mirror or glass before any diffuse bounce:
/// Cycles, whose bakes are the reference, cannot reach such a light through a specular chain,
/// so it bakes no caustics and no light after them from it. A light with a radius makes both.
fn trace_path(rs: &RenderScene, params: &TraceParams, pass: Pass, source: Source, start: PhotonRay, rng: &mut Rng, out: &mut Vec<TracedPhoton>) -> u32 {
    let (light, delta) = (source.light, source.delta);
    let mut counted = 0;
    if !(start.power.max_element() > 0.0) || !start.power.is_finite() {
        return counted;
    }
    let origin = match start.surface {
        Some((n, off)) => offset_ray_origin(start.origin, n, off.max(crate::geometry::offset_scale(start.origin.abs().max_element())), start.dir),
        None => start.origin,
    };
    let mut ray = Ray::new(origin, start.dir);
    let mut power = start.power;
    let mut specular_only = true;
    for depth in 0..params.max_depth.max(1) {
        let Some(hit) = rs.trace(&ray) else { break };
        if depth == 0 && source.falloff_radius > 0.0 {
            // The disk of a light with a radius delivers d²/(d² + r²) of a point's light at
            // distance d (its direct light is sampled on that disk), and so does its photon.
            let d2 = (hit.p - start.origin).length_squared();
            power *= d2 / (d2 + source.falloff_radius * source.falloff_radius);
        }
        let mat = rs.material(&hit);
        let color = rs.color(&hit);
        let wo = -ray.dir;
        let cos_i = wo.dot(hit.ns).max(1e-4);
        let surface = mat.surface(hit.uv, color);
        let lobes = surface.lobes(cos_i, !hit.backface);
        if lobes.diffuse.max_element() > 0.0 {
            let kind = if !specular_only {
                PathKind::Indirect
            } else if depth == 0 {
                PathKind::Direct
            } else {
                PathKind::Caustic
            };
            let stored = match source.sky {
                Some(env) if kind == PathKind::Direct && pass == Pass::Global => power * broad_share(env, ray.dir),
                _ if kind == PathKind::Direct && !source.world && source.at_hits && params.direct_photons == DirectPhotons::Positions => Vec3::ZERO,
                _ => power,
            };
            // A photon where the map is read counts towards `photons`, and the map keeps it
            // unless the light it brings is computed exactly.
            let (counts, keep) = match pass {
                Pass::Global => {
                    let direct_kept = match params.direct_photons {
                        DirectPhotons::All | DirectPhotons::Positions => true,
                        DirectPhotons::BroadSky => source.world && stored.max_element() > 0.0,
                    };
                    let read = match params.readers {
                        Readers::Anywhere => true,
                        Readers::FrontSides => !hit.backface,
                    };
                    (read, read && (kind != PathKind::Direct || direct_kept))
                }
                // Read only at texels, like the photon-density presets' global map: a photon on
                // the back of a surface is one that no estimate takes.
                Pass::Caustic => {
                    let read = kind == PathKind::Caustic && !hit.backface;
                    (read, read)
                }
            };
            counted += counts as u32;
            if keep {
                out.push(TracedPhoton { pos: hit.p, power: stored, normal: pack_oct(hit.ns), light, kind });
            }
        }
        // Russian roulette between the lobes and absorption.
        let (pd, pg, ps, pt) = (avg(lobes.diffuse), avg(lobes.glossy), avg(lobes.mirror), avg(lobes.transmit));
        let u = rng.next_f32();
        let (dir, scale, transmits) = if u < pd + pg {
            if pass == Pass::Caustic {
                break; // the caustic map only holds light → specular → diffuse
            }
            specular_only = false;
            if u < pd {
                (Frame::from_normal(hit.ns).to_world(cosine_hemisphere(rng.next_2d())), lobes.diffuse / pd, false)
            } else {
                // The rough specular lobe (turned by the normal map): its weight over its share
                // of the roulette.
                let Some((dir, w)) = surface.glossy.as_ref().and_then(|lobe| lobe.sample(wo, rs.lobe_normal(&hit, 0.0), rng.next_2d())) else { break };
                (dir, w / pg, false)
            }
        } else if delta && specular_only {
            break;
        } else if u < pd + pg + ps {
            // The normal map turns the specular lobes.
            (reflect(wo, rs.lobe_normal(&hit, 0.0)), lobes.mirror / ps, false)
        } else if u < pd + pg + ps + pt {
            let eta = if hit.backface { mat.ior } else { 1.0 / mat.ior };
            match refract(wo, hit.ns, eta) {
                Some(t) => (t, lobes.transmit / pt, true),
                None => (reflect(wo, hit.ns), lobes.transmit / pt, false),
            }
        } else {
            break;
        };
        // A shading normal can send a ray to the wrong side of the geometry: stop it there.
        let side = dir.dot(hit.ng);
        if (transmits && side >= 0.0) || (!transmits && side <= 0.0) {
            break;
        }
        power *= scale;
        ray = RenderScene::spawn(hit.p, hit.ng, hit.offset, dir);
    }
    counted
}

#[cfg(test)]
mod tests;
