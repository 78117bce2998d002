"""Bake parameters as the add-on shows and stores them, and the `photonbake.bake()` arguments
they turn into. No bpy here, so it is testable in plain Python.

The engine's table (`photonbake.parameters()`) is the one source: every key, kind, range, label,
group, description and preset value comes from it, so a parameter added to the engine appears
here, in the properties and in the panel without an edit. This module adds only the add-on's
two storage conventions: a radius of 0 means auto (a FloatProperty cannot hold None), and a
memory size is in GiB; and Blender's upper-case enum style.
"""
import math
from dataclasses import dataclass
from typing import Any, Optional, Tuple

import photonbake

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

#: The largest value an IntProperty holds.
INT_MAX = 2**31 - 1


@dataclass(frozen=True)
class Param:
    key: str
    #: The engine's kind: count, number, metres_or_auto, bool, choice or bytes.
    kind: str
    label: str
    description: str
    group: str
    #: The scene's or the machine's (texel density, atlas, memory limit), not the quality's:
    #: every preset has the same value and a preset change leaves it alone.
    same_in_every_preset: bool
    min: Optional[float]
    #: The lower bound is excluded: (min, max].
    min_open: bool
    max: Optional[float]
    soft_max: Optional[float]
    precision: int
    #: EnumProperty items of a choice: (KEY, label, description).
    items: Tuple[tuple, ...]
    #: The engine value in each preset (draft … ultra).
    presets: dict


def _precision(row) -> int:
    """Decimals enough to show every preset value of a number with two significant digits."""
    small = [abs(v) for v in row["presets"].values() if isinstance(v, (int, float)) and v]
    digits = max([3] + [int(math.ceil(-math.log10(v))) + 1 for v in small])
    return min(digits, 6)


def _param(row) -> Param:
    items = tuple((c["key"].upper(), c["label"], c["doc"]) for c in row.get("choices") or ())
    return Param(key=row["key"], kind=row["kind"], label=row["label"], description=row["doc"], group=row["group"],
                 same_in_every_preset=bool(row["same_in_every_preset"]), min=row["min"], min_open=bool(row["min_open"]), max=row["max"], soft_max=row["soft_max"],
                 precision=_precision(row) if row["kind"] in ("number", "metres_or_auto") else 3, items=items,
                 presets=dict(row["presets"]))


#: Every engine parameter, in the order the panel shows them.
PARAMS = tuple(_param(row) for row in photonbake.parameters())

#: Parameters of the scene or the machine, not of the quality: they apply to every preset, a
#: preset change leaves them alone, and the panel shows them above the preset.
SCENE_KEYS = tuple(p.key for p in PARAMS if p.same_in_every_preset)

PARAM_KEYS = tuple(p.key for p in PARAMS)
GROUPS = tuple(dict.fromkeys(p.group for p in PARAMS if not p.same_in_every_preset))


def by_key(key: str) -> Param:
    for p in PARAMS:
        if p.key == key:
            return p
    raise KeyError(key)


def engine_to_property(key: str, value: Any) -> Any:
    """An engine value as the scene property stores it."""
    kind = by_key(key).kind
    if kind == "bytes":
        return float(value) / 2**30
    if kind == "metres_or_auto":
        return 0.0 if value is None else float(value)
    if kind == "choice":
        return str(value).upper()
    if kind == "bool":
        return bool(value)
    if kind == "count":
        return int(value)
    return float(value)


def property_to_engine(key: str, value: Any) -> Any:
    """A scene property value as a typed `photonbake.bake()` override."""
    kind = by_key(key).kind
    if kind == "bytes":
        return int(round(max(float(value), 0.0) * 2**30))
    if kind == "metres_or_auto":
        return None if value <= 0.0 else float(value)
    if kind == "choice":
        return str(value).lower()
    if kind == "bool":
        return bool(value)
    if kind == "count":
        return int(value)
    return float(value)


def preset_values(preset: str) -> dict:
    """The property values of a preset (DRAFT … ULTRA), from the engine's table."""
    if preset == "CUSTOM":
        raise ValueError("CUSTOM has no values of its own")
    name = preset.lower()
    return {p.key: engine_to_property(p.key, p.presets[name]) for p in PARAMS if not p.same_in_every_preset}


def _same(a: Any, b: Any) -> bool:
    """Whether a stored property value is the engine's (FloatProperty keeps 32 bits)."""
    if isinstance(a, float) or isinstance(b, float):
        if a is None or b is None:
            return a is b
        return math.isclose(float(a), float(b), rel_tol=1e-6, abs_tol=1e-12)
    return a == b


def bake_arguments(preset: str, values: dict) -> tuple:
    """`(preset name, overrides)` for `photonbake.bake()`. A named preset bakes as the engine
    defines it (the stored values are only a display copy); CUSTOM bakes CUSTOM_BASE with the
    stored values that differ from it. The engine applies overrides together and checks them
    once, so their order does not matter."""
    if preset not in PRESETS:
        raise ValueError(f"unknown preset '{preset}'; valid: {', '.join(PRESETS)}")
    scene = {k: property_to_engine(k, values[k]) for k in SCENE_KEYS
             if k in values and not _same(property_to_engine(k, values[k]), by_key(k).presets[CUSTOM_BASE])}
    if preset != "CUSTOM":
        return preset.lower(), scene
    overrides = {}
    for p in PARAMS:
        if p.same_in_every_preset:
            continue
        v = property_to_engine(p.key, values[p.key])
        if not _same(v, p.presets[CUSTOM_BASE]):
            overrides[p.key] = v
    return CUSTOM_BASE, {**overrides, **scene}


def parse_set(pairs) -> dict:
    """`key=value` strings (the CLI's --set) as overrides; values stay strings, which the engine
    parses as the CLI does and range-checks, naming the key when one is wrong."""
    out = {}
    for pair in pairs:
        key, sep, value = pair.partition("=")
        if not sep or not key.strip():
            raise ValueError(f"'{pair}' is not key=value")
        out[key.strip()] = value.strip()
    return out
