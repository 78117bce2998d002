//! glTF 2.0 import (`.gltf` or `.glb`): every node with a mesh becomes a [`Mesh`] object with
//! its world transform applied (in double precision, then re-centred), lights come from
//! `KHR_lights_punctual` converted back to Blender units, materials from the PBR
//! metallic-roughness model with the transmission, IOR, specular and emissive-strength
//! extensions.

use super::{gltf_accessor, gltf_file};
use super::units::{punctual_watts, spot_from_cones, sun_irradiance};
use super::{AlphaMode, Light, LightKind, Material, Mesh, MeshSource, NormalTexture, PrimitiveRange, Scene, Texture, TexturedScalar};
use crate::error::{Error, Result};
use glam::{DMat3, DMat4, DVec3, Vec2, Vec3};
use std::path::Path;

/// What the importer could not represent, as warnings naming the object.
#[derive(Debug, Default)]
pub struct ImportReport {
    pub warnings: Vec<String>,
}

/// Reads a glTF file. Any problem (unreadable file, invalid JSON, accessors out of range) is
/// an error naming the file.
pub fn load(path: &Path) -> Result<(Scene, ImportReport)> {
    let bytes = std::fs::read(path).map_err(|e| Error::file(path, format!("cannot read: {e}")))?;
    let base = path.parent().map(|p| p.to_path_buf());
    load_bytes(&bytes, base.as_deref(), &path.display().to_string())
}

/// Parses glTF/GLB bytes; `base` resolves external buffers and images of a `.gltf`.
pub fn load_bytes(bytes: &[u8], base: Option<&Path>, source: &str) -> Result<(Scene, ImportReport)> {
    let file = gltf_file::open(bytes, base, source)?;
    // The crate's readers trust the document: a panic on data the checks missed is an error.
    let converted = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| convert(&file.document, &file.buffers, file.decoded_images(), source)));
    match converted {
        Ok(r) => r,
        Err(_) => Err(Error::file(source, "malformed glTF (accessor data out of range)")),
    }
}

/// A mesh object being imported: its world positions stay in double precision until the scene
/// is re-centred.
struct Pending {
    mesh: Mesh,
    world: Vec<DVec3>,
}

/// A decoded glTF colour image as a linear-RGB texture (8-bit sRGB codes; `None` for other
/// formats), with its alpha channel when `keep_alpha` and the image has one that is not all 1.
pub(crate) fn decode_texture(name: &str, img: &gltf::image::Data, keep_alpha: bool) -> Option<Texture> {
    use gltf::image::Format;
    let (w, h) = (img.width, img.height);
    let n = (w as usize) * (h as usize);
    let px = &img.pixels;
    let lut = crate::srgb::decode_table();
    let (texels, alpha): (Vec<Vec3>, Option<Vec<f32>>) = match img.format {
        Format::R8G8B8 if px.len() >= 3 * n => (px.chunks_exact(3).take(n).map(|c| Vec3::new(lut[c[0] as usize], lut[c[1] as usize], lut[c[2] as usize])).collect(), None),
        Format::R8G8B8A8 if px.len() >= 4 * n => (
            px.chunks_exact(4).take(n).map(|c| Vec3::new(lut[c[0] as usize], lut[c[1] as usize], lut[c[2] as usize])).collect(),
            keep_alpha.then(|| px.chunks_exact(4).take(n).map(|c| c[3] as f32 / 255.0).collect()),
        ),
        Format::R8 if px.len() >= n => (px.iter().take(n).map(|&c| Vec3::splat(lut[c as usize])).collect(), None),
        Format::R8G8 if px.len() >= 2 * n => (
            px.chunks_exact(2).take(n).map(|c| Vec3::splat(lut[c[0] as usize])).collect(),
            keep_alpha.then(|| px.chunks_exact(2).take(n).map(|c| c[1] as f32 / 255.0).collect()),
        ),
        _ => return None,
    };
    let alpha = alpha.filter(|a: &Vec<f32>| a.iter().any(|&x| x < 1.0));
    Some(Texture { name: name.to_string(), width: w, height: h, texels, alpha })
}

/// The `KHR_texture_transform` of a texture reference as a map of its UVs (offset · rotation ·
/// scale, the extension's order), or `None` without one.
pub(crate) fn uv_transform(info: &gltf::texture::Info) -> Option<glam::Affine2> {
    let t = info.texture_transform()?;
    let (s, c) = t.rotation().sin_cos();
    // glTF's rotation matrix [[cos, sin], [−sin, cos]] (columns below).
    let rotation = glam::Mat2::from_cols(Vec2::new(c, -s), Vec2::new(s, c));
    Some(glam::Affine2::from_mat2_translation(rotation * glam::Mat2::from_diagonal(Vec2::from(t.scale())), Vec2::from(t.offset())))
}

/// One linear channel (0 = R … 3 = A) of an 8-bit glTF image, or `None` for other formats or a
/// channel it lacks.
fn image_channel(img: &gltf::image::Data, channel: usize) -> Option<Vec<f32>> {
    use gltf::image::Format;
    let stride = match img.format {
        Format::R8 => 1,
        Format::R8G8 => 2,
        Format::R8G8B8 => 3,
        Format::R8G8B8A8 => 4,
        _ => return None,
    };
    let n = (img.width as usize) * (img.height as usize);
    if channel >= stride || img.pixels.len() < stride * n {
        return None;
    }
    Some(img.pixels.chunks_exact(stride).take(n).map(|c| c[channel] as f32 / 255.0).collect())
}

/// A glTF normal-map image (linear 8-bit codes, RGB or RGBA) as a [`Texture::normal_map`];
/// `None` for other formats.
fn decode_normal_texture(name: &str, img: &gltf::image::Data) -> Option<Texture> {
    let [r, g, b] = [0, 1, 2].map(|c| image_channel(img, c));
    let (r, g, b) = (r?, g?, b?);
    let rgb = r.iter().zip(&g).zip(&b).map(|((&r, &g), &b)| Vec3::new(r, g, b));
    Some(Texture::normal_map(name, img.width, img.height, rgb))
}

fn convert(
    doc: &gltf::Document,
    buffers: &[gltf::buffer::Data],
    images: std::result::Result<Vec<gltf::image::Data>, gltf::Error>,
    source: &str,
) -> Result<(Scene, ImportReport)> {
    let mut report = ImportReport::default();
    let mut scene = Scene::new(source);
    import_materials(doc, images, &mut scene, &mut report, source);
    let gscene = doc.default_scene().or_else(|| doc.scenes().next());
    let Some(gscene) = gscene else {
        return Err(Error::file(source, "the file has no scene"));
    };
    // glTF's default material is white; a primitive without a material gets a white diffuse.
    let mut default_material: Option<u32> = None;
    let mut pending: Vec<Pending> = Vec::new();
    let mut stack: Vec<(gltf::Node, DMat4)> = gscene.nodes().map(|n| (n, DMat4::IDENTITY)).collect();
    stack.reverse();
    let mut visited = 0usize;
    while let Some((node, parent)) = stack.pop() {
        visited += 1;
        if visited > 1_000_000 {
            return Err(Error::file(source, "node hierarchy is cyclic or too large"));
        }
        let local = DMat4::from_cols_array_2d(&node.transform().matrix().map(|c| c.map(|x| x as f64)));
        let world = parent * local;
        if let Some(light) = node.light() {
            scene.lights.push(import_light(&node, &light, world));
        }
        if let Some(gmesh) = node.mesh() {
            let mut default = || {
                *default_material.get_or_insert_with(|| {
                    scene.materials.push(Material { name: "glTF default".into(), base_color: Vec3::ONE, ..Default::default() });
                    (scene.materials.len() - 1) as u32
                })
            };
            if let Some(p) = import_mesh(&node, &gmesh, world, buffers, &mut default, &mut report, source)? {
                pending.push(p);
            }
        }
        for child in node.children().collect::<Vec<_>>().into_iter().rev() {
            stack.push((child, world));
        }
    }
    place(&mut scene, pending);
    Ok((scene, report))
}

/// Materials (PBR metallic-roughness with the transmission, IOR, specular and emissive-strength
/// extensions, and `alphaMode`), with the base colour textures they use decoded to linear RGB
/// once per image (with the alpha channel where a material's alpha mode reads it), and each
/// metallic-roughness image's two channels kept once per image and pair of factors.
fn import_materials(doc: &gltf::Document, images: std::result::Result<Vec<gltf::image::Data>, gltf::Error>, scene: &mut Scene, report: &mut ImportReport, source: &str) {
    let images = match images {
        Ok(i) => i,
        Err(e) => {
            report.warnings.push(format!("{source}: images could not be decoded ({e}); base colour textures are ignored"));
            Vec::new()
        }
    };
    // Images whose alpha some material's coverage reads: decoded with it, whichever material
    // meets the image first.
    let alpha_images: std::collections::HashSet<usize> = doc
        .materials()
        .filter(|m| m.alpha_mode() != gltf::material::AlphaMode::Opaque)
        .filter_map(|m| m.pbr_metallic_roughness().base_color_texture().map(|i| i.texture().source().index()))
        .collect();
    let mut texture_of_image: Vec<Option<usize>> = vec![None; images.len()];
    let mut normal_of_image: Vec<Option<usize>> = vec![None; images.len()];
    // Per (image, roughness factor, metallic factor): its channels, `None` where the image
    // cannot be read. Sponza's 102 metallic-roughness materials share 20 images.
    let mut channels_of_image: std::collections::HashMap<(usize, u32, u32), Option<Option<[(f32, TexturedScalar); 2]>>> = Default::default();
    for m in doc.materials() {
        let name = m.name().map(str::to_string).unwrap_or_else(|| format!("material_{}", m.index().unwrap_or(0)));
        let pbr = m.pbr_metallic_roughness();
        let bc = pbr.base_color_factor();
        let mut base_color_texture = None;
        if let Some(info) = pbr.base_color_texture() {
            let set = info.texture_transform().and_then(|t| t.tex_coord()).unwrap_or(info.tex_coord());
            if set != 0 {
                report.warnings.push(format!("material '{name}': base colour texture uses TEXCOORD_{set}; read with TEXCOORD_0"));
            }
            let img = info.texture().source().index();
            match texture_once(img, &images, &mut texture_of_image, scene, |d| decode_texture(&name, d, alpha_images.contains(&img))) {
                Ok(t) => base_color_texture = Some(t),
                Err(Undecoded::Unsupported) => report.warnings.push(format!("material '{name}': unsupported base colour image format; using the factor only")),
                Err(Undecoded::Missing) => report.warnings.push(format!("material '{name}': base colour image {img} missing; using the factor only")),
            }
        }
        if m.emissive_texture().is_some() {
            report.warnings.push(format!("material '{name}': emissive textures are not supported; using the emissive factor"));
        }
        let (alpha_mode, alpha_texture) = match m.alpha_mode() {
            gltf::material::AlphaMode::Opaque => (AlphaMode::Opaque, None),
            gltf::material::AlphaMode::Mask => (AlphaMode::Mask { cutoff: m.alpha_cutoff().unwrap_or(0.5).clamp(0.0, 1.0) }, base_color_texture),
            gltf::material::AlphaMode::Blend => (AlphaMode::Blend, base_color_texture),
        };
        let (mut metallic, mut roughness) = (pbr.metallic_factor(), pbr.roughness_factor());
        let (mut metallic_texture, mut roughness_texture) = (None, None);
        if let Some(info) = pbr.metallic_roughness_texture() {
            let img = info.texture().source().index();
            let label = images_name(doc, img);
            let channels = channels_of_image.entry((img, roughness.to_bits(), metallic.to_bits())).or_insert_with(|| {
                // glTF: roughness in G, metallic in B, linear.
                let (g, b, width, height) = images.get(img).and_then(|d| Some((image_channel(d, 1)?, image_channel(d, 2)?, d.width, d.height)))?;
                Some(TexturedScalar::summarise_channels(&label, [roughness, metallic], width, height, [&g, &b]))
            });
            match channels {
                Some(Some([(r_mean, r), (m_mean, m)])) => {
                    (roughness, roughness_texture) = (*r_mean, Some(r.clone()));
                    (metallic, metallic_texture) = (*m_mean, Some(m.clone()));
                }
                Some(None) => {}
                None => report.warnings.push(format!("material '{name}': metallic-roughness image {label} could not be read; using the factors only")),
            }
        }
        let normal_texture = import_normal_texture(&m, &name, &images, &mut normal_of_image, scene, report);
        let strength = m.emissive_strength().unwrap_or(1.0);
        let e = m.emissive_factor();
        scene.materials.push(Material {
            name,
            base_color: Vec3::new(bc[0], bc[1], bc[2]),
            base_color_texture,
            metallic,
            roughness,
            transmission: m.transmission().map(|t| t.transmission_factor()).unwrap_or(0.0),
            ior: m.ior().unwrap_or(1.5),
            specular: m.specular().map(|s| s.specular_factor()).unwrap_or(1.0),
            emission: Vec3::new(e[0], e[1], e[2]) * strength,
            alpha: bc[3].clamp(0.0, 1.0),
            alpha_texture,
            alpha_mode,
            metallic_texture,
            roughness_texture,
            normal_texture,
        });
    }
}

/// Why an image did not become a texture.
enum Undecoded {
    Missing,
    Unsupported,
}

/// The scene texture that `decode` makes of image `img`, decoded once: `cache` holds, per
/// image, the texture it already became this way (a colour and a normal map of one image are
/// two textures, each with its own cache).
fn texture_once(
    img: usize,
    images: &[gltf::image::Data],
    cache: &mut [Option<usize>],
    scene: &mut Scene,
    decode: impl FnOnce(&gltf::image::Data) -> Option<Texture>,
) -> std::result::Result<usize, Undecoded> {
    if let Some(t) = cache.get(img).copied().flatten() {
        return Ok(t);
    }
    let data = images.get(img).ok_or(Undecoded::Missing)?;
    let texture = decode(data).ok_or(Undecoded::Unsupported)?;
    scene.textures.push(texture);
    cache[img] = Some(scene.textures.len() - 1);
    Ok(scene.textures.len() - 1)
}

/// A material's `normalTexture`, its image decoded once (`normal_of_image`). It is read with
/// the base colour's coordinates (TEXCOORD_0 and the base colour's transform, as the mesh
/// holds them; the gltf crate does not read a normal map's own KHR_texture_transform).
fn import_normal_texture(
    m: &gltf::Material,
    name: &str,
    images: &[gltf::image::Data],
    normal_of_image: &mut [Option<usize>],
    scene: &mut Scene,
    report: &mut ImportReport,
) -> Option<NormalTexture> {
    let info = m.normal_texture()?;
    if info.tex_coord() != 0 {
        report.warnings.push(format!("material '{name}': its normal map uses TEXCOORD_{}; read with TEXCOORD_0", info.tex_coord()));
    }
    let img = info.texture().source().index();
    let texture = match texture_once(img, images, normal_of_image, scene, |d| decode_normal_texture(name, d)) {
        Ok(t) => t,
        Err(Undecoded::Unsupported) => {
            report.warnings.push(format!("material '{name}': unsupported normal map image format; the mesh's normals are used"));
            return None;
        }
        Err(Undecoded::Missing) => {
            report.warnings.push(format!("material '{name}': normal map image {img} missing; the mesh's normals are used"));
            return None;
        }
    };
    let scale = info.scale();
    if !(scale >= 0.0) {
        report.warnings.push(format!("material '{name}': normal map scale {scale} is read as 0 (a strength, as Blender's importer takes it, is at least 0)"));
    }
    Some(NormalTexture { texture, strength: scale.max(0.0) })
}

/// An image's name for messages: its name, else its URI, else its index.
fn images_name(doc: &gltf::Document, index: usize) -> String {
    let Some(img) = doc.images().nth(index) else { return format!("#{index}") };
    if let Some(n) = img.name() {
        return n.to_string();
    }
    match img.source() {
        gltf::image::Source::Uri { uri, .. } => uri.to_string(),
        gltf::image::Source::View { .. } => format!("#{index}"),
    }
}

/// A `KHR_lights_punctual` light in Blender units, at the node's world transform.
fn import_light(node: &gltf::Node, light: &gltf::khr_lights_punctual::Light, world: DMat4) -> Light {
    let name = node.name().or_else(|| light.name()).map(str::to_string).unwrap_or_else(|| format!("light_{}", node.index()));
    let position = world.transform_point3(DVec3::ZERO).as_vec3();
    let direction = world.transform_vector3(DVec3::NEG_Z).normalize_or_zero().as_vec3();
    let c = light.color();
    let (kind, power) = match light.kind() {
        gltf::khr_lights_punctual::Kind::Point => (LightKind::Point { position, radius: 0.0 }, punctual_watts(light.intensity())),
        gltf::khr_lights_punctual::Kind::Spot { inner_cone_angle, outer_cone_angle } => {
            let (spot_size, spot_blend) = spot_from_cones(inner_cone_angle, outer_cone_angle);
            (LightKind::Spot { position, direction, spot_size, spot_blend, radius: 0.0 }, punctual_watts(light.intensity()))
        }
        gltf::khr_lights_punctual::Kind::Directional => (LightKind::Sun { direction, angle: 0.0 }, sun_irradiance(light.intensity())),
    };
    Light { name, kind, color: Vec3::new(c[0], c[1], c[2]), power }
}

/// One vertex attribute gathered over a mesh's primitives: present only if every primitive has it.
struct Gathered<T> {
    values: Vec<T>,
    everywhere: bool,
    anywhere: bool,
}

impl<T: Copy> Gathered<T> {
    fn new() -> Self {
        Gathered { values: Vec::new(), everywhere: true, anywhere: false }
    }
    /// Appends a primitive's values, or `n` fillers when it has none.
    fn push(&mut self, v: Option<Vec<T>>, n: usize, filler: T, what: &str, mesh: &str, source: &str) -> Result<()> {
        match v {
            Some(v) if v.len() != n => Err(Error::file(source, format!("mesh '{mesh}': {what} count {} differs from POSITION count {n}", v.len()))),
            Some(v) => {
                self.anywhere = true;
                self.values.extend(v);
                Ok(())
            }
            None => {
                self.everywhere = false;
                self.values.extend(std::iter::repeat(filler).take(n));
                Ok(())
            }
        }
    }
    fn complete(self) -> Option<Vec<T>> {
        self.everywhere.then_some(self.values)
    }
    /// The values when some primitive had them (the others hold the filler).
    fn partial(self) -> Option<Vec<T>> {
        self.anywhere.then_some(self.values)
    }
}

/// A node's mesh as one object: its triangle primitives merged, every accessor checked before
/// it is read, positions in world space (double precision), normals by the inverse transpose.
/// `None` when it has no triangles.
fn import_mesh(
    node: &gltf::Node,
    gmesh: &gltf::Mesh,
    world: DMat4,
    buffers: &[gltf::buffer::Data],
    default_material: &mut dyn FnMut() -> u32,
    report: &mut ImportReport,
    source: &str,
) -> Result<Option<Pending>> {
    use gltf::mesh::Semantic;
    let name = node.name().or_else(|| gmesh.name()).map(str::to_string).unwrap_or_else(|| format!("node_{}", node.index()));
    let normal_matrix = DMat3::from_mat4(world).inverse().transpose();
    let mirrored = DMat3::from_mat4(world).determinant() < 0.0;
    let (resolution, lightmap_scale) = lightmap_extras(node, &name, report);
    let mut p = Pending { mesh: Mesh { name: name.clone(), resolution, lightmap_scale, bake: true, ..Default::default() }, world: Vec::new() };
    let mut ranges: Vec<PrimitiveRange> = Vec::new();
    let (mut normals, mut uvs, mut lm, mut colors) = (Gathered::new(), Gathered::new(), Gathered::new(), Gathered::new());
    for prim in gmesh.primitives() {
        if prim.mode() != gltf::mesh::Mode::Triangles {
            report.warnings.push(format!("mesh '{name}': a primitive in mode {:?} is skipped (only triangles are baked)", prim.mode()));
            continue;
        }
        // The reader trusts the document; check every accessor it will walk first.
        let checks = [
            (prim.get(&Semantic::Positions), gltf_accessor::POSITION),
            (prim.get(&Semantic::Normals), gltf_accessor::NORMAL),
            (prim.get(&Semantic::TexCoords(0)), gltf_accessor::TEXCOORD),
            (prim.get(&Semantic::TexCoords(1)), gltf_accessor::TEXCOORD),
            (prim.get(&Semantic::Colors(0)), gltf_accessor::COLOR),
            (prim.indices(), gltf_accessor::INDICES),
        ];
        for (acc, expected) in checks {
            if let Some(acc) = acc {
                gltf_accessor::check(&acc, buffers, expected).map_err(|m| Error::file(source, format!("mesh '{name}': {m}")))?;
            }
        }
        let reader = prim.reader(|b| buffers.get(b.index()).map(|d| &d.0[..]));
        let Some(pos) = reader.read_positions() else {
            report.warnings.push(format!("mesh '{name}': a primitive without POSITION is skipped"));
            continue;
        };
        let base = p.world.len() as u32;
        let first_triangle = p.mesh.indices.len() as u32;
        let local_pos: Vec<[f32; 3]> = pos.collect();
        let n = local_pos.len();
        p.world.extend(local_pos.iter().map(|q| world.transform_point3(DVec3::new(q[0] as f64, q[1] as f64, q[2] as f64))));
        let prim_normals =
            reader.read_normals().map(|it| it.map(|q| (normal_matrix * DVec3::new(q[0] as f64, q[1] as f64, q[2] as f64)).normalize_or_zero().as_vec3()).collect());
        normals.push(prim_normals, n, Vec3::ZERO, "NORMAL", &name, source)?;
        // The base colour texture's transform (KHR_texture_transform) moves the UVs it is read
        // with; its alpha is read with the same.
        let transform = prim.material().pbr_metallic_roughness().base_color_texture().as_ref().and_then(uv_transform);
        let prim_uvs = reader.read_tex_coords(0).map(|it| it.into_f32().map(|q| transform.map_or(Vec2::from(q), |t| t.transform_point2(Vec2::from(q)))).collect());
        uvs.push(prim_uvs, n, Vec2::ZERO, "TEXCOORD_0", &name, source)?;
        lm.push(reader.read_tex_coords(1).map(|it| it.into_f32().map(Vec2::from).collect()), n, Vec2::ZERO, "TEXCOORD_1", &name, source)?;
        // COLOR_0 (linear) multiplies the base colour; a primitive without it is white.
        colors.push(reader.read_colors(0).map(|it| it.into_rgb_f32().map(Vec3::from).collect()), n, Vec3::ONE, "COLOR_0", &name, source)?;
        let idx: Vec<u32> = match reader.read_indices() {
            Some(i) => i.into_u32().collect(),
            None => (0..n as u32).collect(),
        };
        if idx.len() % 3 != 0 {
            report.warnings.push(format!("mesh '{name}': index count {} is not a multiple of 3; the rest is dropped", idx.len()));
        }
        let mat = match prim.material().index() {
            Some(i) => i as u32,
            None => default_material(),
        };
        for t in idx.chunks_exact(3) {
            if t.iter().any(|&i| i as usize >= n) {
                return Err(Error::file(source, format!("mesh '{name}': index {:?} out of range for {n} vertices", t)));
            }
            let tri = if mirrored { [base + t[0], base + t[2], base + t[1]] } else { [base + t[0], base + t[1], base + t[2]] };
            p.mesh.indices.push(tri);
            p.mesh.material_indices.push(mat);
        }
        ranges.push(PrimitiveRange { primitive: prim.index(), first_vertex: base, vertex_count: n as u32, first_triangle, triangle_count: p.mesh.indices.len() as u32 - first_triangle });
    }
    if p.mesh.indices.is_empty() {
        return Ok(None);
    }
    p.mesh.source = Some(MeshSource {
        node: node.index(),
        mesh: gmesh.index(),
        primitives: ranges,
        mirrored,
        vertex_origin: (0..p.world.len() as u32).collect(),
        triangle_origin: (0..p.mesh.indices.len() as u32).collect(),
    });
    let some_normals = normals.values.iter().any(|n| *n != Vec3::ZERO);
    p.mesh.normals = normals.complete();
    if p.mesh.normals.is_none() && some_normals {
        report.warnings.push(format!("mesh '{name}': some primitives lack normals; flat shading is used for all"));
    }
    p.mesh.uvs = uvs.complete();
    p.mesh.lightmap_uvs = lm.complete();
    p.mesh.colors = colors.partial();
    Ok(Some(p))
}

/// The node extras key of an object's own lightmap resolution (texels per side).
pub const EXTRAS_RESOLUTION: &str = "photonbake_resolution";
/// The node extras key of an object's texel-density factor.
pub const EXTRAS_LIGHTMAP_SCALE: &str = "photonbake_lightmap_scale";

/// `(resolution, lightmap_scale)` from the node's `extras` (0 and 1 when absent); a value of
/// the wrong kind is a warning and left out.
fn lightmap_extras(node: &gltf::Node, name: &str, report: &mut ImportReport) -> (u32, f32) {
    let Some(raw) = node.extras() else { return (0, 1.0) };
    let Ok(extras) = serde_json::from_str::<serde_json::Value>(raw.get()) else { return (0, 1.0) };
    let mut resolution = 0;
    let mut scale = 1.0;
    if let Some(v) = extras.get(EXTRAS_RESOLUTION) {
        match v.as_u64().filter(|r| (1..=super::MAX_RESOLUTION as u64).contains(r)) {
            Some(r) => resolution = r as u32,
            None => report.warnings.push(format!("node '{name}': extras.{EXTRAS_RESOLUTION} must be an integer in 1..={}, got {v}; the texel density is used", super::MAX_RESOLUTION)),
        }
    }
    if let Some(v) = extras.get(EXTRAS_LIGHTMAP_SCALE) {
        match v.as_f64().filter(|s| s.is_finite() && *s > 0.0) {
            Some(s) => scale = s as f32,
            None => report.warnings.push(format!("node '{name}': extras.{EXTRAS_LIGHTMAP_SCALE} must be a number > 0, got {v}; 1 is used")),
        }
    }
    (resolution, scale)
}

/// Re-centres the scene on its geometry's bounds in double precision, then rounds the
/// positions to f32 and moves the lights alike.
fn place(scene: &mut Scene, pending: Vec<Pending>) {
    let mut lo = DVec3::splat(f64::INFINITY);
    let mut hi = DVec3::splat(f64::NEG_INFINITY);
    for q in pending.iter().flat_map(|p| &p.world) {
        if q.is_finite() {
            lo = lo.min(*q);
            hi = hi.max(*q);
        }
    }
    let center = if lo.x <= hi.x { (lo + hi) * 0.5 } else { DVec3::ZERO };
    scene.origin = center;
    for mut p in pending {
        p.mesh.positions = p.world.iter().map(|q| (*q - center).as_vec3()).collect();
        scene.meshes.push(p.mesh);
    }
    for l in &mut scene.lights {
        match &mut l.kind {
            LightKind::Point { position, .. } | LightKind::Spot { position, .. } | LightKind::Area { position, .. } => {
                *position = (position.as_dvec3() - center).as_vec3();
            }
            LightKind::Sun { .. } => {}
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn reference(name: &str) -> std::path::PathBuf {
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/reference").join(name)
    }

    #[test]
    fn the_base_colour_textures_transform_moves_the_uvs_it_reads_and_color_0_is_kept() {
        // One triangle with TEXCOORD_0 (0,0), (1,0), (0,1) and a 1×1 texture moved by
        // KHR_texture_transform: offset (0.5, 0.25), rotation 90°, scale (2, 3).
        // Positions (0,0,0), (1,0,0), (0,1,0), TEXCOORD_0 (0,0), (1,0), (0,1), COLOR_0 red, green,
        // blue, as f32 LE.
        let buffer = "AAAAAAAAAAAAAAAAAACAPwAAAAAAAAAAAAAAAAAAgD8AAAAAAAAAAAAAAAAAAIA/AAAAAAAAAAAAAIA/AACAPwAAAAAAAAAAAAAAAAAAgD8AAAAAAAAAAAAAAAAAAIA/";
        let png = "iVBORw0KGgoAAAANSUhEUgAAAAEAAAABCAIAAACQd1PeAAAADElEQVR4nGP4z8AAAAMBAQDJ/pLvAAAAAElFTkSuQmCC";
        let json = format!(
            r#"{{"asset":{{"version":"2.0"}},"extensionsUsed":["KHR_texture_transform"],"scene":0,"scenes":[{{"nodes":[0]}}],
            "nodes":[{{"mesh":0,"name":"Card"}}],
            "meshes":[{{"primitives":[{{"attributes":{{"POSITION":0,"TEXCOORD_0":1,"COLOR_0":2}},"material":0}}]}}],
            "materials":[{{"name":"m","pbrMetallicRoughness":{{"baseColorTexture":{{"index":0,"extensions":{{"KHR_texture_transform":{{"offset":[0.5,0.25],"rotation":1.5707964,"scale":[2,3]}}}}}}}}}}],
            "textures":[{{"source":0}}],"images":[{{"uri":"data:image/png;base64,{png}"}}],
            "buffers":[{{"byteLength":96,"uri":"data:application/octet-stream;base64,{buffer}"}}],
            "bufferViews":[{{"buffer":0,"byteOffset":0,"byteLength":36}},{{"buffer":0,"byteOffset":36,"byteLength":24}},{{"buffer":0,"byteOffset":60,"byteLength":36}}],
            "accessors":[{{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3","min":[0,0,0],"max":[1,1,0]}},
                         {{"bufferView":1,"componentType":5126,"count":3,"type":"VEC2"}},
                         {{"bufferView":2,"componentType":5126,"count":3,"type":"VEC3"}}]}}"#
        );
        // (A data-URI image is not decoded from a byte slice: only the UVs are looked at here.)
        let (scene, report) = load_bytes(json.as_bytes(), None, "transform.gltf").unwrap();
        assert!(!report.warnings.iter().any(|w| w.contains("TEXCOORD")), "{:?}", report.warnings);
        let uvs = scene.meshes[0].uvs.as_ref().unwrap();
        // uv' = offset + R(90°)·(2u, 3v), R = [[cos, sin], [−sin, cos]] as the extension writes it.
        let want = [Vec2::new(0.5, 0.25), Vec2::new(0.5, -1.75), Vec2::new(3.5, 0.25)];
        for (got, want) in uvs.iter().zip(want) {
            assert!((*got - want).length() < 1e-5, "{got} against {want}");
        }
        // COLOR_0 is kept per vertex.
        assert_eq!(scene.meshes[0].colors.as_deref(), Some(&[Vec3::X, Vec3::Y, Vec3::Z][..]));
    }

    /// A material's normalTexture becomes its normal map: the image decoded to unit vectors
    /// `2·rgb − 1` (not as sRGB colour), its scale the strength (a negative one 0, and said
    /// so); a map on TEXCOORD_1 is read with TEXCOORD_0, and said so.
    #[test]
    fn a_normal_texture_is_read_as_unit_normals_with_its_scale() {
        let dir = std::env::temp_dir().join(format!("pb-normal-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        // Two texels: tilted towards +x (255, 128, 128 less a little) and straight up.
        image::RgbImage::from_raw(2, 1, vec![218, 128, 238, 128, 128, 255]).unwrap().save(dir.join("n.png")).unwrap();
        let buffer = "AAAAAAAAAAAAAAAAAACAPwAAAAAAAAAAAAAAAAAAgD8AAAAAAAAAAAAAAAAAAIA/AAAAAAAAAAAAAIA/AACAPwAAAAAAAAAAAAAAAAAAgD8AAAAAAAAAAAAAAAAAAIA/";
        for (tex_coord, scale) in [(0, 0.5f32), (1, 0.5), (0, -1.0)] {
            let json = format!(
                r#"{{"asset":{{"version":"2.0"}},"scene":0,"scenes":[{{"nodes":[0]}}],
                "nodes":[{{"mesh":0,"name":"Card"}}],
                "meshes":[{{"primitives":[{{"attributes":{{"POSITION":0,"TEXCOORD_0":1}},"material":0}}]}}],
                "materials":[{{"name":"bumpy","normalTexture":{{"index":0,"scale":{scale},"texCoord":{tex_coord}}}}}],
                "textures":[{{"source":0}}],"images":[{{"uri":"n.png"}}],
                "buffers":[{{"byteLength":96,"uri":"data:application/octet-stream;base64,{buffer}"}}],
                "bufferViews":[{{"buffer":0,"byteOffset":0,"byteLength":36}},{{"buffer":0,"byteOffset":36,"byteLength":24}}],
                "accessors":[{{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3","min":[0,0,0],"max":[1,1,0]}},
                             {{"bufferView":1,"componentType":5126,"count":3,"type":"VEC2"}}]}}"#
            );
            let path = dir.join("card.gltf");
            std::fs::write(&path, json).unwrap();
            let (scene, report) = load(&path).unwrap();
            let map = scene.materials[0].normal_texture.expect("a normal map");
            assert_eq!(map.strength, scale.max(0.0));
            let t = &scene.textures[map.texture];
            let code = |c: f32| c / 255.0 * 2.0 - 1.0;
            let want = [Vec3::new(code(218.0), code(128.0), code(238.0)).normalize(), Vec3::new(code(128.0), code(128.0), code(255.0)).normalize()];
            for (got, want) in t.texels.iter().zip(want) {
                assert!((*got - want).length() < 1e-6, "{got} against {want}");
            }
            assert_eq!(report.warnings.iter().any(|w| w.contains("normal map uses TEXCOORD_1")), tex_coord == 1, "{:?}", report.warnings);
            assert_eq!(report.warnings.iter().any(|w| w.contains("normal map scale -1 is read as 0")), scale < 0.0, "{:?}", report.warnings);
        }
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn imports_the_cornell_mesh_reference() {
        let (scene, report) = load(&reference("cornell_mesh/cornell_mesh.glb")).unwrap();
        let names: Vec<&str> = scene.meshes.iter().map(|m| m.name.as_str()).collect();
        assert_eq!(names, ["Room", "ShortBox", "TallBox", "LightQuad"]);
        assert!(report.warnings.is_empty(), "{:?}", report.warnings);
        let room = &scene.meshes[0];
        assert_eq!(room.indices.len(), 12);
        assert!(room.lightmap_uvs.is_some() && room.normals.is_some());
        let emitter = scene.materials.iter().find(|m| m.name == "emitter").unwrap();
        assert_eq!(emitter.emission, Vec3::splat(25.0));
        let grey = scene.materials.iter().find(|m| m.name == "grey").unwrap();
        assert_eq!(grey.specular, 0.0);
        // The box spans y in [0, 2] in glTF's y-up frame; the origin is its centre.
        assert!((scene.origin.y - 1.0).abs() < 1e-6, "{:?}", scene.origin);
    }

    #[test]
    fn imports_punctual_lights_in_blender_units() {
        let (scene, _) = load(&reference("point_plane/point_plane.glb")).unwrap();
        let l = &scene.lights[0];
        assert!((l.power - 100.0).abs() < 1e-3, "{}", l.power);
        match l.kind {
            LightKind::Point { position, .. } => {
                let world = position.as_dvec3() + scene.origin;
                assert!((world - DVec3::new(0.0, 1.0, 0.0)).length() < 1e-6, "{world:?}");
            }
            _ => panic!("not a point light"),
        }
        let (scene, _) = load(&reference("outdoor/outdoor.glb")).unwrap();
        let sun = &scene.lights[0];
        assert!((sun.power - 4.0).abs() < 1e-5);
        let LightKind::Sun { direction, .. } = sun.kind else { panic!() };
        // Blender: 35° from the zenith; glTF is y-up, so the sun travels down at cos 35°.
        assert!((direction.y + 35f32.to_radians().cos()).abs() < 1e-4, "{direction:?}");
    }

    #[test]
    fn bad_files_are_errors_naming_the_file() {
        let e = load_bytes(b"not gltf at all", None, "junk.glb").unwrap_err().to_string();
        assert!(e.starts_with("junk.glb:"), "{e}");
        let e = load(Path::new("/nonexistent/x.glb")).unwrap_err().to_string();
        assert!(e.contains("/nonexistent/x.glb") && e.contains("cannot read"), "{e}");
    }
}
