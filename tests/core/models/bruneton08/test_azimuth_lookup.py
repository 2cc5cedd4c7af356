"""Orders >= 2 read at a fixed azimuth from the sun (``bruneton08.azimuth``).

Tables here are filled with known fields on the sphere, each node holding the
field at its clamped nu as the precompute stores it, so the lookup's error is
known exactly: within a row the reading must be exact for a field linear in
the node index, and on the sun's vertical plane (where every lookup sits at
the end of its rows' nu range) it must converge at second order as the grid
is refined, where one nu for every corner converges at first order.
"""
from __future__ import annotations

import numpy as np
import pytest

from skybake.core.models.bruneton08 import azimuth
from skybake.core.models.bruneton08.mappings import Grid, nu_range
from skybake.core.models.bruneton08.tables import corners, multiple_lookup

BOTTOM, TOP = 6_360_000.0, 6_420_000.0


def _grid(n_mu, n_mu_s, n_nu, nu_map="angle"):
    return Grid(BOTTOM, TOP, n_r=3, n_mu=n_mu, n_mu_s=n_mu_s, n_nu=n_nu, mu_s_min=-0.2,
                mu_map="angle", nu_map=nu_map, mu_s_map="angle")


def _fill(g, field):
    """Table (R, MU, MUS, NU, 1) of ``field(mu, mu_s, nu)`` at each node's clamped nu."""
    mu = g.mu_nodes(g.r_nodes())[:, :, None, None]
    mus = g.mu_s_nodes()[None, None, :, None]
    lo, hi = nu_range(mu, mus)
    nu = np.clip(g.nu_nodes()[None, None, None, :], lo, hi)
    return field(mu + 0 * nu, mus + 0 * nu, nu)[..., None]


def _smooth(mu, mu_s, nu):
    """A positive field smooth on the sphere of view and sun directions."""
    return np.exp(1.5 * nu) * (1.2 + 0.5 * mu) * (1.1 + 0.3 * mu_s)


@pytest.mark.parametrize("nu_map", ["2017", "angle"])
def test_a_row_is_read_between_its_nodes_at_their_clamped_places(nu_map):
    """A field linear in the nu index comes back exactly at every azimuth of a
    row, range ends included; the node-position reading of the same row does not."""
    g = _grid(8, 5, 8, nu_map)
    T = _fill(g, lambda mu, mus, nu: g.nu_index(nu))
    mu_n, mus_n = g.mu_nodes(g.r_nodes()), g.mu_s_nodes()
    rng = np.random.default_rng(3)
    ir = rng.integers(0, 3, 400)
    im = rng.integers(0, g.n_mu, 400)
    js = rng.integers(0, g.n_mu_s, 400)
    cphi = np.concatenate([[1.0, -1.0] * 50, rng.uniform(-1, 1, 300)])
    mu, mus = mu_n[ir, im], mus_n[js]
    got = azimuth.read_rows(T, g, ir, im, js, mu, mus, cphi)[:, 0]
    lo, hi = nu_range(mu, mus)
    sq = np.sqrt(np.maximum((1 - mu * mu) * (1 - mus * mus), 0))
    want = g.nu_index(np.clip(mu * mus + sq * cphi, lo, hi))
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-9)
    # at node positions the end cells are read wrong (what the azimuth reading fixes)
    x = want
    k = np.clip(np.floor(x).astype(int), 0, g.n_nu - 2)
    f = x - k
    old = (1 - f) * T[ir, im, js, k, 0] + f * T[ir, im, js, k + 1, 0]
    assert np.max(np.abs(old - want)) > 0.05


def _vertical_plane(n, seed=5):
    """(r, mu, mu_s, nu) of n lookups on the sun's vertical plane, towards or opposite it."""
    rng = np.random.default_rng(seed)
    th_v = np.radians(rng.uniform(5.0, 85.0, n))
    th_s = np.radians(rng.uniform(10.0, 80.0, n))
    towards = rng.random(n) < 0.5
    gamma = np.where(towards, np.abs(th_v - th_s), np.minimum(th_v + th_s, np.pi))
    r = np.full(n, BOTTOM + rng.uniform(0.0, 1.0) * 3000.0)
    return r, np.cos(th_v), np.cos(th_s), np.cos(gamma)


def _errors(lookup_fn, sizes, points):
    out = []
    for n_mu, n_mu_s, n_nu in sizes:
        g = _grid(n_mu, n_mu_s, n_nu)
        T = _fill(g, _smooth)
        r, mu, mus, nu = points
        got = lookup_fn(T, g, r, mu, mus, nu)[..., 0]
        out.append(float(np.max(np.abs(got / _smooth(mu, mus, nu) - 1))))
    return np.array(out)


def test_the_sun_vertical_plane_converges_at_second_order():
    """On the sun's vertical plane the azimuth lookup's error falls by about 4x per
    halving of the cells (the one-nu lookup's by about 2x), and it is the smaller."""
    pts = _vertical_plane(300)
    sizes = [(16, 8, 8), (32, 16, 16), (64, 32, 32)]
    new = _errors(azimuth.lookup, sizes, pts)
    old = _errors(lambda T, g, r, mu, mus, nu: multiple_lookup(T, corners(g, r, mu, mus, nu)),
                  sizes, pts)
    rate_new = np.log2(new[:-1] / new[1:])
    rate_old = np.log2(old[:-1] / old[1:])
    # measured: new 8.3 / 1.4 / 0.33 %, old 35 / 13 / 6.0 %
    assert np.all(rate_new > 1.8), (new, rate_new)
    assert np.all(rate_old < 1.5), (old, rate_old)
    assert np.all(new < 0.3 * old), (new, old)
    assert new[-1] < 5e-3, new


def test_off_the_vertical_plane_the_azimuth_lookup_is_better_too():
    """Anywhere in the sky (random azimuths): measured 3.0 % against 11.9 % at
    32 x 16 x 16 nodes, 0.76 % against 5.5 % at 64 x 32 x 32."""
    rng = np.random.default_rng(11)
    n = 400
    th_v = np.radians(rng.uniform(2.0, 88.0, n))
    th_s = np.radians(rng.uniform(5.0, 85.0, n))
    phi = rng.uniform(0.0, np.pi, n)
    nu = np.cos(th_v) * np.cos(th_s) + np.sin(th_v) * np.sin(th_s) * np.cos(phi)
    pts = (np.full(n, BOTTOM), np.cos(th_v), np.cos(th_s), nu)
    sizes = [(32, 16, 16), (64, 32, 32)]
    new = _errors(azimuth.lookup, sizes, pts)
    old = _errors(lambda T, g, r, mu, mus, nu: multiple_lookup(T, corners(g, r, mu, mus, nu)),
                  sizes, pts)
    assert np.all(new < 0.4 * old), (new, old)
    assert new[1] < 0.3 * new[0] and new[1] < 0.012, new


class _Tab:
    """What the azimuth reading needs of ``tables.Tables``: the table and its grid."""

    def __init__(self, multiple, mgrid):
        self.multiple, self.mgrid = multiple, mgrid


def _smooth_tables():
    g = _grid(16, 8, 8)
    T = _fill(g, _smooth)
    return g, T, _Tab(T, g)


def test_the_resampled_rows_are_the_lookup_at_their_azimuths():
    """``AzimuthTable`` (the camera slice's form) holds exactly what ``lookup`` reads at
    a node's (r, mu, mu_s) and the azimuth nodes; rows not asked for are not made."""
    g, T, tab = _smooth_tables()
    az = azimuth.azimuth_table(tab)
    assert azimuth.azimuth_table(tab) is az
    ir, im, js = 1, 11, 5
    slab = az[ir, :, js]                                    # (MU, A, W)
    assert slab.shape == (g.n_mu, azimuth.n_azimuths(g), 1) and list(az._rows) == [(ir, js)]
    mu = g.mu_nodes(g.r_nodes())[ir, im]
    mus = g.mu_s_nodes()[js]
    phi = azimuth.azimuth_nodes(az.n_az)
    sq = np.sqrt((1 - mu * mu) * (1 - mus * mus))
    nu = mu * mus + sq * np.cos(phi)
    want = azimuth.read_rows(T, g, ir, im, js, mu, mus, np.cos(phi))[:, 0]
    np.testing.assert_allclose(slab[im, :, 0], want, rtol=2e-6)
    # an 8-node nu grid: the rows themselves are coarse, the values near the field
    np.testing.assert_allclose(want, _smooth(mu, mus, nu), rtol=0.2)


@pytest.mark.parametrize("mu_s", [0.43, 0.97, -0.15])
@pytest.mark.parametrize("height_m", [0.0, 13_700.0])
def test_a_cameras_slice_reads_what_the_lookup_reads(mu_s, height_m):
    """The sky's and the aerial ratio's camera slice (``render.multiple_slice``, then
    ``render.lookup_mu_azimuth``) equals ``lookup`` at every ray from that camera,
    between r nodes and between mu_s nodes (inner and edge cells of the mu_s axis)."""
    from skybake.core.geometry import intersects_ground
    from skybake.core.models.bruneton08.render import lookup_mu_azimuth, multiple_slice
    g, T, tab = _smooth_tables()
    r0 = BOTTOM + height_m
    rng = np.random.default_rng(11)
    v = rng.normal(size=(500, 3))
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    sun = np.array([np.sqrt(1 - mu_s * mu_s), 0.0, mu_s])
    mu, nu = v[:, 2], v @ sun
    r = np.full_like(mu, r0)
    want = azimuth.lookup(T, g, r, mu, np.full_like(mu, mu_s), nu,
                          ground=intersects_ground(r, mu, BOTTOM))
    sl = multiple_slice(tab, r0, mu_s)
    got = lookup_mu_azimuth(g, sl.reshape(-1, sl.shape[-1]), r0, mu, mu_s, nu)
    np.testing.assert_allclose(got, want, rtol=2e-6)
    assert np.ptp(want) > 0.5 * np.mean(want)          # the rays see a varied field


def test_cos_azimuth_is_defined_at_the_poles():
    c = azimuth.cos_azimuth(np.array([1.0, 0.3, -1.0]), np.array([0.5, 1.0, 0.2]),
                            np.array([0.5, 0.3, -0.2]))
    np.testing.assert_array_equal(c, [1.0, 1.0, 1.0])
    mu, mus, phi = 0.4, 0.7, 1.1
    nu = mu * mus + np.sqrt((1 - mu * mu) * (1 - mus * mus)) * np.cos(phi)
    assert azimuth.cos_azimuth(mu, mus, nu) == pytest.approx(np.cos(phi))
