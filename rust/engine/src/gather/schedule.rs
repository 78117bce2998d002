//! Indirect light at every sample point through the final gather and the irradiance cache.
//!
//! Texels are visited coarse to fine: every `s`-th texel of every lightmap, then every `s/2`-th,
//! … every texel, then every sample point, so that records made early cover the gaps between
//! them and later points interpolate instead of extrapolating. At each step the points the
//! cache cannot serve are gathered in parallel, in fixed batches, and their records inserted in
//! point order: the cache, and the bake, are the same on any thread count.

use super::cache::{overhung, CacheParams, IrradianceCache, Record, MAX_RADIUS_TEXELS, MIN_RADIUS_TEXELS};
use super::final_gather::{gather, GatherContext, GatherParams};
use crate::error::Result;
use crate::lightmap::{LightmapLayout, SamplePoint};
use crate::progress::Progress;
use crate::render_scene::RenderScene;
use crate::sampling::Rng;
use glam::{IVec3, Vec3};
use rayon::prelude::*;
use serde::Serialize;
use std::collections::HashMap;
use std::time::Instant;

/// Points checked, and gathered where needed, between insertions.
const BATCH: usize = 1024;
const DOMAIN_GATHER: u64 = 0x6A7E;
/// Rounds of re-covering after the coarse-to-fine pass. Each round ends in a few (a handful of
/// centres whose records clamping shrank); the bound is there so that no surface a record
/// cannot serve turns one bake into an endless loop (a centre left over takes what the cache
/// interpolates for it, or its texel's).
const MAX_COVER_ROUNDS: usize = 16;

#[derive(Clone, Debug, Default)]
pub struct CacheStats {
    pub records: usize,
    pub gathers: usize,
    pub rays: u64,
    /// Each pass of the schedule, in order.
    pub passes: Vec<PassStats>,
}

/// One pass of the schedule: what it checked, what it gathered, how long it took.
#[derive(Clone, Debug, Serialize)]
pub struct PassStats {
    /// `coarse-to-fine` (every `stride`-th texel centre not checked before), `re-cover` (the
    /// rounds over every centre, together) or `sample points` (every point interpolates).
    pub pass: &'static str,
    pub stride: u32,
    pub points: usize,
    pub gathers: usize,
    pub seconds: f64,
}

/// Shares of the gather's progress bar taken by the re-cover rounds and by the sample points'
/// interpolation, after the coarse-to-fine pass (Sponza production at 4 texels/m: 5 % and 4 %
/// of the gather's time).
const RECOVER_SHARE: f32 = 0.05;
const INTERPOLATE_SHARE: f32 = 0.04;
/// The gathers per point checked fall by about this from one coarse-to-fine level to the next
/// where most of the work is: Sponza production at 4 texels/m gathers at 94, 94, 87, 76, 57
/// and 30 % of the points of its six levels, and the last two levels take 80 % of the time.
const RATE_DECAY: f64 = 0.5;

/// The share of the coarse-to-fine pass done, for the progress bar's ETA. Gathers are what take
/// the time, and the share of points that gather falls from level to level, so the share done
/// is the gathers made over those plus the gathers estimated ahead: the current level's rate so
/// far for its points left, and that rate falling by [`RATE_DECAY`] per level for the levels
/// after it (the coarsest level starts from every point gathering).
struct GatherEta {
    level_points: Vec<usize>,
    level: usize,
    checked: usize,
    level_gathers: usize,
    gathers: usize,
    rate: f64,
}

impl GatherEta {
    fn new(level_points: Vec<usize>) -> GatherEta {
        GatherEta { level_points, level: 0, checked: 0, level_gathers: 0, gathers: 0, rate: 1.0 }
    }

    fn checked(&mut self, points: usize, gathers: usize) {
        self.checked += points;
        self.level_gathers += gathers;
        self.gathers += gathers;
    }

    fn next_level(&mut self) {
        if self.checked > 0 {
            self.rate = self.level_gathers as f64 / self.checked as f64;
        }
        self.rate *= RATE_DECAY;
        (self.level, self.checked, self.level_gathers) = (self.level + 1, 0, 0);
    }

    fn fraction(&self) -> f32 {
        let Some(&points) = self.level_points.get(self.level) else { return 1.0 };
        let rate = if self.checked > 0 { self.level_gathers as f64 / self.checked as f64 } else { self.rate };
        let mut ahead = points.saturating_sub(self.checked) as f64 * rate;
        let mut r = rate;
        for &p in &self.level_points[self.level + 1..] {
            r *= RATE_DECAY;
            ahead += p as f64 * r;
        }
        let done = self.gathers as f64;
        if done + ahead > 0.0 { (done / (done + ahead)) as f32 } else { self.level as f32 / self.level_points.len() as f32 }
    }
}

/// The second segment between a point and a record it may use rises off the surface by this
/// share of their distance.
const SEGMENT_LIFT_SHARE: f32 = 0.5;

/// What hangs over a sample point: the distance to the first surface straight off it along
/// its geometric normal, metres (infinite when the ray escapes).
fn overhead(rs: &RenderScene, s: &SamplePoint) -> f32 {
    rs.trace(&RenderScene::spawn(s.p, s.ng, s.offset, s.ng)).map_or(f32::INFINITY, |h| h.t)
}

fn record_from(s: &SamplePoint, g: &super::final_gather::Gather, overhead: f32) -> Record {
    let lo = MIN_RADIUS_TEXELS * s.texel_world;
    let hi = MAX_RADIUS_TEXELS * s.texel_world;
    let mut r = if g.r_harmonic.is_finite() { g.r_harmonic } else { hi };
    // Gradient limit (Tabellion and Lamorlette): the first-order change across the record's
    // radius may not exceed its own irradiance, or extrapolation overshoots at contacts.
    for c in 0..3 {
        let grad = g.grad_t[c].length();
        if grad > 0.0 && g.e[c] > 0.0 {
            r = r.min(g.e[c] / grad);
        }
    }
    let r = r.clamp(lo, hi).max(1e-12);
    // Where the clamp raised the radius above the gradient limit, the gradient is scaled down
    // instead, so that extrapolation across the radius still changes E by at most E.
    let mut grad_t = g.grad_t;
    for c in 0..3 {
        let change = grad_t[c].length() * r;
        if change > g.e[c] && change > 0.0 {
            grad_t[c] *= g.e[c] / change;
        }
    }
    let check_visibility = g.r_tangent < r;
    Record { p: s.p, n: s.ns, e: g.e, r, grad_t, grad_r: g.grad_r, check_visibility, overhead }
}

/// The cache's irradiance at a sample point (turned to its normal map's mean normal), records
/// behind obstacles or beyond an overhang over the point left out.
fn lookup(rs: &RenderScene, cache: &IrradianceCache, s: &SamplePoint) -> Option<Vec3> {
    let (toward, length) = s.mapped_direction();
    // What hangs over the point, traced once, when a record first needs it.
    let over = std::cell::OnceCell::new();
    cache
        .interpolate(s.p, s.ns, toward, |p, r| {
            // A record made within the surface's lift of the point is its own: a segment to it
            // could only meet another layer of the surface (a floor laid twice), and a centre
            // its own record did not serve would be gathered again in every round, forever.
            let lift = s.offset * 4.0;
            let distance = r.p.distance(p);
            if distance <= lift {
                return true;
            }
            if overhung(r, p, *over.get_or_init(|| overhead(rs, s))) {
                return false;
            }
            // Segments between the two points: lifted just off the surface (a box standing on
            // it between them), and lifted by a share of their distance (a pillar beside the
            // wall whose foot the record sits in, a sill over the point), where that is higher.
            let blocked_at = |height: f32| rs.occluded_segment(p + s.ng * height, s.ng, s.offset, r.p + s.ng * height, None);
            let high = SEGMENT_LIFT_SHARE * distance;
            !r.check_visibility || !(blocked_at(lift) || (high > lift && blocked_at(high)))
        })
        .map(|(e, _)| e * length)
}

/// Which of a fixed list of points the cache is known to serve, for the re-cover rounds that
/// check the same texel centres again and again. A point found served stays served until a
/// record that could serve it shrinks (records added only add weight, and a record serves only
/// points nearer than a·Rᵢ), so only the points around a shrunk record are checked again: the
/// rounds gather exactly what checking every point would, without the lookups.
struct KnownCovered {
    served: Vec<bool>,
    /// The points' indices by cell of a grid `cell` metres wide.
    grid: HashMap<IVec3, Vec<u32>>,
    cell: f32,
}

impl KnownCovered {
    fn new(points: &[(u64, SamplePoint)]) -> KnownCovered {
        // Cells of a few texels: a clamped record's reach is ~1 texel, the widest ~14.
        let mut widths: Vec<f32> = points.iter().map(|(_, s)| s.texel_world).filter(|w| *w > 0.0 && w.is_finite()).collect();
        let mid = widths.len() / 2;
        let cell = if widths.is_empty() { 1.0 } else { 4.0 * *widths.select_nth_unstable_by(mid, f32::total_cmp).1 };
        let mut grid: HashMap<IVec3, Vec<u32>> = HashMap::new();
        for (i, (_, s)) in points.iter().enumerate() {
            grid.entry((s.p / cell).floor().as_ivec3()).or_default().push(i as u32);
        }
        KnownCovered { served: vec![false; points.len()], grid, cell }
    }

    /// Forgets what was known of the points a record at `p` of reach `reach` could have served.
    fn shrunk(&mut self, p: Vec3, reach: f32, points: &[(u64, SamplePoint)]) {
        // A margin over the reach for the rounding of Ward's weight.
        let r = reach * 1.01 + 1e-6;
        let (lo, hi) = (((p - r) / self.cell).floor().as_ivec3(), ((p + r) / self.cell).floor().as_ivec3());
        for x in lo.x..=hi.x {
            for y in lo.y..=hi.y {
                for z in lo.z..=hi.z {
                    for &i in self.grid.get(&IVec3::new(x, y, z)).map_or(&[][..], |v| &v[..]) {
                        if points[i as usize].1.p.distance_squared(p) <= r * r {
                            self.served[i as usize] = false;
                        }
                    }
                }
            }
        }
    }
}

/// One step of the schedule: points (with their seeds) the cache must cover. `checked(points,
/// gathers)` hears of every batch done. With `known`, points known to be served are not looked
/// up again.
#[allow(clippy::too_many_arguments)]
fn cover(
    ctx: &GatherContext,
    params: &GatherParams,
    cache: &mut IrradianceCache,
    points: &[(u64, SamplePoint)],
    seed: u64,
    stats: &mut CacheStats,
    mut known: Option<&mut KnownCovered>,
    checked: &mut dyn FnMut(usize, usize) -> Result<()>,
) -> Result<()> {
    let mut shrunk = Vec::new();
    for (ci, chunk) in points.chunks(BATCH).enumerate() {
        let first = ci * BATCH;
        let served = known.as_deref().map(|k| &k.served[first..first + chunk.len()]);
        // Per point: whether the cache serves it, `None` where it was not looked up (sealed, or
        // known to be served).
        let served_now: Vec<Option<bool>> = chunk
            .par_iter()
            .enumerate()
            .map(|(i, (_, s))| (!s.sealed && !served.is_some_and(|k| k[i])).then(|| lookup(ctx.rs, cache, s).is_some()))
            .collect();
        if let Some(k) = known.as_deref_mut() {
            for (i, _) in served_now.iter().enumerate().filter(|(_, v)| **v == Some(true)) {
                k.served[first + i] = true;
            }
        }
        let needed: Vec<&(u64, SamplePoint)> = chunk.iter().zip(&served_now).filter(|(_, v)| **v == Some(false)).map(|(p, _)| p).collect();
        let made: Vec<(Record, u32, f32)> = needed
            .par_iter()
            .map(|(key, s)| {
                let mut rng = Rng::for_item(seed, DOMAIN_GATHER, *key);
                let g = gather(ctx, s, params, &mut rng);
                (record_from(s, &g, overhead(ctx.rs, s)), g.rays, MIN_RADIUS_TEXELS * s.texel_world)
            })
            .collect();
        let gathers = made.len();
        for (rec, rays, min_r) in made {
            stats.gathers += 1;
            stats.rays += rays as u64;
            cache.insert_clamped(rec, min_r, &mut shrunk);
        }
        for (p, reach) in shrunk.drain(..) {
            if let Some(k) = known.as_deref_mut() {
                k.shrunk(p, reach, points);
            }
        }
        checked(chunk.len(), gathers)?;
    }
    Ok(())
}

/// Indirect irradiance (W/m²) at every sample point of `layout`.
pub fn indirect_cached(
    ctx: &GatherContext,
    layout: &LightmapLayout,
    params: &GatherParams,
    cache_params: CacheParams,
    seed: u64,
    progress: &Progress,
) -> Result<(Vec<Vec3>, CacheStats, IrradianceCache)> {
    let mut stats = CacheStats::default();
    let mut cache = IrradianceCache::new(&ctx.rs.bounds, cache_params);
    let max_res = layout.objects.iter().map(|o| o.resolution).max().unwrap_or(1);
    let mut stride = 1u32;
    while stride * 16 <= max_res {
        stride *= 2;
    }
    // Representative point of a texel: the middle of its points (its centre when covered).
    let mut texel_key = 0u64;
    let mut texel_points: Vec<(u32, u32, u64, SamplePoint)> = Vec::new();
    for o in &layout.objects {
        for t in &o.texels {
            let s = layout.samples[(t.first + t.count / 2) as usize];
            texel_points.push((t.x, t.y, texel_key, s));
            texel_key += 1;
        }
    }
    let strides: Vec<u32> = std::iter::successors(Some(stride), |&s| (s > 1).then_some(s / 2)).collect();
    // The texel centres first checked at level `s`.
    let in_level = |s: u32, x: u32, y: u32| x % s == 0 && y % s == 0 && (s == stride || x % (2 * s) != 0 || y % (2 * s) != 0);
    let level_of = |s: u32| -> Vec<(u64, SamplePoint)> { texel_points.iter().filter(|(x, y, _, _)| in_level(s, *x, *y)).map(|(_, _, k, p)| (*k, *p)).collect() };
    let mut eta = GatherEta::new(strides.iter().map(|&s| texel_points.iter().filter(|(x, y, _, _)| in_level(s, *x, *y)).count()).collect());
    let levels_share = 1.0 - RECOVER_SHARE - INTERPOLATE_SHARE;
    for &s in &strides {
        let (start, gathers_before) = (Instant::now(), stats.gathers);
        let pts = level_of(s);
        cover(ctx, params, &mut cache, &pts, seed, &mut stats, None, &mut |points, gathers| {
            eta.checked(points, gathers);
            progress.update("gather", levels_share * eta.fraction())
        })?;
        eta.next_level();
        let seconds = start.elapsed().as_secs_f64();
        stats.passes.push(PassStats { pass: "coarse-to-fine", stride: s, points: pts.len(), gathers: stats.gathers - gathers_before, seconds });
    }
    // Neighbour clamping may have shrunk records that covered texels at a coarser level: cover
    // every texel again until nothing is left uncovered. This ends: a gathered centre keeps its
    // own record, which serves it at any radius, so every round that gathers covers points for
    // good. (Four rounds left black holes where clamping kept uncovering texels.)
    let centres: Vec<(u64, SamplePoint)> = texel_points.iter().map(|(_, _, k, p)| (*k, *p)).collect();
    let (start, gathers_before, mut checked) = (Instant::now(), stats.gathers, 0);
    let mut known = KnownCovered::new(&centres);
    for round in 0..MAX_COVER_ROUNDS {
        let before = stats.gathers;
        let mut done = 0;
        let round_seed = seed ^ 0x5EED_u64.wrapping_mul(stats.gathers as u64 + 1);
        cover(ctx, params, &mut cache, &centres, round_seed, &mut stats, Some(&mut known), &mut |points, _| {
            done += points;
            // Each round is a share of what is left of the re-cover's share (most end in one).
            let round_share = RECOVER_SHARE * 0.5f32.powi(round as i32 + 1);
            let base = levels_share + RECOVER_SHARE - 2.0 * round_share;
            progress.update("gather", base + round_share * done as f32 / centres.len().max(1) as f32)
        })?;
        checked += centres.len();
        if stats.gathers == before {
            break;
        }
    }
    let seconds = start.elapsed().as_secs_f64();
    stats.passes.push(PassStats { pass: "re-cover", stride: 1, points: checked, gathers: stats.gathers - gathers_before, seconds });
    stats.records = cache.len();
    let start = Instant::now();
    let interpolate_from = 1.0 - INTERPOLATE_SHARE;
    // Every sample point interpolates; one that lies just beyond the records' reach (they lie
    // within a quarter texel of a covered centre) takes its texel centre's value instead of
    // gathering: the centre's records are the right ones at this resolution.
    let mut out = Vec::with_capacity(layout.samples.len());
    for o in &layout.objects {
        let part: Vec<Vec3> = o
            .texels
            .par_iter()
            .flat_map_iter(|t| {
                let centre = &layout.samples[(t.first + t.count / 2) as usize];
                let cache = &cache;
                // Looked up only for a point that needs it (most never do).
                let fallback = std::cell::OnceCell::new();
                let fallback = move || *fallback.get_or_init(|| if centre.sealed { Vec3::ZERO } else { lookup(ctx.rs, cache, centre).unwrap_or(Vec3::ZERO) });
                layout.samples[t.first as usize..(t.first + t.count) as usize]
                    .iter()
                    .map(move |s| if s.sealed { Vec3::ZERO } else { lookup(ctx.rs, cache, s).unwrap_or_else(&fallback) })
            })
            .collect();
        out.extend(part);
        progress.update("gather", interpolate_from + INTERPOLATE_SHARE * out.len() as f32 / layout.samples.len().max(1) as f32)?;
    }
    stats.passes.push(PassStats { pass: "sample points", stride: 1, points: out.len(), gathers: 0, seconds: start.elapsed().as_secs_f64() });
    progress.update("gather", 1.0)?;
    Ok((out, stats, cache))
}

/// A gather's irradiance `e` at normal `n` with rotation gradient `grad_r`, turned to point `s`'s
/// normal map (as a cache record is, [`crate::gather::cache::extrapolate`]).
fn turned(e: Vec3, grad_r: &[Vec3; 3], n: Vec3, s: &SamplePoint) -> Vec3 {
    let (toward, length) = s.mapped_direction();
    let record = Record { p: s.p, n, e, r: 1.0, grad_t: [Vec3::ZERO; 3], grad_r: *grad_r, check_visibility: false, overhead: f32::INFINITY };
    super::cache::extrapolate(&record, s.p, toward, true) * length
}

/// Indirect irradiance with a gather at every texel (no cache), shared by the texel's points
/// (each turned to its own normal map).
pub fn indirect_every_texel(
    ctx: &GatherContext,
    layout: &LightmapLayout,
    params: &GatherParams,
    seed: u64,
    progress: &Progress,
) -> Result<(Vec<Vec3>, CacheStats)> {
    let mut stats = CacheStats::default();
    let texels: Vec<(usize, usize)> =
        layout.objects.iter().flat_map(|o| o.texels.iter().map(|t| (t.first as usize, t.count as usize))).collect();
    let mut out = vec![Vec3::ZERO; layout.samples.len()];
    for (ci, chunk) in texels.chunks(BATCH).enumerate() {
        let res: Vec<(Vec3, [Vec3; 3], u32)> = chunk
            .par_iter()
            .enumerate()
            .map(|(i, (first, count))| {
                let key = (ci * BATCH + i) as u64;
                let mut rng = Rng::for_item(seed, DOMAIN_GATHER, key);
                let s = &layout.samples[first + count / 2];
                if s.sealed {
                    return (Vec3::ZERO, [Vec3::ZERO; 3], 0);
                }
                let g = gather(ctx, s, params, &mut rng);
                (g.e, g.grad_r, g.rays)
            })
            .collect();
        for ((first, count), (e, grad_r, rays)) in chunk.iter().zip(res) {
            stats.gathers += 1;
            stats.rays += rays as u64;
            let centre = &layout.samples[first + count / 2];
            for (v, s) in out[*first..first + count].iter_mut().zip(&layout.samples[*first..first + count]) {
                *v = if s.is_mapped() { turned(e, &grad_r, centre.ns, s) } else { e };
            }
        }
        progress.update("gather", ((ci + 1) * BATCH) as f32 / texels.len().max(1) as f32)?;
    }
    Ok((out, stats))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Aabb;

    /// A shrunk record forgets exactly the points within its old reach (a brute-force check over
    /// points scattered at several texel sizes), and nothing else.
    #[test]
    fn a_shrunk_record_forgets_the_points_it_could_serve() {
        let mut rng = Rng::new(9, 4);
        let points: Vec<(u64, SamplePoint)> = (0..5000)
            .map(|i| {
                let p = Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32()) * 4.0 - 2.0;
                let texel_world = [0.01, 0.05, 0.2][i % 3];
                (i as u64, SamplePoint { p, ns: Vec3::Z, nm: Vec3::Z, ng: Vec3::Z, offset: 1e-4, prim: 0, texel_world, sealed: false })
            })
            .collect();
        let mut known = KnownCovered::new(&points);
        for _ in 0..50 {
            known.served.fill(true);
            let p = Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32()) * 4.0 - 2.0;
            let reach = rng.next_f32() * 0.8;
            known.shrunk(p, reach, &points);
            for (i, (_, s)) in points.iter().enumerate() {
                let d = s.p.distance(p);
                if d < reach {
                    assert!(!known.served[i], "point {i} at {d} m inside the reach {reach} is still known");
                } else if d > reach * 1.02 + 1e-5 {
                    assert!(known.served[i], "point {i} at {d} m, beyond the reach {reach}, was forgotten");
                }
            }
        }
    }

    /// A floor laid twice: a second layer of it a few offsets above the first (as Sponza's
    /// floors are, 9 mm apart). A record made at a floor point serves that point, even though
    /// the segment between the two lifted copies of the point meets the upper layer.
    #[test]
    fn a_record_serves_its_own_point_under_a_second_layer() {
        let quad = |z: f32| [[Vec3::new(-1.0, -1.0, z), Vec3::new(1.0, -1.0, z), Vec3::new(1.0, 1.0, z)], [Vec3::new(-1.0, -1.0, z), Vec3::new(1.0, 1.0, z), Vec3::new(-1.0, 1.0, z)]];
        let offset = 0.01;
        // Layers between 3 and 5 offsets up, wherever the segment's lifted ends fall.
        let tris: Vec<[Vec3; 3]> = [0.0, 0.035, 0.045].iter().flat_map(|&z| quad(z)).collect();
        let scene = crate::testing::soup_scene("floors", &tris, Default::default(), 16);
        let rs = RenderScene::build(&scene, &Default::default(), &mut Vec::new());
        let s = SamplePoint { p: Vec3::new(0.1, 0.2, 0.0), ns: Vec3::Z, nm: Vec3::Z, ng: Vec3::Z, offset, prim: 0, texel_world: 0.05, sealed: false };
        let lift = s.ng * (offset * 4.0);
        assert!(rs.occluded_segment(s.p + lift, s.ng, offset, s.p + lift, None), "the test's layers do not block the segment");
        let params = CacheParams { a: 0.3, in_front_test: true, gradients: true };
        let mut cache = IrradianceCache::new(&Aabb::new(Vec3::splat(-2.0), Vec3::splat(2.0)), params);
        let rec = Record { p: s.p, n: s.ns, e: Vec3::ONE, r: 0.2, grad_t: [Vec3::ZERO; 3], grad_r: [Vec3::ZERO; 3], check_visibility: true, overhead: f32::INFINITY };
        cache.insert(rec);
        assert_eq!(lookup(&rs, &cache, &s), Some(Vec3::ONE));
        // A record farther than the lift is still tested, and the upper layer hides it.
        let away = SamplePoint { p: s.p + Vec3::new(0.1, 0.0, 0.0), ..s };
        assert_eq!(lookup(&rs, &cache, &away), None);
    }
}
