//! The photon map: an implicit, left-to-right balanced kd-tree over the photons themselves
//! (no pointers). A range `[lo, hi)` of more than [`LEAF_SIZE`] photons is split at its median
//! `m = (lo + hi) / 2` along the axis of largest extent, stored in photon `m`; the two halves
//! are the subtrees. Small ranges are scanned as buckets. k-nearest queries keep a bounded
//! max-heap as in Jensen's photon map, limited to a maximum radius.
//!
//! The splitting planes are also kept apart, 8 bytes each in heap order ([`Split`]): a walk
//! reads the plane there, where the top levels of the tree share a few cache lines, and loads a
//! median point only when the plane lies within its search radius (the point is no nearer than
//! its plane). Loading every median on the way down was a cache miss per level.

use super::photon::Photon;
use crate::geometry::Aabb;
use glam::Vec3;
use rayon::prelude::*;

/// A point the implicit tree can hold: it stores its own split axis (the tree has no nodes).
pub trait TreePoint: Copy + Send + Sync {
    fn pos(&self) -> [f32; 3];
    fn axis(&self) -> usize;
    fn set_axis(&mut self, axis: usize);
}

impl TreePoint for Photon {
    #[inline]
    fn pos(&self) -> [f32; 3] {
        self.pos
    }
    #[inline]
    fn axis(&self) -> usize {
        Photon::axis(self)
    }
    fn set_axis(&mut self, axis: usize) {
        Photon::set_axis(self, axis)
    }
}

/// Ranges this small are scanned linearly.
pub const LEAF_SIZE: usize = 16;

/// The splitting plane of an inner range, in heap order: the whole tree's at 0, the two halves
/// of range `k`'s at `2k + 1` (below the median) and `2k + 2` (above).
#[derive(Clone, Copy, Debug, Default)]
struct Split {
    /// The median's coordinate along `axis`, metres.
    value: f32,
    axis: u32,
}

/// The planes of a balanced tree over `photons` (see [`Split`]).
fn split_planes<P: TreePoint>(photons: &[P]) -> Vec<Split> {
    fn fill<P: TreePoint>(photons: &[P], lo: usize, hi: usize, k: usize, out: &mut Vec<Split>) {
        if hi - lo <= LEAF_SIZE {
            return;
        }
        let m = (lo + hi) / 2;
        let axis = photons[m].axis();
        if out.len() <= k {
            out.resize(k + 1, Split::default());
        }
        out[k] = Split { value: photons[m].pos()[axis], axis: axis as u32 };
        fill(photons, lo, m, 2 * k + 1, out);
        fill(photons, m + 1, hi, 2 * k + 2, out);
    }
    let mut out = Vec::new();
    fill(photons, 0, photons.len(), 0, &mut out);
    out
}

/// A bounded max-heap of `(squared distance, photon index)`: the `k` nearest so far, the
/// farthest on top, as in Jensen's `locate_photons`.
#[derive(Clone, Debug, Default)]
pub struct NearestHeap {
    items: Vec<(f32, u32)>,
    k: usize,
    /// Squared search radius: `max_dist²` until the heap is full, then the top's distance.
    pub radius2: f32,
}

impl NearestHeap {
    pub fn new() -> Self {
        Self::default()
    }

    pub fn reset(&mut self, k: usize, max_dist2: f32) {
        self.items.clear();
        self.k = k.max(1);
        self.radius2 = max_dist2;
    }

    pub fn len(&self) -> usize {
        self.items.len()
    }

    pub fn is_empty(&self) -> bool {
        self.items.is_empty()
    }

    pub fn is_full(&self) -> bool {
        self.items.len() >= self.k
    }

    /// The found photons, in no particular order.
    pub fn items(&self) -> &[(f32, u32)] {
        &self.items
    }

    #[inline(always)]
    fn push(&mut self, d2: f32, i: u32) {
        if self.items.len() < self.k {
            self.items.push((d2, i));
            if self.items.len() == self.k {
                // Heapify once when full; from then on replace the top.
                let n = self.items.len();
                for j in (0..n / 2).rev() {
                    self.sift_down(j);
                }
                self.radius2 = self.items[0].0;
            }
        } else if d2 < self.items[0].0 {
            self.items[0] = (d2, i);
            self.sift_down(0);
            self.radius2 = self.items[0].0;
        }
    }

    fn sift_down(&mut self, mut j: usize) {
        let n = self.items.len();
        loop {
            let l = 2 * j + 1;
            if l >= n {
                break;
            }
            let r = l + 1;
            let c = if r < n && self.items[r].0 > self.items[l].0 { r } else { l };
            if self.items[c].0 <= self.items[j].0 {
                break;
            }
            self.items.swap(c, j);
            j = c;
        }
    }
}

/// Points in an implicit kd-tree (see the module documentation).
pub struct PointTree<P: TreePoint> {
    photons: Vec<P>,
    bounds: Aabb,
    splits: Vec<Split>,
}

/// The photon map: photons in the implicit tree.
pub type PhotonMap = PointTree<Photon>;

impl<P: TreePoint> PointTree<P> {
    /// Balances the points into the implicit tree (in parallel for large maps; the result does
    /// not depend on the thread count).
    pub fn build(mut photons: Vec<P>) -> PointTree<P> {
        let bounds = point_bounds(&photons);
        balance(&mut photons, bounds);
        let splits = split_planes(&photons);
        PointTree { photons, bounds, splits }
    }

    pub fn len(&self) -> usize {
        self.photons.len()
    }

    pub fn is_empty(&self) -> bool {
        self.photons.is_empty()
    }

    pub fn photons(&self) -> &[P] {
        &self.photons
    }

    pub fn bounds(&self) -> Aabb {
        self.bounds
    }

    /// Bytes per stored point, the splitting planes included (rounded up).
    pub fn bytes_per_photon(&self) -> usize {
        size_of::<P>() + (self.splits.len() * size_of::<Split>()).div_ceil(self.photons.len().max(1))
    }

    /// The `k` nearest photons to `q` within `max_dist`, for which `metric(point, offset,
    /// squared distance)` returns a squared distance (`None` rejects a photon). The metric must
    /// be at least the Euclidean squared distance, which the tree prunes with.
    #[inline]
    pub fn knn<F>(&self, q: Vec3, k: usize, max_dist: f32, heap: &mut NearestHeap, metric: F)
    where
        F: Fn(&P, Vec3, f32) -> Option<f32>,
    {
        heap.reset(k, max_dist * max_dist);
        if self.photons.is_empty() {
            return;
        }
        let qa = q.to_array();
        // Explicit stack of ranges still to visit with the squared distance to their splitting
        // plane, re-checked when popped because the radius shrinks meanwhile.
        let mut stack: [(u32, u32, f32, u32); 64] = [(0, 0, 0.0, 0); 64];
        let mut sp = 1;
        stack[0] = (0, self.photons.len() as u32, 0.0, 0);
        let photons = &self.photons[..];
        let consider = |p: &P, i: usize, heap: &mut NearestHeap| {
            let d = Vec3::from_array(p.pos()) - q;
            let d2 = d.length_squared();
            if d2 < heap.radius2 {
                if let Some(m2) = metric(p, d, d2) {
                    if m2 < heap.radius2 {
                        heap.push(m2, i as u32);
                    }
                }
            }
        };
        while sp > 0 {
            sp -= 1;
            let (lo, hi, plane2, node) = (stack[sp].0 as usize, stack[sp].1 as usize, stack[sp].2, stack[sp].3 as usize);
            if plane2 >= heap.radius2 {
                continue;
            }
            if hi - lo <= LEAF_SIZE {
                for (i, p) in photons[lo..hi].iter().enumerate() {
                    consider(p, lo + i, heap);
                }
                continue;
            }
            let m = (lo + hi) / 2;
            let split = self.splits[node];
            let delta = qa[split.axis as usize] - split.value;
            if delta * delta < heap.radius2 {
                consider(&photons[m], m, heap);
            }
            // Push the far side first so the near side is popped next.
            let (near, far) = children(lo, m, hi, node, delta);
            if delta * delta < heap.radius2 && far.1 > far.0 {
                stack[sp] = (far.0, far.1, delta * delta, far.2);
                sp += 1;
            }
            if near.1 > near.0 {
                stack[sp] = (near.0, near.1, 0.0, near.2);
                sp += 1;
            }
        }
    }

    /// The nearest point to `q` closer than `max_dist` that `accept`s, and its squared
    /// distance: the k = 1 case of [`PointTree::knn`], with the same traversal, so the same
    /// point wins a tie. `start`, a point likely near (the previous query's answer), bounds
    /// the search from the outset when it qualifies; it then wins a tie itself. `enter(range)`
    /// (a range's index in heap order, as [`PointTree::range_bounds`] gives them) may say that
    /// no point of the range is accepted, and the walk then skips it; since such a range holds
    /// no candidate, the answer is the same.
    pub fn nearest<F, E>(&self, q: Vec3, max_dist: f32, start: Option<u32>, accept: F, enter: E) -> Option<(u32, f32)>
    where
        F: Fn(&P) -> bool,
        E: Fn(usize) -> bool,
    {
        let photons = &self.photons[..];
        let mut best: Option<u32> = None;
        let mut radius2 = max_dist * max_dist;
        let consider = |p: &P, i: usize, best: &mut Option<u32>, radius2: &mut f32| {
            let d2 = (Vec3::from_array(p.pos()) - q).length_squared();
            if d2 < *radius2 && accept(p) {
                (*best, *radius2) = (Some(i as u32), d2);
            }
        };
        if let Some(i) = start.filter(|&i| (i as usize) < photons.len()) {
            consider(&photons[i as usize], i as usize, &mut best, &mut radius2);
        }
        let qa = q.to_array();
        let mut stack: [(u32, u32, f32, u32); 64] = [(0, 0, 0.0, 0); 64];
        let mut sp = usize::from(!photons.is_empty());
        stack[0] = (0, photons.len() as u32, 0.0, 0);
        while sp > 0 {
            sp -= 1;
            let (lo, hi, plane2, node) = (stack[sp].0 as usize, stack[sp].1 as usize, stack[sp].2, stack[sp].3 as usize);
            if plane2 >= radius2 || !enter(node) {
                continue;
            }
            if hi - lo <= LEAF_SIZE {
                for (i, p) in photons[lo..hi].iter().enumerate() {
                    consider(p, lo + i, &mut best, &mut radius2);
                }
                continue;
            }
            let m = (lo + hi) / 2;
            let split = self.splits[node];
            let delta = qa[split.axis as usize] - split.value;
            if delta * delta < radius2 {
                consider(&photons[m], m, &mut best, &mut radius2);
            }
            let (near, far) = children(lo, m, hi, node, delta);
            if delta * delta < radius2 && far.1 > far.0 {
                stack[sp] = (far.0, far.1, delta * delta, far.2);
                sp += 1;
            }
            if near.1 > near.0 {
                stack[sp] = (near.0, near.1, 0.0, near.2);
                sp += 1;
            }
        }
        best.map(|i| (i, radius2))
    }

    /// Per range of the tree in heap order (the whole tree at 0, the halves of range `k` at
    /// `2k + 1` and `2k + 2`, buckets included), the union of `extent` over its points; ranges
    /// that do not exist are empty boxes. For [`PointTree::nearest`]'s `enter`.
    pub fn range_bounds(&self, extent: impl Fn(&P) -> Aabb) -> Vec<Aabb> {
        fn fill<P: TreePoint>(photons: &[P], lo: usize, hi: usize, k: usize, extent: &impl Fn(&P) -> Aabb, out: &mut Vec<Aabb>) -> Aabb {
            if out.len() <= k {
                out.resize(k + 1, Aabb::EMPTY);
            }
            let b = if hi - lo <= LEAF_SIZE {
                photons[lo..hi].iter().fold(Aabb::EMPTY, |b, p| b.union(&extent(p)))
            } else {
                let m = (lo + hi) / 2;
                let below = fill(photons, lo, m, 2 * k + 1, extent, out);
                let above = fill(photons, m + 1, hi, 2 * k + 2, extent, out);
                extent(&photons[m]).union(&below).union(&above)
            };
            out[k] = b;
            b
        }
        let mut out = Vec::new();
        if !self.photons.is_empty() {
            fill(&self.photons, 0, self.photons.len(), 0, &extent, &mut out);
        }
        out
    }

    /// Whether some point within `radius` of `q` satisfies `accept`: a range search that stops
    /// at the first one (near side first), cheaper than a nearest-neighbour query when any
    /// will do.
    pub fn any_within<F>(&self, q: Vec3, radius: f32, accept: F) -> bool
    where
        F: Fn(&P) -> bool,
    {
        let (qa, r2) = (q.to_array(), radius * radius);
        let photons = &self.photons[..];
        let hit = |p: &P| (Vec3::from_array(p.pos()) - q).length_squared() <= r2 && accept(p);
        let mut stack: [(u32, u32, u32); 64] = [(0, 0, 0); 64];
        let mut sp = usize::from(!photons.is_empty());
        stack[0] = (0, photons.len() as u32, 0);
        while sp > 0 {
            sp -= 1;
            let (lo, hi, node) = (stack[sp].0 as usize, stack[sp].1 as usize, stack[sp].2 as usize);
            if hi - lo <= LEAF_SIZE {
                if photons[lo..hi].iter().any(hit) {
                    return true;
                }
                continue;
            }
            let m = (lo + hi) / 2;
            let split = self.splits[node];
            let delta = qa[split.axis as usize] - split.value;
            if delta * delta <= r2 && hit(&photons[m]) {
                return true;
            }
            let (near, far) = children(lo, m, hi, node, delta);
            if delta * delta <= r2 && far.1 > far.0 {
                stack[sp] = (far.0, far.1, far.2);
                sp += 1;
            }
            if near.1 > near.0 {
                stack[sp] = (near.0, near.1, near.2);
                sp += 1;
            }
        }
        false
    }

    /// Plain Euclidean k-nearest (the benchmark and the oracle tests).
    pub fn knn_euclidean(&self, q: Vec3, k: usize, max_dist: f32, heap: &mut NearestHeap) {
        self.knn(q, k, max_dist, heap, |_, _, d2| Some(d2))
    }
}

/// The two halves of range `node` = `[lo, hi)` split at `m`, each as `(lo, hi, node)`: the one on
/// the query's side of the plane (`delta` = query − plane) first.
#[inline(always)]
fn children(lo: usize, m: usize, hi: usize, node: usize, delta: f32) -> ((u32, u32, u32), (u32, u32, u32)) {
    let below = (lo as u32, m as u32, (2 * node + 1) as u32);
    let above = ((m + 1) as u32, hi as u32, (2 * node + 2) as u32);
    if delta < 0.0 { (below, above) } else { (above, below) }
}

/// Slices at least this long are balanced (and bounded) on two threads.
const PARALLEL_MIN_POINTS: usize = 100_000;

/// The bounds of the points (min and max are exact, so the parallel reduction gives the same
/// bits as a serial loop).
fn point_bounds<P: TreePoint>(points: &[P]) -> Aabb {
    let grow = |mut b: Aabb, p: &P| {
        b.grow(Vec3::from_array(p.pos()));
        b
    };
    if points.len() >= PARALLEL_MIN_POINTS {
        points.par_chunks(PARALLEL_MIN_POINTS / 4).map(|c| c.iter().fold(Aabb::EMPTY, grow)).reduce(|| Aabb::EMPTY, |a, b| a.union(&b))
    } else {
        points.iter().fold(Aabb::EMPTY, grow)
    }
}

/// Recursively median-partitions `photons` (whose bounds are `bounds`) in place; the axis of
/// each split is written into the median photon.
fn balance<P: TreePoint>(photons: &mut [P], bounds: Aabb) {
    let n = photons.len();
    if n <= LEAF_SIZE {
        return;
    }
    let axis = bounds.max_axis();
    let m = n / 2;
    photons.select_nth_unstable_by(m, |a, c| a.pos()[axis].total_cmp(&c.pos()[axis]));
    photons[m].set_axis(axis);
    let (left, rest) = photons.split_at_mut(m);
    let right = &mut rest[1..];
    if n >= PARALLEL_MIN_POINTS {
        rayon::join(|| balance(left, point_bounds(left)), || balance(right, point_bounds(right)));
    } else {
        balance(left, point_bounds(left));
        balance(right, point_bounds(right));
    }
}

#[cfg(test)]
mod tests {
    use super::super::photon::PathKind;
    use super::*;
    use crate::sampling::Rng;

    fn random_map(n: usize, seed: u64) -> (PhotonMap, Vec<Vec3>) {
        let mut r = Rng::new(seed, 0);
        let pts: Vec<Vec3> = (0..n)
            .map(|i| {
                // Mostly on planes (as photons are), some in clusters and duplicates.
                match i % 4 {
                    0 => Vec3::new(r.next_f32(), 0.0, r.next_f32()),
                    1 => Vec3::new(0.0, r.next_f32(), r.next_f32()),
                    2 => Vec3::new(0.5, 0.5, 0.5) + (Vec3::new(r.next_f32(), r.next_f32(), r.next_f32()) - 0.5) * 0.01,
                    _ => Vec3::new(0.25, 0.25, 0.25),
                }
            })
            .collect();
        let photons = pts.iter().map(|p| Photon::new(*p, Vec3::ONE, Vec3::Y, PathKind::Indirect, 0)).collect();
        (PhotonMap::build(photons), pts)
    }

    #[test]
    fn knn_matches_brute_force() {
        for (n, seed) in [(0usize, 1u64), (5, 2), (13, 3), (1000, 4), (20_000, 5)] {
            let (map, _) = random_map(n, seed);
            let all: Vec<Vec3> = map.photons().iter().map(|p| p.position()).collect();
            let mut r = Rng::new(seed, 9);
            let mut heap = NearestHeap::new();
            for qi in 0..300 {
                let q = if qi % 3 == 0 && !all.is_empty() { all[qi % all.len()] } else { Vec3::new(r.next_f32(), r.next_f32(), r.next_f32()) };
                for (k, max_dist) in [(1usize, 10.0f32), (8, 0.05), (50, 0.2), (200, 1.0)] {
                    map.knn_euclidean(q, k, max_dist, &mut heap);
                    let mut got: Vec<f32> = heap.items().iter().map(|x| x.0).collect();
                    got.sort_by(f32::total_cmp);
                    let mut want: Vec<f32> = all.iter().map(|p| (*p - q).length_squared()).filter(|d| *d < max_dist * max_dist).collect();
                    want.sort_by(f32::total_cmp);
                    want.truncate(k);
                    assert_eq!(got, want, "n={n} q={q:?} k={k} r={max_dist}");
                    for &(d2, i) in heap.items() {
                        assert_eq!((all[i as usize] - q).length_squared(), d2);
                    }
                }
            }
        }
    }

    /// `nearest` finds the same point as the k = 1 search, from any start, with a filter that
    /// makes it pass rejected points.
    #[test]
    fn nearest_matches_knn_from_any_start() {
        for (n, seed) in [(0usize, 1u64), (5, 2), (13, 3), (1000, 4), (20_000, 5)] {
            let (map, _) = random_map(n, seed);
            let all: Vec<Vec3> = map.photons().iter().map(|p| p.position()).collect();
            let mut r = Rng::new(seed, 13);
            let mut heap = NearestHeap::new();
            for qi in 0..300 {
                let q = if qi % 3 == 0 && !all.is_empty() { all[qi % all.len()] } else { Vec3::new(r.next_f32(), r.next_f32(), r.next_f32()) };
                for (max_dist, floor) in [(10.0f32, -1.0f32), (0.05, -1.0), (0.2, 0.3), (1.0, 0.6)] {
                    let accept = |p: &Photon| p.position().y > floor;
                    map.knn(q, 1, max_dist, &mut heap, |p, _, d2| accept(p).then_some(d2));
                    let want = heap.items().first().map(|&(d2, i)| (i, d2));
                    assert_eq!(map.nearest(q, max_dist, None, accept, |_| true), want, "n={n} q={q:?} r={max_dist} y>{floor}");
                    // A start anywhere (rejected, out of range, the answer itself) gives the
                    // same distance; a different point only where it ties.
                    for start in [Some(r.next_u32() % (n as u32).max(1)), want.map(|w| w.0), Some(u32::MAX)] {
                        let got = map.nearest(q, max_dist, start, accept, |_| true);
                        assert_eq!(got.map(|g| g.1), want.map(|w| w.1), "n={n} q={q:?} start {start:?}");
                        if let Some((i, d2)) = got {
                            assert!(accept(&map.photons()[i as usize]) && (all[i as usize] - q).length_squared() == d2);
                        }
                    }
                }
            }
        }
    }

    /// Skipping the ranges whose bounds say no point there is accepted (each point accepts
    /// queries within a radius of its own, as precomputed irradiance does) changes no answer,
    /// which is the brute-force nearest.
    #[test]
    fn nearest_skips_ranges_by_their_bounds_with_the_same_answer() {
        for (n, seed) in [(0usize, 1u64), (13, 3), (1000, 4), (20_000, 5)] {
            let (map, _) = random_map(n, seed);
            // A radius per point from its position: 0 to 0.1.
            let radius = |p: &Photon| (p.position().dot(Vec3::new(12.9898, 78.233, 37.719)).sin() * 43758.547).fract().abs() * 0.1;
            let covers = |p: &Photon, q: Vec3| (p.position() - q).length_squared() <= radius(p) * radius(p);
            let bounds = map.range_bounds(|p| {
                let r = Vec3::splat(radius(p) * (1.0 + 1e-4)) + p.position().abs() * (8.0 * f32::EPSILON);
                Aabb::new(p.position() - r, p.position() + r)
            });
            let mut r = Rng::new(seed, 17);
            let skipped_any = std::cell::Cell::new(false);
            for qi in 0..300 {
                let q = if qi % 3 == 0 && n > 0 { map.photons()[qi % n].position() } else { Vec3::new(r.next_f32(), r.next_f32(), r.next_f32()) };
                let accept = |p: &Photon| covers(p, q);
                let want = map.nearest(q, 0.3, None, accept, |_| true);
                let got = map.nearest(q, 0.3, None, accept, |k| {
                    let inside = bounds[k].contains(q);
                    skipped_any.set(skipped_any.get() || !inside);
                    inside
                });
                assert_eq!(got, want, "n={n} q={q:?}");
                let brute = map.photons().iter().map(|p| (p.position() - q).length_squared()).enumerate().filter(|&(i, d2)| d2 < 0.09 && covers(&map.photons()[i], q)).map(|x| x.1).fold(None, |m: Option<f32>, d| Some(m.map_or(d, |m| m.min(d))));
                assert_eq!(got.map(|g| g.1), brute, "n={n} q={q:?}");
            }
            assert!(n < 1000 || skipped_any.get(), "the bounds skipped no range of {n} points");
        }
    }

    #[test]
    fn any_within_matches_brute_force() {
        for (n, seed) in [(0usize, 1u64), (5, 2), (13, 3), (1000, 4), (20_000, 5)] {
            let (map, _) = random_map(n, seed);
            let all: Vec<Vec3> = map.photons().iter().map(|p| p.position()).collect();
            let mut r = Rng::new(seed, 11);
            for qi in 0..300 {
                let q = if qi % 3 == 0 && !all.is_empty() { all[qi % all.len()] } else { Vec3::new(r.next_f32(), r.next_f32(), r.next_f32()) };
                for radius in [0.0f32, 0.003, 0.05, 0.3] {
                    // Accept only points above a height, so the search must pass rejected ones.
                    for floor in [-1.0f32, 0.2, 0.6] {
                        let got = map.any_within(q, radius, |p| p.position().y > floor);
                        let want = all.iter().any(|p| (*p - q).length_squared() <= radius * radius && p.y > floor);
                        assert_eq!(got, want, "n={n} q={q:?} r={radius} y>{floor}");
                    }
                }
            }
        }
    }

    #[test]
    fn balancing_keeps_every_photon_and_orders_the_tree() {
        let (map, pts) = random_map(5000, 7);
        let mut a: Vec<[u32; 3]> = pts.iter().map(|p| p.to_array().map(f32::to_bits)).collect();
        let mut b: Vec<[u32; 3]> = map.photons().iter().map(|p| p.pos.map(f32::to_bits)).collect();
        a.sort();
        b.sort();
        assert_eq!(a, b);
        // Every median splits its range.
        fn check(ph: &[Photon]) {
            if ph.len() <= LEAF_SIZE {
                return;
            }
            let m = ph.len() / 2;
            let axis = ph[m].axis();
            assert!(axis < 3);
            let s = ph[m].pos[axis];
            assert!(ph[..m].iter().all(|p| p.pos[axis] <= s));
            assert!(ph[m + 1..].iter().all(|p| p.pos[axis] >= s));
            check(&ph[..m]);
            check(&ph[m + 1..]);
        }
        check(map.photons());
        // Every inner range's plane is its median's.
        fn planes(ph: &[Photon], lo: usize, hi: usize, k: usize, splits: &[Split]) {
            if hi - lo <= LEAF_SIZE {
                return;
            }
            let m = (lo + hi) / 2;
            assert_eq!((splits[k].axis as usize, splits[k].value), (ph[m].axis(), ph[m].pos[ph[m].axis()]));
            planes(ph, lo, m, 2 * k + 1, splits);
            planes(ph, m + 1, hi, 2 * k + 2, splits);
        }
        planes(map.photons(), 0, map.len(), 0, &map.splits);
        // 20-byte photons; the planes add under 2 bytes each (5000 photons, 512 ranges at most
        // deep in a tree of 9 levels).
        assert_eq!(map.bytes_per_photon(), 20 + (map.splits.len() * 8).div_ceil(5000));
        assert!(map.bytes_per_photon() <= 22, "{}", map.bytes_per_photon());
    }
}
