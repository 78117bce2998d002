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
    fn area(&self) -> u64 {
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

/// Drops every shape (its profiles in up to four orientations) into a `width × height` bin,
/// largest first; `None` when one does not fit. Deterministic: ties go to less waste under
/// the shape, then the leftmost column, then the lower orientation.
pub fn drop_pack(shapes: &[Vec<Profile>], width: u32, height: u32) -> Option<Vec<Dropped>> {
    let mut order: Vec<usize> = (0..shapes.len()).collect();
    order.sort_by_key(|&i| (std::cmp::Reverse(shapes[i].first().map_or(0, Profile::area)), i));
    let mut top = vec![0u32; width as usize];
    let mut out = vec![Dropped { x: 0, y: 0, orientation: 0 }; shapes.len()];
    for i in order {
        let mut best: Option<((u32, u64, u32, u8), u32)> = None;
        for (o, p) in shapes[i].iter().enumerate() {
            let w = p.columns.len();
            if w == 0 || w > width as usize {
                continue;
            }
            for x in 0..=(width as usize - w) {
                let y = p.columns.iter().enumerate().filter_map(|(c, col)| col.map(|(b, _)| top[x + c].saturating_sub(b))).max().unwrap_or(0);
                let end = p.columns.iter().filter_map(|col| col.map(|(_, t)| y + t + 1)).max().unwrap_or(y);
                if end > height {
                    continue;
                }
                // The area left empty under the shape.
                let waste: u64 = p.columns.iter().enumerate().filter_map(|(c, col)| col.map(|(b, _)| (y + b - top[x + c].min(y + b)) as u64)).sum();
                let key = (end, waste, x as u32, o as u8);
                if best.is_none_or(|b| key < b.0) {
                    best = Some((key, y));
                }
            }
        }
        let ((_, _, x, o), y) = best?;
        for (c, col) in shapes[i][o as usize].columns.iter().enumerate() {
            if let Some((_, t)) = col {
                top[x as usize + c] = top[x as usize + c].max(y + t + 1);
            }
        }
        out[i] = Dropped { x, y, orientation: o };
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
