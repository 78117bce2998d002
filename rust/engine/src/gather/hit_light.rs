//! Direct light at a final-gather ray's hit, by one shadow ray to one light.
//!
//! The global map that the gather's precomputed irradiance reads carries no power for the
//! light that came straight from a light, but for the broad sky's and a large mesh light's
//! ([`DirectPhotons::Positions`]). A disc of photons around a point in shadow reaches into
//! the light beside the shadow: under Sponza's pots, the gathers from under the bowl read the
//! floor in the bowl's shadow as if the sun lit it (a chart 4 times Cycles). The hit's own
//! shadow ray sees the shadow where it is. One ray per hit is noisy, but a gather averages
//! hundreds of hits.
//!
//! [`DirectPhotons::Positions`]: crate::photon::trace::DirectPhotons::Positions

use crate::accel::Occluder;
use crate::gather::direct::MAX_REDRAWS;
use crate::lights::environment::WorldPart;
use crate::lights::{luminance, spot_attenuation, EmitterKind, LightSample, LightSet};
use crate::render_scene::{RenderScene, SurfaceHit};
use crate::sampling::Rng;
use glam::Vec3;
use std::f32::consts::PI;

/// One light's direct light at a gather hit: what it adds to the hit's irradiance, and from
/// where (a rough specular layer reflects it by its BRDF in that direction).
#[derive(Clone, Copy, Debug)]
pub struct HitDirect {
    /// Irradiance, W/m², over the chance the light had of being chosen.
    pub irradiance: Vec3,
    /// Unit direction from the hit to the light's sample.
    pub wi: Vec3,
    /// The sample's own irradiance (W/m², over the chance), its light over its density: what a
    /// BRDF evaluated at `wi` weighs. `irradiance` may be the exact unoccluded figure, whose
    /// directions come by area (near a light, mostly from its far, grazing part) or after
    /// redraws; this one is zero when the first draw brought nothing.
    pub sample_irradiance: Vec3,
}

/// The lights a hit takes directly, and what the choice of one per hit needs.
pub struct HitLights<'a> {
    lights: &'a LightSet,
    /// Indices into `lights.emitters` of the emitters whose direct light a hit takes
    /// ([`crate::lights::Emitter::direct_at_gather_hits`]): the world only when its image has a
    /// bright part, which alone is sampled (the rest is the broad sky, in the photons).
    sources: Vec<usize>,
    /// Per source, its share of the sources' flux: half of each choice goes by it, so that
    /// every light that can reach a hit is chosen with some probability.
    flux_share: Vec<f32>,
    /// Per source, where a mesh light's emission is centred (area-weighted), for its rough
    /// irradiance at a hit.
    centre: Vec<Vec3>,
}

impl<'a> HitLights<'a> {
    pub fn new(lights: &'a LightSet, rs: &RenderScene) -> HitLights<'a> {
        let sources: Vec<usize> = (0..lights.emitters.len()).filter(|&i| lights.emitters[i].direct_at_gather_hits()).collect();
        let total: f32 = sources.iter().map(|&i| lights.emitters[i].power()).sum();
        let flux_share = sources
            .iter()
            .map(|&i| if total > 0.0 { lights.emitters[i].power() / total } else { 1.0 / sources.len() as f32 })
            .collect();
        let centre = sources
            .iter()
            .map(|&i| match &lights.emitters[i].kind {
                EmitterKind::Mesh { tris, area, .. } if *area > 0.0 => {
                    tris.iter().map(|&t| rs.tree.triangle(t).iter().sum::<Vec3>() / 3.0 * rs.tris[t as usize].area).sum::<Vec3>() / *area
                }
                _ => Vec3::ZERO,
            })
            .collect();
        HitLights { lights, sources, flux_share, centre }
    }

    /// A rough figure (luminance, W/m²) of what source `k` sends to a point `p` facing `n`,
    /// nothing in the way: it only steers the choice, which stays unbiased whatever it says.
    fn rough_irradiance(&self, k: usize, p: Vec3, n: Vec3) -> f32 {
        let e = &self.lights.emitters[self.sources[k]];
        let towards = |q: Vec3, extent2: f32| {
            let d = q - p;
            let d2 = d.length_squared().max(extent2).max(1e-12);
            (n.dot(d) / d2.sqrt()).max(0.0) / d2
        };
        match &e.kind {
            EmitterKind::Point { position, intensity, radius } => luminance(*intensity) * towards(*position, radius * radius),
            EmitterKind::Spot { position, axis, cos_half, blend, intensity, radius } => {
                let att = spot_attenuation((p - *position).normalize_or_zero().dot(*axis), *cos_half, *blend);
                luminance(*intensity) * att * towards(*position, radius * radius)
            }
            EmitterKind::Sun { to_light, irradiance, .. } => luminance(*irradiance) * n.dot(*to_light).max(0.0),
            EmitterKind::Area { center, normal, radiance, area, .. } => {
                let facing = (p - *center).normalize_or_zero().dot(*normal).max(0.0);
                luminance(*radiance) * area * facing * towards(*center, *area)
            }
            EmitterKind::Mesh { area, .. } => e.power() / PI * towards(self.centre[k], *area),
            EmitterKind::World { env } => luminance(env.direct_irradiance(WorldPart::Bright, n)),
        }
    }

    /// The source for a hit at `p` facing `n` by `u ∈ [0,1)`, and the chance it had: half by
    /// each source's rough irradiance there, half by its flux. Two passes over the sources
    /// instead of a table: a hit costs no allocation.
    fn choose(&self, p: Vec3, n: Vec3, u: f32) -> (usize, f32) {
        if self.sources.len() == 1 {
            return (0, 1.0);
        }
        let rough_total: f32 = (0..self.sources.len()).map(|k| self.rough_irradiance(k, p, n)).sum();
        let by_rough = if rough_total > 0.0 && rough_total.is_finite() { 0.5 } else { 0.0 };
        let weight = |k: usize| {
            let r = if by_rough > 0.0 { self.rough_irradiance(k, p, n) / rough_total } else { 0.0 };
            by_rough * r + (1.0 - by_rough) * self.flux_share[k]
        };
        let mut left = u;
        let mut last = (0, 0.0);
        for k in 0..self.sources.len() {
            let w = weight(k);
            if w > 0.0 {
                last = (k, w);
                if left < w {
                    return (k, w);
                }
                left -= w;
            }
        }
        // Rounding left `u` past the sum: the last source that had a chance.
        last
    }

    /// Direct light at `hit` from these lights: one of them, chosen by half its rough
    /// irradiance there and half its flux, sampled once; a shadow ray decides. `None` when it
    /// brings nothing. A `directional` hit (one whose surface reflects by a BRDF as well)
    /// draws its sample by the light's own sampler, never by area alone. `occluder` is what
    /// blocked the last shadow ray (see [`RenderScene::occluded_cached`]).
    pub fn direct_at(&self, rs: &RenderScene, hit: &SurfaceHit, directional: bool, rng: &mut Rng, occluder: &mut Occluder) -> Option<HitDirect> {
        if self.sources.is_empty() {
            return None;
        }
        let (p, n) = (hit.p, hit.ns);
        let (k, chance) = self.choose(p, n, rng.next_f32());
        if !(chance > 0.0) {
            return None;
        }
        let e = &self.lights.emitters[self.sources[k]];
        // Where the unoccluded irradiance is known exactly (a rectangular area light, a small
        // mesh light, an image's bright part), the ray only says whether it is seen: a hit in
        // the open reads it without noise, and one in shadow reads nothing. In a penumbra the
        // seen share is the sample density's rather than the irradiance's: one ray cannot
        // weigh the two. A disc's or an ellipse's 48-sided polygon costs more at every hit
        // than the noise of its samples (area_shapes' gathers took twice as long).
        let exact = match &e.kind {
            EmitterKind::World { env } => Some(env.direct_irradiance(WorldPart::Bright, n)),
            EmitterKind::Area { round: true, .. } => None,
            _ => e.unoccluded_irradiance(rs, p, n),
        };
        if exact.is_some_and(|ex| !(ex.max_element() > 0.0)) {
            return None;
        }
        let draw = |rng: &mut Rng| match &e.kind {
            EmitterKind::World { env } => env.direct_sample(WorldPart::Bright, n, rng.next_2d()).map(|(wi, irradiance)| LightSample { wi, target: None, target_surface: None, irradiance }),
            // With the exact irradiance, only the direction is read: by area is enough.
            _ if exact.is_some() && !directional => e.sample_by_area(rs, p, n, rng.next_2d()),
            _ => e.sample(rs, p, n, rng.next_2d()),
        };
        let mut sample = draw(rng);
        let mut redrawn = false;
        for _ in 0..if exact.is_some() { MAX_REDRAWS } else { 0 } {
            if sample.is_some_and(|ls| ls.irradiance.element_sum() > 0.0) {
                break;
            }
            sample = draw(rng);
            redrawn = true;
        }
        let ls = sample?;
        // Light below the geometric surface cannot reach it.
        if ls.wi.dot(hit.ng) <= 0.0 || !(ls.irradiance.max_element() > 0.0) {
            return None;
        }
        // A ray whose ends meet is not blocked.
        if ls.shadow_ray(p, hit.ng, hit.offset).is_some_and(|r| rs.occluded_cached(&r, occluder)) {
            return None;
        }
        let sample_irradiance = if redrawn { Vec3::ZERO } else { ls.irradiance / chance };
        Some(HitDirect { irradiance: exact.unwrap_or(ls.irradiance) / chance, wi: ls.wi, sample_irradiance })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::accel::KdTreeParams;
    use crate::gather::direct::{direct_irradiance, DirectScope};
    use crate::geometry::Ray;
    use crate::lightmap::SamplePoint;
    use crate::scene::{AreaShape, Light, LightKind, Material, Scene};
    use crate::testing::horizontal_quad;

    /// A floor at y = 0 (x, z from −4 to 4) under a sun, a point light and a square area
    /// light facing down, with a roof at y = 1 over x < 0 when `roofed`.
    fn floor_under_three_lights(roofed: bool) -> (RenderScene, LightSet) {
        let mut s = Scene::new("test");
        s.materials.push(Material::default());
        s.meshes.push(horizontal_quad("Floor", 0.0, -4.0, 4.0));
        if roofed {
            s.meshes.push(horizontal_quad("Roof", 1.0, -8.0, 0.0));
        }
        let light = |name: &str, kind: LightKind, power: f32| Light { name: name.into(), kind, color: Vec3::ONE, power };
        s.lights.push(light("Sun", LightKind::Sun { direction: Vec3::new(0.3, -1.0, 0.1).normalize(), angle: 8f32.to_radians() }, 2.0));
        s.lights.push(light("Lamp", LightKind::Point { position: Vec3::new(1.0, 2.5, 0.5), radius: 0.0 }, 300.0));
        let area = LightKind::Area { position: Vec3::new(-0.5, 3.0, 0.0), axis_x: Vec3::Z, axis_y: Vec3::X, shape: AreaShape::Square, size_x: 1.0, size_y: 1.0 };
        s.lights.push(light("Panel", area, 200.0));
        s.validate().unwrap();
        let rs = RenderScene::build(&s, &KdTreeParams::default(), &mut vec![]);
        let ls = LightSet::build(&s, &rs);
        (rs, ls)
    }

    /// The floor's hit straight below `(x, z)`.
    fn floor_hit(rs: &RenderScene, x: f32, z: f32) -> SurfaceHit {
        let hit = rs.trace(&Ray::new(Vec3::new(x, 0.5, z), Vec3::NEG_Y)).unwrap();
        assert!(hit.p.y.abs() < 1e-5);
        hit
    }

    #[test]
    fn the_choice_of_a_light_is_drawn_with_the_chance_it_reports() {
        let (rs, ls) = floor_under_three_lights(false);
        let lights = HitLights::new(&ls, &rs);
        let (p, n) = (Vec3::new(0.7, 0.0, 0.2), Vec3::Y);
        let mut counts = [0u32; 3];
        let mut chances = [0.0f32; 3];
        let draws = 30_000;
        for i in 0..draws {
            let (k, chance) = lights.choose(p, n, (i as f32 + 0.5) / draws as f32);
            counts[k] += 1;
            chances[k] = chance;
        }
        assert!((chances.iter().sum::<f32>() - 1.0).abs() < 1e-4, "{chances:?}");
        for k in 0..3 {
            let share = counts[k] as f32 / draws as f32;
            assert!(chances[k] > 0.05 && (share - chances[k]).abs() < 1e-3, "light {k}: drawn {share}, chance {}", chances[k]);
        }
    }

    /// The mean of many hits' single shadow rays is the direct light that the texels' own
    /// estimator gives with thousands of samples: in the open, and at points half under a roof
    /// where each light is seen through a different share.
    #[test]
    fn a_hits_shadow_ray_averages_to_the_exact_direct_light() {
        for roofed in [false, true] {
            let (rs, ls) = floor_under_three_lights(roofed);
            let lights = HitLights::new(&ls, &rs);
            let scope = DirectScope { mesh_lights: true, world: WorldPart::Bright, sky_photons: None };
            for (x, z) in [(0.7, 0.2), (-0.2, -0.3), (0.05, 1.0)] {
                let hit = floor_hit(&rs, x, z);
                let point = SamplePoint { p: hit.p, ns: hit.ns, nm: hit.ns, ng: hit.ng, offset: hit.offset, prim: hit.prim, texel_world: 0.0, sealed: false };
                let want = direct_irradiance(&rs, &ls, &[point], None, 16_384, scope, &mut Rng::new(3, 0)).sources;
                let mut rng = Rng::new(11, 0);
                let draws = 200_000;
                let got = (0..draws).map(|_| lights.direct_at(&rs, &hit, false, &mut rng, &mut Occluder::default()).map_or(Vec3::ZERO, |d| d.irradiance)).sum::<Vec3>() / draws as f32;
                assert!(want.x > 0.05, "({x}, {z}): {want}");
                assert!((got.x - want.x).abs() < 0.02 * want.x, "roofed {roofed}, ({x}, {z}): {} against {}", got.x, want.x);
            }
        }
    }

    /// Under a glowing tile 0.1 m above the floor, a glossy floor's reflection towards a
    /// grazing direction, BRDF × the sample's own irradiance, averages to the integral of
    /// f·L·cos over the tile (a 400 × 400 midpoint rule). The exact irradiance times the BRDF
    /// in a direction drawn by area reads less than half of it (0.47 against 0.98): by area,
    /// the tile's far part is drawn as often as the near part that sends most of the light.
    #[test]
    fn a_glossy_hits_sample_weighs_its_brdf_without_bias_near_a_light() {
        let radiance = 20.0f32;
        let mut s = Scene::new("test");
        s.materials.push(Material::default());
        s.materials.push(Material { name: "glow".into(), emission: Vec3::splat(radiance), ..Default::default() });
        s.meshes.push(horizontal_quad("Floor", 0.0, -4.0, 4.0));
        let (x0, x1, z0, z1, h) = (-0.5f32, 0.5f32, -0.5f32, 0.5f32, 0.1f32);
        let (p, q, r, t) = (Vec3::new(x0, h, z0), Vec3::new(x1, h, z0), Vec3::new(x1, h, z1), Vec3::new(x0, h, z1));
        s.meshes.push(crate::testing::soup_mesh("Tile", &[[p, q, r], [p, r, t]], 1, 8));
        s.validate().unwrap();
        let rs = RenderScene::build(&s, &KdTreeParams::default(), &mut vec![]);
        let ls = LightSet::build(&s, &rs);
        let lights = HitLights::new(&ls, &rs);
        let layer = crate::material::GlossyLayer::new(1.0, 1.5, 0.5, 0.5).unwrap();
        let layer = crate::material::GlossyLobe::new(0.5, Some((&layer, 1.0)), None).unwrap();
        let hit = rs.trace(&Ray::new(Vec3::new(-0.3, 0.05, 0.1), Vec3::NEG_Y)).unwrap();
        assert!(hit.p.y.abs() < 1e-5);
        let wo = Vec3::new(0.98, 0.2, 0.0).normalize();
        const N: usize = 400;
        let cell = (x1 - x0) * (z1 - z0) / (N * N) as f32;
        let mut want = 0.0f64;
        for i in 0..N {
            for j in 0..N {
                let y = Vec3::new(x0 + (x1 - x0) * (i as f32 + 0.5) / N as f32, h, z0 + (z1 - z0) * (j as f32 + 0.5) / N as f32);
                let d = y - hit.p;
                let (d2, wi) = (d.length_squared(), d.normalize());
                want += (layer.eval(wo, wi, Vec3::Y).x * radiance * wi.y * wi.y / d2 * cell) as f64;
            }
        }
        let want = want as f32;
        let mut rng = Rng::new(5, 0);
        let draws = 200_000;
        let (mut got, mut by_area) = (0.0f32, 0.0f32);
        for _ in 0..draws {
            if let Some(d) = lights.direct_at(&rs, &hit, true, &mut rng, &mut Occluder::default()) {
                got += layer.eval(wo, d.wi, hit.ns).x * d.sample_irradiance.x;
            }
            if let Some(d) = lights.direct_at(&rs, &hit, false, &mut rng, &mut Occluder::default()) {
                by_area += layer.eval(wo, d.wi, hit.ns).x * d.irradiance.x;
            }
        }
        let (got, by_area) = (got / draws as f32, by_area / draws as f32);
        assert!(want > 0.01, "{want}");
        assert!((got - want).abs() < 0.03 * want, "{got} against {want} (by area {by_area})");
        // The case tells the two apart: the directions by area, with the exact irradiance.
        assert!((by_area - want).abs() > 0.2 * want, "{by_area} against {want}");
    }
}
