//! An estimate of a bake's peak memory, made before the bake starts, so that a bake too large
//! for the machine is refused with a clear message instead of being killed by the system.
//!
//! The estimate is an upper bound built from the sizes of the structures each stage holds at
//! the same time: the scene, the kd-tree (while it is being built, its peak), the photon maps,
//! the texels' sample points and results, and the irradiance cache. It assumes every texel of
//! every map is covered (real charts cover 50–80 %), so it errs high; `report.json` records
//! it beside the measured peak resident set so the two can be compared.

use crate::error::{Error, Result};
use crate::gather::cache::Record;
use crate::gather::irradiance_points::IrradiancePoint;
use crate::lightmap::raster::{SamplePoint, Texel};
use crate::photon::trace::TracedPhoton;
use crate::photon::Photon;
use crate::render_scene::TriangleAttributes;
use crate::scene::Scene;
use crate::settings::bytes::format_bytes;
use crate::settings::{BakeSettings, IndirectMethod};
use crate::gather::photon_density::LATTICE_STRIDE;
use glam::Vec3;
use serde::Serialize;
use std::mem::size_of;

/// The photon density estimate's lattice keeps one f32 radius per `LATTICE_STRIDE²` texels
/// (counted in whole bytes, with one to spare).
const DENSITY_LATTICE_BYTES_PER_TEXEL: usize = size_of::<f32>() / (LATTICE_STRIDE * LATTICE_STRIDE) as usize + 1;

/// Bytes per triangle of the kd-tree build beyond the triangle itself: event keys (6 per
/// triangle per level of the sweep), the scratch the parent's events are split into (two
/// lists of one axis), clipped bounds, side flags, the final leaf lists with their duplicates,
/// the scene's own copy of the vertices, and the second working set of the root's children
/// built in parallel. (Measured on 0.2–2 M triangle terrains by `scripts/bench_memory.py`:
/// about 490 B per triangle in all on two threads.)
const KD_BUILD_BYTES_PER_TRIANGLE: usize = 420;

/// The executable, the thread pool and allocator slack: what a bake of an empty scene holds.
const BASE_BYTES: usize = 24 << 20;

/// Where the estimated peak goes, bytes.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct MemoryEstimate {
    /// The scene as loaded: vertices, indices, textures.
    pub scene: u64,
    /// Per-triangle render data and the kd-tree while it is built.
    pub kdtree: u64,
    /// Global and caustic photon maps, the traced photons kept for precomputation, and the
    /// precomputed irradiance points.
    pub photons: u64,
    /// Sample points, their per-stage results and the output images.
    pub texels: u64,
    /// Irradiance-cache records (final gather only).
    pub cache: u64,
    /// Everything, plus the program's own base.
    pub total: u64,
}

impl MemoryEstimate {
    /// Estimates the peak of baking `scene` (validated) with `settings`.
    pub fn of(scene: &Scene, settings: &BakeSettings) -> MemoryEstimate {
        let mut e = MemoryEstimate::default();
        let tris: usize = scene.meshes.iter().map(|m| m.indices.len()).sum();
        let verts: usize = scene.meshes.iter().map(|m| m.positions.len()).sum();
        // Positions, normals, UVs and lightmap UVs (xatlas may add them), indices, materials.
        let vertex_bytes = size_of::<Vec3>() * 2 + 8 * 2;
        let texture_bytes: usize = scene.textures.iter().map(|t| t.texels.len() * size_of::<Vec3>() + t.alpha.as_ref().map_or(0, |a| a.len() * size_of::<f32>())).sum();
        // The render scene holds a copy of the colour texels, and their mip levels (a third
        // more).
        let texel_bytes: usize = scene.textures.iter().map(|t| t.texels.len() * size_of::<Vec3>()).sum();
        let render_texture_bytes = texel_bytes + texel_bytes / 3;
        // Metallic and roughness channels, read at every hit: each map once, however many
        // inputs share it (one image's two channels, one image's materials).
        let mut maps = std::collections::HashSet::new();
        let scalar_bytes: usize = scene
            .materials
            .iter()
            .flat_map(|m| [&m.metallic_texture, &m.roughness_texture])
            .flatten()
            .filter(|t| maps.insert(std::sync::Arc::as_ptr(&t.map)))
            .map(|t| t.map.bytes())
            .sum();
        e.scene = (verts * vertex_bytes + tris * (12 + 4) + texture_bytes + render_texture_bytes + scalar_bytes) as u64;
        // Vertex colours: per vertex in the scene, per triangle corner in the render scene.
        let colored = scene.meshes.iter().any(|m| m.colors.is_some());
        e.scene += if colored { (verts * size_of::<Vec3>()) as u64 } else { 0 };
        let color_bytes = if colored { size_of::<[Vec3; 3]>() } else { 0 };
        // Normal-mapped scenes hold MikkTSpace tangents per triangle corner (of every triangle).
        let mapped = scene.materials.iter().any(|m| m.normal_texture.is_some());
        let tangent_bytes = if mapped { size_of::<[glam::Vec4; 3]>() } else { 0 };
        e.kdtree = (tris * (size_of::<TriangleAttributes>() + color_bytes + tangent_bytes + KD_BUILD_BYTES_PER_TRIANGLE)) as u64;

        // Traced photons are kept (for the irradiance precomputation) beside the 20-byte map
        // and its splitting planes (under 2 B per photon), with an index per photon while the
        // map is built. (Measured: 53 B per photon.)
        let per_traced = size_of::<TracedPhoton>() + size_of::<Photon>() + 2 + 8;
        let specular = scene.materials.iter().any(|m| m.metallic > 0.0 || m.transmission > 0.0);
        let caustic = if specular { settings.caustic_photons } else { 0 };
        let mut photons = settings.photons * per_traced + caustic * per_traced;
        if settings.indirect == IndirectMethod::FinalGather {
            // Each point with its clearance (4 B), in two bins' trees on average.
            photons += settings.photons / crate::gather::irradiance_points::PRECOMPUTE_EVERY * 2 * (size_of::<IrradiancePoint>() + 4);
        }
        e.photons = photons as u64;

        // Per sample point: the point, its direct/indirect/caustic results; per texel: the
        // texel, the (texel, triangle) candidate pairs, four image planes and the density
        // estimate's lattice radii.
        let ss = settings.supersampling.max(1) as usize;
        let per_point = size_of::<SamplePoint>() + 3 * size_of::<Vec3>();
        let per_texel = size_of::<Texel>() + 2 * 8 + size_of::<Vec3>() + 4 * (size_of::<Vec3>() + 1) + DENSITY_LATTICE_BYTES_PER_TEXEL;
        let texels: usize = scene.meshes.iter().filter(|m| m.bake).map(|m| (predicted_side(m, settings) as usize).pow(2)).sum();
        // Partly covered texels sample up to a 3×3 grid: allow an eighth more points.
        let points = texels * ss * ss * 9 / 8;
        // The direct stage rasterises penumbra texels again from every baked triangle's
        // texel-space UVs.
        let baked_tris: usize = scene.meshes.iter().filter(|m| m.bake).map(|m| m.indices.len()).sum();
        e.texels = (points * per_point + texels * per_texel + baked_tris * size_of::<[glam::Vec2; 3]>()) as u64;
        if settings.indirect == IndirectMethod::FinalGather && settings.irradiance_cache {
            // Records are a fraction of the points (≤ 10 % in production); bound it at 1/4.
            e.cache = (points / 4 * (size_of::<Record>() + 8)) as u64;
        }
        e.total = e.scene + e.kdtree + e.photons + e.texels + e.cache + BASE_BYTES as u64;
        e
    }

    /// Refuses the bake when the estimate exceeds `limit` bytes (0: no limit).
    pub fn check(&self, limit: u64) -> Result<()> {
        if limit == 0 || self.total <= limit {
            return Ok(());
        }
        Err(Error::Memory(format!(
            "the bake needs an estimated {} (kd-tree {}, photons {}, texels {}, cache {}) but the memory limit is {}; \
             lower photons, caustic_photons, resolution or supersampling, or raise memory_limit",
            format_bytes(self.total),
            format_bytes(self.kdtree),
            format_bytes(self.photons),
            format_bytes(self.texels),
            format_bytes(self.cache),
            format_bytes(limit)
        )))
    }
}

/// A mesh's map side as the bake will choose it: its own resolution, or from the texel density
/// (for a mesh still to unwrap, assuming xatlas' charts fill 60 % of their map).
fn predicted_side(m: &crate::scene::Mesh, settings: &BakeSettings) -> u32 {
    use crate::lightmap::layout;
    if m.resolution > 0 {
        return m.resolution;
    }
    let density = settings.texel_density * m.lightmap_scale;
    let uv_area = m.lightmap_uvs.as_ref().map_or(0.6, |uv| layout::uv_area(uv, &m.indices));
    layout::side_for_density(density, layout::world_area(&m.positions, &m.indices), uv_area)
}

/// The process' peak resident set so far, bytes (Linux `VmHWM`; `None` elsewhere).
pub fn peak_rss_bytes() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kib: u64 = line.trim_start_matches("VmHWM:").trim().trim_end_matches("kB").trim().parse().ok()?;
    Some(kib * 1024)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::{closed_box, soup_scene};

    #[test]
    fn the_estimate_grows_with_photons_and_resolution_and_the_limit_refuses() {
        let scene = soup_scene("Box", &closed_box(glam::Vec3::ZERO, glam::Vec3::ONE, 4), Default::default(), 32);
        let s = BakeSettings::preset("draft").unwrap();
        let base = MemoryEstimate::of(&scene, &s);
        let more_photons = MemoryEstimate::of(&scene, &BakeSettings { photons: s.photons * 10, ..s.clone() });
        assert!(more_photons.photons > 9 * base.photons && more_photons.total > base.total);
        let mut big = scene.clone();
        big.meshes.iter_mut().for_each(|m| m.resolution *= 4);
        let bigger = MemoryEstimate::of(&big, &s);
        assert!(bigger.texels > 15 * base.texels);
        assert!(base.check(0).is_ok() && base.check(base.total).is_ok());
        let err = base.check(base.total - 1).unwrap_err().to_string();
        assert!(err.contains("memory limit") && err.contains("photons"), "{err}");
    }
}
