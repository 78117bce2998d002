//! Which triangles of a mesh light to sample from a texel. By area alone, a glowing ball near a
//! wall wastes half its samples on its far side, which the near side hides, and spreads the rest
//! evenly over triangles whose light differs by their angle and distance: the texels near it
//! are noisy. Here each triangle is weighted by roughly what it sends to the texel, and those
//! that cannot reach any point of it get nothing: triangles below its horizon, and the hidden
//! side of a closed emitter (a texel outside a closed mesh sees only the outer faces of its
//! triangles, one inside only the inner ones). Every other triangle keeps a floor on its weight,
//! so the estimate stays unbiased wherever the rough guess is wrong.

use crate::render_scene::RenderScene;
use glam::Vec3;
use std::collections::HashMap;
use std::f32::consts::PI;

/// Mesh lights with more triangles than this are sampled by area: the table costs a pass over
/// the triangles for every texel.
pub const MAX_IMPORTANCE_TRIANGLES: usize = 2048;

/// Share of a triangle's weight that does not depend on the guess of its cosines.
const WEIGHT_FLOOR: f32 = 0.1;

/// The winding normal (not normalised: twice the area) of a triangle.
fn winding_normal(v: &[Vec3; 3]) -> Vec3 {
    (v[1] - v[0]).cross(v[2] - v[0])
}

/// +1 when the emissive triangles form a closed surface wound outwards, -1 when wound inwards,
/// 0 when they are open or not wound consistently (then no side is hidden). Vertices are matched
/// by position, so a mesh split at UV seams still counts as closed.
pub fn closed_orientation(rs: &RenderScene, tris: &[u32]) -> f32 {
    if tris.len() < 4 {
        return 0.0;
    }
    // + 0.0 makes -0.0 and 0.0 one key.
    let key = |v: Vec3| ((v.x + 0.0).to_bits(), (v.y + 0.0).to_bits(), (v.z + 0.0).to_bits());
    // Each directed edge once, and its reverse once: a closed, consistently wound surface.
    let mut directed: HashMap<((u32, u32, u32), (u32, u32, u32)), u32> = HashMap::with_capacity(tris.len() * 3);
    let mut volume = 0.0f64;
    for &t in tris {
        let v = rs.tree.triangle(t);
        for k in 0..3 {
            *directed.entry((key(v[k]), key(v[(k + 1) % 3]))).or_insert(0) += 1;
        }
        volume += v[0].as_dvec3().dot(v[1].as_dvec3().cross(v[2].as_dvec3()));
    }
    let closed = directed.iter().all(|(&(a, b), &n)| n == 1 && directed.get(&(b, a)) == Some(&1));
    if !closed || volume == 0.0 {
        return 0.0;
    }
    volume.signum() as f32
}

/// Fills `cdf` with the prefix sum of the triangles' weights for sampling them from the points
/// within `margin` metres of `p` (normal `n`); returns the total, 0 when nothing can reach them.
/// With `horizon`, triangles below the tangent plane of `n` (by more than `margin`) get no
/// weight: only for points that share the normal `n`. Whether `p` is inside a closed emitter
/// is decided at `p`: a texel cut by the emitter's surface is not modelled.
#[allow(clippy::too_many_arguments)]
pub fn importance_cdf(rs: &RenderScene, tris: &[u32], orientation: f32, p: Vec3, n: Vec3, margin: f32, horizon: bool, cdf: &mut Vec<f32>) -> f32 {
    cdf.clear();
    // Inside a closed emitter the winding number is ±1, outside 0.
    let inside = orientation != 0.0 && {
        let omega: f32 = tris.iter().map(|&t| signed_solid_angle(p, rs.tree.triangle(t))).sum();
        (omega / (4.0 * PI)).abs() > 0.5
    };
    let mut acc = 0.0f32;
    for &t in tris {
        let v = rs.tree.triangle(t);
        let above = !horizon || v.iter().any(|&q| (q - p).dot(n) > -margin);
        let wn = winding_normal(v);
        let len = wn.length();
        let mut w = 0.0;
        if above && len > 0.0 {
            let nt = wn / len;
            // Signed distance of p in front of the outer face; a closed emitter shows a point
            // outside it only the outer faces, and one inside only the inner faces.
            let front = orientation * nt.dot(p - v[0]);
            let hidden = orientation != 0.0 && if inside { front > margin } else { front < -margin };
            if !hidden {
                let c = (v[0] + v[1] + v[2]) / 3.0;
                let radius = v.iter().map(|&q| (q - c).length()).fold(0.0f32, f32::max);
                let to_p = p - c;
                let dist = to_p.length();
                let near = (dist - radius).max(0.5 * radius).max(1e-12);
                let (cos_l, cos_r) = if dist > 0.0 { (nt.dot(to_p / dist).abs(), (-to_p / dist).dot(n).max(0.0)) } else { (1.0, 1.0) };
                let guess = (WEIGHT_FLOOR + (1.0 - WEIGHT_FLOOR) * cos_l) * (WEIGHT_FLOOR + (1.0 - WEIGHT_FLOOR) * cos_r);
                w = rs.tris[t as usize].area * guess / (near * near);
            }
        }
        acc += w;
        cdf.push(acc);
    }
    acc
}

/// Solid angle of a triangle seen from `p`, signed by its winding (Van Oosterom & Strackee):
/// positive when `p` is behind it.
fn signed_solid_angle(p: Vec3, v: &[Vec3; 3]) -> f32 {
    let (a, b, c) = (v[0] - p, v[1] - p, v[2] - p);
    let (la, lb, lc) = (a.length(), b.length(), c.length());
    let num = a.dot(b.cross(c));
    let den = la * lb * lc + a.dot(b) * lc + a.dot(c) * lb + b.dot(c) * la;
    2.0 * num.atan2(den)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::soup_scene;

    /// A unit sphere from an octahedron split `levels` times, wound outwards (or inwards), its
    /// shared vertices bit for bit equal.
    fn octasphere(levels: usize, inward: bool) -> Vec<[Vec3; 3]> {
        let (x, y, z) = (Vec3::X, Vec3::Y, Vec3::Z);
        let mut tris = vec![[x, y, z], [y, -x, z], [-x, -y, z], [-y, x, z], [y, x, -z], [-x, y, -z], [-y, -x, -z], [x, -y, -z]];
        for _ in 0..levels {
            tris = tris
                .iter()
                .flat_map(|&[a, b, c]| {
                    let (ab, bc, ca) = ((a + b).normalize(), (b + c).normalize(), (c + a).normalize());
                    [[a, ab, ca], [ab, b, bc], [ca, bc, c], [ab, bc, ca]]
                })
                .collect();
        }
        if inward {
            tris.iter_mut().for_each(|t| t.swap(1, 2));
        }
        tris
    }

    fn scene_of(tris: &[[Vec3; 3]]) -> RenderScene {
        let scene = soup_scene("Glow", tris, Default::default(), 8);
        RenderScene::build(&scene, &Default::default(), &mut Vec::new())
    }

    #[test]
    fn a_sphere_is_closed_and_a_quad_is_not() {
        let outward = octasphere(3, false);
        let inward = octasphere(3, true);
        let all = |rs: &RenderScene| (0..rs.tris.len() as u32).collect::<Vec<_>>();
        let rs = scene_of(&outward);
        assert_eq!(closed_orientation(&rs, &all(&rs)), 1.0);
        let rs = scene_of(&inward);
        assert_eq!(closed_orientation(&rs, &all(&rs)), -1.0);
        // Half a sphere is open.
        let half: Vec<_> = outward.iter().filter(|t| t.iter().all(|v| v.z >= -1e-6)).copied().collect();
        let rs = scene_of(&half);
        assert_eq!(closed_orientation(&rs, &all(&rs)), 0.0);
    }

    #[test]
    fn the_far_side_of_a_closed_emitter_gets_no_weight_and_the_near_side_all() {
        let sphere = octasphere(3, false);
        let rs = scene_of(&sphere);
        let tris: Vec<u32> = (0..rs.tris.len() as u32).collect();
        let o = closed_orientation(&rs, &tris);
        let mut cdf = Vec::new();
        // A wall point at x = 3 facing the sphere.
        let total = importance_cdf(&rs, &tris, o, Vec3::new(3.0, 0.0, 0.0), -Vec3::X, 0.01, true, &mut cdf);
        assert!(total > 0.0);
        let weight = |i: usize| cdf[i] - if i == 0 { 0.0 } else { cdf[i - 1] };
        for (i, t) in sphere.iter().enumerate() {
            let c = (t[0] + t[1] + t[2]) / 3.0;
            if c.x < -0.2 {
                assert_eq!(weight(i), 0.0, "triangle {i} at {c} is hidden behind the near side");
            }
            if c.x > 0.5 {
                assert!(weight(i) > 0.0, "triangle {i} at {c} faces the point");
            }
        }
        // From inside, only inner faces: every triangle whose inside faces the point.
        let total_inside = importance_cdf(&rs, &tris, o, Vec3::new(0.2, 0.0, 0.0), Vec3::X, 0.01, true, &mut cdf);
        assert!(total_inside > 0.0);
        // An open emitter hides nothing above the horizon.
        let total_open = importance_cdf(&rs, &tris, 0.0, Vec3::new(3.0, 0.0, 0.0), -Vec3::X, 0.01, true, &mut cdf);
        assert!((1..cdf.len()).filter(|&i| cdf[i] > cdf[i - 1]).count() > sphere.len() / 2 + 4, "{total_open}");
    }

    /// A glowing ball (radiance 3) and the light set made from it.
    fn glow_ball(tris: &[[Vec3; 3]]) -> (RenderScene, crate::lights::LightSet) {
        let glow = crate::scene::Material { name: "glow".into(), base_color: Vec3::ZERO, emission: Vec3::splat(3.0), ..Default::default() };
        let scene = soup_scene("Glow", tris, glow, 8);
        let rs = RenderScene::build(&scene, &Default::default(), &mut Vec::new());
        let ls = crate::lights::LightSet::build(&scene, &rs);
        (rs, ls)
    }

    #[test]
    fn importance_samples_integrate_to_the_light_that_reaches_the_point() {
        let sphere = octasphere(3, false);
        let half: Vec<_> = sphere.iter().filter(|t| t.iter().all(|v| v.z >= -1e-6)).copied().collect();
        for (tris, closed) in [(sphere, true), (half, false)] {
            let (rs, ls) = glow_ball(&tris);
            let e = &ls.emitters[0];
            let crate::lights::EmitterKind::Mesh { tris: ids, orientation, .. } = &e.kind else { panic!("a mesh light") };
            assert_eq!(*orientation != 0.0, closed);
            // A wall point 1.5 m from the centre, tilted so part of the ball is below its horizon.
            let (p, n) = (Vec3::new(1.5, 0.3, 0.2), Vec3::new(-1.0, 0.4, 0.1).normalize());
            let mut cdf = Vec::new();
            importance_cdf(&rs, ids, *orientation, p, n, 1e-3, true, &mut cdf);
            // Truth: Lambert's formula over the faces the point sees (all of them, two-sided, when
            // open; the outer faces that face it when closed; a closed ball hides the rest).
            let want: f32 = ids
                .iter()
                .map(|&t| rs.tree.triangle(t))
                .filter(|v| !closed || winding_normal(v).dot(p - v[0]) > 0.0)
                .map(|v| crate::lights::polygon_irradiance(p, n, v, Vec3::splat(3.0)).x)
                .sum();
            let mut rng = crate::sampling::Rng::new(3, 4);
            let samples = 400_000;
            let got: f64 = (0..samples).filter_map(|_| e.sample_mesh_by(&rs, p, n, rng.next_2d(), &cdf)).map(|s| s.irradiance.x as f64).sum::<f64>() / samples as f64;
            assert!(((got as f32 - want) / want).abs() < 0.01, "closed {closed}: got {got}, want {want}");
        }
    }

    #[test]
    fn chi2_triangles_are_picked_by_their_importance() {
        let (rs, ls) = glow_ball(&octasphere(1, false));
        let e = &ls.emitters[0];
        let crate::lights::EmitterKind::Mesh { tris: ids, orientation, .. } = &e.kind else { panic!("a mesh light") };
        let (p, n) = (Vec3::new(0.0, 0.0, 2.0), -Vec3::Z);
        let mut cdf = Vec::new();
        let total = importance_cdf(&rs, ids, *orientation, p, n, 1e-3, true, &mut cdf) as f64;
        let k = ids.len();
        let weight = |i: usize| (cdf[i] - if i == 0 { 0.0 } else { cdf[i - 1] }) as f64;
        // Which triangle a sample lands on, from where it points (every sample is on the ball).
        let which = |s: &crate::lights::LightSample| {
            let q = s.target.unwrap();
            ids.iter().position(|&t| {
                let v = rs.tree.triangle(t);
                let nt = winding_normal(v);
                (0..3).all(|j| (v[(j + 1) % 3] - v[j]).cross(q - v[j]).dot(nt) >= -1e-6)
            })
        };
        crate::chi2::chi2_test(
            "mesh importance",
            |r| e.sample_mesh_by(&rs, p, n, r.next_2d(), &cdf).as_ref().and_then(which).map(|i| glam::Vec2::new((i as f32 + 0.5) / k as f32, r.next_f32())),
            |uv| weight(((uv.x * k as f32) as usize).min(k - 1)) / total * k as f64,
            200_000,
            (k, 1),
        )
        .unwrap();
    }
}
