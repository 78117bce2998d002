//! Precomputed irradiance (Christensen 1999): irradiance estimated once, from the global
//! photon map, at every few stored photons, and kept with its position and normal in a tree of
//! its own. A final-gather ray's hit then reads radiance ρ/π·E from one nearest-point lookup
//! instead of a full k-nearest density estimate.

use crate::photon::estimate::{irradiance_within, Boundary, Estimate};
use crate::photon::map::{NearestHeap, PointTree, TreePoint};
use crate::photon::trace::TracedPhoton;
use crate::photon::PhotonMap;
use glam::Vec3;
use rayon::prelude::*;

/// Precompute at one stored photon in this many (Christensen used 4; with 80 photons per
/// estimate the estimates overlap so much that 16 loses nothing measurable and costs a quarter)...
pub const PRECOMPUTE_EVERY: usize = 16;
/// ...within a budget of photons visited by all the estimates together: with many nearest
/// photons per estimate (the thesis used 5000) each estimate is smooth and wide, so fewer of
/// them are needed.
pub const PRECOMPUTE_BUDGET: usize = 40_000_000;
/// A precomputed point serves a hit only if their normals agree this well (cos 37°).
pub const NORMAL_AGREEMENT: f32 = 0.8;

#[derive(Clone, Copy, Debug)]
pub struct IrradiancePoint {
    pos: [f32; 3],
    normal: [i16; 3],
    axis: u8,
    e: [f32; 3],
}

impl TreePoint for IrradiancePoint {
    #[inline]
    fn pos(&self) -> [f32; 3] {
        self.pos
    }
    #[inline]
    fn axis(&self) -> usize {
        self.axis as usize
    }
    fn set_axis(&mut self, axis: usize) {
        self.axis = axis as u8;
    }
}

impl IrradiancePoint {
    fn normal(&self) -> Vec3 {
        Vec3::new(self.normal[0] as f32, self.normal[1] as f32, self.normal[2] as f32) / 32767.0
    }
}

pub struct IrradianceMap {
    tree: PointTree<IrradiancePoint>,
    /// Largest distance a lookup searches, metres.
    pub max_dist: f32,
}

impl IrradianceMap {
    /// Precomputes irradiance at every [`PRECOMPUTE_EVERY`]-th traced photon (fewer when `est.k`
    /// is large, see [`PRECOMPUTE_BUDGET`]) by the estimate `est`, each over the part of its disc
    /// inside the surface's `boundary`. Lookups search as far as `est.max_dist`.
    pub fn build(global: &PhotonMap, traced: &[TracedPhoton], est: &Estimate, boundary: &(dyn Boundary + Sync)) -> IrradianceMap {
        let (k, max_dist) = (est.k, est.max_dist);
        let points_wanted = (traced.len() / PRECOMPUTE_EVERY).min((PRECOMPUTE_BUDGET / k.max(1)).max(5000)).max(1);
        let stride = traced.len().div_ceil(points_wanted).max(PRECOMPUTE_EVERY);
        let points: Vec<IrradiancePoint> = traced
            .par_iter()
            .step_by(stride)
            .map_init(NearestHeap::new, |heap, ph| {
                let n = ph.normal();
                let e = irradiance_within(global, ph.pos, n, est, heap, boundary).0;
                let q = |x: f32| (x.clamp(-1.0, 1.0) * 32767.0).round() as i16;
                IrradiancePoint { pos: ph.pos.to_array(), normal: [q(n.x), q(n.y), q(n.z)], axis: 3, e: e.to_array() }
            })
            .collect();
        IrradianceMap { tree: PointTree::build(points), max_dist }
    }

    pub fn len(&self) -> usize {
        self.tree.len()
    }

    pub fn is_empty(&self) -> bool {
        self.tree.is_empty()
    }

    /// Irradiance at the nearest precomputed point facing like `n`, if one lies within
    /// `max_dist`.
    pub fn lookup(&self, p: Vec3, n: Vec3, heap: &mut NearestHeap) -> Option<Vec3> {
        if self.tree.is_empty() {
            return None;
        }
        self.tree.knn(p, 1, self.max_dist, heap, |ip, _, d2| if ip.normal().dot(n) >= NORMAL_AGREEMENT { Some(d2) } else { None });
        heap.items().first().map(|&(_, i)| Vec3::from_array(self.tree.photons()[i as usize].e))
    }
}
