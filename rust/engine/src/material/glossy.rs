//! A rough dielectric's specular layer: a GGX reflection lobe over a diffuse base.

use super::fresnel_dielectric;
use glam::{Vec2, Vec3};

/// Incident angles (cosines, midpoints of equal steps) at which a [`GlossyLayer`]'s albedo is
/// tabulated.
const GLOSSY_STEPS: usize = 16;

/// A rough dielectric specular layer (GGX, α = roughness², Smith's height-correlated masking,
/// the Fresnel reflectance at each microfacet) over a diffuse base, as Cycles' Principled BSDF
/// lays it: the base gets what the layer does not reflect. Its weight is Blender's Specular
/// IOR Level × 2 (glTF's `KHR_materials_specular`, 1 without it), which scales the
/// normal-incidence reflectance; the index is the one that gives the scaled reflectance.
#[derive(Clone, Debug, PartialEq)]
pub struct GlossyLayer {
    alpha: f32,
    eta: f32,
    /// Directional albedo at the [`GLOSSY_STEPS`] incident cosines.
    table: [f32; GLOSSY_STEPS],
}

impl GlossyLayer {
    /// `None` for a layer of weight 0 (or index 1): it reflects nothing.
    pub fn new(specular: f32, ior: f32, roughness: f32) -> Option<GlossyLayer> {
        let f0 = (((ior - 1.0) / (ior + 1.0)).powi(2) * specular.max(0.0)).min(0.99);
        if !(f0 > 0.0) {
            return None;
        }
        let eta = (1.0 + f0.sqrt()) / (1.0 - f0.sqrt());
        let mut layer = GlossyLayer { alpha: (roughness * roughness).max(1e-4), eta, table: [0.0; GLOSSY_STEPS] };
        // ∫ f cos dω by a 32 × 32 stratified rule over the lobe's own samples.
        const N: u32 = 32;
        for i in 0..GLOSSY_STEPS {
            let mu = (i as f32 + 0.5) / GLOSSY_STEPS as f32;
            let wo = Vec3::new((1.0 - mu * mu).sqrt(), 0.0, mu);
            let mut sum = 0.0f64;
            for j in 0..N * N {
                let u = Vec2::new(((j / N) as f32 + 0.5) / N as f32, ((j % N) as f32 + 0.5) / N as f32);
                sum += layer.sample_local(wo, u).map_or(0.0, |(_, w)| w as f64);
            }
            layer.table[i] = (sum / (N * N) as f64) as f32;
        }
        Some(layer)
    }

    /// The share of the light arriving at `cos_i` that the layer reflects.
    pub fn albedo(&self, cos_i: f32) -> f32 {
        let x = (cos_i.clamp(0.0, 1.0) * GLOSSY_STEPS as f32 - 0.5).clamp(0.0, (GLOSSY_STEPS - 1) as f32);
        let i = (x as usize).min(GLOSSY_STEPS - 2);
        let t = x - i as f32;
        self.table[i] * (1.0 - t) + self.table[i + 1] * t
    }

    /// A reflected direction for light arriving from `wo` (pointing away from the surface, in
    /// the frame whose z is the normal), from `u ∈ [0,1)²`, and its weight f·cos/pdf (its mean
    /// over `u` is [`Self::albedo`]); `None` below the surface. The microfacet normal is drawn
    /// from the normals `wo` sees (Heitz 2018), so the weight is F·G₂/G₁(wo) ≤ 1: drawn by
    /// D(h)·cos θ_h instead, a photon arriving at a grazing angle left with up to 150 times
    /// the mean, and one such photon lit a texel of Sponza's pot at 2.6 times the largest
    /// that Cycles bakes on the pot.
    fn sample_local(&self, wo: Vec3, u: Vec2) -> Option<(Vec3, f32)> {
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
        Some((wi, fresnel_dielectric(oh, 1.0 / self.eta) * (1.0 + lo) / (1.0 + lo + li)))
    }

    /// Smith's Λ of GGX for a direction at cosine `c` from the normal.
    fn lambda(&self, c: f32) -> f32 {
        let a2 = self.alpha * self.alpha;
        0.5 * (-1.0 + (1.0 + a2 * (1.0 - c * c).max(0.0) / (c * c).max(1e-12)).sqrt())
    }

    /// Smith's height-correlated masking-shadowing for directions at cosines `cos_o`, `cos_i`
    /// from the normal.
    fn masking(&self, cos_o: f32, cos_i: f32) -> f32 {
        1.0 / (1.0 + self.lambda(cos_o) + self.lambda(cos_i))
    }

    /// The layer's BRDF (1/sr, Fresnel included) between `wo` and `wi`, both pointing away
    /// from the surface whose normal is `n`; 0 when either is below it.
    pub fn eval(&self, wo: Vec3, wi: Vec3, n: Vec3) -> f32 {
        let (cos_o, cos_i) = (wo.dot(n), wi.dot(n));
        if cos_o <= 0.0 || cos_i <= 0.0 {
            return 0.0;
        }
        let h = (wo + wi).normalize_or_zero();
        let (cos_h, oh) = (h.dot(n), wo.dot(h));
        if cos_h <= 0.0 || oh <= 0.0 {
            return 0.0;
        }
        let a2 = self.alpha * self.alpha;
        let d = a2 / (std::f32::consts::PI * (cos_h * cos_h * (a2 - 1.0) + 1.0).powi(2));
        d * self.masking(cos_o, cos_i) * fresnel_dielectric(oh, 1.0 / self.eta) / (4.0 * cos_o * cos_i)
    }

    /// [`Self::sample_local`] about the normal `n`, for light from `wo` (world space).
    pub fn sample(&self, wo: Vec3, n: Vec3, u: Vec2) -> Option<(Vec3, f32)> {
        let frame = crate::geometry::Frame::from_normal(n);
        self.sample_local(frame.to_local(wo), u).map(|(wi, w)| (frame.to_world(wi), w))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_glossy_layers_brdf_integrates_to_its_albedo_and_is_reciprocal() {
        // ∫ f cos dω over the hemisphere, by a 256 × 256 midpoint rule uniform in (cos θ, φ),
        // against the table its samples gave, from normal incidence to 84°.
        let layer = GlossyLayer::new(1.0, 1.5, 0.7).unwrap();
        const N: usize = 256;
        for cos_o in [1.0f32, 0.7, 0.3, 0.1] {
            let wo = Vec3::new((1.0 - cos_o * cos_o).sqrt(), 0.0, cos_o);
            let mut sum = 0.0f64;
            for i in 0..N {
                let z = (i as f32 + 0.5) / N as f32;
                for j in 0..N {
                    let phi = std::f32::consts::TAU * (j as f32 + 0.5) / N as f32;
                    let r = (1.0 - z * z).sqrt();
                    let wi = Vec3::new(r * phi.cos(), r * phi.sin(), z);
                    sum += (layer.eval(wo, wi, Vec3::Z) * z) as f64;
                }
            }
            let integral = sum as f32 * std::f32::consts::TAU / (N * N) as f32;
            let want = layer.albedo(cos_o);
            assert!((integral - want).abs() < 0.03 * want, "at cos {cos_o}: {integral} against {want}");
        }
        let (a, b) = (Vec3::new(0.8, 0.0, 0.6), Vec3::new(-0.3, 0.5, 0.81).normalize());
        assert!((layer.eval(a, b, Vec3::Z) - layer.eval(b, a, Vec3::Z)).abs() < 1e-6);
        assert_eq!(layer.eval(a, Vec3::new(0.0, 0.6, -0.8), Vec3::Z), 0.0);
    }
}
