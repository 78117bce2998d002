//! The leak guard: a sample point that lies behind or inside nearby geometry (a floor texel
//! whose footprint runs under a wall standing on it) would see the inside of that geometry and
//! bleed darkness — or light from the far side — into the texel. Short probes in the tangent
//! plane, as long as the texel footprint, find such geometry by its back face; the point moves
//! just past it, onto the visible side.

use super::raster::SamplePoint;
use crate::geometry::{Frame, Ray};
use crate::render_scene::RenderScene;

/// Probe directions in the tangent plane.
const PROBES: usize = 8;

/// Moves buried sample points; returns how many moved.
pub fn guard(rs: &RenderScene, samples: &mut [SamplePoint]) -> usize {
    use rayon::prelude::*;
    samples
        .par_iter_mut()
        .map(|s| {
            let reach = s.texel_world * 0.5;
            if !(reach > 0.0) {
                return 0;
            }
            let f = Frame::from_normal(s.ns);
            let origin = s.p + s.ng * s.offset;
            let mut nearest: Option<(f32, glam::Vec3)> = None;
            for k in 0..PROBES {
                let a = k as f32 / PROBES as f32 * std::f32::consts::TAU;
                let dir = f.t * a.cos() + f.b * a.sin();
                let ray = Ray::segment(origin, dir, reach);
                if let Some(hit) = rs.tree.intersect(&ray) {
                    let ng = rs.tris[hit.prim as usize].ng;
                    // A back face: the probe started behind that surface.
                    if ng.dot(dir) > 0.0 && nearest.is_none_or(|(t, _)| hit.t < t) {
                        nearest = Some((hit.t, dir));
                    }
                }
            }
            match nearest {
                Some((t, dir)) => {
                    s.p = origin + dir * (t + s.offset * 4.0);
                    1
                }
                None => 0,
            }
        })
        .sum()
}
