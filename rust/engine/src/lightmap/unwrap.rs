//! Lightmap UVs for meshes that have none, from xatlas: charts packed into one atlas of the
//! mesh's lightmap resolution with a gutter of at least [`GUTTER_TEXELS`] texels, so dilation
//! and bilinear filtering never mix charts.

use super::xatlas_ffi as ffi;
use crate::error::{Error, Result};
use glam::{Vec2, Vec3};

/// Empty texels kept between charts.
pub const GUTTER_TEXELS: u32 = 3;

/// A mesh re-indexed by the unwrap: xatlas splits vertices along chart seams.
pub struct Unwrapped {
    /// For every output vertex, the input vertex it copies.
    pub xref: Vec<u32>,
    /// Triangles in the input order, indexing the output vertices.
    pub indices: Vec<[u32; 3]>,
    /// Lightmap UVs of the output vertices, in [0, 1] (image convention).
    pub uvs: Vec<Vec2>,
    pub charts: u32,
}

struct AtlasHandle(*mut ffi::Atlas);

impl Drop for AtlasHandle {
    fn drop(&mut self) {
        // SAFETY: created by ffi::Create, destroyed once.
        unsafe { ffi::Destroy(self.0) }
    }
}

/// Unwraps one mesh for a `resolution × resolution` lightmap. `name` is for messages.
pub fn unwrap(name: &str, positions: &[Vec3], indices: &[[u32; 3]], resolution: u32) -> Result<Unwrapped> {
    if indices.is_empty() {
        return Err(Error::Scene(format!("mesh '{name}': no triangles to unwrap")));
    }
    if resolution < 8 {
        return Err(Error::Scene(format!("mesh '{name}': resolution {resolution} is too small to unwrap into (at least 8)")));
    }
    // Scale positions to O(1): xatlas' epsilons are absolute.
    let mut lo = Vec3::splat(f32::INFINITY);
    let mut hi = Vec3::splat(f32::NEG_INFINITY);
    for p in positions {
        lo = lo.min(*p);
        hi = hi.max(*p);
    }
    let scale = 1.0 / (hi - lo).max_element().max(1e-30);
    let centre = (lo + hi) * 0.5;
    let pos: Vec<[f32; 3]> = positions.iter().map(|p| ((*p - centre) * scale).to_array()).collect();
    let idx: Vec<u32> = indices.iter().flat_map(|t| t.iter().copied()).collect();
    let mut texels_per_unit = 0.0f32;
    // Packing: xatlas' first estimate of the scale leaves much of the atlas empty, so the scale
    // grows while the charts still fit in one atlas and shrinks when they spill over.
    let mut best: Option<Unwrapped> = None;
    let mut best_fill = 0.0f32;
    let mut grow_steps = 0;
    for attempt in 0..12 {
        // SAFETY: the declaration points at `pos` and `idx`, which outlive the atlas calls;
        // the output arrays are read before the atlas is destroyed.
        unsafe {
            let atlas = AtlasHandle(ffi::Create());
            if atlas.0.is_null() {
                return Err(Error::Scene(format!("mesh '{name}': xatlas could not be created")));
            }
            let decl = ffi::MeshDecl {
                vertexCount: pos.len() as u32,
                vertexPositionData: pos.as_ptr() as *const _,
                vertexPositionStride: 12,
                vertexNormalData: std::ptr::null(),
                vertexNormalStride: 0,
                vertexUvData: std::ptr::null(),
                vertexUvStride: 0,
                indexCount: idx.len() as u32,
                indexData: idx.as_ptr() as *const _,
                indexOffset: 0,
                indexFormat: ffi::INDEX_FORMAT_UINT32,
                faceIgnoreData: std::ptr::null(),
            };
            let err = ffi::AddMesh(atlas.0, &decl);
            if err != 0 {
                return Err(Error::Scene(format!("mesh '{name}': xatlas rejected the mesh (error {err})")));
            }
            let pack = ffi::PackOptions {
                attempts: 4096,
                texelsPerUnit: texels_per_unit,
                resolution,
                maxChartSize: resolution,
                blockAlign: false,
                conservative: true,
                padding: GUTTER_TEXELS,
            };
            ffi::Generate(atlas.0, ffi::ChartOptions::default(), None, pack, None, std::ptr::null_mut());
            let a = &*atlas.0;
            if a.meshCount != 1 || a.meshes.is_null() {
                return Err(Error::Scene(format!("mesh '{name}': xatlas produced no output")));
            }
            if a.atlasCount > 1 {
                if best.is_some() {
                    break;
                }
                // Charts spilled into a second atlas: pack them smaller.
                texels_per_unit = a.texelsPerUnit * 0.85f32.powi(attempt + 1).max(0.1);
                continue;
            }
            let m = &*a.meshes;
            let verts = std::slice::from_raw_parts(m.vertexArray, m.vertexCount as usize);
            let out_idx = std::slice::from_raw_parts(m.indexArray, m.indexCount as usize);
            if out_idx.len() != idx.len() {
                return Err(Error::Scene(format!("mesh '{name}': xatlas changed the triangle count")));
            }
            let (w, h) = (a.width.max(1) as f32, a.height.max(1) as f32);
            let uvs = verts.iter().map(|v| Vec2::new(v.uv[0] / w, v.uv[1] / h)).collect();
            let xref = verts.iter().map(|v| v.xref).collect();
            let indices = out_idx.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect();
            let used: Vec2 = verts.iter().fold(Vec2::ZERO, |m, v| m.max(Vec2::new(v.uv[0], v.uv[1])));
            let fill = (used.x / w).max(used.y / h);
            if fill > best_fill {
                best_fill = fill;
                best = Some(Unwrapped { xref, indices, uvs, charts: a.chartCount });
            }
            if fill > 0.9 || grow_steps >= 4 {
                break;
            }
            grow_steps += 1;
            texels_per_unit = a.texelsPerUnit * (0.95 / fill.max(0.05)).min(2.0).sqrt().max(1.02);
        }
    }
    best.ok_or_else(|| Error::Scene(format!("mesh '{name}': xatlas could not fit its charts into one {resolution}×{resolution} atlas")))
}

/// Gives `mesh` lightmap UVs from xatlas, splitting its vertices along the seams.
pub fn unwrap_mesh(mesh: &mut crate::scene::Mesh) -> Result<u32> {
    let u = unwrap(&mesh.name, &mesh.positions, &mesh.indices, mesh.resolution)?;
    let pick = |v: &Vec<Vec3>| u.xref.iter().map(|&i| v[i as usize]).collect::<Vec<_>>();
    mesh.positions = pick(&mesh.positions);
    if let Some(n) = &mesh.normals {
        mesh.normals = Some(pick(n));
    }
    if let Some(t) = &mesh.uvs {
        mesh.uvs = Some(u.xref.iter().map(|&i| t[i as usize]).collect());
    }
    if let Some(src) = &mut mesh.source {
        src.vertex_origin = u.xref.iter().map(|&i| src.vertex_origin[i as usize]).collect();
    }
    mesh.indices = u.indices;
    mesh.lightmap_uvs = Some(u.uvs);
    Ok(u.charts)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::lumpy_sphere;

    /// Texel centres covered by more than one triangle of a UV layout.
    fn overlapping_texels(uvs: &[Vec2], indices: &[[u32; 3]], res: u32) -> usize {
        let mut count = vec![0u8; (res * res) as usize];
        for t in indices {
            let [a, b, c] = t.map(|i| uvs[i as usize] * res as f32);
            let lo = a.min(b).min(c).floor().max(Vec2::ZERO);
            let hi = a.max(b).max(c).ceil().min(Vec2::splat(res as f32));
            for y in lo.y as u32..hi.y as u32 {
                for x in lo.x as u32..hi.x as u32 {
                    let p = Vec2::new(x as f32 + 0.5, y as f32 + 0.5);
                    let d = (b - a).perp_dot(c - a);
                    let l1 = (p - a).perp_dot(c - a) / d;
                    let l2 = (b - a).perp_dot(p - a) / d;
                    // Strictly inside: texels on a shared edge are not overlaps.
                    if l1 > 1e-4 && l2 > 1e-4 && l1 + l2 < 1.0 - 1e-4 {
                        let k = &mut count[(y * res + x) as usize];
                        *k = k.saturating_add(1);
                    }
                }
            }
        }
        count.iter().filter(|&&k| k > 1).count()
    }

    #[test]
    fn unwraps_into_one_atlas_without_overlaps() {
        let tris = lumpy_sphere(Vec3::ZERO, 1.0, 16, 32, 3);
        let positions: Vec<Vec3> = tris.iter().flat_map(|t| t.iter().copied()).collect();
        let indices: Vec<[u32; 3]> = (0..tris.len() as u32).map(|i| [3 * i, 3 * i + 1, 3 * i + 2]).collect();
        let u = unwrap("blob", &positions, &indices, 128).unwrap();
        assert_eq!(u.indices.len(), indices.len());
        assert!(u.charts >= 1);
        assert!(u.uvs.iter().all(|p| p.x >= 0.0 && p.x <= 1.0 && p.y >= 0.0 && p.y <= 1.0));
        assert_eq!(overlapping_texels(&u.uvs, &u.indices, 128), 0);
        // Each output vertex copies its input vertex.
        for (t_in, t_out) in indices.iter().zip(&u.indices) {
            for k in 0..3 {
                assert_eq!(positions[u.xref[t_out[k] as usize] as usize], positions[t_in[k] as usize]);
            }
        }
    }
}
