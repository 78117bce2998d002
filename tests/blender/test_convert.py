"""The add-on's bpy-free modules: corner splitting, transforms, pixels, names, progress."""
import math

import numpy as np
import photonbake
import pytest


def test_split_corners_merges_only_equal_corners(mod):
    c = mod.convert
    corner_vertex = np.array([0, 1, 2, 0, 2, 3])
    rep, inv = c.split_corners(corner_vertex, None)
    assert len(rep) == 4 and inv.tolist() == [0, 1, 2, 0, 2, 3]
    uv = np.array([[0, 0], [1, 0], [1, 1], [0.5, 0], [1, 1], [0, 1]], np.float32)  # vertex 0 has two UVs
    rep, inv = c.split_corners(corner_vertex, uv)
    assert len(rep) == 5 and inv[0] != inv[3] and inv[2] == inv[4]
    n = np.array([[0, 0, 1], [0, 0, 1], [0, 0, -0.0], [0, 0, 1], [0, 0, 0.0], [0, 0, 1]], np.float32)
    rep, inv = c.split_corners(corner_vertex, n)  # -0.0 == 0.0
    assert inv[2] == inv[4]
    assert c.split_corners(np.zeros(0, int))[0].shape == (0,)


def test_transforms(mod):
    c = mod.convert
    m = np.eye(4)
    m[:3, :3] = np.diag([2.0, 1.0, 1.0])
    m[:3, 3] = (1, 2, 3)
    assert c.transform_points([[1, 1, 1]], m).tolist() == [[3, 3, 4]]
    n = c.transform_normals([[1, 1, 0]], m)
    assert n[0] == pytest.approx(np.array([0.5, 1, 0]) / math.hypot(0.5, 1))
    assert not c.mirrors(m)
    m[0, 0] = -2
    assert c.mirrors(m)
    assert c.wind(np.array([[0, 1, 2]]), True).tolist() == [[0, 2, 1]]
    assert c.direction_of(np.eye(4)) == (0.0, 0.0, -1.0)
    with pytest.raises(ValueError):
        c.direction_of(np.zeros((4, 4)))
    assert c.area_light_area(np.eye(4), "DISK", 2.0, 0.0) == pytest.approx(math.pi)
    assert c.area_light_area(np.eye(4), "RECTANGLE", 2.0, 0.5) == pytest.approx(1.0)


def test_pixels_and_colour(mod):
    c = mod.convert
    flat = np.arange(2 * 3 * 4, dtype=np.float32)  # 3 wide, 2 high, bottom row first
    img = c.pixels_top_down(flat, 3, 2)
    assert img.shape == (2, 3, 4) and img[0, 0, 0] == 12 and img[1, 0, 0] == 0
    assert np.array_equal(c.pixels_bottom_up(img), flat)
    lin = c.srgb_to_linear(np.array([[0.0, 0.04045, 0.5, 1.0]], np.float32))
    assert lin[0, :3] == pytest.approx([0.0, 0.04045 / 12.92, 0.21404], abs=1e-5)
    assert lin[0, 3] == 1.0  # alpha untouched


def test_names(mod):
    n = mod.naming
    assert n.image_name("Room", "lightmap") == "Room_lightmap"
    assert n.file_name("Room", "caustics") == "Room.caustics.exr"
    long = "é" * 40  # 80 bytes
    name = n.image_name(long, "lightmap", 63)
    assert len(name.encode()) <= 63 and name.endswith("_lightmap")
    assert len(n.image_name(long, "lightmap", 255).encode()) == 80 + len("_lightmap")
    assert n.preview_material_name("grey", "Room") == "grey.Room.pbpreview"
    assert len(n.preview_material_name("m" * 60, "o" * 60).encode()) <= 63
    assert n.preview_material_name("m" * 60, "o" * 60).endswith(".pbpreview")
    stems = n.file_stems(["b/c", "a", "b_c"])
    assert stems == dict(zip(["a", "b/c", "b_c"], photonbake.safe_names(["a", "b/c", "b_c"])))
    with pytest.raises(ValueError):
        n.image_name("x", "shadow")
    assert n.id_name_limit((4, 2, 0)) == 63 and n.id_name_limit((5, 0, 1)) == 255


def test_progress_is_monotonic_across_phases(mod):
    p = mod.convert.Progress()
    seen = [p.update(ph, f) for ph, f in [("prepare", 0.0), ("photons", 0.5), ("photons", 1.0), ("direct", 0.5),
                                          ("gather", 0.5), ("gather", 0.1), ("caustics", 1.0), ("done", 1.0)]]
    assert seen == sorted(seen) and seen[-1] == 1.0
    assert p.text() == "Done 100 %"
    p.update("something new", 0.3)
    assert p.overall == 1.0 and p.text() == "Something new 30 %"
