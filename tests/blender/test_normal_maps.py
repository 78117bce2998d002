"""A normal map through the add-on against Cycles' own bake of it: a plane under a sun 30° off
the zenith towards +x, in a uniform world of radiance SKY, with a tangent-space Normal Map node whose image tilts
the left half of the plane 30° along u (red, towards the sun) and the right half 30° along v
(green). The halves read sun·1 and sun·cos²30°, where the plane alone reads sun·cos 30° (and the world,
all round the lone plane, adds π·SKY whatever the normal): what
Cycles bakes is what the engine bakes only if its tangents, its green and its Strength are
Blender's."""
import math

import bpy
import numpy as np
import photonbake
import pytest

import blender_helpers as h

RES = 16
SUN = 3.0
SKY = 0.1


def _normal_image():
    """8 × 8, Non-Color: u < 0.5 tilted 30° along +u, the rest 30° along +v."""
    s, c = math.sin(math.radians(30)), math.cos(math.radians(30))
    px = np.zeros((8, 8, 4), np.float32)
    px[:, :4, :3] = (np.array([s, 0, c]) + 1) / 2
    px[:, 4:, :3] = (np.array([0, s, c]) + 1) / 2
    px[..., 3] = 1
    img = bpy.data.images.new("bumps", 8, 8, alpha=True, float_buffer=True)
    img.colorspace_settings.name = "Non-Color"
    img.pixels.foreach_set(px.ravel())  # the same every row: bottom-up or not
    return img


def _scene(strength):
    mat = h.principled("bumpy", (0.8, 0.8, 0.8))
    nt = mat.node_tree
    tex = nt.nodes.new("ShaderNodeTexImage")
    tex.image = _normal_image()
    tex.interpolation = "Closest"
    nmap = nt.nodes.new("ShaderNodeNormalMap")
    nmap.inputs["Strength"].default_value = strength
    nt.links.new(tex.outputs["Color"], nmap.inputs["Color"])
    nt.links.new(nmap.outputs["Normal"], nt.nodes["Principled BSDF"].inputs["Normal"])
    floor = h.plane("Floor", size=4.0, material=mat)
    h.light("SUN", "Sun", SUN, (0, 0, 5), (0, math.radians(30), 0), angle=0.01)
    world = bpy.data.worlds.new("uniform")
    if bpy.app.version < (5, 0, 0):
        world.use_nodes = True
    world.node_tree.nodes["Background"].inputs["Color"].default_value = (SKY, SKY, SKY, 1.0)
    world.node_tree.nodes["Background"].inputs["Strength"].default_value = 1.0
    bpy.context.scene.world = world
    bpy.context.view_layer.update()
    return floor


def _cycles(floor):
    nt = floor.active_material.node_tree
    target, node = h.bake_target(nt, RES, "cycles")
    scene = h.cycles_on_cpu(64)
    scene.render.bake.use_pass_color = False
    scene.render.bake.use_pass_direct = True
    scene.render.bake.use_pass_indirect = True
    floor.select_set(True)
    bpy.context.view_layer.objects.active = floor
    bpy.ops.object.bake(type="DIFFUSE", margin=0, uv_layer="Lightmap")
    a = np.empty(RES * RES * 4, np.float32)
    target.pixels.foreach_get(a)
    nt.nodes.remove(node)
    return a.reshape(RES, RES, 4)[::-1, :, :3]


def _halves(values):
    """Mean texel of the plane's left and right halves, away from their edges (the Lightmap
    layer's one chart spans 1/32 … 31/32 of the image)."""
    u = ((np.arange(RES) + 0.5) / RES - 1 / 32) / (30 / 32)
    rows = slice(3, RES - 3)
    left, right = (u > 0.1) & (u < 0.4), (u > 0.6) & (u < 0.9)
    return values[rows][:, left].mean(), values[rows][:, right].mean()


@pytest.mark.parametrize("strength", [1.0, 0.5])
def test_a_normal_map_bakes_as_cycles_bakes_it(mod, tmp_path, strength):
    floor = _scene(strength)
    s = mod.node_walk.read_material(floor.active_material, True)
    assert s.normal_map is not None and s.normal_strength == strength and not s.warnings, s.warnings
    cycles = _halves(_cycles(floor))
    info = h.fast_bake(mod.operators, resolution=RES, out_dir=str(tmp_path), overrides=dict(supersampling=3))
    ours = _halves(photonbake.read_exr(bpy.path.abspath(floor.photonbake.lightmap.filepath)))
    print(f"\nstrength {strength}: left, right E/π ours {ours}, Cycles {cycles}; "
          f"no map {SUN * math.cos(math.radians(30)) / math.pi + SKY:.4f}")
    if strength == 1.0:
        want = (SUN / math.pi + SKY, SUN * 0.75 / math.pi + SKY)
        assert np.allclose(cycles, want, rtol=0.02), (cycles, want)
    for got, ref in zip(ours, cycles):
        assert abs(got / ref - 1) < 0.02, (ours, cycles)
