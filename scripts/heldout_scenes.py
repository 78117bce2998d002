"""Held-out scenes for checking that a bake generalises: built with the reference builder's own
helpers (`../shared/reference/make_scenes.py --extra scripts/heldout_scenes.py`), never used to
pick a parameter. They exercise what the reference scenes do not: a larger room, smooth
subdivided geometry (Suzanne), coloured point lights with and without a radius, a spot cone with
a soft edge, a curved two-sided mesh light, sun and sky entering an open-topped courtyard and a
window, caustics from a point light, disk and ellipse area lights, a room lit only by a
glowing mesh (whose own lightmap is the light the room sends back), caustics through a glass
model onto a receiver just under it, rough glossy surfaces in a room and under a low sun, and
smooth and metallic spots of a metallic-roughness texture.

    python scripts/heldout_check.py --out DIR     # builds them, bakes Cycles and photonbake, compares
"""
import math

import bpy

from make_scenes import apply_all, box, cross, light_quad, link, material, palette, point_light, room, sphere, suzanne


def sun_and_sky(rotation_deg, irradiance, sky, strength):
    """A sun of 1° (its light along local -Z, turned by X and Z angles in degrees) and a uniform sky."""
    bpy.ops.object.light_add(type="SUN", rotation=(math.radians(rotation_deg[0]), 0, math.radians(rotation_deg[1])))
    l = bpy.context.active_object
    l.data.energy = irradiance
    l.data.angle = math.radians(1.0)
    bg = bpy.context.scene.world.node_tree.nodes["Background"]
    bg.inputs["Color"].default_value = (*sky, 1)
    bg.inputs["Strength"].default_value = strength


def room_points():
    """6×6×4 m room, Suzanne and a cross, a warm soft point light and a cool hard one."""
    grey, red, green = palette()
    room((6, 6, 4), grey)
    suzanne(2, (0.3, 0.2, 1.0), red)
    cross((-1.6, 1.4, 1.3), green)
    point_light((1.5, -1.0, 3.2), 800, radius=0.2, color=(1.0, 0.85, 0.7))
    point_light((-2.0, -2.0, 2.5), 300, radius=0.0, color=(0.7, 0.8, 1.0))


def spot_sphere():
    """6×6×4 m room lit by a tilted spot (60° cone, blend 0.3) and a glowing ball."""
    grey, red, green = palette()
    room((6, 6, 4), grey)
    box("Crate", 1.0, (1.2, 0.8, 0.5), 30, green)
    suzanne(1, (-0.8, -0.6, 0.9), red, scale=0.8)
    bpy.ops.object.light_add(type="SPOT", location=(-1.5, 2.0, 3.6),
                             rotation=(math.radians(35), 0, math.radians(200)))
    s = bpy.context.active_object
    s.data.energy = 1500
    s.data.spot_size = math.radians(60)
    s.data.spot_blend = 0.3
    s.data.shadow_soft_size = 0.0
    sphere("GlowBall", 0.25, (2.0, -2.0, 2.8), material("glow", (0, 0, 0), emission=(1, 0.9, 0.6), strength=40.0), subdiv=3)


def open_top(r):
    """Removes a room's ceiling."""
    import bmesh
    bm = bmesh.new()
    bm.from_mesh(r.data)
    top = max(v.co.z for v in bm.verts)  # mesh coordinates: the room's origin is its centre
    for f in [f for f in bm.faces if f.calc_center_median().z > top - 1e-3]:
        bm.faces.remove(f)
    bm.to_mesh(r.data)
    bm.free()


def glossy(name, color, roughness):
    """A rough dielectric with Blender's default Specular IOR Level 0.5 (F0 = 0.04), as glTF's
    and most users' materials have."""
    m = material(name, color, roughness=roughness)
    m.node_tree.nodes["Principled BSDF"].inputs["Specular IOR Level"].default_value = 0.5
    return m


def courtyard():
    """A 6×6×3 m room without its ceiling under a sun at 50° and a blue sky: direct sun on part of
    the floor and walls, the rest lit by the sky and by interreflection."""
    grey, red, _ = palette()
    open_top(room((6, 6, 3), grey))
    box("Pillar", 0.8, (0.5, -0.4, 1.0), 15, red, height=2.5)
    sun_and_sky((40, 30), 3.0, (0.45, 0.6, 0.95), 0.8)


def glass_point():
    """6×6×4 m room, a glass ball (IOR 1.5) and a mirror block under a small hard point light:
    caustics from a point light rather than a mesh light."""
    grey, red, green = palette()
    room((6, 6, 4), grey)
    sphere("GlassBall", 0.5, (0.6, 0.4, 0.5), material("glass", (1, 1, 1), roughness=0.0, transmission=1.0, ior=1.5), subdiv=4)
    box("MirrorBlock", 0.7, (-1.2, -0.8, 0.35), 20, material("mirror", (0.9, 0.9, 0.9), metallic=1.0, roughness=0.0))
    suzanne(1, (-0.8, 1.2, 0.8), green, scale=0.7)
    point_light((0.4, 0.2, 3.0), 1200, radius=0.0, color=(1.0, 0.95, 0.9))


def area_shapes():
    """A 4×4×3 m room lit by a warm disk and a cool ellipse area light (one-sided, facing down)."""
    grey, red, green = palette()
    room((4, 4, 3), grey)
    box("Block", 0.8, (0.6, -0.5, 0.4), 30, red)
    suzanne(1, (-0.7, 0.6, 0.7), green, scale=0.6)
    for name, loc, shape, size, size_y, power, color in (
            ("Disk", (-0.8, -0.8, 2.9), "DISK", 0.8, 0.8, 150, (1.0, 0.85, 0.7)),
            ("Ellipse", (1.0, 1.0, 2.9), "ELLIPSE", 1.2, 0.5, 100, (0.7, 0.85, 1.0))):
        bpy.ops.object.light_add(type="AREA", location=loc)
        l = bpy.context.active_object
        l.name = name
        l.data.shape = shape
        l.data.size = size
        l.data.size_y = size_y
        l.data.energy = power
        l.data.color = color


def window_room():
    """A closed 6×6×3 m room whose only opening is a window in one wall (a cell of a 5×5 grid), under a sun and
    a sky: the inside is lit mostly by light that has bounced."""
    grey, red, _ = palette()
    r = room((6, 6, 3), grey)
    import bmesh
    bm = bmesh.new()
    bm.from_mesh(r.data)
    # Cut the -y wall (mesh coordinates: the room's origin is its centre) into a grid and open
    # the middle cell.
    wall = [f for f in bm.faces if f.calc_center_median().y < -2.99]
    bmesh.ops.subdivide_edges(bm, edges=list({e for f in wall for e in f.edges}), cuts=4, use_grid_fill=True)
    for f in [f for f in bm.faces if f.calc_center_median().y < -2.99]:
        c = f.calc_center_median()
        if abs(c.x) < 1.0 and abs(c.z) < 0.6:
            bm.faces.remove(f)
    bm.to_mesh(r.data)
    bm.free()
    box("Table", 0.9, (0.3, 0.5, 0.45), 10, red)
    sun_and_sky((55, 10), 4.0, (0.5, 0.65, 0.95), 1.0)


def leaf_texture(name="leaves", side=256, seed=3):
    """A card of leaves: random ellipses of varied green, alpha 1 inside them and 0 between, as
    foliage textures are; packed into the file so the .glb carries it."""
    import numpy as np
    rng = np.random.default_rng(seed)
    y, x = np.mgrid[0:side, 0:side] / side
    alpha = np.zeros((side, side), np.float32)
    rgb = np.zeros((side, side, 3), np.float32)
    rgb[:] = (0.25, 0.3, 0.15)
    for _ in range(26):
        cx, cy, a, b, th = rng.random(), rng.random(), 0.05 + 0.06 * rng.random(), 0.02 + 0.03 * rng.random(), rng.random() * math.pi
        u = (x - cx) * math.cos(th) + (y - cy) * math.sin(th)
        v = -(x - cx) * math.sin(th) + (y - cy) * math.cos(th)
        inside = (u / a) ** 2 + (v / b) ** 2 < 1
        alpha[inside] = 1.0
        rgb[inside] = (0.15 + 0.2 * rng.random(), 0.45 + 0.3 * rng.random(), 0.1 + 0.1 * rng.random())
    img = bpy.data.images.new(name, side, side, alpha=True)
    img.pixels.foreach_set(np.concatenate([rgb, alpha[..., None]], axis=2).ravel())
    img.file_format = "PNG"
    img.pack()
    return img


def cutout_material(name, img, factor=(0.9, 0.9, 0.9)):
    """The graph Blender's glTF importer builds for a MASK material: the image times the base
    colour factor (Mix Multiply) on Base Color, 1 − (alpha < 0.5) on Alpha."""
    m = material(name, (1, 1, 1))
    nt = m.node_tree
    p = nt.nodes["Principled BSDF"]
    tex = nt.nodes.new("ShaderNodeTexImage")
    tex.image = img
    mix = nt.nodes.new("ShaderNodeMix")
    mix.data_type, mix.blend_type = "RGBA", "MULTIPLY"
    mix.inputs["Factor"].default_value = 1.0
    ins = {i.identifier: i for i in mix.inputs}
    ins["B_Color"].default_value = (*factor, 1)
    nt.links.new(tex.outputs["Color"], ins["A_Color"])
    nt.links.new(next(o for o in mix.outputs if o.identifier == "Result_Color"), p.inputs["Base Color"])
    less = nt.nodes.new("ShaderNodeMath")
    less.operation = "LESS_THAN"
    nt.links.new(tex.outputs["Alpha"], less.inputs[0])
    less.inputs[1].default_value = 0.5
    sub = nt.nodes.new("ShaderNodeMath")
    sub.operation = "SUBTRACT"
    sub.inputs[0].default_value = 1.0
    nt.links.new(less.outputs[0], sub.inputs[1])
    nt.links.new(sub.outputs[0], p.inputs["Alpha"])
    return m


def leaf_shadow():
    """A sunlit floor under two cards of leaves cut out by their texture's alpha (glTF MASK), a
    crate beside them, sun and sky: the floor's shadow must show the leaves, not the cards."""
    grey, red, _ = palette()
    bpy.ops.mesh.primitive_plane_add(size=6, location=(0, 0, 0))
    floor = bpy.context.active_object
    floor.name = "Ground"
    link(floor, grey)
    img = leaf_texture()
    leaves = cutout_material("leaves", img)
    for name, loc, rot in (("LeafCard", (-0.4, 0.2, 1.4), (10, 0, 20)), ("LeafCard2", (0.9, -0.6, 0.9), (-15, 5, -30))):
        bpy.ops.mesh.primitive_plane_add(size=1.6, location=loc, rotation=tuple(math.radians(a) for a in rot))
        card = bpy.context.active_object
        card.name = name
        link(card, leaves)
    box("Crate", 0.8, (-1.6, -1.2, 0.4), 20, red)
    sun_and_sky((30, 40), 3.0, (0.45, 0.6, 0.95), 0.4)


def hdr_sky_pixels(width=256, height=128):
    """An equirectangular sky (Blender's mapping: u = 0.5 − atan2(y, x)/2π, v = 0.5 +
    elevation/π), rows top-down: a blue-to-pale gradient, a dark ground, and a 2.5° sun 40°
    up towards (−0.5, 0.7) carrying about 3 W/m²: most of the light in 0.05 % of the sphere,
    which only importance sampling finds."""
    import numpy as np
    v = 1.0 - (np.arange(height) + 0.5) / height
    u = (np.arange(width) + 0.5) / width
    uu, vv = np.meshgrid(u, v)
    phi, elev = (0.5 - uu) * 2 * np.pi, (vv - 0.5) * np.pi
    d = np.stack([np.cos(phi) * np.cos(elev), np.sin(phi) * np.cos(elev), np.sin(elev)], axis=-1)
    s = np.sin(np.clip(elev, 0, None))[..., None]
    sky = np.array([0.9, 0.85, 0.8]) * 0.6 * (1 - s) + np.array([0.25, 0.45, 0.9]) * 0.5 * s
    px = np.where(elev[..., None] > 0, sky, np.array([0.15, 0.12, 0.1]) * 0.3)
    sun = np.array([-0.5, 0.7, 0.0])
    sun[2] = np.tan(np.radians(40)) * np.linalg.norm(sun[:2])
    sun /= np.linalg.norm(sun)
    disc = d @ sun > np.cos(np.radians(2.5))
    px[disc] = 500.0
    return px.astype(np.float32)


def hdr_court():
    """courtyard's open-topped room and pillar lit only by an HDR sky image on the world (an
    Environment Texture): a sun in the image, a gradient sky and a dark ground."""
    import numpy as np
    grey, red, _ = palette()
    r = room((6, 6, 3), grey)
    import bmesh
    bm = bmesh.new()
    bm.from_mesh(r.data)
    top = max(v.co.z for v in bm.verts)
    for f in [f for f in bm.faces if f.calc_center_median().z > top - 1e-3]:
        bm.faces.remove(f)
    bm.to_mesh(r.data)
    bm.free()
    box("Pillar", 0.8, (0.5, -0.4, 1.0), 15, red, height=2.5)
    px = hdr_sky_pixels()
    h, w = px.shape[:2]
    img = bpy.data.images.new("hdr_sky", w, h, float_buffer=True, alpha=False)
    img.pixels.foreach_set(np.concatenate([px[::-1], np.ones((h, w, 1), np.float32)], axis=2).ravel())
    img.pack()
    nt = bpy.context.scene.world.node_tree
    env = nt.nodes.new("ShaderNodeTexEnvironment")
    env.image = img
    env.interpolation = "Linear"
    bg = nt.nodes["Background"]
    nt.links.new(env.outputs["Color"], bg.inputs["Color"])
    bg.inputs["Strength"].default_value = 1.0


def glow_room():
    """A 5×5×3 m room lit only by a glowing 320-face ball near the ceiling, Suzanne on the floor:
    the ball's own lightmap is the light the room sends back onto an emitter."""
    grey, red, green = palette()
    room((5, 5, 3), grey)
    suzanne(1, (0.4, -0.3, 0.75), red, scale=0.75)
    box("Block", 0.6, (-1.3, 1.0, 0.3), 25, green)
    sphere("GlowBall", 0.3, (-0.6, 0.5, 2.45), material("glow", (0.8, 0.8, 0.8), emission=(1, 0.9, 0.7), strength=40.0), subdiv=3)


def glass_monkey():
    """A 4×4×3 m room with a glass Suzanne (IOR 1.6) just above a red box, a mirror panel and an
    emissive ceiling panel: caustics through a model onto a receiver right under it."""
    grey, red, green = palette()
    room((4, 4, 3), grey)
    box("RedBox", 0.8, (0.2, -0.1, 0.4), 15, red)
    suzanne(1, (0.2, -0.1, 1.25), material("glass", (1, 1, 1), roughness=0.0, transmission=1.0, ior=1.6), scale=0.45)
    bpy.ops.mesh.primitive_cube_add(size=1, location=(-1.8, 0.5, 0.9))
    m = bpy.context.active_object
    m.name = "Mirror"
    m.scale = (0.1, 1.2, 1.4)
    m.rotation_euler = (0, 0, math.radians(-12))
    apply_all(m)
    link(m, material("mirror", (0.9, 0.9, 0.9), metallic=1.0, roughness=0.0))
    light_quad(0.8, 2.9, 30.0, loc=(0.3, 0.0))


def glossy_room():
    """A 5×5×3 m room of dark, rough but glossy surfaces (Blender's default Specular IOR Level
    0.5, as glTF's and most users' materials have), a box and Suzanne under an emissive ceiling
    panel: the specular layers bounce light that a diffuse-only model loses."""
    room((5, 5, 3), glossy("wall", (0.35, 0.33, 0.3), 0.7))
    box("Block", 0.9, (0.9, -0.6, 0.45), 25, glossy("block", (0.5, 0.5, 0.55), 0.5))
    suzanne(1, (-0.8, 0.7, 0.8), glossy("monkey", (0.2, 0.25, 0.6), 0.9), scale=0.6)
    light_quad(0.8, 2.9, 25.0, loc=(0.2, 0.3))


def glossy_court():
    """A 7×5×3 m room without its ceiling, every surface rough but glossy, under a low sun (35°)
    and a sky, as in Sponza's courtyard: the sunlit floor's specular layer throws light forward
    onto the walls and a pillar at grazing angles, where a lobe reflects most."""
    open_top(room((7, 5, 3), glossy("court", (0.45, 0.42, 0.38), 0.5)))
    box("Pillar", 0.7, (-0.8, 0.4, 1.0), 20, glossy("pillar", (0.55, 0.35, 0.3), 0.7), height=2.0)
    sun_and_sky((55, 250), 3.0, (0.45, 0.6, 0.95), 0.5)


def speckle_texture(name="speckles", side=64, seed=5):
    """A glTF metallic-roughness image (roughness in G, metallic in B): rough 0.75 with round
    spots of roughness 0.12–0.2, half of them metallic 0.9, as worn stone and metal trim are.
    (Not 1: where a point has no diffuse part at all, Cycles' Diffuse bake reads 0, and a
    lightmap texel there means nothing to a renderer either.)"""
    import numpy as np
    rng = np.random.default_rng(seed)
    y, x = np.mgrid[0:side, 0:side] + 0.5
    rgba = np.zeros((side, side, 4), np.float32)
    rgba[..., 1], rgba[..., 3] = 0.75, 1.0
    for k in range(40):
        cx, cy, r = rng.random() * side, rng.random() * side, 1.5 + 3.0 * rng.random()
        inside = (x - cx) ** 2 + (y - cy) ** 2 < r * r
        rgba[inside, 1] = 0.12 + 0.08 * rng.random()
        rgba[inside, 2] = 0.9 if k % 2 else 0.0
    img = bpy.data.images.new(name, side, side, alpha=True)
    img.colorspace_settings.name = "Non-Color"
    img.pixels.foreach_set(rgba.ravel())
    img.file_format = "PNG"
    img.pack()
    return img


def speckled(name, color, img):
    """A glossy material whose roughness and metallic come from `img` by the graph Blender's
    glTF importer builds (Separate Color: green to Roughness, blue to Metallic)."""
    m = glossy(name, color, 0.75)
    nt = m.node_tree
    p = nt.nodes["Principled BSDF"]
    tex = nt.nodes.new("ShaderNodeTexImage")
    tex.image = img
    sep = nt.nodes.new("ShaderNodeSeparateColor")
    nt.links.new(tex.outputs["Color"], sep.inputs["Color"])
    nt.links.new(sep.outputs["Green"], p.inputs["Roughness"])
    nt.links.new(sep.outputs["Blue"], p.inputs["Metallic"])
    return m


def speckled_court():
    """glossy_court with a metallic-roughness texture: smooth and metal spots in rough stone,
    read by Cycles at each shading point, under the same low sun and sky."""
    img = speckle_texture()
    open_top(room((7, 5, 3), speckled("court", (0.45, 0.42, 0.38), img)))
    box("Pillar", 0.7, (-0.8, 0.4, 1.0), 20, speckled("pillar", (0.55, 0.35, 0.3), img), height=2.0)
    sun_and_sky((55, 250), 3.0, (0.45, 0.6, 0.95), 0.5)


SCENES = {f.__name__: f for f in (room_points, spot_sphere, courtyard, glass_point, area_shapes, window_room, leaf_shadow, hdr_court, glow_room, glass_monkey, glossy_room, glossy_court, speckled_court)}
