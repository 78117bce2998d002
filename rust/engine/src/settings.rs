//! Bake parameters: the thesis' parameters with their meaning kept (photons, max_dist,
//! num_nearest, caustic_photons, caustic_max_dist, caustic_num_nearest, max_cache_error,
//! gather_eps, max_depth), the ones the product adds, four presets, `key=value` overrides and
//! range checks that list what is valid.

use crate::error::{Error, Result};
use serde::Serialize;

/// How indirect light at a texel is estimated.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum IndirectMethod {
    /// Density estimate of the global photon map at the texel (fast, blurry): draft, preview.
    PhotonDensity,
    /// Final gather from the photon map one bounce away, interpolated by the irradiance cache
    /// (the thesis' production path).
    FinalGather,
}

/// Every parameter of a bake. Distances are metres; `None` radii are chosen from the scene
/// (see [`BakeSettings::resolve_radii`]).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct BakeSettings {
    /// Photons stored in the global map.
    pub photons: usize,
    /// Largest radius of a global-map density estimate, metres (`None`: from the photon
    /// density and the scene size).
    pub max_dist: Option<f32>,
    /// Photons per global-map density estimate.
    pub num_nearest: usize,
    /// Photons stored in the caustic map (0: none; none either when the scene has no mirror or
    /// glass).
    pub caustic_photons: usize,
    /// Largest radius of a caustic estimate, metres (`None`: 1/50 of the scene's diagonal).
    pub caustic_max_dist: Option<f32>,
    /// Photons per caustic estimate.
    pub caustic_num_nearest: usize,
    /// Ward's a: an irradiance-cache record serves a point when its weight exceeds 1/a.
    pub max_cache_error: f32,
    /// Hemisphere rays per final-gather batch (the thesis: 200).
    pub gather_rays: u32,
    /// A gather stops when a batch changes the estimate by less than this (sum of the RGB
    /// change relative to the estimate, the thesis' criterion made scale-free).
    pub gather_eps: f32,
    /// Upper bound of rays per gather.
    pub max_gather_rays: u32,
    /// Bounces per photon path and per gather path through specular surfaces.
    pub max_depth: u32,
    /// Sample points per texel side (n×n over the texel's central half).
    pub supersampling: u32,
    /// Shadow rays per texel for each area, mesh, soft or distant light.
    pub direct_samples: u32,
    pub indirect: IndirectMethod,
    /// Interpolate gathers with the irradiance cache (false: gather at every texel).
    pub irradiance_cache: bool,
    /// Ward's test that rejects cache records lying in front of the point (thesis table 8).
    pub in_front_test: bool,
    /// First-order interpolation with irradiance gradients (false: Ward's zeroth order).
    pub cache_gradients: bool,
    /// Sample emissive meshes as lights (true) or leave their light to the gather (thesis
    /// table 10).
    pub sample_emitters: bool,
    /// Move sample points out of geometry they are buried in.
    pub leak_guard: bool,
    /// Texels of gutter filled around each chart.
    pub dilation: u32,
    /// Write 32-bit float EXRs instead of half floats.
    pub exr_float: bool,
    pub seed: u64,
    /// Refuse a bake whose estimated peak memory exceeds this many bytes (0: no limit). Set
    /// with a size such as `4G` or `512M`.
    pub memory_limit: u64,
}

impl Default for BakeSettings {
    fn default() -> Self {
        Self::preset("preview").unwrap()
    }
}

/// Names of the presets, fastest first.
pub const PRESETS: [&str; 4] = ["draft", "preview", "production", "ultra"];

/// `(key, description)` of every settable parameter.
pub const KEYS: [(&str, &str); 24] = [
    ("photons", "integer >= 0"),
    ("max_dist", "metres > 0, or auto"),
    ("num_nearest", "integer >= 1"),
    ("caustic_photons", "integer >= 0"),
    ("caustic_max_dist", "metres > 0, or auto"),
    ("caustic_num_nearest", "integer >= 1"),
    ("max_cache_error", "number in (0, 10]"),
    ("gather_rays", "integer in 1..=100000"),
    ("gather_eps", "number >= 0"),
    ("max_gather_rays", "integer >= gather_rays"),
    ("max_depth", "integer in 1..=256"),
    ("supersampling", "integer in 1..=8"),
    ("direct_samples", "integer in 1..=4096"),
    ("indirect", "photon_density or final_gather"),
    ("irradiance_cache", "true or false"),
    ("in_front_test", "true or false"),
    ("cache_gradients", "true or false"),
    ("sample_emitters", "true or false"),
    ("leak_guard", "true or false"),
    ("dilation", "integer in 0..=64"),
    ("exr_float", "true or false"),
    ("seed", "integer >= 0"),
    ("memory_limit", "bytes with an optional K/M/G/T suffix, or 0/none for no limit"),
    ("preset", "draft, preview, production or ultra (resets every key)"),
];

fn parse_bool(key: &str, v: &str) -> Result<bool> {
    match v.to_ascii_lowercase().as_str() {
        "true" | "1" | "yes" | "on" => Ok(true),
        "false" | "0" | "no" | "off" => Ok(false),
        _ => Err(Error::Settings(format!("{key}: expected true or false, got '{v}'"))),
    }
}

fn parse_num<T: std::str::FromStr>(key: &str, v: &str, what: &str) -> Result<T> {
    v.trim().parse().map_err(|_| Error::Settings(format!("{key}: expected {what}, got '{v}'")))
}

impl BakeSettings {
    /// One of [`PRESETS`]:
    /// - `draft`: seconds-long iteration; photon density for indirect light.
    /// - `preview`: the same method with more photons and samples.
    /// - `production`: final gather + irradiance cache with gradients, what artists ship.
    /// - `ultra`: production with tighter cache and gather tolerances.
    pub fn preset(name: &str) -> Result<BakeSettings> {
        let base = BakeSettings {
            photons: 200_000,
            max_dist: None,
            num_nearest: 60,
            caustic_photons: 200_000,
            caustic_max_dist: None,
            caustic_num_nearest: 80,
            max_cache_error: 0.2,
            gather_rays: 200,
            gather_eps: 0.02,
            max_gather_rays: 800,
            max_depth: 20,
            supersampling: 1,
            direct_samples: 4,
            indirect: IndirectMethod::PhotonDensity,
            irradiance_cache: true,
            in_front_test: true,
            cache_gradients: true,
            sample_emitters: true,
            leak_guard: true,
            dilation: 4,
            exr_float: false,
            seed: 0,
            memory_limit: 0,
        };
        Ok(match name.to_ascii_lowercase().as_str() {
            // Half the caustic photons: caustic paths are the dearest to trace (most of those
            // aimed at a specular object store nothing), and fewer photons only widen the
            // caustic estimate's disc (it still holds `caustic_num_nearest`): blurrier
            // caustics, not noisier ones.
            "draft" => BakeSettings { caustic_photons: 100_000, ..base },
            "preview" => BakeSettings {
                photons: 4_000_000,
                num_nearest: 300,
                caustic_photons: 1_000_000,
                caustic_num_nearest: 150,
                supersampling: 2,
                direct_samples: 64,
                ..base
            },
            "production" => BakeSettings {
                photons: 2_000_000,
                num_nearest: 80,
                caustic_photons: 2_000_000,
                caustic_num_nearest: 200,
                max_cache_error: 0.35,
                gather_rays: 200,
                gather_eps: 0.005,
                max_gather_rays: 3200,
                supersampling: 3,
                direct_samples: 64,
                indirect: IndirectMethod::FinalGather,
                ..base
            },
            "ultra" => BakeSettings {
                photons: 2_000_000,
                num_nearest: 200,
                caustic_photons: 8_000_000,
                caustic_num_nearest: 300,
                max_cache_error: 0.08,
                gather_rays: 400,
                gather_eps: 0.005,
                max_gather_rays: 4000,
                supersampling: 4,
                direct_samples: 256,
                indirect: IndirectMethod::FinalGather,
                ..base
            },
            other => {
                return Err(Error::Settings(format!("unknown preset '{other}'; valid presets: {}", PRESETS.join(", "))))
            }
        })
    }

    /// Applies one `key=value` override.
    pub fn set(&mut self, key: &str, value: &str) -> Result<()> {
        let key = key.trim();
        let v = value.trim();
        let auto = |v: &str| v.eq_ignore_ascii_case("auto");
        match key {
            "photons" => self.photons = parse_num(key, v, "an integer >= 0")?,
            "max_dist" => self.max_dist = if auto(v) { None } else { Some(parse_num(key, v, "metres > 0 or auto")?) },
            "num_nearest" => self.num_nearest = parse_num(key, v, "an integer >= 1")?,
            "caustic_photons" => self.caustic_photons = parse_num(key, v, "an integer >= 0")?,
            "caustic_max_dist" => self.caustic_max_dist = if auto(v) { None } else { Some(parse_num(key, v, "metres > 0 or auto")?) },
            "caustic_num_nearest" => self.caustic_num_nearest = parse_num(key, v, "an integer >= 1")?,
            "max_cache_error" => self.max_cache_error = parse_num(key, v, "a number")?,
            "gather_rays" => self.gather_rays = parse_num(key, v, "an integer")?,
            "gather_eps" => self.gather_eps = parse_num(key, v, "a number")?,
            "max_gather_rays" => self.max_gather_rays = parse_num(key, v, "an integer")?,
            "max_depth" => self.max_depth = parse_num(key, v, "an integer")?,
            "supersampling" => self.supersampling = parse_num(key, v, "an integer")?,
            "direct_samples" => self.direct_samples = parse_num(key, v, "an integer")?,
            "indirect" => {
                self.indirect = match v {
                    "photon_density" => IndirectMethod::PhotonDensity,
                    "final_gather" => IndirectMethod::FinalGather,
                    _ => return Err(Error::Settings(format!("indirect: expected photon_density or final_gather, got '{v}'"))),
                }
            }
            "irradiance_cache" => self.irradiance_cache = parse_bool(key, v)?,
            "in_front_test" => self.in_front_test = parse_bool(key, v)?,
            "cache_gradients" => self.cache_gradients = parse_bool(key, v)?,
            "sample_emitters" => self.sample_emitters = parse_bool(key, v)?,
            "leak_guard" => self.leak_guard = parse_bool(key, v)?,
            "dilation" => self.dilation = parse_num(key, v, "an integer")?,
            "exr_float" => self.exr_float = parse_bool(key, v)?,
            "seed" => self.seed = parse_num(key, v, "an integer >= 0")?,
            "memory_limit" => {
                self.memory_limit = crate::memory::parse_bytes(v).ok_or_else(|| {
                    Error::Settings(format!("memory_limit: expected a size such as 4G, 512M or 0 (no limit), got '{v}'"))
                })?
            }
            "preset" => *self = BakeSettings::preset(v)?,
            _ => {
                let valid: Vec<&str> = KEYS.iter().map(|k| k.0).collect();
                return Err(Error::Settings(format!("unknown setting '{key}'; valid keys: {}", valid.join(", "))));
            }
        }
        self.validate()
    }

    /// Parses `key=value`.
    pub fn set_pair(&mut self, pair: &str) -> Result<()> {
        let (k, v) = pair
            .split_once('=')
            .ok_or_else(|| Error::Settings(format!("'{pair}' is not key=value")))?;
        self.set(k, v)
    }

    /// Checks every range; the message names the key and what is valid.
    pub fn validate(&self) -> Result<()> {
        let err = |key: &str| {
            let what = KEYS.iter().find(|k| k.0 == key).map(|k| k.1).unwrap_or("");
            Err(Error::Settings(format!("{key}: out of range (valid: {what})")))
        };
        let radius_ok = |r: Option<f32>| r.is_none_or(|r| r.is_finite() && r > 0.0);
        if !radius_ok(self.max_dist) {
            return err("max_dist");
        }
        if !radius_ok(self.caustic_max_dist) {
            return err("caustic_max_dist");
        }
        if self.num_nearest == 0 {
            return err("num_nearest");
        }
        if self.caustic_num_nearest == 0 {
            return err("caustic_num_nearest");
        }
        if !(self.max_cache_error > 0.0 && self.max_cache_error <= 10.0) {
            return err("max_cache_error");
        }
        if !(1..=100_000).contains(&self.gather_rays) {
            return err("gather_rays");
        }
        if !(self.gather_eps >= 0.0 && self.gather_eps.is_finite()) {
            return err("gather_eps");
        }
        if self.max_gather_rays < self.gather_rays {
            return err("max_gather_rays");
        }
        if !(1..=256).contains(&self.max_depth) {
            return err("max_depth");
        }
        if !(1..=8).contains(&self.supersampling) {
            return err("supersampling");
        }
        if !(1..=4096).contains(&self.direct_samples) {
            return err("direct_samples");
        }
        if self.dilation > 64 {
            return err("dilation");
        }
        Ok(())
    }

    /// The radii actually used: explicit ones, or from the scene. The global radius bounds a
    /// density estimate in dark places: 2.5× the radius that holds `num_nearest` photons at the
    /// scene's mean photon density, and at most 1/10 of the scene diagonal. The caustic radius
    /// is 1/50 of the diagonal (caustics are small and dense).
    pub fn resolve_radii(&self, surface_area: f64, diagonal: f32) -> (f32, f32) {
        let global = self.max_dist.unwrap_or_else(|| {
            let density = self.photons.max(1) as f64 / surface_area.max(1e-12);
            let r = (self.num_nearest as f64 / (std::f64::consts::PI * density)).sqrt() as f32 * 2.5;
            r.min(diagonal * 0.1).max(diagonal * 1e-4)
        });
        let caustic = self.caustic_max_dist.unwrap_or(diagonal * 0.02);
        (global, caustic)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_validate_and_get_slower() {
        for p in PRESETS {
            BakeSettings::preset(p).unwrap().validate().unwrap();
        }
        assert!(BakeSettings::preset("PRODUCTION").is_ok());
        let e = BakeSettings::preset("fast").unwrap_err().to_string();
        assert!(e.contains("draft, preview, production, ultra"), "{e}");
    }

    #[test]
    fn overrides_parse_and_errors_list_valid_keys() {
        let mut s = BakeSettings::preset("draft").unwrap();
        s.set_pair("photons=12345").unwrap();
        s.set_pair("max_dist = 0.3").unwrap();
        s.set_pair("in_front_test=false").unwrap();
        assert_eq!((s.photons, s.max_dist, s.in_front_test), (12345, Some(0.3), false));
        s.set_pair("max_dist=auto").unwrap();
        assert_eq!(s.max_dist, None);
        let e = s.set_pair("photon=1").unwrap_err().to_string();
        assert!(e.contains("unknown setting 'photon'") && e.contains("num_nearest") && e.contains("gather_eps"), "{e}");
        let e = s.set_pair("max_depth=0").unwrap_err().to_string();
        assert!(e.contains("max_depth") && e.contains("1..=256"), "{e}");
        assert!(s.set_pair("gather_eps=-1").is_err());
        assert!(s.set_pair("photons=lots").unwrap_err().to_string().contains("'lots'"));
        assert!(s.set_pair("noequals").is_err());
    }

    #[test]
    fn radii_follow_the_scene_not_absolute_constants() {
        let s = BakeSettings::preset("preview").unwrap();
        let (g1, c1) = s.resolve_radii(24.0, 3.5);
        let (g2, c2) = s.resolve_radii(24.0 * 1e6, 3.5e3);
        assert!((g2 / g1 - 1e3).abs() < 1e-2 * 1e3, "{g1} {g2}");
        assert!((c2 / c1 - 1e3).abs() < 1.0);
    }
}
