//! A bundle's leaf test turned around: one triangle against all eight lanes at once (AVX2),
//! where [`super::packet`] tests four triangles against one ray.
//!
//! The lanes of a gather bundle mostly share their ray's dominant axis, and then a triangle's
//! edge functions for all of them are one register each: the triangle's vertices are broadcast
//! and every lane applies its own shear. Each lane does the arithmetic of the one-triangle test
//! ([`crate::geometry::intersect_triangle_kz`]) in the same order, without fused multiply-adds,
//! and meets the leaf's triangles in the leaf's order, so it finds the same hits bit for bit.
//! Lanes of different dominant axes take one pass over the leaf per axis.
//! Where only one or two lanes of an axis reach a leaf, it is tested for each of them in turn, as
//! the single walk tests it (eight triangles per pass), with the same hits.

#![cfg(target_arch = "x86_64")]

use super::bundle::{LaneF32, Mask, BUNDLE_LANES};
use super::node::KdNode;
use super::packet::relative;
use super::traverse::RayHit;
use super::KdTree;
use crate::geometry::{hit_from_edge_functions, intersect_triangle_kz, RayPrecomp};
use glam::Vec3;
use std::arch::x86_64::*;

/// The lanes' shear constants as registers, for lanes that share the dominant axis.
pub(super) struct Shear {
    sx: __m256,
    sy: __m256,
}

impl Shear {
    /// The shear of `pre`'s lanes.
    #[target_feature(enable = "avx2")]
    pub(super) fn new(pre: &[RayPrecomp; BUNDLE_LANES]) -> Shear {
        let (sx, sy): (LaneF32, LaneF32) = (pre.map(|p| p.sx), pre.map(|p| p.sy));
        // SAFETY: arrays of exactly eight f32.
        unsafe { Shear { sx: _mm256_loadu_ps(sx.as_ptr()), sy: _mm256_loadu_ps(sy.as_ptr()) } }
    }
}

impl KdTree {
    /// Tests a leaf's triangles in order against each lane in `mask`, all of whose rays have
    /// dominant axis `KZ`: the hits [`KdTree::test_leaf`] finds.
    #[target_feature(enable = "avx2")]
    #[allow(clippy::too_many_arguments)]
    pub(super) fn test_leaf_lanes_avx2<const ANY: bool, const KZ: usize>(&self, node: &KdNode, origin: Vec3, pre: &[RayPrecomp; BUNDLE_LANES], shear: &Shear, mask: Mask, best_t: &mut LaneF32, keep: &impl Fn(u32, f32, f32) -> bool, hits: &mut [Option<RayHit>], done: &mut Mask) {
        let (kx, ky) = ((KZ + 1) % 3, (KZ + 2) % 3);
        let mut testing = mask;
        for p in self.leaf_packets_of(node) {
            let rel = relative(p, origin);
            for tri in 0..p.len() {
                // Vertex k's sheared coordinates in every lane: (x, y) - s·z.
                macro_rules! sheared {
                    ($k:expr) => {{
                        let z = _mm256_set1_ps(rel[$k][KZ][tri]);
                        (_mm256_sub_ps(_mm256_set1_ps(rel[$k][kx][tri]), _mm256_mul_ps(shear.sx, z)), _mm256_sub_ps(_mm256_set1_ps(rel[$k][ky][tri]), _mm256_mul_ps(shear.sy, z)))
                    }};
                }
                let ((ax, ay), (bx, by), (cx, cy)) = (sheared!(0), sheared!(1), sheared!(2));
                let u = _mm256_sub_ps(_mm256_mul_ps(cx, by), _mm256_mul_ps(cy, bx));
                let v = _mm256_sub_ps(_mm256_mul_ps(ax, cy), _mm256_mul_ps(ay, cx));
                let w = _mm256_sub_ps(_mm256_mul_ps(bx, ay), _mm256_mul_ps(by, ax));
                let z = _mm256_setzero_ps();
                // Lanes where any of the three edge functions compares with zero by `$cmp`.
                macro_rules! any_of {
                    ($cmp:ident) => {
                        _mm256_movemask_ps(_mm256_or_ps(_mm256_or_ps(_mm256_cmp_ps::<$cmp>(u, z), _mm256_cmp_ps::<$cmp>(v, z)), _mm256_cmp_ps::<$cmp>(w, z))) as Mask
                    };
                }
                let zeros = any_of!(_CMP_EQ_OQ);
                let mixed = any_of!(_CMP_LT_OQ) & any_of!(_CMP_GT_OQ);
                let mut candidates = (!mixed | zeros) & testing;
                if candidates == 0 {
                    continue;
                }
                let (mut ul, mut vl, mut wl) = ([0.0f32; BUNDLE_LANES], [0.0f32; BUNDLE_LANES], [0.0f32; BUNDLE_LANES]);
                // SAFETY: arrays of exactly eight f32.
                unsafe {
                    _mm256_storeu_ps(ul.as_mut_ptr(), u);
                    _mm256_storeu_ps(vl.as_mut_ptr(), v);
                    _mm256_storeu_ps(wl.as_mut_ptr(), w);
                }
                let zs = [rel[0][KZ][tri], rel[1][KZ][tri], rel[2][KZ][tri]];
                while candidates != 0 {
                    let l = candidates.trailing_zeros() as usize;
                    candidates &= candidates - 1;
                    let found = if zeros & (1 << l) != 0 {
                        // The double-precision recomputation of the one-triangle test.
                        intersect_triangle_kz::<KZ>(origin, &pre[l], best_t[l], p.vertex(0, tri), p.vertex(1, tri), p.vertex(2, tri))
                    } else {
                        hit_from_edge_functions(ul[l], vl[l], wl[l], zs, pre[l].sz, best_t[l])
                    };
                    let Some(h) = found else { continue };
                    let prim = p.prims()[tri];
                    if !keep(prim, h.u, h.v) {
                        continue;
                    }
                    best_t[l] = h.t;
                    hits[l] = Some(RayHit { t: h.t, u: h.u, v: h.v, prim });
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

    /// Tests a leaf against each lane in `mask` in turn, as the single walk tests it
    /// ([`KdTree::test_leaf_ray`]: eight triangles against the lane's ray per pass). For one or
    /// two lanes this is fewer passes than [`KdTree::test_leaf_lanes_avx2`], whose every pass is
    /// one triangle for all eight lanes however few of them are left; the hits are the same
    /// (each lane meets the leaf's triangles in the leaf's order with the one-triangle test's
    /// arithmetic either way).
    #[target_feature(enable = "avx2")]
    #[allow(clippy::too_many_arguments)]
    pub(super) fn test_leaf_each_lane_avx2<const ANY: bool, const KZ: usize>(&self, node: &KdNode, origin: Vec3, pre: &[RayPrecomp; BUNDLE_LANES], mask: Mask, best_t: &mut LaneF32, keep: &impl Fn(u32, f32, f32) -> bool, hits: &mut [Option<RayHit>], done: &mut Mask) {
        let mut lanes = mask;
        while lanes != 0 {
            let l = lanes.trailing_zeros() as usize;
            lanes &= lanes - 1;
            if let Some((h, _)) = self.test_leaf_ray::<KZ, ANY, true>(node, origin, &pre[l], &mut best_t[l], keep) {
                hits[l] = Some(RayHit { t: h.t, u: h.u, v: h.v, prim: h.prim });
                if ANY {
                    *done |= 1 << l;
                }
            }
        }
    }
}
