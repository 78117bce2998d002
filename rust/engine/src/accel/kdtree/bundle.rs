//! Bundles: up to [`BUNDLE_LANES`] rays from one origin walked through the tree together
//! (Wald's packet traversal, for the rays a final gather or a texel's shadow rays cast).
//!
//! Rays that share an origin agree at every node on which child is near: the one on the
//! origin's side of the plane. So the bundle walks one stack, front to back for every ray at
//! once, and each node is loaded once for all of them; the rays differ only in which of them
//! are still inside the node's interval (a lane mask). Each lane takes exactly the decisions
//! the single-ray walk ([`super::traverse`]) takes, with the same arithmetic, and tests the same
//! leaves in the same order, so a bundle finds the same hits, ties included, bit for bit.
//!
//! The one place where the children's order is not the origin's to decide, an origin lying on a
//! split plane, hands the bundle back to the single walk. The portable walk keeps its lanes in
//! arrays (SSE2 through the compiler); where the CPU has AVX2 (detected at run time) a walk in
//! intrinsics holds each quantity's eight lanes in one register, and tests the lanes in 1.2×
//! less time (gather rays in Sponza, `benches/kdtree.rs --bundles`). Leaves test their
//! triangles four at a time for each lane, with the vertices made relative to the shared
//! origin once per packet.

use super::node::KdNode;
use super::packet::{intersect_relative, relative};
use super::traverse::{RayHit, SLACK_DOWN, SLACK_UP, STACK};
use super::KdTree;
use crate::geometry::RayPrecomp;
use glam::Vec3;
use std::mem::MaybeUninit;

/// Rays in one bundle.
pub const BUNDLE_LANES: usize = 8;

/// Up to this many lanes (of one dominant axis) at a leaf are tested one after the other, eight
/// triangles against one ray per pass as the single walk does; more share each triangle's pass.
/// Far from the origin a gather bundle's rays part, and a pass of one triangle for eight lanes
/// then does the work of one or two. On Sponza's recorded gather bundles, 500 batches: 1746 M
/// instructions in the walk with no lane tested alone, 1562 M with one, 1535 M with two, 1533 M
/// with three, 1540 M with four; timed in turn, two and three gave 1.06× the rays per second.
pub(super) const EACH_LANE_MAX: u32 = 2;

/// One bit per lane.
pub(super) type Mask = u32;

/// One f32 per lane.
pub(super) type LaneF32 = [f32; BUNDLE_LANES];

#[derive(Clone, Copy)]
struct Entry {
    node: u32,
    mask: Mask,
    t_min: LaneF32,
    t_max: LaneF32,
}

/// What the walk found: `Walked` when every lane's hit is in the output, `OnSplitPlane` when
/// the origin lies on a split plane that the lanes cross in different orders.
#[derive(Debug, PartialEq, Eq)]
pub(super) enum Outcome {
    Walked,
    OnSplitPlane,
}

/// The rays' per-lane constants.
struct Lanes {
    /// 1/dir per axis, ±f32::MAX for a zero component (as in the single walk).
    inv: [LaneF32; 3],
    /// 1 where the direction is negative: the lane's own near child is `children + neg`.
    neg: [[u32; BUNDLE_LANES]; 3],
    pre: [RayPrecomp; BUNDLE_LANES],
}

impl KdTree {
    /// The closest hit of each ray `origin + t·dirs[i]`, `0 < t < t_max[i]`, into `hits[i]`:
    /// the same hits as [`KdTree::intersect`] on each ray. At most [`BUNDLE_LANES`] rays.
    pub fn intersect_bundle(&self, origin: Vec3, dirs: &[Vec3], t_max: &[f32], hits: &mut [Option<RayHit>]) {
        self.dispatch::<false>(origin, dirs, t_max, &|_, _, _| true, hits);
    }

    /// [`KdTree::intersect_bundle`] through [`KdTree::intersect_filtered`]'s filter.
    pub fn intersect_bundle_filtered(&self, origin: Vec3, dirs: &[Vec3], t_max: &[f32], keep: impl Fn(u32, f32, f32) -> bool, hits: &mut [Option<RayHit>]) {
        self.dispatch::<false>(origin, dirs, t_max, &keep, hits);
    }

    /// Which rays are blocked, bit `i` for `dirs[i]`: [`KdTree::occluded_filtered`] on each.
    pub fn occluded_bundle_filtered(&self, origin: Vec3, dirs: &[Vec3], t_max: &[f32], keep: impl Fn(u32, f32, f32) -> bool) -> u32 {
        let mut hits = [None; BUNDLE_LANES];
        self.dispatch::<true>(origin, dirs, t_max, &keep, &mut hits[..dirs.len()]);
        hits.iter().enumerate().fold(0, |m, (i, h)| m | ((h.is_some() as u32) << i))
    }

    /// [`KdTree::occluded_bundle_filtered`] with every hit blocking.
    pub fn occluded_bundle(&self, origin: Vec3, dirs: &[Vec3], t_max: &[f32]) -> u32 {
        self.occluded_bundle_filtered(origin, dirs, t_max, |_, _, _| true)
    }

    fn dispatch<const ANY: bool>(&self, origin: Vec3, dirs: &[Vec3], t_max: &[f32], keep: &impl Fn(u32, f32, f32) -> bool, hits: &mut [Option<RayHit>]) {
        assert!(dirs.len() <= BUNDLE_LANES && dirs.len() == t_max.len() && dirs.len() == hits.len(), "a bundle holds up to {BUNDLE_LANES} rays, one t_max and one hit each");
        hits.fill(None);
        // The single walk of one lane (an any-hit query reports a placeholder hit).
        let single = |dir: Vec3, t_max: f32| {
            let ray = crate::geometry::Ray::segment(origin, dir, t_max);
            if ANY {
                self.occluded_filtered(&ray, keep).then_some(RayHit { t: 0.0, u: 0.0, v: 0.0, prim: u32::MAX })
            } else {
                self.intersect_filtered(&ray, keep)
            }
        };
        if dirs.len() == 1 {
            // One ray: the single walk, without the lanes' overhead.
            hits[0] = single(dirs[0], t_max[0]);
            return;
        }
        #[cfg(target_arch = "x86_64")]
        let outcome = if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2.
            unsafe { self.walk_bundle_avx2::<ANY, EACH_LANE_MAX>(origin, dirs, t_max, keep, hits) }
        } else {
            self.walk_bundle::<ANY>(origin, dirs, t_max, keep, hits)
        };
        #[cfg(not(target_arch = "x86_64"))]
        let outcome = self.walk_bundle::<ANY>(origin, dirs, t_max, keep, hits);
        if outcome == Outcome::OnSplitPlane {
            for ((d, &tm), h) in dirs.iter().zip(t_max).zip(hits.iter_mut()) {
                *h = single(*d, tm);
            }
        } else {
            // (The single walks count their own.)
            crate::accel::ray_count::add(dirs.len() as u64);
        }
    }

    /// The walk in AVX2 registers: one 8-lane vector per quantity, lane decisions as
    /// movemask bits. The same operations as [`KdTree::walk_bundle`] in the same order (no
    /// fused multiply-add), so the same bits. A leaf reached by at most `EACH` lanes of one
    /// dominant axis is tested for each of them in turn, otherwise for all of them at once
    /// (the same hits either way; [`EACH_LANE_MAX`] says which is faster when).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    pub(super) unsafe fn walk_bundle_avx2<const ANY: bool, const EACH: u32>(&self, origin: Vec3, dirs: &[Vec3], t_max_in: &[f32], keep: &impl Fn(u32, f32, f32) -> bool, hits: &mut [Option<RayHit>]) -> Outcome {
        use std::arch::x86_64::*;
        let (lanes, t_min0, t_max0, mut best_t, mut mask) = self.start_lanes(origin, dirs, t_max_in);
        let o = origin.to_array();
        // SAFETY (all loads and stores below): arrays of exactly eight f32.
        let load = |a: &LaneF32| unsafe { _mm256_loadu_ps(a.as_ptr()) };
        let inv = [load(&lanes.inv[0]), load(&lanes.inv[1]), load(&lanes.inv[2])];
        let neg_bits: [Mask; 3] = [0, 1, 2].map(|a| _mm256_movemask_ps(inv[a]) as Mask);
        let (slack_down, slack_up) = (_mm256_set1_ps(SLACK_DOWN), _mm256_set1_ps(SLACK_UP));
        let (mut t_min, mut t_max) = (load(&t_min0), load(&t_max0));
        let mut stack: [MaybeUninit<(u32, Mask, __m256, __m256)>; STACK] = [MaybeUninit::uninit(); STACK];
        let mut sp = 0usize;
        let mut done: Mask = 0;
        let nodes = &self.nodes[..];
        let mut node = nodes[0];
        // Leaves test one triangle against all the lanes of one dominant axis at once.
        let shear = super::bundle_leaf::Shear::new(&lanes.pre);
        let kz_lanes: [Mask; 3] = [0, 1, 2].map(|k| lanes.pre[..dirs.len()].iter().enumerate().fold(0, |m, (l, p)| m | (((p.kz == k) as Mask) << l)));
        while mask != 0 {
            if !node.is_leaf() {
                let axis = node.axis();
                let split = node.split();
                if o[axis] == split {
                    return Outcome::OnSplitPlane;
                }
                let above = o[axis] > split;
                let origin_side = node.children() + above as u32;
                // Both children are loaded before the lanes decide, from an address the node
                // gives, so that the load is not on the chain of the walk's decisions.
                let pair = &nodes[node.children() as usize..node.children() as usize + 2];
                let (origin_side_node, other_node) = (pair[above as usize], pair[!above as usize]);
                self.prefetch_leaf(origin_side_node);
                self.prefetch_leaf(other_node);
                // A lane's own near child is the origin's side when its direction points
                // from there to the plane: negative above it, positive below it.
                let own_near_is_origin_side = if above { neg_bits[axis] } else { !neg_bits[axis] & 0xff };
                let t_plane = _mm256_mul_ps(_mm256_set1_ps(split - o[axis]), inv[axis]);
                let far_only_v = _mm256_cmp_ps::<_CMP_LT_OQ>(t_plane, _mm256_mul_ps(t_min, slack_down));
                let near_only_v = _mm256_cmp_ps::<_CMP_GT_OQ>(t_plane, _mm256_mul_ps(t_max, slack_up));
                let both_v = _mm256_xor_ps(_mm256_or_ps(far_only_v, near_only_v), _mm256_castsi256_ps(_mm256_set1_epi32(-1)));
                let far_only = _mm256_movemask_ps(far_only_v) as Mask;
                let both = _mm256_movemask_ps(both_v) as Mask;
                if both & !own_near_is_origin_side & mask != 0 {
                    return Outcome::OnSplitPlane;
                }
                let first_is_origin_side = own_near_is_origin_side ^ far_only;
                let to_near = first_is_origin_side & mask;
                let to_far = (!first_is_origin_side | both) & mask;
                let near_t_max = _mm256_blendv_ps(t_max, t_plane, both_v);
                let far_t_min = _mm256_blendv_ps(t_min, t_plane, both_v);
                let far = other_child(node, origin_side);
                // Selected, not branched on: which children the lanes visit is a coin toss.
                let goes_near = (to_near != 0) as u32;
                stack[sp] = MaybeUninit::new((far, to_far, far_t_min, t_max));
                sp += (goes_near & (to_far != 0) as u32) as usize;
                let near = goes_near.wrapping_neg();
                node = std::hint::select_unpredictable(goes_near != 0, origin_side_node, other_node);
                mask = to_far ^ ((to_far ^ to_near) & near);
                let near_v = _mm256_castsi256_ps(_mm256_set1_epi32(near as i32));
                t_max = _mm256_blendv_ps(t_max, near_t_max, near_v);
                t_min = _mm256_blendv_ps(far_t_min, t_min, near_v);
                continue;
            }
            // One pass over the leaf per dominant axis among the lanes (mostly one).
            for (kz, &lanes_kz) in kz_lanes.iter().enumerate() {
                let m = mask & lanes_kz;
                if m != 0 && m.count_ones() <= EACH {
                    match kz {
                        0 => self.test_leaf_each_lane_avx2::<ANY, 0>(&node, origin, &lanes.pre, m, &mut best_t, keep, hits, &mut done),
                        1 => self.test_leaf_each_lane_avx2::<ANY, 1>(&node, origin, &lanes.pre, m, &mut best_t, keep, hits, &mut done),
                        _ => self.test_leaf_each_lane_avx2::<ANY, 2>(&node, origin, &lanes.pre, m, &mut best_t, keep, hits, &mut done),
                    }
                } else if m != 0 {
                    match kz {
                        0 => self.test_leaf_lanes_avx2::<ANY, 0>(&node, origin, &lanes.pre, &shear, m, &mut best_t, keep, hits, &mut done),
                        1 => self.test_leaf_lanes_avx2::<ANY, 1>(&node, origin, &lanes.pre, &shear, m, &mut best_t, keep, hits, &mut done),
                        _ => self.test_leaf_lanes_avx2::<ANY, 2>(&node, origin, &lanes.pre, &shear, m, &mut best_t, keep, hits, &mut done),
                    }
                }
            }
            let best = load(&best_t);
            done |= mask & _mm256_movemask_ps(_mm256_cmp_ps::<_CMP_LE_OQ>(best, _mm256_mul_ps(t_max, slack_up))) as Mask;
            mask = 0;
            while sp > 0 {
                sp -= 1;
                // SAFETY: entries 0..sp were written before `sp` was advanced past them.
                let (n, m, e_min, e_max) = unsafe { stack[sp].assume_init() };
                let m = m & !done & _mm256_movemask_ps(_mm256_cmp_ps::<_CMP_LE_OQ>(_mm256_mul_ps(e_min, slack_down), best)) as Mask;
                if m != 0 {
                    (node, mask, t_min, t_max) = (nodes[n as usize], m, e_min, e_max);
                    break;
                }
            }
        }
        Outcome::Walked
    }

    /// The lanes' constants, their intervals inside the tree's bounds, their hit limits, and
    /// the mask of lanes that enter the bounds at all.
    #[inline(always)]
    fn start_lanes(&self, origin: Vec3, dirs: &[Vec3], t_max_in: &[f32]) -> (Lanes, LaneF32, LaneF32, LaneF32, Mask) {
        let mut lanes = Lanes { inv: [[f32::MAX; BUNDLE_LANES]; 3], neg: [[0; BUNDLE_LANES]; 3], pre: [RayPrecomp::new(Vec3::Z); BUNDLE_LANES] };
        let (mut t_min, mut t_max, mut best_t) = ([0.0f32; BUNDLE_LANES], [0.0f32; BUNDLE_LANES], [0.0f32; BUNDLE_LANES]);
        let mut mask: Mask = 0;
        for (l, d) in dirs.iter().enumerate() {
            let d = d.to_array();
            let inv = d.map(|x| if x == 0.0 { f32::MAX.copysign(x) } else { 1.0 / x });
            for a in 0..3 {
                lanes.inv[a][l] = inv[a];
                lanes.neg[a][l] = d[a].is_sign_negative() as u32;
            }
            lanes.pre[l] = RayPrecomp::new(Vec3::from_array(d));
            best_t[l] = t_max_in[l];
            if let Some((a, b)) = self.bounds.clip_ray_conservative(origin, Vec3::from_array(inv), t_max_in[l]) {
                (t_min[l], t_max[l]) = (a, b);
                mask |= 1 << l;
            }
        }
        (lanes, t_min, t_max, best_t, mask)
    }

    #[inline(always)]
    pub(super) fn walk_bundle<const ANY: bool>(&self, origin: Vec3, dirs: &[Vec3], t_max_in: &[f32], keep: &impl Fn(u32, f32, f32) -> bool, hits: &mut [Option<RayHit>]) -> Outcome {
        let o = origin.to_array();
        let (lanes, mut t_min, mut t_max, mut best_t, mut mask) = self.start_lanes(origin, dirs, t_max_in);
        let mut stack: [MaybeUninit<Entry>; STACK] = [MaybeUninit::uninit(); STACK];
        let mut sp = 0usize;
        let mut node_index = 0u32;
        // Lanes whose walk is over (hit within the current interval, or any hit for `ANY`).
        let mut done: Mask = 0;
        let nodes = &self.nodes[..];
        while mask != 0 {
            let node = nodes[node_index as usize];
            if !node.is_leaf() {
                let axis = node.axis();
                let split = node.split();
                if o[axis] == split {
                    return Outcome::OnSplitPlane;
                }
                let origin_side = node.children() + (o[axis] > split) as u32;
                let Some(step) = Step::new(node, origin_side, o[axis], &lanes.inv[axis], &lanes.neg[axis], &t_min, &t_max, mask) else {
                    return Outcome::OnSplitPlane;
                };
                if step.to_far != 0 && step.to_near != 0 {
                    stack[sp] = MaybeUninit::new(Entry { node: other_child(node, origin_side), mask: step.to_far, t_min: step.far_t_min, t_max });
                    sp += 1;
                }
                if step.to_near != 0 {
                    node_index = origin_side;
                    mask = step.to_near;
                    t_max = step.near_t_max;
                } else {
                    node_index = other_child(node, origin_side);
                    mask = step.to_far;
                    t_min = step.far_t_min;
                }
                continue;
            }
            self.test_leaf::<ANY>(&node, origin, &lanes, mask, &mut best_t, keep, hits, &mut done);
            // A lane whose hit lies within this leaf's interval is finished.
            for l in 0..BUNDLE_LANES {
                let bit = 1 << l;
                if mask & bit != 0 && best_t[l] <= t_max[l] * SLACK_UP {
                    done |= bit;
                }
            }
            mask = 0;
            while sp > 0 {
                sp -= 1;
                // SAFETY: entries 0..sp were written before `sp` was advanced past them.
                let e = unsafe { stack[sp].assume_init() };
                let mut m = e.mask & !done;
                for l in 0..BUNDLE_LANES {
                    if !(e.t_min[l] * SLACK_DOWN <= best_t[l]) {
                        m &= !(1 << l);
                    }
                }
                if m != 0 {
                    (node_index, mask, t_min, t_max) = (e.node, m, e.t_min, e.t_max);
                    break;
                }
            }
        }
        Outcome::Walked
    }

    /// Tests a leaf's triangles against each lane in `mask`, in the order the single walk tests
    /// them; each packet's vertices are made relative to the shared origin once for all lanes.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn test_leaf<const ANY: bool>(&self, node: &KdNode, origin: Vec3, lanes: &Lanes, mask: Mask, best_t: &mut LaneF32, keep: &impl Fn(u32, f32, f32) -> bool, hits: &mut [Option<RayHit>], done: &mut Mask) {
        // Lanes still testing this leaf (with `ANY`, a lane stops at its first hit).
        let mut testing = mask;
        for p in self.leaf_packets_of(node) {
            let rel = relative(p, origin);
            let mut m = testing;
            while m != 0 {
                let l = m.trailing_zeros() as usize;
                m &= m - 1;
                let pre = &lanes.pre[l];
                let found = match pre.kz {
                    0 => intersect_relative::<0, ANY>(p, &rel, origin, pre, &mut best_t[l], keep),
                    1 => intersect_relative::<1, ANY>(p, &rel, origin, pre, &mut best_t[l], keep),
                    _ => intersect_relative::<2, ANY>(p, &rel, origin, pre, &mut best_t[l], keep),
                };
                if let Some(h) = found {
                    hits[l] = Some(RayHit { t: h.t, u: h.u, v: h.v, prim: h.prim });
                    if ANY {
                        *done |= 1 << l;
                        testing &= !(1 << l);
                    }
                }
            }
            if testing == 0 {
                break;
            }
        }
    }
}

/// The other child of the pair.
#[inline(always)]
fn other_child(node: KdNode, child: u32) -> u32 {
    2 * node.children() + 1 - child
}

/// The lanes' decisions at one interior node.
struct Step {
    /// Lanes that visit the child on the origin's side, and their interval's end there.
    to_near: Mask,
    near_t_max: LaneF32,
    /// Lanes that visit the other child, and their interval's start there.
    to_far: Mask,
    far_t_min: LaneF32,
}

impl Step {
    /// Each lane decides as the single walk does ([`super::traverse`]'s `Walk::step`): with
    /// its own near child `children + neg`, only the far side when the plane lies before its
    /// interval, only the near side when beyond it, else both, near first. `None` when a lane
    /// would visit both children with its own near child on the far side of the origin (which
    /// needs a plane at or behind the origin, so cannot happen off the plane; checked rather
    /// than assumed).
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn new(node: KdNode, origin_side: u32, o: f32, inv: &LaneF32, neg: &[u32; BUNDLE_LANES], t_min: &LaneF32, t_max: &LaneF32, mask: Mask) -> Option<Step> {
        let split = node.split();
        let children = node.children();
        let mut near_t_max = *t_max;
        let mut far_t_min = *t_min;
        let (mut to_near, mut to_far, mut misordered) = (0u32, 0u32, 0u32);
        for l in 0..BUNDLE_LANES {
            let t_plane = (split - o) * inv[l];
            let own_near_is_origin_side = (children + neg[l]) == origin_side;
            let far_only = t_plane < t_min[l] * SLACK_DOWN;
            let near_only = t_plane > t_max[l] * SLACK_UP;
            let both = !(far_only | near_only);
            // The child the single walk goes to first is the origin's side exactly when its own
            // near child is and it does not skip it, or its near child is not and it does.
            let first_is_origin_side = own_near_is_origin_side != far_only;
            let goes_near = first_is_origin_side;
            let goes_far = !first_is_origin_side | both;
            near_t_max[l] = if both { t_plane } else { t_max[l] };
            far_t_min[l] = if both { t_plane } else { t_min[l] };
            to_near |= (goes_near as u32) << l;
            to_far |= (goes_far as u32) << l;
            misordered |= ((both & !own_near_is_origin_side) as u32) << l;
        }
        if misordered & mask != 0 {
            return None;
        }
        Some(Step { to_near: to_near & mask, near_t_max, to_far: to_far & mask, far_t_min })
    }
}
