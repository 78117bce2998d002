"""Extraction: what renders is what is baked, in world space, with materials, lights and the
world read as the engine takes them."""
import math

import bpy
import numpy as np
import pytest

import blender_helpers as h


def _extract(mod, **kw):
    bpy.context.view_layer.update()
    return mod.extract.extract(bpy.context, **kw)


def test_render_visibility_decides_what_is_baked(mod):
    h.plane("Visible")
    hidden = h.plane("HideRender", z=1)
    hidden.hide_render = True
    excluded = bpy.data.collections.new("Excluded")
    bpy.context.scene.collection.children.link(excluded)
    h.plane("InExcluded", z=2, collection=excluded)
    bpy.context.view_layer.layer_collection.children["Excluded"].exclude = True
    off = bpy.data.collections.new("NotRendered")
    bpy.context.scene.collection.children.link(off)
    h.plane("InNotRendered", z=3, collection=off)
    off.hide_render = True
    eye = h.plane("EyeHidden", z=4)
    eye.hide_set(True)
    monitor = h.plane("ViewportDisabled", z=5)
    monitor.hide_viewport = True
    nested = bpy.data.collections.new("Parent")
    child = bpy.data.collections.new("Child")
    bpy.context.scene.collection.children.link(nested)
    nested.children.link(child)
    h.plane("InChildOfNotRendered", z=6, collection=child)
    nested.hide_render = True
    noblake = h.plane("NotBaked", z=7)
    noblake.photonbake.enabled = False
    ex = _extract(mod)
    names = {m.name: m.bake for m in ex.meshes}
    # Hidden in the viewport only: still rendered, so still baked.
    assert names == {"Visible": True, "EyeHidden": True, "ViewportDisabled": True, "NotBaked": False}


def test_modifiers_are_applied_and_positions_are_world_space(mod):
    ob = h.plane("Arrayed", size=1.0)
    arr = ob.modifiers.new("array", "ARRAY")
    arr.count = 3
    arr.relative_offset_displace = (1.0, 0.0, 0.0)
    ob.location = (1.0, 2.0, 3.0)
    ob.rotation_euler = (0.0, 0.0, math.pi / 2)
    ob.scale = (2.0, 2.0, 2.0)
    ob.photonbake.uv_layer = "UVMap"  # the array overlaps the Lightmap layer's chart; any layer will do here
    ex = _extract(mod)
    m = ex.mesh("Arrayed")
    assert m.indices.shape == (6, 3)
    mw = np.array(ob.matrix_world)
    local = np.array([[x + dx, y, 0.0] for dx in (0.0, 1.0, 2.0) for x, y in
                      [(-0.5, -0.5), (0.5, -0.5), (0.5, 0.5), (-0.5, 0.5)]])
    expected = local @ mw[:3, :3].T + mw[:3, 3]
    got = m.positions.astype(np.float64)
    for p in expected:
        assert np.min(np.linalg.norm(got - p, axis=1)) < 1e-5
    # A flat mesh sends no normals and keeps its vertices shared: 4 corners per quad become
    # one vertex each, the array's welded seams stay apart (the modifier does not merge).
    assert m.normals is None
    assert len(m.positions) == 12


def test_mirrored_objects_keep_their_front_side(mod):
    ob = h.plane("Mirrored")
    ob.scale = (-1.0, 1.0, 1.0)
    ex = _extract(mod)
    m = ex.mesh("Mirrored")
    p = m.positions[m.indices[0]].astype(np.float64)
    n = np.cross(p[1] - p[0], p[2] - p[0])
    assert n[2] > 0  # the plane faces +Z before and after the mirror


def test_smooth_meshes_send_corner_normals_and_split_only_at_seams(mod):
    ob = h.box("Smooth")
    for poly in ob.data.polygons:
        poly.use_smooth = True
    ob.rotation_euler = (0.3, 0.0, 0.0)
    ex = _extract(mod)
    m = ex.mesh("Smooth")
    assert m.normals is not None
    assert np.allclose(np.linalg.norm(m.normals, axis=1), 1.0, atol=1e-5)
    # Every face is its own Lightmap chart, so each of the 24 corners is its own vertex.
    assert len(m.positions) == 24
    assert m.lightmap_uv.shape == (24, 2)
    # Normals are rotated with the object.
    up = np.array(bpy.data.objects["Smooth"].matrix_world.to_3x3() @ bpy.data.objects["Smooth"].data.vertices[6].normal)
    assert np.max(m.normals @ up) > 0.999


def test_materials_slots_and_principled_inputs(mod):
    a = h.principled("A", (0.2, 0.4, 0.6), Metallic=0.3, Roughness=0.25, Transmission_Weight=0.5, IOR=1.6,
                     Specular_IOR_Level=0.4)
    p = a.node_tree.nodes["Principled BSDF"]
    p.inputs["Emission Color"].default_value = (1.0, 0.5, 0.25, 1.0)
    p.inputs["Emission Strength"].default_value = 3.0
    b = h.principled("B", (0.9, 0.1, 0.1))
    ob = h.box("Two", material=a)
    ob.data.materials.append(b)
    for poly in ob.data.polygons[:2]:
        poly.material_index = 1
    ex = _extract(mod)
    surfaces = {r.surface.name: r.surface for r in ex.materials}
    sa = surfaces["A"]
    assert sa.base_color == pytest.approx((0.2, 0.4, 0.6))
    assert (sa.metallic, sa.roughness, sa.transmission, sa.ior) == pytest.approx((0.3, 0.25, 0.5, 1.6))
    assert sa.specular == pytest.approx(0.8)
    assert sa.emission == pytest.approx((1.0, 0.5, 0.25)) and sa.emission_strength == pytest.approx(3.0)
    m = ex.mesh("Two")
    names = [ex.materials[i].surface.name for i in m.material_indices]
    assert names.count("B") == 4 and names.count("A") == 8
    assert not ex.warnings


def test_object_linked_materials_are_what_the_object_shows(mod):
    data_mat = h.principled("OnMesh", (0.1, 0.1, 0.1))
    obj_mat = h.principled("OnObject", (0.9, 0.9, 0.9))
    ob = h.plane("Linked", material=data_mat)
    ob.material_slots[0].link = "OBJECT"
    ob.material_slots[0].material = obj_mat
    ex = _extract(mod)
    m = ex.mesh("Linked")
    assert {ex.materials[i].surface.name for i in m.material_indices} == {"OnObject"}


def test_base_color_texture_is_linear_top_down(mod):
    img = bpy.data.images.new("tex", 2, 2, alpha=True)  # 8-bit sRGB
    # Blender's pixels run bottom-up: bottom row red/green, top row blue/white (as sRGB values).
    img.pixels.foreach_set(np.array([1, 0, 0, 1, 0, 1, 0, 1, 0, 0, 1, 1, 0.5, 0.5, 0.5, 1], np.float32))
    mat = h.principled("Textured")
    nt = mat.node_tree
    tex = nt.nodes.new("ShaderNodeTexImage")
    tex.image = img
    uvn = nt.nodes.new("ShaderNodeUVMap")
    uvn.uv_map = "UVMap"
    nt.links.new(uvn.outputs["UV"], tex.inputs["Vector"])
    nt.links.new(tex.outputs["Color"], nt.nodes["Principled BSDF"].inputs["Base Color"])
    h.plane("T", material=mat)
    ex = _extract(mod)
    rec = next(r for r in ex.materials if r.surface.name == "Textured")
    px = rec.texture
    assert px.shape == (2, 2, 4)
    assert px[0, 0, :3] == pytest.approx((0, 0, 1), abs=1e-3)      # top-left: blue
    assert px[1, 0, :3] == pytest.approx((1, 0, 0), abs=1e-3)      # bottom-left: red
    assert px[0, 1, 0] == pytest.approx(0.2140, abs=2e-3)          # sRGB 0.5 -> linear
    assert rec.surface.base_color == (1.0, 1.0, 1.0)
    m = ex.mesh("T")
    assert m.uv is not None and m.uv.shape == (len(m.positions), 2)
    assert not ex.warnings


def test_a_metallic_roughness_texture_alone_sends_the_uvs_it_is_read_with(mod):
    # The engine reads metallic and roughness at every hit, at the mesh's UVs: a material with
    # no base colour texture needs them too.
    img = bpy.data.images.new("mr", 4, 4)
    img.colorspace_settings.name = "Non-Color"
    img.pixels.foreach_set(np.tile(np.array([0, 0.2, 1, 1], np.float32), 16))
    mat = h.principled("Speckled")
    nt = mat.node_tree
    tex = nt.nodes.new("ShaderNodeTexImage")
    tex.image = img
    sep = nt.nodes.new("ShaderNodeSeparateColor")
    nt.links.new(tex.outputs["Color"], sep.inputs["Color"])
    nt.links.new(sep.outputs["Green"], nt.nodes["Principled BSDF"].inputs["Roughness"])
    nt.links.new(sep.outputs["Blue"], nt.nodes["Principled BSDF"].inputs["Metallic"])
    h.plane("MR", material=mat)
    ex = _extract(mod)
    rec = next(r for r in ex.materials if r.surface.name == "Speckled")
    assert rec.texture is None and {"metallic_texture", "roughness_texture"} <= set(rec.channels)
    m = ex.mesh("MR")
    assert m.uv is not None and m.uv.shape == (len(m.positions), 2)


def test_unsupported_links_and_shaders_warn_with_the_fallback(mod):
    rough = h.principled("RoughTex", Roughness=0.7)
    nt = rough.node_tree
    noise = nt.nodes.new("ShaderNodeTexNoise")
    nt.links.new(noise.outputs["Fac"], nt.nodes["Principled BSDF"].inputs["Roughness"])
    diffuse = bpy.data.materials.new("JustDiffuse")
    nt2 = diffuse.node_tree
    nt2.nodes.remove(nt2.nodes["Principled BSDF"])
    d = nt2.nodes.new("ShaderNodeBsdfDiffuse")
    d.inputs["Color"].default_value = (0.3, 0.6, 0.9, 1.0)
    nt2.links.new(d.outputs["BSDF"], nt2.nodes["Material Output"].inputs["Surface"])
    glossy = bpy.data.materials.new("Glossy")
    glossy.diffuse_color = (0.5, 0.25, 0.125, 1.0)
    nt3 = glossy.node_tree
    nt3.nodes.remove(nt3.nodes["Principled BSDF"])
    g = nt3.nodes.new("ShaderNodeBsdfGlossy")
    nt3.links.new(g.outputs["BSDF"], nt3.nodes["Material Output"].inputs["Surface"])
    h.plane("P1", material=rough)
    h.plane("P2", z=1, material=diffuse)
    h.plane("P3", z=2, material=glossy)
    ex = _extract(mod)
    text = "\n".join(ex.warnings)
    assert "material 'RoughTex': Roughness comes from a Noise Texture" in text and "0.7 is used" in text
    assert "material 'JustDiffuse': the surface is a Diffuse BSDF" in text and "(0.3, 0.6, 0.9)" in text
    assert "material 'Glossy': the surface is a Glossy BSDF" in text and "(0.5, 0.25, 0.125)" in text
    surfaces = {r.surface.name: r.surface for r in ex.materials}
    assert surfaces["RoughTex"].roughness == pytest.approx(0.7)
    assert surfaces["JustDiffuse"].base_color == pytest.approx((0.3, 0.6, 0.9))
    assert surfaces["Glossy"].base_color == pytest.approx((0.5, 0.25, 0.125))


def test_lights_in_blender_units(mod):
    h.light("POINT", "P", 100.0, (1, 2, 3), shadow_soft_size=0.25, color=(1.0, 0.5, 0.25))
    h.light("SPOT", "S", 50.0, (0, 0, 4), (math.pi, 0, 0), spot_size=math.radians(60), spot_blend=0.3,
            shadow_soft_size=0.0)
    h.light("SUN", "Sun", 3.0, (0, 0, 10), (math.radians(30), 0, 0), angle=math.radians(1.0))
    area = h.light("AREA", "A", 60.0, (0, 0, 2), shape="RECTANGLE", size=0.5, size_y=0.25)
    area.scale = (2.0, 1.0, 1.0)
    h.light("POINT", "Off", 0.0)
    exposed = h.light("POINT", "Exposed", 10.0)
    exposed.data.exposure = 1.0
    ex = _extract(mod)
    lights = {l.name: l for l in ex.lights}
    assert set(lights) == {"P", "S", "Sun", "A", "Exposed"}
    p = lights["P"]
    assert p.kind == "point"
    assert p.arguments["position"] == pytest.approx((1, 2, 3))
    assert p.arguments["power"] == pytest.approx(100.0) and p.arguments["radius"] == pytest.approx(0.25)
    assert p.arguments["color"] == pytest.approx((1.0, 0.5, 0.25))
    s = lights["S"].arguments
    assert s["direction"] == pytest.approx((0, 0, 1), abs=1e-6)  # rotated by π about X: −Z becomes +Z
    assert s["spot_size"] == pytest.approx(math.radians(60)) and s["spot_blend"] == pytest.approx(0.3)
    sun = lights["Sun"].arguments
    assert sun["strength"] == pytest.approx(3.0) and sun["angle"] == pytest.approx(math.radians(1.0))
    assert sun["direction"] == pytest.approx((0, math.sin(math.radians(30)), -math.cos(math.radians(30))), abs=1e-6)
    a = lights["A"].arguments
    assert a["shape"] == "RECTANGLE" and (a["size_x"], a["size_y"]) == pytest.approx((0.5, 0.25))
    assert np.array(a["matrix"]) == pytest.approx(np.array(area.matrix_world))
    assert lights["Exposed"].arguments["power"] == pytest.approx(20.0)
    s = ex.scene()
    assert "5 lights" in repr(s)


def test_a_sphere_lamp_is_baked_with_soft_falloff_and_says_so(mod):
    h.light("POINT", "Soft", 100.0, shadow_soft_size=0.25)
    sphere = h.light("POINT", "Sphere", 100.0, shadow_soft_size=0.25)
    sphere.data.use_soft_falloff = False
    hard = h.light("POINT", "Hard", 100.0, shadow_soft_size=0.0)
    hard.data.use_soft_falloff = False
    ex = _extract(mod)
    assert [w for w in ex.warnings if "Soft Falloff" in w] == [
        "light 'Sphere': 'Soft Falloff' off (a sphere light) is baked with soft falloff"]


def test_area_light_power_without_normalize_scales_with_area(mod):
    a = h.light("AREA", "A", 10.0, shape="SQUARE", size=2.0)
    a.data.normalize = False
    ex = _extract(mod)
    assert ex.lights[0].arguments["power"] == pytest.approx(40.0)


def test_world_background_colour_times_strength(mod):
    world = bpy.data.worlds.new("W")
    bpy.context.scene.world = world
    bg = world.node_tree.nodes["Background"]
    bg.inputs["Color"].default_value = (0.5, 0.6, 0.7, 1.0)
    bg.inputs["Strength"].default_value = 2.0
    h.plane()
    ex = _extract(mod)
    assert ex.world[0] == pytest.approx((0.5, 0.6, 0.7)) and ex.world[1] == pytest.approx(2.0)
    sky = world.node_tree.nodes.new("ShaderNodeTexSky")
    world.node_tree.links.new(sky.outputs["Color"], bg.inputs["Color"])
    ex = _extract(mod)
    assert any("world 'W': Background Color comes from a Sky Texture" in w for w in ex.warnings)
    bg.inputs["Strength"].default_value = 0.0
    assert _extract(mod).world is None


def test_world_environment_texture_is_an_image_of_radiance_top_down(mod):
    world = bpy.data.worlds.new("Env")
    bpy.context.scene.world = world
    nt = world.node_tree
    bg = nt.nodes["Background"]
    bg.inputs["Strength"].default_value = 1.5
    img = bpy.data.images.new("sky", 8, 4, float_buffer=True)
    px = np.zeros((4, 8, 4), np.float32)  # Blender's rows, bottom-up
    px[0, :, :3] = 0.1   # bottom row: ground
    px[3, :, :3] = 5.0   # top row: bright zenith
    px[..., 3] = 1.0
    img.pixels.foreach_set(px.ravel())
    env = nt.nodes.new("ShaderNodeTexEnvironment")
    env.image = img
    h.colour_mix(nt, "MULTIPLY", 1.0, env.outputs["Color"], (0.5, 1.0, 1.0), bg.inputs["Color"])
    h.plane()
    ex = _extract(mod)
    assert not ex.warnings
    assert ex.world[0] == pytest.approx((0.5, 1.0, 1.0)) and ex.world[1] == pytest.approx(1.5)
    assert ex.world_image.shape[:2] == (4, 8)
    assert ex.world_image[0, :, 0] == pytest.approx(5.0) and ex.world_image[3, :, 0] == pytest.approx(0.1)
    ex.scene()  # the engine takes it
    env.projection = "MIRROR_BALL"
    ex = _extract(mod)
    assert any("Environment Texture" in w and "mirror_ball projection" in w for w in ex.warnings)


def test_instances_block_light_but_get_no_lightmap(mod):
    src = bpy.data.collections.new("Source")
    h.box("Instanced", collection=src)
    empty = bpy.data.objects.new("Instancer", None)
    empty.instance_type = "COLLECTION"
    empty.instance_collection = src
    empty.location = (3, 0, 0)
    bpy.context.scene.collection.objects.link(empty)
    ex = _extract(mod)
    assert [(m.name, m.bake) for m in ex.meshes] == [("Instancer/Instanced#1", False)]
    assert ex.meshes[0].positions[:, 0].min() == pytest.approx(2.5)


def test_resolution_override_and_per_object_resolution(mod):
    a = h.plane("A")
    a.photonbake.resolution = 64
    h.plane("B", z=1)
    # 0: from the scene's texel density (and the object's lightmap scale).
    assert {m.name: m.resolution for m in _extract(mod).meshes} == {"A": 64, "B": 0}
    assert {m.name: m.resolution for m in _extract(mod, resolution=32).meshes} == {"A": 32, "B": 32}


def test_unwrap_is_refused_where_the_layer_could_not_be_stored(mod):
    ob = h.box("Subdivided", lightmap=False)
    ob.modifiers.new("subsurf", "SUBSURF")
    ex = _extract(mod)
    m = ex.mesh("Subdivided")
    assert not m.bake and not m.unwrap
    assert any("object 'Subdivided': no UV layer 'Lightmap' and its modifiers change the topology" in w
               for w in ex.warnings)
    # Two objects sharing one mesh: the first is unwrapped, the second waits for the layer.
    first = h.box("First", lightmap=False)
    second = bpy.data.objects.new("Second", first.data)
    bpy.context.scene.collection.objects.link(second)
    ex = _extract(mod)
    assert (ex.mesh("First").unwrap, ex.mesh("Second").bake) == (True, False)
    assert any("shares mesh" in w and "'First'" in w for w in ex.warnings)


def test_the_scene_is_built_from_the_records(mod):
    h.small_scene()
    ex = _extract(mod)
    s = ex.scene()
    assert s.mesh_count == 2
    assert repr(s) == "photonbake.Scene(2 meshes, 2 materials, 1 lights)"
