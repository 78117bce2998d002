"""Agreement with Cycles on the reference scenes (compare.py's `net`, target 3 %), and the time
of a PRODUCTION bake through the operator.

cornell.blend (area light) is baked through the operator in background mode, from a copy of the
file (shared/ is read-only), so its EXRs land in //lightmaps/ under the CLI's names; outdoor.blend
(sun and sky world) is baked by scripts/blender_bake.py with the bpy module in a subprocess.
"""
import importlib.util
import os
import shutil
import subprocess
import sys
import time

import bpy
import pytest

from blender_helpers import SCRIPTS

TARGET = 0.03


def _compare(reference):
    spec = importlib.util.spec_from_file_location("reference_compare", os.path.join(reference, "compare.py"))
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.compare


def _score(reference, scene, out_dir):
    compare = _compare(reference)
    print(f"\n{scene}: compare.py exr {out_dir} {scene}/cycles")
    rel, bias, missing, net, noise = compare("exr", out_dir, os.path.join(reference, scene, "cycles"))
    print(f"{scene}: rel_rmse={rel:.4f} net={net:.4f} bias={bias:+.4f} ref_noise={noise:.4f}")
    assert not missing, missing
    return net


def test_cornell_production_through_the_operator_matches_cycles(reference, tmp_path, mod):
    blend = tmp_path / "cornell.blend"
    shutil.copy(os.path.join(reference, "cornell", "cornell.blend"), blend)
    bpy.ops.wm.open_mainfile(filepath=str(blend))
    scene = bpy.context.scene
    assert scene.photonbake.preset == "PRODUCTION"
    # The references are 128×128 per object (the default would size them by texel density).
    for name in ("Room", "ShortBox", "TallBox"):
        bpy.data.objects[name].photonbake.resolution = 128
    t = time.perf_counter()
    result = bpy.ops.photonbake.bake_lightmaps()
    seconds = time.perf_counter() - t
    print(f"\ncornell.blend PRODUCTION bake through bpy.ops.photonbake.bake_lightmaps (background): {seconds:.1f} s")
    assert result == {"FINISHED"}
    out = tmp_path / "lightmaps"
    assert sorted(os.listdir(out)) == ["Room.lightmap.exr", "ShortBox.lightmap.exr", "TallBox.lightmap.exr"]
    for name in ("Room", "ShortBox", "TallBox"):
        img = bpy.data.objects[name].photonbake.lightmap
        assert img is not None and img.name == f"{name}_lightmap"
        assert img.filepath == f"//lightmaps/{name}.lightmap.exr"
    net = _score(reference, "cornell", str(out))
    assert net <= TARGET


def test_outdoor_production_through_blender_bake_matches_cycles(reference, tmp_path, user_resources):
    out = tmp_path / "out"
    cmd = [sys.executable, os.path.join(SCRIPTS, "blender_bake.py"), os.path.join(reference, "outdoor", "outdoor.blend"),
           "--preset", "production", "--resolution", "128", "--out", str(out)]
    env = dict(os.environ, BLENDER_USER_RESOURCES=user_resources)
    t = time.perf_counter()
    r = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=600)
    print(f"\noutdoor.blend PRODUCTION bake through scripts/blender_bake.py: {time.perf_counter() - t:.1f} s "
          "(with Blender's start)")
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    assert "using the installed extension" in r.stdout
    assert sorted(os.listdir(out)) == ["Block.lightmap.exr", "Ground.lightmap.exr", "report.json"]
    net = _score(reference, "outdoor", str(out))
    assert net <= TARGET
