//! Tangent frames for normal maps. A tangent-space normal map holds normals relative to the
//! tangents its baker used; Blender and glTF both use MikkTSpace (Mikkelsen 2008), which gives
//! the same tangents for the same triangles, UVs and normals in any tool. So the map turns the
//! normals here as it does in Cycles.

use glam::{Vec2, Vec3, Vec4};

/// A triangle soup as MikkTSpace reads it, and the tangents it writes.
struct Corners<'a> {
    positions: &'a [[Vec3; 3]],
    normals: &'a [[Vec3; 3]],
    uvs: &'a [[Vec2; 3]],
    tangents: Vec<[Vec4; 3]>,
}

impl bevy_mikktspace::Geometry for Corners<'_> {
    fn num_faces(&self) -> usize {
        self.positions.len()
    }

    fn num_vertices_of_face(&self, _face: usize) -> usize {
        3
    }

    fn position(&self, face: usize, vert: usize) -> [f32; 3] {
        self.positions[face][vert].to_array()
    }

    fn normal(&self, face: usize, vert: usize) -> [f32; 3] {
        self.normals[face][vert].to_array()
    }

    fn tex_coord(&self, face: usize, vert: usize) -> [f32; 2] {
        // Blender's convention (v up): the bitangent then points up the image, the +Y (green)
        // of an OpenGL-style map, and its sign is the one Blender and glTF store.
        let uv = self.uvs[face][vert];
        [uv.x, 1.0 - uv.y]
    }

    fn set_tangent(&mut self, tangent_space: Option<bevy_mikktspace::TangentSpace>, face: usize, vert: usize) {
        if let Some(t) = tangent_space {
            self.tangents[face][vert] = Vec4::from_array(t.tangent_encoded());
        }
    }
}

/// Each triangle corner's MikkTSpace tangent (xyz, unit) and bitangent sign (w: the bitangent,
/// which points up the image, is `w · n × t`), for triangles given by their corners'
/// positions, unit normals and texture coordinates (image convention, v = 0 at the top).
/// Corners MikkTSpace finds no tangent for (no triangle around them has UV area) are zero.
pub fn mikktspace(positions: &[[Vec3; 3]], normals: &[[Vec3; 3]], uvs: &[[Vec2; 3]]) -> Vec<[Vec4; 3]> {
    let mut corners = Corners { positions, normals, uvs, tangents: vec![[Vec4::ZERO; 3]; positions.len()] };
    // It fails only for an empty mesh, which has no corners to fill.
    let _ = bevy_mikktspace::generate_tangents(&mut corners);
    corners.tangents
}

/// An orthonormal frame at a point of a normal-mapped surface: the map's x, y and z there.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TangentFrame {
    pub tangent: Vec3,
    pub bitangent: Vec3,
    pub normal: Vec3,
}

impl TangentFrame {
    /// The frame at barycentrics `b` of a triangle with corner tangents `corners` (as
    /// [`mikktspace`] gives them), around the unit shading normal `n` there: the interpolated
    /// tangent made orthogonal to `n`. `None` where the tangents vanish or lie along `n`.
    pub fn at(corners: &[Vec4; 3], b: Vec3, n: Vec3) -> Option<TangentFrame> {
        let t = corners[0] * b.x + corners[1] * b.y + corners[2] * b.z;
        let tangent = (t.truncate() - n * n.dot(t.truncate())).try_normalize()?;
        let sign = if t.w < 0.0 { -1.0 } else { 1.0 };
        Some(TangentFrame { tangent, bitangent: n.cross(tangent) * sign, normal: n })
    }

    /// A tangent-space vector in world space.
    pub fn to_world(&self, v: Vec3) -> Vec3 {
        self.tangent * v.x + self.bitangent * v.y + self.normal * v.z
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A unit quad in the xz-plane facing +y whose image runs +x to the right and −z up the
    /// image: tangents along +x and bitangents along −z, from either winding of its UVs'
    /// rows; a mirrored copy (u running −x) flips the tangent and the sign.
    #[test]
    fn tangents_follow_the_image_right_and_up() {
        let p = [Vec3::new(0.0, 0.0, 0.0), Vec3::new(1.0, 0.0, 0.0), Vec3::new(1.0, 0.0, -1.0), Vec3::new(0.0, 0.0, -1.0)];
        // Image convention: v = 0 at the top, so the corner at z = −1 has v = 0.
        let uv = [Vec2::new(0.0, 1.0), Vec2::new(1.0, 1.0), Vec2::new(1.0, 0.0), Vec2::new(0.0, 0.0)];
        let tris = [[0usize, 1, 2], [0, 2, 3]];
        let positions: Vec<[Vec3; 3]> = tris.iter().map(|t| t.map(|i| p[i])).collect();
        let normals = vec![[Vec3::Y; 3]; 2];
        let uvs: Vec<[Vec2; 3]> = tris.iter().map(|t| t.map(|i| uv[i])).collect();
        let t = mikktspace(&positions, &normals, &uvs);
        for corner in t.iter().flatten() {
            assert!((corner.truncate() - Vec3::X).length() < 1e-5, "{corner}");
            let frame = TangentFrame::at(&[*corner; 3], Vec3::splat(1.0 / 3.0), Vec3::Y).unwrap();
            assert!((frame.bitangent - Vec3::NEG_Z).length() < 1e-5, "{frame:?}");
        }
        let mirrored: Vec<[Vec2; 3]> = uvs.iter().map(|t| t.map(|q| Vec2::new(1.0 - q.x, q.y))).collect();
        for corner in mikktspace(&positions, &normals, &mirrored).iter().flatten() {
            assert!((corner.truncate() + Vec3::X).length() < 1e-5, "{corner}");
            let frame = TangentFrame::at(&[*corner; 3], Vec3::splat(1.0 / 3.0), Vec3::Y).unwrap();
            assert!((frame.bitangent - Vec3::NEG_Z).length() < 1e-5, "the image's up stays −z: {frame:?}");
        }
        // No UV area: no tangent, no frame.
        let flat = vec![[Vec2::ZERO; 3]; 2];
        let none = mikktspace(&positions, &normals, &flat);
        assert!(none.iter().flatten().all(|c| TangentFrame::at(&[*c; 3], Vec3::splat(1.0 / 3.0), Vec3::Y).is_none()), "{none:?}");
    }
}
