"""The bake: `bake_scene()` (what tests and scripts call) and the operator
`photonbake.bake_lightmaps` that wraps it.

A bake is a `BakeJob`: prepared in the main thread (extraction reads bpy), run anywhere (the
engine and the EXR writes use no bpy; the binding releases the GIL, so Blender's UI keeps
drawing), finished in the main thread (the only writes to bpy data). In the UI the operator runs
the job in a Python thread and is modal with a timer: progress goes to the status bar and the
panel, Esc cancels (the progress callback returns False, the binding raises Cancelled). In
background mode, and when called with EXEC_DEFAULT, it runs synchronously.
"""
import os
import shutil
import sys
import tempfile
import threading
import time
from dataclasses import dataclass, field
from typing import Callable, Dict, List, Optional

import bpy
import photonbake

from . import apply, convert, extract, naming, params, properties


@dataclass
class BakeInfo:
    """What a finished bake produced."""
    seconds: float
    warnings: List[str]
    report: dict
    #: object name -> {"lightmap": path, "caustics": path or None, "stem": file stem}
    files: Dict[str, dict] = field(default_factory=dict)
    out_dir: str = ""
    packed: bool = False
    preset: str = ""
    overrides: dict = field(default_factory=dict)

    @property
    def objects(self) -> List[str]:
        return sorted(self.files)


def output_dir() -> tuple:
    """`(folder, pack)`: //lightmaps beside a saved .blend, else a new temporary folder whose
    images are packed into the .blend."""
    if bpy.data.filepath:
        return bpy.path.abspath(naming.LIGHTMAP_DIR), False
    return tempfile.mkdtemp(prefix="photonbake-"), True


class BakeJob:
    """One bake from preparation to the write-back."""

    def __init__(self, context, preset: Optional[str] = None, overrides: Optional[dict] = None,
                 resolution: Optional[int] = None, out_dir: Optional[str] = None, apply: bool = True,
                 threads: Optional[int] = None):
        scene = context.scene
        settings = scene.photonbake
        values = {k: getattr(settings, k) for k in params.PARAM_KEYS}
        chosen = (preset or settings.preset).upper()
        self.chosen = chosen
        self.preset, self.overrides = params.bake_arguments(chosen, values)
        self.overrides.update(overrides or {})
        self.threads = threads
        self.apply = apply
        self.scene_name = scene.name
        self.temporary = False
        if out_dir is None and not apply:
            raise ValueError("a bake that is not applied needs an output folder")
        self.extraction = extract.extract(context, resolution)
        if not self.extraction.baked:
            raise ValueError("nothing to bake: no visible mesh with 'Bake Lightmap' on")
        self.scene = self.extraction.scene()
        if out_dir is not None:
            self.out_dir, self.pack = os.path.abspath(out_dir), False
        else:
            self.out_dir, self.pack = output_dir()
            self.temporary = self.pack
        self.result = None
        self.outputs = []
        self.warnings = list(self.extraction.warnings)
        self.seconds = 0.0
        self.cancel_requested = False
        self.error: Optional[BaseException] = None
        self.progress = convert.Progress()

    def cleanup(self):
        if getattr(self, "temporary", False) and os.path.isdir(self.out_dir):
            shutil.rmtree(self.out_dir, ignore_errors=True)

    def run(self, progress: Optional[Callable[[str, float], Optional[bool]]] = None):
        """Bakes and writes the EXRs (no bpy: safe in a thread). `progress(phase, fraction)` may
        return False to cancel; `cancel_requested` does the same from outside."""
        def report(phase, fraction):
            self.progress.update(phase, fraction)
            if self.cancel_requested:
                return False
            if progress is not None and progress(phase, fraction) is False:
                self.cancel_requested = True
                return False
            return True

        t0 = time.perf_counter()
        kwargs = dict(self.overrides)
        if self.threads:
            kwargs["threads"] = self.threads
        self.result = photonbake.bake(self.scene, preset=self.preset, progress=report, **kwargs)
        float32 = bool((self.result.report.get("settings") or {}).get("exr_float", False))
        self.outputs, w = apply.write_outputs(self.result, self.extraction, self.out_dir, float32)
        self.warnings.extend(self.result.report.get("warnings", []))
        self.warnings.extend(w)
        # The material conversion's warnings are per material: a level's hundred become lines.
        self.warnings = photonbake.fold_warnings(self.warnings)
        self.seconds = time.perf_counter() - t0

    def finish(self, context) -> BakeInfo:
        """Applies a successful run to the .blend (when `apply`) and returns what it made."""
        try:
            if self.apply:
                scene = bpy.data.scenes.get(self.scene_name) or context.scene
                self.warnings.extend(apply.apply_results(
                    scene, self.extraction, self.result, self.outputs, self.pack, self.seconds,
                    self.warnings, self.preset_label()))
                if scene.photonbake.show_baked:
                    from . import preview
                    preview.refresh(scene)
        finally:
            if self.pack:
                self.cleanup()
        files = {o.object_name: {"lightmap": o.lightmap, "caustics": o.caustics, "stem": o.stem}
                 for o in self.outputs}
        return BakeInfo(self.seconds, self.warnings, self.result.report, files, self.out_dir, self.pack,
                        self.preset, dict(self.overrides))

    def preset_label(self) -> str:
        return self.chosen


def bake_scene(context, progress=None, **kwargs) -> BakeInfo:
    """Bakes the scene of `context` synchronously and returns a `BakeInfo`.

    Keyword arguments: `preset` (DRAFT…ULTRA or CUSTOM; default the scene's), `overrides`
    (engine keys → values, applied last), `resolution` (replaces every object's), `out_dir`
    (default //lightmaps or a temporary folder packed into an unsaved .blend), `apply` (False:
    only write files into `out_dir`), `threads`.

    Raises `photonbake.Cancelled` when `progress` returns False, `ValueError` for invalid input
    and `OSError` when a file cannot be written; in every such case bpy data is unchanged.
    """
    job = BakeJob(context, **kwargs)
    try:
        job.run(progress)
    except BaseException:
        job.cleanup()
        raise
    return job.finish(context)


def console_progress():
    """A progress callback that prints each phase and every 10 %, for background runs."""
    last = {"phase": None, "step": -1}

    def report(phase, fraction):
        step = int(fraction * 10)
        if phase != last["phase"] or step != last["step"]:
            last["phase"], last["step"] = phase, step
            print(f"photonbake: {convert.PHASE_LABELS.get(phase, phase)} {fraction * 100:3.0f} %", flush=True)
        return True

    return report


def summary(info: BakeInfo) -> str:
    n = len(info.files)
    return f"Baked {n} lightmap{'s' if n != 1 else ''} in {info.seconds:.1f} s" + (
        f" ({len(info.warnings)} warning{'s' if len(info.warnings) != 1 else ''})" if info.warnings else "")


def interactive(context) -> bool:
    """Whether the operator runs modally (a UI with a window) or synchronously."""
    return not bpy.app.background and context.window is not None


_ACTIVE: List["PHOTONBAKE_OT_bake_lightmaps"] = []


@bpy.app.handlers.persistent
def _cancel_all(*_args):
    """load_pre handler: a file being replaced cancels a running bake (its results are dropped).
    Persistent: a plain handler is dropped at the first file load, so only the first would be
    caught."""
    for op in _ACTIVE:
        if op.job is not None:
            op.job.cancel_requested = True
            op.stale = True


def poll_idle(cls, context) -> bool:
    """Poll of the operators that need a scene and no bake running (one bake at a time)."""
    if context.scene is None:
        return False
    if _ACTIVE:
        cls.poll_message_set("A bake is running")
        return False
    return True


class PHOTONBAKE_OT_bake_lightmaps(bpy.types.Operator):
    """Bake lightmaps and caustic maps of every visible mesh with photon mapping"""
    bl_idname = "photonbake.bake_lightmaps"
    bl_label = "Bake Photon Lightmaps"
    bl_options = {"REGISTER", "UNDO"}

    job = None
    thread = None
    timer = None
    stale = False

    @classmethod
    def poll(cls, context):
        return poll_idle(cls, context)

    def _report_result(self, info: BakeInfo):
        for w in info.warnings:
            print(f"photonbake: warning: {w}", file=sys.stderr)
            self.report({"WARNING"}, w)
        self.report({"INFO"}, summary(info))
        print(f"photonbake: {summary(info)}")

    def execute(self, context):
        try:
            info = bake_scene(context, progress=console_progress() if bpy.app.background else None)
        except photonbake.Cancelled:
            self.report({"INFO"}, "Bake cancelled")
            return {"CANCELLED"}
        except (ValueError, OSError, RuntimeError, MemoryError) as e:
            self.report({"ERROR"}, str(e))
            return {"CANCELLED"}
        self._report_result(info)
        return {"FINISHED"}

    def invoke(self, context, event):
        if not interactive(context):
            return self.execute(context)
        try:
            self.job = BakeJob(context)
        except (ValueError, OSError) as e:
            self.report({"ERROR"}, str(e))
            return {"CANCELLED"}
        self.stale = False
        state = properties.runtime(context.scene)
        state.update(status="Starting", progress=0.0, running=True)

        def work():
            try:
                self.job.run()
            except BaseException as e:  # reported in the main thread
                self.job.error = e

        self.thread = threading.Thread(target=work, name="photonbake bake", daemon=True)
        _ACTIVE.append(self)
        self.thread.start()
        wm = context.window_manager
        wm.progress_begin(0, 100)
        self.timer = wm.event_timer_add(0.2, window=context.window)
        wm.modal_handler_add(self)
        return {"RUNNING_MODAL"}

    def _redraw(self, context):
        for window in context.window_manager.windows:
            for area in window.screen.areas:
                if area.type == "PROPERTIES":
                    area.tag_redraw()

    def _end(self, context, scene):
        wm = context.window_manager
        if self.timer is not None:
            wm.event_timer_remove(self.timer)
            self.timer = None
        wm.progress_end()
        if self in _ACTIVE:
            _ACTIVE.remove(self)
        state = properties.runtime(scene)
        state.update(status="", progress=0.0, running=False)
        self._redraw(context)

    def cancel(self, context):
        """Blender ends the operator from outside (its window closes, Blender quits): stop the
        bake, drop its results and leave the scene as it was."""
        job = getattr(self, "job", None)
        if job is None:
            return
        job.cancel_requested = True
        thread = getattr(self, "thread", None)
        if thread is not None:
            thread.join()
        job.cleanup()
        self._end(context, context.scene)

    def modal(self, context, event):
        job = self.job
        if event.type == "ESC" and event.value == "PRESS":
            job.cancel_requested = True
            properties.runtime(context.scene)["status"] = "Cancelling"
            self._redraw(context)
            return {"RUNNING_MODAL"}
        if event.type != "TIMER" or event.timer is not self.timer:
            return {"PASS_THROUGH"}
        state = properties.runtime(context.scene)
        if not job.cancel_requested:
            state["status"] = job.progress.text()
        state["progress"] = job.progress.overall
        context.window_manager.progress_update(job.progress.overall * 100.0)
        self._redraw(context)
        if self.thread.is_alive():
            return {"PASS_THROUGH"}
        self.thread.join()
        scene = context.scene
        if self.stale:
            job.cleanup()
            self._end(context, scene)
            return {"CANCELLED"}
        if job.error is not None:
            job.cleanup()
            self._end(context, scene)
            if isinstance(job.error, photonbake.Cancelled):
                self.report({"INFO"}, "Bake cancelled")
            else:
                self.report({"ERROR"}, str(job.error))
            return {"CANCELLED"}
        try:
            info = job.finish(context)
        except (ValueError, OSError, RuntimeError) as e:
            self._end(context, scene)
            self.report({"ERROR"}, str(e))
            return {"CANCELLED"}
        self._end(context, scene)
        self._report_result(info)
        return {"FINISHED"}


classes = (PHOTONBAKE_OT_bake_lightmaps,)


def register():
    bpy.app.handlers.load_pre.append(_cancel_all)


def unregister():
    _cancel_all()
    if _cancel_all in bpy.app.handlers.load_pre:
        bpy.app.handlers.load_pre.remove(_cancel_all)
