use super::*;
use crate::accel::KdTreeParams;
use crate::photon::estimate::{irradiance, Estimate, KindMask};
use crate::photon::NearestHeap;
use crate::scene::{Light, LightKind, Material};
use crate::testing::{soup_scene, uv_sphere};
use std::f32::consts::PI;

/// Validates a test scene and builds its render scene and lights.
fn built(s: &mut crate::scene::Scene) -> (RenderScene, LightSet) {
    s.validate().unwrap();
    let rs = RenderScene::build(s, &KdTreeParams::default(), &mut vec![]);
    let ls = LightSet::build(s, &rs);
    (rs, ls)
}

fn sphere_scene(albedo: f32) -> (crate::scene::Scene, RenderScene, LightSet) {
    let tris = uv_sphere(Vec3::ZERO, 1.0, 48, 96, true);
    let mut s = soup_scene("Sphere", &tris, Material { name: "grey".into(), base_color: Vec3::splat(albedo), ..Default::default() }, 16);
    s.lights.push(Light { name: "Lamp".into(), kind: LightKind::Point { position: Vec3::new(0.1, 0.05, -0.1), radius: 0.0 }, color: Vec3::ONE, power: 100.0 });
    let (rs, ls) = built(&mut s);
    (s, rs, ls)
}

#[test]
fn closed_sphere_irradiance_matches_the_thesis_formula() {
    // A point light inside a closed diffuse sphere (the thesis' check): the interreflected
    // irradiance is the same everywhere, ρ/(1−ρ)·Φ/(4πR²), because the form factor between any
    // two points of a sphere is dA/(4πR²); with the direct part the mean is Φ/(4πR²)/(1−ρ).
    let rho = 0.5;
    let (_, rs, ls) = sphere_scene(rho);
    let params = TraceParams { photons: 300_000, caustic_photons: 0, max_depth: 64, seed: 1, direct_photons: DirectPhotons::All, readers: Readers::Anywhere };
    let maps = trace_photons(&rs, &ls, &params, &Progress::none()).unwrap();
    assert!(maps.caustic.is_none(), "no specular surface, no caustic map");
    let light = Vec3::new(0.1, 0.05, -0.1);
    let intensity = 100.0 / (4.0 * PI);
    let bounced = rho / (1.0 - rho) * 100.0 / (4.0 * PI);
    let mut heap = NearestHeap::new();
    let est = Estimate { k: 400, max_dist: 0.5, kinds: KindMask::ALL, cone_filter: false };
    let indirect = Estimate { kinds: KindMask::INDIRECT, ..est };
    let mut rng = Rng::new(2, 2);
    let (mut worst, mut sum, mut sum_want, mut sum_ind) = (0.0f32, 0.0, 0.0, 0.0);
    let n = 60;
    for _ in 0..n {
        let d = crate::sampling::uniform_sphere(rng.next_2d());
        let p = d * 0.9999;
        let to_l = light - p;
        let want = intensity * (-d).dot(to_l.normalize()) / to_l.length_squared() + bounced;
        let e = irradiance(&maps.global, p, -d, &est, &mut heap).x;
        worst = worst.max((e / want - 1.0).abs());
        sum += e;
        sum_want += want;
        sum_ind += irradiance(&maps.global, p, -d, &indirect, &mut heap).x;
    }
    assert!((sum / sum_want - 1.0).abs() < 0.02, "mean {} want {}", sum / n as f32, sum_want / n as f32);
    assert!((sum_ind / n as f32 / bounced - 1.0).abs() < 0.03, "indirect {} want {bounced}", sum_ind / n as f32);
    // k = 400 photons: about 5 % noise per estimate.
    assert!(worst < 0.16, "worst relative error {worst}");
}

#[test]
fn a_lamps_radius_dims_its_photons_as_its_disk_dims_its_direct_light() {
    // Blender's soft falloff: a point light of radius r lights a point at distance d as a disk
    // facing it, I·cos θ/(d² + r²). Under a lamp of radius 0.5 m, 1 m above a floor, the
    // floor's photon irradiance below it is I/1.25 (a point of the same power: I), and the
    // light's own direct sample agrees.
    let floor = [[Vec3::new(-20.0, 0.0, -20.0), Vec3::new(20.0, 0.0, 20.0), Vec3::new(20.0, 0.0, -20.0)], [Vec3::new(-20.0, 0.0, -20.0), Vec3::new(-20.0, 0.0, 20.0), Vec3::new(20.0, 0.0, 20.0)]];
    let intensity = 100.0 / (4.0 * PI);
    for radius in [0.0f32, 0.5] {
        let mut s = soup_scene("Floor", &floor, Material { name: "grey".into(), base_color: Vec3::splat(0.5), ..Default::default() }, 16);
        s.lights.push(Light { name: "Lamp".into(), kind: LightKind::Point { position: Vec3::Y, radius }, color: Vec3::ONE, power: 100.0 });
        let (rs, ls) = built(&mut s);
        let params = TraceParams { photons: 1_000_000, caustic_photons: 0, max_depth: 64, seed: 7, direct_photons: DirectPhotons::All, readers: Readers::Anywhere };
        let maps = trace_photons(&rs, &ls, &params, &Progress::none()).unwrap();
        let est = Estimate { k: 4000, max_dist: 0.3, kinds: KindMask::ALL, cone_filter: false };
        let e = irradiance(&maps.global, Vec3::ZERO, Vec3::Y, &est, &mut NearestHeap::new()).x;
        let want = intensity / (1.0 + radius * radius);
        assert!((e / want - 1.0).abs() < 0.04, "radius {radius}: photons give {e}, the disk {want}");
        let mut rng = Rng::new(3, 3);
        let direct = (0..4000).filter_map(|_| ls.emitters[0].sample(&rs, Vec3::ZERO, Vec3::Y, rng.next_2d())).map(|l| l.irradiance.x).sum::<f32>() / 4000.0;
        assert!((direct / want - 1.0).abs() < 0.01, "radius {radius}: direct {direct}, the disk {want}");
    }
}

#[test]
fn every_presets_path_cap_keeps_the_light_of_a_bright_closed_room() {
    // Inside a closed sphere of albedo 0.9, light that has bounced n times or more is 0.9^(n−1)
    // of the interreflected light: a cap of 20 bounces (the thesis' value) would drop 13.5 %
    // of it. Every preset's cap must keep all but a fraction of a per cent.
    let rho = 0.9;
    let (_, rs, ls) = sphere_scene(rho);
    let bounced = rho / (1.0 - rho) * 100.0 / (4.0 * PI);
    let indirect = Estimate { k: 400, max_dist: 0.5, kinds: KindMask::INDIRECT, cone_filter: false };
    for preset in crate::settings::PRESETS {
        let max_depth = crate::settings::BakeSettings::preset(preset).unwrap().max_depth;
        assert!(rho.powi(max_depth as i32 - 1) < 0.002, "{preset}: max_depth {max_depth}");
    }
    let max_depth = crate::settings::BakeSettings::preset("draft").unwrap().max_depth;
    let params = TraceParams { photons: 300_000, caustic_photons: 0, max_depth, seed: 5, direct_photons: DirectPhotons::All, readers: Readers::Anywhere };
    // The mean interreflected irradiance at the same 60 points of the wall.
    let mean_indirect = |params: &TraceParams| {
        let maps = trace_photons(&rs, &ls, params, &Progress::none()).unwrap();
        let (mut heap, mut rng, n) = (NearestHeap::new(), Rng::new(4, 4), 60);
        (0..n).map(|_| {
            let d = crate::sampling::uniform_sphere(rng.next_2d());
            irradiance(&maps.global, d * 0.9999, -d, &indirect, &mut heap).x
        }).sum::<f32>() / n as f32
    };
    let mean = mean_indirect(&params);
    assert!((mean / bounced - 1.0).abs() < 0.03, "interreflected {mean} want {bounced}");
    // The same photons capped at 20 bounces fall short by about 13.5 %.
    let short = mean_indirect(&TraceParams { max_depth: 20, ..params });
    assert!(short / bounced < 0.93, "capped at 20: {short} want about {}", 0.865 * bounced);
}

#[test]
fn a_global_map_without_direct_photons_gives_the_same_indirect_estimate() {
    let (_, rs, ls) = sphere_scene(0.5);
    let params = TraceParams { photons: 40_000, caustic_photons: 0, max_depth: 20, seed: 3, direct_photons: DirectPhotons::All, readers: Readers::Anywhere };
    let all = trace_photons(&rs, &ls, &params, &Progress::none()).unwrap();
    let indirect_only = trace_photons(&rs, &ls, &TraceParams { direct_photons: DirectPhotons::BroadSky, ..params }, &Progress::none()).unwrap();
    assert_eq!(all.global_stats.counted, indirect_only.global_stats.counted, "direct photons still count towards `photons`");
    assert_eq!(indirect_only.global_stats.stored as usize, indirect_only.global.len());
    let direct = all.global.photons().iter().filter(|p| p.kind() == PathKind::Direct).count();
    assert!(direct > 0);
    assert_eq!(indirect_only.global.len(), all.global.len() - direct);
    assert!(indirect_only.global.photons().iter().all(|p| p.kind() != PathKind::Direct));
    assert!(indirect_only.global_traced.is_empty());
    let est = Estimate { k: 50, max_dist: 0.5, kinds: KindMask::INDIRECT, cone_filter: false };
    let (mut heap, mut rng) = (NearestHeap::new(), Rng::new(5, 5));
    for _ in 0..50 {
        let d = crate::sampling::uniform_sphere(rng.next_2d());
        let (a, b) = (irradiance(&all.global, d * 0.9999, -d, &est, &mut heap), irradiance(&indirect_only.global, d * 0.9999, -d, &est, &mut heap));
        assert!((a - b).abs().max_element() <= a.max_element() * 1e-5, "{a} vs {b}");
    }
}

#[test]
fn tracing_is_the_same_bytes_on_one_and_two_threads() {
    let (_, rs, ls) = sphere_scene(0.7);
    let params = TraceParams { photons: 50_000, caustic_photons: 0, max_depth: 20, seed: 9, direct_photons: DirectPhotons::All, readers: Readers::Anywhere };
    let run = |threads| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| trace_photons(&rs, &ls, &params, &Progress::none()).unwrap())
    };
    let (a, b) = (run(1), run(2));
    assert_eq!(a.global.photons(), b.global.photons());
    assert_eq!(a.global_stats.emitted, b.global_stats.emitted);
    // Another seed gives another map.
    let c = trace_photons(&rs, &ls, &TraceParams { seed: 10, ..params }, &Progress::none()).unwrap();
    assert_ne!(a.global.photons(), c.global.photons());
}

#[test]
fn guided_tracing_is_the_same_bytes_on_one_and_two_threads() {
    let (rs, ls) = skylight_room();
    let params = TraceParams { photons: 60_000, caustic_photons: 0, max_depth: 20, seed: 9, direct_photons: DirectPhotons::BroadSky, readers: Readers::FrontSides };
    let run = |threads| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| trace_photons(&rs, &ls, &params, &Progress::none()).unwrap())
    };
    let (a, b) = (run(1), run(2));
    assert!(a.global.len() > 10_000);
    assert_eq!(a.global.photons(), b.global.photons());
    assert_eq!((a.global_stats.emitted, a.global_stats.counted), (b.global_stats.emitted, b.global_stats.counted));
}

#[test]
fn a_light_that_reaches_nothing_stores_nothing() {
    // A lamp outside a sphere whose normals point inwards still lights its outside; a lamp in an
    // empty world (no geometry reachable) must stop quickly with a warning.
    let mut s = soup_scene("Far", &uv_sphere(Vec3::new(100.0, 0.0, 0.0), 0.5, 8, 16, false), Material::default(), 8);
    s.lights.push(Light { name: "Lamp".into(), kind: LightKind::Spot { position: Vec3::ZERO, direction: Vec3::NEG_X, spot_size: 0.5, spot_blend: 0.0, radius: 0.0 }, color: Vec3::ONE, power: 10.0 });
    let (rs, ls) = built(&mut s);
    let maps = trace_photons(&rs, &ls, &TraceParams { photons: 10_000, caustic_photons: 0, max_depth: 8, seed: 1, direct_photons: DirectPhotons::All, readers: Readers::Anywhere }, &Progress::none()).unwrap();
    assert_eq!(maps.global.len(), 0);
    assert!(maps.warnings.iter().any(|w| w.contains("no photon")), "{:?}", maps.warnings);
    assert!(maps.global_stats.emitted <= (PILOT_BATCHES * BATCH_PATHS) as u64);
}

/// A floor with a glass ball over it, lit by a point light 1 m above the ball of `radius`; the
/// floor's front faces up, or down with `flipped`.
fn glass_ball_scene(radius: f32, flipped: bool) -> (RenderScene, LightSet) {
    use crate::testing::soup_mesh;
    let mut floor = [[Vec3::new(-3.0, 0.0, -3.0), Vec3::new(3.0, 0.0, 3.0), Vec3::new(3.0, 0.0, -3.0)], [Vec3::new(-3.0, 0.0, -3.0), Vec3::new(-3.0, 0.0, 3.0), Vec3::new(3.0, 0.0, 3.0)]];
    if flipped {
        floor.iter_mut().for_each(|t| t.swap(1, 2));
    }
    let mut s = soup_scene("Floor", &floor, Material::default(), 8);
    s.materials.push(Material { name: "glass".into(), base_color: Vec3::ONE, transmission: 1.0, ior: 1.5, roughness: 0.0, ..Default::default() });
    s.meshes.push(soup_mesh("Ball", &uv_sphere(Vec3::new(0.0, 0.6, 0.0), 0.5, 24, 48, false), 1, 8));
    s.lights.push(Light { name: "Lamp".into(), kind: LightKind::Point { position: Vec3::new(0.0, 2.1, 0.0), radius }, color: Vec3::ONE, power: 500.0 });
    let (rs, ls) = built(&mut s);
    (rs, ls)
}

#[test]
fn a_light_of_zero_size_makes_no_caustics_and_one_with_a_radius_does() {
    // As in Cycles: no path reaches a point light through glass, so none leaves one that way.
    let params = TraceParams { photons: 50_000, caustic_photons: 50_000, max_depth: 16, seed: 3, direct_photons: DirectPhotons::All, readers: Readers::Anywhere };
    let (rs, ls) = glass_ball_scene(0.0, false);
    assert!(rs.has_specular);
    let maps = trace_photons(&rs, &ls, &params, &Progress::none()).unwrap();
    assert!(maps.caustic.is_none(), "no caustic map from a point light without radius");
    assert_eq!(maps.caustic_stats.emitted, 0, "no caustic pass at all");
    // No global photon came through the glass either: under the ball only light that bounced
    // off the floor first (none of it is Caustic, and the floor's Direct photons lie outside
    // the ball's shadow).
    assert!(maps.global_traced.iter().all(|p| p.kind != PathKind::Caustic));
    let under = maps.global_traced.iter().filter(|p| p.kind == PathKind::Direct && p.pos.x.hypot(p.pos.z) < 0.3).count();
    assert_eq!(under, 0, "the ball's shadow holds no direct photon");
    // With a radius, the light is a sphere Cycles can see through the glass: caustics.
    let (rs, ls) = glass_ball_scene(0.05, false);
    let maps = trace_photons(&rs, &ls, &params, &Progress::none()).unwrap();
    let caustic = maps.caustic.expect("a caustic map from a light with a radius");
    assert!(caustic.len() > 40_000);
    assert!(maps.global_traced.iter().any(|p| p.kind == PathKind::Caustic));
}

#[test]
fn the_caustic_map_keeps_no_photon_on_the_back_of_a_surface() {
    // The caustic map is read at texels only, which show the front of their surfaces. Under a
    // floor whose front faces down, the ball's caustic falls on its back: no estimate would take
    // those photons, so none is stored or counted towards `caustic_photons`.
    let params = TraceParams { photons: 20_000, caustic_photons: 20_000, max_depth: 16, seed: 3, direct_photons: DirectPhotons::All, readers: Readers::Anywhere };
    let (rs, ls) = glass_ball_scene(0.05, true);
    let maps = trace_photons(&rs, &ls, &params, &Progress::none()).unwrap();
    assert_eq!(maps.caustic_stats.stored, 0);
    assert!(maps.caustic.is_none_or(|c| c.len() == 0));
}

/// A floor under a sun and a uniform sky: with [`DirectPhotons::BroadSky`] the map keeps the
/// sky's direct photons, at full power, and drops the sun's; their density on the open floor
/// is the sky's irradiance there, π·L.
#[test]
fn the_density_presets_map_keeps_the_broad_skys_direct_photons() {
    let (a, b, c, d) = (Vec3::new(-4.0, 0.0, -4.0), Vec3::new(4.0, 0.0, -4.0), Vec3::new(4.0, 0.0, 4.0), Vec3::new(-4.0, 0.0, 4.0));
    let mut s = soup_scene("Floor", &[[a, c, b], [a, d, c]], Material::default(), 16);
    s.lights.push(Light { name: "Sun".into(), kind: LightKind::Sun { direction: Vec3::NEG_Y, angle: 0.0 }, color: Vec3::ONE, power: 3.0 });
    let radiance = 0.5;
    s.world = Some(crate::scene::World::uniform(Vec3::splat(radiance)));
    let (rs, ls) = built(&mut s);
    let world = ls.emitters.iter().position(|e| matches!(e.kind, EmitterKind::World { .. })).unwrap();
    let params = TraceParams { photons: 200_000, caustic_photons: 0, max_depth: 4, seed: 2, direct_photons: DirectPhotons::BroadSky, readers: Readers::Anywhere };
    let maps = trace_photons(&rs, &ls, &params, &Progress::none()).unwrap();
    let direct: Vec<_> = maps.global.photons().iter().filter(|p| p.kind() == PathKind::Direct).collect();
    assert!(direct.len() > 1000, "{} direct photons", direct.len());
    assert!(direct.iter().all(|p| p.light() as usize == world), "only the sky's direct photons are kept");
    let est = Estimate { k: 400, max_dist: 1.0, kinds: KindMask::DIRECT, cone_filter: false };
    let mut heap = NearestHeap::new();
    // The floor lies in the scene's frame, re-centred on import.
    let e = irradiance(&maps.global, Vec3::new(0.5, 0.0, -0.5) - rs.origin, Vec3::Y, &est, &mut heap).x;
    let want = PI * radiance;
    assert!((e / want - 1.0).abs() < 0.1, "the sky's photons read {e}, want {want}");
}

/// The same floor with [`DirectPhotons::Positions`]: the map keeps every photon where
/// [`DirectPhotons::All`] does (the same paths, the same places), the sun's direct ones without
/// power (the gather takes the sun by shadow rays) and the sky's with theirs.
#[test]
fn the_gathers_map_keeps_the_suns_direct_photons_only_as_positions() {
    let (a, b, c, d) = (Vec3::new(-4.0, 0.0, -4.0), Vec3::new(4.0, 0.0, -4.0), Vec3::new(4.0, 0.0, 4.0), Vec3::new(-4.0, 0.0, 4.0));
    let mut s = soup_scene("Floor", &[[a, c, b], [a, d, c]], Material::default(), 16);
    s.lights.push(Light { name: "Sun".into(), kind: LightKind::Sun { direction: Vec3::NEG_Y, angle: 0.0 }, color: Vec3::ONE, power: 3.0 });
    s.world = Some(crate::scene::World::uniform(Vec3::splat(0.5)));
    let (rs, ls) = built(&mut s);
    let world = ls.emitters.iter().position(|e| matches!(e.kind, EmitterKind::World { .. })).unwrap();
    let params = TraceParams { photons: 50_000, caustic_photons: 0, max_depth: 4, seed: 2, direct_photons: DirectPhotons::All, readers: Readers::Anywhere };
    let all = trace_photons(&rs, &ls, &params, &Progress::none()).unwrap();
    let positions = trace_photons(&rs, &ls, &TraceParams { direct_photons: DirectPhotons::Positions, ..params }, &Progress::none()).unwrap();
    assert_eq!(all.global_traced.len(), positions.global_traced.len());
    let (mut sun, mut sky) = (0, 0);
    for (x, y) in all.global_traced.iter().zip(&positions.global_traced) {
        assert_eq!((x.pos, x.light, x.kind), (y.pos, y.light, y.kind));
        if x.kind == PathKind::Direct && x.light as usize != world {
            assert_eq!(y.power, Vec3::ZERO);
            sun += 1;
        } else {
            assert_eq!(y.power, x.power);
            sky += (x.kind == PathKind::Direct) as u32;
        }
    }
    assert!(sun > 1000 && sky > 1000, "{sun} sun and {sky} sky direct photons");
}

/// A floor under a glowing ball and a glowing two-triangle tile: with
/// [`DirectPhotons::Positions`] the tile's direct photons keep no power (the gather's hits take
/// it by shadow rays) and the ball's keep theirs (too many triangles for an exact irradiance at
/// every hit, see [`crate::lights::Emitter::direct_at_gather_hits`]).
#[test]
fn a_large_mesh_lights_direct_photons_keep_their_power_for_the_gather() {
    let (a, b, c, d) = (Vec3::new(-4.0, 0.0, -4.0), Vec3::new(4.0, 0.0, -4.0), Vec3::new(4.0, 0.0, 4.0), Vec3::new(-4.0, 0.0, 4.0));
    let mut s = soup_scene("Floor", &[[a, c, b], [a, d, c]], Material::default(), 16);
    s.materials.push(Material { name: "glow".into(), emission: Vec3::splat(20.0), ..Default::default() });
    s.meshes.push(crate::testing::soup_mesh("Ball", &uv_sphere(Vec3::new(-1.0, 1.0, 0.0), 0.2, 6, 12, true), 1, 8));
    let (p, q, r, t) = (Vec3::new(1.0, 1.0, -0.2), Vec3::new(1.4, 1.0, -0.2), Vec3::new(1.4, 1.0, 0.2), Vec3::new(1.0, 1.0, 0.2));
    s.meshes.push(crate::testing::soup_mesh("Tile", &[[p, q, r], [p, r, t]], 1, 8));
    let (rs, ls) = built(&mut s);
    let light = |name: &str| ls.emitters.iter().position(|e| e.name.contains(name)).unwrap();
    let (ball, tile) = (light("Ball"), light("Tile"));
    assert!(!ls.emitters[ball].direct_at_gather_hits() && ls.emitters[tile].direct_at_gather_hits());
    let params = TraceParams { photons: 40_000, caustic_photons: 0, max_depth: 4, seed: 5, direct_photons: DirectPhotons::Positions, readers: Readers::Anywhere };
    let maps = trace_photons(&rs, &ls, &params, &Progress::none()).unwrap();
    let direct_from = |l: usize| maps.global_traced.iter().filter(move |p| p.kind == PathKind::Direct && p.light as usize == l);
    assert!(direct_from(ball).count() > 1000 && direct_from(tile).count() > 1000);
    assert!(direct_from(ball).all(|p| p.power.max_element() > 0.0));
    assert!(direct_from(tile).all(|p| p.power == Vec3::ZERO));
}

/// A closed 2 × 2 × 2 m room (inward faces) with a 0.4 m hole in its ceiling, under a sun
/// straight above: 2 % of the sun's photons come in, the rest land on the roof's outside.
fn skylight_room() -> (RenderScene, LightSet) {
    let tris: Vec<[Vec3; 3]> = crate::testing::closed_box(Vec3::new(-1.0, 0.0, -1.0), Vec3::new(1.0, 2.0, 1.0), 5)
        .into_iter()
        .filter(|t| {
            let c = (t[0] + t[1] + t[2]) / 3.0;
            !(c.y > 1.999 && c.x.abs() < 0.2 && c.z.abs() < 0.2)
        })
        .collect();
    let mut s = soup_scene("Room", &tris, Material { name: "grey".into(), base_color: Vec3::splat(0.6), ..Default::default() }, 16);
    s.lights.push(Light { name: "Sun".into(), kind: LightKind::Sun { direction: Vec3::NEG_Y, angle: 0.0 }, color: Vec3::ONE, power: 5.0 });
    let (rs, ls) = built(&mut s);
    (rs, ls)
}

#[test]
fn a_map_read_at_texels_keeps_the_fronts_photons_and_guides_emission_to_them() {
    let (rs, ls) = skylight_room();
    let centre = Vec3::new(0.0, 1.0, 0.0) - rs.origin;
    let inside = |p: &Photon| p.normal_unnormalized().dot(centre - p.position()) > 0.0;
    // Uniform emission, every photon kept wherever it lands: most are on the roof's outside.
    let params = TraceParams { photons: 1_500_000, caustic_photons: 0, max_depth: 20, seed: 4, direct_photons: DirectPhotons::All, readers: Readers::Anywhere };
    let anywhere = trace_photons(&rs, &ls, &params, &Progress::none()).unwrap();
    let inside_anywhere = anywhere.global.photons().iter().filter(|p| inside(p)).count();
    assert!(inside_anywhere < anywhere.global.len() / 10, "{inside_anywhere} of {}", anywhere.global.len());
    // Read at the texels: the roof's outside is neither stored nor counted.
    let fronts = trace_photons(&rs, &ls, &TraceParams { photons: 100_000, readers: Readers::FrontSides, ..params }, &Progress::none()).unwrap();
    assert!(fronts.global.photons().iter().all(inside));
    assert_eq!(fronts.global_stats.counted, fronts.global_stats.stored);
    // As many as asked for: steered rounds land more per path, and are planned for it (a
    // round planned by the uniform pilot's yield overshot).
    for want in [100_000, 12_000] {
        let got = trace_photons(&rs, &ls, &TraceParams { photons: want, readers: Readers::FrontSides, ..params }, &Progress::none()).unwrap().global_stats.counted as usize;
        assert!(got >= want && got < want * 11 / 10, "{got} of {want}");
    }
    // Guided, a path lands a photon inside far more often than under uniform emission (10×
    // here: 0.42 against 0.042).
    let per_path = |stored: usize, emitted: u64| stored as f64 / emitted as f64;
    let (guided, uniform) = (per_path(fronts.global.len(), fronts.global_stats.emitted), per_path(inside_anywhere, anywhere.global_stats.emitted));
    assert!(guided > 5.0 * uniform, "{guided} vs {uniform} photons inside per path");
    // And the indirect light on the floor and walls is the same.
    let est = Estimate { k: 200, max_dist: 0.5, kinds: KindMask::INDIRECT, cone_filter: false };
    let (mut heap, mut rng) = (NearestHeap::new(), Rng::new(3, 3));
    let (mut a, mut b) = (0.0, 0.0);
    for i in 0..300 {
        let (u, v) = (rng.next_f32() * 1.8 - 0.9, rng.next_f32() * 1.8 - 0.9);
        let (p, n) = if i % 2 == 0 { (Vec3::new(u, 0.0, v), Vec3::Y) } else { (Vec3::new(-1.0, 1.0 + u, v), Vec3::X) };
        a += irradiance(&anywhere.global, p - rs.origin, n, &est, &mut heap).x;
        b += irradiance(&fronts.global, p - rs.origin, n, &est, &mut heap).x;
    }
    assert!((b / a - 1.0).abs() < 0.05, "guided {b} vs uniform {a}");
}
