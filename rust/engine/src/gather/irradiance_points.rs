//! Precomputed irradiance (Christensen 1999): irradiance estimated once, from the global
//! photon map, at every few stored photons, and kept with its position and normal in a tree of
//! its own. A final-gather ray's hit then reads radiance ρ/π·E from one nearest-point lookup
//! instead of a full k-nearest density estimate.

use crate::photon::estimate::{irradiance_within, Boundary, Estimate};
use crate::photon::map::{NearestHeap, PointTree, TreePoint};
use crate::photon::trace::TracedPhoton;
use crate::photon::PhotonMap;
use glam::{IVec3, Vec3};
use std::collections::HashMap;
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
/// Every stored photon has a precomputed point facing like it within this fraction of
/// `max_dist` (where the strided points leave a gap, the photon becomes one), so a lookup that
/// finds none within `max_dist` is a surface the photons did not reach, not a gap between
/// points. (Without this, a gather ray hitting such a gap fell back to a density estimate over
/// every photon within `max_dist`, and beside a sunlit floor that scans thousands of photons
/// facing the other way: 70 % of a Sponza bake.)
pub const COVERAGE_RADIUS: f32 = 0.5;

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

/// One traced photon in this many gets a precomputed point before the coverage pass.
fn stride(traced: usize, k: usize) -> usize {
    let points_wanted = (traced / PRECOMPUTE_EVERY).min((PRECOMPUTE_BUDGET / k.max(1)).max(5000)).max(1);
    traced.div_ceil(points_wanted).max(PRECOMPUTE_EVERY)
}

impl IrradianceMap {
    /// Precomputes irradiance at every [`PRECOMPUTE_EVERY`]-th traced photon (fewer when `est.k`
    /// is large, see [`PRECOMPUTE_BUDGET`]), then at the photons those points leave uncovered
    /// (see [`COVERAGE_RADIUS`]), each by the estimate `est` over the part of its disc inside
    /// the surface's `boundary`. Lookups search as far as `est.max_dist`.
    pub fn build(global: &PhotonMap, traced: &[TracedPhoton], est: &Estimate, boundary: &(dyn Boundary + Sync)) -> IrradianceMap {
        let max_dist = est.max_dist;
        let precompute = |sites: &[&TracedPhoton]| -> Vec<IrradiancePoint> {
            sites
                .par_iter()
                .map_init(NearestHeap::new, |heap, ph| {
                    let n = ph.normal();
                    let e = irradiance_within(global, ph.pos, n, est, heap, boundary).0;
                    let q = |x: f32| (x.clamp(-1.0, 1.0) * 32767.0).round() as i16;
                    IrradiancePoint { pos: ph.pos.to_array(), normal: [q(n.x), q(n.y), q(n.z)], axis: 3, e: e.to_array() }
                })
                .collect()
        };
        let strided: Vec<&TracedPhoton> = traced.iter().step_by(stride(traced.len(), est.k)).collect();
        let mut points = precompute(&strided);
        let first = IrradianceMap { tree: PointTree::build(points.clone()), max_dist };
        let uncovered = first.uncovered(traced, COVERAGE_RADIUS * max_dist, points.len());
        if uncovered.is_empty() {
            return first;
        }
        drop(first);
        points.extend(precompute(&uncovered));
        IrradianceMap { tree: PointTree::build(points), max_dist }
    }

    /// Photons with no precomputed point within `radius` facing like them, thinned so that
    /// none of those returned has another within `radius` facing like it either (greedily, in
    /// photon order, so the choice is the same on any thread count); at most `limit` of them.
    fn uncovered<'t>(&self, traced: &'t [TracedPhoton], radius: f32, limit: usize) -> Vec<&'t TracedPhoton> {
        let lonely: Vec<&TracedPhoton> = traced
            .par_iter()
            .filter(|ph| {
                let n = ph.normal();
                !self.tree.any_within(ph.pos, radius, |ip| ip.normal().dot(n) >= NORMAL_AGREEMENT)
            })
            .collect();
        let cell_of = |p: Vec3| (p / radius).floor().as_ivec3();
        let mut grid: HashMap<IVec3, Vec<usize>> = HashMap::new();
        let mut chosen: Vec<&TracedPhoton> = Vec::new();
        for ph in lonely {
            if chosen.len() >= limit {
                break;
            }
            let (c, n) = (cell_of(ph.pos), ph.normal());
            let near = (-1..=1).flat_map(|x| (-1..=1).flat_map(move |y| (-1..=1).map(move |z| IVec3::new(x, y, z)))).any(|o| {
                grid.get(&(c + o)).is_some_and(|ids| {
                    ids.iter().any(|&i| chosen[i].pos.distance_squared(ph.pos) < radius * radius && chosen[i].normal().dot(n) >= NORMAL_AGREEMENT)
                })
            });
            if !near {
                grid.entry(c).or_default().push(chosen.len());
                chosen.push(ph);
            }
        }
        chosen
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::photon::estimate::{KindMask, Unbounded};
    use crate::photon::PathKind;
    use crate::sampling::Rng;

    /// A sunlit floor (z = 0, 40 000 photons on 2×2 m) meeting a dim wall (x = 0, facing +x,
    /// 300 photons on 2×1 m): the strided points leave the wall with gaps.
    fn floor_and_wall() -> Vec<TracedPhoton> {
        let mut rng = Rng::new(7, 0);
        let mut traced = Vec::new();
        for i in 0..40_300 {
            let (u, v) = (rng.next_f32(), rng.next_f32());
            traced.push(if i % 134 == 133 {
                TracedPhoton::new(Vec3::new(0.0, 2.0 * u, v), Vec3::splat(1e-3), Vec3::X, 0, PathKind::Indirect)
            } else {
                TracedPhoton::new(Vec3::new(2.0 * u, 2.0 * v, 0.0), Vec3::splat(1e-4), Vec3::Z, 0, PathKind::Indirect)
            });
        }
        traced
    }

    #[test]
    fn every_photon_has_a_point_facing_like_it_within_the_coverage_radius() {
        let traced = floor_and_wall();
        let global = PhotonMap::build(traced.iter().map(|t| t.to_photon()).collect());
        let est = Estimate { k: 80, max_dist: 0.3, kinds: KindMask::ALL, cone_filter: false };
        let map = IrradianceMap::build(&global, &traced, &est, &Unbounded);
        let radius = COVERAGE_RADIUS * est.max_dist;
        let points = map.tree.photons();
        let strided = traced.len().div_ceil(stride(traced.len(), est.k));
        assert!(points.len() > strided, "{} points: no coverage points were added to {strided}", points.len());
        // Brute force over every photon and every point.
        for ph in &traced {
            let covered = points.iter().any(|ip| {
                Vec3::from_array(ip.pos).distance(ph.pos) <= radius * 1.0001 && ip.normal().dot(ph.normal()) >= NORMAL_AGREEMENT
            });
            assert!(covered, "photon at {:?} facing {:?} has no point within {radius} m", ph.pos, ph.normal());
        }
        // The wall reads the wall's light, not the floor's; the floor's underside reads none.
        let mut heap = NearestHeap::new();
        let wall = map.lookup(Vec3::new(0.0, 1.0, 0.5), Vec3::X, &mut heap).expect("a point on the wall");
        let floor = map.lookup(Vec3::new(1.0, 1.0, 0.0), Vec3::Z, &mut heap).expect("a point on the floor");
        assert!(wall.x > 0.0 && wall.x < 0.5 * floor.x, "wall {wall}, floor {floor}");
        assert!(map.lookup(Vec3::new(1.0, 1.0, 0.0), Vec3::NEG_Z, &mut heap).is_none());
    }
}
