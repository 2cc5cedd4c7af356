"""The pieces of the Bruneton 08 engine's orders >= 2 that the Monte Carlo reference
shaped (docs/reference.md): the "twilight" mu_s mapping, the horizon-split density
quadrature, the interpolation of orders >= 2 between mu_s nodes, and the engine
itself against the independent Monte Carlo solver."""
from __future__ import annotations

import numpy as np
import pytest

from skybake.core.models.bruneton08 import mappings, multiple
from skybake.core.models.bruneton08.mappings import blend_mu_s, interp_mu_s

# -- the twilight mu_s mapping --------------------------------------------------------


@pytest.mark.parametrize("n", [16, 32, 57])
def test_twilight_mapping_is_invertible_monotonic_and_uniform_in_its_band(n):
    e_min = -30.0
    i = np.linspace(0.0, n - 1, 501)
    e = mappings.twilight_elevation(i, e_min, n)
    np.testing.assert_allclose(mappings.twilight_index(e, e_min, n), i, atol=1e-9)
    assert e[0] == pytest.approx(e_min) and e[-1] == pytest.approx(90.0)
    assert np.all(np.diff(e) > 0)
    nodes = mappings.twilight_elevation(np.arange(n), e_min, n)
    cells = np.diff(nodes)
    lo, hi = mappings.TWILIGHT_BAND
    inside = (nodes[:-1] >= lo) & (nodes[1:] <= hi)
    assert inside.sum() >= 2
    np.testing.assert_allclose(cells[inside], cells[inside][0], rtol=1e-9)
    # cells grow away from the band: the finest cells are the twilight's
    assert cells.min() == pytest.approx(cells[inside][0], rel=1e-9)
    assert cells[-1] > 2 * cells[inside][0] and cells[0] > cells[inside][0]


def test_twilight_grid_nodes_and_index_agree():
    g = mappings.Grid(n_r=4, n_mu=8, n_mu_s=32, n_nu=4, bottom=6360e3, top=6420e3,
                      mu_s_map="twilight", mu_s_min=-0.5)
    nodes = g.mu_s_nodes()
    assert nodes[0] == pytest.approx(-0.5) and nodes[-1] == 1.0
    np.testing.assert_allclose(g.mu_s_index(nodes), np.arange(32), atol=1e-7)
    mid = np.sin(0.5 * (np.arcsin(nodes[:-1]) + np.arcsin(nodes[1:])))
    frac = g.mu_s_index(mid) - np.arange(31)
    assert np.all((frac > 0.3) & (frac < 0.7))
    assert g.mu_s_index(-0.9) == 0.0 and g.mu_s_index(1.0) == pytest.approx(31.0)


# -- the density quadrature ------------------------------------------------------------


@pytest.mark.parametrize("sun_elevation_deg", [90.0, 30.0, 3.0, 0.0, -8.0])
@pytest.mark.parametrize("g", [0.0, 0.76])
def test_split_polar_nodes_integrate_polynomials_and_sit_on_the_horizon_band(
        sun_elevation_deg, g):
    sin_s = np.cos(np.radians(sun_elevation_deg))            # sine of the sun's zenith angle
    x, w = multiple.horizon_split_polar(g, 32, sin_s)
    assert x.size == 32 and np.all(w > 0) and np.all(np.abs(x) <= 1)
    # Gauss-Legendre pieces are exact to degree 2m - 1 >= 3; the sun's piece, graded
    # towards the sun for a peaked phase function (g >= 0.5), nearly so
    tol = 1e-12 if g < 0.5 else 5e-4
    assert w.sum() == pytest.approx(2.0, abs=tol)
    for k in range(1, 4):
        assert np.sum(w * x ** k) == pytest.approx((1 - (-1) ** (k + 1)) / (k + 1), abs=tol)
    if 1e-6 < sin_s < 1 - 1e-6:
        # no node strays across a piece boundary: every break lies between two nodes
        for b in (-sin_s, sin_s):
            assert np.min(np.abs(x - b)) > 0


@pytest.mark.parametrize("g", [0.76, 0.9])
def test_split_polar_nodes_integrate_a_forward_peaked_phase_function(g):
    from skybake.core.medium import phase
    hg = phase.HenyeyGreenstein(g)
    for sun_elevation_deg in (60.0, 5.0):
        sin_s = np.cos(np.radians(sun_elevation_deg))
        x, w = multiple.horizon_split_polar(g, 32, sin_s)
        total = 2 * np.pi * np.sum(w * hg(x))                   # the phase integrates to 1
        xu, wu = np.polynomial.legendre.leggauss(32)
        plain = 2 * np.pi * np.sum(wu * hg(xu))
        assert abs(total - 1.0) < 5e-3 and abs(total - 1.0) <= max(abs(plain - 1.0), 1e-5)


def test_twilight_nodes_have_twice_the_azimuths():
    """Below 2 deg of sun elevation the density quadrature has TWILIGHT_PHI_FACTOR
    times the azimuths (the glow's brightness changes fast along each ring about a
    sun below the horizon), elsewhere ``density_phi``; the weights still sum to the
    sphere and the phase function still integrates to 1 on every row."""
    from skybake.core.medium import phase
    g = mappings.Grid(n_r=4, n_mu=16, n_mu_s=32, n_nu=8, bottom=6360e3, top=6420e3,
                      mu_s_map="twilight", mu_s_min=-0.5)
    ops = multiple.density_operators(multiple.mu_j_nodes(16), g, [phase.Rayleigh()], 32, 12,
                                     0.0)
    below = g.mu_s_nodes() < multiple.TWILIGHT_MU_S
    assert below.sum() >= 10 and (~below).sum() >= 10
    for op, b in zip(ops, below, strict=True):
        assert op.src_mu.size == 32 * 12 * (multiple.TWILIGHT_PHI_FACTOR if b else 1)
        assert op.src_w.sum() == pytest.approx(4 * np.pi, rel=1e-9)
        np.testing.assert_allclose(op.raw_row_sums[0], 1.0, atol=2e-3)


@pytest.mark.parametrize("sun_elevation_deg", [60.0, 10.0, 2.0, -3.0])
def test_split_azimuths_integrate_the_ground_indicator_exactly(sun_elevation_deg):
    """On each ring around the sun the horizon is a step; nodes split at the crossing
    integrate the ring's below-horizon arc exactly, where uniform midpoints do not."""
    mu_s = np.sin(np.radians(sun_elevation_deg))
    sin_s = np.cos(np.radians(sun_elevation_deg))
    ct = np.linspace(-0.95, 0.95, 23)
    st = np.sqrt(1 - ct ** 2)
    ph, w = multiple.horizon_split_azimuths(ct, st, mu_s, sin_s, 12)
    np.testing.assert_allclose(w.sum(axis=1), np.pi, rtol=1e-12)
    # elevation of a direction on the ring (sun frame: e1 in the sun's vertical plane)
    z = ct[:, None] * mu_s - st[:, None] * np.cos(ph) * sin_s
    got = np.sum(w * (z < 0), axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        c = np.clip(ct * mu_s / (st * sin_s), -1.0, 1.0)
    exact = np.arccos(c)                            # azimuths 0..acos(c) are below
    np.testing.assert_allclose(got, exact, atol=1e-9)
    mid = (np.arange(12) + 0.5) * np.pi / 12
    z_mid = ct[:, None] * mu_s - st[:, None] * np.cos(mid) * sin_s
    uniform = np.sum((np.pi / 12) * (z_mid < 0), axis=1)
    assert np.max(np.abs(uniform - exact)) > 0.05                # what the split avoids


# -- interpolation between mu_s nodes ------------------------------------------------


def test_interp_mu_s_is_exact_for_a_log_cubic_and_stays_between_the_nodes():
    k = np.arange(-1, 3, dtype=float)

    def f(t):
        return np.exp(0.3 - 1.2 * t + 0.4 * t ** 2 - 0.05 * t ** 3)

    frac = np.linspace(0.0, 1.0, 11)
    got = interp_mu_s([f(kk) * np.ones(11) for kk in k], frac)
    np.testing.assert_allclose(got, f(frac), rtol=1e-12)
    # an overshooting stencil is clamped between the two middle values
    v = [np.array([1e-3]), np.array([1.0]), np.array([1.1]), np.array([1e3])]
    got = interp_mu_s(v, np.array([0.5]))
    assert 1.0 <= got[0] <= 1.1
    # a stencil off the grid, or a non-positive value, falls back to the geometric blend
    two = blend_mu_s(v[1], v[2], 0.5)
    np.testing.assert_allclose(interp_mu_s(v, np.array([0.5]), inner=False), two)
    v0 = [np.array([0.0]), np.array([1.0]), np.array([2.0]), np.array([3.0])]
    np.testing.assert_allclose(interp_mu_s(v0, np.array([0.25])), blend_mu_s(1.0, 2.0, 0.25))


def test_geometric_blend_in_float32_as_the_gather_uses_it():
    """The gather blends float32 J between mu_s nodes with ``blend_mu_s``."""
    rng = np.random.default_rng(3)
    lo = rng.uniform(0.0, 2.0, (64, 5)).astype(np.float32)
    hi = rng.uniform(0.0, 2.0, (64, 5)).astype(np.float32)
    lo[::7] = 0.0                                                # linear where one is 0
    f = rng.uniform(0.0, 1.0, (64, 1)).astype(np.float32)
    want = blend_mu_s(lo.astype(np.float64), hi.astype(np.float64), f.astype(np.float64))
    a = blend_mu_s(lo, hi, f)
    assert a.dtype == np.float32
    np.testing.assert_allclose(a, want, rtol=2e-6, atol=1e-7)
    # huge optical depths: node values 1e-44 and 1e30 (their ratio overflows float32)
    a = np.array([[1e-44, 1e30, 1e-44]], dtype=np.float32)
    b = np.array([[1e30, 1e-44, 1e30]], dtype=np.float32)
    a = blend_mu_s(a, b, np.array([[0.0, 0.5, 1.0]], dtype=np.float32))
    assert np.all(np.isfinite(a)) and a[0, 0] == pytest.approx(1e-44, rel=0.05)
    assert a[0, 2] == pytest.approx(1e30, rel=1e-5) and 1e-44 < a[0, 1] < 1e30


def test_geometric_blend_against_the_weighted_geometric_mean():
    """lo^(1-f) hi^f where both are positive, (1-f) lo + f hi elsewhere, written out
    with powers in float64; the blend works as lo (hi / lo)^f."""
    rng = np.random.default_rng(11)
    lo = 10.0 ** rng.uniform(-30, 5, (200, 3))
    hi = 10.0 ** rng.uniform(-30, 5, (200, 3))
    lo[::9], hi[4::11], lo[7::13], hi[7::13] = 0.0, 0.0, 0.0, 0.0
    hi[2::17] = -1e-3                                   # not positive: linear
    f = rng.uniform(0.0, 1.0, (200, 1))
    pos = (lo > 0) & (hi > 0)
    with np.errstate(divide="ignore", invalid="ignore"):
        want = np.where(pos, np.power(np.where(pos, lo, 1.0), 1 - f) *
                        np.power(np.where(pos, hi, 1.0), f), (1 - f) * lo + f * hi)
    np.testing.assert_allclose(blend_mu_s(lo, hi, f), want, rtol=1e-12, atol=0.0)
    for dt in (np.float32, np.float64):                 # at both ends of the interval
        got = blend_mu_s(lo.astype(dt), hi.astype(dt), np.zeros((200, 1), dt))
        np.testing.assert_allclose(got, lo.astype(dt), rtol=2e-6 if dt == np.float32 else 1e-12)
    assert float(blend_mu_s(2.0, 8.0, 0.5)) == pytest.approx(4.0)


# -- the engine against the independent Monte Carlo solver ---------------------------


@pytest.fixture(scope="module")
def earth_engine():
    from skybake.core import models
    from skybake.evaluation import montecarlo_diagnosis as D
    atm = D.atmosphere("earth")
    return atm, models.get("bruneton08", atm, use_cache=False)


def _sky_error_against_monte_carlo(earth_engine, sun_elevation_deg, paths, seed, workers):
    """Relative error (N, W) of the engine on the diagnosis's 36 directions against the
    Monte Carlo solver, and the standard error (W,) of its all-direction mean."""
    from skybake.evaluation import montecarlo_diagnosis as D
    from skybake.evaluation.montecarlo import MonteCarloSolver
    atm, model = earth_engine
    dirs = D.view_dirs()
    s = D.sun_dir(sun_elevation_deg)
    mc = MonteCarloSolver(atm, D.WAVELENGTHS_NM, workers=workers).radiance(
        dirs, s, 0.0, paths=paths, seed=seed)
    L = model.radiance(dirs, s, 0.0, D.WAVELENGTHS_NM)
    se_mean = np.sqrt(np.sum((mc.stderr / mc.radiance) ** 2, axis=0)) / dirs.shape[0]
    return (L - mc.radiance) / mc.radiance, se_mean


@pytest.mark.parametrize("sun_elevation_deg", [90.0, 5.0])
def test_bruneton08_has_no_bias_against_monte_carlo(earth_engine, sun_elevation_deg):
    """The whole sky seen from the ground: the mean signed error per wavelength is
    within 0.2 % plus two standard errors of the Monte Carlo mean (before the
    horizon-split quadrature and the twilight mu_s grid it was +0.5 % at 550/680 nm
    with the sun overhead and -0.6 % at 5 deg, docs/reference.md)."""
    e, se_mean = _sky_error_against_monte_carlo(earth_engine, sun_elevation_deg, 4096, 11, 1)
    assert np.all(se_mean < 0.002)                       # the test can see a 0.5 % bias
    assert np.all(np.abs(e.mean(axis=0)) < 0.002 + 2 * se_mean), e.mean(axis=0)


def test_bruneton08_twilight_at_minus_8_deg_against_monte_carlo(earth_engine):
    """Sun 8 deg down, the whole sky from the ground: the mean signed error per
    wavelength within 2.5 % plus two standard errors of the (guided) Monte Carlo
    mean. With 12 density azimuths at every mu_s node (engine version 7) it was
    +1.7 / +4.2 / +3.8 % at 440 / 550 / 680 nm, with 24 below 2 deg +0.7 / +1.9 /
    +1.6 % (docs/reference.md, "Twilight judged again")."""
    e, se_mean = _sky_error_against_monte_carlo(earth_engine, -8.0, 8192, 12, 2)
    assert np.all(se_mean < 0.01)                        # the test can see a 4 % excess
    assert np.all(np.abs(e.mean(axis=0)) < 0.025 + 2 * se_mean), e.mean(axis=0)
