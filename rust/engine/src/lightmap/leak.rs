//! The leak guard: a sample point that lies behind or inside nearby geometry (a floor texel
//! whose footprint runs under a wall standing on it) would see the inside of that geometry and
//! bleed darkness — or light from the far side — into the texel. Short probes in the tangent
//! plane, as long as the texel footprint, find such geometry by its back face; the point moves
//! just past it, onto the visible side.

use super::raster::{LightmapLayout, SamplePoint};
use crate::geometry::Frame;
use crate::render_scene::RenderScene;

/// Probe directions in the tangent plane.
const PROBES: usize = 8;

/// Moves the buried sample points of texels whose centre is visible (a texel whose centre is
/// buried lies under the geometry and stays dark); returns how many moved.
pub fn guard(rs: &RenderScene, layout: &mut LightmapLayout) -> usize {
    use rayon::prelude::*;
    let ranges: Vec<(usize, usize)> =
        layout.objects.iter().flat_map(|o| o.texels.iter().map(|t| (t.first as usize, t.count as usize))).collect();
    let mut moved_points: Vec<Option<glam::Vec3>> = layout.samples.par_iter().map(|s| buried_exit(rs, s)).collect();
    for (first, count) in ranges {
        let centre = first + count / 2;
        if moved_points[centre].is_some() {
            for m in &mut moved_points[first..first + count] {
                *m = None;
            }
        }
    }
    let mut moved = 0;
    for (s, m) in layout.samples.iter_mut().zip(moved_points) {
        if let Some(p) = m {
            s.p = p;
            moved += 1;
        }
    }
    moved
}

/// Where a buried point leaves the geometry it is buried in (within half a texel), if it is.
fn buried_exit(rs: &RenderScene, s: &SamplePoint) -> Option<glam::Vec3> {
    let reach = s.texel_world * 0.5;
    if !(reach > 0.0) {
        return None;
    }
    let f = Frame::from_normal(s.ns);
    let origin = s.p + s.ng * s.offset;
    // The probes share their origin: one bundle.
    let dirs: [glam::Vec3; PROBES] = std::array::from_fn(|k| {
        let a = k as f32 / PROBES as f32 * std::f32::consts::TAU;
        f.t * a.cos() + f.b * a.sin()
    });
    let mut hits = [None; PROBES];
    rs.intersect_segments(origin, &dirs, &[reach; PROBES], &mut hits);
    let mut nearest: Option<(f32, glam::Vec3)> = None;
    for (hit, dir) in hits.iter().zip(dirs) {
        if let Some(hit) = hit {
            let ng = rs.tris[hit.prim as usize].ng;
            // A back face: the probe started behind that surface.
            if ng.dot(dir) > 0.0 && nearest.is_none_or(|(t, _)| hit.t < t) {
                nearest = Some((hit.t, dir));
            }
        }
    }
    nearest.map(|(t, dir)| origin + dir * (t + s.offset * 4.0))
}

const _: () = assert!(PROBES <= crate::accel::BUNDLE_LANES, "the probes are traced as one bundle");
