//! Chi-square goodness-of-fit tests for samplers (Mitsuba's recipe): histogram many samples on
//! a 2D grid, integrate the claimed pdf over each cell, pool cells expecting fewer than 5,
//! and compare at a Šidák-corrected significance. A sample in a cell of zero probability
//! fails at once.

use crate::sampling::Rng;
use glam::Vec2;

/// Regularised lower incomplete gamma P(a, x) (series / continued fraction).
fn gamma_p(a: f64, x: f64) -> f64 {
    if x <= 0.0 {
        return 0.0;
    }
    let ln_gamma_a = ln_gamma(a);
    if x < a + 1.0 {
        let mut sum = 1.0 / a;
        let mut term = sum;
        let mut n = a;
        for _ in 0..10_000 {
            n += 1.0;
            term *= x / n;
            sum += term;
            if term.abs() < sum.abs() * 1e-15 {
                break;
            }
        }
        (sum.ln() - x + a * x.ln() - ln_gamma_a).exp()
    } else {
        // Lentz's continued fraction for Q.
        let tiny = 1e-300;
        let mut b = x + 1.0 - a;
        let mut c = 1.0 / tiny;
        let mut d = 1.0 / b;
        let mut h = d;
        for i in 1..10_000 {
            let an = -(i as f64) * (i as f64 - a);
            b += 2.0;
            d = an * d + b;
            if d.abs() < tiny {
                d = tiny;
            }
            c = b + an / c;
            if c.abs() < tiny {
                c = tiny;
            }
            d = 1.0 / d;
            let delta = d * c;
            h *= delta;
            if (delta - 1.0).abs() < 1e-15 {
                break;
            }
        }
        1.0 - (-x + a * x.ln() - ln_gamma_a).exp() * h
    }
}

fn ln_gamma(x: f64) -> f64 {
    // Lanczos approximation (g = 7, n = 9).
    const C: [f64; 9] = [
        0.999_999_999_999_809_9,
        676.520_368_121_885_1,
        -1_259.139_216_722_402_8,
        771.323_428_777_653_1,
        -176.615_029_162_140_6,
        12.507_343_278_686_905,
        -0.138_571_095_265_720_12,
        9.984_369_578_019_572e-6,
        1.505_632_735_149_311_6e-7,
    ];
    if x < 0.5 {
        return (std::f64::consts::PI / (std::f64::consts::PI * x).sin()).ln() - ln_gamma(1.0 - x);
    }
    let x = x - 1.0;
    let mut a = C[0];
    let t = x + 7.5;
    for (i, c) in C.iter().enumerate().skip(1) {
        a += c / (x + i as f64);
    }
    0.5 * (2.0 * std::f64::consts::PI).ln() + (x + 0.5) * t.ln() - t + a.ln()
}

/// Number of chi-square tests in the suite, for the Šidák correction.
pub const SUITE_TESTS: u32 = 24;
pub const ALPHA: f64 = 0.01;

/// Runs the test: `sample(u)` maps uniform numbers to a point of `[0,1]²` (or `None` for a
/// rejected sample), `pdf(p)` is its claimed density over `[0,1]²`.
pub fn chi2_test(
    name: &str,
    mut sample: impl FnMut(&mut Rng) -> Option<Vec2>,
    pdf: impl Fn(Vec2) -> f64,
    samples: usize,
    res: (usize, usize),
) -> Result<(), String> {
    let (rx, ry) = res;
    let mut observed = vec![0u64; rx * ry];
    let mut rng = Rng::new(0xC41, name.len() as u64);
    let mut accepted = 0usize;
    for _ in 0..samples {
        let Some(p) = sample(&mut rng) else { continue };
        if !(p.x >= 0.0 && p.x <= 1.0 && p.y >= 0.0 && p.y <= 1.0) {
            return Err(format!("{name}: sample {p:?} outside the domain"));
        }
        let ix = ((p.x * rx as f32) as usize).min(rx - 1);
        let iy = ((p.y * ry as f32) as usize).min(ry - 1);
        observed[iy * rx + ix] += 1;
        accepted += 1;
    }
    // Expected counts: midpoint integration on a 6×6 sub-grid per cell, refined to 96×96 where
    // the pdf is not constant over the cell (a boundary of the domain crosses it).
    let integrate = |ix: usize, iy: usize, sub: usize| -> (f64, f64, f64) {
        let (mut acc, mut lo, mut hi) = (0.0, f64::INFINITY, f64::NEG_INFINITY);
        for sy in 0..sub {
            for sx in 0..sub {
                let x = (ix as f64 + (sx as f64 + 0.5) / sub as f64) / rx as f64;
                let y = (iy as f64 + (sy as f64 + 0.5) / sub as f64) / ry as f64;
                let v = pdf(Vec2::new(x as f32, y as f32));
                acc += v;
                lo = lo.min(v);
                hi = hi.max(v);
            }
        }
        (acc / (sub * sub) as f64, lo, hi)
    };
    let mut expected = vec![0f64; rx * ry];
    for iy in 0..ry {
        for ix in 0..rx {
            let (mut mean, lo, hi) = integrate(ix, iy, 6);
            if hi > lo * 1.5 || (lo == 0.0 && hi > 0.0) || (hi == 0.0 && observed[iy * rx + ix] > 0) {
                mean = integrate(ix, iy, 96).0;
                // A sliver of the domain thinner than the refined grid: look closer.
                if mean == 0.0 && observed[iy * rx + ix] > 0 {
                    mean = integrate(ix, iy, 768).0;
                }
            }
            expected[iy * rx + ix] = mean / (rx * ry) as f64 * samples as f64;
        }
    }
    let total_expected: f64 = expected.iter().sum();
    if (total_expected - samples as f64).abs() > 0.02 * samples as f64 && (total_expected - accepted as f64).abs() > 0.02 * samples as f64 {
        return Err(format!("{name}: the pdf integrates to {:.4}, not 1", total_expected / samples as f64));
    }
    for (i, (&o, &e)) in observed.iter().zip(&expected).enumerate() {
        if o > 0 && e == 0.0 {
            return Err(format!("{name}: {o} samples in cell {i}, where the pdf is zero"));
        }
    }
    // Pool cells expecting fewer than 5 (sorted by expectation, as Mitsuba does).
    let mut cells: Vec<(f64, u64)> = expected.iter().copied().zip(observed.iter().copied()).collect();
    cells.sort_by(|a, b| a.0.total_cmp(&b.0));
    let (mut pool_e, mut pool_o) = (0.0, 0u64);
    let mut chi2 = 0.0;
    let mut dof = 0i64;
    for (e, o) in cells {
        if e == 0.0 {
            continue;
        }
        if e < 5.0 {
            pool_e += e;
            pool_o += o;
            if pool_e >= 5.0 {
                chi2 += (pool_o as f64 - pool_e).powi(2) / pool_e;
                dof += 1;
                pool_e = 0.0;
                pool_o = 0;
            }
            continue;
        }
        chi2 += (o as f64 - e).powi(2) / e;
        dof += 1;
    }
    if pool_e > 0.0 {
        chi2 += (pool_o as f64 - pool_e).powi(2) / pool_e;
        dof += 1;
    }
    let dof = (dof - 1).max(1) as f64;
    let p_value = 1.0 - gamma_p(dof / 2.0, chi2 / 2.0);
    let alpha = 1.0 - (1.0 - ALPHA).powf(1.0 / SUITE_TESTS as f64);
    if p_value < alpha {
        return Err(format!("{name}: chi² = {chi2:.1} with {dof} dof, p = {p_value:.2e} < {alpha:.2e}"));
    }
    Ok(())
}

/// Maps a unit direction to `[0,1]²` as `((cos θ + 1)/2, φ/2π)`; densities scale by 4π.
pub fn direction_to_unit(d: glam::Vec3) -> Vec2 {
    let mut phi = d.y.atan2(d.x);
    if phi < 0.0 {
        phi += std::f32::consts::TAU;
    }
    Vec2::new(((d.z.clamp(-1.0, 1.0) + 1.0) * 0.5).min(1.0), (phi / std::f32::consts::TAU).min(1.0))
}

/// The direction at a point of `[0,1]²` (inverse of [`direction_to_unit`]).
pub fn unit_to_direction(p: Vec2) -> glam::Vec3 {
    let z = 2.0 * p.x - 1.0;
    let r = (1.0 - z * z).max(0.0).sqrt();
    let phi = p.y * std::f32::consts::TAU;
    glam::Vec3::new(r * phi.cos(), r * phi.sin(), z)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gamma_p_matches_known_values() {
        // P(1, x) = 1 - e^-x; chi² with 2 dof at 5.991 has p = 0.05.
        assert!((gamma_p(1.0, 2.0) - (1.0 - (-2.0f64).exp())).abs() < 1e-10);
        assert!((1.0 - gamma_p(1.0, 5.991 / 2.0) - 0.05).abs() < 1e-3);
        assert!((gamma_p(50.0, 50.0) - 0.518_8).abs() < 1e-3);
    }

    #[test]
    fn the_test_rejects_a_wrong_pdf() {
        // Samples uniform, pdf claims linear: must fail.
        let r = chi2_test("wrong", |r| Some(r.next_2d()), |p| 2.0 * p.x as f64, 100_000, (20, 20));
        assert!(r.is_err());
        let r = chi2_test("right", |r| Some(r.next_2d()), |_| 1.0, 100_000, (20, 20));
        assert!(r.is_ok(), "{r:?}");
    }
}
