//! The irradiance cache (Ward, Rubinstein and Clear 1988) with gradients (Ward and Heckbert
//! 1992). A record made by a gather at `pᵢ` serves a point `p` with normal `n` when its weight
//!
//! ```text
//! wᵢ(p) = 1 / ( |p − pᵢ| / Rᵢ + √(1 − n·nᵢ) )
//! ```
//!
//! exceeds `1/a` (`a` = `max_cache_error`) and the record does not lie in front of `p`;
//! `E(p) = Σ wᵢ (Eᵢ + (nᵢ × n)·∇ᵣEᵢ + (p − pᵢ)·∇ₜEᵢ) / Σ wᵢ`. `Rᵢ` is the harmonic mean hit
//! distance, clamped between a minimum and a maximum in texel units (Tabellion and Lamorlette
//! 2004), so corners neither blotch nor starve. The clamp lets a record reach past geometry
//! near it, so a point uses a record only if it sees it ([`Record::check_visibility`]) and no
//! overhang lies over one of them alone ([`overhung`]). Records live in an octree that grows as
//! they are added.

use crate::geometry::Aabb;
use glam::Vec3;

/// Clamp of a record's radius, in texels of the lightmap it was made for.
pub const MIN_RADIUS_TEXELS: f32 = 3.0;
pub const MAX_RADIUS_TEXELS: f32 = 40.0;

/// A cached gather.
#[derive(Clone, Copy, Debug)]
pub struct Record {
    pub p: Vec3,
    pub n: Vec3,
    pub e: Vec3,
    /// Validity radius Rᵢ, metres (clamped).
    pub r: f32,
    pub grad_t: [Vec3; 3],
    pub grad_r: [Vec3; 3],
    /// Geometry stands on the surface within this record's reach (a box on a floor): a point
    /// must see the record to use it, or light would be interpolated through the obstacle.
    pub check_visibility: bool,
    /// What hangs over the record: the distance to the first surface straight off it along the
    /// geometric normal, metres (infinite when nothing is there). See [`overhung`].
    pub overhead: f32,
}

/// One overhead distance below this share of the other's: the nearer one is under something
/// the other is not under.
pub const OVERHANG_SHARE: f32 = 0.5;

/// Whether a surface hangs over one of point `p` (`overhead` metres straight off it) and record
/// `r` and not over the other: closer to it than the two are apart, and nearer than
/// [`OVERHANG_SHARE`] of the other's overhead. A point under a shelf held off the floor sees
/// the room through the slot under it, where a record beside the shelf sees the room whole,
/// and the other way round; Ward's weight, which knows only the record's surroundings, would
/// carry one's light to the other, and the segment between them, drawn just above the
/// surface, runs through the slot unblocked.
#[inline]
pub fn overhung(r: &Record, p: Vec3, overhead: f32) -> bool {
    let (near, far) = if overhead < r.overhead { (overhead, r.overhead) } else { (r.overhead, overhead) };
    near < OVERHANG_SHARE * far && near * near < (p - r.p).length_squared()
}

/// How records are used.
#[derive(Clone, Copy, Debug)]
pub struct CacheParams {
    /// Ward's a: records with weight above 1/a are used.
    pub a: f32,
    pub in_front_test: bool,
    pub gradients: bool,
}

/// Ward's weight of record `r` at `(p, n)`, and whether it passes the in-front test.
#[inline]
pub fn weight(r: &Record, p: Vec3, n: Vec3) -> f32 {
    let d = (p - r.p).length() / r.r;
    let c = (1.0 - n.dot(r.n)).max(0.0).sqrt();
    let denom = d + c;
    if denom <= 0.0 {
        f32::INFINITY
    } else {
        1.0 / denom
    }
}

/// Ward's test: a record lying in front of the point (displaced along the normals towards what
/// the point sees) would extrapolate from a place the point does not share.
#[inline]
pub fn in_front(r: &Record, p: Vec3, n: Vec3) -> bool {
    let d = (p - r.p).dot((n + r.n) * 0.5);
    d < -0.01 * r.r
}

/// The record's irradiance extrapolated to `(p, n)` by its gradients, by at most its own value
/// either way (between none and twice the record's irradiance, per channel). A first-order
/// step holds while it is small against the value: a gather whose rays met the edge of a
/// near occluder has a gradient that, read at a point its rays did not start from (a sliver
/// of a triangle, Sponza's roof at 128×128), went to three times the light around it.
#[inline]
pub fn extrapolate(r: &Record, p: Vec3, n: Vec3, gradients: bool) -> Vec3 {
    if !gradients {
        return r.e;
    }
    let dp = p - r.p;
    let rot = r.n.cross(n);
    let mut e = r.e;
    for c in 0..3 {
        let step = rot.dot(r.grad_r[c]) + dp.dot(r.grad_t[c]);
        e[c] += step.clamp(-r.e[c].max(0.0), r.e[c].max(0.0));
    }
    e
}

#[derive(Clone, Debug)]
struct Node {
    center: Vec3,
    half: f32,
    children: [u32; 8],
    records: Vec<u32>,
}

const MAX_OCTREE_DEPTH: u32 = 40;

/// Records in a loose octree: a record whose influence reaches radius ρ = a·Rᵢ is stored in the
/// smallest node around `pᵢ` that is at least ρ in half-size, so a query only visits nodes
/// whose bounds, grown by their half-size, contain the point.
pub struct IrradianceCache {
    nodes: Vec<Node>,
    records: Vec<Record>,
    /// Per record, the floor of its radius under neighbour clamping, metres.
    min_r: Vec<f32>,
    params: CacheParams,
}

impl IrradianceCache {
    pub fn new(bounds: &Aabb, params: CacheParams) -> Self {
        let half = (bounds.extent().max_element() * 0.5 * 1.01).max(1e-6);
        let center = bounds.center();
        Self { nodes: vec![Node { center, half, children: [0; 8], records: Vec::new() }], records: Vec::new(), min_r: Vec::new(), params }
    }

    pub fn len(&self) -> usize {
        self.records.len()
    }

    pub fn is_empty(&self) -> bool {
        self.records.is_empty()
    }

    pub fn records(&self) -> &[Record] {
        &self.records
    }

    /// Inserts a record after neighbour clamping (Křivánek et al. 2006): its radius and those of
    /// the records around it are limited to the other's radius plus their distance, so a record
    /// that sees a nearby occluder only at a grazing angle (a large harmonic mean distance)
    /// cannot reach past a neighbour that sees it closely. Radii never drop below `min_r`.
    /// Clamping can shrink records that already covered points; the schedule re-checks. Each
    /// record shrunk is pushed to `shrunk` as its position and the reach it had (a·Rᵢ before):
    /// only points that close can have lost it.
    pub fn insert_clamped(&mut self, mut rec: Record, min_r: f32, shrunk: &mut Vec<(Vec3, f32)>) {
        rec.r = rec.r.max(min_r);
        for j in self.neighbours(rec.p, rec.r) {
            let floor = self.min_r[j as usize];
            let other = &mut self.records[j as usize];
            if other.n.dot(rec.n) < 0.9 {
                continue;
            }
            let d = (other.p - rec.p).length();
            rec.r = rec.r.min(other.r + d).max(min_r);
            let before = other.r;
            other.r = other.r.min(rec.r + d).max(floor);
            if other.r < before {
                shrunk.push((other.p, self.params.a * before));
            }
        }
        self.insert_unclamped(rec, min_r);
    }

    /// Records that could interact with one at `p` of radius `radius` (|pⱼ − p| < Rⱼ + radius).
    fn neighbours(&self, p: Vec3, radius: f32) -> Vec<u32> {
        let mut out = Vec::new();
        let mut stack = vec![0u32];
        while let Some(i) = stack.pop() {
            let node = &self.nodes[i as usize];
            for &ri in &node.records {
                let r = &self.records[ri as usize];
                if (r.p - p).length() < r.r + radius {
                    out.push(ri);
                }
            }
            for &c in &node.children {
                if c == 0 {
                    continue;
                }
                let child = &self.nodes[c as usize];
                // A record in the child lies in its box; its radius is at most its reach / a,
                // and its reach at most the child's half-size.
                let reach = child.half + child.half / self.params.a + radius;
                let d = (p - child.center).abs();
                if d.x <= reach && d.y <= reach && d.z <= reach {
                    stack.push(c);
                }
            }
        }
        out.sort_unstable();
        out
    }

    pub fn insert(&mut self, rec: Record) {
        let r = rec.r;
        self.insert_unclamped(rec, r);
    }

    fn insert_unclamped(&mut self, rec: Record, min_r: f32) {
        self.min_r.push(min_r);
        let id = self.records.len() as u32;
        let reach = self.params.a * rec.r;
        let mut node = 0usize;
        for _ in 0..MAX_OCTREE_DEPTH {
            let n = &self.nodes[node];
            let child_half = n.half * 0.5;
            if child_half < reach {
                break;
            }
            let d = rec.p - n.center;
            let oct = (d.x >= 0.0) as usize | (((d.y >= 0.0) as usize) << 1) | (((d.z >= 0.0) as usize) << 2);
            let next = n.children[oct];
            node = if next != 0 {
                next as usize
            } else {
                let off = Vec3::new(
                    if oct & 1 != 0 { child_half } else { -child_half },
                    if oct & 2 != 0 { child_half } else { -child_half },
                    if oct & 4 != 0 { child_half } else { -child_half },
                );
                let c = Node { center: n.center + off, half: child_half, children: [0; 8], records: Vec::new() };
                self.nodes.push(c);
                let new = self.nodes.len() - 1;
                self.nodes[node].children[oct] = new as u32;
                new
            };
        }
        self.nodes[node].records.push(id);
        self.records.push(rec);
    }

    /// Interpolated irradiance at `(p, n)` and the total weight, or `None` when no record is
    /// close enough. The records are chosen and weighted at `n`, and extrapolated to the unit
    /// normal `toward` (`n` itself, or where a normal map turns it: the map's normals must not
    /// choose records, or a record would serve only its own texel). `usable(p, record)`
    /// decides, for each record whose weight passes, whether `p` may use it (seen from `p`,
    /// not across an overhang).
    pub fn interpolate(&self, p: Vec3, n: Vec3, toward: Vec3, usable: impl Fn(Vec3, &Record) -> bool) -> Option<(Vec3, f32)> {
        let threshold = 1.0 / self.params.a;
        let mut sum = Vec3::ZERO;
        let mut wsum = 0.0f32;
        // Depth-first: each level leaves at most seven siblings behind (no allocation per query).
        let mut stack = [0u32; 8 * MAX_OCTREE_DEPTH as usize];
        let mut sp = 1;
        while sp > 0 {
            sp -= 1;
            let node = &self.nodes[stack[sp] as usize];
            for &ri in &node.records {
                let r = &self.records[ri as usize];
                let w = weight(r, p, n);
                if w <= threshold {
                    continue;
                }
                if self.params.in_front_test && in_front(r, p, n) {
                    continue;
                }
                if !usable(p, r) {
                    continue;
                }
                // Weights are capped so a point on top of a record blends with its neighbours.
                let w = w.min(1e6);
                sum += extrapolate(r, p, toward, self.params.gradients) * w;
                wsum += w;
            }
            for &c in &node.children {
                if c == 0 {
                    continue;
                }
                let child = &self.nodes[c as usize];
                let reach = child.half * 2.0;
                let d = (p - child.center).abs();
                if d.x <= reach && d.y <= reach && d.z <= reach {
                    stack[sp] = c;
                    sp += 1;
                }
            }
        }
        (wsum > 0.0).then(|| (sum / wsum, wsum))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sampling::Rng;

    fn record(p: Vec3, n: Vec3, r: f32) -> Record {
        Record { p, n, e: Vec3::ONE, r, grad_t: [Vec3::ZERO; 3], grad_r: [Vec3::ZERO; 3], check_visibility: false, overhead: f32::INFINITY }
    }

    #[test]
    fn ward_weights() {
        let r = record(Vec3::ZERO, Vec3::Z, 2.0);
        assert!((weight(&r, Vec3::new(1.0, 0.0, 0.0), Vec3::Z) - 2.0).abs() < 1e-6);
        let tilted = Vec3::new(0.6, 0.0, 0.8);
        assert!((weight(&r, Vec3::ZERO, tilted) - 1.0 / (0.2f32).sqrt()).abs() < 1e-5);
        // A record above a floor point (in front) is rejected; one beside it is not.
        assert!(in_front(&record(Vec3::new(0.0, 0.0, 0.5), Vec3::Z, 2.0), Vec3::ZERO, Vec3::Z));
        assert!(!in_front(&record(Vec3::new(0.5, 0.0, 0.0), Vec3::Z, 2.0), Vec3::ZERO, Vec3::Z));
    }

    #[test]
    fn an_overhang_over_one_of_a_point_and_a_record_parts_them() {
        // A record in the open and a point 0.2 m from it under a shelf 5 cm up, and the other
        // way round; a shelf higher than their distance, or over both, parts nothing.
        let open = record(Vec3::ZERO, Vec3::Z, 1.0);
        let p = Vec3::new(0.2, 0.0, 0.0);
        assert!(overhung(&open, p, 0.05));
        assert!(!overhung(&open, p, 0.3), "the shelf is higher than the two are apart");
        let mut under = open;
        under.overhead = 0.05;
        assert!(overhung(&under, p, f32::INFINITY));
        assert!(!overhung(&under, p, 0.06), "both are under the shelf");
        assert!(!overhung(&under, Vec3::new(0.04, 0.0, 0.0), f32::INFINITY), "closer than the shelf is high");
        assert!(!overhung(&open, Vec3::ZERO, 0.05), "a record serves its own point");
    }

    #[test]
    fn a_gradient_moves_a_record_by_at_most_its_own_value() {
        // E = 1 with a gradient of 0.5 per metre along x: first order while the step is below
        // the value (within 2 m of the record), held between 0 and 2 beyond, where at 5 m it
        // would read 1 ± 2.5.
        let mut r = record(Vec3::ZERO, Vec3::Z, 2.0);
        r.grad_t = [Vec3::new(0.5, 0.0, 0.0); 3];
        let at = |x: f32| extrapolate(&r, Vec3::new(x, 0.0, 0.0), Vec3::Z, true).x;
        assert!((at(0.5) - 1.25).abs() < 1e-6 && (at(-0.5) - 0.75).abs() < 1e-6);
        assert_eq!((at(5.0), at(-5.0)), (2.0, 0.0));
        assert_eq!(extrapolate(&r, Vec3::new(5.0, 0.0, 0.0), Vec3::Z, false).x, 1.0);
        // The rotation's share is held the same way.
        let mut turned = record(Vec3::ZERO, Vec3::Z, 2.0);
        turned.grad_r = [Vec3::new(0.0, 8.0, 0.0); 3];
        let tilted = Vec3::new(0.6, 0.0, 0.8);
        assert_eq!(extrapolate(&turned, Vec3::ZERO, tilted, true).x, 2.0);
    }

    #[test]
    fn octree_queries_match_brute_force() {
        let params = CacheParams { a: 0.3, in_front_test: true, gradients: false };
        let bounds = Aabb::new(Vec3::splat(-5.0), Vec3::splat(5.0));
        let mut cache = IrradianceCache::new(&bounds, params);
        let mut rng = Rng::new(3, 1);
        let mut all = Vec::new();
        for i in 0..3000 {
            let p = Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32()) * 10.0 - 5.0;
            let n = crate::sampling::uniform_sphere(rng.next_2d());
            let mut r = record(p, n, 0.01 + rng.next_f32() * 2.0);
            r.e = Vec3::splat(i as f32);
            cache.insert(r);
            all.push(r);
        }
        for _ in 0..2000 {
            let p = Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32()) * 10.0 - 5.0;
            let n = crate::sampling::uniform_sphere(rng.next_2d());
            let (mut s, mut w) = (Vec3::ZERO, 0.0f32);
            for r in &all {
                let wi = weight(r, p, n);
                if wi > 1.0 / params.a && !in_front(r, p, n) {
                    s += r.e * wi.min(1e6);
                    w += wi.min(1e6);
                }
            }
            match cache.interpolate(p, n, n, |_, _| true) {
                None => assert_eq!(w, 0.0),
                Some((e, wt)) => {
                    assert!((wt - w).abs() <= 1e-3 * w, "{wt} vs {w}");
                    assert!((e - s / w).length() <= 1e-2 * (s / w).length().max(1.0));
                }
            }
        }
    }
}
