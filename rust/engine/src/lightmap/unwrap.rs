//! Lightmap UVs for meshes that have none: xatlas' charts (kept whole per polygon where the
//! mesh has polygons), placed into a map sized by texel density or forced, never failing for
//! lack of room (the map grows instead, and the caller says so).

use super::charts;
use super::layout::{self, Size};
use crate::error::Result;
use crate::scene::Mesh;
use glam::Vec2;

/// A mesh re-indexed by the unwrap: xatlas splits vertices along chart seams.
#[derive(Clone, Debug)]
pub struct Unwrapped {
    /// For every output vertex, the input vertex it copies.
    pub xref: Vec<u32>,
    /// Triangles in the input order, indexing the output vertices.
    pub indices: Vec<[u32; 3]>,
    /// Lightmap UVs of the output vertices, in [0, 1] (image convention).
    pub uvs: Vec<Vec2>,
    pub charts: u32,
    /// The map's side, texels.
    pub resolution: u32,
    /// Achieved over requested texel density (1 unless the map hit [`layout::MAX_MAP_SIZE`]).
    pub scale: f32,
    /// Polygons that stay cut between charts (see [`charts::Charts::keep_polygons_whole`]).
    pub cut_polygons: usize,
}

/// Unwraps one mesh. `polygons[t]` (optional) names the polygon of triangle `t`: polygons
/// are kept in one chart. `tight`: pack into the smallest rectangle rather than filling the
/// square (see [`layout::place_charts`]). `name` is for messages.
pub fn unwrap(name: &str, positions: &[glam::Vec3], indices: &[[u32; 3]], polygons: Option<&[u32]>, size: Size, tight: bool) -> Result<Unwrapped> {
    let area = layout::world_area(positions, indices);
    // The density charts are cut at: the requested one, or for a fixed side the one that
    // would fill it about half.
    let density = match size {
        Size::Density(d) => d,
        Size::Fixed(n) => n as f32 * (0.5 / area.max(1e-30)).sqrt() as f32,
    };
    let mut c = charts::compute(name, positions, indices, density)?;
    if let Some(p) = polygons {
        c.keep_polygons_whole(positions, p);
    }
    c.compact();
    let placed = layout::place_charts(&c, size, tight);
    let charts = c.live_charts();
    Ok(Unwrapped { xref: c.xref, indices: c.indices, uvs: placed.uvs, charts, resolution: placed.resolution, scale: placed.scale, cut_polygons: c.cut_polygons })
}

/// Gives `mesh` the unwrap's lightmap UVs and resolution, splitting its vertices along the
/// seams (every per-vertex attribute and the provenance follow).
pub fn apply(mesh: &mut Mesh, u: Unwrapped) {
    let pick = |v: &Vec<glam::Vec3>| u.xref.iter().map(|&i| v[i as usize]).collect::<Vec<_>>();
    mesh.positions = pick(&mesh.positions);
    if let Some(n) = &mesh.normals {
        mesh.normals = Some(pick(n));
    }
    if let Some(c) = &mesh.colors {
        mesh.colors = Some(pick(c));
    }
    if let Some(t) = &mesh.uvs {
        mesh.uvs = Some(u.xref.iter().map(|&i| t[i as usize]).collect());
    }
    if let Some(src) = &mut mesh.source {
        src.vertex_origin = u.xref.iter().map(|&i| src.vertex_origin[i as usize]).collect();
    }
    mesh.indices = u.indices;
    mesh.lightmap_uvs = Some(u.uvs);
    mesh.resolution = u.resolution;
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::lumpy_sphere;
    use glam::Vec3;

    /// Texel centres covered by more than one triangle of a UV layout.
    pub(crate) fn overlapping_texels(uvs: &[Vec2], indices: &[[u32; 3]], res: u32) -> usize {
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

    fn blob() -> (Vec<Vec3>, Vec<[u32; 3]>) {
        let tris = lumpy_sphere(Vec3::ZERO, 1.0, 16, 32, 3);
        let positions: Vec<Vec3> = tris.iter().flat_map(|t| t.iter().copied()).collect();
        let indices: Vec<[u32; 3]> = (0..tris.len() as u32).map(|i| [3 * i, 3 * i + 1, 3 * i + 2]).collect();
        (positions, indices)
    }

    #[test]
    fn unwraps_into_one_map_without_overlaps() {
        let (positions, indices) = blob();
        let u = unwrap("blob", &positions, &indices, None, Size::Fixed(128), false).unwrap();
        assert_eq!((u.indices.len(), u.resolution), (indices.len(), 128));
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

    #[test]
    fn a_map_too_small_for_its_charts_grows_instead_of_failing() {
        let (positions, indices) = blob();
        let u = unwrap("blob", &positions, &indices, None, Size::Fixed(8), false).unwrap();
        assert!(u.resolution > 8, "{}", u.resolution);
        assert_eq!(overlapping_texels(&u.uvs, &u.indices, u.resolution), 0);
    }

    #[test]
    fn the_unwrap_keeps_the_texel_density_on_the_surface_at_any_size() {
        let (positions, indices) = blob();
        for s in [1.0f32, 2.0, 4.0] {
            let p: Vec<Vec3> = positions.iter().map(|q| *q * s).collect();
            let u = unwrap("blob", &p, &indices, None, Size::Density(16.0), false).unwrap();
            let (area, uv) = (crate::lightmap::layout::world_area(&p, &u.indices), crate::lightmap::layout::uv_area(&u.uvs, &u.indices));
            let density = (uv / area).sqrt() as f32 * u.resolution as f32;
            assert!((density / 16.0 - 1.0).abs() < 0.03, "scale {s}: {density} texels/m in a {} map", u.resolution);
            assert_eq!(overlapping_texels(&u.uvs, &u.indices, u.resolution), 0);
        }
    }
}
