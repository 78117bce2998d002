//! Rasterises each object's lightmap UVs: every texel whose centre a triangle covers gets
//! sample points spread over the part of the texel's central half that lies on that triangle
//! (the footprint Cycles' bake averages, measured: a square ±¼ texel around the centre, and
//! of it only the part on the triangle under the centre, `scripts/cycles_footprint.py`);
//! texels that triangles only partly cover (chart borders) get the sample points of a full-texel
//! grid that land on a triangle, so bilinear filtering at chart edges reads light, not black.
//! Points where alpha cuts the surface away are dropped; a texel that loses them all is searched
//! again on finer grids, so that a sliver of leaf in it is lit as in Cycles.

use crate::render_scene::RenderScene;
use crate::sampling::Rng;
use super::maps::{MapPlan, PlannedObject};
use crate::error::Result;
use crate::progress::Progress;
use crate::scene::Scene;
use glam::{Vec2, Vec3};

/// A point on a surface where light is estimated.
#[derive(Clone, Copy, Debug)]
pub struct SamplePoint {
    pub p: Vec3,
    /// Shading normal (unit), the side the lightmap shows.
    pub ns: Vec3,
    /// The mean normal the material's normal map gives over the point's share of its texel
    /// ([`RenderScene::mapped_normal`]: length ≤ 1); `ns` where there is no map. Direct light
    /// and the irradiance cache's records are turned to it.
    pub nm: Vec3,
    /// Geometric normal oriented like `ns`.
    pub ng: Vec3,
    pub offset: f32,
    pub prim: u32,
    /// World-space length of one texel edge here, metres.
    pub texel_world: f32,
    /// Another object's surface lies on this point face to face (a block resting on the
    /// ground, the floor under it): no light reaches it. Or the surface is cut away here by its
    /// alpha: nothing is there to light. Either way the point reads 0, as in Cycles' bake.
    pub sealed: bool,
}

impl SamplePoint {
    /// Whether a normal map turns this point's normal.
    #[inline]
    pub fn is_mapped(&self) -> bool {
        self.nm != self.ns
    }

    /// The map's mean normal as a unit direction and its length (`ns` and 1 without a map): a
    /// value known at `ns` and its rotation gradient turns to the direction and scales by the
    /// length; one with no direction known (a photon-density estimate) only scales.
    #[inline]
    pub fn mapped_direction(&self) -> (Vec3, f32) {
        let len = self.mapped_length();
        if !self.is_mapped() || len == 0.0 { (self.ns, len) } else { (self.nm / len, len) }
    }

    /// The length of the map's mean normal, 1 without a map.
    #[inline]
    pub fn mapped_length(&self) -> f32 {
        if self.is_mapped() { self.nm.length() } else { 1.0 }
    }
}

#[derive(Clone, Copy, Debug)]
pub struct Texel {
    pub x: u32,
    pub y: u32,
    /// Range of this texel's points in [`LightmapLayout::samples`].
    pub first: u32,
    pub count: u32,
    /// Whether a triangle covers the texel's centre (a texel Cycles bakes too).
    pub covered: bool,
}

/// The baked texels of one object.
#[derive(Clone, Debug)]
pub struct ObjectLayout {
    /// Index into `Scene::meshes`.
    pub object: u32,
    /// Index into the plan's images (the object's own map, or its atlas page).
    pub image: u32,
    pub name: String,
    /// The side of its image, texels.
    pub resolution: u32,
    /// In row-major order (by y, then x), each texel once.
    pub texels: Vec<Texel>,
    /// Each triangle's lightmap chart in this image ([`crate::lightmap::seams::charts`]).
    pub charts: Vec<u32>,
    /// The object's triangles that overlap each texel, texel after texel: those of
    /// `texels[i]` are `texel_triangles[texel_triangles_first[i]..texel_triangles_first[i + 1]]`
    /// (kept so that a texel can be rasterised again, finer: [`FineTexels`]).
    pub texel_triangles: Vec<u32>,
    pub texel_triangles_first: Vec<u32>,
}

impl ObjectLayout {
    /// The index in `texels` of the texel at (x, y) of the image, if it is baked.
    pub fn texel_at(&self, x: u32, y: u32) -> Option<usize> {
        let n = self.resolution as u64;
        self.texels.binary_search_by_key(&(y as u64 * n + x as u64), |t| t.y as u64 * n + t.x as u64).ok()
    }

    /// The object's triangles that overlap `texels[i]`.
    pub fn triangles_of(&self, i: usize) -> &[u32] {
        &self.texel_triangles[self.texel_triangles_first[i] as usize..self.texel_triangles_first[i + 1] as usize]
    }
}

#[derive(Clone, Debug, Default)]
pub struct LightmapLayout {
    pub objects: Vec<ObjectLayout>,
    pub samples: Vec<SamplePoint>,
}

/// Barycentrics of `p` in the 2D triangle `(a, b, c)`; `None` for a degenerate triangle.
/// Twice the signed UV area of a triangle, when it is non-zero and finite (a triangle that
/// can hold texels).
fn usable_uv_area(a: Vec2, b: Vec2, c: Vec2) -> Option<f32> {
    Some((b - a).perp_dot(c - a)).filter(|d| *d != 0.0 && d.is_finite())
}

fn barycentric(p: Vec2, a: Vec2, b: Vec2, c: Vec2) -> Option<Vec3> {
    let den = usable_uv_area(a, b, c)?;
    let (v0, v1, v2) = (b - a, c - a, p - a);
    let l1 = v2.perp_dot(v1) / den;
    let l2 = v0.perp_dot(v2) / den;
    Some(Vec3::new(1.0 - l1 - l2, l1, l2))
}

const INSIDE_EPS: f32 = -1e-6;

fn inside(b: Vec3) -> bool {
    b.x >= INSIDE_EPS && b.y >= INSIDE_EPS && b.z >= INSIDE_EPS
}

/// Area of the part of triangle `(a, b, c)` inside the square `[0, n]²` (Sutherland–Hodgman).
fn area_inside_square(tri: [Vec2; 3], n: f32) -> f32 {
    let mut poly: Vec<Vec2> = tri.to_vec();
    // Each edge of the square as (axis, bound, keep-below).
    for (axis, bound, below) in [(0usize, 0.0f32, false), (0, n, true), (1, 0.0, false), (1, n, true)] {
        let keep = |p: Vec2| if below { p[axis] <= bound } else { p[axis] >= bound };
        let mut out = Vec::with_capacity(poly.len() + 1);
        for i in 0..poly.len() {
            let (p, q) = (poly[i], poly[(i + 1) % poly.len()]);
            if keep(p) {
                out.push(p);
            }
            if keep(p) != keep(q) {
                let t = (bound - p[axis]) / (q[axis] - p[axis]);
                out.push(p + (q - p) * t);
            }
        }
        poly = out;
        if poly.is_empty() {
            return 0.0;
        }
    }
    let twice: f32 = (0..poly.len()).map(|i| poly[i].perp_dot(poly[(i + 1) % poly.len()])).sum();
    0.5 * twice.abs()
}

/// Largest refinement of a texel's grid where its owner holds only part of the footprint: the
/// grid's side grows to at most this many times its own.
const FOOTPRINT_REFINE_MAX: usize = 4;

/// The share of the central half-texel square around `center` (texel units) that triangle
/// `uv` covers.
fn footprint_share(uv: &[Vec2; 3], center: Vec2) -> f32 {
    let corner = center - Vec2::splat(0.25);
    area_inside_square(uv.map(|q| q - corner), 0.5) / 0.25
}

/// The closest point of the triangle in barycentric terms: clamp and renormalise.
fn clamp_barycentric(b: Vec3) -> Vec3 {
    let c = b.max(Vec3::ZERO);
    let s = c.x + c.y + c.z;
    if s > 0.0 {
        c / s
    } else {
        Vec3::splat(1.0 / 3.0)
    }
}

/// How far inside its triangle every sample point is kept, in texels: a point on an edge may lie
/// on the line where a floor meets a wall, and rays leaving it can pass the wall's edge to its
/// far side (sunlight leaking in along the foot of a closed room's wall). Grid points can fall
/// on an edge.
const EDGE_MARGIN_TEXELS: f32 = 0.02;
/// ... and at least this many ray offsets inside, so that a ray towards the wall meets it
/// clear of the offset at any scale.
const EDGE_MARGIN_OFFSETS: f32 = 16.0;

/// Barycentrics `b` (clamped onto triangle `uv`, texel units) moved towards the incentre until
/// the point lies `margin` texels inside every edge; at most half way, for triangles thinner
/// than that. Points already that far inside do not move.
fn keep_inside(b: Vec3, uv: &[Vec2; 3], margin: f32) -> Vec3 {
    let b = clamp_barycentric(b);
    let sides = Vec3::new((uv[1] - uv[2]).length(), (uv[2] - uv[0]).length(), (uv[0] - uv[1]).length());
    let perimeter = sides.x + sides.y + sides.z;
    let twice_area = (uv[1] - uv[0]).perp_dot(uv[2] - uv[0]).abs();
    if !(perimeter > 0.0 && twice_area > 0.0) {
        return b;
    }
    // Distance to edge i is b_i times the height over it; towards the incentre (the vertices
    // weighted by the opposite sides) it changes affinely, reaching the inradius there.
    let dist = b * (Vec3::splat(twice_area) / sides);
    let inradius = twice_area / perimeter;
    let need = |d: f32| if d < margin { (margin - d) / (inradius - d).max(1e-30) } else { 0.0 };
    let lambda = need(dist.x).max(need(dist.y)).max(need(dist.z)).min(0.5);
    if lambda > 0.0 {
        b + (sides / perimeter - b) * lambda
    } else {
        b
    }
}

/// Whether triangle `(a, b, c)` overlaps the unit texel square at `(x, y)` (separating axes).
fn overlaps_texel(a: Vec2, b: Vec2, c: Vec2, x: f32, y: f32) -> bool {
    let (lo, hi) = (Vec2::new(x, y), Vec2::new(x + 1.0, y + 1.0));
    if a.x.max(b.x).max(c.x) < lo.x || a.x.min(b.x).min(c.x) > hi.x || a.y.max(b.y).max(c.y) < lo.y || a.y.min(b.y).min(c.y) > hi.y {
        return false;
    }
    let corners = [lo, Vec2::new(hi.x, lo.y), hi, Vec2::new(lo.x, hi.y)];
    let tri = [a, b, c];
    for i in 0..3 {
        let e = tri[(i + 1) % 3] - tri[i];
        let n = Vec2::new(-e.y, e.x);
        let third = tri[(i + 2) % 3];
        let side = n.dot(third - tri[i]);
        // All square corners strictly on the far side of this edge: separated.
        if corners.iter().all(|q| n.dot(*q - tri[i]) * side < 0.0) {
            return false;
        }
    }
    true
}

/// Builds the texels and sample points of every object of `plan`. `supersampling` is the side
/// of the per-texel grid of sample points (1 = the centre only).
///
/// Objects are rasterised in parallel and concatenated in plan order: the layout does not
/// depend on the thread count.
pub fn rasterize(scene: &Scene, rs: &RenderScene, plan: &MapPlan, supersampling: u32, progress: &Progress, warnings: &mut Vec<String>) -> Result<LightmapLayout> {
    use rayon::prelude::*;
    use std::sync::atomic::{AtomicUsize, Ordering};
    let s = supersampling.max(1) as usize;
    let (done, total) = (AtomicUsize::new(0), plan.objects.len().max(1));
    let parts: Vec<(ObjectLayout, Vec<SamplePoint>, Vec<String>)> = plan
        .objects
        .par_iter()
        .map(|o| {
            let part = rasterize_object(scene, rs, o, plan.images[o.image as usize].resolution, s);
            // A cancel is seen by the stage's last report, below.
            let _ = progress.update("texels", (done.fetch_add(1, Ordering::Relaxed) + 1) as f32 / total as f32 * 0.9);
            part
        })
        .collect();
    let mut layout = LightmapLayout::default();
    for (mut object, samples, object_warnings) in parts {
        let offset = layout.samples.len() as u32;
        for t in &mut object.texels {
            t.first += offset;
        }
        layout.samples.extend(samples);
        layout.objects.push(object);
        warnings.extend(object_warnings);
    }
    mark_sealed(rs, &mut layout.samples);
    progress.update("texels", 1.0)?;
    Ok(layout)
}

/// Texels rasterised again, on demand, on a finer grid of sample points, by the rules the
/// coarse points follow: the chart under the centre, the margin from edges, alpha, surfaces
/// lying on them, the leak guard. Where a shadow's edge crosses a texel, its coarse points
/// (3 × 3 at `production`) measure the lit share of its footprint by a few positions, while
/// Cycles' bake averages it over a thousand or so jittered ones.
pub struct FineTexels<'a> {
    rs: &'a RenderScene,
    layout: &'a LightmapLayout,
    /// Per object of the layout, its triangles' texel-space UVs.
    uvs: Vec<Vec<[Vec2; 3]>>,
    leak_guard: bool,
}

impl<'a> FineTexels<'a> {
    /// `leak_guard`: whether the fine points are moved out of geometry, as the coarse ones were.
    pub fn new(rs: &'a RenderScene, layout: &'a LightmapLayout, leak_guard: bool) -> FineTexels<'a> {
        use rayon::prelude::*;
        let uvs = layout
            .objects
            .par_iter()
            .map(|o| texel_uvs(rs, rs.mesh_offsets[o.object as usize] as usize, o.charts.len(), o.resolution as usize))
            .collect();
        FineTexels { rs, layout, uvs, leak_guard }
    }

    /// The sample points of texel `texel` of the layout's object `object` on a `side × side`
    /// grid (sealed ones included, as the coarse points keep them).
    pub fn points(&self, object: usize, texel: usize, side: usize) -> Vec<SamplePoint> {
        let o = &self.layout.objects[object];
        let t = &o.texels[texel];
        let tris = ObjectTriangles {
            rs: self.rs,
            first_prim: self.rs.mesh_offsets[o.object as usize] as usize,
            uvs: &self.uvs[object],
        };
        let (x, y, candidates) = (t.x as usize, t.y as usize, o.triangles_of(texel));
        let mut points = Vec::with_capacity(side * side);
        tris.texel_samples(x, y, candidates, side, &mut points);
        mark_sealed(self.rs, &mut points);
        if self.leak_guard {
            super::leak::guard_texel(self.rs, &mut points);
        }
        points
    }
}

/// Sides of the finer grids that look, in turn, for the surface in a texel whose every sample
/// point its alpha cuts away. Their points are jittered in their cells, so that a thin strip
/// of surface along a cell row is found too: the last, 32×32, finds a sliver of about a
/// thousandth of the footprint, as Cycles' bake does with its thousand or so samples jittered
/// over it.
const COVERAGE_PROBE_GRIDS: [usize; 2] = [8, 32];
/// Random stream of the coverage probes' jitter (fixed: the texels do not depend on the seed).
const DOMAIN_COVERAGE_PROBE: u64 = 0xC0FE;

/// A texel partly cut away by its alpha keeps only the points where the surface is there: its
/// value is the light of what is there, as Cycles' bake (its diffuse light over its diffuse
/// colour, both of which the coverage scales) makes it. (Points are marked `sealed` here only
/// where the surface is absent.)
fn keep_present_points(samples: &mut Vec<SamplePoint>, first: usize) {
    let mut k = first;
    for i in first..samples.len() {
        if !samples[i].sealed {
            samples[k] = samples[i];
            k += 1;
        }
    }
    samples.truncate(k);
}

/// One object's texels in its `n × n` image (their point ranges start at 0), its sample
/// points and its warnings.
fn rasterize_object(scene: &Scene, rs: &RenderScene, o: &PlannedObject, n: u32, s: usize) -> (ObjectLayout, Vec<SamplePoint>, Vec<String>) {
    let mesh = &scene.meshes[o.mesh as usize];
    let first_prim = rs.mesh_offsets[o.mesh as usize] as usize;
    let n = n as usize;
    let uvs = texel_uvs(rs, first_prim, mesh.indices.len(), n);
    let bounds = o.uv_bounds.map(|b| b * n as f32);
    let (pairs, mut warnings) = texel_candidates(&uvs, n, bounds, &mesh.name);
    let charts = crate::lightmap::seams::charts(mesh, n as u32);
    if let Some(w) = small_charts_warning(&mesh.name, n, &uvs, &charts, |t| rs.tris[first_prim + t].area) {
        warnings.push(w);
    }
    let object = ObjectTriangles { rs, first_prim, uvs: &uvs };
    let mut samples = Vec::new();
    let mut texels = Vec::new();
    let (mut texel_triangles, mut texel_triangles_first) = (Vec::with_capacity(pairs.len()), vec![0u32]);
    let mut overlapping = 0usize;
    for group in pairs.chunk_by(|p, q| p.0 == q.0) {
        let texel = group[0].0 as usize;
        let candidates: Vec<u32> = group.iter().map(|p| p.1).collect();
        texel_triangles.extend_from_slice(&candidates);
        texel_triangles_first.push(texel_triangles.len() as u32);
        let (x, y) = (texel % n, texel / n);
        let first = samples.len() as u32;
        let (covered, overlap) = object.texel_samples(x, y, &candidates, s, &mut samples);
        overlapping += overlap as usize;
        texels.push(Texel { x: x as u32, y: y as u32, first, count: samples.len() as u32 - first, covered });
    }
    if overlapping > 0 {
        warnings.push(format!(
            "mesh '{}': {overlapping} texel(s) ({:.1} % of its texels) are covered by more than one triangle (overlapping lightmap UVs); each takes the light of one of them",
            mesh.name,
            100.0 * overlapping as f64 / texels.len().max(1) as f64
        ));
    }
    let object = ObjectLayout { object: o.mesh, image: o.image, name: mesh.name.clone(), resolution: n as u32, texels, charts, texel_triangles, texel_triangles_first };
    (object, samples, warnings)
}

/// Texel-space lightmap UVs of the `count` triangles from render-scene triangle `first_prim`
/// on, in an `n × n` image.
fn texel_uvs(rs: &RenderScene, first_prim: usize, count: usize, n: usize) -> Vec<[Vec2; 3]> {
    (0..count).map(|t| rs.tris[first_prim + t].lightmap_uv.map(|q| q * n as f32)).collect()
}

/// Every (texel, triangle) pair whose triangle overlaps the texel, sorted by texel, within the
/// object's `bounds` (texels), and the warnings about UVs that get no texels (degenerate, or
/// outside the map).
fn texel_candidates(uvs: &[[Vec2; 3]], n: usize, bounds: [Vec2; 2], name: &str) -> (Vec<(u32, u32)>, Vec<String>) {
    let mut warnings = Vec::new();
    let mut pairs: Vec<(u32, u32)> = Vec::new();
    let mut degenerate = 0usize;
    let (mut uv_area, mut uv_area_outside) = (0.0f64, 0.0f64);
    for (t, uv) in uvs.iter().enumerate() {
        let [a, b, c] = *uv;
        let Some(twice_area) = usable_uv_area(a, b, c) else {
            degenerate += 1;
            continue;
        };
        let area = 0.5 * twice_area.abs();
        uv_area += area as f64;
        let (uv_lo, uv_hi) = (a.min(b).min(c), a.max(b).max(c));
        if uv_lo.min_element() < 0.0 || uv_hi.max_element() > n as f32 {
            uv_area_outside += (area - area_inside_square(*uv, n as f32)).max(0.0) as f64;
        }
        let lo = uv_lo.floor().max(bounds[0].floor()).max(Vec2::ZERO);
        let hi = uv_hi.ceil().min(bounds[1].ceil()).min(Vec2::splat(n as f32));
        for y in lo.y as usize..hi.y as usize {
            for x in lo.x as usize..hi.x as usize {
                if overlaps_texel(a, b, c, x as f32, y as f32) {
                    pairs.push(((y * n + x) as u32, t as u32));
                }
            }
        }
    }
    if degenerate > 0 {
        warnings.push(format!("mesh '{name}': {degenerate} triangle(s) have zero or non-finite lightmap-UV area and get no texels"));
    }
    if uv_area_outside > 1e-6 * uv_area {
        warnings.push(format!("mesh '{name}': {:.1} % of its lightmap-UV area lies outside [0, 1] and gets no texels", 100.0 * uv_area_outside / uv_area));
    }
    pairs.sort_unstable();
    (pairs, warnings)
}

/// Charts smaller than this in texels (2 × 2) hold the light of their faces in a texel or two,
/// and a renderer's bilinear lookups on them read the charts packed beside them.
const SMALL_CHART_TEXELS: f64 = 4.0;
/// Share of an object's surface in such charts from which the bake says so.
const SMALL_CHARTS_WARN: f64 = 0.5;

/// A warning when most of an object's surface (by world area, `area` per triangle) lies in
/// lightmap charts smaller than 2 × 2 texels of its `n × n` image (`uvs` in texel units, each
/// triangle's chart in `charts`): Blender's Lightmap Pack gives every face a chart, and at a low
/// texel density each is a fraction of a texel. Such a map cannot show smooth light: each texel
/// holds a face or two, and filtering blends faces that lie apart.
fn small_charts_warning(name: &str, n: usize, uvs: &[[Vec2; 3]], charts: &[u32], area: impl Fn(usize) -> f32) -> Option<String> {
    let mut uv_area = std::collections::HashMap::<u32, f64>::new();
    for (t, uv) in uvs.iter().enumerate() {
        *uv_area.entry(charts[t]).or_default() += 0.5 * (uv[1] - uv[0]).perp_dot(uv[2] - uv[0]).abs() as f64;
    }
    let (mut small, mut total) = (0.0f64, 0.0f64);
    for t in 0..uvs.len() {
        let a = area(t) as f64;
        total += a;
        if uv_area[&charts[t]] < SMALL_CHART_TEXELS {
            small += a;
        }
    }
    (total > 0.0 && small > SMALL_CHARTS_WARN * total).then(|| {
        let count = uv_area.values().filter(|&&a| a < SMALL_CHART_TEXELS).count();
        format!(
            "mesh '{name}': {:.0} % of its surface lies in lightmap charts smaller than 2 × 2 texels ({count} of its {} charts at {n}×{n}); each such texel holds the light of a face or two, and a renderer's filtering blends faces that lie apart: raise texel_density or its lightmap resolution, or give it lightmap UVs with fewer, larger charts",
            100.0 * small / total,
            uv_area.len()
        )
    })
}

/// An object's triangles as the rasteriser sees them: texel-space UVs, render-scene data from
/// `first_prim` on.
struct ObjectTriangles<'a> {
    rs: &'a RenderScene,
    first_prim: usize,
    uvs: &'a [[Vec2; 3]],
}

/// A texel's points as [`ObjectTriangles::texel_grid`] places them.
struct TexelGrid {
    /// (triangle, barycentrics) of each point.
    points: Vec<(u32, Vec3)>,
    /// The side of the owner's grid they were taken from: each point stands for a square
    /// 1/side of the sampled square across. A texel whose centre no triangle covers keeps
    /// `s`, though its points come from a full-texel grid of max(s, 3) per side.
    side: usize,
    /// Whether a triangle covers the texel's centre.
    covered: bool,
    /// Whether two do (overlapping UVs).
    overlapping: bool,
}

impl ObjectTriangles<'_> {
    /// Triangle `t` and the barycentrics of `q` in it, when `q` lies inside.
    fn under(&self, t: u32, q: Vec2) -> Option<(u32, Vec3)> {
        let [a, b, c] = self.uvs[t as usize];
        barycentric(q, a, b, c).filter(|b| inside(*b)).map(|b| (t, b))
    }

    /// Sample points' margin from their triangle's edges in texels: EDGE_MARGIN_TEXELS, or more
    /// where the ray offset is larger than that on the surface.
    fn margin(&self, t: u32) -> f32 {
        let tri = &self.rs.tris[self.first_prim + t as usize];
        let texel_world = texel_world(tri.area, &self.uvs[t as usize]);
        if texel_world.is_finite() && texel_world > 0.0 {
            EDGE_MARGIN_TEXELS.max(EDGE_MARGIN_OFFSETS * tri.offset / texel_world)
        } else {
            EDGE_MARGIN_TEXELS
        }
    }

    /// Appends the point at `bary` on triangle `t`, standing for a square of `1/side` of the
    /// texel's sampled square across.
    fn place(&self, t: u32, bary: Vec3, side: usize, samples: &mut Vec<SamplePoint>) {
        samples.push(sample_point(self.rs, self.prim(t), self.inside(t, bary), &self.uvs[t as usize], 1.0 / side as f32));
    }

    /// Drops the points of texel `(x, y)` (from `first` on) where alpha cuts the surface away.
    /// When that is every point, finer grids over the same footprint look for the surface, and
    /// up to the texel's usual count of the points they find stand in; a texel with no surface
    /// anywhere keeps its points, which read 0.
    fn keep_surface_points(&self, x: usize, y: usize, candidates: &[u32], s: usize, samples: &mut Vec<SamplePoint>, first: usize) {
        let points = &samples[first..];
        if points.iter().all(|p| !p.sealed) {
            return;
        }
        if points.iter().any(|p| !p.sealed) {
            keep_present_points(samples, first);
            return;
        }
        let count = points.len();
        let item = ((self.first_prim as u64) << 40) ^ ((y as u64) << 20) ^ x as u64;
        let mut jitter = Rng::for_item(0, DOMAIN_COVERAGE_PROBE, item);
        for side in COVERAGE_PROBE_GRIDS.into_iter().filter(|g| *g > s) {
            let grid = self.texel_grid(x, y, candidates, side, Some(&mut jitter));
            let present: Vec<(u32, Vec3)> = grid.points.into_iter().filter(|&(t, b)| !self.rs.absent(self.prim(t), self.inside(t, b))).collect();
            if !present.is_empty() {
                samples.truncate(first);
                let step = present.len().div_ceil(count.max(1));
                for (t, b) in present.into_iter().step_by(step) {
                    self.place(t, b, grid.side, samples);
                }
                return;
            }
        }
        // Nothing there: the texel's points stay, marked absent.
    }

    /// Appends the sample points of texel `(x, y)` on an `s × s` grid, given the triangles
    /// that overlap it, with the points where alpha cuts the surface away dropped (see
    /// [`Self::keep_surface_points`]). Returns whether a triangle covers its centre, and whether
    /// two do (overlapping UVs).
    fn texel_samples(&self, x: usize, y: usize, candidates: &[u32], s: usize, samples: &mut Vec<SamplePoint>) -> (bool, bool) {
        let first = samples.len();
        let found = self.texel_points(x, y, candidates, s, samples);
        self.keep_surface_points(x, y, candidates, s, samples, first);
        found
    }

    /// Appends the sample points of texel `(x, y)` given the triangles that overlap it.
    /// Returns whether a triangle covers its centre, and whether two do (overlapping UVs).
    fn texel_points(&self, x: usize, y: usize, candidates: &[u32], s: usize, samples: &mut Vec<SamplePoint>) -> (bool, bool) {
        let grid = self.texel_grid(x, y, candidates, s, None);
        for &(t, b) in &grid.points {
            self.place(t, b, grid.side, samples);
        }
        (grid.covered, grid.overlapping)
    }

    /// The render-scene index of the object's triangle `t`.
    fn prim(&self, t: u32) -> u32 {
        (self.first_prim + t as usize) as u32
    }

    /// Barycentrics `b` on triangle `t` where [`Self::place`] puts the point.
    fn inside(&self, t: u32, b: Vec3) -> Vec3 {
        keep_inside(b, &self.uvs[t as usize], self.margin(t))
    }

    /// Where texel `(x, y)`'s points go, on an s × s grid or a finer one, given the triangles
    /// that overlap it (at the cells' centres, or `jitter`ed in them).
    fn texel_grid(&self, x: usize, y: usize, candidates: &[u32], s: usize, mut jitter: Option<&mut Rng>) -> TexelGrid {
        let mut cell = move || jitter.as_mut().map_or(Vec2::splat(0.5), |r| r.next_2d());
        let center = Vec2::new(x as f32 + 0.5, y as f32 + 0.5);
        // The last triangle under the texel centre owns it, as in Blender's bake, where each
        // triangle in turn overwrites the texels it covers: a centre on a shared edge belongs
        // to the later one. Two strictly under it are overlapping UVs (a shared edge through
        // the centre is not an overlap).
        let (mut owner, mut strictly_over) = (None, 0usize);
        for &t in candidates {
            let [a, b, c] = self.uvs[t as usize];
            if let Some(bary) = barycentric(center, a, b, c) {
                if inside(bary) {
                    owner = Some(t);
                }
                if bary.min_element() > 1e-4 {
                    strictly_over += 1;
                }
            }
        }
        let mut grid = Vec::with_capacity(s * s);
        let mut side = s;
        match owner {
            Some(owner) => {
                // Cycles' bake averages the owner's part of the central half-texel square, as
                // if its jittered samples that leave the triangle were drawn again (measured by
                // `scripts/cycles_footprint.py`; test `tests/footprint.rs`): no point goes to
                // the triangle beside it, in the chart or not, nor onto the owner's edge. Where
                // the owner holds only part of the square the grid is made finer, so that about
                // s × s of its points lie on the owner.
                let uv = self.uvs[owner as usize];
                let share = footprint_share(&uv, center);
                if share < 1.0 - 1e-4 && s > 1 {
                    side = ((s as f32 / share.max(1e-3).sqrt()).ceil() as usize).min(FOOTPRINT_REFINE_MAX * s);
                }
                // The finer grid's rows are shifted a quarter cell each way in turn, so that no
                // point lies on a diagonal through the centre (a quad's, in a square chart),
                // where it would stand for a cell half off the owner.
                for sy in 0..side {
                    let brick = if side == s { 0.0 } else if sy % 2 == 0 { 0.25 } else { -0.25 };
                    for sx in 0..side {
                        let off = ((Vec2::new(sx as f32 + brick, sy as f32) + cell()) / side as f32 - Vec2::splat(0.5)) * 0.5;
                        grid.extend(self.under(owner, center + off));
                    }
                }
                if grid.is_empty() {
                    // A sliver of a triangle under the centre that no grid point meets.
                    grid.push((owner, clamp_barycentric(barycentric(center, uv[0], uv[1], uv[2]).unwrap())));
                }
            }
            None => {
                // Partly covered: the points of a full-texel grid that land on a triangle.
                let g = s.max(3);
                for sy in 0..g {
                    for sx in 0..g {
                        let q = Vec2::new(x as f32, y as f32) + (Vec2::new(sx as f32, sy as f32) + cell()) / g as f32;
                        grid.extend(candidates.iter().find_map(|&t| self.under(t, q)));
                    }
                }
                if grid.is_empty() {
                    let t = candidates[0];
                    let [a, b, c] = self.uvs[t as usize];
                    grid.push((t, barycentric(center, a, b, c).unwrap()));
                }
            }
        }
        TexelGrid { points: grid, side, covered: owner.is_some(), overlapping: strictly_over > 1 }
    }
}

/// Finds sample points sealed by a surface lying on them. A short probe from just in front of
/// the point back through it finds
/// - another object's surface at the same place facing the other way (a block standing on the
///   ground, the floor under it), or
/// - a surface of any object parallel to the point's own and at the point or in front of it,
///   closer than the probe's start: a duplicated, coplanar face (two boxes of a cross sharing a
///   side plane), or a sheet lying on it.
///
/// Rays leaving such a point would start past that surface (the self-intersection offset
/// carries them there) and see whatever lies beyond. Cycles starts its rays on the surface and
/// finds the other one at once: the point is dark, and so is it here.
fn mark_sealed(rs: &RenderScene, samples: &mut [SamplePoint]) {
    use rayon::prelude::*;
    samples.par_iter_mut().for_each(|s| s.sealed = s.sealed || is_sealed(rs, s));
}

/// Triangle barycentrics below this are on an edge: the neighbour across the edge of a point's
/// own triangle, not a surface lying on it.
const EDGE_BARYCENTRIC: f32 = 1e-4;

fn is_sealed(rs: &RenderScene, s: &SamplePoint) -> bool {
    let mesh = rs.tris[s.prim as usize].mesh;
    let start = 2.0 * s.offset;
    let ray = crate::geometry::Ray::segment(s.p + s.ng * start, -s.ng, start + 4.0 * s.offset);
    // The first surface the probe meets that is not an edge neighbour; the second try skips
    // the one neighbour a point on an edge finds.
    let mut skip = s.prim;
    for _ in 0..2 {
        let Some(h) = rs.tree.intersect_filtered(&ray, |p, _, _| p != s.prim && p != skip) else { return false };
        let other = &rs.tris[h.prim as usize];
        let facing = other.ng.dot(s.ng);
        if other.mesh != mesh && facing < -0.99 {
            return true;
        }
        let on_edge = h.u.min(h.v).min(1.0 - h.u - h.v) < EDGE_BARYCENTRIC;
        if !on_edge {
            // Parallel, and at most a quarter offset behind the point: on it or in front.
            return facing.abs() > 0.99 && h.t <= start + 0.25 * s.offset;
        }
        skip = h.prim;
    }
    false
}

/// The point at barycentrics `b` of `prim`, whose lightmap UVs are `uv` (texel units), standing
/// for a square `share` texels across.
fn sample_point(rs: &RenderScene, prim: u32, b: Vec3, uv: &[Vec2; 3], share: f32) -> SamplePoint {
    let a = &rs.tris[prim as usize];
    let v = rs.tree.triangle(prim);
    let p = v[0] * b.x + v[1] * b.y + v[2] * b.z;
    let mut ns = (a.normals[0] * b.x + a.normals[1] * b.y + a.normals[2] * b.z).normalize_or_zero();
    if ns == Vec3::ZERO {
        ns = a.ng;
    }
    let texel_world = texel_world(a.area, uv);
    let nm = rs.mapped_normal(prim, b, ns, texel_world * share);
    SamplePoint { p, ns, nm, ng: a.ng, offset: a.offset, prim, texel_world, sealed: rs.absent(prim, b) }
}

/// World-space length (metres) of one texel edge on a triangle of `area` m² whose lightmap UVs
/// are `uv` (texel units); 0 for a triangle with no UV area.
fn texel_world(area: f32, uv: &[Vec2; 3]) -> f32 {
    let uv_area = 0.5 * (uv[1] - uv[0]).perp_dot(uv[2] - uv[0]).abs();
    if uv_area > 0.0 {
        (area / uv_area).sqrt()
    } else {
        0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clipped_area_of_a_triangle_against_the_map() {
        let tri = [Vec2::new(-2.0, 0.0), Vec2::new(2.0, 0.0), Vec2::new(-2.0, 4.0)];
        // Half of the 8-unit triangle has x < 0; the part in [0, 4]² is the corner triangle 2×2/2.
        assert!((area_inside_square(tri, 4.0) - 2.0).abs() < 1e-5);
        let inside = [Vec2::new(1.0, 1.0), Vec2::new(3.0, 1.0), Vec2::new(1.0, 3.0)];
        assert!((area_inside_square(inside, 4.0) - 2.0).abs() < 1e-6);
        assert_eq!(area_inside_square([Vec2::new(5.0, 5.0), Vec2::new(6.0, 5.0), Vec2::new(5.0, 6.0)], 4.0), 0.0);
    }

    #[test]
    fn uvs_outside_the_map_and_overlapping_uvs_are_warned_about_with_their_share() {
        use crate::testing::soup_scene;
        use glam::Vec3;
        // Two quads side by side in space; the second's UVs half outside, then both on one UV square.
        let quad = |x: f32| [[Vec3::new(x, 0.0, 0.0), Vec3::new(x + 1.0, 0.0, 0.0), Vec3::new(x + 1.0, 0.0, 1.0)], [Vec3::new(x, 0.0, 0.0), Vec3::new(x + 1.0, 0.0, 1.0), Vec3::new(x, 0.0, 1.0)]];
        let tris: Vec<[Vec3; 3]> = quad(0.0).into_iter().chain(quad(2.0)).collect();
        let uv_quad = |u: f32| [Vec2::new(u, 0.0), Vec2::new(u + 0.5, 0.0), Vec2::new(u + 0.5, 1.0), Vec2::new(u, 0.0), Vec2::new(u + 0.5, 1.0), Vec2::new(u, 1.0)];
        let run = |second: f32| {
            let mut scene = soup_scene("Plane", &tris, Default::default(), 16);
            scene.meshes[0].lightmap_uvs = Some(uv_quad(0.0).into_iter().chain(uv_quad(second)).collect());
            scene.lights.push(crate::scene::Light { name: "Sun".into(), kind: crate::scene::LightKind::Sun { direction: -Vec3::Y, angle: 0.0 }, color: Vec3::ONE, power: 1.0 });
            let rs = RenderScene::build(&scene, &Default::default(), &mut Vec::new());
            let mut w = Vec::new();
            rasterize(&scene, &rs, &MapPlan::own_maps(&scene), 1, &Progress::none(), &mut w).unwrap();
            w
        };
        assert!(run(0.5).is_empty(), "{:?}", run(0.5));
        let w = run(0.75);
        assert!(w.iter().any(|w| w.contains("'Plane'") && w.contains("25.0 % of its lightmap-UV area lies outside")), "{w:?}");
        let w = run(0.0);
        assert!(w.iter().any(|w| w.contains("'Plane'") && w.contains("(100.0 % of its texels) are covered by more than one triangle")), "{w:?}");
    }

    #[test]
    fn points_under_a_coplanar_twin_or_a_face_resting_on_them_are_sealed() {
        use crate::testing::soup_scene;
        use glam::Vec3;
        // Quads in the plane y = 0 facing -y: x in [0, 2], its twin over x in [1, 3], one at
        // x in [4, 5] with a shelf 5 cm in front of it (not on it), all one mesh.
        let quad = |x0: f32, x1: f32, y: f32| [[Vec3::new(x0, y, 0.0), Vec3::new(x1, y, 0.0), Vec3::new(x1, y, 1.0)], [Vec3::new(x0, y, 0.0), Vec3::new(x1, y, 1.0), Vec3::new(x0, y, 1.0)]];
        let tris: Vec<[Vec3; 3]> = [quad(0.0, 2.0, 0.0), quad(1.0, 3.0, 0.0), quad(4.0, 5.0, 0.0), quad(4.0, 5.0, -0.05)].concat();
        let mut scene = soup_scene("Cross", &tris, Default::default(), 16);
        scene.meshes[0].lightmap_uvs = Some((0..tris.len()).flat_map(|t| {
            let u = t as f32 / tris.len() as f32;
            [Vec2::new(u, 0.0), Vec2::new(u + 0.1, 0.0), Vec2::new(u, 0.1)]
        }).collect());
        let rs = RenderScene::build(&scene, &Default::default(), &mut Vec::new());
        let sealed = |prim: u32, x: f32, z: f32| {
            let a = &rs.tris[prim as usize];
            let y = rs.tree.triangle(prim)[0].y;
            let s = SamplePoint { p: Vec3::new(x, y, z), ns: a.ng, nm: a.ng, ng: a.ng, offset: a.offset, prim, texel_world: 0.1, sealed: false };
            is_sealed(&rs, &s)
        };
        assert_eq!(rs.tris[0].ng, -Vec3::Y);
        assert!(!sealed(0, 0.9, 0.2), "beside the twin");
        assert!(sealed(0, 1.5, 0.2), "under the twin");
        assert!(sealed(2, 1.5, 0.2), "the twin, on the first quad");
        assert!(!sealed(2, 2.5, 0.2), "the twin beyond the first quad");
        assert!(!sealed(0, 0.4, 0.2), "on its own quad's diagonal, beside the neighbour triangle");
        assert!(!sealed(4, 4.5, 0.2), "a shelf 5 cm in front is not lying on the point");
    }

    #[test]
    fn a_texel_samples_only_its_own_chart_where_another_lies_beside_it() {
        use crate::testing::soup_scene;
        use glam::Vec3;
        // Two quads 4 m apart in space, each its own chart; in a 16-texel map the second's
        // chart starts at u = 4.65 texels, inside the footprint of texel column 4, whose centre
        // (4.5) lies on the first. With 4 × 4 points per texel, one column of them (u = 4.69)
        // falls on the second chart.
        let quad = |x0: f32, x1: f32| [[Vec3::new(x0, 0.0, 0.0), Vec3::new(x1, 0.0, 0.0), Vec3::new(x1, 0.0, 1.0)], [Vec3::new(x0, 0.0, 0.0), Vec3::new(x1, 0.0, 1.0), Vec3::new(x0, 0.0, 1.0)]];
        let (first, second) = ((0.0, 1.0, 0.0, 4.6), (5.0, 6.0, 4.65, 8.0));
        let tris: Vec<[Vec3; 3]> = [quad(first.0, first.1), quad(second.0, second.1)].concat();
        let uv = |q: (f32, f32, f32, f32), p: Vec3| Vec2::new(q.2 + (p.x - q.0) / (q.1 - q.0) * (q.3 - q.2), 16.0 * p.z) / 16.0;
        let mut scene = soup_scene("Quads", &tris, Default::default(), 16);
        scene.meshes[0].lightmap_uvs = Some(tris.iter().enumerate().flat_map(|(t, tri)| tri.map(|p| uv(if t < 2 { first } else { second }, p))).collect());
        let rs = RenderScene::build(&scene, &Default::default(), &mut Vec::new());
        let layout = rasterize(&scene, &rs, &MapPlan::own_maps(&scene), 4, &Progress::none(), &mut Vec::new()).unwrap();
        let column: Vec<&Texel> = layout.objects[0].texels.iter().filter(|t| t.x == 4 && t.covered).collect();
        assert_eq!(column.len(), 16);
        for t in column {
            for s in &layout.samples[t.first as usize..(t.first + t.count) as usize] {
                assert!(s.p.x <= first.1, "texel ({}, {}): a point at {:?}, on the other chart", t.x, t.y, s.p);
            }
        }
    }

    #[test]
    fn most_of_a_surface_in_charts_under_two_by_two_texels_is_warned_about() {
        // Ten faces of 1 m² each in a chart of its own of 0.5 texel² (Lightmap Pack at a low
        // density), then the same ten in one chart of 5 texels² each, then half of each.
        let small: Vec<[Vec2; 3]> = (0..10).map(|i| [Vec2::new(i as f32, 0.0), Vec2::new(i as f32 + 1.0, 0.0), Vec2::new(i as f32, 1.0)]).collect();
        let own: Vec<u32> = (0..10).collect();
        let w = small_charts_warning("Pot", 16, &small, &own, |_| 1.0).expect("a warning");
        assert!(w.contains("mesh 'Pot'") && w.contains("100 % of its surface") && w.contains("(10 of its 10 charts at 16×16)"), "{w}");
        let large: Vec<[Vec2; 3]> = small.iter().map(|t| t.map(|q| q * 10f32.sqrt())).collect();
        assert_eq!(small_charts_warning("Pot", 16, &large, &[0; 10], |_| 1.0), None);
        let half: Vec<[Vec2; 3]> = (0..10).map(|i| if i < 5 { small[i] } else { large[i] }).collect();
        let charts: Vec<u32> = (0..10).map(|i| if i < 5 { i } else { 5 }).collect();
        assert_eq!(small_charts_warning("Pot", 16, &half, &charts, |_| 1.0), None, "half the surface is not most of it");
    }

    #[test]
    fn texel_overlap_and_barycentrics() {
        let (a, b, c) = (Vec2::new(0.0, 0.0), Vec2::new(4.0, 0.0), Vec2::new(0.0, 4.0));
        assert!(overlaps_texel(a, b, c, 0.0, 0.0));
        assert!(overlaps_texel(a, b, c, 1.0, 2.0)); // straddles the hypotenuse
        assert!(!overlaps_texel(a, b, c, 3.0, 3.0));
        let bc = barycentric(Vec2::new(1.0, 1.0), a, b, c).unwrap();
        assert!((bc - Vec3::new(0.5, 0.25, 0.25)).length() < 1e-6);
        assert!(barycentric(Vec2::ZERO, a, a, a).is_none());
    }
}
