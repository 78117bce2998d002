//! The scene as the bake sees it: one triangle soup in a kd-tree, with per-triangle attributes
//! (object, material, normals, texture and lightmap coordinates) and the surface-hit and
//! spawn-ray helpers that every stage shares.

use crate::accel::{KdTree, KdTreeParams, Occluder, RayHit, BUNDLE_LANES};
use crate::geometry::{mikktspace, offset_ray_origin, offset_scale, Aabb, Ray, TangentFrame};
use crate::material::{reduce_materials, Coverage, MaterialModel};
use crate::photon::estimate::BOUNDARY_PROBES;
use crate::scene::{MipChain, Scene, Texture};
use glam::{Vec2, Vec3, Vec4};
use rayon::prelude::*;

// The boundary probes fit one bundle.
const _: () = assert!(BOUNDARY_PROBES <= BUNDLE_LANES);

/// Per-triangle attributes, indexed by the kd-tree's `prim`.
#[derive(Clone, Debug)]
pub struct TriangleAttributes {
    /// Object (index into `Scene::meshes`).
    pub mesh: u32,
    /// Triangle index inside its object.
    pub local: u32,
    pub material: u32,
    /// Unit geometric normal, oriented to agree with the shading normals.
    pub ng: Vec3,
    /// Self-intersection offset for points on this triangle, metres.
    pub offset: f32,
    pub area: f32,
    pub normals: [Vec3; 3],
    pub uv: [Vec2; 3],
    /// ½·log₂ of the triangle's area in texture coordinates over its area in m²: with a
    /// texture's ½·log₂(width·height) added, the mip level of a footprint one metre across
    /// (−∞ where the coordinates are degenerate).
    pub uv_lod: f32,
    /// Lightmap coordinates in the image convention, texel units are `uv · resolution`.
    pub lightmap_uv: [Vec2; 3],
}

/// Where a ray hit and what is there.
#[derive(Clone, Copy, Debug)]
pub struct SurfaceHit {
    pub p: Vec3,
    /// Geometric and shading normals, both flipped to face the incoming ray.
    pub ng: Vec3,
    pub ns: Vec3,
    pub uv: Vec2,
    pub prim: u32,
    pub material: u32,
    pub offset: f32,
    /// The ray arrived from the side opposite the triangle's own normal.
    pub backface: bool,
    pub t: f32,
    /// The vertex colour there (white where the mesh has none).
    pub tint: Vec3,
    /// Barycentric coordinates of `p` on triangle `prim`.
    pub b: Vec3,
}

/// Immutable, shared by all stages of a bake.
pub struct RenderScene {
    /// The scene's coordinates minus this are what the render scene holds: the centre of the
    /// scene's bounds, so that offsets and intersection precision follow the scene's extent,
    /// not its distance from the origin (a room 10 km away renders like one at the origin).
    pub origin: Vec3,
    pub tree: KdTree,
    pub tris: Vec<TriangleAttributes>,
    /// First prim of each object: object `o`'s triangle `t` is prim `mesh_offsets[o] + t`.
    pub mesh_offsets: Vec<u32>,
    pub materials: Vec<MaterialModel>,
    pub textures: Vec<Texture>,
    /// The mip levels of each of `textures`.
    pub texture_mips: Vec<MipChain>,
    /// Vertex colours per prim, empty when no mesh has any.
    pub tri_colors: Vec<[Vec3; 3]>,
    /// Per prim, its corners' MikkTSpace tangents ([`mikktspace`]) where the object has a
    /// normal-mapped material (zero elsewhere); empty when no material has a normal map.
    pub tri_tangents: Vec<[Vec4; 3]>,
    pub bounds: Aabb,
    /// Bounding sphere (centre, radius in metres) of all geometry.
    pub sphere_center: Vec3,
    pub sphere_radius: f32,
    /// Total surface area, m².
    pub surface_area: f64,
    /// Whether any material has a mirror or glass lobe (then caustics are traced).
    pub has_specular: bool,
    /// Whether any triangle's material has cut-outs or partial coverage: rays then test the
    /// coverage at every hit.
    pub has_coverage: bool,
}

/// The centre of the scene's bounds, rounded to a power-of-two grid at least the scene's
/// extent, so that subtracting it loses no bits of a vertex; a scene that already contains or
/// nearly contains the origin is not moved at all.
fn local_origin(scene: &Scene) -> Vec3 {
    let mut b = Aabb::EMPTY;
    for m in &scene.meshes {
        for p in &m.positions {
            b.grow(*p);
        }
    }
    if !(b.min.x <= b.max.x) {
        return Vec3::ZERO;
    }
    let c = b.center();
    let extent = (b.max - b.min).max_element().max(f32::MIN_POSITIVE);
    if c.abs().max_element() <= extent {
        return Vec3::ZERO;
    }
    let grid = 2f32.powi(extent.log2().ceil() as i32);
    (c / grid).round() * grid
}

/// Each prim's corner tangents for the objects that have a normal-mapped material (see
/// [`RenderScene::tri_tangents`]), one MikkTSpace run per object.
fn normal_map_tangents(scene: &Scene, materials: &[MaterialModel], verts: &[[Vec3; 3]], tris: &[TriangleAttributes], mesh_offsets: &[u32]) -> Vec<[Vec4; 3]> {
    let mapped = |t: &TriangleAttributes| materials[t.material as usize].normal_map.is_some();
    if !tris.iter().any(mapped) {
        return Vec::new();
    }
    let mut tangents = vec![[Vec4::ZERO; 3]; tris.len()];
    let objects: Vec<(usize, usize)> = (0..scene.meshes.len()).map(|o| (mesh_offsets[o] as usize, mesh_offsets[o] as usize + scene.meshes[o].indices.len())).collect();
    let chunks: Vec<(usize, Vec<[Vec4; 3]>)> = objects
        .into_par_iter()
        .filter(|&(lo, hi)| tris[lo..hi].iter().any(mapped))
        .map(|(lo, hi)| {
            let normals: Vec<[Vec3; 3]> = tris[lo..hi].iter().map(|t| t.normals).collect();
            let uvs: Vec<[Vec2; 3]> = tris[lo..hi].iter().map(|t| t.uv).collect();
            (lo, mikktspace(&verts[lo..hi], &normals, &uvs))
        })
        .collect();
    for (lo, t) in chunks {
        tangents[lo..lo + t.len()].copy_from_slice(&t);
    }
    tangents
}

impl RenderScene {
    /// Flattens a validated scene. Warnings from the material reduction are appended.
    pub fn build(scene: &Scene, params: &KdTreeParams, warnings: &mut Vec<String>) -> RenderScene {
        Self::build_reporting(scene, params, warnings, &|_| {})
    }

    /// [`RenderScene::build`], with the kd-tree build's finished fraction sent to `report`
    /// (see [`KdTree::build_reporting`]).
    pub fn build_reporting(scene: &Scene, params: &KdTreeParams, warnings: &mut Vec<String>, report: &(dyn Fn(f32) + Sync)) -> RenderScene {
        let materials = reduce_materials(scene, warnings);
        let n: usize = scene.triangle_count();
        let origin = local_origin(scene);
        let mut verts = Vec::with_capacity(n);
        let mut tris = Vec::with_capacity(n);
        let mut surface_area = 0.0f64;
        let mut mesh_offsets = Vec::with_capacity(scene.meshes.len());
        for (mi, m) in scene.meshes.iter().enumerate() {
            mesh_offsets.push(tris.len() as u32);
            for (ti, t) in m.indices.iter().enumerate() {
                let p = t.map(|i| m.positions[i as usize] - origin);
                let cross = (p[1] - p[0]).cross(p[2] - p[0]);
                let area = 0.5 * cross.length();
                let mut ng = cross.normalize_or_zero();
                let normals = match &m.normals {
                    Some(ns) => {
                        let v = t.map(|i| ns[i as usize]);
                        // Vertex normals of zero length fall back to the face normal.
                        v.map(|x| if x.length_squared() > 0.0 { x.normalize() } else { ng })
                    }
                    None => [ng; 3],
                };
                let avg = normals[0] + normals[1] + normals[2];
                if avg.dot(ng) < 0.0 {
                    ng = -ng;
                }
                let uv = m.uvs.as_ref().map_or([Vec2::ZERO; 3], |u| t.map(|i| u[i as usize]));
                let uv_area = 0.5 * (uv[1] - uv[0]).perp_dot(uv[2] - uv[0]).abs();
                let uv_lod = 0.5 * (uv_area / area).log2();
                let lightmap_uv = m.lightmap_uvs.as_ref().map_or([Vec2::ZERO; 3], |u| t.map(|i| u[i as usize]));
                let max_abs = p.iter().fold(0.0f32, |a, v| a.max(v.abs().max_element()));
                surface_area += area as f64;
                verts.push(p);
                tris.push(TriangleAttributes {
                    mesh: mi as u32,
                    local: ti as u32,
                    material: m.material_indices[ti],
                    ng,
                    offset: offset_scale(max_abs),
                    area,
                    normals,
                    uv,
                    uv_lod,
                    lightmap_uv,
                });
            }
        }
        let tri_colors: Vec<[Vec3; 3]> = if scene.meshes.iter().any(|m| m.colors.is_some()) {
            scene.meshes.iter().flat_map(|m| m.indices.iter().map(move |t| m.colors.as_ref().map_or([Vec3::ONE; 3], |c| t.map(|i| c[i as usize])))).collect()
        } else {
            Vec::new()
        };
        let tri_tangents = normal_map_tangents(scene, &materials, &verts, &tris, &mesh_offsets);
        for m in scene.meshes.iter().filter(|m| m.uvs.is_none()) {
            if let Some(mat) = m.material_indices.iter().map(|&i| &materials[i as usize]).find(|mat| mat.normal_map.is_some()) {
                warnings.push(format!("mesh '{}': material '{}' has a normal map but the mesh has no texture coordinates; its own normals are used", m.name, mat.name));
            }
        }
        let tree = KdTree::build_reporting(verts, params, report);
        let bounds = tree.bounds();
        let sphere_center = bounds.center();
        let sphere_radius = (bounds.diagonal() * 0.5).max(1e-6);
        let has_specular = tris.iter().any(|t| materials[t.material as usize].is_specular());
        let has_coverage = tris.iter().any(|t| materials[t.material as usize].coverage != Coverage::Solid);
        RenderScene {
            origin,
            tree,
            tris,
            mesh_offsets,
            materials,
            textures: scene.textures.clone(),
            texture_mips: scene.textures.par_iter().map(MipChain::build).collect(),
            tri_colors,
            tri_tangents,
            bounds,
            sphere_center,
            sphere_radius,
            surface_area,
            has_specular,
            has_coverage,
        }
    }

    /// The coverage of triangle `prim`'s material and the texture coordinates at barycentric
    /// weights `b` of its three vertices; `None` for a solid material.
    #[inline]
    fn coverage_at(&self, prim: u32, b: Vec3) -> Option<(&Coverage, Vec2)> {
        let a = &self.tris[prim as usize];
        let coverage = &self.materials[a.material as usize].coverage;
        (*coverage != Coverage::Solid).then(|| (coverage, a.uv[0] * b.x + a.uv[1] * b.y + a.uv[2] * b.z))
    }

    /// Whether triangle `prim`'s material has cut-outs or partial coverage anywhere.
    pub fn cut_away_somewhere(&self, prim: u32) -> bool {
        self.materials[self.tris[prim as usize].material as usize].coverage != Coverage::Solid
    }

    /// Whether triangle `prim`'s surface is absent (cut away) at barycentric weights `b` of its
    /// three vertices.
    pub fn absent(&self, prim: u32, b: Vec3) -> bool {
        self.coverage_at(prim, b).is_some_and(|(coverage, uv)| coverage.absent(&self.textures, uv))
    }

    /// Whether a ray hitting triangle `prim` at barycentrics `(u, v)` stops there: false where
    /// the material's coverage lets light through.
    #[inline]
    pub fn blocks(&self, prim: u32, u: f32, v: f32) -> bool {
        match self.coverage_at(prim, Vec3::new(1.0 - u - v, u, v)) {
            None => true,
            Some((coverage, uv)) => !coverage.passes(&self.textures, uv, coverage_hash(prim, u, v)),
        }
    }

    pub fn material(&self, hit: &SurfaceHit) -> &MaterialModel {
        &self.materials[hit.material as usize]
    }

    /// Base colour at a hit (texture applied).
    pub fn color(&self, hit: &SurfaceHit) -> Vec3 {
        self.material(hit).color(&self.textures, hit.uv) * hit.tint
    }

    /// Base colour at a hit, the texture's mean over the footprint there of a ray cone that
    /// left its origin `spread` radians wide (Akenine-Möller et al. 2019: the cone's width
    /// `hit.t · spread`, stretched by 1/|cos| of the incidence on the triangle).
    pub fn color_in_cone(&self, hit: &SurfaceHit, dir: Vec3, spread: f32) -> Vec3 {
        let mat = self.material(hit);
        let Some(t) = mat.texture else { return mat.base_color * hit.tint };
        let cos = dir.dot(hit.ng).abs().max(1e-3);
        let lod = self.footprint_lod(hit.prim, t, hit.t * spread / cos);
        mat.base_color * self.texture_mips[t].sample(&self.textures[t], hit.uv, lod) * hit.tint
    }

    /// The mip level of texture `t` over a footprint `width` metres across on triangle `prim`.
    fn footprint_lod(&self, prim: u32, t: usize, width: f32) -> f32 {
        let texture = &self.textures[t];
        let texels = 0.5 * (texture.width as f32 * texture.height as f32).log2();
        self.tris[prim as usize].uv_lod + texels + width.log2()
    }

    /// The mean normal that triangle `prim`'s normal map gives at barycentrics `b` over a
    /// footprint `width` metres across (the map's mip level there), around the unit shading
    /// normal `ns`; `ns` itself where the material has no map or the point no tangents.
    ///
    /// Its length is at most 1, and shorter the more the map's normals under the footprint
    /// spread: irradiance, linear in the normal over the hemisphere a point sees, averages
    /// over them as it does over this mean (exactly for a light that no normal there faces
    /// away from). Cycles' bake averages them the same way, by its samples' jitter.
    pub fn mapped_normal(&self, prim: u32, b: Vec3, ns: Vec3, width: f32) -> Vec3 {
        let a = &self.tris[prim as usize];
        let Some(map) = self.materials[a.material as usize].normal_map else { return ns };
        let Some(frame) = self.tri_tangents.get(prim as usize).and_then(|t| TangentFrame::at(t, b, ns)) else { return ns };
        let lod = self.footprint_lod(prim, map.texture, width);
        let uv = a.uv[0] * b.x + a.uv[1] * b.y + a.uv[2] * b.z;
        let mapped = frame.to_world(self.texture_mips[map.texture].sample(&self.textures[map.texture], uv, lod));
        if map.strength == 1.0 {
            return if mapped.is_finite() { mapped.clamp_length_max(1.0) } else { ns };
        }
        // Cycles turns each normal by the strength and normalises it; the mean keeps the map's
        // length (its spread).
        let length = mapped.length().min(1.0);
        let turned = (ns + (mapped / length - ns) * map.strength).normalize_or(ns) * length;
        if turned.is_finite() { turned } else { ns }
    }

    /// The normal that a hit's specular lobes (rough and mirror) reflect about: its material's
    /// normal map at the hit, read over a footprint `width` metres across, as Cycles shades a
    /// hit; the shading normal where there is no map. Facing the ray, unit length.
    pub fn lobe_normal(&self, hit: &SurfaceHit, width: f32) -> Vec3 {
        if self.materials[hit.material as usize].normal_map.is_none() {
            return hit.ns;
        }
        // The map's frame is the front face's: turned on the front, then flipped.
        let front = if hit.backface { -hit.ns } else { hit.ns };
        let mapped = self.mapped_normal(hit.prim, hit.b, front, width).normalize_or(front);
        if hit.backface { -mapped } else { mapped }
    }

    /// Surface data at a hit point, normals facing the ray's origin.
    pub fn surface(&self, ray: &Ray, hit: &RayHit) -> SurfaceHit {
        let a = &self.tris[hit.prim as usize];
        let v = self.tree.triangle(hit.prim);
        let w = 1.0 - hit.u - hit.v;
        let p = v[0] * w + v[1] * hit.u + v[2] * hit.v;
        let mut ns = (a.normals[0] * w + a.normals[1] * hit.u + a.normals[2] * hit.v).normalize_or_zero();
        if ns == Vec3::ZERO {
            ns = a.ng;
        }
        let uv = a.uv[0] * w + a.uv[1] * hit.u + a.uv[2] * hit.v;
        let backface = a.ng.dot(ray.dir) > 0.0;
        let (ng, ns) = if backface { (-a.ng, -ns) } else { (a.ng, ns) };
        let tint = self.tri_colors.get(hit.prim as usize).map_or(Vec3::ONE, |c| c[0] * w + c[1] * hit.u + c[2] * hit.v);
        SurfaceHit { p, ng, ns, uv, prim: hit.prim, material: a.material, offset: a.offset, backface, t: hit.t, tint, b: Vec3::new(w, hit.u, hit.v) }
    }

    /// Closest hit along `ray` with its surface data.
    pub fn trace(&self, ray: &Ray) -> Option<SurfaceHit> {
        self.intersect(ray).map(|h| self.surface(ray, &h))
    }

    /// Closest hit along `ray` on a surface that blocks light there (cut-outs are passed).
    pub fn intersect(&self, ray: &Ray) -> Option<RayHit> {
        if self.has_coverage {
            self.tree.intersect_filtered(ray, |p, u, v| self.blocks(p, u, v))
        } else {
            self.tree.intersect(ray)
        }
    }

    /// [`RenderScene::intersect`] of up to [`BUNDLE_LANES`] unbounded rays from one origin,
    /// walked together ([`KdTree::intersect_bundle`]): the same hits, in less time when the
    /// directions are close (neighbouring strata of a gather).
    pub fn intersect_bundle(&self, origin: Vec3, dirs: &[Vec3], hits: &mut [Option<RayHit>]) {
        self.intersect_segments(origin, dirs, &[f32::INFINITY; BUNDLE_LANES][..dirs.len()], hits)
    }

    /// [`RenderScene::intersect_bundle`] of segments: ray `i` ends at `t_max[i]`.
    pub fn intersect_segments(&self, origin: Vec3, dirs: &[Vec3], t_max: &[f32], hits: &mut [Option<RayHit>]) {
        if self.has_coverage {
            self.tree.intersect_bundle_filtered(origin, dirs, t_max, |p, u, v| self.blocks(p, u, v), hits)
        } else {
            self.tree.intersect_bundle(origin, dirs, t_max, hits)
        }
    }

    /// Whether anything that blocks light lies on `ray`.
    pub fn occluded(&self, ray: &Ray) -> bool {
        if self.has_coverage {
            self.tree.occluded_filtered(ray, |p, u, v| self.blocks(p, u, v))
        } else {
            self.tree.occluded(ray)
        }
    }

    /// [`RenderScene::occluded`], testing first what blocked the last ray (see
    /// [`KdTree::occluded_filtered_cached`]).
    pub fn occluded_cached(&self, ray: &Ray, last: &mut Occluder) -> bool {
        if self.has_coverage {
            self.tree.occluded_filtered_cached(ray, |p, u, v| self.blocks(p, u, v), last)
        } else {
            self.tree.occluded_filtered_cached(ray, |_, _, _| true, last)
        }
    }

    /// A ray leaving the surface at `p` (geometric normal `ng`, offset `offset`) along `dir`.
    #[inline]
    pub fn spawn(p: Vec3, ng: Vec3, offset: f32, dir: Vec3) -> Ray {
        Ray::new(offset_ray_origin(p, ng, offset, dir), dir)
    }

    /// Whether the segment from a surface point towards `target` is blocked (see
    /// [`RenderScene::shadow_ray_to`]).
    pub fn occluded_segment(&self, p: Vec3, ng: Vec3, offset: f32, target: Vec3, target_surface: Option<(Vec3, f32)>) -> bool {
        Self::shadow_ray_to(p, ng, offset, target, target_surface).is_some_and(|ray| self.occluded(&ray))
    }

    /// The shadow ray from a surface point to `target`. A target on scene geometry
    /// (`target_surface` = its normal and offset) is first moved off that surface towards `p`,
    /// and the ray is aimed from the moved origin at the moved target, so that neither end can
    /// hit its own surface at any angle. `None` when the two ends meet (nothing can block).
    pub fn shadow_ray_to(p: Vec3, ng: Vec3, offset: f32, target: Vec3, target_surface: Option<(Vec3, f32)>) -> Option<Ray> {
        let target = match target_surface {
            Some((n, off)) => offset_ray_origin(target, n, off, p - target),
            None => target,
        };
        let o = offset_ray_origin(p, ng, offset, target - p);
        let d = target - o;
        let dist = d.length();
        (dist > 0.0).then(|| Ray::segment(o, d / dist, dist))
    }

    /// [`RenderScene::occluded`] of up to [`BUNDLE_LANES`] rays from one origin, walked
    /// together: bit `i` is set when ray `i` is blocked.
    pub fn occluded_bundle(&self, origin: Vec3, dirs: &[Vec3], t_max: &[f32]) -> u32 {
        if self.has_coverage {
            self.tree.occluded_bundle_filtered(origin, dirs, t_max, |p, u, v| self.blocks(p, u, v))
        } else {
            self.tree.occluded_bundle(origin, dirs, t_max)
        }
    }
}

/// A number in [0, 1) that decides partial coverage at one hit: a hash of the triangle and the
/// hit's barycentrics, so that the same ray decides the same way on any thread.
#[inline]
fn coverage_hash(prim: u32, u: f32, v: f32) -> f32 {
    let mut h = (prim as u64) ^ ((u.to_bits() as u64) << 32) ^ ((v.to_bits() as u64).rotate_left(17));
    // SplitMix64's finaliser.
    h = (h ^ (h >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    h = (h ^ (h >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    h ^= h >> 31;
    (h >> 40) as f32 / (1u64 << 24) as f32
}

/// A surface's boundary for density estimates, found by rays: a triangle that a tangent probe
/// meets and that does not face like the surface (a wall standing on the floor), and with
/// `edges`, also where the surface itself ends (a box's face at its edge), found by rays down
/// onto it: one all of the way, then a bisection where the surface is not there.
pub struct SurfaceBoundary<'a> {
    pub rs: &'a RenderScene,
    pub edges: bool,
}

/// Halvings of the interval in which a probe's bisection finds where its surface ends: to 1/64
/// of the reach, which a density estimate's area, the star of these ends, then follows.
const EDGE_BISECTIONS: usize = 5;

impl SurfaceBoundary<'_> {
    /// Lifted off the surface by a hundredth of the reach: a wall on it is met at any height
    /// below its top, and the surface itself (and any facing like it, as a curved one ahead)
    /// is passed.
    fn lift(reach: f32) -> f32 {
        reach * 0.01
    }

    /// Whether a triangle stands across the surface of normal `n` (a wall, for the probes).
    fn crosses(&self, prim: u32, n: Vec3) -> bool {
        self.rs.tris[prim as usize].ng.dot(n).abs() < crate::photon::estimate::NORMAL_AGREEMENT
    }

    /// With `edges`, where the surface itself ends along `dir` before the `wall` found there.
    fn surface_end(&self, origin: Vec3, n: Vec3, dir: Vec3, wall: f32, lift: f32) -> f32 {
        if !self.edges {
            return wall;
        }
        // The surface under the probe, looked for from as high above to as deep below as the
        // step is far (a curved surface rises or falls by s²/2R, less than s while s < 2R).
        // Where it is there at the far end it is taken to run all the way (one ray for most
        // probes); else a bisection finds where it ends.
        let under = |s: f32| {
            let down = Ray::segment(origin + dir * s + n * s, -n, lift + 2.0 * s);
            self.rs.tree.intersect(&down).is_some_and(|h| !self.crosses(h.prim, n))
        };
        // (Just short of a wall, not along its foot.)
        let far = wall * 0.98;
        if under(far) {
            return wall;
        }
        let (mut there, mut gone) = (0.0, far);
        for _ in 0..EDGE_BISECTIONS {
            let s = 0.5 * (there + gone);
            if under(s) {
                there = s;
            } else {
                gone = s;
            }
        }
        0.5 * (there + gone)
    }
}

impl crate::photon::estimate::Boundary for SurfaceBoundary<'_> {
    fn distance(&self, p: Vec3, n: Vec3, dir: Vec3, reach: f32) -> f32 {
        let lift = Self::lift(reach);
        let origin = p + n * lift;
        let wall = self.rs.tree.intersect_filtered(&Ray::segment(origin, dir, reach), |prim, _, _| self.crosses(prim, n)).map_or(reach, |h| h.t);
        self.surface_end(origin, n, dir, wall, lift)
    }

    /// The six wall probes leave from one point: traced as one bundle, with the same answers
    /// as [`Self::distance`].
    fn distances(&self, p: Vec3, n: Vec3, dirs: &[Vec3; BOUNDARY_PROBES], reach: f32) -> [f32; BOUNDARY_PROBES] {
        let lift = Self::lift(reach);
        let origin = p + n * lift;
        let mut hits = [None; BOUNDARY_PROBES];
        self.rs.tree.intersect_bundle_filtered(origin, dirs, &[reach; BOUNDARY_PROBES], |prim, _, _| self.crosses(prim, n), &mut hits);
        std::array::from_fn(|i| self.surface_end(origin, n, dirs[i], hits[i].map_or(reach, |h| h.t), lift))
    }
}

#[cfg(test)]
mod boundary_tests {
    use super::*;
    use crate::photon::estimate::Boundary;
    use crate::testing::{soup_scene, uv_sphere};

    #[test]
    fn the_boundary_is_a_wall_standing_on_the_surface_or_where_the_surface_ends() {
        // A floor x ∈ [-1, 0], y ∈ [0, 1] and a wall on its edge x = 0.
        let (a, b, c, d) = (Vec3::new(-1.0, 0.0, 0.0), Vec3::new(0.0, 0.0, 0.0), Vec3::new(0.0, 1.0, 0.0), Vec3::new(-1.0, 1.0, 0.0));
        let (e, f) = (Vec3::new(0.0, 0.0, 1.0), Vec3::new(0.0, 1.0, 1.0));
        let tris = [[a, b, c], [a, c, d], [b, e, f], [b, f, c]];
        let s = soup_scene("Corner", &tris, Default::default(), 8);
        let rs = RenderScene::build(&s, &Default::default(), &mut vec![]);
        // The scene is re-centred on import: points in its frame.
        let at = |x: f32, y: f32| Vec3::new(x, y, 0.0) - rs.origin;
        let walls = SurfaceBoundary { rs: &rs, edges: false };
        let edges = SurfaceBoundary { rs: &rs, edges: true };
        let p = at(-0.1, 0.5);
        assert!((walls.distance(p, Vec3::Z, Vec3::X, 0.5) - 0.1).abs() < 0.01, "the wall 0.1 m away");
        assert_eq!(walls.distance(p, Vec3::Z, Vec3::Y, 0.3), 0.3, "open floor within reach");
        // The floor's far edge (x = -1) is found only with `edges`, to 1/64 of the reach.
        let q = at(-0.8, 0.5);
        assert_eq!(walls.distance(q, Vec3::Z, Vec3::NEG_X, 0.6), 0.6);
        let got = edges.distance(q, Vec3::Z, Vec3::NEG_X, 0.6);
        assert!((got - 0.2).abs() <= 0.6 / 64.0 + 1e-4, "edge 0.2 m away, found at {got}");
        assert_eq!(edges.distance(q, Vec3::Z, Vec3::Y, 0.3), 0.3);

        // Inside a sphere the surface curves up ahead and facing like the point: no boundary.
        let sphere = soup_scene("Sphere", &uv_sphere(Vec3::ZERO, 1.0, 32, 64, true), Default::default(), 8);
        let rs = RenderScene::build(&sphere, &Default::default(), &mut vec![]);
        let bottom = Vec3::new(0.0, 0.0, -0.999) - rs.origin;
        for dir in [Vec3::X, Vec3::Y, Vec3::NEG_X] {
            let d = SurfaceBoundary { rs: &rs, edges: true }.distance(bottom, Vec3::Z, dir, 0.3);
            assert_eq!(d, 0.3, "inside the sphere along {dir}");
        }
    }

    #[test]
    fn a_small_face_reads_its_own_density_within_its_edges() {
        use crate::photon::estimate::{irradiance, irradiance_within, Estimate, KindMask};
        use crate::photon::{NearestHeap, PathKind, Photon, PhotonMap};
        // The 0.25 m square end of a 1.6 m post, and photons of 1 W/m² on that end only, in a
        // jittered grid: a disc of 60 photons is wider than the end, and reaches past its edges
        // where there are none.
        let (size, height) = (0.25f32, 1.6f32);
        let post = crate::testing::closed_box(Vec3::ZERO, Vec3::new(size, size, height), 2);
        let rs = RenderScene::build(&soup_scene("Post", &post, Default::default(), 8), &Default::default(), &mut vec![]);
        let at = |x: f32, y: f32| Vec3::new(x, y, height) - rs.origin;
        let mut rng = crate::sampling::Rng::new(5, 5);
        let cells = 10;
        let cell = size / cells as f32;
        let mut photons = Vec::new();
        for i in 0..cells {
            for j in 0..cells {
                let (x, y) = ((i as f32 + rng.next_f32()) * cell, (j as f32 + rng.next_f32()) * cell);
                photons.push(Photon::new(at(x, y), Vec3::splat(cell * cell), Vec3::Z, PathKind::Indirect, 0));
            }
        }
        let map = PhotonMap::build(photons);
        let mut heap = NearestHeap::new();
        let boundary = SurfaceBoundary { rs: &rs, edges: true };
        // 60 photons of the 100, and more than there are (the disc is then the whole 0.3 m).
        for k in [60, 150] {
            let est = Estimate { k, max_dist: 0.3, kinds: KindMask::ALL, cone_filter: false };
            let (mut bounded, mut unbounded, mut count) = (0.0, 0.0, 0);
            for i in 0..10 {
                for j in 0..10 {
                    let p = at((i as f32 + 0.5) * size / 10.0, (j as f32 + 0.5) * size / 10.0);
                    bounded += irradiance_within(&map, p, Vec3::Z, &est, &mut heap, &boundary).0.x;
                    unbounded += irradiance(&map, p, Vec3::Z, &est, &mut heap).x;
                    count += 1;
                }
            }
            let (bounded, unbounded) = (bounded / count as f32, unbounded / count as f32);
            assert!((bounded - 1.0).abs() < 0.05, "k = {k}: mean over the end within its edges {bounded}, want 1");
            assert!(unbounded < 0.7, "k = {k}: over whole discs {unbounded}, which this test must tell apart");
        }
    }
}
