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

#[cfg(test)]
mod tests;
