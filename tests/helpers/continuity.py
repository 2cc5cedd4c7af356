"""The time-lapse continuity rule, shared by the night tests and
``benchmarks/night_luminance.py``: a step in log luminance between two frames
may depart from the mean of its neighbouring steps by no more than the larger
of them (the sky's own change there) plus a tolerance."""
from __future__ import annotations

import numpy as np


def continuity_violations(series, tol: float = 0.02) -> list[tuple[int, float, float, float]]:
    """Frames i where the step log L[i+1] - log L[i] departs from the mean of its
    neighbouring steps by more than the larger of them plus ``tol``: a seam or a
    flicker. Each entry: (i, step before, step, step after)."""
    d = np.diff(np.log(np.asarray(series, dtype=np.float64)))
    out = []
    for i in range(1, d.size - 1):
        own = max(abs(d[i - 1]), abs(d[i + 1]))
        if abs(d[i] - 0.5 * (d[i - 1] + d[i + 1])) > own + tol:
            out.append((i, float(d[i - 1]), float(d[i]), float(d[i + 1])))
    return out


def worst_excess(series, tol: float = 0.02) -> tuple[int, float]:
    """(frame, margin) of the step closest to breaking the rule: the largest of
    |d_i - mean of neighbours| - (larger neighbour + tol); > 0 is a violation."""
    d = np.diff(np.log(np.asarray(series, dtype=np.float64)))
    best = (-1, -np.inf)
    for i in range(1, d.size - 1):
        own = max(abs(d[i - 1]), abs(d[i + 1]))
        m = abs(d[i] - 0.5 * (d[i - 1] + d[i + 1])) - own - tol
        if m > best[1]:
            best = (i, float(m))
    return best
