"""Live mode in Blender: the bpy side of :mod:`.live`, which decides.

* Property ``update`` callbacks (:func:`on_edit`) give the scene's
  :class:`.live.Scheduler` the settings' new :class:`.live.Target` and make
  sure the timer runs. Live mode updates a Skybake sky that exists; the first
  one comes from Bake & Assign.
* One ``bpy.app.timers`` function, :func:`tick`, runs while there is work and
  unregisters itself when there is none: it starts bakes on worker threads
  (:class:`.jobs.Job`, numpy only), cancels superseded ones and, on the main
  thread, applies finished ones (:func:`.sky.assign_result`: the world's one
  group node kept, its one image reloaded in place, the Skybake Sun).
* Renders bake first when the sky is not current (:func:`render_pre`):
  F12, ``blender -b -f N`` and ``-a``, a farm with Skybake installed. On the
  main thread (background renders) the bake runs in the handler; a render
  started from the interface runs its handlers on the render thread, which
  hands the bake to the main thread (a timer) and waits for it.
  With animated settings every frame whose settings differ from the baked
  ones is baked before it renders; nothing happens when the sky is current.
* Saving with Live on bakes a preview or stale sky at full size first
  (:func:`save_pre`), so the saved file renders right without Skybake.
* Undo does not call property updates: ``undo_post``/``redo_post`` tell the
  schedulers. ``load_pre`` forgets them.

No handler runs on frame changes or depsgraph updates.
"""

from __future__ import annotations

import collections
import dataclasses
import os
import threading
import traceback

import bpy
from bpy.app.handlers import persistent

from . import handlers, jobs, live, properties, request, sky, timelapse

#: Seconds between timer calls while a bake runs.
TICK_S = 0.05
#: Files live mode wrote since the last save or load that are kept although
#: no image uses them (undo steps); older ones are deleted.
KEEP_FILES = 12
#: How long a render started from the interface waits for the main thread's bake.
RENDER_WAIT_S = 120.0


@dataclasses.dataclass
class _Running:
    start: live.Start
    job: jobs.Job
    exr_path: str
    colorspace: str
    pack: bool
    existed: bool
    model: str = "bruneton08"        # the request's: a result of another is a stand-in


_schedulers: dict[int, live.Scheduler] = {}
_running: dict[int, _Running] = {}
_written: list[str] = []
_calls = live.MainThreadCalls()
#: The last bakes live mode and renders ran, newest last: dicts with
#: scene, kind, width, height, outcome, seconds, why, applied, approximate.
history: collections.deque = collections.deque(maxlen=64)


# ---------------------------------------------------------------------------
# Schedulers
# ---------------------------------------------------------------------------

def preview_width() -> int:
    """The add-on preference's live preview width (px)."""
    prefs = properties.preferences()
    return int(prefs.live_preview_width) if prefs is not None else 512


def scheduler(scene: bpy.types.Scene, create: bool = True) -> live.Scheduler | None:
    """The scene's scheduler (created on first use)."""
    key = scene.as_pointer()
    sch = _schedulers.get(key)
    if sch is None and create:
        sch = _schedulers[key] = live.Scheduler(preview_width=preview_width())
    return sch


def status(scene: bpy.types.Scene) -> live.Status:
    """The readouts' :class:`.live.Status` of the scene (without a
    scheduler: what the world shows against the settings)."""
    shown, wanted = sky.shown(scene.world), sky.target(scene)
    sch = scheduler(scene, create=False)
    if sch is not None:
        sch.observe(shown)
        return sch.status(wanted)
    return live.Status(live.sky_state(wanted, shown), shown, None, False, None, None)


def _scene(pointer: int) -> bpy.types.Scene | None:
    for scene in bpy.data.scenes:
        if scene.as_pointer() == pointer:
            return scene
    return None


def poke(scene: bpy.types.Scene) -> None:
    """The scene's settings may have changed: tell its scheduler, run the timer."""
    if timelapse.shown(scene):      # a time-lapse goes out of date, never turns into a still
        return
    sch = scheduler(scene)
    sch.observe(sky.shown(scene.world))
    _execute(scene, sch.edit(sky.target(scene)))
    _ensure_timer()


def on_edit(settings: properties.SkybakeSettings, context: bpy.types.Context | None) -> None:
    """``update`` of every setting that changes the sky."""
    scene = settings.id_data
    if not isinstance(scene, bpy.types.Scene):
        return
    try:
        if settings.live and sky.shown(scene.world) is not None:
            poke(scene)
    except Exception as ex:  # noqa: BLE001 - never raise into the UI from an update
        print(f"Skybake: live update failed: {type(ex).__name__}: {ex}")


def on_live_toggled(settings: properties.SkybakeSettings,
                    context: bpy.types.Context | None) -> None:
    """``update`` of the Live switch: on, catch up; off, stop the running bake."""
    scene = settings.id_data
    if not isinstance(scene, bpy.types.Scene):
        return
    if settings.live:
        on_edit(settings, context)
    elif (sch := scheduler(scene, create=False)) is not None:
        _execute(scene, sch.cancel_running())


# ---------------------------------------------------------------------------
# The timer
# ---------------------------------------------------------------------------

def _ensure_timer() -> None:
    if not bpy.app.timers.is_registered(tick):
        bpy.app.timers.register(tick, first_interval=0.0)


def tick() -> float | None:
    """The timer: collect finished bakes, start or cancel what is due.
    Returns the seconds to the next call, None (unregister) when idle."""
    _calls.drain()
    delays = []
    for pointer, sch in list(_schedulers.items()):
        scene = _scene(pointer)
        if scene is None:
            run = _running.pop(pointer, None)
            if run is not None:
                run.job.cancel_event.set()
            del _schedulers[pointer]
            continue
        try:
            delay = _tick_scene(scene, sch)
        except Exception:  # noqa: BLE001 - reported, never raised into Blender
            traceback.print_exc()
            delay = None
        if delay is not None:
            delays.append(delay)
    _redraw()
    return max(TICK_S, min(delays)) if delays else None


def _tick_scene(scene: bpy.types.Scene, sch: live.Scheduler) -> float | None:
    pointer = scene.as_pointer()
    run = _running.get(pointer)
    if run is not None:
        if run.job.done:
            _collect(scene, sch, run)
        else:
            fraction, _message = run.job.snapshot()
            sch.progress(run.start.run, fraction, run.job.stage)
    sch.observe(sky.shown(scene.world))
    sch.preview_width = preview_width()
    if (not scene.skybake.live or sch.shown is None or timelapse.shown(scene)
            or sky.is_locked(scene)):
        _execute(scene, sch.cancel_running())
        return 0.0 if pointer in _running else None
    wanted = sky.target(scene)
    if wanted != sch.wanted:                # changed without an update callback
        _execute(scene, sch.edit(wanted))
    _execute(scene, sch.poll())
    return sch.next_delay()


def _execute(scene: bpy.types.Scene, actions: list) -> None:
    sch = scheduler(scene)
    for action in actions:
        if isinstance(action, live.Cancel):
            run = _running.get(scene.as_pointer())
            if run is not None and run.start.run == action.run:
                run.job.cancel_event.set()
        elif isinstance(action, live.Start):
            _start(scene, sch, action)


def _request(scene: bpy.types.Scene, width: int, height: int, preview: bool):
    """``(request, pack)`` of a bake of the scene's settings at this size:
    full-size textures go to the output folder (packed when it is a
    temporary one), previews to Blender's temporary folder."""
    if preview:
        folder, pack = os.path.join(bpy.app.tempdir, "skybake_preview"), False
    else:
        folder, pack = request.output_dir(scene.skybake)
    probe = request.build_request(scene, width=width, height=height)
    stem = request.request_stem(probe)
    req = request.build_request(scene, width=width, height=height,
                                output_exr=os.path.join(folder, stem + ".exr"))
    return req, pack


def _bake(req, preview: bool, progress):
    """The worker's bake: a preview by ``core.pipeline.preview.bake_preview`` (the
    fast approximate stand-in where the exact tables would be computed first)."""
    from ..core.pipeline import bake as core_bake
    from ..core.pipeline import preview as core_preview
    if preview:
        return core_preview.bake_preview(req, progress=progress)
    return core_bake.bake(req, progress=progress)


def _start(scene: bpy.types.Scene, sch: live.Scheduler, start: live.Start) -> None:
    try:
        req, pack = _request(scene, start.width, start.height, start.kind == live.PREVIEW)
    except ValueError as ex:
        sch.finished(start.run, live.FAILED, error=str(ex))
        _log(scene, start.kind, start.width, start.height, live.FAILED, None, "live")
        return
    job = jobs.Job(lambda progress: _bake(req, start.kind == live.PREVIEW, progress), "Live")
    _running[scene.as_pointer()] = _Running(start, job, req.output_exr, req.colorspace, pack,
                                            os.path.exists(req.output_exr), req.model)
    job.thread.start()


def _collect(scene: bpy.types.Scene, sch: live.Scheduler, run: _Running) -> None:
    del _running[scene.as_pointer()]
    job, start = run.job, run.start
    tables = ""
    approximate = False
    if job.error is None and not job.cancelled:
        outcome, seconds = live.OK, float(job.result.timings.get("total_s", 0.0))
        approximate = job.result.plan.model != run.model
        tables = live.STAND_IN if approximate else live.tables_text(job.result.plan.cache.hit)
        _remember(run.exr_path, run.existed)
    else:
        outcome, seconds = (live.CANCELLED if job.cancelled else live.FAILED), None
    applied = sch.finished(start.run, outcome, seconds,
                           jobs.error_text(job.error) if job.error is not None else None,
                           tables, approximate)
    if applied and timelapse.shown(scene):      # a time-lapse came meanwhile: it stays
        applied = False
    if applied:
        try:
            sky.assign_result(scene, job.result, run.colorspace, baked=start.target,
                              preview=start.kind == live.PREVIEW, pack=run.pack, why="live",
                              approximate=approximate)
        except Exception as ex:  # noqa: BLE001 - reported, never raised into Blender
            traceback.print_exc()
            sch.failed_outside(start.target, jobs.error_text(ex))
    _log(scene, start.kind, start.width, start.height, outcome, seconds, "live", applied,
         approximate)


def _log(scene, kind, width, height, outcome, seconds, why, applied=None,
         approximate=False) -> None:
    history.append({"scene": scene.name, "kind": kind, "width": width, "height": height,
                    "outcome": outcome, "seconds": seconds, "why": why,
                    "applied": outcome == live.OK if applied is None else applied,
                    "approximate": approximate})


def _remember(path: str, existed: bool) -> None:
    """Keep track of a file live mode wrote; delete old ones no image uses."""
    if existed or not path:
        return
    _written.append(os.path.normpath(path))
    in_use = {os.path.normpath(bpy.path.abspath(i.filepath)) for i in bpy.data.images
              if i.filepath}
    gone = live.files_to_prune(_written, KEEP_FILES, in_use)
    for old in gone:
        try:
            os.remove(old)
        except OSError:
            pass
    _written[:] = [p for p in _written if p not in set(gone)]


def _redraw() -> None:
    wm = bpy.context.window_manager
    for window in (wm.windows if wm is not None else ()):
        for area in window.screen.areas:
            if area.type in {'PROPERTIES', 'VIEW_3D'}:
                area.tag_redraw()


# ---------------------------------------------------------------------------
# Synchronous bakes: renders and saves
# ---------------------------------------------------------------------------

def bake_now(scene: bpy.types.Scene, why: str) -> str | None:
    """Bake the scene's settings at full size on this thread and show the
    result (a running live bake of the scene is cancelled). Returns None,
    or the error that stopped it."""
    sch = scheduler(scene)
    _execute(scene, sch.cancel_running())
    wanted = sky.target(scene)
    try:
        req, pack = _request(scene, wanted.width, wanted.height, preview=False)
        existed = os.path.exists(req.output_exr)
        from ..core.pipeline import bake as core_bake
        with jobs.BAKE_LOCK:
            result = core_bake.bake(req)
        sky.assign_result(scene, result, req.colorspace, baked=wanted, pack=pack, why=why)
    except Exception as ex:  # noqa: BLE001 - reported, never raised into Blender
        if not isinstance(ex, ValueError):
            traceback.print_exc()
        sch.failed_outside(wanted, jobs.error_text(ex))
        _log(scene, live.FULL, wanted.width, wanted.height, live.FAILED, None, why)
        return jobs.error_text(ex)
    _remember(req.output_exr, existed)
    seconds = float(result.timings.get("total_s", 0.0))
    sch.baked_outside(sky.shown(scene.world), seconds,
                      live.tables_text(result.plan.cache.hit))
    _log(scene, live.FULL, wanted.width, wanted.height, live.OK, seconds, why)
    return None


def _needs_bake(scene: bpy.types.Scene) -> bool:
    """:func:`.sky.needs_bake`, and never for a time-lapse (it is baked by
    its own button: a render or save must not turn it into a still)."""
    return not timelapse.shown(scene) and sky.needs_bake(scene)


def _bake_by_pointer(pointer: int, why: str) -> str | None:
    scene = _scene(pointer)
    if scene is None:
        return "the scene being rendered is gone"
    if not _needs_bake(scene):
        return None
    return bake_now(scene, why)


def _wake_main_thread() -> None:
    # Called on the render thread: the timer list is only appended to; the
    # main thread runs the timer at its next event-loop turn (also while the
    # interface is locked for rendering).
    if not bpy.app.timers.is_registered(_drain_calls):
        bpy.app.timers.register(_drain_calls, first_interval=0.0)


def _drain_calls() -> None:
    _calls.drain()
    return None


@persistent
def render_pre(scene: bpy.types.Scene, *_args) -> None:
    """Before every rendered frame: bake the scene's settings at full size
    unless the world already shows exactly that sky."""
    state = "stale"
    try:
        if sky.is_locked(scene):            # never re-baked; a missing file is said
            problem = sky.locked_problem(scene)
            if problem:
                print(problem)
            return
        if timelapse.state(scene) == "stale":
            print(f"Skybake: the time-lapse of scene {scene.name!r} is out of date; frame "
                  f"{scene.frame_current} renders it as baked (Re-bake Time-Lapse updates it)")
        if not _needs_bake(scene):
            return
        state = sky.state(scene)
        if threading.current_thread() is threading.main_thread():
            error = bake_now(scene, "render")
        else:   # the render thread of an interface render: bpy data is the main thread's
            pointer = scene.as_pointer()
            error = _calls.call(lambda: _bake_by_pointer(pointer, "render"), RENDER_WAIT_S,
                                queued=_wake_main_thread)
    except TimeoutError as ex:
        error = str(ex)
    except Exception as ex:  # noqa: BLE001 - a handler must not raise into the render
        traceback.print_exc()
        error = jobs.error_text(ex)
    if error:
        print(f"Skybake: the sky of scene {scene.name!r} is {state} and could not be baked "
              f"before frame {scene.frame_current} was rendered: {error}. The render shows "
              f"the sky baked before; fix the settings or press Bake & Assign.")


@persistent
def save_pre(*_args) -> None:
    """Before saving, with Live on: a preview or stale sky is baked at full
    size first, so the file renders right where Skybake is not installed."""
    for scene in bpy.data.scenes:
        try:
            if scene.skybake.live and _needs_bake(scene):
                error = bake_now(scene, "save")
                if error:
                    print(f"Skybake: scene {scene.name!r} is saved with a sky that is not "
                          f"current: {error}")
        except Exception:  # noqa: BLE001 - reported, never raised into Blender
            traceback.print_exc()


@persistent
def save_post(*_args) -> None:
    """The saved file uses the files written so far: none of them is deleted."""
    _written.clear()


@persistent
def undo_post(*_args) -> None:
    """Undo and redo change settings without update callbacks."""
    for scene in bpy.data.scenes:
        try:
            if scene.skybake.live and sky.shown(scene.world) is not None \
                    and sky.state(scene) != live.CURRENT:
                poke(scene)
        except Exception:  # noqa: BLE001 - reported, never raised into Blender
            traceback.print_exc()


@persistent
def load_pre(*_args) -> None:
    """A file is opened: the schedulers and runs belong to the old one."""
    shutdown(wait=False)


_HANDLERS = (("render_pre", render_pre), ("save_pre", save_pre), ("save_post", save_post),
             ("undo_post", undo_post), ("redo_post", undo_post), ("load_pre", load_pre))


def shutdown(wait: bool = True) -> None:
    """Cancel the running bakes and forget the schedulers."""
    for run in _running.values():
        run.job.cancel_event.set()
        if wait:
            run.job.thread.join(timeout=2.0)
    _running.clear()
    _schedulers.clear()
    _written.clear()


def register() -> None:
    handlers.add(_HANDLERS)


def unregister() -> None:
    handlers.remove(_HANDLERS)
    for fn in (tick, _drain_calls):
        if bpy.app.timers.is_registered(fn):
            bpy.app.timers.unregister(fn)
    shutdown()
