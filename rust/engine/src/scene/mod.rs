//! The scene model: meshes, materials, textures, lights and the world, in Blender/Cycles units
//! (metres, watts). Every importer (glTF, the Python binding) fills one of these; [`validate`]
//! checks it before a bake.

mod gltf_accessor;
pub mod environment_file;
pub mod gltf_file;
pub mod gltf_import;
mod mip;
pub mod units;
mod validate;

pub use mip::MipChain;
pub use validate::{ValidationReport, MAX_RESOLUTION};

use glam::{DVec3, Vec2, Vec3};

/// A mesh object: one lightmap per object (or its share of an atlas page).
#[derive(Clone, Debug)]
pub struct Mesh {
    /// Object name (glTF node name, or mesh name when the node has none). Unique names are not
    /// required; output files are named safely from them.
    pub name: String,
    /// World-space positions in metres, relative to [`Scene::origin`].
    pub positions: Vec<Vec3>,
    /// Per-vertex shading normals (unit); `None` = flat shading from the geometric normals.
    pub normals: Option<Vec<Vec3>>,
    /// Material texture coordinates (glTF `TEXCOORD_0`), image convention: v = 0 is the top row.
    pub uvs: Option<Vec<Vec2>>,
    /// Lightmap coordinates per vertex (glTF `TEXCOORD_1`), image convention like `uvs`.
    pub lightmap_uvs: Option<Vec<Vec2>>,
    /// Linear RGB per vertex (glTF `COLOR_0`, Blender's colour attribute): multiplies the base
    /// colour.
    pub colors: Option<Vec<Vec3>>,
    pub indices: Vec<[u32; 3]>,
    /// Per triangle, an index into [`Scene::materials`].
    pub material_indices: Vec<u32>,
    /// Per triangle, the polygon (face) it was cut from, when the source had polygons: an
    /// unwrap keeps every polygon in one chart.
    pub polygons: Option<Vec<u32>>,
    /// Lightmap width and height in texels; 0: from the bake's texel density and the mesh's
    /// area.
    pub resolution: u32,
    /// Multiplies the bake's texel density for this object (Unity's "Scale in Lightmap").
    pub lightmap_scale: f32,
    /// Whether this object gets a lightmap at all (it lights others either way).
    pub bake: bool,
    /// Where the mesh came from in a glTF file, for writing the baked file back.
    pub source: Option<MeshSource>,
    /// Triangles validation dropped (degenerate), as indices into the triangles the mesh was
    /// given, ascending: a caller that hands triangles in (Blender) maps results back with it.
    pub dropped_triangles: Vec<u32>,
}

impl Default for Mesh {
    fn default() -> Self {
        Mesh {
            name: String::new(),
            positions: Vec::new(),
            normals: None,
            uvs: None,
            lightmap_uvs: None,
            colors: None,
            indices: Vec::new(),
            material_indices: Vec::new(),
            polygons: None,
            resolution: 0,
            lightmap_scale: 1.0,
            bake: true,
            source: None,
            dropped_triangles: Vec::new(),
        }
    }
}

/// A glTF primitive's share of a merged [`Mesh`].
#[derive(Clone, Debug, PartialEq)]
pub struct PrimitiveRange {
    /// Primitive index in the glTF mesh.
    pub primitive: usize,
    pub first_vertex: u32,
    pub vertex_count: u32,
    pub first_triangle: u32,
    pub triangle_count: u32,
}

/// Provenance of an imported mesh: the glTF node and mesh, the primitives merged into it, and
/// for every current vertex and triangle the one of the merged original it stands for (they
/// change when validation drops degenerate triangles or xatlas splits vertices).
#[derive(Clone, Debug, PartialEq)]
pub struct MeshSource {
    pub node: usize,
    pub mesh: usize,
    pub primitives: Vec<PrimitiveRange>,
    /// The node's transform mirrors: the importer swapped two indices of every triangle.
    pub mirrored: bool,
    pub vertex_origin: Vec<u32>,
    pub triangle_origin: Vec<u32>,
}

/// A base-colour texture in linear RGB, or a normal map's tangent-space unit normals (see
/// [`Texture::normal_map`]), row 0 at the top.
#[derive(Clone, Debug)]
pub struct Texture {
    pub name: String,
    pub width: u32,
    pub height: u32,
    pub texels: Vec<Vec3>,
    /// Coverage (alpha, linear 0–1) per texel, when the image has an alpha channel that some
    /// material reads; `None` reads as 1. A coverage-only texture has no `texels`.
    pub alpha: Option<Vec<f32>>,
}

/// The four texels around image-convention `uv` of a `width × height` image (top-left,
/// top-right, bottom-left, bottom-right) and the fractions between them, for a bilinear lookup
/// with texel centres at half-integers. Columns wrap; rows wrap too, or with `clamp_rows` stop
/// at the first and last row (an equirectangular image's poles). `None` at a non-finite `uv`.
#[inline]
pub(crate) fn bilinear_taps(width: u32, height: u32, uv: Vec2, clamp_rows: bool) -> Option<([usize; 4], f32, f32)> {
    let (w, h) = (width as i64, height as i64);
    let x = uv.x * width as f32 - 0.5;
    let y = uv.y * height as f32 - 0.5;
    if !(x.is_finite() && y.is_finite()) {
        return None;
    }
    let (x0, y0) = (x.floor(), y.floor());
    let (xi, yi) = (x0 as i64, y0 as i64);
    // One wrap per axis (a division); the next column or row wraps by comparison.
    let (c0, r0) = (xi.rem_euclid(w), if clamp_rows { yi.clamp(0, h - 1) } else { yi.rem_euclid(h) });
    let c1 = if c0 + 1 == w { 0 } else { c0 + 1 };
    let r1 = if clamp_rows { (yi + 1).clamp(0, h - 1) } else if r0 + 1 == h { 0 } else { r0 + 1 };
    let at = |c: i64, r: i64| (r * w + c) as usize;
    Some(([at(c0, r0), at(c1, r0), at(c0, r1), at(c1, r1)], x - x0, y - y0))
}

/// Bilinear lookup with repeat wrapping at image-convention `uv` in the `width × height`
/// colours `texels` (row 0 at the top); black at a non-finite `uv`.
#[inline]
pub(crate) fn bilinear_rgb(texels: &[Vec3], width: u32, height: u32, uv: Vec2) -> Vec3 {
    let Some(([a, b, c, d], fx, fy)) = bilinear_taps(width, height, uv, false) else { return Vec3::ZERO };
    texels[a].lerp(texels[b], fx).lerp(texels[c].lerp(texels[d], fx), fy)
}

impl Texture {
    /// A tangent-space normal map from its stored values `rgb` (0–1 per channel, row 0 at the
    /// top, OpenGL's convention: green is +bitangent, as glTF and Blender have it): each texel
    /// the unit vector `2·rgb − 1`, so that a mean of texels (a mip level) is the mean normal.
    /// A texel of zero length reads as the unperturbed normal (0, 0, 1).
    pub fn normal_map(name: &str, width: u32, height: u32, rgb: impl Iterator<Item = Vec3>) -> Texture {
        let texels = rgb.map(|c| (c * 2.0 - Vec3::ONE).try_normalize().unwrap_or(Vec3::Z)).collect();
        Texture { name: name.to_string(), width, height, texels, alpha: None }
    }

    /// Bilinear lookup with repeat wrapping at image-convention `uv`.
    #[inline]
    pub fn sample(&self, uv: Vec2) -> Vec3 {
        // A coverage-only texture has no colour: white.
        if self.texels.is_empty() {
            return Vec3::ONE;
        }
        bilinear_rgb(&self.texels, self.width, self.height, uv)
    }

    /// Bilinear coverage at `uv` (repeat wrapping), 1 without an alpha channel; 0 at a
    /// non-finite `uv`.
    pub fn sample_alpha(&self, uv: Vec2) -> f32 {
        let Some(alpha) = &self.alpha else { return 1.0 };
        let Some(([a, b, c, d], fx, fy)) = bilinear_taps(self.width, self.height, uv, false) else { return 0.0 };
        let lerp = |p: f32, q: f32, f: f32| p + (q - p) * f;
        lerp(lerp(alpha[a], alpha[b], fx), lerp(alpha[c], alpha[d], fx), fy)
    }
}

/// How a material's alpha (coverage) lets light through, as glTF's `alphaMode`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum AlphaMode {
    /// Alpha is ignored: the surface is solid.
    Opaque,
    /// A cut-out: where alpha < `cutoff` the surface is not there at all.
    Mask { cutoff: f32 },
    /// Partial coverage: light passes with probability 1 − alpha (Cycles' transparency).
    Blend,
}

impl AlphaMode {
    /// `OPAQUE`, `MASK` or `BLEND` (any case), the mask with `cutoff`.
    pub fn parse(mode: &str, cutoff: f32) -> Option<AlphaMode> {
        match mode.to_ascii_uppercase().as_str() {
            "OPAQUE" => Some(AlphaMode::Opaque),
            "MASK" => Some(AlphaMode::Mask { cutoff }),
            "BLEND" => Some(AlphaMode::Blend),
            _ => None,
        }
    }
}

/// Principled-BSDF-like material parameters (the glTF PBR subset photonbake models).
#[derive(Clone, Debug)]
pub struct Material {
    pub name: String,
    /// Linear base colour, multiplied by the texture when there is one.
    pub base_color: Vec3,
    /// Index into [`Scene::textures`], sampled with the mesh's `uvs`.
    pub base_color_texture: Option<usize>,
    pub metallic: f32,
    pub roughness: f32,
    /// Weight of the glass (transmission) lobe, `KHR_materials_transmission`.
    pub transmission: f32,
    pub ior: f32,
    /// Weight of the dielectric specular layer (`KHR_materials_specular`; Blender's Specular
    /// IOR Level × 2). 0 = no specular reflection on the dielectric base.
    pub specular: f32,
    /// Emitted radiance in W/(m²·sr): emission colour × strength. Emits from both faces.
    pub emission: Vec3,
    /// Coverage factor (glTF's base colour alpha), multiplied by `alpha_texture`'s alpha.
    pub alpha: f32,
    /// Index into [`Scene::textures`] whose alpha channel is the coverage (glTF: the base colour
    /// texture), sampled with the mesh's `uvs`.
    pub alpha_texture: Option<usize>,
    pub alpha_mode: AlphaMode,
    /// Set where `metallic` is the mean of a texture channel (× factor): its range over it.
    pub metallic_texture: Option<TexturedScalar>,
    /// Set where `roughness` is the mean of a texture channel (× factor): its range over it.
    pub roughness_texture: Option<TexturedScalar>,
    /// A tangent-space normal map (glTF's `normalTexture`, Blender's Normal Map node), read
    /// with the mesh's `uvs` and MikkTSpace tangents.
    pub normal_texture: Option<NormalTexture>,
}

/// A material's tangent-space normal map.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NormalTexture {
    /// Index into [`Scene::textures`] of a [`Texture::normal_map`].
    pub texture: usize,
    /// How far the map turns the normal, as Cycles' Normal Map node's Strength (Blender's glTF
    /// importer makes glTF's `scale` this): the normal is `n + strength·(n_map − n)`,
    /// normalised. 1: the map's own normal; 0: none.
    pub strength: f32,
}

/// A scalar material input read from a texture channel (× the material's factor), which the
/// engine reads at every hit. The material's own value holds the channel's mean, for messages
/// and for callers that want one number.
#[derive(Clone, Debug, PartialEq)]
pub struct TexturedScalar {
    /// The texture's name, for messages.
    pub texture: String,
    pub min: f32,
    pub max: f32,
    /// The values, shared by the clones a bake makes of the scene (and by the two inputs that
    /// one glTF metallic-roughness image holds).
    pub map: std::sync::Arc<ScalarMap>,
    /// Which of the map's channels.
    pub channel: usize,
}

impl TexturedScalar {
    /// `(mean, input)` of `factor × values`, a `width × height` channel (row 0 at the top);
    /// `None` for no values, a count that is not `width × height` or a non-finite value.
    pub fn summarise(texture: &str, factor: f32, width: u32, height: u32, values: &[f32]) -> Option<(f32, TexturedScalar)> {
        let [one] = Self::summarise_channels(texture, [factor], width, height, [values])?;
        Some(one)
    }

    /// [`Self::summarise`] of channels of one image, kept in one map: a hit reads them from
    /// the same memory.
    pub fn summarise_channels<const N: usize>(texture: &str, factors: [f32; N], width: u32, height: u32, values: [&[f32]; N]) -> Option<[(f32, TexturedScalar); N]> {
        let count = width as usize * height as usize;
        let mut ranges = [(0.0f32, 0.0f32, 0.0f32); N];
        for (c, (&factor, v)) in factors.iter().zip(values).enumerate() {
            if count == 0 || v.len() != count || !factor.is_finite() || v.iter().any(|x| !x.is_finite()) {
                return None;
            }
            let sum: f64 = v.iter().map(|&x| x as f64).sum();
            let (min, max) = v.iter().fold((f32::INFINITY, f32::NEG_INFINITY), |(a, b), &x| (a.min(x), b.max(x)));
            let (lo, hi) = if factor >= 0.0 { (min * factor, max * factor) } else { (max * factor, min * factor) };
            ranges[c] = ((sum / count as f64) as f32 * factor, lo, hi);
        }
        let interleaved = (0..count).flat_map(|i| (0..N).map(move |c| values[c][i] * factors[c]));
        let map = std::sync::Arc::new(ScalarMap::new(width, height, &ranges.map(|r| (r.1, r.2)), interleaved));
        Some(std::array::from_fn(|c| (ranges[c].0, TexturedScalar { texture: texture.to_string(), min: ranges[c].1, max: ranges[c].2, map: map.clone(), channel: c })))
    }
}

/// Up to [`ScalarMap::CHANNELS`] channels of a texture, interleaved, each quantised to 8 bits
/// over its own range `[lo, hi]` (within (hi − lo)/510 of an 8-bit source's values; a 1024²
/// channel takes 1 MiB), row 0 at the top.
#[derive(Clone, PartialEq)]
pub struct ScalarMap {
    width: u32,
    height: u32,
    channels: usize,
    lo: [f32; ScalarMap::CHANNELS],
    /// `(hi − lo) / 255`: one code step, per channel.
    step: [f32; ScalarMap::CHANNELS],
    codes: Vec<u8>,
}

impl std::fmt::Debug for ScalarMap {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "ScalarMap({}×{}×{})", self.width, self.height, self.channels)
    }
}

impl ScalarMap {
    pub const CHANNELS: usize = 2;

    /// The `width × height` texels of `ranges.len()` channels (`values` interleaved, each
    /// within its `(lo, hi)`), quantised.
    pub fn new(width: u32, height: u32, ranges: &[(f32, f32)], values: impl Iterator<Item = f32>) -> ScalarMap {
        let channels = ranges.len().clamp(1, Self::CHANNELS);
        let (mut lo, mut step) = ([0.0; Self::CHANNELS], [0.0; Self::CHANNELS]);
        for (c, &(l, h)) in ranges.iter().take(channels).enumerate() {
            (lo[c], step[c]) = (l, (h - l).max(0.0) / 255.0);
        }
        let codes = values
            .enumerate()
            .map(|(i, v)| {
                let c = i % channels;
                // `as` truncates: + 0.5 rounds the non-negative codes.
                if step[c] > 0.0 { ((v - lo[c]) / step[c] + 0.5).clamp(0.0, 255.0) as u8 } else { 0 }
            })
            .collect();
        ScalarMap { width, height, channels, lo, step, codes }
    }

    /// Bytes the values take.
    pub fn bytes(&self) -> usize {
        self.codes.len()
    }

    /// Bilinear values of every channel at image-convention `uv`, repeat wrapping; each
    /// channel's `lo` at a non-finite `uv`.
    #[inline]
    pub fn sample_all(&self, uv: Vec2) -> [f32; Self::CHANNELS] {
        let Some((taps, fx, fy)) = bilinear_taps(self.width, self.height, uv, false) else { return self.lo };
        let k = self.channels;
        std::array::from_fn(|c| {
            if c >= k {
                return 0.0;
            }
            let v = |t: usize| self.codes[taps[t] * k + c] as f32;
            let lerp = |p: f32, q: f32, f: f32| p + (q - p) * f;
            self.lo[c] + self.step[c] * lerp(lerp(v(0), v(1), fx), lerp(v(2), v(3), fx), fy)
        })
    }

    /// Bilinear value of `channel` at image-convention `uv` (see [`Self::sample_all`]).
    #[inline]
    pub fn sample(&self, uv: Vec2, channel: usize) -> f32 {
        self.sample_all(uv)[channel.min(Self::CHANNELS - 1)]
    }
}

impl Default for Material {
    fn default() -> Self {
        Self {
            name: "default".into(),
            base_color: Vec3::splat(0.8),
            base_color_texture: None,
            metallic: 0.0,
            roughness: 1.0,
            transmission: 0.0,
            ior: 1.45,
            specular: 0.0,
            emission: Vec3::ZERO,
            alpha: 1.0,
            alpha_texture: None,
            alpha_mode: AlphaMode::Opaque,
            metallic_texture: None,
            roughness_texture: None,
            normal_texture: None,
        }
    }
}

/// Shape of an area light.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum AreaShape {
    Square,
    Rectangle,
    Disk,
    Ellipse,
}

impl AreaShape {
    pub fn parse(s: &str) -> Option<AreaShape> {
        match s.to_ascii_uppercase().as_str() {
            "SQUARE" => Some(AreaShape::Square),
            "RECTANGLE" => Some(AreaShape::Rectangle),
            "DISK" => Some(AreaShape::Disk),
            "ELLIPSE" => Some(AreaShape::Ellipse),
            _ => None,
        }
    }
}

/// An analytic light, in Blender's conventions (DESIGN.md "Units").
#[derive(Clone, Debug, PartialEq)]
pub enum LightKind {
    /// Radiant intensity `power/(4π)` W/sr in every direction. A radius > 0 makes it a disk of
    /// that radius facing the lit point (Blender's soft falloff): soft shadows.
    Point { position: Vec3, radius: f32 },
    /// A point light masked to a cone: `spot_size` is the full cone angle in radians,
    /// `spot_blend` in [0, 1] the smooth edge. Power is not concentrated into the cone.
    Spot { position: Vec3, direction: Vec3, spot_size: f32, spot_blend: f32, radius: f32 },
    /// Distant light travelling along `direction`; `power` is the irradiance in W/m² on a
    /// surface facing it; `angle` the angular diameter in radians.
    Sun { direction: Vec3, angle: f32 },
    /// One-sided emitter of total `power` W emitting along `-local z`: `axis_x`, `axis_y` are
    /// unit vectors of its plane, `size_x`, `size_y` its extent in metres (diameters for disks
    /// and ellipses; `size_y` is ignored for squares and disks).
    Area { position: Vec3, axis_x: Vec3, axis_y: Vec3, shape: AreaShape, size_x: f32, size_y: f32 },
}

#[derive(Clone, Debug, PartialEq)]
pub struct Light {
    pub name: String,
    pub kind: LightKind,
    /// Linear colour, multiplied with `power`.
    pub color: Vec3,
    /// Watts (point, spot, area) or W/m² (sun).
    pub power: f32,
}

/// The environment: radiance `color` (Blender's world Background colour × strength), times an
/// equirectangular `image` when there is one (Blender's Environment Texture on the Background).
#[derive(Clone, Debug, PartialEq)]
pub struct World {
    pub color: Vec3,
    pub image: Option<std::sync::Arc<EnvironmentImage>>,
    /// The scene is in glTF's frame (Y up), which Blender's exporter makes of Blender's
    /// (x, y, z) as (x, z, −y): the image is mapped as Blender maps it before that turn.
    pub y_up: bool,
}

impl World {
    /// A uniform world of radiance `color`, W/(m²·sr).
    pub fn uniform(color: Vec3) -> World {
        World { color, image: None, y_up: false }
    }

    /// The brightest radiance it holds (per channel maximum).
    pub fn peak(&self) -> f32 {
        self.color.max_element() * self.image_peak()
    }

    /// The image's brightest texel (per channel maximum), 1 without an image.
    pub fn image_peak(&self) -> f32 {
        self.image.as_ref().map_or(1.0, |i| i.texels.iter().fold(0.0f32, |a, t| a.max(t.max_element())))
    }
}

/// An equirectangular image of linear radiance, row 0 at the top (the zenith), column 0 at
/// u = 0 of Blender's mapping (see `lights::environment`).
#[derive(Clone, Debug, PartialEq)]
pub struct EnvironmentImage {
    pub width: u32,
    pub height: u32,
    pub texels: Vec<Vec3>,
}

/// A whole scene, ready to validate and bake.
#[derive(Clone, Debug, Default)]
pub struct Scene {
    pub meshes: Vec<Mesh>,
    pub materials: Vec<Material>,
    pub textures: Vec<Texture>,
    pub lights: Vec<Light>,
    pub world: Option<World>,
    /// World-space position (metres, double precision) that every position is relative to.
    /// Importers re-centre scenes on their bounds so that single-precision geometry keeps its
    /// precision however far the scene is from the origin.
    pub origin: DVec3,
    /// Where the scene came from (a file name), for messages.
    pub source: String,
}

impl Scene {
    pub fn new(source: impl Into<String>) -> Self {
        Self { source: source.into(), ..Default::default() }
    }

    pub fn triangle_count(&self) -> usize {
        self.meshes.iter().map(|m| m.indices.len()).sum()
    }

    /// Moves [`Scene::origin`] to the centre of the geometry's bounds, shifting positions and
    /// lights so that nothing moves in the world.
    pub fn recenter(&mut self) {
        let mut lo = Vec3::splat(f32::INFINITY);
        let mut hi = Vec3::splat(f32::NEG_INFINITY);
        for m in &self.meshes {
            for p in &m.positions {
                if p.is_finite() {
                    lo = lo.min(*p);
                    hi = hi.max(*p);
                }
            }
        }
        if !(lo.x <= hi.x) {
            return;
        }
        let c = (lo + hi) * 0.5;
        if c == Vec3::ZERO {
            return;
        }
        for m in &mut self.meshes {
            for p in &mut m.positions {
                *p -= c;
            }
        }
        for l in &mut self.lights {
            match &mut l.kind {
                LightKind::Point { position, .. } | LightKind::Spot { position, .. } | LightKind::Area { position, .. } => {
                    *position -= c
                }
                LightKind::Sun { .. } => {}
            }
        }
        self.origin += c.as_dvec3();
    }
}
