//! Shape-aware packing of charts: each chart is described by its column profile (per column
//! of texels, the lowest and highest row it covers, gutter included) and dropped, like a
//! Tetris piece, onto the height map of what is already placed, at the column and in the
//! orientation (four quarter turns) where its top ends lowest. Irregular charts nest into
//! each other's outlines, where packing their bounding rectangles would leave the corners
//! empty (on Crytek Sponza a third of a chart's rectangle is empty on average).

/// One orientation of a shape: per column, the rows `(lowest, highest)` it covers, or `None`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Profile {
    pub columns: Vec<Option<(u32, u32)>>,
}

impl Profile {
    /// Texels it covers.
    pub fn area(&self) -> u64 {
        self.columns.iter().flatten().map(|(b, t)| (t - b + 1) as u64).sum()
    }
}

/// Where a shape went: its column profile's origin and the orientation used (0–3 quarter
/// turns, an index into the shape's profiles).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Dropped {
    pub x: u32,
    pub y: u32,
    pub orientation: u8,
}

/// A bin being filled: per column, the first free row above what was dropped in.
#[derive(Clone, Debug)]
pub struct Bin {
    top: Vec<u32>,
    height: u32,
    /// Texels the dropped profiles cover (gutters included).
    used: u64,
}

impl Bin {
    pub fn new(width: u32, height: u32) -> Self {
        Bin { top: vec![0; width as usize], height, used: 0 }
    }

    /// Texels not yet covered by a dropped profile: no more than this can still go in.
    pub fn room(&self) -> u64 {
        (self.top.len() as u64 * self.height as u64).saturating_sub(self.used)
    }

    /// Drops one shape (its profiles in up to four orientations) where its top ends lowest;
    /// `None`, with the bin unchanged, when it does not fit. Ties go to less waste under the
    /// shape, then the leftmost column, then the lower orientation.
    pub fn drop(&mut self, shape: &[Profile]) -> Option<Dropped> {
        let width = self.top.len();
        let mut best: Option<((u32, u64, u32, u8), u32)> = None;
        for (o, p) in shape.iter().enumerate() {
            let w = p.columns.len();
            if w == 0 || w > width {
                continue;
            }
            let rows = p.columns.iter().flatten().map(|(_, t)| t + 1).max().unwrap_or(0);
            'columns: for x in 0..=(width - w) {
                // A position whose top would end above the best one (or the bin) cannot win:
                // stop adding columns as soon as it does. Nor can one that ends level with a
                // best of no waste from a column no further left.
                let limit = match best {
                    None => self.height,
                    Some(((end, 0, bx, _), _)) if x as u32 >= bx => end.saturating_sub(1),
                    Some(((end, ..), _)) => end,
                };
                let mut y = 0u32;
                for (c, col) in p.columns.iter().enumerate() {
                    if let Some((b, _)) = col {
                        y = y.max(self.top[x + c].saturating_sub(*b));
                        if y + rows > limit {
                            continue 'columns;
                        }
                    }
                }
                // The area left empty under the shape.
                let waste: u64 = p.columns.iter().enumerate().filter_map(|(c, col)| col.map(|(b, _)| (y + b - self.top[x + c].min(y + b)) as u64)).sum();
                let key = (y + rows, waste, x as u32, o as u8);
                if best.is_none_or(|b| key < b.0) {
                    best = Some((key, y));
                }
            }
        }
        let ((_, _, x, o), y) = best?;
        let p = &shape[o as usize];
        for (c, col) in p.columns.iter().enumerate() {
            if let Some((_, t)) = col {
                self.top[x as usize + c] = self.top[x as usize + c].max(y + t + 1);
            }
        }
        self.used += p.area();
        Some(Dropped { x, y, orientation: o })
    }
}

/// The order shapes are dropped in: largest (first orientation's area) first, then by index.
pub fn largest_first(shapes: &[Vec<Profile>]) -> Vec<usize> {
    let mut order: Vec<usize> = (0..shapes.len()).collect();
    order.sort_by_key(|&i| (std::cmp::Reverse(shapes[i].first().map_or(0, Profile::area)), i));
    order
}

/// Drops every shape (its profiles in up to four orientations) into a `width × height` bin,
/// largest first; `None` when one does not fit. Deterministic (see [`Bin::drop`]).
pub fn drop_pack(shapes: &[Vec<Profile>], width: u32, height: u32) -> Option<Vec<Dropped>> {
    let mut bin = Bin::new(width, height);
    let mut out = vec![Dropped { x: 0, y: 0, orientation: 0 }; shapes.len()];
    for i in largest_first(shapes) {
        out[i] = bin.drop(&shapes[i])?;
    }
    Some(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rect(w: u32, h: u32) -> Profile {
        Profile { columns: vec![Some((0, h - 1)); w as usize] }
    }

    /// A right triangle's staircase: column c covers rows 0..=(w-1-c).
    fn stairs(w: u32) -> Profile {
        Profile { columns: (0..w).map(|c| Some((0, w - 1 - c))).collect() }
    }

    fn turned(p: &Profile) -> Profile {
        // 180°: columns reversed, rows mirrored within the shape's height.
        let h = p.columns.iter().flatten().map(|(_, t)| *t).max().unwrap_or(0);
        Profile { columns: p.columns.iter().rev().map(|c| c.map(|(b, t)| (h - t, h - b))).collect() }
    }

    #[test]
    fn two_triangles_nest_into_a_square() {
        let tri = stairs(8);
        let shapes = vec![vec![tri.clone(), turned(&tri)], vec![tri.clone(), turned(&tri)]];
        // Two 8-stair triangles make an 8 × 9 block only when one is turned onto the other.
        let placed = drop_pack(&shapes, 8, 9).expect("they nest");
        assert_ne!(placed[0].orientation, placed[1].orientation);
        assert!(drop_pack(&[vec![tri.clone()], vec![tri.clone()]], 8, 9).is_none(), "upright twins do not nest");
    }

    #[test]
    fn rectangles_stack_and_never_overlap() {
        let shapes: Vec<Vec<Profile>> = (1..20).map(|k| vec![rect(1 + k % 5, 1 + k % 3)]).collect();
        let placed = drop_pack(&shapes, 12, 64).unwrap();
        let mut grid = vec![vec![false; 12]; 64];
        for (s, d) in shapes.iter().zip(&placed) {
            for (c, col) in s[0].columns.iter().enumerate() {
                let (b, t) = col.unwrap();
                for r in b..=t {
                    let cell = &mut grid[(d.y + r) as usize][d.x as usize + c];
                    assert!(!*cell, "overlap at {} {}", d.x as usize + c, d.y + r);
                    *cell = true;
                }
            }
        }
        assert!(drop_pack(&shapes, 12, 3).is_none());
    }
}
