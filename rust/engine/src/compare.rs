//! The agreement metric of `../shared/reference/compare.py`, in Rust, for the trade study and
//! tests: relative RMSE over the texels a Cycles reference covers whose four neighbours are
//! covered too, `net` (the reference's own noise removed in quadrature) and the bias.

use crate::error::{Error, Result};
use glam::Vec3;
use std::path::Path;

/// One object's reference bake: `(H, W)` RGB, row 0 at the top; `None` where uncovered.
pub struct ReferenceObject {
    pub name: String,
    pub width: usize,
    pub height: usize,
    pub texels: Vec<Option<Vec3>>,
    /// The reference's relative noise (meta.json), 0 when unknown.
    pub noise: f64,
}

pub struct Reference {
    pub objects: Vec<ReferenceObject>,
}

/// The figures of one comparison.
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct Score {
    pub rel_rmse: f64,
    pub net: f64,
    pub bias: f64,
    pub ref_noise: f64,
    pub missing: Vec<String>,
}

/// Reads a little-endian float32 `.npy` array of shape `(H, W, 3)`.
pub fn read_npy_f32(path: &Path) -> Result<(Vec<usize>, Vec<f32>)> {
    let b = std::fs::read(path).map_err(|e| Error::file(path, format!("cannot read: {e}")))?;
    if b.len() < 10 || &b[..6] != b"\x93NUMPY" {
        return Err(Error::file(path, "not a .npy file"));
    }
    let (hlen, start) = if b[6] == 1 { (u16::from_le_bytes([b[8], b[9]]) as usize, 10) } else { (u32::from_le_bytes([b[8], b[9], b[10], b[11]]) as usize, 12) };
    let header = std::str::from_utf8(b.get(start..start + hlen).ok_or_else(|| Error::file(path, "truncated header"))?).map_err(|_| Error::file(path, "bad header"))?;
    if !header.contains("'<f4'") || header.contains("'fortran_order': True") {
        return Err(Error::file(path, format!("expected a C-order float32 array, header {header}")));
    }
    let shape_str = header.split("'shape':").nth(1).and_then(|s| s.split(')').next()).ok_or_else(|| Error::file(path, "no shape"))?;
    let shape: Vec<usize> = shape_str.trim_start_matches([' ', '(']).split(',').filter_map(|x| x.trim().parse().ok()).collect();
    let data: Vec<f32> = b[start + hlen..].chunks_exact(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect();
    if data.len() != shape.iter().product::<usize>() {
        return Err(Error::file(path, format!("data length {} does not match shape {shape:?}", data.len())));
    }
    Ok((shape, data))
}

impl Reference {
    /// Loads every `<object>.npy` of a reference folder (Blender's row order, flipped here) and
    /// the noise figures of its meta.json.
    pub fn load(dir: &Path) -> Result<Reference> {
        let meta: serde_json::Value = std::fs::read_to_string(dir.join("meta.json"))
            .ok()
            .and_then(|t| serde_json::from_str(&t).ok())
            .unwrap_or(serde_json::Value::Null);
        let mut names: Vec<String> = std::fs::read_dir(dir)
            .map_err(|e| Error::file(dir, format!("cannot list: {e}")))?
            .filter_map(|e| e.ok())
            .filter_map(|e| e.file_name().to_str().and_then(|n| n.strip_suffix(".npy")).map(str::to_string))
            .collect();
        names.sort();
        let mut objects = Vec::new();
        for name in names {
            let (shape, data) = read_npy_f32(&dir.join(format!("{name}.npy")))?;
            if shape.len() != 3 || shape[2] != 3 {
                return Err(Error::file(dir.join(format!("{name}.npy")), format!("expected shape (H, W, 3), got {shape:?}")));
            }
            let (h, w) = (shape[0], shape[1]);
            let mut texels = vec![None; w * h];
            for row in 0..h {
                for x in 0..w {
                    let i = (row * w + x) * 3;
                    let v = Vec3::new(data[i], data[i + 1], data[i + 2]);
                    // Blender's row 0 is the bottom.
                    texels[(h - 1 - row) * w + x] = (v.x != -1.0).then_some(v);
                }
            }
            let noise = meta["objects"][&name]["noise"].as_f64().unwrap_or(0.0);
            objects.push(ReferenceObject { name, width: w, height: h, texels, noise });
        }
        if objects.is_empty() {
            return Err(Error::file(dir, "no <object>.npy reference in this folder"));
        }
        Ok(Reference { objects })
    }

    /// Scores baked maps (`name → (resolution, lightmap + caustics)`) the way compare.py does.
    pub fn score(&self, lookup: impl Fn(&str) -> Option<(usize, Vec<Vec3>)>) -> Score {
        let (mut total_se, mut total_noise_se, mut total_ref, mut total_sum, mut count) = (0.0f64, 0.0f64, 0.0f64, 0.0f64, 0usize);
        let mut missing = Vec::new();
        for r in &self.objects {
            let Some((res, ours)) = lookup(&r.name) else {
                missing.push(r.name.clone());
                continue;
            };
            if res != r.width || res != r.height {
                missing.push(format!("{}(resolution {res} != {})", r.name, r.width));
                continue;
            }
            let covered = |x: i64, y: i64| x >= 0 && y >= 0 && (x as usize) < r.width && (y as usize) < r.height && r.texels[y as usize * r.width + x as usize].is_some();
            let (mut se, mut sum_r, mut sum_o, mut n) = (0.0f64, 0.0f64, 0.0f64, 0usize);
            for y in 0..r.height as i64 {
                for x in 0..r.width as i64 {
                    if !(covered(x, y) && covered(x - 1, y) && covered(x + 1, y) && covered(x, y - 1) && covered(x, y + 1)) {
                        continue;
                    }
                    let rv = r.texels[y as usize * r.width + x as usize].unwrap();
                    let ov = ours[y as usize * r.width + x as usize];
                    for c in 0..3 {
                        se += ((ov[c] - rv[c]) as f64).powi(2);
                        sum_r += rv[c] as f64;
                        sum_o += ov[c] as f64;
                    }
                    n += 3;
                }
            }
            if n == 0 {
                continue;
            }
            let mean = (sum_r / n as f64).max(1e-12);
            total_se += se;
            total_noise_se += (r.noise * mean).powi(2) * n as f64;
            total_ref += sum_r;
            total_sum += sum_o;
            count += n;
        }
        if count == 0 {
            return Score { missing, rel_rmse: f64::NAN, net: f64::NAN, bias: f64::NAN, ref_noise: 0.0 };
        }
        let mean = total_ref / count as f64;
        Score {
            rel_rmse: (total_se / count as f64).sqrt() / mean,
            net: ((total_se - total_noise_se).max(0.0) / count as f64).sqrt() / mean,
            bias: total_sum / total_ref - 1.0,
            ref_noise: (total_noise_se / count as f64).sqrt() / mean,
            missing,
        }
    }

    /// Scores a bake's maps (lightmap and caustic map summed).
    pub fn score_bake(&self, maps: &[crate::bake::LightmapImage]) -> Score {
        self.score(|name| {
            maps.iter().find(|m| m.name == name).map(|m| {
                let v = match &m.caustics {
                    Some(c) => m.lightmap.iter().zip(c).map(|(a, b)| *a + *b).collect(),
                    None => m.lightmap.clone(),
                };
                (m.resolution as usize, v)
            })
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reference_against_itself_scores_zero() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/reference/cornell_mesh/cycles");
        let r = Reference::load(&dir).unwrap();
        assert_eq!(r.objects.len(), 3);
        let s = r.score(|name| {
            let o = r.objects.iter().find(|o| o.name == name)?;
            Some((o.width, o.texels.iter().map(|t| t.unwrap_or(Vec3::ZERO)).collect()))
        });
        assert!(s.rel_rmse < 1e-12 && s.bias.abs() < 1e-12 && s.missing.is_empty());
        assert!((s.ref_noise - 0.0115).abs() < 5e-4, "{}", s.ref_noise);
        // A uniform 10 % excess is a 10 % bias and about 10 % error.
        let s = r.score(|name| {
            let o = r.objects.iter().find(|o| o.name == name)?;
            Some((o.width, o.texels.iter().map(|t| t.unwrap_or(Vec3::ZERO) * 1.1).collect()))
        });
        assert!((s.bias - 0.1).abs() < 1e-6);
        assert!(s.rel_rmse > 0.09 && s.rel_rmse < 0.2);
    }
}
