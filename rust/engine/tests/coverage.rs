//! Alpha coverage against closed-form answers: a card over a floor under an overhead sun. Where
//! the card is cut away (alpha mask) the floor gets the open sun; under its solid half it is
//! in shadow; under a partial coverage the sun is dimmed by exactly the coverage.

use glam::{Vec2, Vec3};
use photonbake::progress::Progress;
use photonbake::scene::{AlphaMode, Light, LightKind, Material, Scene, Texture};
use photonbake::testing::soup_mesh;
use photonbake::{bake, BakeSettings};
use std::f32::consts::PI;

/// The sun's irradiance, W/m², falling straight down.
const SUN: f32 = 4.0;
const RES: usize = 32;
const CARD_RES: usize = 16;

/// A 4 × 4 m floor (mapped linearly onto its lightmap) under a 2 × 2 m card 1 m up whose
/// texture is cut away on its half x < 0 (alpha 0 there, 1 on the other half).
fn card_over_floor(mode: AlphaMode, alpha: f32, textured: bool) -> Scene {
    let mut s = Scene::new("card over floor");
    let side = 16usize;
    let coverage: Vec<f32> = (0..side * side).map(|i| if i % side < side / 2 { 0.0 } else { 1.0 }).collect();
    s.textures.push(Texture { name: "leaf".into(), width: side as u32, height: side as u32, texels: vec![Vec3::ONE; side * side], alpha: Some(coverage) });
    s.materials.push(Material { name: "floor".into(), base_color: Vec3::splat(0.5), ..Default::default() });
    s.materials.push(Material {
        name: "card".into(),
        base_color: Vec3::splat(0.5),
        alpha,
        alpha_texture: textured.then_some(0),
        alpha_mode: mode,
        ..Default::default()
    });
    let (a, b, c, d) = (Vec3::new(-2.0, -2.0, 0.0), Vec3::new(2.0, -2.0, 0.0), Vec3::new(2.0, 2.0, 0.0), Vec3::new(-2.0, 2.0, 0.0));
    let mut floor = soup_mesh("Floor", &[[a, b, c], [a, c, d]], 0, RES as u32);
    let to_uv = |p: Vec3| Vec2::new((p.x + 2.0) / 4.0, (p.y + 2.0) / 4.0);
    floor.lightmap_uvs = Some(floor.positions.iter().map(|&p| to_uv(p)).collect());
    s.meshes.push(floor);
    let (e, f, g, h) = (Vec3::new(-1.0, -1.0, 1.0), Vec3::new(1.0, -1.0, 1.0), Vec3::new(1.0, 1.0, 1.0), Vec3::new(-1.0, 1.0, 1.0));
    let mut card = soup_mesh("Card", &[[e, f, g], [e, g, h]], 1, 8);
    card.uvs = Some(card.positions.iter().map(|&p| Vec2::new((p.x + 1.0) / 2.0, (p.y + 1.0) / 2.0)).collect());
    card.lightmap_uvs = card.uvs.clone();
    card.resolution = CARD_RES as u32;
    s.meshes.push(card);
    s.lights.push(Light { name: "Sun".into(), kind: LightKind::Sun { direction: Vec3::NEG_Z, angle: 0.01 }, color: Vec3::ONE, power: SUN });
    s
}

/// Mean floor texel over x ∈ [x0, x1], |y| < 0.8.
fn mean_floor(out: &photonbake::BakeOutput, x0: f32, x1: f32) -> f32 {
    let floor = &out.images[out.objects.iter().find(|o| o.name == "Floor").unwrap().image];
    let (mut sum, mut n) = (0.0f32, 0usize);
    for row in 0..RES {
        for col in 0..RES {
            let x = -2.0 + 4.0 * (col as f32 + 0.5) / RES as f32;
            let y = -2.0 + 4.0 * (row as f32 + 0.5) / RES as f32;
            if (x0..=x1).contains(&x) && y.abs() < 0.8 {
                sum += floor.lightmap[row * RES + col].x;
                n += 1;
            }
        }
    }
    sum / n as f32
}

fn bake_draft(scene: &mut Scene) -> photonbake::BakeOutput {
    let mut settings = BakeSettings::preset("preview").unwrap();
    settings.apply_pairs(["photons=40000", "caustic_photons=0"]).unwrap();
    bake(scene, &settings, &Progress::none()).unwrap()
}

#[test]
fn a_masked_card_lets_the_sun_through_where_it_is_cut_away() {
    let open = SUN / PI;
    let out = bake_draft(&mut card_over_floor(AlphaMode::Mask { cutoff: 0.5 }, 1.0, true));
    let (cut, solid) = (mean_floor(&out, -0.8, -0.2), mean_floor(&out, 0.2, 0.8));
    // The cut half: the open sun plus a little light the card's solid half sends down.
    assert!((cut / open - 1.0).abs() < 0.05, "under the cut-away half {cut}, the open sun gives {open}");
    assert!(solid < 0.1 * open, "under the solid half {solid}");

    // The card's own map: 0 where it is cut away (nothing there, as Cycles bakes it), the sun
    // where it is solid, and a texel half cut away reads the light of its solid half, not a
    // blend with 0.
    let card = &out.images[out.objects.iter().find(|o| o.name == "Card").unwrap().image];
    let mut seen = [0usize; 2];
    for (i, v) in card.lightmap.iter().enumerate() {
        let u = ((i % CARD_RES) as f32 + 0.5) / CARD_RES as f32;
        if u < 0.4 {
            assert_eq!(v.x, 0.0, "a cut-away texel at u {u} reads {}", v.x);
            seen[0] += 1;
        } else if v.x != 0.0 {
            assert!((v.x / open - 1.0).abs() < 0.05, "a texel of the card's solid part at u {u} reads {}, the sun gives {open}", v.x);
            seen[1] += 1;
        }
    }
    assert!(seen[0] >= 6 * CARD_RES && seen[1] >= 7 * CARD_RES, "{seen:?}");

    // The same card opaque shadows both halves: the mask is what let the light through.
    let out = bake_draft(&mut card_over_floor(AlphaMode::Opaque, 1.0, true));
    assert!(mean_floor(&out, -0.8, -0.2) < 0.1 * open);
}

#[test]
fn a_partly_covering_card_dims_the_sun_by_its_coverage() {
    let open = SUN / PI;
    for alpha in [0.25f32, 0.75] {
        let out = bake_draft(&mut card_over_floor(AlphaMode::Blend, alpha, false));
        let under = 0.5 * (mean_floor(&out, -0.8, -0.2) + mean_floor(&out, 0.2, 0.8));
        let want = (1.0 - alpha) * open;
        // The light the card's covered part sends back down adds a few per cent.
        assert!(under >= want * 0.97 && under < want + 0.06 * open, "alpha {alpha}: under the card {under}, want {want}");
    }
    // A mask whose constant alpha is below the cut-off removes the card altogether.
    let out = bake_draft(&mut card_over_floor(AlphaMode::Mask { cutoff: 0.5 }, 0.3, false));
    let under = mean_floor(&out, -0.8, 0.8);
    assert!((under / open - 1.0).abs() < 0.03, "a card cut away everywhere: {under}, open {open}");
}

#[test]
fn a_texel_with_only_a_sliver_of_surface_reads_the_light_of_that_sliver() {
    // The card's texture is solid only along one thin stripe in each of its texels, between
    // the texel's sample points: a cut-off of 0.9 on a one-pixel column of a 16-pixel texel
    // leaves a stripe a fifth of a pixel wide. Cycles' jittered samples find it and the texel
    // reads the sun; it must not read 0.
    let mut scene = card_over_floor(AlphaMode::Mask { cutoff: 0.9 }, 1.0, true);
    let (w, h) = (16 * CARD_RES, 16);
    let coverage: Vec<f32> = (0..w * h).map(|i| if i % 16 == 7 { 1.0 } else { 0.0 }).collect();
    scene.textures[0] = Texture { name: "stripes".into(), width: w as u32, height: h as u32, texels: vec![Vec3::ONE; w * h], alpha: Some(coverage) };
    let out = bake_draft(&mut scene);
    let open = SUN / PI;
    let card = &out.images[out.objects.iter().find(|o| o.name == "Card").unwrap().image];
    for (i, v) in card.lightmap.iter().enumerate() {
        assert!((v.x / open - 1.0).abs() < 0.05, "card texel ({}, {}) reads {}, the sun on its stripe gives {open}", i % CARD_RES, i / CARD_RES, v.x);
    }
    // The stripes hardly shade the floor.
    let under = mean_floor(&out, -0.8, 0.8);
    assert!(under > 0.95 * open, "under the striped card {under}, open {open}");
}
