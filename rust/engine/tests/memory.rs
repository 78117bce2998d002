//! A 2M-triangle scene bakes at `draft` within the memory estimate made before the bake. This
//! file holds one test so that the process' peak resident set is this bake's.

use glam::{Vec2, Vec3};
use photonbake::memory::{peak_rss_bytes, MemoryEstimate};
use photonbake::settings::bytes::format_bytes;
use photonbake::progress::Progress;
use photonbake::scene::{Light, LightKind, Material, Mesh, Scene};
use photonbake::{bake, BakeSettings};

/// A bumpy `k × k`-quad terrain 100 m across with planar lightmap UVs, under a sun.
fn terrain(k: usize) -> Scene {
    let mut positions = Vec::with_capacity((k + 1) * (k + 1));
    let mut uvs = Vec::with_capacity((k + 1) * (k + 1));
    for j in 0..=k {
        for i in 0..=k {
            let (u, v) = (i as f32 / k as f32, j as f32 / k as f32);
            let (x, z) = (u * 100.0 - 50.0, v * 100.0 - 50.0);
            positions.push(Vec3::new(x, (x * 0.3).sin() * (z * 0.2).cos() * 2.0, z));
            uvs.push(Vec2::new(u, v) * 0.98 + 0.01);
        }
    }
    let mut indices = Vec::with_capacity(2 * k * k);
    for j in 0..k as u32 {
        for i in 0..k as u32 {
            let a = j * (k as u32 + 1) + i;
            let (b, c, d) = (a + 1, a + k as u32 + 1, a + k as u32 + 2);
            indices.push([a, c, b]);
            indices.push([b, c, d]);
        }
    }
    let mut s = Scene::new("terrain");
    s.materials.push(Material { base_color: Vec3::splat(0.5), ..Default::default() });
    s.meshes.push(Mesh {
        name: "Terrain".into(),
        material_indices: vec![0; indices.len()],
        positions,
        uvs: Some(uvs.clone()),
        lightmap_uvs: Some(uvs),
        indices,
        resolution: 512,
        bake: true,
        ..Default::default()
    });
    s.lights.push(Light { name: "Sun".into(), kind: LightKind::Sun { direction: Vec3::new(0.3, -1.0, 0.2).normalize(), angle: 0.01 }, color: Vec3::ONE, power: 3.0 });
    s
}

#[test]
fn a_two_million_triangle_draft_bake_stays_within_its_memory_estimate() {
    let mut scene = terrain(1000);
    assert_eq!(scene.triangle_count(), 2_000_000);
    let settings = BakeSettings::preset("draft").unwrap();
    let estimate = MemoryEstimate::of(&scene, &settings);
    let out = bake(&mut scene, &settings, &Progress::none()).unwrap();
    assert!(out.images[0].lightmap.iter().all(|v| v.is_finite()) && out.images[0].lightmap.iter().any(|v| v.max_element() > 0.0));
    assert_eq!(out.report.memory.estimate_bytes, estimate.total);
    let Some(peak) = peak_rss_bytes() else {
        // Not Linux: nothing to measure against.
        return;
    };
    println!("2M triangles, draft: peak {} of an estimated {}", format_bytes(peak), format_bytes(estimate.total));
    assert!(peak <= estimate.total, "peak {} exceeds the estimate {}", format_bytes(peak), format_bytes(estimate.total));
}
