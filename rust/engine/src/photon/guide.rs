//! Emission steered away from the paths that land no photon where the map is read. A light's
//! emission is a function of four uniform numbers (a sun's: a point on the scene's disc and
//! a direction in its cone; a sky's: a direction and a point on the disc facing it; a lamp's:
//! a direction). The unit square of the first pair is cut into 8 × 8 cells and that of the
//! second into 4 × 4; each path remembers its cell and how many photons it landed there. A
//! cell whose paths all landed none is dead; later rounds draw the live cells alone, but for a
//! quarter of the draws, which stay uniform so that no cell goes unsampled. In a room lit
//! through one window, a path under uniform emission lands a photon inside about once in
//! thirty: the outsides of its walls and roof, which no texel shows, take the rest.
//!
//! Each photon's power is divided by the density of its cell in the mixture of every round's
//! draws (Veach's balance heuristic over the rounds), not by its own round's: a photon of the
//! uniform pilot would otherwise carry thirty times the power of a later one from the same
//! cell, and a k-nearest estimate holding it jumps (window_room's `draft` read 19 % instead of
//! 14 %).

use crate::sampling::sample_prefix_sum;

/// Cells along each of the first two emission numbers.
const OUTER: usize = 8;
/// Cells along each of the third and fourth.
const INNER: usize = 4;
/// Cells per light.
pub const CELLS: usize = OUTER * OUTER * INNER * INNER;
/// The share of draws that stay uniform over the cells.
const UNIFORM_SHARE: f64 = 0.25;
/// Paths from a cell, none landing a photon, that prove it dead.
const PROOF_PATHS: u64 = 16;

/// Per light and cell: paths emitted, photons they landed where the map is read, and the
/// paths the rounds' draws expected there (the sum over rounds of paths × the cell's
/// probability).
#[derive(Clone, Debug)]
pub struct CellCounts {
    paths: Vec<u64>,
    stored: Vec<u64>,
    expected: Vec<f64>,
}

impl CellCounts {
    pub fn new(lights: usize) -> CellCounts {
        CellCounts { paths: vec![0; lights * CELLS], stored: vec![0; lights * CELLS], expected: vec![0.0; lights * CELLS] }
    }

    /// The paths and landed photons of each cell of `light`.
    fn of_light(&self, light: usize) -> (&[u64], &[u64]) {
        let cells = light * CELLS..(light + 1) * CELLS;
        (&self.paths[cells.clone()], &self.stored[cells])
    }

    /// One path of `light` from `cell` that landed `stored` photons where the map is read.
    pub fn add(&mut self, light: usize, cell: u16, stored: u32) {
        let i = light * CELLS + cell as usize;
        self.paths[i] += 1;
        self.stored[i] += stored as u64;
    }

    /// A round that drew `emitted[l]` paths of each light `l` by `guide`.
    pub fn add_round(&mut self, guide: &EmissionGuide, emitted: &[u64]) {
        for (l, &n) in emitted.iter().enumerate() {
            for c in 0..CELLS {
                self.expected[l * CELLS + c] += n as f64 * guide.probability(l, c);
            }
        }
    }

    /// Photons a path of `light` drawn by `guide` is expected to land: the cells' mean
    /// yields so far under the guide's probabilities (a cell no path came from counts at the
    /// light's mean). The next round is planned by it: a round steered anew lands more per
    /// path than the rounds before it, and planned by them it overshot `photons` 2.6-fold.
    pub fn predicted_yield(&self, guide: &EmissionGuide, light: usize) -> f64 {
        let (paths, stored) = self.of_light(light);
        let total: u64 = paths.iter().sum();
        if total == 0 {
            return 0.0;
        }
        let mean = stored.iter().sum::<u64>() as f64 / total as f64;
        (0..CELLS).map(|c| guide.probability(light, c) * if paths[c] > 0 { stored[c] as f64 / paths[c] as f64 } else { mean }).sum()
    }

    /// The factor on the power of a photon of `light` from `cell`, over all `emitted` paths
    /// of the light: the uniform density over the rounds' mixture density of the cell.
    pub fn weight(&self, light: usize, cell: u16, emitted: u64) -> f32 {
        let e = self.expected[light * CELLS + cell as usize];
        if e > 0.0 {
            (emitted as f64 / (CELLS as f64 * e)) as f32
        } else {
            0.0
        }
    }
}

/// How each light's emission draws its cell.
#[derive(Clone, Debug)]
pub struct EmissionGuide {
    /// Per light: the cells' cumulative probabilities, or none (uniform).
    cdfs: Vec<Option<Vec<f32>>>,
}

impl EmissionGuide {
    /// Uniform emission for every light: the numbers are used as drawn.
    pub fn uniform(lights: usize) -> EmissionGuide {
        EmissionGuide { cdfs: vec![None; lights] }
    }

    /// The live cells (fewer than [`PROOF_PATHS`] paths, or some landed) share the guided
    /// draws equally, so that photons of live cells drawn in the same rounds have the same
    /// power. A light stays uniform unless at least half of its cells are dead: guided, it
    /// would save fewer than 1.6 paths in 1 for photons of unequal power (a dead cell that
    /// stores after all stores heavier ones), and on an open court lit by an image sky, a
    /// quarter of whose cells miss the court, that cost more than it saved (`preview` 4.41 →
    /// 4.54 %, the mean of three seeds, for 19 % fewer paths).
    pub fn from_counts(counts: &CellCounts) -> EmissionGuide {
        let lights = counts.paths.len() / CELLS;
        let cdfs = (0..lights)
            .map(|l| {
                let (paths, stored) = counts.of_light(l);
                let live: Vec<bool> = (0..CELLS).map(|c| stored[c] > 0 || paths[c] < PROOF_PATHS).collect();
                let n_live = live.iter().filter(|&&x| x).count();
                if n_live > CELLS / 2 || n_live == 0 {
                    return None;
                }
                let (uniform, guided) = (UNIFORM_SHARE / CELLS as f64, (1.0 - UNIFORM_SHARE) / n_live as f64);
                let mut acc = 0.0f64;
                let cdf = live
                    .iter()
                    .map(|&x| {
                        acc += uniform + if x { guided } else { 0.0 };
                        acc as f32
                    })
                    .collect();
                Some(cdf)
            })
            .collect();
        EmissionGuide { cdfs }
    }

    /// The probability that a path of `light` is drawn from `cell`.
    pub fn probability(&self, light: usize, cell: usize) -> f64 {
        match &self.cdfs[light] {
            None => 1.0 / CELLS as f64,
            Some(cdf) => (cdf[cell] as f64 - if cell > 0 { cdf[cell - 1] as f64 } else { 0.0 }) / cdf[CELLS - 1] as f64,
        }
    }

    /// Moves `u` (the emission's numbers) into a cell of `light` drawn by `pick()`, and
    /// returns the cell. A uniform light keeps `u` and draws nothing.
    pub fn place(&self, light: usize, u: &mut [f32; 5], pick: impl FnOnce() -> f32) -> u16 {
        let Some(cdf) = &self.cdfs[light] else { return cell_of(u) };
        let (cell, _) = sample_prefix_sum(cdf, pick().min(0.999_999_9));
        let (outer, inner) = (cell / (INNER * INNER), cell % (INNER * INNER));
        let index = [outer / OUTER, outer % OUTER, inner / INNER, inner % INNER];
        let sides = [OUTER, OUTER, INNER, INNER];
        for d in 0..4 {
            u[d] = ((index[d] as f32 + u[d]) / sides[d] as f32).min(1.0 - f32::EPSILON / 2.0);
        }
        cell as u16
    }
}

/// The cell that holds `u`.
fn cell_of(u: &[f32; 5]) -> u16 {
    let at = |x: f32, n: usize| ((x * n as f32) as usize).min(n - 1);
    (((at(u[0], OUTER) * OUTER + at(u[1], OUTER)) * INNER + at(u[2], INNER)) * INNER + at(u[3], INNER)) as u16
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sampling::Rng;

    /// Emission whose paths store a photon only from the first pair's corner [0, 1/8)²: a
    /// window seen from outside.
    fn stores(u: &[f32; 5]) -> u32 {
        (u[0] < 0.125 && u[1] < 0.125) as u32
    }

    #[test]
    fn guided_rounds_draw_live_cells_and_their_photons_sum_to_uniform_emissions() {
        let (lights, mut rng) = (1, Rng::new(7, 0));
        let mut counts = CellCounts::new(lights);
        let mut guide = EmissionGuide::uniform(lights);
        let mut photons: Vec<u16> = Vec::new();
        let (mut emitted, mut rounds_stored) = (0u64, Vec::new());
        for (i, round) in [20_000u64, 40_000, 80_000, 160_000].into_iter().enumerate() {
            let predicted = counts.predicted_yield(&guide, 0);
            let before = photons.len();
            for _ in 0..round {
                let mut u = [0f32; 5].map(|_| rng.next_f32());
                let cell = guide.place(0, &mut u, || rng.next_f32());
                assert_eq!(cell_of(&u), cell, "{u:?}");
                assert!(u.iter().all(|x| (0.0..1.0).contains(x)));
                let s = stores(&u);
                counts.add(0, cell, s);
                photons.extend(std::iter::repeat_n(cell, s as usize));
            }
            counts.add_round(&guide, &[round]);
            emitted += round;
            let landed = (photons.len() - before) as f64 / round as f64;
            // Each round lands what the last ones predict for its guide.
            if i > 0 {
                assert!((landed / predicted - 1.0).abs() < 0.05, "round {i}: {landed} landed, {predicted} predicted");
            }
            rounds_stored.push(landed);
            guide = EmissionGuide::from_counts(&counts);
        }
        // Uniform emission stores from 1/64 of the paths; guided rounds from 0.75 + 0.25/64.
        assert!((rounds_stored[0] - 1.0 / 64.0).abs() < 0.003, "{rounds_stored:?}");
        assert!((rounds_stored[3] - (0.75 + 0.25 / 64.0)).abs() < 0.01, "{rounds_stored:?}");
        // The photons' total power is uniform emission's (1/64 of the paths' power), and all
        // of them weigh the same (one live cell group, drawn alike in every round).
        let weights: Vec<f32> = photons.iter().map(|&c| counts.weight(0, c, emitted)).collect();
        let total = weights.iter().map(|&w| w as f64).sum::<f64>() / emitted as f64;
        assert!((total * 64.0 - 1.0).abs() < 0.01, "{total}");
        let (lo, hi) = weights.iter().fold((f32::MAX, 0f32), |(a, b), &w| (a.min(w), b.max(w)));
        assert!(hi / lo < 1.0001, "{lo} {hi}");
        // An unguided light keeps its numbers and draws nothing.
        let mut u = [0.3, 0.9, 0.1, 0.55, 0.7];
        assert_eq!(EmissionGuide::uniform(1).place(0, &mut u, || panic!("no draw")), cell_of(&[0.3, 0.9, 0.1, 0.55, 0.7]));
        assert_eq!(u, [0.3, 0.9, 0.1, 0.55, 0.7]);
    }
}
