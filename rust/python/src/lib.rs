//! The Python binding of photonbake: `photonbake.Scene`, `photonbake.bake()` and the result,
//! as DESIGN.md specifies. The binding only converts and forwards: the scene is built from numpy
//! arrays in the engine's model, the bake runs with the GIL released, and errors are mapped in
//! one place (`errors.rs`).

mod convert;
mod errors;

use convert::{finite, float_rows, floats, floats_or, image_rows, index_rows, scalar_image, uvs, vec3s};
use errors::{internal, to_py, Cancelled};
use glam::{Mat4, Vec3, Vec4};
use numpy::{PyArray, PyArrayMethods};
use photonbake::pool::run_in_pool;
use photonbake::progress::{Progress, ProgressSink};
use photonbake::scene::{AlphaMode, AreaShape, EnvironmentImage, Light, LightKind, Material, Mesh, NormalTexture, Scene as EngineScene, Texture, TexturedScalar, World};
use photonbake::BakeSettings;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};
use std::collections::{HashMap, HashSet};
use std::sync::Mutex;

/// A scene to bake, built from plain arrays. Positions are world space in metres; UVs are in
/// Blender's convention (v = 0 at the bottom of the image).
#[pyclass(module = "photonbake")]
struct Scene {
    inner: EngineScene,
    names: HashSet<String>,
    /// Indices of the textures added so far, by a hash of their content (see `add_texture`).
    textures_by_content: HashMap<u64, Vec<usize>>,
}

#[pymethods]
impl Scene {
    #[new]
    fn new() -> Self {
        Scene { inner: EngineScene::new("python scene"), names: HashSet::new(), textures_by_content: HashMap::new() }
    }

    /// Adds a material (Principled BSDF inputs) and returns its index.
    ///
    /// `base_color_texture` is (H, W, 3|4) linear RGB(A), row 0 at the top. Coverage: with
    /// `alpha_mode` "MASK" the surface is cut away where `alpha` × the alpha channel is below
    /// `alpha_cutoff`; with "BLEND" light passes with probability 1 − that alpha. The alpha
    /// channel is `alpha_texture` ((H, W), 0–1) when given, else the base colour texture's fourth
    /// channel. `metallic_texture` and `roughness_texture` ((H, W), 0–1) multiply `metallic` and
    /// `roughness`; the engine bakes one value per material, their mean (and warns where the
    /// texture's variation would change the model). `normal_texture` (H, W, 3|4) is a
    /// tangent-space normal map's stored values (0–1, OpenGL's green-up convention, row 0 at the
    /// top), read with `uv` and MikkTSpace tangents; `normal_strength` (≥ 0) is its Normal Map
    /// node's Strength.
    #[pyo3(signature = (base_color=None, base_color_texture=None, metallic=0.0, roughness=1.0, transmission=0.0, ior=1.45, emission=None, emission_strength=0.0, name=None, specular=None, alpha=1.0, alpha_mode="OPAQUE", alpha_cutoff=0.5, alpha_texture=None, metallic_texture=None, roughness_texture=None, normal_texture=None, normal_strength=1.0))]
    #[allow(clippy::too_many_arguments)]
    fn add_material(
        &mut self,
        base_color: Option<&Bound<'_, PyAny>>,
        base_color_texture: Option<&Bound<'_, PyAny>>,
        metallic: f64,
        roughness: f64,
        transmission: f64,
        ior: f64,
        emission: Option<&Bound<'_, PyAny>>,
        emission_strength: f64,
        name: Option<String>,
        specular: Option<f64>,
        alpha: f64,
        alpha_mode: &str,
        alpha_cutoff: f64,
        alpha_texture: Option<&Bound<'_, PyAny>>,
        metallic_texture: Option<&Bound<'_, PyAny>>,
        roughness_texture: Option<&Bound<'_, PyAny>>,
        normal_texture: Option<&Bound<'_, PyAny>>,
        normal_strength: f64,
    ) -> PyResult<usize> {
        let index = self.inner.materials.len();
        let name = name.unwrap_or_else(|| format!("material_{index}"));
        let owner = format!("material '{name}'");
        let bc = floats_or::<3>(&owner, "base_color", base_color, [0.8; 3])?;
        let em = floats_or::<3>(&owner, "emission", emission, [0.0; 3])?;
        let alpha_mode = AlphaMode::parse(alpha_mode, finite(&owner, "alpha_cutoff", alpha_cutoff)?)
            .ok_or_else(|| PyValueError::new_err(format!("{owner}: alpha_mode must be OPAQUE, MASK or BLEND, got {alpha_mode:?}")))?;
        let reads_alpha = alpha_mode != AlphaMode::Opaque;
        let texture = match base_color_texture {
            Some(t) if !t.is_none() => Some(image_rows(&owner, "base_color_texture", t, &[3, 4])?),
            _ => None,
        };
        let own_alpha = match alpha_texture {
            Some(t) if !t.is_none() && reads_alpha => Some(scalar_image(&owner, "alpha_texture", t)?),
            _ => None,
        };
        let mut alpha_texture = None;
        let base_color_texture = texture.map(|(w, h, channels, px)| {
            let texels = px.chunks_exact(channels).map(|c| Vec3::new(c[0], c[1], c[2])).collect();
            let alpha = (reads_alpha && own_alpha.is_none() && channels == 4).then(|| px.chunks_exact(4).map(|c| c[3].clamp(0.0, 1.0)).collect::<Vec<f32>>());
            let has_alpha = alpha.is_some();
            let index = self.add_texture(Texture { name: name.clone(), width: w, height: h, texels, alpha });
            if has_alpha {
                alpha_texture = Some(index);
            }
            index
        });
        if let Some((w, h, values)) = own_alpha {
            // A coverage-only texture: no colour texels (only its alpha is ever sampled).
            let alpha = values.into_iter().map(|a| a.clamp(0.0, 1.0)).collect();
            alpha_texture = Some(self.add_texture(Texture { name: format!("{name} (alpha)"), width: w, height: h, texels: Vec::new(), alpha: Some(alpha) }));
        }
        let mut metallic = finite(&owner, "metallic", metallic)?;
        let mut roughness = finite(&owner, "roughness", roughness)?;
        let summarise = |what: &str, t: Option<&Bound<'_, PyAny>>, value: &mut f32| -> PyResult<Option<TexturedScalar>> {
            let Some(t) = t.filter(|t| !t.is_none()) else { return Ok(None) };
            let (width, height, values) = scalar_image(&owner, what, t)?;
            Ok(TexturedScalar::summarise(&format!("its {}", what.replace('_', " ")), *value, width, height, &values).map(|(mean, range)| {
                *value = mean;
                range
            }))
        };
        let metallic_texture = summarise("metallic_texture", metallic_texture, &mut metallic)?;
        let roughness_texture = summarise("roughness_texture", roughness_texture, &mut roughness)?;
        let normal_strength = finite(&owner, "normal_strength", normal_strength)?;
        if !(normal_strength >= 0.0) {
            return Err(PyValueError::new_err(format!("{owner}: normal_strength must be ≥ 0, got {normal_strength}")));
        }
        let normal_texture = match normal_texture {
            Some(t) if !t.is_none() => {
                let (w, h, channels, px) = image_rows(&owner, "normal_texture", t, &[3, 4])?;
                let rgb = px.chunks_exact(channels).map(|c| Vec3::new(c[0], c[1], c[2]));
                let texture = self.add_texture(Texture::normal_map(&format!("{name} (normal map)"), w, h, rgb));
                Some(NormalTexture { texture, strength: normal_strength })
            }
            _ => None,
        };
        let strength = finite(&owner, "emission_strength", emission_strength)?;
        self.inner.materials.push(Material {
            name,
            base_color: Vec3::from_array(bc),
            base_color_texture,
            metallic,
            roughness,
            transmission: finite(&owner, "transmission", transmission)?,
            ior: finite(&owner, "ior", ior)?,
            specular: finite(&owner, "specular", specular.unwrap_or(0.0))?,
            emission: Vec3::from_array(em) * strength,
            alpha: finite(&owner, "alpha", alpha)?,
            alpha_texture,
            alpha_mode,
            metallic_texture,
            roughness_texture,
            normal_texture,
        });
        Ok(index)
    }

    /// Adds a mesh object. `positions` (N, 3), `indices` (M, 3), `normals` (N, 3), `uv` and
    /// `lightmap_uv` (N, 2), `material_indices` (M,). Without `lightmap_uv` the mesh is
    /// unwrapped with xatlas at bake time. `colors` (N, 3) linear RGB per vertex multiply the
    /// base colour (a colour attribute, glTF COLOR_0).
    #[pyo3(signature = (name, positions, indices, normals=None, uv=None, lightmap_uv=None, material_indices=None, resolution=None, bake=true, lightmap_scale=1.0, polygons=None, colors=None))]
    #[allow(clippy::too_many_arguments)]
    fn add_mesh(
        &mut self,
        name: String,
        positions: &Bound<'_, PyAny>,
        indices: &Bound<'_, PyAny>,
        normals: Option<&Bound<'_, PyAny>>,
        uv: Option<&Bound<'_, PyAny>>,
        lightmap_uv: Option<&Bound<'_, PyAny>>,
        material_indices: Option<&Bound<'_, PyAny>>,
        resolution: Option<i64>,
        bake: bool,
        lightmap_scale: f64,
        polygons: Option<&Bound<'_, PyAny>>,
        colors: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<()> {
        let owner = format!("mesh '{name}'");
        if self.names.contains(&name) {
            return Err(PyValueError::new_err(format!("{owner}: a mesh of this name was already added")));
        }
        // None: from the texel density (the engine's 0).
        if resolution.is_some_and(|r| !(1..=photonbake::scene::MAX_RESOLUTION as i64).contains(&r)) {
            let resolution = resolution.unwrap();
            return Err(PyValueError::new_err(format!("{owner}: resolution {resolution} is outside 1..={} (None: from the texel density)", photonbake::scene::MAX_RESOLUTION)));
        }
        let resolution = resolution.unwrap_or(0);
        let lightmap_scale = finite(&owner, "lightmap_scale", lightmap_scale)?;
        if !(lightmap_scale > 0.0) {
            return Err(PyValueError::new_err(format!("{owner}: lightmap_scale must be > 0, got {lightmap_scale}")));
        }
        let positions = vec3s(&owner, "positions", positions)?;
        let idx = index_rows(&owner, "indices", indices, 3)?;
        let n = positions.len();
        if let Some(i) = idx.iter().position(|&v| v as usize >= n) {
            return Err(PyValueError::new_err(format!("{owner}: indices row {} refers to vertex {} but there are {n} positions", i / 3, idx[i])));
        }
        let tri: Vec<[u32; 3]> = idx.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect();
        fn opt<'a, 'py>(o: Option<&'a Bound<'py, PyAny>>) -> Option<&'a Bound<'py, PyAny>> {
            o.filter(|x| !x.is_none())
        }
        let normals = opt(normals).map(|a| vec3s(&owner, "normals", a)).transpose()?;
        let uv = opt(uv).map(|a| uvs(&owner, "uv", a)).transpose()?;
        let lightmap_uv = opt(lightmap_uv).map(|a| uvs(&owner, "lightmap_uv", a)).transpose()?;
        // Linear RGB per vertex, multiplying the base colour.
        let colors = opt(colors).map(|a| vec3s(&owner, "colors", a)).transpose()?;
        for (what, len) in [("normals", normals.as_ref().map(Vec::len)), ("uv", uv.as_ref().map(Vec::len)), ("lightmap_uv", lightmap_uv.as_ref().map(Vec::len)), ("colors", colors.as_ref().map(Vec::len))] {
            if let Some(l) = len {
                if l != n {
                    return Err(PyValueError::new_err(format!("{owner}: {what} has {l} rows for {n} positions")));
                }
            }
        }
        let materials = match opt(material_indices) {
            Some(m) => {
                let v = index_rows(&owner, "material_indices", m, 1)?;
                if v.len() != tri.len() {
                    return Err(PyValueError::new_err(format!("{owner}: material_indices has {} entries for {} triangles", v.len(), tri.len())));
                }
                v
            }
            None => {
                if self.inner.materials.is_empty() {
                    self.inner.materials.push(Material::default());
                }
                vec![0; tri.len()]
            }
        };
        if let Some(i) = materials.iter().position(|&m| m as usize >= self.inner.materials.len()) {
            return Err(PyValueError::new_err(format!("{owner}: material_indices entry {i} is {} but {} material(s) exist", materials[i], self.inner.materials.len())));
        }
        let polygons = match opt(polygons) {
            Some(p) => {
                let v = index_rows(&owner, "polygons", p, 1)?;
                if v.len() != tri.len() {
                    return Err(PyValueError::new_err(format!("{owner}: polygons has {} entries for {} triangles", v.len(), tri.len())));
                }
                Some(v)
            }
            None => None,
        };
        self.names.insert(name.clone());
        self.inner.meshes.push(Mesh {
            name,
            positions,
            normals,
            uvs: uv,
            lightmap_uvs: lightmap_uv,
            colors,
            indices: tri,
            material_indices: materials,
            polygons,
            resolution: resolution as u32,
            lightmap_scale,
            bake,
            source: None,
            dropped_triangles: Vec::new(),
        });
        Ok(())
    }

    /// A point light of `power` W; `radius` > 0 gives soft shadows.
    #[pyo3(signature = (position, power, color=None, radius=0.0, name=None))]
    fn add_point_light(&mut self, position: &Bound<'_, PyAny>, power: f64, color: Option<&Bound<'_, PyAny>>, radius: f64, name: Option<String>) -> PyResult<()> {
        let name = name.unwrap_or_else(|| format!("light_{}", self.inner.lights.len()));
        let owner = format!("light '{name}'");
        let kind = LightKind::Point { position: Vec3::from_array(floats::<3>(&owner, "position", position)?), radius: finite(&owner, "radius", radius)? };
        self.push_light(name, kind, color, power)
    }

    /// A spot light: `spot_size` is the full cone angle in radians, `spot_blend` in [0, 1].
    #[pyo3(signature = (position, direction, power, spot_size, spot_blend=0.15, color=None, radius=0.0, name=None))]
    #[allow(clippy::too_many_arguments)]
    fn add_spot_light(&mut self, position: &Bound<'_, PyAny>, direction: &Bound<'_, PyAny>, power: f64, spot_size: f64, spot_blend: f64, color: Option<&Bound<'_, PyAny>>, radius: f64, name: Option<String>) -> PyResult<()> {
        let name = name.unwrap_or_else(|| format!("light_{}", self.inner.lights.len()));
        let owner = format!("light '{name}'");
        let kind = LightKind::Spot {
            position: Vec3::from_array(floats::<3>(&owner, "position", position)?),
            direction: Vec3::from_array(floats::<3>(&owner, "direction", direction)?),
            spot_size: finite(&owner, "spot_size", spot_size)?,
            spot_blend: finite(&owner, "spot_blend", spot_blend)?,
            radius: finite(&owner, "radius", radius)?,
        };
        self.push_light(name, kind, color, power)
    }

    /// A sun: `direction` is where the light travels, `strength` W/m², `angle` the angular
    /// diameter in radians.
    #[pyo3(signature = (direction, strength, color=None, angle=0.0, name=None))]
    fn add_sun_light(&mut self, direction: &Bound<'_, PyAny>, strength: f64, color: Option<&Bound<'_, PyAny>>, angle: f64, name: Option<String>) -> PyResult<()> {
        let name = name.unwrap_or_else(|| format!("light_{}", self.inner.lights.len()));
        let owner = format!("light '{name}'");
        let kind = LightKind::Sun { direction: Vec3::from_array(floats::<3>(&owner, "direction", direction)?), angle: finite(&owner, "angle", angle)? };
        self.push_light(name, kind, color, strength)
    }

    /// An area light with Blender's `matrix_world` (4×4, emitting along its local −Z), `shape`
    /// one of SQUARE, RECTANGLE, DISK, ELLIPSE, sizes in local units (diameters for round ones).
    #[pyo3(signature = (matrix, shape, size_x, size_y, power, color=None, name=None))]
    #[allow(clippy::too_many_arguments)]
    fn add_area_light(&mut self, matrix: &Bound<'_, PyAny>, shape: &str, size_x: f64, size_y: f64, power: f64, color: Option<&Bound<'_, PyAny>>, name: Option<String>) -> PyResult<()> {
        let name = name.unwrap_or_else(|| format!("light_{}", self.inner.lights.len()));
        let owner = format!("light '{name}'");
        let np = matrix.py().import("numpy")?;
        let flat = np.call_method1("asarray", (matrix,))?.call_method1("reshape", (-1, 4)).map_err(|_| PyValueError::new_err(format!("{owner}: matrix must be 4×4")))?;
        let m = float_rows(&owner, "matrix", &flat, 4)?;
        if m.len() != 16 {
            return Err(PyValueError::new_err(format!("{owner}: matrix must be 4×4")));
        }
        // Row-major rows → columns.
        let col = |c: usize| Vec4::new(m[c], m[4 + c], m[8 + c], m[12 + c]);
        let mat = Mat4::from_cols(col(0), col(1), col(2), col(3));
        let shape = AreaShape::parse(shape).ok_or_else(|| PyValueError::new_err(format!("{owner}: shape must be SQUARE, RECTANGLE, DISK or ELLIPSE, got '{shape}'")))?;
        let ax = mat.x_axis.truncate();
        let ay = mat.y_axis.truncate();
        let (sx, sy) = (finite(&owner, "size_x", size_x)?, finite(&owner, "size_y", size_y)?);
        let kind = LightKind::Area {
            position: mat.w_axis.truncate(),
            axis_x: ax.normalize_or_zero(),
            axis_y: ay.normalize_or_zero(),
            shape,
            size_x: sx * ax.length(),
            size_y: if matches!(shape, AreaShape::Square | AreaShape::Disk) { sx * ay.length() } else { sy * ay.length() },
        };
        self.push_light(name, kind, color, power)
    }

    /// The environment: radiance `color × strength`, times `image` when given, an (H, W, 3|4)
    /// equirectangular array of linear radiance, row 0 at the top (the zenith), mapped as
    /// Blender's Environment Texture maps it.
    #[pyo3(signature = (color, strength, image=None))]
    fn set_world(&mut self, color: &Bound<'_, PyAny>, strength: f64, image: Option<&Bound<'_, PyAny>>) -> PyResult<()> {
        let c = floats::<3>("world", "color", color)?;
        let s = finite("world", "strength", strength)?;
        let image = match image {
            Some(i) if !i.is_none() => {
                let (width, height, channels, px) = image_rows("world", "image", i, &[3, 4])?;
                let texels: Vec<Vec3> = px.chunks_exact(channels).map(|c| Vec3::new(c[0], c[1], c[2])).collect();
                if texels.iter().any(|t| t.min_element() < 0.0) {
                    return Err(PyValueError::new_err("world: image radiance must be >= 0"));
                }
                Some(std::sync::Arc::new(EnvironmentImage { width, height, texels }))
            }
            _ => None,
        };
        self.inner.world = Some(World { color: Vec3::from_array(c) * s, image, y_up: false });
        Ok(())
    }

    #[getter]
    fn mesh_count(&self) -> usize {
        self.inner.meshes.len()
    }

    fn __repr__(&self) -> String {
        format!("photonbake.Scene({} meshes, {} materials, {} lights)", self.inner.meshes.len(), self.inner.materials.len(), self.inner.lights.len())
    }
}

impl Scene {
    /// Adds `texture` and returns its index, or the index of an equal texture added before:
    /// materials that share an image (Blender's often do, Sponza's 103 share 69) pass the same
    /// pixels, and the engine keeps one copy of them instead of one per material.
    fn add_texture(&mut self, texture: Texture) -> usize {
        let bits = |v: Vec3| v.to_array().map(f32::to_bits);
        let same = |a: &Texture, b: &Texture| {
            a.width == b.width
                && a.height == b.height
                && a.texels.len() == b.texels.len()
                && a.texels.iter().zip(&b.texels).all(|(x, y)| bits(*x) == bits(*y))
                && match (&a.alpha, &b.alpha) {
                    (Some(x), Some(y)) => x.len() == y.len() && x.iter().zip(y).all(|(p, q)| p.to_bits() == q.to_bits()),
                    (None, None) => true,
                    _ => false,
                }
        };
        let key = content_hash(&texture);
        let candidates = self.textures_by_content.entry(key).or_default();
        if let Some(&i) = candidates.iter().find(|&&i| same(&self.inner.textures[i], &texture)) {
            return i;
        }
        candidates.push(self.inner.textures.len());
        self.inner.textures.push(texture);
        self.inner.textures.len() - 1
    }

    fn push_light(&mut self, name: String, kind: LightKind, color: Option<&Bound<'_, PyAny>>, power: f64) -> PyResult<()> {
        let owner = format!("light '{name}'");
        let color = Vec3::from_array(floats_or::<3>(&owner, "color", color, [1.0; 3])?);
        let power = finite(&owner, "power", power)?;
        self.inner.lights.push(Light { name, kind, color, power });
        Ok(())
    }
}

/// A 64-bit hash of a texture's size and of about 4096 of its texels, evenly spread: cheap
/// next to reading the pixels, and textures with equal hashes are compared in full.
fn content_hash(t: &Texture) -> u64 {
    const K: u64 = 0x9E37_79B9_7F4A_7C15;
    let mix = |h: u64, x: u32| (h ^ x as u64).wrapping_mul(K).rotate_left(29);
    let mut h = mix(mix(mix(0, t.width), t.height), t.alpha.is_some() as u32);
    let step = (t.texels.len().max(t.alpha.as_ref().map_or(0, Vec::len)) / 4096).max(1);
    for v in t.texels.iter().step_by(step) {
        h = v.to_array().iter().fold(h, |h, c| mix(h, c.to_bits()));
    }
    t.alpha.iter().flat_map(|a| a.iter().step_by(step)).fold(h, |h, a| mix(h, a.to_bits()))
}

/// What `bake()` returns: per object name, `(H, W, 3)` float32 images (row 0 at the top).
#[pyclass(module = "photonbake")]
struct BakeResult {
    #[pyo3(get)]
    lightmaps: Py<PyDict>,
    #[pyo3(get)]
    caustic_maps: Py<PyDict>,
    /// `(M, 3, 2)` float32 per triangle corner, Blender convention, for objects whose lightmap
    /// UVs the bake made (xatlas) or moved (onto an atlas page).
    #[pyo3(get)]
    lightmap_uvs: Py<PyDict>,
    /// Object name → the name of its image in `lightmaps` (itself, or its atlas page).
    #[pyo3(get)]
    image_of: Py<PyDict>,
    #[pyo3(get)]
    report: Py<PyDict>,
}

#[pymethods]
impl BakeResult {
    fn __repr__(&self, py: Python<'_>) -> String {
        format!("photonbake.BakeResult({} lightmaps, {} caustic maps)", self.lightmaps.bind(py).len(), self.caustic_maps.bind(py).len())
    }
}

/// Progress sink that calls a Python callable `(phase, fraction) -> bool | None`.
struct PyProgress {
    callback: Py<PyAny>,
    error: Mutex<Option<PyErr>>,
}

impl ProgressSink for PyProgress {
    fn report(&self, phase: &str, fraction: f32) -> bool {
        Python::attach(|py| match self.callback.call1(py, (phase, fraction)) {
            Ok(r) => !(r.bind(py).is_instance_of::<pyo3::types::PyBool>() && !r.bind(py).is_truthy().unwrap_or(true)),
            Err(e) => {
                *self.error.lock().unwrap() = Some(e);
                false
            }
        })
    }
}

fn image<'py>(py: Python<'py>, px: &[Vec3], res: u32) -> PyResult<Bound<'py, PyArray<f32, numpy::Ix3>>> {
    let flat: Vec<f32> = px.iter().flat_map(|v| v.to_array()).collect();
    let r = res as usize;
    PyArray::from_vec(py, flat).reshape([r, r, 3])
}

/// Bakes `scene`. `preset`: draft, preview, production or ultra; keyword overrides set any
/// parameter (`photons=…`, `max_dist=…`); `threads` limits the worker threads; `progress` is
/// called as `progress(phase, fraction)` and may return False to cancel.
#[pyfunction]
#[pyo3(signature = (scene, preset="production", progress=None, threads=None, **overrides))]
fn bake(py: Python<'_>, scene: &Scene, preset: &str, progress: Option<Py<PyAny>>, threads: Option<usize>, overrides: Option<&Bound<'_, PyDict>>) -> PyResult<BakeResult> {
    let mut settings = BakeSettings::preset(preset).map_err(to_py)?;
    let mut keys = Vec::new();
    for (k, v) in overrides.into_iter().flat_map(|o| o.iter()) {
        let key: String = k.extract()?;
        set_from_python(&mut settings, &key, &v)?;
        keys.push(key);
    }
    settings.validate().map_err(to_py)?;
    let mut engine_scene = scene.inner.clone();
    let sink = progress.map(|callback| PyProgress { callback, error: Mutex::new(None) });
    let outcome = py.detach(|| {
        let progress = Progress::new(sink.as_ref().map(|s| s as &dyn ProgressSink));
        run_in_pool(threads, || photonbake::bake(&mut engine_scene, &settings, &progress))
    });
    if let Some(s) = &sink {
        if let Some(e) = s.error.lock().unwrap().take() {
            return Err(e);
        }
    }
    let mut result = outcome.map_err(to_py)?;
    result.report.add_warnings(settings.unused(&keys), false);
    let lightmaps = PyDict::new(py);
    let caustic_maps = PyDict::new(py);
    let lightmap_uvs = PyDict::new(py);
    let image_of = PyDict::new(py);
    for m in &result.images {
        lightmaps.set_item(&m.name, image(py, &m.lightmap, m.resolution)?)?;
        if let Some(c) = &m.caustics {
            caustic_maps.set_item(&m.name, image(py, c, m.resolution)?)?;
        }
    }
    for o in &result.objects {
        image_of.set_item(&o.name, &result.images[o.image].name)?;
        if let Some(uv) = &o.written_uvs {
            // One row per triangle as given; those validation dropped get NaN (no place).
            let dropped = &engine_scene.meshes[o.object as usize].dropped_triangles;
            let rows = uv.len() + dropped.len();
            let mut kept = uv.iter();
            let mut flat: Vec<f32> = Vec::with_capacity(rows * 6);
            for t in 0..rows as u32 {
                match dropped.binary_search(&t) {
                    Ok(_) => flat.extend([f32::NAN; 6]),
                    Err(_) => flat.extend(kept.next().into_iter().flat_map(|t| t.iter().flat_map(|p| [p.x, 1.0 - p.y]))),
                }
            }
            lightmap_uvs.set_item(&o.name, PyArray::from_vec(py, flat).reshape([rows, 3, 2])?)?;
        }
    }
    let json = serde_json::to_string(&result.report).map_err(internal)?;
    let report = py.import("json")?.call_method1("loads", (json,))?.cast_into::<PyDict>().map_err(|_| internal("report is not a dict"))?;
    Ok(BakeResult { lightmaps: lightmaps.unbind(), caustic_maps: caustic_maps.unbind(), lightmap_uvs: lightmap_uvs.unbind(), image_of: image_of.unbind(), report: report.unbind() })
}

/// Writes an `(H, W, 3)` float image as an EXR (channels R, G, B, row 0 at the top), half
/// floats unless `float32` (values beyond the half range switch to 32-bit floats), through a
/// temporary file and a rename. Returns a warning, or None.
#[pyfunction]
#[pyo3(signature = (path, image, float32=false))]
fn write_exr(py: Python<'_>, path: std::path::PathBuf, image: &Bound<'_, PyAny>, float32: bool) -> PyResult<Option<String>> {
    let shape: Vec<usize> = image.getattr("shape").and_then(|s| s.extract()).map_err(|_| PyValueError::new_err(format!("{}: image must be an (H, W, 3) array", path.display())))?;
    if shape.len() != 3 || shape[2] != 3 || shape[0] == 0 || shape[1] == 0 {
        return Err(PyValueError::new_err(format!("{}: image must have shape (H, W, 3), got {shape:?}", path.display())));
    }
    let flat = image.call_method1("reshape", ((shape[0] * shape[1], 3),))?;
    let px = float_rows(&path.display().to_string(), "image", &flat, 3)?;
    let pixels: Vec<Vec3> = px.chunks_exact(3).map(|c| Vec3::new(c[0], c[1], c[2])).collect();
    py.detach(|| photonbake::output::exr_file::write_rgb(&path, shape[1], shape[0], &pixels, float32)).map_err(to_py)
}

/// Reads an RGB(A) EXR as an `(H, W, 3)` float32 array, row 0 at the top.
#[pyfunction]
fn read_exr<'py>(py: Python<'py>, path: std::path::PathBuf) -> PyResult<Bound<'py, PyArray<f32, numpy::Ix3>>> {
    let (w, h, px) = py.detach(|| photonbake::output::exr_file::read_rgb(&path)).map_err(to_py)?;
    let flat: Vec<f32> = px.iter().flat_map(|v| v.to_array()).collect();
    PyArray::from_vec(py, flat).reshape([h, w, 3])
}

/// Adds lightmaps to an exported glTF (e.g. Blender's own export) the way the CLI's
/// `--gltf` does: per node named in `lightmaps` (`name → (H, W, 3)` lightmap + caustics, row 0
/// at the top), a texture through `MOZ_lightmap` (mode "lightmap") or an unlit base colour of
/// albedo × lightmap (mode "unlit"), materials and meshes duplicated where shared. `texcoords`
/// gives, per node, which TEXCOORD_n holds its lightmap UVs (default 1). With `images`
/// (`name → (N, N, 3)`, e.g. atlas pages), a node's entry in `lightmaps` may instead name one
/// of them: nodes naming the same image share its texture. The file's punctual lights are
/// dropped (their light is in the lightmaps) unless `keep_lights`. `encoding` is how lightmap
/// textures hold their values: "auto" (sRGB where 8 bits hold a texture within 1 %, RGBM
/// where not), "srgb" or "rgbm". Writes `output` as .glb (through a temporary file) and returns
/// the report (per texture: intensity, encoding and the 8-bit quantisation error).
#[pyfunction]
#[pyo3(signature = (input, output, lightmaps, mode="lightmap", texcoords=None, images=None, keep_lights=false, encoding="auto"))]
fn gltf_add_lightmaps(
    py: Python<'_>,
    input: std::path::PathBuf,
    output: std::path::PathBuf,
    lightmaps: &Bound<'_, PyDict>,
    mode: &str,
    texcoords: Option<&Bound<'_, PyDict>>,
    images: Option<&Bound<'_, PyDict>>,
    keep_lights: bool,
    encoding: &str,
) -> PyResult<Py<PyAny>> {
    use photonbake::output::gltf_export::{attach, ExportOptions, GltfMode, LightmapTexture, LightmapUvs, NodeLightmap};
    let mode = GltfMode::parse(mode).ok_or_else(|| PyValueError::new_err(format!("mode must be 'lightmap' or 'unlit', got '{mode}'")))?;
    let encoding = photonbake::output::lightmap_encoding::LightmapEncoding::parse(encoding)
        .ok_or_else(|| PyValueError::new_err(format!("encoding must be 'auto', 'srgb' or 'rgbm', got '{encoding}'")))?;
    let options = ExportOptions { mode, keep_lights, encoding };
    let bytes = std::fs::read(&input).map_err(|e| pyo3::exceptions::PyOSError::new_err(format!("{}: {e}", input.display())))?;
    let src = input.display().to_string();
    let file = py.detach(|| photonbake::scene::gltf_file::open(&bytes, input.parent(), &src)).map_err(to_py)?;
    let texture = |owner: &str, name: &str, v: &Bound<'_, PyAny>| -> PyResult<LightmapTexture> {
        let shape: Vec<usize> = v.getattr("shape").and_then(|s| s.extract()).map_err(|_| PyValueError::new_err(format!("{owner}: must be an (N, N, 3) array")))?;
        if shape.len() != 3 || shape[2] != 3 || shape[0] != shape[1] || shape[0] == 0 {
            return Err(PyValueError::new_err(format!("{owner}: must have shape (N, N, 3), got {shape:?}")));
        }
        let flat = v.call_method1("reshape", ((shape[0] * shape[1], 3),))?;
        let px = float_rows(owner, "lightmap", &flat, 3)?;
        Ok(LightmapTexture { name: name.to_string(), resolution: shape[0] as u32, values: px.chunks_exact(3).map(|c| Vec3::new(c[0], c[1], c[2])).collect() })
    };
    // Shared images (atlas pages), by name; nodes name theirs.
    let mut textures = Vec::new();
    let mut by_name = std::collections::HashMap::new();
    for (k, v) in images.into_iter().flat_map(|d| d.iter()) {
        let name: String = k.extract()?;
        by_name.insert(name.clone(), textures.len());
        textures.push(texture(&format!("image '{name}'"), &name, &v)?);
    }
    let mut items = Vec::new();
    for (k, v) in lightmaps.iter() {
        let name: String = k.extract()?;
        let owner = format!("lightmap '{name}'");
        let node = file.document.nodes().find(|n| n.name() == Some(name.as_str()) && n.mesh().is_some()).map(|n| n.index());
        let Some(node) = node else {
            return Err(PyValueError::new_err(format!("{}: no node named '{name}' with a mesh", input.display())));
        };
        let index = match v.extract::<String>() {
            Ok(image) => *by_name.get(&image).ok_or_else(|| PyValueError::new_err(format!("{owner}: no image '{image}' in images")))?,
            Err(_) => {
                textures.push(texture(&owner, &name, &v)?);
                textures.len() - 1
            }
        };
        let texcoord = match texcoords.and_then(|t| t.get_item(&name).ok().flatten()) {
            Some(t) => t.extract::<u32>()?,
            None => 1,
        };
        items.push(NodeLightmap { node, name, texture: index, uvs: LightmapUvs::InFile(texcoord) });
    }
    let (glb, report) = py.detach(|| attach(&file, &textures, &items, options)).map_err(to_py)?;
    photonbake::output::write_atomic(&output, |tmp| std::fs::write(tmp, &glb).map_err(|e| photonbake::Error::io(tmp, e))).map_err(to_py)?;
    let json = serde_json::to_string(&report).map_err(internal)?;
    Ok(py.import("json")?.call_method1("loads", (json,))?.unbind())
}

/// File-safe, unique forms of object names, in order (the names the CLI's outputs use).
#[pyfunction]
fn safe_names(names: Vec<String>) -> Vec<String> {
    photonbake::output::names::safe_names(names.iter().map(String::as_str))
}

/// The preset names, fastest first.
#[pyfunction]
fn presets() -> Vec<&'static str> {
    photonbake::settings::PRESETS.to_vec()
}

/// One keyword override, typed: a bool, an int, a float or None (auto) crosses as that value; a
/// string is parsed as the CLI's `--set` parses it (for names, sizes such as "4G", and "auto").
fn set_from_python(settings: &mut BakeSettings, key: &str, v: &Bound<'_, PyAny>) -> PyResult<()> {
    use photonbake::settings::schema::Value;
    let value = if v.is_none() {
        Value::Auto
    } else if v.is_instance_of::<pyo3::types::PyBool>() {
        Value::Bool(v.is_truthy()?)
    } else if let Ok(text) = v.extract::<String>() {
        return settings.set_text(key, &text).map_err(to_py);
    } else if v.is_instance_of::<pyo3::types::PyInt>() || v.hasattr("__index__")? {
        match v.extract::<u64>() {
            Ok(n) => Value::Int(n),
            Err(_) => return Err(PyValueError::new_err(format!("{key}: expected a value >= 0, got {v}"))),
        }
    } else if let Ok(x) = v.extract::<f64>() {
        Value::Number(x)
    } else {
        return Err(PyValueError::new_err(format!("{key}: expected a number, bool, string or None, got {}", v.get_type().name()?)));
    };
    settings.set(key, value).map_err(to_py)
}

/// Every parameter: key, kind, bounds, label, group, unit, doc, choices and its value in each
/// preset (the table the add-on builds its properties from).
#[pyfunction]
fn parameters(py: Python<'_>) -> PyResult<Py<PyAny>> {
    let json = serde_json::to_string(&photonbake::settings::doc::json_table()).map_err(internal)?;
    Ok(py.import("json")?.call_method1("loads", (json,))?.unbind())
}

/// Every parameter of a preset, as a dict.
#[pyfunction]
#[pyo3(signature = (preset="production"))]
fn preset_settings(py: Python<'_>, preset: &str) -> PyResult<Py<PyAny>> {
    let s = BakeSettings::preset(preset).map_err(to_py)?;
    let json = serde_json::to_string(&s).map_err(internal)?;
    Ok(py.import("json")?.call_method1("loads", (json,))?.unbind())
}

/// The warnings with every group of more than three alike ones (same subject, same message but
/// for its figures) folded into one line, as the engine folds its own: for a caller that adds
/// warnings of its own (Blender's material conversion).
#[pyfunction]
fn fold_warnings(warnings: Vec<String>) -> Vec<String> {
    photonbake::warnings::fold(warnings)
}

#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Scene>()?;
    m.add_class::<BakeResult>()?;
    m.add_function(wrap_pyfunction!(bake, m)?)?;
    m.add_function(wrap_pyfunction!(presets, m)?)?;
    m.add_function(wrap_pyfunction!(preset_settings, m)?)?;
    m.add_function(wrap_pyfunction!(parameters, m)?)?;
    m.add_function(wrap_pyfunction!(write_exr, m)?)?;
    m.add_function(wrap_pyfunction!(read_exr, m)?)?;
    m.add_function(wrap_pyfunction!(safe_names, m)?)?;
    m.add_function(wrap_pyfunction!(fold_warnings, m)?)?;
    m.add_function(wrap_pyfunction!(gltf_add_lightmaps, m)?)?;
    m.add("Cancelled", m.py().get_type::<Cancelled>())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    let _ = PyTuple::empty(m.py());
    Ok(())
}
