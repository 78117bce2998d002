//! The denoiser: an edge-avoiding filter of the indirect light over the surface, guided by each
//! texel's position, normal and piece of surface. Direct light, exact at every texel and sharp
//! at every shadow edge, is left alone; the indirect light of the density presets carries the
//! photon map's low-frequency noise (blotches about one density-estimate disc wide), which a
//! filter as wide as that disc averages away.
//!
//! A texel takes the weighted mean of the texels of the same object within `radius` (in the
//! world, not in the image) on the same smooth piece of surface ([`seams::smooth_pieces`]):
//! texels of charts that merely lie side by side in the image, or meet at a hard edge or at a
//! seam left unstitched, never mix. The weights fall off with distance (a Gaussian), with the
//! angle between the normals and with the distance off the texel's tangent plane. The albedo
//! is no guide here: the texel value is irradiance (Cycles' Diffuse bake with Color off), in
//! which the albedo's edges do not appear.

use super::seams;
use super::LightmapLayout;
use crate::render_scene::RenderScene;
use crate::scene::Scene;
use glam::{IVec3, Vec3};
use rayon::prelude::*;
use std::collections::HashMap;

/// What the filter weighs its neighbours by.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DenoiseParams {
    /// Reach of the filter, metres: texels farther apart never mix.
    pub radius: f32,
    /// Exponent of the normals' cosine in the weight.
    pub normal_power: i32,
    /// Width of the weight across the tangent plane, as a share of `radius`.
    pub plane_share: f32,
    /// Whether smooth seams join pieces (they are stitched, so their sides agree).
    pub across_seams: bool,
}

/// Reach of the filter in mean-density disc radii. The blotches of a density estimate are
/// about one disc across, so the filter's Gaussian (σ = half its reach) is one disc diameter
/// wide: it averages a handful of independent discs. On hdr_court's draft (with the broad sky
/// filtered too) reaches of 2, 4 and 8 radii gave 9.7, 8.3 and 7.8 % net; on room_points'
/// draft 15.1, 15.6 and 16.8 % (its Cross, small faces against the floor, blurs).
pub const REACH_IN_DISC_RADII: f32 = 4.0;

impl DenoiseParams {
    /// The filter for density estimates that hold `num_nearest` of `photons` spread over
    /// `surface_area` m²: it reaches [`REACH_IN_DISC_RADII`] times the radius of one estimate's
    /// disc at the mean density.
    pub fn for_photon_density(photons: usize, num_nearest: usize, surface_area: f64, across_seams: bool) -> DenoiseParams {
        let density = photons.max(1) as f64 / surface_area.max(1e-12);
        let disc = (num_nearest as f64 / (std::f64::consts::PI * density)).sqrt() as f32;
        DenoiseParams { radius: disc * REACH_IN_DISC_RADII, normal_power: 16, plane_share: 0.2, across_seams }
    }
}

/// One texel as the filter sees it.
#[derive(Clone, Copy)]
struct Guide {
    p: Vec3,
    n: Vec3,
    piece: u32,
    /// Mean indirect irradiance over the texel's open (unsealed) points.
    value: Vec3,
}

/// Filters `indirect` (per sample point of `layout`) in place: every open point of a texel
/// gets the filtered mean of the texel's open points; sealed points keep theirs. Objects are
/// filtered one after another, their texels in parallel; each texel's sum runs in a fixed
/// order, so the result does not depend on the thread count.
pub fn denoise_indirect(scene: &Scene, rs: &RenderScene, layout: &LightmapLayout, indirect: &mut [Vec3], params: &DenoiseParams) {
    for o in &layout.objects {
        let mesh = &scene.meshes[o.object as usize];
        let pieces = seams::smooth_pieces(mesh, o.resolution, params.across_seams);
        let first_prim = rs.mesh_offsets[o.object as usize];
        let guides: Vec<Option<Guide>> = o
            .texels
            .iter()
            .map(|t| {
                let range = t.first as usize..(t.first + t.count) as usize;
                let open: Vec<usize> = range.filter(|&i| !layout.samples[i].sealed).collect();
                let first = *open.first()?;
                let k = open.len() as f32;
                let s = &layout.samples[first];
                Some(Guide {
                    p: open.iter().map(|&i| layout.samples[i].p).sum::<Vec3>() / k,
                    n: open.iter().map(|&i| layout.samples[i].ns).sum::<Vec3>().normalize_or(s.ns),
                    piece: pieces[(s.prim - first_prim) as usize],
                    value: open.iter().map(|&i| indirect[i]).sum::<Vec3>() / k,
                })
            })
            .collect();
        let filtered = filter(&guides, params);
        for (t, v) in o.texels.iter().zip(filtered) {
            let Some(v) = v else { continue };
            for i in t.first as usize..(t.first + t.count) as usize {
                if !layout.samples[i].sealed {
                    indirect[i] = v;
                }
            }
        }
    }
}

/// The filtered value of every guided texel of one object.
fn filter(guides: &[Option<Guide>], params: &DenoiseParams) -> Vec<Option<Vec3>> {
    let r = params.radius;
    if !(r > 0.0 && r.is_finite()) {
        return guides.iter().map(|g| g.map(|g| g.value)).collect();
    }
    let cell = |p: Vec3| (p / r).floor().as_ivec3();
    let mut grid: HashMap<IVec3, Vec<u32>> = HashMap::new();
    for (i, g) in guides.iter().enumerate() {
        if let Some(g) = g {
            grid.entry(cell(g.p)).or_default().push(i as u32);
        }
    }
    let inv_two_sigma2 = 1.0 / (2.0 * (0.5 * r) * (0.5 * r));
    let inv_two_plane2 = 1.0 / (2.0 * (params.plane_share * r).powi(2));
    guides
        .par_iter()
        .map(|g| {
            let g = (*g)?;
            let c = cell(g.p);
            let (mut sum, mut weight) = (Vec3::ZERO, 0.0f32);
            for dz in -1..=1 {
                for dy in -1..=1 {
                    for dx in -1..=1 {
                        let Some(list) = grid.get(&(c + IVec3::new(dx, dy, dz))) else { continue };
                        for &j in list {
                            let h = guides[j as usize].unwrap();
                            if h.piece != g.piece {
                                continue;
                            }
                            let d = h.p - g.p;
                            let d2 = d.length_squared();
                            let cos = g.n.dot(h.n);
                            if d2 > r * r || cos <= 0.0 {
                                continue;
                            }
                            let off_plane = g.n.dot(d);
                            let w = (-d2 * inv_two_sigma2 - off_plane * off_plane * inv_two_plane2).exp() * cos.powi(params.normal_power);
                            sum += h.value * w;
                            weight += w;
                        }
                    }
                }
            }
            Some(if weight > 0.0 { sum / weight } else { g.value })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params(radius: f32) -> DenoiseParams {
        DenoiseParams { radius, normal_power: 16, plane_share: 0.2, across_seams: true }
    }

    #[test]
    fn pieces_that_interleave_never_mix() {
        // A checkerboard of two pieces on one plane, 1 and 100: every texel's neighbours are
        // of the other piece, and each keeps its own piece's value (to rounding: the weighted
        // mean of equal values).
        let guides: Vec<Option<Guide>> = (0..64)
            .map(|i| {
                let (x, y) = ((i % 8) as f32 * 0.1, (i / 8) as f32 * 0.1);
                let piece = ((i % 8) + (i / 8)) as u32 % 2;
                Some(Guide { p: Vec3::new(x, y, 0.0), n: Vec3::Z, piece, value: Vec3::splat(if piece == 0 { 1.0 } else { 100.0 }) })
            })
            .collect();
        let out = filter(&guides, &params(0.5));
        for (g, v) in guides.iter().zip(&out) {
            let (got, want) = (v.unwrap().x, g.unwrap().value.x);
            assert!((got - want).abs() <= 1e-5 * want, "{got} != {want}");
        }
    }

    #[test]
    fn noise_on_a_piece_is_averaged_and_its_mean_kept() {
        let mut rng = crate::sampling::Rng::new(7, 0);
        let guides: Vec<Option<Guide>> = (0..400)
            .map(|i| {
                let (x, y) = ((i % 20) as f32 * 0.05, (i / 20) as f32 * 0.05);
                Some(Guide { p: Vec3::new(x, y, 0.0), n: Vec3::Z, piece: 0, value: Vec3::splat(1.0 + (rng.next_f32() - 0.5)) })
            })
            .collect();
        let out = filter(&guides, &params(0.3));
        let spread = |v: &[f32]| {
            let m = v.iter().sum::<f32>() / v.len() as f32;
            (v.iter().map(|x| (x - m) * (x - m)).sum::<f32>() / v.len() as f32).sqrt()
        };
        let before: Vec<f32> = guides.iter().map(|g| g.unwrap().value.x).collect();
        let after: Vec<f32> = out.iter().map(|v| v.unwrap().x).collect();
        assert!(spread(&after) < 0.3 * spread(&before), "{} -> {}", spread(&before), spread(&after));
        let mean = |v: &[f32]| v.iter().sum::<f32>() / v.len() as f32;
        assert!((mean(&after) - mean(&before)).abs() < 0.02);
    }
}
