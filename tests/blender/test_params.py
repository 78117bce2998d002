"""Presets and parameters: names and defaults from the engine, presets copied into the
properties, CUSTOM values reaching the engine."""
import bpy
import photonbake
import pytest

import blender_helpers as h

BRIEF_KEYS = ["photons", "max_dist", "num_nearest", "caustic_photons", "caustic_max_dist", "caustic_num_nearest",
              "max_cache_error", "gather_rays", "gather_eps", "max_gather_rays", "max_depth", "supersampling",
              "direct_samples", "irradiance_cache", "in_front_test", "cache_gradients", "sample_emitters",
              "leak_guard", "dilation", "seed"]


def test_every_engine_parameter_has_a_property(mod):
    keys = set(photonbake.preset_settings("production"))
    assert set(mod.params.PARAM_KEYS) == keys
    assert set(BRIEF_KEYS) <= keys
    s = bpy.context.scene.photonbake
    for k in keys:
        assert hasattr(s, k), k


def test_defaults_are_the_production_preset(mod):
    s = bpy.context.scene.photonbake
    assert s.preset == "PRODUCTION"
    engine = photonbake.preset_settings("production")
    for k in mod.params.PARAM_KEYS:
        value = getattr(s, k)
        want = engine[k]
        if k in ("max_dist", "caustic_max_dist"):
            assert value == (0.0 if want is None else pytest.approx(want)), k
        elif k == "indirect":
            assert value == want.upper()
        elif isinstance(want, float):
            assert value == pytest.approx(want, rel=1e-6), k
        else:
            assert value == want, k


def test_choosing_a_preset_copies_its_values(mod):
    s = bpy.context.scene.photonbake
    for preset in ("DRAFT", "PREVIEW", "ULTRA", "PRODUCTION"):
        s.preset = preset
        engine = photonbake.preset_settings(preset.lower())
        assert s.photons == engine["photons"]
        assert s.direct_samples == engine["direct_samples"]
        assert s.indirect == engine["indirect"].upper()
        assert s.max_cache_error == pytest.approx(engine["max_cache_error"])
    s.preset = "DRAFT"
    s.preset = "CUSTOM"  # keeps what it had: the draft values, now editable
    assert s.photons == photonbake.preset_settings("draft")["photons"]


def test_named_presets_bake_as_the_engine_defines_them(mod):
    stored = {k: 0 for k in mod.params.PARAM_KEYS if k not in mod.params.SCENE_KEYS}
    assert mod.params.bake_arguments("PREVIEW", stored) == ("preview", {})
    # The scene's own keys apply to every preset.
    assert mod.params.bake_arguments("PREVIEW", {**stored, "texel_density": 10.0, "atlas": 1024}) == \
        ("preview", {"texel_density": 10.0, "atlas": 1024})


def test_custom_values_reach_the_engine(mod):
    h.small_scene()
    s = bpy.context.scene.photonbake
    s.preset = "DRAFT"
    s.preset = "CUSTOM"
    s.photons = 12345
    s.caustic_photons = 0
    s.max_dist = 0.25
    s.direct_samples = 3
    s.seed = 7
    s.gather_rays = 5000
    s.max_gather_rays = 6000  # both above production's 3200: valid together, not one by one
    s.leak_guard = False
    for o in bpy.data.objects:
        if o.type == "MESH":
            o.photonbake.resolution = 16
    info = mod.operators.bake_scene(bpy.context)
    got = info.report["settings"]
    assert (got["photons"], got["caustic_photons"], got["direct_samples"], got["seed"]) == (12345, 0, 3, 7)
    assert got["max_dist"] == pytest.approx(0.25)
    assert (got["gather_rays"], got["max_gather_rays"], got["leak_guard"]) == (5000, 6000, False)
    assert got["indirect"] == "photon_density"
    assert info.report["photons"]["global_counted"] <= 12345 * 1.1
    assert info.report["photons"]["global_stored"] <= info.report["photons"]["global_counted"]


def test_custom_passes_only_what_differs_typed(mod):
    base = photonbake.preset_settings("production")
    values = mod.params.preset_values("PRODUCTION")
    assert mod.params.bake_arguments("CUSTOM", values) == ("production", {})
    values.update(gather_rays=5000, max_gather_rays=8000, max_dist=0.0, caustic_max_dist=0.5, indirect="PHOTON_DENSITY")
    preset, overrides = mod.params.bake_arguments("CUSTOM", values)
    # Typed, not strings; 0 = auto is the engine's None and equals production's, so it is left out.
    assert overrides == {"gather_rays": 5000, "max_gather_rays": 8000, "caustic_max_dist": 0.5,
                         "indirect": "photon_density"}
    assert base["max_dist"] is None


def test_properties_come_from_the_engine_table(mod):
    rows = {r["key"]: r for r in photonbake.parameters()}
    assert list(rows) == list(mod.params.PARAM_KEYS)
    s = bpy.context.scene.photonbake
    for key, row in rows.items():
        prop = s.bl_rna.properties[key]
        assert prop.name == row["label"], key
        assert prop.description.startswith(row["doc"]), key
        if row["kind"] == "count":
            assert prop.hard_min == row["min"] and prop.hard_max == min(row["max"], 2**31 - 1), key
        if row["kind"] == "choice":
            assert [i.identifier for i in prop.enum_items] == [c["key"].upper() for c in row["choices"]], key
    assert s.bl_rna.properties["max_cache_error"].hard_min > 0.0  # the engine's range is (0, 10]


def test_parse_set(mod):
    assert mod.params.parse_set(["photons=10", " seed = 3 "]) == {"photons": "10", "seed": "3"}
    for bad in ("photons", "=3"):
        with pytest.raises(ValueError, match="key=value"):
            mod.params.parse_set([bad])
    with pytest.raises(ValueError, match="unknown preset"):
        mod.params.bake_arguments("FAST", {})


def test_memory_limit_applies_to_every_preset_and_refuses_a_bake_that_would_not_fit(mod):
    assert mod.params.bake_arguments("DRAFT", {"memory_limit": 2.0}) == ("draft", {"memory_limit": 2 << 30})
    h.small_scene()
    s = bpy.context.scene.photonbake
    s.memory_limit = 3.0
    s.preset = "PREVIEW"
    assert s.memory_limit == 3.0, "a preset change keeps the machine's memory limit"
    s.memory_limit = 1e-6  # about 1 KiB
    images = len(bpy.data.images)
    with pytest.raises(MemoryError, match="memory limit"):
        mod.operators.bake_scene(bpy.context)
    assert len(bpy.data.images) == images


def test_the_denoise_checkbox_survives_a_preset_change_and_reaches_the_engine(mod):
    h.small_scene()
    s = bpy.context.scene.photonbake
    assert "denoise" in mod.params.SCENE_KEYS and "stitch_seams" in mod.params.SCENE_KEYS
    assert (s.denoise, s.stitch_seams) == (False, True)
    s.denoise = True
    s.preset = "DRAFT"
    assert s.denoise, "a preset change keeps the artist's denoise choice"
    for o in bpy.data.objects:
        if o.type == "MESH":
            o.photonbake.resolution = 16
    info = mod.operators.bake_scene(bpy.context)
    assert info.report["settings"]["denoise"] is True
    assert "denoise" in info.report["phases"]
