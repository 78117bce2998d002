"""Blender scene → plain records → `photonbake.Scene`.

What renders is what is baked: the evaluated depsgraph's object instances (modifiers, geometry
nodes and instancing applied), less whatever render visibility hides (the object's or a
collection's "Disable in Renders", collections excluded from the view layer). Objects hidden only
in the viewport still render, so they are read from their original data. Positions and normals
are world space (matrix_world) in Blender's units; the engine takes them as they are.

The records (`MeshRecord`, `LightRecord`, the material list) are plain data kept beside the
scene, so tests can check the extraction and `apply` can write generated UVs back.
"""
from dataclasses import dataclass, field
from typing import Any, Dict, List, Optional

import bpy
import numpy as np
import photonbake

from . import convert, naming, node_walk

GEOMETRY_TYPES = {"MESH", "CURVE", "SURFACE", "FONT", "META"}
MAX_UV_LAYERS = 8


def uses_nodes(idblock) -> bool:
    """Whether a material or world is shaded by its node tree (always, from Blender 5.0 on)."""
    if bpy.app.version >= (5, 0, 0):
        return idblock.node_tree is not None
    return bool(idblock.use_nodes) and idblock.node_tree is not None


@dataclass
class MeshRecord:
    name: str
    #: The original object, for apply (None for instances, which get no lightmap).
    object_name: Optional[str]
    positions: np.ndarray
    indices: np.ndarray
    normals: Optional[np.ndarray]
    uv: Optional[np.ndarray]
    lightmap_uv: Optional[np.ndarray]
    material_indices: np.ndarray
    resolution: int
    bake: bool
    uv_layer: str
    #: Multiplies the scene's texel density (when `resolution` is 0).
    lightmap_scale: float = 1.0
    #: The polygon of every triangle, (M,): an unwrap keeps each polygon in one chart.
    polygons: Optional[np.ndarray] = None
    #: The engine unwraps this mesh; apply writes the result back as `uv_layer`.
    unwrap: bool = False
    #: Face corner (loop) of every triangle corner, (M, 3), in the order given to the engine.
    tri_corners: Optional[np.ndarray] = None
    corner_count: int = 0
    mesh_name: str = ""
    #: Linear RGB per vertex multiplying the base colour (a material's colour attribute), (N, 3).
    colors: Optional[np.ndarray] = None

    def arguments(self) -> dict:
        return dict(name=self.name, positions=self.positions, indices=self.indices, normals=self.normals,
                    uv=self.uv, lightmap_uv=self.lightmap_uv, material_indices=self.material_indices,
                    resolution=self.resolution or None, bake=self.bake, lightmap_scale=self.lightmap_scale,
                    polygons=self.polygons, colors=self.colors)


@dataclass
class LightRecord:
    kind: str  # point, spot, sun, area
    name: str
    arguments: Dict[str, Any]


@dataclass
class MaterialRecord:
    surface: node_walk.Surface
    texture: Optional[np.ndarray] = None  # (H, W, 4) linear, row 0 at the top
    #: `alpha_texture`, `metallic_texture`, `roughness_texture`: (H, W) channels, row 0 at the top;
    #: `normal_texture`: the normal map's (H, W, 3|4) stored values.
    channels: Dict[str, np.ndarray] = field(default_factory=dict)

    @property
    def samples_uv(self) -> bool:
        """Whether the engine samples a texture of this material at the mesh's UVs."""
        return self.texture is not None or any(k in self.channels for k in ("alpha_texture", "normal_texture", "metallic_texture", "roughness_texture"))


@dataclass
class Extraction:
    meshes: List[MeshRecord] = field(default_factory=list)
    materials: List[MaterialRecord] = field(default_factory=list)
    lights: List[LightRecord] = field(default_factory=list)
    world: Optional[tuple] = None  # (color, strength)
    #: The world's equirectangular radiance, (H, W, 3|4) linear, row 0 at the top.
    world_image: Optional[np.ndarray] = None
    warnings: List[str] = field(default_factory=list)

    def mesh(self, name: str) -> MeshRecord:
        for m in self.meshes:
            if m.name == name:
                return m
        raise KeyError(name)

    @property
    def baked(self) -> List[MeshRecord]:
        return [m for m in self.meshes if m.bake]

    def scene(self) -> "photonbake.Scene":
        """The engine scene of these records (ValueError names the object at fault)."""
        s = photonbake.Scene()
        for m in self.materials:
            s.add_material(base_color_texture=m.texture, **m.channels, **m.surface.arguments())
        for m in self.meshes:
            s.add_mesh(**m.arguments())
        add = {"point": s.add_point_light, "spot": s.add_spot_light, "sun": s.add_sun_light, "area": s.add_area_light}
        for light in self.lights:
            add[light.kind](name=light.name, **light.arguments)
        if self.world is not None:
            s.set_world(*self.world, image=self.world_image)
        return s


# ---------------------------------------------------------------- visibility


def renderable_objects(view_layer) -> set:
    """Pointers of the objects that the view layer renders: in a collection that is neither
    excluded nor disabled in renders (along the whole path), and not disabled in renders itself."""
    out = set()

    def walk(lc):
        if lc.exclude or lc.collection.hide_render:
            return
        for o in lc.collection.objects:
            if not o.hide_render:
                out.add(o.as_pointer())
        for child in lc.children:
            walk(child)

    walk(view_layer.layer_collection)
    return out


# ---------------------------------------------------------------- materials


class _Materials:
    """Engine materials, one per Blender material, textures read once per image."""

    def __init__(self, ex: Extraction):
        self.ex = ex
        self.index: Dict[Any, int] = {}
        self.pixels: Dict[int, Optional[np.ndarray]] = {}
        self.reported = set()

    def pixels_of(self, image, owner) -> Optional[np.ndarray]:
        """An image's linear pixels (H, W, 3|4), row 0 at the top, read once per image; None
        (and a warning naming `owner`, e.g. "material 'M'") when it has none."""
        key = image.as_pointer()
        if key in self.pixels:
            return self.pixels[key]
        px = None
        loaded = image.has_data or _load(image)
        if not loaded or image.size[0] == 0 or image.size[1] == 0:
            self.ex.warnings.append(
                f"{owner}: image '{image.name}' has no pixels (missing file?); the plain value is used in its place")
        else:
            w, h = image.size[0], image.size[1]
            channels = image.channels
            flat = np.empty(w * h * channels, np.float32)
            image.pixels.foreach_get(flat)
            px = convert.pixels_top_down(flat, w, h, channels)
            if channels < 3:
                px = np.repeat(px[:, :, :1], 3, axis=2)
            elif channels > 4:
                px = px[:, :, :4]
            space = image.colorspace_settings.name
            if not image.is_float and not image.colorspace_settings.is_data and "linear" not in space.lower():
                if space not in ("sRGB", "Non-Color"):
                    self.ex.warnings.append(
                        f"image '{image.name}': colour space '{space}' is read as sRGB")
                px = convert.srgb_to_linear(px)
        self.pixels[key] = px
        return px

    def add(self, mat) -> int:
        # The preview toggle's copies stand for the user's materials: bake those.
        if mat is not None and mat.get(naming.TAG) == "preview":
            mat = mat.get("photonbake_source")
        key = None if mat is None else mat.as_pointer()
        if key in self.index:
            return self.index[key]
        surface = node_walk.read_material(mat, uses_nodes(mat) if mat is not None else False)
        texture = None
        if surface.texture is not None:
            texture = self.pixels_of(surface.texture, f"material '{surface.name}'")
            if texture is None:
                surface.texture = None
        channels = {}
        for key, image, channel in surface.channel_sources():
            px = self.pixels_of(image, f"material '{surface.name}'")
            if px is None:
                if key == "alpha_texture":
                    surface.alpha_mode = "OPAQUE"
                continue
            if channel >= px.shape[2]:
                # An image without alpha reads as alpha 1 (Blender's Alpha output).
                channels[key] = np.ones(px.shape[:2], np.float32)
            else:
                channels[key] = np.ascontiguousarray(px[:, :, channel])
        if surface.normal_map is not None:
            px = self.pixels_of(surface.normal_map, f"material '{surface.name}'")
            if px is None:
                surface.normal_map = None
            else:
                channels["normal_texture"] = px
        for w in surface.warnings:
            if w not in self.reported:
                self.reported.add(w)
                self.ex.warnings.append(w)
        self.ex.materials.append(MaterialRecord(surface, texture, channels))
        self.index[key] = len(self.ex.materials) - 1
        return self.index[key]


def _load(image) -> bool:
    try:
        image.pixels[0]
    except (IndexError, RuntimeError):
        return False
    return image.has_data


# ---------------------------------------------------------------- meshes


def _foreach(collection, attr, dtype, width, count=None) -> np.ndarray:
    n = len(collection) if count is None else count
    a = np.empty(n * width, dtype)
    if n:
        collection.foreach_get(attr, a)
    return a.reshape(n, width) if width > 1 else a


def _uv_of(me, name) -> Optional[np.ndarray]:
    layer = me.uv_layers.get(name)
    if layer is None:
        return None
    return _foreach(layer.uv, "vector", np.float32, 2, len(me.loops))


def _corner_colors(ex: Extraction, me, name, table, tri, tri_mat, corner_vertex) -> Optional[np.ndarray]:
    """Linear RGB per face corner (L, 3) of the colour attribute the object's materials multiply
    their base colour by, white on the faces of materials that do not; None when none does."""
    wanted = [ex.materials[k].surface.color_attribute for k in table]
    names = list(dict.fromkeys(w for w in wanted if w is not None))
    if not names:
        return None
    if len(names) > 1:
        ex.warnings.append(f"object '{name}': its materials use different colour attributes "
                           f"({', '.join(n or '(render)' for n in names)}); '{names[0] or '(render)'}' is used for all")
    attrs = me.color_attributes
    if names[0]:
        layer = attrs.get(names[0])
    else:
        index = getattr(attrs, "render_color_index", -1)
        layer = attrs[index] if 0 <= index < len(attrs) else (attrs[0] if len(attrs) else None)
    if layer is None or layer.domain not in ("POINT", "CORNER"):
        ex.warnings.append(f"object '{name}': colour attribute '{names[0] or '(render)'}' of its material is "
                           "missing (or not on points or corners); white is used")
        return None
    count = len(me.vertices) if layer.domain == "POINT" else len(me.loops)
    rgba = _foreach(layer.data, "color", np.float32, 4, count)  # linear for byte and float colours
    rgb = rgba[:, :3]
    if layer.domain == "POINT":
        rgb = rgb[corner_vertex]
    rgb = np.ascontiguousarray(rgb, np.float32)
    uses = np.asarray([w is not None for w in wanted])[np.clip(tri_mat, 0, len(table) - 1)]
    rgb[tri[~uses].ravel()] = 1.0
    return rgb


def _render_uv_name(me) -> Optional[str]:
    for layer in me.uv_layers:
        if layer.active_render:
            return layer.name
    return me.uv_layers[0].name if len(me.uv_layers) else None


def _same_topology(a, b) -> bool:
    if len(a.loops) != len(b.loops) or len(a.polygons) != len(b.polygons):
        return False
    return np.array_equal(_foreach(a.loops, "vertex_index", np.int32, 1), _foreach(b.loops, "vertex_index", np.int32, 1))


class _Context:
    def __init__(self, ex, resolution, materials):
        self.ex = ex
        self.resolution = resolution
        self.materials = materials
        self.claimed_meshes: Dict[int, str] = {}  # mesh pointer -> object unwrapping it


def _add_geometry(c: _Context, me, name, original, matrix_world, slots, blocker):
    """One evaluated mesh `me` of object `original` as a MeshRecord; a `blocker` (an instance or
    a linked object) blocks and bounces light but gets no lightmap."""
    ex = c.ex
    me.calc_loop_triangles()
    m_count = len(me.loop_triangles)
    if m_count == 0:
        return
    tri = _foreach(me.loop_triangles, "loops", np.int32, 3)
    tri_mat = _foreach(me.loop_triangles, "material_index", np.int32, 1)
    tri_poly = _foreach(me.loop_triangles, "polygon_index", np.int32, 1)
    corner_vertex = _foreach(me.loops, "vertex_index", np.int32, 1)
    co = _foreach(me.vertices, "co", np.float32, 3)
    mw = convert.matrix(matrix_world)
    settings = original.photonbake
    uv_layer = settings.uv_layer or naming.DEFAULT_UV_LAYER

    # Materials of the slots (the evaluated object's, so object-linked materials count).
    table = [c.materials.add(s.material) for s in slots] or [c.materials.add(None)]
    mat_idx = np.asarray(table, np.uint32)[np.clip(tri_mat, 0, len(table) - 1)]

    # Normals: none for an all-flat mesh (the engine uses face normals and the vertices stay
    # shared), corner normals otherwise.
    smooth = _foreach(me.polygons, "use_smooth", bool, 1)
    normals = None
    if smooth.any() or me.has_custom_normals:
        normals = _foreach(me.corner_normals, "vector", np.float32, 3, len(me.loops))

    # Texture UVs, only when a material of the object samples a texture.
    uv = None
    wanted = []
    for k in dict.fromkeys(table):
        rec = ex.materials[k]
        if rec.samples_uv:
            wanted.append(rec.surface.texture_uv or _render_uv_name(me) or "")
    wanted = list(dict.fromkeys(wanted))
    if wanted:
        if len(wanted) > 1:
            ex.warnings.append(f"object '{name}': its textures use different UV maps ({', '.join(wanted)}); "
                               f"'{wanted[0]}' is used for all")
        uv = _uv_of(me, wanted[0])
        if uv is None:
            ex.warnings.append(f"object '{name}': UV map '{wanted[0]}' of its texture is missing; the texture's "
                               "corner pixel is used")

    bake = bool(settings.enabled) and not blocker
    lightmap_uv = _uv_of(me, uv_layer) if bake else None
    unwrap = bake and lightmap_uv is None
    if unwrap:
        reason = None
        data = original.data if original.type == "MESH" else None
        if data is None:
            reason = f"it is a {original.type.lower()}, which has no UV layers to write into"
        elif data.library is not None:
            reason = "its mesh is linked from a library"
        elif len(data.uv_layers) >= MAX_UV_LAYERS:
            reason = f"its mesh already has {MAX_UV_LAYERS} UV layers"
        elif not _same_topology(me, data):
            reason = "its modifiers change the topology, so an unwrap of the result cannot be stored on the mesh"
        elif data.as_pointer() in c.claimed_meshes:
            reason = (f"it shares mesh '{data.name}' with '{c.claimed_meshes[data.as_pointer()]}', which is "
                      "unwrapped in this bake; bake again to give it the new layer")
        if reason is not None:
            ex.warnings.append(f"object '{name}': no UV layer '{uv_layer}' and {reason}: add a '{uv_layer}' UV "
                               "layer (e.g. Lightmap Pack); it blocks light but gets no lightmap")
            bake = unwrap = False
        else:
            c.claimed_meshes[data.as_pointer()] = name

    colors = _corner_colors(ex, me, name, table, tri, tri_mat, corner_vertex)
    flip = convert.mirrors(mw)
    tri = convert.wind(tri, flip)
    rep, vertex_of_corner = convert.split_corners(corner_vertex, normals, uv, lightmap_uv, colors)
    positions = convert.transform_points(co[corner_vertex[rep]], mw)
    if not np.isfinite(positions).all():
        raise ValueError(f"object '{name}': its evaluated geometry has non-finite positions")
    rec = MeshRecord(
        name=name,
        object_name=None if blocker else original.name,
        positions=positions,
        indices=vertex_of_corner[tri].astype(np.uint32),
        normals=None if normals is None else convert.transform_normals(normals[rep], mw),
        uv=None if uv is None else uv[rep],
        lightmap_uv=None if lightmap_uv is None else lightmap_uv[rep],
        material_indices=mat_idx,
        resolution=int(c.resolution or settings.resolution),
        bake=bake,
        uv_layer=uv_layer,
        lightmap_scale=float(settings.lightmap_scale),
        polygons=tri_poly.astype(np.uint32) if unwrap else None,
        unwrap=unwrap,
        tri_corners=tri.astype(np.int64) if bake else None,
        corner_count=len(me.loops),
        mesh_name=original.data.name if original.type == "MESH" else "",
        colors=None if colors is None else colors[rep],
    )
    ex.meshes.append(rec)


def _geometry_of(c, ob, original, name, matrix_world, blocker):
    try:
        me = ob.to_mesh()
    except RuntimeError:
        me = None
    if me is None:
        return
    try:
        _add_geometry(c, me, name, original, matrix_world, ob.material_slots, blocker)
    finally:
        ob.to_mesh_clear()


# ---------------------------------------------------------------- lights


def _light(ex: Extraction, ob, name, matrix_world):
    light = ob.data
    mw = convert.matrix(matrix_world)
    power = float(light.energy) * 2.0 ** float(getattr(light, "exposure", 0.0))
    color = tuple(float(x) for x in light.color)
    if getattr(light, "use_temperature", False):
        t = light.temperature_color
        color = (color[0] * t[0], color[1] * t[1], color[2] * t[2])
    if power <= 0.0 or max(color) <= 0.0:
        return
    if not getattr(light, "normalize", True):
        if light.type == "AREA":
            power *= convert.area_light_area(mw, light.shape, light.size, light.size_y)
        else:
            ex.warnings.append(f"light '{name}': 'Normalize' off is only understood for area lights; baked normalised")
    if light.type in ("POINT", "SPOT") and light.shadow_soft_size > 0.0 and not getattr(light, "use_soft_falloff", True):
        # Cycles then lights as a sphere; the engine's lamp is Blender's default, a disk facing
        # the lit point, which gives d²/(d² + r²) of the sphere's light at distance d.
        ex.warnings.append(f"light '{name}': 'Soft Falloff' off (a sphere light) is baked with soft falloff")
    if light.type == "POINT":
        ex.lights.append(LightRecord("point", name, dict(
            position=convert.position_of(mw), power=power, color=color, radius=float(light.shadow_soft_size))))
    elif light.type == "SPOT":
        if getattr(light, "use_square", False):
            ex.warnings.append(f"light '{name}': a square spot cone is baked as a round one")
        ex.lights.append(LightRecord("spot", name, dict(
            position=convert.position_of(mw), direction=convert.direction_of(mw), power=power,
            spot_size=float(light.spot_size), spot_blend=float(light.spot_blend), color=color,
            radius=float(light.shadow_soft_size))))
    elif light.type == "SUN":
        ex.lights.append(LightRecord("sun", name, dict(
            direction=convert.direction_of(mw), strength=power, color=color, angle=float(light.angle))))
    elif light.type == "AREA":
        ex.lights.append(LightRecord("area", name, dict(
            matrix=mw.tolist(), shape=light.shape, size_x=float(light.size), size_y=float(light.size_y),
            power=power, color=color)))
    else:
        ex.warnings.append(f"light '{name}': type {light.type} is not supported; left out")


# ---------------------------------------------------------------- the scene


def extract(context, resolution: Optional[int] = None) -> Extraction:
    """Reads the scene of `context` (its view layer's evaluated depsgraph). `resolution`, when
    given, replaces every object's own lightmap resolution."""
    ex = Extraction()
    # Edits through the Python API do not always tag what they change (removing a UV layer, say);
    # tag every mesh so that the evaluated copies are current.
    for ob in context.view_layer.objects:
        if ob.type in GEOMETRY_TYPES and ob.data is not None:
            ob.data.update_tag()
    depsgraph = context.evaluated_depsgraph_get()
    renderable = renderable_objects(context.view_layer)
    c = _Context(ex, resolution, _Materials(ex))
    seen = set()
    instance_count = {}
    for inst in depsgraph.object_instances:
        ob = inst.object
        original = ob.original
        if inst.is_instance:
            parent = inst.parent.original
            if parent.as_pointer() not in renderable or original.hide_render:
                continue
            k = instance_count.get(parent.name_full, 0) + 1
            instance_count[parent.name_full] = k
            name = f"{parent.name_full}/{original.name_full}#{k}"
        else:
            if original.as_pointer() not in renderable:
                continue
            if ob.is_instancer and not original.show_instancer_for_render:
                seen.add(original.as_pointer())
                continue
            name = original.name_full
            seen.add(original.as_pointer())
        mw = inst.matrix_world.copy()
        if ob.type == "LIGHT":
            _light(ex, ob, name, mw)
        elif ob.type in GEOMETRY_TYPES:
            blocker = inst.is_instance or original.library is not None
            if not inst.is_instance and original.library is not None and original.photonbake.enabled:
                ex.warnings.append(f"object '{name}' is linked from a library: it blocks light but gets no lightmap")
            _geometry_of(c, ob, original, name, mw, blocker)

    # Objects hidden in the viewport are not in the viewport's depsgraph but still render.
    for ob in context.scene.objects:
        if ob.as_pointer() in seen or ob.as_pointer() not in renderable:
            continue
        if ob.type not in GEOMETRY_TYPES | {"LIGHT"}:
            continue
        if ob.type == "LIGHT":
            _light(ex, ob, ob.name_full, ob.matrix_world.copy())
            continue
        if len(ob.modifiers):
            ex.warnings.append(f"object '{ob.name}' is hidden in the viewport, so its modifiers are not applied "
                               "(unhide it to bake them)")
        _geometry_of(c, ob, ob, ob.name_full, ob.matrix_world.copy(), blocker=ob.library is not None)

    world = context.scene.world
    color, strength, warnings, image = node_walk.read_world(world, uses_nodes(world) if world is not None else False)
    ex.warnings.extend(warnings)
    if image is not None:
        ex.world_image = c.materials.pixels_of(image, f"world '{world.name}'")
    if strength > 0.0 and max(color) > 0.0 and (image is None or ex.world_image is not None):
        ex.world = (tuple(color), float(strength))
    ex.meshes.sort(key=lambda m: m.name)
    return ex
