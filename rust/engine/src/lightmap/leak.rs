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
    // Each texel's points are a range of the samples, the ranges in order.
    let ranges: Vec<(usize, usize)> =
        layout.objects.iter().flat_map(|o| o.texels.iter().map(|t| (t.first as usize, t.count as usize))).collect();
    let mut texels: Vec<&mut [SamplePoint]> = Vec::with_capacity(ranges.len());
    let (mut rest, mut start) = (&mut layout.samples[..], 0);
    for (first, count) in ranges {
        let (texel, tail) = std::mem::take(&mut rest)[first - start..].split_at_mut(count);
        texels.push(texel);
        (rest, start) = (tail, first + count);
    }
    texels.into_par_iter().map(|points| guard_texel(rs, points)).sum()
}

/// Moves one texel's buried sample points, unless its centre point is buried too; returns how
/// many moved.
pub fn guard_texel(rs: &RenderScene, points: &mut [SamplePoint]) -> usize {
    let Some(centre) = points.get(points.len() / 2) else { return 0 };
    if buried_exit(rs, centre).is_some() {
        return 0;
    }
    let mut moved = 0;
    for s in points.iter_mut() {
        if let Some(p) = buried_exit(rs, s) {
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
