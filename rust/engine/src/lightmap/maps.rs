//! The bake's first stage: which objects get lightmap texels, how big each map is, and which
//! image (an object's own map, or an atlas page) every object's texels go to. Meshes without
//! lightmap UVs are unwrapped here, in parallel. Nothing here stops a bake for lack of room:
//! a map grows, or an object shrinks onto its page, with one warning naming it.

use super::atlas::{self, AtlasInput, AtlasPlacement};
use super::layout::{self, Size, MAX_MAP_SIZE};
use super::unwrap;
use crate::error::Result;
use crate::progress::Progress;
use crate::scene::Scene;
use crate::settings::BakeSettings;
use glam::Vec2;
use rayon::prelude::*;

/// One lightmap image of the bake: an object's map, or an atlas page.
#[derive(Clone, Debug, PartialEq)]
pub struct ImageSpec {
    /// The object's name, or `atlas_<k>` for page `k`.
    pub name: String,
    pub resolution: u32,
    /// The page number, for an atlas page.
    pub page: Option<u32>,
}

/// One object that gets lightmap texels.
#[derive(Clone, Debug, PartialEq)]
pub struct PlannedObject {
    /// Index into `Scene::meshes`.
    pub mesh: u32,
    /// Index into [`MapPlan::images`].
    pub image: u32,
    /// The side of the object's own map (before any atlas), texels.
    pub resolution: u32,
    /// Texels per metre the object got (its UV area over its surface area, in its image).
    pub texel_density: f32,
    /// Where its map went in the atlas.
    pub atlas: Option<AtlasPlacement>,
    /// The part of its image it owns (UV, image convention): the whole image, or its
    /// rectangle on an atlas page (UVs outside it get no texels, as outside [0, 1] alone).
    pub uv_bounds: [Vec2; 2],
    /// Its lightmap UVs were made by this bake (xatlas).
    pub generated: bool,
}

/// Every image and which objects fill it.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct MapPlan {
    pub images: Vec<ImageSpec>,
    /// In scene order.
    pub objects: Vec<PlannedObject>,
}

impl MapPlan {
    /// The plan of a scene whose baked meshes already have lightmap UVs and resolutions (a
    /// test's, say): each its own map, as it is.
    pub fn own_maps(scene: &Scene) -> MapPlan {
        let mut plan = MapPlan::default();
        for (i, m) in scene.meshes.iter().enumerate() {
            let Some(uv) = m.lightmap_uvs.as_ref().filter(|_| m.bake && m.resolution > 0 && !m.indices.is_empty()) else { continue };
            let area = layout::world_area(&m.positions, &m.indices);
            let density = (layout::uv_area(uv, &m.indices) / area.max(1e-30)).sqrt() as f32 * m.resolution as f32;
            plan.objects.push(PlannedObject {
                mesh: i as u32,
                image: plan.images.len() as u32,
                resolution: m.resolution,
                texel_density: density,
                atlas: None,
                uv_bounds: [Vec2::ZERO, Vec2::ONE],
                generated: false,
            });
            plan.images.push(ImageSpec { name: m.name.clone(), resolution: m.resolution, page: None });
        }
        plan
    }

    /// The planned object of mesh `mesh`, if it gets texels.
    pub fn object(&self, mesh: usize) -> Option<&PlannedObject> {
        self.objects.iter().find(|o| o.mesh as usize == mesh)
    }
}

/// The map size a mesh asks for: its own resolution, or the bake's density times its scale.
fn requested(settings: &BakeSettings, resolution: u32, scale: f32) -> Size {
    if resolution > 0 {
        Size::Fixed(resolution)
    } else {
        Size::Density(settings.texel_density * scale)
    }
}

/// Plans the maps of `scene` (unwrapping what needs it); `lit[m]` says whether mesh `m` has
/// something diffuse to light. Warnings go to `warnings`.
pub fn plan(scene: &mut Scene, lit: &[bool], settings: &BakeSettings, progress: &Progress, warnings: &mut Vec<String>) -> Result<MapPlan> {
    let baked: Vec<usize> = (0..scene.meshes.len()).filter(|&i| scene.meshes[i].bake && lit[i] && !scene.meshes[i].indices.is_empty()).collect();
    let generated = unwrap_all(scene, &baked, settings, progress, warnings)?;
    for &i in &baked {
        let m = &mut scene.meshes[i];
        if m.resolution == 0 {
            let (area, uv_area) = (layout::world_area(&m.positions, &m.indices), layout::uv_area(m.lightmap_uvs.as_ref().unwrap(), &m.indices));
            let density = settings.texel_density * m.lightmap_scale;
            let wanted = layout::round_side(density * (area / uv_area.max(1e-30)).sqrt() as f32);
            m.resolution = layout::side_for_density(density, area, uv_area);
            if wanted > MAX_MAP_SIZE {
                warnings.push(format!(
                    "mesh '{}': {density} texels/m would take a {wanted}×{wanted} map; it gets {MAX_MAP_SIZE}×{MAX_MAP_SIZE} ({:.1} texels/m)",
                    m.name,
                    density * MAX_MAP_SIZE as f32 / wanted as f32
                ));
            }
        }
    }
    let mut objects: Vec<PlannedObject> = baked
        .iter()
        .map(|&i| {
            let m = &scene.meshes[i];
            let (area, uv_area) = (layout::world_area(&m.positions, &m.indices), layout::uv_area(m.lightmap_uvs.as_ref().unwrap(), &m.indices));
            PlannedObject {
                mesh: i as u32,
                image: 0,
                resolution: m.resolution,
                texel_density: (uv_area / area.max(1e-30)).sqrt() as f32 * m.resolution as f32,
                atlas: None,
                uv_bounds: [Vec2::ZERO, Vec2::ONE],
                generated: generated.contains(&i),
            }
        })
        .collect();
    let images = if settings.atlas > 0 {
        pack_atlas(scene, &mut objects, settings.atlas, warnings)
    } else {
        objects
            .iter_mut()
            .enumerate()
            .map(|(k, o)| {
                o.image = k as u32;
                ImageSpec { name: scene.meshes[o.mesh as usize].name.clone(), resolution: o.resolution, page: None }
            })
            .collect()
    };
    Ok(MapPlan { images, objects })
}

/// Unwraps the meshes of `baked` that have no lightmap UVs, in parallel (largest first, so
/// that the big ones do not end up last on one thread). Returns the meshes unwrapped.
fn unwrap_all(scene: &mut Scene, baked: &[usize], settings: &BakeSettings, progress: &Progress, warnings: &mut Vec<String>) -> Result<Vec<usize>> {
    let mut todo: Vec<usize> = baked.iter().copied().filter(|&i| scene.meshes[i].lightmap_uvs.is_none()).collect();
    if todo.is_empty() {
        return Ok(todo);
    }
    todo.sort_by_key(|&i| (std::cmp::Reverse(scene.meshes[i].indices.len()), i));
    let total: usize = todo.iter().map(|&i| scene.meshes[i].indices.len()).sum();
    let done = std::sync::atomic::AtomicUsize::new(0);
    progress.update("unwrap", 0.0)?;
    let meshes = &scene.meshes;
    // One task per mesh, largest first, each reporting progress as it finishes.
    let mut results: Vec<(usize, unwrap::Unwrapped, Size)> = todo
        .par_iter()
        .with_max_len(1)
        .map(|&i| {
            let m = &meshes[i];
            let size = requested(settings, m.resolution, m.lightmap_scale);
            let u = unwrap::unwrap(&m.name, &m.positions, &m.indices, m.polygons.as_deref(), size, settings.atlas > 0)?;
            let finished = done.fetch_add(m.indices.len(), std::sync::atomic::Ordering::Relaxed) + m.indices.len();
            progress.update("unwrap", finished as f32 / total.max(1) as f32)?;
            Ok((i, u, size))
        })
        .collect::<Result<Vec<_>>>()?;
    results.sort_by_key(|r| r.0);
    let mut unwrapped = Vec::with_capacity(results.len());
    for (i, u, size) in results {
        let m = &mut scene.meshes[i];
        let mut note = format!("mesh '{}': no lightmap UVs; unwrapped with xatlas into {} chart(s), {}×{} texels", m.name, u.charts, u.resolution, u.resolution);
        match size {
            Size::Fixed(n) if u.resolution > n => note += &format!(" (its charts do not fit {n}×{n})"),
            Size::Density(d) if u.scale < 1.0 => note += &format!(" ({:.1} texels/m: {d} would need more than {MAX_MAP_SIZE}×{MAX_MAP_SIZE})", d * u.scale),
            _ => {}
        }
        if u.cut_polygons > 0 {
            note += &format!("; {} polygon(s) stay cut between charts", u.cut_polygons);
        }
        warnings.push(note);
        unwrap::apply(m, u);
        unwrapped.push(i);
    }
    Ok(unwrapped)
}

/// Packs every object's charts into pages of `size` (see [`atlas`]), its lightmap UVs
/// rewritten in page space. Returns the pages.
fn pack_atlas(scene: &mut Scene, objects: &mut [PlannedObject], size: u32, warnings: &mut Vec<String>) -> Vec<ImageSpec> {
    let inputs: Vec<AtlasInput> = objects
        .iter()
        .map(|o| {
            let m = &scene.meshes[o.mesh as usize];
            AtlasInput { uvs: m.lightmap_uvs.as_ref().unwrap(), indices: &m.indices, resolution: o.resolution, loose_charts: o.generated }
        })
        .collect();
    let atlas::AtlasLayout { objects: placements, uvs, bounds, shrunk, sides } = atlas::place_on_pages(&inputs, size);
    for &k in &shrunk {
        let o = &objects[k];
        warnings.push(format!(
            "mesh '{}': its charts at {:.1} texels/m do not fit a {size}×{size} atlas page; scaled onto one ({:.1} texels/m)",
            scene.meshes[o.mesh as usize].name,
            o.texel_density,
            o.texel_density * placements[k].texel_scale
        ));
    }
    for (((o, p), uvs), bounds) in objects.iter_mut().zip(placements).zip(uvs).zip(bounds) {
        scene.meshes[o.mesh as usize].lightmap_uvs = Some(uvs);
        o.uv_bounds = bounds;
        o.texel_density *= p.texel_scale;
        o.image = p.page;
        o.atlas = Some(p);
    }
    sides.iter().enumerate().map(|(k, &s)| ImageSpec { name: format!("atlas_{k}"), resolution: s, page: Some(k as u32) }).collect()
}
