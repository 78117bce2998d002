//! Mip levels of a base-colour texture, for lookups over a footprint: a final-gather ray stands
//! for a whole stratum of the hemisphere, so the albedo it should see where it lands is the
//! texture's mean over that stratum's footprint (a ray cone, Akenine-Möller et al. 2019), not
//! the one texel under its centre. Reading a small level there is also what keeps the lookups
//! of a gather in the cache: a level's point samples jump across a whole image.

use super::{bilinear_rgb, Texture};
use glam::{Vec2, Vec3};

/// A texture's levels below the full-resolution image (which the [`Texture`] holds): each
/// halves the one above (rounding down, at least 1 texel), every texel the box mean of the
/// texels it covers, down to 1 × 1.
#[derive(Clone, Debug, Default)]
pub struct MipChain {
    levels: Vec<MipLevel>,
}

#[derive(Clone, Debug)]
struct MipLevel {
    width: u32,
    height: u32,
    texels: Vec<Vec3>,
}

/// Box-mean of `src` (`w × h`) to `nw × nh`: output texel `x` averages the source columns from
/// `⌊x·w/nw⌋` to `⌊(x+1)·w/nw⌋ − 1` (two, or three at the end of an odd row), rows alike, so
/// that every source texel counts once and a uniform image stays uniform.
fn downsample(src: &[Vec3], w: usize, h: usize, nw: usize, nh: usize) -> Vec<Vec3> {
    let span = |i: usize, n: usize, total: usize| (i * total / n)..((i + 1) * total / n);
    let mut out = Vec::with_capacity(nw * nh);
    for y in 0..nh {
        let rows = span(y, nh, h);
        for x in 0..nw {
            let cols = span(x, nw, w);
            let mut sum = Vec3::ZERO;
            for r in rows.clone() {
                for c in cols.clone() {
                    sum += src[r * w + c];
                }
            }
            out.push(sum / (rows.len() * cols.len()) as f32);
        }
    }
    out
}

impl MipChain {
    /// The levels of `texture` (none for a coverage-only texture, which has no colour).
    pub fn build(texture: &Texture) -> MipChain {
        let mut levels: Vec<MipLevel> = Vec::new();
        let (mut w, mut h) = (texture.width as usize, texture.height as usize);
        if texture.texels.len() != w * h || w * h == 0 {
            return MipChain::default();
        }
        while w > 1 || h > 1 {
            let (nw, nh) = ((w / 2).max(1), (h / 2).max(1));
            let src = levels.last().map_or(&texture.texels[..], |l| &l.texels[..]);
            let texels = downsample(src, w, h, nw, nh);
            levels.push(MipLevel { width: nw as u32, height: nh as u32, texels });
            (w, h) = (nw, nh);
        }
        MipChain { levels }
    }

    /// Bytes held by the levels.
    pub fn bytes(&self) -> usize {
        self.levels.iter().map(|l| l.texels.len() * size_of::<Vec3>()).sum()
    }

    /// The colour at `uv` (repeat wrapping) over a footprint of `2^lod` full-resolution texels
    /// across: bilinear in the full image (exactly [`Texture::sample`]) where `lod ≤ 0`,
    /// else trilinear between the two levels around `lod`, the smallest level beyond the last.
    /// A non-finite `lod` reads the full image when it is NaN or −∞, the smallest level at +∞.
    pub fn sample(&self, texture: &Texture, uv: Vec2, lod: f32) -> Vec3 {
        // A coverage-only texture has no levels, and reads white from `Texture::sample`.
        if !(lod > 0.0) || self.levels.is_empty() {
            return texture.sample(uv);
        }
        let top = self.levels.len() as f32;
        if lod >= top {
            return self.level(self.levels.len(), texture, uv);
        }
        let below = lod.floor();
        let f = lod - below;
        let i = below as usize;
        self.level(i, texture, uv).lerp(self.level(i + 1, texture, uv), f)
    }

    /// Bilinear lookup in level `i` (0: the full image).
    fn level(&self, i: usize, texture: &Texture, uv: Vec2) -> Vec3 {
        if i == 0 {
            return texture.sample(uv);
        }
        let l = &self.levels[i - 1];
        bilinear_rgb(&l.texels, l.width, l.height, uv)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sampling::Rng;

    fn texture(w: u32, h: u32, texels: Vec<Vec3>) -> Texture {
        Texture { name: "t".into(), width: w, height: h, texels, alpha: None }
    }

    /// Every level keeps the image's mean (box means of a partition), halving down to 1 × 1,
    /// odd sizes included.
    #[test]
    fn levels_keep_the_mean_down_to_one_texel() {
        let mut rng = Rng::new(5, 0);
        for (w, h) in [(1u32, 1u32), (2, 2), (7, 3), (64, 16), (33, 65), (1, 9)] {
            let texels: Vec<Vec3> = (0..w * h).map(|_| Vec3::new(rng.next_f32(), rng.next_f32(), 1.0)).collect();
            let mean = texels.iter().fold(Vec3::ZERO, |a, &t| a + t) / (w * h) as f32;
            let chain = MipChain::build(&texture(w, h, texels));
            let last = chain.levels.last().map_or((w, h), |l| (l.width, l.height));
            assert_eq!(last, (1, 1), "{w}×{h}");
            let mut size = (w, h);
            for l in &chain.levels {
                assert_eq!((l.width, l.height), ((size.0 / 2).max(1), (size.1 / 2).max(1)));
                size = (l.width, l.height);
                // Odd sizes give some texels three sources and others two: the mean of the
                // level is exact only for even sizes, and close for odd.
                let m = l.texels.iter().fold(Vec3::ZERO, |a, &t| a + t) / l.texels.len() as f32;
                let tol = if w % 2 == 0 && h % 2 == 0 && w.is_power_of_two() && h.is_power_of_two() { 1e-5 } else { 0.08 };
                assert!((m - mean).abs().max_element() <= tol, "{w}×{h} level {:?}: mean {m} vs {mean}", size);
                assert!((l.texels[0].z - 1.0).abs() < 1e-6, "a constant channel stays constant");
            }
        }
    }

    /// At a footprint of a texel or less the lookup is the full image's; beyond the last level
    /// (and at +∞) it is the image's mean; between two levels it blends them.
    #[test]
    fn lookup_goes_from_the_image_to_its_mean() {
        // A 4 × 4 checker of 0 and 1: mean 0.5 at every level above the first.
        let texels: Vec<Vec3> = (0..16).map(|i| Vec3::splat(((i % 4 + i / 4) % 2) as f32)).collect();
        let t = texture(4, 4, texels);
        let chain = MipChain::build(&t);
        let uv = Vec2::new(0.125, 0.125);
        for lod in [f32::NAN, f32::NEG_INFINITY, -3.0, 0.0] {
            assert_eq!(chain.sample(&t, uv, lod), t.sample(uv), "lod {lod}");
        }
        for lod in [1.0, 1.5, 2.0, 9.0, f32::INFINITY] {
            assert!((chain.sample(&t, uv, lod) - Vec3::splat(0.5)).abs().max_element() < 1e-6, "lod {lod}");
        }
        // Halfway between the full image (0 at the first texel's centre) and level 1 (0.5).
        assert!((chain.sample(&t, uv, 0.5) - Vec3::splat(0.25)).abs().max_element() < 1e-6);
        // A coverage-only texture reads white at any footprint.
        let coverage = Texture { name: "a".into(), width: 2, height: 2, texels: Vec::new(), alpha: Some(vec![1.0; 4]) };
        assert_eq!(MipChain::build(&coverage).sample(&coverage, uv, 3.0), Vec3::ONE);
    }
}
