//! The final gather: irradiance at a texel from stratified, cosine-weighted hemisphere rays
//! whose hits read their radiance from the photon map (one bounce away), in batches of
//! `gather_rays` until a batch changes the estimate by less than `gather_eps` (the change
//! a batch makes, estimated from the spread of all of them). Along with the
//! irradiance it returns what the irradiance cache needs: the harmonic mean hit distance and
//! Ward and Heckbert's (1992) rotational and translational gradients.
//!
//! The hemisphere is stratified in `M × N` cells uniform in (sin²θ, φ) — the layout the
//! gradient formulas are written for.

use super::hit_light::HitLights;
use super::irradiance_points::{IrradianceMap, LookupHint};
use super::record;
use crate::accel::{Occluder, RayHit, BUNDLE_LANES};
use crate::geometry::{Frame, Ray};
use crate::lightmap::SamplePoint;
use crate::lights::environment::Environment;
use crate::material::{reflect, refract};
use crate::render_scene::RenderScene;
use crate::sampling::Rng;
use glam::Vec3;
use rayon::prelude::*;
use std::f32::consts::{PI, TAU};

/// What a gather needs from the bake.
pub struct GatherContext<'a> {
    pub rs: &'a RenderScene,
    pub irradiance: &'a IrradianceMap,
    /// The environment, seen by rays that escape; `None` when it is dark. The direct stage
    /// samples an image's bright part, so a ray escaping straight from the texel sees the rest.
    pub world: Option<&'a Environment>,
    /// Emission of surfaces hit first is counted (emissive meshes left to the gather).
    pub emission: bool,
    /// Light reaching the texel through mirrors or glass is counted (no caustic map).
    pub through_specular: bool,
    pub max_depth: u32,
    /// With `gather_shadow_rays`, the lights whose direct light a hit takes by a shadow ray
    /// (all but the broad sky and large mesh lights: the map's photons carry none of their
    /// power, see [`DirectPhotons::Positions`]).
    ///
    /// [`DirectPhotons::Positions`]: crate::photon::trace::DirectPhotons::Positions
    pub hit_lights: Option<HitLights<'a>>,
}

#[derive(Clone, Copy, Debug)]
pub struct GatherParams {
    pub rays_per_batch: u32,
    /// Stop when a batch changes the estimate by less than this, relative to it (RGB summed):
    /// the RMS change that the batches' spread gives, see [`rms_change`].
    pub eps: f32,
    pub max_rays: u32,
}

/// The gathered irradiance and the quantities of an irradiance-cache record.
#[derive(Clone, Copy, Debug, Default)]
pub struct Gather {
    /// Irradiance, W/m².
    pub e: Vec3,
    /// Harmonic mean of the hit distances, metres (infinite when every ray escaped).
    pub r_harmonic: f32,
    /// Distance, along the surface, to the nearest geometry that the grazing rays (the
    /// outermost band of the hemisphere) hit: a wall standing on the surface, metres.
    pub r_tangent: f32,
    /// Translational gradient of each channel, W/m³.
    pub grad_t: [Vec3; 3],
    /// Rotational gradient of each channel, W/(m²·rad).
    pub grad_r: [Vec3; 3],
    pub rays: u32,
}

/// Gather rays per parallel task: six bundles (a batch of 200 is five tasks).
const RAYS_PER_TASK: usize = 6 * BUNDLE_LANES;

/// `(M, N)` strata for `n` rays: N ≈ πM, M·N = the largest product ≤ n.
pub fn strata(n: u32) -> (u32, u32) {
    let m = ((n as f32 / PI).sqrt().round() as u32).max(1);
    let nn = (n / m).max(1);
    (m, nn)
}

/// The strata of an `m × n` batch (index `j·n + k`) in tiles of two bands by four sectors,
/// so that each bundle of [`BUNDLE_LANES`] rays is as compact on the hemisphere as a 2×4 patch
/// (eight sectors of one band would span 8/n of the turn).
fn bundle_order(m: u32, n: u32) -> Vec<usize> {
    const SECTORS: u32 = BUNDLE_LANES as u32 / 2;
    let mut order = Vec::with_capacity((m * n) as usize);
    for j0 in (0..m).step_by(2) {
        for k0 in (0..n).step_by(SECTORS as usize) {
            for j in j0..(j0 + 2).min(m) {
                for k in k0..(k0 + SECTORS).min(n) {
                    order.push((j * n + k) as usize);
                }
            }
        }
    }
    order
}

/// The width, in radians, of the cone a gather ray stands for: its stratum, one of `per_batch`
/// cells of equal projected solid angle π/`per_batch`, spans π/(`per_batch`·cos θ) sr at
/// `cos θ` from the normal; the cone's width is taken as that solid angle's square root.
fn stratum_spread(per_batch: usize, cos_theta: f32) -> f32 {
    (PI / (per_batch as f32 * cos_theta.max(1e-3))).sqrt()
}

/// Radiance arriving along `ray` from the first surface it hits (`first`, already traced),
/// and that hit's distance. The ray stands for a cone `spread` radians wide: the first surface's
/// texture is read over the cone's footprint (after a mirror or glass, at a point).
fn incoming(ctx: &GatherContext, ray: &Ray, spread: f32, first: Option<RayHit>, rng: &mut Rng, hint: &mut LookupHint, occluder: &mut Occluder) -> (Vec3, f32) {
    let mut ray = *ray;
    let mut weight = Vec3::ONE;
    let mut first_dist = f32::INFINITY;
    let mut radiance = Vec3::ZERO;
    let mut next = first.map(|h| ctx.rs.surface(&ray, &h));
    let depths = ctx.max_depth.max(1);
    for depth in 0..depths {
        let specular_chain = depth > 0;
        let Some(hit) = next else {
            if let Some(env) = ctx.world {
                if !specular_chain {
                    radiance += weight * env.gathered_radiance(ray.dir);
                } else if ctx.through_specular {
                    radiance += weight * env.radiance(ray.dir);
                }
            }
            break;
        };
        if depth == 0 {
            first_dist = hit.t;
        }
        let mat = ctx.rs.material(&hit);
        if mat.is_emissive() && ((!specular_chain && ctx.emission) || (specular_chain && ctx.through_specular)) {
            radiance += weight * mat.emission;
        }
        let color = if depth == 0 { ctx.rs.color_in_cone(&hit, ray.dir, spread) } else { ctx.rs.color(&hit) };
        let wo = -ray.dir;
        let cos_i = wo.dot(hit.ns).max(1e-4);
        let mut surface = mat.surface(hit.uv, color);
        if depth == 0 {
            // The ray stands for its stratum's cone: a lobe narrower than that is read as wide
            // as it, as the texture is, so that a glint the cone holds is not one ray's spike.
            surface.glossy = surface.glossy.map(|g| g.widened(0.5 * spread));
        }
        let lobes = surface.lobes(cos_i, !hit.backface);
        // The normal map turns the specular lobes (the first hit's read over the cone); read
        // only where a lobe is followed or lit.
        let lobe_normal = || ctx.rs.lobe_normal(&hit, if depth == 0 { hit.t * spread } else { 0.0 });
        if (lobes.diffuse + lobes.glossy).max_element() > 0.0 {
            // No precomputed point near: every photon has one within half of max_dist, so no
            // photon reached this side of the surface.
            let e = ctx.irradiance.lookup(hit.p, hit.ns, hint).unwrap_or(Vec3::ZERO);
            let direct = ctx.hit_lights.as_ref().and_then(|lights| lights.direct_at(ctx.rs, &hit, surface.glossy.is_some(), rng, occluder));
            let e_direct = direct.map_or(Vec3::ZERO, |d| d.irradiance);
            // A rough specular lobe sends its albedo's share of the photons' light towards
            // the gather, as a diffuse base would: exact for light of one radiance from every
            // side, which the many paths behind the photons approach. A light's direct light
            // comes from one side, and the lobe's BRDF says how much of it goes this way.
            radiance += weight * (lobes.diffuse * (e + e_direct) + lobes.glossy * e) / PI;
            if let (Some(d), Some(lobe)) = (direct, &surface.glossy) {
                // The sample's irradiance is on the shading normal; the lobe takes the light's
                // cosine on its own (normal-mapped) one.
                let lobe_n = lobe_normal();
                let cos_ns = d.wi.dot(hit.ns);
                let tilt = if lobe_n == hit.ns { 1.0 } else if cos_ns > 0.0 { d.wi.dot(lobe_n).max(0.0) / cos_ns } else { 0.0 };
                radiance += weight * d.sample_irradiance * lobe.eval(wo, d.wi, lobe_n) * tilt;
            }
        }
        // Mirror and glass: follow one of them, picked by its share of the reflectance, and
        // stop by Russian roulette when the two reflect less than everything.
        let pm = (lobes.mirror.x + lobes.mirror.y + lobes.mirror.z) / 3.0;
        let pt = (lobes.transmit.x + lobes.transmit.y + lobes.transmit.z) / 3.0;
        let total = pm + pt;
        if total <= 0.0 {
            break;
        }
        let (dir, lobe, p_lobe, transmits) = if rng.next_f32() * total < pm {
            (reflect(wo, lobe_normal()), lobes.mirror, pm, false)
        } else {
            let eta = if hit.backface { mat.ior } else { 1.0 / mat.ior };
            match refract(wo, hit.ns, eta) {
                Some(t) => (t, lobes.transmit, pt, true),
                None => (reflect(wo, hit.ns), lobes.transmit, pt, false),
            }
        };
        let survive = total.min(1.0);
        if rng.next_f32() >= survive {
            break;
        }
        weight *= lobe * (total / (p_lobe * survive));
        let side = dir.dot(hit.ng);
        if (transmits && side >= 0.0) || (!transmits && side <= 0.0) {
            break;
        }
        ray = RenderScene::spawn(hit.p, hit.ng, hit.offset, dir);
        next = if depth + 1 < depths { ctx.rs.trace(&ray) } else { None };
    }
    (radiance, first_dist)
}

/// Gathers at `s`.
pub fn gather(ctx: &GatherContext, s: &SamplePoint, params: &GatherParams, rng: &mut Rng) -> Gather {
    let (m, n) = strata(params.rays_per_batch);
    let frame = Frame::from_normal(s.ns);
    let per_batch = (m * n) as usize;
    let mut l = vec![Vec3::ZERO; per_batch];
    let mut r = vec![f32::INFINITY; per_batch];
    let mut theta = vec![0.0f32; per_batch];
    let mut phi = vec![0.0f32; per_batch];
    let mut sin_theta = vec![0.0f32; per_batch];
    // Directions of the batch; `None` below the geometric horizon.
    let mut dirs: Vec<Option<Vec3>> = vec![None; per_batch];
    let mut sum_e = Vec3::ZERO;
    let mut sum_gt = [Vec3::ZERO; 3];
    let mut sum_gr = [Vec3::ZERO; 3];
    let mut inv_r_sum = 0.0f64;
    let mut r_tangent = f32::INFINITY;
    let mut rays = 0u32;
    let mut batches = 0u32;
    // Sum and sum of squares of the batches' irradiance (RGB summed): their spread says how
    // much one batch moves the estimate.
    let (mut batch_sums, mut batch_squares) = (0.0f64, 0.0f64);
    // Specular bounces draw from a stream per ray, so a ray that rounds differently (a scaled
    // or moved scene) changes only itself, not the jitter of the rays after it.
    let path_seed = ((rng.next_u32() as u64) << 32) | rng.next_u32() as u64;
    // Every ray leaves on the normal's side (those below the geometric horizon are not cast).
    let origin = RenderScene::spawn(s.p, s.ng, s.offset, s.ng).origin;
    let order = bundle_order(m, n);
    let mut stratum_hints = vec![LookupHint::default(); per_batch];
    loop {
        // The jitter in stratum order from the gather's stream.
        for j in 0..m {
            for k in 0..n {
                let idx = (j * n + k) as usize;
                let sin2 = (j as f32 + rng.next_f32()) / m as f32;
                let sin_t = sin2.sqrt();
                let cos_t = (1.0 - sin2).max(0.0).sqrt();
                let ph = TAU * (k as f32 + rng.next_f32()) / n as f32;
                theta[idx] = sin_t.asin();
                phi[idx] = ph;
                sin_theta[idx] = sin_t;
                let dir = frame.to_world(Vec3::new(sin_t * ph.cos(), sin_t * ph.sin(), cos_t));
                dirs[idx] = (dir.dot(s.ng) > 0.0).then_some(dir);
            }
        }
        // The rays above the horizon, in bundles of neighbouring strata.
        let cast: Vec<(usize, Vec3)> = order.iter().filter_map(|&idx| dirs[idx].map(|d| (idx, d))).collect();
        if record::is_recording() {
            record::batch(origin, cast.iter().map(|c| c.1));
        }
        // Each ray has its own stream, so they can be traced in any order.
        // Each ray's lookups start from the last answer of its stratum in the previous batch
        // (the nearest ray before it: the same cell of the hemisphere), or in the first batch
        // from the ray before it in its bundle. Both are fixed before the batch is traced, so the
        // answers do not depend on how the work was split between threads.
        let trace_rays = |rays_in: &[(usize, Vec3)], out: &mut [(Vec3, f32, LookupHint)]| {
            for (bundle, out) in rays_in.chunks(BUNDLE_LANES).zip(out.chunks_mut(BUNDLE_LANES)) {
                let mut hint = LookupHint::default();
                // Neighbouring strata's hits are often shadowed by the same thing.
                let mut occluder = Occluder::default();
                let mut lane_dirs = [Vec3::ZERO; BUNDLE_LANES];
                for (d, &(_, dir)) in lane_dirs.iter_mut().zip(bundle) {
                    *d = dir;
                }
                let mut hits = [None; BUNDLE_LANES];
                ctx.rs.intersect_bundle(origin, &lane_dirs[..bundle.len()], &mut hits[..bundle.len()]);
                for ((&(idx, dir), hit), o) in bundle.iter().zip(hits).zip(out.iter_mut()) {
                    let mut path_rng = Rng::new(path_seed, (rays + idx as u32) as u64);
                    let spread = stratum_spread(per_batch, dir.dot(s.ns));
                    if stratum_hints[idx].is_set() {
                        hint = stratum_hints[idx];
                    }
                    let (li, ri) = incoming(ctx, &Ray::new(origin, dir), spread, hit, &mut path_rng, &mut hint, &mut occluder);
                    *o = (li, ri, hint);
                }
            }
        };
        let mut traced = vec![(Vec3::ZERO, f32::INFINITY, LookupHint::default()); cast.len()];
        if rayon::current_num_threads() > 1 {
            // Split so that a thread done with its own gathers helps with another's batch:
            // the last gathers before the cache's insertions would otherwise run alone.
            traced.par_chunks_mut(RAYS_PER_TASK).zip(cast.par_chunks(RAYS_PER_TASK)).for_each(|(out, c)| trace_rays(c, out));
        } else {
            trace_rays(&cast, &mut traced);
        }
        l.fill(Vec3::ZERO);
        r.fill(f32::INFINITY);
        for (&(idx, _), &(li, ri, hi)) in cast.iter().zip(&traced) {
            (l[idx], r[idx], stratum_hints[idx]) = (li, ri, hi);
        }
        // Sums in stratum order: the same bits however the rays were traced.
        for (idx, &d) in r.iter().enumerate() {
            if d.is_finite() && d > 0.0 {
                inv_r_sum += 1.0 / d as f64;
                if idx >= ((m - 1) * n) as usize {
                    r_tangent = r_tangent.min(d * sin_theta[idx]);
                }
            }
        }
        rays += per_batch as u32;
        batches += 1;
        // Irradiance of this batch: each cell carries π/(MN) of the cosine-weighted hemisphere.
        let cell = PI / per_batch as f32;
        let e_batch: Vec3 = l.iter().sum::<Vec3>() * cell;
        sum_e += e_batch;
        let (gt, gr) = gradients(&l, &r, &theta, &phi, m, n, &frame, s.texel_world * 0.5);
        for c in 0..3 {
            sum_gt[c] += gt[c];
            sum_gr[c] += gr[c];
        }
        let batch_sum = (e_batch.x + e_batch.y + e_batch.z) as f64;
        batch_sums += batch_sum;
        batch_squares += batch_sum * batch_sum;
        let scale = (sum_e.x + sum_e.y + sum_e.z) / batches as f32;
        let converged = batches >= 2 && rms_change(batch_sums, batch_squares, batches) <= (params.eps * scale.max(1e-30)) as f64;
        if converged || rays + per_batch as u32 > params.max_rays || scale <= 0.0 && batches >= 2 {
            break;
        }
    }
    let b = batches as f32;
    Gather {
        e: sum_e / b,
        r_harmonic: if inv_r_sum > 0.0 { (rays as f64 / inv_r_sum) as f32 } else { f32::INFINITY },
        r_tangent,
        grad_t: sum_gt.map(|g| g / b),
        grad_r: sum_gr.map(|g| g / b),
        rays,
    }
}

/// The root-mean-square change that the last of `b` batches made to their mean, estimated from
/// the spread of all of them (`sum`, `squares`: the batches' values and their squares, summed):
/// s/√(b(b−1)) for their sample deviation s. The change one batch happened to make can be
/// small by chance while the batches still scatter widely: a gather that stopped on it kept
/// its noise, and the irradiance cache spread it over every texel the record serves.
fn rms_change(sum: f64, squares: f64, b: u32) -> f64 {
    let b = b as f64;
    let variance = ((squares - sum * sum / b) / (b - 1.0)).max(0.0);
    (variance / (b * (b - 1.0))).sqrt()
}

/// Ward–Heckbert gradients of one stratified batch, per colour channel. Distances below
/// `min_dist` count as `min_dist`: a lightmap cannot show variation finer than its texels, and a
/// point next to a contact would otherwise get a gradient that no neighbour can use.
#[allow(clippy::too_many_arguments)]
fn gradients(l: &[Vec3], r: &[f32], theta: &[f32], phi: &[f32], m: u32, n: u32, frame: &Frame, min_dist: f32) -> ([Vec3; 3], [Vec3; 3]) {
    let (m, n) = (m as usize, n as usize);
    let at = |j: usize, k: usize| j * n + k;
    let base = |angle: f32| frame.t * angle.cos() + frame.b * angle.sin();
    let mut gt = [Vec3::ZERO; 3];
    let mut gr = [Vec3::ZERO; 3];
    // Rotation: dE = δ k·g for the normal turned by δ about k, g = ∫ L (n × ω) dω, which the
    // cosine-weighted samples estimate as π/(MN) Σ L tan θ along the base-plane direction
    // perpendicular to each azimuth (Ward and Heckbert write it with the opposite
    // orientation of the cross product).
    let rot_scale = PI / (m * n) as f32;
    for j in 0..m {
        for k in 0..n {
            let i = at(j, k);
            let v = base(phi[i] + PI / 2.0) * (theta[i].tan() * rot_scale);
            for c in 0..3 {
                gr[c] += v * l[i][c];
            }
        }
    }
    // Translation: radiance differences across cell boundaries, divided by the nearer of the
    // two distances, weighted by how fast the boundary's projected solid angle changes.
    let inv_min = |a: f32, b: f32| {
        let d = a.min(b).max(min_dist);
        if d.is_finite() && d > 0.0 { 1.0 / d } else { 0.0 }
    };
    for k in 0..n {
        let u_k = base(TAU * (k as f32 + 0.5) / n as f32);
        let v_km = base(TAU * k as f32 / n as f32 + PI / 2.0);
        let k_prev = (k + n - 1) % n;
        for j in 0..m {
            let s_minus = (j as f32 / m as f32).sqrt();
            let s_plus = ((j + 1) as f32 / m as f32).sqrt();
            if j > 0 {
                let w = TAU / n as f32 * s_minus * (1.0 - j as f32 / m as f32) * inv_min(r[at(j, k)], r[at(j - 1, k)]);
                let dl = l[at(j, k)] - l[at(j - 1, k)];
                for c in 0..3 {
                    gt[c] += u_k * (w * dl[c]);
                }
            }
            let w = (s_plus - s_minus) * inv_min(r[at(j, k)], r[at(j, k_prev)]);
            let dl = l[at(j, k)] - l[at(j, k_prev)];
            for c in 0..3 {
                gt[c] += v_km * (w * dl[c]);
            }
        }
    }
    (gt, gr)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lights::polygon_irradiance;

    fn rms_change_of(batches: &[f64]) -> f64 {
        rms_change(batches.iter().sum(), batches.iter().map(|x| x * x).sum(), batches.len() as u32)
    }

    #[test]
    fn a_batch_that_lands_on_the_mean_does_not_end_the_gather() {
        // Two batches: the change the second made, exactly (means 1, then 2).
        assert!((rms_change_of(&[1.0, 3.0]) - 1.0).abs() < 1e-12);
        assert_eq!(rms_change_of(&[2.0, 2.0, 2.0]), 0.0);
        // Batches 0, 2, 1: the third leaves the mean at 1, but the batches scatter by 1, so
        // a batch moves the mean by 1/√6 (s/√(b(b−1))).
        assert!((rms_change_of(&[0.0, 2.0, 1.0]) - (1.0f64 / 6.0).sqrt()).abs() < 1e-12);
    }

    #[test]
    fn bundles_are_two_by_four_patches_of_every_stratum_once() {
        for rays in [1, 7, 200, 400, 3200] {
            let (m, n) = strata(rays);
            let order = bundle_order(m, n);
            let mut seen = order.clone();
            seen.sort_unstable();
            assert_eq!(seen, (0..(m * n) as usize).collect::<Vec<_>>(), "{m}×{n}");
            // A full bundle spans two bands and four sectors.
            if m >= 2 && n >= 4 {
                let first: Vec<(usize, usize)> = order[..BUNDLE_LANES].iter().map(|&i| (i / n as usize, i % n as usize)).collect();
                assert_eq!(first, vec![(0, 0), (0, 1), (0, 2), (0, 3), (1, 0), (1, 1), (1, 2), (1, 3)]);
            }
        }
    }

    /// An emitting rectangle of radiance 1 in the plane x = 1 (y ∈ [-0.5, 0.5], z ∈ [0.1, 0.9]).
    fn rect() -> [Vec3; 4] {
        [Vec3::new(1.0, -0.5, 0.1), Vec3::new(1.0, 0.5, 0.1), Vec3::new(1.0, 0.5, 0.9), Vec3::new(1.0, -0.5, 0.9)]
    }

    fn hit_rect(o: Vec3, d: Vec3) -> Option<f32> {
        if d.x <= 0.0 {
            return None;
        }
        let t = (1.0 - o.x) / d.x;
        let q = o + d * t;
        (q.y.abs() <= 0.5 && q.z >= 0.1 && q.z <= 0.9).then_some(t)
    }

    /// The estimator's mean gradients at `p` with normal `n`, over many stratified batches.
    fn estimated(p: Vec3, n: Vec3, batches: u32) -> (f32, Vec3, Vec3) {
        let (m, nn) = strata(400);
        let frame = Frame::from_normal(n);
        let mut rng = Rng::new(1, 1);
        let cells = (m * nn) as usize;
        let (mut e, mut gt, mut gr) = (0.0f64, Vec3::ZERO, Vec3::ZERO);
        for _ in 0..batches {
            let mut l = vec![Vec3::ZERO; cells];
            let mut r = vec![f32::INFINITY; cells];
            let mut theta = vec![0.0; cells];
            let mut phi = vec![0.0; cells];
            for j in 0..m {
                for k in 0..nn {
                    let i = (j * nn + k) as usize;
                    let sin2 = (j as f32 + rng.next_f32()) / m as f32;
                    let ph = TAU * (k as f32 + rng.next_f32()) / nn as f32;
                    let (st, ct) = (sin2.sqrt(), (1.0 - sin2).sqrt());
                    theta[i] = st.asin();
                    phi[i] = ph;
                    let d = frame.to_world(Vec3::new(st * ph.cos(), st * ph.sin(), ct));
                    if let Some(t) = hit_rect(p, d) {
                        l[i] = Vec3::ONE;
                        r[i] = t;
                    }
                }
            }
            e += (l.iter().map(|v| v.x).sum::<f32>() * PI / cells as f32) as f64;
            let (t, rr) = gradients(&l, &r, &theta, &phi, m, nn, &frame, 0.0);
            gt += t[0];
            gr += rr[0];
        }
        ((e / batches as f64) as f32, gt / batches as f32, gr / batches as f32)
    }

    #[test]
    fn gradients_match_finite_differences_of_the_analytic_irradiance() {
        let exact = |p: Vec3, n: Vec3| polygon_irradiance(p, n, &rect(), Vec3::ONE).x;
        let h = 1e-3;
        for p in [Vec3::new(0.0, 0.0, 0.0), Vec3::new(0.3, 0.2, 0.0), Vec3::new(-0.5, -0.3, 0.0)] {
            let n = Vec3::Z;
            let (e, gt, gr) = estimated(p, n, 3000);
            let e0 = exact(p, n);
            assert!((e / e0 - 1.0).abs() < 0.015, "irradiance {e} vs {e0}");
            // Translation in the tangent plane.
            let fd_t = Vec3::new((exact(p + Vec3::X * h, n) - exact(p - Vec3::X * h, n)) / (2.0 * h), (exact(p + Vec3::Y * h, n) - exact(p - Vec3::Y * h, n)) / (2.0 * h), 0.0);
            // Rotation: E(n rotated by a small angle about axis k) ≈ E + (k × ... ) — Ward's
            // gradient g gives dE = (n × n')·g, i.e. a rotation by δ about axis k changes E by
            // δ (k × n)·(n × ...) = δ k·g for n' = n + δ k × n.
            let rot = |k: Vec3| {
                let n1 = (n + k.cross(n) * h).normalize();
                let n0 = (n - k.cross(n) * h).normalize();
                (exact(p, n1) - exact(p, n0)) / (2.0 * h)
            };
            let fd_r = Vec3::new(rot(Vec3::X), rot(Vec3::Y), 0.0);
            let scale = fd_t.length().max(e0 * 0.05);
            assert!((gt - fd_t).length() < 0.1 * scale, "translation at {p:?}: estimated {gt:?}, finite differences {fd_t:?}");
            let rscale = fd_r.length().max(e0 * 0.05);
            assert!((gr - fd_r).length() < 0.1 * rscale, "rotation at {p:?}: estimated {gr:?}, finite differences {fd_r:?}");
        }
    }
}
