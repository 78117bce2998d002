//! Density estimates from a photon map: irradiance E = ΣΦ / (π r²) over the k nearest photons
//! that arrived on the front of the surface, in a disc flattened along the normal so that
//! photons on a wall meeting the floor do not count for the floor; and Jensen's cone filter
//! for caustics, which sharpens their edges.

use super::map::{NearestHeap, PhotonMap};
use super::photon::{PathKind, Photon};
use glam::Vec3;
use std::f32::consts::PI;

/// How strongly the search sphere is flattened into a disc: distance along the normal counts
/// this many times.
pub const DISC_FLATTENING: f32 = 2.0;

/// Cone filter constant k ≥ 1 (Jensen 2001, eq. 7.9 and 7.10): weights 1 − d/(k r).
pub const CONE_K: f32 = 1.1;

/// Which photon kinds an estimate counts.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct KindMask(u8);

impl KindMask {
    pub const ALL: KindMask = KindMask(0b111);
    pub const INDIRECT: KindMask = KindMask(1 << PathKind::Indirect as u8);
    pub const CAUSTIC: KindMask = KindMask(1 << PathKind::Caustic as u8);
    #[inline]
    pub fn has(&self, k: PathKind) -> bool {
        self.0 & (1 << k as u8) != 0
    }
}

/// Parameters of one density estimate.
#[derive(Clone, Copy, Debug)]
pub struct Estimate {
    /// Photons to gather.
    pub k: usize,
    /// Largest search radius, metres.
    pub max_dist: f32,
    pub kinds: KindMask,
    /// Cone filter (caustics) instead of a box.
    pub cone_filter: bool,
}

/// Irradiance (W/m²) at `p` on a surface with unit normal `n`.
pub fn irradiance(map: &PhotonMap, p: Vec3, n: Vec3, est: &Estimate, heap: &mut NearestHeap) -> Vec3 {
    irradiance_and_radius(map, p, n, est, heap).0
}

/// [`irradiance`] and the radius (metres) of the disc it averaged over: the farthest of the
/// `k` photons, or `max_dist` when fewer (or none) were found; 0 for an empty map.
pub fn irradiance_and_radius(map: &PhotonMap, p: Vec3, n: Vec3, est: &Estimate, heap: &mut NearestHeap) -> (Vec3, f32) {
    if map.is_empty() || est.k == 0 {
        return (Vec3::ZERO, 0.0);
    }
    let flat = DISC_FLATTENING * DISC_FLATTENING - 1.0;
    let kinds = est.kinds;
    map.knn(p, est.k, est.max_dist, heap, |ph: &Photon, d: Vec3, d2: f32| {
        // Only photons of the wanted kinds, arriving from the front.
        if !kinds.has(ph.kind()) || ph.direction_unnormalized().dot(n) >= 0.0 {
            return None;
        }
        let dn = d.dot(n);
        Some(d2 + flat * dn * dn)
    });
    if heap.is_empty() {
        return (Vec3::ZERO, est.max_dist);
    }
    // Full heap: the disc reaches the farthest photon found; its radius is measured in space,
    // not in the flattened metric (which only decides which photons belong to this surface),
    // so curved surfaces are not underestimated. That farthest photon sits on the disc's edge
    // and is left out of the sum: (k−1)/(πr²) is the unbiased k-nearest density, k/(πr²)
    // overestimates by k/(k−1). Otherwise every photon within max_dist was found and the disc
    // searched is the whole max_dist disc.
    let photons = map.photons();
    let (r2, edge) = if heap.is_full() {
        let (mut r2, mut edge) = (0.0f32, u32::MAX);
        for &(_, i) in heap.items() {
            let d2 = (photons[i as usize].position() - p).length_squared();
            if d2 > r2 || edge == u32::MAX {
                r2 = r2.max(d2);
                edge = i;
            }
        }
        (r2, edge)
    } else {
        (est.max_dist * est.max_dist, u32::MAX)
    };
    if !(r2 > 0.0) {
        return (Vec3::ZERO, 0.0);
    }
    let mut sum = Vec3::ZERO;
    if est.cone_filter {
        // The cone filter's weight vanishes towards the edge; its normalisation already
        // accounts for the disc.
        let r = r2.sqrt();
        for &(_, i) in heap.items() {
            let d = (photons[i as usize].position() - p).length();
            let w = 1.0 - d / (CONE_K * r);
            sum += photons[i as usize].power() * w.max(0.0);
        }
        (sum / ((1.0 - 2.0 / (3.0 * CONE_K)) * PI * r2), r)
    } else {
        for &(_, i) in heap.items() {
            if i != edge {
                sum += photons[i as usize].power();
            }
        }
        (sum / (PI * r2), r2.sqrt())
    }
}
