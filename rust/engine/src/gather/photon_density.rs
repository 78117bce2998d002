//! Indirect light from the density of the global photon map: the `photon_density` method of
//! `draft` and `preview`.
//!
//! The estimate averages the photons of a k-nearest disc which, wherever photons are sparse,
//! spans several texels, so neighbouring texels read nearly the same photons. The estimate is
//! therefore made at every [`LATTICE_STRIDE`]-th texel in x and y first; a texel in between
//! takes the bilinear blend of those of its lattice corners whose disc covers it on the same
//! surface ([`REACH`], [`NORMAL_AGREEMENT`]; renormalised over them, as at a chart's edge some
//! corners lie off the chart), and gets estimates of its own where none does. Where photons are
//! dense (a small disc) or the surface turns, every texel is estimated.

use crate::error::Result;
use crate::lightmap::{LightmapLayout, SamplePoint, Texel};
use crate::photon::estimate::{irradiance_within, Boundary, Estimate};
use crate::photon::{NearestHeap, PhotonMap};
use crate::progress::Progress;
use glam::Vec3;
use rayon::prelude::*;

/// Texels between the lattice texels that are estimated first, in x and in y.
pub const LATTICE_STRIDE: u32 = 2;
/// A corner serves a texel within this fraction of its disc's radius (and within half of that
/// off the corner's plane): the texel then lies inside the disc the corner's own estimate
/// averaged over, which no texel-to-texel detail finer than that disc survives anyway.
pub const REACH: f32 = 1.0;
/// Smallest cosine between a corner's normal and the texel's.
pub const NORMAL_AGREEMENT: f32 = 0.9;

/// Texels handled between progress reports.
const CHUNK: usize = 8192;

/// How the texels were filled.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct DensityStats {
    /// Texels with density estimates of their own (the lattice and the texels it cannot serve).
    pub estimated_texels: usize,
    /// Texels blended from their lattice corners.
    pub interpolated_texels: usize,
}

/// Estimates at each of a texel's points (sealed points get none: no light reaches them).
fn estimate_points(map: &PhotonMap, points: &[SamplePoint], est: &Estimate, boundary: &(dyn Boundary + Sync), heap: &mut NearestHeap) -> (Vec<Vec3>, f32) {
    let centre = points.len() / 2;
    let mut radius = 0.0;
    let values = points
        .iter()
        .enumerate()
        .map(|(i, s)| {
            if s.sealed {
                return Vec3::ZERO;
            }
            let (e, r) = irradiance_within(map, s.p, s.ns, est, heap, boundary);
            if i == centre {
                radius = r;
            }
            e
        })
        .collect();
    (values, radius)
}

/// A texel off the lattice: blended from its corners, or estimated at each of its points.
enum Filled {
    Blended(Vec3),
    Estimated(Vec<Vec3>),
}

fn points<'a>(layout: &'a LightmapLayout, t: &Texel) -> &'a [SamplePoint] {
    &layout.samples[t.first as usize..(t.first + t.count) as usize]
}

/// Whether a texel is one of the lattice's, estimated first.
fn on_lattice(t: &Texel) -> bool {
    t.x % LATTICE_STRIDE == 0 && t.y % LATTICE_STRIDE == 0
}

/// The texels of `chunk` that `which` picks and that its `flags` (one per texel, if any) want.
fn picked<'t>(chunk: &'t [Texel], flags: Option<&'t [bool]>, which: fn(&Texel) -> bool) -> impl ParallelIterator<Item = &'t Texel> + 't {
    chunk.par_iter().enumerate().filter(move |&(i, t)| which(t) && flags.is_none_or(|f| f[i])).map(|(_, t)| t)
}

/// Irradiance (W/m²) at every sample point of `layout`, from the density of `map`'s photons
/// of the kinds `est` counts, reported to `progress` as `phase`. With `wanted` (a flag per
/// texel, the objects' texels in order), only the flagged texels are filled; the rest read 0.
pub fn indirect_density(
    map: &PhotonMap,
    layout: &LightmapLayout,
    est: &Estimate,
    boundary: &(dyn Boundary + Sync),
    wanted: Option<&[bool]>,
    phase: &str,
    progress: &Progress,
) -> Result<(Vec<Vec3>, DensityStats)> {
    let mut out = vec![Vec3::ZERO; layout.samples.len()];
    let mut stats = DensityStats::default();
    let all = layout.objects.iter().map(|o| o.texels.len()).sum::<usize>();
    let total = wanted.map_or(all, |w| w.iter().filter(|&&x| x).count()).max(1);
    let mut done = 0usize;
    let s = LATTICE_STRIDE;
    let mut first_texel = 0usize;
    for o in &layout.objects {
        // This object's flags: its texels' place in `wanted`.
        let flags = wanted.map(|w| &w[first_texel..first_texel + o.texels.len()]);
        first_texel += o.texels.len();
        let n = o.resolution;
        let key = |t: &Texel| t.y as u64 * n as u64 + t.x as u64;
        debug_assert!(o.texels.windows(2).all(|w| key(&w[0]) < key(&w[1])), "texels are in row-major order");
        // Disc radius of each lattice texel that can serve its neighbours (0: none, or one
        // with sealed points, whose mean is not the surface's light).
        let gw = ((n - 1) / s + 1) as usize;
        let mut reach = vec![0.0f32; gw * gw];
        // Each chunk's own flags.
        let chunk_flags = |c: usize| flags.map(|f| &f[c * CHUNK..]);
        for (c, chunk) in o.texels.chunks(CHUNK).enumerate() {
            let res: Vec<(&Texel, (Vec<Vec3>, f32))> = picked(chunk, chunk_flags(c), on_lattice)
                .map_init(NearestHeap::new, |heap, t| (t, estimate_points(map, points(layout, t), est, boundary, heap)))
                .collect();
            for (t, (values, r)) in &res {
                out[t.first as usize..(t.first + t.count) as usize].copy_from_slice(values);
                if !points(layout, t).iter().any(|p| p.sealed) {
                    reach[(t.y / s) as usize * gw + (t.x / s) as usize] = r * REACH;
                }
            }
            stats.estimated_texels += res.len();
            done += res.len();
            progress.update(phase, done as f32 / total as f32)?;
        }

        // The blend of the texel's corners that can serve it (renormalised over those: at a
        // chart's edge some lie off the chart), or `None` when none can.
        let blend = |t: &Texel, out: &[Vec3]| -> Option<Vec3> {
            let pts = points(layout, t);
            if pts.iter().any(|p| p.sealed) {
                return None;
            }
            let here = &pts[pts.len() / 2];
            let (x0, y0) = (t.x - t.x % s, t.y - t.y % s);
            let (fx, fy) = ((t.x % s) as f32 / s as f32, (t.y % s) as f32 / s as f32);
            let (mut sum, mut weight) = (Vec3::ZERO, 0.0f32);
            for (cx, cy, w) in [(x0, y0, (1.0 - fx) * (1.0 - fy)), (x0 + s, y0, fx * (1.0 - fy)), (x0, y0 + s, (1.0 - fx) * fy), (x0 + s, y0 + s, fx * fy)] {
                if w == 0.0 || cx >= n || cy >= n {
                    continue;
                }
                let r = reach[(cy / s) as usize * gw + (cx / s) as usize];
                if !(r > 0.0) {
                    continue;
                }
                let Some(ci) = o.texel_at(cx, cy) else { continue };
                let c = &o.texels[ci];
                let cpts = points(layout, c);
                let centre = &cpts[cpts.len() / 2];
                let d = here.p - centre.p;
                if centre.ns.dot(here.ns) < NORMAL_AGREEMENT || d.length_squared() > r * r || d.dot(centre.ns).abs() > 0.5 * r {
                    continue;
                }
                let values = &out[c.first as usize..(c.first + c.count) as usize];
                sum += values.iter().copied().sum::<Vec3>() / values.len() as f32 * w;
                weight += w;
            }
            (weight > 0.0).then(|| sum / weight)
        };
        for (c, chunk) in o.texels.chunks(CHUNK).enumerate() {
            let res: Vec<(&Texel, Filled)> = picked(chunk, chunk_flags(c), |t| !on_lattice(t))
                .map_init(NearestHeap::new, |heap, t| match blend(t, &out) {
                    Some(e) => (t, Filled::Blended(e)),
                    None => (t, Filled::Estimated(estimate_points(map, points(layout, t), est, boundary, heap).0)),
                })
                .collect();
            done += res.len();
            for (t, r) in res {
                let dst = &mut out[t.first as usize..(t.first + t.count) as usize];
                match r {
                    Filled::Blended(e) => {
                        dst.fill(e);
                        stats.interpolated_texels += 1;
                    }
                    Filled::Estimated(values) => {
                        dst.copy_from_slice(&values);
                        stats.estimated_texels += 1;
                    }
                }
            }
            progress.update(phase, done as f32 / total as f32)?;
        }
    }
    Ok((out, stats))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::photon::estimate::{irradiance, KindMask};
    use crate::photon::{PathKind, Photon};
    use crate::render_scene::RenderScene;
    use crate::sampling::Rng;
    use crate::scene::Material;
    use crate::testing::soup_scene;
    use glam::Vec2;

    /// A floor (facing +y) and a wall (facing +z) meeting at a crease, unwrapped into one
    /// continuous chart across it, and a photon map whose irradiance is 1 W/m² on the floor
    /// and 30 W/m² on the wall: a blend across the crease would be far off.
    fn folded_plane() -> (LightmapLayout, PhotonMap) {
        let (a, b, c, d) = (Vec3::new(0.0, 0.0, 1.0), Vec3::new(1.0, 0.0, 1.0), Vec3::new(1.0, 0.0, 0.0), Vec3::ZERO);
        let (e, f) = (Vec3::new(1.0, 1.0, 0.0), Vec3::new(0.0, 1.0, 0.0));
        let tris = [[a, b, c], [a, c, d], [d, c, e], [d, e, f]];
        let mut scene = soup_scene("Fold", &tris, Material::default(), 48);
        let uv = |p: Vec3| Vec2::new(0.05 + 0.9 * p.x, 0.5 + 0.45 * p.z - 0.45 * p.y);
        scene.meshes[0].lightmap_uvs = Some(scene.meshes[0].positions.iter().map(|p| uv(*p)).collect());
        scene.validate().unwrap();
        let rs = RenderScene::build(&scene, &Default::default(), &mut vec![]);
        let layout = crate::lightmap::raster::rasterize(&scene, &rs, &crate::lightmap::maps::MapPlan::own_maps(&scene), 1, &Progress::none(), &mut vec![]).unwrap();
        // A jittered 40 × 40 grid of photons on each face.
        let mut rng = Rng::new(11, 11);
        let mut photons = Vec::new();
        for (face, power) in [(0usize, 1.0f32), (1, 30.0)] {
            for i in 0..40 {
                for j in 0..40 {
                    let (s, t) = ((i as f32 + rng.next_f32()) / 40.0, (j as f32 + rng.next_f32()) / 40.0);
                    let (p, normal) = if face == 0 { (Vec3::new(s, 0.0, t), Vec3::Y) } else { (Vec3::new(s, t, 0.0), Vec3::Z) };
                    photons.push(Photon::new(p, Vec3::splat(power / 1600.0), normal, PathKind::Indirect, 0));
                }
            }
        }
        (layout, PhotonMap::build(photons))
    }

    #[test]
    fn the_lattice_matches_estimates_and_never_blends_across_a_crease() {
        let (layout, map) = folded_plane();
        let est = Estimate { k: 40, max_dist: 0.5, kinds: KindMask::INDIRECT, cone_filter: false };
        let (got, stats) = indirect_density(&map, &layout, &est, &crate::photon::estimate::Unbounded, None, "indirect", &Progress::none()).unwrap();
        let texels = &layout.objects[0].texels;
        assert_eq!(stats.estimated_texels + stats.interpolated_texels, texels.len());
        assert!(stats.interpolated_texels * 2 > texels.len(), "{stats:?}: the lattice serves most texels here");
        let mut heap = NearestHeap::new();
        let (mut err_ours, mut err_every_point, mut interior) = (0.0f32, 0.0f32, 0usize);
        for t in texels {
            for i in t.first as usize..(t.first + t.count) as usize {
                let s = &layout.samples[i];
                let want = irradiance(&map, s.p, s.ns, &est, &mut heap).x;
                if t.x % LATTICE_STRIDE == 0 && t.y % LATTICE_STRIDE == 0 {
                    assert_eq!(got[i].x, want, "a lattice texel is the estimate itself");
                }
                // The floor gets 1 W/m², the wall 30: a corner from across the crease shows on
                // either side (on the wall, estimates by the crease are >= 19, a blend with a
                // floor corner <= 15).
                let floor = s.ns.y > 0.5;
                if floor {
                    assert!(got[i].x < 2.0, "floor texel {} {} at {:?} took wall light: {}", t.x, t.y, s.p, got[i].x);
                } else if s.p.x > 0.15 && s.p.x < 0.85 && s.p.y < 0.15 {
                    assert!(got[i].x > 17.0, "wall texel {} {} at {:?} took floor light: {}", t.x, t.y, s.p, got[i].x);
                }
                // Away from the edges, where the irradiance is exactly known.
                let (u, v) = if floor { (s.p.x, s.p.z) } else { (s.p.x, s.p.y) };
                if u.min(1.0 - u).min(v).min(1.0 - v) > 0.15 {
                    let truth = if floor { 1.0 } else { 30.0 };
                    err_ours += (got[i].x / truth - 1.0).abs();
                    err_every_point += (want / truth - 1.0).abs();
                    interior += 1;
                }
            }
        }
        // Blending neighbours whose discs overlap is no less accurate than estimating each.
        let (ours, every_point) = (err_ours / interior as f32, err_every_point / interior as f32);
        assert!(ours <= every_point * 1.05, "mean error {ours} with the lattice, {every_point} estimating every point");
    }

    #[test]
    fn dense_photons_leave_less_to_blend() {
        // A disc of about a texel serves few neighbours (those at the mesh's edges, where the
        // disc grows).
        let (layout, map) = folded_plane();
        let count = |k| {
            let est = Estimate { k, max_dist: 0.5, kinds: KindMask::INDIRECT, cone_filter: false };
            indirect_density(&map, &layout, &est, &crate::photon::estimate::Unbounded, None, "indirect", &Progress::none()).unwrap().1.interpolated_texels
        };
        let (small, large) = (count(2), count(40));
        assert!(small * 4 < large, "{small} blended texels with k = 2, {large} with k = 40");
    }
}
