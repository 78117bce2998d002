//! Estimators at texel sample points: exact direct light ([`direct`]), and indirect light
//! either from a photon density estimate ([`photon_density`]) or from the final gather ([`final_gather`]) reading
//! precomputed irradiance ([`irradiance_points`]) and a shadow ray at each hit ([`hit_light`]), interpolated by the irradiance cache
//! ([`cache`]) over texels visited coarse to fine ([`schedule`]).

pub mod cache;
pub mod direct;
pub mod final_gather;
pub mod hit_light;
pub mod irradiance_points;
pub mod photon_density;
pub mod record;
pub mod schedule;

pub use schedule::PassStats;
