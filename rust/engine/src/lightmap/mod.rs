//! Lightmaps from planning to sample points: which image every object's texels go to and how
//! big it is ([`maps`], with [`unwrap`] and [`charts`] for meshes without lightmap UVs,
//! [`layout`] and [`drop`] for sizes and placement, [`atlas`] for pages), texels to surface sample points
//! ([`raster`]), the leak guard that moves sample points out of nearby geometry ([`leak`]),
//! dilation into the gutter ([`dilate`]) and seam stitching ([`seams`]).

pub mod atlas;
pub mod charts;
pub mod denoise;
pub mod dilate;
pub mod drop;
pub mod layout;
pub mod leak;
pub mod maps;
pub mod raster;
pub mod seams;
pub mod unwrap;
mod xatlas_ffi;

pub use raster::{LightmapLayout, ObjectLayout, SamplePoint, Texel};
