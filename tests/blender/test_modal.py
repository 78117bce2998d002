"""The operator's UI path (invoke → modal with a timer → finish or Esc), driven by hand: the
bpy module has no window, so a recording window manager stands in for Blender's."""
import time
from types import SimpleNamespace

import bpy
import pytest

import blender_helpers as h


class WindowManager:
    def __init__(self):
        self.calls = []
        self.windows = []

    def progress_begin(self, lo, hi):
        self.calls.append(("begin", lo, hi))

    def progress_update(self, v):
        self.calls.append(("update", v))

    def progress_end(self):
        self.calls.append(("end",))

    def event_timer_add(self, step, window=None):
        self.calls.append(("timer", step))
        return SimpleNamespace(step=step)

    def event_timer_remove(self, timer):
        self.calls.append(("timer removed",))

    def modal_handler_add(self, op):
        self.calls.append(("modal",))


def _driver(mod):
    Op = mod.operators.PHOTONBAKE_OT_bake_lightmaps

    class Driver:
        invoke, modal, execute, cancel = Op.invoke, Op.modal, Op.execute, Op.cancel
        _end, _redraw, _report_result = Op._end, Op._redraw, Op._report_result
        job = thread = timer = None
        stale = False

        def __init__(self):
            self.reports = []

        def report(self, kind, message):
            self.reports.append((set(kind), message))

    return Driver()


def _context():
    wm = WindowManager()
    c = bpy.context
    return SimpleNamespace(scene=c.scene, view_layer=c.view_layer, window=object(), window_manager=wm,
                           evaluated_depsgraph_get=c.evaluated_depsgraph_get), wm


def _run(op, ctx, escape_after=None, limit=120.0):
    t0 = time.time()
    ticks = 0
    while time.time() - t0 < limit:
        if escape_after is not None and ticks == escape_after:
            assert op.modal(ctx, SimpleNamespace(type="ESC", value="PRESS", timer=None)) == {"RUNNING_MODAL"}
        r = op.modal(ctx, SimpleNamespace(type="TIMER", value="NOTHING", timer=op.timer))
        ticks += 1
        if r != {"PASS_THROUGH"}:
            return r
        time.sleep(0.02)
    raise AssertionError("the bake did not end")


@pytest.fixture
def scene(mod, monkeypatch):
    monkeypatch.setattr(mod.operators, "interactive", lambda context: True)
    h.small_scene()
    s = bpy.context.scene.photonbake
    s.preset = "DRAFT"
    for o in bpy.data.objects:
        if o.type == "MESH":
            o.photonbake.resolution = 16
    return s


def test_modal_bake_runs_in_a_thread_reports_progress_and_applies(mod, scene):
    op = _driver(mod)
    ctx, wm = _context()
    assert op.invoke(ctx, None) == {"RUNNING_MODAL"}
    assert mod.operators._ACTIVE == [op]
    assert not mod.operators.PHOTONBAKE_OT_bake_lightmaps.poll(bpy.context)  # one bake at a time
    assert mod.properties.runtime(bpy.context.scene)["running"]
    r = _run(op, ctx)
    assert r == {"FINISHED"}
    assert ("begin", 0, 100) in wm.calls and wm.calls[-1] == ("end",)
    updates = [c[1] for c in wm.calls if c[0] == "update"]
    assert updates and updates == sorted(updates)
    assert bpy.data.objects["Floor"].photonbake.lightmap is not None
    assert any("Baked 2 lightmaps" in m for k, m in op.reports if "INFO" in k)
    assert mod.operators._ACTIVE == []
    state = mod.properties.runtime(bpy.context.scene)
    assert not state["running"] and state["status"] == ""


def test_escape_cancels_and_changes_nothing(mod, scene):
    scene.preset = "CUSTOM"
    scene.photons = 5_000_000  # long enough to be cancelled in the middle
    before = h.file_signature()
    op = _driver(mod)
    ctx, wm = _context()
    assert op.invoke(ctx, None) == {"RUNNING_MODAL"}
    assert _run(op, ctx, escape_after=1) == {"CANCELLED"}
    assert ({"INFO"}, "Bake cancelled") in op.reports
    assert h.file_signature() == before
    assert wm.calls[-1] == ("end",) and mod.operators._ACTIVE == []


def test_loading_another_file_drops_a_running_bake(mod, scene):
    scene.preset = "CUSTOM"
    scene.photons = 5_000_000
    op = _driver(mod)
    ctx, wm = _context()
    assert op.invoke(ctx, None) == {"RUNNING_MODAL"}
    mod.operators._cancel_all()  # what the load_pre handler does
    assert _run(op, ctx) == {"CANCELLED"}
    assert bpy.data.objects["Floor"].photonbake.lightmap is None


def test_blender_ending_the_operator_stops_the_bake_and_leaves_the_file_as_it_was(mod, scene):
    scene.preset = "CUSTOM"
    scene.photons = 5_000_000
    before = h.file_signature()
    op = _driver(mod)
    ctx, wm = _context()
    assert op.invoke(ctx, None) == {"RUNNING_MODAL"}
    op.cancel(ctx)  # what Blender calls when it ends a modal operator itself (window closed, quit)
    assert not op.thread.is_alive()
    assert h.file_signature() == before
    assert wm.calls[-1] == ("end",) and mod.operators._ACTIVE == []
    assert not mod.properties.runtime(bpy.context.scene).get("running")


def test_the_load_handler_survives_file_loads_and_the_export_is_in_the_file_menu(mod):
    # Every test starts with a file load (fresh_file): a handler without @persistent is gone by now.
    assert mod.operators._cancel_all in bpy.app.handlers.load_pre
    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
    assert mod.operators._cancel_all in bpy.app.handlers.load_pre
    assert mod.export.menu_export in bpy.types.TOPBAR_MT_file_export._dyn_ui_initialize()


def test_invoke_reports_what_cannot_be_baked(mod, monkeypatch):
    monkeypatch.setattr(mod.operators, "interactive", lambda context: True)
    op = _driver(mod)
    ctx, wm = _context()
    assert op.invoke(ctx, None) == {"CANCELLED"}
    assert op.reports and "nothing to bake" in op.reports[0][1]
    assert wm.calls == []
