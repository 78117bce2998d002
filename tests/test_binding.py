"""The Python binding: arrays in and out, errors, progress, cancellation, the GIL."""
import threading
import time

import numpy as np
import pytest

import photonbake


def plane_scene(resolution=16, power=100.0):
    s = photonbake.Scene()
    s.add_material(base_color=(1, 1, 1), name="white")
    pos = np.array([[-2, -2, 0], [2, -2, 0], [2, 2, 0], [-2, 2, 0]], np.float32)
    idx = np.array([[0, 1, 2], [0, 2, 3]], np.uint32)
    uv = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], np.float32)
    s.add_mesh("Plane", pos, idx, lightmap_uv=uv, material_indices=np.zeros(2, np.uint32), resolution=resolution)
    s.add_point_light((0, 0, 1), power)
    return s


def test_bake_returns_images_row_zero_at_the_top():
    s = plane_scene(resolution=32)
    r = photonbake.bake(s, preset="draft")
    lm = r.lightmaps["Plane"]
    assert lm.shape == (32, 32, 3) and lm.dtype == np.float32
    # Point light 1 m above the centre: E/π = P/(4π)/π ≈ 2.53 (texel centres are 6 cm off).
    assert 2.45 < lm[15, 15, 0] < 2.55
    assert np.isfinite(lm).all()
    assert r.report["objects"]["Plane"]["resolution"] == 32
    assert r.caustic_maps == {}


def test_blender_uv_convention_v_up():
    # Light over the plane's +y half: with v up, the bright half of the image is its top.
    s = photonbake.Scene()
    s.add_material(base_color=(1, 1, 1))
    pos = np.array([[-2, -2, 0], [2, -2, 0], [2, 2, 0], [-2, 2, 0]], np.float32)
    uv = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], np.float32)
    s.add_mesh("Plane", pos, np.array([[0, 1, 2], [0, 2, 3]]), lightmap_uv=uv, resolution=16)
    s.add_point_light((0, 1.5, 0.5), 50.0)
    lm = photonbake.bake(s, preset="draft").lightmaps["Plane"]
    assert lm[:8].mean() > 2 * lm[8:].mean()


def test_progress_reports_phases_and_can_cancel():
    seen = []
    photonbake.bake(plane_scene(), preset="draft", progress=lambda phase, f: seen.append((phase, f)))
    phases = [p for p, _ in seen]
    assert "photons" in phases and "direct" in phases and phases[-1] == "done"
    # Every phase a bake spends time in reports, in the engine's order, each ending at 1.
    order = list(dict.fromkeys(phases))
    assert order == ["prepare", "kdtree", "photons", "texels", "direct", "indirect", "done"], order
    assert [f for p, f in seen if p == "texels"][-1] == 1.0
    assert [f for p, f in seen if p == "kdtree"][-1] == 1.0
    assert all(0.0 <= f <= 1.0 for _, f in seen)
    calls = []

    def stop(phase, f):
        calls.append(phase)
        return False

    with pytest.raises(photonbake.Cancelled):
        photonbake.bake(plane_scene(), preset="draft", progress=stop)
    assert len(calls) == 1


def test_an_exception_in_the_callback_propagates():
    def boom(phase, f):
        raise KeyError("from the callback")

    with pytest.raises(KeyError, match="from the callback"):
        photonbake.bake(plane_scene(), preset="draft", progress=boom)


def test_the_gil_is_released_while_baking():
    ticks = []
    done = threading.Event()

    def ticker():
        while not done.is_set():
            ticks.append(time.perf_counter())
            time.sleep(0.002)

    t = threading.Thread(target=ticker)
    t.start()
    start = time.perf_counter()
    photonbake.bake(plane_scene(resolution=64), preset="preview", photons=300000)
    end = time.perf_counter()
    done.set()
    t.join()
    during = [x for x in ticks if start < x < end]
    # A held GIL would starve the ticker for the whole bake.
    assert len(during) > 0.3 * (end - start) / 0.002 * 0.1, f"{len(during)} ticks in {end - start:.2f} s"


def test_invalid_input_raises_value_error_naming_the_object():
    s = photonbake.Scene()
    s.add_material()
    pos = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], np.float32)
    bad = pos.copy()
    bad[1, 0] = np.nan
    with pytest.raises(ValueError, match="mesh 'Nan'.*non-finite"):
        s.add_mesh("Nan", bad, [[0, 1, 2]])
    with pytest.raises(ValueError, match="mesh 'Idx'.*vertex 5"):
        s.add_mesh("Idx", pos, [[0, 1, 5]])
    with pytest.raises(ValueError, match="mesh 'Res'.*resolution 0"):
        s.add_mesh("Res", pos, [[0, 1, 2]], resolution=0)
    with pytest.raises(ValueError, match="mesh 'Shape'.*shape"):
        s.add_mesh("Shape", pos[:, :2], [[0, 1, 2]])
    with pytest.raises(ValueError, match="mesh 'Dtype'.*integer"):
        s.add_mesh("Dtype", pos, np.array([[0.0, 1.0, 2.0]]))
    with pytest.raises(ValueError, match="light 'L'.*power"):
        s.add_point_light((0, 0, 1), float("nan"), name="L")
    with pytest.raises(ValueError, match="unknown setting 'photon'.*photons"):
        photonbake.bake(plane_scene(), preset="draft", photon=5)
    with pytest.raises(ValueError, match="unknown preset"):
        photonbake.bake(plane_scene(), preset="fast")


def test_meshes_without_lightmap_uvs_are_unwrapped():
    s = photonbake.Scene()
    s.add_material(base_color=(0.8, 0.8, 0.8))
    # A closed box lit from inside, its faces wound to face inwards (the side that is lit).
    v = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], np.float32)
    faces = [[0, 1, 3, 2], [4, 6, 7, 5], [0, 4, 5, 1], [2, 3, 7, 6], [0, 2, 6, 4], [1, 5, 7, 3]]
    tris = [[f[0], f[2], f[1]] for f in faces] + [[f[0], f[3], f[2]] for f in faces]
    s.add_mesh("Box", v, np.array(tris), resolution=64)
    s.add_point_light((0.1, 0.2, 0.0), 50.0)
    r = photonbake.bake(s, preset="draft")
    uvs = r.lightmap_uvs["Box"]
    assert uvs.shape == (12, 3, 2) and (uvs >= 0).all() and (uvs <= 1).all()
    assert (r.lightmaps["Box"] > 0).mean() > 0.3


def test_same_seed_same_bytes_on_one_and_two_threads():
    a = photonbake.bake(plane_scene(), preset="preview", threads=1, photons=50000).lightmaps["Plane"]
    b = photonbake.bake(plane_scene(), preset="preview", threads=2, photons=50000).lightmaps["Plane"]
    assert a.tobytes() == b.tobytes()


def test_exr_round_trip_and_safe_names(tmp_path):
    img = np.random.default_rng(1).random((5, 7, 3)).astype(np.float32)
    p = tmp_path / "x.exr"
    assert photonbake.write_exr(str(p), img) is None
    back = photonbake.read_exr(str(p))
    assert back.shape == img.shape and np.abs(back - img).max() < 1e-3
    assert photonbake.safe_names(["a b", "a_b", "../up"]) == ["a_b", "a_b-2", ".._up"]


def test_fold_warnings_makes_one_line_of_many_alike():
    import photonbake
    many = [f"material 'm{i}': Base Color comes from a Mix node ('Mix'), which is not understood" for i in range(5)]
    folded = photonbake.fold_warnings(many + ["the scene has no lights"])
    assert folded == [many[0] + " (and 4 more materials alike: m1, m2, m3, m4)", "the scene has no lights"]
    assert photonbake.fold_warnings(many[:3]) == many[:3]


def test_colours_alpha_and_world_images_are_checked_where_they_enter():
    s = plane_scene()
    pos = np.zeros((3, 3), np.float32)
    idx = np.array([[0, 1, 2]], np.uint32)
    with pytest.raises(ValueError, match="colors has 2 rows for 3 positions"):
        s.add_mesh("Tinted", pos, idx, colors=np.ones((2, 3), np.float32))
    with pytest.raises(ValueError, match="alpha_mode must be OPAQUE, MASK or BLEND"):
        s.add_material(name="leaf", alpha_mode="CLIP")
    with pytest.raises(ValueError, match="world: image radiance must be >= 0"):
        s.set_world((1, 1, 1), 1.0, image=-np.ones((4, 8, 3), np.float32))
    # A sky image bakes: a plane under a uniform image of radiance 0.25 × strength 2 reads
    # E/π = 0.5 with the point light off.
    sky = photonbake.Scene()
    sky.add_material(base_color=(1, 1, 1), name="white")
    uv = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], np.float32)
    sky.add_mesh("Plane", np.array([[-2, -2, 0], [2, -2, 0], [2, 2, 0], [-2, 2, 0]], np.float32),
                 np.array([[0, 1, 2], [0, 2, 3]], np.uint32), lightmap_uv=uv, resolution=8)
    sky.set_world((1, 1, 1), 2.0, image=np.full((16, 32, 3), 0.25, np.float32))
    lm = photonbake.bake(sky, preset="preview").lightmaps["Plane"]
    assert abs(float(lm[2:6, 2:6].mean()) - 0.5) < 0.02


def test_materials_sharing_an_image_keep_one_copy_of_it():
    """Blender materials that use one image pass equal pixels; the engine keeps one texture, so
    the scene's memory does not grow with the number of materials, and the bake is the same."""
    rng = np.random.default_rng(3)
    image = rng.random((256, 256, 3), dtype=np.float32)

    def scene(materials, same):
        s = photonbake.Scene()
        for k in range(materials):
            px = image.copy() if same else (image * (1.0 - 0.01 * k)).astype(np.float32)
            s.add_material(base_color_texture=px, name=f"m{k}")
        pos = np.array([[-2, -2, 0], [2, -2, 0], [2, 2, 0], [-2, 2, 0]], np.float32)
        uv = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], np.float32)
        s.add_mesh("Plane", pos, np.array([[0, 1, 2], [0, 2, 3]], np.uint32), uv=uv, lightmap_uv=uv,
                   material_indices=np.array([0, materials - 1], np.uint32), resolution=16)
        s.add_point_light((0, 0, 1), 100.0)
        return photonbake.bake(s, preset="draft", photons=2000)

    one, shared, distinct = scene(1, True), scene(6, True), scene(6, False)
    size = lambda r: r.report["memory"]["estimate"]["scene"]
    texture_bytes = 256 * 256 * 12
    assert size(shared) - size(one) < texture_bytes // 4, (size(one), size(shared))
    assert size(distinct) - size(one) >= 5 * texture_bytes, (size(one), size(distinct))
    assert np.array_equal(shared.lightmaps["Plane"], scene(6, True).lightmaps["Plane"])
    assert np.array_equal(shared.lightmaps["Plane"], one.lightmaps["Plane"])
