//! The emitted quantities of a scene, scaled for the bake: every emitter is divided by the
//! brightest one while the bake runs, so no threshold inside ever sees an absolute power.

use crate::scene::Scene;
use glam::Vec3;

/// The emitted quantities of a scene: light powers, material emission, the world colour.
pub struct EmitterValues {
    lights: Vec<f32>,
    emission: Vec<Vec3>,
    /// The world's colour and its image's brightest texel (1 without an image).
    world: Option<(Vec3, f32)>,
}

impl EmitterValues {
    pub fn of(scene: &Scene) -> Self {
        Self {
            lights: scene.lights.iter().map(|l| l.power).collect(),
            emission: scene.materials.iter().map(|m| m.emission).collect(),
            world: scene.world.as_ref().map(|w| (w.color, w.image_peak())),
        }
    }

    /// The largest emitted value (in whatever unit each emitter has), 1 when there is none.
    pub fn brightest(&self) -> f32 {
        let m = self
            .lights
            .iter()
            .copied()
            .chain(self.emission.iter().map(|e| e.max_element()))
            .chain(self.world.map(|(c, image)| c.max_element() * image))
            .fold(0.0f32, f32::max);
        if m > 0.0 && m.is_finite() {
            m
        } else {
            1.0
        }
    }

    pub fn scaled(&self, k: f32) -> Self {
        Self { lights: self.lights.iter().map(|p| p * k).collect(), emission: self.emission.iter().map(|e| *e * k).collect(), world: self.world.map(|(c, image)| (c * k, image)) }
    }

    pub fn apply(&self, scene: &mut Scene) {
        scene.lights.iter_mut().zip(&self.lights).for_each(|(l, p)| l.power = *p);
        scene.materials.iter_mut().zip(&self.emission).for_each(|(m, e)| m.emission = *e);
        if let (Some(w), Some((c, _))) = (scene.world.as_mut(), self.world) {
            w.color = c;
        }
    }
}
