"""Results in the .blend: EXRs beside it, images reused on a second bake, packing when the file
was never saved, caustic maps that come and go."""
import os

import bpy
import numpy as np
import photonbake
import pytest

import blender_helpers as h


def _pixels(img):
    a = np.empty(len(img.pixels), np.float32)
    img.pixels.foreach_get(a)
    return a.reshape(img.size[1], img.size[0], 4)


def test_a_second_bake_replaces_the_images(mod, tmp_path):
    floor, cube, lamp = h.small_scene()
    bpy.ops.wm.save_as_mainfile(filepath=str(tmp_path / "scene.blend"))
    before = h.file_signature()
    first = h.fast_bake(mod.operators)
    assert h.file_signature() != before  # the signature sees what a bake changes
    assert sorted(os.listdir(tmp_path / "lightmaps")) == ["Cube.lightmap.exr", "Floor.lightmap.exr"]
    img = bpy.data.objects["Floor"].photonbake.lightmap
    assert img.name == "Floor_lightmap"
    assert img.filepath == "//lightmaps/Floor.lightmap.exr"
    assert img.is_float and img.colorspace_settings.name in ("Linear Rec.709", "Linear", "Non-Color")
    assert img.packed_file is None
    on_disk = photonbake.read_exr(str(tmp_path / "lightmaps" / "Floor.lightmap.exr"))
    assert np.allclose(_pixels(img)[::-1, :, :3], on_disk, atol=1e-6)
    one = _pixels(img).copy()
    names = sorted(i.name for i in bpy.data.images)

    lamp.data.energy *= 2.0
    second = h.fast_bake(mod.operators)
    assert sorted(i.name for i in bpy.data.images) == names  # no .001
    assert bpy.data.objects["Floor"].photonbake.lightmap == img
    two = _pixels(img)
    lit = one[:, :, 0] > 0.05
    ratio = np.median(two[lit, 0] / one[lit, 0])
    assert ratio == pytest.approx(2.0, rel=0.05)
    assert first.files["Floor"]["lightmap"] == second.files["Floor"]["lightmap"]


def test_an_unsaved_file_gets_packed_images(mod):
    h.small_scene()
    info = h.fast_bake(mod.operators)
    assert info.packed
    assert not os.path.exists(info.out_dir)  # the temporary folder is gone
    img = bpy.data.objects["Cube"].photonbake.lightmap
    assert img.packed_file is not None
    assert img.filepath == "//lightmaps/Cube.lightmap.exr"
    assert _pixels(img)[:, :, 0].max() > 0.0
    first = _pixels(img).copy()
    bpy.data.objects["Lamp"].data.energy *= 3.0
    h.fast_bake(mod.operators)
    assert len([i for i in bpy.data.images if i.name.startswith("Cube_lightmap")]) == 1
    assert img.packed_file is not None
    lit = first[:, :, 0] > 0.05
    assert np.median(_pixels(img)[lit, 0] / first[lit, 0]) == pytest.approx(3.0, rel=0.05)


def test_packed_results_survive_saving_and_reopening(mod, tmp_path):
    h.small_scene()
    h.fast_bake(mod.operators)
    path = str(tmp_path / "later.blend")
    bpy.ops.wm.save_as_mainfile(filepath=path)
    bpy.ops.wm.open_mainfile(filepath=path)
    img = bpy.data.objects["Floor"].photonbake.lightmap
    assert img is not None and img.packed_file is not None and _pixels(img)[:, :, 0].max() > 0
    # Baking the now-saved file writes //lightmaps and replaces the packed image by the file.
    h.fast_bake(mod.operators)
    assert img.packed_file is None and img.filepath == "//lightmaps/Floor.lightmap.exr"
    assert os.path.isfile(tmp_path / "lightmaps" / "Floor.lightmap.exr")


def test_caustic_maps_appear_and_stale_ones_go(mod, tmp_path):
    floor = h.plane("Floor", material=h.principled("floor"))
    glass = h.principled("glass", (1, 1, 1), Transmission_Weight=1.0, IOR=1.5, Roughness=0.0)
    bpy.ops.mesh.primitive_uv_sphere_add(radius=0.4, location=(0, 0, 0.8))
    ball = bpy.context.active_object
    ball.name = "Ball"
    ball.data.materials.append(glass)
    # A lamp with a radius: Cycles sees a light of zero size in no mirror or glass, nor do we.
    lamp = h.light("POINT", "Lamp", 300.0, (0, 0, 3), shadow_soft_size=0.1)
    bpy.ops.wm.save_as_mainfile(filepath=str(tmp_path / "caustics.blend"))
    info = h.fast_bake(mod.operators, resolution=32)
    assert info.files["Floor"]["caustics"] is not None
    assert "Ball" not in info.files  # clear glass has nothing diffuse to light
    cm = floor.photonbake.caustic_map
    assert cm is not None and cm.name == "Floor_caustics"
    assert os.path.isfile(tmp_path / "lightmaps" / "Floor.caustics.exr")
    ball.hide_render = True
    info = h.fast_bake(mod.operators, resolution=32)
    assert info.files["Floor"]["caustics"] is None
    assert floor.photonbake.caustic_map is None
    assert "Floor_caustics" not in bpy.data.images
    assert not os.path.exists(tmp_path / "lightmaps" / "Floor.caustics.exr")
    ball.hide_render = False
    lamp.data.shadow_soft_size = 0.0
    info = h.fast_bake(mod.operators, resolution=32)
    assert info.files["Floor"]["caustics"] is None, "a lamp of zero size makes no caustics"


def test_file_names_are_the_clis_safe_names(mod, tmp_path):
    a = h.plane("Wall/1 (a)")
    b = h.plane("Wall_1 _a_", z=1)
    bpy.ops.wm.save_as_mainfile(filepath=str(tmp_path / "names.blend"))
    h.light("SUN", "Sun", 3.0)
    info = h.fast_bake(mod.operators)
    stems = {k: v["stem"] for k, v in info.files.items()}
    assert stems == dict(zip(sorted(stems), photonbake.safe_names(sorted(stems))))
    assert len(set(stems.values())) == 2 and all("/" not in s for s in stems.values())
    for name, files in info.files.items():
        assert os.path.dirname(files["lightmap"]) == str(tmp_path / "lightmaps")
    assert a.photonbake.lightmap.name == "Wall/1 (a)_lightmap"
    assert b.photonbake.lightmap.name == "Wall_1 _a__lightmap"


def test_the_report_is_kept_for_the_panel(mod):
    h.small_scene()
    bad = h.principled("noisy")
    nt = bad.node_tree
    nt.links.new(nt.nodes.new("ShaderNodeTexNoise").outputs["Fac"], nt.nodes["Principled BSDF"].inputs["Metallic"])
    bpy.data.objects["Cube"].data.materials[0] = bad
    info = h.fast_bake(mod.operators)
    import json
    report = json.loads(bpy.context.scene.photonbake.last_report)
    assert report["objects"] == 2 and report["seconds"] == pytest.approx(info.seconds, abs=1e-3)
    assert any("material 'noisy': Metallic comes from a Noise Texture" in w for w in report["warnings"])
    assert report["preset"] == "DRAFT"


def test_disabled_objects_are_baked_around_but_get_nothing(mod):
    floor, cube, lamp = h.small_scene()
    cube.photonbake.enabled = False
    info = h.fast_bake(mod.operators)
    assert info.objects == ["Floor"]
    assert cube.photonbake.lightmap is None
    # The cube still casts its shadow on the floor: the texel under it is darker than a corner.
    img = _pixels(floor.photonbake.lightmap)
    assert img[8, 8, 0] < 0.5 * img[2, 13, 0]


def test_operator_in_background_mode_runs_synchronously(mod):
    h.small_scene()
    bpy.context.scene.photonbake.preset = "DRAFT"
    bpy.data.objects["Floor"].photonbake.resolution = 16
    bpy.data.objects["Cube"].photonbake.resolution = 16
    assert bpy.app.background
    assert bpy.ops.photonbake.bake_lightmaps() == {"FINISHED"}
    assert bpy.data.objects["Floor"].photonbake.lightmap is not None
    assert bpy.data.objects["Floor"].photonbake.lightmap.size[:] == (16, 16)
