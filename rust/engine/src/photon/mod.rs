//! Photon tracing and photon maps: photons leave every light in numbers proportional to its
//! power, bounce by Russian roulette, and are stored at diffuse hits in a global map and,
//! for light → specular → diffuse paths, a caustic map.

pub mod estimate;
pub mod guide;
pub mod map;
mod photon;
pub mod trace;

pub use map::{NearestHeap, PhotonMap, PointTree, TreePoint};
pub use photon::{PathKind, Photon, LIGHT_OVERFLOW};
