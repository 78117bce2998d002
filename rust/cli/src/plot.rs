//! A small log–log scatter plot (error against time) drawn with the image crate and an 8×8
//! bitmap font, so the trade study needs no font files or plotting stack.

use font8x8::UnicodeFonts;
use image::{Rgb, RgbImage};

pub struct Series {
    pub name: String,
    pub color: [u8; 3],
    pub points: Vec<(f64, f64)>,
    /// Join the points with lines (in x order).
    pub line: bool,
}

const W: u32 = 1040;
const H: u32 = 640;
const LEFT: u32 = 80;
const RIGHT: u32 = 300;
const TOP: u32 = 40;
const BOTTOM: u32 = 60;

fn text(img: &mut RgbImage, x: i64, y: i64, s: &str, color: Rgb<u8>) {
    let mut cx = x;
    for ch in s.chars() {
        if let Some(g) = font8x8::BASIC_FONTS.get(ch) {
            for (row, bits) in g.iter().enumerate() {
                for col in 0..8 {
                    if bits & (1 << col) != 0 {
                        let (px, py) = (cx + col, y + row as i64);
                        if px >= 0 && py >= 0 && (px as u32) < img.width() && (py as u32) < img.height() {
                            img.put_pixel(px as u32, py as u32, color);
                        }
                    }
                }
            }
        }
        cx += 8;
    }
}

fn line(img: &mut RgbImage, (x0, y0): (f64, f64), (x1, y1): (f64, f64), color: Rgb<u8>) {
    let n = ((x1 - x0).abs().max((y1 - y0).abs()) as usize).max(1);
    for i in 0..=n {
        let t = i as f64 / n as f64;
        let (x, y) = (x0 + (x1 - x0) * t, y0 + (y1 - y0) * t);
        if x >= 0.0 && y >= 0.0 && (x as u32) < img.width() && (y as u32) < img.height() {
            img.put_pixel(x as u32, y as u32, color);
        }
    }
}

/// Writes the plot: x = seconds, y = relative error, both logarithmic.
pub fn write(path: &std::path::Path, title: &str, series: &[Series]) -> Result<(), String> {
    let mut img = RgbImage::from_pixel(W, H, Rgb([255, 255, 255]));
    let all: Vec<(f64, f64)> = series.iter().flat_map(|s| s.points.iter().copied()).filter(|(x, y)| *x > 0.0 && *y > 0.0).collect();
    if all.is_empty() {
        return Err("nothing to plot".into());
    }
    let (mut x0, mut x1) = all.iter().fold((f64::INFINITY, 0.0f64), |(a, b), p| (a.min(p.0), b.max(p.0)));
    let (mut y0, mut y1) = all.iter().fold((f64::INFINITY, 0.0f64), |(a, b), p| (a.min(p.1), b.max(p.1)));
    x0 = 10f64.powf(x0.log10().floor());
    x1 = 10f64.powf(x1.log10().ceil());
    y0 = 10f64.powf(y0.log10().floor());
    y1 = 10f64.powf(y1.log10().ceil());
    let (pw, ph) = ((W - LEFT - RIGHT) as f64, (H - TOP - BOTTOM) as f64);
    let px = |x: f64| LEFT as f64 + (x.log10() - x0.log10()) / (x1.log10() - x0.log10()) * pw;
    let py = |y: f64| TOP as f64 + ph - (y.log10() - y0.log10()) / (y1.log10() - y0.log10()) * ph;
    let grey = Rgb([210, 210, 210]);
    let dark = Rgb([40, 40, 40]);
    // Decade grid and labels.
    let mut d = x0;
    while d <= x1 * 1.0001 {
        for m in 1..10 {
            let v = d * m as f64;
            if v > x1 * 1.0001 {
                break;
            }
            line(&mut img, (px(v), TOP as f64), (px(v), TOP as f64 + ph), if m == 1 { Rgb([170, 170, 170]) } else { grey });
        }
        text(&mut img, px(d) as i64 - 12, (H - BOTTOM + 8) as i64, &format!("{d}"), dark);
        d *= 10.0;
    }
    let mut d = y0;
    while d <= y1 * 1.0001 {
        for m in 1..10 {
            let v = d * m as f64;
            if v > y1 * 1.0001 {
                break;
            }
            line(&mut img, (LEFT as f64, py(v)), (LEFT as f64 + pw, py(v)), if m == 1 { Rgb([170, 170, 170]) } else { grey });
        }
        text(&mut img, 8, py(d) as i64 - 4, &format!("{}%", d * 100.0), dark);
        d *= 10.0;
    }
    line(&mut img, (LEFT as f64, TOP as f64), (LEFT as f64, TOP as f64 + ph), dark);
    line(&mut img, (LEFT as f64, TOP as f64 + ph), (LEFT as f64 + pw, TOP as f64 + ph), dark);
    text(&mut img, LEFT as i64, 12, title, dark);
    text(&mut img, (LEFT as f64 + pw / 2.0) as i64 - 60, (H - 24) as i64, "bake time (s, log)", dark);
    text(&mut img, 8, 24, "error (net relative RMSE vs Cycles, log)", dark);
    for (k, s) in series.iter().enumerate() {
        let c = Rgb(s.color);
        let mut pts: Vec<(f64, f64)> = s.points.iter().copied().filter(|(x, y)| *x > 0.0 && *y > 0.0).collect();
        if s.line {
            pts.sort_by(|a, b| a.0.total_cmp(&b.0));
            for w in pts.windows(2) {
                line(&mut img, (px(w[0].0), py(w[0].1)), (px(w[1].0), py(w[1].1)), c);
            }
        }
        for (x, y) in &pts {
            let (cx, cy) = (px(*x) as i64, py(*y) as i64);
            for dy in -3..=3i64 {
                for dx in -3..=3i64 {
                    if dx * dx + dy * dy <= 10 {
                        let (a, b) = (cx + dx, cy + dy);
                        if a >= 0 && b >= 0 && (a as u32) < W && (b as u32) < H {
                            img.put_pixel(a as u32, b as u32, c);
                        }
                    }
                }
            }
        }
        // Legend.
        let ly = TOP as i64 + 12 + 16 * k as i64;
        let lx = (W - RIGHT + 16) as i64;
        for dy in -3..=3 {
            for dx in -3..=3 {
                img.put_pixel((lx + dx) as u32, (ly + 4 + dy) as u32, c);
            }
        }
        text(&mut img, lx + 10, ly, &s.name, dark);
    }
    img.save(path).map_err(|e| format!("{}: {e}", path.display()))
}
