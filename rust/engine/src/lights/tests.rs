use super::*;
use crate::accel::KdTreeParams;
use crate::chi2::{chi2_test, direction_to_unit, unit_to_direction};
use crate::sampling::{cosine_hemisphere, uniform_cone, uniform_sphere, uniform_triangle, Rng};
use crate::render_scene::RenderScene;
use crate::sampling::{sample_prefix_sum, uniform_cone_pdf};
use crate::scene::{AreaShape, Light, LightKind, Material, Mesh, Scene, World};
use std::f32::consts::PI;
use glam::{Vec2, Vec3};

const N: usize = 1_000_000;

/// A floor and an emissive 0.5 m quad facing down 1 m above it, plus whatever lights `f` adds.
fn scene_with(f: impl FnOnce(&mut Scene)) -> (Scene, RenderScene, LightSet) {
    let mut s = Scene::new("test");
    s.materials.push(Material::default());
    s.materials.push(Material { name: "emitter".into(), base_color: Vec3::ZERO, emission: Vec3::splat(25.0), ..Default::default() });
    s.meshes.push(Mesh {
        name: "Floor".into(),
        positions: vec![Vec3::new(-2.0, 0.0, -2.0), Vec3::new(2.0, 0.0, -2.0), Vec3::new(2.0, 0.0, 2.0), Vec3::new(-2.0, 0.0, 2.0)],
        indices: vec![[0, 2, 1], [0, 3, 2]],
        material_indices: vec![0, 0],
        resolution: 8,
        bake: true,
        ..Default::default()
    });
    s.meshes.push(Mesh {
        name: "Quad".into(),
        positions: vec![Vec3::new(-0.25, 1.0, -0.25), Vec3::new(0.25, 1.0, -0.25), Vec3::new(0.25, 1.0, 0.25), Vec3::new(-0.25, 1.0, 0.25)],
        indices: vec![[0, 1, 2], [0, 2, 3]],
        material_indices: vec![1, 1],
        resolution: 8,
        bake: false,
        ..Default::default()
    });
    f(&mut s);
    s.validate().unwrap();
    let rs = RenderScene::build(&s, &KdTreeParams::default(), &mut vec![]);
    let ls = LightSet::build(&s, &rs);
    (s, rs, ls)
}

fn emitter<'a>(ls: &'a LightSet, name: &str) -> &'a Emitter {
    ls.emitters.iter().find(|e| e.name == name).unwrap()
}

/// Irradiance of a polygon of uniform radiance `l` at `p` with normal `n` (Lambert's formula).
fn polygon_irradiance(p: Vec3, n: Vec3, verts: &[Vec3], l: f32) -> f32 {
    let mut sum = 0.0f64;
    for i in 0..verts.len() {
        let a = (verts[i] - p).normalize();
        let b = (verts[(i + 1) % verts.len()] - p).normalize();
        let angle = (a.dot(b) as f64).clamp(-1.0, 1.0).acos();
        let c = a.cross(b).normalize();
        sum += angle * n.dot(c) as f64;
    }
    (0.5 * sum.abs()) as f32 * l
}

fn mean_irradiance(e: &Emitter, rs: &RenderScene, p: Vec3, n: Vec3, samples: u32) -> Vec3 {
    let mut rng = Rng::new(5, 7);
    let mut acc = glam::DVec3::ZERO;
    for _ in 0..samples {
        if let Some(s) = e.sample(rs, p, n, rng.next_2d()) {
            acc += s.irradiance.as_dvec3();
        }
    }
    (acc / samples as f64).as_vec3()
}

fn assert_close(got: f32, want: f32, tol: f32, what: &str) {
    assert!(((got - want) / want).abs() < tol, "{what}: got {got}, want {want}");
}

#[test]
fn chi2_uniform_sphere_point_emission() {
    chi2_test("sphere", |r| Some(direction_to_unit(uniform_sphere(r.next_2d()))), |_| 1.0, N, (51, 101)).unwrap();
}

#[test]
fn chi2_cosine_hemisphere_area_emission_and_world() {
    chi2_test(
        "cosine",
        |r| Some(direction_to_unit(cosine_hemisphere(r.next_2d()))),
        |p| (unit_to_direction(p).z.max(0.0) / std::f32::consts::PI * 4.0 * std::f32::consts::PI) as f64,
        N,
        (51, 101),
    )
    .unwrap();
}

#[test]
fn chi2_cones_spot_and_sun() {
    for cos_max in [0.98f32, 0.8, 0.0] {
        chi2_test(
            &format!("cone {cos_max}"),
            |r| Some(direction_to_unit(uniform_cone(r.next_2d(), cos_max))),
            |p| if unit_to_direction(p).z >= cos_max { (uniform_cone_pdf(cos_max) * 4.0 * PI) as f64 } else { 0.0 },
            N,
            (101, 51),
        )
        .unwrap();
    }
}

#[test]
fn chi2_area_light_shapes() {
    for (shape, sx, sy) in [(AreaShape::Square, 0.5, 0.5), (AreaShape::Rectangle, 0.8, 0.3), (AreaShape::Disk, 0.5, 0.5), (AreaShape::Ellipse, 0.8, 0.3)] {
        let (_, rs, ls) = scene_with(|s| {
            s.lights.push(Light {
                name: "Area".into(),
                kind: LightKind::Area { position: Vec3::new(0.0, 1.5, 0.0), axis_x: Vec3::X, axis_y: Vec3::NEG_Z, shape, size_x: sx, size_y: sy },
                color: Vec3::ONE,
                power: 60.0,
            })
        });
        let e = emitter(&ls, "Area");
        let EmitterKind::Area { center, axis_x, axis_y, half, area, round, .. } = e.kind.clone() else { panic!() };
        let to_unit = move |q: Vec3| {
            let d = q - center;
            Vec2::new((d.dot(axis_x) / half.x + 1.0) * 0.5, (d.dot(axis_y) / half.y + 1.0) * 0.5)
        };
        let inside = move |p: Vec2| {
            let l = p * 2.0 - Vec2::ONE;
            if round { l.length_squared() <= 1.0 } else { l.x.abs() <= 1.0 && l.y.abs() <= 1.0 }
        };
        let density = (4.0 * half.x * half.y / area) as f64;
        // Through direct lighting (the point on the light) and through emission (the origin).
        chi2_test(
            &format!("{shape:?} direct"),
            |r| e.sample(&rs, Vec3::ZERO, Vec3::Y, r.next_2d()).and_then(|s| s.target).map(to_unit),
            |p| if inside(p) { density } else { 0.0 },
            N,
            (50, 50),
        )
        .unwrap();
        chi2_test(
            &format!("{shape:?} emission"),
            |r| e.emit(&rs, [r.next_f32(), r.next_f32(), r.next_f32(), r.next_f32(), r.next_f32()]).map(|ph| to_unit(ph.origin)),
            |p| if inside(p) { density } else { 0.0 },
            N,
            (50, 50),
        )
        .unwrap();
    }
}

#[test]
fn chi2_mesh_light_triangles_by_area_and_uniform_inside() {
    // Uniform barycentrics: density 2 on the lower-left half of the square.
    chi2_test(
        "triangle",
        |r| Some(uniform_triangle(r.next_2d())),
        |p| if p.x + p.y <= 1.0 { 2.0 } else { 0.0 },
        N,
        (60, 60),
    )
    .unwrap();
    // Triangles picked by area through the prefix sum: a strip of unequal triangles.
    let cdf: Vec<f32> = [0.5f32, 2.0, 0.25, 1.25, 3.0].iter().scan(0.0, |a, w| { *a += w; Some(*a) }).collect();
    let weights = [0.5f64, 2.0, 0.25, 1.25, 3.0];
    let total: f64 = weights.iter().sum();
    chi2_test(
        "prefix sum",
        |r| {
            let (i, rem) = sample_prefix_sum(&cdf, r.next_f32());
            Some(Vec2::new((i as f32 + rem) / 5.0, r.next_f32()))
        },
        |p| weights[((p.x * 5.0) as usize).min(4)] / total * 5.0,
        N,
        (5, 10),
    )
    .unwrap();
    // And the whole mesh-light sampler seen from below: points on the quad distributed by the
    // solid angle of each triangle (Arvo), each triangle picked by its area.
    let (_, rs, ls) = scene_with(|_| {});
    let e = emitter(&ls, "Quad");
    let tri_a = [Vec3::new(-0.25, 1.0, -0.25), Vec3::new(0.25, 1.0, -0.25), Vec3::new(0.25, 1.0, 0.25)];
    let tri_b = [Vec3::new(-0.25, 1.0, -0.25), Vec3::new(0.25, 1.0, 0.25), Vec3::new(-0.25, 1.0, 0.25)];
    let omega = |t: &[Vec3; 3]| spherical_triangle_sample(Vec3::ZERO, t, Vec2::splat(0.5)).unwrap().1;
    let (oa, ob) = (omega(&tri_a), omega(&tri_b));
    chi2_test(
        "mesh light points",
        |r| e.sample(&rs, Vec3::ZERO, Vec3::Y, r.next_2d()).and_then(|s| s.target).map(|q| Vec2::new(q.x * 2.0 + 0.5, q.z * 2.0 + 0.5)),
        |uv| {
            let q = Vec3::new((uv.x - 0.5) * 0.5, 1.0, (uv.y - 0.5) * 0.5);
            // Below the diagonal x = z lies triangle a.
            let o = if q.z <= q.x { oa } else { ob };
            let d2 = q.length_squared();
            let cos_l = 1.0 / d2.sqrt();
            // pdf over the quad's [0,1]² domain: P(tri) / Ω · cos_l / d² · (0.5 m)².
            (0.5 / o * cos_l / d2 * 0.25) as f64
        },
        N,
        (40, 40),
    )
    .unwrap();
}

#[test]
fn chi2_spherical_triangles_near_and_far() {
    // Directions uniform over the solid angle a triangle subtends, from close and far.
    let tri = [Vec3::new(-0.2, 0.0, 1.0), Vec3::new(0.5, 0.1, 1.0), Vec3::new(0.0, 0.6, 1.2)];
    // Oblique (a sliver thinner than the histogram resolves would defeat the oracle; grazing
    // views are covered by the irradiance integrals).
    let grazing = tri[1] + (tri[1] - tri[0]).cross(tri[2] - tri[0]).normalize() * 0.15 + (tri[1] - tri[0]).normalize() * 0.3;
    for p in [Vec3::new(0.0, 0.1, 0.9), Vec3::new(0.1, 0.2, 0.2), Vec3::new(0.3, -0.4, -1.5), grazing] {
        let pre_omega = spherical_triangle_sample(p, &tri, Vec2::splat(0.5)).unwrap().1;
        let inside = |d: Vec3| {
            crate::geometry::intersect_triangle(p, &crate::geometry::RayPrecomp::new(d), f32::INFINITY, tri[0], tri[1], tri[2]).is_some()
        };
        // Frame around the triangle's centroid so the histogram resolves it.
        let axis = ((tri[0] + tri[1] + tri[2]) / 3.0 - p).normalize();
        let f = crate::geometry::Frame::from_normal(axis);
        // The cone must hold the whole spherical triangle, whose edges (great-circle arcs) can
        // bulge beyond its corners.
        let edge_points = (0..3).flat_map(|i| (0..=256).map(move |k| tri[i].lerp(tri[(i + 1) % 3], k as f32 / 256.0)));
        let cos_max = edge_points.map(|v| (v - p).normalize().dot(axis)).fold(1.0f32, f32::min) - 1e-4;
        let to_unit = |d: Vec3| {
            let l = f.to_local(d);
            crate::sampling::uniform_cone_inverse(l, cos_max).clamp(Vec2::ZERO, Vec2::ONE)
        };
        let from_unit = |q: Vec2| {
            let z = 1.0 - q.x * (1.0 - cos_max);
            let r = (1.0 - z * z).max(0.0).sqrt();
            let phi = q.y * std::f32::consts::TAU;
            f.to_world(Vec3::new(r * phi.cos(), r * phi.sin(), z))
        };
        let cone = 2.0 * PI * (1.0 - cos_max);
        chi2_test(
            &format!("spherical triangle from {p:?}"),
            |r| spherical_triangle_sample(p, &tri, r.next_2d()).map(|(d, _)| to_unit(d)),
            |q| if inside(from_unit(q)) { (cone / pre_omega) as f64 } else { 0.0 },
            N,
            (60, 60),
        )
        .unwrap();
    }
}

#[test]
fn direct_samples_integrate_to_the_analytic_irradiance() {
    let (_, rs, ls) = scene_with(|s| {
        s.lights.push(Light { name: "Point".into(), kind: LightKind::Point { position: Vec3::new(0.3, 1.0, 0.0), radius: 0.0 }, color: Vec3::ONE, power: 100.0 });
        s.lights.push(Light { name: "Soft".into(), kind: LightKind::Point { position: Vec3::new(0.0, 1.0, 0.0), radius: 0.3 }, color: Vec3::ONE, power: 100.0 });
        s.lights.push(Light {
            name: "Spot".into(),
            kind: LightKind::Spot { position: Vec3::new(0.0, 1.0, 0.0), direction: Vec3::NEG_Y, spot_size: 60f32.to_radians(), spot_blend: 0.3, radius: 0.0 },
            color: Vec3::ONE,
            power: 100.0,
        });
        s.lights.push(Light { name: "Sun".into(), kind: LightKind::Sun { direction: Vec3::new(0.5, -1.0, 0.0).normalize(), angle: 30f32.to_radians() }, color: Vec3::ONE, power: 4.0 });
        s.lights.push(Light {
            name: "Area".into(),
            kind: LightKind::Area { position: Vec3::new(0.0, 1.0, 0.0), axis_x: Vec3::X, axis_y: Vec3::NEG_Z, shape: AreaShape::Square, size_x: 0.5, size_y: 0.5 },
            color: Vec3::ONE,
            power: 60.0,
        });
        s.world = Some(World::uniform(Vec3::new(0.5, 0.65, 0.9) * 0.6));
    });
    let p = Vec3::new(0.2, 0.0, 0.1);
    let n = Vec3::Y;
    // Point: I cos θ / d².
    let d = Vec3::new(0.3, 1.0, 0.0) - p;
    let want = 100.0 / (4.0 * PI) * d.normalize().y / d.length_squared();
    assert_close(mean_irradiance(emitter(&ls, "Point"), &rs, p, n, 1).x, want, 1e-5, "point");
    // Soft point on its axis: I / (d² + r²) (Blender's soft falloff, verified against Cycles).
    let want = 100.0 / (4.0 * PI) / (1.0 + 0.09);
    assert_close(mean_irradiance(emitter(&ls, "Soft"), &rs, Vec3::ZERO, n, 400_000).x, want, 3e-3, "soft point");
    // Spot inside the cone and in its blend.
    let want = 100.0 / (4.0 * PI);
    assert_close(mean_irradiance(emitter(&ls, "Spot"), &rs, Vec3::ZERO, n, 1).x, want, 1e-5, "spot centre");
    let q = Vec3::new(27f32.to_radians().tan(), 0.0, 0.0);
    let dq = Vec3::new(0.0, 1.0, 0.0) - q;
    let cos_phi = dq.normalize().y;
    let want = 100.0 / (4.0 * PI) * spot_attenuation(cos_phi, 30f32.to_radians().cos(), 0.3) * cos_phi / dq.length_squared();
    assert_close(mean_irradiance(emitter(&ls, "Spot"), &rs, q, n, 1).x, want, 1e-4, "spot blend");
    // Sun: strength × cos, whatever its size.
    let want = 4.0 * (1.0 / 1.25f32.sqrt());
    assert_close(mean_irradiance(emitter(&ls, "Sun"), &rs, p, n, 400_000).x, want, 2e-3, "sun");
    // Area light: L = P / (π A), Lambert's polygon formula.
    let quad = [Vec3::new(-0.25, 1.0, -0.25), Vec3::new(0.25, 1.0, -0.25), Vec3::new(0.25, 1.0, 0.25), Vec3::new(-0.25, 1.0, 0.25)];
    let want = polygon_irradiance(p, n, &quad, 60.0 / (PI * 0.25));
    assert_close(mean_irradiance(emitter(&ls, "Area"), &rs, p, n, 400_000).x, want, 3e-3, "area");
    // Mesh light (the emissive quad, L = 25), also from above: two-sided.
    let want = polygon_irradiance(p, n, &quad, 25.0);
    assert_close(mean_irradiance(emitter(&ls, "Quad"), &rs, p, n, 400_000).x, want, 3e-3, "mesh below");
    let above = Vec3::new(0.1, 1.4, 0.0);
    let want = polygon_irradiance(above, Vec3::NEG_Y, &quad, 25.0);
    assert_close(mean_irradiance(emitter(&ls, "Quad"), &rs, above, Vec3::NEG_Y, 400_000).x, want, 3e-3, "mesh above");
    // Close to the light (solid-angle sampling) and far from it (area sampling).
    for q in [Vec3::new(0.05, 1.1, 0.02), Vec3::new(0.3, 1.02, -0.1), Vec3::new(3.0, 30.0, 0.0)] {
        let want = polygon_irradiance(q, Vec3::NEG_Y, &quad, 25.0);
        assert_close(mean_irradiance(emitter(&ls, "Quad"), &rs, q, Vec3::NEG_Y, 2_000_000).x, want, 1e-3, &format!("mesh at {q:?}"));
    }
    // World: E = π L.
    let w = mean_irradiance(emitter(&ls, "World"), &rs, p, n, 10);
    assert_close(w.z, PI * 0.9 * 0.6, 1e-5, "world");
}

#[test]
fn photons_carry_the_emitters_flux() {
    let (_, rs, ls) = scene_with(|s| {
        s.lights.push(Light { name: "Point".into(), kind: LightKind::Point { position: Vec3::new(0.3, 1.0, 0.0), radius: 0.0 }, color: Vec3::ONE, power: 100.0 });
        s.lights.push(Light {
            name: "Spot".into(),
            kind: LightKind::Spot { position: Vec3::new(0.0, 1.0, 0.0), direction: Vec3::NEG_Y, spot_size: 60f32.to_radians(), spot_blend: 0.3, radius: 0.0 },
            color: Vec3::ONE,
            power: 100.0,
        });
    });
    for e in &ls.emitters {
        let mut rng = Rng::new(3, 3);
        let n = 200_000;
        let mut acc = Vec3::ZERO;
        for _ in 0..n {
            if let Some(ph) = e.emit(&rs, [rng.next_f32(), rng.next_f32(), rng.next_f32(), rng.next_f32(), rng.next_f32()]) {
                acc += ph.power;
            }
        }
        assert_close((acc / n as f32).x, e.flux.x, 5e-3, &e.name);
    }
    // The spot's flux is its intensity times the masked solid angle, not the lamp's power.
    let spot = emitter(&ls, "Spot");
    let full_cone = 100.0 / (4.0 * PI) * 2.0 * PI * (1.0 - 30f32.to_radians().cos());
    assert!(spot.flux.x < full_cone && spot.flux.x > 0.8 * full_cone, "{:?} vs {full_cone}", spot.flux);
}

#[test]
fn aimed_caustic_photons_are_unbiased_per_target() {
    // Two overlapping spheres seen from a point light: the photons that reach each sphere must
    // carry intensity × its solid angle, whatever the mixture did.
    let (_, rs, ls) = scene_with(|s| {
        s.lights.push(Light { name: "Point".into(), kind: LightKind::Point { position: Vec3::ZERO + Vec3::new(0.0, 3.0, 0.0), radius: 0.0 }, color: Vec3::ONE, power: 100.0 });
    });
    let e = emitter(&ls, "Point");
    let light = Vec3::new(0.0, 3.0, 0.0);
    let targets = [
        Target { center: Vec3::new(0.0, 1.0, 0.0), radius: 0.4, weight: 0.7 },
        Target { center: Vec3::new(0.3, 1.2, 0.1), radius: 0.3, weight: 0.3 },
    ];
    let hits_sphere = |o: Vec3, d: Vec3, t: &Target| {
        let oc = t.center - o;
        let b = oc.dot(d);
        b > 0.0 && oc.length_squared() - b * b <= t.radius * t.radius
    };
    let mut rng = Rng::new(1, 1);
    let n = 400_000;
    let mut acc = [0.0f64; 2];
    for _ in 0..n {
        let u = [0; 6].map(|_| rng.next_f32());
        if let Some(ph) = e.emit_towards(&rs, &targets, u) {
            for (k, t) in targets.iter().enumerate() {
                if hits_sphere(ph.origin, ph.dir, t) {
                    acc[k] += ph.power.x as f64;
                }
            }
        }
    }
    for (k, t) in targets.iter().enumerate() {
        let dist2 = (t.center - light).length_squared();
        let solid = 2.0 * PI * (1.0 - (1.0 - t.radius * t.radius / dist2).sqrt());
        let want = 100.0 / (4.0 * PI) * solid;
        assert_close((acc[k] / n as f64) as f32, want, 5e-3, &format!("target {k}"));
    }
}
