//! Every emitter in Cycles' units, with the two samplers each needs: light samples for direct
//! lighting at a surface point (stratified by the caller), and photon emission (flux
//! proportional to the emitter's power, optionally aimed at the specular objects for caustics).

mod emission;
mod emitter;
mod enclosure;
pub mod environment;
pub mod mesh_importance;
mod set;
mod spherical;

pub use emitter::{spot_attenuation, Emitter, EmitterKind, LightSample, PhotonRay, Target, MAX_ANALYTIC_TRIANGLES};
pub use enclosure::enclosure_warnings;
pub use set::LightSet;
pub use spherical::{polygon_irradiance, spherical_triangle_sample, MIN_SPHERICAL_TRIANGLE};

/// Rec. 709 luminance of a linear RGB colour: how lights and image pixels are weighed against
/// each other.
pub fn luminance(c: glam::Vec3) -> f32 {
    0.2126 * c.x + 0.7152 * c.y + 0.0722 * c.z
}

#[cfg(test)]
mod tests;
