//! The bake at the ends of every knob: a scene scaled by 1e-3 and 1e4 or moved 10 km away bakes
//! the same lightmaps; light power from 1e-6 to 1e9 W scales them linearly; 1×1 maps, one
//! photon, no photons and no lights give finite maps or a clear error.

use glam::Vec3;
use photonbake::progress::Progress;
use photonbake::scene::{gltf_import, Light, LightKind, Scene};
use photonbake::{bake, BakeOutput, BakeSettings};
use std::path::Path;

const RES: u32 = 16;

/// The bundled Cornell box (point light, lightmap UVs in the file).
fn cornell(resolution: u32) -> Scene {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes/cornell_box.glb");
    let (mut scene, _) = gltf_import::load(&path).unwrap();
    for m in &mut scene.meshes {
        m.resolution = resolution;
    }
    scene
}

fn settings(preset: &str, pairs: &[&str]) -> BakeSettings {
    let mut s = BakeSettings::preset(preset).unwrap();
    s.apply_pairs(pairs.iter().copied()).unwrap();
    s
}

/// Applies `p ↦ p·scale + shift` to every mesh and light, and scales the power of point-like
/// and area lights by scale² so that the irradiance everywhere stays the same.
fn transform(scene: &mut Scene, scale: f32, shift: Vec3) {
    for m in &mut scene.meshes {
        m.positions.iter_mut().for_each(|p| *p = *p * scale + shift);
    }
    for l in &mut scene.lights {
        match &mut l.kind {
            LightKind::Point { position, radius } | LightKind::Spot { position, radius, .. } => {
                *position = *position * scale + shift;
                *radius *= scale;
                l.power *= scale * scale;
            }
            LightKind::Area { position, size_x, size_y, .. } => {
                *position = *position * scale + shift;
                *size_x *= scale;
                *size_y *= scale;
                l.power *= scale * scale;
            }
            LightKind::Sun { .. } => {}
        }
    }
}

fn all_finite(out: &BakeOutput) -> bool {
    out.images.iter().all(|m| m.lightmap.iter().chain(m.caustics.iter().flatten()).all(|v| v.is_finite() && v.min_element() >= 0.0))
}

/// RMS of the difference over the RMS of `a`.
fn relative_rmse(a: &[Vec3], b: &[Vec3]) -> f64 {
    let (mut d2, mut a2) = (0.0f64, 0.0f64);
    for (x, y) in a.iter().zip(b) {
        d2 += (*x - *y).length_squared() as f64;
        a2 += x.length_squared() as f64;
    }
    (d2 / a2.max(f64::MIN_POSITIVE)).sqrt()
}

/// Relative RMSE of `b` (times `scale_b`) against `a`, over every object's texels.
fn map_error(a: &BakeOutput, b: &BakeOutput, scale_b: f32) -> f64 {
    let flat = |o: &BakeOutput, k: f32| -> Vec<Vec3> { o.images.iter().flat_map(|m| m.lightmap.iter().map(move |v| *v * k)).collect() };
    relative_rmse(&flat(a, 1.0), &flat(b, scale_b))
}

/// The scene with its mirror and glass made diffuse. Paths through curved glass are chaotic:
/// a rounding difference anywhere (not only a scale) sends a caustic photon or gather ray
/// elsewhere, so they are compared separately, at scales that round exactly.
fn without_specular(mut scene: Scene) -> Scene {
    for m in &mut scene.materials {
        m.metallic = 0.0;
        m.transmission = 0.0;
    }
    // The balls have no lightmap UVs in the file: xatlas would chart the moved, rounded
    // vertices differently, so their texels would not correspond. They still cast and bounce.
    for m in &mut scene.meshes {
        m.bake &= m.lightmap_uvs.is_some();
    }
    scene
}

#[test]
fn scaled_and_translated_scenes_bake_the_same_lightmaps() {
    let s = settings("production", &["photons=400000", "caustic_photons=200000", "supersampling=3", "direct_samples=256"]);
    // Any scale and a 10 km move: within 1 % relative RMSE (two seeds differ by ~2 %).
    let base = bake(&mut without_specular(cornell(RES)), &s, &Progress::none()).unwrap();
    for (scale, shift) in [(1e-3f32, Vec3::ZERO), (1e4, Vec3::ZERO), (1.0, Vec3::new(1e4, -1e4, 1e4))] {
        let mut scene = without_specular(cornell(RES));
        transform(&mut scene, scale, shift);
        let out = bake(&mut scene, &s, &Progress::none()).unwrap();
        assert!(all_finite(&out));
        let e = map_error(&base, &out, 1.0);
        println!("scale {scale:e}, shift {shift}: relative RMSE {:.3} %", 100.0 * e);
        assert!(e < 0.01, "scale {scale}, shift {shift}: lightmaps differ by {:.2} % (relative RMSE)", 100.0 * e);
    }
    // With mirror and glass, at scales that round exactly (2^-10 ≈ 1e-3, 2^13 ≈ 1e4): the same
    // bytes, so no epsilon, radius or offset anywhere is absolute.
    let base = bake(&mut cornell(RES), &s, &Progress::none()).unwrap();
    assert!(base.images.iter().any(|m| m.caustics.is_some()));
    for scale in [2f32.powi(-10), 2f32.powi(13)] {
        let mut scene = cornell(RES);
        transform(&mut scene, scale, Vec3::ZERO);
        let out = bake(&mut scene, &s, &Progress::none()).unwrap();
        for (a, b) in base.images.iter().zip(&out.images) {
            assert!(a.lightmap == b.lightmap && a.caustics == b.caustics, "scale {scale}: object '{}' baked differently", a.name);
        }
    }
}

#[test]
fn lightmaps_scale_linearly_with_power_from_a_microwatt_to_a_gigawatt() {
    let s = settings("production", &["photons=100000", "caustic_photons=0"]);
    let bake_at = |watts: f32| -> BakeOutput {
        // The bundled box's emissive quad becomes a point light of `watts` just below it.
        let mut scene = cornell(16);
        let emitter = scene.materials.iter().position(|m| m.emission.max_element() > 0.0).unwrap() as u32;
        let corners: Vec<Vec3> = scene.meshes.iter().flat_map(|m| {
            m.indices.iter().zip(&m.material_indices).filter(|(_, &k)| k == emitter).flat_map(|(t, _)| t.map(|i| m.positions[i as usize]))
        }).collect();
        let centre = corners.iter().sum::<Vec3>() / corners.len() as f32;
        scene.materials.iter_mut().for_each(|m| m.emission = Vec3::ZERO);
        scene.lights = vec![Light { name: "Lamp".into(), kind: LightKind::Point { position: centre - Vec3::Y * 0.05, radius: 0.05 }, color: Vec3::ONE, power: watts }];
        bake(&mut scene, &s, &Progress::none()).unwrap()
    };
    let one = bake_at(1.0);
    for watts in [1e-6f32, 1e-3, 1e3, 1e6, 1e9] {
        let out = bake_at(watts);
        assert!(all_finite(&out), "{watts} W");
        let e = map_error(&one, &out, 1.0 / watts);
        println!("{watts:e} W: relative RMSE of map/W against the 1 W map {:.2e}", e);
        assert!(e < 1e-3, "{watts} W: lightmap/W differs from the 1 W bake by {:.4} %", 100.0 * e);
    }
    // Beyond f32: a clear error naming the object, never an infinite texel.
    let mut scene = cornell(16);
    scene.materials.iter_mut().for_each(|m| m.emission *= 1e37);
    match bake(&mut scene, &s, &Progress::none()) {
        Ok(out) => assert!(all_finite(&out)),
        Err(e) => assert!(e.to_string().contains("exceeds the range of 32-bit floats"), "{e}"),
    }
}

#[test]
fn tiny_maps_few_photons_and_no_lights_give_finite_maps() {
    // 1×1 maps.
    let out = bake(&mut cornell(1), &settings("production", &["photons=20000"]), &Progress::none()).unwrap();
    assert!(all_finite(&out) && out.images.iter().all(|m| m.lightmap.len() == 1));
    assert!(out.images.iter().any(|m| m.lightmap[0].max_element() > 0.0));
    // One photon and no photons: direct light still exact, indirect from what there is.
    for (photons, preset) in [(1, "draft"), (0, "draft"), (1, "production"), (0, "production")] {
        let s = settings(preset, &[&format!("photons={photons}"), "caustic_photons=0"]);
        let out = bake(&mut cornell(8), &s, &Progress::none()).unwrap();
        assert!(all_finite(&out), "{photons} photon(s), {preset}");
        assert!(out.images.iter().any(|m| m.lightmap.iter().any(|v| v.max_element() > 0.0)), "{photons} photon(s): direct light is missing");
    }
    // No lights: black maps and a warning.
    let mut scene = cornell(8);
    scene.lights.clear();
    scene.world = None;
    scene.materials.iter_mut().for_each(|m| m.emission = Vec3::ZERO);
    let out = bake(&mut scene, &settings("draft", &[]), &Progress::none()).unwrap();
    assert!(out.images.iter().all(|m| m.lightmap.iter().all(|v| *v == Vec3::ZERO)));
    assert!(out.report.warnings.iter().any(|w| w.contains("no lights")), "{:?}", out.report.warnings);
}

#[test]
fn an_oversized_bake_is_refused_by_the_memory_limit_before_it_starts() {
    let mut scene = cornell(8192);
    let s = settings("draft", &["memory_limit=2G"]);
    let err = bake(&mut scene, &s, &Progress::none()).err().expect("an 8192² bake of every object does not fit in 2 GiB");
    let msg = err.to_string();
    assert!(matches!(err, photonbake::Error::Memory(_)) && msg.contains("memory limit is 2.00 GiB"), "{msg}");
}
