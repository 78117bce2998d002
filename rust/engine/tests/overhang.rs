//! The irradiance cache under an overhang: a slab held 5 cm over a floor, open on every side
//! (a shelf, a hood mounted off a wall: Sponza's wall sponza_039 under sponza_091). The floor
//! under it sees only a grazing slot of the room, and a gather there finds little light. A
//! record made just outside the slab sees the whole room, and the segment between it and a
//! point under the slab, drawn just above the floor, runs through the slot unblocked: such
//! records served the floor a texel under the slab with up to 0.47 of the open floor's light
//! more than a gather there finds. A point now leaves out a record when something hangs over
//! one of them, closer than they are apart, that does not hang over the other
//! (`gather::cache::overhung`), and when a second segment, lifted by half their distance, is
//! blocked.
//!
//! The oracle is the same bake with a gather at every texel (`irradiance_cache=false`).

use glam::{Vec2, Vec3};
use photonbake::progress::Progress;
use photonbake::scene::{Material, Scene};
use photonbake::testing::{closed_box, soup_mesh};
use photonbake::{bake, BakeSettings};

/// Floor texels per side over its 4 m: 0.125 m each.
const RES: usize = 32;
const HALF: f32 = 2.0;
/// The slab: its footprint on the floor (x and y ranges, metres) and its underside's height.
const SLAB_X: (f32, f32) = (0.0, 1.5);
const SLAB_Y: (f32, f32) = (-0.75, 0.75);
const SLAB_GAP: f32 = 0.05;
const SLAB_THICKNESS: f32 = 0.03;

/// A 4 × 4 × 2.5 m closed room of white walls, lit by a 1 m² emitter under its ceiling; its
/// floor is the baked object, the slab stands over it.
fn scene() -> Scene {
    let mut s = Scene::new("overhang");
    s.materials.push(Material { name: "white".into(), base_color: Vec3::splat(0.8), ..Default::default() });
    s.materials.push(Material { name: "lamp".into(), base_color: Vec3::ZERO, emission: Vec3::splat(20.0), ..Default::default() });
    let corner = |x: f32, y: f32| Vec3::new(x * HALF, y * HALF, 0.0);
    let (a, b, c, d) = (corner(-1.0, -1.0), corner(1.0, -1.0), corner(1.0, 1.0), corner(-1.0, 1.0));
    let mut floor = soup_mesh("Floor", &[[a, b, c], [a, c, d]], 0, RES as u32);
    floor.lightmap_uvs = Some(floor.positions.iter().map(|&p| Vec2::new(p.x + HALF, p.y + HALF) / (2.0 * HALF)).collect());
    s.meshes.push(floor);
    // Walls and ceiling: the floor's own plane is left out of the room's box.
    let room: Vec<[Vec3; 3]> = closed_box(Vec3::new(-HALF, -HALF, 0.0), Vec3::new(HALF, HALF, 2.5), 1)
        .into_iter()
        .filter(|t| t.iter().any(|p| p.z > 0.0))
        .collect();
    let mut walls = soup_mesh("Walls", &room, 0, 8);
    walls.bake = false;
    s.meshes.push(walls);
    // The slab faces outwards: the inward box's triangles turned over.
    let slab: Vec<[Vec3; 3]> = closed_box(Vec3::new(SLAB_X.0, SLAB_Y.0, SLAB_GAP), Vec3::new(SLAB_X.1, SLAB_Y.1, SLAB_GAP + SLAB_THICKNESS), 1)
        .into_iter()
        .map(|[p, q, r]| [p, r, q])
        .collect();
    let mut slab = soup_mesh("Slab", &slab, 0, 8);
    slab.bake = false;
    s.meshes.push(slab);
    let lamp = |x: f32, y: f32| Vec3::new(x * 0.5 - 1.0, y * 0.5, 2.4);
    let (p0, p1, p2, p3) = (lamp(-1.0, -1.0), lamp(1.0, -1.0), lamp(1.0, 1.0), lamp(-1.0, 1.0));
    let mut emitter = soup_mesh("Lamp", &[[p0, p2, p1], [p0, p3, p2]], 1, 4);
    emitter.bake = false;
    s.meshes.push(emitter);
    s
}

/// Under the slab, from its edge to 0.4 m in (three texels), the cached floor reads what a
/// gather at every texel reads within 6 % of the open floor's light beside the slab (measured:
/// 2.9 % at worst, 0.5 % on average); before, five texels along its edges were more than 10 %
/// off, the worst 47 %, and the average 2.3 %.
#[test]
fn the_irradiance_cache_does_not_carry_light_under_an_overhang() {
    let bake_with = |overrides: &[&str]| {
        let mut settings = BakeSettings::preset("production").unwrap();
        settings.apply_pairs(["photons=200000", "caustic_photons=0"].into_iter().chain(overrides.iter().copied())).unwrap();
        bake(&mut scene(), &settings, &Progress::none()).unwrap()
    };
    let (cached, every) = (bake_with(&[]), bake_with(&["irradiance_cache=false"]));
    assert!(cached.report.irradiance_cache.records < every.report.irradiance_cache.gathers / 3, "the cache interpolates");
    let (cached, every) = (&cached.images[cached.objects[0].image].lightmap, &every.images[every.objects[0].image].lightmap);
    let texel = 2.0 * HALF / RES as f32;
    let centre = |i: usize| -HALF + texel * (i as f32 + 0.5);
    // Depth under the slab (negative outside it).
    let depth = |x: f32, y: f32| (x - SLAB_X.0).min(SLAB_X.1 - x).min(y - SLAB_Y.0).min(SLAB_Y.1 - y);
    let (mut open, mut open_n) = (0.0, 0);
    for row in 0..RES {
        for col in 0..RES {
            let d = depth(centre(col), centre(row));
            if (-0.5..-0.2).contains(&d) {
                open += every[row * RES + col].x;
                open_n += 1;
            }
        }
    }
    let open = open / open_n as f32;
    let mut worst: (f32, usize, usize) = (0.0, 0, 0);
    let mut under = 0;
    for row in 0..RES {
        for col in 0..RES {
            let d = depth(centre(col), centre(row));
            if (0.0..0.4).contains(&d) {
                under += 1;
                let gap = (cached[row * RES + col].x - every[row * RES + col].x).abs();
                if gap > worst.0 {
                    worst = (gap, col, row);
                }
            }
        }
    }
    assert!(under >= 30, "{under} texels under the slab");
    let (gap, col, row) = worst;
    let i = row * RES + col;
    assert!(gap < 0.06 * open, "texel ({col}, {row}) under the slab reads {} cached and {} gathered, the open floor beside it {open}", cached[i].x, every[i].x);
}
