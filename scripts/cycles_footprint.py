"""Which part of a texel Cycles' bake averages where a triangle's edge crosses the texel.

    python3 scripts/cycles_footprint.py [--res 64] [--samples 2048]

A 2 × 1 m floor of two triangles (their shared diagonal crosses texels at every offset, and so
does the floor's border) under a point light 12 cm above it, in a black world. Cycles bakes the
floor's direct light (Diffuse, Direct only, Color off: the texel value of DESIGN.md). Each
texel is then modelled from the light's closed form, I·cos θ/d², over the central half of the
texel (the footprint DESIGN.md gives) in four ways:
- the whole footprint;
- only the part of it on the triangle under the texel centre;
- the footprint's points off that triangle folded back in by Cycles' `bake_clamp_mirror_repeat`
  on the barycentrics, in either of two conventions for which two barycentrics it folds.

One scale, fitted on the texels whose footprint no edge crosses, relates the model to Cycles.
For the texels an edge crosses it prints the median and RMS of Cycles over each model. Needs bpy.
"""
import argparse
import math

import numpy as np

VERTS = [(-1.0, -0.5, 0.0), (1.0, -0.5, 0.0), (1.0, 0.5, 0.0), (-1.0, 0.5, 0.0)]
TRIS = [(0, 1, 2), (0, 2, 3)]
LAMP = (0.13, 0.04, 0.12)


def uv_of(p):
    """A scale and offset that put texel centres at every distance from the diagonal."""
    return (0.03 + (p[0] + 1.0) / 2.0 * 0.93, 0.11 + (p[1] + 0.5) * 0.61)


def cycles_direct(res, samples):
    """Cycles' bake of the floor's direct light, (res, res), row 0 at v = 0; -1 where uncovered."""
    import bpy

    bpy.ops.wm.read_factory_settings(use_empty=True)
    sc = bpy.context.scene
    me = bpy.data.meshes.new("floor")
    me.from_pydata(VERTS, [], TRIS)
    me.update()
    uvs = me.uv_layers.new(name="Lightmap")
    for poly in me.polygons:
        for loop, vert in zip(poly.loop_indices, poly.vertices):
            uvs.data[loop].uv = uv_of(VERTS[vert])
    floor = bpy.data.objects.new("Floor", me)
    sc.collection.objects.link(floor)
    mat = bpy.data.materials.new("white")
    bsdf = mat.node_tree.nodes["Principled BSDF"]
    bsdf.inputs["Base Color"].default_value = (0.8, 0.8, 0.8, 1.0)
    bsdf.inputs["Specular IOR Level"].default_value = 0.0
    me.materials.append(mat)
    light = bpy.data.lights.new("lamp", "POINT")
    light.energy = 100.0
    light.shadow_soft_size = 0.0
    lamp = bpy.data.objects.new("lamp", light)
    lamp.location = LAMP
    sc.collection.objects.link(lamp)
    world = bpy.data.worlds.new("black")
    world.node_tree.nodes["Background"].inputs[1].default_value = 0.0
    sc.world = world
    sc.render.engine = "CYCLES"
    sc.cycles.device = "CPU"
    sc.cycles.samples = samples
    sc.cycles.use_denoising = False
    sc.cycles.use_adaptive_sampling = False
    img = bpy.data.images.new("bake", res, res, float_buffer=True, alpha=False)
    img.pixels.foreach_set(np.full(res * res * 4, -1.0, dtype=np.float32))
    node = mat.node_tree.nodes.new("ShaderNodeTexImage")
    node.image = img
    uv_node = mat.node_tree.nodes.new("ShaderNodeUVMap")
    uv_node.uv_map = "Lightmap"
    mat.node_tree.links.new(uv_node.outputs["UV"], node.inputs["Vector"])
    mat.node_tree.nodes.active = node
    bpy.context.view_layer.objects.active = floor
    floor.select_set(True)
    bpy.ops.object.bake(type="DIFFUSE", pass_filter={"DIRECT"}, margin=0, use_clear=False, uv_layer="Lightmap")
    px = np.empty(res * res * 4, dtype=np.float32)
    img.pixels.foreach_get(px)
    return px.reshape(res, res, 4)[:, :, :3].mean(axis=2)


def irradiance(q):
    d = np.array(LAMP) - q
    r2 = d @ d
    return d[2] / math.sqrt(r2) / r2


def barycentric(uv, tri, uvs):
    a, b, c = (uvs[i] for i in tri)
    l1, l2 = np.linalg.solve(np.array([b - a, c - a]).T, uv - a)
    return np.array([1.0 - l1 - l2, l1, l2])


def mirror(x, top):
    """`x` reflected into [0, top] at both ends, repeatedly (Cycles' mirror repeat)."""
    if top <= 0.0:
        return 0.0
    r = x % (2.0 * top)
    return 2.0 * top - r if r > top else r


def fold(b, first, second):
    """Barycentrics `b` folded into the triangle: `first` into [0, 1], then `second` into
    [0, 1 − first]."""
    u = mirror(b[first], 1.0)
    v = mirror(b[second], 1.0 - u)
    out = np.empty(3)
    out[first], out[second] = u, v
    out[3 - first - second] = 1.0 - u - v
    return out


def model_rows(cycles, res, grid=16):
    """Per covered texel: (crossed by an edge, Cycles, the four models)."""
    pos = [np.array(v) for v in VERTS]
    uvs = [np.array(uv_of(v)) for v in VERTS]
    point = lambda b, tri: sum(b[k] * pos[tri[k]] for k in range(3))
    offsets = [(np.array([i, j]) + 0.5) / grid - 0.5 for i in range(grid) for j in range(grid)]
    rows = []
    for y in range(res):
        for x in range(res):
            if cycles[y, x] < 0:
                continue
            centre = np.array([x + 0.5, y + 0.5]) / res
            owners = [t for t in TRIS if (barycentric(centre, t, uvs) >= 0).all()]
            if not owners:
                continue
            tri = owners[-1]  # a centre on the shared edge belongs to the later triangle
            whole, owner, fold_a, fold_b, crossed = [], [], [], [], False
            for off in offsets:
                b = barycentric(centre + off * 0.5 / res, tri, uvs)
                e = irradiance(point(b, tri))
                whole.append(e)
                if (b >= 0).all():
                    owner.append(e)
                else:
                    crossed = True
                fold_a.append(irradiance(point(fold(b, 0, 1), tri)))
                fold_b.append(irradiance(point(fold(b, 1, 2), tri)))
            rows.append((crossed, cycles[y, x], np.mean(whole), np.mean(owner), np.mean(fold_a), np.mean(fold_b)))
    return np.array(rows, dtype=float)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--res", type=int, default=64)
    ap.add_argument("--samples", type=int, default=2048)
    args = ap.parse_args()
    rows = model_rows(cycles_direct(args.res, args.samples), args.res)
    clear = rows[:, 0] == 0
    scale = np.median(rows[clear, 1] / rows[clear, 2])
    spread = np.std(rows[clear, 1] / (scale * rows[clear, 2]))
    print(f"{clear.sum()} texels clear of edges: Cycles over the model, RMS spread {spread:.4f}")
    crossed = rows[~clear]
    for name, col in (("whole footprint", 2), ("owner's part only", 3), ("folded, u=b0 v=b1", 4), ("folded, u=b1 v=b2", 5)):
        r = crossed[:, 1] / (scale * crossed[:, col])
        print(f"{name:18s} {len(crossed)} texels an edge crosses: median {np.median(r):.4f}, RMS {np.sqrt(np.mean((r - 1) ** 2)):.4f}")


if __name__ == "__main__":
    main()
