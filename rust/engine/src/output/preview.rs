//! `preview.png`: a contact sheet of every object's lightmap (plus caustics), tone-mapped with
//! one exposure for the whole sheet, each tile labelled with its file name.

use super::write_atomic;
use crate::bake::LightmapImage;
use crate::error::{Error, Result};
use font8x8::UnicodeFonts;
use glam::Vec3;
use std::path::Path;

const TILE: usize = 256;
const LABEL: usize = 14;
const PAD: usize = 6;

fn draw_text(img: &mut image::RgbImage, x0: usize, y0: usize, text: &str, max_w: usize) {
    let mut x = x0;
    for ch in text.chars() {
        if x + 8 > x0 + max_w {
            break;
        }
        let glyph = font8x8::BASIC_FONTS.get(ch).or_else(|| font8x8::BASIC_FONTS.get('?')).unwrap();
        for (row, bits) in glyph.iter().enumerate() {
            for col in 0..8 {
                if bits & (1 << col) != 0 {
                    let (px, py) = ((x + col) as u32, (y0 + row) as u32);
                    if px < img.width() && py < img.height() {
                        img.put_pixel(px, py, image::Rgb([235, 235, 235]));
                    }
                }
            }
        }
        x += 8;
    }
}

/// Writes the sheet: tiles of 256 px, as square a grid as the object count allows.
pub fn write_contact_sheet(path: &Path, maps: &[LightmapImage], names: &[String]) -> Result<()> {
    let n = maps.len().max(1);
    let cols = (n as f32).sqrt().ceil() as usize;
    let rows = n.div_ceil(cols);
    let w = cols * (TILE + PAD) + PAD;
    let h = rows * (TILE + LABEL + PAD) + PAD;
    let mut img = image::RgbImage::from_pixel(w as u32, h as u32, image::Rgb([32, 32, 36]));
    // One exposure: the 95th percentile of all texels maps to 0.8.
    let mut lum: Vec<f32> = maps
        .iter()
        .flat_map(|m| m.lightmap.iter().enumerate().map(move |(i, v)| (*v + m.caustics.as_ref().map_or(Vec3::ZERO, |c| c[i])).max_element()))
        .filter(|v| *v > 0.0)
        .collect();
    lum.sort_by(f32::total_cmp);
    let p95 = lum.get(lum.len() * 95 / 100).copied().unwrap_or(1.0).max(1e-12);
    let exposure = 0.8 / p95;
    for (k, m) in maps.iter().enumerate() {
        let (cx, cy) = (k % cols, k / cols);
        let (ox, oy) = (PAD + cx * (TILE + PAD), PAD + cy * (TILE + LABEL + PAD));
        let res = m.resolution as usize;
        for ty in 0..TILE {
            for tx in 0..TILE {
                let (sx, sy) = (tx * res / TILE, ty * res / TILE);
                let i = sy * res + sx;
                let v = m.lightmap[i] + m.caustics.as_ref().map_or(Vec3::ZERO, |c| c[i]);
                // Reinhard on each channel after the exposure.
                let t = v * exposure;
                let t = t / (Vec3::ONE + t * 0.25);
                img.put_pixel((ox + tx) as u32, (oy + ty) as u32, image::Rgb([t.x, t.y, t.z].map(crate::srgb::encode_rounded)));
            }
        }
        draw_text(&mut img, ox, oy + TILE + 3, &names[k], TILE);
    }
    write_atomic(path, |tmp| {
        img.save_with_format(tmp, image::ImageFormat::Png).map_err(|e| Error::file(path, format!("cannot write PNG: {e}")))
    })
}
