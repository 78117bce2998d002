//! What a surface does with light, modelling only what the scene needs: a Lambertian diffuse
//! lobe, a perfect mirror (smooth metal, or the Fresnel reflection of a smooth dielectric's
//! specular layer) and smooth glass (Fresnel reflection and refraction). A Principled-style
//! material is split into these by its weights: metal `m`, glass `(1−m)·t`, dielectric base
//! `(1−m)·(1−t)`. A rough dielectric's specular layer and rough metal are GGX reflection lobes
//! ([`GlossyLobe`]), which photon paths and gathers follow. Metallic and roughness may come from
//! textures: they are read at each hit ([`MaterialModel::surface`]).

mod bump_shadowing;
mod glossy;

pub use bump_shadowing::bump_shadowing;
pub use glossy::{GlossyLayer, GlossyLobe};

use crate::scene::{AlphaMode, Material, NormalTexture, ScalarMap, Scene, Texture, TexturedScalar};
use std::sync::Arc;
use glam::{Vec2, Vec3};

/// Roughness up to which a specular lobe is treated as a perfect mirror.
pub const SMOOTH_ROUGHNESS: f32 = 0.1;

/// A scalar material input: one value, or a texture channel read at each hit, and the range
/// of its values.
#[derive(Clone, Debug)]
pub struct ScalarInput {
    value: f32,
    map: Option<(Arc<ScalarMap>, usize)>,
    pub min: f32,
    pub max: f32,
}

impl ScalarInput {
    /// `value`, or `texture`'s channel where there is one; values clamped to `[lo, hi]`.
    fn of(value: f32, texture: Option<&TexturedScalar>, lo: f32, hi: f32) -> ScalarInput {
        match texture {
            Some(t) if t.max > t.min => ScalarInput { value: value.clamp(lo, hi), map: Some((t.map.clone(), t.channel)), min: t.min.clamp(lo, hi), max: t.max.clamp(lo, hi) },
            _ => ScalarInput { value: value.clamp(lo, hi), map: None, min: value.clamp(lo, hi), max: value.clamp(lo, hi) },
        }
    }

    /// The value at texture coordinates `uv`.
    #[inline]
    pub fn at(&self, uv: Vec2) -> f32 {
        match &self.map {
            Some((map, channel)) => map.sample(uv, *channel).clamp(self.min, self.max),
            None => self.value,
        }
    }

    /// This input and `other` at `uv`, read once where they are channels of one map.
    #[inline]
    fn pair_at(&self, other: &ScalarInput, uv: Vec2) -> (f32, f32) {
        match (&self.map, &other.map) {
            (Some((a, i)), Some((b, j))) if Arc::ptr_eq(a, b) => {
                let v = a.sample_all(uv);
                (v[*i].clamp(self.min, self.max), v[*j].clamp(other.min, other.max))
            }
            _ => (self.at(uv), other.at(uv)),
        }
    }
}

/// A material reduced to the lobes photonbake models.
#[derive(Clone, Debug)]
pub struct MaterialModel {
    pub name: String,
    /// Base colour before the texture.
    pub base_color: Vec3,
    pub texture: Option<usize>,
    /// Metallic, in [0, 1]: the weight of the metal lobe (a mirror with Schlick reflectance of
    /// the base colour where smooth, a GGX lobe where rough).
    pub metallic: ScalarInput,
    /// Roughness, in [0, 1]; at most [`SMOOTH_ROUGHNESS`] is smooth.
    pub roughness: ScalarInput,
    /// Transmission, in [0, 1]: glass takes `(1 − metallic)·transmission`.
    pub transmission: f32,
    pub ior: f32,
    /// Weight of the dielectric specular layer over the base (0 when off).
    pub specular: f32,
    /// The rough specular layer's albedo over the material's roughness (`None` when it is
    /// always smooth, off or without a dielectric base).
    pub layer: Option<Arc<GlossyLayer>>,
    /// Emitted radiance, W/(m²·sr), both faces.
    pub emission: Vec3,
    /// Where light passes through the surface.
    pub coverage: Coverage,
    /// The tangent-space normal map that turns the baked texels' normals.
    pub normal_map: Option<NormalTexture>,
}

/// A material at one hit: the lobes' weights there and its rough specular lobe.
#[derive(Clone, Copy, Debug)]
pub struct Surface<'a> {
    /// Weight of the metal lobe.
    pub metal: f32,
    /// Weight of the glass lobe.
    pub glass: f32,
    /// Weight of the dielectric base (diffuse + optional specular layer).
    pub base: f32,
    /// Weight of the smooth specular layer over the base (0 where rough or off).
    coat: f32,
    smooth: bool,
    ior: f32,
    /// The (textured) base colour.
    color: Vec3,
    /// The rough specular lobe (`None` where smooth or off).
    pub glossy: Option<GlossyLobe<'a>>,
}

/// A surface's coverage (alpha): where light passes as if the surface were not there.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Coverage {
    Solid,
    /// A cut-out: the surface is absent where `factor × alpha(texture) < cutoff`.
    Mask { factor: f32, texture: Option<usize>, cutoff: f32 },
    /// Partial coverage `factor × alpha(texture)`: light passes with probability 1 − coverage.
    Blend { factor: f32, texture: Option<usize> },
}

impl Coverage {
    fn of(m: &Material) -> Coverage {
        let texture = m.alpha_texture;
        match m.alpha_mode {
            AlphaMode::Opaque => Coverage::Solid,
            // A constant alpha at or above the cut-off keeps all of the surface.
            AlphaMode::Mask { cutoff } if texture.is_none() && m.alpha >= cutoff => Coverage::Solid,
            AlphaMode::Mask { cutoff } => Coverage::Mask { factor: m.alpha, texture, cutoff },
            AlphaMode::Blend if texture.is_none() && m.alpha >= 1.0 => Coverage::Solid,
            AlphaMode::Blend => Coverage::Blend { factor: m.alpha, texture },
        }
    }

    /// The coverage at `uv`: factor × the texture's alpha (1 for a solid surface).
    #[inline]
    fn alpha(&self, textures: &[Texture], uv: Vec2) -> f32 {
        let (factor, texture) = match *self {
            Coverage::Solid => return 1.0,
            Coverage::Mask { factor, texture, .. } | Coverage::Blend { factor, texture } => (factor, texture),
        };
        texture.map_or(factor, |t| factor * textures[t].sample_alpha(uv))
    }

    /// Whether the surface is absent at `uv`: cut away by a mask, or of coverage 0. Cycles' bake
    /// of such a point is 0 (nothing there to light), and so is a lightmap's.
    pub fn absent(&self, textures: &[Texture], uv: Vec2) -> bool {
        match *self {
            Coverage::Solid => false,
            Coverage::Mask { cutoff, .. } => self.alpha(textures, uv) < cutoff,
            Coverage::Blend { .. } => self.alpha(textures, uv) <= 0.0,
        }
    }

    /// Whether light passes the surface at texture coordinates `uv`; `u` in [0, 1) decides a
    /// partial coverage (the same `u` gives the same answer).
    #[inline]
    pub fn passes(&self, textures: &[Texture], uv: Vec2, u: f32) -> bool {
        match *self {
            Coverage::Solid => false,
            Coverage::Mask { cutoff, .. } => self.alpha(textures, uv) < cutoff,
            Coverage::Blend { .. } => u >= self.alpha(textures, uv),
        }
    }
}

/// Reflectance split of a surface point for one incident direction.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Lobes {
    /// Lambertian albedo.
    pub diffuse: Vec3,
    /// Mirror reflectance.
    pub mirror: Vec3,
    /// Refraction transmittance.
    pub transmit: Vec3,
    /// Reflectance of the rough specular layer's GGX lobe (white; sampled by [`GlossyLayer::sample`]).
    pub glossy: Vec3,
}

/// Unpolarised Fresnel reflectance of a dielectric; `cos_i` > 0 on the side the light comes
/// from, `eta` = n_outside / n_inside when entering. Returns 1 at total internal reflection.
pub fn fresnel_dielectric(cos_i: f32, eta: f32) -> f32 {
    let cos_i = cos_i.clamp(0.0, 1.0);
    let sin_t2 = eta * eta * (1.0 - cos_i * cos_i);
    if sin_t2 >= 1.0 {
        return 1.0;
    }
    let cos_t = (1.0 - sin_t2).sqrt();
    let rs = (eta * cos_i - cos_t) / (eta * cos_i + cos_t);
    let rp = (cos_i - eta * cos_t) / (cos_i + eta * cos_t);
    0.5 * (rs * rs + rp * rp)
}

/// Schlick's approximation with a colour `f0`, the metal Fresnel of Blender's Principled BSDF
/// with a white specular tint.
pub fn fresnel_schlick(f0: Vec3, cos_i: f32) -> Vec3 {
    let m = (1.0 - cos_i.clamp(0.0, 1.0)).powi(5);
    f0 + (Vec3::ONE - f0) * m
}

/// Refracts `wi` (pointing away from the surface, on the side of `n`) through a surface with
/// relative index `eta` = n_i / n_t; `None` at total internal reflection.
pub fn refract(wi: Vec3, n: Vec3, eta: f32) -> Option<Vec3> {
    let cos_i = wi.dot(n);
    let sin_t2 = eta * eta * (1.0 - cos_i * cos_i).max(0.0);
    if sin_t2 >= 1.0 {
        return None;
    }
    let cos_t = (1.0 - sin_t2).sqrt();
    Some((-wi * eta + n * (eta * cos_i - cos_t)).normalize())
}

pub fn reflect(wi: Vec3, n: Vec3) -> Vec3 {
    n * (2.0 * wi.dot(n)) - wi
}

impl MaterialModel {
    /// Reduces `m`; approximations made are reported as warnings naming the material.
    pub fn from_material(m: &Material, warnings: &mut Vec<String>) -> Self {
        let metallic = ScalarInput::of(m.metallic, m.metallic_texture.as_ref(), 0.0, 1.0);
        let roughness = ScalarInput::of(m.roughness, m.roughness_texture.as_ref(), 0.0, 1.0);
        let transmission = m.transmission.clamp(0.0, 1.0);
        let specular = m.specular.clamp(0.0, 1.0);
        let ior = m.ior.max(1.0 + 1e-4);
        if transmission > 0.0 && metallic.min < 1.0 && roughness.max > SMOOTH_ROUGHNESS {
            let rough = if roughness.min < roughness.max { format!("{:.2}–{:.2}", roughness.min, roughness.max) } else { format!("{:.2}", roughness.max) };
            warnings.push(format!("material '{}': rough glass (roughness {rough}) is approximated as smooth glass", m.name));
        }
        let has_base = metallic.min < 1.0 && transmission < 1.0;
        let layer = if !(has_base && roughness.max > SMOOTH_ROUGHNESS) {
            None
        } else if roughness.min < roughness.max {
            GlossyLayer::shared(m.specular, m.ior)
        } else {
            GlossyLayer::new(m.specular, m.ior, roughness.max, roughness.max).map(Arc::new)
        };
        Self {
            name: m.name.clone(),
            base_color: m.base_color.min(Vec3::ONE),
            texture: m.base_color_texture,
            metallic,
            roughness,
            transmission,
            ior,
            specular,
            layer,
            emission: m.emission,
            coverage: Coverage::of(m),
            normal_map: m.normal_texture,
        }
    }

    /// The material at a hit with texture coordinates `uv` and (textured) base colour `color`.
    #[inline]
    pub fn surface(&self, uv: Vec2, color: Vec3) -> Surface<'_> {
        let (metal, roughness) = self.metallic.pair_at(&self.roughness, uv);
        let smooth = roughness <= SMOOTH_ROUGHNESS;
        let glass = (1.0 - metal) * self.transmission;
        let base = (1.0 - metal) * (1.0 - self.transmission);
        let coat = if smooth && base > 0.0 { self.specular } else { 0.0 };
        let glossy = if smooth {
            None
        } else {
            let layer = self.layer.as_deref().filter(|_| base > 0.0).map(|l| (l, base));
            GlossyLobe::new(roughness, layer, Some((color, metal)))
        };
        Surface { metal, glass, base, coat, smooth, ior: self.ior, color, glossy }
    }

    pub fn color(&self, scene_textures: &[Texture], uv: Vec2) -> Vec3 {
        match self.texture {
            Some(t) => self.base_color * scene_textures[t].sample(uv),
            None => self.base_color,
        }
    }

    /// Whether any lobe is a perfect mirror or glass somewhere: the scene then needs a caustic
    /// map.
    pub fn is_specular(&self) -> bool {
        let can_be_smooth = self.roughness.min <= SMOOTH_ROUGHNESS;
        (self.metallic.max > 0.0 && can_be_smooth && self.base_color.max_element() > 0.0)
            || (self.transmission > 0.0 && self.metallic.min < 1.0)
            || (can_be_smooth && self.has_base() && self.specular > 0.0)
    }

    /// Whether a surface of this material has anything diffuse to light (else: no lightmap).
    pub fn is_diffuse(&self) -> bool {
        let rough_metal = self.metallic.max > 0.0 && self.roughness.max > SMOOTH_ROUGHNESS;
        (self.has_base() || rough_metal) && self.base_color.max_element() > 0.0
    }

    /// Whether some point of the surface has a dielectric base (it is not all metal or glass).
    fn has_base(&self) -> bool {
        self.metallic.min < 1.0 && self.transmission < 1.0
    }

    pub fn is_emissive(&self) -> bool {
        self.emission.max_element() > 0.0
    }
}

impl Surface<'_> {
    /// The reflectances for light arriving at angle `cos_i` (> 0) on the outside (`entering`)
    /// or inside of the surface.
    pub fn lobes(&self, cos_i: f32, entering: bool) -> Lobes {
        let mut l = Lobes::default();
        let color = self.color;
        if self.metal > 0.0 {
            if self.smooth {
                l.mirror += fresnel_schlick(color, cos_i) * self.metal;
            } else if let Some(g) = &self.glossy {
                l.glossy += g.metal_albedo(cos_i);
                l.diffuse += g.multiple_scattering(cos_i);
            }
        }
        if self.glass > 0.0 {
            let eta = if entering { 1.0 / self.ior } else { self.ior };
            let f = fresnel_dielectric(cos_i, eta);
            l.mirror += Vec3::splat(f * self.glass);
            l.transmit += color * ((1.0 - f) * self.glass);
        }
        if self.base > 0.0 {
            let f = if self.coat > 0.0 { self.coat * fresnel_dielectric(cos_i, 1.0 / self.ior) } else { 0.0 };
            let g = self.glossy.as_ref().map_or(0.0, |g| g.layer_albedo(cos_i));
            l.mirror += Vec3::splat(f * self.base);
            l.glossy += Vec3::splat(g * self.base);
            l.diffuse += color * ((1.0 - f) * (1.0 - g) * self.base);
        }
        l
    }
}

/// The scene's materials reduced, with the warnings of the reduction.
pub fn reduce_materials(scene: &Scene, warnings: &mut Vec<String>) -> Vec<MaterialModel> {
    scene.materials.iter().map(|m| MaterialModel::from_material(m, warnings)).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fresnel_limits() {
        // Normal incidence: ((n-1)/(n+1))^2.
        let f0 = fresnel_dielectric(1.0, 1.0 / 1.5);
        assert!((f0 - 0.04).abs() < 1e-6);
        assert!((fresnel_dielectric(0.0, 1.0 / 1.5) - 1.0).abs() < 1e-6);
        // Total internal reflection from inside past the critical angle.
        assert_eq!(fresnel_dielectric(0.3, 1.5), 1.0);
        assert!((fresnel_schlick(Vec3::splat(0.9), 1.0) - Vec3::splat(0.9)).length() < 1e-6);
    }

    #[test]
    fn refraction_obeys_snell() {
        let n = Vec3::Z;
        let wi = Vec3::new(0.6, 0.0, 0.8);
        let t = refract(wi, n, 1.0 / 1.5).unwrap();
        let sin_i = 0.6;
        let sin_t = (t.x * t.x + t.y * t.y).sqrt();
        assert!((sin_i - 1.5 * sin_t).abs() < 1e-5);
        assert!(t.z < 0.0);
        assert!(refract(Vec3::new(0.9, 0.0, 0.4359), n, 1.5).is_none());
    }

    #[test]
    fn a_rough_dielectrics_specular_layer_reflects_its_ggx_albedo_over_the_base() {
        // Nearly smooth, the layer's albedo is the Fresnel reflectance at the incident angle.
        let near_mirror = GlossyLayer::new(1.0, 1.5, 0.02, 0.02).unwrap();
        for cos in [0.96875f32, 0.53125, 0.21875] {
            let want = fresnel_dielectric(cos, 1.0 / 1.5);
            assert!((near_mirror.albedo(0.02, cos) - want).abs() < 0.01 * want + 2e-3, "{cos}: {} against {want}", near_mirror.albedo(0.02, cos));
        }
        // Rough, it is lower at normal incidence (masking), rises towards grazing and falls
        // with roughness; weight 0 (Specular IOR Level 0) is no layer at all.
        let (a, b) = (GlossyLayer::new(1.0, 1.45, 0.5, 0.5).unwrap(), GlossyLayer::new(1.0, 1.45, 0.9, 0.9).unwrap());
        assert!(a.albedo(0.5, 1.0) < 0.034 && a.albedo(0.5, 1.0) > 0.02 && a.albedo(0.5, 0.25) > 2.0 * a.albedo(0.5, 1.0), "{a:?}");
        assert!(b.albedo(0.9, 1.0) < a.albedo(0.5, 1.0) && b.albedo(0.9, 0.25) < a.albedo(0.5, 0.25));
        assert!(GlossyLayer::new(0.0, 1.5, 0.7, 0.7).is_none());
        // The base gets what the layer does not reflect.
        let rough = Material { base_color: Vec3::splat(0.3), roughness: 0.7, specular: 1.0, ior: 1.45, ..Default::default() };
        let model = MaterialModel::from_material(&rough, &mut vec![]);
        let g = GlossyLayer::new(1.0, 1.45, 0.7, 0.7).unwrap();
        let surface = model.surface(Vec2::ZERO, Vec3::splat(0.3));
        for cos in [0.1f32, 0.5, 1.0] {
            let l = surface.lobes(cos, true);
            assert!((l.glossy.x - g.albedo(0.7, cos)).abs() < 1e-6 && (l.diffuse.x - 0.3 * (1.0 - g.albedo(0.7, cos))).abs() < 1e-6, "{l:?}");
        }
        // Its samples leave near the mirror direction at low roughness, and their weights
        // average to the albedo (the rule the table used, here with random points).
        let lobe = GlossyLobe::new(0.5, Some((&a, 1.0)), None).unwrap();
        let wo = Vec3::new(0.6, 0.0, 0.8);
        let mut rng = crate::sampling::Rng::new(5, 0);
        let (mut sum, mut near) = (0.0, 0);
        for _ in 0..20_000 {
            if let Some((wi, w)) = lobe.sample(wo, Vec3::Z, rng.next_2d()) {
                sum += w.x;
                near += (wi.dot(Vec3::new(-0.6, 0.0, 0.8)) > 0.9) as u32;
            }
        }
        assert!((sum / 20_000.0 - a.albedo(0.5, 0.8)).abs() < 0.03 * a.albedo(0.5, 0.8), "{} against {}", sum / 20_000.0, a.albedo(0.5, 0.8));
        assert!(near > 10_000, "{near} of 20 000 within 26° of the mirror direction");
        // Drawn from the visible normals, no sample weighs more than 1 (F·G₂/G₁), not even
        // for light arriving at 89.9°, where drawing by D(h)·cos θ_h gave up to 150 times
        // the mean.
        let lobe = GlossyLobe::new(0.9, Some((&b, 1.0)), None).unwrap();
        for cos in [0.002f32, 0.03, 0.5] {
            let wo = Vec3::new((1.0 - cos * cos).sqrt(), 0.0, cos);
            let (mut sum, mut most) = (0.0f32, 0.0f32);
            for _ in 0..20_000 {
                let w = lobe.sample(wo, Vec3::Z, rng.next_2d()).map_or(0.0, |(_, w)| w.x);
                (sum, most) = (sum + w, most.max(w));
            }
            assert!(most <= 1.0 && most < 12.0 * sum / 20_000.0, "at cos {cos}: largest {most}, mean {}", sum / 20_000.0);
        }
    }

    #[test]
    fn lobes_conserve_energy_and_split_by_weight() {
        let m = Material { name: "m".into(), base_color: Vec3::splat(0.8), metallic: 0.3, transmission: 0.5, roughness: 0.0, specular: 0.5, ior: 1.5, ..Default::default() };
        let rough = Material { roughness: 0.6, transmission: 0.0, ..m.clone() };
        for m in [m, rough] {
            let model = MaterialModel::from_material(&m, &mut vec![]);
            let surface = model.surface(Vec2::ZERO, Vec3::ONE);
            for cos in [0.05f32, 0.3, 0.7, 1.0] {
                for entering in [true, false] {
                    let l = surface.lobes(cos, entering);
                    let total = l.diffuse + l.mirror + l.transmit + l.glossy;
                    assert!(total.max_element() <= 1.0 + 1e-5, "{cos} {entering} {total:?}");
                }
            }
            assert!(model.is_diffuse());
        }
        let smooth = MaterialModel::from_material(&Material { metallic: 0.3, transmission: 0.5, roughness: 0.0, specular: 0.5, ..Default::default() }, &mut vec![]);
        assert!(smooth.is_specular());
        let diffuse = MaterialModel::from_material(&Material::default(), &mut vec![]);
        assert!(!diffuse.is_specular() && diffuse.is_diffuse());
        let black = MaterialModel::from_material(&Material { base_color: Vec3::ZERO, ..Default::default() }, &mut vec![]);
        assert!(!black.is_diffuse());
    }

    /// A material whose metallic-roughness texture is a smooth metal on its left half and a
    /// rough dielectric on its right half, as glTF's importer makes it.
    fn half_metal() -> MaterialModel {
        let (w, h) = (8u32, 2u32);
        let left = |i: usize| (i % w as usize) < 4;
        let roughness: Vec<f32> = (0..(w * h) as usize).map(|i| if left(i) { 0.05 } else { 0.8 }).collect();
        let metallic: Vec<f32> = (0..(w * h) as usize).map(|i| if left(i) { 1.0 } else { 0.0 }).collect();
        // One map of two channels, as the glTF importer makes it.
        let [(r_mean, r_map), (m_mean, m_map)] = TexturedScalar::summarise_channels("mr", [1.0, 1.0], w, h, [&roughness, &metallic]).unwrap();
        assert!(Arc::ptr_eq(&r_map.map, &m_map.map) && (r_map.channel, m_map.channel) == (0, 1));
        // Read alone, a channel gives what it gives read with the other.
        let (_, one) = TexturedScalar::summarise("r", 1.0, w, h, &roughness).unwrap();
        for uv in [Vec2::new(0.1, 0.3), Vec2::new(0.5, 0.5), Vec2::new(0.93, 0.8)] {
            assert!((one.map.sample(uv, 0) - r_map.map.sample(uv, 0)).abs() < 1e-6);
        }
        let m = Material { base_color: Vec3::splat(0.9), roughness: r_mean, metallic: m_mean, specular: 1.0, roughness_texture: Some(r_map), metallic_texture: Some(m_map), ..Default::default() };
        MaterialModel::from_material(&m, &mut vec![])
    }

    #[test]
    fn a_metallic_roughness_texture_is_read_at_each_hit() {
        let model = half_metal();
        assert!(model.is_specular() && model.is_diffuse());
        let color = Vec3::splat(0.9);
        // The left half's texel centres: a mirror of the base colour, nothing diffuse.
        let mirror = model.surface(Vec2::new(0.25, 0.5), color);
        assert!(mirror.glossy.is_none());
        let l = mirror.lobes(1.0, true);
        assert!((l.mirror - color).abs().max_element() < 1e-3 && l.diffuse.max_element() < 1e-3, "{l:?}");
        // The right half's: a rough layer over a diffuse base of nearly all the colour.
        let rough = model.surface(Vec2::new(0.75, 0.5), color);
        let l = rough.lobes(1.0, true);
        let layer = GlossyLayer::new(1.0, 1.45, 0.8, 0.8).unwrap();
        assert!(rough.glossy.is_some() && l.mirror == Vec3::ZERO, "{l:?}");
        assert!((l.glossy.x - layer.albedo(0.8, 1.0)).abs() < 1e-3 && (l.diffuse.x - 0.9 * (1.0 - layer.albedo(0.8, 1.0))).abs() < 2e-3, "{l:?}");
        // Halfway between (the edge's bilinear mix): rough, half metal.
        let mid = model.surface(Vec2::new(0.5, 0.5), color);
        assert!((mid.metal - 0.5).abs() < 1e-3 && mid.glossy.is_some());
    }

    #[test]
    fn rough_metal_is_a_glossy_lobe_that_keeps_its_light() {
        let m = Material { base_color: Vec3::new(0.9, 0.7, 0.4), metallic: 1.0, roughness: 0.5, ..Default::default() };
        let mut warnings = vec![];
        let model = MaterialModel::from_material(&m, &mut warnings);
        assert!(warnings.is_empty() && model.is_diffuse() && !model.is_specular(), "{warnings:?}");
        let surface = model.surface(Vec2::ZERO, m.base_color);
        for cos in [0.1f32, 0.5, 1.0] {
            let l = surface.lobes(cos, true);
            // Most of it is the lobe; with the multiple-scattering share it reflects about
            // its colour, as Cycles' multiple-scattering GGX does.
            assert!(l.glossy.x > 2.0 * l.diffuse.x, "{l:?}");
            let total = l.glossy + l.diffuse;
            assert!((total - m.base_color).abs().max_element() < 0.08 && total.max_element() <= 1.0, "at cos {cos}: {total}");
        }
    }
}
