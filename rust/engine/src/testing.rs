//! Procedural geometry for tests and benchmarks (not part of a bake).

use crate::sampling::Rng;
use glam::Vec3;
use std::f32::consts::{PI, TAU};

/// A closed lumpy blob: a UV sphere with `2·rings·segments` triangles whose radius is modulated
/// by a few seeded sine waves, so that its triangles vary in size and orientation as a scanned
/// model's do.
pub fn lumpy_sphere(center: Vec3, radius: f32, rings: usize, segments: usize, seed: u64) -> Vec<[Vec3; 3]> {
    let mut rng = Rng::new(seed, 0);
    let waves: Vec<(f32, f32, f32, f32)> =
        (0..4).map(|_| (1.0 + 6.0 * rng.next_f32(), 1.0 + 6.0 * rng.next_f32(), TAU * rng.next_f32(), 0.05 + 0.1 * rng.next_f32())).collect();
    let point = |i: usize, j: usize| {
        let theta = PI * i as f32 / rings as f32;
        let phi = TAU * (j % segments) as f32 / segments as f32;
        let mut r = 1.0;
        for &(a, b, p, amp) in &waves {
            r += amp * (a * theta + p).sin() * (b * phi).cos();
        }
        center + Vec3::new(theta.sin() * phi.cos(), theta.cos(), theta.sin() * phi.sin()) * radius * r
    };
    let mut out = Vec::with_capacity(2 * rings * segments);
    for i in 0..rings {
        for j in 0..segments {
            let (a, b, c, d) = (point(i, j), point(i + 1, j), point(i + 1, j + 1), point(i, j + 1));
            if i > 0 {
                out.push([a, b, d]);
            }
            if i + 1 < rings {
                out.push([b, c, d]);
            }
        }
    }
    out
}

/// A closed UV sphere of `2·rings·segments` triangles, wound so that its normals point
/// inwards when `inward`.
pub fn uv_sphere(center: Vec3, radius: f32, rings: usize, segments: usize, inward: bool) -> Vec<[Vec3; 3]> {
    let point = |i: usize, j: usize| {
        let theta = PI * i as f32 / rings as f32;
        let phi = TAU * (j % segments) as f32 / segments as f32;
        center + Vec3::new(theta.sin() * phi.cos(), theta.cos(), theta.sin() * phi.sin()) * radius
    };
    let mut out = Vec::with_capacity(2 * rings * segments);
    for i in 0..rings {
        for j in 0..segments {
            let (a, b, c, d) = (point(i, j), point(i + 1, j), point(i + 1, j + 1), point(i, j + 1));
            let mut push = |t: [Vec3; 3]| out.push(if inward { [t[0], t[2], t[1]] } else { t });
            if i > 0 {
                push([a, d, b]);
            }
            if i + 1 < rings {
                push([b, d, c]);
            }
        }
    }
    out
}

/// A scene of one mesh from a triangle soup, with one material; positions are per corner.
pub fn soup_scene(name: &str, tris: &[[Vec3; 3]], material: crate::scene::Material, resolution: u32) -> crate::scene::Scene {
    let mut s = crate::scene::Scene::new(name);
    s.materials.push(material);
    s.meshes.push(soup_mesh(name, tris, 0, resolution));
    s
}

/// A mesh from a triangle soup (three vertices per triangle), flat normals, all `material`.
pub fn soup_mesh(name: &str, tris: &[[Vec3; 3]], material: u32, resolution: u32) -> crate::scene::Mesh {
    let positions: Vec<Vec3> = tris.iter().flat_map(|t| t.iter().copied()).collect();
    let indices: Vec<[u32; 3]> = (0..tris.len() as u32).map(|i| [3 * i, 3 * i + 1, 3 * i + 2]).collect();
    crate::scene::Mesh {
        name: name.into(),
        positions,
        material_indices: vec![material; indices.len()],
        indices,
        resolution,
        bake: true,
        ..Default::default()
    }
}

/// An axis-aligned closed box with inward-facing triangles, each face split into `k × k` quads.
pub fn closed_box(min: Vec3, max: Vec3, k: usize) -> Vec<[Vec3; 3]> {
    let mut out = Vec::new();
    for axis in 0..3 {
        for side in [0usize, 1] {
            let (a, b) = ((axis + 1) % 3, (axis + 2) % 3);
            for i in 0..k {
                for j in 0..k {
                    let corner = |di: usize, dj: usize| {
                        let mut p = Vec3::ZERO;
                        p[axis] = if side == 0 { min[axis] } else { max[axis] };
                        p[a] = min[a] + (max[a] - min[a]) * (i + di) as f32 / k as f32;
                        p[b] = min[b] + (max[b] - min[b]) * (j + dj) as f32 / k as f32;
                        p
                    };
                    if side == 0 {
                        out.push([corner(0, 0), corner(1, 0), corner(1, 1)]);
                        out.push([corner(0, 0), corner(1, 1), corner(0, 1)]);
                    } else {
                        out.push([corner(0, 0), corner(1, 1), corner(1, 0)]);
                        out.push([corner(0, 0), corner(0, 1), corner(1, 1)]);
                    }
                }
            }
        }
    }
    out
}

/// A closed 8 × 4 × 6 m room holding `blobs` lumpy spheres: about `triangles` triangles in all.
pub fn furnished_room(triangles: usize, blobs: usize, seed: u64) -> Vec<[Vec3; 3]> {
    let (min, max) = (Vec3::new(-4.0, 0.0, -3.0), Vec3::new(4.0, 4.0, 3.0));
    let mut tris = closed_box(min, max, 8);
    let per_blob = (triangles.saturating_sub(tris.len()) / blobs.max(1)).max(8);
    let rings = ((per_blob as f32 / 4.0).sqrt() as usize).max(2);
    let segments = (per_blob / (2 * rings)).max(3);
    let mut rng = Rng::new(seed, 1);
    for b in 0..blobs {
        let c = Vec3::new(-3.0 + 6.0 * rng.next_f32(), 0.8 + 2.4 * rng.next_f32(), -2.0 + 4.0 * rng.next_f32());
        tris.extend(lumpy_sphere(c, 0.4 + 0.4 * rng.next_f32(), rings, segments, seed + b as u64));
    }
    tris
}

/// Incoherent rays: origins uniform in `[min, max]`, directions uniform on the sphere.
pub fn random_rays(min: Vec3, max: Vec3, n: usize, seed: u64) -> Vec<(Vec3, Vec3)> {
    let mut rng = Rng::new(seed, 2);
    (0..n)
        .map(|_| {
            let o = min + (max - min) * Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32());
            (o, crate::sampling::uniform_sphere(rng.next_2d()))
        })
        .collect()
}

/// A horizontal quad at height `y` from x = `x0` to `x1` (z from −4 to 4), facing up, of
/// material 0, baked at 8 × 8.
pub fn horizontal_quad(name: &str, y: f32, x0: f32, x1: f32) -> crate::scene::Mesh {
    crate::scene::Mesh {
        name: name.into(),
        positions: vec![Vec3::new(x0, y, -4.0), Vec3::new(x1, y, -4.0), Vec3::new(x1, y, 4.0), Vec3::new(x0, y, 4.0)],
        indices: vec![[0, 2, 1], [0, 3, 2]],
        material_indices: vec![0, 0],
        resolution: 8,
        bake: true,
        ..Default::default()
    }
}
