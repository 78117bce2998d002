//! Real-level layout through whole bakes: texel density sizes maps by area, atlas pages never
//! let two objects share a texel, a mesh too big for its requested map still bakes (with one
//! warning), and the atlas bakes the same bytes on one and two threads.

use glam::{Vec2, Vec3};
use photonbake::progress::Progress;
use photonbake::scene::{gltf_import, Light, LightKind, Material, Mesh, Scene};
use photonbake::{bake, BakeOutput, BakeSettings};
use std::path::Path;

fn settings(pairs: &[&str]) -> BakeSettings {
    let mut s = BakeSettings::preset("draft").unwrap();
    s.apply_pairs(pairs.iter().copied()).unwrap();
    s
}

/// A horizontal `side × side` m quad at height `z` with full-square lightmap UVs.
fn quad(name: &str, side: f32, x: f32, z: f32) -> Mesh {
    Mesh {
        name: name.into(),
        positions: vec![Vec3::new(x, z, 0.0), Vec3::new(x + side, z, 0.0), Vec3::new(x + side, z, side), Vec3::new(x, z, side)],
        lightmap_uvs: Some(vec![Vec2::new(0.0, 0.0), Vec2::new(1.0, 0.0), Vec2::new(1.0, 1.0), Vec2::new(0.0, 1.0)]),
        indices: vec![[0, 2, 1], [0, 3, 2]],
        material_indices: vec![0, 0],
        ..Default::default()
    }
}

fn quads_scene(sides: &[f32]) -> Scene {
    let mut s = Scene::new("quads");
    s.materials.push(Material::default());
    let mut x = 0.0;
    for (i, &side) in sides.iter().enumerate() {
        s.meshes.push(quad(&format!("Quad{i}"), side, x, 0.0));
        x += side + 1.0;
    }
    s.lights.push(Light { name: "Sun".into(), kind: LightKind::Sun { direction: -Vec3::Y, angle: 0.0 }, color: Vec3::ONE, power: 3.0 });
    s
}

/// The bundled Cornell box with the lightmap UVs of the meshes named in `unwrap` dropped (the
/// bake unwraps those).
fn box_scene(unwrap: &[&str]) -> Scene {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes/cornell_box.glb");
    let mut scene = gltf_import::load(&path).unwrap().0;
    for m in scene.meshes.iter_mut().filter(|m| unwrap.contains(&m.name.as_str()) || unwrap == ["*"]) {
        m.lightmap_uvs = None;
    }
    scene
}

#[test]
fn texel_density_sizes_maps_with_the_square_root_of_the_area() {
    let mut scene = quads_scene(&[1.0, 2.0, 4.0, 8.0]);
    let out = bake(&mut scene, &settings(&["texel_density=10", "photons=1000"]), &Progress::none()).unwrap();
    let sides: Vec<u32> = out.images.iter().map(|i| i.resolution).collect();
    // 1, 2, 4, 8 m at 10 texels/m, rounded up to multiples of 4 (and at least 16).
    assert_eq!(sides, vec![16, 20, 40, 80]);
    let r = &out.report.objects;
    assert!((r.get("Quad3").unwrap().texel_density - 10.0).abs() < 1e-3);
}

/// Per page, which object owns each texel with sample points (two never share one).
fn owners(out: &BakeOutput, scene: &Scene) -> Vec<Vec<Option<u32>>> {
    let mut pages: Vec<Vec<Option<u32>>> = out.images.iter().map(|i| vec![None; (i.resolution * i.resolution) as usize]).collect();
    for o in &out.objects {
        let image = &out.images[o.image];
        let n = image.resolution as f32;
        let m = &scene.meshes[o.object as usize];
        let uv = m.lightmap_uvs.as_ref().unwrap();
        for t in &m.indices {
            let p = t.map(|i| uv[i as usize] * n);
            let (lo, hi) = (p[0].min(p[1]).min(p[2]).floor(), p[0].max(p[1]).max(p[2]).ceil());
            for y in lo.y.max(0.0) as u32..(hi.y as u32).min(image.resolution) {
                for x in lo.x.max(0.0) as u32..(hi.x as u32).min(image.resolution) {
                    let c = Vec2::new(x as f32 + 0.5, y as f32 + 0.5);
                    let d = (p[1] - p[0]).perp_dot(p[2] - p[0]);
                    let (l1, l2) = ((c - p[0]).perp_dot(p[2] - p[0]) / d, (p[1] - p[0]).perp_dot(c - p[0]) / d);
                    if l1 >= 0.0 && l2 >= 0.0 && l1 + l2 <= 1.0 {
                        let cell = &mut pages[o.image][(y * image.resolution + x) as usize];
                        assert!(cell.is_none_or(|c| c == o.object), "objects {:?} and {} share texel ({x}, {y}) of {}", cell, o.object, image.name);
                        *cell = Some(o.object);
                    }
                }
            }
        }
    }
    pages
}

#[test]
fn atlas_pages_hold_every_object_and_never_let_two_share_a_texel() {
    // The bundled box (its TallBox for xatlas to unwrap) and quads with lightmap UVs of their own.
    let mut scene = box_scene(&["TallBox"]);
    let material = scene.materials.len() as u32;
    scene.materials.push(Material::default());
    for (i, side) in [1.0f32, 3.0, 0.5].iter().enumerate() {
        let mut q = quad(&format!("Extra{i}"), *side, 5.0 + 4.0 * i as f32, 3.0);
        q.material_indices = vec![material; 2];
        scene.meshes.push(q);
    }
    let out = bake(&mut scene, &settings(&["atlas=128", "texel_density=40", "photons=5000"]), &Progress::none()).unwrap();
    let atlas = out.report.atlas.as_ref().expect("an atlas report");
    assert!(atlas.pages.len() >= 2, "{} pages", atlas.pages.len());
    assert!(out.images.iter().all(|i| i.resolution <= 128 && i.page.is_some()));
    assert!(out.objects.iter().any(|o| o.unwrapped) && out.objects.iter().any(|o| !o.unwrapped));
    let owned = owners(&out, &scene);
    for o in &out.objects {
        let r = out.report.objects.get(&o.name).unwrap();
        assert_eq!(r.page, Some(out.images[o.image].page.unwrap()));
        // Objects with their own UVs move whole (one transform); the bake's charts one by one.
        assert_eq!(r.uv_scale.is_some() && r.uv_offset.is_some(), !o.unwrapped, "{}", o.name);
        assert!(owned[o.image].iter().any(|c| *c == Some(o.object)), "{} has no texel", o.name);
    }
    // Every page's fill is what the report says.
    for (page, image) in atlas.pages.iter().zip(&out.images) {
        assert!(page.fill_rate > 0.0 && page.fill_rate <= 1.0);
        assert_eq!(page.objects.len(), out.objects.iter().filter(|o| out.images[o.image].name == image.name).count());
    }
}

#[test]
fn a_mesh_too_big_for_its_requested_map_still_bakes_and_says_what_it_got() {
    let mut scene = box_scene(&["Room"]);
    for m in &mut scene.meshes {
        m.resolution = 8;
    }
    let out = bake(&mut scene, &settings(&["photons=2000"]), &Progress::none()).unwrap();
    let room = out.images.iter().find(|i| i.name == "Room").expect("the room is baked");
    assert!(room.resolution > 8);
    assert!(out.report.warnings.iter().any(|w| w.contains("mesh 'Room'") && w.contains("do not fit 8×8")), "{:?}", out.report.warnings);
}

#[test]
fn the_atlas_bakes_the_same_bytes_on_one_and_two_threads() {
    let run = |threads: usize| {
        let mut scene = box_scene(&["*"]);
        let s = settings(&["atlas=256", "texel_density=30", "photons=20000"]);
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        let out = pool.install(|| bake(&mut scene, &s, &Progress::none()).unwrap());
        let uvs: Vec<u32> = scene.meshes.iter().flat_map(|m| m.lightmap_uvs.iter().flatten().flat_map(|u| u.to_array().map(f32::to_bits))).collect();
        (out, uvs)
    };
    let ((a, ua), (b, ub)) = (run(1), run(2));
    assert_eq!(ua, ub, "the unwrap and the atlas placement differ");
    assert_eq!(a.images.len(), b.images.len());
    for (x, y) in a.images.iter().zip(&b.images) {
        let bits = |m: &photonbake::LightmapImage| m.lightmap.iter().flat_map(|v| v.to_array().map(f32::to_bits)).collect::<Vec<_>>();
        assert_eq!(bits(x), bits(y), "page {}", x.name);
    }
}
