//! Normal maps against closed-form answers: a lone floor under a sun in a black world, so that
//! every texel holds direct light only, `E/π` with `E = sun · n·l` at the map's normal. A map
//! tilted towards the sun brings all of it; stripes tilted either way average to their mean
//! normal, shorter than 1; green tilts towards the top of the image.

use glam::{Vec2, Vec3};
use photonbake::progress::Progress;
use photonbake::scene::{Light, LightKind, Material, NormalTexture, Scene, Texture, World};
use photonbake::testing::soup_mesh;
use photonbake::material::bump_shadowing;
use photonbake::{bake, BakeSettings};
use std::f32::consts::PI;

/// The sun's irradiance, W/m², on a surface facing it.
const SUN: f32 = 4.0;
const RES: usize = 16;
const MAP: usize = 256;

/// A 4 × 4 m floor in z = 0 facing +z, its image running +x to the right and +y down (image
/// convention: v = 0 at the top is y = −2), under a sun whose light arrives from `from` (unit,
/// towards the sun), with a normal map of `MAP`² texels whose tangent-space normal in column
/// `c` is `normal(c)`, at `strength`.
fn floor(from: Vec3, normal: impl Fn(usize) -> Vec3, strength: f32) -> Scene {
    let mut s = Scene::new("normal-mapped floor");
    let rgb = (0..MAP * MAP).map(|i| (normal(i % MAP).normalize() + Vec3::ONE) * 0.5);
    s.textures.push(Texture::normal_map("bumps", MAP as u32, MAP as u32, rgb));
    s.materials.push(Material { name: "floor".into(), base_color: Vec3::splat(0.5), normal_texture: Some(NormalTexture { texture: 0, strength }), ..Default::default() });
    let (a, b, c, d) = (Vec3::new(-2.0, -2.0, 0.0), Vec3::new(2.0, -2.0, 0.0), Vec3::new(2.0, 2.0, 0.0), Vec3::new(-2.0, 2.0, 0.0));
    let mut floor = soup_mesh("Floor", &[[a, b, c], [a, c, d]], 0, RES as u32);
    floor.uvs = Some(floor.positions.iter().map(|&p| Vec2::new((p.x + 2.0) / 4.0, (p.y + 2.0) / 4.0)).collect());
    floor.lightmap_uvs = floor.uvs.clone();
    s.meshes.push(floor);
    s.lights.push(Light { name: "Sun".into(), kind: LightKind::Sun { direction: -from, angle: 0.01 }, color: Vec3::ONE, power: SUN });
    s
}

/// The floor's texels away from its edges: (mean, smallest, largest), as irradiance (× π).
fn floor_irradiance(scene: &mut Scene) -> (f32, f32, f32) {
    let mut settings = BakeSettings::preset("preview").unwrap();
    settings.apply_pairs(["photons=2000", "caustic_photons=0"]).unwrap();
    let out = bake(scene, &settings, &Progress::none()).unwrap();
    let image = &out.images[out.objects[0].image];
    let inner: Vec<f32> = (2..RES - 2).flat_map(|r| (2..RES - 2).map(move |c| r * RES + c)).map(|i| image.lightmap[i].x * PI).collect();
    let mean = inner.iter().sum::<f32>() / inner.len() as f32;
    (mean, inner.iter().copied().fold(f32::INFINITY, f32::min), inner.iter().copied().fold(0.0, f32::max))
}

fn tilted(degrees: f32, towards: Vec3) -> Vec3 {
    let (s, c) = degrees.to_radians().sin_cos();
    Vec3::new(0.0, 0.0, c) + towards * s
}

fn assert_near(got: (f32, f32, f32), want: f32, what: &str) {
    let (mean, lo, hi) = got;
    assert!((mean - want).abs() < 0.01 * want && lo > 0.98 * want && hi < 1.02 * want, "{what}: mean {mean} ({lo}–{hi}), want {want}");
}

/// The sun 30° from the zenith towards +x. A map tilted 30° towards +x (red, the tangent)
/// faces it: the whole sun. Tilted the other way: cos 60°. Strength 0: the floor's cos 30°.
#[test]
fn a_map_turns_the_floor_towards_the_sun_or_away() {
    let from = tilted(30.0, Vec3::X);
    assert_near(floor_irradiance(&mut floor(from, |_| tilted(30.0, Vec3::X), 1.0)), SUN, "towards");
    assert_near(floor_irradiance(&mut floor(from, |_| tilted(30.0, Vec3::NEG_X), 1.0)), SUN * 0.5, "away");
    assert_near(floor_irradiance(&mut floor(from, |_| tilted(30.0, Vec3::X), 0.0)), SUN * 30f32.to_radians().cos(), "strength 0");
    // Strength ½ turns it halfway (Cycles' normalised mix): 15° from the sun.
    assert_near(floor_irradiance(&mut floor(from, |_| tilted(30.0, Vec3::X), 0.5)), SUN * 15f32.to_radians().cos(), "strength ½");
}

/// Green is the image's up, which on this floor is −y: a map tilted 30° in green faces a sun
/// 30° from the zenith towards −y.
#[test]
fn green_tilts_the_normal_towards_the_top_of_the_image() {
    let from = tilted(30.0, Vec3::NEG_Y);
    assert_near(floor_irradiance(&mut floor(from, |_| tilted(30.0, Vec3::Y), 1.0)), SUN, "green up");
    assert_near(floor_irradiance(&mut floor(from, |_| tilted(30.0, Vec3::NEG_Y), 1.0)), SUN * 0.5, "green down");
}

/// Columns of the map tilted ±30° in turn, each a quarter of a lightmap texel's point: every
/// point stands for many of them, whose light is the mean of cos 0° and cos 60° for the sun
/// 30° off the zenith, and cos 30° for the sun overhead, the cosine at their mean normal.
#[test]
fn stripes_finer_than_a_point_average_to_their_mean_normal() {
    let stripes = |c: usize| if c % 2 == 0 { tilted(30.0, Vec3::X) } else { tilted(30.0, Vec3::NEG_X) };
    assert_near(floor_irradiance(&mut floor(tilted(30.0, Vec3::X), stripes, 1.0)), SUN * 0.75, "sun 30° off");
    assert_near(floor_irradiance(&mut floor(Vec3::Z, stripes, 1.0)), SUN * 30f32.to_radians().cos(), "sun overhead");
}

/// The irradiance that a uniform sky of radiance 1 gives a floor whose map tilts its normal to
/// `mapped`: the sky above the floor's plane seen by the tilted normal, each direction shadowed
/// by the tilt (`bump_shadowing`), by a fine quadrature over the hemisphere.
fn sky_over_tilt(mapped: Vec3) -> f32 {
    let (nt, np) = (400, 800);
    let mut sum = 0.0f64;
    for i in 0..nt {
        let theta = (i as f64 + 0.5) / nt as f64 * std::f64::consts::FRAC_PI_2;
        for j in 0..np {
            let phi = (j as f64 + 0.5) / np as f64 * std::f64::consts::TAU;
            let wi = Vec3::new((theta.sin() * phi.cos()) as f32, (theta.sin() * phi.sin()) as f32, theta.cos() as f32);
            let cos = mapped.dot(wi).max(0.0) * bump_shadowing(Vec3::Z, mapped, wi);
            sum += cos as f64 * theta.sin();
        }
    }
    (sum * (std::f64::consts::FRAC_PI_2 / nt as f64) * (std::f64::consts::TAU / np as f64)) as f32
}

/// A uniform sky over the floor, its map tilted 60° everywhere: the tilted normal sees the sky
/// above the floor's plane, (1 + cos 60°)/2 of it, less what the tilt shadows near the horizon
/// (Cycles' bump shadowing: 0.75 of it here). Drawn by the smooth normal and weighted by the
/// map, a sample near that normal's horizon weighed without bound (texels of Sponza's draft at
/// five times their neighbours); drawn by the map's direction, every texel is near the mean.
#[test]
fn a_sky_over_a_tilted_map_is_what_the_tilted_normal_sees_without_outliers() {
    let mut scene = floor(Vec3::Z, |_| tilted(60.0, Vec3::X), 1.0);
    scene.lights.clear();
    scene.world = Some(World::uniform(Vec3::ONE));
    let (mean, lo, hi) = floor_irradiance(&mut scene);
    let want = sky_over_tilt(tilted(60.0, Vec3::X));
    assert!(want < 0.95 * PI * 0.75, "the tilt shadows the sky: {want}");
    assert!((mean - want).abs() < 0.02 * want && hi < 1.1 * mean && lo > 0.9 * mean, "mean {mean} ({lo}–{hi}), want {want}");
}

/// A sun grazing the floor at 80° from its normal, a map tilted 30° towards it: the tilted
/// cosine alone (cos 50°) would give it 3.7 times what the floor's own slope allows, and
/// Cycles shadows it by Smith's G1 of the tilt (Conty Estevez et al. 2019). Tilted away, the
/// sun is below the tilted normal's horizon and brings nothing.
#[test]
fn a_map_tilted_towards_a_grazing_sun_is_shadowed_by_its_tilt() {
    let from = tilted(80.0, Vec3::X);
    let mapped = tilted(30.0, Vec3::X);
    let want = SUN * mapped.dot(from) * bump_shadowing(Vec3::Z, mapped, from);
    assert!(want < 0.85 * SUN * mapped.dot(from), "the term must matter here: {want}");
    assert_near(floor_irradiance(&mut floor(from, |_| mapped, 1.0)), want, "towards a grazing sun");
    let (mean, _, hi) = floor_irradiance(&mut floor(from, |_| tilted(30.0, Vec3::NEG_X), 1.0));
    assert!(mean == 0.0 && hi == 0.0, "tilted away from a grazing sun: {mean}");
}
