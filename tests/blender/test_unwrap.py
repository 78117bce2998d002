"""Meshes without the lightmap UV layer: the engine unwraps them with xatlas and the add-on
writes the result back as the layer, only after a successful bake."""
import bmesh
import bpy
import numpy as np
import pytest

import blender_helpers as h

RES = 128


def _monkey(triangulate):
    bpy.ops.mesh.primitive_monkey_add(size=1.0, location=(0, 0, 0.8))
    ob = bpy.context.active_object
    ob.name = "Suzanne"
    if triangulate:
        bm = bmesh.new()
        bm.from_mesh(ob.data)
        bmesh.ops.triangulate(bm, faces=bm.faces[:])
        bm.to_mesh(ob.data)
        bm.free()
    for poly in ob.data.polygons:
        poly.use_smooth = True
    ob.data.materials.append(h.principled("skin", (0.8, 0.6, 0.5)))
    return ob


def test_missing_layer_is_unwrapped_and_written_back_without_overlaps(mod):
    """A triangulated, smooth Suzanne (xatlas sees one connected surface) and a cube of planar
    quads lose their Lightmap layer; the bake writes xatlas' layout back exactly."""
    floor, cube, lamp = h.small_scene()
    monkey = _monkey(triangulate=True)
    cube.data.uv_layers.remove(cube.data.uv_layers["Lightmap"])
    assert "Lightmap" not in monkey.data.uv_layers and "Lightmap" not in cube.data.uv_layers
    render_before = {o.name: [l.name for l in o.data.uv_layers if l.active_render] for o in (monkey, cube)}
    info = h.fast_bake(mod.operators, resolution=RES)
    for ob in (monkey, cube):
        layer = ob.data.uv_layers.get("Lightmap")
        assert layer is not None, ob.name
        # The new layer neither becomes the render UV map nor the active one.
        assert [l.name for l in ob.data.uv_layers if l.active_render] == render_before[ob.name]
        assert ob.data.uv_layers.active.name == "UVMap"
        tris = h.uv_triangles(ob, "Lightmap")
        assert tris.min() >= 0.0 and tris.max() <= 1.0
        twice = h.texels_covered_twice(tris, RES)
        print(f"{ob.name}: {len(tris)} triangles, {twice} texel centres covered twice at {RES}x{RES}")
        assert twice == 0
        assert ob.photonbake.lightmap is not None
        assert any(f"mesh '{ob.name}': no lightmap UVs; unwrapped with xatlas" in w for w in info.warnings)
    assert not any("face corner" in w for w in info.warnings), info.warnings


def test_an_unwrapped_quad_mesh_keeps_every_polygon_whole(mod):
    """A subdivided Suzanne of quads loses its layer: the engine is told each triangle's polygon
    and keeps every polygon in one chart, so the face-corner layer written back holds exactly
    what was baked: no texel centre inside two faces (before, with triangles alone, 18.6 % of
    the covered texel centres were)."""
    h.small_scene()
    monkey = _monkey(triangulate=False)
    bm = bmesh.new()
    bm.from_mesh(monkey.data)
    bmesh.ops.subdivide_edges(bm, edges=bm.edges[:], cuts=1, use_grid_fill=True)
    bm.to_mesh(monkey.data)
    bm.free()
    quads = sum(len(p.vertices) == 4 for p in monkey.data.polygons)
    assert quads > 0.9 * len(monkey.data.polygons)
    info = h.fast_bake(mod.operators, resolution=RES)
    assert monkey.data.uv_layers.get("Lightmap") is not None
    assert not any("face corner" in w or "stay cut" in w for w in info.warnings), info.warnings
    tris = h.uv_triangles(monkey, "Lightmap")
    twice = h.texels_covered_twice(tris, RES)
    print(f"Suzanne: {len(monkey.data.polygons)} polygons ({quads} quads), {twice} texel centres in two faces at {RES}²")
    assert twice == 0


def test_written_layer_is_the_one_the_engine_baked_with(mod):
    """Baking again with the written layer gives the same lightmap: the layer is exact."""
    floor, cube, lamp = h.small_scene()
    cube.data.uv_layers.remove(cube.data.uv_layers["Lightmap"])
    first = h.fast_bake(mod.operators, resolution=32)
    a = bpy.data.objects["Cube"].photonbake.lightmap
    px1 = np.array(a.pixels[:]).reshape(32, 32, 4)
    second = h.fast_bake(mod.operators, resolution=32)
    assert not any("mesh 'Cube': no lightmap UVs" in w for w in second.warnings)
    assert any("mesh 'Cube': no lightmap UVs" in w for w in first.warnings)
    px2 = np.array(a.pixels[:]).reshape(32, 32, 4)
    covered1, covered2 = px1[:, :, 0] > 0, px2[:, :, 0] > 0
    assert (covered1 == covered2).mean() > 0.99
    assert np.abs(px1 - px2)[covered1 & covered2].mean() < 1e-6 + 0.05 * px1[covered1].mean()


@pytest.mark.parametrize("atlas", [0, 256])
def test_a_mesh_with_a_degenerate_face_gets_its_layer(mod, atlas):
    """Sponza's sponza_036 has one zero-area triangle, which the engine drops: the UVs it returns
    still line up with the mesh's triangles (the dropped one has none), so the layer is written,
    unwrapped or moved onto an atlas page."""
    floor, cube, lamp = h.small_scene()
    monkey = _monkey(triangulate=True)
    me = monkey.data
    # Collapse one face onto a line: its corners keep their vertices, its area is zero.
    v = me.polygons[10].vertices
    me.vertices[v[2]].co = (me.vertices[v[0]].co + me.vertices[v[1]].co) / 2
    me.update()
    assert me.polygons[10].area < 1e-9
    if atlas:
        bpy.context.scene.photonbake.atlas = atlas
    info = h.fast_bake(mod.operators, resolution=None if atlas else RES)
    assert any("Suzanne" in w and "degenerate" in w for w in info.warnings), info.warnings
    layer = me.uv_layers.get("Lightmap")
    assert layer is not None, info.warnings
    tris = h.uv_triangles(monkey, "Lightmap")
    assert np.isfinite(tris).all() and tris.min() >= 0.0 and tris.max() <= 1.0
    assert monkey.photonbake.lightmap is not None


def test_corner_uvs_keep_the_first_value_and_count_conflicts(mod):
    c = mod.convert
    tri = np.array([[0, 1, 2], [0, 2, 3]])
    uvs = np.array([[[0, 0], [1, 0], [1, 1]], [[0, 0], [1, 1], [0, 1]]], np.float32)
    layer, conflicts = c.corner_uvs(tri, uvs, 4)
    assert conflicts == 0
    assert layer.tolist() == [[0, 0], [1, 0], [1, 1], [0, 1]]
    uvs[1, 1] = (0.9, 0.9)  # the second triangle disagrees at corner 2
    layer, conflicts = c.corner_uvs(tri, uvs, 4)
    assert conflicts == 1 and layer[2].tolist() == [1, 1]
    with pytest.raises(ValueError):
        c.corner_uvs(tri, uvs[:1], 4)
    # A triangle with no place (NaN: the bake dropped it) leaves its corners to the others.
    uvs[1] = np.nan
    layer, conflicts = c.corner_uvs(tri, uvs, 4)
    assert conflicts == 0 and layer.tolist() == [[0, 0], [1, 0], [1, 1], [0, 0]]
