//! SAH kd-tree construction by the O(N log N) event sweep of Wald and Havran (2006).
//!
//! Each node keeps, per axis, its triangles' start/end/planar events sorted by position. One
//! sweep per axis finds the cheapest split under the surface area heuristic; the lists are then
//! split in order (no re-sorting) and only the triangles that straddle the plane get new events,
//! from their clipped bounds, sorted and merged in. Every level therefore costs O(N).

use super::clip::conservative_clipped_bounds;
use super::node::{KdNode, MAX_NODE_FIELD};
use super::KdTreeParams;
use crate::geometry::Aabb;
use glam::Vec3;

const END: u32 = 0;
const PLANAR: u32 = 1;
const START: u32 = 2;

/// One event: a triangle's bound along one axis. `code = tri << 2 | kind`.
#[derive(Clone, Copy, Debug)]
struct Event {
    pos: f32,
    code: u32,
}

impl Event {
    #[inline(always)]
    fn new(pos: f32, tri: u32, kind: u32) -> Self {
        Self { pos, code: (tri << 2) | kind }
    }
    #[inline(always)]
    fn tri(&self) -> usize {
        (self.code >> 2) as usize
    }
    #[inline(always)]
    fn kind(&self) -> u32 {
        self.code & 3
    }
    /// Sort key: position, then end < planar < start at equal positions (the sweep relies on
    /// this order).
    #[inline(always)]
    fn key(&self) -> u64 {
        let b = self.pos.to_bits();
        let ordered = if b & 0x8000_0000 != 0 { !b } else { b | 0x8000_0000 };
        ((ordered as u64) << 32) | self.kind() as u64
    }
}

type Events = [Vec<Event>; 3];

const SIDE_BOTH: u8 = 0;
const SIDE_LEFT: u8 = 1;
const SIDE_RIGHT: u8 = 2;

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

struct Builder<'a> {
    tris: &'a [[Vec3; 3]],
    params: &'a KdTreeParams,
    nodes: Vec<KdNode>,
    prims: Vec<u32>,
    side: Vec<u8>,
    max_depth: u32,
    max_depth_reached: u32,
}

pub(super) fn build(tris: &[[Vec3; 3]], bounds: &Aabb, params: &KdTreeParams) -> BuiltTree {
    let n = tris.len();
    let max_depth = params
        .max_depth
        .unwrap_or_else(|| (8.0 + 1.3 * (n.max(1) as f32).log2()).round() as u32)
        .min(super::MAX_TREE_DEPTH);
    let mut events: Events = [Vec::with_capacity(2 * n), Vec::with_capacity(2 * n), Vec::with_capacity(2 * n)];
    let mut live = 0usize;
    for (i, t) in tris.iter().enumerate() {
        let b = Aabb::from_points(t.iter()).intersection(bounds);
        if b.is_empty() {
            continue;
        }
        live += 1;
        push_events(&mut events, i as u32, &b);
    }
    for list in events.iter_mut() {
        list.sort_unstable_by_key(Event::key);
    }
    let mut b = Builder {
        tris,
        params,
        nodes: Vec::with_capacity(2 * n / params.max_leaf_hint.max(1) + 16),
        prims: Vec::with_capacity(2 * n),
        side: vec![SIDE_BOTH; n],
        max_depth,
        max_depth_reached: 0,
    };
    b.nodes.push(KdNode::PLACEHOLDER);
    b.nodes.push(KdNode::leaf(0, 0)); // padding after the root, never reached
    b.build_node(0, events, live, *bounds, 0);
    BuiltTree { nodes: b.nodes, prims: b.prims, max_depth_reached: b.max_depth_reached }
}

fn push_events(events: &mut Events, tri: u32, b: &Aabb) {
    for (k, list) in events.iter_mut().enumerate() {
        if b.min[k] == b.max[k] {
            list.push(Event::new(b.min[k], tri, PLANAR));
        } else {
            list.push(Event::new(b.min[k], tri, START));
            list.push(Event::new(b.max[k], tri, END));
        }
    }
}

impl Builder<'_> {
    /// Builds the subtree of `events` into the (already allocated) node `slot`.
    fn build_node(&mut self, slot: usize, events: Events, n: usize, bounds: Aabb, depth: u32) {
        self.max_depth_reached = self.max_depth_reached.max(depth);
        let leaf_cost = self.params.intersection_cost * n as f32;
        let split = if n > 1 && depth < self.max_depth { self.find_split(&events, n, &bounds) } else { None };
        let split = match split {
            Some(s) if s.cost < leaf_cost => s,
            _ => {
                self.nodes[slot] = self.make_leaf(&events);
                return;
            }
        };
        let (left, right, n_left, n_right) = self.split_events(events, &split, &bounds);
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
        self.build_node(children, left, n_left, left_bounds, depth + 1);
        self.build_node(children + 1, right, n_right, right_bounds, depth + 1);
    }

    fn make_leaf(&mut self, events: &Events) -> KdNode {
        let first = self.prims.len() as u32;
        for e in &events[0] {
            if e.kind() != END {
                self.prims.push(e.tri() as u32);
            }
        }
        let count = self.prims.len() as u32 - first;
        KdNode::leaf(first, count)
    }

    /// The SAH sweep over every axis; `None` when no axis has room for a split.
    fn find_split(&self, events: &Events, n: usize, bounds: &Aabb) -> Option<Split> {
        let p = self.params;
        let ext = bounds.extent();
        let area = bounds.surface_area();
        if !(area > 0.0) {
            return None;
        }
        let inv_area = 1.0 / area;
        let mut best: Option<Split> = None;
        for k in 0..3 {
            let (a, b) = ((k + 1) % 3, (k + 2) % 3);
            let cross = ext[a] * ext[b];
            let sum = ext[a] + ext[b];
            let (lo, hi) = (bounds.min[k], bounds.max[k]);
            if !(hi > lo) {
                continue;
            }
            let ev = &events[k];
            let (mut nl, mut nr) = (0usize, n);
            let mut i = 0;
            while i < ev.len() {
                let pos = ev[i].pos;
                let (mut pe, mut pp, mut ps) = (0usize, 0usize, 0usize);
                while i < ev.len() && ev[i].pos == pos && ev[i].kind() == END {
                    pe += 1;
                    i += 1;
                }
                while i < ev.len() && ev[i].pos == pos && ev[i].kind() == PLANAR {
                    pp += 1;
                    i += 1;
                }
                while i < ev.len() && ev[i].pos == pos && ev[i].kind() == START {
                    ps += 1;
                    i += 1;
                }
                nr -= pp + pe;
                if pos > lo && pos < hi {
                    let pl = 2.0 * (cross + (pos - lo) * sum) * inv_area;
                    let pr = 2.0 * (cross + (hi - pos) * sum) * inv_area;
                    let cost_of = |l: usize, r: usize| {
                        let bonus = if l == 0 || r == 0 { p.empty_bonus } else { 1.0 };
                        bonus * (p.traversal_cost + p.intersection_cost * (pl * l as f32 + pr * r as f32))
                    };
                    let c_left = cost_of(nl + pp, nr);
                    let c_right = cost_of(nl, nr + pp);
                    let (cost, planar_left) = if c_left <= c_right { (c_left, true) } else { (c_right, false) };
                    if best.as_ref().map_or(true, |b| cost < b.cost) {
                        best = Some(Split { axis: k, pos, planar_left, cost });
                    }
                }
                nl += ps + pp;
            }
        }
        best
    }

    /// Classifies the node's triangles against the split and splits the event lists in order,
    /// re-bounding the straddlers by clipping. Returns (left, right, n_left, n_right).
    fn split_events(&mut self, events: Events, s: &Split, bounds: &Aabb) -> (Events, Events, usize, usize) {
        let side = &mut self.side;
        for e in &events[s.axis] {
            side[e.tri()] = SIDE_BOTH;
        }
        for e in &events[s.axis] {
            let t = e.tri();
            match e.kind() {
                END if e.pos <= s.pos => side[t] = SIDE_LEFT,
                START if e.pos >= s.pos => side[t] = SIDE_RIGHT,
                PLANAR => {
                    side[t] = if e.pos < s.pos || (e.pos == s.pos && s.planar_left) { SIDE_LEFT } else { SIDE_RIGHT }
                }
                _ => {}
            }
        }
        let mut straddlers = Vec::new();
        let (mut n_left, mut n_right) = (0usize, 0usize);
        for e in &events[s.axis] {
            if e.kind() != END {
                match side[e.tri()] {
                    SIDE_LEFT => n_left += 1,
                    SIDE_RIGHT => n_right += 1,
                    _ => straddlers.push(e.tri() as u32),
                }
            }
        }
        let mut left: Events = Default::default();
        let mut right: Events = Default::default();
        for k in 0..3 {
            let src = &events[k];
            let mut l = Vec::with_capacity(src.len() * (n_left + straddlers.len()) / (n_left + n_right + straddlers.len()).max(1) + 8);
            let mut r = Vec::with_capacity(src.len() * (n_right + straddlers.len()) / (n_left + n_right + straddlers.len()).max(1) + 8);
            for e in src {
                match side[e.tri()] {
                    SIDE_LEFT => l.push(*e),
                    SIDE_RIGHT => r.push(*e),
                    _ => {}
                }
            }
            left[k] = l;
            right[k] = r;
        }
        drop(events);
        if !straddlers.is_empty() {
            let mut lb = *bounds;
            lb.max[s.axis] = s.pos;
            let mut rb = *bounds;
            rb.min[s.axis] = s.pos;
            let mut new_left: Events = Default::default();
            let mut new_right: Events = Default::default();
            for &t in &straddlers {
                let tri = &self.tris[t as usize];
                let cl = conservative_clipped_bounds(tri, &lb);
                if !cl.is_empty() {
                    push_events(&mut new_left, t, &cl);
                    n_left += 1;
                }
                let cr = conservative_clipped_bounds(tri, &rb);
                if !cr.is_empty() {
                    push_events(&mut new_right, t, &cr);
                    n_right += 1;
                }
            }
            for k in 0..3 {
                new_left[k].sort_unstable_by_key(Event::key);
                new_right[k].sort_unstable_by_key(Event::key);
                left[k] = merge(std::mem::take(&mut left[k]), &new_left[k]);
                right[k] = merge(std::mem::take(&mut right[k]), &new_right[k]);
            }
        }
        (left, right, n_left, n_right)
    }
}

/// Merges two lists sorted by [`Event::key`].
fn merge(a: Vec<Event>, b: &[Event]) -> Vec<Event> {
    if b.is_empty() {
        return a;
    }
    let mut out = Vec::with_capacity(a.len() + b.len());
    let (mut i, mut j) = (0, 0);
    while i < a.len() && j < b.len() {
        if a[i].key() <= b[j].key() {
            out.push(a[i]);
            i += 1;
        } else {
            out.push(b[j]);
            j += 1;
        }
    }
    out.extend_from_slice(&a[i..]);
    out.extend_from_slice(&b[j..]);
    out
}
