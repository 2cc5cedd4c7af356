"""The Monte Carlo solver's twilight sampling (skybake.evaluation.montecarlo_guide):
the glow table is a proper density, draws what it states, points where the exact
single scattering is bright, and makes the deep-twilight estimate converge."""
import numpy as np
import pytest

from skybake.core.medium import presets
from skybake.evaluation import montecarlo as M
from skybake.evaluation.montecarlo import MonteCarloSolver
from skybake.evaluation.montecarlo_guide import FLOOR, GlowGuide
from skybake.evaluation.montecarlo_optics import Medium, SunlitTable
from skybake.evaluation.montecarlo_single import single_and_ground


@pytest.fixture(scope="module")
def earth_guide():
    med = Medium.from_atmosphere(presets.load("earth"), [440.0, 550.0, 680.0])
    return med, GlowGuide(med, SunlitTable(med))


def _sun(elevation_deg):
    e = np.radians(elevation_deg)
    return np.array([np.cos(e), 0.0, np.sin(e)])


def _sphere_grid(n_mu=800, n_phi=720):
    mu = (np.arange(n_mu) + 0.5) / n_mu * 2.0 - 1.0
    phi = (np.arange(n_phi) + 0.5) / n_phi * 2.0 * np.pi
    M_, P = np.meshgrid(mu, phi, indexing="ij")
    s = np.sqrt(1.0 - M_ * M_)
    om = np.stack([s * np.cos(P), s * np.sin(P), M_], axis=-1).reshape(-1, 3)
    return om, 4.0 * np.pi / om.shape[0]


@pytest.mark.parametrize("h_m, sun_deg", [(0.0, -8.0), (12000.0, -3.0), (40000.0, -15.0)])
def test_glow_density_integrates_to_one_over_the_sphere(earth_guide, h_m, sun_deg):
    med, g = earth_guide
    om, dw = _sphere_grid()
    r = med.bottom + h_m
    # a vertex away from the pole, so the local frame is not the axes' own
    up = np.array([0.6, 0.0, 0.8])
    tilt = np.array([[0.8, 0.0, -0.6], [0.0, 1.0, 0.0], [0.6, 0.0, 0.8]])    # z -> up
    sun = tilt @ _sun(sun_deg)
    x = np.broadcast_to(r * up, om.shape)
    p = g.pdf(x, np.full(om.shape[0], r), sun, om)
    assert np.all(p > 0)
    assert abs(np.sum(p) * dw - 1.0) < 2e-3


def test_glow_samples_follow_the_stated_density(earth_guide):
    med, g = earth_guide
    rng = np.random.default_rng(7)
    n = 200000
    r = med.bottom + 3000.0
    x = np.broadcast_to([0.0, 0.0, r], (n, 3))
    sun = _sun(-8.0)
    om = g.sample(x, np.full(n, r), sun, rng)
    assert np.allclose(np.sum(om * om, axis=1), 1.0)
    q = g.pdf(x, np.full(n, r), sun, om)
    inv = 1.0 / q
    # E[1 / q] over samples of q is the sphere's solid angle
    assert abs(inv.mean() - 4.0 * np.pi) < 4.0 * inv.std() / np.sqrt(n)
    # the share of samples in the sunward low sky is the density's integral there
    region = (om[:, 2] < np.sin(np.radians(10.0))) & (om[:, 2] > 0.0) & (om[:, 0] > 0.5)
    grid, dw = _sphere_grid(1200, 720)
    xg = np.broadcast_to([0.0, 0.0, r], grid.shape)
    pg = g.pdf(xg, np.full(grid.shape[0], r), sun, grid)
    rg = (grid[:, 2] < np.sin(np.radians(10.0))) & (grid[:, 2] > 0.0) & (grid[:, 0] > 0.5)
    expect = np.sum(pg[rg]) * dw
    frac = region.mean()
    assert expect > 0.3                               # the glow is there
    assert abs(frac - expect) < 4.0 * np.sqrt(expect * (1 - expect) / n) + 2e-3


@pytest.mark.parametrize("h_m, sun_deg", [(0.0, -8.0), (5000.0, -10.0), (0.0, -4.0)])
def test_glow_density_follows_the_exact_single_scattering(earth_guide, h_m, sun_deg):
    # The table's shape against the solver's exact single-scattering quadrature
    # (montecarlo_single), over the directions at least 10 % as bright as the
    # brightest: within a factor of 4 (it is a rough march, a sampling density
    # only); a table turned the wrong way or with the wrong sun is off by orders
    # of magnitude there.
    med, g = earth_guide
    sun = _sun(sun_deg)
    r = med.bottom + h_m
    el = np.radians([0.5, 1.0, 2.0, 3.0, 5.0, 8.0, 12.0, 20.0, 35.0, 60.0])
    az = np.radians([0.0, 20.0, 45.0, 90.0, 135.0, 180.0])
    E, A = (a.ravel() for a in np.meshgrid(el, az, indexing="ij"))
    om = np.stack([np.cos(E) * np.cos(A), np.cos(E) * np.sin(A), np.sin(E)], axis=1)
    x = np.broadcast_to([0.0, 0.0, r], om.shape).copy()
    L, _ = single_and_ground(med, x, om, sun[None, :], np.ones(1), 8, False)
    L = L.mean(axis=1)
    lg = g.pdf(x, np.full(om.shape[0], r), sun, om) - FLOOR / (4.0 * np.pi)
    bright = L > 0.1 * L.max()
    assert bright.sum() >= 5
    ratio = (lg[bright] / lg[bright].sum()) / (L[bright] / L[bright].sum())
    assert ratio.min() > 0.25 and ratio.max() < 4.0
    assert np.argmax(lg) == np.argmax(np.where(bright, lg, -1.0))


def test_deep_twilight_converges_as_one_over_root_n_and_seeds_agree():
    # Sun 8 deg down over the earth preset: the s.e. falls as 1 / sqrt(n) (ratio 2
    # between n and 4n) and two seeds agree within their combined errors.
    atm = presets.load("earth")
    v = np.array([[0.0, 0.0, 1.0], [np.sin(1.2), 0.0, np.cos(1.2)],
                  [-np.sin(1.4), 0.0, np.cos(1.4)]])
    mc = MonteCarloSolver(atm, [440.0, 680.0])
    a = mc.radiance(v, _sun(-8.0), paths=1024, seed=3)
    b = mc.radiance(v, _sun(-8.0), paths=4096, seed=4)
    ratio = a.stderr / b.stderr
    assert 1.5 < np.mean(ratio) < 2.7
    assert np.all(np.abs(a.radiance - b.radiance) < 4.5 * np.hypot(a.stderr, b.stderr))
    assert np.all(b.stderr < 0.15 * b.radiance)


def test_twilight_strategies_cut_the_deep_twilight_error(monkeypatch):
    # The same paths per direction with the glow table, its first-vertex source
    # and the twilight roulette, and without them (phase sampling, free paths,
    # roulette at the first vertex's weight): at least a twofold smaller error.
    atm = presets.load("earth")
    v = np.array([[np.sin(0.5), 0.0, np.cos(0.5)], [0.0, np.sin(1.3), np.cos(1.3)],
                  [-np.sin(0.9), 0.0, np.cos(0.9)]])
    on = MonteCarloSolver(atm, [550.0]).radiance(v, _sun(-8.0), paths=2048, seed=5)
    monkeypatch.setattr(M, "GUIDE_SHARE", 0.0)
    monkeypatch.setattr(M, "TWILIGHT_ROULETTE_WEIGHT", 1.0)
    monkeypatch.setattr(M.GlowGuide, "source", lambda self, r, mu_s: np.zeros_like(r))
    off = MonteCarloSolver(atm, [550.0]).radiance(v, _sun(-8.0), paths=2048, seed=6)
    assert np.mean(off.stderr / off.radiance) > 2.0 * np.mean(on.stderr / on.radiance)
    assert np.all(np.abs(on.radiance - off.radiance) < 4.5 * np.hypot(on.stderr, off.stderr))
