"""Gauss-Legendre nodes and weights on [-1, 1], computed once per order.

``numpy.polynomial.legendre.leggauss`` solves an eigenvalue problem on each
call; the precompute asks for the same few orders thousands of times (every
density operator's polar pieces and horizon-split azimuths).
"""
from __future__ import annotations

import functools

import numpy as np


@functools.lru_cache(maxsize=256)
def gauss_legendre(n: int) -> tuple[np.ndarray, np.ndarray]:
    """(x, w) of the n-point Gauss-Legendre rule on [-1, 1]; read-only arrays."""
    if n < 1:
        raise ValueError(f"Gauss-Legendre order n = {n}: must be at least 1")
    x, w = np.polynomial.legendre.leggauss(n)
    x.setflags(write=False)
    w.setflags(write=False)
    return x, w
