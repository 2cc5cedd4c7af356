"""The reference solver's solar disc: the sun's transmittance averaged over the disc.

The yardstick is ``tests/helpers/twilight_exact.py`` (the disc as 8 point suns,
each ray cut at the planet's shadow; no table), as for bruneton08 in
``tests/core/models/bruneton08/test_twilight_single.py``.
"""
from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
import twilight_exact as tw

from skybake.core import models
from skybake.core.models import reference
from skybake.core.models.bruneton08 import TableSettings
from skybake.core.models.bruneton08.transmittance import (
    DiscTransmittance,
    OpticalDepthTable,
    SunPaths,
    disc_visible_fraction,
)
from skybake.evaluation.montecarlo_diagnosis import atmosphere

SMALL = dict(n_r=8, n_mu=32, n_mu_s=16, n_nu=8, max_orders=1)


def _single(atm):
    return models.get("reference", atm, multiple_settings=SMALL, use_cache=False)


@pytest.mark.parametrize("name, alt", [("earth", 0.0), ("earth", 1000.0)])
def test_reference_single_scattering_matches_the_exact_integral_in_twilight(name, alt,
                                                                            monkeypatch):
    """Within 0.2 % RMS of the exact integral from sun 0 to -8 deg (over the views at
    least 1 % as bright as the brightest); with the disc centre's transmittance
    instead (the regime switched off) at least 1 % RMS at some elevation: what
    the disc's mean adds is far above the test's tolerance."""
    atm = atmosphere(name)
    dirs = tw.views(tw.SKY, tw.AZ)
    ref = _single(atm)
    els = (0.0, -2.0, -4.0, -8.0)
    exact = [tw.exact(atm, dirs, tw.sun(e), alt) for e in els]
    disc = [tw.errors(ref.radiance(dirs, tw.sun(e), alt, tw.WL, ground=False), x)[0]
            for e, x in zip(els, exact, strict=True)]
    monkeypatch.setattr(reference, "DISC_MEAN_BELOW_RAD", -1.0)     # no point is "low"
    centre = [tw.errors(ref.radiance(dirs, tw.sun(e), alt, tw.WL, ground=False), x)[0]
              for e, x in zip(els, exact, strict=True)]
    assert max(disc) < 0.002, disc
    assert max(centre) > 0.01, centre


def test_disc_mean_transmittance_closed_forms():
    """With no extinction the mean is the disc's visible share; it is 0 where the
    disc has set, equals the centre's transmittance where the sun is high, and
    meets it at the regime's edge (no step where the solver changes method)."""
    atm = atmosphere("earth")
    bottom, a = atm.bottom_radius_m, atm.sun_angular_radius_rad
    r = bottom + np.full(7, 5000.0)
    th_h = np.pi - np.arcsin(bottom / r)
    u = np.array([-3.0, -1.0, -0.5, 0.0, 0.5, 0.99, 1.0]) * a
    mu_s = np.cos(th_h + u)
    zero = np.zeros((len(atm.constituents), 1))
    T0 = reference.disc_mean_transmittance(atm, r, mu_s, zero)
    np.testing.assert_allclose(T0[:, 0], disc_visible_fraction(u, a), atol=1e-9)
    assert T0[-1, 0] == pytest.approx(0.0, abs=1e-9) and T0[0, 0] == pytest.approx(1.0)
    ext = atm.coefficients(tw.WL).extinction
    # at the edge of the low regime, the disc's mean and its centre agree within 1e-3
    edge = np.cos(th_h[:1] - reference.DISC_MEAN_BELOW_RAD)
    low, dark = reference.disc_regimes(r[:1], edge + 1e-9, bottom, a)
    assert not low.any() and not dark.any()
    mean = reference.disc_mean_transmittance(atm, r[:1], edge, ext)
    from skybake.core.geometry import distance_to_top
    from skybake.core.medium.transmittance import column_along
    col = column_along(atm, r[:1], edge, distance_to_top(r[:1], edge, atm.top_radius_m), n=8,
                       segments=2)
    centre = np.exp(-np.einsum("cm,cw->mw", col, ext))
    np.testing.assert_allclose(mean, centre, rtol=1e-3)
    # a lower sun: the mean over the disc exceeds its centre (exp(-tau) is convex)
    mid = np.cos(th_h[:1] - 0.3 * a)
    col = column_along(atm, r[:1], mid, distance_to_top(r[:1], mid, atm.top_radius_m), n=8,
                       segments=2)
    c_mid = np.exp(-np.einsum("cm,cw->mw", col, ext))
    m_mid = reference.disc_mean_transmittance(atm, r[:1], mid, ext)
    assert np.all(m_mid > c_mid * disc_visible_fraction(np.array([-0.3 * a]), a))
    # the solver's cheaper form (differences from the centre on a coarser rule) where
    # all of the disc is up, and the full form where part of it has set
    rr = bottom + np.array([0.0, 2000.0, 30000.0, 2000.0])
    th = np.pi - np.arcsin(bottom / rr) + np.array([-np.radians(8.0), -np.radians(0.5),
                                                    -1.5 * a, 0.4 * a])
    ms = np.cos(th)
    col = column_along(atm, rr, ms, distance_to_top(rr, ms, atm.top_radius_m), n=8, segments=2)
    c = np.exp(-np.einsum("cm,cw->mw", col, ext))
    full = reference.disc_mean_transmittance(atm, rr, ms, ext)
    fast = reference.disc_mean_transmittance(atm, rr, ms, ext, centre=c)
    np.testing.assert_allclose(fast, full, rtol=1e-4, atol=1e-12)
    assert np.any(np.abs(full[:3] / c[:3] - 1) > 1e-3)   # the disc's mean is not the centre's


def test_tables_disc_mode_reads_the_disc_mean():
    """``SunPaths`` with a ``DiscTransmittance`` (the tables' ``sun_disc="mean"``)
    against the reference's table-free mean at points whose sun sets: two
    implementations, one from the optical-depth table, one by quadrature of
    the density profiles, within the table's own 1 %."""
    atm = atmosphere("earth")
    wl = np.array(tw.WL)
    co = atm.coefficients(wl)
    depth = OpticalDepthTable(atm, co.extinction, 64, 256)
    a = atm.sun_angular_radius_rad
    r = atm.bottom_radius_m + np.array([[500.0], [8000.0], [30000.0]])
    th_h = np.pi - np.arcsin(atm.bottom_radius_m / r)
    u = np.array([[-2.0, -0.7, 0.0, 0.6]]) * a - np.array([[np.radians(3.0), 0, 0, 0]])
    mu_s = np.cos(th_h + u)                                   # (3, 4)
    paths = SunPaths(depth, r, a, DiscTransmittance(depth, a))
    T = paths.transmittance(mu_s)
    rr = np.broadcast_to(r, mu_s.shape).ravel()
    want = reference.disc_mean_transmittance(atm, rr, mu_s.ravel(), co.extinction)
    np.testing.assert_allclose(T.reshape(-1, wl.size), want, rtol=0.01, atol=1e-7)
    # the 2017 form is another number where the disc sets
    plain = SunPaths(depth, r, a).transmittance(mu_s).reshape(-1, wl.size)
    assert np.max(np.abs(plain / np.maximum(want, 1e-30) - 1)[want[:, 0] > 1e-30]) > 0.1


def test_sun_disc_setting_is_checked_and_keyed():
    with pytest.raises(ValueError, match="sun_disc 'disk' is not one of"):
        TableSettings(sun_disc="disk")
    assert "sun_disc" not in TableSettings().key()          # keys before it stay valid
    assert TableSettings(sun_disc="mean").key()["sun_disc"] == "mean"
    assert replace(reference.DEFAULT_OPTIONS["multiple_settings"]).sun_disc == "mean"
