"""scripts/blender_bake.py: headless baking, with the bpy module and the way Blender runs it."""
import importlib.util
import json
import os
import subprocess
import sys

import bpy
import pytest

import blender_helpers as h
from blender_helpers import SCRIPTS

SCRIPT = os.path.join(SCRIPTS, "blender_bake.py")


def _script():
    spec = importlib.util.spec_from_file_location("blender_bake_under_test", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture
def small_blend(tmp_path):
    h.small_scene()
    path = str(tmp_path / "small.blend")
    bpy.ops.wm.save_as_mainfile(filepath=path)
    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
    return path


FAST_SET = ["--set", "photons=20000", "--set", "direct_samples=4", "--set", "supersampling=1"]


def test_blender_style_invocation_writes_cli_names_and_a_report(small_blend, tmp_path, monkeypatch):
    out = tmp_path / "out"
    bpy.ops.wm.open_mainfile(filepath=small_blend)
    mtime = os.path.getmtime(small_blend)
    argv = ["blender", "--background", small_blend, "--python", SCRIPT, "--", "--preset", "draft", "--out", str(out),
            "--resolution", "16", *FAST_SET]
    monkeypatch.setattr(sys, "argv", argv)
    assert _script().main() == 0
    assert sorted(os.listdir(out)) == ["Cube.lightmap.exr", "Floor.lightmap.exr", "report.json"]
    report = json.load(open(out / "report.json"))
    assert report["objects"]["Floor"]["file"] == "Floor.lightmap.exr"
    assert report["objects"]["Floor"]["resolution"] == 16
    assert report["settings"]["photons"] == 20000
    assert report["blend"] == small_blend and report["preset"] == "draft"
    for key in ("seconds_total", "phases", "photons", "irradiance_cache", "warnings", "settings"):
        assert key in report
    # The .blend is neither changed nor saved, nothing lands beside it.
    assert bpy.data.objects["Floor"].photonbake.lightmap is None
    assert os.path.getmtime(small_blend) == mtime
    assert not os.path.exists(os.path.join(os.path.dirname(small_blend), "lightmaps"))


def test_atlas_pages_in_the_report_name_their_files(small_blend, tmp_path):
    out = tmp_path / "out"
    assert _script().main([small_blend, "--preset", "draft", "--out", str(out), "--set", "atlas=64",
                           "--set", "texel_density=4", *FAST_SET]) == 0
    report = json.load(open(out / "report.json"))
    pages = report["atlas"]["pages"]
    assert pages and all(p["file"] == f"{p['name']}.lightmap.exr" for p in pages), pages
    assert sorted(os.listdir(out)) == sorted([p["file"] for p in pages] + ["report.json"])
    assert {report["objects"][o]["file"] for p in pages for o in p["objects"]} == {p["file"] for p in pages}


def test_bpy_module_invocation_from_a_checkout_without_the_extension(small_blend, tmp_path):
    out = tmp_path / "out"
    empty_user = tmp_path / "user"
    empty_user.mkdir()
    env = dict(os.environ, BLENDER_USER_RESOURCES=str(empty_user))
    r = subprocess.run([sys.executable, SCRIPT, small_blend, "--preset", "draft", "--out", str(out),
                        "--resolution", "16", *FAST_SET], capture_output=True, text=True, env=env, timeout=300)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    assert "using the add-on of this checkout" in r.stdout
    assert sorted(os.listdir(out)) == ["Cube.lightmap.exr", "Floor.lightmap.exr", "report.json"]


def test_gltf_export_from_the_command_line_leaves_the_blend_alone(small_blend, tmp_path):
    out, glb = tmp_path / "out", tmp_path / "baked.glb"
    mtime = os.path.getmtime(small_blend)
    assert _script().main([small_blend, "--preset", "draft", "--out", str(out), "--resolution", "16", "--gltf", str(glb),
                           *FAST_SET]) == 0
    data = glb.read_bytes()
    assert data[:4] == b"glTF"
    length = int.from_bytes(data[12:16], "little")
    doc = json.loads(data[20:20 + length])
    assert "MOZ_lightmap" in doc.get("extensionsUsed", [])
    lit = [m["name"] for m in doc["materials"] if "MOZ_lightmap" in m.get("extensions", {})]
    assert len(lit) >= 2, doc["materials"]
    assert os.path.getmtime(small_blend) == mtime


def test_bad_arguments_and_bad_settings(small_blend, tmp_path):
    script = _script()
    assert script.main([small_blend, "--out", str(tmp_path / "o"), "--set", "nonsense"]) == 2
    assert script.main([str(tmp_path / "missing.blend"), "--out", str(tmp_path / "o")]) == 2
    assert script.main([small_blend, "--out", str(tmp_path / "o"), "--preset", "fast"]) == 2
    assert script.main([small_blend, "--out", str(tmp_path / "o"), "--resolution", "0"]) == 2
    assert script.main([small_blend, "--out", str(tmp_path / "o"), "--set", "photon=1"]) == 1


def test_without_a_preset_the_scenes_own_settings_are_used(tmp_path):
    h.small_scene()
    s = bpy.context.scene.photonbake
    s.preset = "DRAFT"
    s.preset = "CUSTOM"
    s.photons = 15000
    s.direct_samples = 2
    path = str(tmp_path / "custom.blend")
    bpy.ops.wm.save_as_mainfile(filepath=path)
    out = tmp_path / "out"
    assert _script().main([path, "--out", str(out), "--resolution", "16"]) == 0
    report = json.load(open(out / "report.json"))
    assert (report["settings"]["photons"], report["settings"]["direct_samples"]) == (15000, 2)
