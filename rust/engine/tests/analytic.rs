//! Whole-bake checks against closed-form answers: a point light over a plane, a point light in a
//! closed diffuse sphere (the thesis' check), a white furnace, and byte-identical bakes on one
//! and two threads.

use glam::{Vec2, Vec3};
use photonbake::progress::Progress;
use photonbake::scene::{gltf_import, Light, LightKind, Material};
use photonbake::testing::{closed_box, soup_mesh, uv_sphere};
use photonbake::{bake, BakeSettings};
use std::f32::consts::PI;
use std::path::Path;

fn reference(p: &str) -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/reference").join(p)
}

fn settings(preset: &str, pairs: &[&str]) -> BakeSettings {
    let mut s = BakeSettings::preset(preset).unwrap();
    s.apply_pairs(pairs.iter().copied()).unwrap();
    s
}

fn percentile(mut v: Vec<f32>, q: f32) -> f32 {
    v.sort_by(f32::total_cmp);
    v[((v.len() - 1) as f32 * q).round() as usize]
}

#[test]
fn point_light_over_a_plane_matches_the_inverse_square_cosine_law() {
    // ../shared/reference/point_plane: 100 W, 1 m above a 4 × 4 m plane. The plane's lightmap
    // UVs map it linearly (uv_map.json): u runs along -x, v along +y (Blender's frame).
    let (mut scene, _) = gltf_import::load(&reference("point_plane/point_plane.glb")).unwrap();
    for m in &mut scene.meshes {
        m.resolution = 64;
    }
    let out = bake(&mut scene, &settings("preview", &["photons=20000", "caustic_photons=0"]), &Progress::none()).unwrap();
    let plane = &out.images[0];
    let (lo, hi) = (0.002004f32, 0.997996f32);
    let mut errors = Vec::new();
    for row in 0..64 {
        for col in 0..64 {
            let u = (col as f32 + 0.5) / 64.0;
            let v_blender = 1.0 - (row as f32 + 0.5) / 64.0;
            if !(lo..=hi).contains(&u) || !(lo..=hi).contains(&v_blender) {
                continue;
            }
            let x = -2.0 + (hi - u) / (hi - lo) * 4.0;
            let y = -2.0 + (v_blender - lo) / (hi - lo) * 4.0;
            let d2 = x * x + y * y + 1.0;
            let cos = 1.0 / d2.sqrt();
            let want = 100.0 / (4.0 * PI) * cos * cos * cos / 1.0 / PI;
            let got = plane.lightmap[row * 64 + col].x;
            errors.push((got / want - 1.0).abs());
        }
    }
    let p99 = percentile(errors, 0.99);
    assert!(p99 < 0.01, "p99 relative error {p99}");
}

fn closed_sphere(albedo: f32, emission: f32, lamp: bool) -> photonbake::scene::Scene {
    let tris = uv_sphere(Vec3::ZERO, 1.0, 24, 48, true);
    let mut s = photonbake::scene::Scene::new("sphere");
    s.materials.push(Material { name: "wall".into(), base_color: Vec3::splat(albedo), emission: Vec3::splat(emission), ..Default::default() });
    let mut m = soup_mesh("Sphere", &tris, 0, 32);
    // Lightmap UVs: each triangle its own small chart on a grid (no two share a texel).
    let k = (tris.len() as f32).sqrt().ceil() as usize;
    let cell = 1.0 / k as f32;
    let mut uvs = Vec::new();
    for i in 0..tris.len() {
        let o = Vec2::new((i % k) as f32, (i / k) as f32) * cell;
        uvs.extend([o + Vec2::new(0.1, 0.1) * cell, o + Vec2::new(0.9, 0.1) * cell, o + Vec2::new(0.1, 0.9) * cell]);
    }
    m.lightmap_uvs = Some(uvs);
    m.resolution = 256;
    s.meshes.push(m);
    if lamp {
        s.lights.push(Light { name: "Lamp".into(), kind: LightKind::Point { position: Vec3::new(0.2, -0.1, 0.15), radius: 0.0 }, color: Vec3::ONE, power: 100.0 });
    }
    s
}

/// Mean texel value over the texels whose centre a triangle covers.
fn mean_covered(out: &photonbake::BakeOutput) -> f32 {
    let m = &out.images[0];
    let vals: Vec<f32> = m.lightmap.iter().map(|v| v.x).filter(|v| *v > 0.0).collect();
    vals.iter().sum::<f32>() / vals.len() as f32
}

#[test]
fn point_light_in_a_closed_sphere_gives_the_thesis_irradiance_with_gather_and_cache() {
    // E = Φ/(4πR²)·1/(1−ρ) on average (the direct part varies with the lamp's offset; the
    // interreflected part is uniform). Texel = E/π.
    let rho = 0.5;
    for preset in ["preview", "production"] {
        let mut scene = closed_sphere(rho, 0.0, true);
        let s = settings(preset, &["photons=400000", "supersampling=1"]);
        let out = bake(&mut scene, &s, &Progress::none()).unwrap();
        let want = 100.0 / (4.0 * PI) / (1.0 - rho) / PI;
        let got = mean_covered(&out);
        assert!((got / want - 1.0).abs() < 0.02, "{preset}: mean texel {got}, want {want}");
    }
}

#[test]
fn white_furnace_inside_an_emitting_sphere() {
    // Every wall emits Le and reflects ρ: the radiance everywhere is Le/(1−ρ), and the
    // irradiance π·Le/(1−ρ), so every texel reads Le/(1−ρ).
    let (le, rho) = (1.0, 0.6);
    for preset in ["preview", "production"] {
        let mut scene = closed_sphere(rho, le, false);
        let s = settings(preset, &["photons=400000", "supersampling=1", "direct_samples=64"]);
        let out = bake(&mut scene, &s, &Progress::none()).unwrap();
        let want = le / (1.0 - rho);
        let got = mean_covered(&out);
        assert!((got / want - 1.0).abs() < 0.02, "{preset}: mean texel {got}, want {want}");
    }
}

#[test]
fn vertex_colours_multiply_the_base_colour() {
    // The thesis sphere again, white, with every vertex coloured ρ = 0.5 (glTF COLOR_0): the
    // interreflected light must be that of a ρ = 0.5 wall, 1/(1−ρ) times the direct.
    let rho = 0.5;
    let mut scene = closed_sphere(1.0, 0.0, true);
    let n = scene.meshes[0].positions.len();
    scene.meshes[0].colors = Some(vec![Vec3::splat(rho); n]);
    let out = bake(&mut scene, &settings("preview", &["photons=400000", "supersampling=1"]), &Progress::none()).unwrap();
    let want = 100.0 / (4.0 * PI) / (1.0 - rho) / PI;
    let got = mean_covered(&out);
    assert!((got / want - 1.0).abs() < 0.02, "mean texel {got}, want {want}");
}

#[test]
fn a_bake_is_the_same_bytes_on_one_and_two_threads() {
    // Both indirect paths: the final gather with its cache, and the photon density lattice.
    for (preset, overrides) in [("production", &["photons=50000", "gather_rays=64", "max_gather_rays=256"][..]), ("draft", &[][..])] {
        let run = |threads: usize| {
            let (mut scene, _) = gltf_import::load(&reference("cornell_mesh/cornell_mesh.glb")).unwrap();
            for m in &mut scene.meshes {
                m.resolution = 32;
            }
            let s = settings(preset, overrides);
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            pool.install(|| bake(&mut scene, &s, &Progress::none()).unwrap())
        };
        let (a, b) = (run(1), run(2));
        assert_eq!(a.images.len(), b.images.len());
        for (x, y) in a.images.iter().zip(&b.images) {
            let bits = |m: &photonbake::LightmapImage| m.lightmap.iter().flat_map(|v| v.to_array().map(f32::to_bits)).collect::<Vec<_>>();
            assert_eq!(bits(x), bits(y), "{preset}: object {}", x.name);
        }
        assert_eq!(a.report.irradiance_cache.records, b.report.irradiance_cache.records);
    }
}

/// The irradiance cache serves every texel: where a gather at every texel finds light, the
/// cached bake has no black texel. `tests/data/courtyard.glb` is the held-out courtyard
/// (scripts/heldout_scenes.py through Blender's glTF exporter: an open-topped room, a pillar, the
/// sun); with four re-covering rounds, neighbour clamping left 24 such holes on its walls.
#[test]
fn the_irradiance_cache_leaves_no_texel_black_that_a_gather_lights() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/courtyard.glb");
    let bake_with = |overrides: &[&str]| {
        let (mut scene, _) = gltf_import::load(&path).unwrap();
        bake(&mut scene, &settings("production", overrides), &Progress::none()).unwrap()
    };
    let (cached, every) = (bake_with(&[]), bake_with(&["irradiance_cache=false"]));
    for (c, e) in cached.images.iter().zip(&every.images) {
        let mean = e.lightmap.iter().map(|v| v.x).sum::<f32>() / e.lightmap.len() as f32;
        let holes = c.lightmap.iter().zip(&e.lightmap).filter(|(c, e)| e.x > 0.2 * mean && c.x < 0.02 * mean).count();
        assert_eq!(holes, 0, "{}: {holes} texels black in the cached bake, lit by the gather at every texel", c.name);
    }
    assert!(cached.report.irradiance_cache.records < every.report.irradiance_cache.gathers / 5, "the cache interpolates");
}

/// No sunlight gets into a closed room. Its six walls are charts that meet edge to edge, with no
/// gutter, as Blender's Lightmap Pack makes them, so a texel on a chart's edge has sample points
/// that do not land on its triangle; they were clamped onto the edge, i.e. onto the line where
/// the wall meets the floor, and rays from there passed outside (a held-out room's floor glowed
/// along one wall at 2.5 times its value).
#[test]
fn sunlight_does_not_leak_into_a_closed_room_at_the_chart_edges() {
    let (lo, hi) = (Vec3::new(-3.0, -3.0, 0.0), Vec3::new(3.0, 3.0, 3.0));
    let tris = closed_box(lo, hi, 2);
    let mut scene = photonbake::scene::Scene::new("closed room");
    scene.materials.push(Material { name: "wall".into(), base_color: Vec3::splat(0.8), ..Default::default() });
    let mut m = soup_mesh("Room", &tris, 0, 64);
    // Each face a third by a half of the map: chart edges fall mid-texel across x.
    let uvs: Vec<Vec2> = tris
        .iter()
        .flat_map(|t| {
            let axis = (0..3).find(|&a| t.iter().all(|p| p[a] == t[0][a])).unwrap();
            let face = axis * 2 + usize::from(t[0][axis] == hi[axis]);
            let (a, b) = ((axis + 1) % 3, (axis + 2) % 3);
            let cell = Vec2::new((face % 3) as f32 / 3.0, (face / 3) as f32 / 2.0);
            t.map(|p| cell + Vec2::new((p[a] - lo[a]) / (hi[a] - lo[a]) / 3.0, (p[b] - lo[b]) / (hi[b] - lo[b]) / 2.0))
        })
        .collect();
    m.lightmap_uvs = Some(uvs);
    scene.meshes.push(m);
    scene.lights.push(Light { name: "Sun".into(), kind: LightKind::Sun { direction: Vec3::new(-0.14, 0.81, -0.57).normalize(), angle: 0.01 }, color: Vec3::ONE, power: 4.0 });
    for preset in ["draft", "production"] {
        let out = bake(&mut scene, &settings(preset, &["photons=50000", "gather_rays=64", "max_gather_rays=256"]), &Progress::none()).unwrap();
        // An open floor under this sun reads 4·0.57/π ≈ 0.73.
        let worst = out.images[0].lightmap.iter().map(|v| v.max_element()).fold(0.0f32, f32::max);
        assert!(worst < 1e-4, "{preset}: a texel inside the closed room reads {worst}");
    }
}
