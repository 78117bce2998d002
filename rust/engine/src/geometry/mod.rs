//! Geometric primitives shared by every stage: rays, bounds, the watertight ray–triangle test,
//! orthonormal frames and the scale-free self-intersection offset.

mod bounds;
mod frame;
mod offset;
mod ray;
mod tangents;
mod triangle;

pub use bounds::Aabb;
pub use frame::Frame;
pub use offset::{offset_ray_origin, offset_scale};
pub use ray::Ray;
pub use tangents::{mikktspace, TangentFrame};
pub use triangle::{dominant_axis, intersect_triangle, intersect_triangle_kz, RayPrecomp, TriangleHit};
pub(crate) use triangle::hit_from_edge_functions;
