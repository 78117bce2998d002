"""What Cycles bakes into a glowing ball's own lightmap when nothing else is there.

    python3 scripts/cycles_self_light.py [--samples 256] [--res 64] [--strength 40] CASE...

CASE is SUBDIVISIONS:SAMPLING[:flat][:geo=OFFSET], e.g. `3:AUTO`, `3:FRONT`, `3:AUTO:flat`,
`3:AUTO:geo=0`: an ico sphere of radius 0.3 m (Blender's, 20·4^n faces, shaded smooth unless
`flat`), emission strength `--strength`, Emission Sampling SAMPLING (AUTO, FRONT, BACK, NONE),
its shadow terminator geometry offset set to OFFSET, alone in a black world. For each case it
prints the mean of Cycles' Diffuse bake of the ball (Direct only, Color off: the texel value of
DESIGN.md) and the most that light reaching the ball could give: a direction above the shading
normal's horizon but below the triangle's enters the ball and sees its (two-sided) emission, so
a texel can read at most strength·(1 − cos δ)/2, δ the angle between its shading normal and its
triangle's normal (0 at a face's centre). Needs bpy.
"""
import argparse
import sys

import numpy as np


def geometric_bound(obj, res, strength):
    """Per texel centre (-1 where no triangle covers it): strength·(1 − cos δ)/2."""
    me = obj.data
    me.calc_loop_triangles()
    uvs = me.uv_layers.active.data
    out = np.full((res, res), -1.0)
    ys, xs = np.mgrid[0:res, 0:res]
    centre = np.stack([(xs + 0.5) / res, (ys + 0.5) / res], axis=-1)
    for tri in me.loop_triangles:
        uv = np.array([uvs[l].uv for l in tri.loops])
        corners = np.array([me.vertices[v].co for v in tri.vertices])
        normals = np.array([me.loops[l].normal for l in tri.loops])
        ng = np.cross(corners[1] - corners[0], corners[2] - corners[0])
        ng /= np.linalg.norm(ng)
        m = np.array([uv[0] - uv[2], uv[1] - uv[2]]).T
        if abs(np.linalg.det(m)) < 1e-12:
            continue
        ab = (centre - uv[2]) @ np.linalg.inv(m).T
        bary = np.concatenate([ab, 1 - ab.sum(-1, keepdims=True)], axis=-1)
        inside = (bary >= 0).all(-1)
        n = bary[inside] @ normals
        cos_delta = np.clip((n / np.linalg.norm(n, axis=-1, keepdims=True)) @ ng, -1, 1)
        out[inside] = strength * (1 - cos_delta) / 2
    return out


def bake_case(case, samples, res, strength):
    import bpy
    parts = case.split(":")
    subdivisions, sampling = int(parts[0]), parts[1]
    flat = "flat" in parts[2:]
    geo = next((float(p[4:]) for p in parts[2:] if p.startswith("geo=")), None)
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    scene.render.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.cycles.samples = samples
    scene.cycles.use_denoising = False
    scene.cycles.use_adaptive_sampling = False
    world = bpy.data.worlds.new("black")
    scene.world = world
    world.use_nodes = True
    world.node_tree.nodes["Background"].inputs["Strength"].default_value = 0.0
    bpy.ops.mesh.primitive_ico_sphere_add(radius=0.3, subdivisions=subdivisions)
    ball = bpy.context.active_object
    if not flat:
        bpy.ops.object.shade_smooth()
    if geo is not None:
        ball.shadow_terminator_geometry_offset = geo
    bpy.ops.object.mode_set(mode="EDIT")
    bpy.ops.mesh.select_all(action="SELECT")
    bpy.ops.uv.smart_project(island_margin=0.02)
    bpy.ops.object.mode_set(mode="OBJECT")
    mat = bpy.data.materials.new("glow")
    mat.use_nodes = True
    bsdf = mat.node_tree.nodes["Principled BSDF"]
    bsdf.inputs["Base Color"].default_value = (0.8, 0.8, 0.8, 1)
    bsdf.inputs["Emission Color"].default_value = (1, 1, 1, 1)
    bsdf.inputs["Emission Strength"].default_value = strength
    bsdf.inputs["Specular IOR Level"].default_value = 0.0
    mat.cycles.emission_sampling = sampling
    ball.data.materials.append(mat)
    image = bpy.data.images.new("bake", res, res, float_buffer=True, alpha=False)
    image.pixels.foreach_set(np.full(res * res * 4, -1.0, dtype=np.float32))
    node = mat.node_tree.nodes.new("ShaderNodeTexImage")
    node.image = image
    mat.node_tree.nodes.active = node
    ball.select_set(True)
    bpy.context.view_layer.objects.active = ball
    bpy.ops.object.bake(type="DIFFUSE", pass_filter={"DIRECT"}, margin=0, use_clear=False)
    px = np.empty(res * res * 4, dtype=np.float32)
    image.pixels.foreach_get(px)
    baked = px.reshape(res, res, 4)[:, :, 0]
    bound = geometric_bound(ball, res, 0.0 if flat else strength)
    both = (baked != -1) & (bound != -1)
    centres = both & (bound <= np.quantile(bound[both], 0.1))
    return baked[both].mean(), bound[both].mean(), baked[centres].mean()


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("cases", nargs="+")
    ap.add_argument("--samples", type=int, default=256)
    ap.add_argument("--res", type=int, default=64)
    ap.add_argument("--strength", type=float, default=40.0)
    a = ap.parse_args()
    rows = [(c, *bake_case(c, a.samples, a.res, a.strength)) for c in a.cases]
    print("\n| case | Cycles' direct pass, mean | geometric bound, mean | Cycles where the bound is in its lowest tenth |")
    print("|---|---:|---:|---:|")
    for case, cycles, bound, centres in rows:
        print(f"| {case} | {cycles:.4g} | {bound:.4g} | {centres:.4g} |")


if __name__ == "__main__":
    sys.exit(main())
