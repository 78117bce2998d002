//! Photometric glTF units back to Blender's radiometric ones, exactly inverting what Blender's
//! own exporter writes (`io_scene_gltf2/blender/exp/lights.py`, lighting mode "Standard"):
//! point and spot lights `cd = W / (4π) · 683`, suns `lux = W/m² · 683`, and spot cones
//! `outer = spot_size / 2`, `inner = outer · (1 − blend)`.

use std::f32::consts::PI;

/// Luminous efficacy Blender's exporter assumes, lm/W.
pub const LUMENS_PER_WATT: f32 = 683.0;

/// Point or spot light power in W from a `KHR_lights_punctual` intensity in candela.
pub fn punctual_watts(candela: f32) -> f32 {
    candela * 4.0 * PI / LUMENS_PER_WATT
}

/// Sun strength in W/m² from a directional light's illuminance in lux.
pub fn sun_irradiance(lux: f32) -> f32 {
    lux / LUMENS_PER_WATT
}

/// Blender's `(spot_size, spot_blend)` from glTF cone angles in radians.
pub fn spot_from_cones(inner: f32, outer: f32) -> (f32, f32) {
    let outer = outer.clamp(1e-6, PI / 2.0);
    let blend = if outer > 0.0 { (1.0 - inner / outer).clamp(0.0, 1.0) } else { 0.0 };
    (2.0 * outer, blend)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inverts_blenders_exporter() {
        // Values read from the reference .glb files: a 100 W point light and a 4 W/m² sun.
        assert!((punctual_watts(5435.141306588225) - 100.0).abs() < 1e-3);
        assert!((sun_irradiance(2732.0) - 4.0).abs() < 1e-6);
        let (size, blend) = spot_from_cones(0.366519, 0.523599);
        assert!((size - 60f32.to_radians()).abs() < 1e-5);
        assert!((blend - 0.3).abs() < 1e-5);
    }
}
