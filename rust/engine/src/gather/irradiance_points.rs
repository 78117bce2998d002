//! Precomputed irradiance (Christensen 1999): irradiance estimated once, from the global
//! photon map, at every few stored photons, and kept with its position and normal in a tree of
//! its own. A final-gather ray's hit then reads radiance ρ/π·E from one nearest-point lookup
//! instead of a full k-nearest density estimate.

use crate::geometry::Aabb;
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
/// `max_dist`, whose own disc holds the photon (where the strided points leave a gap, the
/// photon becomes one), so a lookup that finds none within `max_dist` is a surface the photons
/// did not reach, not a gap between points. (Without this, a gather ray hitting such a gap fell back to a density estimate over
/// every photon within `max_dist`, and beside a sunlit floor that scans thousands of photons
/// facing the other way: 70 % of a Sponza bake.)
pub const COVERAGE_RADIUS: f32 = 0.5;
/// Passes that add points for the photons no point's disc covers yet.
const COVERAGE_ROUNDS: usize = 3;

#[derive(Clone, Copy, Debug)]
pub struct IrradiancePoint {
    pos: [f32; 3],
    normal: [i16; 3],
    axis: u8,
    e: [f32; 3],
    /// Radius (metres) of the disc its estimate averaged over: it speaks for hits within it.
    radius: f32,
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
    /// Whether `p` lies within the disc this point's estimate averaged over.
    fn covers(&self, p: Vec3) -> bool {
        Vec3::from_array(self.pos).distance_squared(p) <= self.radius * self.radius
    }

    /// A box around the disc [`IrradiancePoint::covers`] tests, grown by a margin far above
    /// the rounding of that test, so that no point it covers falls outside.
    fn disc_bounds(&self) -> Aabb {
        let pos = Vec3::from_array(self.pos);
        let r = Vec3::splat(self.radius * (1.0 + 1e-4)) + pos.abs() * (8.0 * f32::EPSILON);
        Aabb::new(pos - r, pos + r)
    }

    fn normal(&self) -> Vec3 {
        Vec3::new(self.normal[0] as f32, self.normal[1] as f32, self.normal[2] as f32) / 32767.0
    }
}

/// The precomputed points, in one tree per [`NormalBin`] of the lookup's normal.
pub struct IrradianceMap {
    bins: [PointTree<IrradiancePoint>; NormalBin::COUNT],
    /// Per bin and point (in its tree's order), the squared radius around the point within
    /// which no other point of the bin can be nearer (just under half the distance to its
    /// nearest neighbour in the bin, 0 where another point shares its position): a lookup that
    /// falls there has its answer without a search.
    clear2: [Vec<f32>; NormalBin::COUNT],
    /// Per bin and range of its tree (heap order, [`PointTree::range_bounds`]), the box that
    /// the range's discs fill: a lookup outside it skips the range, which no point there
    /// could serve. (A third of Sponza's gather hits find no point, and without the boxes each
    /// of those searched every point within `max_dist`.)
    cover: [Vec<Aabb>; NormalBin::COUNT],
    /// Distinct precomputed points (a point may sit in several bins' trees).
    points: usize,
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
                    let (e, radius) = irradiance_within(global, ph.pos, n, est, heap, boundary);
                    let q = |x: f32| (x.clamp(-1.0, 1.0) * 32767.0).round() as i16;
                    IrradiancePoint { pos: ph.pos.to_array(), normal: [q(n.x), q(n.y), q(n.z)], axis: 3, e: e.to_array(), radius }
                })
                .collect()
        };
        let strided: Vec<&TracedPhoton> = traced.iter().step_by(stride(traced.len(), est.k)).collect();
        let mut points = precompute(&strided);
        // The coverage rounds add at most as many points as the strided ones, all rounds
        // together (the memory estimate counts twice the strided points).
        let mut budget = points.len();
        let mut map = IrradianceMap::from_points(&points, max_dist);
        // A new point's disc may be smaller than the spacing the thinning left, so the photons
        // between new points are looked at again.
        for _ in 0..COVERAGE_ROUNDS {
            let uncovered = map.uncovered(traced, COVERAGE_RADIUS * max_dist, budget);
            if uncovered.is_empty() {
                break;
            }
            budget -= uncovered.len();
            drop(map);
            points.extend(precompute(&uncovered));
            map = IrradianceMap::from_points(&points, max_dist);
        }
        map
    }

    /// Files each point in the tree of every normal bin holding a normal that accepts it.
    fn from_points(points: &[IrradiancePoint], max_dist: f32) -> IrradianceMap {
        let count = points.len();
        let bins = std::array::from_fn(|b| {
            let bin = NormalBin(b as u8);
            PointTree::build(points.iter().filter(|ip| bin.may_accept(ip.normal())).copied().collect())
        });
        let clear2 = std::array::from_fn(|b| clearances(&bins[b], max_dist));
        let cover = std::array::from_fn(|b| bins[b].range_bounds(IrradiancePoint::disc_bounds));
        IrradianceMap { bins, clear2, cover, points: count, max_dist }
    }

    /// The tree that holds every point a lookup whose normal lies in `bin` can accept.
    fn tree(&self, bin: NormalBin) -> &PointTree<IrradiancePoint> {
        &self.bins[bin.0 as usize]
    }

    /// Photons with no precomputed point within `radius` facing like them whose disc holds
    /// them, thinned so that none of those returned has another within `radius` facing like it
    /// either (greedily, in photon order, so the choice is the same on any thread count); at
    /// most `limit` of them.
    fn uncovered<'t>(&self, traced: &'t [TracedPhoton], radius: f32, limit: usize) -> Vec<&'t TracedPhoton> {
        let lonely: Vec<&TracedPhoton> = traced
            .par_iter()
            .filter(|ph| {
                let n = ph.normal();
                !self.tree(NormalBin::of(n)).any_within(ph.pos, radius, |ip| ip.normal().dot(n) >= NORMAL_AGREEMENT && ip.covers(ph.pos))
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
        self.points
    }

    pub fn is_empty(&self) -> bool {
        self.points == 0
    }

    /// Irradiance at the nearest precomputed point facing like `n` whose disc (the one its
    /// estimate averaged over) holds `p`, within `max_dist`. Past its disc a point's estimate
    /// says nothing of the hit: a gather ray that meets the floor under a pot found its nearest
    /// point out on the sunlit floor beside it, and read that light as if it lay under the pot
    /// (Sponza's pots read 1.9× Cycles). Every photon lies in some point's disc, so a hit that
    /// none holds has no photons near it: none reached it. `hint` carries the previous lookup's
    /// answer, which bounds this search from the start when it is near (neighbouring gather rays
    /// hit neighbouring points); the answer is the same except between points at exactly the
    /// same distance.
    pub fn lookup(&self, p: Vec3, n: Vec3, hint: &mut LookupHint) -> Option<Vec3> {
        let bin = NormalBin::of(n);
        let tree = self.tree(bin);
        let start = hint.0.filter(|h| h.0 == bin).map(|h| h.1);
        let accept = |ip: &IrradiancePoint| ip.normal().dot(n) >= NORMAL_AGREEMENT && ip.covers(p);
        // Within the hint's clearance every other point is farther than the hint: it is the
        // answer, found without a search.
        if let Some(h) = start {
            let ip = &tree.photons()[h as usize];
            let d2 = Vec3::from_array(ip.pos).distance_squared(p);
            // (A clearance is under half of `max_dist`, so the hint is within reach too.)
            if d2 < self.clear2[bin.0 as usize][h as usize] && accept(ip) {
                return Some(Vec3::from_array(ip.e));
            }
        }
        let cover = &self.cover[bin.0 as usize];
        let (i, _) = tree.nearest(p, self.max_dist, start, accept, |range| cover[range].contains(p))?;
        hint.0 = Some((bin, i));
        Some(Vec3::from_array(tree.photons()[i as usize].e))
    }
}

/// Per point of `tree`, the squared radius within which it is nearer than every other point of
/// the tree: under half the distance to its nearest neighbour (`max_dist` stands for one beyond
/// it), by a relative margin far above the rounding of the distances compared, so that any other
/// point is farther by the triangle inequality, strictly.
fn clearances(tree: &PointTree<IrradiancePoint>, max_dist: f32) -> Vec<f32> {
    tree.photons()
        .par_iter()
        .map_init(NearestHeap::new, |heap, ip| {
            // The two nearest: the point itself and its neighbour (at 0 when they coincide).
            tree.knn_euclidean(Vec3::from_array(ip.pos), 2, max_dist, heap);
            let neighbour = if heap.len() == 2 { heap.items().iter().map(|it| it.0).fold(0.0f32, f32::max).sqrt() } else { max_dist };
            let r = 0.4999 * neighbour;
            r * r
        })
        .collect()
}

/// The last answer of [`IrradianceMap::lookup`] (its bin and point), to start the next from.
/// Start each run of lookups whose order is fixed (a bundle of gather rays) from the default,
/// so that the answers do not depend on how the work was split between threads.
#[derive(Clone, Copy, Debug, Default)]
pub struct LookupHint(Option<(NormalBin, u32)>);

impl LookupHint {
    /// Whether it holds an answer.
    pub fn is_set(&self) -> bool {
        self.0.is_some()
    }
}

/// One of the six regions of the sphere of normals around ±x, ±y, ±z (a normal's bin is its
/// component of largest magnitude, and that component's sign). A lookup searches only its own
/// normal's bin, so the points it would reject for facing away (the other side of a wall, the
/// ceiling above a floor) are not in its way.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct NormalBin(u8);

impl NormalBin {
    const COUNT: usize = 6;

    /// The bin of `n`: `2·axis + (component < 0)`, ties to the lower axis.
    fn of(n: Vec3) -> NormalBin {
        let a = n.abs();
        let axis = if a.x >= a.y && a.x >= a.z { 0 } else if a.y >= a.z { 1 } else { 2 };
        NormalBin((2 * axis + usize::from(n[axis] < 0.0)) as u8)
    }

    /// `m` in the bin's frame: (u, v, w) with w along the bin's axis and sign.
    fn local(self, m: Vec3) -> Vec3 {
        let axis = (self.0 / 2) as usize;
        let sign = if self.0 % 2 == 0 { 1.0 } else { -1.0 };
        Vec3::new(m[(axis + 1) % 3], m[(axis + 2) % 3], sign * m[axis])
    }

    /// Whether some unit normal of this bin agrees with `m` by [`NORMAL_AGREEMENT`] or better,
    /// with a small margin so that rounding never leaves out a point a lookup would accept.
    fn may_accept(self, m: Vec3) -> bool {
        let m = self.local(m);
        max_dot_in_square_cone(m) >= NORMAL_AGREEMENT - 1e-3
    }
}

/// The largest `m · n` over unit `n = (u, v, w)` with `w ≥ |u|` and `w ≥ |v|` (a bin in its
/// own frame): 1·|m| inside, else the best of the four edge arcs and the four corners.
fn max_dot_in_square_cone(m: Vec3) -> f32 {
    let inside = |n: Vec3| n.z >= n.x.abs() - 1e-6 && n.z >= n.y.abs() - 1e-6;
    let len = m.length();
    if len == 0.0 {
        return 0.0;
    }
    if inside(m) {
        return len;
    }
    let mut best = f32::NEG_INFINITY;
    let s = std::f32::consts::FRAC_1_SQRT_2;
    // Each edge lies on a plane through the origin (w = ±u, w = ±v); the nearest point of its
    // great circle to m is m projected onto the plane, if that falls within the edge.
    for h in [Vec3::new(-s, 0.0, s), Vec3::new(s, 0.0, s), Vec3::new(0.0, -s, s), Vec3::new(0.0, s, s)] {
        let p = m - h * m.dot(h);
        let pl = p.length();
        if pl > 0.0 && inside(p / pl) {
            best = best.max(pl);
        }
    }
    let c = 1.0 / 3f32.sqrt();
    for (x, y) in [(1.0, 1.0), (1.0, -1.0), (-1.0, 1.0), (-1.0, -1.0)] {
        best = best.max(m.dot(Vec3::new(x * c, y * c, c)));
    }
    best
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
        let points: Vec<IrradiancePoint> = map.bins.iter().flat_map(|t| t.photons().iter().copied()).collect();
        let strided = traced.len().div_ceil(stride(traced.len(), est.k));
        assert!(map.len() > strided, "{} points: no coverage points were added to {strided}", map.len());
        // Brute force over every photon and every point.
        for ph in &traced {
            let covered = points.iter().any(|ip| {
                Vec3::from_array(ip.pos).distance(ph.pos) <= radius * 1.0001 && ip.normal().dot(ph.normal()) >= NORMAL_AGREEMENT
            });
            assert!(covered, "photon at {:?} facing {:?} has no point within {radius} m", ph.pos, ph.normal());
        }
        // The wall reads the wall's light, not the floor's; the floor's underside reads none.
        let mut hint = LookupHint::default();
        let wall = map.lookup(Vec3::new(0.0, 1.0, 0.5), Vec3::X, &mut hint).expect("a point on the wall");
        let floor = map.lookup(Vec3::new(1.0, 1.0, 0.0), Vec3::Z, &mut hint).expect("a point on the floor");
        assert!(wall.x > 0.0 && wall.x < 0.5 * floor.x, "wall {wall}, floor {floor}");
        assert!(map.lookup(Vec3::new(1.0, 1.0, 0.0), Vec3::NEG_Z, &mut hint).is_none());
    }

    fn random_unit(rng: &mut Rng) -> Vec3 {
        crate::sampling::uniform_sphere(rng.next_2d())
    }

    /// The bound agrees with the best of a dense sampling of each bin, and never falls below it.
    #[test]
    fn max_dot_in_a_bin_is_the_best_normal_of_the_bin() {
        let mut rng = Rng::new(3, 1);
        let normals: Vec<Vec3> = (0..20_000).map(|_| random_unit(&mut rng)).collect();
        for _ in 0..300 {
            let m = random_unit(&mut rng);
            for b in 0..NormalBin::COUNT {
                let bin = NormalBin(b as u8);
                let sampled = normals.iter().filter(|n| NormalBin::of(**n) == bin).map(|n| n.dot(m)).fold(f32::NEG_INFINITY, f32::max);
                let bound = max_dot_in_square_cone(bin.local(m));
                assert!(bound >= sampled - 1e-5, "bin {b}, m {m}: bound {bound} below a sampled normal's {sampled}");
                assert!(bound <= sampled + 0.06, "bin {b}, m {m}: bound {bound} far above the sampled best {sampled}");
            }
        }
    }

    /// Lookups through the bins find the nearest accepted point of a brute-force search over all
    /// points: normals of every direction, axis-aligned and diagonal ones included.
    #[test]
    fn binned_lookup_matches_brute_force() {
        let mut rng = Rng::new(11, 2);
        let axes = [Vec3::X, Vec3::NEG_X, Vec3::Y, Vec3::NEG_Y, Vec3::Z, Vec3::NEG_Z, Vec3::ONE.normalize(), Vec3::new(1.0, -1.0, 0.0).normalize()];
        let q = |x: f32| (x.clamp(-1.0, 1.0) * 32767.0).round() as i16;
        let points: Vec<IrradiancePoint> = (0..4000)
            .map(|i| {
                let n = if i % 3 == 0 { axes[i % axes.len()] } else { random_unit(&mut rng) };
                let pos = [rng.next_f32(), rng.next_f32(), rng.next_f32()];
                IrradiancePoint { pos, normal: [q(n.x), q(n.y), q(n.z)], axis: 3, e: [i as f32, 0.0, 0.0], radius: 1.0 }
            })
            .collect();
        let map = IrradianceMap::from_points(&points, 0.15);
        let mut hint = LookupHint::default();
        for i in 0..3000 {
            let p = Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32());
            let n = if i % 4 == 0 { axes[i % axes.len()] } else { random_unit(&mut rng) };
            let expected = points
                .iter()
                .filter(|ip| ip.normal().dot(n) >= NORMAL_AGREEMENT)
                .map(|ip| (Vec3::from_array(ip.pos).distance_squared(p), ip.e[0]))
                .filter(|&(d2, _)| d2 < 0.15 * 0.15)
                .min_by(|a, b| a.0.total_cmp(&b.0))
                .map(|(_, e)| e);
            // Fresh, and from the previous query's answer.
            assert_eq!(map.lookup(p, n, &mut LookupHint::default()).map(|e| e.x), expected, "query {p} facing {n}");
            assert_eq!(map.lookup(p, n, &mut hint).map(|e| e.x), expected, "query {p} facing {n}, with a hint");
        }
    }

    /// A lookup reads the nearest point whose own disc holds it, with or without a hint.
    #[test]
    fn a_point_serves_lookups_within_its_disc_only() {
        let q = |x: f32| (x * 32767.0).round() as i16;
        let point = |x: f32, radius: f32, e: f32| IrradiancePoint { pos: [x, 0.0, 0.0], normal: [0, 0, q(1.0)], axis: 3, e: [e, 0.0, 0.0], radius };
        // A sunlit floor's point with a small disc, a sparse one far off with a wide disc, and
        // between them one whose disc is too small to reach x = 1.3, nearest as it is.
        let map = IrradianceMap::from_points(&[point(0.0, 0.1, 5.0), point(2.0, 0.8, 1.0), point(1.6, 0.05, 9.0)], 1.0);
        let mut hint = LookupHint::default();
        for (x, want) in [(0.05, Some(5.0)), (0.09, Some(5.0)), (0.3, None), (0.95, None), (1.3, Some(1.0)), (1.1, None)] {
            let p = Vec3::new(x, 0.0, 0.0);
            assert_eq!(map.lookup(p, Vec3::Z, &mut LookupHint::default()).map(|e| e.x), want, "at x = {x}");
            assert_eq!(map.lookup(p, Vec3::Z, &mut hint).map(|e| e.x), want, "at x = {x}, with a hint");
        }
    }
}
