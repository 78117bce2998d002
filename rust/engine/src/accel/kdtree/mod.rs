//! SAH kd-tree over triangles: built by the Wald–Havran event sweep ([`build`]), traversed front
//! to back with a stack ([`traverse`]), checked by [`KdTree::validate`].

mod build;
mod bundle;
mod bundle_leaf;
mod clip;
mod node;
mod packet;
mod traverse;

use crate::geometry::Aabb;
use glam::Vec3;
use node::KdNode;

pub use bundle::BUNDLE_LANES;
pub use traverse::{Occluder, RayHit};

/// Deepest tree the traversal stack can hold.
pub const MAX_TREE_DEPTH: u32 = 60;

/// Cost model and limits of the build.
///
/// Wald and Havran use K_T = 15, K_I = 20, λ = 0.8. Measured on the 63k-triangle benchmark
/// room (benches/kdtree.rs), trees built with K_T = 60 and λ = 0.9 traced incoherent rays as
/// fast (within the run-to-run noise) with a quarter of the nodes, and built 2.5× faster. Since
/// leaves test their triangles four at a time, a triangle in a leaf costs less than K_I says,
/// and K_T = 100 traces as fast again (2.34 against 2.31 M rays/s in the 63k room, 1.59–1.67
/// against 1.58–1.59 in a 1M-triangle one) with half the nodes of K_T = 60 and a fifth less
/// build time; those are the defaults.
#[derive(Clone, Debug, PartialEq)]
pub struct KdTreeParams {
    /// Cost of one traversal step, in the units of `intersection_cost`. Default 100.
    pub traversal_cost: f32,
    /// Cost of one ray–triangle test. Default 20.
    pub intersection_cost: f32,
    /// Factor (< 1) on the cost of a split that cuts off empty space. Default 0.9.
    pub empty_bonus: f32,
    /// Depth limit; `None` = 8 + 1.3·log2(N) (pbrt's rule), never above [`MAX_TREE_DEPTH`].
    pub max_depth: Option<u32>,
    /// Expected triangles per leaf, only to size allocations. Default 2.
    pub max_leaf_hint: usize,
}

impl Default for KdTreeParams {
    fn default() -> Self {
        Self { traversal_cost: 100.0, intersection_cost: 20.0, empty_bonus: 0.9, max_depth: None, max_leaf_hint: 4 }
    }
}

impl KdTreeParams {
    pub fn validate(&self) -> Result<(), String> {
        if !(self.traversal_cost > 0.0 && self.traversal_cost.is_finite()) {
            return Err(format!("kd-tree traversal_cost must be > 0, got {}", self.traversal_cost));
        }
        if !(self.intersection_cost > 0.0 && self.intersection_cost.is_finite()) {
            return Err(format!("kd-tree intersection_cost must be > 0, got {}", self.intersection_cost));
        }
        if !(self.empty_bonus > 0.0 && self.empty_bonus <= 1.0) {
            return Err(format!("kd-tree empty_bonus must be in (0, 1], got {}", self.empty_bonus));
        }
        if let Some(d) = self.max_depth {
            if d > MAX_TREE_DEPTH {
                return Err(format!("kd-tree max_depth must be <= {MAX_TREE_DEPTH}, got {d}"));
            }
        }
        Ok(())
    }
}

/// Figures of a built tree.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct KdTreeStats {
    pub nodes: usize,
    pub leaves: usize,
    pub empty_leaves: usize,
    /// Triangle references in leaves (a straddling triangle is referenced more than once).
    pub references: usize,
    pub max_depth: u32,
    /// Bytes held by nodes, references and triangle vertices.
    pub bytes: usize,
}

/// A kd-tree over a triangle soup. Triangle `i` of the input is reported as `prim = i`.
pub struct KdTree {
    /// Leaves hold the index of their first packet in `leaf_packets` (not of a triangle list:
    /// a leaf's triangles are one load away from the node).
    nodes: Vec<KdNode>,
    tris: Vec<[Vec3; 3]>,
    /// Each leaf's triangles (their vertices, not indices: a leaf reads consecutive memory) in
    /// packets of four.
    leaf_packets: Vec<packet::TriPacket>,
    bounds: Aabb,
    max_depth: u32,
}

impl KdTree {
    /// Builds the tree. Triangles with non-finite vertices must be removed by the caller
    /// (scene validation does); zero-area triangles are harmless but never hit.
    pub fn build(tris: Vec<[Vec3; 3]>, params: &KdTreeParams) -> KdTree {
        Self::build_reporting(tris, params, &|_| {})
    }

    /// [`KdTree::build`], calling `report` with the finished fraction of the build (0 to 1, in
    /// steps of 1 %) from the threads that build it.
    pub fn build_reporting(tris: Vec<[Vec3; 3]>, params: &KdTreeParams, report: &(dyn Fn(f32) + Sync)) -> KdTree {
        let mut bounds = Aabb::EMPTY;
        for t in &tris {
            for v in t {
                bounds.grow(*v);
            }
        }
        if tris.is_empty() {
            return KdTree { nodes: vec![KdNode::leaf(0, 0)], tris, leaf_packets: vec![], bounds, max_depth: 0 };
        }
        let progress = build::BuildProgress::new(report);
        let built = build::build(&tris, &bounds, params, &progress);
        // Sized once: grown by doubling, the packets (about a tenth of a kilobyte per leaf)
        // were copied over and over.
        let packets: usize = built.nodes.iter().filter(|n| n.is_leaf()).map(|n| (n.prim_count() as usize).div_ceil(packet::LANES)).sum();
        let mut leaf_packets = Vec::with_capacity(packets);
        let mut nodes = built.nodes;
        for node in nodes.iter_mut() {
            if node.is_leaf() {
                let first_packet = leaf_packets.len() as u32;
                let range = node.first_prim() as usize..(node.first_prim() + node.prim_count()) as usize;
                for ids in built.prims[range].chunks(packet::LANES) {
                    let mut vertices = [[Vec3::ZERO; 3]; packet::LANES];
                    for (v, &p) in vertices.iter_mut().zip(ids) {
                        *v = tris[p as usize];
                    }
                    leaf_packets.push(packet::TriPacket::new(&vertices[..ids.len()], ids));
                }
                *node = KdNode::leaf(first_packet, node.prim_count());
            }
        }
        KdTree { nodes, tris, leaf_packets, bounds, max_depth: built.max_depth_reached }
    }

    pub fn bounds(&self) -> Aabb {
        self.bounds
    }

    pub fn triangle(&self, prim: u32) -> &[Vec3; 3] {
        &self.tris[prim as usize]
    }

    pub fn triangle_count(&self) -> usize {
        self.tris.len()
    }

    pub fn stats(&self) -> KdTreeStats {
        let leaves = self.nodes.iter().filter(|n| n.is_leaf()).count();
        let empty = self.nodes.iter().filter(|n| n.is_leaf() && n.prim_count() == 0).count();
        KdTreeStats {
            nodes: self.nodes.len(),
            leaves,
            empty_leaves: empty,
            references: self.leaf_packets.iter().map(|p| p.prims().len()).sum(),
            max_depth: self.max_depth,
            bytes: self.nodes.len() * std::mem::size_of::<KdNode>()
                + self.tris.len() * std::mem::size_of::<[Vec3; 3]>()
                + self.leaf_packets.len() * std::mem::size_of::<packet::TriPacket>(),
        }
    }

    /// The indices in `leaf_packets` of a leaf's packets.
    #[inline(always)]
    fn packet_range(leaf: &KdNode) -> std::ops::Range<usize> {
        let first = leaf.first_packet() as usize;
        first..first + (leaf.prim_count() as usize).div_ceil(packet::LANES)
    }

    /// Asks the cache for the first packets of `node` when it is a leaf with triangles, so that
    /// a walk that learns of a leaf a step before it tests it (a child loaded with its sibling)
    /// does not wait for its triangles from memory.
    #[inline(always)]
    fn prefetch_leaf(&self, node: KdNode) {
        #[cfg(target_arch = "x86_64")]
        if node.is_leaf() && node.prim_count() > 0 {
            use std::arch::x86_64::{_mm_prefetch, _MM_HINT_T0};
            let first = self.leaf_packets.as_ptr().wrapping_add(node.first_packet() as usize) as *const i8;
            // A packet spans three cache lines; the first two packets are asked for. (A prefetch
            // never faults, so a line past the end of the packets is harmless.)
            for line in 0..(2 * std::mem::size_of::<packet::TriPacket>()).div_ceil(64) {
                // SAFETY: prefetching reads nothing and cannot fault.
                unsafe { _mm_prefetch::<_MM_HINT_T0>(first.wrapping_add(64 * line)) };
            }
        }
    }

    /// A leaf's triangle packets.
    #[inline(always)]
    fn leaf_packets_of(&self, leaf: &KdNode) -> &[packet::TriPacket] {
        &self.leaf_packets[Self::packet_range(leaf)]
    }

    /// A leaf's triangle ids, in its order; `None` when its packets are out of range or do not
    /// hold exactly its triangle count.
    fn leaf_prims(&self, leaf: &KdNode) -> Option<Vec<u32>> {
        let packets = self.leaf_packets.get(Self::packet_range(leaf))?;
        let ids: Vec<u32> = packets.iter().flat_map(|p| p.prims().iter().copied()).collect();
        (ids.len() == leaf.prim_count() as usize).then_some(ids)
    }

    /// Checks the structure: child and primitive indices in range, split planes inside their
    /// node, every referenced triangle overlapping its leaf, and every triangle referenced by
    /// every leaf its clipped part overlaps with positive area (so no ray can miss it).
    pub fn validate(&self) -> Result<(), String> {
        let mut seen = vec![false; self.tris.len()];
        let mut leaf_regions: Vec<(Aabb, Vec<u32>)> = Vec::new();
        let mut stack = vec![(0u32, self.bounds, 0u32)];
        let mut visited = 0usize;
        while let Some((i, b, depth)) = stack.pop() {
            visited += 1;
            let node = self.nodes.get(i as usize).ok_or(format!("node index {i} out of range"))?;
            if depth > MAX_TREE_DEPTH {
                return Err(format!("depth {depth} exceeds the traversal stack"));
            }
            if node.is_leaf() {
                let members = self.leaf_prims(node).ok_or(format!("leaf {i}: its {} triangles are not in packets {}.. of {}", node.prim_count(), node.first_packet(), self.leaf_packets.len()))?;
                for &p in &members {
                    let t = self.tris.get(p as usize).ok_or(format!("leaf {i} references triangle {p}"))?;
                    if clip::clipped_triangle_bounds(t, &b).is_empty() {
                        return Err(format!("leaf {i} references triangle {p}, which does not overlap it"));
                    }
                    seen[p as usize] = true;
                }
                leaf_regions.push((b, members));
            } else {
                let (axis, split) = (node.axis(), node.split());
                if !(split >= b.min[axis] && split <= b.max[axis]) {
                    return Err(format!("node {i}: split {split} outside [{}, {}]", b.min[axis], b.max[axis]));
                }
                let c = node.children();
                if c as usize + 1 >= self.nodes.len() || c <= i {
                    return Err(format!("node {i}: bad children index {c}"));
                }
                let mut lb = b;
                lb.max[axis] = split;
                let mut rb = b;
                rb.min[axis] = split;
                stack.push((c, lb, depth + 1));
                stack.push((c + 1, rb, depth + 1));
            }
        }
        // The padding node after the root is never reached.
        if visited + 1 != self.nodes.len() && !(self.nodes.len() == 1 && visited == 1) {
            return Err(format!("{} nodes reachable of {}", visited, self.nodes.len()));
        }
        // Completeness: a triangle must be in every leaf it overlaps in more than the leaf's
        // boundary (touching along a face is the neighbour's business). A part thinner than a
        // few ulps of the coordinates is a touch too: clipping rounds.
        for (b, members) in &leaf_regions {
            for (ti, t) in self.tris.iter().enumerate() {
                let cb = clip::clipped_triangle_bounds(t, b);
                if cb.is_empty() {
                    continue;
                }
                let magnitude = t.iter().fold(b.min.abs().max(b.max.abs()), |m, v| m.max(v.abs())).max_element();
                let tol = magnitude * (16.0 * f32::EPSILON);
                let required = (0..3).all(|k| cb.max[k] - cb.min[k] > tol || (cb.min[k] > b.min[k] && cb.min[k] < b.max[k]));
                if required && !members.contains(&(ti as u32)) {
                    return Err(format!("triangle {ti} overlaps the leaf at {b:?} (its part there: {cb:?}) but is not in it"));
                }
            }
        }
        if let Some(missing) = seen.iter().enumerate().find(|(i, s)| !**s && {
            let t = &self.tris[*i];
            let e = Aabb::from_points(t.iter()).extent();
            e.x + e.y + e.z > 0.0
        }) {
            return Err(format!("triangle {} is in no leaf", missing.0));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests;
#[cfg(test)]
mod bundle_tests;
