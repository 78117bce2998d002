//! Lightmap texels to surface sample points ([`raster`]), the leak guard that moves sample
//! points out of nearby geometry ([`leak`]), and dilation into the gutter ([`dilate`]).

pub mod dilate;
pub mod leak;
pub mod raster;
pub mod unwrap;
mod xatlas_ffi;

pub use raster::{LightmapLayout, ObjectLayout, SamplePoint, Texel};
