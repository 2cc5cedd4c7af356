"""A time-lapse frame is the texture an independent single bake of the same
instant gives: whatever the time-lapse keeps from frame to frame (directions,
row geometry, ground factors, colour matrices, the model's sun-independent
tables) must not change a texel (to 1e-6 relative), through day, twilight and
night, in every ground mode."""
import datetime as dt

import numpy as np
import pytest

from skybake.core import bake as bk
from skybake.core import exr

UTC = dt.UTC
TABLES = {      # coarse, but with twilight and night frames
    "settings": dict(n_r=4, n_mu=32, n_mu_s=16, n_nu=8, transmittance_r=32,
                     transmittance_mu=64, ray_samples=12, max_orders=3),
    "multiple_settings": dict(n_r=4, n_mu=16, n_mu_s=8, n_nu=8, ray_samples=8,
                              density_theta=8, density_phi=6, mu_map="angle", nu_map="angle",
                              mu_s_map="angle"),
}
# 40 N 0 E on the solstice: morning, noon, just before sunset, deep twilight, night.
TIMES = [dt.datetime(2026, 6, 21, h, m, tzinfo=UTC)
         for h, m in ((6, 0), (12, 0), (19, 15), (20, 30), (23, 0))]


@pytest.fixture(scope="module")
def cache_dir(tmp_path_factory):
    return str(tmp_path_factory.mktemp("timelapse_cache"))


def _request(cache_dir, **kw):
    base = dict(latitude_deg=40.0, longitude_deg=0.0, width=96, height=48, wavelengths_nm=6,
                cache_dir=cache_dir, model_options=TABLES, exr_precision="float")
    base.update(kw)
    return bk.BakeRequest(**base)


@pytest.mark.parametrize("ground", ["lit", "black", "transparent"])
def test_timelapse_frames_equal_single_bakes(cache_dir, tmp_path, ground):
    bk.clear_model_cache()
    req = _request(cache_dir, ground=ground, output_exr=tmp_path / "tl" / "x.exr",
                   make_dirs=True)
    frames = bk.bake_timelapse(req, TIMES, "f_{:02d}.exr")
    elevations = [r.sun.elevation_deg for r in frames]
    assert min(elevations) < -18.0 < 0.0 < max(elevations)        # night and day both
    for r, t in zip(frames, TIMES, strict=True):
        bk.clear_model_cache()          # a new model: nothing kept from the time-lapse
        single = bk.bake(_request(cache_dir, ground=ground, when=t))
        got, meta = exr.read_exr(r.exr_path)
        assert meta["skybake.exr_precision"] == "float"
        want = single.image
        assert got.shape == want.shape
        assert np.any(want[..., :3] > 0.0)
        np.testing.assert_allclose(got, want, rtol=1e-6, atol=0.0, err_msg=t.isoformat())
        assert r.sun.irradiance_w_m2 == pytest.approx(single.sun.irradiance_w_m2, rel=1e-12)
        assert r.metadata["skybake.preview_exposure_ev"] == pytest.approx(
            single.metadata["skybake.preview_exposure_ev"], rel=1e-9)
