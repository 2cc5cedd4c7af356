"""Live mode's decisions, without Blender: when to bake, at which size,
which bake to cancel, and what state the world's sky is in.

Blender feeds a :class:`Scheduler` per scene (``addon/live_bake.py`` is the
thin bpy side): every edit of a setting that changes the sky calls
:meth:`Scheduler.edit` with the :class:`Target` of the new settings; a timer
calls :meth:`Scheduler.poll` and carries out the :class:`Start` and
:class:`Cancel` actions it returns; a finished bake is reported with
:meth:`Scheduler.finished`. The clock is injectable, so every rule below is
tested with a fake clock (tests/addon/test_live.py).

The rules:

* **Debounce.** A bake starts once the edits have paused for ``debounce_s``,
  or once they have kept coming for ``max_wait_s`` (a slider being dragged
  still shows a sky now and then). A burst of edits gives one bake, of the
  last settings.
* **Preview, then full.** When the sky itself changed, a bake at the preview
  width (height in the full texture's aspect) comes first, then one at the
  set resolution. No preview when only the resolution changed (the old
  full-size sky is a better stand-in) or when the set resolution is not
  larger than the preview.
* **Supersede.** A newer edit cancels a running full-size bake of other
  settings at once; a running preview of other settings is cancelled once it
  has run ``preview_patience_s`` (a quick preview finishes and shows the
  drag's progress). One bake runs at a time per scene; the next starts when
  the cancelled one has ended.
* **Never downgrade.** A result is applied unless it was cancelled, or the
  world already shows the full-size sky of the wanted settings and the result
  is a preview or of other settings.
* **Errors** (bad date, unsupported case) are kept until the settings change;
  the same settings are not baked again.

:func:`sky_state` names the state of what the world shows against what the
settings want: ``none`` (no Skybake sky), ``current``, ``preview`` (a
preview of the wanted settings) or ``stale`` (other settings, or another
size). Renders and saves bake synchronously unless it is ``current``
(``addon/live_bake.py``).
"""

from __future__ import annotations

import collections
import dataclasses
import threading
import time
from collections.abc import Callable
from typing import Any

PREVIEW = "preview"
FULL = "full"

NONE = "none"
CURRENT = "current"
PREVIEW_SHOWN = "preview"
STALE = "stale"

#: Keys of a shown sky that no settings produce: baked from something else
#: than the panel's settings (the command line), or its file is gone.
UNMANAGED = "unmanaged"
MISSING = "missing"

OK = "ok"
CANCELLED = "cancelled"
FAILED = "failed"


@dataclasses.dataclass(frozen=True)
class Target:
    """What the settings want: ``key`` names everything that changes the
    sky except its size (a digest), ``width`` x ``height`` its full size (px)."""
    key: str
    width: int
    height: int


@dataclasses.dataclass(frozen=True)
class Shown:
    """What the world shows: the key and size it was baked with, and whether
    it is a preview (and an approximate one: ``core.pipeline.preview``)."""
    key: str
    width: int
    height: int
    preview: bool = False
    approximate: bool = False        # a preview by the stand-in model


@dataclasses.dataclass(frozen=True)
class Start:
    """Start bake ``run`` of ``target`` at ``width`` x ``height`` (``kind``
    :data:`PREVIEW` or :data:`FULL`)."""
    run: int
    target: Target
    kind: str
    width: int
    height: int


@dataclasses.dataclass(frozen=True)
class Cancel:
    """Cancel bake ``run`` (its progress callback raises); report its end
    with :meth:`Scheduler.finished` as usual."""
    run: int


@dataclasses.dataclass
class Run:
    """A bake that was started and has not been reported finished."""
    id: int
    target: Target
    kind: str
    width: int
    height: int
    started_at: float
    cancelled: bool = False
    progress: float = 0.0
    message: str = ""


@dataclasses.dataclass(frozen=True)
class LastBake:
    kind: str
    width: int
    height: int
    seconds: float
    tables: str = ""                 # where its tables came from (``plan.cache.hit``)


#: ``plan.cache.hit`` -> what the readouts say of a bake's tables.
TABLES_FROM = {"computed": "tables computed", "disk": "tables from the cache",
               "memory": "tables in memory", "atlas": "turbidity atlas"}
#: The readout of a preview by the stand-in model (``core.pipeline.preview``).
STAND_IN = "approximate (Hillaire 2020) while the exact tables are computed"


def tables_text(hit: object) -> str:
    """What a bake's readout says of where its tables came from ('' if unknown)."""
    return TABLES_FROM.get(str(hit), "")


@dataclasses.dataclass(frozen=True)
class Status:
    """Everything the panel's readouts need."""
    state: str                       # NONE, CURRENT, PREVIEW_SHOWN, STALE
    shown: Shown | None
    running: Run | None
    waiting: bool                    # edits not yet settled (debounce)
    last: LastBake | None
    error: str | None


def sky_state(target: Target | None, shown: Shown | None) -> str:
    """The state of ``shown`` for the settings' ``target`` (None: settings
    that cannot be baked)."""
    if shown is None:
        return NONE
    if target is None or shown.key != target.key:
        return STALE
    if shown.preview:
        return PREVIEW_SHOWN
    if (shown.width, shown.height) != (target.width, target.height):
        return STALE
    return CURRENT


def preview_size(width: int, height: int, preview_width: int) -> tuple[int, int] | None:
    """The preview size for a ``width`` x ``height`` texture (the full
    texture's aspect, at least 4 px high), or None if it would not be smaller."""
    if preview_width <= 0 or width <= preview_width:
        return None
    return int(preview_width), max(4, int(round(preview_width * height / width)))


class Scheduler:
    """The live-mode state of one scene (see the module docstring).

    ``clock()`` returns seconds (monotonic); times are in seconds.
    """

    def __init__(self, *, clock: Callable[[], float] = time.monotonic,
                 debounce_s: float = 0.12, max_wait_s: float = 0.3,
                 preview_patience_s: float = 0.5, preview_width: int = 512) -> None:
        for name, value in (("debounce_s", debounce_s), ("max_wait_s", max_wait_s),
                            ("preview_patience_s", preview_patience_s)):
            if not value >= 0.0:
                raise ValueError(f"{name} = {value} must be >= 0 s")
        self.clock = clock
        self.debounce_s = float(debounce_s)
        self.max_wait_s = float(max_wait_s)
        self.preview_patience_s = float(preview_patience_s)
        self.preview_width = int(preview_width)
        self.wanted: Target | None = None
        self.invalid: str | None = None      # why the settings cannot be baked
        self.shown: Shown | None = None
        self.running: Run | None = None
        self.last: LastBake | None = None
        self.error: str | None = None
        self.failed: Target | None = None
        self._last_edit: float | None = None
        self._pending_since: float | None = None
        self._next_id = 1

    # -- inputs --------------------------------------------------------------

    def edit(self, target: Target | None, error: str | None = None) -> list:
        """A setting changed; ``target`` is what the settings want now (None,
        with ``error``, if they cannot be baked). Returns the actions due now."""
        now = self.clock()
        self.wanted = target
        self.invalid = error if target is None else None
        quiet = self._last_edit is None or now - self._last_edit >= self.debounce_s
        if self._pending_since is None or quiet:      # a new burst of edits
            self._pending_since = now
        self._last_edit = now
        r = self.running
        if r is not None and not r.cancelled and r.target != target \
                and (r.kind == FULL or target is None):
            r.cancelled = True
            return [Cancel(r.id)]
        return []

    def observe(self, shown: Shown | None) -> None:
        """What the world shows now (it may have changed outside live mode:
        a manual bake, undo, a render-time bake)."""
        self.shown = shown

    def progress(self, run: int, fraction: float, message: str = "") -> None:
        """Progress of bake ``run`` (for the readouts)."""
        r = self.running
        if r is not None and r.id == run:
            r.progress = min(max(float(fraction), 0.0), 1.0)
            r.message = message or r.message

    def finished(self, run: int, outcome: str, seconds: float | None = None,
                 error: str | None = None, tables: str = "", approximate: bool = False) -> bool:
        """Bake ``run`` ended with ``outcome`` (:data:`OK`, :data:`CANCELLED`,
        :data:`FAILED` with ``error``; ``approximate``: a preview by the stand-in
        model). Returns whether its result is to be applied (the caller then
        reports the new :meth:`observe`)."""
        r = self.running
        if r is None or r.id != run:
            return False
        self.running = None
        if outcome == OK and not r.cancelled:
            current = sky_state(self.wanted, self.shown) == CURRENT
            if current and (r.kind == PREVIEW or r.target != self.wanted):
                return False
            self.shown = Shown(r.target.key, r.width, r.height, r.kind == PREVIEW,
                               approximate and r.kind == PREVIEW)
            self.last = LastBake(r.kind, r.width, r.height, float(seconds or 0.0), tables)
            self.error = None
            return True
        if outcome == FAILED:
            self.error = error or "the bake failed"
            self.failed = r.target
        return False

    def baked_outside(self, shown: Shown | None, seconds: float, tables: str = "") -> None:
        """A full-size bake ran outside the scheduler (a render, a save) and
        the world shows ``shown`` now."""
        self.shown = shown
        if shown is not None:
            self.last = LastBake(PREVIEW if shown.preview else FULL, shown.width, shown.height,
                                 float(seconds), tables)
        self.error = None

    def failed_outside(self, target: Target, error: str) -> None:
        """A bake of ``target`` failed outside the scheduler, or its result
        could not be shown: kept like a failed run."""
        self.error = error
        self.failed = target

    # -- decisions -------------------------------------------------------------

    def poll(self) -> list:
        """The actions due now: cancel a superseded bake, or start the next one."""
        now = self.clock()
        r = self.running
        if r is not None:
            if not r.cancelled and r.target != self.wanted and (
                    r.kind == FULL or now - r.started_at >= self.preview_patience_s):
                r.cancelled = True
                return [Cancel(r.id)]
            return []
        if self.wanted is None or self.wanted == self.failed:
            return []
        if sky_state(self.wanted, self.shown) == CURRENT:
            self._pending_since = None
            return []
        if self._due_at() > now:
            return []
        return [self._start(now)]

    def cancel_running(self) -> list:
        """Cancel the running bake whatever it is (a synchronous bake takes over)."""
        r = self.running
        if r is None or r.cancelled:
            return []
        r.cancelled = True
        return [Cancel(r.id)]

    def next_delay(self) -> float | None:
        """Seconds until :meth:`poll` may have something to do; 0 while a bake
        runs (its end is polled), None when there is nothing to wait for."""
        if self.running is not None:
            return 0.0
        if self.wanted is None or self.wanted == self.failed \
                or sky_state(self.wanted, self.shown) == CURRENT:
            return None
        return max(0.0, self._due_at() - self.clock())

    def status(self, target: Target | None = None) -> Status:
        """The readouts' view of this scene; its state against ``target``
        (default: the last edit's) when the settings changed without an edit."""
        waiting = (self.running is None and self._pending_since is not None
                   and self.wanted is not None and self.wanted != self.failed
                   and sky_state(self.wanted, self.shown) != CURRENT
                   and self._due_at() > self.clock())
        error = self.invalid or (self.error if self.failed == self.wanted else None)
        state = sky_state(self.wanted if target is None else target, self.shown)
        return Status(state=state, shown=self.shown,
                      running=self.running, waiting=waiting, last=self.last, error=error)

    # -- internals -------------------------------------------------------------

    def _due_at(self) -> float:
        if self._pending_since is None or self._last_edit is None:
            return float("-inf")
        return min(self._last_edit + self.debounce_s, self._pending_since + self.max_wait_s)

    def _start(self, now: float) -> Start:
        t = self.wanted
        kind, (w, h) = FULL, (t.width, t.height)
        small = preview_size(t.width, t.height, self.preview_width)
        same_sky = self.shown is not None and self.shown.key == t.key
        if small is not None and not same_sky:
            kind, (w, h) = PREVIEW, small
        self.running = Run(self._next_id, t, kind, w, h, started_at=now)
        self._next_id += 1
        self._pending_since = None
        return Start(self.running.id, t, kind, w, h)


# ---------------------------------------------------------------------------
# Readouts
# ---------------------------------------------------------------------------

def readout(status: Status, live: bool, locked: bool = False) -> list[tuple[str, str]]:
    """The panel's state lines, ``(icon, text)``, for ``status`` (a running
    bake's progress bar is drawn from ``status.running`` beside them);
    ``locked``: the sky is locked (never re-baked)."""
    s = status.shown
    lines = []
    if locked and s is not None:
        size = f"{s.width}\u00d7{s.height}"
        if s.key == MISSING:
            lines.append(("ERROR", "Sky locked, but its file is missing; it is not re-baked"))
        elif s.key == UNMANAGED:
            lines.append(("LOCKED", f"Sky locked, {size} (baked from other settings)"))
        elif status.state == CURRENT:
            lines.append(("LOCKED", f"Sky locked, {size}: the settings are the baked ones"))
        else:
            lines.append(("LOCKED", (f"Sky locked, {size}: the settings differ from the "
                                     "baked ones (unlock to re-bake)")))
    elif status.state == NONE:
        lines.append(("INFO", "No Skybake sky yet: Bake & Assign makes one"
                      + (", then Live follows every edit" if live else "")))
    elif s.key == UNMANAGED:
        lines.append(("INFO", ("Sky baked from other settings (command line); "
                               "an edit here re-bakes it")))
    elif status.state == CURRENT:
        lines.append(("CHECKMARK", f"Sky current, {s.width}\u00d7{s.height}"))
    elif status.state == PREVIEW_SHOWN and s.approximate:
        lines.append(("INFO", f"Approximate preview {s.width}\u00d7{s.height} (Hillaire 2020) "
                      "shown; " + ("the exact sky next, renders wait for it" if live
                                   else "Bake & Assign for the exact sky")))
    elif status.state == PREVIEW_SHOWN:
        lines.append(("IMAGE_DATA", f"Preview {s.width}\u00d7{s.height} shown; "
                      + ("full size next" if live else "Bake & Assign for full size")))
    else:
        why = ("its file is missing" if s.key == MISSING and status.running is None
               else "waiting for the edits to settle" if status.waiting
               else "baking" if status.running is not None
               else "Live will bake it" if live and not status.error
               else "Bake & Assign, or turn Live on" if not live
               else "not baked")
        lines.append(("TIME", f"Sky out of date: {why}"))
    if status.error:
        lines.append(("ERROR", status.error))
    if status.last is not None:
        b = status.last
        lines.append(("SORTTIME", (f"Last bake: {b.kind} {b.width}\u00d7{b.height} in "
                                   f"{b.seconds:.2f} s" + (f", {b.tables}" if b.tables else ""))))
    return lines


def progress_text(run: Run) -> str:
    """The progress bar's text for a running bake."""
    text = f"Baking {run.kind} {run.width}\u00d7{run.height}"
    return f"{text}: {run.message}" if run.message else text


# ---------------------------------------------------------------------------
# Calls handed to the main thread
# ---------------------------------------------------------------------------

class MainThreadCalls:
    """Functions another thread needs run on the main thread (bpy is not
    thread-safe): :meth:`call` queues one and waits for its result;
    :meth:`drain`, called on the main thread (a timer), runs what is queued."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._queue: collections.deque = collections.deque()

    def call(self, fn: Callable[[], Any], timeout_s: float,
             queued: Callable[[], None] | None = None) -> Any:
        """``fn()`` run by :meth:`drain`; its value, or its exception raised
        here. TimeoutError if no drain ran it within ``timeout_s`` (it is
        then dropped, never run late). ``queued()`` is called once it is queued
        (to wake the main thread)."""
        item = {"fn": fn, "done": threading.Event(), "value": None, "error": None,
                "taken": False, "dropped": False}
        with self._lock:
            self._queue.append(item)
        if queued is not None:
            queued()
        if not item["done"].wait(timeout_s):
            with self._lock:
                item["dropped"] = not item["taken"]
            if item["dropped"]:
                raise TimeoutError(f"the main thread did not answer within {timeout_s:g} s")
            item["done"].wait()          # running now: its answer comes
        if item["error"] is not None:
            raise item["error"]
        return item["value"]

    def drain(self) -> int:
        """Run the queued calls (main thread); returns how many ran."""
        ran = 0
        while True:
            with self._lock:
                if not self._queue:
                    return ran
                item = self._queue.popleft()
                if item["dropped"]:
                    continue
                item["taken"] = True
            try:
                item["value"] = item["fn"]()
            except Exception as ex:  # noqa: BLE001 - handed to the caller
                item["error"] = ex
            ran += 1
            item["done"].set()

    def pending(self) -> int:
        with self._lock:
            return sum(1 for item in self._queue if not item["dropped"])


# ---------------------------------------------------------------------------
# Files live mode wrote
# ---------------------------------------------------------------------------

def files_to_prune(written: list[str], keep: int, in_use: set[str]) -> list[str]:
    """Of the files live mode wrote (oldest first), those to delete: all but
    the newest ``keep``, except the ones an image still uses."""
    if keep < 0:
        raise ValueError(f"keep = {keep} must be >= 0")
    old = written[:max(0, len(written) - keep)]
    return [p for p in old if p not in in_use]


@dataclasses.dataclass(frozen=True)
class Bake:
    """A file Skybake wrote, as its folder's manifest records it: ``name``
    in the folder, ``bytes`` and ``mtime_ns`` as written, ``written_s``
    (Unix time, s), ``owner`` (the .blend that baked it, relative to the
    folder; '' if unsaved), ``why`` (bake, live, save, render, unpack) and
    the Blender ``session`` that wrote it."""
    name: str
    bytes: int
    mtime_ns: int
    written_s: float
    owner: str
    why: str
    session: str


def bakes_to_prune(bakes: list[Bake], *, in_use: set[str], owner: str, session: str,
                   keep: int, saved_s: float | None = None) -> list[Bake]:
    """Of the bakes ``owner`` (the open .blend) made, those to delete
    automatically. Never one in ``in_use`` (names), never a render's (a farm
    node may be reading it) and never another file's. Of this ``session``'s,
    all unused ones but the newest ``keep`` (undo may bring them back); of
    earlier sessions', the unused ones written before ``saved_s`` (the
    .blend's last save, s; None: none of them)."""
    if keep < 0:
        raise ValueError(f"keep = {keep} must be >= 0")
    ours = [b for b in bakes if b.owner == owner and b.why != "render" and b.name not in in_use]
    mine = sorted((b for b in ours if b.session == session), key=lambda b: b.written_s)
    old = [b for b in ours if b.session != session and saved_s is not None
           and b.written_s < saved_s]
    return mine[:max(0, len(mine) - keep)] + old


def unused_bakes(bakes: list[Bake], *, in_use: set[str], owner: str) -> list[Bake]:
    """The bakes ``owner`` made that nothing uses (*Clean Up Sky Files*):
    renders' and earlier sessions' included."""
    return [b for b in bakes if b.owner == owner and b.name not in in_use]
