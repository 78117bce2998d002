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
//! angle between the normals, with the distance off the texel's tangent plane and with the
//! difference in *openness*: the share of short rays (as long as the filter's reach) that
//! leave the texel without meeting geometry. Indirect light changes fast where geometry is
//! near (a contact, a corner, under a ledge), and there the openness changes too, so the
//! filter does not smear a contact's darkness into the open floor beside it. The albedo
//! is no guide here: the texel value is irradiance (Cycles' Diffuse bake with Color off), in
//! which the albedo's edges do not appear.

use super::seams;
use super::{LightmapLayout, SamplePoint};
use crate::geometry::{Frame, Ray};
use crate::render_scene::RenderScene;
use crate::sampling::{cosine_hemisphere, strata_dims, stratified, Rng};
use crate::scene::Scene;
use glam::{IVec3, Vec3};
use rayon::prelude::*;
use std::collections::HashMap;
use std::hash::{BuildHasherDefault, Hasher};

/// A hasher for grid cells (three `i32`s): one multiply-xor per word, where the default
/// SipHash took a tenth of a denoised Sponza bake's time. No input is adversarial here.
#[derive(Default)]
struct CellHasher(u64);

impl Hasher for CellHasher {
    fn finish(&self) -> u64 {
        self.0
    }
    fn write(&mut self, bytes: &[u8]) {
        for b in bytes {
            self.write_u64(*b as u64);
        }
    }
    fn write_i32(&mut self, v: i32) {
        self.write_u64(v as u32 as u64);
    }
    fn write_u64(&mut self, v: u64) {
        self.0 = (self.0.rotate_left(23) ^ v).wrapping_mul(0x9E37_79B9_7F4A_7C15);
    }
}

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
    /// Width of the weight across openness (a share of rays, 0–1).
    pub openness_width: f32,
}

/// Rays per texel that measure its openness.
const OPENNESS_RAYS: u32 = 16;
/// Random stream of the openness rays (fixed: the guide does not depend on the seed).
const DOMAIN_OPENNESS: u64 = 0x0BE7;

/// Reach of the filter in mean-density disc radii. The blotches of a density estimate are
/// about one disc across, so the filter's Gaussian (σ = half its reach) is one disc diameter
/// wide: it averages a handful of independent discs. On hdr_court's draft (with the broad sky
/// filtered too) reaches of 2, 4 and 8 radii gave 9.7, 8.3 and 7.8 % net; on room_points'
/// draft 15.1, 15.6 and 16.8 % (its Cross, small faces against the floor, blurs).
pub const REACH_IN_DISC_RADII: f32 = 4.0;

impl DenoiseParams {
    /// The filter for density estimates whose disc, at the mean photon density, has radius
    /// `disc` (metres; `BakeSettings::mean_density_radius`): it reaches
    /// [`REACH_IN_DISC_RADII`] times that.
    pub fn for_photon_density(disc: f32, across_seams: bool) -> DenoiseParams {
        DenoiseParams { radius: disc * REACH_IN_DISC_RADII, normal_power: 16, plane_share: 0.2, across_seams, openness_width: OPENNESS_WIDTH }
    }
}

/// The openness weight's width: about two standard deviations of a 16-ray estimate of a
/// half-open texel (√(½·½/16) = 0.125), so that the rays' own noise does not part texels.
const OPENNESS_WIDTH: f32 = 0.25;

/// One texel as the filter sees it.
#[derive(Clone, Copy)]
struct Guide {
    p: Vec3,
    n: Vec3,
    piece: u32,
    /// Share of its openness rays that meet nothing within the filter's reach.
    openness: f32,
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
            .par_iter()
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
                    openness: openness(rs, s, params.radius, (first_prim as u64) << 32 | t.first as u64),
                    value: open.iter().map(|&i| indirect[i]).sum::<Vec3>() / k,
                })
            })
            .collect();
        let mut widths: Vec<f32> = o.texels.iter().map(|t| layout.samples[t.first as usize].texel_world).collect();
        widths.sort_unstable_by(f32::total_cmp);
        let texel_world = widths.get(widths.len() / 2).copied().unwrap_or(0.0);
        let filtered = filter(&guides, params, texel_world);
        for (t, v) in o.texels.iter().zip(filtered) {
            let Some(v) = v else { continue };
            let range = t.first as usize..(t.first + t.count) as usize;
            for (e, s) in indirect[range.clone()].iter_mut().zip(&layout.samples[range]) {
                if !s.sealed {
                    *e = v;
                }
            }
        }
    }
}

/// The share of [`OPENNESS_RAYS`] cosine-distributed rays from `s` that meet nothing within
/// `reach`; `key` picks the texel's own fixed random stream.
fn openness(rs: &RenderScene, s: &SamplePoint, reach: f32, key: u64) -> f32 {
    if !(reach > 0.0 && reach.is_finite()) {
        return 1.0;
    }
    let mut rng = Rng::for_item(0, DOMAIN_OPENNESS, key);
    let frame = Frame::from_normal(s.ns);
    let (nx, ny) = strata_dims(OPENNESS_RAYS);
    let mut free = 0u32;
    for i in 0..OPENNESS_RAYS {
        let mut dir = frame.to_world(cosine_hemisphere(stratified(i, nx, ny, rng.next_2d())));
        if dir.dot(s.ng) <= 0.0 {
            // Below the geometric surface (a smooth normal leaning over): mirror it up.
            dir -= 2.0 * dir.dot(s.ng) * s.ng;
        }
        let ray = RenderScene::spawn(s.p, s.ng, s.offset, dir);
        if !rs.occluded(&Ray::segment(ray.origin, dir, reach)) {
            free += 1;
        }
    }
    free as f32 / OPENNESS_RAYS as f32
}

/// Most texels that support one texel's filtered value (see [`filter`]).
const MAX_SUPPORTS: u32 = 256;
/// Random stream that thins the supports.
const DOMAIN_THINNING: u64 = 0x7417;

/// The filtered value of every guided texel of one object, whose texels are `texel_world`
/// metres wide.
fn filter(guides: &[Option<Guide>], params: &DenoiseParams, texel_world: f32) -> Vec<Option<Vec3>> {
    let r = params.radius;
    if !(r > 0.0 && r.is_finite()) {
        return guides.iter().map(|g| g.map(|g| g.value)).collect();
    }
    // Cells half the reach wide: the 5³ around a texel hold its reach and less besides than
    // 3³ cells of the reach would.
    let cell = |p: Vec3| (p * (2.0 / r)).floor().as_ivec3();
    // Where the reach spans more texels than MAX_SUPPORTS, a fixed thinned share of them
    // stands for all: as many supports per blotch average the noise as well, at a bounded cost.
    let in_reach = std::f32::consts::PI * (r / texel_world.max(1e-12)).powi(2);
    let stride = (in_reach / MAX_SUPPORTS as f32).ceil().clamp(1.0, u32::MAX as f32) as u32;
    let mut grid: HashMap<IVec3, Vec<u32>, BuildHasherDefault<CellHasher>> = HashMap::default();
    for (i, g) in guides.iter().enumerate() {
        if let Some(g) = g {
            if stride == 1 || Rng::for_item(0, DOMAIN_THINNING, i as u64).next_u32().is_multiple_of(stride) {
                grid.entry(cell(g.p)).or_default().push(i as u32);
            }
        }
    }
    let inv_two_sigma2 = 1.0 / (2.0 * (0.5 * r) * (0.5 * r));
    let inv_two_plane2 = 1.0 / (2.0 * (params.plane_share * r).powi(2));
    let inv_two_open2 = 1.0 / (2.0 * params.openness_width * params.openness_width);
    guides
        .par_iter()
        .enumerate()
        .map(|(i, g)| {
            let g = (*g)?;
            let c = cell(g.p);
            // The texel itself, supporting or not, at weight 1.
            let (mut sum, mut weight) = (g.value, 1.0f32);
            for dz in -2..=2 {
                for dy in -2..=2 {
                    for dx in -2..=2 {
                        let Some(list) = grid.get(&(c + IVec3::new(dx, dy, dz))) else { continue };
                        for &j in list {
                            if j as usize == i {
                                continue;
                            }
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
                            let (off_plane, d_open) = (g.n.dot(d), h.openness - g.openness);
                            let w = (-d2 * inv_two_sigma2 - off_plane * off_plane * inv_two_plane2 - d_open * d_open * inv_two_open2).exp() * cos.powi(params.normal_power);
                            sum += h.value * w;
                            weight += w;
                        }
                    }
                }
            }
            Some(sum / weight)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params(radius: f32) -> DenoiseParams {
        DenoiseParams { radius, normal_power: 16, plane_share: 0.2, across_seams: true, openness_width: OPENNESS_WIDTH }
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
                Some(Guide { p: Vec3::new(x, y, 0.0), n: Vec3::Z, piece, openness: 1.0, value: Vec3::splat(if piece == 0 { 1.0 } else { 100.0 }) })
            })
            .collect();
        let out = filter(&guides, &params(0.5), 0.1);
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
                Some(Guide { p: Vec3::new(x, y, 0.0), n: Vec3::Z, piece: 0, openness: 1.0, value: Vec3::splat(1.0 + (rng.next_f32() - 0.5)) })
            })
            .collect();
        let out = filter(&guides, &params(0.3), 0.05);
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
