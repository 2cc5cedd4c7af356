"""Tables for a camera above the ground hold every altitude: one precompute
serves any camera height (``Bruneton08._altitudes``), and the sky they give
is the sky of the camera's own slice."""
from __future__ import annotations

import numpy as np
import pytest

from skybake.core import models
from skybake.core.medium import presets
from skybake.core.pipeline.plan import plan
from skybake.core.pipeline.request import BakeRequest

SMALL = dict(n_r=8, n_mu=32, n_mu_s=8, n_nu=4, ray_samples=12, max_orders=3)
SMALL_MS = dict(SMALL, n_r=8, n_mu=16, n_mu_s=8, density_theta=8, density_phi=6)
WL = [440.0, 550.0, 680.0]


def _model(**kw):
    return models.get("bruneton08", presets.load("earth"), settings=SMALL,
                      multiple_settings=SMALL_MS, altitude_slice=True, use_cache=False, **kw)


def _dirs(n=3000, seed=4):
    v = np.random.default_rng(seed).normal(size=(n, 3))
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def test_one_table_set_serves_every_altitude_above_the_ground():
    m = _model()
    assert m.table_altitudes(0.0) == [0.0]               # the ground keeps its slice
    assert m.table_altitudes(1500.0) is None
    k = m.cache_key(WL, 1500.0)
    assert k == m.cache_key(WL, 9000.0) == m.cache_key(WL, 1e6) != m.cache_key(WL, 0.0)
    s = np.array([0.0, np.cos(np.radians(25.0)), np.sin(np.radians(25.0))])
    v = _dirs()
    m.radiance(v, s, 1500.0, WL)
    assert m.last_cache_hit is None and m.timings["precompute_s"] > 0
    L9 = m.radiance(v, s, 9000.0, WL)
    assert m.last_cache_hit == "memory"                  # no second precompute
    # and what it gives there is what a model built for 9 km alone gives
    fresh = _model()
    np.testing.assert_allclose(L9, fresh.radiance(v, s, 9000.0, WL), rtol=1e-6, atol=0)


def test_a_camera_without_its_exact_slice_keeps_the_sliced_tables():
    """Without ``exact_camera_slice`` the render reads the single-scattering
    table itself, whose 4-D form for every altitude is the expensive part."""
    m = _model(exact_camera_slice=False)
    assert m.table_altitudes(1500.0) == [1500.0]


@pytest.mark.parametrize("alt", [800.0, 6000.0])
def test_every_altitude_tables_give_the_sky_of_the_cameras_own_slice(alt):
    """The same sky as tables computed at the camera's altitude only (the
    former rule, forced here): they differ only in the geometric tail's ratio,
    taken over every r node instead of the camera's, so within 1 % where the
    sky is bright."""
    m = _model()
    tab = m.tables(WL, alt)
    assert tab.r_values is None                          # every altitude
    own = _model()
    own._altitudes = lambda a: [float(a)]                # type: ignore[method-assign]
    assert own.tables(WL, alt).r_values is not None
    v = _dirs()
    for el in (40.0, 8.0, 1.0, -3.0):
        s = np.array([0.0, np.cos(np.radians(el)), np.sin(np.radians(el))])
        a, b = m.radiance(v, s, alt, WL), own.radiance(v, s, alt, WL)
        bright = b > 0.05 * b.max(axis=0)
        rel = np.abs(a - b)[bright] / b[bright]
        assert rel.max() < 0.01, (el, rel.max())
        assert np.abs(a - b).max() > 0                   # two table sets, not one


def test_the_dry_run_says_which_altitudes_the_tables_hold():
    base = dict(preset="earth", sun_elevation_deg=30.0, sun_azimuth_deg=180.0,
                width=64, use_cache=False, model_options={"atlas": False})
    ground = str(plan(BakeRequest(**base)))
    up = str(plan(BakeRequest(**base, altitude_m=3000.0)))
    assert "tables at 0 m only (altitude slice)" in ground
    assert "tables at every altitude" in up
