//! The stored photon: 20 bytes (position 12, shared-exponent RGB power 4, the octahedral normal of
//! the surface on the side it arrived from 2, and 2 bytes holding the kd-tree split axis, the path
//! kind and the light).

use glam::{Vec2, Vec3};

/// How the photon's path reached the surface it is stored on.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u8)]
pub enum PathKind {
    /// Straight from a light: direct lighting, which the bake computes exactly.
    Direct = 0,
    /// After at least one diffuse bounce.
    Indirect = 1,
    /// Light → one or more specular bounces → here: a caustic.
    Caustic = 2,
}

/// Light index stored when a scene has more lights than the 12 bits hold.
pub const LIGHT_OVERFLOW: u16 = 0x0FFF;

#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(C)]
pub struct Photon {
    pub pos: [f32; 3],
    rgbe: [u8; 4],
    normal: [u8; 2],
    /// bits 0–1: split axis (3 = none); 2–3: [`PathKind`]; 4–15: light index.
    meta: u16,
}

const _: () = assert!(std::mem::size_of::<Photon>() == 20);

/// Ward's shared-exponent RGB: 8-bit mantissas and one exponent, ~0.4 % precision relative to
/// the largest channel, over 2^±127.
pub fn encode_rgbe(c: Vec3) -> [u8; 4] {
    let m = c.max_element();
    if !(m > 1e-32) || !m.is_finite() {
        return [0; 4];
    }
    // m = mantissa · 2^exp with the mantissa in [0.5, 1); the scale is mantissa · 256 / m.
    let exp = frexp_exponent(m);
    let scale = exp2i(8 - exp);
    let q = |x: f32| ((x.max(0.0) * scale) as u32).min(255) as u8;
    [q(c.x), q(c.y), q(c.z), (exp + 128).clamp(0, 255) as u8]
}

pub fn decode_rgbe(e: [u8; 4]) -> Vec3 {
    if e[3] == 0 && e[0] == 0 && e[1] == 0 && e[2] == 0 {
        return Vec3::ZERO;
    }
    let f = exp2i(e[3] as i32 - 128 - 8);
    // +0.5: the centre of the quantisation interval, so rounding is unbiased on average.
    Vec3::new((e[0] as f32 + 0.5) * f, (e[1] as f32 + 0.5) * f, (e[2] as f32 + 0.5) * f)
}

/// 2^k, exactly: built from its bits where that is a normal float (this sits in every photon
/// lookup, and `powi` on f32 is a library call).
#[inline]
fn exp2i(k: i32) -> f32 {
    if (-126..=127).contains(&k) {
        f32::from_bits(((k + 127) as u32) << 23)
    } else {
        2.0f32.powi(k)
    }
}

/// The `exp` of `x = mantissa · 2^exp` with the mantissa in [0.5, 1), for finite `x > 0`.
/// Read off the float's bits (a `log2` per photon was most of the map's conversion time).
fn frexp_exponent(x: f32) -> i32 {
    let biased = ((x.to_bits() >> 23) & 0xFF) as i32;
    if biased == 0 {
        // Subnormal: scale into the normal range first.
        return frexp_exponent(x * exp2i(64)) - 64;
    }
    biased - 126
}

/// Octahedral map of a unit vector to `[-1,1]²` (Meyer et al.).
pub fn oct_encode(d: Vec3) -> Vec2 {
    let l1 = d.x.abs() + d.y.abs() + d.z.abs();
    let p = Vec2::new(d.x, d.y) / l1.max(1e-30);
    if d.z < 0.0 {
        Vec2::new((1.0 - p.y.abs()) * p.x.signum(), (1.0 - p.x.abs()) * p.y.signum())
    } else {
        p
    }
}

pub fn oct_decode(p: Vec2) -> Vec3 {
    oct_decode_unnormalized(p).normalize()
}

/// [`oct_decode`] without the final normalisation: a vector of the right direction but not
/// unit length, enough for side tests.
#[inline]
fn oct_decode_unnormalized(p: Vec2) -> Vec3 {
    let z = 1.0 - p.x.abs() - p.y.abs();
    let t = (-z).max(0.0);
    let x = p.x + if p.x >= 0.0 { -t } else { t };
    let y = p.y + if p.y >= 0.0 { -t } else { t };
    Vec3::new(x, y, z)
}

fn quantize8(x: f32) -> u8 {
    (((x.clamp(-1.0, 1.0) + 1.0) * 0.5 * 255.0).round()) as u8
}

fn dequantize8(q: u8) -> f32 {
    q as f32 / 255.0 * 2.0 - 1.0
}

impl Photon {
    /// A photon at `pos` on a surface whose unit normal on the side the photon arrived from is
    /// `normal`.
    pub fn new(pos: Vec3, power: Vec3, normal: Vec3, kind: PathKind, light: usize) -> Self {
        let o = oct_encode(normal);
        let light = (light.min(LIGHT_OVERFLOW as usize)) as u16;
        Photon { pos: pos.to_array(), rgbe: encode_rgbe(power), normal: [quantize8(o.x), quantize8(o.y)], meta: 3 | ((kind as u16) << 2) | (light << 4) }
    }

    #[inline]
    pub fn position(&self) -> Vec3 {
        Vec3::from_array(self.pos)
    }

    #[inline]
    pub fn power(&self) -> Vec3 {
        decode_rgbe(self.rgbe)
    }

    /// Normal of the surface the photon lies on, on the side it arrived from (about 1°
    /// precision): a density estimate counts the photons of the surface it is made for, not
    /// those of a wall meeting it or of the far side of a thin one.
    #[inline]
    pub fn normal(&self) -> Vec3 {
        oct_decode(Vec2::new(dequantize8(self.normal[0]), dequantize8(self.normal[1])))
    }

    /// [`Photon::normal`] scaled arbitrarily (without its normalisation).
    #[inline]
    pub fn normal_unnormalized(&self) -> Vec3 {
        oct_decode_unnormalized(Vec2::new(dequantize8(self.normal[0]), dequantize8(self.normal[1])))
    }

    #[inline]
    pub fn kind(&self) -> PathKind {
        match (self.meta >> 2) & 3 {
            0 => PathKind::Direct,
            1 => PathKind::Indirect,
            _ => PathKind::Caustic,
        }
    }

    /// Index of the light the photon came from ([`LIGHT_OVERFLOW`] past 4094 lights).
    #[inline]
    pub fn light(&self) -> u16 {
        self.meta >> 4
    }

    #[inline]
    pub(crate) fn axis(&self) -> usize {
        (self.meta & 3) as usize
    }

    pub(crate) fn set_axis(&mut self, axis: usize) {
        self.meta = (self.meta & !3) | (axis as u16 & 3);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sampling::{uniform_sphere, Rng};

    #[test]
    fn photons_round_trip_within_their_precision() {
        let mut r = Rng::new(4, 4);
        for i in 0..10_000 {
            let d = uniform_sphere(r.next_2d());
            let c = Vec3::new(r.next_f32(), r.next_f32(), r.next_f32()) * 10f32.powi(i % 40 - 20);
            let p = Photon::new(Vec3::new(1.0, -2.0, 3.0), c, d, PathKind::Caustic, i as usize % 5000);
            assert_eq!(p.position(), Vec3::new(1.0, -2.0, 3.0));
            assert!(p.normal().dot(d) > 0.999, "{d:?} -> {:?}", p.normal());
            let back = p.power();
            let m = c.max_element();
            assert!((back - c).abs().max_element() <= m * (1.0 / 128.0), "{c:?} -> {back:?}");
            assert_eq!(p.kind(), PathKind::Caustic);
            assert_eq!(p.light() as usize, (i as usize % 5000).min(LIGHT_OVERFLOW as usize));
        }
        assert_eq!(decode_rgbe(encode_rgbe(Vec3::ZERO)), Vec3::ZERO);
    }

    #[test]
    fn frexp_exponent_brackets_every_kind_of_float() {
        for x in [1.0f32, 0.5, 0.75, 3.0, 1e-30, 1e30, f32::MIN_POSITIVE, f32::MIN_POSITIVE / 3.0, 1e-40, f32::MAX] {
            let e = frexp_exponent(x);
            let m = x as f64 / 2f64.powi(e);
            assert!((0.5..1.0).contains(&m), "{x}: mantissa {m} at exponent {e}");
        }
    }

    #[test]
    fn exp2i_is_powi_over_the_whole_exponent_range() {
        for k in -160..=140 {
            assert_eq!(exp2i(k).to_bits(), 2.0f32.powi(k).to_bits(), "2^{k}");
        }
    }

    #[test]
    fn rgbe_rounding_is_unbiased_on_average() {
        let mut r = Rng::new(8, 8);
        let (mut sum_in, mut sum_out) = (0.0f64, 0.0f64);
        for _ in 0..100_000 {
            let c = Vec3::new(r.next_f32(), r.next_f32() * 0.3, r.next_f32() * 0.1) + 0.01;
            sum_in += c.y as f64;
            sum_out += decode_rgbe(encode_rgbe(c)).y as f64;
        }
        assert!((sum_out / sum_in - 1.0).abs() < 1e-3, "{}", sum_out / sum_in);
    }
}
