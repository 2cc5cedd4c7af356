"""Live mode's decisions (addon/live.py) with a fake clock, without Blender.

A small driver plays Blender's part: it calls ``edit`` for every setting
change, ``poll`` as the timer would, runs the started bakes on its own
schedule (each takes a given time on the fake clock) and reports their end.
Every assertion is about what a user sees: how many bakes ran, of which
settings, at which size, and what the panel says.
"""

from __future__ import annotations

import dataclasses
import sys
import threading
import time

import pytest

from skybake.addon import live

FULL = (1024, 512)


class Clock:
    def __init__(self):
        self.t = 1000.0

    def __call__(self):
        return self.t


class Driver:
    """Blender's side: bakes take ``preview_s`` / ``full_s`` of fake time."""

    def __init__(self, preview_s=0.05, full_s=0.4, approximate_previews=False, **options):
        self.clock = Clock()
        options.setdefault("debounce_s", 0.1)
        options.setdefault("max_wait_s", 0.3)
        options.setdefault("preview_patience_s", 0.5)
        options.setdefault("preview_width", 512)
        self.s = live.Scheduler(clock=self.clock, **options)
        self.preview_s, self.full_s = preview_s, full_s
        self.approximate_previews = approximate_previews     # the stand-in bakes them
        self.started: list[live.Start] = []
        self.cancelled: list[int] = []
        self.applied: list[live.Start] = []
        self.job = None               # (start, ends_at)
        self.fail_with = None
        self.s.observe(live.Shown("k0", *FULL))       # a sky baked before

    def act(self, actions):
        for a in actions:
            if isinstance(a, live.Cancel):
                assert self.job is not None and self.job[0].run == a.run
                self.cancelled.append(a.run)
                # the core notices at its next progress call: soon
                self.job = (self.job[0], min(self.job[1], self.clock.t + 0.01), True)
            else:
                assert self.job is None, "two bakes at once"
                self.started.append(a)
                dur = self.preview_s if a.kind == live.PREVIEW else self.full_s
                self.job = (a, self.clock.t + dur, False)

    def edit(self, key, size=FULL):
        self.act(self.s.edit(live.Target(key, *size)))

    def step(self, dt=0.01):
        """Advance the clock by dt, finish a job that ended, poll."""
        self.clock.t += dt
        if self.job is not None and self.clock.t >= self.job[1]:
            start, _end, was_cancelled = self.job
            self.job = None
            if was_cancelled:
                outcome = live.CANCELLED
            elif self.fail_with:
                outcome = live.FAILED
            else:
                outcome = live.OK
            approx = self.approximate_previews and start.kind == live.PREVIEW
            if self.s.finished(start.run, outcome, seconds=0.123, error=self.fail_with,
                               approximate=approx):
                self.applied.append(start)
        self.act(self.s.poll())

    def run(self, seconds, dt=0.01):
        for _ in range(int(round(seconds / dt))):
            self.step(dt)

    def kinds(self):
        return [(a.kind, a.target.key, a.width, a.height) for a in self.started]


def test_one_edit_bakes_a_preview_then_the_full_size():
    d = Driver()
    d.edit("k1")
    d.run(0.09)
    assert d.started == []                       # debounce not over
    d.run(0.03)
    assert d.kinds() == [("preview", "k1", 512, 256)]
    assert d.s.status().running.kind == live.PREVIEW
    d.run(2.0)
    assert d.kinds() == [("preview", "k1", 512, 256), ("full", "k1", 1024, 512)]
    assert [a.kind for a in d.applied] == ["preview", "full"]
    st = d.s.status()
    assert st.state == live.CURRENT and st.running is None and not st.waiting
    assert st.last == live.LastBake("full", 1024, 512, 0.123)
    assert d.s.next_delay() is None              # idle: the timer may stop


def test_an_approximate_preview_is_shown_as_such_and_the_exact_sky_follows():
    """A preview by the stand-in model (its exact tables not at hand) is marked
    approximate while shown, the readout says so, and the full-size exact bake
    still follows and replaces it (renders and saves bake while it is a preview)."""
    d = Driver(approximate_previews=True)
    d.edit("k1")
    d.run(0.12)
    assert d.kinds() == [("preview", "k1", 512, 256)]
    d.run(0.06)                                  # the preview has ended, the full one runs
    st = d.s.status()
    assert st.state == live.PREVIEW_SHOWN and st.shown.approximate
    icon, text = live.readout(st, live=True)[0]
    assert "Approximate preview 512\u00d7256 (Hillaire 2020)" in text and "renders wait" in text
    assert "Approximate" not in live.readout(
        dataclasses.replace(st, shown=dataclasses.replace(st.shown, approximate=False)),
        live=True)[0][1]
    d.run(2.0)
    st = d.s.status()
    assert [a.kind for a in d.applied] == ["preview", "full"]
    assert st.state == live.CURRENT and not st.shown.approximate
    # a full-size bake is never marked approximate, whatever the caller says
    d2 = Driver(preview_s=0.05, full_s=0.1)
    d2.edit("k2", size=(256, 128))             # not larger than the preview: no preview
    d2.run(0.12)
    run = d2.started[-1]
    d2.job = None
    assert d2.s.finished(run.run, live.OK, 0.1, approximate=True)
    assert d2.s.status().shown.approximate is False


def test_burst_of_edits_gives_one_bake_of_the_last_settings():
    d = Driver()
    for i in range(20):                          # 20 slider events, 10 ms apart
        d.edit(f"k{i}")
        d.step(0.01)
    assert d.started == []                       # 0.2 s < max_wait, never quiet for 0.1 s
    d.run(3.0)
    assert d.kinds() == [("preview", "k19", 512, 256), ("full", "k19", 1024, 512)]
    assert d.cancelled == []
    assert d.s.status().state == live.CURRENT


def test_a_burst_after_a_quiet_unpolled_while_is_a_new_burst():
    d = Driver()
    d.edit("k1")
    d.clock.t += 10.0                              # no timer ran meanwhile
    for i in range(10):
        d.edit(f"k{i + 2}")
        d.step(0.01)
    assert d.started == []                         # max_wait counts from this burst
    d.run(2.0)
    assert [a[:2] for a in d.kinds()] == [("preview", "k11"), ("full", "k11")]


def test_a_long_drag_shows_previews_but_bakes_full_size_once():
    d = Driver()
    for i in range(150):                         # 1.5 s of dragging
        d.edit(f"k{i}")
        d.step(0.01)
    previews = [a for a in d.started if a.kind == live.PREVIEW]
    assert 3 <= len(previews) <= 6               # about one per max_wait (0.3 s)
    assert [a.kind for a in d.applied] == ["preview"] * len(previews)
    assert all(a.kind == live.PREVIEW for a in d.started)     # no full bake mid-drag
    d.run(3.0)
    fulls = [a for a in d.started if a.kind == live.FULL]
    assert [(a.target.key, a.width) for a in fulls] == [("k149", 1024)]
    assert d.started[-2].kind == live.PREVIEW and d.started[-2].target.key == "k149"
    assert d.s.status().state == live.CURRENT


def test_edit_during_full_bake_cancels_it_at_once():
    d = Driver(full_s=2.0)
    d.edit("k1")
    d.run(0.5)                                    # preview done, full running
    assert d.kinds()[-1] == ("full", "k1", 1024, 512)
    running = d.started[-1].run
    d.edit("k2")
    assert d.cancelled == [running]               # at the edit, not at the next poll
    d.run(5.0)
    assert [a.target.key for a in d.applied] == ["k1", "k2", "k2"]   # k1 preview, k2 both
    assert all(a.run != running for a in d.applied)
    assert d.s.status().state == live.CURRENT
    assert d.s.shown == live.Shown("k2", 1024, 512, False)


def test_quick_preview_is_not_cancelled_by_a_newer_edit():
    d = Driver(preview_s=0.2)
    d.edit("k1")
    d.run(0.11)
    assert d.kinds() == [("preview", "k1", 512, 256)]
    d.edit("k2")                                  # while the preview runs
    assert d.cancelled == []
    d.run(0.25)
    assert [a.target.key for a in d.applied] == ["k1"]          # it finished and showed
    d.run(3.0)
    assert [a[:2] for a in d.kinds()] == [("preview", "k1"), ("preview", "k2"), ("full", "k2")]
    assert d.cancelled == []


def test_slow_preview_is_cancelled_once_past_its_patience():
    d = Driver(preview_s=5.0)
    d.edit("k1")
    d.run(0.11)
    first = d.started[0].run
    d.edit("k2")
    d.run(0.3)
    assert d.cancelled == []                      # 0.3 s < patience 0.5 s
    d.run(0.25)
    assert d.cancelled == [first]
    d.run(0.1)
    assert d.kinds()[-1][:2] == ("preview", "k2")


def test_edit_back_to_the_shown_sky_bakes_nothing():
    d = Driver()
    d.edit("k1")
    d.step(0.02)
    d.edit("k0")                                  # back to what is shown
    d.run(2.0)
    assert d.started == []
    assert d.s.status().state == live.CURRENT


def test_edit_back_cancels_the_full_bake_of_other_settings():
    d = Driver(full_s=2.0)
    d.edit("k1")
    d.run(0.5)                                    # the k1 preview replaced the k0 sky
    run = d.started[-1].run
    d.edit("k0")
    assert d.cancelled == [run]
    d.run(3.0)
    # k0 must come back: its full-size sky was replaced by the k1 preview
    assert [a[:2] for a in d.kinds()] == [("preview", "k1"), ("full", "k1"),
                                          ("preview", "k0"), ("full", "k0")]
    assert d.s.status().state == live.CURRENT and d.s.shown.key == "k0"


def test_only_the_resolution_changed_bakes_full_size_without_preview():
    d = Driver()
    d.edit("k0", size=(2048, 1024))
    d.run(2.0)
    assert d.kinds() == [("full", "k0", 2048, 1024)]


def test_no_preview_when_the_texture_is_not_larger_than_it():
    d = Driver()
    d.edit("k1", size=(512, 256))
    d.run(2.0)
    assert d.kinds() == [("full", "k1", 512, 256)]
    d = Driver(preview_width=0)
    d.edit("k1")
    d.run(2.0)
    assert d.kinds() == [("full", "k1", 1024, 512)]


def test_preview_keeps_the_textures_aspect():
    assert live.preview_size(1024, 512, 512) == (512, 256)
    assert live.preview_size(4096, 1024, 512) == (512, 128)
    assert live.preview_size(8192, 32, 512) == (512, 4)       # at least 4 px high
    assert live.preview_size(512, 256, 512) is None


def test_failed_bake_is_reported_and_not_retried():
    d = Driver()
    d.fail_with = "sun_elevation_deg = -30 is below the model's lowest sun, -5"
    d.edit("k1")
    d.run(2.0)
    assert len(d.started) == 1                    # the preview failed: no full, no retry
    st = d.s.status()
    assert st.error == d.fail_with and st.state == live.STALE
    assert d.s.next_delay() is None
    d.fail_with = None
    d.edit("k2")                                  # new settings: tried again
    d.run(2.0)
    assert [a[:2] for a in d.kinds()[1:]] == [("preview", "k2"), ("full", "k2")]
    assert d.s.status().error is None and d.s.status().state == live.CURRENT


def test_settings_that_cannot_be_baked_cancel_and_wait():
    d = Driver(full_s=2.0)
    d.edit("k1")
    d.run(0.5)
    run = d.started[-1].run
    d.act(d.s.edit(None, error="day 31 is out of range [1, 30] for 2025-06"))
    assert d.cancelled == [run]
    d.run(2.0)
    assert len(d.started) == 2
    st = d.s.status()
    assert st.error == "day 31 is out of range [1, 30] for 2025-06" and st.state == live.STALE
    d.edit("k3")
    d.run(3.0)
    assert d.s.status().state == live.CURRENT and d.s.status().error is None


def test_never_downgrade_to_a_preview_or_older_settings():
    clock = Clock()
    s = live.Scheduler(clock=clock, debounce_s=0.0, max_wait_s=0.0)
    s.observe(live.Shown("k0", *FULL))
    s.edit(live.Target("k1", *FULL))
    (start,) = s.poll()
    assert start.kind == live.PREVIEW
    # a synchronous render-time bake made k1 current meanwhile
    s.baked_outside(live.Shown("k1", *FULL), 0.2)
    assert s.finished(start.run, live.OK, 0.05) is False      # the late preview is dropped
    assert s.status().state == live.CURRENT
    assert s.status().last == live.LastBake("full", 1024, 512, 0.2)


def test_cancelled_bake_that_completed_anyway_is_not_applied():
    clock = Clock()
    s = live.Scheduler(clock=clock, debounce_s=0.0, max_wait_s=0.0, preview_width=0)
    s.observe(live.Shown("k0", *FULL))
    s.edit(live.Target("k1", *FULL))
    (start,) = s.poll()
    (cancel,) = s.cancel_running()
    assert cancel.run == start.run
    assert s.finished(start.run, live.OK, 0.3) is False
    assert s.shown.key == "k0"


def test_one_bake_at_a_time_the_next_waits_for_the_cancelled_one():
    d = Driver(full_s=1.0)
    d.edit("k1")
    d.run(0.5)
    d.edit("k2")
    assert d.job is not None and d.job[2]         # cancelled, not yet ended
    assert d.s.poll() == []                       # nothing starts beside it
    d.run(1.0)
    assert d.kinds()[-2:][0][1] == "k2"


def test_next_delay_follows_the_debounce():
    d = Driver()
    assert d.s.next_delay() is None               # nothing wanted
    d.edit("k1")
    assert d.s.next_delay() == pytest.approx(0.1)
    d.run(0.04)
    assert d.s.next_delay() == pytest.approx(0.06)
    d.edit("k2")
    assert d.s.next_delay() == pytest.approx(0.1)
    assert d.s.status().waiting
    d.run(0.12)
    assert d.s.next_delay() == 0.0                # a bake runs: poll for its end


def test_observe_external_change():
    d = Driver()
    d.edit("k1")
    d.s.observe(live.Shown("k1", *FULL))          # e.g. Bake & Assign ran meanwhile
    d.run(1.0)
    assert d.started == []
    assert d.s.status().state == live.CURRENT


@pytest.mark.parametrize("target, shown, state", [
    (live.Target("a", 64, 32), None, live.NONE),
    (live.Target("a", 64, 32), live.Shown("a", 64, 32), live.CURRENT),
    (live.Target("a", 64, 32), live.Shown("a", 32, 16, preview=True), live.PREVIEW_SHOWN),
    (live.Target("a", 64, 32), live.Shown("a", 128, 64), live.STALE),
    (live.Target("a", 64, 32), live.Shown("b", 64, 32), live.STALE),
    (None, live.Shown("a", 64, 32), live.STALE),
    (live.Target("a", 64, 32), live.Shown(live.UNMANAGED, 64, 32), live.STALE),
])
def test_sky_state(target, shown, state):
    assert live.sky_state(target, shown) == state


def test_readout_texts():
    shown = live.Shown("a", 1024, 512)
    st = live.Status(live.CURRENT, shown, None, False, live.LastBake("full", 1024, 512, 0.214),
                     None)
    lines = live.readout(st, live=True)
    assert lines[0] == ("CHECKMARK", "Sky current, 1024\u00d7512")
    assert lines[-1] == ("SORTTIME", "Last bake: full 1024\u00d7512 in 0.21 s")
    st = live.Status(live.CURRENT, shown, None, False,
                     live.LastBake("full", 1024, 512, 0.214, live.tables_text("atlas")), None)
    assert live.readout(st, live=True)[-1] == (
        "SORTTIME", "Last bake: full 1024\u00d7512 in 0.21 s, turbidity atlas")
    assert live.tables_text("computed") == "tables computed" and live.tables_text(None) == ""
    run = live.Run(3, live.Target("b", 1024, 512), live.FULL, 1024, 512, 0.0, progress=0.4,
                   message="computing the sky")
    st = live.Status(live.PREVIEW_SHOWN, live.Shown("b", 512, 256, True), run, False, None, None)
    assert live.readout(st, live=True)[0] == ("IMAGE_DATA",
                                              "Preview 512\u00d7256 shown; full size next")
    assert live.progress_text(run) == "Baking full 1024\u00d7512: computing the sky"
    st = live.Status(live.STALE, shown, None, True, None, None)
    assert live.readout(st, live=True)[0][1] == "Sky out of date: waiting for the edits to settle"
    st = live.Status(live.STALE, shown, None, False, None, None)
    assert "turn Live on" in live.readout(st, live=False)[0][1]
    st = live.Status(live.STALE, shown, None, False, None, "day 31 is out of range")
    assert ("ERROR", "day 31 is out of range") in live.readout(st, live=True)
    st = live.Status(live.NONE, None, None, False, None, None)
    assert "Bake & Assign" in live.readout(st, live=True)[0][1]


def test_no_bpy_needed():
    assert "bpy" not in sys.modules or live.__name__ in sys.modules   # importable without it
    with open(live.__file__) as fh:
        assert "import bpy" not in fh.read()


def test_bad_scheduler_options():
    with pytest.raises(ValueError, match="debounce_s = -1"):
        live.Scheduler(debounce_s=-1)


# ---------------------------------------------------------------------------
# Calls handed to the main thread
# ---------------------------------------------------------------------------

def test_main_thread_calls_return_values_and_errors():
    calls = live.MainThreadCalls()
    main = threading.get_ident()
    out = {}

    def render_thread():
        out["value"] = calls.call(lambda: threading.get_ident(), timeout_s=5.0)
        try:
            calls.call(lambda: 1 / 0, timeout_s=5.0)
        except ZeroDivisionError as ex:
            out["error"] = ex

    t = threading.Thread(target=render_thread)
    t.start()
    deadline = time.monotonic() + 5.0
    while t.is_alive() and time.monotonic() < deadline:
        calls.drain()                             # the main thread's timer
        time.sleep(0.001)
    t.join(1.0)
    assert out["value"] == main                   # it ran on the draining thread
    assert isinstance(out["error"], ZeroDivisionError)
    assert calls.pending() == 0


def test_main_thread_call_times_out_and_is_never_run_late():
    calls = live.MainThreadCalls()
    ran = []
    woken = []
    with pytest.raises(TimeoutError, match=r"0\.05 s"):
        calls.call(lambda: ran.append(1), timeout_s=0.05, queued=lambda: woken.append(1))
    assert woken == [1]
    assert calls.drain() == 0 and ran == []


# ---------------------------------------------------------------------------
# Files live mode wrote
# ---------------------------------------------------------------------------

def test_files_to_prune_keeps_the_newest_and_those_in_use():
    written = [f"/s/{i}.exr" for i in range(6)]
    assert live.files_to_prune(written, keep=2, in_use={"/s/1.exr"}) == \
        ["/s/0.exr", "/s/2.exr", "/s/3.exr"]
    assert live.files_to_prune(written, keep=10, in_use=set()) == []
    with pytest.raises(ValueError, match="keep = -1"):
        live.files_to_prune(written, keep=-1, in_use=set())


# ---------------------------------------------------------------------------
# Sky files: locked readouts, what pruning and Clean Up remove
# ---------------------------------------------------------------------------

def test_readout_of_a_locked_sky_says_whether_the_settings_differ():
    same = live.Status(live.CURRENT, live.Shown("a", 64, 32), None, False, None, None)
    other = live.Status(live.STALE, live.Shown("a", 64, 32), None, False, None, None)
    gone = live.Status(live.STALE, live.Shown(live.MISSING, 64, 32), None, False, None, None)
    s_line, o_line, g_line = (live.readout(st, live=True, locked=True)[0]
                              for st in (same, other, gone))
    assert s_line[0] == o_line[0] == "LOCKED" and "differ" not in s_line[1]
    assert "differ" in o_line[1] and "Live" not in o_line[1]     # Live bakes nothing
    assert g_line[0] == "ERROR" and "missing" in g_line[1]
    # Unlocked, the same stale sky is one Live will bake.
    assert live.readout(other, live=True)[0][1] == "Sky out of date: Live will bake it"


def _bake(name, t, owner="../a.blend", why="live", session="me"):
    return live.Bake(name, 100, 1, float(t), owner, why, session)


def test_bakes_to_prune_keeps_undo_files_in_use_renders_and_other_files():
    bakes = [_bake(f"{i}.exr", i) for i in range(5)]
    bakes += [_bake("render.exr", 0, why="render"), _bake("b.exr", 0, owner="../b.blend"),
              _bake("old.exr", 0, session="earlier"), _bake("new.exr", 50, session="earlier")]
    names = [b.name for b in live.bakes_to_prune(bakes, in_use={"1.exr"}, owner="../a.blend",
                                                 session="me", keep=2)]
    # This session's unused 0, 2, 3, 4: all but the newest two; 1 is in use.
    assert sorted(names) == ["0.exr", "2.exr"]
    names = [b.name for b in live.bakes_to_prune(bakes, in_use=set(), owner="../a.blend",
                                                 session="me", keep=0, saved_s=10.0)]
    # On load: earlier sessions' bakes written before the save go, a later one stays.
    assert sorted(names) == ["0.exr", "1.exr", "2.exr", "3.exr", "4.exr", "old.exr"]
    with pytest.raises(ValueError, match="keep = -1"):
        live.bakes_to_prune(bakes, in_use=set(), owner="x", session="me", keep=-1)


def test_unused_bakes_are_every_unused_bake_of_the_file():
    bakes = [_bake("a.exr", 1), _bake("r.exr", 2, why="render"),
             _bake("e.exr", 3, session="earlier"), _bake("b.exr", 4, owner="../b.blend")]
    assert [b.name for b in live.unused_bakes(bakes, in_use={"a.exr"}, owner="../a.blend")] == \
        ["r.exr", "e.exr"]
