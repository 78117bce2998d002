//! An environment image from a file: an equirectangular OpenEXR (`.exr`) or Radiance HDR
//! (`.hdr`) of linear radiance, as users light levels with.

use super::EnvironmentImage;
use crate::error::{Error, Result};
use glam::Vec3;
use std::path::Path;

/// Reads `path` (row 0 at the top, the zenith). Errors name the file.
pub fn load_environment(path: &Path) -> Result<EnvironmentImage> {
    let ext = path.extension().and_then(|e| e.to_str()).unwrap_or("").to_ascii_lowercase();
    let (width, height, texels) = match ext.as_str() {
        "exr" => crate::output::exr_file::read_rgb(path)?,
        "hdr" => {
            let img = image::open(path).map_err(|e| Error::file(path, format!("cannot read the HDR image: {e}")))?.into_rgb32f();
            let (w, h) = img.dimensions();
            (w as usize, h as usize, img.pixels().map(|p| Vec3::new(p[0], p[1], p[2])).collect())
        }
        _ => return Err(Error::file(path, "an environment image must be an equirectangular .exr or .hdr")),
    };
    if width < 2 || height < 1 {
        return Err(Error::file(path, format!("the environment image is {width}×{height}; it needs at least 2×1 texels")));
    }
    if let Some(i) = texels.iter().position(|t| !t.is_finite() || t.min_element() < 0.0) {
        return Err(Error::file(path, format!("texel ({}, {}) is {:?}: radiance must be finite and >= 0", i % width, i / width, texels[i])));
    }
    Ok(EnvironmentImage { width: width as u32, height: height as u32, texels })
}
