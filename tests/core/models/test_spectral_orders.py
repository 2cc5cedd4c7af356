"""Orders >= 2 at fewer wavelengths, fitted at the rest (core/models/bruneton08/spectral.py)."""
from __future__ import annotations

import importlib

import numpy as np
import pytest

from skybake.core import models
from skybake.core.medium import presets
from skybake.core.pipeline.plan import default_wavelengths

spectral = importlib.import_module("skybake.core.models.bruneton08.spectral")

WL = default_wavelengths(12)


def test_the_basis_holds_powers_and_the_ozone_band():
    atm = presets.load("earth")
    B = spectral.basis(atm, WL)
    assert B.shape == (12, 6)                  # 1, x, x^2, x^3, ozone, ozone * x
    # without the absorber only the powers of x remain
    B0 = spectral.basis(atm.without(kinds=("absorber",)), WL)
    assert B0.shape == (12, 4)
    # a single wavelength at 550 nm: x = 0, only the constant is independent
    assert spectral.basis(atm, [550.0]).shape == (1, 1)


def test_expand_is_exact_in_the_basis_span_and_keeps_nan():
    B = spectral.basis(presets.load("earth"), WL)
    idx = spectral.choose(12, B.shape[1], 7)
    assert idx is not None and idx[0] == 0 and idx[-1] == 11 and len(idx) == 7
    rng = np.random.default_rng(3)
    coef = rng.normal(0.0, 0.5, (5, 4, B.shape[1]))
    full = np.exp(coef @ B.T)                               # log is in the span: exact
    full[0, 0] = np.nan
    out = spectral.expand(full[..., idx], B, idx)
    np.testing.assert_allclose(out[1:], full[1:], rtol=1e-10)
    assert np.all(np.isnan(out[0, 0])) and np.all(np.isfinite(out[0, 1:]))
    assert spectral.choose(12, 6, 12) is None and spectral.choose(6, 6, 3) is None


def test_expand_of_chosen_rows_leaves_the_rest_nan_and_matches_the_whole():
    """``rows``: only those first-axis rows are fitted; each as the whole table gives it."""
    B = spectral.basis(presets.load("earth"), WL)
    idx = spectral.choose(12, B.shape[1], 7)
    rng = np.random.default_rng(5)
    part = np.exp(rng.normal(0.0, 0.8, (6, 3, len(idx)))).astype(np.float32)
    part[[1, 4]] = np.nan                                   # rows the last order skipped
    whole = spectral.expand(part, B, idx)
    some = spectral.expand(part, B, idx, rows=[5, 0, 2, 3, 0])
    assert some.shape == whole.shape and some.dtype == part.dtype
    assert np.all(np.isnan(some[[1, 4]]))
    np.testing.assert_allclose(some[[0, 2, 3, 5]], whole[[0, 2, 3, 5]], rtol=1e-6)
    # a row left out of ``rows`` is NaN even where the table has numbers in it
    assert np.all(np.isnan(spectral.expand(part, B, idx, rows=[0])[2]))


@pytest.mark.parametrize("preset", ["earth", "mars"])
def test_tables_with_fitted_wavelengths_match_all_computed(preset):
    """7 of 12 computed for orders >= 2: the sky within 0.3 % RMS of all 12 computed."""
    atm = presets.load(preset)
    small = dict(n_r=8, n_mu=32, n_mu_s=12, n_nu=6, ray_samples=12, density_theta=16,
                 density_phi=8, max_orders=4, mu_map="angle", nu_map="angle", mu_s_map="angle")
    k = np.arange(600) + 0.5
    z = k / 600
    phi = np.pi * (1 + 5 ** 0.5) * k
    r = np.sqrt(1 - z * z)
    dirs = np.stack([r * np.cos(phi), r * np.sin(phi), z], 1)
    sky = {}
    for n in (0, 7):
        m = models.get("bruneton08", atm, altitude_slice=True, use_cache=False,
                       settings=dict(max_orders=4, n_r=8, n_mu=32, n_mu_s=12, n_nu=6),
                       multiple_settings=dict(small, multiple_wavelengths=n))
        sky[n] = [m.radiance(dirs, np.array([np.cos(e), 0.0, np.sin(e)]), 0.0, WL)
                  for e in np.radians([60.0, 10.0])]
    for a, b in zip(sky[7], sky[0], strict=True):
        assert np.sqrt(np.mean((a - b) ** 2)) / np.sqrt(np.mean(b ** 2)) < 3e-3
        assert not np.allclose(a, b, rtol=1e-9)             # the fit did run
