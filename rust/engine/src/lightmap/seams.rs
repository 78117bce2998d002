//! Seams: mesh edges that the lightmap cuts into two charts. Both sides show the same surface,
//! but each is sampled by its own texels, so a renderer's bilinear lookups meet at a visible
//! step. [`find`] lists them, [`discontinuity`] measures the step and [`stitch`] closes it by
//! least squares over the texels that the lookups along the seams read (the approach of
//! Bakery's seam fixer): every other texel keeps its value.
//!
//! Only smooth seams are stitched: where the shading normals of the two sides differ (a box's
//! edge, a hard-shaded crease) the light is different on each side, and a step is right.

use crate::scene::Mesh;
use glam::{Vec2, Vec3};

/// A seam: one mesh edge as it lies in each of its two charts, in texel space (the image's
/// side times UV), `a[k]` and `b[k]` being the same end of the edge.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Seam {
    pub a: [Vec2; 2],
    pub b: [Vec2; 2],
    /// The chart of each side (side a's, side b's), numbered as [`charts`] numbers them.
    pub charts: [u32; 2],
}

/// The chart of a texel that no sample point measures (a gutter texel).
pub const NO_CHART: u32 = u32::MAX;

/// Two texel-space UVs closer than this (texels) are one point: the edge is not cut there.
const SAME_UV_TEXELS: f32 = 1e-3;
/// Shading normals this close (cosine) on both sides make an edge smooth.
const SMOOTH_COS: f32 = 0.999;
/// Lookups per texel of seam length, on each side.
const SAMPLES_PER_TEXEL: f32 = 2.0;
/// Most lookups along one seam.
const MAX_SAMPLES_PER_SEAM: usize = 4096;

/// A mesh edge shared by exactly two triangles: the triangles, and each one's vertices at the
/// edge's two ends (the end with the lower position first).
struct SharedEdge {
    tris: [u32; 2],
    ends: [[u32; 2]; 2],
}

/// Every edge of `mesh` that two triangles share, and only two (found by position, so the
/// vertices xatlas split along its cuts still meet). In triangle order.
fn shared_edges(mesh: &Mesh) -> Vec<SharedEdge> {
    let key = |v: u32| mesh.positions[v as usize].to_array().map(f32::to_bits);
    let mut edges: Vec<([[u32; 3]; 2], u32, u8)> = Vec::with_capacity(mesh.indices.len() * 3);
    for (t, tri) in mesh.indices.iter().enumerate() {
        for k in 0..3u8 {
            let (p, q) = (key(tri[k as usize]), key(tri[(k as usize + 1) % 3]));
            if p != q {
                edges.push(([p.min(q), p.max(q)], t as u32, k));
            }
        }
    }
    edges.sort_unstable();
    let mut shared = Vec::new();
    for group in edges.chunk_by(|x, y| x.0 == y.0) {
        let [(lo, t0, k0), (_, t1, k1)] = group else { continue };
        let ends = |t: u32, k: u8| {
            let tri = mesh.indices[t as usize];
            let (i, j) = (tri[k as usize], tri[(k as usize + 1) % 3]);
            if key(i) == lo[0] { [i, j] } else { [j, i] }
        };
        shared.push(SharedEdge { tris: [*t0, *t1], ends: [ends(*t0, *k0), ends(*t1, *k1)] });
    }
    shared
}

/// Whether the surface is smooth across `e`: the same shading normals at both ends on both
/// sides (the same geometric normal, for a flat-shaded mesh).
fn is_smooth(mesh: &Mesh, e: &SharedEdge) -> bool {
    match &mesh.normals {
        Some(ns) => (0..2).all(|k| ns[e.ends[0][k] as usize].dot(ns[e.ends[1][k] as usize]) >= SMOOTH_COS),
        None => geometric_normal(mesh, e.tris[0]).dot(geometric_normal(mesh, e.tris[1])) >= SMOOTH_COS,
    }
}

/// The edge's two sides in an `n × n` image (texel space), when the lightmap cuts it there:
/// their UVs differ (and are finite).
fn cut_ends(uv: &[Vec2], e: &SharedEdge, n: u32) -> Option<[[Vec2; 2]; 2]> {
    let [a, b] = e.ends.map(|side| side.map(|v| uv[v as usize] * n as f32));
    let split = a[0].distance(b[0]) >= SAME_UV_TEXELS || a[1].distance(b[1]) >= SAME_UV_TEXELS;
    (split && a.iter().chain(&b).all(|p| p.is_finite())).then_some([a, b])
}

/// The edge as a seam in an `n × n` image, when the lightmap cuts it (`charts`: each
/// triangle's chart).
fn as_seam(uv: &[Vec2], e: &SharedEdge, n: u32, charts: &[u32]) -> Option<Seam> {
    cut_ends(uv, e, n).map(|[a, b]| Seam { a, b, charts: e.tris.map(|t| charts[t as usize]) })
}

/// A group number per triangle of `mesh`: triangles that share an edge `joins` accepts are
/// one group (through any chain of such edges). Numbers are the lowest triangle of the group.
fn joined_by(mesh: &Mesh, joins: impl Fn(&SharedEdge) -> bool) -> Vec<u32> {
    fn root(parent: &mut [u32], mut t: u32) -> u32 {
        while parent[t as usize] != t {
            parent[t as usize] = parent[parent[t as usize] as usize];
            t = parent[t as usize];
        }
        t
    }
    let mut parent: Vec<u32> = (0..mesh.indices.len() as u32).collect();
    for e in shared_edges(mesh).iter().filter(|e| joins(e)) {
        let (a, b) = (root(&mut parent, e.tris[0]), root(&mut parent, e.tris[1]));
        parent[a.max(b) as usize] = a.min(b);
    }
    (0..parent.len() as u32).map(|t| root(&mut parent, t)).collect()
}

/// The charts of `mesh`'s lightmap in its `n × n` image, as a chart number per triangle:
/// triangles that share an edge the lightmap does not cut are one chart. Numbers are the lowest
/// triangle of the chart. Without lightmap UVs every triangle is its own chart.
pub fn charts(mesh: &Mesh, n: u32) -> Vec<u32> {
    match mesh.lightmap_uvs.as_deref() {
        Some(uv) => joined_by(mesh, |e| cut_ends(uv, e, n).is_none()),
        None => (0..mesh.indices.len() as u32).collect(),
    }
}

/// The smooth seams of `mesh` in its `n × n` image: edges shared by exactly two triangles
/// whose ends have different lightmap UVs on the two sides, and the same shading normals (the
/// geometric ones for a flat-shaded mesh). In triangle order; each side's chart from `charts`
/// (the mesh's [`charts`] in that image).
pub fn find(mesh: &Mesh, n: u32, charts: &[u32]) -> Vec<Seam> {
    let Some(uv) = mesh.lightmap_uvs.as_ref() else { return Vec::new() };
    shared_edges(mesh).iter().filter(|e| is_smooth(mesh, e)).filter_map(|e| as_seam(uv, e, n, charts)).collect()
}

/// The smooth pieces of `mesh`'s surface, as a piece number per triangle: triangles that meet
/// at a smooth edge inside one chart are one piece, and so are those across a smooth seam when
/// `across_seams` (the seam is stitched, so its two sides agree). A hard edge always parts
/// them. Numbers are the lowest triangle of the piece.
/// (`n`: the side of its image, for what counts as the same UV.)
pub fn smooth_pieces(mesh: &Mesh, n: u32, across_seams: bool) -> Vec<u32> {
    let uv = mesh.lightmap_uvs.as_deref().unwrap_or(&[]);
    joined_by(mesh, |e| is_smooth(mesh, e) && (across_seams || uv.is_empty() || cut_ends(uv, e, n).is_none()))
}

fn geometric_normal(mesh: &Mesh, t: u32) -> Vec3 {
    let [a, b, c] = mesh.indices[t as usize].map(|v| mesh.positions[v as usize]);
    (b - a).cross(c - a).normalize_or_zero()
}

/// The matching points of a seam: `(on side a, on side b)`, half a texel apart along the
/// longer side.
fn sample_points(s: &Seam) -> impl Iterator<Item = (Vec2, Vec2)> + '_ {
    let len = s.a[0].distance(s.a[1]).max(s.b[0].distance(s.b[1]));
    let m = ((len * SAMPLES_PER_TEXEL).ceil() as usize).clamp(1, MAX_SAMPLES_PER_SEAM);
    (0..m).map(move |i| {
        let t = (i as f32 + 0.5) / m as f32;
        (s.a[0].lerp(s.a[1], t), s.b[0].lerp(s.b[1], t))
    })
}

/// The texels (indices into the `n × n` image) and weights of a bilinear lookup at texel-space
/// point `q`, clamped to the image's edge as a GPU sampler clamps.
fn bilinear(q: Vec2, n: usize) -> Footprint {
    let f = q - Vec2::splat(0.5);
    let (x0, y0) = (f.x.floor(), f.y.floor());
    let (wx, wy) = (f.x - x0, f.y - y0);
    let clamp = |v: f32| (v.max(0.0) as usize).min(n - 1);
    let (xa, xb, ya, yb) = (clamp(x0), clamp(x0 + 1.0), clamp(y0), clamp(y0 + 1.0));
    [(ya * n + xa, (1.0 - wx) * (1.0 - wy)), (ya * n + xb, wx * (1.0 - wy)), (yb * n + xa, (1.0 - wx) * wy), (yb * n + xb, wx * wy)]
}

fn lookup(image: &[Vec3], n: usize, q: Vec2) -> Vec3 {
    bilinear(q, n).iter().map(|&(i, w)| image[i] * w).sum()
}

/// A bilinear lookup's texels (indices into the image) and weights.
type Footprint = [(usize, f32); 4];

/// One matching point of a seam: where it lies on each side, and each side's lookup.
struct Matched {
    a: Vec2,
    b: Vec2,
    wa: Footprint,
    wb: Footprint,
}

/// What the texels of an image hold before stitching: each one's kind, and the chart its sample
/// points lie on ([`NO_CHART`] for a gutter texel), numbered as the seams' charts are.
#[derive(Clone, Copy)]
pub struct Texels<'a> {
    pub kinds: &'a [TexelKind],
    pub charts: &'a [u32],
}

/// The matching points of `seams` in an `n`-wide image, without those whose lookup reads a
/// sealed texel or a measured texel of another chart than its side's. The second are where
/// charts lie closer than a texel in the image (Lightmap Pack's face-sized charts, small in
/// texels): such a lookup blends light of another part of the object, and moving that texel
/// to close the step would move that part's light, where Cycles' bake measures it as it is.
fn matched_points<'a>(seams: &'a [Seam], n: usize, texels: Texels<'a>) -> impl Iterator<Item = Matched> + 'a {
    let clear = move |f: &Footprint, chart: u32| {
        f.iter().all(|&(i, w)| w == 0.0 || texels.kinds[i] == TexelKind::Gutter || (texels.kinds[i] != TexelKind::Sealed && texels.charts[i] == chart))
    };
    seams.iter().flat_map(|s| sample_points(s).map(move |p| (s.charts, p))).filter_map(move |([ca, cb], (a, b))| {
        let (wa, wb) = (bilinear(a, n), bilinear(b, n));
        (clear(&wa, ca) && clear(&wb, cb)).then_some(Matched { a, b, wa, wb })
    })
}

/// The step across `seams` in `image` (`n` wide, holding `texels`): the mean over matching
/// points of the difference of the two sides' bilinear lookups, relative to the mean of the
/// lookups (both as the mean of R, G and B). Points that read a sealed texel, or a measured
/// texel of another chart, do not count. 0 without seams or light.
pub fn discontinuity(image: &[Vec3], n: usize, texels: Texels, seams: &[Seam]) -> f64 {
    let (mut diff, mut level) = (0.0f64, 0.0f64);
    for m in matched_points(seams, n, texels) {
        let (la, lb) = (lookup(image, n, m.a), lookup(image, n, m.b));
        diff += ((la - lb).abs().element_sum() / 3.0) as f64;
        level += ((la + lb).element_sum() / 6.0) as f64;
    }
    if level > 0.0 { diff / level } else { 0.0 }
}

/// What a texel of an image holds before stitching.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TexelKind {
    /// No sample points: dilation filled it, or nothing did.
    Gutter,
    /// Sample points on the part of it that a triangle covers, its centre uncovered.
    Partial,
    /// A triangle covers its centre: the texel a renderer's bake (Cycles') measures too.
    Covered,
    /// Every sample point is sealed (inside other geometry, or cut away by alpha): its 0 is
    /// not light that a step could be made of, so no seam lookup that reads it counts.
    Sealed,
}

impl TexelKind {
    /// How hard the texel holds on to its baked value against the seams pulling it: a gutter
    /// texel has no value of its own, a measured one moves only as far as closing the step
    /// needs (relative to a lookup's weights, which sum to 1).
    fn hold(self) -> f32 {
        match self {
            TexelKind::Gutter => 1e-3,
            TexelKind::Partial => 0.1,
            // Held ten times harder than a partial texel: on Suzanne (room_points, production)
            // 0.1 closed the step to 0.39 % but moved the net error against Cycles from 1.85 %
            // to 1.93 %; 1 closes it to 0.61 % at 1.86 %, and 10 to 0.75 % at 1.85 %.
            TexelKind::Covered | TexelKind::Sealed => 1.0,
        }
    }
}

/// Conjugate-gradient iterations, at most, and the residual (relative) at which they stop.
const MAX_ITERATIONS: usize = 400;
const TOLERANCE: f32 = 1e-6;
/// Solves, at most, while texels that left their range are pinned to it (see [`stitch`]).
const MAX_PIN_ROUNDS: usize = 8;

/// Closes the step across `seams` in `image` (`n` wide): the texels that the lookups along
/// the seams read take the values that minimise the squared difference of the two sides'
/// lookups plus, per texel, its squared change times its hold ([`TexelKind::hold`], from
/// `texels`). Every other texel keeps its value. Deterministic: sequential solves.
///
/// Each texel stays within the range of the measured values (covered and partial texels) that
/// the lookups reading it read: a texel a lookup weights lightly (a gutter texel at a chart's
/// edge) would otherwise take whatever value closes the step, many times the light around it
/// or below zero. A texel that leaves its range is pinned to its bound and the rest solved
/// again.
pub fn stitch(image: &mut [Vec3], n: usize, texels: Texels, seams: &[Seam]) {
    let kinds = texels.kinds;
    // One row per matching point: side a's weights minus side b's, on the free texels.
    let mut free: Vec<usize> = Vec::new();
    let mut rows: Vec<[(usize, f32); 8]> = Vec::new();
    for m in matched_points(seams, n, texels) {
        let mut row = [(0usize, 0.0f32); 8];
        for k in 0..4 {
            row[k] = m.wa[k];
            row[k + 4] = (m.wb[k].0, -m.wb[k].1);
        }
        free.extend(row.iter().map(|e| e.0));
        rows.push(row);
    }
    if rows.is_empty() {
        return;
    }
    free.sort_unstable();
    free.dedup();
    let var = |texel: usize| free.binary_search(&texel).unwrap();
    let (lo, hi) = ranges(&rows, image, kinds, free.len(), var);
    let rows: Vec<[(usize, f32); 8]> = rows.iter().map(|r| r.map(|(t, w)| (var(t), w))).collect();
    let hold: Vec<f32> = free.iter().map(|&t| kinds[t].hold()).collect();
    let baked_values: Vec<Vec3> = free.iter().map(|&t| image[t]).collect();
    // 1 where a texel's channel is still free, 0 where it is pinned to its range.
    let mut unpinned = vec![Vec3::ONE; free.len()];
    let mut x = baked_values.clone();
    for _ in 0..MAX_PIN_ROUNDS {
        x = solve(&rows, &hold, &baked_values, &x, &unpinned);
        let mut pinned_any = false;
        for k in 0..x.len() {
            let outside = (x[k].cmplt(lo[k]) | x[k].cmpgt(hi[k])) & unpinned[k].cmpgt(Vec3::ZERO);
            if outside.any() {
                x[k] = x[k].clamp(lo[k], hi[k]);
                unpinned[k] = Vec3::select(outside, Vec3::ZERO, unpinned[k]);
                pinned_any = true;
            }
        }
        if !pinned_any {
            break;
        }
    }
    for (k, &t) in free.iter().enumerate() {
        image[t] = x[k].clamp(lo[k], hi[k]);
    }
}

/// Per free texel (numbered by `var`), the smallest and largest value, per channel, of the
/// measured texels (covered or partial) in the rows that read it; where a row reads none, of
/// all the texels it reads.
fn ranges(rows: &[[(usize, f32); 8]], image: &[Vec3], kinds: &[TexelKind], vars: usize, var: impl Fn(usize) -> usize) -> (Vec<Vec3>, Vec<Vec3>) {
    let (mut lo, mut hi) = (vec![Vec3::splat(f32::INFINITY); vars], vec![Vec3::splat(f32::NEG_INFINITY); vars]);
    let measured = |t: usize| matches!(kinds[t], TexelKind::Covered | TexelKind::Partial);
    for row in rows {
        let any_measured = row.iter().any(|&(t, w)| w != 0.0 && measured(t));
        let (mut row_lo, mut row_hi) = (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY));
        for &(t, w) in row {
            if w != 0.0 && (measured(t) || !any_measured) {
                (row_lo, row_hi) = (row_lo.min(image[t]), row_hi.max(image[t]));
            }
        }
        for &(t, _) in row {
            let k = var(t);
            (lo[k], hi[k]) = (lo[k].min(row_lo), hi[k].max(row_hi));
        }
    }
    // A texel only zero weights read keeps its value.
    for k in 0..vars {
        if lo[k].x > hi[k].x {
            (lo[k], hi[k]) = (Vec3::splat(f32::NEG_INFINITY), Vec3::splat(f32::INFINITY));
        }
    }
    (lo, hi)
}

/// Solves (RᵀR + H) x = H x₀ by conjugate gradients from `start`, over the channels that
/// `unpinned` marks 1 (the others keep `start`'s value), for R, G and B at once (three
/// independent solves in step), where R has `rows` and H = diag(`hold`).
fn solve(rows: &[[(usize, f32); 8]], hold: &[f32], x0: &[Vec3], start: &[Vec3], unpinned: &[Vec3]) -> Vec<Vec3> {
    let apply = |x: &[Vec3]| -> Vec<Vec3> {
        let mut out: Vec<Vec3> = x.iter().zip(hold).map(|(v, h)| *v * *h).collect();
        for row in rows {
            let r: Vec3 = row.iter().map(|&(i, w)| x[i] * w).sum();
            for &(i, w) in row {
                out[i] += r * w;
            }
        }
        out
    };
    let dot = |a: &[Vec3], b: &[Vec3]| -> Vec3 { a.iter().zip(b).map(|(p, q)| *p * *q).sum() };
    let mut x = start.to_vec();
    let b: Vec<Vec3> = x0.iter().zip(hold).map(|(v, h)| *v * *h).collect();
    let ax = apply(&x);
    // Residuals and directions live on the unpinned channels only.
    let mut r: Vec<Vec3> = b.iter().zip(&ax).zip(unpinned).map(|((p, q), m)| (*p - *q) * *m).collect();
    let mut p = r.clone();
    let mut rr = dot(&r, &r);
    let stop = dot(&b, &b) * TOLERANCE * TOLERANCE;
    for _ in 0..MAX_ITERATIONS {
        if rr.cmple(stop).all() {
            break;
        }
        let ap: Vec<Vec3> = apply(&p).iter().zip(unpinned).map(|(v, m)| *v * *m).collect();
        let pap = dot(&p, &ap);
        // A channel that has converged (or is all zero) stops moving.
        let alpha = Vec3::select(pap.cmpgt(Vec3::ZERO) & rr.cmpgt(stop), rr / pap, Vec3::ZERO);
        for i in 0..x.len() {
            x[i] += p[i] * alpha;
            r[i] -= ap[i] * alpha;
        }
        let next = dot(&r, &r);
        let beta = Vec3::select(rr.cmpgt(Vec3::ZERO), next / rr, Vec3::ZERO);
        for i in 0..p.len() {
            p[i] = r[i] + p[i] * beta;
        }
        rr = next;
    }
    x
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A strip of two quads whose middle edge lies in two charts: the left quad maps to texels
    /// x ∈ [1, 5], the right one to x ∈ [9, 13], both y ∈ [1, 5] of a 16 × 16 image.
    fn split_strip() -> Mesh {
        let p = |x: f32, y: f32| Vec3::new(x, y, 0.0);
        let positions = vec![p(0.0, 0.0), p(1.0, 0.0), p(1.0, 1.0), p(0.0, 1.0), p(1.0, 0.0), p(2.0, 0.0), p(2.0, 1.0), p(1.0, 1.0)];
        let t = |x: f32, y: f32| Vec2::new(x, y) / 16.0;
        let lightmap_uvs = vec![t(1.0, 1.0), t(5.0, 1.0), t(5.0, 5.0), t(1.0, 5.0), t(9.0, 1.0), t(13.0, 1.0), t(13.0, 5.0), t(9.0, 5.0)];
        Mesh {
            name: "strip".into(),
            positions,
            normals: Some(vec![Vec3::Z; 8]),
            lightmap_uvs: Some(lightmap_uvs),
            indices: vec![[0, 1, 2], [0, 2, 3], [4, 5, 6], [4, 6, 7]],
            material_indices: vec![0; 4],
            ..Default::default()
        }
    }

    /// An `n × n` image for [`split_strip`]: the left chart 1.0 and the right one 3.0, dilated
    /// over the whole image; texels in y ∈ 1..5 and x ∈ 1..5 (chart 0) or 9..13 (chart 2)
    /// covered, the rest gutter.
    fn strip_image(n: usize) -> (Vec<Vec3>, Vec<TexelKind>, Vec<u32>) {
        let image = (0..n * n).map(|i| Vec3::splat(if i % n < 8 { 1.0 } else { 3.0 })).collect();
        let chart = |i: usize| match ((1..5).contains(&(i / n)), i % n) {
            (true, 1..5) => 0,
            (true, 9..13) => 2,
            _ => NO_CHART,
        };
        let charts: Vec<u32> = (0..n * n).map(chart).collect();
        let kinds = charts.iter().map(|&c| if c == NO_CHART { TexelKind::Gutter } else { TexelKind::Covered }).collect();
        (image, kinds, charts)
    }

    #[test]
    fn the_split_edge_is_the_one_seam_with_its_ends_matched() {
        assert_eq!(charts(&split_strip(), 16), [0, 0, 2, 2]);
        let seams = find(&split_strip(), 16, &charts(&split_strip(), 16));
        assert_eq!(seams.len(), 1);
        let s = seams[0];
        assert_eq!([s.charts[0].min(s.charts[1]), s.charts[0].max(s.charts[1])], [0, 2]);
        // The edge from (1, 0) to (1, 1): x = 5 on the left chart, x = 9 on the right.
        let ends: Vec<(Vec2, Vec2)> = (0..2).map(|k| (s.a[k], s.b[k])).collect();
        for (a, b) in ends {
            assert_eq!(a.y, b.y);
            assert_eq!([a.x.min(b.x), a.x.max(b.x)], [5.0, 9.0]);
        }
    }

    #[test]
    fn a_hard_edge_is_not_a_seam() {
        let mut m = split_strip();
        m.normals = Some([Vec3::Z; 4].into_iter().chain([Vec3::X; 4]).collect());
        assert!(find(&m, 16, &charts(&m, 16)).is_empty());
    }

    #[test]
    fn stitching_closes_the_step_and_leaves_the_interior() {
        let n = 16;
        let seams = find(&split_strip(), n as u32, &charts(&split_strip(), n as u32));
        let (mut image, kinds, charts) = strip_image(n);
        let texels = Texels { kinds: &kinds, charts: &charts };
        let before = discontinuity(&image, n, texels, &seams);
        assert!((before - 1.0).abs() < 1e-6, "{before}");
        let original = image.clone();
        stitch(&mut image, n, texels, &seams);
        let after = discontinuity(&image, n, texels, &seams);
        assert!(after < 0.01, "{before} -> {after}");
        // Texels two or more columns away from either side of the seam do not move.
        for i in 0..n * n {
            let x = i % n;
            if !(3..=6).contains(&x) && !(8..=10).contains(&x) {
                assert_eq!(image[i], original[i], "texel {i}");
            }
        }
    }

    #[test]
    fn a_lightly_read_gutter_texel_stays_within_the_light_around_it() {
        // The left chart's edge at x = 4.55: its lookups read covered texel 4 at 0.95 and gutter
        // texel 5 at 0.05; the right chart's read gutter texel 8 and covered texel 9 at 0.5.
        // Closing the step from gutter texels alone would take texel 8 to −1 (or texel 5 to 41).
        let n = 16;
        let mut mesh = split_strip();
        let uvs = mesh.lightmap_uvs.as_mut().unwrap();
        uvs[1].x = 4.55 / 16.0;
        uvs[2].x = 4.55 / 16.0;
        let seams = find(&mesh, n as u32, &charts(&mesh, n as u32));
        assert_eq!(seams.len(), 1);
        let (mut image, kinds, charts) = strip_image(n);
        let texels = Texels { kinds: &kinds, charts: &charts };
        let before = discontinuity(&image, n, texels, &seams);
        stitch(&mut image, n, texels, &seams);
        let after = discontinuity(&image, n, texels, &seams);
        for (i, v) in image.iter().enumerate() {
            assert!(v.min_element() >= 1.0 && v.max_element() <= 3.0, "texel {i}: {v}");
        }
        assert!(after < 0.5 * before, "{before} -> {after}");
    }

    #[test]
    fn a_texel_of_another_chart_beside_a_seam_keeps_its_value() {
        // Texel column 5, just outside the left chart's edge at x = 5, is covered by a third
        // chart (another part of the object, packed a texel away): every lookup on the left
        // side reads it, so none can measure the step, and nothing moves. Counted as the left
        // chart's (as every texel was before charts were told apart), it is pulled towards the
        // right side's 3.0.
        let n = 16;
        let seams = find(&split_strip(), n as u32, &charts(&split_strip(), n as u32));
        let (mut image, mut kinds, mut charts) = strip_image(n);
        for y in 1..5 {
            kinds[y * n + 5] = TexelKind::Covered;
            charts[y * n + 5] = 7;
        }
        let original = image.clone();
        let texels = Texels { kinds: &kinds, charts: &charts };
        assert_eq!(discontinuity(&image, n, texels, &seams), 0.0);
        stitch(&mut image, n, texels, &seams);
        assert_eq!(image, original);
        for y in 1..5 {
            charts[y * n + 5] = 0;
        }
        stitch(&mut image, n, Texels { kinds: &kinds, charts: &charts }, &seams);
        assert!(image[n + 5].x > 1.0, "{:?}", image[n + 5]);
    }
}
