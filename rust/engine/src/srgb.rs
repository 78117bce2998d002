//! The sRGB transfer function, the one conversion between 8-bit image codes and linear values
//! that every reader and writer of images uses.

use std::sync::OnceLock;

/// sRGB-encoded `c` in [0, 1] to linear.
pub fn to_linear(c: f32) -> f32 {
    if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

/// Linear `x` to sRGB-encoded, clamped to [0, 1].
pub fn from_linear(x: f32) -> f32 {
    let x = x.clamp(0.0, 1.0);
    if x <= 0.003_130_8 {
        12.92 * x
    } else {
        1.055 * x.powf(1.0 / 2.4) - 0.055
    }
}

/// The linear value of every 8-bit code.
pub fn decode_table() -> &'static [f32; 256] {
    static TABLE: OnceLock<[f32; 256]> = OnceLock::new();
    TABLE.get_or_init(|| std::array::from_fn(|i| to_linear(i as f32 / 255.0)))
}

/// The 8-bit code of linear `x`, rounded in sRGB space (for display: the preview).
pub fn encode_rounded(x: f32) -> u8 {
    (from_linear(x) * 255.0 + 0.5) as u8
}

/// The 8-bit code whose linear value is nearest to `x` (rounding in sRGB space would be
/// unbiased in sRGB, not in the linear values a renderer adds up).
pub fn nearest_code(x: f32) -> u8 {
    let lut = decode_table();
    let c = (from_linear(x) * 255.0).round().clamp(0.0, 255.0) as usize;
    let mut best = c;
    for k in [c.saturating_sub(1), (c + 1).min(255)] {
        if (lut[k] - x).abs() < (lut[best] - x).abs() {
            best = k;
        }
    }
    best as u8
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn codes_round_trip_and_nearest_is_never_worse_than_rounding() {
        for code in 0..=255u8 {
            assert_eq!(nearest_code(decode_table()[code as usize]), code);
            assert_eq!(encode_rounded(decode_table()[code as usize]), code);
        }
        for i in 0..1000 {
            let x = i as f32 / 999.0;
            let lut = decode_table();
            assert!((lut[nearest_code(x) as usize] - x).abs() <= (lut[encode_rounded(x) as usize] - x).abs() + 1e-7);
        }
        assert!((to_linear(from_linear(0.2)) - 0.2).abs() < 1e-6);
    }
}
