//! The baked scene back out as glTF: the input file with everything it had (nodes, names,
//! materials, textures, normals, UVs, lights, cameras, extensions), merged into one binary
//! `.glb`, plus per baked object a lightmap texture referenced through the `MOZ_lightmap`
//! material extension (`{index, texCoord: 1, intensity}`) and `TEXCOORD_1` holding the lightmap
//! UVs the bake used (written for meshes xatlas unwrapped; their vertices are split along the
//! seams and every other attribute copied along). Objects that shared a material or a mesh get
//! their own, so each can carry its own lightmap.
//!
//! The input is read by the one glTF reader ([`crate::scene::gltf_file`]); the output is its
//! JSON, edited losslessly, and one buffer.
//!
//! Encoding: glTF images are 8-bit, so each lightmap (caustics summed in) is divided by its own
//! largest channel value, which becomes `intensity`, and stored as PNG, sRGB or RGBM (see
//! [`super::lightmap_encoding`]). `--gltf-mode unlit` instead writes
//! `KHR_materials_unlit` with a base colour texture (on `TEXCOORD_1`) of albedo × lightmap, for
//! engines that ignore `MOZ_lightmap` (values above 1 clip there: unlit colour is display colour).

use crate::bake::BakeOutput;
use crate::error::{Error, Result};
use crate::scene::gltf_file::{self, GltfFile};
use super::lightmap_encoding::{encode_lightmap, encode_srgb, EncodedLightmap, LightmapEncoding};
use crate::scene::{Mesh, MeshSource, Scene};
use glam::{Vec2, Vec3};
use serde_json::{json, Map, Value};
use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::path::Path;

/// What the exported materials carry.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum GltfMode {
    /// `MOZ_lightmap` on the original materials.
    Lightmap,
    /// `KHR_materials_unlit` with albedo × lightmap as the base colour.
    Unlit,
}

impl GltfMode {
    pub fn parse(s: &str) -> Option<GltfMode> {
        match s {
            "lightmap" | "moz_lightmap" => Some(GltfMode::Lightmap),
            "unlit" => Some(GltfMode::Unlit),
            _ => None,
        }
    }
}

/// Per exported texture: its object, the intensity scale, the encoding and the 8-bit
/// quantisation error.
#[derive(Clone, Debug, serde::Serialize)]
pub struct ExportedTexture {
    pub object: String,
    pub intensity: f32,
    /// `"sRGB"` or `"RGBM"`.
    pub encoding: &'static str,
    /// Relative RMSE of the decoded texture against the EXR values, over lit texels.
    pub quantization_rel_rmse: f64,
}

#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct ExportReport {
    pub textures: Vec<ExportedTexture>,
    /// `KHR_lights_punctual` lights left out (their light is in the lightmaps).
    pub lights_dropped: usize,
    pub warnings: Vec<String>,
}

/// What the export writes besides the lightmaps.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ExportOptions {
    pub mode: GltfMode,
    /// Keep the file's punctual lights (for dynamic objects an engine lights itself). Off by
    /// default: an engine that imports them would light the lightmapped materials twice.
    pub keep_lights: bool,
    /// How `MOZ_lightmap` textures hold their values (unlit textures are display colour: sRGB).
    pub encoding: LightmapEncoding,
}

impl Default for ExportOptions {
    fn default() -> Self {
        ExportOptions { mode: GltfMode::Lightmap, keep_lights: false, encoding: LightmapEncoding::Auto }
    }
}

/// Removes every `KHR_lights_punctual` light (the root's list, the nodes' references, the
/// extension's name); returns how many there were.
fn drop_punctual_lights(doc: &mut Value) -> usize {
    const EXT: &str = "KHR_lights_punctual";
    let count = doc.pointer(&format!("/extensions/{EXT}/lights")).and_then(Value::as_array).map_or(0, Vec::len);
    if let Some(ext) = doc.get_mut("extensions").and_then(Value::as_object_mut) {
        ext.remove(EXT);
        if ext.is_empty() {
            doc.as_object_mut().unwrap().remove("extensions");
        }
    }
    for node in doc.get_mut("nodes").and_then(Value::as_array_mut).into_iter().flatten() {
        if let Some(ext) = node.get_mut("extensions").and_then(Value::as_object_mut) {
            ext.remove(EXT);
            if ext.is_empty() {
                node.as_object_mut().unwrap().remove("extensions");
            }
        }
    }
    for key in ["extensionsUsed", "extensionsRequired"] {
        if let Some(list) = doc.get_mut(key).and_then(Value::as_array_mut) {
            list.retain(|v| v != EXT);
            if list.is_empty() {
                doc.as_object_mut().unwrap().remove(key);
            }
        }
    }
    count
}

fn err(src: &str, msg: impl std::fmt::Display) -> Error {
    Error::file(src, msg.to_string())
}

/// The output's single binary buffer, appended to 4-byte aligned.
struct Bin {
    data: Vec<u8>,
}

impl Bin {
    fn align(&mut self) {
        while self.data.len() % 4 != 0 {
            self.data.push(0);
        }
    }
    /// Appends `bytes` as a new buffer view; returns its index.
    fn view(&mut self, doc: &mut Value, bytes: &[u8], target: Option<u32>, stride: Option<usize>) -> usize {
        self.align();
        let offset = self.data.len();
        self.data.extend_from_slice(bytes);
        let mut v = json!({ "buffer": 0, "byteOffset": offset, "byteLength": bytes.len() });
        if let Some(t) = target {
            v["target"] = json!(t);
        }
        if let Some(s) = stride {
            v["byteStride"] = json!(s);
        }
        push(doc, "bufferViews", v)
    }
}

fn push(doc: &mut Value, key: &str, v: Value) -> usize {
    let arr = doc.as_object_mut().unwrap().entry(key).or_insert_with(|| json!([]));
    let a = arr.as_array_mut().unwrap();
    a.push(v);
    a.len() - 1
}

fn add_extension_used(doc: &mut Value, name: &str) {
    let used = doc.as_object_mut().unwrap().entry("extensionsUsed").or_insert_with(|| json!([]));
    if let Some(a) = used.as_array_mut() {
        if !a.iter().any(|v| v == name) {
            a.push(json!(name));
        }
    }
}

fn png_bytes(width: u32, height: u32, texels: &EncodedLightmap, src: &str) -> Result<Vec<u8>> {
    use image::ImageEncoder;
    if texels.bytes.len() != width as usize * height as usize * texels.channels as usize {
        return Err(err(src, "lightmap image size mismatch"));
    }
    let colour = if texels.channels == 4 { image::ExtendedColorType::Rgba8 } else { image::ExtendedColorType::Rgb8 };
    let mut out = Vec::new();
    image::codecs::png::PngEncoder::new(&mut out).write_image(&texels.bytes, width, height, colour).map_err(|e| err(src, format!("PNG encoding: {e}")))?;
    Ok(out)
}

/// Writes the baked glTF for the scene imported from `input`.
pub fn export_file(input: &Path, scene: &Scene, baked: &BakeOutput, out: &Path, options: ExportOptions) -> Result<ExportReport> {
    // (Written through a temporary file and a rename.)
    let bytes = std::fs::read(input).map_err(|e| Error::file(input, format!("cannot read: {e}")))?;
    let (glb, report) = export_bytes(&bytes, input.parent(), &input.display().to_string(), scene, baked, options)?;
    super::write_atomic(out, |tmp| std::fs::write(tmp, &glb).map_err(|e| Error::io(tmp, e)))?;
    Ok(report)
}

/// One lightmap texture to write: an object's map or an atlas page.
pub struct LightmapTexture {
    /// The image's name: the texture is `<name>_lightmap`.
    pub name: String,
    pub resolution: u32,
    /// Lightmap + caustic map, row-major, row 0 at the top (texel = E/π).
    pub values: Vec<Vec3>,
}

/// Where a node's lightmap UVs come from.
#[derive(Clone, Copy)]
pub enum LightmapUvs<'a> {
    /// The file's `TEXCOORD_n` holds them.
    InFile(u32),
    /// The bake unwrapped the mesh: new vertices (split along the seams) and `TEXCOORD_1`,
    /// from the re-indexed engine mesh and its provenance.
    Reindexed(&'a Mesh, &'a MeshSource),
    /// The bake moved the mesh's own UVs (onto an atlas page): a new `TEXCOORD_1` for the same
    /// vertices, from the engine mesh.
    Moved(&'a Mesh, &'a MeshSource),
}

impl LightmapUvs<'_> {
    fn texcoord(&self) -> u32 {
        match self {
            LightmapUvs::InFile(n) => *n,
            _ => 1,
        }
    }
}

/// One baked object to attach to a glTF file.
pub struct NodeLightmap<'a> {
    /// Index of the glTF node carrying the mesh.
    pub node: usize,
    pub name: String,
    /// Index into the textures given to [`attach`].
    pub texture: usize,
    pub uvs: LightmapUvs<'a>,
}

/// The baked glTF of a scene imported from these bytes, as GLB bytes; `base` resolves a
/// `.gltf`'s external buffers and images.
pub fn export_bytes(bytes: &[u8], base: Option<&Path>, src: &str, scene: &Scene, baked: &BakeOutput, options: ExportOptions) -> Result<(Vec<u8>, ExportReport)> {
    let textures: Vec<LightmapTexture> = baked
        .images
        .iter()
        .map(|m| LightmapTexture {
            name: m.name.clone(),
            resolution: m.resolution,
            values: match &m.caustics {
                Some(c) => m.lightmap.iter().zip(c).map(|(a, b)| *a + *b).collect(),
                None => m.lightmap.clone(),
            },
        })
        .collect();
    let mut items = Vec::new();
    let mut warnings = Vec::new();
    for o in &baked.objects {
        let mesh = &scene.meshes[o.object as usize];
        let Some(source) = &mesh.source else {
            warnings.push(format!("object '{}': not from this file; left out of the glTF", o.name));
            continue;
        };
        let uvs = match (o.unwrapped, o.written_uvs.is_some()) {
            (true, _) => LightmapUvs::Reindexed(mesh, source),
            (false, true) => LightmapUvs::Moved(mesh, source),
            (false, false) => LightmapUvs::InFile(1),
        };
        items.push(NodeLightmap { node: source.node, name: o.name.clone(), texture: o.image, uvs });
    }
    let file = gltf_file::open(bytes, base, src)?;
    let (glb, mut report) = attach(&file, &textures, &items, options)?;
    report.warnings.splice(0..0, warnings);
    Ok((glb, report))
}

/// Attaches lightmap textures to the nodes of a glTF file (the input's content kept) and
/// returns the result as GLB bytes. Shared by the CLI and, through the binding, Blender's
/// export. Several nodes may share a texture (an atlas page).
pub fn attach(file: &GltfFile, textures: &[LightmapTexture], items: &[NodeLightmap], options: ExportOptions) -> Result<(Vec<u8>, ExportReport)> {
    let src = file.source.as_str();
    let mode = options.mode;
    let mut doc = file.json.clone();
    let mut report = ExportReport::default();
    if !options.keep_lights {
        report.lights_dropped = drop_punctual_lights(&mut doc);
    }
    let mut bin = merge_buffers(file, &mut doc)?;
    let (mut mesh_users, mut material_users) = users(&doc);
    for t in textures {
        if t.values.len() != (t.resolution * t.resolution) as usize {
            return Err(err(src, format!("lightmap '{}': {} texels, expected {}²", t.name, t.values.len(), t.resolution)));
        }
    }
    // Each node's mesh: re-indexed for generated UVs, with new UVs for moved ones.
    let mut nodes = Vec::with_capacity(items.len());
    for item in items {
        let node = item.node;
        let Some(source_mesh) = doc.get("nodes").and_then(|n| n.get(node)).and_then(|n| n.get("mesh")).and_then(Value::as_u64).map(|m| m as usize) else {
            report.warnings.push(format!("object '{}': node {node} has no mesh; left out", item.name));
            continue;
        };
        if item.texture >= textures.len() {
            return Err(err(src, format!("object '{}': lightmap texture {} of {}", item.name, item.texture, textures.len())));
        }
        let mut mesh_json = doc["meshes"][source_mesh].clone();
        match item.uvs {
            LightmapUvs::Reindexed(mesh, source) => mesh_json["primitives"] = Value::Array(reindexed_primitives(file, &mut doc, &mut bin, mesh, source)?),
            LightmapUvs::Moved(mesh, source) => mesh_json["primitives"] = Value::Array(moved_uv_primitives(&mut doc, &mut bin, &mesh_json, mesh, source)?),
            LightmapUvs::InFile(_) => {}
        }
        nodes.push((item, source_mesh, mesh_json));
    }
    // The textures (caustics are already summed into their values).
    let sampler = push(&mut doc, "samplers", json!({ "magFilter": 9729, "minFilter": 9729, "wrapS": 33071, "wrapT": 33071 }));
    add_extension_used(&mut doc, if mode == GltfMode::Lightmap { "MOZ_lightmap" } else { "KHR_materials_unlit" });
    let mut written = Vec::with_capacity(textures.len());
    for (k, t) in textures.iter().enumerate() {
        let encoded = match mode {
            GltfMode::Lightmap => encode_lightmap(&t.values, options.encoding),
            GltfMode::Unlit => {
                let mut tris = Vec::new();
                for (item, source_mesh, _) in nodes.iter().filter(|n| n.0.texture == k) {
                    tris.extend(albedo_triangles(file, *source_mesh, item)?);
                }
                let albedo = albedo_in_lightmap_space(file, &tris, t.resolution);
                let shaded: Vec<Vec3> = t.values.iter().zip(&albedo).map(|(v, a)| *v * *a).collect();
                encode_srgb(&shaded, 1.0)
            }
        };
        let png = png_bytes(t.resolution, t.resolution, &encoded, src)?;
        let view = bin.view(&mut doc, &png, None, None);
        let image = push(&mut doc, "images", json!({ "name": format!("{}_lightmap", t.name), "bufferView": view, "mimeType": "image/png" }));
        let texture = push(&mut doc, "textures", json!({ "name": format!("{}_lightmap", t.name), "sampler": sampler, "source": image }));
        report.textures.push(ExportedTexture { object: t.name.clone(), intensity: encoded.intensity, encoding: encoded.encoding, quantization_rel_rmse: encoded.rel_rmse });
        written.push((texture, encoded.intensity, encoded.encoding));
    }
    let rgbm: Vec<&str> = report.textures.iter().filter(|t| t.encoding == "RGBM").map(|t| t.object.as_str()).collect();
    if options.encoding == LightmapEncoding::Auto && !rgbm.is_empty() {
        report.warnings.push(format!(
            "{} lightmap texture(s) ({}) span more than 8-bit sRGB holds within {:.0} %: written as RGBM (MOZ_lightmap.extras.encoding), which a loader must decode (docs/gltf.md); the srgb encoding writes them plain",
            rgbm.len(),
            crate::warnings::name_list(&rgbm),
            100.0 * super::lightmap_encoding::AUTO_MAX_QUANTIZATION
        ));
    }
    // Materials of their own, carrying their texture; meshes of their own where shared.
    for (item, source_mesh, mesh_json) in nodes {
        let mut mesh_index = source_mesh;
        if mesh_users[source_mesh] > 1 {
            mesh_index = push(&mut doc, "meshes", mesh_json.clone());
            mesh_users[source_mesh] -= 1;
            doc["nodes"][item.node]["mesh"] = json!(mesh_index);
        }
        let (texture, intensity, encoding) = written[item.texture];
        let lightmap = Lightmapped { mode, texture, texcoord: item.uvs.texcoord(), intensity, encoding };
        let prims = own_materials(&mut doc, &mut material_users, &mesh_json, &lightmap, &item.name);
        doc["meshes"][mesh_index]["primitives"] = Value::Array(prims);
    }
    Ok((glb_container(&mut doc, bin, src)?, report))
}

/// The primitives of `mesh_json` with a new `TEXCOORD_1` each: the engine mesh's (moved)
/// lightmap UVs of the primitive's own vertices.
fn moved_uv_primitives(doc: &mut Value, bin: &mut Bin, mesh_json: &Value, mesh: &Mesh, source: &MeshSource) -> Result<Vec<Value>> {
    let lm = mesh.lightmap_uvs.as_ref().ok_or_else(|| Error::Scene(format!("mesh '{}': no lightmap UVs to write", mesh.name)))?;
    let mut prims = mesh_json["primitives"].as_array().cloned().unwrap_or_default();
    for range in &source.primitives {
        let Some(prim) = prims.get_mut(range.primitive) else { continue };
        let first = range.first_vertex as usize;
        let Some(uvs) = lm.get(first..first + range.vertex_count as usize) else { continue };
        let bytes: Vec<u8> = uvs.iter().flat_map(|u| [u.x, u.y]).flat_map(f32::to_le_bytes).collect();
        let view = bin.view(doc, &bytes, Some(34962), None);
        let a = push(doc, "accessors", json!({ "bufferView": view, "componentType": 5126, "count": uvs.len(), "type": "VEC2" }));
        prim["attributes"]["TEXCOORD_1"] = json!(a);
    }
    Ok(prims)
}

/// Every input buffer appended into one, and every image with a URI moved into a buffer view
/// of it; the document's buffer views point into the merged buffer.
fn merge_buffers(file: &GltfFile, doc: &mut Value) -> Result<Bin> {
    let mut bin = Bin { data: Vec::new() };
    let mut offsets = Vec::new();
    for b in &file.buffers {
        bin.align();
        offsets.push(bin.data.len());
        bin.data.extend_from_slice(&b.0);
    }
    if let Some(views) = doc.get_mut("bufferViews").and_then(Value::as_array_mut) {
        for v in views {
            let b = v["buffer"].as_u64().unwrap_or(0) as usize;
            let off = v["byteOffset"].as_u64().unwrap_or(0) as usize + offsets.get(b).copied().unwrap_or(0);
            v["buffer"] = json!(0);
            v["byteOffset"] = json!(off);
        }
    }
    let images = doc.get("images").and_then(Value::as_array).map_or(0, Vec::len);
    for i in 0..images {
        if doc["images"][i].get("uri").is_some() {
            let (data, mime) = file.encoded_image(i)?;
            let view = bin.view(doc, &data, None, None);
            let im = &mut doc["images"][i];
            im.as_object_mut().unwrap().remove("uri");
            im["bufferView"] = json!(view);
            im["mimeType"] = json!(mime);
        }
    }
    Ok(bin)
}

/// How many nodes use each mesh, and each material (a material counts once per node whose mesh
/// uses it).
fn users(doc: &Value) -> (Vec<usize>, Vec<usize>) {
    let len = |key: &str| doc.get(key).and_then(Value::as_array).map_or(0, Vec::len);
    let mut mesh_users = vec![0usize; len("meshes")];
    let mut material_users = vec![0usize; len("materials")];
    for n in doc.get("nodes").and_then(Value::as_array).into_iter().flatten() {
        let Some(m) = n.get("mesh").and_then(Value::as_u64) else { continue };
        if let Some(c) = mesh_users.get_mut(m as usize) {
            *c += 1;
        }
        let mut seen = BTreeSet::new();
        for p in doc["meshes"][m as usize]["primitives"].as_array().into_iter().flatten() {
            if let Some(k) = p.get("material").and_then(Value::as_u64) {
                if seen.insert(k) {
                    if let Some(c) = material_users.get_mut(k as usize) {
                        *c += 1;
                    }
                }
            }
        }
    }
    (mesh_users, material_users)
}

/// What a baked object's materials reference.
struct Lightmapped {
    mode: GltfMode,
    texture: usize,
    texcoord: u32,
    intensity: f32,
    /// `"sRGB"` or `"RGBM"`; RGBM is named in the extension's `extras`.
    encoding: &'static str,
}

impl Lightmapped {
    /// `mat` carrying the lightmap: `MOZ_lightmap` added, or turned unlit with the lightmap as
    /// its base colour.
    fn apply(&self, mut mat: Value) -> Value {
        match self.mode {
            GltfMode::Lightmap => {
                let ext = mat.as_object_mut().unwrap().entry("extensions").or_insert_with(|| json!({}));
                ext["MOZ_lightmap"] = json!({ "index": self.texture, "texCoord": self.texcoord, "intensity": self.intensity });
                if self.encoding != "sRGB" {
                    ext["MOZ_lightmap"]["extras"] = json!({ "encoding": self.encoding });
                }
            }
            GltfMode::Unlit => {
                // Unlit replaces the shading model: the other material extensions (specular,
                // IOR, transmission…) no longer apply.
                mat["extensions"] = json!({ "KHR_materials_unlit": {} });
                let pbr = mat.as_object_mut().unwrap().entry("pbrMetallicRoughness").or_insert_with(|| json!({}));
                let alpha = pbr.get("baseColorFactor").and_then(|f| f.get(3)).and_then(Value::as_f64).unwrap_or(1.0);
                pbr["baseColorFactor"] = json!([1.0, 1.0, 1.0, alpha]);
                pbr["baseColorTexture"] = json!({ "index": self.texture, "texCoord": self.texcoord });
                pbr["metallicFactor"] = json!(0.0);
                pbr.as_object_mut().unwrap().remove("metallicRoughnessTexture");
                let o = mat.as_object_mut().unwrap();
                for k in ["normalTexture", "occlusionTexture", "emissiveTexture", "emissiveFactor"] {
                    o.remove(k);
                }
            }
        }
        mat
    }
}

/// The primitives of `mesh_json` with materials that carry the lightmap: a material no other
/// node uses is changed in place, a shared one is copied (named `<material>.<object>`).
fn own_materials(doc: &mut Value, material_users: &mut [usize], mesh_json: &Value, lightmap: &Lightmapped, object: &str) -> Vec<Value> {
    let mut remap: BTreeMap<Option<u64>, u64> = Default::default();
    let prims = mesh_json["primitives"].as_array().cloned().unwrap_or_default();
    let mut new_prims = Vec::with_capacity(prims.len());
    for mut p in prims {
        let old = p.get("material").and_then(Value::as_u64);
        let k = match remap.get(&old) {
            Some(k) => *k,
            None => {
                let base_mat = match old {
                    Some(k) => doc["materials"][k as usize].clone(),
                    None => json!({ "name": "default", "pbrMetallicRoughness": { "baseColorFactor": [1.0, 1.0, 1.0, 1.0], "metallicFactor": 0.0 } }),
                };
                let mut mat = lightmap.apply(base_mat);
                let k = match old {
                    Some(k) if material_users[k as usize] <= 1 => {
                        doc["materials"][k as usize] = mat;
                        k
                    }
                    Some(k) => {
                        material_users[k as usize] -= 1;
                        if let Some(n) = mat.get("name").and_then(Value::as_str).map(str::to_string) {
                            mat["name"] = json!(format!("{n}.{object}"));
                        }
                        push(doc, "materials", mat) as u64
                    }
                    None => push(doc, "materials", mat) as u64,
                };
                remap.insert(old, k);
                k
            }
        };
        p["material"] = json!(k);
        new_prims.push(p);
    }
    new_prims
}

/// The GLB container of `doc` with `bin` as its one buffer.
fn glb_container(doc: &mut Value, mut bin: Bin, src: &str) -> Result<Vec<u8>> {
    bin.align();
    doc["buffers"] = json!([{ "byteLength": bin.data.len() }]);
    if doc.get("asset").is_none() {
        doc["asset"] = json!({ "version": "2.0" });
    }
    let js = serde_json::to_vec(&doc).map_err(|e| err(src, e))?;
    // The writer pads both chunks and sets the header's length itself.
    let glb = gltf::Glb { header: gltf::binary::Header { magic: *b"glTF", version: 2, length: 0 }, json: js.into(), bin: Some(bin.data.into()) };
    glb.to_vec().map_err(|e| err(src, format!("GLB: {e}")))
}

/// A triangle as the unlit export colours it: its lightmap and material UVs and its material.
struct AlbedoTriangle {
    lightmap: [Vec2; 3],
    uv: Option<[Vec2; 3]>,
    material: Option<usize>,
}

/// The triangles of the item's mesh: from the engine's mesh when the bake made or moved its
/// UVs, else from the file's primitives (`TEXCOORD_<texcoord>`).
fn albedo_triangles(file: &GltfFile, source_mesh: usize, item: &NodeLightmap) -> Result<Vec<AlbedoTriangle>> {
    let gmesh = file.document.meshes().nth(source_mesh).ok_or_else(|| err(&file.source, format!("mesh {source_mesh} missing")))?;
    let material_of = |prim: usize| gmesh.primitives().nth(prim).and_then(|p| p.material().index());
    if let LightmapUvs::Reindexed(mesh, source) | LightmapUvs::Moved(mesh, source) = item.uvs {
        let lm = mesh.lightmap_uvs.as_ref().ok_or_else(|| err(&file.source, format!("mesh '{}': no lightmap UVs", mesh.name)))?;
        return Ok(mesh
            .indices
            .iter()
            .enumerate()
            .filter_map(|(t, tri)| {
                let origin = source.triangle_origin.get(t).copied().unwrap_or(t as u32);
                let range = source.primitives.iter().find(|r| origin >= r.first_triangle && origin < r.first_triangle + r.triangle_count)?;
                Some(AlbedoTriangle {
                    lightmap: tri.map(|i| lm[i as usize]),
                    uv: mesh.uvs.as_ref().map(|uv| tri.map(|i| uv[i as usize])),
                    material: material_of(range.primitive),
                })
            })
            .collect());
    }
    let mut out = Vec::new();
    for prim in gmesh.primitives() {
        let reader = prim.reader(|b| file.buffer(b.index()));
        let Some(lm) = reader.read_tex_coords(item.uvs.texcoord()).map(|t| t.into_f32().map(Vec2::from).collect::<Vec<_>>()) else { continue };
        let uv_set = prim.material().pbr_metallic_roughness().base_color_texture().map_or(0, |t| t.tex_coord());
        // Moved by the texture's KHR_texture_transform, as the import moves them.
        let transform = prim.material().pbr_metallic_roughness().base_color_texture().as_ref().and_then(crate::scene::gltf_import::uv_transform);
        let uv: Option<Vec<Vec2>> = reader.read_tex_coords(uv_set).map(|t| t.into_f32().map(|q| transform.map_or(Vec2::from(q), |m| m.transform_point2(Vec2::from(q)))).collect());
        let idx: Vec<u32> = reader.read_indices().map(|i| i.into_u32().collect()).unwrap_or_else(|| (0..lm.len() as u32).collect());
        for t in idx.chunks_exact(3) {
            let t = [t[0] as usize, t[1] as usize, t[2] as usize];
            if t.iter().any(|&i| i >= lm.len() || uv.as_ref().is_some_and(|u| i >= u.len())) {
                continue;
            }
            out.push(AlbedoTriangle { lightmap: t.map(|i| lm[i]), uv: uv.as_ref().map(|u| t.map(|i| u[i])), material: prim.material().index() });
        }
    }
    Ok(out)
}

/// Base colour (factor × texture) at every texel of a lightmap, dilated into the gutter: what
/// an unlit export multiplies by.
fn albedo_in_lightmap_space(file: &GltfFile, tris: &[AlbedoTriangle], res: u32) -> Vec<Vec3> {
    let n = res as usize;
    let mut albedo = vec![Vec3::ZERO; n * n];
    let mut filled = vec![false; n * n];
    let mut textures: HashMap<usize, Option<crate::scene::Texture>> = HashMap::new();
    for tri in tris {
        let mat = tri.material.and_then(|k| file.document.materials().nth(k));
        let pbr = mat.as_ref().map(|m| m.pbr_metallic_roughness());
        let f = pbr.as_ref().map_or(Vec3::ONE, |p| Vec3::from_slice(&p.base_color_factor()[..3]));
        let image = pbr.as_ref().and_then(|p| p.base_color_texture()).map(|t| t.texture().source().index());
        let texture = image.and_then(|i| {
            textures.entry(i).or_insert_with(|| file.decoded_image(i).and_then(|d| crate::scene::gltf_import::decode_texture("", &d, false))).as_ref()
        });
        let p = tri.lightmap.map(|q| q * res as f32);
        let lo = p[0].min(p[1]).min(p[2]).floor().max(Vec2::ZERO);
        let hi = p[0].max(p[1]).max(p[2]).ceil().min(Vec2::splat(res as f32));
        let den = (p[1] - p[0]).perp_dot(p[2] - p[0]);
        if den == 0.0 {
            continue;
        }
        for y in lo.y as usize..hi.y as usize {
            for x in lo.x as usize..hi.x as usize {
                let q = Vec2::new(x as f32 + 0.5, y as f32 + 0.5);
                let l1 = (q - p[0]).perp_dot(p[2] - p[0]) / den;
                let l2 = (p[1] - p[0]).perp_dot(q - p[0]) / den;
                let l0 = 1.0 - l1 - l2;
                if l0 < -1e-6 || l1 < -1e-6 || l2 < -1e-6 {
                    continue;
                }
                albedo[y * n + x] = match (texture, &tri.uv) {
                    (Some(tx), Some(uv)) => f * tx.sample(uv[0] * l0 + uv[1] * l1 + uv[2] * l2),
                    _ => f,
                };
                filled[y * n + x] = true;
            }
        }
    }
    crate::lightmap::dilate::dilate(&mut albedo, &mut filled, n, 8);
    albedo
}

/// New primitives for a mesh xatlas unwrapped: per original primitive, its triangles on the
/// split vertices, every attribute copied from the vertex each split vertex came from, and
/// `TEXCOORD_1` from the unwrap.
fn reindexed_primitives(file: &GltfFile, doc: &mut Value, bin: &mut Bin, mesh: &Mesh, source: &MeshSource) -> Result<Vec<Value>> {
    let src = file.source.as_str();
    let mesh_json = doc["meshes"][source.mesh].clone();
    let lm = mesh.lightmap_uvs.as_ref().ok_or_else(|| err(src, format!("mesh '{}': no lightmap UVs to write", mesh.name)))?;
    let mut out = Vec::new();
    for range in &source.primitives {
        let mut prim = mesh_json["primitives"][range.primitive].clone();
        // This primitive's triangles and the vertices they use, in first-use order.
        let mut local: HashMap<u32, u32> = Default::default();
        let mut order: Vec<u32> = Vec::new();
        let mut indices: Vec<u32> = Vec::new();
        for (t, tri) in mesh.indices.iter().enumerate() {
            let origin = source.triangle_origin.get(t).copied().unwrap_or(t as u32);
            if origin < range.first_triangle || origin >= range.first_triangle + range.triangle_count {
                continue;
            }
            // Undo the importer's winding swap for mirrored nodes.
            let corners = if source.mirrored { [tri[0], tri[2], tri[1]] } else { *tri };
            for v in corners {
                let next = order.len() as u32;
                let id = *local.entry(v).or_insert_with(|| {
                    order.push(v);
                    next
                });
                indices.push(id);
            }
        }
        let attrs = prim["attributes"].as_object().cloned().unwrap_or_default();
        let mut new_attrs = Map::new();
        for (name, acc_index) in attrs {
            if name == "TEXCOORD_1" {
                continue;
            }
            let Some(ai) = acc_index.as_u64() else { continue };
            let elements = file.raw_elements(ai as usize)?;
            let acc = &doc["accessors"][ai as usize];
            let elem = elements.first().map_or(0, |e| e.len());
            let stride = elem.div_ceil(4) * 4;
            let mut bytes = Vec::with_capacity(order.len() * stride);
            for &v in &order {
                let o = source.vertex_origin[v as usize];
                let local_index = o.checked_sub(range.first_vertex).filter(|i| *i < range.vertex_count).ok_or_else(|| err(src, format!("mesh '{}': split vertex outside its primitive", mesh.name)))?;
                let e = elements.get(local_index as usize).ok_or_else(|| err(src, format!("mesh '{}': accessor {ai} too short", mesh.name)))?;
                bytes.extend_from_slice(e);
                bytes.extend(std::iter::repeat(0u8).take(stride - elem));
            }
            let mut new_acc = json!({ "componentType": acc["componentType"], "count": order.len(), "type": acc["type"] });
            if let Some(nm) = acc.get("normalized") {
                new_acc["normalized"] = nm.clone();
            }
            if name == "POSITION" && acc["componentType"].as_u64() == Some(5126) {
                let (mut lo, mut hi) = ([f32::INFINITY; 3], [f32::NEG_INFINITY; 3]);
                for c in bytes.chunks_exact(stride) {
                    for k in 0..3 {
                        let x = f32::from_le_bytes(c[4 * k..4 * k + 4].try_into().unwrap());
                        lo[k] = lo[k].min(x);
                        hi[k] = hi[k].max(x);
                    }
                }
                new_acc["min"] = json!(lo);
                new_acc["max"] = json!(hi);
            }
            new_acc["bufferView"] = json!(bin.view(doc, &bytes, Some(34962), (stride != elem).then_some(stride)));
            let a = push(doc, "accessors", new_acc);
            new_attrs.insert(name, json!(a));
        }
        let uv_bytes: Vec<u8> = order.iter().flat_map(|&v| [lm[v as usize].x, lm[v as usize].y]).flat_map(f32::to_le_bytes).collect();
        let view = bin.view(doc, &uv_bytes, Some(34962), None);
        let a = push(doc, "accessors", json!({ "bufferView": view, "componentType": 5126, "count": order.len(), "type": "VEC2" }));
        new_attrs.insert("TEXCOORD_1".into(), json!(a));
        let idx_bytes: Vec<u8> = indices.iter().flat_map(|i| i.to_le_bytes()).collect();
        let view = bin.view(doc, &idx_bytes, Some(34963), None);
        let ia = push(doc, "accessors", json!({ "bufferView": view, "componentType": 5125, "count": indices.len(), "type": "SCALAR" }));
        prim["attributes"] = Value::Object(new_attrs);
        prim["indices"] = json!(ia);
        // Morph targets would no longer match the split vertices.
        if prim.as_object_mut().unwrap().remove("targets").is_some() {
            return Err(err(src, format!("mesh '{}': morph targets cannot be re-indexed for new lightmap UVs", mesh.name)));
        }
        out.push(prim);
    }
    Ok(out)
}
