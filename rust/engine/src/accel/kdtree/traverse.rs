//! Front-to-back traversal with an explicit stack: the near child is visited first, the far
//! one is pushed with its parametric interval, and the walk stops as soon as the closest hit
//! lies before the next interval; a leaf's triangles are tested four at a time
//! ([`super::packet`]). Advancing four walks in turn, so that the CPU overlaps their chains of
//! dependent loads, was measured slower (2.17 against 2.26 M rays/s): every step of every
//! lane then branches on whether it reached a leaf, and those branches are a coin toss.

use super::node::KdNode;
use super::{KdTree, MAX_TREE_DEPTH};
use super::packet::{intersect_packet, PacketHit};
#[cfg(target_arch = "x86_64")]
use super::packet::intersect_pair_avx2;
use crate::geometry::{Ray, RayPrecomp};
use glam::Vec3;
use std::hint::select_unpredictable;
use std::mem::MaybeUninit;

/// Closest hit along a ray: distance, barycentrics of vertices 1 and 2, and the triangle.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RayHit {
    pub t: f32,
    pub u: f32,
    pub v: f32,
    pub prim: u32,
}

/// The leaf packet that blocked a shadow ray, for [`KdTree::occluded_filtered_cached`].
/// Start from the default wherever the order of the rays that share one is not fixed.
#[derive(Clone, Copy, Debug, Default)]
pub struct Occluder(pub(super) Option<u32>);

#[derive(Clone, Copy)]
struct StackEntry {
    node: u32,
    t_min: f32,
    t_max: f32,
}

pub(super) const STACK: usize = MAX_TREE_DEPTH as usize + 4;
type Stack = [MaybeUninit<StackEntry>; STACK];

/// Relative slack on parametric intervals. A plane crossing computed a few ulps past an
/// interval's end must still visit both sides: a ray through a vertex on a split plane may be
/// hit only by the triangle on the far side.
pub(super) const SLACK_UP: f32 = 1.0 + 16.0 * f32::EPSILON;
pub(super) const SLACK_DOWN: f32 = 1.0 - 16.0 * f32::EPSILON;

/// The state of one ray's walk.
#[derive(Clone, Copy)]
struct Walk {
    o: [f32; 3],
    /// 1/dir, with ±f32::MAX for a zero component: a ray lying in a split plane then gets
    /// t = 0 there (both sides are visited) instead of 0·∞ = NaN.
    inv: [f32; 3],
    /// 1 where the direction is negative: the near child of a pair is `children + neg`.
    neg: [u32; 3],
    node: u32,
    t_min: f32,
    t_max: f32,
    best_t: f32,
    sp: usize,
}

impl Walk {
    #[inline(always)]
    fn start(tree: &KdTree, ray: &Ray) -> Option<Walk> {
        let d = ray.dir.to_array();
        let inv = d.map(|x| if x == 0.0 { f32::MAX.copysign(x) } else { 1.0 / x });
        let (t_min, t_max) = tree.bounds.clip_ray_conservative(ray.origin, Vec3::from_array(inv), ray.t_max)?;
        Some(Walk {
            o: ray.origin.to_array(),
            inv,
            neg: d.map(|x| x.is_sign_negative() as u32),
            node: 0,
            t_min,
            t_max,
            best_t: ray.t_max,
            sp: 0,
        })
    }

    /// The parametric distance to an interior node's plane.
    #[inline(always)]
    fn t_plane(&self, node: KdNode) -> f32 {
        let axis = node.axis();
        (node.split() - self.o[axis]) * self.inv[axis]
    }

    /// One step down through an interior node whose plane lies at `t_plane`: returns whether
    /// the walk goes on in the child above the plane (`children + 1`) or below it.
    ///
    /// Branch-free: for incoherent rays the three cases (near only, far only, both) are a coin
    /// toss, so they are selected, not branched on. The far child is always written to the
    /// stack and kept only when both sides are crossed; the stack never holds more entries
    /// than the tree is deep.
    #[inline(always)]
    fn step(&mut self, node: KdNode, t_plane: f32, stack: &mut Stack) -> bool {
        let neg = self.neg[node.axis()];
        let far = node.children() + 1 - neg;
        // A plane behind the origin (t_plane <= 0 < t_min, or just t_plane < t_min) leaves
        // only the far side; one beyond the interval only the near side.
        let far_only = t_plane < self.t_min * SLACK_DOWN;
        let near_only = t_plane > self.t_max * SLACK_UP;
        let both = !(far_only | near_only);
        stack[self.sp] = MaybeUninit::new(StackEntry { node: far, t_min: t_plane, t_max: self.t_max });
        self.sp += both as usize;
        // As bits: a select of floats compiles to a branch, and this one is a coin toss.
        self.t_max = f32::from_bits(select_unpredictable(both, t_plane.to_bits(), self.t_max.to_bits()));
        // The child above is the near one of a negative direction and the far one of a
        // positive direction.
        (neg == 1) ^ far_only
    }

    /// From `node` down to the first leaf the walk reaches.
    ///
    /// The walk is one chain of dependent loads and compares. Both children are loaded before
    /// the plane is compared, from an address the node itself gives, so that the load does not
    /// wait for the decision (1.12× the rays per second on the benchmark room), and a child
    /// that is a leaf has its packets prefetched. Computing the children's plane distances
    /// ahead as well was slower: the compiler then needs a value in memory to keep them ahead
    /// of the decision.
    #[inline(always)]
    fn descend(&mut self, tree: &KdTree, mut node: KdNode, stack: &mut Stack) -> KdNode {
        while !node.is_leaf() {
            let children = node.children() as usize;
            let pair = &tree.nodes[children..children + 2];
            let (below, above) = (pair[0], pair[1]);
            tree.prefetch_leaf(below);
            tree.prefetch_leaf(above);
            let go_above = self.step(node, self.t_plane(node), stack);
            node = select_unpredictable(go_above, above, below);
        }
        node
    }

    /// After a leaf: `false` when the walk is over (the hit lies in this leaf's interval, or
    /// nothing is left), otherwise resumes at the nearest pushed subtree that can still hold a
    /// closer hit.
    #[inline(always)]
    fn pop(&mut self, stack: &Stack) -> bool {
        if self.best_t <= self.t_max * SLACK_UP {
            return false;
        }
        while self.sp > 0 {
            self.sp -= 1;
            // SAFETY: entries 0..sp were written before `sp` was advanced past them.
            let e = unsafe { stack[self.sp].assume_init() };
            if e.t_min * SLACK_DOWN <= self.best_t {
                self.node = e.node;
                self.t_min = e.t_min;
                self.t_max = e.t_max;
                return true;
            }
        }
        false
    }
}

impl KdTree {
    /// The closest hit with `0 < t < ray.t_max`, front or back face.
    pub fn intersect(&self, ray: &Ray) -> Option<RayHit> {
        let pre = RayPrecomp::new(ray.dir);
        match pre.kz {
            0 => self.walk::<false, 0>(ray, &pre),
            1 => self.walk::<false, 1>(ray, &pre),
            _ => self.walk::<false, 2>(ray, &pre),
        }
    }

    /// Whether anything lies on the ray with `0 < t < ray.t_max` (shadow rays: stops at the
    /// first hit found).
    pub fn occluded(&self, ray: &Ray) -> bool {
        let pre = RayPrecomp::new(ray.dir);
        match pre.kz {
            0 => self.walk::<true, 0>(ray, &pre),
            1 => self.walk::<true, 1>(ray, &pre),
            _ => self.walk::<true, 2>(ray, &pre),
        }
        .is_some()
    }

    /// The closest hit that `keep(prim, u, v)` accepts (`u`, `v`: the barycentrics of the
    /// triangle's vertices 1 and 2 at the hit).
    pub fn intersect_filtered(&self, ray: &Ray, keep: impl Fn(u32, f32, f32) -> bool) -> Option<RayHit> {
        let pre = RayPrecomp::new(ray.dir);
        match pre.kz {
            0 => self.walk_filtered::<false, 0>(ray, &pre, &keep),
            1 => self.walk_filtered::<false, 1>(ray, &pre, &keep),
            _ => self.walk_filtered::<false, 2>(ray, &pre, &keep),
        }
    }

    /// Whether the ray meets a hit that `keep(prim, u, v)` accepts (a shadow ray through
    /// cut-outs).
    pub fn occluded_filtered(&self, ray: &Ray, keep: impl Fn(u32, f32, f32) -> bool) -> bool {
        let pre = RayPrecomp::new(ray.dir);
        match pre.kz {
            0 => self.walk_filtered::<true, 0>(ray, &pre, &keep),
            1 => self.walk_filtered::<true, 1>(ray, &pre, &keep),
            _ => self.walk_filtered::<true, 2>(ray, &pre, &keep),
        }
        .is_some()
    }

    /// [`KdTree::occluded_filtered`] that first tests the leaf packet that blocked the last
    /// ray (`last`), and remembers the packet that blocks this one: neighbouring shadow rays
    /// are often blocked by the same thing (Haines' shadow cache). The answer is the same: a
    /// hit in that packet on this ray is one the walk would meet, tested with the same
    /// arithmetic, and any hit will do.
    pub fn occluded_filtered_cached(&self, ray: &Ray, keep: impl Fn(u32, f32, f32) -> bool, last: &mut Occluder) -> bool {
        let pre = RayPrecomp::new(ray.dir);
        match pre.kz {
            0 => self.occluded_cached::<0>(ray, &pre, &keep, last),
            1 => self.occluded_cached::<1>(ray, &pre, &keep, last),
            _ => self.occluded_cached::<2>(ray, &pre, &keep, last),
        }
    }

    #[inline(always)]
    fn occluded_cached<const KZ: usize>(&self, ray: &Ray, pre: &RayPrecomp, keep: &impl Fn(u32, f32, f32) -> bool, last: &mut Occluder) -> bool {
        if let Some(packet) = last.0.and_then(|i| self.leaf_packets.get(i as usize)) {
            let mut t_max = ray.t_max;
            if intersect_packet::<KZ, true>(packet, ray.origin, pre, &mut t_max, keep).is_some() {
                return true;
            }
        }
        let mut blocker = None;
        let hit = self.walk_reporting::<true, KZ>(ray, pre, keep, &mut blocker).is_some();
        if hit {
            last.0 = blocker;
        }
        hit
    }

    #[inline(always)]
    fn walk<const ANY: bool, const KZ: usize>(&self, ray: &Ray, pre: &RayPrecomp) -> Option<RayHit> {
        self.walk_filtered::<ANY, KZ>(ray, pre, &|_, _, _| true)
    }

    #[inline(always)]
    fn walk_filtered<const ANY: bool, const KZ: usize>(&self, ray: &Ray, pre: &RayPrecomp, keep: &impl Fn(u32, f32, f32) -> bool) -> Option<RayHit> {
        self.walk_reporting::<ANY, KZ>(ray, pre, keep, &mut None)
    }

    /// The walk, which also sets `packet` to the index of the leaf packet that gave the hit.
    #[inline(always)]
    fn walk_reporting<const ANY: bool, const KZ: usize>(&self, ray: &Ray, pre: &RayPrecomp, keep: &impl Fn(u32, f32, f32) -> bool, packet: &mut Option<u32>) -> Option<RayHit> {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2.
            return unsafe { self.walk_avx2::<ANY, KZ>(ray, pre, keep, packet) };
        }
        self.walk_leaves::<ANY, KZ, false>(ray, pre, keep, packet)
    }

    /// The walk compiled for AVX2, whose leaves test two packets in one pass.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn walk_avx2<const ANY: bool, const KZ: usize>(&self, ray: &Ray, pre: &RayPrecomp, keep: &impl Fn(u32, f32, f32) -> bool, packet: &mut Option<u32>) -> Option<RayHit> {
        self.walk_leaves::<ANY, KZ, true>(ray, pre, keep, packet)
    }

    /// The walk; with `PAIRS` (only where the CPU has AVX2) a leaf's packets are tested two at
    /// a time, with the same hits.
    #[inline(always)]
    pub(super) fn walk_leaves<const ANY: bool, const KZ: usize, const PAIRS: bool>(&self, ray: &Ray, pre: &RayPrecomp, keep: &impl Fn(u32, f32, f32) -> bool, packet: &mut Option<u32>) -> Option<RayHit> {
        crate::accel::ray_count::add(1);
        let mut w = Walk::start(self, ray)?;
        let mut stack: Stack = [MaybeUninit::uninit(); STACK];
        let mut best: Option<RayHit> = None;
        loop {
            let node = w.descend(self, self.nodes[w.node as usize], &mut stack);
            if let Some((h, p)) = self.test_leaf_ray::<KZ, ANY, PAIRS>(&node, ray.origin, pre, &mut w.best_t, keep) {
                best = Some(RayHit { t: h.t, u: h.u, v: h.v, prim: h.prim });
                *packet = Some(p);
                if ANY {
                    return best;
                }
            }
            if !w.pop(&stack) {
                return best;
            }
        }
    }

    /// Tests a leaf's triangles in the leaf's order against one ray, four at a time, or with
    /// `PAIRS` (only where the CPU has AVX2) eight at a time with the same hits. Returns the last
    /// accepted hit, which is the closest (with `ANY` the first), and the index of its packet in
    /// `leaf_packets`.
    #[inline(always)]
    pub(super) fn test_leaf_ray<const KZ: usize, const ANY: bool, const PAIRS: bool>(&self, leaf: &KdNode, origin: Vec3, pre: &RayPrecomp, best_t: &mut f32, keep: &impl Fn(u32, f32, f32) -> bool) -> Option<(PacketHit, u32)> {
        let packets = self.leaf_packets_of(leaf);
        let mut found = None;
        let mut i = 0;
        #[cfg(target_arch = "x86_64")]
        if PAIRS {
            while i + 2 <= packets.len() {
                let pair: &[_; 2] = packets[i..i + 2].try_into().unwrap();
                // SAFETY: `PAIRS` is set only in code compiled for AVX2.
                if let Some((h, which)) = unsafe { intersect_pair_avx2::<KZ, ANY>(pair, origin, pre, best_t, keep) } {
                    found = Some((h, leaf.first_packet() + (i + which) as u32));
                    if ANY {
                        return found;
                    }
                }
                i += 2;
            }
        }
        for (j, p) in packets.iter().enumerate().skip(i) {
            if let Some(h) = intersect_packet::<KZ, ANY>(p, origin, pre, best_t, keep) {
                found = Some((h, leaf.first_packet() + j as u32));
                if ANY {
                    return found;
                }
            }
        }
        found
    }
}
