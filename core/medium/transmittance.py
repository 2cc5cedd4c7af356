"""Optical depth and transmittance along straight rays, by direct quadrature.

Seed paper eq. 1: att(s, lambda) = exp(-integral of extinction along s).
Used by the analytic parts of every model and by the reference solver; the
precomputed models use their own tables and are tested against this.

"Seed paper": [Lopes] in docs/references.md, the survey whose models
Skybake implements; its equations are cited as "seed eq. N".
"""
from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from ..geometry import distance_to_top, intersects_ground, point_along
from .quadrature import gauss_legendre

if TYPE_CHECKING:
    from .atmosphere import Atmosphere, Coefficients

def _kink_altitudes(atm):
    ks: set[float] = set()
    for c in atm.constituents:
        ks.update(float(b) for b in c.density.breaks_m if 0.0 < b < atm.thickness_m)
    return sorted(ks)


def column_along(atm: Atmosphere, r: np.ndarray | float, mu: np.ndarray | float,
                 d: np.ndarray | float, n: int = 24, segments: int = 3) -> np.ndarray:
    """Density columns (C, ...) in m: integral of each relative density over [0, d].

    The ray is cut at its perigee (lowest point) and where it crosses the
    altitude of any kink of a density profile (tent corners, layer tops);
    each piece gets ``segments`` sub-pieces graded towards its lower end and
    ``n``-point Gauss-Legendre on each -- accurate to ~1e-7 for grazing rays
    through an exponential atmosphere and exact for piecewise-linear layers.
    """
    r = np.asarray(r, dtype=np.float64)
    mu = np.asarray(mu, dtype=np.float64)
    d = np.asarray(d, dtype=np.float64)
    shape = np.broadcast(r, mu, d).shape
    r, mu, d = (np.broadcast_to(a, shape).ravel() for a in (r, mu, d))
    x, w = gauss_legendre(n)
    C = len(atm.constituents)
    out = np.zeros((C, r.size))
    d_peri = np.clip(-r * mu, 0.0, d)
    cuts = [np.zeros_like(d), d_peri, d]
    rmu = r * mu
    for hk in _kink_altitudes(atm):
        Rk = atm.bottom_radius_m + hk
        disc = rmu * rmu - (r - Rk) * (r + Rk)
        sq = np.sqrt(np.maximum(disc, 0.0))
        for root in (-rmu - sq, -rmu + sq):
            cuts.append(np.where(disc > 0, np.clip(root, 0.0, d), 0.0))
    edges = np.sort(np.stack(cuts, axis=1), axis=1)          # (M, K)
    g = (np.arange(segments + 1) / segments) ** 2
    for j in range(edges.shape[1] - 1):
        a_, b_ = edges[:, j], edges[:, j + 1]
        span = b_ - a_
        if not np.any(span > 0):
            continue
        # grade towards the end nearer the perigee (the denser end)
        towards_end = b_ <= d_peri
        for k in range(segments):
            t0, t1 = g[k], g[k + 1]
            lo = np.where(towards_end, b_ - span * t1, a_ + span * t0)
            hi = np.where(towards_end, b_ - span * t0, a_ + span * t1)
            hm, hr = 0.5 * (hi + lo), 0.5 * (hi - lo)
            s_ = hm[:, None] + hr[:, None] * x[None, :]
            ri, _ = point_along(r[:, None], mu[:, None], s_)
            rho = atm.densities(ri - atm.bottom_radius_m)
            out += hr[None, :] * np.einsum("cmn,n->cm", rho, w)
    return out.reshape((C,) + shape)


def optical_depth(atm: Atmosphere, r: np.ndarray | float, mu: np.ndarray | float,
                  d: np.ndarray | float, wavelengths_nm: npt.ArrayLike, n: int = 48,
                  coefficients: Coefficients | None = None) -> np.ndarray:
    """Extinction optical depth (..., W) along the ray (r, mu) over [0, d]."""
    co = coefficients or atm.coefficients(wavelengths_nm)
    col = column_along(atm, r, mu, d, n=n)
    return np.moveaxis(np.tensordot(co.extinction.T, col, axes=(1, 0)), 0, -1)


def transmittance_to_top(atm: Atmosphere, r: np.ndarray | float, mu: np.ndarray | float,
                         wavelengths_nm: npt.ArrayLike, n: int = 48) -> np.ndarray:
    """Transmittance (..., W) from (r, mu) to the top of the atmosphere; 0 into the ground."""
    r = np.asarray(r, dtype=np.float64)
    mu = np.asarray(mu, dtype=np.float64)
    d = distance_to_top(r, mu, atm.top_radius_m)
    tau = optical_depth(atm, r, mu, d, wavelengths_nm, n=n)
    hit = intersects_ground(r, mu, atm.bottom_radius_m)
    return np.where(hit[..., None], 0.0, np.exp(-tau))
