"""The "Show baked lighting" toggle: preview copies on, the user's materials and slots restored
exactly off."""
import bpy
import pytest

import blender_helpers as h


def _scene(mod):
    """Objects covering the slot cases: a data-linked textured material, an object-linked
    material, a mesh shared by two objects, an object without material, an empty slot."""
    floor, cube, lamp = h.small_scene()
    img = bpy.data.images.new("albedo", 4, 4)
    tex_mat = floor.data.materials[0]
    nt = tex_mat.node_tree
    tex = nt.nodes.new("ShaderNodeTexImage")
    tex.image = img
    nt.links.new(tex.outputs["Color"], nt.nodes["Principled BSDF"].inputs["Base Color"])
    own = h.principled("object level", (0.1, 0.5, 0.9))
    cube.material_slots[0].link = "OBJECT"
    cube.material_slots[0].material = own
    twin = bpy.data.objects.new("Twin", cube.data)
    twin.location = (2.0, 0.0, 0.0)
    bpy.context.scene.collection.objects.link(twin)
    bare = h.box("Bare", 0.5, (-1.5, 1.0, 0.25))
    empty_slot = h.box("EmptySlot", 0.5, (1.5, 1.5, 0.25))
    empty_slot.data.materials.append(None)
    bpy.context.view_layer.update()
    return floor, cube, twin, bare, empty_slot


def _socket(node, identifier):
    return next(s for s in node.inputs if s.identifier == identifier)


def _object_level(ob):
    return h.object_materials_at_object_level(ob)


def _full_signature():
    sig = h.file_signature()
    sig["object level"] = sorted((o.name, _object_level(o)) for o in bpy.data.objects if o.type == "MESH")
    return sig


def test_toggle_on_shows_the_bake_and_off_restores_everything(mod):
    objects = _scene(mod)
    h.fast_bake(mod.operators)
    for ob in objects:
        assert ob.photonbake.lightmap is not None, ob.name
    before = _full_signature()
    originals = {m.name for m in bpy.data.materials}

    bpy.context.scene.photonbake.show_baked = True
    # Each baked object shows per-object copies (the originals are checked in the next test).
    copies = [m for m in bpy.data.materials if m.name.endswith(".pbpreview")]
    assert len(copies) == sum(max(1, len(o.material_slots)) for o in objects)
    for ob in objects:
        assert ob.material_slots, ob.name
        for slot in ob.material_slots:
            m = slot.material
            assert m is not None and m.name.endswith(f".{ob.name}.pbpreview"), (ob.name, m and m.name)
            assert slot.link == "OBJECT"
            nt = m.node_tree
            outs = [n for n in nt.nodes if n.bl_idname == "ShaderNodeOutputMaterial"]
            assert len(outs) == 1
            shader = outs[0].inputs["Surface"].links[0].from_node
            assert shader.bl_idname == "ShaderNodeEmission"
            images = {n.image.name for n in nt.nodes if n.bl_idname == "ShaderNodeTexImage" and n.image}
            assert ob.photonbake.lightmap.name in images
            uvmaps = [n.uv_map for n in nt.nodes if n.bl_idname == "ShaderNodeUVMap"]
            assert uvmaps == ["Lightmap"]
    floor_copy = objects[0].material_slots[0].material
    a = _socket(floor_copy.node_tree.nodes["photonbake times base colour"], "A_Color")
    assert a.links[0].from_node.bl_idname == "ShaderNodeTexImage"  # the albedo texture
    assert a.links[0].from_node.image.name == "albedo"
    cube_copy = objects[1].material_slots[0].material
    a = _socket(cube_copy.node_tree.nodes["photonbake times base colour"], "A_Color")
    assert tuple(a.default_value)[:3] == pytest.approx((0.1, 0.5, 0.9))
    # Twin shares Cube's mesh: the mesh's own material list is untouched by the copies.
    assert bpy.data.objects["Cube"].data.materials[0].name == "cube"

    bpy.context.scene.photonbake.show_baked = False
    after = _full_signature()
    for key in before:
        if key != "scene":
            assert after[key] == before[key], key
    assert not [m for m in bpy.data.materials if m.name.endswith(".pbpreview")]
    assert {m.name for m in bpy.data.materials} == originals


def test_user_materials_are_never_edited_while_previewing(mod):
    _scene(mod)
    h.fast_bake(mod.operators)
    trees = {m.name: h.node_tree_signature(m.node_tree) for m in bpy.data.materials}
    bpy.context.scene.photonbake.show_baked = True
    for name, sig in trees.items():
        assert h.node_tree_signature(bpy.data.materials[name].node_tree) == sig, name


def test_preview_survives_save_and_reload_and_still_restores(mod, tmp_path):
    _scene(mod)
    h.fast_bake(mod.operators)
    before = _full_signature()
    bpy.context.scene.photonbake.show_baked = True
    path = str(tmp_path / "preview.blend")
    bpy.ops.wm.save_as_mainfile(filepath=path)
    bpy.ops.wm.open_mainfile(filepath=path)
    assert bpy.context.scene.photonbake.show_baked
    assert any(m.name.endswith(".pbpreview") for m in bpy.data.materials)
    bpy.context.scene.photonbake.show_baked = False
    after = _full_signature()
    for key in ("materials", "meshes", "objects", "object level"):
        assert after[key] == before[key], key
    assert not any(m.name.endswith(".pbpreview") for m in bpy.data.materials)


def test_rebaking_while_previewing_bakes_the_users_materials(mod):
    _scene(mod)
    h.fast_bake(mod.operators)
    bpy.context.scene.photonbake.show_baked = True
    ex = mod.extract.extract(bpy.context)
    names = {r.surface.name for r in ex.materials}
    assert not any(n.endswith(".pbpreview") for n in names), names
    assert not any("Emission" in w for w in ex.warnings)
    info = h.fast_bake(mod.operators)
    assert not any("Emission" in w for w in info.warnings)
    # The preview was rebuilt for the new bake and still restores.
    assert all(s.material.name.endswith(".pbpreview") for s in bpy.data.objects["Floor"].material_slots)
    bpy.context.scene.photonbake.show_baked = False
    assert not any(m.name.endswith(".pbpreview") for m in bpy.data.materials)


def test_a_duplicate_made_while_previewing_gets_the_source_material_back(mod):
    floor, cube, *_ = _scene(mod)
    h.fast_bake(mod.operators)
    bpy.context.scene.photonbake.show_baked = True
    dup = floor.copy()
    dup.photonbake.preview_slots.clear()
    bpy.context.scene.collection.objects.link(dup)
    assert dup.material_slots[0].material.name.endswith(".pbpreview")
    bpy.context.scene.photonbake.show_baked = False
    assert dup.material_slots[0].material.name == "floor"
