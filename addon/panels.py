"""The Render properties panel (preset, parameters, Bake, progress, the preview toggle, Export Baked
glTF, the last bake's report) and the Object properties panel (per-object lightmap settings and
results)."""
import json

import bpy

from . import extract, params, properties
from .export import PHOTONBAKE_OT_export_gltf
from .operators import PHOTONBAKE_OT_bake_lightmaps

MAX_WARNINGS_SHOWN = 8


class PHOTONBAKE_PT_render(bpy.types.Panel):
    bl_label = "Photon Lightmaps"
    bl_idname = "PHOTONBAKE_PT_render"
    bl_space_type = "PROPERTIES"
    bl_region_type = "WINDOW"
    bl_context = "render"

    def draw(self, context):
        layout = self.layout
        layout.use_property_split = True
        layout.use_property_decorate = False
        scene = context.scene
        s = scene.photonbake
        state = properties.runtime(scene)
        layout.prop(s, "preset")
        for key in params.SCENE_KEYS:
            layout.prop(s, key)
        if s.preset == "CUSTOM":
            for group in params.GROUPS:
                box = layout.box()
                box.label(text=group)
                col = box.column()
                for p in params.PARAMS:
                    if p.group == group and p.key not in params.SCENE_KEYS:
                        col.prop(s, p.key)
        row = layout.row()
        row.scale_y = 1.4
        if state["running"]:
            row.progress(factor=s.progress, type="BAR", text=s.status or "Baking")
            layout.label(text="Press Esc to cancel", icon="INFO")
        else:
            row.operator(PHOTONBAKE_OT_bake_lightmaps.bl_idname, icon="RENDER_STILL")
        baked = any(o.photonbake.lightmap is not None for o in scene.objects)
        row = layout.row()
        row.enabled = baked
        row.prop(s, "show_baked", icon="SHADING_TEXTURE")
        if not state["running"]:
            row = layout.row()
            row.enabled = baked
            row.operator(PHOTONBAKE_OT_export_gltf.bl_idname, icon="EXPORT")
        if s.last_report and not state["running"]:
            try:
                report = json.loads(s.last_report)
            except ValueError:
                report = None
            if report:
                box = layout.box()
                box.label(text=f"Last bake: {report.get('objects', 0)} objects in {report.get('seconds', 0):.1f} s "
                               f"({str(report.get('preset', '')).title()})", icon="CHECKMARK")
                warnings = report.get("warnings") or []
                for w in warnings[:MAX_WARNINGS_SHOWN]:
                    box.label(text=w, icon="ERROR")
                if len(warnings) > MAX_WARNINGS_SHOWN:
                    box.label(text=f"… and {len(warnings) - MAX_WARNINGS_SHOWN} more (see the console)")


class PHOTONBAKE_PT_object(bpy.types.Panel):
    bl_label = "Photon Lightmap"
    bl_idname = "PHOTONBAKE_PT_object"
    bl_space_type = "PROPERTIES"
    bl_region_type = "WINDOW"
    bl_context = "object"

    @classmethod
    def poll(cls, context):
        return context.object is not None and context.object.type in extract.GEOMETRY_TYPES

    def draw_header(self, context):
        self.layout.prop(context.object.photonbake, "enabled", text="")

    def draw(self, context):
        layout = self.layout
        layout.use_property_split = True
        layout.use_property_decorate = False
        obj = context.object
        s = obj.photonbake
        col = layout.column()
        col.active = s.enabled
        col.prop(s, "resolution")
        row = col.row()
        row.active = s.resolution == 0
        row.prop(s, "lightmap_scale")
        if obj.type == "MESH":
            col.prop_search(s, "uv_layer", obj.data, "uv_layers", icon="GROUP_UVS")
            if obj.data.uv_layers.get(s.uv_layer) is None:
                col.label(text="Missing: the bake unwraps the mesh and adds it", icon="INFO")
        else:
            col.prop(s, "uv_layer")
        col = layout.column()
        col.enabled = False
        col.prop(s, "lightmap")
        col.prop(s, "caustic_map")


classes = (PHOTONBAKE_PT_render, PHOTONBAKE_PT_object)
