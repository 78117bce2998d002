"""The command-line tool: default run, errors, outputs, and the baked glTF."""
import json
import struct
import subprocess
from pathlib import Path

from conftest import REFERENCE, ROOT, bake_cli


def run(cli, *args, cwd=None):
    return subprocess.run([cli, *args], capture_output=True, text=True, cwd=cwd)


def read_glb_json(path):
    b = Path(path).read_bytes()
    n = struct.unpack("<I", b[12:16])[0]
    return json.loads(b[20:20 + n])


def test_no_arguments_bakes_the_bundled_cornell_box(cli, tmp_path):
    r = run(cli, "--quiet", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    out = tmp_path / "out"
    for f in ["Room.lightmap.exr", "TallBox.lightmap.exr", "Room.caustics.exr", "report.json", "preview.png", "scene.glb"]:
        assert (out / f).exists(), f
    report = json.loads((out / "report.json").read_text())
    for key in ["seconds_total", "phases", "photons", "irradiance_cache", "objects", "warnings", "warnings_all", "settings"]:
        assert key in report
    assert report["photons"]["caustic_stored"] > 0
    assert len(report["warnings_all"]) >= len(report["warnings"])


def test_errors_are_one_line_with_a_non_zero_exit(cli, tmp_path):
    r = run(cli, "bake", str(tmp_path / "missing.glb"), "--out", str(tmp_path))
    assert r.returncode != 0 and "missing.glb" in r.stderr and len(r.stderr.strip().splitlines()) == 1
    junk = tmp_path / "junk.glb"
    junk.write_bytes(b"glTF\x02\x00\x00\x00garbage")
    r = run(cli, "bake", str(junk), "--out", str(tmp_path / "o"))
    assert r.returncode != 0 and "junk.glb" in r.stderr and "panicked" not in r.stderr
    r = run(cli, "bake", str(REFERENCE / "point_plane" / "point_plane.glb"), "--out", str(tmp_path / "o"), "--set", "photon=3")
    assert r.returncode != 0 and "unknown setting 'photon'" in r.stderr and "photons" in r.stderr
    r = run(cli, "bake", str(REFERENCE / "point_plane" / "point_plane.glb"), "--out", str(tmp_path / "o"), "--sky", "0.5,0.6,x,1")
    assert r.returncode != 0 and "--sky 0.5,0.6,x,1" in r.stderr and "R,G,B,STRENGTH" in r.stderr
    r = run(cli, "bake", str(REFERENCE / "point_plane" / "point_plane.glb"), "--out", str(tmp_path / "o"), "--preset", "fast")
    assert r.returncode != 0 and "draft, preview, production, ultra" in r.stderr


def test_exported_gltf_keeps_the_input_and_adds_moz_lightmap(cli, tmp_path):
    src = REFERENCE / "cornell_mesh" / "cornell_mesh.glb"
    glb = tmp_path / "baked.glb"
    bake_cli(cli, src, tmp_path / "out", "draft", "--gltf", str(glb))
    a, b = read_glb_json(src), read_glb_json(glb)
    assert [n.get("name") for n in a["nodes"]] == [n.get("name") for n in b["nodes"]][: len(a["nodes"])]
    assert {m["name"] for m in a["materials"]} <= {m["name"] for m in b["materials"]}
    assert len(b.get("textures", [])) >= len(a.get("textures", [])) + 3
    assert "MOZ_lightmap" in b["extensionsUsed"]
    lit = [m for m in b["materials"] if "MOZ_lightmap" in m.get("extensions", {})]
    assert len(lit) >= 3 and all(m["extensions"]["MOZ_lightmap"]["texCoord"] == 1 for m in lit)
    report = json.loads((tmp_path / "out" / "report.json").read_text())
    for t in report["gltf"]["textures"]:
        assert t["quantization_rel_rmse"] <= 0.01, t
