"""The panels' draw code, run against a recording layout (background Blender draws no UI)."""
import json
from types import SimpleNamespace

import bpy

import blender_helpers as h


class Layout:
    """Records every prop/operator/label/progress call; sub-layouts record into the same log.
    `enabled[i]` is whether the layout of `log[i]` was enabled (set on it before the call)."""

    def __init__(self, log=None, enabled=None):
        self.log = [] if log is None else log
        self.enabled_log = [] if enabled is None else enabled

    def __getattr__(self, name):
        if name in ("row", "column", "box", "split", "column_flow", "grid_flow"):
            return lambda *a, **k: Layout(self.log, self.enabled_log)
        if name in ("prop", "operator", "label", "progress", "prop_search", "separator"):
            def record(*args, **kw):
                self.log.append((name, args, kw))
                self.enabled_log.append(self.__dict__.get("enabled", True))
                return SimpleNamespace()
            return record
        raise AttributeError(name)

    def operator_enabled(self, idname):
        return [e for (kind, a, k), e in zip(self.log, self.enabled_log) if kind == "operator" and a[0] == idname]

    def __setattr__(self, name, value):
        object.__setattr__(self, name, value)

    def props(self):
        return [a[1] for kind, a, k in self.log if kind == "prop"]

    def texts(self):
        return [k.get("text", "") for kind, a, k in self.log if kind in ("label", "progress")]


def _draw(panel, context):
    layout = Layout()
    panel.draw(SimpleNamespace(layout=layout), context)
    return layout


def test_render_panel_shows_parameters_only_for_custom(mod):
    panel = bpy.types.PHOTONBAKE_PT_render
    assert panel.bl_context == "render"
    s = bpy.context.scene.photonbake
    layout = _draw(panel, bpy.context)
    assert layout.props() == ["preset", "texel_density", "atlas", "denoise", "stitch_seams", "memory_limit", "show_baked"]
    assert ("operator", ("photonbake.bake_lightmaps",), {"icon": "RENDER_STILL"}) in layout.log
    s.preset = "CUSTOM"
    layout = _draw(panel, bpy.context)
    assert set(mod.params.PARAM_KEYS) <= set(layout.props())
    assert not any("export" in str(p).lower() for p in layout.props())  # no export settings among the parameters


def test_render_panel_export_button_is_enabled_once_something_is_baked(mod):
    panel = bpy.types.PHOTONBAKE_PT_render
    ob = h.plane("P")
    layout = _draw(panel, bpy.context)
    assert ("operator", ("photonbake.export_gltf",), {"icon": "EXPORT"}) in layout.log
    assert layout.operator_enabled("photonbake.export_gltf") == [False]
    ob.photonbake.lightmap = bpy.data.images.new("P_lightmap", 4, 4, float_buffer=True)
    layout = _draw(panel, bpy.context)
    assert layout.operator_enabled("photonbake.export_gltf") == [True]
    assert bpy.types.PHOTONBAKE_OT_export_gltf.bl_label == "Export Baked glTF"


def test_render_panel_shows_progress_while_baking_and_the_last_report(mod):
    panel = bpy.types.PHOTONBAKE_PT_render
    scene = bpy.context.scene
    state = mod.properties.runtime(scene)
    state.update(running=True, status="Final gather 40 %", progress=0.6)
    try:
        assert scene.photonbake.status == "Final gather 40 %" and abs(scene.photonbake.progress - 0.6) < 1e-6
        layout = _draw(panel, bpy.context)
        kinds = [e[0] for e in layout.log]
        assert "progress" in kinds and "operator" not in kinds
        assert "Final gather 40 %" in layout.texts() and "Press Esc to cancel" in layout.texts()
    finally:
        state.update(running=False, status="", progress=0.0)
    scene.photonbake.last_report = json.dumps({"seconds": 12.5, "objects": 3, "preset": "PRODUCTION",
                                               "warnings": ["material 'x': something"]})
    layout = _draw(panel, bpy.context)
    assert "Last bake: 3 objects in 12.5 s (Production)" in layout.texts()
    assert "material 'x': something" in layout.texts()


def test_status_and_progress_are_not_stored_in_the_file(mod, tmp_path):
    scene = bpy.context.scene
    scene.photonbake.status = "Tracing photons 10 %"
    scene.photonbake.progress = 0.1
    assert "status" not in scene.photonbake.keys() and "progress" not in scene.photonbake.keys()
    scene.photonbake.status = ""
    scene.photonbake.progress = 0.0


def test_object_panel(mod):
    panel = bpy.types.PHOTONBAKE_PT_object
    assert panel.bl_context == "object"
    ob = h.plane("P", lightmap=False)
    bpy.context.view_layer.objects.active = ob
    with bpy.context.temp_override(object=ob):
        assert panel.poll(bpy.context)
        layout = _draw(panel, bpy.context)
    assert layout.props() == ["resolution", "lightmap_scale", "lightmap", "caustic_map"]
    assert [e[1][1] for e in layout.log if e[0] == "prop_search"] == ["uv_layer"]
    assert any("the bake unwraps the mesh" in t for t in layout.texts())
    lamp = h.light("POINT", "L")
    with bpy.context.temp_override(object=lamp):
        assert not panel.poll(bpy.context)


def test_object_properties_defaults(mod):
    ob = h.plane("P")
    s = ob.photonbake
    assert (s.enabled, s.resolution, s.lightmap_scale, s.uv_layer, s.lightmap, s.caustic_map) == \
        (True, 0, 1.0, "Lightmap", None, None)
    rna = s.bl_rna.properties["resolution"]
    assert (rna.hard_min, rna.hard_max) == (0, 16384)
    assert s.bl_rna.properties["lightmap"].fixed_type.identifier == "Image"
