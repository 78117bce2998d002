//! Scene validation: every problem that would make a bake wrong or crash is an error naming the
//! object; what can be repaired (degenerate triangles) is repaired with a warning.

use super::{AlphaMode, Light, LightKind, Material, Mesh, Scene};
use crate::error::{Error, Result};
use glam::Vec3;

/// Largest lightmap side accepted (texels).
pub const MAX_RESOLUTION: u32 = 16384;

/// What validation repaired or wants the user to know.
#[derive(Clone, Debug, Default)]
pub struct ValidationReport {
    pub warnings: Vec<String>,
    pub dropped_triangles: usize,
}

fn finite3(v: Vec3) -> bool {
    v.is_finite()
}

impl Scene {
    /// Checks the scene and drops degenerate triangles. Errors name the object and the problem.
    pub fn validate(&mut self) -> Result<ValidationReport> {
        let mut report = ValidationReport::default();
        let src = if self.source.is_empty() { "scene".to_string() } else { self.source.clone() };
        if self.meshes.is_empty() {
            return Err(Error::Scene(format!("{src}: the scene has no meshes, so there is nothing to bake")));
        }
        for (i, m) in self.materials.iter().enumerate() {
            check_material(i, m, self.textures.len())?;
        }
        let materials = self.materials.len();
        for (i, m) in self.meshes.iter_mut().enumerate() {
            if m.name.is_empty() {
                m.name = format!("mesh_{i}");
            }
            check_mesh(m, materials)?;
            drop_degenerate(m, &mut report);
        }
        for l in &self.lights {
            check_light(l)?;
        }
        if let Some(w) = &self.world {
            if !finite3(w.color) || w.color.min_element() < 0.0 {
                return Err(Error::Scene(format!("{src}: world colour must be finite and >= 0, got {:?}", w.color)));
            }
            if let Some(img) = &w.image {
                if img.width == 0 || img.height == 0 || img.texels.len() != (img.width as usize) * (img.height as usize) {
                    return Err(Error::Scene(format!("{src}: the world image has {} texels for {}×{}", img.texels.len(), img.width, img.height)));
                }
                if let Some(i) = img.texels.iter().position(|t| !finite3(*t) || t.min_element() < 0.0) {
                    return Err(Error::Scene(format!("{src}: the world image's texel {i} is {:?}: radiance must be finite and >= 0", img.texels[i])));
                }
            }
        }
        let emissive = self.materials.iter().any(|m| m.emission.max_element() > 0.0);
        let lit = self.lights.iter().any(|l| l.power > 0.0 && l.color.max_element() > 0.0)
            || emissive
            || self.world.as_ref().is_some_and(|w| w.peak() > 0.0);
        if !lit {
            report.warnings.push(format!("{src}: the scene has no lights; every lightmap will be black"));
        }
        Ok(report)
    }
}

/// Finite, non-negative values and a texture that exists.
fn check_material(i: usize, m: &Material, textures: usize) -> Result<()> {
    let name = if m.name.is_empty() { format!("#{i}") } else { m.name.clone() };
    let cutoff = match m.alpha_mode {
        AlphaMode::Mask { cutoff } => cutoff,
        _ => 0.5,
    };
    let values = [m.metallic, m.roughness, m.transmission, m.ior, m.specular, m.alpha, cutoff];
    if !finite3(m.base_color) || !finite3(m.emission) || values.iter().any(|v| !v.is_finite()) {
        return Err(Error::Scene(format!("material '{name}': a parameter is NaN or infinite")));
    }
    if m.base_color.min_element() < 0.0 || m.emission.min_element() < 0.0 {
        return Err(Error::Scene(format!("material '{name}': negative colour or emission")));
    }
    if m.ior <= 0.0 {
        return Err(Error::Scene(format!("material '{name}': IOR must be > 0, got {}", m.ior)));
    }
    if !(0.0..=1.0).contains(&m.alpha) || !(0.0..=1.0).contains(&cutoff) {
        return Err(Error::Scene(format!("material '{name}': alpha {} and alpha cutoff {cutoff} must lie in [0, 1]", m.alpha)));
    }
    for t in [m.base_color_texture, m.alpha_texture, m.normal_texture.map(|n| n.texture)].into_iter().flatten() {
        if t >= textures {
            return Err(Error::Scene(format!("material '{name}': texture index {t} out of range")));
        }
    }
    if let Some(n) = m.normal_texture.filter(|n| !(n.strength.is_finite() && n.strength >= 0.0)) {
        return Err(Error::Scene(format!("material '{name}': normal map strength must be finite and ≥ 0, got {}", n.strength)));
    }
    Ok(())
}

/// Attribute counts, finite values, indices and materials in range, a valid resolution.
fn check_mesh(m: &Mesh, materials: usize) -> Result<()> {
    let name = &m.name;
    let n = m.positions.len();
    if let Some(v) = m.positions.iter().position(|p| !p.is_finite()) {
        return Err(Error::Scene(format!("mesh '{name}': vertex {v} has a non-finite position {:?}", m.positions[v])));
    }
    for (what, len) in [
        ("normals", m.normals.as_ref().map(|v| v.len())),
        ("uvs", m.uvs.as_ref().map(|v| v.len())),
        ("lightmap_uvs", m.lightmap_uvs.as_ref().map(|v| v.len())),
        ("colors", m.colors.as_ref().map(|v| v.len())),
    ] {
        if let Some(len) = len {
            if len != n {
                return Err(Error::Scene(format!("mesh '{name}': {len} {what} for {n} vertices")));
            }
        }
    }
    if let Some(normals) = &m.normals {
        if let Some(v) = normals.iter().position(|p| !p.is_finite()) {
            return Err(Error::Scene(format!("mesh '{name}': normal {v} is not finite")));
        }
    }
    if let Some(colors) = &m.colors {
        if let Some(v) = colors.iter().position(|c| !c.is_finite() || c.min_element() < 0.0) {
            return Err(Error::Scene(format!("mesh '{name}': the colour of vertex {v} is {:?}; it must be finite and >= 0", colors[v])));
        }
    }
    for (what, uvs) in [("uv", &m.uvs), ("lightmap uv", &m.lightmap_uvs)] {
        if let Some(uvs) = uvs {
            if let Some(v) = uvs.iter().position(|p| !p.is_finite()) {
                return Err(Error::Scene(format!("mesh '{name}': {what} of vertex {v} is not finite")));
            }
        }
    }
    if let Some(t) = m.indices.iter().position(|t| t.iter().any(|&i| i as usize >= n)) {
        return Err(Error::Scene(format!(
            "mesh '{name}': triangle {t} has index {:?} but the mesh has {n} vertices",
            m.indices[t]
        )));
    }
    if m.material_indices.len() != m.indices.len() {
        return Err(Error::Scene(format!(
            "mesh '{name}': {} material indices for {} triangles",
            m.material_indices.len(),
            m.indices.len()
        )));
    }
    if let Some(t) = m.material_indices.iter().position(|&k| k as usize >= materials) {
        return Err(Error::Scene(format!(
            "mesh '{name}': triangle {t} uses material {} but the scene has {}",
            m.material_indices[t],
            materials
        )));
    }
    if m.resolution > MAX_RESOLUTION {
        return Err(Error::Scene(format!(
            "mesh '{name}': lightmap resolution {} is outside 0..={MAX_RESOLUTION} (0: from the texel density)",
            m.resolution
        )));
    }
    if !(m.lightmap_scale.is_finite() && m.lightmap_scale > 0.0) {
        return Err(Error::Scene(format!("mesh '{name}': lightmap scale must be a number > 0, got {}", m.lightmap_scale)));
    }
    if let Some(p) = &m.polygons {
        if p.len() != m.indices.len() {
            return Err(Error::Scene(format!("mesh '{name}': {} polygon indices for {} triangles", p.len(), m.indices.len())));
        }
    }
    Ok(())
}

/// Drops triangles with repeated vertices, zero or non-finite area (with a warning); a mesh
/// left without triangles gets no lightmap.
fn drop_degenerate(m: &mut Mesh, report: &mut ValidationReport) {
    let name = m.name.clone();
    let before = m.indices.len();
    let pos = &m.positions;
    let keep: Vec<bool> = m
        .indices
        .iter()
        .map(|t| {
            let (a, b, c) = (pos[t[0] as usize], pos[t[1] as usize], pos[t[2] as usize]);
            let area2 = (b - a).cross(c - a).length();
            area2.is_finite() && area2 > 0.0
        })
        .collect();
    // Indices into the triangles as given, whatever an earlier validation dropped already.
    let given: Vec<u32> = (0u32..).filter(|t| m.dropped_triangles.binary_search(t).is_err()).take(before).collect();
    m.dropped_triangles.extend(given.iter().zip(&keep).filter(|(_, k)| !**k).map(|(t, _)| *t));
    m.dropped_triangles.sort_unstable();
    let mut k = keep.iter();
    m.indices.retain(|_| *k.next().unwrap());
    let mut k = keep.iter();
    m.material_indices.retain(|_| *k.next().unwrap());
    if let Some(p) = &mut m.polygons {
        let mut k = keep.iter();
        p.retain(|_| *k.next().unwrap());
    }
    if let Some(src) = &mut m.source {
        if src.triangle_origin.len() == keep.len() {
            let mut k = keep.iter();
            src.triangle_origin.retain(|_| *k.next().unwrap());
        }
    }
    let dropped = before - m.indices.len();
    if dropped > 0 {
        report.dropped_triangles += dropped;
        report.warnings.push(format!("mesh '{name}': dropped {dropped} degenerate triangle(s) of {before}"));
    }
    if m.indices.is_empty() {
        report.warnings.push(format!("mesh '{name}': no triangles left; it gets no lightmap"));
        m.bake = false;
    }
}

/// Finite, non-negative power and colour, and a valid shape for its kind.
fn check_light(l: &Light) -> Result<()> {
    let name = &l.name;
    if !l.power.is_finite() || l.power < 0.0 {
        return Err(Error::Scene(format!("light '{name}': power must be finite and >= 0, got {}", l.power)));
    }
    if !finite3(l.color) || l.color.min_element() < 0.0 {
        return Err(Error::Scene(format!("light '{name}': colour must be finite and >= 0, got {:?}", l.color)));
    }
    let bad_vec = |v: Vec3| !v.is_finite() || v.length_squared() == 0.0;
    match &l.kind {
        LightKind::Point { position, radius } => {
            if !position.is_finite() || !radius.is_finite() || *radius < 0.0 {
                return Err(Error::Scene(format!("light '{name}': position or radius is invalid")));
            }
        }
        LightKind::Spot { position, direction, spot_size, spot_blend, radius } => {
            if !position.is_finite() || bad_vec(*direction) || !radius.is_finite() || *radius < 0.0 {
                return Err(Error::Scene(format!("light '{name}': position, direction or radius is invalid")));
            }
            if !(*spot_size > 0.0 && *spot_size <= std::f32::consts::PI) {
                return Err(Error::Scene(format!("light '{name}': spot_size must be in (0, π], got {spot_size}")));
            }
            if !(0.0..=1.0).contains(spot_blend) {
                return Err(Error::Scene(format!("light '{name}': spot_blend must be in [0, 1], got {spot_blend}")));
            }
        }
        LightKind::Sun { direction, angle } => {
            if bad_vec(*direction) {
                return Err(Error::Scene(format!("light '{name}': direction is zero or not finite")));
            }
            if !(*angle >= 0.0 && *angle < std::f32::consts::PI) {
                return Err(Error::Scene(format!("light '{name}': sun angle must be in [0, π), got {angle}")));
            }
        }
        LightKind::Area { position, axis_x, axis_y, size_x, size_y, .. } => {
            if !position.is_finite() || bad_vec(*axis_x) || bad_vec(*axis_y) || bad_vec(axis_x.cross(*axis_y)) {
                return Err(Error::Scene(format!("light '{name}': position or axes are invalid")));
            }
            if !(size_x.is_finite() && *size_x > 0.0 && size_y.is_finite() && *size_y >= 0.0) {
                return Err(Error::Scene(format!("light '{name}': size must be > 0, got {size_x} x {size_y}")));
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::super::*;
    use glam::{Vec2, Vec3};

    fn quad() -> Scene {
        let mut s = Scene::new("test.glb");
        s.materials.push(Material::default());
        s.meshes.push(Mesh {
            name: "Floor".into(),
            positions: vec![Vec3::ZERO, Vec3::X, Vec3::new(1.0, 0.0, 1.0), Vec3::Z],
            lightmap_uvs: Some(vec![Vec2::ZERO, Vec2::X, Vec2::ONE, Vec2::Y]),
            indices: vec![[0, 1, 2], [0, 2, 3]],
            material_indices: vec![0, 0],
            resolution: 16,
            bake: true,
            ..Default::default()
        });
        s.lights.push(Light { name: "Lamp".into(), kind: LightKind::Point { position: Vec3::Y, radius: 0.0 }, color: Vec3::ONE, power: 10.0 });
        s
    }

    #[test]
    fn a_valid_scene_passes_without_warnings() {
        let r = quad().validate().unwrap();
        assert!(r.warnings.is_empty(), "{:?}", r.warnings);
    }

    #[test]
    fn errors_name_the_object_and_the_problem() {
        let mut s = quad();
        s.meshes[0].positions[2].x = f32::NAN;
        let e = s.validate().unwrap_err().to_string();
        assert!(e.contains("Floor") && e.contains("vertex 2") && e.contains("non-finite"), "{e}");

        let mut s = quad();
        s.meshes[0].indices[1] = [0, 2, 9];
        let e = s.validate().unwrap_err().to_string();
        assert!(e.contains("Floor") && e.contains("triangle 1") && e.contains("4 vertices"), "{e}");

        let mut s = quad();
        s.meshes[0].resolution = MAX_RESOLUTION + 1;
        assert!(s.validate().unwrap_err().to_string().contains("resolution 16385"));
        let mut s = quad();
        s.meshes[0].lightmap_scale = 0.0;
        assert!(s.validate().unwrap_err().to_string().contains("lightmap scale"));

        let mut s = quad();
        s.lights[0].power = -1.0;
        let e = s.validate().unwrap_err().to_string();
        assert!(e.contains("Lamp") && e.contains("power"), "{e}");

        let mut s = quad();
        s.materials[0].base_color.y = f32::INFINITY;
        assert!(s.validate().unwrap_err().to_string().contains("material 'default'"));

        let mut s = quad();
        s.meshes.clear();
        assert!(s.validate().unwrap_err().to_string().contains("no meshes"));
    }

    #[test]
    fn degenerate_triangles_are_dropped_with_a_warning() {
        let mut s = quad();
        s.meshes[0].indices.push([1, 1, 2]);
        s.meshes[0].positions.push(Vec3::new(2.0, 0.0, 0.0));
        s.meshes[0].lightmap_uvs.as_mut().unwrap().push(Vec2::ZERO);
        s.meshes[0].indices.push([0, 1, 4]); // collinear
        s.meshes[0].material_indices.extend([0, 0]);
        let r = s.validate().unwrap();
        assert_eq!(r.dropped_triangles, 2);
        assert_eq!(s.meshes[0].indices.len(), 2);
        assert!(r.warnings[0].contains("Floor") && r.warnings[0].contains("dropped 2"));
        // Which ones, as indices into the triangles given (Blender maps its results back with
        // them), also after a second validation drops one more.
        assert_eq!(s.meshes[0].dropped_triangles, [2, 3]);
        s.meshes[0].indices.insert(0, [3, 3, 0]);
        s.meshes[0].material_indices.push(0);
        s.meshes[0].dropped_triangles = vec![3, 4];
        s.validate().unwrap();
        assert_eq!(s.meshes[0].dropped_triangles, [0, 3, 4]);
    }

    #[test]
    fn no_lights_is_a_warning() {
        let mut s = quad();
        s.lights.clear();
        let r = s.validate().unwrap();
        assert!(r.warnings.iter().any(|w| w.contains("no lights")));
    }

    #[test]
    fn recentering_keeps_world_positions() {
        let mut s = quad();
        for p in &mut s.meshes[0].positions {
            *p += Vec3::splat(100.0);
        }
        s.recenter();
        assert!((s.origin - glam::DVec3::new(100.5, 100.0, 100.5)).length() < 1e-6);
        assert!((s.meshes[0].positions[0] - Vec3::new(-0.5, 0.0, -0.5)).length() < 1e-6);
    }
}
