//! A leaf's triangles four at a time: packets in structure-of-arrays form, through which the
//! watertight test runs once for four triangles (the lane loops vectorise). What depends on the
//! ray's current closest hit is decided afterwards lane by lane, in the leaf's order, exactly
//! as the one-triangle test decides it, so hits are the same bits. Where the CPU has AVX2, two
//! packets of a leaf go through the test in one pass of eight lanes.

use crate::geometry::{hit_from_edge_functions, intersect_triangle_kz, RayPrecomp};
use glam::Vec3;

/// Triangles per packet (the SSE2 lane test below holds four).
pub const LANES: usize = 4;
const _: () = assert!(LANES == 4);

/// Up to [`LANES`] triangles: `v[vertex][axis][lane]`; lanes past `count` are padding.
#[derive(Clone, Copy, Debug)]
#[repr(C, align(16))]
pub struct TriPacket {
    v: [[[f32; LANES]; 3]; 3],
    prim: [u32; LANES],
    count: u32,
}

impl TriPacket {
    /// Packs `tris` (at most [`LANES`]) with their triangle ids.
    pub fn new(tris: &[[Vec3; 3]], prims: &[u32]) -> TriPacket {
        debug_assert!(tris.len() <= LANES && tris.len() == prims.len());
        let mut p = TriPacket { v: [[[0.0; LANES]; 3]; 3], prim: [u32::MAX; LANES], count: tris.len() as u32 };
        for (l, (t, &id)) in tris.iter().zip(prims).enumerate() {
            for (k, vertex) in t.iter().enumerate() {
                for axis in 0..3 {
                    p.v[k][axis][l] = vertex[axis];
                }
            }
            p.prim[l] = id;
        }
        p
    }

    /// The triangle ids it holds.
    pub fn prims(&self) -> &[u32] {
        &self.prim[..self.count as usize]
    }

    /// The number of triangles it holds.
    pub fn len(&self) -> usize {
        self.count as usize
    }

    /// Vertex `k` of triangle `l`.
    pub(super) fn vertex(&self, k: usize, l: usize) -> Vec3 {
        Vec3::new(self.v[k][0][l], self.v[k][1][l], self.v[k][2][l])
    }
}

/// A hit in a packet: distance, barycentrics of vertices 1 and 2, triangle id.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PacketHit {
    pub t: f32,
    pub u: f32,
    pub v: f32,
    pub prim: u32,
}

/// A packet's vertices relative to a ray origin, `[vertex][axis][lane]`: computed once for
/// all the rays of a bundle, which share their origin.
pub type Relative = [[[f32; LANES]; 3]; 3];

/// The packet's vertices minus `origin`.
#[inline(always)]
pub fn relative(p: &TriPacket, origin: Vec3) -> Relative {
    let o = origin.to_array();
    let mut r = [[[0.0f32; LANES]; 3]; 3];
    for k in 0..3 {
        for a in 0..3 {
            for l in 0..LANES {
                r[k][a][l] = p.v[k][a][l] - o[a];
            }
        }
    }
    r
}

/// Tests the packet's triangles in lane order against `best_t`, which each accepted hit
/// lowers; `accept(prim, u, v)` may refuse a hit at barycentrics `(u, v)` (it then changes
/// nothing). Returns the last accepted hit, or with `ANY` the first.
#[inline(always)]
pub fn intersect_packet<const KZ: usize, const ANY: bool>(
    p: &TriPacket,
    origin: Vec3,
    pre: &RayPrecomp,
    best_t: &mut f32,
    accept: &impl Fn(u32, f32, f32) -> bool,
) -> Option<PacketHit> {
    intersect_relative::<KZ, ANY>(p, &relative(p, origin), origin, pre, best_t, accept)
}

/// [`intersect_packet`] with the vertices already made relative to `origin` (`rel`).
#[inline(always)]
pub fn intersect_relative<const KZ: usize, const ANY: bool>(
    p: &TriPacket,
    rel: &Relative,
    origin: Vec3,
    pre: &RayPrecomp,
    best_t: &mut f32,
    accept: &impl Fn(u32, f32, f32) -> bool,
) -> Option<PacketHit> {
    let (kx, ky) = ((KZ + 1) % 3, (KZ + 2) % 3);
    let (mut u, mut v, mut w) = ([0.0f32; LANES], [0.0f32; LANES], [0.0f32; LANES]);
    let (az, bz, cz) = (rel[0][KZ], rel[1][KZ], rel[2][KZ]);
    for l in 0..LANES {
        let (ax, ay) = (rel[0][kx][l] - pre.sx * az[l], rel[0][ky][l] - pre.sy * az[l]);
        let (bx, by) = (rel[1][kx][l] - pre.sx * bz[l], rel[1][ky][l] - pre.sy * bz[l]);
        let (cx, cy) = (rel[2][kx][l] - pre.sx * cz[l], rel[2][ky][l] - pre.sy * cz[l]);
        u[l] = cx * by - cy * bx;
        v[l] = ax * cy - ay * cx;
        w[l] = bx * ay - by * ax;
    }
    // Lanes the ray can hit: edge functions of one sign, or one of them zero (left to the
    // double-precision recomputation). Most lanes fail here, all at once.
    let (candidates, zeros) = candidate_lanes(&u, &v, &w);
    let candidates = candidates & ((1u32 << p.count) - 1);
    let lanes = EdgeLanes { u, v, w, z: [az, bz, cz] };
    decide_candidates::<KZ, ANY, LANES>(std::slice::from_ref(p), candidates, zeros, &lanes, origin, pre, best_t, accept).map(|(h, _)| h)
}

/// Per lane: the edge functions, and the vertices' offsets from the origin along the dominant
/// axis (`z[vertex]`).
struct EdgeLanes<const N: usize> {
    u: [f32; N],
    v: [f32; N],
    w: [f32; N],
    z: [[f32; N]; 3],
}

/// Decides the candidate lanes (bit `i` of `candidates`: triangle `i % LANES` of
/// `packets[i / LANES]`) in lane order, as the one-triangle test decides each against
/// `best_t`, which each accepted hit lowers; lanes in `zeros` are recomputed in double
/// precision. Returns the last accepted hit, or with `ANY` the first, and its packet's index.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn decide_candidates<const KZ: usize, const ANY: bool, const N: usize>(
    packets: &[TriPacket],
    mut candidates: u32,
    zeros: u32,
    e: &EdgeLanes<N>,
    origin: Vec3,
    pre: &RayPrecomp,
    best_t: &mut f32,
    accept: &impl Fn(u32, f32, f32) -> bool,
) -> Option<(PacketHit, usize)> {
    let mut best = None;
    while candidates != 0 {
        let i = candidates.trailing_zeros() as usize;
        candidates &= candidates - 1;
        let (which, l) = (i / LANES, i % LANES);
        let q = &packets[which];
        let h = if zeros & (1 << i) != 0 {
            // The double-precision recomputation of the one-triangle test.
            intersect_triangle_kz::<KZ>(origin, pre, *best_t, q.vertex(0, l), q.vertex(1, l), q.vertex(2, l))
        } else {
            hit_from_edge_functions(e.u[i], e.v[i], e.w[i], [e.z[0][i], e.z[1][i], e.z[2][i]], pre.sz, *best_t)
        };
        if let Some(h) = h {
            if !accept(q.prim[l], h.u, h.v) {
                continue;
            }
            *best_t = h.t;
            best = Some((PacketHit { t: h.t, u: h.u, v: h.v, prim: q.prim[l] }, which));
            if ANY {
                return best;
            }
        }
    }
    best
}

/// Two packets of one leaf, `p[0]` then `p[1]`, in one pass of eight lanes (AVX2): the hits
/// that [`intersect_packet`] on each in turn finds, bit for bit. Each lane does the same
/// arithmetic in the same order (no fused multiply-adds), and the candidates are then decided
/// in the leaf's order, as the two calls decide them; which lanes are candidates does not
/// depend on `best_t`. Returns the hit with the index of its packet in `p`.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
pub fn intersect_pair_avx2<const KZ: usize, const ANY: bool>(
    p: &[TriPacket; 2],
    origin: Vec3,
    pre: &RayPrecomp,
    best_t: &mut f32,
    accept: &impl Fn(u32, f32, f32) -> bool,
) -> Option<(PacketHit, usize)> {
    use std::arch::x86_64::*;
    let (kx, ky) = ((KZ + 1) % 3, (KZ + 2) % 3);
    let o = origin.to_array();
    // Vertex k's coordinate on `axis` for the eight lanes, relative to the origin.
    let rel = |k: usize, axis: usize| {
        // SAFETY: each row holds four f32.
        let (lo, hi) = unsafe { (_mm_loadu_ps(p[0].v[k][axis].as_ptr()), _mm_loadu_ps(p[1].v[k][axis].as_ptr())) };
        _mm256_sub_ps(_mm256_set_m128(hi, lo), _mm256_set1_ps(o[axis]))
    };
    let (sx, sy) = (_mm256_set1_ps(pre.sx), _mm256_set1_ps(pre.sy));
    let (az, bz, cz) = (rel(0, KZ), rel(1, KZ), rel(2, KZ));
    let (ax, ay) = (_mm256_sub_ps(rel(0, kx), _mm256_mul_ps(sx, az)), _mm256_sub_ps(rel(0, ky), _mm256_mul_ps(sy, az)));
    let (bx, by) = (_mm256_sub_ps(rel(1, kx), _mm256_mul_ps(sx, bz)), _mm256_sub_ps(rel(1, ky), _mm256_mul_ps(sy, bz)));
    let (cx, cy) = (_mm256_sub_ps(rel(2, kx), _mm256_mul_ps(sx, cz)), _mm256_sub_ps(rel(2, ky), _mm256_mul_ps(sy, cz)));
    let u = _mm256_sub_ps(_mm256_mul_ps(cx, by), _mm256_mul_ps(cy, bx));
    let v = _mm256_sub_ps(_mm256_mul_ps(ax, cy), _mm256_mul_ps(ay, cx));
    let w = _mm256_sub_ps(_mm256_mul_ps(bx, ay), _mm256_mul_ps(by, ax));
    let z = _mm256_setzero_ps();
    let zero = _mm256_or_ps(_mm256_or_ps(_mm256_cmp_ps::<_CMP_EQ_OQ>(u, z), _mm256_cmp_ps::<_CMP_EQ_OQ>(v, z)), _mm256_cmp_ps::<_CMP_EQ_OQ>(w, z));
    let neg = _mm256_or_ps(_mm256_or_ps(_mm256_cmp_ps::<_CMP_LT_OQ>(u, z), _mm256_cmp_ps::<_CMP_LT_OQ>(v, z)), _mm256_cmp_ps::<_CMP_LT_OQ>(w, z));
    let pos = _mm256_or_ps(_mm256_or_ps(_mm256_cmp_ps::<_CMP_GT_OQ>(u, z), _mm256_cmp_ps::<_CMP_GT_OQ>(v, z)), _mm256_cmp_ps::<_CMP_GT_OQ>(w, z));
    let mixed = _mm256_movemask_ps(_mm256_and_ps(neg, pos)) as u32;
    let zeros = _mm256_movemask_ps(zero) as u32;
    let filled = ((1u32 << p[0].count) - 1) | (((1u32 << p[1].count) - 1) << LANES);
    let candidates = (!mixed | zeros) & filled;
    if candidates == 0 {
        return None;
    }
    let store = |x: __m256| {
        let mut a = [0.0f32; 2 * LANES];
        // SAFETY: the array holds eight f32.
        unsafe { _mm256_storeu_ps(a.as_mut_ptr(), x) };
        a
    };
    let lanes = EdgeLanes { u: store(u), v: store(v), w: store(w), z: [store(az), store(bz), store(cz)] };
    decide_candidates::<KZ, ANY, { 2 * LANES }>(p, candidates, zeros, &lanes, origin, pre, best_t, accept)
}

/// Bit masks of the lanes whose edge functions do not have mixed signs, and of those with a
/// zero among them.
#[inline(always)]
fn candidate_lanes(u: &[f32; LANES], v: &[f32; LANES], w: &[f32; LANES]) -> (u32, u32) {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::*;
        // SAFETY: SSE2 is part of x86_64; the arrays hold four f32 each.
        unsafe {
            let (u, v, w) = (_mm_loadu_ps(u.as_ptr()), _mm_loadu_ps(v.as_ptr()), _mm_loadu_ps(w.as_ptr()));
            let z = _mm_setzero_ps();
            let zero = _mm_or_ps(_mm_or_ps(_mm_cmpeq_ps(u, z), _mm_cmpeq_ps(v, z)), _mm_cmpeq_ps(w, z));
            let neg = _mm_or_ps(_mm_or_ps(_mm_cmplt_ps(u, z), _mm_cmplt_ps(v, z)), _mm_cmplt_ps(w, z));
            let pos = _mm_or_ps(_mm_or_ps(_mm_cmpgt_ps(u, z), _mm_cmpgt_ps(v, z)), _mm_cmpgt_ps(w, z));
            let mixed = _mm_movemask_ps(_mm_and_ps(neg, pos)) as u32;
            let zeros = _mm_movemask_ps(zero) as u32;
            ((!mixed | zeros) & 0xf, zeros)
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        let (mut candidates, mut zeros) = (0u32, 0u32);
        for l in 0..LANES {
            let zero = (u[l] == 0.0) | (v[l] == 0.0) | (w[l] == 0.0);
            let mixed = ((u[l] < 0.0) | (v[l] < 0.0) | (w[l] < 0.0)) & ((u[l] > 0.0) | (v[l] > 0.0) | (w[l] > 0.0));
            candidates |= ((zero | !mixed) as u32) << l;
            zeros |= (zero as u32) << l;
        }
        (candidates, zeros)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::dominant_axis;
    use crate::sampling::{uniform_sphere, Rng};

    /// The one-triangle test over the same triangles in order: the oracle.
    fn one_by_one(tris: &[[Vec3; 3]], origin: Vec3, dir: Vec3, best_t: &mut f32, keep: impl Fn(u32, f32, f32) -> bool) -> Option<(f32, f32, f32, u32)> {
        let pre = RayPrecomp::new(dir);
        let mut best = None;
        for (i, t) in tris.iter().enumerate() {
            if let Some(h) = crate::geometry::intersect_triangle(origin, &pre, *best_t, t[0], t[1], t[2]) {
                if keep(i as u32, h.u, h.v) {
                    *best_t = h.t;
                    best = Some((h.t, h.u, h.v, i as u32));
                }
            }
        }
        best
    }

    #[test]
    fn a_packet_finds_the_bits_the_one_triangle_test_finds() {
        let mut r = Rng::new(21, 21);
        let mut pt = || Vec3::new(r.next_f32(), r.next_f32(), r.next_f32()) * 2.0 - 1.0;
        let mut hits = 0;
        for case in 0..20_000 {
            let n = 1 + case % LANES;
            // Some triangles share an edge and a vertex, so rays through them exercise the
            // double-precision path as well.
            let mut tris: Vec<[Vec3; 3]> = (0..n).map(|_| [pt(), pt(), pt()]).collect();
            if n >= 2 {
                tris[1][0] = tris[0][0];
                tris[1][1] = tris[0][1];
            }
            let ids: Vec<u32> = (0..n as u32).collect();
            let packet = TriPacket::new(&tris, &ids);
            let origin = pt() * 2.0;
            let dir = if case % 3 == 0 { (tris[0][0] - origin).normalize() } else { uniform_sphere(glam::Vec2::new(case as f32 / 20_000.0, 0.37)) };
            let pre = RayPrecomp::new(dir);
            // Refuses one triangle, and the half of another's hits with u > v (a cut-out).
            let keep = |p: u32, u: f32, v: f32| p != 2 && !(p == 1 && u > v);
            let (mut got_t, mut want_t) = (f32::INFINITY, f32::INFINITY);
            let got = match dominant_axis(dir) {
                0 => intersect_packet::<0, false>(&packet, origin, &pre, &mut got_t, &keep),
                1 => intersect_packet::<1, false>(&packet, origin, &pre, &mut got_t, &keep),
                _ => intersect_packet::<2, false>(&packet, origin, &pre, &mut got_t, &keep),
            };
            let want = one_by_one(&tris, origin, dir, &mut want_t, keep);
            assert_eq!(got.map(|h| (h.t.to_bits(), h.u.to_bits(), h.v.to_bits(), h.prim)), want.map(|h| (h.0.to_bits(), h.1.to_bits(), h.2.to_bits(), h.3)), "case {case}");
            assert_eq!(got_t.to_bits(), want_t.to_bits());
            hits += got.is_some() as usize;
            // Any hit: some accepted lane, exactly when there is one.
            let mut any_t = f32::INFINITY;
            let any = match dominant_axis(dir) {
                0 => intersect_packet::<0, true>(&packet, origin, &pre, &mut any_t, &keep),
                1 => intersect_packet::<1, true>(&packet, origin, &pre, &mut any_t, &keep),
                _ => intersect_packet::<2, true>(&packet, origin, &pre, &mut any_t, &keep),
            };
            assert_eq!(any.is_some(), want.is_some());
        }
        assert!(hits > 1000, "{hits} hits: the cases must exercise hits");
    }

    #[cfg(target_arch = "x86_64")]
    #[test]
    fn a_pair_of_packets_finds_the_bits_the_two_find_in_turn() {
        if !std::arch::is_x86_feature_detected!("avx2") {
            return;
        }
        let mut r = Rng::new(22, 22);
        let mut pt = || Vec3::new(r.next_f32(), r.next_f32(), r.next_f32()) * 2.0 - 1.0;
        let (mut hits, mut second) = (0, 0);
        for case in 0..20_000 {
            let n = 1 + case % (2 * LANES);
            let n0 = n.min(LANES).max(1);
            let n1 = (n - n0).max(1);
            let mut tris: Vec<[Vec3; 3]> = (0..n0 + n1).map(|_| [pt(), pt(), pt()]).collect();
            // Shared edges across the two packets: ties, and the double-precision path.
            tris[n0][0] = tris[0][0];
            tris[n0][1] = tris[0][1];
            let ids: Vec<u32> = (0..(n0 + n1) as u32).collect();
            let pair = [TriPacket::new(&tris[..n0], &ids[..n0]), TriPacket::new(&tris[n0..], &ids[n0..])];
            let origin = pt() * 2.0;
            let dir = if case % 3 == 0 { (tris[n0][0] - origin).normalize() } else { uniform_sphere(glam::Vec2::new(case as f32 / 20_000.0, 0.61)) };
            let pre = RayPrecomp::new(dir);
            let keep = |p: u32, u: f32, v: f32| p != 2 && !(p == 1 && u > v);
            for any in [false, true] {
                let (mut got_t, mut want_t) = (f32::INFINITY, f32::INFINITY);
                // SAFETY: the CPU has AVX2.
                let got = unsafe {
                    match (dominant_axis(dir), any) {
                        (0, false) => intersect_pair_avx2::<0, false>(&pair, origin, &pre, &mut got_t, &keep),
                        (1, false) => intersect_pair_avx2::<1, false>(&pair, origin, &pre, &mut got_t, &keep),
                        (_, false) => intersect_pair_avx2::<2, false>(&pair, origin, &pre, &mut got_t, &keep),
                        (0, true) => intersect_pair_avx2::<0, true>(&pair, origin, &pre, &mut got_t, &keep),
                        (1, true) => intersect_pair_avx2::<1, true>(&pair, origin, &pre, &mut got_t, &keep),
                        (_, true) => intersect_pair_avx2::<2, true>(&pair, origin, &pre, &mut got_t, &keep),
                    }
                };
                // The oracle: the two packets in turn, as the walk without AVX2 tests them.
                let mut want = None;
                for (which, p) in pair.iter().enumerate() {
                    let h = match (dominant_axis(dir), any) {
                        (0, false) => intersect_packet::<0, false>(p, origin, &pre, &mut want_t, &keep),
                        (1, false) => intersect_packet::<1, false>(p, origin, &pre, &mut want_t, &keep),
                        (_, false) => intersect_packet::<2, false>(p, origin, &pre, &mut want_t, &keep),
                        (0, true) => intersect_packet::<0, true>(p, origin, &pre, &mut want_t, &keep),
                        (1, true) => intersect_packet::<1, true>(p, origin, &pre, &mut want_t, &keep),
                        (_, true) => intersect_packet::<2, true>(p, origin, &pre, &mut want_t, &keep),
                    };
                    if let Some(h) = h {
                        want = Some((h, which));
                        if any {
                            break;
                        }
                    }
                }
                let bits = |h: Option<(PacketHit, usize)>| h.map(|(h, w)| (h.t.to_bits(), h.u.to_bits(), h.v.to_bits(), h.prim, w));
                assert_eq!(bits(got), bits(want), "case {case}, any {any}");
                assert_eq!(got_t.to_bits(), want_t.to_bits(), "case {case}, any {any}");
                hits += got.is_some() as usize;
                second += matches!(got, Some((_, 1))) as usize;
            }
        }
        assert!(hits > 2000 && second > 500, "{hits} hits, {second} in the second packet: the cases must exercise both");
    }
}
