//! Random numbers and the warps from the unit square to the domains the bake samples.
//!
//! Every stream is seeded from `(seed, stream)` only, never from a thread, so that a bake is
//! the same bytes on any thread count.

use glam::{Vec2, Vec3};
use std::f32::consts::{PI, TAU};

/// PCG32 (O'Neill 2014): small, fast, statistically good, and cheap to split into streams.
#[derive(Clone, Debug)]
pub struct Rng {
    state: u64,
    inc: u64,
}

const PCG_MULT: u64 = 6364136223846793005;

/// SplitMix64 finaliser: spreads nearby integers (texel or photon indices) over the state space.
#[inline]
pub fn mix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E3779B97F4A7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58476D1CE4E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D049BB133111EB);
    z ^ (z >> 31)
}

impl Rng {
    /// A stream determined by `seed` and `stream` alone.
    pub fn new(seed: u64, stream: u64) -> Self {
        let mut r = Rng { state: 0, inc: (mix64(stream ^ 0xA5A5_5A5A_1234_5678) << 1) | 1 };
        r.next_u32();
        r.state = r.state.wrapping_add(mix64(seed));
        r.next_u32();
        r
    }

    /// A stream for item `index` of a named stage (`domain`) of a bake seeded with `seed`.
    pub fn for_item(seed: u64, domain: u64, index: u64) -> Self {
        Self::new(mix64(seed ^ mix64(domain)), index)
    }

    #[inline]
    pub fn next_u32(&mut self) -> u32 {
        let old = self.state;
        self.state = old.wrapping_mul(PCG_MULT).wrapping_add(self.inc);
        let xorshifted = (((old >> 18) ^ old) >> 27) as u32;
        let rot = (old >> 59) as u32;
        xorshifted.rotate_right(rot)
    }

    /// Uniform in `[0, 1)`.
    #[inline]
    pub fn next_f32(&mut self) -> f32 {
        (self.next_u32() >> 8) as f32 * (1.0 / 16_777_216.0)
    }

    #[inline]
    pub fn next_2d(&mut self) -> Vec2 {
        Vec2::new(self.next_f32(), self.next_f32())
    }
}

/// Largest f32 below one: keeps `u * n` of a stratum below `n`.
pub const ONE_MINUS_EPSILON: f32 = 1.0 - f32::EPSILON / 2.0;

/// Sample `i` of an `nx × ny` stratified grid, jittered by `jitter` in `[0,1)²`.
#[inline]
pub fn stratified(i: u32, nx: u32, ny: u32, jitter: Vec2) -> Vec2 {
    let x = i % nx;
    let y = (i / nx) % ny;
    Vec2::new(
        ((x as f32 + jitter.x) / nx as f32).min(ONE_MINUS_EPSILON),
        ((y as f32 + jitter.y) / ny as f32).min(ONE_MINUS_EPSILON),
    )
}

/// Near-square factorisation `nx × ny = n` with `nx ≥ ny`, for stratifying `n` samples.
pub fn strata_dims(n: u32) -> (u32, u32) {
    let mut ny = (n as f32).sqrt() as u32;
    while ny > 1 && n % ny != 0 {
        ny -= 1;
    }
    let ny = ny.max(1);
    (n / ny, ny)
}

/// Uniform direction on the unit sphere; pdf 1/(4π) sr⁻¹.
#[inline]
pub fn uniform_sphere(u: Vec2) -> Vec3 {
    let z = 1.0 - 2.0 * u.x;
    let r = (1.0 - z * z).max(0.0).sqrt();
    let phi = TAU * u.y;
    Vec3::new(r * phi.cos(), r * phi.sin(), z)
}

pub fn uniform_sphere_pdf() -> f32 {
    1.0 / (4.0 * PI)
}

/// Uniform direction in the cone of half-angle `acos(cos_max)` around +z; pdf 1/(2π(1−cos_max)).
#[inline]
pub fn uniform_cone(u: Vec2, cos_max: f32) -> Vec3 {
    let z = 1.0 - u.x * (1.0 - cos_max);
    let r = (1.0 - z * z).max(0.0).sqrt();
    let phi = TAU * u.y;
    Vec3::new(r * phi.cos(), r * phi.sin(), z)
}

pub fn uniform_cone_pdf(cos_max: f32) -> f32 {
    1.0 / (TAU * (1.0 - cos_max))
}

/// Inverse of [`uniform_cone`] for directions inside the cone.
pub fn uniform_cone_inverse(d: Vec3, cos_max: f32) -> Vec2 {
    let ux = (1.0 - d.z) / (1.0 - cos_max);
    let mut phi = d.y.atan2(d.x);
    if phi < 0.0 {
        phi += TAU;
    }
    Vec2::new(ux, phi / TAU)
}

/// Concentric map of the square onto the unit disk (Shirley and Chiu 1997); pdf 1/π.
#[inline]
pub fn concentric_disk(u: Vec2) -> Vec2 {
    let o = u * 2.0 - Vec2::ONE;
    if o.x == 0.0 && o.y == 0.0 {
        return Vec2::ZERO;
    }
    let (r, theta) = if o.x.abs() > o.y.abs() {
        (o.x, PI / 4.0 * (o.y / o.x))
    } else {
        (o.y, PI / 2.0 - PI / 4.0 * (o.x / o.y))
    };
    Vec2::new(r * theta.cos(), r * theta.sin())
}

/// Inverse of [`concentric_disk`].
pub fn concentric_disk_inverse(p: Vec2) -> Vec2 {
    let r = p.length();
    if r == 0.0 {
        return Vec2::splat(0.5);
    }
    let mut phi = p.y.atan2(p.x);
    if phi < -PI / 4.0 {
        phi += TAU;
    }
    let (a, b) = if phi < PI / 4.0 {
        (r, phi * r * 4.0 / PI)
    } else if phi < 3.0 * PI / 4.0 {
        (-(phi - PI / 2.0) * r * 4.0 / PI, r)
    } else if phi < 5.0 * PI / 4.0 {
        (-r, -(phi - PI) * r * 4.0 / PI)
    } else {
        ((phi - 3.0 * PI / 2.0) * r * 4.0 / PI, -r)
    };
    Vec2::new((a + 1.0) * 0.5, (b + 1.0) * 0.5)
}

/// Cosine-weighted direction on the +z hemisphere (Malley); pdf cosθ/π.
#[inline]
pub fn cosine_hemisphere(u: Vec2) -> Vec3 {
    let d = concentric_disk(u);
    let z = (1.0 - d.length_squared()).max(0.0).sqrt();
    Vec3::new(d.x, d.y, z)
}

pub fn cosine_hemisphere_pdf(cos_theta: f32) -> f32 {
    cos_theta.max(0.0) / PI
}

/// Uniform barycentrics `(b1, b2)` on a triangle (the square-root parameterisation); its inverse
/// is [`uniform_triangle_inverse`].
#[inline]
pub fn uniform_triangle(u: Vec2) -> Vec2 {
    let su = u.x.sqrt();
    Vec2::new(su * (1.0 - u.y), su * u.y)
}

pub fn uniform_triangle_inverse(b: Vec2) -> Vec2 {
    let su = b.x + b.y;
    let ux = su * su;
    let uy = if su > 0.0 { b.y / su } else { 0.5 };
    Vec2::new(ux, uy)
}

/// Picks an entry of a prefix-sum table (`cdf[i]` = sum of weights `0..=i`) by `u ∈ [0,1)` and
/// returns the index with `u` re-scaled to `[0,1)` inside the chosen entry, so the same random
/// number can place the sample inside it.
#[inline]
pub fn sample_prefix_sum(cdf: &[f32], u: f32) -> (usize, f32) {
    let total = *cdf.last().expect("non-empty prefix sum");
    let target = u * total;
    let i = cdf.partition_point(|&c| c <= target).min(cdf.len() - 1);
    let lo = if i == 0 { 0.0 } else { cdf[i - 1] };
    let w = cdf[i] - lo;
    let rem = if w > 0.0 { ((target - lo) / w).clamp(0.0, ONE_MINUS_EPSILON) } else { 0.0 };
    (i, rem)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn streams_are_reproducible_and_distinct() {
        let a: Vec<u32> = (0..8).map({
            let mut r = Rng::new(3, 9);
            move |_| r.next_u32()
        }).collect();
        let b: Vec<u32> = (0..8).map({
            let mut r = Rng::new(3, 9);
            move |_| r.next_u32()
        }).collect();
        let c: Vec<u32> = (0..8).map({
            let mut r = Rng::new(3, 10);
            move |_| r.next_u32()
        }).collect();
        assert_eq!(a, b);
        assert_ne!(a, c);
        let mut r = Rng::new(0, 0);
        for _ in 0..100_000 {
            let x = r.next_f32();
            assert!((0.0..1.0).contains(&x));
        }
    }

    #[test]
    fn warps_round_trip_through_their_inverses() {
        let mut r = Rng::new(11, 1);
        for _ in 0..10_000 {
            let u = r.next_2d();
            let d = concentric_disk(u);
            assert!(d.length() <= 1.0 + 1e-6);
            assert!((concentric_disk_inverse(d) - u).length() < 1e-4, "{u:?}");
            let b = uniform_triangle(u);
            assert!(b.x >= 0.0 && b.y >= 0.0 && b.x + b.y <= 1.0 + 1e-6);
            assert!((uniform_triangle_inverse(b) - u).length() < 1e-3, "{u:?}");
            let c = uniform_cone(u, 0.6);
            assert!(c.z >= 0.6 - 1e-6);
            assert!((uniform_cone_inverse(c, 0.6) - u).length() < 1e-3);
        }
    }

    #[test]
    fn prefix_sum_sampling_picks_by_weight() {
        let cdf = [1.0, 1.0, 4.0, 5.0]; // weights 1, 0, 3, 1
        assert_eq!(sample_prefix_sum(&cdf, 0.0).0, 0);
        assert_eq!(sample_prefix_sum(&cdf, 0.19).0, 0);
        assert_eq!(sample_prefix_sum(&cdf, 0.21).0, 2);
        assert_eq!(sample_prefix_sum(&cdf, 0.79).0, 2);
        assert_eq!(sample_prefix_sum(&cdf, 0.81).0, 3);
        let (i, rem) = sample_prefix_sum(&cdf, 0.5);
        assert_eq!(i, 2);
        assert!((rem - 0.5).abs() < 1e-6);
    }

    #[test]
    fn strata_dims_multiply_back() {
        for n in 1..200 {
            let (x, y) = strata_dims(n);
            assert_eq!(x * y, n);
            assert!(x >= y);
        }
    }
}
