//! The footprint a texel averages where a triangle's edge crosses it, against the closed form.
//! Cycles' bake averages the part of a texel's central half that lies on the triangle under
//! its centre, and a centre on an edge shared by two triangles belongs to the later one
//! (`scripts/cycles_footprint.py` measures this: over the 46 texels a floor's diagonal and
//! border cross, that rule is 0.05 % RMS from Cycles' direct light, the whole footprint 0.31 %,
//! and folding the samples back across the edge 1.1 %).
//!
//! The scene: a floor of two triangles whose shared diagonal runs through the centres of the
//! texels (i, i), under a square emitter 10 cm above it whose edges cross the diagonal, so that
//! the light changes steeply across it. The floor's light is all direct, and the irradiance of
//! a uniform polygon is Lambert's closed form.

use glam::{DVec3, Vec2, Vec3};
use photonbake::progress::Progress;
use photonbake::scene::{Material, Scene};
use photonbake::testing::soup_mesh;
use photonbake::{bake, BakeSettings};

/// Floor texels per side over its 3.2 m: 0.1 m each.
const RES: usize = 32;
/// Half the floor's side, metres.
const HALF: f32 = 1.6;
/// The emitter: radiance (W/m²/sr), height over the floor, half side and centre (metres).
const RADIANCE: f32 = 25.0;
const HEIGHT: f32 = 0.1;
const LAMP_HALF: f32 = 0.4;
const LAMP_CENTRE: (f32, f32) = (0.2, 0.3);

fn lamp_corners() -> [Vec3; 4] {
    let (cx, cy) = LAMP_CENTRE;
    [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)].map(|(x, y)| Vec3::new(cx + x * LAMP_HALF, cy + y * LAMP_HALF, HEIGHT))
}

/// The floor (triangles below and then above its diagonal y = x, lightmap u along x and v
/// along y) under the emitter, whose base is black, in a black world.
fn scene() -> Scene {
    let mut s = Scene::new("footprint");
    s.materials.push(Material { name: "floor".into(), base_color: Vec3::splat(0.5), ..Default::default() });
    s.materials.push(Material { name: "lamp".into(), base_color: Vec3::ZERO, emission: Vec3::splat(RADIANCE), ..Default::default() });
    let corner = |x: f32, y: f32| Vec3::new(x * HALF, y * HALF, 0.0);
    let (a, b, c, d) = (corner(-1.0, -1.0), corner(1.0, -1.0), corner(1.0, 1.0), corner(-1.0, 1.0));
    let mut floor = soup_mesh("Floor", &[[a, b, c], [a, c, d]], 0, RES as u32);
    floor.lightmap_uvs = Some(floor.positions.iter().map(|&p| Vec2::new(p.x + HALF, p.y + HALF) / (2.0 * HALF)).collect());
    s.meshes.push(floor);
    let [p0, p1, p2, p3] = lamp_corners();
    let mut lamp = soup_mesh("Lamp", &[[p0, p2, p1], [p0, p3, p2]], 1, 4);
    lamp.lightmap_uvs = Some(vec![Vec2::ZERO, Vec2::ONE, Vec2::X, Vec2::ZERO, Vec2::Y, Vec2::ONE]);
    lamp.bake = false;
    s.meshes.push(lamp);
    s
}

/// The emitter's irradiance at floor point (x, y), by Lambert's formula for a polygon.
fn irradiance(x: f32, y: f32) -> f64 {
    let p = DVec3::new(x as f64, y as f64, 0.0);
    let v = lamp_corners().map(|c| (c.as_dvec3() - p).normalize());
    let sum: f64 = (0..4).map(|i| v[i].dot(v[(i + 1) % 4]).clamp(-1.0, 1.0).acos() * v[i].cross(v[(i + 1) % 4]).normalize().z).sum();
    RADIANCE as f64 * sum.abs() / 2.0
}

/// The texel value (E/π) averaged over the central half of texel (col, row), over the points
/// that `keep(x, y)` accepts, on a fine grid.
fn footprint_mean(col: usize, row: usize, keep: impl Fn(f32, f32) -> bool) -> f32 {
    let texel = 2.0 * HALF / RES as f32;
    let (cx, cy) = (-HALF + texel * (col as f32 + 0.5), -HALF + texel * (row as f32 + 0.5));
    let n = 40;
    let (mut sum, mut count) = (0.0, 0usize);
    for i in 0..n * n {
        let (u, v) = (((i % n) as f32 + 0.5) / n as f32 - 0.5, ((i / n) as f32 + 0.5) / n as f32 - 0.5);
        let (x, y) = (cx + 0.5 * texel * u, cy + 0.5 * texel * v);
        if keep(x - cx, y - cy) {
            sum += irradiance(x, y);
            count += 1;
        }
    }
    (sum / count as f64 / std::f64::consts::PI) as f32
}

/// At `production` and `preview`, a texel whose centre lies on the diagonal reads the light of
/// the half of its footprint above it (the later triangle's) within 1 % (measured: 0.2 % and
/// 0.7 %), where the two halves differ by up to 17 % and the whole footprint reads between
/// them; the texels beside it read their whole footprint within 0.5 %.
#[test]
fn a_texel_on_a_triangle_edge_reads_the_owner_part_of_its_footprint() {
    for preset in ["production", "preview"] {
        let mut settings = BakeSettings::preset(preset).unwrap();
        settings.apply_pairs(["photons=2000", "caustic_photons=0"]).unwrap();
        let out = bake(&mut scene(), &settings, &Progress::none()).unwrap();
        let image = &out.images[out.objects[0].image];
        let mut steep = 0;
        for i in 1..RES - 1 {
            let got = image.lightmap[i * RES + i].x;
            let (above, below) = (footprint_mean(i, i, |dx, dy| dy >= dx), footprint_mean(i, i, |dx, dy| dy <= dx));
            if above < 0.02 * RADIANCE {
                continue;
            }
            steep += ((above / below - 1.0).abs() > 0.04) as usize;
            assert!((got / above - 1.0).abs() < 0.01, "{preset}: texel ({i}, {i}) reads {got}, its owner's half {above} (the other half {below})");
            for (col, row) in [(i + 1, i), (i, i + 1)] {
                let got = image.lightmap[row * RES + col].x;
                let want = footprint_mean(col, row, |_, _| true);
                assert!((got / want - 1.0).abs() < 0.005, "{preset}: texel ({col}, {row}) reads {got}, its footprint {want}");
            }
        }
        assert!(steep >= 3, "{preset}: only {steep} texels where the halves differ");
    }
}
