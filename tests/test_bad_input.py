"""Bad input at every boundary, through the CLI and through Python: each is one line that names
the object or file and the problem, never a crash; what can be repaired becomes a warning."""
import json
import struct
import subprocess
from pathlib import Path

import numpy as np
import pytest

import photonbake
from conftest import REFERENCE

POINT_PLANE = REFERENCE / "point_plane" / "point_plane.glb"


def run(cli, *args):
    return subprocess.run([cli, *map(str, args)], capture_output=True, text=True)


def one_line_error(r, *needles):
    assert r.returncode != 0, r.stdout
    err = r.stderr.strip()
    assert len(err.splitlines()) == 1, err
    assert "panicked" not in err and "internal error" not in err, err
    for n in needles:
        assert n in err, (n, err)


def rewrite_glb(src: Path, dst: Path, edit) -> Path:
    """`src` with its JSON chunk passed through `edit(doc)`."""
    b = src.read_bytes()
    n = struct.unpack("<I", b[12:16])[0]
    doc = json.loads(b[20:20 + n])
    binary = b[20 + n:]
    edit(doc)
    js = json.dumps(doc).encode()
    js += b" " * (-len(js) % 4)
    dst.write_bytes(struct.pack("<III", 0x46546C67, 2, 12 + 8 + len(js) + len(binary)) + struct.pack("<II", len(js), 0x4E4F534A) + js + binary)
    return dst


# ---------------------------------------------------------------- CLI


@pytest.mark.parametrize("args, needles", [
    (["--resolution", "0"], ["'Plane'", "resolution 0"]),
    (["--resolution", "20000"], ["'Plane'", "resolution 20000", "16384"]),
    (["--set", "photons=-1"], ["photons"]),
    (["--set", "max_cache_error=nan"], ["max_cache_error", "valid"]),
    (["--set", "supersampling=99"], ["supersampling", "1..=8"]),
    (["--memory-limit", "lots"], ["--memory-limit", "memory_limit"]),
    (["--memory-limit", "1M"], ["memory limit is 1.00 MiB", "lower photons"]),
    (["--threads", "0", "--preset", "fast"], ["unknown preset 'fast'", "draft"]),
])
def test_cli_rejects_bad_arguments_in_one_line(cli, tmp_path, args, needles):
    r = run(cli, "bake", POINT_PLANE, "--out", tmp_path / "out", "--preset", "draft", *args) if "--preset" not in args else \
        run(cli, "bake", POINT_PLANE, "--out", tmp_path / "out", *args)
    one_line_error(r, *needles)
    assert not (tmp_path / "out" / "Plane.lightmap.exr").exists()


def test_cli_rejects_bad_scene_content_naming_it(cli, tmp_path):
    def negative_light(doc):
        doc["extensions"]["KHR_lights_punctual"]["lights"][0]["intensity"] = -5.0

    def negative_colour(doc):
        doc["materials"][0].setdefault("pbrMetallicRoughness", {})["baseColorFactor"] = [-1, 0.5, 0.5, 1]

    def bad_index(doc):
        prim = doc["meshes"][0]["primitives"][0]
        doc["accessors"][prim["indices"]]["count"] *= 1000

    def no_meshes(doc):
        for node in doc["nodes"]:
            node.pop("mesh", None)

    cases = [
        (negative_light, [str(tmp_path / "negative_light.glb"), "light 'Point'", "power"]),
        (negative_colour, ["negative_colour.glb"]),
        (bad_index, ["bad_index.glb"]),
        (no_meshes, ["no_meshes.glb", "nothing to bake"]),
    ]
    for edit, needles in cases:
        scene = rewrite_glb(POINT_PLANE, tmp_path / f"{edit.__name__}.glb", edit)
        r = run(cli, "bake", scene, "--out", tmp_path / edit.__name__, "--preset", "draft")
        one_line_error(r, *needles)


def test_cli_warns_about_no_lights_and_bakes_black(cli, tmp_path):
    def no_lights(doc):
        for node in doc["nodes"]:
            node.pop("extensions", None)
    scene = rewrite_glb(POINT_PLANE, tmp_path / "dark.glb", no_lights)
    r = run(cli, "bake", scene, "--out", tmp_path / "out", "--preset", "draft")
    assert r.returncode == 0, r.stderr
    assert "no lights" in r.stderr
    report = json.loads((tmp_path / "out" / "report.json").read_text())
    assert any("no lights" in w for w in report["warnings"])
    assert report["memory"]["estimate_bytes"] > 0 and report["memory"]["peak_rss_bytes"] <= report["memory"]["estimate_bytes"]


# ---------------------------------------------------------------- Python


def quad(s, name, z=0.0, uv=None, resolution=16, material=0):
    pos = np.array([[-1, -1, z], [1, -1, z], [1, 1, z], [-1, 1, z]], np.float32)
    idx = np.array([[0, 1, 2], [0, 2, 3]], np.uint32)
    if uv is None:
        uv = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], np.float32)
    s.add_mesh(name, pos, idx, lightmap_uv=uv, material_indices=np.full(2, material, np.uint32), resolution=resolution)


def lit_scene():
    s = photonbake.Scene()
    s.add_material(base_color=(0.8, 0.8, 0.8), name="white")
    quad(s, "Floor")
    s.add_point_light((0, 0, 1), 50.0, name="Lamp")
    return s


def test_python_rejects_bad_arrays_and_values_naming_them():
    s = photonbake.Scene()
    s.add_material()
    pos = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], np.float32)
    with pytest.raises(ValueError, match="mesh 'Inf'.*non-finite"):
        s.add_mesh("Inf", np.where(pos == 1, np.inf, pos).astype(np.float32), [[0, 1, 2]])
    with pytest.raises(ValueError, match="mesh 'Neg'"):
        s.add_mesh("Neg", pos, np.array([[0, -1, 2]]))
    with pytest.raises(ValueError, match="mesh 'Big'.*resolution 20000"):
        s.add_mesh("Big", pos, [[0, 1, 2]], resolution=20000)
    with pytest.raises(ValueError, match="mesh 'UV'.*shape"):
        s.add_mesh("UV", pos, [[0, 1, 2]], lightmap_uv=np.zeros((3, 3), np.float32))
    with pytest.raises(ValueError, match="mesh 'Mat'"):
        s.add_mesh("Mat", pos, [[0, 1, 2]], material_indices=np.array([7], np.uint32))
    with pytest.raises(ValueError, match="mesh 'Str'"):
        s.add_mesh("Str", np.array([["a", "b", "c"]] * 3), [[0, 1, 2]])
    # Materials and lights are checked when they are added or, at the latest, when baked.
    def rejected(add, match):
        with pytest.raises(ValueError, match=match):
            scene = lit_scene()
            add(scene)
            photonbake.bake(scene, preset="draft")

    rejected(lambda s: s.add_material(base_color=(-1, 0, 0), name="M"), "material 'M'")
    rejected(lambda s: s.add_material(emission=(1, 1, float("nan")), emission_strength=1.0, name="E"), "material 'E'")
    rejected(lambda s: s.add_point_light((0, 0, 1), -1.0, name="Neg"), "light 'Neg'.*power")
    rejected(lambda s: s.add_sun_light((0, 0, -1), 1.0, color=(float("inf"), 1, 1), name="C"), "light 'C'")
    rejected(lambda s: s.add_spot_light((0, 0, 1), (0, 0, -1), 10.0, 0.0, name="Cone"), "light 'Cone'.*spot_size")
    rejected(lambda s: s.set_world((0.5, 0.5, -0.5), 1.0), "world")
    with pytest.raises(ValueError, match="memory_limit"):
        photonbake.bake(lit_scene(), preset="draft", memory_limit="lots")


def test_python_empty_scene_is_a_clear_error():
    with pytest.raises(ValueError, match="no meshes"):
        photonbake.bake(photonbake.Scene(), preset="draft")


def test_python_memory_limit_refuses_the_bake_before_it_starts():
    with pytest.raises(MemoryError, match="memory limit is 1.00 KiB"):
        photonbake.bake(lit_scene(), preset="draft", memory_limit="1K")
    r = photonbake.bake(lit_scene(), preset="draft", memory_limit="8G")
    assert r.report["memory"]["limit_bytes"] == 8 << 30


def test_python_repairable_problems_are_warnings_with_their_share():
    s = photonbake.Scene()
    s.add_material(base_color=(0.8, 0.8, 0.8), name="white")
    # UVs half outside [0, 1]; a second quad on the same UV square; a degenerate triangle.
    quad(s, "Outside", uv=np.array([[0.5, 0], [1.5, 0], [1.5, 1], [0.5, 1]], np.float32))
    quad(s, "A", z=0.5)
    pos = np.array([[-1, -1, 1], [1, -1, 1], [1, 1, 1], [-1, 1, 1], [3, 3, 1]], np.float32)
    idx = np.array([[0, 1, 2], [0, 2, 3], [2, 0, 2], [0, 1, 2]], np.uint32)
    uv = np.array([[0, 0], [0.5, 0], [0.5, 1], [0, 1], [1, 1]], np.float32)
    s.add_mesh("Overlap", pos, idx, lightmap_uv=uv, material_indices=np.zeros(4, np.uint32), resolution=16)
    s.add_point_light((0, 0, 3), 50.0, name="Lamp")
    r = photonbake.bake(s, preset="draft")
    w = "\n".join(r.report["warnings"])
    assert "mesh 'Outside': 50.0 % of its lightmap-UV area lies outside [0, 1]" in w, w
    assert "mesh 'Overlap'" in w and "covered by more than one triangle" in w, w
    assert "mesh 'Overlap': dropped 1 degenerate triangle" in w, w
    for name, img in r.lightmaps.items():
        assert np.isfinite(img).all(), name


def test_python_light_inside_a_closed_mesh_is_a_warning():
    s = lit_scene()
    # A closed box with outward faces (a solid) around a second light.
    c = np.array([[x, y, z] for x in (2, 3) for y in (-0.5, 0.5) for z in (0, 1)], np.float32)
    faces = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    idx = np.array([t for a, b, c_, d in faces for t in ((a, b, c_), (a, c_, d))], np.uint32)
    s.add_mesh("Solid", c, idx, material_indices=np.zeros(len(idx), np.uint32), resolution=16)
    s.add_point_light((2.5, 0, 0.5), 10.0, name="Buried")
    r = photonbake.bake(s, preset="draft")
    w = "\n".join(r.report["warnings"])
    assert "light 'Buried' is inside the closed mesh 'Solid'" in w, w
    assert "'Lamp'" not in w


def patch_glb_binary(src: Path, dst: Path, patches) -> Path:
    """`src` with `(accessor, element, component, value)` written into its binary chunk."""
    b = bytearray(src.read_bytes())
    n = struct.unpack("<I", b[12:16])[0]
    doc = json.loads(b[20:20 + n])
    bin_start = 20 + n + 8
    for accessor, element, component, value in patches:
        acc = doc["accessors"][accessor]
        view = doc["bufferViews"][acc["bufferView"]]
        fmt, size = {5126: ("<f", 4), 5123: ("<H", 2), 5125: ("<I", 4)}[acc["componentType"]]
        width = {"SCALAR": 1, "VEC2": 2, "VEC3": 3}[acc["type"]]
        at = bin_start + view.get("byteOffset", 0) + acc.get("byteOffset", 0) + (element * width + component) * size
        struct.pack_into(fmt, b, at, value)
    dst.write_bytes(bytes(b))
    return dst


def cube_glb(path: Path) -> Path:
    """A closed 1 m cube with outward faces (a solid), a floor under it and a point light inside it."""
    c = [[x, y, z] for x in (-0.5, 0.5) for y in (0.5, 1.5) for z in (-0.5, 0.5)]
    faces = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    cube = [i for a, b_, c_, d in faces for i in (a, b_, c_, a, c_, d)]
    floor = [[-3, 0, -3], [3, 0, -3], [3, 0, 3], [-3, 0, 3]]
    pos = np.array(c + floor, np.float32)
    idx = np.array(cube + [8, 10, 9, 8, 11, 10], np.uint32)
    uv = np.zeros((len(pos), 2), np.float32)
    uv[8:] = [[0, 0], [1, 0], [1, 1], [0, 1]]
    blobs = [pos.tobytes(), uv.tobytes(), idx.tobytes()]
    views, offset = [], 0
    for blob in blobs:
        views.append({"buffer": 0, "byteOffset": offset, "byteLength": len(blob)})
        offset += len(blob)
    doc = {
        "asset": {"version": "2.0"},
        "extensionsUsed": ["KHR_lights_punctual"],
        "extensions": {"KHR_lights_punctual": {"lights": [{"type": "point", "intensity": 100.0, "name": "Buried"},
                                                          {"type": "point", "intensity": 100.0, "name": "Lamp"}]}},
        "scene": 0,
        "scenes": [{"nodes": [0, 1, 2]}],
        "nodes": [{"name": "Block", "mesh": 0},
                  {"name": "Buried", "translation": [0, 1, 0], "extensions": {"KHR_lights_punctual": {"light": 0}}},
                  {"name": "Lamp", "translation": [2, 2, 0], "extensions": {"KHR_lights_punctual": {"light": 1}}}],
        "meshes": [{"name": "Block", "primitives": [{"attributes": {"POSITION": 0, "TEXCOORD_1": 1}, "indices": 2, "material": 0}]}],
        "materials": [{"name": "grey", "pbrMetallicRoughness": {"baseColorFactor": [0.5, 0.5, 0.5, 1], "metallicFactor": 0}}],
        "buffers": [{"byteLength": offset}],
        "bufferViews": views,
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": len(pos), "type": "VEC3", "min": pos.min(0).tolist(), "max": pos.max(0).tolist()},
            {"bufferView": 1, "componentType": 5126, "count": len(uv), "type": "VEC2"},
            {"bufferView": 2, "componentType": 5125, "count": len(idx), "type": "SCALAR"},
        ],
    }
    js = json.dumps(doc).encode()
    js += b" " * (-len(js) % 4)
    binary = b"".join(blobs)
    path.write_bytes(struct.pack("<III", 0x46546C67, 2, 28 + len(js) + len(binary)) + struct.pack("<II", len(js), 0x4E4F534A) + js
                     + struct.pack("<II", len(binary), 0x004E4942) + binary)
    return path


def test_cli_non_finite_vertex_data_is_an_error_naming_the_file_and_mesh(cli, tmp_path):
    scene = patch_glb_binary(POINT_PLANE, tmp_path / "nan.glb", [(0, 2, 1, float("nan"))])
    one_line_error(run(cli, "bake", scene, "--out", tmp_path / "out", "--preset", "draft"), "nan.glb", "'Plane'", "non-finite")


def test_cli_repairable_problems_are_warnings_with_their_share(cli, tmp_path):
    # Lightmap UVs (accessor 3) moved half a map to the right; the second triangle (indices
    # accessor 4, elements 3..5) made degenerate.
    moved = [(3, v, 0, u) for v, u in enumerate([0.5, 1.5, 1.5, 0.5])]
    cases = {
        "outside": (moved, "of its lightmap-UV area lies outside [0, 1]"),
        "degenerate": ([(4, 4, 0, 0), (4, 5, 0, 0)], "dropped 1 degenerate triangle(s) of 2"),
    }
    for name, (patches, needle) in cases.items():
        scene = patch_glb_binary(POINT_PLANE, tmp_path / f"{name}.glb", patches)
        r = run(cli, "bake", scene, "--out", tmp_path / name, "--preset", "draft")
        assert r.returncode == 0, r.stderr
        assert "'Plane'" in r.stderr and needle in r.stderr, r.stderr
    # Both triangles on the same UV triangle: every texel of the plane is covered twice.
    b = POINT_PLANE.read_bytes()
    doc = json.loads(b[20:20 + struct.unpack("<I", b[12:16])[0]])
    view = doc["bufferViews"][doc["accessors"][3]["bufferView"]]
    uv = struct.unpack_from("<8f", b, 20 + struct.unpack("<I", b[12:16])[0] + 8 + view["byteOffset"])
    idx_view = doc["bufferViews"][doc["accessors"][4]["bufferView"]]
    tri = struct.unpack_from("<6H", b, 20 + struct.unpack("<I", b[12:16])[0] + 8 + idx_view["byteOffset"])
    # Fold the quad along its diagonal: the second triangle's own corner takes the UV of the
    # first's, so both triangles cover the same half of the map.
    (own_first,) = set(tri[:3]) - set(tri[3:])
    (own_second,) = set(tri[3:]) - set(tri[:3])
    patches = [(3, own_second, 0, uv[2 * own_first]), (3, own_second, 1, uv[2 * own_first + 1])]
    scene = patch_glb_binary(POINT_PLANE, tmp_path / "overlap.glb", patches)
    r = run(cli, "bake", scene, "--out", tmp_path / "overlap", "--preset", "draft")
    assert r.returncode == 0, r.stderr
    assert "'Plane'" in r.stderr and "covered by more than one triangle" in r.stderr, r.stderr


def test_cli_light_inside_a_closed_mesh_is_a_warning_naming_both(cli, tmp_path):
    scene = cube_glb(tmp_path / "buried.glb")
    r = run(cli, "bake", scene, "--out", tmp_path / "out", "--preset", "draft")
    assert r.returncode == 0, r.stderr
    assert "light 'Buried' is inside the closed mesh 'Block'" in r.stderr, r.stderr
    assert "'Lamp'" not in r.stderr, r.stderr
