//! Ray-casting acceleration structures.

pub mod kdtree;
pub mod ray_count;

pub use kdtree::{KdTree, KdTreeParams, Occluder, RayHit, BUNDLE_LANES};
