"""What the Bruneton 08 model keeps in the disk cache (tables_to_arrays /
tables_from_arrays): the size of a default bake's entry, bakes from the entry
equal to bakes from the tables in memory, entries that do not fit refused."""

from __future__ import annotations

import numpy as np
import pytest

from skybake.core import models
from skybake.core.cache import store as cache
from skybake.core.medium import presets
from skybake.core.models.bruneton08 import render_sliced
from skybake.core.models.bruneton08.tables import (
    CACHE_FORMAT,
    tables_from_arrays,
    tables_to_arrays,
)
from skybake.core.pipeline import bake as bk

TINY = dict(n_r=8, n_mu=32, n_mu_s=8, n_nu=4, transmittance_r=32, transmittance_mu=64,
            ray_samples=12, density_theta=8, density_phi=6, max_orders=3)
TINY_MS = dict(TINY, n_r=6, n_mu=16, n_mu_s=6)
WL = [440.0, 500.0, 550.0, 610.0, 680.0]


@pytest.fixture(autouse=True)
def _default_cap(monkeypatch):
    monkeypatch.delenv(cache.ENV_MAX, raising=False)


def _tiny_model(atm, **kw):
    return models.get("bruneton08", atm, settings=TINY, multiple_settings=TINY_MS,
                      use_cache=False, **kw)


@pytest.mark.parametrize("altitude_slice, altitude_m", [(False, 0.0), (True, 0.0),
                                                         (True, 2500.0), (True, 1e6)])
def test_stored_tables_give_the_same_sky(altitude_slice, altitude_m):
    atm = presets.load("earth")
    m = _tiny_model(atm, altitude_slice=altitude_slice)
    t = m.tables(WL, altitude_m)
    a = tables_to_arrays(t)
    back = tables_from_arrays(a, atm, WL, m.settings, m.multiple_settings)
    assert back is not None
    # a full single table is not stored until read (``Tables.single_pending``):
    # then computed again from the stored optical depths; a slice only for a
    # camera on the ground (above it the tables hold every altitude)
    sliced = altitude_slice and altitude_m == 0.0
    assert ("single" in a) == sliced
    np.testing.assert_allclose(back.single, t.single, rtol=1e-6, atol=0)
    assert back.single.dtype == np.float32
    if sliced:
        # orders >= 2 only at the r nodes next to the camera, NaN at the others
        kept = ~np.isnan(back.multiple).all(axis=(1, 2, 3, 4))
        assert 2 <= kept.sum() <= 3 < len(kept)
        assert a["multiple"].shape[0] == kept.sum()
    else:
        kept = np.ones(t.multiple.shape[0], bool)
    np.testing.assert_array_equal(back.multiple[kept], t.multiple[kept])
    np.testing.assert_allclose(back.irradiance, t.irradiance, rtol=1e-7, atol=0)
    r, mu = np.meshgrid(atm.bottom_radius_m + np.linspace(0, atm.thickness_m, 7),
                        np.linspace(-0.2, 1, 9))
    np.testing.assert_array_equal(back.depth.lookup(r, mu), t.depth.lookup(r, mu))
    # the sky and the ground seen by this camera, from both
    rng = np.random.default_rng(3)
    v = rng.normal(size=(4000, 3))
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    for el in (30.0, 2.0, -5.0):
        s = np.array([0.0, np.cos(np.radians(el)), np.sin(np.radians(el))])
        if altitude_m < atm.thickness_m:
            a_mem = render_sliced(atm, t, v, s, altitude_m)
            a_disk = render_sliced(atm, back, v, s, altitude_m)
        else:
            a_mem = m._radiance(v, s, altitude_m, WL, True)
            m._tables = {m.cache_key(WL, altitude_m): back}
            a_disk = m._radiance(v, s, altitude_m, WL, True)
            m._tables = {m.cache_key(WL, altitude_m): t}
        assert np.isfinite(a_disk).all()
        np.testing.assert_allclose(a_disk, a_mem, rtol=1e-6, atol=1e-9 * a_mem.max())


def test_entries_that_do_not_fit_are_refused():
    atm = presets.load("earth")
    m = _tiny_model(atm, altitude_slice=True)
    a = tables_to_arrays(m.tables(WL, 0.0))
    st, ms = m.settings, m.multiple_settings
    assert tables_from_arrays(a, atm, WL, st, ms) is not None
    from dataclasses import replace
    assert tables_from_arrays(a, atm, WL[:-1], st, ms) is None
    assert tables_from_arrays(a, atm, [w + 1 for w in WL], st, ms) is None
    assert tables_from_arrays(a, atm, WL, replace(st, n_mu=48), ms) is None
    assert tables_from_arrays(a, atm, WL, replace(st, transmittance_r=16), ms) is None
    assert tables_from_arrays(a, atm, WL, st, replace(ms, n_nu=6)) is None
    assert tables_from_arrays(a, atm, WL, st, replace(ms, n_r=4)) is None
    assert tables_from_arrays(a, atm, WL, replace(st, max_orders=1), ms) is None
    assert tables_from_arrays({**a, "format": np.array(CACHE_FORMAT - 1)}, atm, WL, st, ms) is None
    for k in ("single", "irradiance", "multiple", "multiple_r_nodes", "format"):
        assert tables_from_arrays({x: v for x, v in a.items() if x != k}, atm, WL, st, ms) is None


# -- the default bake ------------------------------------------------------------------

@pytest.fixture(scope="module")
def default_bakes(tmp_path_factory):
    """Bakes at default settings (12 wavelengths, tables at the camera's
    altitude), two suns from one table set: first computing the tables, then
    from the disk entry alone. The turbidity atlas is off: it would serve
    these bakes without an entry (tests/core/models/bruneton08/test_atlas.py)."""
    d = tmp_path_factory.mktemp("cache")
    reqs = [bk.BakeRequest(preset="earth", width=128, sun_elevation_deg=el,
                           sun_azimuth_deg=135.0, cache_dir=str(d),
                           model_options={"atlas": False}) for el in (25.0, -3.0)]
    out = {}
    for source in ("computed", "disk"):
        bk.clear_model_cache()
        out[source] = [bk.bake(r) for r in reqs]
    bk.clear_model_cache()
    return d, out


def test_default_entry_is_small(default_bakes):
    d, out = default_bakes
    [e] = cache.entries(d)
    print(f"default entry: {cache.format_size(e.bytes)} ({e.bytes} bytes)")
    assert e.bytes <= 16 * 2 ** 20
    rec = e.record
    assert (rec["model"], rec["atmosphere"], len(rec["wavelengths_nm"])) == \
        ("bruneton08", "earth", 12)
    assert rec["altitudes_m"] == [0.0] and "32x128x32x8" in rec["settings"]


def test_bake_from_the_entry_equals_the_bake_from_memory(default_bakes):
    _, out = default_bakes
    assert out["computed"][0].plan.cache.hit == "computed"
    assert out["disk"][0].plan.cache.hit == "disk"
    for mem, disk in zip(out["computed"], out["disk"], strict=True):
        a, b = mem.image.astype(float), disk.image.astype(float)
        assert np.isfinite(b).all() and a.max() > 0
        np.testing.assert_allclose(b, a, rtol=1e-5, atol=1e-6 * a.max())
        assert disk.sun.irradiance_w_m2 == pytest.approx(mem.sun.irradiance_w_m2, rel=1e-12)
