"""The time-lapse continuity rule, shared by the night tests and
``benchmarks/night_luminance.py``: a step in log luminance between two frames
may depart from the mean of its neighbouring steps by no more than the larger
of them (the sky's own change there) plus a tolerance."""
from __future__ import annotations

import numpy as np


def _steps(series) -> tuple[np.ndarray, np.ndarray]:
    """Per inner step i (frames 1 .. n-3): the steps (before, this, after) of
    log L, (3, n-3), and how far this one departs beyond the larger neighbour."""
    d = np.diff(np.log(np.asarray(series, dtype=np.float64)))
    before, step, after = d[:-2], d[1:-1], d[2:]
    excess = np.abs(step - 0.5 * (before + after)) - np.maximum(np.abs(before), np.abs(after))
    return np.stack([before, step, after]), excess


def continuity_violations(series, tol: float = 0.02) -> list[tuple[int, float, float, float]]:
    """Frames i where the step log L[i+1] - log L[i] departs from the mean of its
    neighbouring steps by more than the larger of them plus ``tol``: a seam or a
    flicker. Each entry: (i, step before, step, step after)."""
    d, excess = _steps(series)
    return [(int(k) + 1, float(d[0, k]), float(d[1, k]), float(d[2, k]))
            for k in np.flatnonzero(excess > tol)]


def worst_excess(series, tol: float = 0.02) -> tuple[int, float]:
    """(frame, margin) of the step closest to breaking the rule: the largest of
    |d_i - mean of neighbours| - (larger neighbour + tol); > 0 is a violation."""
    _, excess = _steps(series)
    if excess.size == 0:
        return -1, float("-inf")
    k = int(np.argmax(excess))
    return k + 1, float(excess[k] - tol)
