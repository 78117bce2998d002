//! Rough specular reflection: GGX lobes for a dielectric's specular layer and for rough metal,
//! at a roughness that may change from hit to hit (a roughness texture).

use super::{fresnel_dielectric, fresnel_schlick, SMOOTH_ROUGHNESS};
use glam::{Vec2, Vec3};
use std::collections::HashMap;
use std::sync::{Arc, Mutex, OnceLock};

/// Incident angles (cosines, midpoints of equal steps) at which an albedo is tabulated.
const GLOSSY_STEPS: usize = 16;

/// The largest roughness step between the rows of an albedo table over a roughness range: the
/// albedo changes by less than 0.01 of itself over one step of 0.05 between 0.1 and 1.
const ROUGHNESS_STEP: f32 = 0.05;

/// GGX microfacet geometry for one roughness (α = roughness²): visible-normal sampling and the
/// Fresnel-free part of the BRDF, with Smith's height-correlated masking-shadowing.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Ggx {
    alpha: f32,
}

/// A direction drawn from a [`Ggx`] lobe: its weight for a Fresnel reflectance `F` is
/// `F · g1 / g2` = F·G₂/G₁(wo).
#[derive(Clone, Copy, Debug)]
struct GgxSample {
    wi: Vec3,
    /// cos of the angle between `wo` and the microfacet normal.
    oh: f32,
    /// 1 + Λ(wo).
    g1: f32,
    /// 1 + Λ(wo) + Λ(wi).
    g2: f32,
}

impl Ggx {
    fn new(roughness: f32) -> Ggx {
        Ggx { alpha: (roughness * roughness).max(1e-4) }
    }

    /// A reflected direction for light arriving from `wo` (pointing away from the surface, in
    /// the frame whose z is the normal), from `u ∈ [0,1)²`; `None` below the surface. The
    /// microfacet normal is drawn from the normals `wo` sees (Heitz 2018), so the weight is
    /// F·G₂/G₁(wo) ≤ 1: drawn by D(h)·cos θ_h instead, a photon arriving at a grazing angle
    /// left with up to 150 times the mean, and one such photon lit a texel of Sponza's pot at
    /// 2.6 times the largest that Cycles bakes on the pot.
    fn sample_local(&self, wo: Vec3, u: Vec2) -> Option<GgxSample> {
        if wo.z <= 0.0 {
            return None;
        }
        let a = self.alpha;
        // The view direction in the hemisphere configuration (the distribution stretched to α = 1).
        let v = Vec3::new(a * wo.x, a * wo.y, wo.z).normalize();
        let len2 = v.x * v.x + v.y * v.y;
        let t1 = if len2 > 0.0 { Vec3::new(-v.y, v.x, 0.0) / len2.sqrt() } else { Vec3::X };
        let t2 = v.cross(t1);
        // A point of the projected disc, its far half squeezed by the visible share.
        let r = u.x.sqrt();
        let phi = std::f32::consts::TAU * u.y;
        let (p1, mut p2) = (r * phi.cos(), r * phi.sin());
        let s = 0.5 * (1.0 + v.z);
        p2 = (1.0 - s) * (1.0 - p1 * p1).max(0.0).sqrt() + s * p2;
        let nh = t1 * p1 + t2 * p2 + v * (1.0 - p1 * p1 - p2 * p2).max(0.0).sqrt();
        let h = Vec3::new(a * nh.x, a * nh.y, nh.z.max(0.0)).normalize();
        let oh = h.dot(wo);
        let wi = 2.0 * oh * h - wo;
        if oh <= 0.0 || wi.z <= 0.0 {
            return None;
        }
        let (lo, li) = (self.lambda(wo.z), self.lambda(wi.z));
        Some(GgxSample { wi, oh, g1: 1.0 + lo, g2: 1.0 + lo + li })
    }

    /// Smith's Λ of GGX for a direction at cosine `c` from the normal.
    fn lambda(&self, c: f32) -> f32 {
        let a2 = self.alpha * self.alpha;
        0.5 * (-1.0 + (1.0 + a2 * (1.0 - c * c).max(0.0) / (c * c).max(1e-12)).sqrt())
    }

    /// Between `wo` and `wi` (pointing away from the surface whose normal is `n`): D·G₂, the
    /// denominator 4·cos_o·cos_i and cos(wo, h), so that the BRDF is `D·G₂ · F(oh) / denominator`;
    /// `None` when either is below the surface.
    fn eval(&self, wo: Vec3, wi: Vec3, n: Vec3) -> Option<(f32, f32, f32)> {
        let (cos_o, cos_i) = (wo.dot(n), wi.dot(n));
        if cos_o <= 0.0 || cos_i <= 0.0 {
            return None;
        }
        let h = (wo + wi).normalize_or_zero();
        let (cos_h, oh) = (h.dot(n), wo.dot(h));
        if cos_h <= 0.0 || oh <= 0.0 {
            return None;
        }
        let a2 = self.alpha * self.alpha;
        let d = a2 / (std::f32::consts::PI * (cos_h * cos_h * (a2 - 1.0) + 1.0).powi(2));
        let masking = 1.0 / (1.0 + self.lambda(cos_o) + self.lambda(cos_i));
        Some((d * masking, 4.0 * cos_o * cos_i, oh))
    }
}

/// A GGX lobe's directional albedo ∫ f cos dω for one Fresnel reflectance, over incident
/// cosines and a range of roughness, by a 32 × 32 stratified rule over the lobe's own samples.
#[derive(Clone, Debug, PartialEq)]
struct AlbedoTable {
    /// The first row's roughness and the step between rows (0 for one row).
    roughness: f32,
    step: f32,
    rows: Vec<[f32; GLOSSY_STEPS]>,
    /// Per row, the albedo averaged over incident directions, 2∫ albedo(μ) μ dμ (Kulla and
    /// Conty's E_avg) by the midpoint rule over the row's cosines.
    averages: Vec<f32>,
}

impl AlbedoTable {
    /// Rows from `lo` to `hi`, at most [`ROUGHNESS_STEP`] apart (one row where they are equal);
    /// `fresnel` maps cos(wo, h) to the reflectance.
    fn new(lo: f32, hi: f32, fresnel: impl Fn(f32) -> f32) -> AlbedoTable {
        let count = ((hi - lo) / ROUGHNESS_STEP).ceil().max(0.0) as usize + 1;
        let step = if count > 1 { (hi - lo) / (count - 1) as f32 } else { 0.0 };
        let rows: Vec<[f32; GLOSSY_STEPS]> = (0..count).map(|k| Self::row(Ggx::new(lo + step * k as f32), &fresnel)).collect();
        let mu = |i: usize| (i as f32 + 0.5) / GLOSSY_STEPS as f32;
        let averages = rows.iter().map(|row| row.iter().enumerate().map(|(i, a)| 2.0 * a * mu(i) / GLOSSY_STEPS as f32).sum()).collect();
        AlbedoTable { roughness: lo, step, rows, averages }
    }

    fn row(ggx: Ggx, fresnel: &impl Fn(f32) -> f32) -> [f32; GLOSSY_STEPS] {
        const N: u32 = 32;
        let mut row = [0.0; GLOSSY_STEPS];
        for (i, value) in row.iter_mut().enumerate() {
            let mu = (i as f32 + 0.5) / GLOSSY_STEPS as f32;
            let wo = Vec3::new((1.0 - mu * mu).sqrt(), 0.0, mu);
            let mut sum = 0.0f64;
            for j in 0..N * N {
                let u = Vec2::new(((j / N) as f32 + 0.5) / N as f32, ((j % N) as f32 + 0.5) / N as f32);
                sum += ggx.sample_local(wo, u).map_or(0.0, |s| (fresnel(s.oh) * s.g1 / s.g2) as f64);
            }
            *value = (sum / (N * N) as f64) as f32;
        }
        row
    }

    /// The albedo at `roughness` (clamped to the table's range) for light arriving at `cos_i`.
    fn at(&self, roughness: f32, cos_i: f32) -> f32 {
        let x = (cos_i.clamp(0.0, 1.0) * GLOSSY_STEPS as f32 - 0.5).clamp(0.0, (GLOSSY_STEPS - 1) as f32);
        let i = (x as usize).min(GLOSSY_STEPS - 2);
        let t = x - i as f32;
        let along = |row: &[f32; GLOSSY_STEPS]| row[i] * (1.0 - t) + row[i + 1] * t;
        match self.between_rows(roughness) {
            None => along(&self.rows[0]),
            Some((k, s)) => along(&self.rows[k]) * (1.0 - s) + along(&self.rows[k + 1]) * s,
        }
    }

    /// The row below `roughness` (clamped to the table's range) and the share of the next
    /// one; `None` for a table of one row.
    fn between_rows(&self, roughness: f32) -> Option<(usize, f32)> {
        let last = self.rows.len() - 1;
        if last == 0 {
            return None;
        }
        let y = ((roughness - self.roughness) / self.step).clamp(0.0, last as f32);
        let k = (y as usize).min(last - 1);
        Some((k, y - k as f32))
    }

    /// The albedo averaged over incident directions at `roughness` (the rows' averages
    /// interpolated as [`Self::at`] interpolates the rows).
    fn average(&self, roughness: f32) -> f32 {
        match self.between_rows(roughness) {
            None => self.averages[0],
            Some((k, s)) => self.averages[k] * (1.0 - s) + self.averages[k + 1] * s,
        }
    }
}

/// A rough dielectric specular layer (GGX, the Fresnel reflectance at each microfacet) over a
/// diffuse base, as Cycles' Principled BSDF lays it: the base gets what the layer does not
/// reflect. Its weight is Blender's Specular IOR Level × 2 (glTF's `KHR_materials_specular`, 1
/// without it), which scales the normal-incidence reflectance; the index is the one that gives
/// the scaled reflectance. Its albedo is tabulated over a range of roughness.
#[derive(Clone, Debug, PartialEq)]
pub struct GlossyLayer {
    eta: f32,
    table: AlbedoTable,
}

impl GlossyLayer {
    /// The layer for roughness from `lo` to `hi` (one value where they are equal); `None` for a
    /// layer of weight 0 (or index 1): it reflects nothing.
    pub fn new(specular: f32, ior: f32, lo: f32, hi: f32) -> Option<GlossyLayer> {
        let f0 = (((ior - 1.0) / (ior + 1.0)).powi(2) * specular.max(0.0)).min(0.99);
        if !(f0 > 0.0) {
            return None;
        }
        let eta = (1.0 + f0.sqrt()) / (1.0 - f0.sqrt());
        let table = AlbedoTable::new(lo, hi.max(lo), |oh| fresnel_dielectric(oh, 1.0 / eta));
        Some(GlossyLayer { eta, table })
    }

    /// The layer for every rough roughness, from [`SMOOTH_ROUGHNESS`] to 1, made once per
    /// normal-incidence reflectance and shared: a level's materials mostly share one index and
    /// level (Sponza's 103 took 4 s to tabulate one by one).
    pub fn shared(specular: f32, ior: f32) -> Option<Arc<GlossyLayer>> {
        static LAYERS: OnceLock<Mutex<HashMap<(u32, u32), Option<Arc<GlossyLayer>>>>> = OnceLock::new();
        let key = (specular.to_bits(), ior.to_bits());
        let mut layers = LAYERS.get_or_init(Default::default).lock().unwrap_or_else(|e| e.into_inner());
        layers.entry(key).or_insert_with(|| GlossyLayer::new(specular, ior, SMOOTH_ROUGHNESS, 1.0).map(Arc::new)).clone()
    }

    /// The share of the light arriving at `cos_i` that the layer reflects at `roughness`.
    pub fn albedo(&self, roughness: f32, cos_i: f32) -> f32 {
        self.table.at(roughness, cos_i)
    }

    fn fresnel(&self, oh: f32) -> f32 {
        fresnel_dielectric(oh, 1.0 / self.eta)
    }
}

/// Rough metal's albedo tables over roughness from [`SMOOTH_ROUGHNESS`] to 1: for Schlick's
/// F = f0 + (1 − f0)(1 − cos)⁵, the albedo is f0·`white` + (1 − f0)·`edge`.
struct MetalTables {
    /// F = 1.
    white: AlbedoTable,
    /// F = (1 − cos)⁵.
    edge: AlbedoTable,
}

fn metal_tables() -> &'static MetalTables {
    static TABLES: OnceLock<MetalTables> = OnceLock::new();
    TABLES.get_or_init(|| MetalTables {
        white: AlbedoTable::new(SMOOTH_ROUGHNESS, 1.0, |_| 1.0),
        edge: AlbedoTable::new(SMOOTH_ROUGHNESS, 1.0, |oh| (1.0 - oh.clamp(0.0, 1.0)).powi(5)),
    })
}

/// The rough specular reflection at one hit: a GGX lobe of the hit's roughness whose Fresnel
/// is the dielectric layer's (weighted by the base's share) plus the metal's Schlick
/// reflectance of the base colour (weighted by metallic).
#[derive(Clone, Copy, Debug)]
pub struct GlossyLobe<'a> {
    ggx: Ggx,
    roughness: f32,
    /// The dielectric layer and its weight.
    layer: Option<(&'a GlossyLayer, f32)>,
    /// The metal's normal-incidence reflectance (the base colour) and its weight.
    metal: Option<(Vec3, f32)>,
}

impl<'a> GlossyLobe<'a> {
    /// `None` when neither part has weight.
    pub fn new(roughness: f32, layer: Option<(&'a GlossyLayer, f32)>, metal: Option<(Vec3, f32)>) -> Option<GlossyLobe<'a>> {
        let layer = layer.filter(|&(_, w)| w > 0.0);
        let metal = metal.filter(|&(_, w)| w > 0.0);
        (layer.is_some() || metal.is_some()).then(|| GlossyLobe { ggx: Ggx::new(roughness), roughness, layer, metal })
    }

    /// The lobe widened to at least `alpha` (α² added in quadrature), for light that arrives
    /// over a cone of directions: its albedo stays that of its own roughness.
    pub fn widened(mut self, alpha: f32) -> Self {
        self.ggx.alpha = (self.ggx.alpha * self.ggx.alpha + alpha * alpha).sqrt();
        self
    }

    /// The share of the light arriving at `cos_i` that the lobe reflects, per channel.
    pub fn albedo(&self, cos_i: f32) -> Vec3 {
        let layer = self.layer.map_or(Vec3::ZERO, |(_, w)| Vec3::splat(self.layer_albedo(cos_i) * w));
        layer + self.metal_albedo(cos_i)
    }

    /// The dielectric layer's albedo at `cos_i`, before its weight (0 without a layer).
    pub fn layer_albedo(&self, cos_i: f32) -> f32 {
        self.layer.map_or(0.0, |(layer, _)| layer.albedo(self.roughness, cos_i))
    }

    /// The metal's single-scattering albedo at `cos_i`, its weight included.
    pub fn metal_albedo(&self, cos_i: f32) -> Vec3 {
        let Some((f0, w)) = self.metal else { return Vec3::ZERO };
        let t = metal_tables();
        let (white, edge) = (t.white.at(self.roughness, cos_i), t.edge.at(self.roughness, cos_i));
        (f0 * white + (Vec3::ONE - f0) * edge) * w
    }

    /// The light that single scattering on the metal's microfacets loses and Cycles'
    /// multiple-scattering GGX keeps, as a Lambertian albedo (Kulla and Conty 2017: 1 − E(μ) of
    /// a white metal, times F_avg²·E_avg / (1 − F_avg·(1 − E_avg)) for its colour, with
    /// Schlick's F_avg = (20·f0 + 1)/21). A white rough metal then reflects everything.
    pub fn multiple_scattering(&self, cos_i: f32) -> Vec3 {
        let Some((f0, w)) = self.metal else { return Vec3::ZERO };
        let t = metal_tables();
        let (e, e_avg) = (t.white.at(self.roughness, cos_i), t.white.average(self.roughness));
        let f_avg = (f0 * 20.0 + Vec3::ONE) / 21.0;
        let colour = f_avg * f_avg * e_avg / (Vec3::ONE - f_avg * (1.0 - e_avg));
        colour * ((1.0 - e).max(0.0) * w)
    }

    /// The BRDF (1/sr, Fresnel and weights included) between `wo` and `wi`, both pointing away
    /// from the surface whose normal is `n`; 0 when either is below it.
    pub fn eval(&self, wo: Vec3, wi: Vec3, n: Vec3) -> Vec3 {
        let Some((dg, denominator, oh)) = self.ggx.eval(wo, wi, n) else { return Vec3::ZERO };
        let mut f = Vec3::ZERO;
        if let Some((layer, w)) = self.layer {
            f += Vec3::splat(dg * layer.fresnel(oh) / denominator * w);
        }
        if let Some((f0, w)) = self.metal {
            f += dg * fresnel_schlick(f0, oh) / denominator * w;
        }
        f
    }

    /// A reflected direction for light from `wo` (world space, about the normal `n`), from
    /// `u ∈ [0,1)²`, and its weight f·cos/pdf per channel (its mean over `u` is
    /// [`Self::albedo`]); `None` below the surface.
    pub fn sample(&self, wo: Vec3, n: Vec3, u: Vec2) -> Option<(Vec3, Vec3)> {
        let frame = crate::geometry::Frame::from_normal(n);
        let s = self.ggx.sample_local(frame.to_local(wo), u)?;
        let mut weight = Vec3::ZERO;
        if let Some((layer, w)) = self.layer {
            weight += Vec3::splat(layer.fresnel(s.oh) * s.g1 / s.g2 * w);
        }
        if let Some((f0, w)) = self.metal {
            weight += fresnel_schlick(f0, s.oh) * s.g1 / s.g2 * w;
        }
        Some((frame.to_world(s.wi), weight))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// ∫ f cos dω over the hemisphere, by a 256 × 256 midpoint rule uniform in (cos θ, φ).
    fn integrate(lobe: &GlossyLobe, cos_o: f32) -> Vec3 {
        const N: usize = 256;
        let wo = Vec3::new((1.0 - cos_o * cos_o).sqrt(), 0.0, cos_o);
        let mut sum = Vec3::ZERO;
        for i in 0..N {
            let z = (i as f32 + 0.5) / N as f32;
            for j in 0..N {
                let phi = std::f32::consts::TAU * (j as f32 + 0.5) / N as f32;
                let r = (1.0 - z * z).sqrt();
                sum += lobe.eval(wo, Vec3::new(r * phi.cos(), r * phi.sin(), z), Vec3::Z) * z;
            }
        }
        sum * std::f32::consts::TAU / (N * N) as f32
    }

    #[test]
    fn a_glossy_layers_brdf_integrates_to_its_albedo_and_is_reciprocal() {
        // Against the table its samples gave, from normal incidence to 84°.
        let layer = GlossyLayer::new(1.0, 1.5, 0.7, 0.7).unwrap();
        let lobe = GlossyLobe::new(0.7, Some((&layer, 1.0)), None).unwrap();
        for cos_o in [1.0f32, 0.7, 0.3, 0.1] {
            let (integral, want) = (integrate(&lobe, cos_o).x, layer.albedo(0.7, cos_o));
            assert!((integral - want).abs() < 0.03 * want, "at cos {cos_o}: {integral} against {want}");
        }
        let (a, b) = (Vec3::new(0.8, 0.0, 0.6), Vec3::new(-0.3, 0.5, 0.81).normalize());
        assert!((lobe.eval(a, b, Vec3::Z) - lobe.eval(b, a, Vec3::Z)).abs().max_element() < 1e-6);
        assert_eq!(lobe.eval(a, Vec3::new(0.0, 0.6, -0.8), Vec3::Z), Vec3::ZERO);
    }

    #[test]
    fn a_table_over_roughness_reads_each_roughness_as_its_own_table_does() {
        // Rows 0.05 apart at most; between them the albedo is within 1 % of the exact one.
        let over = GlossyLayer::new(1.0, 1.45, 0.1, 1.0).unwrap();
        assert_eq!(over.table.rows.len(), 19);
        for r in [0.1f32, 0.23, 0.5, 0.77, 1.0] {
            let own = GlossyLayer::new(1.0, 1.45, r, r).unwrap();
            for cos in [0.05f32, 0.4, 1.0] {
                let (a, b) = (over.albedo(r, cos), own.albedo(r, cos));
                assert!((a - b).abs() < 0.01 * b + 1e-4, "roughness {r}, cos {cos}: {a} against {b}");
            }
        }
        // Outside its range it reads its nearest end.
        assert_eq!(over.albedo(1.5, 0.5), over.albedo(1.0, 0.5));
    }

    #[test]
    fn rough_metal_reflects_its_tables_albedo_and_a_white_one_keeps_all_its_light() {
        let tint = Vec3::new(0.95, 0.6, 0.3);
        for roughness in [0.15f32, 0.5, 1.0] {
            let lobe = GlossyLobe::new(roughness, None, Some((tint, 1.0))).unwrap();
            for cos in [1.0f32, 0.5, 0.15] {
                // (The midpoint rule resolves lobes from roughness 0.3 up.)
                let (integral, want) = (integrate(&lobe, cos), lobe.albedo(cos));
                assert!(roughness < 0.3 || (integral - want).abs().max_element() < 0.03 * want.max_element(), "roughness {roughness}, cos {cos}: {integral} against {want}");
                // Single scattering plus the multiple-scattering share: a white metal reflects
                // everything (to the tables' rule), a coloured one no more than white.
                let white = GlossyLobe::new(roughness, None, Some((Vec3::ONE, 1.0))).unwrap();
                let total = white.albedo(cos) + white.multiple_scattering(cos);
                assert!((total - Vec3::ONE).abs().max_element() < 0.01, "white at roughness {roughness}, cos {cos}: {total}");
                let coloured = lobe.albedo(cos) + lobe.multiple_scattering(cos);
                assert!(coloured.cmple(total + Vec3::splat(1e-4)).all() && coloured.cmpge(lobe.albedo(cos)).all(), "{coloured} for {tint}");
            }
            // Its samples' weights average to its albedo.
            let mut rng = crate::sampling::Rng::new(3, 0);
            let wo = Vec3::new(0.6, 0.0, 0.8);
            let mut sum = Vec3::ZERO;
            for _ in 0..20_000 {
                sum += lobe.sample(wo, Vec3::Z, rng.next_2d()).map_or(Vec3::ZERO, |(_, w)| w);
            }
            let want = lobe.albedo(0.8);
            assert!((sum / 20_000.0 - want).abs().max_element() < 0.02 * want.max_element(), "{} against {want}", sum / 20_000.0);
        }
        assert!(GlossyLobe::new(0.5, None, Some((tint, 0.0))).is_none());
    }
}
