//! Atlas pages: the charts of every baked object packed into as few `size × size` pages as
//! they need, the last page as small as what it holds allows. Charts the bake made move and
//! turn one by one, so they nest between other objects' charts; an object with its own
//! lightmap UVs moves whole (its used rectangle, rescaled and moved, upright, never re-cut).
//! An object's charts stay on one page: a glTF material points at one texture. Nothing here
//! fails: an object larger than a page is scaled down onto one, and the caller says so.

use super::drop::{largest_first, Bin, Dropped, Profile};
use super::layout::{profile, profiles, ChartShape, MIN_MAP_SIZE};
use glam::Vec2;

/// One object to put on pages.
#[derive(Clone, Copy, Debug)]
pub struct AtlasInput<'a> {
    /// Per vertex, its UV in the object's own map ([0, 1], image convention).
    pub uvs: &'a [Vec2],
    pub indices: &'a [[u32; 3]],
    /// The side of its own map, texels.
    pub resolution: u32,
    /// Its charts may move apart and turn (the bake made its UVs); otherwise it moves whole.
    pub loose_charts: bool,
}

/// The page UV of an object moved whole: own UV × `scale` + `offset` (image convention).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct UvTransform {
    pub scale: f32,
    pub offset: Vec2,
}

/// Where an object went.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AtlasPlacement {
    pub page: u32,
    /// Page texels per texel of its own map: 1, or less when it did not fit a page.
    pub texel_scale: f32,
    /// For an object moved whole, its transform (charts placed one by one have none).
    pub transform: Option<UvTransform>,
}

/// Every object's place on the pages.
#[derive(Clone, Debug)]
pub struct AtlasLayout {
    pub objects: Vec<AtlasPlacement>,
    /// Per object, per vertex, its page UV (image convention).
    pub uvs: Vec<Vec<Vec2>>,
    /// Per object, the part of its page it owns: its rectangle when moved whole, else the page.
    pub bounds: Vec<[Vec2; 2]>,
    /// The objects scaled down to fit a page.
    pub shrunk: Vec<usize>,
    /// Every page's side, texels.
    pub sides: Vec<u32>,
}

/// An object cut into the pieces that move: its charts, or its used rectangle.
struct Pieces {
    shapes: Vec<ChartShape>,
    /// For an object moved whole: its used rectangle in its own map (UV).
    rect: Option<[Vec2; 2]>,
    /// Texels of the page per texel of its own map.
    scale: f32,
    profiles: Vec<Vec<Profile>>,
    /// The order its pieces drop in, and their area.
    order: Vec<usize>,
    area: u64,
}

impl Pieces {
    fn new(input: &AtlasInput, loose: bool) -> Pieces {
        let (shapes, rect) = if loose { (charts_of(input), None) } else { whole(input) };
        Pieces { shapes, rect, scale: 0.0, profiles: Vec::new(), order: Vec::new(), area: 0 }
    }

    fn set_scale(&mut self, scale: f32) {
        self.scale = scale;
        self.profiles = if self.rect.is_some() { self.shapes.iter().map(|c| vec![profile(c, scale, 0)]).collect() } else { profiles(&self.shapes, scale) };
        self.order = largest_first(&self.profiles);
        self.area = self.profiles.iter().map(|p| p[0].area()).sum();
    }

    /// Drops every piece into `bin`, which changes only when all of them fit.
    fn drop_into(&self, bin: &mut Bin) -> Option<Vec<Dropped>> {
        if bin.room() < self.area {
            return None;
        }
        let mut trial = bin.clone();
        let mut out = vec![Dropped { x: 0, y: 0, orientation: 0 }; self.shapes.len()];
        for &i in &self.order {
            out[i] = trial.drop(&self.profiles[i])?;
        }
        *bin = trial;
        Some(out)
    }

    fn fits_empty(&self, size: u32) -> bool {
        self.drop_into(&mut Bin::new(size, size)).is_some()
    }
}

/// An object's charts: the sets of triangles joined in its own map through shared vertices or
/// vertices at the same UV (a mesh whose vertices are split by normals or polygon corners has
/// several at one point of a chart; two charts never touch), each at its map's texel scale.
fn charts_of(input: &AtlasInput) -> Vec<ChartShape> {
    let mut parent: Vec<u32> = (0..input.uvs.len() as u32).collect();
    fn find(parent: &mut [u32], mut v: u32) -> u32 {
        while parent[v as usize] != v {
            parent[v as usize] = parent[parent[v as usize] as usize];
            v = parent[v as usize];
        }
        v
    }
    fn join(parent: &mut [u32], a: u32, b: u32) {
        let (a, b) = (find(parent, a), find(parent, b));
        parent[a.max(b) as usize] = a.min(b);
    }
    for t in input.indices {
        join(&mut parent, t[0], t[1]);
        join(&mut parent, t[0], t[2]);
    }
    let mut at_uv = std::collections::HashMap::new();
    for (v, uv) in input.uvs.iter().enumerate() {
        let first = *at_uv.entry(uv.to_array().map(f32::to_bits)).or_insert(v as u32);
        join(&mut parent, first, v as u32);
    }
    // Charts in the order of their first triangle.
    let mut chart_of_root = vec![u32::MAX; input.uvs.len()];
    let mut members: Vec<(Vec<[u32; 3]>, Vec<u32>)> = Vec::new();
    let mut local_of = vec![u32::MAX; input.uvs.len()];
    for t in input.indices {
        let root = find(&mut parent, t[0]) as usize;
        if chart_of_root[root] == u32::MAX {
            chart_of_root[root] = members.len() as u32;
            members.push((Vec::new(), Vec::new()));
        }
        let (tris, verts) = &mut members[chart_of_root[root] as usize];
        let local = t.map(|v| {
            if local_of[v as usize] == u32::MAX {
                local_of[v as usize] = verts.len() as u32;
                verts.push(v);
            }
            local_of[v as usize]
        });
        tris.push(local);
    }
    let res = input.resolution as f32;
    members
        .into_iter()
        .map(|(triangles, vertices)| {
            let texels: Vec<Vec2> = vertices.iter().map(|&v| input.uvs[v as usize] * res).collect();
            let lo = texels.iter().fold(Vec2::splat(f32::INFINITY), |a, p| a.min(*p));
            let local: Vec<Vec2> = texels.iter().map(|p| *p - lo).collect();
            let extent = local.iter().fold(Vec2::ZERO, |a, p| a.max(*p));
            ChartShape { vertices, local, extent, triangles }
        })
        .collect()
}

/// An object moved whole: the rectangle its triangles' UVs span within [0, 1], as one piece.
fn whole(input: &AtlasInput) -> (Vec<ChartShape>, Option<[Vec2; 2]>) {
    let (lo, hi) = input.indices.iter().flatten().fold((Vec2::splat(f32::INFINITY), Vec2::splat(f32::NEG_INFINITY)), |(lo, hi), &i| {
        (lo.min(input.uvs[i as usize]), hi.max(input.uvs[i as usize]))
    });
    let lo = lo.max(Vec2::ZERO).min(Vec2::ONE);
    let hi = hi.min(Vec2::ONE).max(lo);
    let e = (hi - lo) * input.resolution as f32;
    let local = vec![Vec2::ZERO, Vec2::new(e.x, 0.0), e, Vec2::new(0.0, e.y)];
    let rect = ChartShape { vertices: Vec::new(), local, extent: e, triangles: vec![[0, 1, 2], [0, 2, 3]] };
    (vec![rect], Some([lo, hi]))
}

/// The largest scale ≤ 1 at which `p` fits an empty page (bisection).
fn shrink_to_fit(p: &mut Pieces, size: u32) -> bool {
    p.set_scale(1.0);
    if p.fits_empty(size) {
        return true;
    }
    let (mut lo, mut hi) = (0.0f32, 1.0f32);
    p.set_scale(0.0);
    if !p.fits_empty(size) {
        return false;
    }
    while hi - lo > 1e-3 * hi {
        let mid = 0.5 * (lo + hi);
        p.set_scale(mid);
        if p.fits_empty(size) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    p.set_scale(lo);
    true
}

/// First fit of the objects, in `order`, over `bins`; with `open` (a side), new bins of that
/// side open when none holds an object. Returns each object's bin and drops, or the first
/// object that found no bin.
fn first_fit(pieces: &[Pieces], order: &[usize], bins: &mut Vec<Bin>, open: Option<u32>) -> Result<Vec<(u32, Vec<Dropped>)>, usize> {
    let mut out: Vec<Option<(u32, Vec<Dropped>)>> = vec![None; pieces.len()];
    for &i in order {
        let found = bins.iter_mut().enumerate().find_map(|(b, bin)| pieces[i].drop_into(bin).map(|d| (b as u32, d)));
        out[i] = Some(match (found, open) {
            (Some(f), _) => f,
            (None, Some(side)) => {
                let mut bin = Bin::new(side, side);
                let d = pieces[i].drop_into(&mut bin).ok_or(i)?;
                bins.push(bin);
                (bins.len() as u32 - 1, d)
            }
            (None, None) => return Err(i),
        });
    }
    Ok(out.into_iter().map(|o| o.expect("first fit places every object or fails")).collect())
}

/// Gives `p` the largest scale ≤ 1 at which it fits an empty page; an object with more charts
/// than their gutters leave room for moves whole instead.
fn fit_page(p: &mut Pieces, input: &AtlasInput, size: u32) {
    if !shrink_to_fit(p, size) {
        *p = Pieces::new(input, false);
        shrink_to_fit(p, size);
    }
}

/// The first fit's pages with its last page's objects dropped again, alone, into the smallest
/// side that holds them (bisection over multiples of 4 texels); that side.
fn last_page_alone(pieces: &[Pieces], order: &[usize], mut placed: Vec<(u32, Vec<Dropped>)>, last: u32, size: u32) -> (Vec<(u32, Vec<Dropped>)>, u32) {
    let on_last: Vec<usize> = order.iter().copied().filter(|&i| placed[i].0 == last).collect();
    let alone = |side: u32| {
        let mut bin = Bin::new(side, side);
        on_last.iter().map(|&i| pieces[i].drop_into(&mut bin)).collect::<Option<Vec<_>>>()
    };
    // None smaller: they stay as the first fit dropped them onto a full-size page.
    let (mut lo, mut hi) = (MIN_MAP_SIZE / 4, size / 4);
    let mut smallest = None;
    while lo < hi {
        let mid = (lo + hi) / 2;
        match alone(mid * 4) {
            Some(drops) => (hi, smallest) = (mid, Some(drops)),
            None => lo = mid + 1,
        }
    }
    match smallest {
        Some(drops) => {
            for (&i, d) in on_last.iter().zip(drops) {
                placed[i].1 = d;
            }
            (placed, hi * 4)
        }
        None => (placed, size),
    }
}

/// Packs `objects` onto `size × size` pages (the last one as small as its content allows).
pub fn place_on_pages(objects: &[AtlasInput], size: u32) -> AtlasLayout {
    // Charts that filled their own map fit an empty page at least as wide (checked when the
    // first fit finds one that does not); bigger objects are fitted first.
    let mut pieces: Vec<Pieces> = objects
        .iter()
        .map(|input| {
            let mut p = Pieces::new(input, input.loose_charts);
            if input.resolution + 4 <= size {
                p.set_scale(1.0);
            } else {
                fit_page(&mut p, input, size);
            }
            p
        })
        .collect();
    let (first, full, order) = loop {
        let mut order: Vec<usize> = (0..pieces.len()).collect();
        order.sort_by_key(|&i| (std::cmp::Reverse(pieces[i].area), i));
        let mut full = Vec::new();
        match first_fit(&pieces, &order, &mut full, Some(size)) {
            Ok(first) => break (first, full, order),
            Err(i) => fit_page(&mut pieces[i], &objects[i], size),
        }
    };
    let shrunk: Vec<usize> = (0..pieces.len()).filter(|&i| pieces[i].scale < 1.0).collect();
    let last = full.len().saturating_sub(1) as u32;
    let (mut placed, mut last_size) = last_page_alone(&pieces, &order, first, last, size);
    // Then a smaller last page, if one is offered every object first, biggest first, with the
    // full pages taking what it cannot hold: filling the full pages first leaves the last page
    // the objects that no longer fitted there, often big ones, which set its size. Sides from
    // the one found down, in doubling steps, then bisected (multiples of 4 texels).
    let with_last = |side: u32| {
        let mut bins: Vec<Bin> = std::iter::once(Bin::new(side, side)).chain((0..last).map(|_| Bin::new(size, size))).collect();
        // Bin 0 is the small page, the last page; bin k the full page k − 1.
        first_fit(&pieces, &order, &mut bins, None).ok().map(|p| p.into_iter().map(|(b, d)| (if b == 0 { last } else { b - 1 }, d)).collect::<Vec<_>>())
    };
    let (mut lo, mut hi) = (MIN_MAP_SIZE / 4, last_size / 4);
    let mut step = 4;
    while hi > lo {
        let probe = hi.saturating_sub(step).max(lo);
        match with_last(probe * 4) {
            Some(p) => (hi, last_size, placed, step) = (probe, probe * 4, p, step * 2),
            None => {
                lo = probe + 1;
                break;
            }
        }
    }
    while lo < hi {
        let mid = (lo + hi) / 2;
        match with_last(mid * 4) {
            Some(p) => (hi, last_size, placed) = (mid, mid * 4, p),
            None => lo = mid + 1,
        }
    }
    let sides: Vec<u32> = (0..=last).map(|p| if p == last { last_size } else { size }).collect();
    let mut layout = AtlasLayout { objects: Vec::new(), uvs: Vec::new(), bounds: Vec::new(), shrunk, sides };
    for ((input, p), (page, drops)) in objects.iter().zip(&pieces).zip(placed) {
        let side = layout.sides[page as usize] as f32;
        let (uvs, transform, bounds) = match p.rect {
            Some([lo, hi]) => {
                let corner = p.shapes[0].placed(0, p.scale, drops[0]);
                let t = UvTransform { scale: p.scale * input.resolution as f32 / side, offset: corner / side - lo * p.scale * input.resolution as f32 / side };
                let uvs = input.uvs.iter().map(|uv| *uv * t.scale + t.offset).collect();
                (uvs, Some(t), [lo * t.scale + t.offset, hi * t.scale + t.offset])
            }
            None => {
                let mut uvs = vec![Vec2::ZERO; input.uvs.len()];
                for (c, d) in p.shapes.iter().zip(&drops) {
                    for (k, &v) in c.vertices.iter().enumerate() {
                        uvs[v as usize] = c.placed(k, p.scale, *d) / side;
                    }
                }
                (uvs, None, [Vec2::ZERO, Vec2::ONE])
            }
        };
        layout.objects.push(AtlasPlacement { page, texel_scale: p.scale, transform });
        layout.uvs.push(uvs);
        layout.bounds.push(bounds);
    }
    layout
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lightmap::layout::{place_charts, Size};
    use crate::testing::lumpy_sphere;

    /// A blob unwrapped by xatlas into its own map at `density` texels per unit.
    fn unwrapped_blob(radius: f32, density: f32) -> (Vec<Vec2>, Vec<[u32; 3]>, u32) {
        let tris = lumpy_sphere(glam::Vec3::ZERO, radius, 12, 24, 3);
        // Welded, so that xatlas cuts charts larger than a triangle.
        let mut index_of = std::collections::HashMap::new();
        let mut positions: Vec<glam::Vec3> = Vec::new();
        let indices: Vec<[u32; 3]> = tris
            .iter()
            .map(|t| t.map(|p| *index_of.entry(p.to_array().map(f32::to_bits)).or_insert_with(|| {
                positions.push(p);
                positions.len() as u32 - 1
            })))
            .collect();
        let mut c = crate::lightmap::charts::compute("blob", &positions, &indices, density).unwrap();
        c.compact();
        let placed = place_charts(&c, Size::Density(density), true);
        (placed.uvs, c.indices, placed.resolution)
    }

    /// Per page, the object owning each texel centre its triangles cover; panics when two share one.
    fn owners(layout: &AtlasLayout, objects: &[AtlasInput]) -> Vec<Vec<Option<usize>>> {
        let mut pages: Vec<Vec<Option<usize>>> = layout.sides.iter().map(|&s| vec![None; (s * s) as usize]).collect();
        for (i, o) in objects.iter().enumerate() {
            let n = layout.sides[layout.objects[i].page as usize];
            for t in o.indices {
                let p = t.map(|v| layout.uvs[i][v as usize] * n as f32);
                let d = (p[1] - p[0]).perp_dot(p[2] - p[0]);
                if d == 0.0 {
                    continue;
                }
                let (lo, hi) = (p[0].min(p[1]).min(p[2]).floor(), p[0].max(p[1]).max(p[2]).ceil());
                assert!(lo.min_element() >= 0.0 && hi.max_element() <= n as f32, "object {i} leaves its page: {lo} {hi}");
                for y in lo.y as u32..hi.y as u32 {
                    for x in lo.x as u32..hi.x as u32 {
                        let c = Vec2::new(x as f32 + 0.5, y as f32 + 0.5);
                        let (l1, l2) = ((c - p[0]).perp_dot(p[2] - p[0]) / d, (p[1] - p[0]).perp_dot(c - p[0]) / d);
                        if l1 >= 0.0 && l2 >= 0.0 && l1 + l2 <= 1.0 {
                            let cell = &mut pages[layout.objects[i].page as usize][(y * n + x) as usize];
                            assert!(cell.is_none_or(|c| c == i), "objects {cell:?} and {i} share texel ({x}, {y})");
                            *cell = Some(i);
                        }
                    }
                }
            }
        }
        // The gutter: GUTTER_TEXELS empty texels between any two objects' covered texels.
        let g = crate::lightmap::layout::GUTTER_TEXELS as i64;
        for (page, cells) in pages.iter().enumerate() {
            let n = layout.sides[page] as i64;
            for (k, c) in cells.iter().enumerate() {
                let Some(i) = c else { continue };
                let (x, y) = (k as i64 % n, k as i64 / n);
                for (dx, dy) in (-g..=g).flat_map(|dx| (-g..=g).map(move |dy| (dx, dy))) {
                    let (u, v) = (x + dx, y + dy);
                    if u >= 0 && v >= 0 && u < n && v < n {
                        let other = cells[(v * n + u) as usize];
                        assert!(other.is_none_or(|o| o == *i), "objects {i} and {other:?} are {dx}, {dy} texels apart on page {page}");
                    }
                }
            }
        }
        pages
    }

    fn square(res: u32) -> (Vec<Vec2>, Vec<[u32; 3]>, u32) {
        (vec![Vec2::ZERO, Vec2::X, Vec2::ONE, Vec2::Y], vec![[0, 1, 2], [0, 2, 3]], res)
    }

    #[test]
    fn charts_of_many_objects_share_pages_without_sharing_a_texel() {
        let blobs: Vec<_> = [(1.0, 12.0), (0.5, 12.0), (2.0, 10.0), (0.3, 20.0), (1.5, 8.0)].iter().map(|&(r, d)| unwrapped_blob(r, d)).collect();
        let own = [square(40), square(100), square(16)];
        let objects: Vec<AtlasInput> = blobs
            .iter()
            .map(|(uvs, indices, resolution)| AtlasInput { uvs, indices, resolution: *resolution, loose_charts: true })
            .chain(own.iter().map(|(uvs, indices, resolution)| AtlasInput { uvs, indices, resolution: *resolution, loose_charts: false }))
            .collect();
        let layout = place_on_pages(&objects, 128);
        assert!(layout.sides.len() >= 2, "{:?}", layout.sides);
        assert!(layout.sides.iter().all(|&s| s <= 128 && s % 4 == 0));
        assert_eq!(layout.shrunk, Vec::<usize>::new());
        let owned = owners(&layout, &objects);
        for (i, o) in objects.iter().enumerate() {
            let p = layout.objects[i];
            assert!(owned[p.page as usize].contains(&Some(i)), "object {i} has no texel");
            // Charts keep their size on the page; an object with its own UVs keeps its layout
            // under one transform, inside its bounds.
            assert_eq!(p.texel_scale, 1.0);
            assert_eq!(p.transform.is_some(), !o.loose_charts);
            if let Some(t) = p.transform {
                let side = layout.sides[p.page as usize] as f32;
                assert!((t.scale * side - o.resolution as f32).abs() < 1e-3);
                for (uv, page_uv) in o.uvs.iter().zip(&layout.uvs[i]) {
                    assert!((*uv * t.scale + t.offset - *page_uv).length() < 1e-6);
                    assert!(page_uv.cmpge(layout.bounds[i][0] - 1e-6).all() && page_uv.cmple(layout.bounds[i][1] + 1e-6).all());
                }
            }
            // Every chart moved rigidly: edge lengths in texels are kept.
            let side = layout.sides[p.page as usize] as f32;
            for t in o.indices {
                for k in 0..3 {
                    let (a, b) = (t[k] as usize, t[(k + 1) % 3] as usize);
                    let before = (o.uvs[a] - o.uvs[b]).length() * o.resolution as f32;
                    let after = (layout.uvs[i][a] - layout.uvs[i][b]).length() * side;
                    assert!((before - after).abs() < 1e-3 * before.max(1.0), "object {i}: an edge of {before} texels became {after}");
                }
            }
        }
        // The same input gives the same layout.
        let again = place_on_pages(&objects, 128);
        assert_eq!(again.uvs, layout.uvs);
        assert_eq!(again.sides, layout.sides);
    }

    #[test]
    fn a_chart_whose_corners_are_split_vertices_moves_as_one() {
        // Two triangles of one chart that share no vertex index, only the UVs of two corners
        // (a mesh split by normals); a second chart beside them.
        let uvs = [(0.1, 0.1), (0.5, 0.1), (0.5, 0.5), (0.1, 0.1), (0.5, 0.5), (0.1, 0.5), (0.7, 0.7), (0.9, 0.7), (0.9, 0.9)].map(|(x, y)| Vec2::new(x, y));
        let indices = [[0, 1, 2], [3, 4, 5], [6, 7, 8]];
        let object = [AtlasInput { uvs: &uvs, indices: &indices, resolution: 40, loose_charts: true }];
        assert_eq!(charts_of(&object[0]).len(), 2);
        let layout = place_on_pages(&object, 64);
        let page = &layout.uvs[0];
        assert_eq!((page[0], page[2]), (page[3], page[4]), "the chart came apart");
        owners(&layout, &object);
    }

    #[test]
    fn an_object_larger_than_a_page_shrinks_onto_one() {
        let big = unwrapped_blob(4.0, 16.0);
        let own = square(300);
        let objects = [
            AtlasInput { uvs: &big.0, indices: &big.1, resolution: big.2, loose_charts: true },
            AtlasInput { uvs: &own.0, indices: &own.1, resolution: own.2, loose_charts: false },
        ];
        assert!(big.2 > 128, "the blob's map is {}", big.2);
        let layout = place_on_pages(&objects, 128);
        assert_eq!(layout.shrunk, vec![0, 1]);
        assert!(layout.objects.iter().all(|p| p.texel_scale < 1.0 && p.texel_scale > 0.0));
        assert_eq!(layout.sides.len(), 2);
        owners(&layout, &objects);
    }
}
