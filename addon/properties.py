"""`scene.photonbake` and `obj.photonbake`.

The scene's parameters mirror the engine's (see `params.py`); they are used as overrides only
when the preset is CUSTOM. Choosing any other preset copies that preset's values into them, so
what the panel shows is what the preset bakes with. `status` and `progress` are runtime-only
(they live in Python, not in the .blend): a cancelled bake leaves the file untouched.
"""
import bpy
from bpy.props import (BoolProperty, CollectionProperty, EnumProperty, FloatProperty, IntProperty,
                       PointerProperty, StringProperty)

from . import naming, params, preview

#: Per scene (session_uid): {"status": str, "progress": float, "running": bool}.
RUNTIME = {}


def runtime(scene) -> dict:
    return RUNTIME.setdefault(scene.session_uid, {"status": "", "progress": 0.0, "running": False})


def _get(key):
    return lambda self: runtime(self.id_data)[key]


def _set(key):
    def setter(self, value):
        runtime(self.id_data)[key] = value
    return setter


def _preset_update(self, context):
    if self.preset != "CUSTOM":
        for key, value in params.preset_values(self.preset).items():
            setattr(self, key, value)


def _param_annotations() -> dict:
    """A property per engine parameter, built from the engine's table (see `params.py`)."""
    defaults = params.preset_values(params.DEFAULT_PRESET)
    out = {}
    for p in params.PARAMS:
        d = defaults[p.key] if p.key in defaults else params.engine_to_property(p.key, p.presets[params.CUSTOM_BASE])
        common = dict(name=p.label, description=p.description, default=d)
        if p.kind == "count":
            kw = dict(min=int(p.min), max=int(min(p.max, params.INT_MAX)))
            if p.soft_max is not None:
                kw["soft_max"] = int(p.soft_max)
            out[p.key] = IntProperty(**common, **kw)
        elif p.kind == "bytes":
            common["description"] = p.description + " In GiB (0: no limit); applies to every preset"
            out[p.key] = FloatProperty(**common, min=0.0, soft_max=256.0, precision=1, step=100)
        elif p.kind in ("number", "metres_or_auto"):
            # An open lower bound, (0, 10], becomes the smallest step the field shows.
            low = float(p.min) + (10.0 ** -p.precision if p.min_open else 0.0)
            kw = dict(min=low, precision=p.precision, step=0.1 if p.kind == "number" else 1)
            if p.max is not None:
                kw["max"] = float(p.max)
            if p.soft_max is not None:
                kw["soft_max"] = float(p.soft_max)
            if p.kind == "metres_or_auto":
                kw.update(subtype="DISTANCE", unit="LENGTH")
                common["description"] = p.description + " (0: auto)"
            out[p.key] = FloatProperty(**common, **kw)
        elif p.kind == "bool":
            out[p.key] = BoolProperty(**common)
        elif p.kind == "choice":
            out[p.key] = EnumProperty(items=p.items, **common)
        else:
            raise ValueError(f"parameter '{p.key}': kind '{p.kind}' has no property type")
    return out


class PHOTONBAKE_PG_scene(bpy.types.PropertyGroup):
    preset: EnumProperty(
        name="Preset", description="Bake quality preset; Custom bakes with the parameters below",
        items=params.PRESET_ITEMS, default=params.DEFAULT_PRESET, update=_preset_update)
    show_baked: BoolProperty(
        name="Show Baked Lighting",
        description="Show base colour × baked lighting on every baked object in Material Preview and Rendered "
                    "(EEVEE) shading, through preview copies of the materials; off restores the materials",
        default=False, update=preview.on_toggle)
    status: StringProperty(name="Status", description="What the running bake is doing",
                           get=_get("status"), set=_set("status"))
    progress: FloatProperty(name="Progress", description="How far the running bake is", subtype="FACTOR",
                            min=0.0, max=1.0, get=_get("progress"), set=_set("progress"))
    last_report: StringProperty(name="Last Bake", description="Summary of the last successful bake (JSON)",
                                default="")


PHOTONBAKE_PG_scene.__annotations__.update(_param_annotations())


class PHOTONBAKE_PG_preview_slot(bpy.types.PropertyGroup):
    """What one material slot held before the preview toggle replaced it."""
    index: IntProperty(name="Slot")
    link: StringProperty(name="Link", default="DATA")
    object_material: PointerProperty(name="Object Material", type=bpy.types.Material)
    preview: PointerProperty(name="Preview Material", type=bpy.types.Material)
    added: BoolProperty(name="Slot Added", default=False)


class PHOTONBAKE_PG_object(bpy.types.PropertyGroup):
    enabled: BoolProperty(name="Bake Lightmap", description="Give this object a lightmap (off: it still blocks "
                          "and bounces light)", default=True)
    resolution: IntProperty(name="Resolution", description="Lightmap width and height in texels (0: from the scene's "
                            "texel density and the object's area)", default=0, min=0, max=16384, soft_max=4096)
    lightmap_scale: FloatProperty(name="Lightmap Scale", description="Multiplies the scene's texel density for this "
                                  "object (used when Resolution is 0)", default=1.0, min=0.001, soft_min=0.1, soft_max=10.0)
    uv_layer: StringProperty(name="UV Layer", description="UV layer of the lightmap; when the mesh has none of "
                             "this name, the bake unwraps it and adds the layer", default=naming.DEFAULT_UV_LAYER)
    lightmap: PointerProperty(name="Lightmap", description="The baked lightmap (E/π, linear)", type=bpy.types.Image)
    caustic_map: PointerProperty(name="Caustic Map", description="The caustic part of the light (add it to the "
                                 "lightmap)", type=bpy.types.Image)
    preview_slots: CollectionProperty(type=PHOTONBAKE_PG_preview_slot,
                                      options={"HIDDEN"})


classes = (PHOTONBAKE_PG_scene, PHOTONBAKE_PG_preview_slot, PHOTONBAKE_PG_object)


def register():
    bpy.types.Scene.photonbake = PointerProperty(type=PHOTONBAKE_PG_scene)
    bpy.types.Object.photonbake = PointerProperty(type=PHOTONBAKE_PG_object)


def unregister():
    del bpy.types.Object.photonbake
    del bpy.types.Scene.photonbake
