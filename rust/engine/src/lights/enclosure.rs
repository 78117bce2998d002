//! Lights buried in a closed mesh: found by probe rays, reported with the mesh's name.

use super::emitter::EmitterKind;
use super::set::LightSet;
use crate::render_scene::RenderScene;
use crate::scene::Scene;
use glam::Vec3;

/// Directions probed around a light to find out whether it is enclosed.
const ENCLOSURE_PROBES: usize = 64;

/// One warning per point, spot or area light that sits inside a closed mesh: every probe ray
/// from it hits the back face of one and the same mesh, so its light stays inside that mesh
/// (a bulb modelled inside a solid lamp shade, a light left inside a wall).
pub fn enclosure_warnings(lights: &LightSet, scene: &Scene, rs: &RenderScene) -> Vec<String> {
    let mut warnings = Vec::new();
    // The light set's emitters: already in the render scene's frame, lights of no power left out.
    for e in &lights.emitters {
        let (p, facing) = match &e.kind {
            EmitterKind::Point { position, .. } => (*position, None),
            EmitterKind::Spot { position, axis, .. } => (*position, Some(*axis)),
            EmitterKind::Area { center, normal, .. } => (*center, Some(*normal)),
            EmitterKind::Sun { .. } | EmitterKind::Mesh { .. } | EmitterKind::World { .. } => continue,
        };
        let mut enclosing: Option<u32> = None;
        let mut enclosed = true;
        for i in 0..ENCLOSURE_PROBES {
            // A Fibonacci sphere: even, deterministic directions.
            let z = 1.0 - (2.0 * i as f32 + 1.0) / ENCLOSURE_PROBES as f32;
            let phi = i as f32 * 2.399_963;
            let r = (1.0 - z * z).max(0.0).sqrt();
            let mut dir = Vec3::new(r * phi.cos(), r * phi.sin(), z);
            if let Some(f) = facing {
                if dir.dot(f) < 0.0 {
                    dir = -dir;
                }
            }
            let hit = rs.trace(&crate::geometry::Ray::new(p, dir));
            match hit {
                Some(h) if h.backface && enclosing.is_none_or(|m| m == rs.tris[h.prim as usize].mesh) => {
                    enclosing = Some(rs.tris[h.prim as usize].mesh);
                }
                _ => {
                    enclosed = false;
                    break;
                }
            }
        }
        if let (true, Some(m)) = (enclosed, enclosing) {
            warnings.push(format!(
                "light '{}' is inside the closed mesh '{}' (it sees only the inside of its surfaces); its light stays inside",
                e.name, scene.meshes[m as usize].name
            ));
        }
    }
    warnings
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::LightKind;
    use crate::scene::Light;
    use crate::testing::{closed_box, soup_mesh, uv_sphere};

    #[test]
    fn a_light_inside_a_closed_solid_is_warned_about_and_one_in_a_room_is_not() {
        let mut scene = Scene::new("t");
        scene.materials.push(Default::default());
        // The room's faces point inwards (a room); the ball's outwards (a solid).
        scene.meshes.push(soup_mesh("Room", &closed_box(Vec3::splat(-5.0), Vec3::splat(5.0), 2), 0, 16));
        scene.meshes.push(soup_mesh("Ball", &uv_sphere(Vec3::new(2.0, 0.0, 0.0), 0.5, 8, 16, false), 0, 16));
        let light = |name: &str, x: f32| Light { name: name.into(), kind: LightKind::Point { position: Vec3::new(x, 0.0, 0.0), radius: 0.0 }, color: Vec3::ONE, power: 10.0 };
        scene.lights = vec![light("InRoom", -2.0), light("InBall", 2.0)];
        let rs = RenderScene::build(&scene, &Default::default(), &mut Vec::new());
        let w = enclosure_warnings(&LightSet::build(&scene, &rs), &scene, &rs);
        assert_eq!(w.len(), 1, "{w:?}");
        assert!(w[0].contains("'InBall'") && w[0].contains("'Ball'"), "{w:?}");
    }
}
