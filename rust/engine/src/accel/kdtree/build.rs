//! SAH kd-tree construction by the O(N log N) event sweep of Wald and Havran (2006).
//!
//! Each node keeps, per axis, its triangles' start/end/planar events sorted by position. One
//! sweep per axis finds the cheapest split under the surface area heuristic; the lists are then
//! split in order (no re-sorting), and only the triangles that straddle the plane get new events:
//! for the bounds of their clipped parts that the split changed, sorted and merged in while the
//! lists are split. Every level therefore costs O(N).
//!
//! Events are single `u64` keys (position, kind, triangle), so sorting and merging compare
//! integers (the root's lists are radix-sorted), and all event lists live in one arena used as
//! a stack: a node's children are written after it and dropped when its subtree is done, so the
//! build allocates almost nothing.

use super::clip::{split_box, split_parts, widen};
use super::node::{KdNode, MAX_NODE_FIELD};
use super::KdTreeParams;
use crate::geometry::Aabb;
use glam::Vec3;
use std::ops::Range;
use std::sync::atomic::{AtomicU32, AtomicU64, Ordering};

const END: u64 = 0;
const PLANAR: u64 = 1;
const START: u64 = 2;

/// Largest triangle count an event can name (30 bits).
pub(super) const MAX_TRIANGLES: usize = 1 << 30;

/// The root's two children are built in parallel (on more than one thread) when both hold at
/// least this many triangles. Splitting deeper levels too was no faster on two cores and costs
/// ~100 MB per level for 2M triangles: each parallel subtree works on its own copy of its lists.
const PARALLEL_MIN_TRIANGLES: usize = 20_000;
const PARALLEL_MAX_DEPTH: u32 = 1;

/// One event, `ordered(pos) << 32 | kind << 30 | tri`: sorting the keys sorts by position,
/// then end < planar < start at equal positions (the sweep relies on this order).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
struct Event(u64);

#[inline(always)]
fn ordered(x: f32) -> u32 {
    let b = x.to_bits();
    if b & 0x8000_0000 != 0 {
        !b
    } else {
        b | 0x8000_0000
    }
}

#[inline(always)]
fn unordered(u: u32) -> f32 {
    f32::from_bits(if u & 0x8000_0000 != 0 { u & 0x7FFF_FFFF } else { !u })
}

impl Event {
    #[inline(always)]
    fn new(pos: f32, tri: u32, kind: u64) -> Self {
        // -0.0 and 0.0 are the same position.
        let pos = if pos == 0.0 { 0.0 } else { pos };
        Event(((ordered(pos) as u64) << 32) | (kind << 30) | tri as u64)
    }
    #[inline(always)]
    fn pos_key(self) -> u32 {
        (self.0 >> 32) as u32
    }
    #[inline(always)]
    #[cfg(test)]
    fn pos(self) -> f32 {
        unordered(self.pos_key())
    }
    #[inline(always)]
    fn kind(self) -> u64 {
        (self.0 >> 30) & 3
    }
    #[inline(always)]
    fn tri(self) -> usize {
        (self.0 & 0x3FFF_FFFF) as usize
    }
}

/// A triangle's state while its node is split, one `u16` per triangle: the side in the low two
/// bits and, for a triangle on both sides, which of its events in the parent's lists its parts
/// keep: bit `KEEP_SHIFT + 6·part + 2·axis + kind / 2` (part 0 below the plane and 1 above;
/// `kind / 2` is 0 for END and 1 for START). PLANAR events are never kept (see
/// `split_events`), and read END's bit, which a triangle flat on that axis never has set.
const SIDE_BOTH: u16 = 0;
const SIDE_LEFT: u16 = 1;
const SIDE_RIGHT: u16 = 2;
const SIDE_MASK: u16 = 3;
const KEEP_SHIFT: u32 = 2;

/// The output of a build: nodes in depth-first order and the leaves' triangle lists.
pub(super) struct BuiltTree {
    pub nodes: Vec<KdNode>,
    pub prims: Vec<u32>,
    pub max_depth_reached: u32,
}

struct Split {
    axis: usize,
    pos: f32,
    planar_left: bool,
    cost: f32,
}

type Lists = [Range<usize>; 3];

/// The share of a build that is finished, for progress reports: a node's share is split
/// between its children by their triangle counts, and a leaf's share is done when it is made,
/// so the shares add up to the whole tree whatever its shape.
pub(super) struct BuildProgress<'a> {
    /// Finished share in fixed point, [`BuildProgress::WHOLE`] being the whole tree.
    done: AtomicU64,
    /// The last whole percent reported.
    percent: AtomicU32,
    report: &'a (dyn Fn(f32) + Sync),
}

impl<'a> BuildProgress<'a> {
    const WHOLE: f64 = (1u64 << 40) as f64;

    /// `report` receives the finished fraction in steps of 1 %, from the building threads.
    pub(super) fn new(report: &'a (dyn Fn(f32) + Sync)) -> Self {
        BuildProgress { done: AtomicU64::new(0), percent: AtomicU32::new(0), report }
    }

    fn finish(&self, share: f64) {
        let add = (share * Self::WHOLE) as u64;
        let done = self.done.fetch_add(add, Ordering::Relaxed) + add;
        // The shares' truncations to fixed point lose at most one unit per leaf.
        let percent = ((done as f64 / Self::WHOLE * 100.0 + 1e-4) as u32).min(100);
        self.reach(percent);
    }

    /// Reports `percent` unless it or more was reported already.
    fn reach(&self, percent: u32) {
        if self.percent.fetch_max(percent, Ordering::Relaxed) < percent {
            (self.report)(percent as f32 / 100.0);
        }
    }

    /// Reports the whole build as done.
    pub(super) fn done(&self) {
        self.reach(100);
    }
}

struct Builder<'a> {
    tris: &'a [[Vec3; 3]],
    params: &'a KdTreeParams,
    nodes: Vec<KdNode>,
    prims: Vec<u32>,
    /// Per triangle: side and kept events (see [`SIDE_BOTH`]).
    side: Vec<u16>,
    /// Every node's event lists, as ranges; grows and shrinks like a stack.
    arena: Vec<Event>,
    /// Scratch for straddlers' new events, per axis and side.
    fresh: [[Vec<Event>; 3]; 2],
    straddlers: Vec<u32>,
    /// Scratch for the parent's events of each side while a node's lists are split.
    parts: [Vec<Event>; 2],
    max_depth: u32,
    max_depth_reached: u32,
    progress: &'a BuildProgress<'a>,
}

pub(super) fn build<'a>(tris: &'a [[Vec3; 3]], bounds: &Aabb, params: &'a KdTreeParams, progress: &'a BuildProgress<'a>) -> BuiltTree {
    let n = tris.len();
    assert!(n < MAX_TRIANGLES, "kd-tree: at most 2^30 triangles");
    let max_depth = params
        .max_depth
        .unwrap_or_else(|| (8.0 + 1.3 * (n.max(1) as f32).log2()).round() as u32)
        .min(super::MAX_TREE_DEPTH);
    let mut per_axis: [Vec<Event>; 3] = [Vec::with_capacity(2 * n), Vec::with_capacity(2 * n), Vec::with_capacity(2 * n)];
    let mut live = 0usize;
    for (i, t) in tris.iter().enumerate() {
        let b = Aabb::from_points(t.iter()).intersection(bounds);
        if b.is_empty() {
            continue;
        }
        live += 1;
        for (k, list) in per_axis.iter_mut().enumerate() {
            push_events(list, i as u32, &b, k);
        }
    }
    let mut arena = Vec::with_capacity(per_axis.iter().map(Vec::len).sum::<usize>() * 3);
    let mut lists: Lists = [0..0, 0..0, 0..0];
    let mut scratch = Vec::new();
    for (k, mut list) in per_axis.into_iter().enumerate() {
        sort_by_position_and_kind(&mut list, &mut scratch);
        let start = arena.len();
        arena.extend_from_slice(&list);
        lists[k] = start..arena.len();
    }
    drop(scratch);
    let mut b = Builder {
        tris,
        params,
        nodes: Vec::with_capacity(2 * n / params.max_leaf_hint.max(1) + 16),
        prims: Vec::with_capacity(2 * n),
        side: vec![SIDE_BOTH; n],
        arena,
        fresh: Default::default(),
        straddlers: Vec::new(),
        parts: Default::default(),
        max_depth,
        max_depth_reached: 0,
        progress,
    };
    b.nodes.push(KdNode::PLACEHOLDER);
    b.nodes.push(KdNode::leaf(0, 0)); // padding after the root, never reached
    b.build_node(0, lists, live, *bounds, 0, 1.0);
    progress.done();
    BuiltTree { nodes: b.nodes, prims: b.prims, max_depth_reached: b.max_depth_reached }
}

/// Sorts events that were pushed in triangle order, as `sort_unstable` would: a stable radix
/// sort of the position and kind bits (34 of the 64) keeps equal keys in triangle order, so it
/// gives the full order. Three passes of 11–12 bits; a pass whose digit is the same for every
/// event is skipped.
fn sort_by_position_and_kind(list: &mut Vec<Event>, scratch: &mut Vec<Event>) {
    const DIGITS: [(u32, u32); 3] = [(30, 11), (41, 11), (52, 12)];
    debug_assert!(list.windows(2).all(|w| w[0].tri() <= w[1].tri()));
    let mut hist = [vec![0usize; 1 << 11], vec![0usize; 1 << 11], vec![0usize; 1 << 12]];
    for e in list.iter() {
        for (h, &(shift, bits)) in hist.iter_mut().zip(&DIGITS) {
            h[((e.0 >> shift) & ((1 << bits) - 1)) as usize] += 1;
        }
    }
    scratch.clear();
    scratch.resize(list.len(), Event(0));
    for (h, &(shift, bits)) in hist.iter_mut().zip(&DIGITS) {
        if h.iter().any(|&c| c == list.len()) {
            continue;
        }
        let mut offset = 0;
        for c in h.iter_mut() {
            (*c, offset) = (offset, offset + *c);
        }
        for &e in list.iter() {
            let d = ((e.0 >> shift) & ((1 << bits) - 1)) as usize;
            scratch[h[d]] = e;
            h[d] += 1;
        }
        std::mem::swap(list, scratch);
    }
}

#[inline]
fn push_events(list: &mut Vec<Event>, tri: u32, b: &Aabb, k: usize) {
    if b.min[k] == b.max[k] {
        list.push(Event::new(b.min[k], tri, PLANAR));
    } else {
        list.push(Event::new(b.min[k], tri, START));
        list.push(Event::new(b.max[k], tri, END));
    }
}

impl<'a> Builder<'a> {
    /// Builds the subtree of `lists` into the (already allocated) node `slot`; `share` is its
    /// part of the whole build, for progress.
    fn build_node(&mut self, slot: usize, lists: Lists, n: usize, bounds: Aabb, depth: u32, share: f64) {
        self.max_depth_reached = self.max_depth_reached.max(depth);
        let leaf_cost = self.params.intersection_cost * n as f32;
        // No split can cost less than λ·K_T: below that, a leaf needs no sweep.
        let worth_sweeping = leaf_cost > self.params.empty_bonus * self.params.traversal_cost;
        let split = if n > 1 && depth < self.max_depth && worth_sweeping { self.find_split(&lists, n, &bounds) } else { None };
        let split = match split {
            Some(s) if s.cost < leaf_cost => s,
            _ => {
                self.nodes[slot] = self.make_leaf(&lists);
                self.progress.finish(share);
                return;
            }
        };
        let mark = self.arena.len();
        let (left, right, n_left, n_right) = self.split_events(&lists, n, &split, &bounds);
        let share_left = share * n_left as f64 / (n_left + n_right).max(1) as f64;
        let share_right = share - share_left;
        let mut left_bounds = bounds;
        left_bounds.max[split.axis] = split.pos;
        let mut right_bounds = bounds;
        right_bounds.min[split.axis] = split.pos;

        // Pairs start at even indices (the root's slot is padded), so each is one aligned
        // 16-byte block.
        let children = self.nodes.len();
        debug_assert!(children % 2 == 0);
        assert!(children + 1 < MAX_NODE_FIELD as usize, "kd-tree exceeds 2^30 nodes");
        self.nodes.push(KdNode::PLACEHOLDER);
        self.nodes.push(KdNode::PLACEHOLDER);
        self.nodes[slot] = KdNode::interior(split.axis, split.pos, children as u32);
        if depth < PARALLEL_MAX_DEPTH && n_left.min(n_right) >= PARALLEL_MIN_TRIANGLES && rayon::current_num_threads() > 1 {
            // Each child in a builder of its own (this arena lets go of their lists meanwhile);
            // their nodes and primitives are appended in order afterwards, so the tree is the
            // one a single thread builds, node for node.
            let (mut sub_left, mut sub_right) = (self.sub_builder(&left), self.sub_builder(&right));
            let (own_left, own_right) = (sub_left.own_lists(&left), sub_right.own_lists(&right));
            self.arena.truncate(mark);
            let ((), ()) = rayon::join(
                || sub_left.build_node(0, own_left, n_left, left_bounds, depth + 1, share_left),
                || sub_right.build_node(0, own_right, n_right, right_bounds, depth + 1, share_right),
            );
            self.append_subtree(children, sub_left);
            self.append_subtree(children + 1, sub_right);
        } else {
            self.build_node(children, left, n_left, left_bounds, depth + 1, share_left);
            self.build_node(children + 1, right, n_right, right_bounds, depth + 1, share_right);
        }
        self.arena.truncate(mark);
    }

    /// A builder for one subtree, owning a copy of its event lists (`lists`, in this arena).
    fn sub_builder(&self, lists: &Lists) -> Builder<'a> {
        let events: usize = lists.iter().map(|r| r.len()).sum();
        // As much room as the root's arena has, relatively: its recursion never reallocates.
        let mut arena = Vec::with_capacity(events * 3);
        for r in lists {
            arena.extend_from_slice(&self.arena[r.clone()]);
        }
        Builder {
            tris: self.tris,
            params: self.params,
            // The root's slot and a pad, so that child pairs start at even indices as here.
            nodes: vec![KdNode::PLACEHOLDER, KdNode::PLACEHOLDER],
            prims: Vec::new(),
            side: vec![SIDE_BOTH; self.side.len()],
            arena,
            fresh: Default::default(),
            straddlers: Vec::new(),
            parts: Default::default(),
            max_depth: self.max_depth,
            max_depth_reached: 0,
            progress: self.progress,
        }
    }

    /// Where `lists` (ranges of the parent's arena) sit in this sub-builder's own arena.
    fn own_lists(&self, lists: &Lists) -> Lists {
        let mut start = 0;
        lists.clone().map(|r| {
            let own = start..start + r.len();
            start = own.end;
            own
        })
    }

    /// Appends a sub-builder's subtree, whose root belongs in `slot`: its nodes after ours
    /// (child indices shifted), its primitives after ours (leaf offsets shifted).
    fn append_subtree(&mut self, slot: usize, sub: Builder<'a>) {
        let node_shift = self.nodes.len() as u32 - 2;
        let prim_shift = self.prims.len() as u32;
        debug_assert!(node_shift % 2 == 0);
        let shift = |n: KdNode| {
            if n.is_leaf() {
                KdNode::leaf(n.first_prim() + prim_shift, n.prim_count())
            } else {
                KdNode::interior(n.axis(), n.split(), n.children() + node_shift)
            }
        };
        assert!(self.nodes.len() + sub.nodes.len() < MAX_NODE_FIELD as usize, "kd-tree exceeds 2^30 nodes");
        self.nodes[slot] = shift(sub.nodes[0]);
        self.nodes.extend(sub.nodes[2..].iter().map(|n| shift(*n)));
        self.prims.extend_from_slice(&sub.prims);
        self.max_depth_reached = self.max_depth_reached.max(sub.max_depth_reached);
    }

    fn make_leaf(&mut self, lists: &Lists) -> KdNode {
        let first = self.prims.len() as u32;
        for e in &self.arena[lists[0].clone()] {
            if e.kind() != END {
                self.prims.push(e.tri() as u32);
            }
        }
        let count = self.prims.len() as u32 - first;
        KdNode::leaf(first, count)
    }

    /// The SAH sweep over every axis; `None` when no axis has room for a split.
    fn find_split(&self, lists: &Lists, n: usize, bounds: &Aabb) -> Option<Split> {
        let p = self.params;
        let ext = bounds.extent();
        let area = bounds.surface_area();
        if !(area > 0.0) {
            return None;
        }
        let scale = 2.0 * p.intersection_cost / area;
        let mut best: Option<Split> = None;
        for k in 0..3 {
            let (a, b) = ((k + 1) % 3, (k + 2) % 3);
            let cross = ext[a] * ext[b];
            let sum = ext[a] + ext[b];
            let (lo, hi) = (bounds.min[k], bounds.max[k]);
            if !(hi > lo) {
                continue;
            }
            let ev = &self.arena[lists[k].clone()];
            let (mut nl, mut nr) = (0usize, n);
            // Best of this axis: cost, position, planar triangles to the left.
            let (mut best_cost, mut best_pos, mut best_left) = (f32::INFINITY, 0.0f32, true);
            let mut i = 0;
            while i < ev.len() {
                let key = ev[i].pos_key();
                // Events at one position, counted by kind (END, PLANAR, START; the kind's two
                // bits index the array).
                let mut count = [0usize; 4];
                while i < ev.len() && ev[i].pos_key() == key {
                    count[ev[i].kind() as usize] += 1;
                    i += 1;
                }
                let (pe, pp, ps) = (count[END as usize], count[PLANAR as usize], count[START as usize]);
                nr -= pp + pe;
                let pos = unordered(key);
                if pos > lo && pos < hi {
                    // K_T + K_I·(A_l·n_l + A_r·n_r)/A, with each child's area halved into `half`.
                    let (half_l, half_r) = (cross + (pos - lo) * sum, cross + (hi - pos) * sum);
                    // Counts go to f32 through i32 (they are below 2^30): one instruction,
                    // where an unsigned 64-bit conversion is a branchy sequence.
                    let cost_of = |l: usize, r: usize| {
                        let bonus = if l == 0 || r == 0 { p.empty_bonus } else { 1.0 };
                        bonus * (p.traversal_cost + scale * (half_l * l as i32 as f32 + half_r * r as i32 as f32))
                    };
                    // Planar triangles go to the cheaper side; without any, both sides are one.
                    let (cost, planar_left) = if pp == 0 {
                        (cost_of(nl, nr), true)
                    } else {
                        let (c_left, c_right) = (cost_of(nl + pp, nr), cost_of(nl, nr + pp));
                        if c_left <= c_right { (c_left, true) } else { (c_right, false) }
                    };
                    let better = cost < best_cost;
                    best_cost = if better { cost } else { best_cost };
                    best_pos = if better { pos } else { best_pos };
                    best_left = if better { planar_left } else { best_left };
                }
                nl += ps + pp;
            }
            if best_cost < best.as_ref().map_or(f32::INFINITY, |b| b.cost) {
                best = Some(Split { axis: k, pos: best_pos, planar_left: best_left, cost: best_cost });
            }
        }
        best
    }

    /// Classifies the node's triangles against the split and writes the children's event
    /// lists at the end of the arena, in order, re-bounding the straddlers by clipping.
    /// Returns (left lists, right lists, n_left, n_right).
    fn split_events(&mut self, lists: &Lists, n: usize, s: &Split, bounds: &Aabb) -> (Lists, Lists, usize, usize) {
        let (n_left, n_right, n_straddlers) = self.classify(lists, n, s);
        let (parts_left, parts_right) = self.clip_straddlers(n_straddlers, s, bounds);
        let [left, right] = self.write_children(lists);
        (left, right, n_left + parts_left, n_right + parts_right)
    }

    /// Sets every triangle's side of the split (`self.side`) and lists the straddlers first in
    /// `self.straddlers`. Returns (n_left, n_right, n_straddlers).
    fn classify(&mut self, lists: &Lists, n: usize, s: &Split) -> (usize, usize, usize) {
        let split_key = ordered(if s.pos == 0.0 { 0.0 } else { s.pos });
        // One pass over the split axis decides every triangle's side: its START comes before
        // its END in the list, so START sets "right" or "both" and END may then make it "left";
        // after its END (or its only, PLANAR, event) the side is final and is counted.
        // Selected, not branched on: START and END events alternate unpredictably.
        let list = lists[s.axis].clone();
        // Grown, never shrunk: only the first `n_straddlers` are this node's. Written at
        // `n_straddlers` for every event, which stays at most the node's `n` triangles.
        if self.straddlers.len() < n + 1 {
            self.straddlers.resize(n + 1, 0);
        }
        let (mut n_left, mut n_right, mut n_straddlers) = (0usize, 0usize, 0usize);
        {
            let side = &mut self.side;
            for e in &self.arena[list] {
                let t = e.tri();
                let pk = e.pos_key();
                let at_start = if pk >= split_key { SIDE_RIGHT } else { SIDE_BOTH };
                let at_end = if pk <= split_key { SIDE_LEFT } else { side[t] };
                let planar = if pk < split_key || (pk == split_key && s.planar_left) { SIDE_LEFT } else { SIDE_RIGHT };
                let kind = e.kind();
                let new = [at_end, planar, at_start][kind as usize];
                side[t] = new;
                let last = kind != START;
                n_left += (last & (new == SIDE_LEFT)) as usize;
                n_right += (last & (new == SIDE_RIGHT)) as usize;
                self.straddlers[n_straddlers] = t as u32;
                n_straddlers += (last & (new == SIDE_BOTH)) as usize;
            }
        }
        (n_left, n_right, n_straddlers)
    }

    /// New events (`self.fresh`, cleared first) of the first `n_straddlers` straddlers from
    /// their clipped parts on each side, and which of their parent's events each part keeps.
    /// Returns how many parts went (left, right).
    fn clip_straddlers(&mut self, n_straddlers: usize, s: &Split, bounds: &Aabb) -> (usize, usize) {
        let (mut n_left, mut n_right) = (0usize, 0usize);
        let straddlers = std::mem::take(&mut self.straddlers);
        for side in self.fresh.iter_mut() {
            for l in side.iter_mut() {
                l.clear();
            }
        }
        // A part of a straddler keeps its parent's event for a bound that the part shares with
        // the whole triangle (the vertex that makes it lies in the part): that event bounds the
        // part as tightly as a new one would, and needs no sorting or merging. Bounds the split
        // changed get new events from the part's widened bounds, with START < END for a
        // triangle that is not flat on the axis, so a kept START and a new END can never swap
        // places in a list. A triangle flat on an axis always gets new events there: widened,
        // a wall on the node's face becomes a thin slab the sweep can cut off into a leaf of its
        // own, which traced the benchmark room 8 % faster than keeping its exact PLANAR event.
        if n_straddlers > 0 {
            let halves = split_box(bounds, s.axis, s.pos);
            for &t in &straddlers[..n_straddlers] {
                let tri = &self.tris[t as usize];
                let (lo, hi) = (tri[0].min(tri[1]).min(tri[2]), tri[0].max(tri[1]).max(tri[2]));
                let mut keep = 0u16;
                for (part, (exact, half)) in split_parts(tri, bounds, s.axis, s.pos).iter().zip(&halves).enumerate() {
                    if exact.is_empty() {
                        continue;
                    }
                    let wide = widen(*exact, tri, half);
                    for k in 0..3 {
                        let bit = |kind: u64| 1u16 << (KEEP_SHIFT + 6 * part as u32 + 2 * k as u32 + kind as u32 / 2);
                        if lo[k] == hi[k] {
                            push_events(&mut self.fresh[part][k], t, &wide, k);
                            continue;
                        }
                        let solid = exact.min[k] < exact.max[k];
                        if solid && exact.min[k] == lo[k] {
                            keep |= bit(START);
                        } else {
                            self.fresh[part][k].push(Event::new(wide.min[k], t, START));
                        }
                        if solid && exact.max[k] == hi[k] {
                            keep |= bit(END);
                        } else {
                            // Above the START, kept or new (a kept one lies at or below the
                            // exact minimum, below the maximum of a solid part).
                            let end = if wide.max[k] > wide.min[k] { wide.max[k] } else { wide.max[k].next_up() };
                            self.fresh[part][k].push(Event::new(end, t, END));
                        }
                    }
                    if part == 0 {
                        n_left += 1;
                    } else {
                        n_right += 1;
                    }
                }
                self.side[t as usize] = SIDE_BOTH | keep;
            }
            for side in self.fresh.iter_mut() {
                for l in side.iter_mut() {
                    l.sort_unstable();
                }
            }
        }
        self.straddlers = straddlers;
        (n_left, n_right)
    }

    /// The children's event lists, appended to the arena: (left, right).
    fn write_children(&mut self, lists: &Lists) -> [Lists; 2] {
        // Children's lists in one pass over the parent's: each event is written to both sides'
        // scratch and kept by the side it belongs to (selected, not branched on: on the other
        // axes the side is a coin toss per event), and each side's fresh events go in before
        // the first parent event above them. The scratch is then copied onto the arena, left
        // list before right list per axis.
        let mut out: [Lists; 2] = [[0..0, 0..0, 0..0], [0..0, 0..0, 0..0]];
        let mut parts = std::mem::take(&mut self.parts);
        for k in 0..3 {
            let src = lists[k].clone();
            let [part_l, part_r] = &mut parts;
            let [fresh_l, fresh_r] = [&self.fresh[0][k][..], &self.fresh[1][k][..]];
            let need = src.len() + fresh_l.len().max(fresh_r.len());
            // Grown, never shrunk: a shrink would make the next larger node zero-fill again.
            if part_l.len() < need {
                part_l.resize(need, Event(0));
                part_r.resize(need, Event(0));
            }
            let (keep_l_shift, keep_r_shift) = (KEEP_SHIFT + 2 * k as u32, KEEP_SHIFT + 6 + 2 * k as u32);
            let (mut nl, mut nr, mut fl, mut fr) = (0usize, 0usize, 0usize, 0usize);
            let (part_l, part_r, side) = (&mut part_l[..], &mut part_r[..], &self.side[..]);
            for &e in &self.arena[src] {
                while fl < fresh_l.len() && fresh_l[fl] < e {
                    part_l[nl] = fresh_l[fl];
                    nl += 1;
                    fl += 1;
                }
                while fr < fresh_r.len() && fresh_r[fr] < e {
                    part_r[nr] = fresh_r[fr];
                    nr += 1;
                    fr += 1;
                }
                let state = side[e.tri()];
                let kind = e.kind() as u32 / 2;
                let keep_l = (state >> (keep_l_shift + kind)) & 1 != 0;
                let keep_r = (state >> (keep_r_shift + kind)) & 1 != 0;
                part_l[nl] = e;
                part_r[nr] = e;
                nl += ((state & SIDE_MASK == SIDE_LEFT) | keep_l) as usize;
                nr += ((state & SIDE_MASK == SIDE_RIGHT) | keep_r) as usize;
            }
            let start = self.arena.len();
            self.arena.extend_from_slice(&part_l[..nl]);
            self.arena.extend_from_slice(&fresh_l[fl..]);
            out[0][k] = start..self.arena.len();
            let start = self.arena.len();
            self.arena.extend_from_slice(&part_r[..nr]);
            self.arena.extend_from_slice(&fresh_r[fr..]);
            out[1][k] = start..self.arena.len();
        }
        self.parts = parts;
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_radix_sort_gives_the_full_order_of_events_pushed_in_triangle_order() {
        let mut r = crate::sampling::Rng::new(5, 5);
        for n in [0usize, 1, 7, 1000, 50_000] {
            let mut list = Vec::new();
            for t in 0..n as u32 {
                // Few distinct positions, so equal keys are common; negative and zero too.
                let q = |x: f32| (x * 40.0).round() / 8.0 - 2.0;
                let (a, b) = (q(r.next_f32()), q(r.next_f32()));
                let bounds = Aabb::new(Vec3::splat(a.min(b)), Vec3::splat(a.max(b)));
                push_events(&mut list, t, &bounds, 0);
            }
            let mut want = list.clone();
            want.sort_unstable();
            let mut scratch = Vec::new();
            sort_by_position_and_kind(&mut list, &mut scratch);
            assert_eq!(list, want, "n = {n}");
        }
    }

    #[test]
    fn event_keys_order_by_position_then_kind() {
        let a = Event::new(-1.5, 7, START);
        let b = Event::new(-1.5, 3, END);
        let c = Event::new(0.25, 1, PLANAR);
        let d = Event::new(-0.0, 2, START);
        assert!(b < a && a < d && d < c);
        assert_eq!(a.pos(), -1.5);
        assert_eq!(a.tri(), 7);
        assert_eq!(a.kind(), START);
        assert_eq!(d.pos(), 0.0);
        for x in [-3.0e7f32, -1.0, -1e-30, 0.0, 1e-30, 2.5, 7.0e9] {
            assert_eq!(unordered(ordered(x)), x);
        }
    }
}
