"""bruneton08's single scattering in twilight against an exact integral.

The yardstick is ``tests/helpers/twilight_exact.py`` (the disc-sun quadrature
of ``evaluation.montecarlo_single``; it reads none of the engine's tables).
Goals (docs/reference.md, "Twilight single scattering"): within 0.5 % RMS to
-6 deg, 2 % to -12 deg, over the views at least 1 % as bright as the brightest.
"""
from __future__ import annotations

import numpy as np
import pytest
from twilight_exact import AZ, SKY, WL
from twilight_exact import errors as _errors
from twilight_exact import exact as _exact
from twilight_exact import sun as _sun
from twilight_exact import views as _views

from skybake.core import models
from skybake.core.models.bruneton08 import camera, render_sliced, transmittance
from skybake.evaluation.montecarlo_diagnosis import atmosphere


def _single_model(atm):
    return models.get("bruneton08", atm, settings=dict(max_orders=1), altitude_slice=True,
                      use_cache=False)


@pytest.mark.parametrize("name, alt, el, goal", [
    ("rayleigh", 0.0, -2.0, 0.005), ("rayleigh", 0.0, -6.0, 0.005),
    ("rayleigh", 0.0, -10.0, 0.02), ("earth", 1000.0, -6.0, 0.005)])
def test_twilight_single_scattering_matches_the_exact_integral(name, alt, el, goal):
    """Within the goal RMS of the exact integral, and at least 3 times closer than
    the tables' (mu, nu) camera slice, which loses the twilight."""
    atm = atmosphere(name)
    dirs = _views(SKY, AZ)
    s = _sun(el)
    ref = _exact(atm, dirs, s, alt)
    m = _single_model(atm)
    rms, n = _errors(m.radiance(dirs, s, alt, WL, ground=False), ref)
    assert n >= 10, n                       # enough views qualify to mean something
    tab = m.tables(WL, alt)
    before = render_sliced(atm, tab, dirs, s, alt, False,
                           single_camera=m.camera_single(tab, alt, s[2]))
    rms_before, _ = _errors(before, ref)
    assert rms < goal, (rms, rms_before)
    assert rms < rms_before / 3.0, (rms, rms_before)


def _sweep(m, dirs, els, alt=0.0):
    return np.stack([m.radiance(dirs, _sun(e), alt, WL, ground=False) for e in els])


@pytest.mark.parametrize("lo, hi, step", [(-1.0, 1.0, 0.1), (3.0, 9.0, 0.25)])
def test_single_scattering_is_continuous_in_sun_elevation(lo, hi, step):
    """A sweep of the sun across the horizon (and across the band where the exact
    single scattering hands over to the tables' slice) changes the sky as the
    exact integral does from one step to the next: the engine's error moves by
    less than 0.3 % RMS per step over the views, so no step stands out from the
    sky's own change (up to 60 % per 0.1 deg here). One view moves more: the
    anti-solar sky 1 deg up as the Earth's shadow rises over it (sun -1 to
    -0.7 deg), where the engine is 24, -6, -3 % off; the bound of 5 % there
    records it (docs/reference.md)."""
    atm = atmosphere("rayleigh")
    m = _single_model(atm)
    dirs = _views((1.0, 5.0, 20.0, 50.0), (0.0, 60.0, 120.0, 180.0))
    els = np.arange(lo, hi + 1e-9, step)
    L = np.stack([m.radiance(dirs, _sun(e), 0.0, WL, ground=False) for e in els])
    R = np.stack([_exact(atm, dirs, _sun(e), 0.0) for e in els])
    assert np.all(np.isfinite(L)) and np.all(L > 0)
    q = R >= 0.01 * R.max(axis=1, keepdims=True)
    q = q[1:] & q[:-1]
    err = np.log(L / R)
    jump = np.abs(np.diff(err, axis=0))[q]
    sky = np.abs(np.diff(np.log(R), axis=0))[q]
    assert np.sqrt(np.mean(jump ** 2)) < 0.003, float(np.sqrt(np.mean(jump ** 2)))
    assert np.max(jump) < 0.05, float(np.max(jump))
    assert np.max(sky) > 10 * np.sqrt(np.mean(jump ** 2))   # the sky's own change is larger


def test_disc_transmittance_is_the_mean_over_the_disc():
    """DiscTransmittance against a direct mean over the disc's points of the
    optical-depth table's transmittance (the planet's shadow cut per point)."""
    atm = atmosphere("rayleigh")
    m = _single_model(atm)
    tab = m.tables(WL, 0.0)
    a = atm.sun_angular_radius_rad
    disc = transmittance.DiscTransmittance(tab.depth, a)
    r = atm.bottom_radius_m + np.array([2e3, 2e3, 2e3, 15e3, 15e3, 15e3])
    th_h = np.pi - np.arcsin(atm.bottom_radius_m / r)
    # the disc's centre 1 deg above, on, and half a radius below each horizon
    theta = th_h + np.array([-np.radians(1.0), 0.0, 0.5 * a] * 2)
    T = disc.transmittance(disc.rows(r), np.cos(theta))
    # 2-D mean over a fine polar grid of the disc
    rr, pp = np.meshgrid((np.arange(200) + 0.5) / 200 * a, np.arange(512) * 2 * np.pi / 512,
                         indexing="ij")
    dz = (rr * np.cos(pp)).ravel()
    w = rr.ravel() / rr.sum()
    for k in range(r.size):
        z = theta[k] + dz
        vis = z < th_h[k]
        Tk = np.exp(-tab.depth.lookup(np.full(z.shape, r[k]), np.cos(z))) * vis[:, None]
        want = (w[:, None] * Tk).sum(axis=0)
        np.testing.assert_allclose(T[k], want, rtol=0.02, atol=1e-6)
    assert np.all(T[2] < T[1]) and np.all(T[1] < T[0])     # setting: less and less of it


def test_visible_fraction_of_the_disc():
    a = 0.01
    f = transmittance.disc_visible_fraction(np.array([-2 * a, -a, 0.0, a, 2 * a]), a)
    np.testing.assert_allclose(f, [1.0, 1.0, 0.5, 0.0, 0.0], atol=1e-12)
    # the area of a circular segment, by counting points of a fine grid
    g = np.linspace(-a, a, 801)
    X, Y = np.meshgrid(g, g)
    inside = X ** 2 + Y ** 2 <= a * a
    for u in (-0.6 * a, 0.3 * a):
        want = np.sum(inside & (Y < -u)) / np.sum(inside)
        assert abs(transmittance.disc_visible_fraction(np.array([u]), a)[0] - want) < 0.01


def test_an_elevated_camera_keeps_the_rows_between_its_horizon_and_the_level():
    """From 10 km the horizon lies 3.2 deg down, and the sky between it and the
    level changes fastest; with more distinct rows than are integrated (here a
    report-like set of 650 zenith cosines) those rows are still integrated, not
    interpolated (they were 4 % low at -1 deg, sun 3 deg up)."""
    from skybake.evaluation.scenes import direction_set
    atm = atmosphere("earth")
    alt = 10000.0
    dirs = direction_set()
    assert np.unique(dirs[:, 2]).size > camera.MAX_ROWS
    el = np.degrees(np.arcsin(dirs[:, 2]))
    s = _sun(3.0)
    m = _single_model(atm)
    L = m.radiance(dirs, s, alt, WL, ground=False)
    band = (el > -3.0) & (el < 6.0)
    ref = _exact(atm, dirs[band], s, alt)
    rms, n = _errors(L[band], ref)
    assert n >= 100 and rms < 0.005, (rms, n)
