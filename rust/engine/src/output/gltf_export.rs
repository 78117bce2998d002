//! The baked scene back out as glTF: the input file with everything it had (nodes, names,
//! materials, textures, normals, UVs, lights, cameras, extensions), merged into one binary
//! `.glb`, plus per baked object a lightmap texture referenced through the `MOZ_lightmap`
//! material extension (`{index, texCoord: 1, intensity}`) and `TEXCOORD_1` holding the lightmap
//! UVs the bake used (written for meshes xatlas unwrapped; their vertices are split along the
//! seams and every other attribute copied along). Objects that shared a material or a mesh get
//! their own, so each can carry its own lightmap.
//!
//! Encoding: glTF images are 8-bit, so each lightmap (caustics summed in) is divided by its own
//! largest channel value, stored as sRGB PNG, and that value becomes `intensity`: nothing clips,
//! and sRGB spends the 8 bits where the eye needs them. `--gltf-mode unlit` instead writes
//! `KHR_materials_unlit` with a base colour texture (on `TEXCOORD_1`) of albedo × lightmap, for
//! engines that ignore `MOZ_lightmap` (values above 1 clip there: unlit colour is display colour).

use crate::bake::ObjectMaps;
use crate::error::{Error, Result};
use crate::scene::Scene;
use glam::Vec3;
use serde_json::{json, Map, Value};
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

/// Per exported texture: its object, the intensity scale and the 8-bit quantisation error.
#[derive(Clone, Debug, serde::Serialize)]
pub struct ExportedTexture {
    pub object: String,
    pub intensity: f32,
    /// Relative RMSE of the decoded texture against the EXR values, over lit texels.
    pub quantization_rel_rmse: f64,
}

#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct ExportReport {
    pub textures: Vec<ExportedTexture>,
    pub warnings: Vec<String>,
}

fn err(src: &str, msg: impl std::fmt::Display) -> Error {
    Error::file(src, msg.to_string())
}

/// The JSON of a `.glb` or `.gltf`, and the GLB's binary chunk.
pub fn parse_json(bytes: &[u8], src: &str) -> Result<(Value, Option<Vec<u8>>)> {
    parse_container(bytes, src)
}

/// Splits a GLB into its JSON and BIN chunks, or reads a `.gltf` JSON file.
fn parse_container(bytes: &[u8], src: &str) -> Result<(Value, Option<Vec<u8>>)> {
    if bytes.len() >= 12 && &bytes[0..4] == b"glTF" {
        let total = u32::from_le_bytes(bytes[8..12].try_into().unwrap()) as usize;
        if total > bytes.len() {
            return Err(err(src, "GLB is truncated"));
        }
        let mut at = 12;
        let (mut json, mut bin) = (None, None);
        while at + 8 <= total {
            let len = u32::from_le_bytes(bytes[at..at + 4].try_into().unwrap()) as usize;
            let kind = u32::from_le_bytes(bytes[at + 4..at + 8].try_into().unwrap());
            let data = bytes.get(at + 8..at + 8 + len).ok_or_else(|| err(src, "GLB chunk runs past the end"))?;
            match kind {
                0x4E4F534A => json = Some(serde_json::from_slice(data).map_err(|e| err(src, format!("GLB JSON: {e}")))?),
                0x004E4942 => bin = Some(data.to_vec()),
                _ => {}
            }
            at += 8 + len;
        }
        Ok((json.ok_or_else(|| err(src, "GLB has no JSON chunk"))?, bin))
    } else {
        Ok((serde_json::from_slice(bytes).map_err(|e| err(src, format!("not glTF JSON: {e}")))?, None))
    }
}

fn decode_data_uri(uri: &str) -> Option<(Vec<u8>, Option<String>)> {
    let rest = uri.strip_prefix("data:")?;
    let (meta, data) = rest.split_once(',')?;
    let mime = meta.split(';').next().filter(|m| !m.is_empty()).map(str::to_string);
    if meta.ends_with(";base64") {
        Some((base64_decode(data)?, mime))
    } else {
        Some((data.as_bytes().to_vec(), mime))
    }
}

fn base64_decode(s: &str) -> Option<Vec<u8>> {
    let val = |c: u8| -> Option<u32> {
        Some(match c {
            b'A'..=b'Z' => (c - b'A') as u32,
            b'a'..=b'z' => (c - b'a' + 26) as u32,
            b'0'..=b'9' => (c - b'0' + 52) as u32,
            b'+' | b'-' => 62,
            b'/' | b'_' => 63,
            _ => return None,
        })
    };
    let bytes: Vec<u8> = s.bytes().filter(|c| !c.is_ascii_whitespace() && *c != b'=').collect();
    let mut out = Vec::with_capacity(bytes.len() * 3 / 4);
    for chunk in bytes.chunks(4) {
        let mut acc = 0u32;
        for (i, &c) in chunk.iter().enumerate() {
            acc |= val(c)? << (18 - 6 * i);
        }
        let n = chunk.len();
        out.push((acc >> 16) as u8);
        if n > 2 {
            out.push((acc >> 8) as u8);
        }
        if n > 3 {
            out.push(acc as u8);
        }
    }
    Some(out)
}

fn percent_decode(s: &str) -> String {
    let b = s.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        if b[i] == b'%' && i + 2 < b.len() {
            if let Ok(v) = u8::from_str_radix(&s[i + 1..i + 3], 16) {
                out.push(v);
                i += 3;
                continue;
            }
        }
        out.push(b[i]);
        i += 1;
    }
    String::from_utf8_lossy(&out).to_string()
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

fn array_len(doc: &Value, key: &str) -> usize {
    doc.get(key).and_then(Value::as_array).map_or(0, |a| a.len())
}

fn add_extension_used(doc: &mut Value, name: &str) {
    let used = doc.as_object_mut().unwrap().entry("extensionsUsed").or_insert_with(|| json!([]));
    if let Some(a) = used.as_array_mut() {
        if !a.iter().any(|v| v == name) {
            a.push(json!(name));
        }
    }
}

fn component_size(ct: u64) -> usize {
    match ct {
        5120 | 5121 => 1,
        5122 | 5123 => 2,
        _ => 4,
    }
}

fn type_components(t: &str) -> usize {
    match t {
        "SCALAR" => 1,
        "VEC2" => 2,
        "VEC3" => 3,
        "VEC4" | "MAT2" => 4,
        "MAT3" => 9,
        "MAT4" => 16,
        _ => 1,
    }
}

/// Reads accessor `index` element by element (raw bytes), checking every range.
fn accessor_elements(doc: &Value, bin: &[u8], index: usize, src: &str) -> Result<(Vec<Vec<u8>>, Value)> {
    let acc = doc["accessors"].get(index).ok_or_else(|| err(src, format!("accessor {index} missing")))?.clone();
    if acc.get("sparse").is_some() {
        return Err(err(src, format!("accessor {index} is sparse; re-indexing sparse accessors is not supported")));
    }
    let count = acc["count"].as_u64().unwrap_or(0) as usize;
    let elem = component_size(acc["componentType"].as_u64().unwrap_or(5126)) * type_components(acc["type"].as_str().unwrap_or("SCALAR"));
    let Some(bv_index) = acc.get("bufferView").and_then(Value::as_u64) else {
        return Ok((vec![vec![0u8; elem]; count], acc));
    };
    let bv = doc["bufferViews"].get(bv_index as usize).ok_or_else(|| err(src, format!("bufferView {bv_index} missing")))?;
    let base = bv["byteOffset"].as_u64().unwrap_or(0) as usize + acc["byteOffset"].as_u64().unwrap_or(0) as usize;
    let stride = bv.get("byteStride").and_then(Value::as_u64).map_or(elem, |s| s as usize);
    let mut out = Vec::with_capacity(count);
    for i in 0..count {
        let at = base + i * stride;
        out.push(bin.get(at..at + elem).ok_or_else(|| err(src, format!("accessor {index} reads past its buffer")))?.to_vec());
    }
    Ok((out, acc))
}

fn png_bytes(width: u32, height: u32, rgb: &[u8], src: &str) -> Result<Vec<u8>> {
    let mut out = Vec::new();
    let img = image::RgbImage::from_raw(width, height, rgb.to_vec()).ok_or_else(|| err(src, "lightmap image size mismatch"))?;
    img.write_to(&mut std::io::Cursor::new(&mut out), image::ImageFormat::Png).map_err(|e| err(src, format!("PNG encoding: {e}")))?;
    Ok(out)
}

fn linear_to_srgb(x: f32) -> f32 {
    let x = x.clamp(0.0, 1.0);
    if x <= 0.003_130_8 {
        12.92 * x
    } else {
        1.055 * x.powf(1.0 / 2.4) - 0.055
    }
}

fn srgb_to_linear(c: f32) -> f32 {
    if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

/// The 8-bit sRGB code whose linear value is nearest to `x` (rounding in sRGB space would be
/// unbiased in sRGB, not in the linear values a renderer adds up).
fn nearest_code(x: f32, lut: &[f32; 256]) -> u8 {
    let c = (linear_to_srgb(x) * 255.0).round().clamp(0.0, 255.0) as usize;
    let mut best = c;
    for k in [c.saturating_sub(1), (c + 1).min(255)] {
        if (lut[k] - x).abs() < (lut[best] - x).abs() {
            best = k;
        }
    }
    best as u8
}

/// 8-bit sRGB of `values / scale`, and the relative RMSE of the round trip over texels > 0.
fn encode(values: &[Vec3], scale: f32) -> (Vec<u8>, f64) {
    let lut: [f32; 256] = std::array::from_fn(|i| srgb_to_linear(i as f32 / 255.0));
    let mut rgb = Vec::with_capacity(values.len() * 3);
    let (mut se, mut sum, mut n) = (0.0f64, 0.0f64, 0usize);
    for v in values {
        let q = (*v / scale).to_array().map(|c| nearest_code(c.clamp(0.0, 1.0), &lut));
        rgb.extend_from_slice(&q);
        if v.max_element() > 0.0 {
            for c in 0..3 {
                let back = lut[q[c] as usize] * scale;
                se += ((back - v[c]) as f64).powi(2);
                sum += v[c] as f64;
            }
            n += 3;
        }
    }
    let rel = if n > 0 && sum > 0.0 { (se / n as f64).sqrt() / (sum / n as f64) } else { 0.0 };
    (rgb, rel)
}

/// Writes the baked glTF for the scene imported from `input`.
pub fn export_file(input: &Path, scene: &Scene, maps: &[ObjectMaps], out: &Path, mode: GltfMode) -> Result<ExportReport> {
    // (Written through a temporary file and a rename.)
    let bytes = std::fs::read(input).map_err(|e| Error::file(input, format!("cannot read: {e}")))?;
    let (glb, report) = export_bytes(&bytes, input.parent(), &input.display().to_string(), scene, maps, mode)?;
    super::write_atomic(out, |tmp| std::fs::write(tmp, &glb).map_err(|e| Error::io(tmp, e)))?;
    Ok(report)
}

/// One baked object to attach to a glTF file.
pub struct NodeLightmap<'a> {
    /// Index of the glTF node carrying the mesh.
    pub node: usize,
    pub name: String,
    pub resolution: u32,
    /// Lightmap + caustic map, row-major, row 0 at the top (texel = E/π).
    pub values: Vec<Vec3>,
    /// Which TEXCOORD_n of the node's primitives holds the lightmap UVs.
    pub texcoord: u32,
    /// For meshes whose UVs the bake generated: the re-indexed engine mesh and its provenance,
    /// to write new vertices and `TEXCOORD_1` (then `texcoord` must be 1).
    pub reindex: Option<(&'a crate::scene::Mesh, &'a crate::scene::MeshSource)>,
}

/// The baked glTF of a scene imported from these bytes, as GLB bytes; `base` resolves a
/// `.gltf`'s external buffers and images.
pub fn export_bytes(bytes: &[u8], base: Option<&Path>, src: &str, scene: &Scene, maps: &[ObjectMaps], mode: GltfMode) -> Result<(Vec<u8>, ExportReport)> {
    let mut items = Vec::new();
    let mut warnings = Vec::new();
    for m in maps {
        let mesh = &scene.meshes[m.object as usize];
        let Some(source) = &mesh.source else {
            warnings.push(format!("object '{}': not from this file; left out of the glTF", m.name));
            continue;
        };
        let values = match &m.caustics {
            Some(c) => m.lightmap.iter().zip(c).map(|(a, b)| *a + *b).collect(),
            None => m.lightmap.clone(),
        };
        items.push(NodeLightmap {
            node: source.node,
            name: m.name.clone(),
            resolution: m.resolution,
            values,
            texcoord: 1,
            reindex: m.generated_uvs.as_ref().map(|_| (mesh, source)),
        });
    }
    let (glb, mut report) = attach(bytes, base, src, &items, mode)?;
    report.warnings.splice(0..0, warnings);
    Ok((glb, report))
}

/// Attaches lightmaps to the nodes of a glTF file (the input's content kept) and returns the
/// result as GLB bytes. Shared by the CLI and, through the binding, Blender's export.
pub fn attach(bytes: &[u8], base: Option<&Path>, src: &str, items: &[NodeLightmap], mode: GltfMode) -> Result<(Vec<u8>, ExportReport)> {
    let (mut doc, glb_bin) = parse_container(bytes, src)?;
    let mut report = ExportReport::default();
    // 1. All buffers into one, images into buffer views.
    let mut bin = Bin { data: Vec::new() };
    let mut offsets = Vec::new();
    for (i, b) in doc.get("buffers").and_then(Value::as_array).cloned().unwrap_or_default().iter().enumerate() {
        let data = match b.get("uri").and_then(Value::as_str) {
            None => glb_bin.clone().ok_or_else(|| err(src, format!("buffer {i} has no uri and the file has no BIN chunk")))?,
            Some(uri) if uri.starts_with("data:") => decode_data_uri(uri).ok_or_else(|| err(src, format!("buffer {i}: bad data URI")))?.0,
            Some(uri) => {
                let p = base.unwrap_or(Path::new(".")).join(percent_decode(uri));
                std::fs::read(&p).map_err(|e| err(src, format!("buffer {i} ({}): {e}", p.display())))?
            }
        };
        bin.align();
        offsets.push(bin.data.len());
        bin.data.extend_from_slice(&data);
    }
    if let Some(views) = doc.get_mut("bufferViews").and_then(Value::as_array_mut) {
        for v in views {
            let b = v["buffer"].as_u64().unwrap_or(0) as usize;
            let off = v["byteOffset"].as_u64().unwrap_or(0) as usize + offsets.get(b).copied().unwrap_or(0);
            v["buffer"] = json!(0);
            v["byteOffset"] = json!(off);
        }
    }
    let images = doc.get("images").and_then(Value::as_array).cloned().unwrap_or_default();
    for (i, img) in images.iter().enumerate() {
        if let Some(uri) = img.get("uri").and_then(Value::as_str) {
            let (data, mime) = if uri.starts_with("data:") {
                decode_data_uri(uri).ok_or_else(|| err(src, format!("image {i}: bad data URI")))?
            } else {
                let p = base.unwrap_or(Path::new(".")).join(percent_decode(uri));
                let data = std::fs::read(&p).map_err(|e| err(src, format!("image {i} ({}): {e}", p.display())))?;
                let mime = if uri.to_ascii_lowercase().ends_with(".png") { "image/png" } else { "image/jpeg" };
                (data, Some(mime.to_string()))
            };
            let view = bin.view(&mut doc, &data, None, None);
            let im = &mut doc["images"][i];
            im.as_object_mut().unwrap().remove("uri");
            im["bufferView"] = json!(view);
            im["mimeType"] = json!(mime.unwrap_or_else(|| "image/png".into()));
        }
    }

    // 2. Per baked object: its own mesh and materials where shared, TEXCOORD_1, the lightmap.
    let mut mesh_users = vec![0usize; array_len(&doc, "meshes")];
    for n in doc.get("nodes").and_then(Value::as_array).cloned().unwrap_or_default() {
        if let Some(m) = n.get("mesh").and_then(Value::as_u64) {
            if let Some(c) = mesh_users.get_mut(m as usize) {
                *c += 1;
            }
        }
    }
    // A material counts once per node whose mesh uses it.
    let mut material_users = vec![0usize; array_len(&doc, "materials")];
    for n in doc.get("nodes").and_then(Value::as_array).cloned().unwrap_or_default() {
        if let Some(m) = n.get("mesh").and_then(Value::as_u64) {
            let mut seen = std::collections::BTreeSet::new();
            for p in doc["meshes"][m as usize]["primitives"].as_array().cloned().unwrap_or_default() {
                if let Some(k) = p.get("material").and_then(Value::as_u64) {
                    if seen.insert(k) {
                        if let Some(c) = material_users.get_mut(k as usize) {
                            *c += 1;
                        }
                    }
                }
            }
        }
    }
    // The input's data, for reading accessors while new views are appended.
    let original = bin.data.clone();
    let sampler = push(&mut doc, "samplers", json!({ "magFilter": 9729, "minFilter": 9729, "wrapS": 33071, "wrapT": 33071 }));
    add_extension_used(&mut doc, if mode == GltfMode::Lightmap { "MOZ_lightmap" } else { "KHR_materials_unlit" });
    for item in items {
        let node = item.node;
        let Some(mesh_ref) = doc.get("nodes").and_then(|n| n.get(node)).and_then(|n| n.get("mesh")).and_then(Value::as_u64) else {
            report.warnings.push(format!("object '{}': node {node} has no mesh; left out", item.name));
            continue;
        };
        let source_mesh = mesh_ref as usize;
        if item.values.len() != (item.resolution * item.resolution) as usize {
            return Err(err(src, format!("object '{}': lightmap has {} texels, expected {}²", item.name, item.values.len(), item.resolution)));
        }
        // The node's mesh: re-indexed for generated UVs, its own copy when others use it too.
        let mut mesh_index = source_mesh;
        let mut mesh_json = doc["meshes"][mesh_index].clone();
        if let Some((mesh, source)) = item.reindex {
            mesh_json["primitives"] = Value::Array(reindexed_primitives(&mut doc, &mut bin, &original, mesh, source, src)?);
        }
        // The lightmap texture (caustics are already summed into `values`).
        let (rgb, intensity, quant) = match mode {
            GltfMode::Lightmap => {
                let peak = item.values.iter().map(|v| v.max_element()).fold(0.0f32, f32::max);
                let scale = if peak > 0.0 && peak.is_finite() { peak } else { 1.0 };
                let (rgb, rel) = encode(&item.values, scale);
                (rgb, scale, rel)
            }
            GltfMode::Unlit => {
                let albedo = albedo_in_lightmap_space(&doc, &bin.data, &mesh_json, item.texcoord, item.resolution, src)?;
                let shaded: Vec<Vec3> = item.values.iter().zip(&albedo).map(|(v, a)| *v * *a).collect();
                let (rgb, rel) = encode(&shaded, 1.0);
                (rgb, 1.0, rel)
            }
        };
        let png = png_bytes(item.resolution, item.resolution, &rgb, src)?;
        let view = bin.view(&mut doc, &png, None, None);
        let image = push(&mut doc, "images", json!({ "name": format!("{}_lightmap", item.name), "bufferView": view, "mimeType": "image/png" }));
        let texture = push(&mut doc, "textures", json!({ "name": format!("{}_lightmap", item.name), "sampler": sampler, "source": image }));
        report.textures.push(ExportedTexture { object: item.name.clone(), intensity, quantization_rel_rmse: quant });
        let m = item;
        let texcoord = item.texcoord;
        if mesh_users[source_mesh] > 1 {
            mesh_index = push(&mut doc, "meshes", mesh_json.clone());
            mesh_users[source_mesh] -= 1;
            doc["nodes"][node]["mesh"] = json!(mesh_index);
        }
        // Materials of its own where they are shared.
        let mut remap: std::collections::BTreeMap<Option<u64>, u64> = Default::default();
        let prims = mesh_json["primitives"].as_array().cloned().unwrap_or_default();
        let mut new_prims = Vec::new();
        for mut p in prims {
            let old = p.get("material").and_then(Value::as_u64);
            let k = match remap.get(&old) {
                Some(k) => *k,
                None => {
                    let base_mat = match old {
                        Some(k) => doc["materials"][k as usize].clone(),
                        None => json!({ "name": "default", "pbrMetallicRoughness": { "baseColorFactor": [1.0, 1.0, 1.0, 1.0], "metallicFactor": 0.0 } }),
                    };
                    let mut mat = base_mat;
                    match mode {
                        GltfMode::Lightmap => {
                            let ext = mat.as_object_mut().unwrap().entry("extensions").or_insert_with(|| json!({}));
                            ext["MOZ_lightmap"] = json!({ "index": texture, "texCoord": texcoord, "intensity": intensity });
                        }
                        GltfMode::Unlit => {
                            // Unlit replaces the shading model: the other material extensions
                            // (specular, IOR, transmission…) no longer apply.
                            mat["extensions"] = json!({ "KHR_materials_unlit": {} });
                            let pbr = mat.as_object_mut().unwrap().entry("pbrMetallicRoughness").or_insert_with(|| json!({}));
                            let alpha = pbr.get("baseColorFactor").and_then(|f| f.get(3)).and_then(Value::as_f64).unwrap_or(1.0);
                            pbr["baseColorFactor"] = json!([1.0, 1.0, 1.0, alpha]);
                            pbr["baseColorTexture"] = json!({ "index": texture, "texCoord": texcoord });
                            pbr["metallicFactor"] = json!(0.0);
                            pbr.as_object_mut().unwrap().remove("metallicRoughnessTexture");
                            let o = mat.as_object_mut().unwrap();
                            for k in ["normalTexture", "occlusionTexture", "emissiveTexture", "emissiveFactor"] {
                                o.remove(k);
                            }
                        }
                    }
                    let k = match old {
                        Some(k) if material_users[k as usize] <= 1 => {
                            doc["materials"][k as usize] = mat;
                            k
                        }
                        Some(k) => {
                            material_users[k as usize] -= 1;
                            if let Some(n) = mat.get("name").and_then(Value::as_str).map(str::to_string) {
                                mat["name"] = json!(format!("{n}.{}", m.name));
                            }
                            push(&mut doc, "materials", mat) as u64
                        }
                        None => push(&mut doc, "materials", mat) as u64,
                    };
                    remap.insert(old, k);
                    k
                }
            };
            p["material"] = json!(k);
            new_prims.push(p);
        }
        doc["meshes"][mesh_index]["primitives"] = Value::Array(new_prims);
    }

    // 3. One buffer, the GLB container.
    bin.align();
    doc["buffers"] = json!([{ "byteLength": bin.data.len() }]);
    if doc.get("asset").is_none() {
        doc["asset"] = json!({ "version": "2.0" });
    }
    let mut js = serde_json::to_vec(&doc).map_err(|e| err(src, e))?;
    while js.len() % 4 != 0 {
        js.push(b' ');
    }
    let total = 12 + 8 + js.len() + 8 + bin.data.len();
    let mut out = Vec::with_capacity(total);
    out.extend_from_slice(b"glTF");
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&(total as u32).to_le_bytes());
    out.extend_from_slice(&(js.len() as u32).to_le_bytes());
    out.extend_from_slice(&0x4E4F534Au32.to_le_bytes());
    out.extend_from_slice(&js);
    out.extend_from_slice(&(bin.data.len() as u32).to_le_bytes());
    out.extend_from_slice(&0x004E4942u32.to_le_bytes());
    out.extend_from_slice(&bin.data);
    Ok((out, report))
}

/// Float elements of an accessor (float, or normalised unsigned bytes/shorts).
fn accessor_floats(doc: &Value, data: &[u8], index: usize, src: &str) -> Result<Vec<Vec<f32>>> {
    let (elements, acc) = accessor_elements(doc, data, index, src)?;
    let ct = acc["componentType"].as_u64().unwrap_or(5126);
    Ok(elements
        .iter()
        .map(|e| match ct {
            5126 => e.chunks_exact(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect(),
            5121 => e.iter().map(|&b| b as f32 / 255.0).collect(),
            5123 => e.chunks_exact(2).map(|c| u16::from_le_bytes([c[0], c[1]]) as f32 / 65535.0).collect(),
            _ => vec![0.0; e.len()],
        })
        .collect())
}

fn primitive_indices(doc: &Value, data: &[u8], prim: &Value, vertices: usize, src: &str) -> Result<Vec<u32>> {
    let Some(ai) = prim.get("indices").and_then(Value::as_u64) else {
        return Ok((0..vertices as u32).collect());
    };
    let (elements, acc) = accessor_elements(doc, data, ai as usize, src)?;
    Ok(elements
        .iter()
        .map(|e| match acc["componentType"].as_u64() {
            Some(5121) => e[0] as u32,
            Some(5123) => u16::from_le_bytes([e[0], e[1]]) as u32,
            _ => u32::from_le_bytes([e[0], e[1], e[2], e[3]]),
        })
        .collect())
}

/// The base colour texture of a material, decoded to linear RGB.
fn decode_texture(doc: &Value, data: &[u8], texture: usize) -> Option<crate::scene::Texture> {
    let source = doc["textures"].get(texture)?.get("source")?.as_u64()? as usize;
    let view = doc["images"].get(source)?.get("bufferView")?.as_u64()? as usize;
    let bv = doc["bufferViews"].get(view)?;
    let off = bv["byteOffset"].as_u64().unwrap_or(0) as usize;
    let len = bv["byteLength"].as_u64()? as usize;
    let img = image::load_from_memory(data.get(off..off + len)?).ok()?.to_rgb8();
    let texels = img.pixels().map(|p| Vec3::new(srgb_to_linear(p[0] as f32 / 255.0), srgb_to_linear(p[1] as f32 / 255.0), srgb_to_linear(p[2] as f32 / 255.0))).collect();
    Some(crate::scene::Texture { name: String::new(), width: img.width(), height: img.height(), texels })
}

/// Base colour (factor × texture) at every texel of a mesh's lightmap (`TEXCOORD_<texcoord>`),
/// read from the glTF itself, dilated into the gutter: what an unlit export multiplies by.
fn albedo_in_lightmap_space(doc: &Value, data: &[u8], mesh_json: &Value, texcoord: u32, res: u32, src: &str) -> Result<Vec<Vec3>> {
    use glam::Vec2;
    let n = res as usize;
    let mut albedo = vec![Vec3::ZERO; n * n];
    let mut filled = vec![false; n * n];
    for prim in mesh_json["primitives"].as_array().cloned().unwrap_or_default() {
        let attrs = &prim["attributes"];
        let Some(lm_acc) = attrs.get(format!("TEXCOORD_{texcoord}")).and_then(Value::as_u64) else { continue };
        let lm = accessor_floats(doc, data, lm_acc as usize, src)?;
        let mat = prim.get("material").and_then(Value::as_u64).and_then(|k| doc["materials"].get(k as usize)).cloned().unwrap_or(Value::Null);
        let pbr = &mat["pbrMetallicRoughness"];
        let f = pbr.get("baseColorFactor").and_then(Value::as_array).map(|a| Vec3::new(a[0].as_f64().unwrap_or(1.0) as f32, a[1].as_f64().unwrap_or(1.0) as f32, a[2].as_f64().unwrap_or(1.0) as f32)).unwrap_or(Vec3::ONE);
        let tex = pbr.get("baseColorTexture");
        let texture = tex.and_then(|t| t.get("index")).and_then(Value::as_u64).and_then(|i| decode_texture(doc, data, i as usize));
        let uv_set = tex.and_then(|t| t.get("texCoord")).and_then(Value::as_u64).unwrap_or(0);
        let uvs = match (&texture, attrs.get(format!("TEXCOORD_{uv_set}")).and_then(Value::as_u64)) {
            (Some(_), Some(a)) => Some(accessor_floats(doc, data, a as usize, src)?),
            _ => None,
        };
        let idx = primitive_indices(doc, data, &prim, lm.len(), src)?;
        for t in idx.chunks_exact(3) {
            if t.iter().any(|&i| i as usize >= lm.len()) {
                continue;
            }
            let p: [Vec2; 3] = [0, 1, 2].map(|k| Vec2::new(lm[t[k] as usize][0], lm[t[k] as usize][1]) * res as f32);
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
                    let c = match (&texture, &uvs) {
                        (Some(tx), Some(uv)) => {
                            let at = |k: usize| Vec2::new(uv[t[k] as usize][0], uv[t[k] as usize][1]);
                            f * tx.sample(at(0) * l0 + at(1) * l1 + at(2) * l2)
                        }
                        _ => f,
                    };
                    albedo[y * n + x] = c;
                    filled[y * n + x] = true;
                }
            }
        }
    }
    crate::lightmap::dilate::dilate(&mut albedo, &mut filled, n, 8);
    Ok(albedo)
}

/// New primitives for a mesh xatlas unwrapped: per original primitive, its triangles on the
/// split vertices, every attribute copied from the vertex each split vertex came from, and
/// `TEXCOORD_1` from the unwrap.
fn reindexed_primitives(
    doc: &mut Value,
    bin: &mut Bin,
    data: &[u8],
    mesh: &crate::scene::Mesh,
    source: &crate::scene::MeshSource,
    src: &str,
) -> Result<Vec<Value>> {
    let mesh_json = doc["meshes"][source.mesh].clone();
    let lm = mesh.lightmap_uvs.as_ref().ok_or_else(|| err(src, format!("mesh '{}': no lightmap UVs to write", mesh.name)))?;
    let mut out = Vec::new();
    for range in &source.primitives {
        let mut prim = mesh_json["primitives"][range.primitive].clone();
        // This primitive's triangles and the vertices they use, in first-use order.
        let mut local: std::collections::HashMap<u32, u32> = Default::default();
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
            let (elements, acc) = accessor_elements(doc, data, ai as usize, src)?;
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
            let view = bin.view(doc, &bytes, Some(34962), (stride != elem).then_some(stride));
            let mut new_acc = json!({ "bufferView": view, "componentType": acc["componentType"], "count": order.len(), "type": acc["type"] });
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn base64_and_encoding_round_trip() {
        assert_eq!(base64_decode("aGVsbG8gd29ybGQ=").unwrap(), b"hello world");
        assert_eq!(percent_decode("a%20b.bin"), "a b.bin");
        let vals: Vec<Vec3> = (0..1000).map(|i| Vec3::new(i as f32 * 0.01, 0.5, 3.0)).collect();
        let (rgb, rel) = encode(&vals, 10.0);
        assert_eq!(rgb.len(), 3000);
        assert!(rel < 0.01, "{rel}");
    }
}
