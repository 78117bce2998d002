"""Shader graphs between an Image Texture and the Principled BSDF: for every node type the add-on
reduces, what the engine is given (a factor times an image or a channel, or a cut-off) must equal
what Cycles renders for that socket. Cycles bakes an Emit pass of the socket's value onto a plane;
the add-on's reading of the same socket is evaluated at the same texels (nearest texel on both
sides, so that the comparison is of the graph, not of filtering)."""
import bpy
import numpy as np
import pytest

import blender_helpers as h

SIDE = 8  # the source image, SIDE × SIDE
RES = 32  # the bake, RES × RES over the plane's 0..1 UVs


@pytest.fixture
def image():
    """An RGBA image of seeded random values (Non-Color: the channels are data), and its
    top-down pixels."""
    rng = np.random.default_rng(7)
    px = rng.random((SIDE, SIDE, 4)).astype(np.float32)
    px[..., 3] = (rng.random((SIDE, SIDE)) > 0.5) * 0.8 + 0.1  # alpha 0.1 or 0.9
    img = bpy.data.images.new("src", SIDE, SIDE, alpha=True, float_buffer=True)
    img.colorspace_settings.name = "Non-Color"
    img.pixels.foreach_set(px[::-1].ravel())  # Blender's rows run bottom-up
    return img, px


def _material(name, img):
    m = h.principled(name)
    nt = m.node_tree
    tex = nt.nodes.new("ShaderNodeTexImage")
    tex.image = img
    tex.interpolation = "Closest"
    return m, nt, tex, nt.nodes["Principled BSDF"]


def _cycles_emit(mat, socket_name, setup=None):
    """Cycles' value of the Principled input `socket_name` over a plane, (RES, RES), top-down;
    `setup(ob)` prepares the plane first (e.g. adds a colour attribute)."""
    ob = h.plane("Probe", size=2.0, material=mat)
    if setup is not None:
        setup(ob)
    nt = mat.node_tree
    p = nt.nodes["Principled BSDF"]
    src = p.inputs[socket_name].links[0].from_socket
    emit = nt.nodes.new("ShaderNodeEmission")
    nt.links.new(src, emit.inputs["Color"])
    out = nt.nodes["Material Output"]
    nt.links.new(emit.outputs["Emission"], out.inputs["Surface"])
    target, node = h.bake_target(nt, RES)
    h.cycles_on_cpu(1)
    for o in bpy.context.scene.objects:
        o.select_set(False)
    ob.select_set(True)
    bpy.context.view_layer.objects.active = ob
    ob.data.uv_layers["UVMap"].active = True
    bpy.ops.object.bake(type="EMIT", margin=0, uv_layer="UVMap")
    a = np.empty(RES * RES * 4, np.float32)
    target.pixels.foreach_get(a)
    got = a.reshape(RES, RES, 4)[::-1, :, 0]
    # Undo the probe: the material is read by the add-on after this.
    nt.links.new(p.outputs["BSDF"], out.inputs["Surface"])
    nt.nodes.remove(emit)
    nt.nodes.remove(node)
    bpy.data.meshes.remove(ob.data)
    return got, a.reshape(RES, RES, 4)[::-1, :, :3]


def _nearest(px):
    """The source pixels at the bake's texel centres (nearest texel), (RES, RES, C)."""
    idx = ((np.arange(RES) + 0.5) / RES * SIDE).astype(int)
    return px[idx][:, idx]


def _surface(mod, mat):
    return mod.node_walk.read_material(mat, True)


def test_base_color_as_an_image_multiplied_by_a_colour(mod, image):
    img, px = image
    mat, nt, tex, p = _material("MulColour", img)
    h.colour_mix(nt, "MULTIPLY", 0.75, tex.outputs["Color"], (0.5, 0.25, 1.0), p.inputs["Base Color"])
    s = _surface(mod, mat)
    assert s.texture == img and not s.warnings
    _, cycles = _cycles_emit(mat, "Base Color")
    ours = _nearest(px)[..., :3] * np.array(s.base_color, np.float32)
    assert np.abs(ours - cycles).max() < 1e-4


@pytest.mark.parametrize("factor", [0.0, 1.0])
def test_a_mix_at_either_end_is_that_side(mod, image, factor):
    img, px = image
    mat, nt, tex, p = _material(f"MixEnd{factor}", img)
    rgb = nt.nodes.new("ShaderNodeRGB")
    rgb.outputs[0].default_value = (0.2, 0.4, 0.6, 1.0)
    h.colour_mix(nt, "MIX", factor, rgb.outputs[0], tex.outputs["Color"], p.inputs["Base Color"])
    s = _surface(mod, mat)
    assert not s.warnings
    _, cycles = _cycles_emit(mat, "Base Color")
    ours = (_nearest(px)[..., :3] * np.array(s.base_color, np.float32)) if s.texture is not None else np.broadcast_to(np.array(s.base_color, np.float32), cycles.shape)
    assert (s.texture is not None) == (factor == 1.0)
    assert np.abs(ours - cycles).max() < 1e-4


@pytest.mark.parametrize("socket,output,channel", [("Metallic", "Blue", 2), ("Roughness", "Green", 1), ("Metallic", "Red", 0)])
def test_separate_color_channels_feed_metallic_and_roughness(mod, image, socket, output, channel):
    img, px = image
    mat, nt, tex, p = _material(f"Sep{socket}{output}", img)
    sep = nt.nodes.new("ShaderNodeSeparateColor")
    nt.links.new(tex.outputs["Color"], sep.inputs["Color"])
    math_node = nt.nodes.new("ShaderNodeMath")
    math_node.operation = "MULTIPLY"
    nt.links.new(sep.outputs[output], math_node.inputs[0])
    math_node.inputs[1].default_value = 0.5
    nt.links.new(math_node.outputs[0], p.inputs[socket])
    s = _surface(mod, mat)
    assert not s.warnings
    source = s.metallic_source if socket == "Metallic" else s.roughness_source
    factor = s.metallic if socket == "Metallic" else s.roughness
    assert source == (img, channel)
    cycles, _ = _cycles_emit(mat, socket)
    ours = _nearest(px)[..., channel] * factor
    assert np.abs(ours - cycles).max() < 1e-4


@pytest.mark.parametrize("graph", ["one_minus_less_than", "greater_than", "round"])
def test_alpha_cut_offs_are_masks_at_the_cut_off(mod, image, graph):
    img, px = image
    mat, nt, tex, p = _material(f"Cut{graph}", img)
    if graph == "one_minus_less_than":
        # What Blender's glTF importer builds for alphaMode MASK.
        less = nt.nodes.new("ShaderNodeMath")
        less.operation = "LESS_THAN"
        nt.links.new(tex.outputs["Alpha"], less.inputs[0])
        less.inputs[1].default_value = 0.5
        sub = nt.nodes.new("ShaderNodeMath")
        sub.operation = "SUBTRACT"
        sub.inputs[0].default_value = 1.0
        nt.links.new(less.outputs[0], sub.inputs[1])
        last = sub
    else:
        last = nt.nodes.new("ShaderNodeMath")
        last.operation = graph.upper()
        nt.links.new(tex.outputs["Alpha"], last.inputs[0])
        last.inputs[1].default_value = 0.5
    nt.links.new(last.outputs[0], p.inputs["Alpha"])
    s = _surface(mod, mat)
    assert not s.warnings
    assert s.alpha_mode == "MASK" and s.alpha_source == (img, 3)
    cycles, _ = _cycles_emit(mat, "Alpha")
    ours = (_nearest(px)[..., 3] * s.alpha >= s.alpha_cutoff).astype(np.float32)
    assert np.array_equal(ours, cycles), "the mask differs from Cycles' at some texels"
    assert 0 < ours.sum() < ours.size


def test_image_alpha_straight_is_partial_coverage(mod, image):
    img, px = image
    mat, nt, tex, p = _material("Partial", img)
    nt.links.new(tex.outputs["Alpha"], p.inputs["Alpha"])
    s = _surface(mod, mat)
    assert s.alpha_mode == "BLEND" and s.alpha_source == (img, 3) and not s.warnings
    cycles, _ = _cycles_emit(mat, "Alpha")
    assert np.abs(_nearest(px)[..., 3] * s.alpha - cycles).max() < 1e-4


def test_rgb_value_and_constant_math_are_folded(mod, image):
    img, _ = image
    mat, nt, tex, p = _material("Consts", img)
    value = nt.nodes.new("ShaderNodeValue")
    value.outputs[0].default_value = 0.3
    add = nt.nodes.new("ShaderNodeMath")
    add.operation = "ADD"
    nt.links.new(value.outputs[0], add.inputs[0])
    add.inputs[1].default_value = 0.25
    nt.links.new(add.outputs[0], p.inputs["Roughness"])
    rgb = nt.nodes.new("ShaderNodeRGB")
    rgb.outputs[0].default_value = (0.1, 0.7, 0.3, 1.0)
    nt.links.new(rgb.outputs[0], p.inputs["Base Color"])
    s = _surface(mod, mat)
    assert not s.warnings and s.texture is None
    assert s.roughness == pytest.approx(0.55)
    cycles, _ = _cycles_emit(mat, "Roughness")
    assert np.abs(cycles - 0.55).max() < 1e-4
    _, colour = _cycles_emit(mat, "Base Color")
    assert np.abs(colour - np.array(s.base_color, np.float32)).max() < 1e-4


def test_a_graph_it_cannot_reduce_says_what_it_used(mod, image):
    img, _ = image
    mat, nt, tex, p = _material("Noisy", img)
    noise = nt.nodes.new("ShaderNodeTexNoise")
    h.colour_mix(nt, "MULTIPLY", 0.5, tex.outputs["Color"], noise.outputs["Color"], p.inputs["Base Color"])
    s = _surface(mod, mat)
    assert s.texture is None
    assert len(s.warnings) == 1 and "Base Color comes from" in s.warnings[0] and "Noise Texture" in s.warnings[0]


def _affine_colour(u, v):
    """A colour affine in the plane's UVs: interpolated over either triangulation of the quad,
    it is this function at every point."""
    return np.stack([0.2 + 0.3 * u, 0.5 + 0.4 * v, 0.9 - 0.5 * u], axis=-1).astype(np.float32)


def _add_colour_attribute(ob, name="Col", domain="CORNER"):
    me = ob.data
    attr = me.color_attributes.new(name, "FLOAT_COLOR", domain)
    uv = np.empty(len(me.loops) * 2, np.float32)
    me.uv_layers["UVMap"].uv.foreach_get("vector", uv)
    rgb = _affine_colour(uv[0::2], uv[1::2])
    if domain == "POINT":
        corner_vertex = np.array([l.vertex_index for l in me.loops])
        per_vertex = np.zeros((len(me.vertices), 3), np.float32)
        per_vertex[corner_vertex] = rgb
        rgb = per_vertex
    attr.data.foreach_set("color", np.concatenate([rgb, np.ones((len(rgb), 1), np.float32)], axis=1).ravel())
    me.color_attributes.render_color_index = me.color_attributes.find(name)
    return attr


def _texel_centres():
    """(u, v) of the bake's texel centres, (RES, RES) each, top-down."""
    c = (np.arange(RES) + 0.5) / RES
    return np.meshgrid(c, c[::-1])


@pytest.mark.parametrize("layer", ["Col", ""])
def test_an_image_times_a_colour_attribute(mod, image, layer):
    """glTF's baseColorTexture × COLOR_0 as Blender's importer wires it: Mix Multiply of the
    image and a Color Attribute node (by name, or the render-active attribute)."""
    img, px = image
    mat, nt, tex, p = _material(f"TexTimesAttr{layer}", img)
    attr = nt.nodes.new("ShaderNodeVertexColor")
    attr.layer_name = layer
    h.colour_mix(nt, "MULTIPLY", 1.0, tex.outputs["Color"], attr.outputs["Color"], p.inputs["Base Color"])
    s = _surface(mod, mat)
    assert s.texture == img and s.color_attribute == layer and not s.warnings
    _, cycles = _cycles_emit(mat, "Base Color", _add_colour_attribute)
    u, v = _texel_centres()
    ours = _nearest(px)[..., :3] * np.array(s.base_color, np.float32) * _affine_colour(u, v)
    assert np.abs(ours - cycles).max() < 1e-4


def test_a_colour_attribute_times_a_colour_and_what_the_mesh_is_given(mod, image):
    """A Color Attribute times an RGB (Mix Multiply): the base colour is the RGB and the mesh
    carries the attribute per vertex; faces of another material get white."""
    img, _ = image
    mat = h.principled("AttrTimesRgb")
    nt = mat.node_tree
    p = nt.nodes["Principled BSDF"]
    attr = nt.nodes.new("ShaderNodeVertexColor")
    attr.layer_name = "Col"
    h.colour_mix(nt, "MULTIPLY", 1.0, attr.outputs["Color"], (0.5, 0.8, 0.25), p.inputs["Base Color"])
    s = _surface(mod, mat)
    assert s.texture is None and s.color_attribute == "Col" and not s.warnings
    assert s.base_color == pytest.approx((0.5, 0.8, 0.25))
    _, cycles = _cycles_emit(mat, "Base Color", lambda ob: _add_colour_attribute(ob, domain="POINT"))
    u, v = _texel_centres()
    assert np.abs(np.array(s.base_color, np.float32) * _affine_colour(u, v) - cycles).max() < 1e-4

    # What the engine is given: a box whose top carries the attribute's material, its sides another.
    ob = h.box("Tinted", material=h.principled("Plain", (0.3, 0.3, 0.3)))
    ob.data.materials.append(mat)
    ob.data.polygons[1].material_index = 1  # the top, z = 1
    col = ob.data.color_attributes.new("Col", "FLOAT_COLOR", "POINT")
    col.data.foreach_set("color", np.tile([0.25, 0.5, 1.0, 1.0], len(ob.data.vertices)).astype(np.float32))
    bpy.context.view_layer.update()
    ex = mod.extract.extract(bpy.context)
    m = ex.mesh("Tinted")
    assert m.colors is not None and m.colors.shape == (len(m.positions), 3)
    surfaces = [ex.materials[i].surface.name for i in m.material_indices]
    for t, tri in enumerate(m.indices.reshape(-1, 3)):
        want = (0.25, 0.5, 1.0) if surfaces[t] == "AttrTimesRgb" else (1.0, 1.0, 1.0)
        assert m.colors[tri] == pytest.approx(np.tile(want, (3, 1))), (t, surfaces[t])
    assert surfaces.count("AttrTimesRgb") == 2
    # And the scene builds with them.
    ex.scene()
