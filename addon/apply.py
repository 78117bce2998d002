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
    """The files of one baked object (its own, or its atlas page's)."""
    name: str          # engine name (the object's full name)
    object_name: str   # the object to apply to
    stem: str          # file name stem (the CLI's safe name of its image)
    lightmap: str      # absolute path
    caustics: Optional[str]
    #: The image's name: the object's own, or its atlas page's (`atlas_<k>`).
    image: str = ""


def write_outputs(result, extraction, out_dir: str, float32: bool) -> tuple:
    """Writes `<stem>.lightmap.exr` (and `<stem>.caustics.exr` where caustics exist) for every
    image the bake produced (a map per object, or atlas pages), each atomically; a stale
    caustic map of an image that has none now is removed. Returns `(outputs, warnings)`, an
    output per baked object. No bpy is used."""
    os.makedirs(out_dir, exist_ok=True)
    image_of = dict(result.image_of)
    baked = [m for m in extraction.meshes if m.name in image_of and m.object_name is not None]
    images = list(dict.fromkeys(image_of[m.name] for m in baked))
    stems = naming.file_stems(images)
    files, warnings = {}, []
    for image in images:
        stem = stems[image]
        lm = os.path.join(out_dir, naming.file_name(stem, naming.LIGHTMAP))
        w = photonbake.write_exr(lm, result.lightmaps[image], float32)
        if w:
            warnings.append(w)
        cpath = os.path.join(out_dir, naming.file_name(stem, naming.CAUSTICS))
        if image in result.caustic_maps:
            w = photonbake.write_exr(cpath, result.caustic_maps[image], float32)
            if w:
                warnings.append(w)
        else:
            if os.path.exists(cpath):
                os.remove(cpath)
            cpath = None
        files[image] = (stem, lm, cpath)
    outputs = [Output(m.name, m.object_name, *files[image_of[m.name]], image=image_of[m.name]) for m in baked]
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


def _move_uvs(rec, uvs, warnings, moved_meshes) -> bool:
    """Writes an object's UVs as the atlas moved them (M, 3, 2) into its existing layer
    `rec.uv_layer`. A mesh that another object of this bake already moved keeps the first
    object's: one layer cannot hold two places on the page."""
    obj = bpy.data.objects.get(rec.object_name)
    me = obj.data if obj is not None and obj.type == "MESH" else None
    layer = me.uv_layers.get(rec.uv_layer) if me is not None else None
    if layer is None or len(me.loops) != rec.corner_count:
        warnings.append(f"object '{rec.name}': its mesh or its UV layer '{rec.uv_layer}' changed during the bake; "
                        "its atlas UVs were not written, so its lightmap does not line up")
        return False
    if me.as_pointer() in moved_meshes:
        warnings.append(f"object '{rec.name}': it shares mesh '{me.name}' with '{moved_meshes[me.as_pointer()]}', whose "
                        f"atlas place its layer '{rec.uv_layer}' now holds; make the mesh single-user for an atlas")
        return False
    corner, _ = convert.corner_uvs(rec.tri_corners, uvs, rec.corner_count)
    layer.uv.foreach_set("vector", corner.reshape(-1))
    me.update()
    moved_meshes[me.as_pointer()] = rec.name
    return True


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
    moved = {}
    for rec in extraction.meshes:
        if rec.name not in result.lightmap_uvs:
            continue
        if rec.unwrap:
            _write_uvs(rec, result.lightmap_uvs[rec.name], added)
        elif rec.tri_corners is not None:
            _move_uvs(rec, result.lightmap_uvs[rec.name], added, moved)
    # An atlas page is one image, shared by its objects.
    loaded = {}

    def image(out, kind, path):
        key = (out.image, kind)
        if key not in loaded:
            owner = out.image if out.image != out.name else bpy.data.objects[out.object_name].name
            loaded[key] = _image(naming.image_name(owner, kind, limit), path, kind, pack)
        return loaded[key]

    for out in outputs:
        obj = bpy.data.objects.get(out.object_name)
        if obj is None:
            added.append(f"object '{out.object_name}' was removed during the bake; its lightmap is only on disk")
            continue
        settings = obj.photonbake
        settings.lightmap = image(out, naming.LIGHTMAP, out.lightmap)
        if out.caustics is not None:
            settings.caustic_map = image(out, naming.CAUSTICS, out.caustics)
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
