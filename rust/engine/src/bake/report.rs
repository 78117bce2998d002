//! What `report.json` holds: timings, photon and cache statistics, objects, warnings, the
//! effective settings and the memory estimate beside the measured peak.

use crate::settings::BakeSettings;
use serde::Serialize;

#[derive(Clone, Debug, Default, Serialize)]
pub struct PhotonReport {
    pub emitted: u64,
    /// Photons that landed where the global map is read (what `photons` counts).
    pub global_counted: u64,
    /// Photons in the global map: the counted ones, less the direct light's where that is
    /// computed exactly.
    pub global_stored: u64,
    pub caustic_emitted: u64,
    pub caustic_stored: u64,
    pub bytes_per_photon: usize,
    pub max_dist: f32,
    pub caustic_max_dist: f32,
}

#[derive(Clone, Debug, Default, Serialize)]
pub struct CacheReport {
    pub records: usize,
    pub gathers: usize,
    pub gather_rays: u64,
    /// The schedule's passes, coarse to fine (empty without the cache).
    pub passes: Vec<crate::gather::PassStats>,
}

#[derive(Clone, Debug, Serialize)]
pub struct ObjectReport {
    pub texels: usize,
    /// The side of the object's own map (before any atlas), texels.
    pub resolution: u32,
    /// Texels per metre it got, in its image.
    pub texel_density: f32,
    /// With an atlas: its page and, for an object moved whole (its own lightmap UVs), page UV
    /// = own UV × `uv_scale` + `uv_offset`. Charts the bake made are placed one by one, so
    /// their objects have neither.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub page: Option<u32>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub uv_scale: Option<f32>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub uv_offset: Option<[f32; 2]>,
    /// Output file name (set by the writer).
    pub file: Option<String>,
    pub caustics_file: Option<String>,
    /// Its smooth seams and the step across them.
    pub seams: SeamReport,
}

/// An object's smooth seams (mesh edges its lightmap cuts into two charts) and the step across
/// them: the mean difference of the two sides' bilinear lookups relative to their mean
/// (`lightmap::seams::discontinuity`), before and after stitching (equal when not stitched).
#[derive(Clone, Debug, Default, Serialize)]
pub struct SeamReport {
    pub seams: usize,
    pub discontinuity_before: f64,
    pub discontinuity_after: f64,
}

/// What `report.json` holds.
#[derive(Clone, Debug, Default, Serialize)]
pub struct Report {
    pub seconds_total: f64,
    /// Phase name → seconds, in the order the phases ran.
    pub phases: indexmap_like::OrderedMap<f64>,
    /// Phase name → rays cast through the kd-tree in it (by this process: a second bake running
    /// alongside in the same process would be counted too).
    pub phase_rays: indexmap_like::OrderedMap<u64>,
    pub photons: PhotonReport,
    pub irradiance_cache: CacheReport,
    pub objects: indexmap_like::OrderedMap<ObjectReport>,
    /// The warnings with every group of more than three alike folded into one line (what a
    /// person reads); the full list is `warnings_all`.
    pub warnings: Vec<String>,
    pub warnings_all: Vec<String>,
    pub settings: Option<BakeSettings>,
    pub triangles: usize,
    pub threads: usize,
    pub texels: usize,
    pub sample_points: usize,
    pub leak_guard_moved: usize,
    pub memory: MemoryReport,
    /// With `--atlas`: its pages.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub atlas: Option<AtlasReport>,
}

impl Report {
    /// Adds warnings (before the others when `first`): `warnings_all` keeps every one, and
    /// `warnings` is that list folded.
    pub fn add_warnings(&mut self, warnings: impl IntoIterator<Item = String>, first: bool) {
        let new: Vec<String> = warnings.into_iter().collect();
        if first {
            self.warnings_all.splice(0..0, new);
        } else {
            self.warnings_all.extend(new);
        }
        self.warnings = crate::warnings::fold(self.warnings_all.clone());
    }
}

/// The atlas pages of a bake.
#[derive(Clone, Debug, Default, Serialize)]
pub struct AtlasReport {
    /// Texels per page side.
    pub size: u32,
    pub pages: Vec<PageReport>,
}

#[derive(Clone, Debug, Default, Serialize)]
pub struct PageReport {
    pub name: String,
    /// Output file names (set by the writer).
    pub file: Option<String>,
    pub caustics_file: Option<String>,
    /// Texels with sample points over all texels of the page.
    pub fill_rate: f64,
    /// The objects on it.
    pub objects: Vec<String>,
}

/// The memory estimate made before the bake, and what the process actually held.
#[derive(Clone, Debug, Default, Serialize)]
pub struct MemoryReport {
    pub estimate_bytes: u64,
    pub estimate: crate::memory::MemoryEstimate,
    /// `memory_limit` (0: none).
    pub limit_bytes: u64,
    /// Peak resident set of the whole process at the end of the bake (Linux only).
    pub peak_rss_bytes: Option<u64>,
}

/// A small insertion-ordered string map that serialises as a JSON object.
pub mod indexmap_like {
    use serde::ser::{Serialize, SerializeMap, Serializer};

    #[derive(Clone, Debug)]
    pub struct OrderedMap<V>(pub Vec<(String, V)>);

    impl<V> Default for OrderedMap<V> {
        fn default() -> Self {
            Self(Vec::new())
        }
    }

    impl<V> OrderedMap<V> {
        pub fn insert(&mut self, k: impl Into<String>, v: V) {
            let k = k.into();
            if let Some(e) = self.0.iter_mut().find(|e| e.0 == k) {
                e.1 = v;
            } else {
                self.0.push((k, v));
            }
        }
        pub fn get(&self, k: &str) -> Option<&V> {
            self.0.iter().find(|e| e.0 == k).map(|e| &e.1)
        }
        pub fn get_mut(&mut self, k: &str) -> Option<&mut V> {
            self.0.iter_mut().find(|e| e.0 == k).map(|e| &mut e.1)
        }
    }

    impl<V: Serialize> Serialize for OrderedMap<V> {
        fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
            let mut m = s.serialize_map(Some(self.0.len()))?;
            for (k, v) in &self.0 {
                m.serialize_entry(k, v)?;
            }
            m.end()
        }
    }
}

#[cfg(test)]
mod warning_tests {
    use super::Report;

    #[test]
    fn the_report_keeps_every_warning_beside_the_folded_list() {
        let mut r = Report::default();
        r.add_warnings((0..5).map(|i| format!("mesh 'm{i}': dropped {i} degenerate triangle(s)")), false);
        r.add_warnings(["file.glb: no lights".to_string()], true);
        assert_eq!(r.warnings_all.len(), 6);
        assert_eq!(r.warnings_all[0], "file.glb: no lights");
        assert_eq!(r.warnings.len(), 2, "{:?}", r.warnings);
        assert!(r.warnings[1].contains("and 4 more meshes alike"), "{:?}", r.warnings);
    }
}
