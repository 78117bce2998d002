//! The world's light: a uniform radiance, or an equirectangular image of radiance (an HDR
//! environment, as Blender's Environment Texture maps it) times a colour, with the directions
//! importance-sampled by the image's brightness over solid angle.

use crate::sampling::{sample_prefix_sum, uniform_sphere};
use crate::scene::{EnvironmentImage, World};
use glam::{Vec2, Vec3};
use std::f32::consts::PI;

/// Radiance arriving from every direction, W/(m²·sr).
#[derive(Clone, Debug)]
pub struct Environment {
    color: Vec3,
    map: Option<EnvironmentMap>,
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

fn luminance(c: Vec3) -> f32 {
    0.2126 * c.x + 0.7152 * c.y + 0.0722 * c.z
}

impl Environment {
    /// The environment of `world`: its colour alone, or times its image.
    pub fn new(world: &World) -> Environment {
        match &world.image {
            None => Environment { color: world.color, map: None },
            Some(img) => match EnvironmentMap::new(img.clone()) {
                Some(map) => Environment { color: world.color, map: Some(map) },
                // An image black everywhere: no light.
                None => Environment { color: Vec3::ZERO, map: None },
            },
        }
    }

    /// Radiance arriving along `-dir` from direction `dir` (a ray escaping along `dir` sees it).
    pub fn radiance(&self, dir: Vec3) -> Vec3 {
        match &self.map {
            None => self.color,
            Some(m) => self.color * m.lookup(equirectangular(dir)),
        }
    }

    /// A direction drawn in proportion to the radiance (uniformly over the sphere without an
    /// image); `None` where the image is black there.
    pub fn sample(&self, u: Vec2) -> Option<EnvironmentSample> {
        match &self.map {
            None => Some(EnvironmentSample { wi: uniform_sphere(u), radiance: self.color, pdf: 1.0 / (4.0 * PI) }),
            Some(m) => {
                let (uv, pdf) = m.sample(u)?;
                let wi = equirectangular_direction(uv);
                Some(EnvironmentSample { wi, radiance: self.color * m.lookup(uv), pdf })
            }
        }
    }

    /// The solid-angle pdf of [`Self::sample`] drawing `dir`.
    pub fn pdf(&self, dir: Vec3) -> f32 {
        match &self.map {
            None => 1.0 / (4.0 * PI),
            Some(m) => m.pdf(equirectangular(dir)),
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
        (total > 0.0).then(|| EnvironmentMap { width, height, image: image.clone(), columns, rows })
    }

    /// Bilinear radiance at `uv` (v = 0 at the bottom), wrapping around the horizon and
    /// clamped at the poles.
    fn lookup(&self, uv: Vec2) -> Vec3 {
        let (w, h) = (self.width as i64, self.height as i64);
        let x = uv.x * self.width as f32 - 0.5;
        let y = (1.0 - uv.y) * self.height as f32 - 0.5;
        if !(x.is_finite() && y.is_finite()) {
            return Vec3::ZERO;
        }
        let (x0, y0) = (x.floor(), y.floor());
        let (fx, fy) = (x - x0, y - y0);
        let at = |xi: i64, yi: i64| self.image.texels[(yi.clamp(0, h - 1) * w + xi.rem_euclid(w)) as usize];
        let (xi, yi) = (x0 as i64, y0 as i64);
        let top = at(xi, yi).lerp(at(xi + 1, yi), fx);
        let bottom = at(xi, yi + 1).lerp(at(xi + 1, yi + 1), fx);
        top.lerp(bottom, fy)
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
        World { color: Vec3::ONE, image: Some(Arc::new(EnvironmentImage { width: width as u32, height: height as u32, texels })) }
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
    fn a_constant_image_is_the_uniform_world() {
        let env = Environment::new(&world(16, 8, |_| Vec3::splat(0.7)));
        assert!(((env.integral() - Vec3::splat(0.7 * 4.0 * PI)) / (0.7 * 4.0 * PI)).abs().max_element() < 2e-3);
        assert!((env.radiance(Vec3::new(0.3, -0.4, 0.2).normalize()) - Vec3::splat(0.7)).length() < 1e-5);
    }
}
