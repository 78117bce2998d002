"""Scene builders and snapshots for the add-on tests (bpy data API, no operators)."""
import math
import os

import bpy
import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
SCRIPTS = os.path.join(ROOT, "scripts")


def principled(name, color=(0.8, 0.8, 0.8), **inputs):
    """A material whose Principled BSDF has `color` and the given inputs (by socket name, with
    spaces as underscores: Specular_IOR_Level=0.0)."""
    m = bpy.data.materials.new(name)
    if bpy.app.version < (5, 0, 0):
        m.use_nodes = True
    p = m.node_tree.nodes["Principled BSDF"]
    p.inputs["Base Color"].default_value = (*color, 1.0)
    p.inputs["Roughness"].default_value = 1.0
    p.inputs["Specular IOR Level"].default_value = 0.0
    for k, v in inputs.items():
        p.inputs[k.replace("_", " ")].default_value = v
    return m


def colour_mix(nt, blend, factor, a, b, into):
    """A colour Mix node (`blend`, `factor`) of `a` and `b` (output sockets, or RGB tuples as
    the inputs' values) linked into the input `into`."""
    mix = nt.nodes.new("ShaderNodeMix")
    mix.data_type, mix.blend_type = "RGBA", blend
    mix.inputs["Factor"].default_value = factor
    ins = {i.identifier: i for i in mix.inputs}
    for side, value in (("A_Color", a), ("B_Color", b)):
        if isinstance(value, tuple):
            ins[side].default_value = (*value, 1.0)
        elif value is not None:
            nt.links.new(value, ins[side])
    nt.links.new(next(o for o in mix.outputs if o.identifier == "Result_Color"), into)
    return mix


def _grid_uv(face_count, margin=2.0 / 64):
    """One square chart per face on a grid: a valid lightmap layout for quads."""
    n = math.ceil(math.sqrt(face_count))
    cell = 1.0 / n
    uvs = []
    for f in range(face_count):
        x0, y0 = (f % n) * cell + margin, (f // n) * cell + margin
        x1, y1 = x0 + cell - 2 * margin, y0 + cell - 2 * margin
        uvs.append([(x0, y0), (x1, y0), (x1, y1), (x0, y1)])
    return uvs


def mesh_object(name, verts, faces, material=None, lightmap=True, collection=None, smooth=False):
    """An object of quads with UV layers "UVMap" (0..1 per face) and, when `lightmap`, a
    "Lightmap" layer with one chart per face."""
    me = bpy.data.meshes.new(name)
    me.from_pydata(verts, [], faces)
    me.update()
    for poly in me.polygons:
        poly.use_smooth = smooth
    uv = me.uv_layers.new(name="UVMap")
    per_face = [[(0, 0), (1, 0), (1, 1), (0, 1)]] * len(faces)
    for poly, coords in zip(me.polygons, per_face):
        for k, li in enumerate(poly.loop_indices):
            uv.uv[li].vector = coords[k % 4]
    if lightmap:
        lm = me.uv_layers.new(name="Lightmap")
        for poly, coords in zip(me.polygons, _grid_uv(len(faces))):
            for k, li in enumerate(poly.loop_indices):
                lm.uv[li].vector = coords[k % 4]
    me.uv_layers.active = uv
    if material is not None:
        me.materials.append(material)
    ob = bpy.data.objects.new(name, me)
    (collection or bpy.context.scene.collection).objects.link(ob)
    return ob


def plane(name="Plane", size=4.0, z=0.0, material=None, lightmap=True, collection=None):
    h = size / 2
    return mesh_object(name, [(-h, -h, z), (h, -h, z), (h, h, z), (-h, h, z)], [(0, 1, 2, 3)], material,
                       lightmap, collection)


def box(name="Box", size=1.0, center=(0, 0, 0.5), material=None, lightmap=True, collection=None, inward=False):
    h = size / 2
    cx, cy, cz = center
    v = [(cx + x * h, cy + y * h, cz + z * h) for x, y, z in
         [(-1, -1, -1), (1, -1, -1), (1, 1, -1), (-1, 1, -1), (-1, -1, 1), (1, -1, 1), (1, 1, 1), (-1, 1, 1)]]
    faces = [(0, 3, 2, 1), (4, 5, 6, 7), (0, 1, 5, 4), (1, 2, 6, 5), (2, 3, 7, 6), (3, 0, 4, 7)]
    if inward:
        faces = [tuple(reversed(f)) for f in faces]
    return mesh_object(name, v, faces, material, lightmap, collection)


def light(kind, name=None, energy=100.0, location=(0, 0, 2), rotation=(0, 0, 0), **props):
    data = bpy.data.lights.new(name or kind.title(), kind)
    data.energy = energy
    for k, v in props.items():
        setattr(data, k, v)
    ob = bpy.data.objects.new(name or kind.title(), data)
    ob.location = location
    ob.rotation_euler = rotation
    bpy.context.scene.collection.objects.link(ob)
    return ob


def small_scene():
    """A 4 m floor and a box under a 200 W point light: a few seconds' draft bake at low res."""
    floor = plane("Floor", material=principled("floor", (0.8, 0.8, 0.8)))
    cube = box("Cube", 1.0, (0, 0, 0.5), material=principled("cube", (0.7, 0.2, 0.1)))
    lamp = light("POINT", "Lamp", 200.0, (0.5, -0.5, 2.5))
    bpy.context.view_layer.update()
    return floor, cube, lamp


def bake_target(nt, res, name="bake"):
    """A Non-Color float image `res` × `res` on an Image Texture node made active in `nt`, where
    Cycles' bake writes: (image, node)."""
    target = bpy.data.images.new(name, res, res, float_buffer=True)
    target.colorspace_settings.name = "Non-Color"
    node = nt.nodes.new("ShaderNodeTexImage")
    node.image = target
    nt.nodes.active = node
    return target, node


def cycles_on_cpu(samples):
    """Cycles on the CPU at `samples` per pixel, for a bake."""
    scene = bpy.context.scene
    scene.render.engine = "CYCLES"
    scene.cycles.samples = samples
    scene.cycles.device = "CPU"
    return scene


FAST = dict(photons=20000, caustic_photons=20000, direct_samples=4, supersampling=1)


def fast_bake(operators, context=None, resolution=16, progress=None, **kw):
    """A draft bake with few photons: seconds, for behaviour tests."""
    overrides = dict(FAST)
    overrides.update(kw.pop("overrides", {}))
    return operators.bake_scene(context or bpy.context, progress=progress, preset="DRAFT", overrides=overrides,
                                resolution=resolution, **kw)


# ---------------------------------------------------------------- snapshots

_SKIP_PROPS = {"rna_type", "location", "width", "height", "dimensions", "select", "show_options",
               "show_preview", "show_texture", "is_active_output", "internal_links", "location_absolute"}


def _value(v):
    if isinstance(v, bpy.types.ID):
        return ("ID", v.name_full)
    if hasattr(v, "__len__") and not isinstance(v, str):
        try:
            return tuple(round(float(x), 6) for x in v)
        except (TypeError, ValueError):
            return None
    if isinstance(v, float):
        return round(v, 6)
    return v


def node_tree_signature(nt):
    """Everything that makes up a node tree: nodes (name, type, settings, input defaults) and
    links."""
    if nt is None:
        return None
    nodes = []
    for n in sorted(nt.nodes, key=lambda n: n.name):
        props = []
        for p in n.bl_rna.properties:
            if p.identifier in _SKIP_PROPS or p.type == "COLLECTION":
                continue
            v = getattr(n, p.identifier, None)
            if p.type == "POINTER" and v is not None and not isinstance(v, bpy.types.ID):
                continue  # nested structs (mappings, image user): not what a bake could change
            props.append((p.identifier, _value(v)))
        inputs = [(s.identifier, _value(getattr(s, "default_value", None))) for s in n.inputs]
        nodes.append((n.name, n.bl_idname, tuple(props), tuple(inputs), n.is_active_output
                      if hasattr(n, "is_active_output") else None))
    links = sorted((l.from_node.name, l.from_socket.identifier, l.to_node.name, l.to_socket.identifier, l.is_muted)
                   for l in nt.links)
    return (tuple(nodes), tuple(links))


def slots_signature(ob):
    out = []
    for i, slot in enumerate(ob.material_slots):
        link = slot.link
        shown = slot.material.name_full if slot.material else None
        out.append((i, link, shown))
    data = tuple(m.name_full if m else None for m in ob.data.materials) if ob.type == "MESH" else ()
    return (tuple(out), data, ob.active_material_index)


def object_materials_at_object_level(ob):
    """The materials stored on the object itself (slot link OBJECT), read without changing them
    for good: the link is flipped and flipped back."""
    out = []
    for slot in ob.material_slots:
        link = slot.link
        slot.link = "OBJECT"
        out.append(slot.material.name_full if slot.material else None)
        slot.link = link
    return tuple(out)


def image_signature(img):
    px = None
    if img.has_data or img.source == "FILE":
        try:
            a = np.empty(len(img.pixels), np.float32)
            img.pixels.foreach_get(a)
            px = (a.shape[0], float(a.sum()))
        except RuntimeError:
            px = None
    return (img.name_full, img.filepath, img.source, img.packed_file is not None, tuple(img.size), px)


def file_signature(scene=None):
    """What a bake may change: images, materials (node trees), meshes' UV layers and material
    lists, objects' slots and photonbake properties, the scene's photonbake properties."""
    scene = scene or bpy.context.scene
    sig = {
        "images": sorted(image_signature(i) for i in bpy.data.images),
        "materials": sorted((m.name_full, node_tree_signature(m.node_tree), tuple(m.keys()))
                            for m in bpy.data.materials),
        "meshes": sorted((me.name_full, tuple((l.name, l.active, l.active_render) for l in me.uv_layers),
                          tuple(_uv_hash(l) for l in me.uv_layers),
                          tuple(m.name_full if m else None for m in me.materials)) for me in bpy.data.meshes),
        "objects": sorted((o.name_full, slots_signature(o), _pb_object(o)) for o in bpy.data.objects),
        "scene": _pb_scene(scene),
    }
    return sig


def _uv_hash(layer):
    a = np.empty(len(layer.uv) * 2, np.float32)
    layer.uv.foreach_get("vector", a)
    return float(np.round(a.astype(np.float64).sum(), 5))


def _pb_object(o):
    s = o.photonbake
    return (s.enabled, s.resolution, s.uv_layer, s.lightmap.name_full if s.lightmap else None,
            s.caustic_map.name_full if s.caustic_map else None, len(s.preview_slots))


def _pb_scene(scene):
    s = scene.photonbake
    out = []
    for p in s.bl_rna.properties:
        if p.identifier in ("rna_type", "status", "progress"):
            continue
        out.append((p.identifier, _value(getattr(s, p.identifier))))
    return tuple(out)


def texels_covered_twice(uv_tris: np.ndarray, res: int) -> int:
    """Texel centres strictly inside two or more triangles of a UV layout (M, 3, 2)."""
    count = np.zeros((res, res), np.int32)
    t = np.asarray(uv_tris, np.float64) * res
    for a, b, c in t:
        lo = np.floor(np.minimum(np.minimum(a, b), c) - 0.5).astype(int)
        hi = np.ceil(np.maximum(np.maximum(a, b), c) - 0.5).astype(int)
        lo = np.clip(lo, 0, res - 1)
        hi = np.clip(hi, 0, res - 1)
        xs, ys = np.meshgrid(np.arange(lo[0], hi[0] + 1) + 0.5, np.arange(lo[1], hi[1] + 1) + 0.5)
        p = np.stack([xs.ravel(), ys.ravel()], axis=1)
        d = (b[1] - c[1]) * (a[0] - c[0]) + (c[0] - b[0]) * (a[1] - c[1])
        if abs(d) < 1e-12:
            continue
        w0 = ((b[1] - c[1]) * (p[:, 0] - c[0]) + (c[0] - b[0]) * (p[:, 1] - c[1])) / d
        w1 = ((c[1] - a[1]) * (p[:, 0] - c[0]) + (a[0] - c[0]) * (p[:, 1] - c[1])) / d
        w2 = 1 - w0 - w1
        inside = (w0 > 1e-9) & (w1 > 1e-9) & (w2 > 1e-9)
        px = p[inside]
        count[(px[:, 1] - 0.5).astype(int), (px[:, 0] - 0.5).astype(int)] += 1
    return int((count > 1).sum())


def uv_triangles(ob, layer_name):
    """The UV layer `layer_name` of a mesh object as (M, 3, 2), per loop triangle."""
    me = ob.data
    me.calc_loop_triangles()
    tris = np.empty(len(me.loop_triangles) * 3, np.int32)
    me.loop_triangles.foreach_get("loops", tris)
    layer = me.uv_layers[layer_name]
    uv = np.empty(len(me.loops) * 2, np.float32)
    layer.uv.foreach_get("vector", uv)
    return uv.reshape(-1, 2)[tris].reshape(-1, 3, 2)
