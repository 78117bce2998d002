//! Lightmap charts for a mesh without lightmap UVs: xatlas cuts the mesh into charts and
//! flattens each at a given texel density; photonbake then keeps polygons whole (a quad cut
//! between two charts would show, through a per-corner UV layer, something else than was
//! baked) and leaves the placement to [`super::layout`].

use super::xatlas_ffi as ffi;
use crate::error::{Error, Result};
use glam::{Vec2, Vec3};
use std::collections::HashMap;

/// A mesh cut into charts: vertices split along the seams, each triangle's corners in one
/// chart, UVs in texels of the requested density (in no particular placement).
#[derive(Clone, Debug, Default)]
pub struct Charts {
    /// For every vertex, the input vertex it copies.
    pub xref: Vec<u32>,
    /// Triangles in the input order, over these vertices.
    pub indices: Vec<[u32; 3]>,
    /// Per vertex, its texel-space UV.
    pub uvs: Vec<Vec2>,
    /// Per vertex, its chart.
    pub chart: Vec<u32>,
    pub count: u32,
    /// Polygons whose triangles stay in different charts: none could be moved without
    /// overlapping (not even into a chart of their own).
    pub cut_polygons: usize,
    /// Texels per metre of the UVs.
    pub density: f32,
}

struct AtlasHandle(*mut ffi::Atlas);

impl Drop for AtlasHandle {
    fn drop(&mut self) {
        // SAFETY: created by ffi::Create, destroyed once.
        unsafe { ffi::Destroy(self.0) }
    }
}

/// Silences xatlas for the life of the process: it prints its progress, and its failed
/// assertions, on stdout.
fn silence() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    // SAFETY: a null print function is xatlas' documented "no output".
    ONCE.call_once(|| unsafe { ffi::SetPrint(std::ptr::null(), false) });
}

/// xatlas' charts of a triangle mesh at `texels_per_metre`. `name` is for messages.
pub fn compute(name: &str, positions: &[Vec3], indices: &[[u32; 3]], texels_per_metre: f32) -> Result<Charts> {
    if indices.is_empty() {
        return Err(Error::Scene(format!("mesh '{name}': no triangles to unwrap")));
    }
    silence();
    // Positions scaled to O(1): xatlas' epsilons are absolute.
    let (lo, hi) = positions.iter().fold((Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)), |(lo, hi), p| (lo.min(*p), hi.max(*p)));
    let extent = (hi - lo).max_element().max(1e-30);
    let centre = (lo + hi) * 0.5;
    let pos: Vec<[f32; 3]> = positions.iter().map(|p| ((*p - centre) / extent).to_array()).collect();
    let idx: Vec<u32> = indices.iter().flat_map(|t| t.iter().copied()).collect();
    // SAFETY: the declaration points at `pos` and `idx`, which outlive the atlas calls; the
    // output arrays are read before the atlas is destroyed.
    unsafe {
        let atlas = AtlasHandle(ffi::Create());
        if atlas.0.is_null() {
            return Err(Error::Scene(format!("mesh '{name}': xatlas could not be created")));
        }
        let decl = ffi::MeshDecl {
            vertexCount: pos.len() as u32,
            vertexPositionData: pos.as_ptr() as *const _,
            vertexPositionStride: 12,
            vertexNormalData: std::ptr::null(),
            vertexNormalStride: 0,
            vertexUvData: std::ptr::null(),
            vertexUvStride: 0,
            indexCount: idx.len() as u32,
            indexData: idx.as_ptr() as *const _,
            indexOffset: 0,
            indexFormat: ffi::INDEX_FORMAT_UINT32,
            faceIgnoreData: std::ptr::null(),
        };
        let err = ffi::AddMesh(atlas.0, &decl);
        if err != 0 {
            return Err(Error::Scene(format!("mesh '{name}': xatlas rejected the mesh (error {err})")));
        }
        ffi::ComputeCharts(atlas.0, ffi::ChartOptions::default(), None, std::ptr::null_mut());
        ffi::ParameterizeCharts(atlas.0, None, None, std::ptr::null_mut());
        // Only the charts' shapes are used ([`Charts::rectify`] restores their scale) and
        // photonbake places them itself, so xatlas packs them small and fast: the whole mesh in
        // about XATLAS_TEXELS² texels, into fixed pages (its resizable atlas can run away and
        // crash when placements fail).
        let area: f64 = indices.iter().map(|t| { let [a, b, c] = t.map(|i| Vec3::from(pos[i as usize])); 0.5 * (b - a).cross(c - a).length() as f64 }).sum();
        let pack = ffi::PackOptions {
            attempts: 32,
            texelsPerUnit: (XATLAS_TEXELS / area.max(1e-30).sqrt()) as f32,
            resolution: XATLAS_PAGE,
            maxChartSize: XATLAS_PAGE,
            blockAlign: false,
            conservative: false,
            padding: 0,
        };
        ffi::PackCharts(atlas.0, pack, None, std::ptr::null_mut());
        let a = &*atlas.0;
        if a.meshCount != 1 || a.meshes.is_null() {
            return Err(Error::Scene(format!("mesh '{name}': xatlas produced no output")));
        }
        let m = &*a.meshes;
        let verts = std::slice::from_raw_parts(m.vertexArray, m.vertexCount as usize);
        let out_idx = std::slice::from_raw_parts(m.indexArray, m.indexCount as usize);
        if out_idx.len() != idx.len() {
            return Err(Error::Scene(format!("mesh '{name}': xatlas changed the triangle count")));
        }
        let mut chart = vec![u32::MAX; verts.len()];
        for (c, ch) in std::slice::from_raw_parts(m.chartArray, m.chartCount as usize).iter().enumerate() {
            for &v in std::slice::from_raw_parts(ch.indexArray, ch.indexCount as usize) {
                chart[v as usize] = c as u32;
            }
        }
        // Faces xatlas left out of every chart (degenerate ones) become charts of their own.
        let mut count = m.chartCount;
        let indices: Vec<[u32; 3]> = out_idx.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect();
        for t in &indices {
            if t.iter().any(|&v| chart[v as usize] == u32::MAX) {
                for &v in t {
                    chart[v as usize] = count;
                }
                count += 1;
            }
        }
        let mut charts = Charts {
            xref: verts.iter().map(|v| v.xref).collect(),
            indices,
            uvs: verts.iter().map(|v| Vec2::new(v.uv[0], v.uv[1]).map(|x| if x.is_finite() { x } else { 0.0 })).collect(),
            chart,
            count,
            cut_polygons: 0,
            density: texels_per_metre,
        };
        charts.rectify(positions, texels_per_metre);
        Ok(charts)
    }
}

/// The side (texels) of the square xatlas packs a whole mesh's charts into...
const XATLAS_TEXELS: f64 = 512.0;
/// ...on pages of this side (charts larger than it are shrunk; [`Charts::rectify`] undoes it).
const XATLAS_PAGE: u32 = 1024;
/// A chart whose UV area is off from its surface's by more than this factor (after the scale
/// is undone) was not flattened well, as are charts with folded triangles: they are cut into
/// single triangles, laid flat.
const BROKEN_CHART_AREA_RATIO: f64 = 2.0;

/// Twice the signed area of a 2D triangle.
fn cross2(a: Vec2, b: Vec2, c: Vec2) -> f32 {
    (b - a).perp_dot(c - a)
}

/// Whether two 2D triangles overlap with positive area (touching edges do not count).
fn triangles_overlap(p: [Vec2; 3], q: [Vec2; 3]) -> bool {
    // Separating axis: some edge of either triangle has the other wholly on its far side.
    for (a, b) in [(p, q), (q, p)] {
        let s = cross2(a[0], a[1], a[2]).signum();
        for i in 0..3 {
            let (e0, e1) = (a[i], a[(i + 1) % 3]);
            if b.iter().all(|v| cross2(e0, e1, *v) * s <= 1e-6 * (e1 - e0).length_squared()) {
                return false;
            }
        }
    }
    true
}

impl Charts {
    /// Brings every chart to exactly `texels_per_metre` and replaces broken ones.
    ///
    /// xatlas stretches each chart along the atlas' axes to whole texels, and shrinks charts
    /// above its size limit: per chart, the two axis scales that best restore the triangles'
    /// edge lengths (least squares on the squared lengths) undo both. A chart that still does
    /// not match its surface's area, or has folded triangles ("invalid parameterization"),
    /// becomes one chart per triangle, each laid flat at the density.
    fn rectify(&mut self, positions: &[Vec3], texels_per_metre: f32) {
        let t2 = (texels_per_metre as f64).powi(2);
        let mut tris_of: Vec<Vec<usize>> = vec![Vec::new(); self.count as usize];
        for t in 0..self.indices.len() {
            tris_of[self.chart_of(t) as usize].push(t);
        }
        let mut broken = Vec::new();
        for (c, tris) in tris_of.iter().enumerate() {
            // Normal equations of Σ (X du² + Y dv² − t² L²)² over every triangle edge.
            let (mut a11, mut a12, mut a22, mut b1, mut b2) = (0.0f64, 0.0f64, 0.0f64, 0.0f64, 0.0f64);
            for &t in tris {
                let v = self.indices[t];
                for i in 0..3 {
                    let (p, q) = (v[i] as usize, v[(i + 1) % 3] as usize);
                    let d = (self.uvs[q] - self.uvs[p]).as_dvec2();
                    let l2 = (positions[self.xref[q] as usize] - positions[self.xref[p] as usize]).length_squared() as f64 * t2;
                    let (x, y) = (d.x * d.x, d.y * d.y);
                    a11 += x * x;
                    a12 += x * y;
                    a22 += y * y;
                    b1 += x * l2;
                    b2 += y * l2;
                }
            }
            let det = a11 * a22 - a12 * a12;
            let (sx2, sy2) = if det > 1e-12 * (a11 * a22).max(1e-300) { ((b1 * a22 - b2 * a12) / det, (a11 * b2 - a12 * b1) / det) } else { (f64::NAN, f64::NAN) };
            let (surface, flat): (f64, f64) = tris.iter().fold((0.0, 0.0), |(s, f), &t| {
                let [a, b, cc] = self.indices[t].map(|v| positions[self.xref[v as usize] as usize]);
                let [p, q, r] = self.indices[t].map(|v| self.uvs[v as usize]);
                (s + 0.5 * (b - a).cross(cc - a).length() as f64 * t2, f + 0.5 * cross2(p, q, r) as f64)
            });
            let scale = if sx2 > 0.0 && sy2 > 0.0 && sx2.is_finite() && sy2.is_finite() {
                glam::DVec2::new(sx2.sqrt(), sy2.sqrt())
            } else {
                glam::DVec2::splat((surface / flat.abs().max(1e-300)).sqrt())
            };
            let mut members: Vec<u32> = tris.iter().flat_map(|&t| self.indices[t]).collect();
            members.sort_unstable();
            members.dedup();
            for &v in &members {
                self.uvs[v as usize] = (self.uvs[v as usize].as_dvec2() * scale).as_vec2();
            }
            // Folded triangles (orientation against the chart's) or an area off: broken.
            let sign = flat.signum() as f32;
            let folded = tris.iter().any(|&t| {
                let [p, q, r] = self.indices[t].map(|v| self.uvs[v as usize]);
                cross2(p, q, r) * sign < 0.0
            });
            let area: f64 = tris.iter().map(|&t| {
                let [p, q, r] = self.indices[t].map(|v| self.uvs[v as usize]);
                0.5 * cross2(p, q, r).abs() as f64
            }).sum();
            let ratio = area / surface.max(1e-300);
            let finite = members.iter().all(|&v| self.uvs[v as usize].is_finite());
            if folded || !finite || !(ratio < BROKEN_CHART_AREA_RATIO && ratio > 1.0 / BROKEN_CHART_AREA_RATIO) {
                broken.push(c);
            }
        }
        let mut loose = Vec::new();
        for c in broken {
            for &t in &tris_of[c] {
                self.lay_flat(positions, t, texels_per_metre);
                loose.push(t);
            }
        }
        self.absorb(positions, &loose);
    }

    /// Unfolds the single-triangle charts `loose` into a neighbouring chart (across a shared
    /// edge, without overlap) where one takes them, in passes until none moves: xatlas leaves
    /// triangles too small for its epsilons out of every chart, and as charts of their own,
    /// with their gutter, thousands of them would fill a map with empty texels.
    fn absorb(&mut self, positions: &[Vec3], loose: &[usize]) {
        if loose.is_empty() {
            return;
        }
        let mut by_edge: HashMap<(u32, u32), Vec<usize>> = HashMap::new();
        for (t, tri) in self.indices.iter().enumerate() {
            let v = tri.map(|c| self.xref[c as usize]);
            for i in 0..3 {
                let (a, b) = (v[i], v[(i + 1) % 3]);
                by_edge.entry((a.min(b), a.max(b))).or_default().push(t);
            }
        }
        let mut members: Vec<Vec<usize>> = vec![Vec::new(); self.count as usize];
        for t in 0..self.indices.len() {
            members[self.chart_of(t) as usize].push(t);
        }
        let mut pending: Vec<usize> = loose.to_vec();
        loop {
            let before = pending.len();
            pending.retain(|&t| {
                let v = self.indices[t].map(|c| self.xref[c as usize]);
                let mut neighbours: Vec<usize> = (0..3).flat_map(|i| by_edge[&(v[i].min(v[(i + 1) % 3]), v[i].max(v[(i + 1) % 3]))].iter().copied()).filter(|&n| n != t).collect();
                neighbours.sort_unstable();
                neighbours.dedup();
                for n in neighbours {
                    if self.move_into(positions, &[n, t], self.chart_of(n), &mut members) {
                        return false;
                    }
                }
                true
            });
            if pending.len() == before || pending.is_empty() {
                break;
            }
        }
    }

    /// Makes triangle `t` a chart of its own: new corners, laid flat isometrically at
    /// `texels_per_metre`.
    fn lay_flat(&mut self, positions: &[Vec3], t: usize, texels_per_metre: f32) {
        let [a, b, c] = self.indices[t].map(|v| positions[self.xref[v as usize] as usize]);
        let e = b - a;
        let len = e.length();
        let x = if len > 0.0 { e / len } else { Vec3::X };
        let along = (c - a).dot(x);
        let height = ((c - a) - x * along).length();
        let flat = [Vec2::ZERO, Vec2::new(len, 0.0), Vec2::new(along, height)].map(|p| p * texels_per_metre);
        let chart = self.count;
        self.count += 1;
        let corners = self.indices[t];
        for (k, v) in corners.iter().enumerate() {
            self.indices[t][k] = self.uvs.len() as u32;
            self.uvs.push(flat[k]);
            self.xref.push(self.xref[*v as usize]);
            self.chart.push(chart);
        }
    }

    fn triangle_uv(&self, t: usize) -> [Vec2; 3] {
        self.indices[t].map(|v| self.uvs[v as usize])
    }

    fn chart_of(&self, t: usize) -> u32 {
        self.chart[self.indices[t][0] as usize]
    }

    /// Keeps every polygon in one chart. `polygon[t]` is the polygon of input triangle `t`.
    /// A polygon split across charts goes whole into the chart holding most of its area: its
    /// other triangles are unfolded there across the edge they share with one already in it
    /// (isometric, at the chart's scale), unless that would overlap the chart.
    pub fn keep_polygons_whole(&mut self, positions: &[Vec3], polygon: &[u32]) {
        let mut by_polygon: HashMap<u32, Vec<usize>> = HashMap::new();
        for (t, &p) in polygon.iter().enumerate().take(self.indices.len()) {
            by_polygon.entry(p).or_default().push(t);
        }
        let mut polygons: Vec<(u32, Vec<usize>)> = by_polygon.into_iter().filter(|(_, ts)| ts.len() > 1).collect();
        polygons.sort_unstable_by_key(|p| p.0);
        // Triangles per chart, for the overlap test.
        let mut members: Vec<Vec<usize>> = vec![Vec::new(); self.count as usize];
        for t in 0..self.indices.len() {
            members[self.chart_of(t) as usize].push(t);
        }
        for (_, tris) in polygons {
            let first = self.chart_of(tris[0]);
            if tris.iter().all(|&t| self.chart_of(t) == first) {
                continue;
            }
            if !self.gather_polygon(positions, &tris, &mut members) {
                self.cut_polygons += 1;
            }
        }
    }

    /// Moves a polygon's triangles into one chart (trying its charts by area held); false when
    /// no chart takes them without overlap.
    fn gather_polygon(&mut self, positions: &[Vec3], tris: &[usize], members: &mut Vec<Vec<usize>>) -> bool {
        let area = |t: usize| {
            let [a, b, c] = self.indices[t].map(|v| positions[self.xref[v as usize] as usize]);
            (b - a).cross(c - a).length()
        };
        let mut held: Vec<(u32, f32)> = Vec::new();
        for &t in tris {
            let c = self.chart_of(t);
            match held.iter_mut().find(|h| h.0 == c) {
                Some(h) => h.1 += area(t),
                None => held.push((c, area(t))),
            }
        }
        held.sort_by(|a, b| b.1.total_cmp(&a.1).then(a.0.cmp(&b.0)));
        for (target, _) in held {
            if self.move_into(positions, tris, target, members) {
                return true;
            }
        }
        // No chart takes it: the polygon becomes a chart of its own, unfolded from its first
        // triangle laid flat.
        let first = tris[0];
        members[self.chart_of(first) as usize].retain(|&m| m != first);
        self.lay_flat(positions, first, self.density);
        members.push(vec![first]);
        self.move_into(positions, tris, self.count - 1, members)
    }

    /// Unfolds `tris` into chart `target` and records the moves; false when they do not fit.
    fn move_into(&mut self, positions: &[Vec3], tris: &[usize], target: u32, members: &mut [Vec<usize>]) -> bool {
        let Some(moves) = self.unfold_into(positions, tris, target, &members[target as usize]) else { return false };
        for (t, corners) in moves {
            let old = self.chart_of(t);
            members[old as usize].retain(|&m| m != t);
            self.indices[t] = corners;
            members[target as usize].push(t);
        }
        true
    }

    /// New corners for the polygon's triangles outside `target`, unfolded from those inside it
    /// (appending the new vertices); `None` if a triangle cannot be reached or would overlap.
    fn unfold_into(&mut self, positions: &[Vec3], tris: &[usize], target: u32, chart_tris: &[usize]) -> Option<Vec<(usize, [u32; 3])>> {
        let input = |s: &Self, v: u32| s.xref[v as usize];
        let mut placed: Vec<(usize, [u32; 3])> = tris.iter().filter(|&&t| self.chart_of(t) == target).map(|&t| (t, self.indices[t])).collect();
        let mut pending: Vec<usize> = tris.iter().copied().filter(|&t| self.chart_of(t) != target).collect();
        let vertices_before = self.uvs.len();
        let mut moves = Vec::new();
        while !pending.is_empty() {
            // A pending triangle sharing an edge (two input vertices) with a placed one.
            let found = pending.iter().enumerate().find_map(|(k, &t)| {
                let tin = self.indices[t].map(|v| input(self, v));
                placed.iter().find_map(|(_, corners)| {
                    let shared: Vec<(usize, u32)> = (0..3).filter_map(|i| corners.iter().find(|&&v| input(self, v) == tin[i]).map(|&v| (i, v))).collect();
                    (shared.len() == 2).then(|| (k, t, shared, *corners))
                })
            });
            let Some((k, t, shared, neighbour)) = found else {
                self.rollback(vertices_before);
                return None;
            };
            pending.swap_remove(k);
            let apex = (0..3).find(|i| shared.iter().all(|s| s.0 != *i)).unwrap();
            let (ia, va) = shared[0];
            let (ib, vb) = shared[1];
            let p = |i: usize| positions[input(self, self.indices[t][i]) as usize];
            let (pa, pb, pc) = (p(ia), p(ib), p(apex));
            let (ua, ub) = (self.uvs[va as usize], self.uvs[vb as usize]);
            let e = pb - pa;
            let len2 = e.length_squared();
            if !(len2 > 0.0) {
                self.rollback(vertices_before);
                return None;
            }
            let along = (pc - pa).dot(e) / len2;
            let perp = ((pc - pa) - e * along).length() / len2.sqrt();
            let ue = ub - ua;
            // The neighbour's third corner lies on one side of the shared edge; the apex goes
            // on the other.
            let other = neighbour.iter().find(|&&v| v != va && v != vb).copied().unwrap();
            let side = cross2(ua, ub, self.uvs[other as usize]).signum();
            let uc = ua + ue * along - ue.perp() * (perp * side);
            let mut corners = [0u32; 3];
            corners[ia] = va;
            corners[ib] = vb;
            corners[apex] = self.uvs.len() as u32;
            self.uvs.push(uc);
            self.xref.push(input(self, self.indices[t][apex]));
            self.chart.push(target);
            let tri_uv = corners.map(|v| self.uvs[v as usize]);
            let (lo, hi) = (tri_uv[0].min(tri_uv[1]).min(tri_uv[2]), tri_uv[0].max(tri_uv[1]).max(tri_uv[2]));
            let clashes = chart_tris.iter().chain(placed.iter().map(|p| &p.0)).any(|&o| {
                let other_uv = if let Some(p) = placed.iter().find(|p| p.0 == o) { p.1.map(|v| self.uvs[v as usize]) } else { self.triangle_uv(o) };
                let (olo, ohi) = (other_uv[0].min(other_uv[1]).min(other_uv[2]), other_uv[0].max(other_uv[1]).max(other_uv[2]));
                olo.x < hi.x && lo.x < ohi.x && olo.y < hi.y && lo.y < ohi.y && triangles_overlap(tri_uv, other_uv)
            });
            if clashes || !uc.is_finite() {
                self.rollback(vertices_before);
                return None;
            }
            placed.push((t, corners));
            moves.push((t, corners));
        }
        Some(moves)
    }

    fn rollback(&mut self, vertices: usize) {
        self.uvs.truncate(vertices);
        self.xref.truncate(vertices);
        self.chart.truncate(vertices);
    }

    /// The charts that hold triangles.
    pub fn live_charts(&self) -> u32 {
        let mut live: Vec<u32> = self.indices.iter().map(|t| self.chart[t[0] as usize]).collect();
        live.sort_unstable();
        live.dedup();
        live.len() as u32
    }

    /// Drops the vertices no triangle uses any more (left behind by moved triangles).
    pub fn compact(&mut self) {
        let mut used = vec![u32::MAX; self.uvs.len()];
        let mut next = 0u32;
        for t in &mut self.indices {
            for v in t.iter_mut() {
                if used[*v as usize] == u32::MAX {
                    used[*v as usize] = next;
                    next += 1;
                }
                *v = used[*v as usize];
            }
        }
        let mut keep = vec![0u32; next as usize];
        for (old, &new) in used.iter().enumerate() {
            if new != u32::MAX {
                keep[new as usize] = old as u32;
            }
        }
        self.uvs = keep.iter().map(|&o| self.uvs[o as usize]).collect();
        self.xref = keep.iter().map(|&o| self.xref[o as usize]).collect();
        self.chart = keep.iter().map(|&o| self.chart[o as usize]).collect();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn overlap_test_separates_touching_and_finds_crossing_triangles() {
        let a = [Vec2::new(0.0, 0.0), Vec2::new(1.0, 0.0), Vec2::new(0.0, 1.0)];
        let touching = [Vec2::new(1.0, 0.0), Vec2::new(0.0, 1.0), Vec2::new(1.0, 1.0)];
        let crossing = [Vec2::new(0.2, 0.2), Vec2::new(2.0, 0.2), Vec2::new(0.2, 2.0)];
        assert!(!triangles_overlap(a, touching));
        assert!(triangles_overlap(a, crossing));
        assert!(triangles_overlap(crossing, a));
    }
}
