//! The broad sky from photons must not leak under an overhang. A quad lies on open ground
//! under a uniform sky, with a lid 2 cm above it that reaches 30 cm past it on three sides;
//! the fourth side meets the open ground 1 cm away. Under the lid almost no sky arrives, as
//! Cycles bakes it, but a density estimate's disc reaches out from under it into the ground's
//! sky photons, and the texel's own first shadow rays (four at `draft`, all blocked) leave up to
//! 58 % of the sky likely.

use glam::Vec3;
use photonbake::progress::Progress;
use photonbake::scene::{Material, Scene, World};
use photonbake::testing::soup_mesh;
use photonbake::{bake, BakeSettings};

const RES: u32 = 16;

fn covered_beside_open_ground() -> Scene {
    let mut s = Scene::new("covered quad beside open ground");
    s.materials.push(Material { name: "grey".into(), base_color: Vec3::splat(0.5), ..Default::default() });
    let p = Vec3::new;
    let quad = |x0: f32, x1: f32, z0: f32, z1: f32, y: f32| [[p(x0, y, z0), p(x1, y, z1), p(x1, y, z0)], [p(x0, y, z0), p(x0, y, z1), p(x1, y, z1)]];
    // Ground (facing up) x ∈ [-3, 0]; the covered quad x ∈ [0.01, 1]; the lid 2 cm up, facing
    // down, over x ∈ [0.01, 1.3], z ∈ [-0.3, 1.3].
    let mut ground = soup_mesh("Ground", &quad(-3.0, 0.0, -2.0, 3.0, 0.0), 0, RES);
    ground.bake = false;
    s.meshes.push(ground);
    s.meshes.push(soup_mesh("Covered", &quad(0.01, 1.0, 0.0, 1.0, 0.0), 0, RES));
    let lid = quad(0.01, 1.3, -0.3, 1.3, 0.02).map(|[a, b, c]| [a, c, b]);
    let mut lid = soup_mesh("Lid", &lid, 0, RES);
    lid.bake = false;
    s.meshes.push(lid);
    s.world = Some(World::uniform(Vec3::splat(1.0)));
    s
}

/// The covered quad's mean texel and its largest.
fn covered(settings: &BakeSettings) -> (f32, f32) {
    let out = bake(&mut covered_beside_open_ground(), settings, &Progress::none()).unwrap();
    let image = out.image_of("Covered").unwrap();
    let mean = image.lightmap.iter().map(|c| c.x).sum::<f32>() / image.lightmap.len() as f32;
    (mean, image.lightmap.iter().map(|c| c.x).fold(0.0f32, f32::max))
}

#[test]
fn a_surface_under_an_overhang_does_not_read_the_open_skys_photons() {
    let draft = BakeSettings::preset("draft").unwrap();
    // 1024 sky rays per texel: where even a few per cent of the sky is seen, rays beat photons.
    let (exact, exact_max) = covered(&BakeSettings { direct_samples: 1024, ..draft.clone() });
    let (mean, max) = covered(&draft);
    eprintln!("covered quad: draft mean {mean} (largest {max}); with 1024 rays {exact} ({exact_max})");
    assert!(mean < 1.25 * exact, "draft reads {mean}, 1024 rays {exact}");
    // One of draft's four rays finding the sky gives a texel 0.25 (0.28 when this was written,
    // against 0.11 with 1024 rays); photons from the open ground read up to 0.73 when each texel's
    // own four rays bounded them.
    assert!(max < 0.5, "draft's largest texel {max}, 1024 rays' {exact_max}");
}
