"""A finished bake → files on disk → Blender data (images, UV layers, object properties).

`write_outputs` touches only the disk (it may run in the bake's thread); `apply_results` is the
one place that writes to bpy data, and it runs only after the bake and the files succeeded, so a
cancelled or failed bake leaves the .blend as it was.
"""
import json
import os
import time
from dataclasses import dataclass
from typing import List, Optional

import bpy
import photonbake

from . import convert, naming


@dataclass
class Output:
    """The files of one baked object."""
    name: str          # engine name (the object's full name)
    object_name: str   # the object to apply to
    stem: str          # file name stem (the CLI's safe name)
    lightmap: str      # absolute path
    caustics: Optional[str]


def write_outputs(result, extraction, out_dir: str, float32: bool) -> tuple:
    """Writes `<stem>.lightmap.exr` (and `<stem>.caustics.exr` where caustics exist) for every
    object the bake produced, each atomically; a stale caustic map of an object that has none
    now is removed. Returns `(outputs, warnings)`. No bpy is used."""
    os.makedirs(out_dir, exist_ok=True)
    baked = [m for m in extraction.meshes if m.name in result.lightmaps and m.object_name is not None]
    stems = naming.file_stems([m.name for m in baked])
    outputs, warnings = [], []
    for m in baked:
        stem = stems[m.name]
        lm = os.path.join(out_dir, naming.file_name(stem, naming.LIGHTMAP))
        w = photonbake.write_exr(lm, result.lightmaps[m.name], float32)
        if w:
            warnings.append(w)
        cpath = os.path.join(out_dir, naming.file_name(stem, naming.CAUSTICS))
        if m.name in result.caustic_maps:
            w = photonbake.write_exr(cpath, result.caustic_maps[m.name], float32)
            if w:
                warnings.append(w)
        else:
            if os.path.exists(cpath):
                os.remove(cpath)
            cpath = None
        outputs.append(Output(m.name, m.object_name, stem, lm, cpath))
    return outputs, warnings


def linear_colorspace() -> str:
    """The name of a linear colour space in this Blender's OCIO config."""
    items = bpy.types.ColorManagedInputColorspaceSettings.bl_rna.properties["name"].enum_items.keys()
    for name in ("Linear Rec.709", "Linear", "scene_linear", "Non-Color"):
        if name in items:
            return name
    return "Non-Color"


def _image(name: str, path: str, kind: str, pack: bool):
    """Loads `path` as the float image `name`, reusing (and reloading) an existing local image
    of that name, so that a second bake replaces the first instead of adding `.001`."""
    img = bpy.data.images.get(name)
    if img is not None and img.library is not None:
        img = None
    if img is None:
        img = bpy.data.images.load(path, check_existing=False)
        img.name = name
    else:
        if img.packed_file is not None:
            img.unpack(method="REMOVE")
        img.source = "FILE"
        img.filepath = path
        img.reload()
    img[naming.TAG] = kind
    img.colorspace_settings.name = linear_colorspace()
    if pack:
        img.pack()
        # Where "Unpack" writes it, once the .blend has a folder.
        img.filepath = naming.LIGHTMAP_DIR + "/" + os.path.basename(path)
    else:
        try:
            img.filepath = bpy.path.relpath(path)
        except ValueError:  # another drive: keep the absolute path
            img.filepath = path
    return img


def _remove_if_unused(img):
    if img is not None and img.get(naming.TAG) and img.users == 0:
        bpy.data.images.remove(img)


def _write_uvs(rec, uvs, warnings) -> bool:
    """Writes an unwrap (M, 3, 2) as the UV layer `rec.uv_layer` of the object's mesh."""
    obj = bpy.data.objects.get(rec.object_name)
    me = obj.data if obj is not None and obj.type == "MESH" else None
    if me is None or len(me.loops) != rec.corner_count:
        warnings.append(f"object '{rec.name}': its mesh changed during the bake; the generated UV layer "
                        f"'{rec.uv_layer}' was not written")
        return False
    if me.uv_layers.get(rec.uv_layer) is not None:
        warnings.append(f"object '{rec.name}': a UV layer '{rec.uv_layer}' appeared during the bake; it was kept and "
                        "the generated one dropped")
        return False
    corner, conflicts = convert.corner_uvs(rec.tri_corners, uvs, rec.corner_count)
    had_layers = len(me.uv_layers) > 0
    active = me.uv_layers.active_index
    render = next((l.name for l in me.uv_layers if l.active_render), None)
    layer = me.uv_layers.new(name=rec.uv_layer, do_init=False)
    if layer is None:
        warnings.append(f"object '{rec.name}': no room for another UV layer; '{rec.uv_layer}' was not written")
        return False
    layer.uv.foreach_set("vector", corner.reshape(-1))
    if had_layers:
        me.uv_layers.active_index = active
        if render is not None:
            me.uv_layers[render].active_render = True
    me.update()
    if conflicts:
        warnings.append(f"object '{rec.name}': the unwrap cut {conflicts} face corner(s) inside a polygon, which a UV "
                        "layer cannot hold; triangulate the mesh for an exact layout")
    return True


def apply_results(scene, extraction, result, outputs: List[Output], pack: bool, seconds: float,
                  warnings: List[str], preset: str) -> List[str]:
    """Writes the bake into the .blend: generated UV layers, images `<object>_lightmap` /
    `<object>_caustics` on `obj.photonbake`, and the report on `scene.photonbake`. Returns the
    warnings it adds."""
    added = []
    limit = naming.id_name_limit(bpy.app.version)
    for rec in extraction.meshes:
        if rec.unwrap and rec.name in result.lightmap_uvs:
            _write_uvs(rec, result.lightmap_uvs[rec.name], added)
    for out in outputs:
        obj = bpy.data.objects.get(out.object_name)
        if obj is None:
            added.append(f"object '{out.object_name}' was removed during the bake; its lightmap is only on disk")
            continue
        settings = obj.photonbake
        settings.lightmap = _image(naming.image_name(obj.name, naming.LIGHTMAP, limit), out.lightmap, naming.LIGHTMAP, pack)
        if out.caustics is not None:
            settings.caustic_map = _image(naming.image_name(obj.name, naming.CAUSTICS, limit), out.caustics,
                                          naming.CAUSTICS, pack)
        elif settings.caustic_map is not None:
            stale = settings.caustic_map
            settings.caustic_map = None
            _remove_if_unused(stale)
    all_warnings = list(warnings) + added
    scene.photonbake.last_report = json.dumps({
        "seconds": round(seconds, 3),
        "objects": len(outputs),
        "preset": preset,
        "finished": time.strftime("%Y-%m-%d %H:%M:%S"),
        "warnings": all_warnings,
    })
    return added
