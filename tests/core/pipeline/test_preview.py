"""The approximate stand-in of a live preview (``core.pipeline.preview``): used
only where the exact bake would compute its tables, of the same scene, and
its sky the stand-in model's (approximate, not the exact one)."""
from __future__ import annotations

import dataclasses

import numpy as np

from skybake.core.pipeline import bake as bk
from skybake.core.pipeline import preview
from skybake.core.pipeline.request import BakeRequest


def _req(tmp_path, **kw):
    base = dict(sun_elevation_deg=25.0, sun_azimuth_deg=140.0, width=64, height=32,
                cache_dir=str(tmp_path / "cache"), output_exr=str(tmp_path / "sky.exr"))
    base.update(kw)
    return BakeRequest(**base)


def test_no_stand_in_where_the_tables_are_at_hand(tmp_path):
    # the shipped atlas serves a ground camera of the earth preset
    assert preview.stand_in(_req(tmp_path)) is None
    # other models bake what they bake
    assert preview.stand_in(_req(tmp_path, model="preetham99", altitude_m=1000.0)) is None


DENSE = """name = "dense"
planet_radius_km = 6360.0
top_radius_km = 6420.0
sun_angular_diameter_deg = 0.545
[solar]
spectrum = "astm-g173"
[ground]
albedo = 0.1
[[constituents]]
name = "rayleigh"
kind = "molecules"
density = { type = "exponential", scale_height_km = 8.0 }
scattering = { type = "power_law", value_per_m = 4.0e-4, reference_nm = 550.0, exponent = -4.0 }
phase = { type = "rayleigh" }
"""


def test_no_stand_in_for_an_atmosphere_hillaire_refuses(tmp_path):
    """Thirty times the air: f_ms above hillaire20's limit, so the preview is exact."""
    path = tmp_path / "dense.toml"
    path.write_text(DENSE)
    req = _req(tmp_path, preset=str(path))
    from skybake.core.pipeline.plan import plan
    assert plan(req, probe_cache=True).cache.status == "miss"      # its tables would be made
    assert preview.stand_in(req) is None


def test_a_camera_above_the_ground_gets_the_fast_model_until_its_tables_exist(tmp_path):
    req = _req(tmp_path, altitude_m=1000.0)
    fast = preview.stand_in(req)
    assert fast is not None and fast.model == preview.STAND_IN_MODEL
    # the same scene, size and file: only the model differs
    assert dataclasses.replace(fast, model=req.model, model_options=req.model_options) == req
    approx = preview.bake_preview(req)
    assert approx.plan.model == "hillaire20"
    sky_a = approx.image[..., :3].astype(np.float64)
    assert np.all(np.isfinite(sky_a)) and sky_a.max() > 0.0
    exact = bk.bake(req)                          # computes and caches the tables
    assert exact.plan.cache.hit == "computed"
    sky_e = exact.image[..., :3].astype(np.float64)
    # approximate: close to the exact sky, but not it
    rel = np.abs(sky_a - sky_e).mean() / sky_e.mean()
    assert 1e-3 < rel < 0.5, rel
    # now the tables are at hand (memory, then disk): no stand-in
    assert preview.stand_in(req) is None
    assert preview.bake_preview(req).plan.model == "bruneton08"
    assert preview.stand_in(dataclasses.replace(req, sun_elevation_deg=5.0)) is None
