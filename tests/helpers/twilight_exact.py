"""Exact single scattering in twilight, the yardstick of the twilight tests.

``evaluation.montecarlo_single.single_and_ground``: quadrature along each view
ray cut at the density shells and at the planet's shadow, the sun's
transmittance its own quadrature, the solar disc 8 point suns; it reads none
of the engines' tables.
"""
from __future__ import annotations

import numpy as np

from skybake.evaluation.montecarlo_diagnosis import sun_dir, view_dirs
from skybake.evaluation.montecarlo_optics import Medium
from skybake.evaluation.montecarlo_single import disc_quadrature, single_and_ground

WL = (440.0, 550.0, 680.0)
#: view elevations and azimuths from the sun (deg) of the twilight sweeps
SKY = (0.5, 2.0, 4.0, 8.0, 15.0, 30.0, 60.0)
AZ = tuple(np.linspace(0.0, 180.0, 9))


def views(elevations_deg, azimuths_deg) -> np.ndarray:
    """View directions (N, 3), elevation-major, azimuth from the sun's."""
    return view_dirs([90.0 - e for e in elevations_deg], azimuths_deg)


sun = sun_dir


def exact(atm, dirs: np.ndarray, sun_dir: np.ndarray, alt: float) -> np.ndarray:
    """Single scattering (N, W) of the sky, disc sun, from ``alt`` m up."""
    med = Medium.from_atmosphere(atm, WL)
    x0 = np.tile([0.0, 0.0, atm.bottom_radius_m + alt], (dirs.shape[0], 1))
    suns, w = disc_quadrature(sun_dir, atm.sun_angular_radius_rad, 2, 4)
    return single_and_ground(med, x0, dirs, suns, w, nodes=8, ground=False)[0] * med.solar


def errors(L: np.ndarray, ref: np.ndarray) -> tuple[float, int]:
    """(RMS relative error, count) over the values at least 1 % of the brightest."""
    q = ref >= 0.01 * ref.max(axis=0, keepdims=True)
    e = (L - ref)[q] / ref[q]
    return float(np.sqrt(np.mean(e * e))), int(q.sum())
