//! Map sizes and placement: how big each object's lightmap is (from its texel density, or
//! forced) and where its charts go in it ([`super::atlas`] puts them on atlas pages). Nothing
//! here fails: charts that do not fit make the map grow, and the caller reports it.

use super::charts::Charts;
use super::drop::{drop_pack, Dropped, Profile};
use glam::{Vec2, Vec3};

/// Smallest map side texel density gives an object (texels).
pub const MIN_MAP_SIZE: u32 = 16;
/// Largest map side texel density gives an object (texels); above it the density drops.
pub const MAX_MAP_SIZE: u32 = 4096;
/// Empty texels kept between charts, so that dilation and bilinear filtering never mix them.
pub const GUTTER_TEXELS: u32 = 2;
/// Fill a first guess of the map side assumes (the packer typically reaches 85–90 %).
const FIRST_GUESS_FILL: f32 = 0.8;

/// How big a map should be.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Size {
    /// Texels per metre on the surface.
    Density(f32),
    /// Exactly this many texels per side (charts are scaled to fit).
    Fixed(u32),
}

/// A side rounded up to a multiple of 4 (what block-compressed textures want), at least
/// [`MIN_MAP_SIZE`].
pub fn round_side(x: f32) -> u32 {
    let n = if x.is_finite() { x.ceil().clamp(1.0, 1e6) as u32 } else { MIN_MAP_SIZE };
    n.div_ceil(4).max(1) * 4
}

/// The side of a map at `density` texels per metre for a surface of `area` m² whose lightmap
/// UVs cover `uv_area` of the unit square: the density then holds on the surface. Clamped to
/// [`MIN_MAP_SIZE`, `MAX_MAP_SIZE`].
pub fn side_for_density(density: f32, area: f64, uv_area: f64) -> u32 {
    if !(uv_area > 0.0 && area > 0.0) {
        return MIN_MAP_SIZE;
    }
    round_side(density * (area / uv_area).sqrt() as f32).clamp(MIN_MAP_SIZE, MAX_MAP_SIZE)
}

/// The world-space area of a mesh's triangles, m².
pub fn world_area(positions: &[Vec3], indices: &[[u32; 3]]) -> f64 {
    indices
        .iter()
        .map(|t| {
            let [a, b, c] = t.map(|i| positions[i as usize]);
            0.5 * (b - a).cross(c - a).length() as f64
        })
        .sum()
}

/// The area of a mesh's triangles in UV space, in units of the unit square.
pub fn uv_area(uvs: &[Vec2], indices: &[[u32; 3]]) -> f64 {
    indices
        .iter()
        .map(|t| {
            let [p, q, r] = t.map(|i| uvs[i as usize]);
            0.5 * (q - p).perp_dot(r - p).abs() as f64
        })
        .sum()
}

/// One chart ready to place: its vertices (turned to their smallest bounding rectangle by the
/// unwrap; kept as they lie by the atlas) moved to start at 0, their extent (texels), and its
/// triangles over the local vertices.
pub(super) struct ChartShape {
    pub(super) vertices: Vec<u32>,
    pub(super) local: Vec<Vec2>,
    pub(super) extent: Vec2,
    pub(super) triangles: Vec<[u32; 3]>,
}

impl ChartShape {
    /// Where vertex `k` of the chart lands (texels of its bin) when the chart, at `scale`, was
    /// dropped at `d`.
    pub(super) fn placed(&self, k: usize, scale: f32, d: Dropped) -> Vec2 {
        Vec2::new(d.x as f32, d.y as f32) + (orient(self.local[k] * scale, self.extent * scale, d.orientation) + Vec2::ONE)
    }
}

/// A chart vertex `q` (local, scaled) in quarter-turn orientation `o` of a chart whose scaled
/// extent is `e`: still in `[0, e]` (or `[0, e.yx]` when turned by 90° or 270°).
fn orient(q: Vec2, e: Vec2, o: u8) -> Vec2 {
    match o {
        0 => q,
        1 => Vec2::new(e.y - q.y, q.x),
        2 => Vec2::new(e.x - q.x, e.y - q.y),
        _ => Vec2::new(q.y, e.x - q.x),
    }
}

/// The rows `[lo, hi]` (texel units) triangle `t` spans within the column slab `[x0, x1]`,
/// if it reaches into it.
fn slab_rows(t: [Vec2; 3], x0: f32, x1: f32) -> Option<(f32, f32)> {
    let (mut lo, mut hi) = (f32::INFINITY, f32::NEG_INFINITY);
    let mut add = |y: f32| {
        lo = lo.min(y);
        hi = hi.max(y);
    };
    for i in 0..3 {
        let (a, b) = (t[i], t[(i + 1) % 3]);
        if a.x >= x0 && a.x <= x1 {
            add(a.y);
        }
        for x in [x0, x1] {
            if (a.x - x) * (b.x - x) < 0.0 {
                add(a.y + (b.y - a.y) * (x - a.x) / (b.x - a.x));
            }
        }
    }
    (lo <= hi).then_some((lo, hi))
}

/// A chart's column profile in orientation `o` at `scale`: the texels its triangles touch,
/// grown by one texel all round (the gutter: two charts' covered texels stay two apart), on
/// a grid whose texel (1, 1) starts at the oriented chart's origin.
pub(super) fn profile(c: &ChartShape, scale: f32, o: u8) -> Profile {
    let e = c.extent * scale;
    let e = if o % 2 == 1 { Vec2::new(e.y, e.x) } else { e };
    let w = e.x.ceil() as usize + 3;
    let mut cols: Vec<Option<(i64, i64)>> = vec![None; w];
    for t in &c.triangles {
        let p = t.map(|v| orient(c.local[v as usize] * scale, c.extent * scale, o) + Vec2::ONE);
        let (x_lo, x_hi) = (p[0].x.min(p[1].x).min(p[2].x), p[0].x.max(p[1].x).max(p[2].x));
        for x in (x_lo.floor().max(0.0) as usize)..=(x_hi.ceil() as usize).min(w - 1) {
            if let Some((lo, hi)) = slab_rows(p, x as f32, x as f32 + 1.0) {
                let (r0, r1) = (lo.floor() as i64, (hi.ceil() as i64 - 1).max(lo.floor() as i64));
                let col = &mut cols[x];
                *col = Some(col.map_or((r0, r1), |(a, b)| (a.min(r0), b.max(r1))));
            }
        }
    }
    // Grown by one texel: each column takes its neighbours' rows, one further up and down.
    let grown: Vec<Option<(u32, u32)>> = (0..w)
        .map(|x: usize| {
            let near = cols[x.saturating_sub(1)..(x + 2).min(w)].iter().flatten().copied();
            near.fold(None, |acc: Option<(i64, i64)>, (a, b)| Some(acc.map_or((a, b), |(p, q)| (p.min(a), q.max(b)))))
                .map(|(a, b)| ((a - 1).max(0) as u32, (b + 1).max(0) as u32))
        })
        .collect();
    Profile { columns: grown }
}

pub(super) fn profiles(shapes: &[ChartShape], scale: f32) -> Vec<Vec<Profile>> {
    shapes.iter().map(|c| (0..4).map(|o| profile(c, scale, o)).collect()).collect()
}

/// The angle that turns `points` into their smallest-area bounding rectangle (rotating
/// calipers over the convex hull).
fn min_area_angle(points: &[Vec2]) -> f32 {
    let mut pts: Vec<Vec2> = points.to_vec();
    pts.sort_by(|a, b| a.x.total_cmp(&b.x).then(a.y.total_cmp(&b.y)));
    pts.dedup();
    if pts.len() < 3 {
        return 0.0;
    }
    // Andrew's monotone chain.
    let mut hull: Vec<Vec2> = Vec::with_capacity(pts.len() + 1);
    for pass in 0..2 {
        let start = hull.len();
        let iter: Box<dyn Iterator<Item = &Vec2>> = if pass == 0 { Box::new(pts.iter()) } else { Box::new(pts.iter().rev()) };
        for &p in iter {
            while hull.len() >= start + 2 && (hull[hull.len() - 1] - hull[hull.len() - 2]).perp_dot(p - hull[hull.len() - 2]) <= 0.0 {
                hull.pop();
            }
            hull.push(p);
        }
        hull.pop();
    }
    let mut best = (f32::INFINITY, 0.0f32);
    for i in 0..hull.len() {
        let e = hull[(i + 1) % hull.len()] - hull[i];
        if e.length_squared() == 0.0 {
            continue;
        }
        let angle = -e.y.atan2(e.x);
        let (s, c) = angle.sin_cos();
        let (mut lo, mut hi) = (Vec2::splat(f32::INFINITY), Vec2::splat(f32::NEG_INFINITY));
        for p in &hull {
            let q = Vec2::new(c * p.x - s * p.y, s * p.x + c * p.y);
            lo = lo.min(q);
            hi = hi.max(q);
        }
        let area = (hi - lo).x * (hi - lo).y;
        if area < best.0 * (1.0 - 1e-5) {
            best = (area, angle);
        }
    }
    best.1
}

fn chart_shapes(charts: &Charts) -> Vec<ChartShape> {
    let mut members: Vec<Vec<u32>> = vec![Vec::new(); charts.count as usize];
    let mut seen = vec![false; charts.uvs.len()];
    for t in &charts.indices {
        for &v in t {
            if !std::mem::replace(&mut seen[v as usize], true) {
                members[charts.chart[v as usize] as usize].push(v);
            }
        }
    }
    let mut tris: Vec<Vec<[u32; 3]>> = vec![Vec::new(); charts.count as usize];
    for t in &charts.indices {
        tris[charts.chart[t[0] as usize] as usize].push(*t);
    }
    members
        .into_iter()
        .zip(tris)
        .filter(|(m, _)| !m.is_empty())
        .map(|(vertices, global)| {
            let local_of: std::collections::HashMap<u32, u32> = vertices.iter().enumerate().map(|(i, &v)| (v, i as u32)).collect();
            let triangles = global.iter().map(|t| t.map(|v| local_of[&v])).collect();
            let pts: Vec<Vec2> = vertices.iter().map(|&v| charts.uvs[v as usize]).collect();
            let (s, c) = min_area_angle(&pts).sin_cos();
            let mut local: Vec<Vec2> = pts.iter().map(|p| Vec2::new(c * p.x - s * p.y, s * p.x + c * p.y)).collect();
            let lo = local.iter().fold(Vec2::splat(f32::INFINITY), |a, p| a.min(*p));
            local.iter_mut().for_each(|p| *p -= lo);
            let extent = local.iter().fold(Vec2::ZERO, |a, p| a.max(*p));
            ChartShape { vertices, local, extent, triangles }
        })
        .collect()
}

/// An object's charts placed in its map.
#[derive(Clone, Debug)]
pub struct PlacedCharts {
    /// Per vertex of the [`Charts`], its UV in [0, 1] (image convention).
    pub uvs: Vec<Vec2>,
    pub resolution: u32,
    /// The scale the charts got (1 at the requested density).
    pub scale: f32,
}

/// Places `charts` (texel units at the requested density) into a square map: with
/// `Size::Density`, the smallest map that holds them (scaled down past [`MAX_MAP_SIZE`]);
/// with `Size::Fixed(n)`, scaled to fill `n × n`, or larger when even tiny charts do not fit.
/// `tight`: at the requested density, pack into the rectangle of least area at the map's
/// bottom left instead of filling the square (for objects that go onto atlas pages, where
/// only their used rectangle takes room).
pub fn place_charts(charts: &Charts, size: Size, tight: bool) -> PlacedCharts {
    let shapes = chart_shapes(charts);
    let unit = profiles(&shapes, 1.0);
    let area: f64 = unit.iter().map(|p| p[0].columns.iter().flatten().map(|(b, t)| (t - b + 1) as f64).sum::<f64>()).sum();
    let widest = unit.iter().map(|p| p.iter().map(|q| q.columns.len()).min().unwrap_or(1)).max().unwrap_or(1) as u32;
    let (scale, side, placed) = match size {
        Size::Density(_) if tight => {
            // Strips of a few widths around the square's; the least used area wins.
            let base = (area / FIRST_GUESS_FILL as f64).sqrt();
            let best = [0.7, 0.85, 1.0, 1.2, 1.5]
                .iter()
                .filter_map(|f| {
                    let width = ((base * f).ceil() as u32).max(widest);
                    let placed = drop_pack(&unit, width, u32::MAX / 4)?;
                    let (w, h) = used(&unit, &placed);
                    Some((w as u64 * h as u64, w.max(h), placed))
                })
                .filter(|b| b.1 <= MAX_MAP_SIZE)
                .min_by_key(|b| b.0);
            match best {
                Some((_, side, placed)) => (1.0, round_side(side as f32), placed),
                None => fit(&shapes, MAX_MAP_SIZE),
            }
        }
        Size::Density(_) => {
            let mut side = round_side((area / FIRST_GUESS_FILL as f64).sqrt() as f32).max(round_side(widest as f32));
            loop {
                if side > MAX_MAP_SIZE {
                    break fit(&shapes, MAX_MAP_SIZE);
                }
                if let Some(p) = drop_pack(&unit, side, side) {
                    break (1.0, side, p);
                }
                side = round_side(side as f32 * 1.05);
            }
        }
        Size::Fixed(n) => fit(&shapes, n),
    };
    let mut uvs = vec![Vec2::ZERO; charts.uvs.len()];
    for (c, d) in shapes.iter().zip(&placed) {
        for (k, &v) in c.vertices.iter().enumerate() {
            uvs[v as usize] = c.placed(k, scale, *d) / side as f32;
        }
    }
    PlacedCharts { uvs, resolution: side, scale }
}

/// The width and height the dropped shapes take.
fn used(shapes: &[Vec<Profile>], placed: &[Dropped]) -> (u32, u32) {
    shapes.iter().zip(placed).fold((0, 0), |(w, h), (p, d)| {
        let prof = &p[d.orientation as usize];
        let top = prof.columns.iter().flatten().map(|(_, t)| d.y + t + 1).max().unwrap_or(d.y);
        (w.max(d.x + prof.columns.len() as u32), h.max(top))
    })
}

/// The largest scale at which the charts fit an `n × n` map (bisection), growing the map when
/// not even the smallest charts fit.
fn fit(shapes: &[ChartShape], n: u32) -> (f32, u32, Vec<Dropped>) {
    let total: f32 = shapes.iter().map(|c| c.extent.x * c.extent.y).sum::<f32>().max(1e-12);
    let try_at = |scale: f32, side: u32| drop_pack(&profiles(shapes, scale), side, side);
    let mut side = n;
    loop {
        // Upper bound: the charts' own area filling the map.
        let mut hi = (side as f32 * side as f32 / total).sqrt();
        let mut lo = 0.0f32;
        if let Some(p) = try_at(0.0, side) {
            let mut best = (0.0, p);
            for _ in 0..20 {
                let mid = 0.5 * (lo + hi);
                match try_at(mid, side) {
                    Some(p) => {
                        lo = mid;
                        best = (mid, p);
                    }
                    None => hi = mid,
                }
                if hi - lo < 1e-3 * hi {
                    break;
                }
            }
            return (best.0, side, best.1);
        }
        side = round_side(side as f32 * 1.25);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sides_follow_the_square_root_of_the_area_and_are_clamped() {
        assert_eq!(side_for_density(20.0, 1.0, 1.0), 20);
        assert_eq!(side_for_density(20.0, 4.0, 1.0), 40);
        assert_eq!(side_for_density(20.0, 16.0, 1.0), 80);
        // Half the square covered: the map grows by √2 to keep the density.
        assert_eq!(side_for_density(20.0, 1.0, 0.5), 32);
        assert_eq!(side_for_density(20.0, 1e-6, 1.0), MIN_MAP_SIZE);
        assert_eq!(side_for_density(20.0, 1e9, 1.0), MAX_MAP_SIZE);
        assert_eq!(round_side(17.2), 20);
    }

    #[test]
    fn the_smallest_rectangle_of_a_turned_square_is_upright() {
        let (s, c) = 0.3f32.sin_cos();
        let pts: Vec<Vec2> = [(0.0, 0.0), (2.0, 0.0), (2.0, 1.0), (0.0, 1.0)].iter().map(|&(x, y)| Vec2::new(c * x - s * y, s * x + c * y)).collect();
        let a = min_area_angle(&pts);
        let (s, c) = a.sin_cos();
        let q: Vec<Vec2> = pts.iter().map(|p| Vec2::new(c * p.x - s * p.y, s * p.x + c * p.y)).collect();
        let lo = q.iter().fold(Vec2::splat(9.0), |a, p| a.min(*p));
        let hi = q.iter().fold(Vec2::splat(-9.0), |a, p| a.max(*p));
        assert!(((hi - lo).x * (hi - lo).y - 2.0).abs() < 1e-4, "{lo} {hi}");
    }
}
