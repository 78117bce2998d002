//! Ray-casting acceleration structures.

pub mod kdtree;

pub use kdtree::{KdTree, KdTreeParams, RayHit, BUNDLE_LANES};
