"""Baked glTF export from Blender (`photonbake.export_gltf`): Blender's own exporter, then the
lightmaps added by the binding's `gltf_add_lightmaps`.

cornell.blend (a copy: shared/ is read-only) is baked once with DRAFT at 64² and saved; each test
opens that file. Checked: the Khronos glTF-Validator finds no errors and no warnings, the round
trip keeps what Blender's plain export has (nodes, materials, textures), every baked object's
material points with the right texCoord at the TEXCOORD_n that holds its lightmap UV layer (per
loop, also with the layer first and with it as the render UV map), the textures decode to the
baked EXRs, and the .blend is left exactly as it was.
"""
import importlib
import json
import os
import shutil
import subprocess
import sys

import bpy
import numpy as np
import photonbake
import pytest

import blender_helpers as h
from blender_helpers import ROOT

WEB = os.path.join(ROOT, "web")
sys.path.insert(0, os.path.join(ROOT, "tests", "web"))
import gltf_probe  # noqa: E402  (numpy-only glTF reader shared with the web tests)

ADDON = "bl_ext.user_default.photonbake"
OBJECTS = ("Room", "ShortBox", "TallBox")
RESOLUTION = 64


def _reference():
    for path in (os.path.join(ROOT, "..", "shared", "reference"), "/work/shared/reference"):
        if os.path.isdir(path):
            return os.path.abspath(path)
    pytest.skip("shared/reference is not available")


@pytest.fixture(scope="module")
def baked_blend(tmp_path_factory):
    """cornell.blend baked (DRAFT, 64²) and saved, its EXRs in //lightmaps/."""
    folder = tmp_path_factory.mktemp("cornell")
    blend = str(folder / "cornell.blend")
    shutil.copy(os.path.join(_reference(), "cornell", "cornell.blend"), blend)
    bpy.ops.wm.open_mainfile(filepath=blend)
    operators = importlib.import_module(f"{ADDON}.operators")
    info = operators.bake_scene(bpy.context, preset="DRAFT", resolution=RESOLUTION)
    print(f"\ncornell.blend DRAFT {RESOLUTION}² bake: {info.seconds:.1f} s, objects {info.objects}")
    assert info.objects == list(OBJECTS)
    bpy.ops.wm.save_mainfile()
    return blend


@pytest.fixture
def cornell(baked_blend):
    bpy.ops.wm.open_mainfile(filepath=baked_blend)
    return baked_blend


def _validate(path):
    node = shutil.which("node")
    if node is None or not os.path.isdir(os.path.join(WEB, "node_modules", "gltf-validator")):
        pytest.fail("needs node and web/node_modules (cd web && npm install)", pytrace=False)
    proc = subprocess.run([node, os.path.join(WEB, "validate.mjs"), path, "--json"], cwd=WEB,
                          capture_output=True, text=True, timeout=120)
    report = json.loads(proc.stdout)
    issues = report["issues"]
    sev = {0: "error", 1: "warning", 2: "info", 3: "hint"}
    print(f"[validator] {os.path.basename(path)}: errors {issues['numErrors']}, warnings {issues['numWarnings']}, "
          f"infos {issues['numInfos']}, hints {issues['numHints']}")
    for m in issues["messages"]:
        if m["severity"] <= 1 or m["code"] == "UNSUPPORTED_EXTENSION":
            print(f"  [{sev[m['severity']]}] {m['code']} {m.get('pointer', '')}: {m['message']}")
    return proc.returncode, issues


def _plain_export(path, mod):
    """Blender's own export with the options the operator uses."""
    assert bpy.ops.export_scene.gltf(filepath=str(path), **mod.export.EXPORT_OPTIONS) == {"FINISHED"}
    return gltf_probe.load_glb(str(path))


def _state():
    """Selection, active object and mode: what the exporter may touch besides data."""
    layer = bpy.context.view_layer
    active = layer.objects.active
    return (sorted(o.name for o in layer.objects if o.select_get()), active.name if active else None,
            active.mode if active else None, bpy.context.scene.frame_current, sorted(bpy.context.scene.keys()))


def _datablocks():
    out = {}
    for attr in dir(bpy.data):
        coll = getattr(bpy.data, attr, None)
        if isinstance(coll, bpy.types.bpy_prop_collection) and attr not in ("window_managers", "workspaces", "screens"):
            out[attr] = sorted(i.name_full for i in coll)
    return out


def _print_report(info):
    print(f"[{info.mode}] {info.filepath}: {info.seconds:.2f} s, texcoords {info.texcoords}")
    for t in info.report["textures"]:
        print(f"  {t['object']:<9} intensity {t['intensity']:.4f}  8-bit quantisation rel. RMSE "
              f"{t['quantization_rel_rmse'] * 100:.3f} %")
    for w in info.warnings:
        print(f"  warning: {w}")


def _glb_pairs(gl, node_name, texcoord):
    """{(position, uv)} of a node's mesh, rounded, for TEXCOORD_<texcoord>."""
    node = gl.json["nodes"][gl.node_index(node_name)]
    out = set()
    for p in gl.json["meshes"][node["mesh"]]["primitives"]:
        pos = gl.accessor(p["attributes"]["POSITION"])
        uv = gl.accessor(p["attributes"][f"TEXCOORD_{texcoord}"])
        out |= {(tuple(a), tuple(b)) for a, b in zip(np.round(pos, 5), np.round(uv, 5))}
    return out


def _blender_pairs(obj, layer_name):
    """{(position, uv)} per loop of the evaluated mesh, in glTF's axes (x, z, -y) and v (1 - v),
    computed in float32 as the exporter does."""
    me = obj.evaluated_get(bpy.context.evaluated_depsgraph_get()).data
    co = np.empty(len(me.vertices) * 3, np.float32)
    me.vertices.foreach_get("co", co)
    co = co.reshape(-1, 3)
    vi = np.empty(len(me.loops), np.int32)
    me.loops.foreach_get("vertex_index", vi)
    uv = np.empty(len(me.loops) * 2, np.float32)
    me.uv_layers[layer_name].uv.foreach_get("vector", uv)
    uv = uv.reshape(-1, 2)
    pos = co[vi][:, [0, 2, 1]] * np.array([1, 1, -1], np.float32)
    gl_uv = np.stack([uv[:, 0], np.float32(1.0) - uv[:, 1]], axis=1)
    return {(tuple(a), tuple(b)) for a, b in zip(np.round(pos.astype(np.float64), 5),
                                                 np.round(gl_uv.astype(np.float64), 5))}


def _material_of(gl, node_name):
    node = gl.json["nodes"][gl.node_index(node_name)]
    return [gl.json["materials"][p["material"]] for p in gl.json["meshes"][node["mesh"]]["primitives"]]


def _decoded(gl, texture):
    """A texture as linear RGB (H, W, 3), row 0 = the PNG's first row."""
    src = gl.json["textures"][texture]["source"]
    return gltf_probe.srgb_to_linear(gl.image_rgba(src)[..., :3] / 255.0)


# ---------------------------------------------------------------- the export on cornell.blend

@pytest.mark.parametrize("mode", ["LIGHTMAP", "UNLIT"])
def test_cornell_export_validates_and_keeps_blenders_export(cornell, mod, tmp_path, mode):
    plain = _plain_export(tmp_path / "plain.glb", mod)
    rc, issues = _validate(str(tmp_path / "plain.glb"))
    assert rc == 0 and issues["numErrors"] == 0

    out = str(tmp_path / f"cornell_{mode.lower()}.glb")
    info = mod.export.export_gltf(bpy.context, out, mode)
    _print_report(info)
    assert info.objects == list(OBJECTS)
    assert [t["object"] for t in info.report["textures"]] == list(OBJECTS)
    # Unlit: cornell's lighting goes well above 1, so albedo × lighting clips, and says so.
    assert [w for w in info.warnings if "clip" not in w] == []
    assert (mode == "UNLIT") == bool(info.warnings)
    if mode == "LIGHTMAP":  # (unlit: the figure includes the clipping of values above 1)
        for t in info.report["textures"]:
            assert t["quantization_rel_rmse"] < 0.02, t

    # (a) the Khronos validator: no errors, no warnings (MOZ_lightmap is an info).
    rc, issues = _validate(out)
    assert rc == 0 and issues["numErrors"] == 0 and issues["numWarnings"] == 0
    if mode == "LIGHTMAP":
        assert any(m["code"] == "UNSUPPORTED_EXTENSION" and "MOZ_lightmap" in m["message"] for m in issues["messages"])

    # (b) what Blender exported is all there: nodes (names, order), materials, textures.
    gl = gltf_probe.load_glb(out)
    names = [n.get("name") for n in plain.json["nodes"]]
    assert [n.get("name") for n in gl.json["nodes"]] == names
    assert len(gl.json["scenes"]) == len(plain.json["scenes"]) == 1
    assert sorted(gl.json["scenes"][0]["nodes"]) == sorted(plain.json["scenes"][0]["nodes"])
    for a, b in zip(plain.json["nodes"], gl.json["nodes"]):
        for key in ("translation", "rotation", "scale", "children", "camera", "extensions"):
            assert a.get(key) == b.get(key), (a.get("name"), key)
    plain_materials = [m["name"] for m in plain.json["materials"]]
    materials = [m["name"] for m in gl.json["materials"]]
    assert materials[:len(plain_materials)] == plain_materials
    # Materials shared by several baked objects are copied per object as '<material>.<object>'.
    for extra in materials[len(plain_materials):]:
        base, _, obj = extra.rpartition(".")
        assert base in plain_materials and obj in OBJECTS, extra
    for i, m in enumerate(plain.json.get("textures", [])):
        assert gl.json["textures"][i] == m
    assert len(gl.json.get("textures", [])) == len(plain.json.get("textures", [])) + len(OBJECTS)
    assert len(gl.json.get("images", [])) == len(plain.json.get("images", [])) + len(OBJECTS)
    assert set(plain.json.get("extensionsUsed", [])) <= set(gl.json["extensionsUsed"])
    for i, mesh in enumerate(plain.json["meshes"]):
        assert [sorted(p["attributes"]) for p in mesh["primitives"]] == \
            [sorted(p["attributes"]) for p in gl.json["meshes"][i]["primitives"]]

    # (c) each baked object's material points at its lightmap UVs.
    ext = "MOZ_lightmap" if mode == "LIGHTMAP" else "KHR_materials_unlit"
    assert ext in gl.json["extensionsUsed"]
    for name in OBJECTS:
        obj = bpy.data.objects[name]
        n = obj.data.uv_layers.find(obj.photonbake.uv_layer)
        assert info.texcoords[name] == n == 1
        assert _glb_pairs(gl, name, n) == _blender_pairs(obj, "Lightmap"), name
        assert _glb_pairs(gl, name, 0) == _blender_pairs(obj, "UVMap"), name
        mats = _material_of(gl, name)
        textures = set()
        for mat in mats:
            if mode == "LIGHTMAP":
                moz = mat["extensions"]["MOZ_lightmap"]
                assert moz["texCoord"] == n
                textures.add(moz["index"])
                intensity = moz["intensity"]
            else:
                assert mat["extensions"] == {"KHR_materials_unlit": {}}
                tex = mat["pbrMetallicRoughness"]["baseColorTexture"]
                assert tex["texCoord"] == n
                textures.add(tex["index"])
        assert len(textures) == 1, (name, textures)
        texture = textures.pop()
        assert gl.json["textures"][texture]["name"] == f"{name}_lightmap"
        # The texture is this object's bake (row 0 at the top, as in the EXR).
        values = photonbake.read_exr(bpy.path.abspath(obj.photonbake.lightmap.filepath))
        decoded = _decoded(gl, texture)
        assert decoded.shape == values.shape == (RESOLUTION, RESOLUTION, 3)
        if mode == "LIGHTMAP":
            assert abs(intensity - float(values.max())) <= 1e-4 * float(values.max())
            got = decoded * intensity
        else:
            albedo = np.array(plain.json["materials"][plain.json["meshes"][plain.json["nodes"][
                gl.node_index(name)]["mesh"]]["primitives"][0]["material"]]["pbrMetallicRoughness"]
                ["baseColorFactor"][:3])
            if name != "Room":  # one material: the whole texture is albedo × lighting
                print(f"  {name}: {np.mean(values * albedo > 1.0) * 100:.1f} % of the channels of albedo × "
                      "lighting are above 1 and clip")
                values = np.clip(values * albedo, 0.0, 1.0)
            else:
                values = None
            got = decoded
        if values is not None:
            lit = values.max(axis=2) > 0
            rel = np.sqrt(np.mean((got[lit] - values[lit]) ** 2)) / np.mean(values[lit])
            print(f"  {name}: decoded texture vs the EXR{' × albedo' if mode == 'UNLIT' else ''}: rel. RMSE "
                  f"{rel * 100:.3f} %")
            assert rel < 0.02


def test_texcoord_follows_the_layer_order_not_the_active_or_render_layer(cornell, mod, tmp_path):
    """io_scene_gltf2 writes TEXCOORD_i = uv_layers[i]: the index moves with the layer's
    position and ignores which layer is active or active for render."""
    room = bpy.data.objects["Room"]
    me = room.data
    me.uv_layers["Lightmap"].active_render = True
    me.uv_layers.active = me.uv_layers["Lightmap"]
    info = mod.export.export_gltf(bpy.context, str(tmp_path / "render.glb"))
    gl = gltf_probe.load_glb(str(tmp_path / "render.glb"))
    assert info.texcoords["Room"] == 1
    assert _glb_pairs(gl, "Room", 1) == _blender_pairs(room, "Lightmap")
    # The lightmap layer first: move UVMap behind it.
    me.uv_layers.active = me.uv_layers["UVMap"]
    me.uv_layers["UVMap"].active_render = True
    uv = np.empty(len(me.loops) * 2, np.float32)
    me.uv_layers["UVMap"].uv.foreach_get("vector", uv)
    me.uv_layers.remove(me.uv_layers["UVMap"])
    layer = me.uv_layers.new(name="UVMap")
    layer.uv.foreach_set("vector", uv)
    me.uv_layers.active = layer
    layer.active_render = True
    assert [l.name for l in me.uv_layers] == ["Lightmap", "UVMap"]
    info = mod.export.export_gltf(bpy.context, str(tmp_path / "first.glb"))
    _print_report(info)
    gl = gltf_probe.load_glb(str(tmp_path / "first.glb"))
    assert info.texcoords == {"Room": 0, "ShortBox": 1, "TallBox": 1}
    assert _glb_pairs(gl, "Room", 0) == _blender_pairs(room, "Lightmap")
    assert _glb_pairs(gl, "Room", 1) == _blender_pairs(room, "UVMap")
    for mat in _material_of(gl, "Room"):
        assert mat["extensions"]["MOZ_lightmap"]["texCoord"] == 0
    rc, issues = _validate(str(tmp_path / "first.glb"))
    assert rc == 0 and issues["numErrors"] == 0 and issues["numWarnings"] == 0


def test_operator_leaves_the_blend_as_it_was(cornell, mod, tmp_path):
    bpy.data.objects["ShortBox"].select_set(True)
    bpy.context.view_layer.objects.active = bpy.data.objects["TallBox"]
    before, state, blocks = h.file_signature(), _state(), _datablocks()
    out = str(tmp_path / "op.glb")
    assert bpy.ops.photonbake.export_gltf(filepath=out) == {"FINISHED"}
    assert bpy.ops.photonbake.export_gltf(filepath=str(tmp_path / "op_unlit.glb"), mode="UNLIT") == {"FINISHED"}
    assert os.path.getsize(out) > 0 and os.path.getsize(tmp_path / "op_unlit.glb") > 0
    assert h.file_signature() == before
    assert _state() == state
    assert _datablocks() == blocks
    gl = gltf_probe.load_glb(out)
    assert all("MOZ_lightmap" in m["extensions"] for name in OBJECTS for m in _material_of(gl, name))


def test_edit_mode_and_preview_materials_survive_an_export(cornell, mod, tmp_path):
    """The exporter leaves edit mode and would see "Show Baked Lighting"'s preview copies: the
    export gets the user's materials and both are put back."""
    bpy.context.scene.photonbake.show_baked = True
    room = bpy.data.objects["Room"]
    assert room.material_slots[0].material.name.endswith(".pbpreview")
    bpy.context.view_layer.objects.active = room
    before, blocks = h.file_signature(), _datablocks()
    bpy.ops.object.mode_set(mode="EDIT")
    state = _state()
    out = str(tmp_path / "preview.glb")
    assert bpy.ops.photonbake.export_gltf(filepath=out) == {"FINISHED"}
    assert room.mode == "EDIT" and _state() == state
    bpy.ops.object.mode_set(mode="OBJECT")
    assert h.file_signature() == before and _datablocks() == blocks
    assert room.material_slots[0].material.name.endswith(".pbpreview")
    gl = gltf_probe.load_glb(out)
    names = {m["name"] for m in gl.json["materials"]}
    assert not any(".pbpreview" in n for n in names) and {"grey", "red", "green"} <= names


# ---------------------------------------------------------------- errors

def test_nothing_baked_is_an_error_and_the_target_is_untouched(mod, tmp_path):
    h.small_scene()
    out = tmp_path / "scene.glb"
    out.write_bytes(b"keep me")
    with pytest.raises(RuntimeError, match="nothing to export: no object has a baked lightmap"):
        bpy.ops.photonbake.export_gltf(filepath=str(out))
    assert out.read_bytes() == b"keep me"


def test_an_exporter_failure_is_an_error_and_the_target_is_untouched(cornell, mod, tmp_path, monkeypatch):
    out = tmp_path / "scene.glb"
    out.write_bytes(b"keep me")
    before, state, blocks = h.file_signature(), _state(), _datablocks()

    def broken(path):
        raise RuntimeError("Blender's glTF exporter failed: simulated")

    monkeypatch.setattr(mod.export, "run_blender_exporter", broken)
    with pytest.raises(RuntimeError, match="Baked glTF export failed: Blender's glTF exporter failed: simulated"):
        bpy.ops.photonbake.export_gltf(filepath=str(out))
    assert out.read_bytes() == b"keep me"
    monkeypatch.undo()
    with pytest.raises(RuntimeError, match="does not exist"):
        bpy.ops.photonbake.export_gltf(filepath=str(tmp_path / "missing" / "scene.glb"))
    assert h.file_signature() == before and _state() == state and _datablocks() == blocks


def test_a_renamed_lightmap_layer_is_a_warning_and_that_object_is_left_out(cornell, mod, tmp_path):
    bpy.data.objects["TallBox"].data.uv_layers["Lightmap"].name = "Other"
    info = mod.export.export_gltf(bpy.context, str(tmp_path / "partial.glb"))
    assert info.objects == ["Room", "ShortBox"]
    assert any("TallBox" in w and "no UV layer 'Lightmap'" in w for w in info.warnings)
    gl = gltf_probe.load_glb(str(tmp_path / "partial.glb"))
    assert all("extensions" not in m or "MOZ_lightmap" not in m["extensions"] for m in _material_of(gl, "TallBox"))
    for name in ("Room", "ShortBox"):
        bpy.data.objects[name].data.uv_layers["Lightmap"].name = "Other"
    out = tmp_path / "none.glb"
    with pytest.raises(RuntimeError, match="no baked object has a usable lightmap"):
        bpy.ops.photonbake.export_gltf(filepath=str(out))
    assert not out.exists()


# ---------------------------------------------------------------- packed images (unsaved file)

def test_packed_lightmaps_of_an_unsaved_file_are_read_from_their_pixels(mod, tmp_path):
    floor, cube, lamp = h.small_scene()
    h.fast_bake(mod.operators, resolution=16)
    img = floor.photonbake.lightmap
    assert img.packed_file is not None
    # Oracle: the packed EXR bytes, read by the binding.
    exr = tmp_path / "packed.exr"
    exr.write_bytes(img.packed_file.data)
    expected = photonbake.read_exr(str(exr))
    got = mod.export.image_values(img)
    assert got.shape == expected.shape == (16, 16, 3)
    assert np.allclose(got, expected, rtol=1e-6, atol=1e-7)
    info = mod.export.export_gltf(bpy.context, str(tmp_path / "small.glb"))
    _print_report(info)
    assert info.objects == ["Cube", "Floor"] and info.texcoords == {"Cube": 1, "Floor": 1}
    rc, issues = _validate(str(tmp_path / "small.glb"))
    assert rc == 0 and issues["numErrors"] == 0 and issues["numWarnings"] == 0


def test_the_caustic_map_is_added_to_the_lightmap(mod, tmp_path):
    floor, cube, lamp = h.small_scene()
    h.fast_bake(mod.operators, resolution=16)
    lm = mod.export.image_values(floor.photonbake.lightmap)
    caustics = np.zeros((16, 16, 3), np.float32)
    caustics[2:6, 3:9] = (0.5, 1.5, 0.25)  # rows from the top, as in an EXR
    img = bpy.data.images.new("Floor_caustics", 16, 16, float_buffer=True, alpha=False)
    rgba = np.concatenate([caustics, np.ones((16, 16, 1), np.float32)], axis=2)[::-1]  # Blender: bottom row first
    img.pixels.foreach_set(rgba.ravel())
    floor.photonbake.caustic_map = img
    np.testing.assert_allclose(mod.export.lighting(floor), lm + caustics, rtol=1e-6)
    out = str(tmp_path / "caustics.glb")
    info = mod.export.export_gltf(bpy.context, out)
    gl = gltf_probe.load_glb(out)
    moz = _material_of(gl, "Floor")[0]["extensions"]["MOZ_lightmap"]
    total = lm + caustics
    assert abs(moz["intensity"] - float(total.max())) <= 1e-4 * float(total.max())
    got = _decoded(gl, moz["index"]) * moz["intensity"]
    lit = total.max(axis=2) > 0
    assert np.sqrt(np.mean((got[lit] - total[lit]) ** 2)) / np.mean(total[lit]) < 0.02
    assert info.objects == ["Cube", "Floor"]
    # A caustic map of another size is an error for that object only.
    floor.photonbake.caustic_map = bpy.data.images.new("small", 8, 8, float_buffer=True)
    info = mod.export.export_gltf(bpy.context, out)
    assert info.objects == ["Cube"]
    assert any("Floor" in w and "caustic map" in w for w in info.warnings)


@pytest.mark.parametrize("encoding", ["SRGB", "RGBM"])
def test_the_encoding_is_the_one_asked_for_and_named_in_the_file(cornell, mod, tmp_path, encoding):
    out = str(tmp_path / f"{encoding}.glb")
    assert bpy.ops.photonbake.export_gltf(filepath=out, encoding=encoding) == {"FINISHED"}
    gl = gltf_probe.load_glb(out)
    want = "sRGB" if encoding == "SRGB" else "RGBM"
    for name in OBJECTS:
        for m in _material_of(gl, name):
            ext = m["extensions"]["MOZ_lightmap"]
            assert ext.get("extras", {}).get("encoding", "sRGB") == want, (name, ext)
            if want == "RGBM":  # the multiplier in alpha varies over the map
                alpha = gl.image_rgba(gl.json["textures"][ext["index"]]["source"])[..., 3]
                assert alpha.min() < alpha.max(), name
    info = mod.export.export_gltf(bpy.context, str(tmp_path / "f.glb"), encoding=encoding)
    assert {t["encoding"] for t in info.report["textures"]} == {want}
    assert max(t["quantization_rel_rmse"] for t in info.report["textures"]) < 0.01
    with pytest.raises(ValueError, match="encoding"):
        mod.export.export_gltf(bpy.context, str(tmp_path / "g.glb"), encoding="HDR")
