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


def test_rgbm_lightmaps_decode_to_the_baked_values(cli, compare, tmp_path):
    """`--gltf-encoding rgbm`: RGBA PNGs named RGBM in MOZ_lightmap.extras, and RGB · A ·
    intensity (all /255) is the EXR's value within RGBM's precision."""
    import io
    import numpy as np
    from PIL import Image
    glb = tmp_path / "baked.glb"
    bake_cli(cli, REFERENCE / "cornell_mesh" / "cornell_mesh.glb", tmp_path / "out", "draft", "--gltf", str(glb),
             "--gltf-encoding", "rgbm")
    doc = read_glb_json(glb)
    data = Path(glb).read_bytes()
    n = struct.unpack("<I", data[12:16])[0]
    binary = data[20 + n + 8:]
    report = json.loads((tmp_path / "out" / "report.json").read_text())
    assert report["gltf"]["encoding"] == "rgbm"
    assert all(t["encoding"] == "RGBM" for t in report["gltf"]["textures"])
    checked = set()
    for m in doc["materials"]:
        ext = m.get("extensions", {}).get("MOZ_lightmap")
        if ext is None or ext["index"] in checked:
            continue
        checked.add(ext["index"])
        assert ext["extras"] == {"encoding": "RGBM"}
        view = doc["bufferViews"][doc["images"][doc["textures"][ext["index"]]["source"]]["bufferView"]]
        png = binary[view.get("byteOffset", 0):view.get("byteOffset", 0) + view["byteLength"]]
        px = np.asarray(Image.open(io.BytesIO(png)), np.float64)
        assert px.shape[2] == 4
        decoded = px[..., :3] / 255 * (px[..., 3:] / 255) * ext["intensity"]
        name = doc["images"][doc["textures"][ext["index"]]["source"]]["name"].removesuffix("_lightmap")
        exr = compare.read_exr(str(tmp_path / "out" / f"{name}.lightmap.exr"))
        caustics = tmp_path / "out" / f"{name}.caustics.exr"
        if caustics.exists():
            exr = exr + compare.read_exr(str(caustics))
        lit = exr.max(axis=2) > 1e-3 * exr.max()
        rel = np.abs(decoded[lit] - exr[lit]).max(axis=1) / exr[lit].max(axis=1)
        assert rel.max() < 0.01, (name, rel.max())
    assert len(checked) >= 3


def test_sun_angle_softens_the_files_suns(cli, tmp_path):
    scene = REFERENCE / "outdoor" / "outdoor.glb"
    hard = bake_cli(cli, scene, tmp_path / "hard", "draft", "--resolution", "32")
    soft = bake_cli(cli, scene, tmp_path / "soft", "draft", "--resolution", "32", "--sun-angle", "20")
    rays = [json.loads((d / "report.json").read_text())["phase_rays"]["direct"] for d in (hard, soft)]
    # A hard sun takes one shadow ray per point; a 20° one is sampled like an area light.
    assert rays[1] > 2 * rays[0], rays
    assert (hard / "Ground.lightmap.exr").read_bytes() != (soft / "Ground.lightmap.exr").read_bytes()
    r = run(cli, "bake", str(scene), "--out", str(tmp_path / "o"), "--sun-angle", "200")
    assert r.returncode != 0 and "--sun-angle 200" in r.stderr and "0 and 180" in r.stderr
    r = run(cli, "bake", str(REFERENCE / "point_plane" / "point_plane.glb"), "--out", str(tmp_path / "p"), "--preset", "draft", "--resolution", "16", "--sun-angle", "1")
    assert r.returncode == 0, r.stderr
    assert "no directional light" in r.stderr


def test_objects_bakes_the_named_meshes_in_the_whole_scenes_light(cli, compare, tmp_path):
    scene = REFERENCE / "cornell_mesh" / "cornell_mesh.glb"
    whole = bake_cli(cli, scene, tmp_path / "whole", "draft", "--resolution", "64")
    only = bake_cli(cli, scene, tmp_path / "only", "draft", "--resolution", "64", "--objects", "TallBox")
    assert sorted(p.name for p in only.glob("*.exr")) == ["TallBox.lightmap.exr"]
    assert list(json.loads((only / "report.json").read_text())["objects"]) == ["TallBox"]
    # The other meshes still shade and light it: its mean is the whole bake's, within the
    # draft's noise (a TallBox without the room around it would read the lamp's direct light alone).
    a, b = (compare.ours_exr(str(d), "TallBox") for d in (whole, only))
    assert abs(b.mean() / a.mean() - 1) < 0.03, (a.mean(), b.mean())
    r = run(cli, "bake", str(scene), "--out", str(tmp_path / "o"), "--objects", "TallBox,Tallbox")
    assert r.returncode != 0 and "cornell_mesh.glb" in r.stderr and "'Tallbox'" in r.stderr and "TallBox" in r.stderr
    assert not (tmp_path / "o").exists()
