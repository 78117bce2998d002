"""The "Show baked lighting" toggle (`scene.photonbake.show_baked`).

The user's materials are never edited. Turning the toggle on gives every baked object, slot by
slot, a preview copy of its material (`<material>.<object>.pbpreview`, made with `copy()`), in
which base colour × (lightmap + caustic map), sampled on the lightmap UV layer, drives an
Emission shader into the only Material Output: what Material Preview and EEVEE's Rendered mode
then show is the bake. The copies are assigned through the object's slots (linked to the object),
and what each slot held before (its link mode and the object's own material in it) is recorded on
the object, in the .blend. Turning the toggle off restores every slot from that record and
deletes the copies.
"""
import bpy

from . import naming, node_walk

PREVIEW = "preview"
SOURCE = "photonbake_source"
FRAME = "photonbake preview"


def _limit():
    return naming.id_name_limit(bpy.app.version)


def _new_node(nt, kind, name, location):
    n = nt.nodes.new(kind)
    n.name = n.label = name
    n.location = location
    return n


def _in(node, identifier):
    """An input socket by identifier (several Mix node inputs share a name)."""
    return next(s for s in node.inputs if s.identifier == identifier)


def _out(node, identifier):
    return next(s for s in node.outputs if s.identifier == identifier)


def _base_color_output(nt):
    """The socket to multiply the lighting with: the Base Color texture's Color output when the
    Principled BSDF has one, else None (the plain colour is used)."""
    p = node_walk.principled_of(nt)
    if p is None:
        return None
    sock = p.inputs["Base Color"]
    if not sock.is_linked:
        return None
    src = node_walk._source(sock)
    if src is not None and src.node.bl_idname == node_walk.IMAGE and src.node.image is not None:
        return src
    return None


def _plain_color(material):
    from .extract import uses_nodes
    s = node_walk.read_material(material, uses_nodes(material) if material is not None else False)
    return (*s.base_color, 1.0)


def build_preview(source, obj):
    """A preview copy of `source` (None: Blender's default surface) for `obj`."""
    settings = obj.photonbake
    name = naming.preview_material_name(source.name if source is not None else "Material", obj.name, _limit())
    if source is not None:
        mat = source.copy()
        mat.name = name
    else:
        mat = bpy.data.materials.new(name)
    if bpy.app.version < (5, 0, 0):
        mat.use_nodes = True
    mat[naming.TAG] = PREVIEW
    if source is not None:
        mat[SOURCE] = source
    mat.use_fake_user = False
    nt = mat.node_tree
    texture_out = _base_color_output(nt)
    color = _plain_color(source)
    for n in [n for n in nt.nodes if n.bl_idname == "ShaderNodeOutputMaterial"]:
        nt.nodes.remove(n)
    x0 = max((n.location.x for n in nt.nodes), default=0.0) + 300.0
    uv = _new_node(nt, "ShaderNodeUVMap", "photonbake UV", (x0, -400))
    uv.uv_map = settings.uv_layer
    lm = _new_node(nt, "ShaderNodeTexImage", "photonbake lightmap", (x0 + 200, -300))
    lm.image = settings.lightmap
    lm.interpolation = "Linear"
    lm.extension = "EXTEND"
    nt.links.new(uv.outputs["UV"], lm.inputs["Vector"])
    light = lm.outputs["Color"]
    if settings.caustic_map is not None:
        cm = _new_node(nt, "ShaderNodeTexImage", "photonbake caustics", (x0 + 200, -600))
        cm.image = settings.caustic_map
        cm.interpolation = "Linear"
        cm.extension = "EXTEND"
        nt.links.new(uv.outputs["UV"], cm.inputs["Vector"])
        add = _new_node(nt, "ShaderNodeMix", "photonbake add caustics", (x0 + 500, -400))
        add.data_type = "RGBA"
        add.blend_type = "ADD"
        add.clamp_result = False
        _in(add, "Factor_Float").default_value = 1.0
        nt.links.new(lm.outputs["Color"], _in(add, "A_Color"))
        nt.links.new(cm.outputs["Color"], _in(add, "B_Color"))
        light = _out(add, "Result_Color")
    mul = _new_node(nt, "ShaderNodeMix", "photonbake times base colour", (x0 + 700, -200))
    mul.data_type = "RGBA"
    mul.blend_type = "MULTIPLY"
    mul.clamp_result = False
    _in(mul, "Factor_Float").default_value = 1.0
    if texture_out is not None:
        nt.links.new(texture_out, _in(mul, "A_Color"))
    else:
        _in(mul, "A_Color").default_value = color
    nt.links.new(light, _in(mul, "B_Color"))
    em = _new_node(nt, "ShaderNodeEmission", "photonbake emission", (x0 + 900, -200))
    em.inputs["Strength"].default_value = 1.0
    nt.links.new(_out(mul, "Result_Color"), em.inputs["Color"])
    out = _new_node(nt, "ShaderNodeOutputMaterial", "photonbake output", (x0 + 1100, -200))
    out.target = "ALL"
    nt.links.new(em.outputs["Emission"], out.inputs["Surface"])
    out.is_active_output = True
    return mat


def _previewable(obj) -> bool:
    s = obj.photonbake
    return (obj.type == "MESH" and obj.library is None and s.lightmap is not None
            and obj.data.uv_layers.get(s.uv_layer) is not None)


def enable_object(obj) -> bool:
    """Gives `obj` its preview copies (once); records what its slots held."""
    records = obj.photonbake.preview_slots
    if len(records) or not _previewable(obj):
        return False
    if len(obj.material_slots) == 0:
        obj.data.materials.append(None)
        added = True
    else:
        added = False
    for i, slot in enumerate(obj.material_slots):
        rec = records.add()
        rec.index = i
        rec.link = slot.link
        rec.added = added
        shown = slot.material
        if slot.link != "OBJECT":
            slot.link = "OBJECT"
        rec.object_material = slot.material
        copy = build_preview(shown, obj)
        rec.preview = copy
        slot.material = copy
    return True


def disable_object(obj):
    """Restores the slots of `obj` from its record and forgets the record."""
    records = obj.photonbake.preview_slots
    if not len(records):
        return
    slots = obj.material_slots
    added = any(r.added for r in records)
    for rec in reversed(list(records)):
        if rec.index < len(slots):
            slot = slots[rec.index]
            slot.link = "OBJECT"
            slot.material = rec.object_material
            slot.link = rec.link
    records.clear()
    if added and len(obj.material_slots):
        _remove_last_slot(obj)


def _remove_last_slot(obj):
    """Removes the slot `enable_object` added to an object that had none: from the object and its
    mesh (popping the mesh's list alone leaves the object with an empty slot)."""
    active = obj.active_material_index
    obj.active_material_index = len(obj.material_slots) - 1
    with bpy.context.temp_override(object=obj, active_object=obj):
        if bpy.ops.object.material_slot_remove.poll():
            bpy.ops.object.material_slot_remove()
        else:
            obj.data.materials.pop()
    obj.active_material_index = min(active, max(len(obj.material_slots) - 1, 0))


def _is_preview(mat) -> bool:
    return mat is not None and mat.get(naming.TAG) == PREVIEW


def remove_copies():
    """Deletes every preview copy; a slot still showing one (a duplicate of a previewed object,
    say) gets the copy's source material back first."""
    copies = [m for m in bpy.data.materials if _is_preview(m)]
    if not copies:
        return
    for obj in bpy.data.objects:
        if obj.library is not None:
            continue
        for slot in obj.material_slots:
            if _is_preview(slot.material):
                slot.material = slot.material.get(SOURCE)
    for me in bpy.data.meshes:
        if me.library is not None:
            continue
        for i, m in enumerate(me.materials):
            if _is_preview(m):
                me.materials[i] = m.get(SOURCE)
    for m in copies:
        bpy.data.materials.remove(m)


def enable(scene):
    """Previews every baked object of `scene`; on any failure, everything is restored."""
    count = 0
    try:
        for obj in scene.objects:
            count += enable_object(obj)
    except Exception:
        disable(scene)
        raise
    return count


def disable(scene=None):
    for obj in bpy.data.objects:
        if obj.library is None:
            disable_object(obj)
    remove_copies()


def refresh(scene):
    """Rebuilds the preview (after a bake), when it is on."""
    if scene.photonbake.show_baked:
        disable(scene)
        enable(scene)


def on_toggle(settings, context):
    """Update callback of `scene.photonbake.show_baked`."""
    scene = settings.id_data
    if settings.show_baked:
        try:
            enable(scene)
        except Exception:
            import traceback
            traceback.print_exc()
            settings.show_baked = False  # everything was restored; say so
    else:
        disable(scene)
