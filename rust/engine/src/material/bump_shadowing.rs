//! The light a normal-mapped diffuse surface loses at grazing angles, as Cycles models it.
//!
//! A normal map tilts a point's normal towards light that grazes the smooth surface, and a
//! cosine taken about the tilted normal then lights it far more than the surface's own slope
//! allows (Sponza's pot, whose side the sun grazes at 86°: 4.8× the light without the map).
//! Cycles multiplies a diffuse closure's light by the shadowing of a microsurface as rough as
//! the tilt (Conty Estevez, Lecocq and Stein 2019, "A Microfacet-Based Shadowing Function to
//! Solve the Bump Terminator Problem", Ray Tracing Gems ch. 12): Smith's GGX G1 at the smooth
//! normal's cosine, with α² = tan²(tilt)/8. Measured on the pot's grazed texels, Cycles' light
//! with the map over its light without it is 1.93–4.35×; this term gives 1.94–4.35× where the
//! plain tilted cosine gives 2.05–24.5×.

use glam::Vec3;

/// The factor that light from direction `wi` (unit, towards the light) is multiplied by at a
/// diffuse point whose smooth shading normal is `smooth` and whose normal map turns it to
/// `mapped` (both unit). 1 without a tilt; 0 where the two normals put `wi` on different sides.
#[inline]
pub fn bump_shadowing(smooth: Vec3, mapped: Vec3, wi: Vec3) -> f32 {
    let cos_tilt = smooth.dot(mapped);
    if cos_tilt >= 1.0 {
        return 1.0;
    }
    let cos_in = smooth.dot(wi);
    if cos_in * cos_tilt * mapped.dot(wi) <= 0.0 {
        return 0.0;
    }
    let cos_tilt2 = cos_tilt * cos_tilt;
    let alpha2 = (0.125 * (1.0 - cos_tilt2) / cos_tilt2).min(1.0);
    let cos_in2 = cos_in * cos_in;
    let tan_in2 = (1.0 - cos_in2).max(0.0) / cos_in2;
    2.0 / (1.0 + (1.0 + alpha2 * tan_in2).sqrt())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Against the closed form at a few tilts and incidences, and its limits.
    #[test]
    fn the_term_is_smiths_g1_of_the_tilt() {
        let smooth = Vec3::Z;
        let tilted = |deg: f32| Vec3::new(deg.to_radians().sin(), 0.0, deg.to_radians().cos());
        assert_eq!(bump_shadowing(smooth, smooth, tilted(89.0)), 1.0, "no tilt, no loss");
        // A 30° tilt: α² = tan²30°/8 = 1/24; light at 80° from the smooth normal: tan² = 32.16.
        let want = 2.0 / (1.0 + (1.0 + 32.16_f32 / 24.0).sqrt());
        assert!((bump_shadowing(smooth, tilted(30.0), tilted(80.0)) - want).abs() < 1e-3);
        // Overhead light loses nothing to any tilt; grazing light loses more the larger the tilt.
        assert!((bump_shadowing(smooth, tilted(40.0), Vec3::Z) - 1.0).abs() < 1e-6);
        let (small, large) = (bump_shadowing(smooth, tilted(10.0), tilted(85.0)), bump_shadowing(smooth, tilted(40.0), tilted(85.0)));
        assert!(large < small && small < 1.0, "{small} {large}");
        // Light below the smooth surface that the map turns the point towards brings nothing.
        assert_eq!(bump_shadowing(smooth, tilted(30.0), tilted(95.0)), 0.0);
    }
}
