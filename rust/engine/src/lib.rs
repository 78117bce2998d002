//! photonbake: photon-mapped lightmaps and caustic maps for glTF and Blender scenes.
//!
//! The stages, in the order a bake runs them: [`scene`] (model, validation, glTF import),
//! [`accel`] (the SAH kd-tree for rays), [`photon`] (tracing and photon maps), [`lightmap`]
//! (texels to surface samples), [`gather`] (direct light, final gather, irradiance cache),
//! [`output`] (EXR, report, preview). [`bake`] runs them; [`settings`] holds the parameters.

pub mod accel;
pub mod geometry;
pub mod sampling;
pub mod srgb;
#[doc(hidden)]
pub mod testing;
pub mod warnings;
pub mod error;
pub mod scene;

pub use error::{Error, Result};
pub mod material;
pub mod render_scene;
pub mod lights;
#[cfg(test)]
mod chi2;
pub mod photon;
pub mod pool;
pub mod progress;
pub mod lightmap;
pub mod settings;
pub mod bake;
pub mod gather;

pub use bake::{bake, BakeOutput, BakedObject, LightmapImage, Report};
pub use settings::BakeSettings;
pub mod output;
pub mod compare;
pub mod memory;
