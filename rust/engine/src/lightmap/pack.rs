//! Rectangle packing for lightmaps: a skyline bottom-left packer (Jylänki's "Skyline-BL"),
//! used both to pack one object's charts into its map and to pack objects into atlas pages.
//! Rectangles are placed largest first; a rectangle may be turned by 90° when that lies lower.
//! Deterministic: ties go to the lower, then the more leftward position, then the input order.

/// A rectangle to place, in whole texels (its footprint, gutter included).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Rect {
    pub w: u32,
    pub h: u32,
}

/// Where a rectangle went: its lower corner, and whether it was turned by 90° (then it
/// occupies `h × w`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Placement {
    pub x: u32,
    pub y: u32,
    pub turned: bool,
}

#[derive(Clone, Copy, Debug)]
struct Segment {
    x: u32,
    y: u32,
    w: u32,
}

/// The skyline of one bin.
struct Skyline {
    width: u32,
    height: u32,
    segments: Vec<Segment>,
}

impl Skyline {
    fn new(width: u32, height: u32) -> Self {
        Skyline { width, height, segments: vec![Segment { x: 0, y: 0, w: width }] }
    }

    /// The height a `w × h` rectangle would rest at with its left edge on segment `i`, if it
    /// fits there.
    fn rest_at(&self, i: usize, w: u32, h: u32) -> Option<u32> {
        let x = self.segments[i].x;
        if x + w > self.width {
            return None;
        }
        let (mut y, mut covered) = (0u32, 0u32);
        for s in &self.segments[i..] {
            y = y.max(s.y);
            if y + h > self.height {
                return None;
            }
            covered += s.w;
            if covered >= w {
                return Some(y);
            }
        }
        None
    }

    /// The best position for `r`: lowest top edge, then leftmost; upright before turned (when
    /// `turn` allows it).
    fn find(&self, r: Rect, turn: bool) -> Option<(usize, u32, bool)> {
        let mut best: Option<(u32, u32, usize, u32, bool)> = None;
        for i in 0..self.segments.len() {
            for (turned, w, h) in [(false, r.w, r.h), (true, r.h, r.w)] {
                if turned && (!turn || r.w == r.h) {
                    continue;
                }
                if let Some(y) = self.rest_at(i, w, h) {
                    let key = (y + h, self.segments[i].x);
                    if best.is_none_or(|b| key < (b.0, b.1)) {
                        best = Some((key.0, key.1, i, y, turned));
                    }
                }
            }
        }
        best.map(|b| (b.2, b.3, b.4))
    }

    /// Places a `w × h` rectangle at segment `i`, height `y`.
    fn add(&mut self, i: usize, y: u32, w: u32, h: u32) {
        let x = self.segments[i].x;
        let top = Segment { x, y: y + h, w };
        // Segments under the new one shrink from the left or vanish.
        let j = i;
        let end = x + w;
        while j < self.segments.len() && self.segments[j].x < end {
            let s = self.segments[j];
            let s_end = s.x + s.w;
            if s_end <= end {
                self.segments.remove(j);
            } else {
                self.segments[j] = Segment { x: end, y: s.y, w: s_end - end };
                break;
            }
        }
        self.segments.insert(i, top);
        // Neighbours of the same height merge.
        let mut k = 0;
        while k + 1 < self.segments.len() {
            if self.segments[k].y == self.segments[k + 1].y {
                self.segments[k].w += self.segments[k + 1].w;
                self.segments.remove(k + 1);
            } else {
                k += 1;
            }
        }
    }

    fn place(&mut self, r: Rect, turn: bool) -> Option<Placement> {
        let (i, y, turned) = self.find(r, turn)?;
        let x = self.segments[i].x;
        let (w, h) = if turned { (r.h, r.w) } else { (r.w, r.h) };
        self.add(i, y, w, h);
        Some(Placement { x, y, turned })
    }
}

/// The order rectangles are placed in: tallest (by their longer side) first, then widest,
/// then input order.
fn order(rects: &[Rect]) -> Vec<usize> {
    let mut idx: Vec<usize> = (0..rects.len()).collect();
    idx.sort_by_key(|&i| {
        let r = rects[i];
        (std::cmp::Reverse(r.w.max(r.h)), std::cmp::Reverse(r.w.min(r.h)), i)
    });
    idx
}

/// Packs every rectangle into one `width × height` bin, or `None` when they do not all fit.
/// `turn` allows turning rectangles by 90°.
pub fn pack(rects: &[Rect], width: u32, height: u32, turn: bool) -> Option<Vec<Placement>> {
    pack_into(rects, &[(width, height)], turn).map(|p| p.into_iter().map(|(_, pl)| pl).collect())
}

/// Packs every rectangle into the given bins (width, height), first fit in the bins' order, or
/// `None` when one does not fit any. Returns per rectangle its bin and placement.
pub fn pack_into(rects: &[Rect], bins: &[(u32, u32)], turn: bool) -> Option<Vec<(u32, Placement)>> {
    let mut bins: Vec<Skyline> = bins.iter().map(|&(w, h)| Skyline::new(w, h)).collect();
    let mut out = vec![(0, Placement { x: 0, y: 0, turned: false }); rects.len()];
    for i in order(rects) {
        out[i] = bins.iter_mut().enumerate().find_map(|(b, sky)| sky.place(rects[i], turn).map(|pl| (b as u32, pl)))?;
    }
    Some(out)
}

/// Packs every rectangle into as few `size × size` pages as it takes (first fit, in placement
/// order). Returns per rectangle its page and placement; a rectangle larger than a page gets
/// `None` (the caller shrinks it first). `turn` allows turning rectangles by 90°.
pub fn pack_pages(rects: &[Rect], size: u32, turn: bool) -> Vec<Option<(u32, Placement)>> {
    let mut pages: Vec<Skyline> = Vec::new();
    let mut out = vec![None; rects.len()];
    for i in order(rects) {
        let r = rects[i];
        let fits = if turn { r.w.max(r.h) <= size } else { r.w <= size && r.h <= size };
        if !fits {
            continue;
        }
        let placed = pages.iter_mut().enumerate().find_map(|(p, sky)| sky.place(r, turn).map(|pl| (p as u32, pl)));
        out[i] = placed.or_else(|| {
            let mut sky = Skyline::new(size, size);
            let pl = sky.place(r, turn)?;
            pages.push(sky);
            Some((pages.len() as u32 - 1, pl))
        });
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sampling::Rng;

    fn footprint(r: Rect, p: Placement) -> (u32, u32, u32, u32) {
        let (w, h) = if p.turned { (r.h, r.w) } else { (r.w, r.h) };
        (p.x, p.y, p.x + w, p.y + h)
    }

    fn assert_disjoint_and_inside(rects: &[Rect], placed: &[(u32, Placement)], size: u32) {
        for (i, (pa, a)) in placed.iter().enumerate() {
            let fa = footprint(rects[i], *a);
            assert!(fa.2 <= size && fa.3 <= size, "rect {i} leaves the bin: {fa:?}");
            for (j, (pb, b)) in placed.iter().enumerate().skip(i + 1) {
                let fb = footprint(rects[j], *b);
                let overlap = pa == pb && fa.0 < fb.2 && fb.0 < fa.2 && fa.1 < fb.3 && fb.1 < fa.3;
                assert!(!overlap, "rects {i} {fa:?} and {j} {fb:?} overlap");
            }
        }
    }

    #[test]
    fn random_rectangles_never_overlap_and_fill_well() {
        let mut rng = Rng::for_item(7, 1, 2);
        let rects: Vec<Rect> = (0..400).map(|_| Rect { w: 1 + (rng.next_f32() * 40.0) as u32, h: 1 + (rng.next_f32() * 40.0) as u32 }).collect();
        let area: u32 = rects.iter().map(|r| r.w * r.h).sum();
        let side = ((area as f32 / 0.8).sqrt()).ceil() as u32;
        let placed = pack(&rects, side, side, true).expect("80 % fill fits");
        assert_disjoint_and_inside(&rects, &placed.iter().map(|p| (0, *p)).collect::<Vec<_>>(), side);
        let pages = pack_pages(&rects, 128, true);
        let placed: Vec<(u32, Placement)> = pages.iter().map(|p| p.unwrap()).collect();
        assert_disjoint_and_inside(&rects, &placed, 128);
        let n_pages = placed.iter().map(|p| p.0).max().unwrap() + 1;
        let fill = area as f64 / (n_pages as f64 * 128.0 * 128.0);
        assert!(fill > 0.6, "{n_pages} pages, fill {fill}");
    }

    #[test]
    fn too_much_is_none_and_a_rectangle_larger_than_a_page_is_left_out() {
        assert!(pack(&[Rect { w: 5, h: 5 }; 5], 10, 10, true).is_none());
        assert!(pack(&[Rect { w: 5, h: 5 }; 4], 10, 10, true).is_some());
        // A 3 × 12 strip fits a 12 × 3 bin only turned.
        assert!(pack(&[Rect { w: 3, h: 12 }], 12, 3, true).unwrap()[0].turned);
        assert!(pack(&[Rect { w: 3, h: 12 }], 12, 3, false).is_none());
        let p = pack_pages(&[Rect { w: 9, h: 2 }, Rect { w: 3, h: 3 }], 8, true);
        assert!(p[0].is_none() && p[1].is_some());
    }
}
