//! Bake parameters: the thesis' parameters with their meaning kept (photons, max_dist,
//! num_nearest, caustic_photons, caustic_max_dist, caustic_num_nearest, max_cache_error,
//! gather_eps, max_depth) and the ones the product adds.
//!
//! Every parameter is declared once, in the [`parameters!`] table below: its field (type and
//! doc), its value in each preset, its kind (range, parsing, checking), label, group, unit and
//! when a bake reads it. `BakeSettings`, [`PARAMETERS`], the presets, `set`, `validate`, the
//! CLI's `--set` help, the README's table ([`doc`]) and the Python side (the binding's
//! `parameters()`, from which the add-on builds its properties) all come from it.

pub mod bytes;
pub mod doc;
pub mod schema;

use crate::error::{Error, Result};
use schema::{Choice, Field, Group, Kind, Meta, Parameter, Value, MAX_COUNT};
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

const INDIRECT_CHOICES: &[Choice] = &[
    Choice { key: "photon_density", label: "Photon Density", doc: "Density estimate of the global photon map at the texel (fast, blurry)" },
    Choice { key: "final_gather", label: "Final Gather", doc: "Gather from the photon map one bounce away, interpolated by the irradiance cache" },
];

impl Field for IndirectMethod {
    fn to_value(&self) -> Value {
        Value::Choice(match self {
            IndirectMethod::PhotonDensity => "photon_density",
            IndirectMethod::FinalGather => "final_gather",
        })
    }
    fn from_value(v: Value) -> Option<Self> {
        match v {
            Value::Choice("photon_density") => Some(IndirectMethod::PhotonDensity),
            Value::Choice("final_gather") => Some(IndirectMethod::FinalGather),
            _ => None,
        }
    }
}

/// The smallest atlas page (texels per side).
pub const MIN_ATLAS: u32 = 64;

/// Names of the presets, fastest first (the columns of the table below).
pub const PRESETS: [&str; 4] = ["draft", "preview", "production", "ultra"];

/// Declares `BakeSettings`, [`PARAMETERS`] and the per-key accessors from one table.
macro_rules! parameters {
    ($(
        $(#[doc = $doc:literal])*
        $key:ident: $ty:ty = [$draft:expr, $preview:expr, $production:expr, $ultra:expr], $meta:expr;
    )*) => {
        /// Every parameter of a bake (see the module doc). Distances are metres; `None` radii
        /// are chosen from the scene (see [`BakeSettings::resolve_radii`]).
        #[derive(Clone, Debug, PartialEq, Serialize)]
        pub struct BakeSettings {
            $( $(#[doc = $doc])* pub $key: $ty, )*
        }

        /// The parameter table, in the order a UI shows it.
        pub static PARAMETERS: &[Parameter] = &[
            $( Parameter { key: stringify!($key), doc: concat!($($doc, "\n"),*), meta: $meta }, )*
        ];

        impl BakeSettings {
            /// The settings of preset number `i` of [`PRESETS`].
            fn preset_at(i: usize) -> BakeSettings {
                BakeSettings { $( $key: [$draft, $preview, $production, $ultra][i], )* }
            }

            /// The value of `key`, `None` for an unknown key.
            pub fn get(&self, key: &str) -> Option<Value> {
                match key {
                    $( stringify!($key) => Some(Field::to_value(&self.$key)), )*
                    _ => None,
                }
            }

            /// Stores an accepted value; `false` when it does not fit the field's type.
            fn put(&mut self, key: &str, v: Value) -> bool {
                match key {
                    $( stringify!($key) => match Field::from_value(v) {
                        Some(x) => { self.$key = x; true }
                        None => false,
                    }, )*
                    _ => false,
                }
            }
        }
    };
}

fn final_gather(s: &BakeSettings) -> bool {
    s.indirect == IndirectMethod::FinalGather
}

fn photon_density(s: &BakeSettings) -> bool {
    s.indirect == IndirectMethod::PhotonDensity
}

fn cached_gather(s: &BakeSettings) -> bool {
    final_gather(s) && s.irradiance_cache
}

parameters! {
    /// Lightmap texels per metre of surface: each object's map is sized from its world-space
    /// area (times its own lightmap scale), between 16 and 4096 texels per side; an object
    /// with a resolution of its own, or `--resolution`, keeps that.
    texel_density: f32 = [20.0, 20.0, 20.0, 20.0],
        Meta::new(Kind::Number { min: 0.0, max: 10_000.0, min_open: true }, "Texel Density", Group::Lightmaps).unit("texels/m").soft_max(100.0);
    /// Pack every object's map into pages of this many texels per side (0: a map per object).
    atlas: u32 = [0, 0, 0, 0],
        Meta::new(Kind::Count { min: 0, max: 16_384 }, "Atlas Page Size", Group::Lightmaps).unit("texels").soft_max(8192.0);
    /// Photons that land where the global map is read: on any diffuse surface for the final
    /// gather, on the front of one (the side lightmaps show) for the photon-density presets,
    /// whose emission is steered away from paths that land none there.
    photons: usize = [300_000, 4_000_000, 2_000_000, 2_000_000],
        Meta::new(Kind::Count { min: 0, max: MAX_COUNT }, "Photons", Group::Photons).soft_max(5e7);
    /// Largest radius of a global-map density estimate; auto: 2.5× the radius holding
    /// `num_nearest` photons at the scene's mean photon density, at most 1/10 of the scene
    /// diagonal.
    max_dist: Option<f32> = [None, None, None, None],
        Meta::new(Kind::MetresOrAuto, "Max Distance", Group::Photons).unit("m").soft_max(10.0);
    /// Photons per global-map density estimate.
    num_nearest: usize = [90, 300, 80, 200],
        Meta::new(Kind::Count { min: 1, max: 1_000_000 }, "Photons per Estimate", Group::Photons).soft_max(1000.0);
    /// Photons stored in the caustic map (0: none; none either without mirrors or glass).
    // Draft has half of the others' base: caustic paths are the dearest to trace (most of those
    // aimed at a specular object store nothing), and fewer photons only widen the caustic
    // estimate's disc (it still holds `caustic_num_nearest`): blurrier caustics, not noisier.
    caustic_photons: usize = [100_000, 1_000_000, 2_000_000, 8_000_000],
        Meta::new(Kind::Count { min: 0, max: MAX_COUNT }, "Caustic Photons", Group::Caustics).soft_max(5e7);
    /// Largest radius of a caustic estimate; auto: 1/50 of the scene diagonal.
    caustic_max_dist: Option<f32> = [None, None, None, None],
        Meta::new(Kind::MetresOrAuto, "Caustic Max Distance", Group::Caustics).unit("m").soft_max(1.0);
    /// Photons per caustic estimate.
    caustic_num_nearest: usize = [80, 150, 200, 300],
        Meta::new(Kind::Count { min: 1, max: 1_000_000 }, "Photons per Caustic Estimate", Group::Caustics).soft_max(1000.0);
    /// Density estimate of the global map at the texel (fast, blurry), or final gather
    /// interpolated by the irradiance cache.
    indirect: IndirectMethod = [IndirectMethod::PhotonDensity, IndirectMethod::PhotonDensity, IndirectMethod::FinalGather, IndirectMethod::FinalGather],
        Meta::new(Kind::Choice(INDIRECT_CHOICES), "Indirect Light", Group::Indirect);
    /// Hemisphere rays per final-gather batch (the thesis: 200).
    gather_rays: u32 = [200, 200, 400, 400],
        Meta::new(Kind::Count { min: 1, max: 100_000 }, "Gather Rays", Group::Indirect).soft_max(4000.0).used_when(final_gather);
    /// A gather stops when a batch changes the estimate by less than this, relative to the
    /// estimate (the thesis' criterion made scale-free; the change is the RMS one that the
    /// batches' spread gives, RGB summed, so one batch landing near the mean does not end it).
    gather_eps: f32 = [0.02, 0.02, 0.005, 0.005],
        Meta::new(Kind::Number { min: 0.0, max: f64::INFINITY, min_open: false }, "Gather Tolerance", Group::Indirect).soft_max(0.1).used_when(final_gather);
    /// Upper bound of rays per gather (at least `gather_rays`).
    max_gather_rays: u32 = [800, 800, 3200, 4000],
        Meta::new(Kind::Count { min: 1, max: 10_000_000 }, "Max Gather Rays", Group::Indirect).soft_max(20_000.0).used_when(final_gather);
    /// Bounces per photon path and per gather path through specular surfaces. Russian
    /// roulette ends most paths long before; the cap drops the light of longer ones, about ρ^n of
    /// a closed room of albedo ρ (0.8^20: 1.2 %), so it matches the Cycles references' 64.
    max_depth: u32 = [64, 64, 64, 64],
        Meta::new(Kind::Count { min: 1, max: 256 }, "Max Depth", Group::Indirect);
    /// Take the direct light at each final-gather ray's hit by one shadow ray, instead of from
    /// the global map's photons: no light leaks into the gathers across the edges of shadows
    /// (a photon disc around a point in shadow reaches into the light beside it). Large mesh
    /// lights stay with their photons.
    gather_shadow_rays: bool = [true, true, true, true],
        Meta::new(Kind::Bool, "Shadow Rays at Gather Hits", Group::Indirect).used_when(final_gather);
    /// Interpolate gathers with the irradiance cache (false: gather at every texel).
    irradiance_cache: bool = [true, true, true, true],
        Meta::new(Kind::Bool, "Irradiance Cache", Group::IrradianceCache).used_when(final_gather);
    /// Ward's *a*: a cache record serves a point when its weight exceeds 1/*a* (smaller: more
    /// records).
    max_cache_error: f32 = [0.2, 0.2, 0.35, 0.08],
        Meta::new(Kind::Number { min: 0.0, max: 10.0, min_open: true }, "Max Cache Error", Group::IrradianceCache).soft_max(1.0).used_when(cached_gather);
    /// Ward's test that rejects cache records lying in front of the point (thesis table 8).
    in_front_test: bool = [true, true, true, true],
        Meta::new(Kind::Bool, "In-Front Test", Group::IrradianceCache).used_when(cached_gather);
    /// First-order interpolation with irradiance gradients (false: Ward's zeroth order).
    cache_gradients: bool = [true, true, true, true],
        Meta::new(Kind::Bool, "Gradients", Group::IrradianceCache).used_when(cached_gather);
    /// Sample points per texel side (n×n over the texel's central half).
    supersampling: u32 = [1, 2, 3, 4],
        Meta::new(Kind::Count { min: 1, max: 8 }, "Supersampling", Group::Texels);
    /// Shadow rays per texel for each area, mesh, soft or distant light.
    direct_samples: u32 = [4, 64, 64, 256],
        Meta::new(Kind::Count { min: 1, max: 4096 }, "Direct Samples", Group::Texels).soft_max(1024.0);
    /// Sample emissive meshes as lights (false: their light comes through the gather; thesis
    /// table 10).
    sample_emitters: bool = [true, true, true, true],
        Meta::new(Kind::Bool, "Sample Emitters", Group::Texels);
    /// Move sample points out of geometry they are buried in.
    leak_guard: bool = [true, true, true, true],
        Meta::new(Kind::Bool, "Leak Guard", Group::Texels);
    /// Texels of gutter filled around each chart.
    dilation: u32 = [4, 4, 4, 4],
        Meta::new(Kind::Count { min: 0, max: 64 }, "Dilation", Group::Texels).unit("texels");
    /// Filter the photon-density presets' indirect light and broad sky over each smooth piece
    /// of surface (guided by the texels' positions and normals, a few density-estimate discs
    /// wide), never across charts that do not meet there; the other direct light stays exact.
    /// The final gather's indirect light, smooth already, is not filtered.
    denoise: bool = [false, false, false, false],
        Meta::new(Kind::Bool, "Denoise", Group::Finishing).used_when(photon_density);
    /// Make the texels on both sides of every smooth seam (a mesh edge cut into two charts)
    /// agree, so that bilinear lookups meet without a step; texels away from seams keep their
    /// values.
    stitch_seams: bool = [true, true, true, true],
        Meta::new(Kind::Bool, "Stitch Seams", Group::Finishing);
    /// Write 32-bit float EXRs instead of half floats.
    exr_float: bool = [false, false, false, false],
        Meta::new(Kind::Bool, "32-bit EXR", Group::Output);
    /// Seed of every random sequence of the bake.
    seed: u64 = [0, 0, 0, 0],
        Meta::new(Kind::Count { min: 0, max: u64::MAX }, "Seed", Group::Output);
    /// Refuse a bake whose estimated peak memory exceeds this (0: no limit), instead of
    /// running out of memory.
    memory_limit: u64 = [0, 0, 0, 0],
        Meta::new(Kind::Bytes, "Memory Limit", Group::Machine).unit("bytes");
}

impl Default for BakeSettings {
    fn default() -> Self {
        Self::preset("preview").unwrap()
    }
}

/// The table row of `key`.
pub fn parameter(key: &str) -> Option<&'static Parameter> {
    PARAMETERS.iter().find(|p| p.key == key)
}

fn unknown(key: &str) -> Error {
    let valid: Vec<&str> = PARAMETERS.iter().map(|p| p.key).collect();
    Error::Settings(format!("unknown setting '{key}'; valid keys: {}, preset", valid.join(", ")))
}

impl BakeSettings {
    /// One of [`PRESETS`] (any case):
    /// - `draft`: seconds-long iteration; photon density for indirect light.
    /// - `preview`: the same method with more photons and samples.
    /// - `production`: final gather + irradiance cache with gradients, what artists ship.
    /// - `ultra`: production with tighter cache and gather tolerances.
    pub fn preset(name: &str) -> Result<BakeSettings> {
        let lower = name.to_ascii_lowercase();
        match PRESETS.iter().position(|p| *p == lower) {
            Some(i) => Ok(Self::preset_at(i)),
            None => Err(Error::Settings(format!("unknown preset '{lower}'; valid presets: {}", PRESETS.join(", ")))),
        }
    }

    /// Sets one parameter from a typed value. Ranges are checked by [`validate`](Self::validate),
    /// once every override is in (a rule such as `max_gather_rays >= gather_rays` may hold
    /// only after both are set).
    pub fn set(&mut self, key: &str, value: Value) -> Result<()> {
        let p = parameter(key).ok_or_else(|| unknown(key))?;
        let v = p.meta.kind.accept(key, value).map_err(Error::Settings)?;
        if !self.put(key, v) {
            return Err(Error::Settings(format!("{key}: out of range (valid: {})", p.meta.kind.describe())));
        }
        Ok(())
    }

    /// Sets one parameter from text, as `--set` gives it; `preset` resets every key to that
    /// preset's value.
    pub fn set_text(&mut self, key: &str, text: &str) -> Result<()> {
        let key = key.trim();
        if key == "preset" {
            *self = BakeSettings::preset(text.trim())?;
            return Ok(());
        }
        let p = parameter(key).ok_or_else(|| unknown(key))?;
        let v = p.meta.kind.parse(key, text).map_err(Error::Settings)?;
        self.set(key, v)
    }

    /// Applies one `key=value` override (not validated, as [`set`](Self::set)); returns the key.
    pub fn set_pair(&mut self, pair: &str) -> Result<String> {
        let (k, v) = pair.split_once('=').ok_or_else(|| Error::Settings(format!("'{pair}' is not key=value")))?;
        self.set_text(k, v)?;
        Ok(k.trim().to_string())
    }

    /// Applies `key=value` overrides in order, then validates once. Returns the keys set.
    pub fn apply_pairs<'a>(&mut self, pairs: impl IntoIterator<Item = &'a str>) -> Result<Vec<String>> {
        let keys = pairs.into_iter().map(|p| self.set_pair(p)).collect::<Result<Vec<_>>>()?;
        self.validate()?;
        Ok(keys)
    }

    /// Checks every range; the message names the key and what is valid.
    pub fn validate(&self) -> Result<()> {
        for p in PARAMETERS {
            let v = self.get(p.key).expect("every parameter has a field");
            if !p.meta.kind.contains(v) {
                return Err(Error::Settings(format!("{}: out of range (valid: {}), got {v}", p.key, p.meta.kind.describe())));
            }
        }
        if self.atlas != 0 && self.atlas < MIN_ATLAS {
            return Err(Error::Settings(format!("atlas: out of range (valid: 0 for none, or {MIN_ATLAS}..=16384 texels), got {}", self.atlas)));
        }
        if self.max_gather_rays < self.gather_rays {
            return Err(Error::Settings(format!(
                "max_gather_rays: out of range (valid: integer >= gather_rays = {}), got {}",
                self.gather_rays, self.max_gather_rays
            )));
        }
        Ok(())
    }

    /// A warning for each of `keys` (the ones a user set) that these settings never read,
    /// e.g. `gather_rays` with photon-density indirect light.
    pub fn unused(&self, keys: &[impl AsRef<str>]) -> Vec<String> {
        // (why, keys): what makes each unused key idle, in the order first seen.
        let mut idle: Vec<(String, Vec<&str>)> = Vec::new();
        for k in keys {
            let Some(p) = parameter(k.as_ref()) else { continue };
            if (p.meta.used)(self) || idle.iter().any(|(_, ks)| ks.contains(&p.key)) {
                continue;
            }
            let why = self.why_idle(p);
            match idle.iter_mut().find(|(w, _)| *w == why) {
                Some((_, ks)) => ks.push(p.key),
                None => idle.push((why, vec![p.key])),
            }
        }
        idle.into_iter()
            .map(|(why, ks)| format!("setting{} {} ha{} no effect with {why}", if ks.len() > 1 { "s" } else { "" }, ks.join(", "), if ks.len() > 1 { "ve" } else { "s" }))
            .collect()
    }

    /// What makes parameter `p` idle here: the indirect method, when the other one reads it,
    /// or else the cache switched off.
    fn why_idle(&self, p: &Parameter) -> String {
        let mut other = self.clone();
        other.indirect = match self.indirect {
            IndirectMethod::PhotonDensity => IndirectMethod::FinalGather,
            IndirectMethod::FinalGather => IndirectMethod::PhotonDensity,
        };
        other.irradiance_cache = true;
        if (p.meta.used)(&other) || self.indirect == IndirectMethod::PhotonDensity {
            format!("indirect={}", self.indirect.to_value())
        } else {
            "irradiance_cache=false".into()
        }
    }

    /// Radius (metres) of the disc that holds `num_nearest` photons where `photons` are spread
    /// evenly over `surface_area` m²: the scale of a density estimate.
    pub fn mean_density_radius(&self, surface_area: f64) -> f32 {
        let density = self.photons.max(1) as f64 / surface_area.max(1e-12);
        (self.num_nearest as f64 / (std::f64::consts::PI * density)).sqrt() as f32
    }

    /// Whether the bake runs the denoiser: asked for, and with the photon-density indirect
    /// light it filters.
    pub fn denoises(&self) -> bool {
        self.denoise && photon_density(self)
    }

    /// The radii actually used: explicit ones, or from the scene. The global radius bounds a
    /// density estimate in dark places: 2.5× the radius that holds `num_nearest` photons at the
    /// scene's mean photon density, and at most 1/10 of the scene diagonal. The caustic radius
    /// is 1/50 of the diagonal (caustics are small and dense).
    pub fn resolve_radii(&self, surface_area: f64, diagonal: f32) -> (f32, f32) {
        let global = self.max_dist.unwrap_or_else(|| (self.mean_density_radius(surface_area) * 2.5).min(diagonal * 0.1).max(diagonal * 1e-4));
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
    fn every_field_is_in_the_table_once() {
        let s = BakeSettings::preset("production").unwrap();
        let json = serde_json::to_value(&s).unwrap();
        let fields: Vec<&String> = json.as_object().unwrap().keys().collect();
        let keys: Vec<&str> = PARAMETERS.iter().map(|p| p.key).collect();
        assert_eq!(fields.len(), keys.len());
        for k in &keys {
            assert_eq!(keys.iter().filter(|x| *x == k).count(), 1, "{k}");
            assert!(json.get(*k).is_some(), "{k}");
            // The table's value reads back as the serialised field.
            assert_eq!(serde_json::to_value(s.get(k).unwrap()).unwrap(), json[*k], "{k}");
            assert!(!parameter(k).unwrap().summary().is_empty(), "{k} has no doc");
        }
        // Scene and machine parameters are the same in every preset.
        for p in PARAMETERS.iter().filter(|p| p.meta.group.same_in_every_preset()) {
            let v: Vec<Value> = PRESETS.iter().map(|n| BakeSettings::preset(n).unwrap().get(p.key).unwrap()).collect();
            assert!(v.windows(2).all(|w| w[0] == w[1]), "{}", p.key);
        }
    }

    #[test]
    fn overrides_parse_and_errors_list_valid_keys() {
        let mut s = BakeSettings::preset("draft").unwrap();
        s.apply_pairs(["photons=12345", "max_dist = 0.3", "in_front_test=false"]).unwrap();
        assert_eq!((s.photons, s.max_dist, s.in_front_test), (12345, Some(0.3), false));
        s.apply_pairs(["max_dist=auto"]).unwrap();
        assert_eq!(s.max_dist, None);
        let e = s.apply_pairs(["photon=1"]).unwrap_err().to_string();
        assert!(e.contains("unknown setting 'photon'") && e.contains("num_nearest") && e.contains("gather_eps"), "{e}");
        let e = s.clone().apply_pairs(["max_depth=0"]).unwrap_err().to_string();
        assert!(e.contains("max_depth") && e.contains("1..=256"), "{e}");
        assert!(s.clone().apply_pairs(["gather_eps=-1"]).is_err());
        assert!(s.clone().apply_pairs(["photons=lots"]).unwrap_err().to_string().contains("'lots'"));
        assert!(s.clone().apply_pairs(["noequals"]).is_err());
        assert!(s.clone().apply_pairs(["gather_rays=99999999999"]).unwrap_err().to_string().contains("gather_rays"));
        s.apply_pairs(["preset=ultra"]).unwrap();
        assert_eq!(s, BakeSettings::preset("ultra").unwrap());
    }

    #[test]
    fn overrides_are_validated_together_not_one_by_one() {
        // Both above production's 3200: valid together, though gather_rays alone would break
        // max_gather_rays >= gather_rays on the way.
        let mut s = BakeSettings::preset("production").unwrap();
        s.apply_pairs(["gather_rays=5000", "max_gather_rays=6000"]).unwrap();
        assert_eq!((s.gather_rays, s.max_gather_rays), (5000, 6000));
        let e = s.apply_pairs(["max_gather_rays=100"]).unwrap_err().to_string();
        assert!(e.contains("max_gather_rays") && e.contains("gather_rays = 5000"), "{e}");
    }

    #[test]
    fn typed_values_cross_without_strings() {
        let mut s = BakeSettings::preset("production").unwrap();
        s.set("max_dist", Value::Number(0.25)).unwrap();
        s.set("gather_eps", Value::Int(0)).unwrap();
        s.set("indirect", Value::Choice("photon_density")).unwrap();
        s.set("caustic_max_dist", Value::Auto).unwrap();
        s.set("memory_limit", Value::Int(1 << 30)).unwrap();
        assert_eq!((s.max_dist, s.gather_eps, s.indirect, s.memory_limit), (Some(0.25), 0.0, IndirectMethod::PhotonDensity, 1 << 30));
        assert!(s.set("photons", Value::Bool(true)).unwrap_err().to_string().contains("photons: expected integer"));
        assert!(s.set("photons", Value::Auto).is_err());
        assert!(s.set("indirect", Value::Choice("magic")).is_err());
        s.validate().unwrap();
    }

    #[test]
    fn overrides_nothing_reads_are_reported() {
        let s = BakeSettings::preset("draft").unwrap();
        let w = s.unused(&["gather_rays", "photons", "max_cache_error"]);
        assert_eq!(w.len(), 1);
        assert!(w[0].contains("gather_rays, max_cache_error") && w[0].contains("photon_density"), "{w:?}");
        assert!(BakeSettings::preset("production").unwrap().unused(&["gather_rays", "max_cache_error"]).is_empty());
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
