//! Seam stitching on a closed-form scene: a smooth sphere alone under a sun, unwrapped by the
//! bake (xatlas). Its texels read E·cosθ/π wherever the sun reaches, so the only step across a
//! seam is the one two texel grids make of one smooth field, and stitching must close it while
//! every texel away from the seams keeps its value.

use glam::{Vec2, Vec3};
use photonbake::lightmap::seams;
use photonbake::progress::Progress;
use photonbake::scene::{Light, LightKind, Material, Mesh, Scene};
use photonbake::{bake, BakeOutput, BakeSettings};

/// An indexed UV sphere of radius 1 at the origin with smooth normals: `rings` bands of
/// `segments` quads, the poles one vertex each.
fn smooth_sphere(rings: u32, segments: u32) -> Mesh {
    let mut positions = vec![Vec3::Z];
    for r in 1..rings {
        let theta = std::f32::consts::PI * r as f32 / rings as f32;
        for s in 0..segments {
            let phi = std::f32::consts::TAU * s as f32 / segments as f32;
            positions.push(Vec3::new(theta.sin() * phi.cos(), theta.sin() * phi.sin(), theta.cos()));
        }
    }
    positions.push(Vec3::NEG_Z);
    let south = positions.len() as u32 - 1;
    let ring = |r: u32, s: u32| 1 + (r - 1) * segments + s % segments;
    let mut indices = Vec::new();
    for s in 0..segments {
        indices.push([0, ring(1, s), ring(1, s + 1)]);
        for r in 1..rings - 1 {
            let (a, b, c, d) = (ring(r, s), ring(r + 1, s), ring(r + 1, s + 1), ring(r, s + 1));
            indices.push([a, b, c]);
            indices.push([a, c, d]);
        }
        indices.push([ring(rings - 1, s), south, ring(rings - 1, s + 1)]);
    }
    Mesh {
        name: "Sphere".into(),
        normals: Some(positions.clone()),
        material_indices: vec![0; indices.len()],
        positions,
        indices,
        ..Default::default()
    }
}

fn sphere_under_a_sun() -> Scene {
    let mut s = Scene::new("sphere under a sun");
    s.materials.push(Material { name: "grey".into(), base_color: Vec3::splat(0.5), ..Default::default() });
    s.meshes.push(smooth_sphere(24, 48));
    s.lights.push(Light { name: "Sun".into(), kind: LightKind::Sun { direction: Vec3::new(0.3, -0.4, -0.87).normalize(), angle: 0.01 }, color: Vec3::ONE, power: 3.0 });
    s
}

fn bake_sphere(stitch: bool) -> (BakeOutput, Scene) {
    let mut scene = sphere_under_a_sun();
    let mut settings = BakeSettings::preset("draft").unwrap();
    settings.texel_density = 24.0;
    settings.stitch_seams = stitch;
    let out = bake(&mut scene, &settings, &Progress::none()).unwrap();
    (out, scene)
}

#[test]
fn stitched_seams_of_a_sphere_under_a_sun_agree_and_the_interior_stays() {
    let (plain, _) = bake_sphere(false);
    let (stitched, scene) = bake_sphere(true);
    let r = &stitched.report.objects.get("Sphere").unwrap().seams;
    let unstitched = &plain.report.objects.get("Sphere").unwrap().seams;
    assert!(r.seams > 20, "{r:?}");
    assert_eq!(r.discontinuity_before, unstitched.discontinuity_before);
    assert_eq!(unstitched.discontinuity_after, unstitched.discontinuity_before);
    // The stated tolerance: the two sides' lookups differ by at most 0.5 % of the light on
    // the seam, where they differed by over 1 % (1.5 % when this test was written; 0.06 % after).
    assert!(r.discontinuity_before > 0.01, "{r:?}");
    assert!(r.discontinuity_after < 0.005, "{r:?}");

    // Only texels that a lookup on a seam reads moved.
    let (a, b) = (&plain.images[0], &stitched.images[0]);
    let n = a.resolution as usize;
    let found = seams::find(&scene.meshes[0], n as u32, &seams::charts(&scene.meshes[0], n as u32));
    assert_eq!(found.len(), r.seams);
    let near_seam = |i: usize| {
        let q = Vec2::new((i % n) as f32 + 0.5, (i / n) as f32 + 0.5);
        found.iter().any(|s| [s.a, s.b].iter().any(|e| distance_to_segment(q, e[0], e[1]) < 1.5))
    };
    let changed: Vec<usize> = (0..n * n).filter(|&i| a.lightmap[i] != b.lightmap[i]).collect();
    assert!(!changed.is_empty());
    for &i in &changed {
        assert!(near_seam(i), "texel {i} moved, away from every seam");
    }
}

fn distance_to_segment(q: Vec2, a: Vec2, b: Vec2) -> f32 {
    let ab = b - a;
    let t = if ab.length_squared() > 0.0 { ((q - a).dot(ab) / ab.length_squared()).clamp(0.0, 1.0) } else { 0.0 };
    q.distance(a + ab * t)
}

#[test]
fn a_seam_step_is_measured_on_the_same_bytes_on_any_thread_count() {
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| bake_sphere(true).0)
    };
    let (one, two) = (run(1), run(2));
    assert_eq!(one.images[0].lightmap, two.images[0].lightmap);
}
