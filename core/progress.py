"""Progress reporting for long commands: a bar on a terminal, stage lines in logs."""
from __future__ import annotations

import sys
import time
from typing import TextIO

__all__ = ["Progress", "CountProgress", "format_duration"]


class Progress:
    """A text progress bar on stderr, shown only once a task has run > 1 s.

    On a terminal it redraws one line; otherwise it prints a line per stage.
    """

    def __init__(self, enabled: bool = True, stream: TextIO | None = None, delay_s: float = 1.0,
                 width: int = 30) -> None:
        self.enabled = enabled
        self.stream = stream or sys.stderr
        self.t0 = time.monotonic()
        self.delay = delay_s
        self.width = width
        self.shown = False
        self.last_stage: str | None = None
        self.last_text: str | None = None
        self.last_t = 0.0
        self.tty = hasattr(self.stream, "isatty") and self.stream.isatty()

    def __call__(self, fraction: float, stage: str = "") -> None:
        if not self.enabled or time.monotonic() - self.t0 < self.delay:
            return
        f = min(max(float(fraction), 0.0), 1.0)
        if self.tty:
            n = int(round(f * self.width))
            bar = "#" * n + "-" * (self.width - n)
            self.stream.write(f"\r[{bar}] {f * 100:5.1f}% {stage[:40]:<40}")
            self.stream.flush()
            self.shown = True
        else:
            # Logs: a line when the stage changes, at most one per 2 s within a stage.
            head = stage.split(" ")[0] if stage else ""
            now = time.monotonic()
            if head != self.last_stage or (stage != self.last_text and now - self.last_t >= 2.0):
                self.stream.write(f"[{f * 100:5.1f}%] {stage}\n")
                self.stream.flush()
                self.last_stage, self.last_text, self.last_t = head, stage, now

    def close(self) -> None:
        if self.shown and self.tty:
            self.stream.write("\n")
            self.stream.flush()
        self.shown = False


def format_duration(seconds: float) -> str:
    """``seconds`` as H:MM:SS (or M:SS under an hour)."""
    s = int(round(max(float(seconds), 0.0)))
    h, rem = divmod(s, 3600)
    m, s = divmod(rem, 60)
    return f"{h}:{m:02d}:{s:02d}" if h else f"{m}:{s:02d}"


class CountProgress:
    """Progress of many tasks: a bar with counts, rate and ETA on stderr.

    ``done``, ``skipped`` (found already done) and ``failed`` add up to the
    tasks finished of ``total``. The rate counts tasks run in this session
    (done + failed) per second since the first call; the ETA divides the
    tasks left by it. On a terminal the line is redrawn (at most 10 times a
    second); otherwise a line is printed every ``log_every_s`` seconds.
    """

    def __init__(self, total: int, enabled: bool = True, stream: TextIO | None = None,
                 width: int = 30, noun: str = "bakes", log_every_s: float = 10.0) -> None:
        self.total = int(total)
        self.enabled = enabled
        self.stream = stream or sys.stderr
        self.width = width
        self.noun = noun
        self.log_every_s = log_every_s
        self.done = self.skipped = self.failed = 0
        self.t0 = time.monotonic()
        self._last = -1e9
        self.shown = False
        self.tty = hasattr(self.stream, "isatty") and self.stream.isatty()

    @property
    def finished(self) -> int:
        return self.done + self.skipped + self.failed

    def rate(self, now: float | None = None) -> float:
        """Tasks run (done + failed) per second so far."""
        dt = (time.monotonic() if now is None else now) - self.t0
        return (self.done + self.failed) / dt if dt > 0 else 0.0

    def eta_s(self, now: float | None = None) -> float | None:
        """Seconds left at the current rate (None before the first task ran)."""
        r = self.rate(now)
        return (self.total - self.finished) / r if r > 0 else None

    def line(self, now: float | None = None) -> str:
        f = self.finished / self.total if self.total else 1.0
        n = int(round(f * self.width))
        eta = self.eta_s(now)
        parts = [f"[{'#' * n}{'-' * (self.width - n)}] {self.finished}/{self.total} {self.noun}",
                 f"{self.done} done"]
        if self.skipped:
            parts.append(f"{self.skipped} skipped")
        if self.failed:
            parts.append(f"{self.failed} failed")
        parts.append(f"{self.rate(now):.2f}/s")
        parts.append("ETA " + (format_duration(eta) if eta is not None else "?"))
        return ", ".join(parts)

    def update(self, done: int = 0, skipped: int = 0, failed: int = 0) -> None:
        self.done += done
        self.skipped += skipped
        self.failed += failed
        self.draw()

    def draw(self, force: bool = False) -> None:
        if not self.enabled:
            return
        now = time.monotonic()
        if self.tty:
            if force or now - self._last >= 0.1 or self.finished == self.total:
                self.stream.write("\r" + self.line(now) + "\x1b[K")
                self.stream.flush()
                self.shown, self._last = True, now
        elif force or now - self._last >= self.log_every_s:
            self.stream.write(self.line(now) + "\n")
            self.stream.flush()
            self._last = now

    def close(self) -> None:
        if self.enabled and self.tty and self.shown:
            self.draw(force=True)
            self.stream.write("\n")
            self.stream.flush()
        self.shown = False
