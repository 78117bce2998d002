"""Bake parameters: the presets, the parameters a scene stores, and the arguments of
`photonbake.bake()` they turn into. No bpy here, so it is testable in plain Python.

The engine is the source of truth for values: every default and every preset's value comes from
`photonbake.preset_settings()`. This module adds what the UI needs (labels, descriptions, ranges,
groups) and the two add-on conventions: a radius of 0 means "auto" (chosen from the scene) and
`indirect` is an enum in Blender's upper-case style.
"""
from dataclasses import dataclass
from typing import Any, Optional

PRESETS = ("DRAFT", "PREVIEW", "PRODUCTION", "ULTRA", "CUSTOM")
DEFAULT_PRESET = "PRODUCTION"
#: The preset whose values CUSTOM starts from (and overrides, key by key).
CUSTOM_BASE = "production"

PRESET_ITEMS = (
    ("DRAFT", "Draft", "Seconds-long iteration: photon density for indirect light"),
    ("PREVIEW", "Preview", "Photon density with more photons and samples"),
    ("PRODUCTION", "Production", "Final gather and irradiance cache with gradients: what you ship"),
    ("ULTRA", "Ultra", "Production with tighter cache and gather tolerances"),
    ("CUSTOM", "Custom", "Every parameter as set below"),
)

INDIRECT_ITEMS = (
    ("PHOTON_DENSITY", "Photon Density", "Density estimate of the global photon map at the texel (fast, blurry)"),
    ("FINAL_GATHER", "Final Gather", "Gather from the photon map one bounce away, interpolated by the irradiance cache"),
)


@dataclass(frozen=True)
class Param:
    key: str
    kind: str  # int, float, radius (float, 0 = auto), bool, enum
    label: str
    description: str
    group: str
    min: Optional[float] = None
    max: Optional[float] = None
    soft_max: Optional[float] = None
    precision: int = 3


#: Every engine parameter, in the order the panel shows them.
PARAMS = (
    Param("photons", "int", "Photons", "Photons stored in the global photon map", "Photons", 0, 2**31 - 1, 50_000_000),
    Param("max_dist", "radius", "Max Distance",
          "Largest radius of a global photon-map estimate (0: chosen from the photon density and the scene size)",
          "Photons", 0.0, None, 10.0, 4),
    Param("num_nearest", "int", "Photons per Estimate", "Photons per global photon-map density estimate", "Photons", 1, 100_000, 1000),
    Param("caustic_photons", "int", "Caustic Photons",
          "Photons stored in the caustic map (0: no caustics; none either without mirrors or glass)", "Caustics", 0, 2**31 - 1, 50_000_000),
    Param("caustic_max_dist", "radius", "Caustic Max Distance",
          "Largest radius of a caustic estimate (0: 1/50 of the scene's diagonal)", "Caustics", 0.0, None, 1.0, 4),
    Param("caustic_num_nearest", "int", "Photons per Caustic Estimate", "Photons per caustic density estimate", "Caustics", 1, 100_000, 1000),
    Param("indirect", "enum", "Indirect Light", "How indirect light at a texel is estimated", "Indirect"),
    Param("gather_rays", "int", "Gather Rays", "Hemisphere rays per final-gather batch", "Indirect", 1, 100_000, 4000),
    Param("gather_eps", "float", "Gather Tolerance",
          "A gather stops when a batch changes its estimate by less than this (relative)", "Indirect", 0.0, None, 0.1, 4),
    Param("max_gather_rays", "int", "Max Gather Rays", "Upper bound of rays per gather (at least Gather Rays)", "Indirect", 1, 10_000_000, 20_000),
    Param("max_depth", "int", "Max Depth", "Bounces per photon path and per gather path through specular surfaces", "Indirect", 1, 256),
    Param("irradiance_cache", "bool", "Irradiance Cache", "Interpolate gathers with the irradiance cache (off: gather at every texel)", "Irradiance Cache"),
    Param("max_cache_error", "float", "Max Cache Error",
          "Ward's a: a cache record serves a point when its weight exceeds 1/a (smaller: more records)", "Irradiance Cache", 0.001, 10.0, 1.0, 3),
    Param("in_front_test", "bool", "In-Front Test", "Reject cache records that lie in front of the point", "Irradiance Cache"),
    Param("cache_gradients", "bool", "Gradients", "First-order interpolation with irradiance gradients (off: zeroth order)", "Irradiance Cache"),
    Param("supersampling", "int", "Supersampling", "Sample points per texel side", "Texels", 1, 8),
    Param("direct_samples", "int", "Direct Samples", "Shadow rays per texel for each area, mesh, soft or distant light", "Texels", 1, 4096, 1024),
    Param("sample_emitters", "bool", "Sample Emitters", "Sample emissive meshes as lights (off: their light comes through the gather)", "Texels"),
    Param("leak_guard", "bool", "Leak Guard", "Move sample points out of geometry they are buried in", "Texels"),
    Param("dilation", "int", "Dilation", "Texels of gutter filled around each chart", "Texels", 0, 64),
    Param("exr_float", "bool", "32-bit EXR", "Write 32-bit float EXRs instead of half floats", "Output"),
    Param("seed", "int", "Seed", "Seed of every random sequence of the bake", "Output", 0, 2**31 - 1),
    Param("memory_limit", "memory", "Memory Limit",
          "Refuse a bake whose estimated peak memory exceeds this many GiB, with a message, instead of "
          "running out of memory (0: no limit). Applies to every preset", "Output", 0.0, None, 256.0, 1),
)

#: Parameters that belong to the machine, not to the quality: they apply to every preset and a
#: preset change leaves them alone.
MACHINE_KEYS = ("memory_limit",)

PARAM_KEYS = tuple(p.key for p in PARAMS)
GROUPS = tuple(dict.fromkeys(p.group for p in PARAMS))


def by_key(key: str) -> Param:
    for p in PARAMS:
        if p.key == key:
            return p
    raise KeyError(key)


def engine_to_property(key: str, value: Any) -> Any:
    """An engine setting as the scene property stores it."""
    p = by_key(key)
    if p.kind == "memory":
        return float(value) / 2**30
    if p.kind == "radius":
        return 0.0 if value is None else float(value)
    if p.kind == "enum":
        return str(value).upper()
    if p.kind == "bool":
        return bool(value)
    if p.kind == "int":
        return int(value)
    return float(value)


def property_to_engine(key: str, value: Any) -> Any:
    """A scene property value as a `photonbake.bake()` override."""
    p = by_key(key)
    if p.kind == "memory":
        return str(int(round(max(float(value), 0.0) * 2**30)))
    if p.kind == "radius":
        return "auto" if value <= 0.0 else float(value)
    if p.kind == "enum":
        return str(value).lower()
    if p.kind == "bool":
        return bool(value)
    if p.kind == "int":
        return int(value)
    return float(value)


def preset_values(preset: str, settings_of=None) -> dict:
    """The property values of a preset (DRAFT … ULTRA), from the engine's preset table.
    `settings_of(name)` defaults to `photonbake.preset_settings`."""
    if preset == "CUSTOM":
        raise ValueError("CUSTOM has no values of its own")
    if settings_of is None:
        import photonbake
        settings_of = photonbake.preset_settings
    engine = settings_of(preset.lower())
    return {k: engine_to_property(k, engine[k]) for k in PARAM_KEYS if k not in MACHINE_KEYS}


def _ordered(overrides: dict, base: dict) -> dict:
    """Orders overrides so that no intermediate state breaks a cross-parameter rule: the engine
    checks `max_gather_rays >= gather_rays` after every single override."""
    if "gather_rays" in overrides and "max_gather_rays" in overrides:
        max_first = overrides["max_gather_rays"] >= base["gather_rays"]
        first, second = ("max_gather_rays", "gather_rays") if max_first else ("gather_rays", "max_gather_rays")
        rest = {k: v for k, v in overrides.items() if k not in (first, second)}
        return {first: overrides[first], second: overrides[second], **rest}
    return dict(overrides)


def bake_arguments(preset: str, values: dict, settings_of=None) -> tuple:
    """`(preset name, overrides)` for `photonbake.bake()`. A named preset bakes as the engine
    defines it (the stored values are only a display copy); CUSTOM bakes CUSTOM_BASE with every
    parameter overridden by the stored values."""
    if preset not in PRESETS:
        raise ValueError(f"unknown preset '{preset}'; valid: {', '.join(PRESETS)}")
    machine = {k: property_to_engine(k, values[k]) for k in MACHINE_KEYS if values.get(k)}
    if preset != "CUSTOM":
        return preset.lower(), machine
    if settings_of is None:
        import photonbake
        settings_of = photonbake.preset_settings
    overrides = {k: property_to_engine(k, values[k]) for k in PARAM_KEYS if k not in MACHINE_KEYS}
    return CUSTOM_BASE, {**_ordered(overrides, settings_of(CUSTOM_BASE)), **machine}


def parse_set(pairs) -> dict:
    """`key=value` strings (the CLI's --set) as overrides; values stay strings, the engine parses
    and range-checks them and names the key when one is wrong."""
    out = {}
    for pair in pairs:
        key, sep, value = pair.partition("=")
        if not sep or not key.strip():
            raise ValueError(f"'{pair}' is not key=value")
        out[key.strip()] = value.strip()
    return out

