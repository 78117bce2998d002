//! EXR lightmaps: channels R, G, B, row 0 at the top, half floats unless asked for 32-bit.

use super::write_atomic;
use crate::error::{Error, Result};
use exr::prelude::*;
use glam::Vec3;
use std::path::Path;

/// Largest finite half float.
pub const HALF_MAX: f32 = 65504.0;

/// Writes an RGB image. Values beyond the half-float range switch the file to 32-bit floats
/// (returned as a warning), so nothing is ever written as infinity.
pub fn write_rgb(path: &Path, width: usize, height: usize, pixels: &[Vec3], float32: bool) -> Result<Option<String>> {
    assert_eq!(pixels.len(), width * height);
    let over = !float32 && pixels.iter().any(|p| p.max_element() > HALF_MAX);
    let use_f32 = float32 || over;
    let px = |Vec2(x, y): Vec2<usize>| pixels[y * width + x];
    write_atomic(path, |tmp| {
        let r = if use_f32 {
            let ch = SpecificChannels::rgb(|pos| {
                let p = px(pos);
                (p.x, p.y, p.z)
            });
            Image::from_layer(Layer::new((width, height), LayerAttributes::default(), Encoding::SMALL_LOSSLESS, ch)).write().to_file(tmp)
        } else {
            let ch = SpecificChannels::rgb(|pos| {
                let p = px(pos);
                (f16::from_f32(p.x), f16::from_f32(p.y), f16::from_f32(p.z))
            });
            Image::from_layer(Layer::new((width, height), LayerAttributes::default(), Encoding::SMALL_LOSSLESS, ch)).write().to_file(tmp)
        };
        r.map_err(|e| Error::file(path, format!("cannot write EXR: {e}")))
    })?;
    Ok(over.then(|| format!("values above {HALF_MAX} do not fit half floats; {} was written as 32-bit float", path.display())))
}

/// Reads an RGB(A) EXR into `(width, height, pixels)`, row 0 at the top.
pub fn read_rgb(path: &Path) -> Result<(usize, usize, Vec<Vec3>)> {
    let img = read_first_rgba_layer_from_file(
        path,
        |res, _| (res.width(), vec![Vec3::ZERO; res.width() * res.height()]),
        |(w, px), pos, (r, g, b, _a): (f32, f32, f32, f32)| px[pos.y() * *w + pos.x()] = Vec3::new(r, g, b),
    )
    .map_err(|e| Error::file(path, format!("cannot read EXR: {e}")))?;
    let size = img.layer_data.size;
    Ok((size.width(), size.height(), img.layer_data.channel_data.pixels.1))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exr_round_trip_and_half_overflow() {
        let dir = std::env::temp_dir().join(format!("pb-exr-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let px: Vec<Vec3> = (0..12).map(|i| Vec3::new(i as f32, 0.5, 2.0 * i as f32)).collect();
        let p = dir.join("a.exr");
        assert!(write_rgb(&p, 4, 3, &px, false).unwrap().is_none());
        let (w, h, back) = read_rgb(&p).unwrap();
        assert_eq!((w, h), (4, 3));
        assert_eq!(back, px);
        let mut big = px.clone();
        big[5].x = 1e6;
        let warn = write_rgb(&p, 4, 3, &big, false).unwrap();
        assert!(warn.unwrap().contains("32-bit"));
        let (_, _, back) = read_rgb(&p).unwrap();
        assert_eq!(back[5].x, 1e6);
        // No temporary files are left behind.
        let leftovers: Vec<_> = std::fs::read_dir(&dir).unwrap().filter(|e| e.as_ref().unwrap().file_name().to_string_lossy().contains(".tmp")).collect();
        assert!(leftovers.is_empty());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
