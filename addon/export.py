"""Baked glTF export: `export_gltf()` (what tests and scripts call) and the operator
`photonbake.export_gltf` that wraps it.

The scene goes out through Blender's own glTF exporter (io_scene_gltf2) into a temporary .glb;
the binding's `photonbake.gltf_add_lightmaps` (the code behind the CLI's `--gltf`) then adds, per
baked object, its lightmap + caustic map as a `MOZ_lightmap` texture (mode LIGHTMAP) or an unlit
base colour of albedo × lighting (mode UNLIT) and writes the target file through a temporary
file and a rename, so a failed export leaves it as it was.

Which TEXCOORD_n holds an object's lightmap UVs: io_scene_gltf2 5.0 writes every UV layer of the
(evaluated) mesh, TEXCOORD_i = `uv_layers[i]`, whichever layer is active or active for render
(primitive_extract.py: `tex_coord_max = len(uv_layers)`, TEXCOORD_<i> read from `uv_layers[i]`),
and none when the mesh has no active UV layer. tests/blender/test_export_gltf.py checks this per
loop, also with the lightmap layer first and with it as the render layer. The temporary file is
checked for the attribute before anything is written.

Nothing in the .blend changes: the exporter gets the user's materials (a "Show Baked Lighting"
preview is taken down for the export and put back), and selection, the active object, its mode,
the window's scene and the frame are restored.
"""
import json
import os
import shutil
import struct
import tempfile
import time
from dataclasses import dataclass, field
from typing import Dict, List, Optional

import bpy
import numpy as np
import photonbake
from bpy.props import BoolProperty, EnumProperty, StringProperty
from bpy_extras.io_utils import ExportHelper

from . import naming, extract, preview

#: Options of Blender's exporter (io_scene_gltf2 5.0 names). All UV layers (export_texcoords),
#: the modifiers applied (the bake saw the evaluated meshes too), the current frame (the frame
#: that was baked), only the active scene.
EXPORT_OPTIONS = dict(
    export_format="GLB",
    export_texcoords=True,
    export_normals=True,
    export_lights=True,
    export_apply=True,
    export_cameras=True,
    export_current_frame=True,
    use_active_scene=True,
)

MODES = {"LIGHTMAP": "lightmap", "UNLIT": "unlit"}
#: Above this texture error an unlit export warns: it is then mostly clipping, not quantisation.
UNLIT_CLIP_WARNING = 0.05
#: Lightmap texture encodings (`photonbake.gltf_add_lightmaps`' `encoding`).
ENCODINGS = {"AUTO": "auto", "SRGB": "srgb", "RGBM": "rgbm"}
ENCODING_ITEMS = [
    ("AUTO", "Auto", "sRGB where 8 bits hold a lightmap within 1 %, RGBM where they do not"),
    ("SRGB", "sRGB", "Plain 8-bit sRGB times the intensity: every MOZ_lightmap loader reads it; a texture with "
     "a wide range loses its dark texels"),
    ("RGBM", "RGBM", "A per-texel multiplier in alpha (named in MOZ_lightmap.extras.encoding); loaders must "
     "multiply by alpha, as the photonbake viewer does"),
]
MODE_ITEMS = [
    ("LIGHTMAP", "Lightmap (MOZ_lightmap)", "The original materials, each with its lightmap through the "
     "MOZ_lightmap extension (three.js, Hubs); engines that ignore it show the unlit-by-bake materials"),
    ("UNLIT", "Unlit", "KHR_materials_unlit with base colour × baked lighting as the colour texture, for engines "
     "without MOZ_lightmap (values above 1 clip)"),
]


@dataclass
class ExportInfo:
    """What an export wrote."""
    filepath: str
    mode: str
    seconds: float
    #: object name (= glTF node name) -> TEXCOORD_n of its lightmap UVs
    texcoords: Dict[str, int]
    #: the binding's report: {"textures": [{object, intensity, quantization_rel_rmse}], "warnings"}
    report: dict
    warnings: List[str] = field(default_factory=list)

    @property
    def objects(self) -> List[str]:
        return sorted(self.texcoords)


def baked_objects(scene) -> list:
    """Objects of `scene` that have a baked lightmap (local ones: only those are baked)."""
    return [o for o in scene.objects
            if o.library is None and o.type in extract.GEOMETRY_TYPES and o.photonbake.lightmap is not None]


def image_values(img) -> np.ndarray:
    """An image's RGB as (H, W, 3) float32, row 0 at the top: its EXR file when it has one on
    disk, else its pixels (a packed image), flipped."""
    if img.packed_file is None and img.source == "FILE":
        path = bpy.path.abspath(img.filepath, library=img.library)
        if os.path.isfile(path):
            try:
                return photonbake.read_exr(path)
            except (OSError, ValueError):
                pass  # not an EXR after all: Blender may still read it
    w, h = img.size
    if w == 0 or h == 0:
        raise ValueError(f"image '{img.name}' has no pixels (file '{img.filepath}' missing?)")
    px = np.empty(w * h * img.channels, np.float32)
    img.pixels.foreach_get(px)
    px = px.reshape(h, w, img.channels)[::-1]
    if img.channels >= 3:
        rgb = px[:, :, :3]
    else:
        rgb = np.repeat(px[:, :, :1], 3, axis=2)
    return np.ascontiguousarray(rgb, dtype=np.float32)


def lighting(obj) -> np.ndarray:
    """Lightmap + caustic map of a baked object, (N, N, 3) float32, row 0 at the top."""
    s = obj.photonbake
    values = image_values(s.lightmap)
    if values.shape[0] != values.shape[1]:
        raise ValueError(f"its lightmap '{s.lightmap.name}' is not square ({values.shape[1]}×{values.shape[0]})")
    if s.caustic_map is not None:
        caustics = image_values(s.caustic_map)
        if caustics.shape != values.shape:
            raise ValueError(f"its caustic map '{s.caustic_map.name}' is {caustics.shape[1]}×{caustics.shape[0]}, "
                             f"its lightmap {values.shape[1]}×{values.shape[0]}")
        values = values + caustics
    return values


def image_key(obj) -> str:
    """The name an object's lightmap goes by in the export: its lightmap image's without the
    `_lightmap` suffix (the object's name, or its atlas page's, whose objects share it and its
    caustic map)."""
    name = obj.photonbake.lightmap.name
    suffix = "_" + naming.LIGHTMAP
    return name[:-len(suffix)] if name.endswith(suffix) else name


def lightmap_texcoord(obj, depsgraph) -> Optional[int]:
    """The n of TEXCOORD_n that Blender's exporter gives the object's lightmap UV layer: its
    index in the evaluated mesh's UV layers (see the module docstring); None without it."""
    name = obj.photonbake.uv_layer
    ob = obj.evaluated_get(depsgraph)
    if ob.type == "MESH":
        me = ob.data
        return None if me.uv_layers.active is None or me.uv_layers.find(name) < 0 else me.uv_layers.find(name)
    try:
        me = ob.to_mesh()
    except RuntimeError:
        return None
    try:
        if me is None or me.uv_layers.active is None:
            return None
        i = me.uv_layers.find(name)
        return None if i < 0 else i
    finally:
        ob.to_mesh_clear()


def read_glb_json(path: str) -> dict:
    """The JSON chunk of a .glb."""
    with open(path, "rb") as f:
        head = f.read(20)
        if len(head) < 20 or head[:4] != b"glTF":
            raise ValueError(f"{path}: not a GLB file")
        length, kind = struct.unpack("<II", head[12:20])
        if kind != 0x4E4F534A:
            raise ValueError(f"{path}: the GLB's first chunk is not JSON")
        return json.loads(f.read(length))


class _KeepState:
    """Saves what Blender's exporter may change (selection, active object and its mode, the
    window's scene, the frame, the exporter's saved settings) and puts it back."""

    SETTINGS_KEY = "glTF2ExportSettings"

    def __init__(self, context):
        self.window = context.window
        self.window_scene = context.window.scene if context.window is not None else None
        self.scene = context.scene
        self.view_layer = context.view_layer
        self.selected = [o for o in self.view_layer.objects if o.select_get()]
        self.active = self.view_layer.objects.active
        self.mode = self.active.mode if self.active is not None else "OBJECT"
        self.frame = (self.scene.frame_current, self.scene.frame_subframe)
        self.had_settings = self.SETTINGS_KEY in self.scene.keys()
        self.previews = [s for s in bpy.data.scenes if s.photonbake.show_baked]

    def restore(self):
        if self.window is not None and self.window_scene is not None and self.window.scene != self.window_scene:
            self.window.scene = self.window_scene
        scene = self.scene
        if (scene.frame_current, scene.frame_subframe) != self.frame:
            scene.frame_set(self.frame[0], subframe=self.frame[1])
        if not self.had_settings and self.SETTINGS_KEY in scene.keys():
            del scene[self.SETTINGS_KEY]
        layer = self.view_layer
        if layer.objects.active != self.active:
            layer.objects.active = self.active
        keep = set(o.as_pointer() for o in self.selected)
        for o in layer.objects:
            want = o.as_pointer() in keep
            if o.select_get() != want:
                o.select_set(want)
        if self.active is not None and self.mode != "OBJECT" and self.active.mode != self.mode:
            mode = "EDIT" if self.mode.startswith("EDIT") else self.mode
            with bpy.context.temp_override(active_object=self.active, object=self.active):
                try:
                    bpy.ops.object.mode_set(mode=mode)
                except RuntimeError:
                    pass


def run_blender_exporter(filepath: str):
    """Blender's glTF exporter into `filepath` with EXPORT_OPTIONS; raises on failure."""
    try:
        result = bpy.ops.export_scene.gltf(filepath=filepath, **EXPORT_OPTIONS)
    except (RuntimeError, TypeError, AttributeError) as e:
        raise RuntimeError(f"Blender's glTF exporter failed: {e}") from e
    if result != {"FINISHED"} or not os.path.isfile(filepath):
        raise RuntimeError(f"Blender's glTF exporter did not finish ({', '.join(sorted(result))})")


def export_gltf(context, filepath: str, mode: str = "LIGHTMAP", keep_lights: bool = False,
                encoding: str = "AUTO") -> ExportInfo:
    """Exports the scene of `context` as a baked .glb at `filepath` and returns an `ExportInfo`.

    `mode`: LIGHTMAP (MOZ_lightmap on the original materials) or UNLIT (KHR_materials_unlit,
    albedo × lighting). `encoding` (LIGHTMAP): AUTO, SRGB or RGBM (see `ENCODING_ITEMS`). The
    scene's point, spot and sun lights are left out (their light is in the lightmaps) unless
    `keep_lights`. Raises `ValueError` when nothing is baked or the input is unusable,
    `RuntimeError` when Blender's exporter fails and `OSError` when the file cannot be written;
    then `filepath` is unchanged. The .blend is never changed.
    """
    t0 = time.perf_counter()
    key = mode.upper()
    if key not in MODES:
        raise ValueError(f"mode must be one of {', '.join(MODES)}, got '{mode}'")
    if encoding.upper() not in ENCODINGS:
        raise ValueError(f"encoding must be one of {', '.join(ENCODINGS)}, got '{encoding}'")
    filepath = os.path.abspath(bpy.path.abspath(filepath))
    folder = os.path.dirname(filepath)
    if not os.path.isdir(folder):
        raise OSError(f"folder '{folder}' does not exist")
    if os.path.isdir(filepath):
        raise OSError(f"'{filepath}' is a folder")
    scene = context.scene
    objects = baked_objects(scene)
    if not objects:
        raise ValueError("nothing to export: no object has a baked lightmap (bake first)")

    warnings: List[str] = []
    depsgraph = context.evaluated_depsgraph_get()
    texcoords: Dict[str, int] = {}
    #: object name -> the name of its image (objects on one atlas page share it)
    lightmaps: Dict[str, str] = {}
    images: Dict[str, np.ndarray] = {}
    uv_layers: Dict[str, str] = {}
    for obj in objects:
        n = lightmap_texcoord(obj, depsgraph)
        if n is None:
            warnings.append(f"object '{obj.name}': no UV layer '{obj.photonbake.uv_layer}' (renamed or removed since "
                            "the bake?); exported without its lightmap")
            continue
        image = image_key(obj)
        if image not in images:
            try:
                images[image] = lighting(obj)
            except (ValueError, OSError, RuntimeError) as e:
                warnings.append(f"object '{obj.name}': {e}; exported without its lightmap")
                continue
        texcoords[obj.name] = n
        lightmaps[obj.name] = image
        uv_layers[obj.name] = obj.photonbake.uv_layer
    if not lightmaps:
        raise ValueError("nothing to export: no baked object has a usable lightmap (" + "; ".join(warnings) + ")")

    tmp = tempfile.mkdtemp(prefix="photonbake-gltf-")
    state = _KeepState(context)
    try:
        plain = os.path.join(tmp, "blender.glb")
        try:
            if state.previews:
                preview.disable()  # the exporter must see the user's materials
            run_blender_exporter(plain)
        finally:
            for s in state.previews:
                preview.enable(s)
            state.restore()

        doc = read_glb_json(plain)
        nodes = doc.get("nodes", [])
        meshes = doc.get("meshes", [])
        for name in list(lightmaps):
            found = [n for n in nodes if n.get("name") == name and "mesh" in n]
            problem = None
            if not found:
                problem = "not in Blender's export (excluded from the view layer?)"
            elif len(found) > 1:
                problem = f"{len(found)} nodes of that name in the export"
            else:
                attr = f"TEXCOORD_{texcoords[name]}"
                prims = meshes[found[0]["mesh"]].get("primitives", [])
                if not prims or any(attr not in p.get("attributes", {}) for p in prims):
                    problem = f"Blender's exporter wrote no {attr} for its UV layer '{uv_layers[name]}'"
            if problem is not None:
                warnings.append(f"object '{name}': {problem}; exported without its lightmap")
                del lightmaps[name]
                del texcoords[name]
        if not lightmaps:
            raise ValueError("nothing to export: no baked object could be matched to Blender's export"
                             + (" (" + "; ".join(warnings) + ")" if warnings else ""))
        try:
            used = {k: v for k, v in images.items() if k in lightmaps.values()}
            report = photonbake.gltf_add_lightmaps(plain, filepath, lightmaps, mode=MODES[key], texcoords=texcoords,
                                                   images=used, keep_lights=keep_lights,
                                                   encoding=ENCODINGS[encoding.upper()])
        except OSError as e:
            raise OSError(f"cannot write '{filepath}': {e}") from e
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    warnings.extend(report.get("warnings", []))
    if key == "UNLIT":
        for t in report.get("textures", []):
            if t["quantization_rel_rmse"] > UNLIT_CLIP_WARNING:
                warnings.append(f"object '{t['object']}': unlit colours (albedo × lighting) above 1 clip; the texture "
                                f"is off by {t['quantization_rel_rmse'] * 100:.0f} % (relative RMSE). The lightmap mode "
                                "keeps the full range")
    return ExportInfo(filepath, key, time.perf_counter() - t0, texcoords, report, warnings)


def summary(info: ExportInfo) -> str:
    n = len(info.texcoords)
    worst = max((t["quantization_rel_rmse"] for t in info.report.get("textures", [])), default=0.0)
    kind = "MOZ_lightmap" if info.mode == "LIGHTMAP" else "unlit"
    what = "8-bit quantisation error" if info.mode == "LIGHTMAP" else "error (8 bits and clipping)"
    return (f"Exported {os.path.basename(info.filepath)} with {n} {kind} texture{'s' if n != 1 else ''} "
            f"({what} ≤ {worst * 100:.2f} %)")


class PHOTONBAKE_OT_export_gltf(bpy.types.Operator, ExportHelper):
    """Export the scene as a .glb with the baked lightmaps (Blender's glTF exporter, then the lightmaps added)"""
    bl_idname = "photonbake.export_gltf"
    bl_label = "Export Baked glTF"
    bl_options = {"REGISTER"}

    filename_ext = ".glb"
    filter_glob: StringProperty(default="*.glb", options={"HIDDEN"})
    mode: EnumProperty(name="Mode", description="How the lightmaps are stored", items=MODE_ITEMS,
                       default="LIGHTMAP")
    keep_lights: BoolProperty(name="Keep Lights", description="Keep the point, spot and sun lights in the file "
                              "(for dynamic objects); their light is already in the lightmaps, so an engine that "
                              "imports them lights the baked surfaces twice", default=False)
    encoding: EnumProperty(name="Encoding", description="How lightmap textures hold their values in 8 bits",
                           items=ENCODING_ITEMS, default="AUTO")

    @classmethod
    def poll(cls, context):
        from .operators import poll_idle
        return poll_idle(cls, context)

    def execute(self, context):
        if not self.filepath:
            self.report({"ERROR"}, "no file path given")
            return {"CANCELLED"}
        try:
            info = export_gltf(context, self.filepath, self.mode, self.keep_lights, self.encoding)
        except (ValueError, OSError, RuntimeError) as e:
            self.report({"ERROR"}, f"Baked glTF export failed: {e}")
            return {"CANCELLED"}
        for w in info.warnings:
            print(f"photonbake: warning: {w}")
            self.report({"WARNING"}, w)
        for t in info.report.get("textures", []):
            print(f"photonbake: {t['object']}: {t['encoding']}, intensity {t['intensity']:.4g}, "
                  f"quantisation error {t['quantization_rel_rmse'] * 100:.3f} %")
        self.report({"INFO"}, summary(info))
        print(f"photonbake: {summary(info)}")
        return {"FINISHED"}


def menu_export(self, context):
    """File → Export → Baked glTF (photonbake)."""
    self.layout.operator(PHOTONBAKE_OT_export_gltf.bl_idname, text="Baked glTF (photonbake) (.glb)")


classes = (PHOTONBAKE_OT_export_gltf,)


def register():
    bpy.types.TOPBAR_MT_file_export.append(menu_export)


def unregister():
    bpy.types.TOPBAR_MT_file_export.remove(menu_export)
