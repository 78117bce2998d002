//! The world's light: a uniform radiance, or an equirectangular image of radiance (an HDR
//! environment, as Blender's Environment Texture maps it) times a colour, with the directions
//! importance-sampled by the image's brightness over solid angle.
//!
//! An image is split in two for the bake: its *bright part*, the pixels far brighter than the
//! image's mean (a sun), which direct light samples with shadow rays, and the rest (the broad
//! sky), which final gathers see as they see a uniform world. The two parts add up to the
//! image, so the split decides only which stage's noise each part gets.

use super::luminance;
use crate::sampling::{sample_prefix_sum, uniform_sphere};
use crate::scene::{bilinear_taps, EnvironmentImage, World};
use glam::{Vec2, Vec3};
use std::f32::consts::PI;

/// Radiance arriving from every direction, W/(m²·sr).
#[derive(Clone, Debug)]
pub struct Environment {
    color: Vec3,
    map: Option<EnvironmentMap>,
    /// The image's bright part alone (the rest black), when it has one.
    bright: Option<EnvironmentMap>,
    /// Directions are in glTF's frame (see [`World::y_up`]).
    y_up: bool,
}

/// A pixel belongs to an image's bright part when its luminance exceeds this many times the
/// image's mean over the sphere. A gather's cosine rays see a region that much brighter than
/// the average sky too rarely for its light to average out (a sun's disc), while shadow rays
/// aimed at it find it every time; dimmer regions cover enough of the sky for the gather.
pub const BRIGHT_PART_FACTOR: f32 = 10.0;

/// Which of the world's light the direct stage samples.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum WorldPart {
    /// None of it: the gather sees all of it.
    Off,
    /// The bright part of an image; the gather sees the rest (see [`Environment::gathered_radiance`]).
    Bright,
    /// All but the bright part (the broad sky), by the cosine: with `Bright`, the whole world
    /// when no gather runs.
    Rest,
    /// All of it (no gather runs).
    Whole,
}

/// An equirectangular image and its sampling distribution: rows by their summed weight, then
/// the column within the row. A pixel's weight is the brightest luminance among it and its 8
/// neighbours (so that the bilinear lookup is never non-zero where the pdf is zero) times its
/// solid angle's cosine of elevation.
#[derive(Clone, Debug)]
struct EnvironmentMap {
    width: usize,
    height: usize,
    /// Linear radiance, row 0 at the top (the zenith).
    image: std::sync::Arc<EnvironmentImage>,
    /// Per row, the prefix sum of its pixels' weights.
    columns: Vec<Vec<f32>>,
    /// Unoccluded irradiance by normal (Blender's frame).
    irradiance: IrradianceTable,
    /// The prefix sum of the rows' total weights.
    rows: Vec<f32>,
}

/// A direction towards the environment with the radiance from there and the solid-angle pdf
/// it was drawn with.
#[derive(Clone, Copy, Debug)]
pub struct EnvironmentSample {
    pub wi: Vec3,
    pub radiance: Vec3,
    pub pdf: f32,
}

/// Blender's equirectangular coordinates of a direction (Z up): u = 0.5 − atan2(y, x)/2π
/// (+X at the image's centre), v = 0.5 + elevation/π, v = 0 at the bottom.
pub fn equirectangular(dir: Vec3) -> Vec2 {
    let u = 0.5 - dir.y.atan2(dir.x) / (2.0 * PI);
    let v = 0.5 + dir.z.atan2((dir.x * dir.x + dir.y * dir.y).sqrt()) / PI;
    Vec2::new(u, v)
}

/// The direction of equirectangular coordinates `uv` (the inverse of [`equirectangular`]).
pub fn equirectangular_direction(uv: Vec2) -> Vec3 {
    let phi = (0.5 - uv.x) * 2.0 * PI;
    let elevation = (uv.y - 0.5) * PI;
    let c = elevation.cos();
    Vec3::new(phi.cos() * c, phi.sin() * c, elevation.sin())
}

/// A direction about `n` drawn by the cosine from `u`.
fn cosine_about(n: Vec3, u: Vec2) -> Vec3 {
    crate::geometry::Frame::from_normal(n).to_world(crate::sampling::cosine_hemisphere(u))
}

impl Environment {
    /// The environment of `world`: its colour alone, or times its image.
    pub fn new(world: &World) -> Environment {
        let y_up = world.y_up;
        match &world.image {
            None => Environment { color: world.color, map: None, bright: None, y_up },
            Some(img) => match EnvironmentMap::new(img.clone()) {
                Some(map) => {
                    let bright = bright_part(&map).and_then(|part| EnvironmentMap::new(std::sync::Arc::new(part)));
                    Environment { color: world.color, map: Some(map), bright, y_up }
                }
                // An image black everywhere: no light.
                None => Environment { color: Vec3::ZERO, map: None, bright: None, y_up },
            },
        }
    }

    /// Whether the image has a bright part (see [`BRIGHT_PART_FACTOR`]).
    pub fn has_bright_part(&self) -> bool {
        self.bright.is_some()
    }

    /// The parts the direct stage samples, each its own way, when it covers `part` of this
    /// world: the whole of an image with a bright part is its bright part and the rest.
    pub fn direct_parts(&self, part: WorldPart) -> &'static [WorldPart] {
        match (part, self.has_bright_part()) {
            (WorldPart::Off, _) | (WorldPart::Bright | WorldPart::Rest, false) => &[],
            (WorldPart::Whole, true) => &[WorldPart::Bright, WorldPart::Rest],
            (WorldPart::Whole, false) => &[WorldPart::Whole],
            (WorldPart::Bright, true) => &[WorldPart::Bright],
            (WorldPart::Rest, true) => &[WorldPart::Rest],
        }
    }

    /// What a gather ray escaping straight from the texel sees when the direct stage samples
    /// the bright part: the radiance less the bright part's.
    pub fn gathered_radiance(&self, dir: Vec3) -> Vec3 {
        match &self.bright {
            None => self.radiance(dir),
            Some(b) => {
                let uv = equirectangular(self.to_blender(dir));
                let full = self.map.as_ref().map_or(Vec3::ZERO, |m| m.lookup(uv));
                self.color * (full - b.lookup(uv)).max(Vec3::ZERO)
            }
        }
    }

    /// The unoccluded irradiance from `part` on a surface of normal `n`, W/m².
    pub fn direct_irradiance(&self, part: WorldPart, n: Vec3) -> Vec3 {
        match (part, &self.bright) {
            (WorldPart::Off, _) | (WorldPart::Bright, None) => Vec3::ZERO,
            (WorldPart::Bright, Some(b)) => self.color * b.irradiance.lookup(self.to_blender(n)),
            (WorldPart::Rest, None) => self.irradiance(n),
            (WorldPart::Rest, Some(b)) => (self.irradiance(n) - self.color * b.irradiance.lookup(self.to_blender(n))).max(Vec3::ZERO),
            (WorldPart::Whole, _) => self.irradiance(n),
        }
    }

    /// A direct-light sample of `part` at a surface of normal `n` from `u ∈ [0,1)²`: the
    /// direction and its irradiance estimate `L cos θ / pdf` (W/m²); `None` below the surface
    /// or where the part is black.
    ///
    /// The bright part is drawn by its own brightness, the rest by the cosine. The whole image
    /// is drawn half by its brightness (a sun in it), half by the cosine (the broad sky),
    /// weighted by the pair's mixture pdf. A uniform world is drawn by the cosine.
    pub fn direct_sample(&self, part: WorldPart, n: Vec3, u: Vec2) -> Option<(Vec3, Vec3)> {
        let (wi, radiance, pdf) = match (part, &self.bright, &self.map) {
            (WorldPart::Off, _, _) | (WorldPart::Bright, None, _) => return None,
            (WorldPart::Bright, Some(b), _) => {
                let (uv, pdf) = b.sample(u)?;
                (self.from_blender(equirectangular_direction(uv)), self.color * b.lookup(uv), pdf)
            }
            (WorldPart::Rest, _, _) => {
                let wi = cosine_about(n, u);
                (wi, self.gathered_radiance(wi), wi.dot(n) / PI)
            }
            (WorldPart::Whole, _, None) => {
                let wi = cosine_about(n, u);
                (wi, self.color, wi.dot(n) / PI)
            }
            (WorldPart::Whole, _, Some(_)) => {
                let wi = if u.x < 0.5 {
                    cosine_about(n, Vec2::new(u.x * 2.0, u.y))
                } else {
                    self.sample(Vec2::new(u.x * 2.0 - 1.0, u.y))?.wi
                };
                let cos = wi.dot(n);
                (wi, self.radiance(wi), 0.5 * self.pdf(wi) + 0.5 * cos.max(0.0) / PI)
            }
        };
        let cos = wi.dot(n);
        (cos > 0.0 && pdf > 0.0).then(|| (wi, radiance * (cos / pdf)))
    }

    /// A scene direction in Blender's frame (Z up).
    fn to_blender(&self, d: Vec3) -> Vec3 {
        if self.y_up {
            Vec3::new(d.x, -d.z, d.y)
        } else {
            d
        }
    }

    /// A direction in Blender's frame in the scene's.
    fn from_blender(&self, d: Vec3) -> Vec3 {
        if self.y_up {
            Vec3::new(d.x, d.z, -d.y)
        } else {
            d
        }
    }

    /// Radiance arriving along `-dir` from direction `dir` (a ray escaping along `dir` sees it).
    pub fn radiance(&self, dir: Vec3) -> Vec3 {
        match &self.map {
            None => self.color,
            Some(m) => self.color * m.lookup(equirectangular(self.to_blender(dir))),
        }
    }

    /// A direction drawn in proportion to the radiance (uniformly over the sphere without an
    /// image); `None` where the image is black there.
    pub fn sample(&self, u: Vec2) -> Option<EnvironmentSample> {
        match &self.map {
            None => Some(EnvironmentSample { wi: uniform_sphere(u), radiance: self.color, pdf: 1.0 / (4.0 * PI) }),
            Some(m) => {
                let (uv, pdf) = m.sample(u)?;
                let wi = self.from_blender(equirectangular_direction(uv));
                Some(EnvironmentSample { wi, radiance: self.color * m.lookup(uv), pdf })
            }
        }
    }

    /// The solid-angle pdf of [`Self::sample`] drawing `dir`.
    pub fn pdf(&self, dir: Vec3) -> f32 {
        match &self.map {
            None => 1.0 / (4.0 * PI),
            Some(m) => m.pdf(equirectangular(self.to_blender(dir))),
        }
    }

    /// The unoccluded irradiance on a surface of normal `n`, ∫ L max(0, n·ω) dω (W/m²).
    pub fn irradiance(&self, n: Vec3) -> Vec3 {
        match &self.map {
            None => self.color * PI,
            Some(m) => self.color * m.irradiance.lookup(self.to_blender(n)),
        }
    }

    /// Whether the environment is one uniform radiance.
    pub fn is_uniform(&self) -> bool {
        self.map.is_none()
    }

    /// ∫ L dω over the sphere, W/m² per channel (what a disk facing each direction in turn
    /// collects, per unit area): 4π L for a uniform world.
    pub fn integral(&self) -> Vec3 {
        match &self.map {
            None => self.color * (4.0 * PI),
            Some(m) => self.color * m.integral(),
        }
    }
}

/// The pixels of `map`'s image brighter than [`BRIGHT_PART_FACTOR`] times its mean luminance
/// over the sphere, the others black; `None` when no pixel is.
fn bright_part(map: &EnvironmentMap) -> Option<EnvironmentImage> {
    let threshold = BRIGHT_PART_FACTOR * luminance(map.integral()) / (4.0 * PI);
    let image = &map.image;
    let texels: Vec<Vec3> = image.texels.iter().map(|&c| if luminance(c) > threshold { c } else { Vec3::ZERO }).collect();
    texels.iter().any(|c| *c != Vec3::ZERO).then_some(EnvironmentImage { width: image.width, height: image.height, texels })
}

impl EnvironmentMap {
    fn new(image: std::sync::Arc<EnvironmentImage>) -> Option<EnvironmentMap> {
        let (width, height) = (image.width as usize, image.height as usize);
        let texels = &image.texels;
        if width == 0 || height == 0 || texels.len() != width * height {
            return None;
        }
        let lum: Vec<f32> = texels.iter().map(|&c| luminance(c).max(0.0)).collect();
        let mut columns = Vec::with_capacity(height);
        let mut rows = Vec::with_capacity(height);
        let mut total = 0.0f32;
        for r in 0..height {
            let cos_elev = (((r as f32 + 0.5) / height as f32 - 0.5) * PI).cos();
            let mut acc = 0.0f32;
            let mut cdf = Vec::with_capacity(width);
            for c in 0..width {
                let mut peak = 0.0f32;
                for dr in [-1i64, 0, 1] {
                    let rr = (r as i64 + dr).clamp(0, height as i64 - 1) as usize;
                    for dc in [-1i64, 0, 1] {
                        let cc = (c as i64 + dc).rem_euclid(width as i64) as usize;
                        peak = peak.max(lum[rr * width + cc]);
                    }
                }
                acc += peak * cos_elev;
                cdf.push(acc);
            }
            total += acc;
            rows.push(total);
            columns.push(cdf);
        }
        (total > 0.0).then(|| EnvironmentMap { width, height, image: image.clone(), columns, rows, irradiance: IrradianceTable::new(&image) })
    }

    /// Bilinear radiance at `uv` (v = 0 at the bottom), wrapping around the horizon and
    /// clamped at the poles.
    fn lookup(&self, uv: Vec2) -> Vec3 {
        let taps = bilinear_taps(self.image.width, self.image.height, Vec2::new(uv.x, 1.0 - uv.y), true);
        let Some(([a, b, c, d], fx, fy)) = taps else { return Vec3::ZERO };
        let t = &self.image.texels;
        t[a].lerp(t[b], fx).lerp(t[c].lerp(t[d], fx), fy)
    }

    /// Solid angle of a direction at equirectangular `v`, per unit of u·v: 2π · π · cos(elevation).
    fn jacobian(v: f32) -> f32 {
        2.0 * PI * PI * ((v - 0.5) * PI).cos()
    }

    fn sample(&self, u: Vec2) -> Option<(Vec2, f32)> {
        let (r, ry) = sample_prefix_sum(&self.rows, u.y);
        let (c, rx) = sample_prefix_sum(&self.columns[r], u.x);
        let uv = Vec2::new((c as f32 + rx) / self.width as f32, 1.0 - (r as f32 + ry) / self.height as f32);
        let pdf = self.pdf_of(r, c, uv.y);
        (pdf > 0.0).then_some((uv, pdf))
    }

    fn pdf_of(&self, r: usize, c: usize, v: f32) -> f32 {
        let row = &self.columns[r];
        let w = row[c] - if c == 0 { 0.0 } else { row[c - 1] };
        let total = *self.rows.last().unwrap();
        let jac = Self::jacobian(v);
        if !(jac > 0.0) {
            return 0.0;
        }
        // The pixel's share of the weight, spread uniformly over its (u, v) area.
        w / total * (self.width * self.height) as f32 / jac
    }

    fn pdf(&self, uv: Vec2) -> f32 {
        let c = ((uv.x.rem_euclid(1.0)) * self.width as f32) as usize;
        let r = (((1.0 - uv.y) * self.height as f32) as usize).min(self.height - 1);
        self.pdf_of(r, c.min(self.width - 1), uv.y)
    }

    fn integral(&self) -> Vec3 {
        let mut sum = Vec3::ZERO;
        for r in 0..self.height {
            // The row's exact solid angle per pixel: 2π/W · (sin top − sin bottom).
            let elevation = |k: usize| (0.5 - k as f32 / self.height as f32) * PI;
            let omega = 2.0 * PI / self.width as f32 * (elevation(r).sin() - elevation(r + 1).sin());
            for c in 0..self.width {
                sum += self.image.texels[r * self.width + c] * omega;
            }
        }
        sum
    }
}

/// Normals per side of the octahedral grid of [`IrradianceTable`]: irradiance is a cosine
/// convolution of the sky, smooth in the normal, so 64² normals hold it within a fraction of a
/// per cent.
const IRRADIANCE_SIDE: usize = 64;
/// The image is box-filtered to at most this many columns (and half as many rows) for the
/// table: 1.4° blocks, finer than the cosine lobe varies.
const IRRADIANCE_MAX_WIDTH: usize = 256;

/// Unoccluded irradiance on an octahedral grid of normals, interpolated bilinearly.
#[derive(Clone, Debug)]
struct IrradianceTable {
    values: Vec<Vec3>,
}

fn octahedral_encode(n: Vec3) -> Vec2 {
    let p = Vec2::new(n.x, n.y) / (n.x.abs() + n.y.abs() + n.z.abs()).max(f32::MIN_POSITIVE);
    let p = if n.z < 0.0 { Vec2::new((1.0 - p.y.abs()) * p.x.signum(), (1.0 - p.x.abs()) * p.y.signum()) } else { p };
    p * 0.5 + Vec2::splat(0.5)
}

fn octahedral_decode(uv: Vec2) -> Vec3 {
    let p = uv * 2.0 - Vec2::ONE;
    let z = 1.0 - p.x.abs() - p.y.abs();
    let (x, y) = if z < 0.0 { ((1.0 - p.y.abs()) * p.x.signum(), (1.0 - p.x.abs()) * p.y.signum()) } else { (p.x, p.y) };
    Vec3::new(x, y, z).normalize()
}

impl IrradianceTable {
    fn new(image: &EnvironmentImage) -> IrradianceTable {
        use rayon::prelude::*;
        let (w, h) = (image.width as usize, image.height as usize);
        let step = w.div_ceil(IRRADIANCE_MAX_WIDTH).max(1);
        let (bw, bh) = (w.div_ceil(step), h.div_ceil(step));
        // Blocks of the image: mean radiance, direction of the centre, exact solid angle.
        let elevation = |row: f32| (0.5 - row / h as f32) * PI;
        let mut blocks: Vec<(Vec3, Vec3)> = Vec::with_capacity(bw * bh);
        for by in 0..bh {
            let (r0, r1) = (by * step, ((by + 1) * step).min(h));
            let band = elevation(r0 as f32).sin() - elevation(r1 as f32).sin();
            for bx in 0..bw {
                let (c0, c1) = (bx * step, ((bx + 1) * step).min(w));
                let mut sum = Vec3::ZERO;
                for r in r0..r1 {
                    for c in c0..c1 {
                        sum += image.texels[r * w + c];
                    }
                }
                let mean = sum / ((r1 - r0) * (c1 - c0)) as f32;
                let omega = 2.0 * PI * (c1 - c0) as f32 / w as f32 * band;
                let uv = Vec2::new((c0 + c1) as f32 * 0.5 / w as f32, 1.0 - (r0 + r1) as f32 * 0.5 / h as f32);
                // Black blocks add nothing (most of a bright part's image).
                if sum != Vec3::ZERO {
                    blocks.push((equirectangular_direction(uv), mean * omega));
                }
            }
        }
        let values = (0..IRRADIANCE_SIDE * IRRADIANCE_SIDE)
            .into_par_iter()
            .map(|i| {
                let uv = Vec2::new(((i % IRRADIANCE_SIDE) as f32 + 0.5) / IRRADIANCE_SIDE as f32, ((i / IRRADIANCE_SIDE) as f32 + 0.5) / IRRADIANCE_SIDE as f32);
                let n = octahedral_decode(uv);
                blocks.iter().fold(Vec3::ZERO, |acc, (d, flux)| acc + *flux * n.dot(*d).max(0.0))
            })
            .collect();
        IrradianceTable { values }
    }

    fn lookup(&self, n: Vec3) -> Vec3 {
        let side = IRRADIANCE_SIDE as f32;
        let uv = octahedral_encode(n) * side - Vec2::splat(0.5);
        let (x0, y0) = (uv.x.floor(), uv.y.floor());
        let (fx, fy) = (uv.x - x0, uv.y - y0);
        let at = |x: f32, y: f32| self.values[(y.clamp(0.0, side - 1.0) as usize) * IRRADIANCE_SIDE + x.clamp(0.0, side - 1.0) as usize];
        let top = at(x0, y0).lerp(at(x0 + 1.0, y0), fx);
        let bottom = at(x0, y0 + 1.0).lerp(at(x0 + 1.0, y0 + 1.0), fx);
        top.lerp(bottom, fy)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sampling::Rng;
    use crate::scene::EnvironmentImage;
    use std::sync::Arc;

    fn world(width: usize, height: usize, f: impl Fn(Vec3) -> Vec3) -> World {
        let texels = (0..width * height)
            .map(|i| {
                let (c, r) = (i % width, i / width);
                f(equirectangular_direction(Vec2::new((c as f32 + 0.5) / width as f32, 1.0 - (r as f32 + 0.5) / height as f32)))
            })
            .collect();
        World { color: Vec3::ONE, image: Some(Arc::new(EnvironmentImage { width: width as u32, height: height as u32, texels })), y_up: false }
    }

    #[test]
    fn equirectangular_coordinates_round_trip_with_x_at_the_centre() {
        assert!((equirectangular(Vec3::X) - Vec2::new(0.5, 0.5)).length() < 1e-6);
        assert!((equirectangular(Vec3::Z).y - 1.0).abs() < 1e-6);
        // Blender: u = 0.5 − atan2(y, x)/2π, so +Y is at u = 0.25.
        assert!((equirectangular(Vec3::Y).x - 0.25).abs() < 1e-6);
        let mut rng = Rng::new(3, 3);
        for _ in 0..1000 {
            let d = uniform_sphere(rng.next_2d());
            assert!((equirectangular_direction(equirectangular(d)) - d).length() < 1e-4, "{d}");
        }
    }

    #[test]
    fn importance_sampling_is_unbiased_and_matches_its_pdf() {
        // A dim sky with a bright patch near the horizon: E[L/pdf] over samples is ∫L dω.
        let w = world(64, 32, |d| Vec3::splat(0.2) + Vec3::new(40.0, 30.0, 20.0) * (d.dot(Vec3::new(0.6, 0.3, 0.3).normalize()) > 0.97) as u8 as f32);
        let env = Environment::new(&w);
        let mut rng = Rng::new(5, 5);
        let n = 400_000;
        let mut est = Vec3::ZERO;
        for _ in 0..n {
            let s = env.sample(rng.next_2d()).unwrap();
            est += s.radiance / s.pdf;
            assert!((env.pdf(s.wi) / s.pdf - 1.0).abs() < 1e-3, "pdf of a drawn direction {} against {}", env.pdf(s.wi), s.pdf);
        }
        est /= n as f32;
        let want = env.integral();
        assert!(((est - want) / want).abs().max_element() < 0.01, "{est} against {want}");
        // The pdf integrates to 1 over the sphere (uniform directions, E[pdf · 4π] = 1).
        let mut total = 0.0f64;
        for _ in 0..n {
            total += env.pdf(uniform_sphere(rng.next_2d())) as f64 * 4.0 * std::f64::consts::PI;
        }
        assert!((total / n as f64 - 1.0).abs() < 0.01, "{}", total / n as f64);
    }

    #[test]
    fn a_gltf_scene_sees_the_image_turned_as_blender_exports_it() {
        // A bright zenith: up is +Z in Blender, +Y in glTF.
        let mut w = world(32, 16, |d| Vec3::splat(if d.z > 0.9 { 10.0 } else { 0.1 }));
        assert!(Environment::new(&w).radiance(Vec3::Z).x > 5.0);
        w.y_up = true;
        let env = Environment::new(&w);
        assert!(env.radiance(Vec3::Y).x > 5.0 && env.radiance(Vec3::Z).x < 1.0);
        // Blender's +Y (u = 0.25) is glTF's −Z.
        let mut v = world(32, 16, |d| Vec3::splat(if d.y > 0.9 { 10.0 } else { 0.1 }));
        v.y_up = true;
        assert!(Environment::new(&v).radiance(Vec3::NEG_Z).x > 5.0);
        let mut rng = Rng::new(9, 9);
        for _ in 0..200 {
            let s = env.sample(rng.next_2d()).unwrap();
            assert!((env.pdf(s.wi) / s.pdf - 1.0).abs() < 1e-3);
        }
    }

    #[test]
    fn the_irradiance_table_is_the_cosine_integral_of_the_sky() {
        // A bright cap around +X and a dim rest: E(n) by brute-force sampling against the table.
        let w = world(128, 64, |d| Vec3::splat(0.3) + Vec3::new(20.0, 10.0, 5.0) * (d.dot(Vec3::new(0.8, 0.2, 0.55).normalize()) > 0.95) as u8 as f32);
        let env = Environment::new(&w);
        let mut rng = Rng::new(11, 11);
        for n in [Vec3::Z, Vec3::X, Vec3::new(0.3, -0.8, 0.5).normalize(), Vec3::NEG_Z, Vec3::new(-0.6, 0.1, -0.79).normalize()] {
            let count = 200_000;
            let mut e = Vec3::ZERO;
            for _ in 0..count {
                let s = env.sample(rng.next_2d()).unwrap();
                e += s.radiance * (s.wi.dot(n).max(0.0) / s.pdf);
            }
            e /= count as f32;
            let got = env.irradiance(n);
            assert!(((got - e) / e.max(Vec3::splat(0.05))).abs().max_element() < 0.02, "n {n}: table {got}, integral {e}");
        }
        assert!(Environment::new(&World::uniform(Vec3::splat(0.5))).irradiance(Vec3::Z).abs_diff_eq(Vec3::splat(0.5 * PI), 1e-6));
    }

    #[test]
    fn the_bright_part_and_the_gathered_rest_add_up_to_the_sky() {
        // A sky gradient with a small sun: the sun is the bright part, the gradient is not.
        let sun = Vec3::new(0.5, -0.4, 0.6).normalize();
        let w = world(128, 64, |d| Vec3::new(0.2, 0.3, 0.5) * (0.5 + 0.5 * d.z.max(0.0)) + Vec3::splat(800.0) * (d.dot(sun) > 0.9992) as u8 as f32);
        let env = Environment::new(&w);
        assert!(env.has_bright_part());
        assert!(env.gathered_radiance(sun).max_element() < 1.0, "the sun is not gathered: {}", env.gathered_radiance(sun));
        let sky = Vec3::new(-0.3, 0.5, 0.4).normalize();
        assert!((env.gathered_radiance(sky) - env.radiance(sky)).length() < 1e-6, "the sky is gathered whole");
        let mut rng = Rng::new(13, 13);
        for n in [Vec3::Z, sun, Vec3::new(-0.7, 0.2, 0.3).normalize(), Vec3::NEG_Z] {
            // What the gather's cosine rays collect from the rest, π × mean radiance …
            let count = 200_000;
            let frame = crate::geometry::Frame::from_normal(n);
            let mut rest = Vec3::ZERO;
            for _ in 0..count {
                rest += env.gathered_radiance(frame.to_world(crate::sampling::cosine_hemisphere(rng.next_2d())));
            }
            rest *= PI / count as f32;
            // … and what the direct stage's samples of the bright part estimate, which must be
            // its table's irradiance.
            let mut bright = Vec3::ZERO;
            for _ in 0..count {
                if let Some((wi, e)) = env.direct_sample(WorldPart::Bright, n, rng.next_2d()) {
                    assert!(wi.dot(n) > 0.0);
                    bright += e;
                }
            }
            bright /= count as f32;
            let table = env.direct_irradiance(WorldPart::Bright, n);
            assert!(((bright - table) / table.max(Vec3::splat(0.05))).abs().max_element() < 0.02, "n {n}: bright samples {bright}, table {table}");
            let whole = env.direct_irradiance(WorldPart::Whole, n);
            assert!(((rest + table - whole) / whole.max(Vec3::splat(0.05))).abs().max_element() < 0.02, "n {n}: rest {rest} + bright {table} against {whole}");
            // Without a gather direct light takes the rest too, by the cosine: its samples'
            // mean is the rest's exact irradiance, and the two parts' tables make the whole.
            let mut sampled = Vec3::ZERO;
            for _ in 0..count {
                sampled += env.direct_sample(WorldPart::Rest, n, rng.next_2d()).map_or(Vec3::ZERO, |(_, e)| e);
            }
            sampled /= count as f32;
            let rest_table = env.direct_irradiance(WorldPart::Rest, n);
            assert!(((sampled - rest_table) / rest_table.max(Vec3::splat(0.05))).abs().max_element() < 0.02, "n {n}: rest samples {sampled}, table {rest_table}");
            assert!((rest_table + table - whole).abs().max_element() <= 1e-4 * whole.max_element().max(1.0));
        }
        // A sky with no region ten times brighter than its mean has no bright part.
        assert!(!Environment::new(&world(64, 32, |d| Vec3::splat(0.5 + 0.4 * d.z))).has_bright_part());
        assert!(!Environment::new(&World::uniform(Vec3::ONE)).has_bright_part());
    }

    #[test]
    fn a_constant_image_is_the_uniform_world() {
        let env = Environment::new(&world(16, 8, |_| Vec3::splat(0.7)));
        assert!(((env.integral() - Vec3::splat(0.7 * 4.0 * PI)) / (0.7 * 4.0 * PI)).abs().max_element() < 2e-3);
        assert!((env.radiance(Vec3::new(0.3, -0.4, 0.2).normalize()) - Vec3::splat(0.7)).length() < 1e-5);
    }
}
