//! Dilation into the gutter: uncovered texels next to covered ones take the mean of their
//! covered 8-neighbours, ring by ring, so bilinear (and mip-mapped) sampling at a chart's edge
//! never blends in black.

use glam::Vec3;

/// Grows the `filled` region of `image` (row-major, `width` wide) by `passes` texels.
pub fn dilate(image: &mut [Vec3], filled: &mut [bool], width: usize, passes: u32) {
    let height = image.len() / width.max(1);
    for _ in 0..passes {
        let mut next: Vec<(usize, Vec3)> = Vec::new();
        for y in 0..height {
            for x in 0..width {
                let i = y * width + x;
                if filled[i] {
                    continue;
                }
                let (mut sum, mut n) = (Vec3::ZERO, 0u32);
                for dy in -1i64..=1 {
                    for dx in -1i64..=1 {
                        let (nx, ny) = (x as i64 + dx, y as i64 + dy);
                        if (dx, dy) == (0, 0) || nx < 0 || ny < 0 || nx >= width as i64 || ny >= height as i64 {
                            continue;
                        }
                        let j = ny as usize * width + nx as usize;
                        if filled[j] {
                            sum += image[j];
                            n += 1;
                        }
                    }
                }
                if n > 0 {
                    next.push((i, sum / n as f32));
                }
            }
        }
        if next.is_empty() {
            break;
        }
        for (i, v) in next {
            image[i] = v;
            filled[i] = true;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dilation_fills_rings_from_covered_neighbours() {
        let w = 5;
        let mut img = vec![Vec3::ZERO; 25];
        let mut filled = vec![false; 25];
        img[12] = Vec3::ONE;
        filled[12] = true;
        dilate(&mut img, &mut filled, w, 1);
        assert!(filled[6] && filled[18] && !filled[0]);
        assert_eq!(img[6], Vec3::ONE);
        dilate(&mut img, &mut filled, w, 4);
        assert!(filled.iter().all(|f| *f));
        assert!(img.iter().all(|v| *v == Vec3::ONE));
    }
}
