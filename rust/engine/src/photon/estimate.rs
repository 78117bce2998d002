//! Density estimates from a photon map: irradiance E = ΣΦ / (π r²) over the k nearest photons
//! that lie on a surface facing like this one, on the same side (not a wall meeting the floor,
//! nor the sunlit outside of a thin wall), in a disc flattened along the normal and no farther
//! off its plane than along it (not a shelf above it, nor a floor below a ledge); and Jensen's
//! cone filter for caustics, which sharpens their edges.

use super::map::{NearestHeap, PhotonMap};
use super::photon::{PathKind, Photon};
use glam::Vec3;
use std::f32::consts::PI;

/// How strongly the search sphere is flattened into a disc: distance along the normal counts
/// this many times.
pub const DISC_FLATTENING: f32 = 2.0;

/// A photon counts for a surface when their normals agree this well (cos 60°): curved surfaces
/// keep their photons over a whole disc; a wall meeting the floor (cos 0) and the far side of a
/// thin wall (cos −1) do not.
pub const NORMAL_AGREEMENT: f32 = 0.5;

/// Height (a fraction of `max_dist`) above or below the plane that a photon at the estimate's
/// own point may lie and still count: the surface's photons sit on it, up to the offsets of
/// hits and sample points.
pub const PLANE_SLACK: f32 = 0.01;

/// Cone filter constant k ≥ 1 (Jensen 2001, eq. 7.9 and 7.10): weights 1 − d/(k r).
pub const CONE_K: f32 = 1.1;

/// Which photon kinds an estimate counts.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct KindMask(u8);

impl KindMask {
    pub const ALL: KindMask = KindMask(0b111);
    pub const INDIRECT: KindMask = KindMask(1 << PathKind::Indirect as u8);
    pub const CAUSTIC: KindMask = KindMask(1 << PathKind::Caustic as u8);
    /// Light straight from a light (in the photon-density presets' global map, only the broad
    /// sky's).
    pub const DIRECT: KindMask = KindMask(1 << PathKind::Direct as u8);
    #[inline]
    pub fn has(&self, k: PathKind) -> bool {
        self.0 & (1 << k as u8) != 0
    }
}

/// Parameters of one density estimate.
#[derive(Clone, Copy, Debug)]
pub struct Estimate {
    /// Photons to gather.
    pub k: usize,
    /// Largest search radius, metres.
    pub max_dist: f32,
    pub kinds: KindMask,
    /// Cone filter (caustics) instead of a box.
    pub cone_filter: bool,
}

/// Where a surface ends, seen from a point of it: against geometry standing on it (a wall on
/// the floor), or at its own edge.
pub trait Boundary {
    /// Distance (metres) from `p` (on a surface with unit normal `n`) along the tangent `dir`
    /// to the nearest such end, or `reach` when there is none that near.
    fn distance(&self, p: Vec3, n: Vec3, dir: Vec3, reach: f32) -> f32;

    /// [`Boundary::distance`] along each of the probes' directions (an implementation may
    /// trace them together).
    fn distances(&self, p: Vec3, n: Vec3, dirs: &[Vec3; BOUNDARY_PROBES], reach: f32) -> [f32; BOUNDARY_PROBES] {
        dirs.map(|d| self.distance(p, n, d, reach))
    }
}

/// No boundaries: every disc lies whole on its surface.
pub struct Unbounded;

impl Boundary for Unbounded {
    fn distance(&self, _: Vec3, _: Vec3, _: Vec3, reach: f32) -> f32 {
        reach
    }
}

/// Tangent directions probed for a boundary around a density estimate (box filter only).
pub const BOUNDARY_PROBES: usize = 6;
/// Angle between neighbouring probes, radians.
const PROBE_ANGLE: f32 = std::f32::consts::TAU / BOUNDARY_PROBES as f32;

/// Irradiance (W/m²) at `p` on a surface with unit normal `n`.
pub fn irradiance(map: &PhotonMap, p: Vec3, n: Vec3, est: &Estimate, heap: &mut NearestHeap) -> Vec3 {
    irradiance_and_radius(map, p, n, est, heap).0
}

/// [`irradiance`] and the radius (metres) of the disc it averaged over: the farthest of the
/// `k` photons, or `max_dist` when fewer (or none) were found; 0 for an empty map.
pub fn irradiance_and_radius(map: &PhotonMap, p: Vec3, n: Vec3, est: &Estimate, heap: &mut NearestHeap) -> (Vec3, f32) {
    irradiance_within(map, p, n, est, heap, &Unbounded)
}

/// [`irradiance_and_radius`] over the part of the disc that lies on the surface, within its
/// `boundary`: near a wall standing on the floor the disc reaches past the wall, where the floor
/// has no photons (or only those of the floor outside), and at a face's edge past the face, where
/// there are none; dividing by the whole disc's area darkens the floor along every wall and a
/// small face (a box's end) by half. [`BOUNDARY_PROBES`] tangent directions, turned by an angle
/// hashed from `p`, find the boundary; the region is the star polygon of the points they find
/// (an arc of the disc between two probes that both find none), and the photons counted are
/// those inside that same region, so that the estimate stays consistent where the polygon cuts
/// off a corner of the true region: a straight edge or wall between two probes is followed
/// exactly.
pub fn irradiance_within(map: &PhotonMap, p: Vec3, n: Vec3, est: &Estimate, heap: &mut NearestHeap, boundary: &dyn Boundary) -> (Vec3, f32) {
    if map.is_empty() || est.k == 0 {
        return (Vec3::ZERO, 0.0);
    }
    let flat = DISC_FLATTENING * DISC_FLATTENING - 1.0;
    let slack = PLANE_SLACK * est.max_dist;
    let kinds = est.kinds;
    map.knn(p, est.k, est.max_dist, heap, |ph: &Photon, d: Vec3, d2: f32| {
        // Only photons of the wanted kinds, on a surface facing like this one.
        if !kinds.has(ph.kind()) {
            return None;
        }
        let pn = ph.normal_unnormalized();
        let c = pn.dot(n);
        if c <= 0.0 || c * c < NORMAL_AGREEMENT * NORMAL_AGREEMENT * pn.length_squared() {
            return None;
        }
        // A photon of this surface lies no farther off its plane than along it (a curved
        // surface rises s²/2R within s while s < 2R), which is also what the boundary's probes
        // take for the surface going on (a step no higher than it is far). One farther off
        // lies on another surface facing the same way, a floor below or a shelf above. The
        // flattened disc alone admitted those up to r/2 off the plane, and where the boundary
        // cuts the region to a sliver, such a photon inside the sliver's outline read as one
        // photon over the sliver's tiny area (Sponza's hottest texels).
        let dn = d.dot(n);
        let off = dn.abs() - slack;
        if off > 0.0 && off * off > d2 - dn * dn {
            return None;
        }
        Some(d2 + flat * dn * dn)
    });
    if heap.is_empty() {
        return (Vec3::ZERO, est.max_dist);
    }
    // Full heap: the disc reaches the farthest photon found; its radius is measured in space,
    // not in the flattened metric (which only decides which photons belong to this surface),
    // so curved surfaces are not underestimated. That farthest photon sits on the disc's edge
    // and is left out of the sum: (k−1)/(πr²) is the unbiased k-nearest density, k/(πr²)
    // overestimates by k/(k−1). Otherwise every photon within max_dist was found and the disc
    // searched is the whole max_dist disc.
    let photons = map.photons();
    let (r2, edge) = if heap.is_full() {
        let (mut r2, mut edge) = (0.0f32, u32::MAX);
        for &(_, i) in heap.items() {
            let d2 = (photons[i as usize].position() - p).length_squared();
            if d2 > r2 || edge == u32::MAX {
                r2 = r2.max(d2);
                edge = i;
            }
        }
        (r2, edge)
    } else {
        (est.max_dist * est.max_dist, u32::MAX)
    };
    if !(r2 > 0.0) {
        return (Vec3::ZERO, 0.0);
    }
    let mut sum = Vec3::ZERO;
    if est.cone_filter {
        // The cone filter's weight vanishes towards the edge; its normalisation already
        // accounts for the disc.
        let r = r2.sqrt();
        for &(_, i) in heap.items() {
            let d = (photons[i as usize].position() - p).length();
            let w = 1.0 - d / (CONE_K * r);
            sum += photons[i as usize].power() * w.max(0.0);
        }
        (sum / ((1.0 - 2.0 / (3.0 * CONE_K)) * PI * r2), r)
    } else {
        let r = r2.sqrt();
        let frame = crate::geometry::Frame::from_normal(n);
        let turn = PROBE_ANGLE * hash_unit(p);
        let dirs: [Vec3; BOUNDARY_PROBES] = std::array::from_fn(|i| {
            let a = turn + PROBE_ANGLE * i as f32;
            frame.t * a.cos() + frame.b * a.sin()
        });
        let reach = boundary.distances(p, n, &dirs, r).map(|h| h.clamp(0.0, r));
        if reach.iter().all(|&h| h >= r) {
            for &(_, i) in heap.items() {
                if i != edge {
                    sum += photons[i as usize].power();
                }
            }
            return (sum / (PI * r2), r);
        }
        let region = StarRegion::new(reach, r, turn);
        if !(region.area > 0.0) {
            return (Vec3::ZERO, r);
        }
        for &(_, i) in heap.items() {
            if i == edge {
                continue;
            }
            let d = photons[i as usize].position() - p;
            let (x, y) = (d.dot(frame.t), d.dot(frame.b));
            if region.contains(x, y) {
                sum += photons[i as usize].power();
            }
        }
        (sum / region.area, r)
    }
}

/// The star polygon of the boundary points found by the probes, in the tangent plane around
/// the estimate's point: between probes `k` and `k + 1` the triangle of the point and the two
/// boundary points, or the disc's sector where neither probe found a boundary.
struct StarRegion {
    /// Distance (metres) to the boundary along each probe, at most the disc's radius.
    reach: [f32; BOUNDARY_PROBES],
    radius: f32,
    /// Angle (radians) of the first probe from the tangent frame's first axis.
    turn: f32,
    /// Area, m².
    area: f32,
}

impl StarRegion {
    fn new(reach: [f32; BOUNDARY_PROBES], radius: f32, turn: f32) -> StarRegion {
        let mut area = 0.0;
        for k in 0..BOUNDARY_PROBES {
            let (h0, h1) = (reach[k], reach[(k + 1) % BOUNDARY_PROBES]);
            area += if h0 >= radius && h1 >= radius { 0.5 * radius * radius * PROBE_ANGLE } else { 0.5 * h0 * h1 * PROBE_ANGLE.sin() };
        }
        StarRegion { reach, radius, turn, area }
    }

    /// Whether the tangent-plane offset (x, y) lies in the region.
    fn contains(&self, x: f32, y: f32) -> bool {
        let a = (y.atan2(x) - self.turn).rem_euclid(std::f32::consts::TAU);
        let k = ((a / PROBE_ANGLE) as usize).min(BOUNDARY_PROBES - 1);
        let (h0, h1) = (self.reach[k], self.reach[(k + 1) % BOUNDARY_PROBES]);
        if h0 >= self.radius && h1 >= self.radius {
            return x * x + y * y <= self.radius * self.radius;
        }
        if !(h0 > 0.0 && h1 > 0.0) {
            return false;
        }
        // (x, y) = α·u₀ + β·u₁ over the sector's two probe directions; inside the triangle when
        // α/h₀ + β/h₁ ≤ 1 (α, β ≥ 0 holds within the sector).
        let local = a - PROBE_ANGLE * k as f32;
        let len = (x * x + y * y).sqrt();
        let (alpha, beta) = (len * (PROBE_ANGLE - local).sin() / PROBE_ANGLE.sin(), len * local.sin() / PROBE_ANGLE.sin());
        alpha / h0 + beta / h1 <= 1.0
    }
}

/// A number in [0, 1) from the bits of `p`: the same for the same point on any thread, and for
/// the point of a scene scaled by a power of two (signs and mantissas only).
fn hash_unit(p: Vec3) -> f32 {
    let bits = |x: f32| (x.to_bits() & 0x807F_FFFF) as u64;
    let h = crate::sampling::mix64(bits(p.x) ^ (bits(p.y) << 21) ^ (bits(p.z) << 42));
    (h >> 40) as f32 / (1u64 << 24) as f32
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sampling::Rng;

    /// A floor (z = 0, lit from above, `floor` W/m²), a wall standing on it at x = 0 lit on its
    /// room side (normal −x), and the sunlit outside of that wall (normal +x), photons in a jittered
    /// grid on each. Only the floor's photons count for the floor beside the wall.
    fn corner(floor: f32, wall: f32, outside: f32) -> PhotonMap {
        let mut rng = Rng::new(3, 3);
        let n = 100;
        let cell = 1.0 / n as f32;
        let mut photons = Vec::new();
        for i in 0..n {
            for j in 0..n {
                let (s, t) = ((i as f32 + rng.next_f32()) * cell, (j as f32 + rng.next_f32()) * cell);
                let per = cell * cell;
                // Floor x ∈ [-1, 0], wall and outside z ∈ [0, 1]; y ∈ [0, 1] for all.
                photons.push(Photon::new(Vec3::new(-s, t, 0.0), Vec3::splat(floor * per), Vec3::Z, PathKind::Indirect, 0));
                photons.push(Photon::new(Vec3::new(0.0, t, s), Vec3::splat(wall * per), Vec3::NEG_X, PathKind::Indirect, 0));
                photons.push(Photon::new(Vec3::new(0.0, t, s), Vec3::splat(outside * per), Vec3::X, PathKind::Direct, 0));
            }
        }
        PhotonMap::build(photons)
    }

    #[test]
    fn a_floor_beside_a_wall_counts_neither_the_wall_nor_its_sunlit_outside() {
        let est = Estimate { k: 200, max_dist: 0.2, kinds: KindMask::ALL, cone_filter: false };
        let mut heap = NearestHeap::new();
        let plain = corner(1.0, 0.0, 0.0);
        let lit = corner(1.0, 5.0, 100.0);
        for x in [-0.5f32, -0.1, -0.03, -0.01] {
            let p = Vec3::new(x, 0.5, 0.0);
            let (a, b) = (irradiance(&plain, p, Vec3::Z, &est, &mut heap).x, irradiance(&lit, p, Vec3::Z, &est, &mut heap).x);
            assert!((a - b).abs() <= 1e-4 * a, "floor {x} m from the wall: {b} with the wall lit, {a} without");
            assert!(a > 0.5 && a < 1.1, "floor {x} m from the wall: {a}");
        }
        // Within the boundary, the floor beside the wall reads the floor's own density.
        struct Wall;
        impl Boundary for Wall {
            fn distance(&self, p: Vec3, _: Vec3, dir: Vec3, reach: f32) -> f32 {
                if dir.x > 0.0 { (-p.x / dir.x).min(reach) } else { reach }
            }
        }
        let mut sum = 0.0;
        let xs: Vec<f32> = (0..200).map(|i| -0.002 - 0.001 * i as f32).collect();
        for &x in &xs {
            let p = Vec3::new(x, 0.37, 0.0);
            sum += irradiance_within(&lit, p, Vec3::Z, &est, &mut heap, &Wall).0.x;
        }
        let mean = sum / xs.len() as f32;
        assert!((mean - 1.0).abs() < 0.03, "floor within 0.2 m of the wall, bounded: mean {mean}, want 1");
        let unbounded = xs.iter().map(|&x| irradiance(&lit, Vec3::new(x, 0.37, 0.0), Vec3::Z, &est, &mut heap).x).sum::<f32>() / xs.len() as f32;
        assert!(unbounded < 0.95, "unbounded {unbounded}: the disc past the wall darkens the floor");
        // And the wall's own side reads the wall, not the outside.
        let e = irradiance(&lit, Vec3::new(0.0, 0.5, 0.5), Vec3::NEG_X, &est, &mut heap).x;
        assert!((e / 5.0 - 1.0).abs() < 0.1, "wall {e}, want 5");
    }

    /// Photons of `density` W/m² in a jittered grid of `cell`-metre cells over x ∈ [x0, x1],
    /// y ∈ [0, 1] at height `z`, facing up.
    fn sheet(photons: &mut Vec<Photon>, rng: &mut Rng, (x0, x1): (f32, f32), z: f32, cell: f32, density: f32) {
        let (nx, ny) = (((x1 - x0) / cell).round() as usize, (1.0 / cell).round() as usize);
        for i in 0..nx {
            for j in 0..ny {
                let p = Vec3::new(x0 + (i as f32 + rng.next_f32()) * cell, (j as f32 + rng.next_f32()) * cell, z);
                photons.push(Photon::new(p, Vec3::splat(density * cell * cell), Vec3::Z, PathKind::Indirect, 0));
            }
        }
    }

    /// A post's top, 4 cm square and 0.3 m above a floor, both facing up and both lit at
    /// 1 W/m². The top's region is the square between its edges; the floor's photons under it
    /// lie in the square's outline and within the flattened disc, but on another surface.
    #[test]
    fn a_post_top_does_not_count_the_floor_below_it() {
        let mut rng = Rng::new(5, 5);
        let mut photons = Vec::new();
        sheet(&mut photons, &mut rng, (-0.5, 0.5), 0.0, 0.005, 1.0);
        for i in 0..20 {
            for j in 0..20 {
                let p = Vec3::new(-0.02 + (i as f32 + rng.next_f32()) * 0.002, 0.48 + (j as f32 + rng.next_f32()) * 0.002, 0.3);
                photons.push(Photon::new(p, Vec3::splat(0.002 * 0.002), Vec3::Z, PathKind::Indirect, 0));
            }
        }
        let map = PhotonMap::build(photons);
        struct Square;
        impl Boundary for Square {
            fn distance(&self, p: Vec3, _: Vec3, dir: Vec3, reach: f32) -> f32 {
                let to = |x: f32, d: f32, lo: f32, hi: f32| if d > 0.0 { (hi - x) / d } else if d < 0.0 { (lo - x) / d } else { f32::INFINITY };
                to(p.x, dir.x, -0.02, 0.02).min(to(p.y, dir.y, 0.48, 0.52)).clamp(0.0, reach)
            }
        }
        let est = Estimate { k: 100_000, max_dist: 1.0, kinds: KindMask::ALL, cone_filter: false };
        let mut heap = NearestHeap::new();
        let points: Vec<Vec3> = (0..25).map(|i| Vec3::new(-0.015 + 0.0075 * (i % 5) as f32, 0.485 + 0.0075 * (i / 5) as f32, 0.3)).collect();
        let mean = points.iter().map(|&p| irradiance_within(&map, p, Vec3::Z, &est, &mut heap, &Square).0.x).sum::<f32>() / points.len() as f32;
        // Counting the floor's photons too read 2.0.
        assert!((mean - 1.0).abs() < 0.1, "post top reads {mean}, want 1");
        // The floor itself still reads its own photons.
        let floor = irradiance_within(&map, Vec3::new(0.2, 0.2, 0.0), Vec3::Z, &Estimate { k: 400, ..est }, &mut heap, &Unbounded).0.x;
        assert!((floor - 1.0).abs() < 0.15, "floor reads {floor}, want 1");
    }

    /// Photons on a cylinder (radius 0.15 m, 1 W/m²) lie off the tangent plane by as much as
    /// the surface turns; they all still count.
    #[test]
    fn a_curved_surface_keeps_its_photons() {
        let mut rng = Rng::new(7, 7);
        let radius = 0.15f32;
        let cell = 0.002f32;
        let mut photons = Vec::new();
        for i in 0..((std::f32::consts::PI * radius / cell) as usize) {
            for j in 0..((1.0 / cell) as usize) {
                let a = (i as f32 + rng.next_f32()) * cell / radius;
                let n = Vec3::new(a.cos(), 0.0, a.sin());
                let p = n * radius + Vec3::Y * (j as f32 + rng.next_f32()) * cell;
                photons.push(Photon::new(p, Vec3::splat(cell * cell), n, PathKind::Indirect, 0));
            }
        }
        let map = PhotonMap::build(photons);
        let mut heap = NearestHeap::new();
        let est = Estimate { k: 2000, max_dist: 0.3, kinds: KindMask::ALL, cone_filter: false };
        let (e, r) = irradiance_within(&map, Vec3::new(0.0, 0.5, radius), Vec3::Z, &est, &mut heap, &Unbounded);
        assert!(r > 0.04, "radius {r}");
        // Within r of the point the cylinder holds a little more than πr² (about 1 + r²/6R²).
        assert!(e.x > 0.97 && e.x < 1.1, "cylinder reads {}, want 1", e.x);
    }
}
