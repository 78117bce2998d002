"""A cancelled or failed bake leaves the file exactly as it was: no images, UV layers, node or
property changes, no stray temporary folders."""
import glob
import os
import tempfile
import threading

import bpy
import photonbake
import pytest

import blender_helpers as h


def _scene_with_everything_a_bake_would_touch(mod):
    floor, cube, lamp = h.small_scene()
    cube.data.uv_layers.remove(cube.data.uv_layers["Lightmap"])   # would get a generated layer
    floor.photonbake.resolution = 24
    bpy.context.scene.photonbake.preset = "DRAFT"
    return floor, cube


def _temp_folders():
    return set(glob.glob(os.path.join(tempfile.gettempdir(), "photonbake-*")))


def test_cancel_after_the_first_progress_event_changes_nothing(mod):
    _scene_with_everything_a_bake_would_touch(mod)
    before = h.file_signature()
    temps = _temp_folders()
    events = []

    def progress(phase, fraction):
        events.append((phase, fraction))
        return False

    with pytest.raises(photonbake.Cancelled):
        h.fast_bake(mod.operators, progress=progress)
    assert len(events) == 1
    assert h.file_signature() == before
    assert not any(i.name.endswith(("_lightmap", "_caustics")) for i in bpy.data.images)
    assert _temp_folders() == temps


def test_cancel_in_the_middle_of_a_saved_files_bake_changes_nothing(mod, tmp_path):
    _scene_with_everything_a_bake_would_touch(mod)
    bpy.ops.wm.save_as_mainfile(filepath=str(tmp_path / "scene.blend"))
    before = h.file_signature()
    seen = []

    def progress(phase, fraction):
        seen.append(phase)
        return phase != "direct"

    with pytest.raises(photonbake.Cancelled):
        h.fast_bake(mod.operators, progress=progress)
    assert "photons" in seen
    assert h.file_signature() == before
    assert not (tmp_path / "lightmaps").exists() or not os.listdir(tmp_path / "lightmaps")


def test_cancel_of_a_bake_running_in_a_thread(mod):
    """The operator's path in the UI: the job runs in a thread, Esc sets cancel_requested."""
    _scene_with_everything_a_bake_would_touch(mod)
    before = h.file_signature()
    job = mod.operators.BakeJob(bpy.context, preset="DRAFT", overrides=dict(h.FAST, photons=3_000_000))
    started = threading.Event()
    errors = []

    def work():
        try:
            job.run(lambda phase, f: started.set())
        except BaseException as e:
            errors.append(e)

    t = threading.Thread(target=work)
    t.start()
    assert started.wait(60)
    job.cancel_requested = True
    t.join(120)
    assert not t.is_alive()
    assert len(errors) == 1 and isinstance(errors[0], photonbake.Cancelled)
    job.cleanup()
    assert h.file_signature() == before
    assert not os.path.exists(job.out_dir)


def test_an_invalid_parameter_fails_before_anything_changes(mod):
    _scene_with_everything_a_bake_would_touch(mod)
    s = bpy.context.scene.photonbake
    s.preset = "CUSTOM"
    s.gather_rays = 500
    s.max_gather_rays = 100
    before = h.file_signature()
    with pytest.raises(ValueError, match="max_gather_rays"):
        mod.operators.bake_scene(bpy.context)
    assert h.file_signature() == before
    # The operator reports the error (bpy.ops turns an ERROR report into RuntimeError).
    with pytest.raises(RuntimeError, match="max_gather_rays"):
        bpy.ops.photonbake.bake_lightmaps()
    assert h.file_signature() == before


def test_an_object_with_non_finite_geometry_fails_naming_it(mod):
    _scene_with_everything_a_bake_would_touch(mod)
    bad = h.plane("Broken", z=3)
    bad.data.vertices[0].co = (float("nan"), 0.0, 0.0)
    bad.data.update()
    before = h.file_signature()
    with pytest.raises(ValueError, match="'Broken'"):
        h.fast_bake(mod.operators)
    assert h.file_signature() == before


def test_an_unwritable_output_folder_fails_before_bpy_data_changes(mod, tmp_path):
    _scene_with_everything_a_bake_would_touch(mod)
    bpy.ops.wm.save_as_mainfile(filepath=str(tmp_path / "scene.blend"))
    (tmp_path / "lightmaps").write_text("a file where the folder should be")
    before = h.file_signature()
    with pytest.raises(OSError):
        h.fast_bake(mod.operators)
    assert h.file_signature() == before
