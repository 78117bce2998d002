//! Lightmaps as 8-bit glTF textures. A texture holds `values / intensity` and a material
//! multiplies it back by `MOZ_lightmap.intensity`; how the 8 bits hold it is the encoding:
//!
//! - **sRGB**: RGB in sRGB codes, `intensity` the texture's largest channel value. Every loader
//!   of `MOZ_lightmap` reads it, and sRGB spends the codes where the eye needs them; but one
//!   hot texel sets the scale, and the rest of the texture gets a few dark codes.
//! - **RGBM**: linear RGB divided by a per-texel multiplier M kept in alpha, value =
//!   RGB · A · intensity. Each texel has its own scale (down to 1/255 of the texture's), so
//!   a texel within three decades of the texture's peak keeps 1 % or better. A loader must know to
//!   multiply by alpha: the material's `MOZ_lightmap.extras.encoding` says `"RGBM"`.
//! - **auto** (the default): sRGB where it holds the texture within
//!   [`AUTO_MAX_QUANTIZATION`], RGBM where it does not; every loader reads most textures, and
//!   none is off by more than that.

/// How lightmaps are written into 8-bit textures.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum LightmapEncoding {
    #[default]
    Auto,
    Srgb,
    Rgbm,
}

/// The relative RMSE above which `auto` writes a texture as RGBM.
pub const AUTO_MAX_QUANTIZATION: f64 = 0.01;

impl LightmapEncoding {
    pub const NAMES: [&'static str; 3] = ["auto", "srgb", "rgbm"];

    pub fn parse(s: &str) -> Option<LightmapEncoding> {
        match s.to_ascii_lowercase().as_str() {
            "auto" => Some(LightmapEncoding::Auto),
            "srgb" => Some(LightmapEncoding::Srgb),
            "rgbm" => Some(LightmapEncoding::Rgbm),
            _ => None,
        }
    }
}

/// An encoded lightmap texture.
#[derive(Clone, Debug)]
pub struct EncodedLightmap {
    /// Row-major texels, 3 bytes each (sRGB) or 4 (RGBM).
    pub bytes: Vec<u8>,
    pub channels: u8,
    /// The scale a material multiplies the decoded texture by.
    pub intensity: f32,
    /// `"sRGB"` or `"RGBM"`, as `MOZ_lightmap.extras.encoding` names it.
    pub encoding: &'static str,
    /// Relative RMSE of the decoded texture against `values`, over texels > 0.
    pub rel_rmse: f64,
}

/// `values` encoded as `choice` says.
pub fn encode_lightmap(values: &[glam::Vec3], choice: LightmapEncoding) -> EncodedLightmap {
    let peak = values.iter().map(|v| v.max_element()).fold(0.0f32, f32::max);
    let scale = if peak > 0.0 && peak.is_finite() { peak } else { 1.0 };
    match choice {
        LightmapEncoding::Srgb => encode_srgb(values, scale),
        LightmapEncoding::Rgbm => encode_rgbm(values, scale),
        LightmapEncoding::Auto => {
            let srgb = encode_srgb(values, scale);
            if srgb.rel_rmse <= AUTO_MAX_QUANTIZATION {
                srgb
            } else {
                encode_rgbm(values, scale)
            }
        }
    }
}

/// Sum of squared errors and of values over the channels of texels > 0, as a relative RMSE.
#[derive(Default)]
struct RoundTrip {
    squared: f64,
    sum: f64,
    n: usize,
}

impl RoundTrip {
    fn add(&mut self, value: glam::Vec3, back: [f32; 3]) {
        if value.max_element() > 0.0 {
            for (c, b) in back.iter().enumerate() {
                self.squared += ((b - value[c]) as f64).powi(2);
                self.sum += value[c] as f64;
            }
            self.n += 3;
        }
    }

    fn rel_rmse(&self) -> f64 {
        if self.n > 0 && self.sum > 0.0 {
            (self.squared / self.n as f64).sqrt() / (self.sum / self.n as f64)
        } else {
            0.0
        }
    }
}

/// 8-bit sRGB of `values / scale` (values above `scale` clip).
pub fn encode_srgb(values: &[glam::Vec3], scale: f32) -> EncodedLightmap {
    let lut = crate::srgb::decode_table();
    let mut bytes = Vec::with_capacity(values.len() * 3);
    let mut trip = RoundTrip::default();
    for v in values {
        let q = (*v / scale).to_array().map(|c| crate::srgb::nearest_code(c.clamp(0.0, 1.0)));
        bytes.extend_from_slice(&q);
        trip.add(*v, q.map(|c| lut[c as usize] * scale));
    }
    EncodedLightmap { bytes, channels: 3, intensity: scale, encoding: "sRGB", rel_rmse: trip.rel_rmse() }
}

/// RGBM of `values / scale`: M = the texel's largest channel rounded up to a code (at least
/// 1), RGB = the value / M rounded, both linear.
pub fn encode_rgbm(values: &[glam::Vec3], scale: f32) -> EncodedLightmap {
    let mut bytes = Vec::with_capacity(values.len() * 4);
    let mut trip = RoundTrip::default();
    for v in values {
        let c = (*v / scale).clamp(glam::Vec3::ZERO, glam::Vec3::ONE);
        let m = (c.max_element() * 255.0).ceil().clamp(1.0, 255.0);
        let rgb = (c * (255.0 * 255.0 / m)).to_array().map(|x| x.round().clamp(0.0, 255.0) as u8);
        bytes.extend_from_slice(&rgb);
        bytes.push(m as u8);
        trip.add(*v, rgb.map(|x| x as f32 / 255.0 * (m / 255.0) * scale));
    }
    EncodedLightmap { bytes, channels: 4, intensity: scale, encoding: "RGBM", rel_rmse: trip.rel_rmse() }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Vec3;

    /// A texture spanning three decades: a dark corridor to a lit floor (0.05 … 1), and a few
    /// hot texels at 50 that set its scale.
    fn wide_range() -> Vec<Vec3> {
        (0..4096)
            .map(|i| {
                let v = if i % 1024 == 0 { 50.0 } else { 0.05 * (20.0f32).powf(i as f32 / 4096.0) };
                Vec3::new(v, 0.7 * v, 0.4 * v)
            })
            .collect()
    }

    #[test]
    fn rgbm_keeps_a_wide_range_that_srgb_loses_and_decodes_as_documented() {
        let values = wide_range();
        let srgb = encode_lightmap(&values, LightmapEncoding::Srgb);
        let rgbm = encode_lightmap(&values, LightmapEncoding::Rgbm);
        assert!(srgb.rel_rmse > 0.01, "sRGB {}", srgb.rel_rmse);
        assert!(rgbm.rel_rmse < 0.01, "RGBM {}", rgbm.rel_rmse);
        // Decode by the documented rule, RGB · A · intensity (all /255): within 1 % for
        // every texel within three decades of the peak, and the reported error is that of
        // this decode.
        let mut trip = RoundTrip::default();
        for (v, px) in values.iter().zip(rgbm.bytes.chunks(4)) {
            let back = Vec3::new(px[0] as f32, px[1] as f32, px[2] as f32) / 255.0 * (px[3] as f32 / 255.0) * rgbm.intensity;
            if v.x >= 1e-3 * rgbm.intensity {
                assert!((back.x / v.x - 1.0).abs() < 0.01, "{v} decoded as {back}");
            }
            trip.add(*v, back.to_array());
        }
        assert!((trip.rel_rmse() / rgbm.rel_rmse - 1.0).abs() < 1e-3);
        assert_eq!((rgbm.channels, rgbm.encoding, srgb.channels, srgb.encoding), (4, "RGBM", 3, "sRGB"));
    }

    #[test]
    fn srgb_round_trips_a_tame_texture_within_a_percent() {
        let values: Vec<Vec3> = (0..1000).map(|i| Vec3::new(i as f32 * 0.01, 0.5, 3.0)).collect();
        let srgb = encode_srgb(&values, 10.0);
        assert_eq!(srgb.bytes.len(), 3000);
        assert!(srgb.rel_rmse < 0.01, "{}", srgb.rel_rmse);
    }

    #[test]
    fn auto_writes_srgb_where_it_holds_the_texture_and_rgbm_where_not() {
        let tame: Vec<Vec3> = (0..1024).map(|i| Vec3::splat(0.5 + i as f32 / 1024.0)).collect();
        let auto = encode_lightmap(&tame, LightmapEncoding::Auto);
        assert_eq!(auto.encoding, "sRGB");
        assert!(auto.rel_rmse <= AUTO_MAX_QUANTIZATION);
        let auto = encode_lightmap(&wide_range(), LightmapEncoding::Auto);
        assert_eq!(auto.encoding, "RGBM");
        // Black stays black, in both.
        let black = [Vec3::ZERO; 4];
        assert!(encode_rgbm(&black, 1.0).bytes.chunks(4).all(|p| p[..3] == [0, 0, 0]));
        assert!(encode_srgb(&black, 1.0).bytes.iter().all(|&b| b == 0));
    }
}
