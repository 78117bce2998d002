//! Self-intersection offsets that hold at any scene scale.
//!
//! A hit point reconstructed from barycentric coordinates carries a rounding error of a few ulps
//! of the largest vertex coordinate of its triangle. Moving a new ray's origin off the surface
//! by a fixed multiple of that magnitude, along the geometric normal, clears the error whatever
//! the scene's size, and the scene is re-centred on import so that magnitudes track the scene's
//! extent rather than its absolute position (a room 10 km from the origin behaves like one at
//! the origin).

use glam::Vec3;

/// Offset per unit of the largest coordinate magnitude: 2^-18, i.e. 32 ulps of an f32.
pub const RELATIVE_OFFSET: f32 = 1.0 / 262_144.0;

/// Offset distance in metres for a surface whose vertices have coordinates up to `max_abs`.
#[inline]
pub fn offset_scale(max_abs: f32) -> f32 {
    // The floor keeps a triangle at the exact origin from getting a zero offset.
    max_abs * RELATIVE_OFFSET + f32::MIN_POSITIVE * 64.0
}

/// Moves `p` off its surface (geometric normal `ng`, offset distance `scale`) to the side that
/// `dir` leaves towards.
#[inline]
pub fn offset_ray_origin(p: Vec3, ng: Vec3, scale: f32, dir: Vec3) -> Vec3 {
    if ng.dot(dir) >= 0.0 {
        p + ng * scale
    } else {
        p - ng * scale
    }
}
