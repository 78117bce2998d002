//! Estimators at texel sample points: exact direct light ([`direct`]), and indirect light
//! either from a photon density estimate or from the final gather ([`final_gather`]),
//! interpolated by the irradiance cache ([`cache`]).

pub mod direct;
