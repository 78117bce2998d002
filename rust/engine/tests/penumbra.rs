//! A shadow's edge across texels, against the closed form: a floor under a sun straight
//! overhead and a black roof whose straight edge, at an angle to the texel grid, casts the
//! shadow. The floor's only light is the sun's, so each texel holds the sun's irradiance times
//! the lit share of its footprint (Cycles' bake: the central half of the texel). A texel the
//! edge crosses is measured over finer points than its own; with only the texel's 3 × 3 points,
//! a share between two of them is read as the share of points lit, and with `draft`'s one
//! point a texel is lit or dark.

use glam::{Vec2, Vec3};
use photonbake::progress::Progress;
use photonbake::scene::{Light, LightKind, Material, Scene};
use photonbake::testing::soup_mesh;
use photonbake::{bake, BakeSettings};
use std::f32::consts::PI;

/// The sun's irradiance, W/m².
const SUN: f32 = 3.0;
/// Floor texels per side over its 4 m: 0.125 m each.
const RES: usize = 32;
/// The roof's edge: the line `x cos A + y sin A = C` (z = 1); the roof covers the side below C.
const A: f32 = 0.35;
const C: f32 = 0.1;

/// The floor (z = 0, facing +z, lightmap u along +x and v along +y) under the roof, in a black
/// world, lit by a sun straight down of angular diameter `angle` (degrees; 0: a delta light).
fn scene(angle: f32) -> Scene {
    let mut s = Scene::new("penumbra");
    s.materials.push(Material { name: "floor".into(), base_color: Vec3::splat(0.5), ..Default::default() });
    s.materials.push(Material { name: "black".into(), base_color: Vec3::ZERO, ..Default::default() });
    let (a, b, c, d) = (Vec3::new(-2.0, -2.0, 0.0), Vec3::new(2.0, -2.0, 0.0), Vec3::new(2.0, 2.0, 0.0), Vec3::new(-2.0, 2.0, 0.0));
    let mut floor = soup_mesh("Floor", &[[a, b, c], [a, c, d]], 0, RES as u32);
    floor.lightmap_uvs = Some(floor.positions.iter().map(|&p| Vec2::new((p.x + 2.0) / 4.0, (p.y + 2.0) / 4.0)).collect());
    s.meshes.push(floor);
    let (m, t) = (Vec3::new(A.cos(), A.sin(), 0.0), Vec3::new(-A.sin(), A.cos(), 0.0));
    let z = Vec3::Z;
    let corner = |along: f32, across: f32| m * (C - across) + t * along + z;
    let (p0, p1, p2, p3) = (corner(-10.0, 0.0), corner(10.0, 0.0), corner(10.0, 10.0), corner(-10.0, 10.0));
    let mut roof = soup_mesh("Roof", &[[p0, p2, p1], [p0, p3, p2]], 1, 4);
    roof.lightmap_uvs = Some(vec![Vec2::ZERO, Vec2::ONE, Vec2::X, Vec2::ZERO, Vec2::Y, Vec2::ONE]);
    roof.bake = false;
    s.meshes.push(roof);
    s.lights.push(Light { name: "Sun".into(), kind: LightKind::Sun { direction: -Vec3::Z, angle: angle.to_radians() }, color: Vec3::ONE, power: SUN });
    s
}

/// `preset` with few photons (the floor's light is all direct) and no caustics.
fn settings(preset: &str) -> BakeSettings {
    let mut settings = BakeSettings::preset(preset).unwrap();
    settings.apply_pairs(["photons=2000", "caustic_photons=0"]).unwrap();
    settings
}

/// The lit share of the square of half-side `h` metres around `(x, y)`, by a fine grid. A
/// texel averages only the part of that square on the triangle under its centre (see
/// `tests/footprint.rs`): the floor's triangles meet on its diagonal y = x, which runs through
/// the centres of the texels on it, and those belong to the later triangle, above it.
fn lit_share(x: f32, y: f32, h: f32) -> f32 {
    let n = 400;
    let on_diagonal = (x - y).abs() < 1e-4;
    let (mut lit, mut count) = (0usize, 0usize);
    for i in 0..n * n {
        let (u, v) = ((i % n) as f32 + 0.5, (i / n) as f32 + 0.5);
        let (px, py) = (x + h * (2.0 * u / n as f32 - 1.0), y + h * (2.0 * v / n as f32 - 1.0));
        if on_diagonal && py < px {
            continue;
        }
        count += 1;
        lit += (px * A.cos() + py * A.sin() > C) as usize;
    }
    lit as f32 / count as f32
}

/// (RMS, largest) error of the texels the edge crosses, as a share of the sun, and how many.
fn edge_errors(angle: f32, preset: &str) -> (f32, f32, usize) {
    let out = bake(&mut scene(angle), &settings(preset), &Progress::none()).unwrap();
    let image = &out.images[out.objects[0].image];
    let texel = 4.0 / RES as f32;
    let mut errors = Vec::new();
    for row in 1..RES - 1 {
        for col in 1..RES - 1 {
            // Row 0 of the image is v = 0, y = −2.
            let (x, y) = (-2.0 + texel * (col as f32 + 0.5), -2.0 + texel * (row as f32 + 0.5));
            let want = lit_share(x, y, texel / 4.0);
            let got = image.lightmap[row * RES + col].x * PI / SUN;
            if want > 0.0 && want < 1.0 {
                errors.push(got - want);
            } else {
                assert!((got - want).abs() < 1e-3, "texel ({col}, {row}) clear of the edge: {got}, want {want}");
            }
        }
    }
    let rms = (errors.iter().map(|e| e * e).sum::<f32>() / errors.len() as f32).sqrt();
    (rms, errors.iter().fold(0.0f32, |m, e| m.max(e.abs())), errors.len())
}

/// A hard sun (a delta light, one shadow ray per point) and a soft one (drawn over its disc):
/// each texel on the edge reads its lit share within 1/100 RMS at `production` (with the
/// texel's own 3 × 3 points: 0.032 hard, 0.022 soft, and a texel 0.062 off; refined only where
/// a texel's own points disagree: 0.016), within 1/50 at `preview` (its 2 × 2 points: 0.082)
/// and within 1/25 at `draft` (its single point: 0.23). A texel whose own points agree is
/// sampled again where a neighbour's found the other side of the edge, which catches the edges
/// that pass between its points, and all of them at `draft`.
#[test]
fn a_texel_on_a_shadow_edge_reads_the_lit_share_of_its_footprint() {
    for (angle, preset, rms_limit, max_limit) in [
        (0.0, "production", 0.01, 0.02),
        (0.2, "production", 0.01, 0.02),
        (0.0, "preview", 0.02, 0.04),
        (0.0, "draft", 0.04, 0.08),
        (0.2, "draft", 0.04, 0.08),
    ] {
        let (rms, max, count) = edge_errors(angle, preset);
        assert!(count >= 10, "only {count} texels on the edge");
        assert!(rms < rms_limit && max < max_limit, "sun {angle}°, {preset}: {count} edge texels, RMS error {rms}, largest {max}");
    }
}

/// The second pass (texels whose neighbours saw the other side of the edge) gives the same
/// bytes on one thread and two: it repeats each texel's own random stream.
#[test]
fn the_edges_are_the_same_bytes_on_one_and_two_threads() {
    for (angle, preset) in [(0.0, "draft"), (0.2, "production")] {
        let run = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            let out = pool.install(|| bake(&mut scene(angle), &settings(preset), &Progress::none()).unwrap());
            out.images[out.objects[0].image].lightmap.iter().flat_map(|v| v.to_array().map(f32::to_bits)).collect::<Vec<u32>>()
        };
        assert_eq!(run(1), run(2), "sun {angle}°, {preset}");
    }
}
