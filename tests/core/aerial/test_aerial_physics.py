"""Aerial perspective of bruneton08 against the sky itself and an independent march.

The oracle is written here: transmittance by trapezoids of the extinction on a
dense grid, single scattering by the same dense grid (the engine's disc-mean
sun transmittance, the one thing taken from it), and orders >= 2 from a
scattering density formed here by a direct sphere quadrature of the model's own
sky radiance at points along the ray (J = sum_c sigma_c int P_c L dw).
"""
import numpy as np
import pytest

from skybake.core import models
from skybake.core.medium import presets
from skybake.core.models.base import UnsupportedCase
from skybake.core.models.bruneton08.camera import disc_transmittance
from skybake.core.pipeline.request import BakeRequest

WL = [440.0, 550.0, 680.0]
SMALL = dict(settings=dict(n_r=16, n_mu=64, n_mu_s=16, n_nu=8, max_orders=4),
             multiple_settings=dict(n_r=8, n_mu=32, n_mu_s=16, n_nu=8, max_orders=4),
             use_cache=False)


def _dir(el_deg, az_deg):
    e, a = np.radians(el_deg), np.radians(az_deg)
    return np.array([np.cos(e) * np.sin(a), np.cos(e) * np.cos(a), np.sin(e)])


@pytest.fixture(scope="module")
def earth():
    m = models.get("bruneton08", presets.load("earth"), **SMALL)
    m.prepare(WL, 0.0)
    return m


@pytest.mark.parametrize("sun_el", [30.0, 3.0, -4.0])
def test_top_of_atmosphere_point_gives_the_sky(earth, sun_el):
    sun = _dir(sun_el, 180.0)
    v = np.array([_dir(e, a) for e in (0.3, 2.0, 10.0, 45.0, 89.0) for a in (0.0, 150.0, 180.0)])
    T, S, _ = earth.aerial(v, [1.0e7], sun, 0.0, WL)
    L = earth.radiance(v, sun, 0.0, WL, ground=False)
    np.testing.assert_allclose(S[:, 0], L, rtol=5e-3)


def test_dark_object_300_km_on_the_horizon_shows_the_horizon(earth):
    """Within 2 % where the 300 km path is opaque enough (440, 550 nm: T < 0.13);
    at 680 nm T = 0.38 and the sky beyond the object is missing by physics, so
    there the test is the composition S(x -> p) + T S(p -> top) = sky."""
    sun = _dir(20.0, 180.0)
    v = np.array([_dir(0.0, a) for a in (0.0, 90.0, 180.0)])
    T, S, _ = earth.aerial(v, [3.0e5, 1.0e7], sun, 0.0, WL)
    L = earth.radiance(v, sun, 0.0, WL, ground=False)
    np.testing.assert_allclose(S[:, 0, :2], L[:, :2], rtol=2e-2)
    assert np.all(T[:, 0, :2] < 0.15)
    assert np.all(S[:, 0] < S[:, 1])


def _local_frame(r0, v, s, t):
    """Radius, the view and sun directions in the local frame at distance t along v."""
    p = np.array([0.0, 0.0, r0]) + t * v
    r = np.linalg.norm(p)
    z = p / r
    e1 = np.cross([0.0, 1.0, 0.0], z) if abs(z[1]) < 0.9 else np.cross([1.0, 0.0, 0.0], z)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(z, e1)
    B = np.stack([e1, e2, z])
    return r, B @ v, B @ s


def _composite(a, b, n, pieces=8):
    """Composite Gauss-Legendre nodes and weights on [a, b]: ``pieces`` equal pieces."""
    x, w = np.polynomial.legendre.leggauss(max(n // pieces, 2))
    h = (b - a) / pieces
    return ((a + np.arange(pieces)[:, None] * h + 0.5 * h * (x + 1.0)).ravel(),
            np.tile(0.5 * h * w, pieces))


def _density(model, atm, r, v_loc, s_loc, n_sphere=64):
    """J (W,) of orders >= 2 at radius r for view v_loc: a sphere quadrature of the
    model's sky there about the local zenith, split at the horizon (where the sky
    meets the ground, and the twilight glow lies) into composite Gauss-Legendre
    pieces of polar angle, n_sphere nodes on each side, 2 n_sphere azimuths."""
    th_h = np.pi - np.arcsin(min(atm.bottom_radius_m / r, 1.0))
    th, wt = (np.concatenate(q) for q in zip(_composite(0.0, th_h, n_sphere),
                                              _composite(th_h, np.pi, n_sphere), strict=True))
    n_az = 2 * n_sphere
    ph = (np.arange(n_az) + 0.5) * 2 * np.pi / n_az
    st = np.sin(th)[:, None]
    d = np.stack([st * np.cos(ph), st * np.sin(ph),
                  np.broadcast_to(np.cos(th)[:, None], (th.size, n_az))], axis=-1).reshape(-1, 3)
    w = (wt * np.sin(th))[:, None] * (2 * np.pi / n_az) * np.ones(n_az)
    h = r - atm.bottom_radius_m
    L = model.radiance(d, s_loc, h, WL)                           # all orders + lit ground
    cos_v = np.clip(d @ v_loc, -1.0, 1.0)
    co = atm.coefficients(WL)
    rho = atm.densities(h)
    J = np.zeros(len(WL))
    for c, con in enumerate(atm.constituents):
        if con.phase is None:
            continue
        J += rho[c] * co.scattering[c] * ((con.phase(cos_v) * w.reshape(-1)) @ L)
    return J


def _oracle(model, v, s, D, alt=0.0, n=3000, n_j=20, n_sphere=64):
    """T, S, single S (M, W) at the distances ``D`` (M,) along v: one dense march,
    which stops where the ray leaves the atmosphere (nothing scatters above its top)."""
    atm = model.atmosphere
    tab = model.tables(WL, alt)
    r0 = atm.bottom_radius_m + alt
    d_top = -r0 * v[2] + np.sqrt((r0 * v[2]) ** 2 + atm.top_radius_m ** 2 - r0 ** 2)
    D = np.minimum(np.atleast_1d(np.asarray(D, dtype=float)), d_top)
    t = np.unique(np.concatenate([[0.0], np.geomspace(0.01, D.max(), n), D]))
    p = np.array([0.0, 0.0, r0])[None, :] + t[:, None] * v[None, :]
    r = np.linalg.norm(p, axis=1)
    h = r - atm.bottom_radius_m
    ext = atm.extinction(h, WL)

    def cumulative(f):
        return np.concatenate([[np.zeros(len(WL))],
                               np.cumsum(0.5 * (f[1:] + f[:-1]) * np.diff(t)[:, None], axis=0)])
    T = np.exp(-cumulative(ext))
    mu_s = (r0 * s[2] + t * (v @ s)) / r
    disc = disc_transmittance(tab, atm.sun_angular_radius_rad)
    Ts = disc.transmittance(disc.rows(r), mu_s).astype(float)
    co = atm.coefficients(WL)
    rho = atm.densities(h)
    src = np.zeros((t.size, len(WL)))
    for c, con in enumerate(atm.constituents):
        if con.phase is not None:
            src += rho[c][:, None] * co.scattering[c] * con.phase(v @ s)
    E = atm.solar_irradiance(np.array(WL))
    S1 = cumulative(T * Ts * src * E)
    tj = np.concatenate([[0.0], np.geomspace(1.0, D.max(), n_j - 1)])
    Jn = np.array([_density(model, atm, *_local_frame(r0, v, s, x), n_sphere=n_sphere)
                   for x in tj])
    J = np.exp(np.array([np.interp(t, tj, np.log(np.maximum(Jn[:, k], 1e-300)))
                         for k in range(len(WL))]).T)
    S = S1 + cumulative(T * J)
    at = np.searchsorted(t, D)
    return T[at], S[at], S1[at]


#: Nodes (zenith index, azimuth index) of the march's scattering density that are
#: checked: 39, 6, 6 and -11 deg up.
DENSITY_NODES = [(23, 10), (17, 10), (17, 0), (14, 6)]


def _density_errors(model, sun_el, sources):
    """Relative error (4, W) of the march's J on ``sources`` source nodes at
    ``DENSITY_NODES`` on the ground (a whole-degree sun: its own nodes, no
    interpolation) against :func:`_density`."""
    from skybake.core.models.bruneton08 import aerial as ap
    atm, tab = model.atmosphere, model.tables(WL, 0.0)
    mu_s = float(np.sin(np.radians(sun_el)))
    sun = np.array([np.sqrt(1.0 - mu_s ** 2), 0.0, mu_s])

    def sky(d, s, h):
        return model.radiance(d, s, h, WL)
    st = ap.DensityStack(atm, tab, mu_s, sky, False, sources)
    r0 = np.array([[atm.bottom_radius_m]])
    theta, phi = np.linspace(np.pi, 0.0, ap.J_MU), np.linspace(0.0, np.pi, ap.J_PHI)
    groups = ap.phase_groups(atm)
    co, rho = atm.coefficients(WL), atm.densities(0.0)
    out = []
    for im, ip in DENSITY_NODES:
        v = np.array([np.sin(theta[im]) * np.cos(phi[ip]), np.sin(theta[im]) * np.sin(phi[ip]),
                      np.cos(theta[im])])
        Jg = st.at(r0, np.array([[v[2]]]), np.array([[mu_s]]), np.array([v @ sun]))[0, 0]
        J = sum((rho[idx][:, None] * co.scattering[idx]).sum(0) * Jg[k]
                for k, (_, idx) in enumerate(groups))
        out.append(J / _density(model, atm, atm.bottom_radius_m, v, sun) - 1.0)
    return np.array(out)


@pytest.mark.parametrize("sun_el", [30.0, -6.0])
def test_scattering_density_against_a_sphere_quadrature(sun_el):
    """The march's orders >= 2 source J (at its own nodes: the ground, a whole-degree
    sun, node directions) against this file's sphere quadrature of the same sky
    (converged: 64 and 128 polar nodes per side agree within 0.08 %), 1 %, for
    the default tables; the precompute's own 32 x 12 source nodes were up to
    2.8 % off at 680 nm."""
    from skybake.core.models.bruneton08 import aerial as ap
    m = models.get("bruneton08", presets.load("earth"))
    m.prepare(WL, 0.0)
    e = _density_errors(m, sun_el, ap.density_sources(m.multiple_settings))
    assert np.all(np.abs(e) <= 1e-2), np.round(100 * e, 2)


@pytest.mark.parametrize("el, sun_el, D", [(5.0, 30.0, 1000.0), (1.0, 10.0, 30000.0),
                                           (30.0, 60.0, 100.0)])
def test_against_an_independent_march(earth, el, sun_el, D):
    v, s = _dir(el, 30.0), _dir(sun_el, 180.0)
    T, S, S1 = earth.aerial(v[None], [D], s, 0.0, WL)
    T_o, S_o, S1_o = _oracle(earth, v, s, [D])
    np.testing.assert_allclose(T[0, 0], T_o[0], rtol=1e-3)
    np.testing.assert_allclose(S1[0, 0], S1_o[0], rtol=5e-3)
    np.testing.assert_allclose(S[0, 0], S_o[0], rtol=1e-2)


def _horizon_sweep(preset, sun_el, alt):
    m = models.get("bruneton08", presets.load(preset), **SMALL)
    sun = _dir(sun_el, 120.0)
    el = np.linspace(-3.0, 3.0, 241)
    v = np.array([_dir(e, 0.0) for e in el])
    T, S, _ = m.aerial(v, [1000.0, 5000.0], sun, alt, WL)     # in front of the ground
    assert np.all(S >= 0) and np.all((T >= 0) & (T <= 1))
    # no step: the second difference along elevation stays small against the values
    for k in range(2):
        for w in range(len(WL)):
            y = S[:, k, w]
            jump = np.abs(np.diff(y, 2)).max()
            assert jump < 0.02 * y.max(), (preset, sun_el, k, w, jump / y.max())


def test_smooth_and_non_negative_across_the_horizon():
    _horizon_sweep("earth", 15.0, 500.0)


@pytest.mark.slow
@pytest.mark.parametrize("preset, sun_el", [
    ("earth", -4.0), ("mars", 10.0),
    pytest.param("earth-hazy", 15.0, marks=pytest.mark.xfail(
        reason="measured: a 4.1 % second difference at 5 km, 550 nm (small test tables)")),
    pytest.param("earth-hazy", -2.0, marks=pytest.mark.xfail(
        reason="measured: 2.9 % at 5 km, 550 nm (small test tables)"))])
def test_smooth_across_the_horizon_in_haze_twilight_and_on_mars(preset, sun_el):
    _horizon_sweep(preset, sun_el, 500.0)


def test_a_model_without_the_capability_refuses():
    m = models.get("preetham99", presets.load("earth"))
    assert not type(m).capabilities.aerial_perspective
    with pytest.raises(UnsupportedCase, match=r"preetham99.*aerial perspective"):
        m.aerial([[0.0, 1.0, 0.0]], [1000.0], _dir(30.0, 0.0))
    from skybake.core.aerial import aerial
    with pytest.raises(UnsupportedCase, match="preetham99"):
        aerial(BakeRequest(model="preetham99", sun_elevation_deg=30.0, sun_azimuth_deg=0.0),
               [[0.0, 1.0, 0.0]], [1000.0])


#: View elevations, sun elevations (by day, in twilight) and distances of the slow sweep.
SWEEP_ELS = (-10.0, -1.0, 0.5, 5.0, 40.0, 90.0)
DAY, TWILIGHT = (90.0, 30.0, 5.0), (-3.0, -6.0)
SWEEP = [(el, sun) for el in SWEEP_ELS for sun in DAY + TWILIGHT]
SWEEP_D = (100.0, 3000.0, 100000.0, 300000.0)
_OFF = "measured outside the target (README, Aerial perspective): "


def _sweep_case(model, el, sun_el, alt=1000.0):
    """One case of the sweep: the distances (``SWEEP_D``, stopped short of the ground
    on a ray that meets it), then (T, S, single S) (M, W) of the model and of
    :func:`_oracle`, view at azimuth 30 deg, sun at 180 deg."""
    r0 = model.atmosphere.bottom_radius_m + alt
    v, s = _dir(el, 30.0), _dir(sun_el, 180.0)
    D = np.array(SWEEP_D)
    disc = (r0 * v[2]) ** 2 - alt * (2 * r0 - alt)
    if v[2] < 0 and disc >= 0:                      # the ray meets the ground
        D = np.unique(np.minimum(D, 0.999 * (-r0 * v[2] - np.sqrt(disc))))
    T, S, S1 = model.aerial(v[None], D, s, alt, WL)
    return D, (T[0], S[0], S1[0]), _oracle(model, v, s, D, alt=alt)


@pytest.mark.slow
@pytest.mark.parametrize("preset, suns", [
    ("earth", DAY),
    pytest.param("earth", TWILIGHT, marks=pytest.mark.xfail(
        reason=_OFF + "up to 2.3 % on rays within 1 deg of the horizon past 100 km with the "
               "sun 6 deg down, where the tie to the tables' orders >= 2 decides")),
    pytest.param("earth-hazy", DAY, marks=pytest.mark.xfail(
        reason=_OFF + "up to 6.3 % at 440 nm on rays that graze the ground (-1 deg from "
               "1 km), where the sky's own tables are 5.3 % below the Monte Carlo arbiter "
               "(the march 1.6 %); elsewhere within 2 %")),
    pytest.param("mars", DAY, marks=pytest.mark.xfail(reason=_OFF + "up to 1.02 %"))])
def test_sweep_against_the_independent_march(preset, suns):
    """Distances 100 m - 300 km, view elevations -10..90 deg (a 1 km camera: on a
    ray below the horizon the distances stop short of the ground), the default
    tables: T within 0.1 %, S within 1 % (the cases outside are listed)."""
    m = models.get("bruneton08", presets.load(preset))
    bad = []
    for el, sun_el in [(e, s) for e in SWEEP_ELS for s in suns]:
        D, (T, S, _), (T_o, S_o, _) = _sweep_case(m, el, sun_el)
        eT = np.abs(T / T_o - 1).max(axis=1)
        eS = np.abs(S / np.maximum(S_o, 1e-30) - 1).max(axis=1)
        bad += [(el, sun_el, round(d), round(100 * a, 3), round(100 * b, 2))
                for d, a, b in zip(D, eT, eS, strict=True) if a > 1e-3 or b > 1e-2]
    assert not bad, f"{preset}: (el, sun, D, T err %, S err %) outside: {bad}"


def test_moonlit_night_is_the_moon_through_the_same_tables(tmp_path):
    """At night the in-scatter is the Moon's (E_moon / E_sun times the model's
    scattering with the Moon as the source), and a point at the top of the
    atmosphere gives the bake's moonlit sky."""
    import datetime as dt

    from skybake.core.aerial import aerial
    from skybake.core.aerial.physics import aerial_model
    from skybake.core.nightlight import moonlight
    when = dt.datetime(2026, 12, 24, 23, 0, tzinfo=dt.UTC)     # sun far down, Moon at 61 deg
    req = BakeRequest(when=when, wavelengths_nm=WL, model_options=SMALL, night="off",
                      stars="off", cache_dir=str(tmp_path))
    v = np.array([_dir(e, a) for e in (1.0, 20.0, 70.0) for a in (0.0, 120.0)])
    res = aerial(req, v, [1.0e7])
    assert res.lights == ("moon",)
    model, p = aerial_model(req)
    moon_dir = np.asarray(p.night.moon_direction)
    ratio = moonlight.spectral_irradiance_for(p.night.moon, WL, model.solar_irradiance) / \
        model.solar_irradiance(WL)
    L = model.radiance(v, moon_dir, 0.0, WL, ground=False) * ratio
    np.testing.assert_allclose(res.inscatter[:, 0], L, rtol=5e-3)
    assert np.all(res.inscatter_rgb > 0)


def test_the_reference_declares_it_and_meets_its_own_sky():
    m = models.get("reference", presets.load("earth"), ray_samples=32, use_cache=False,
                   multiple_settings=dict(n_r=8, n_mu=32, n_mu_s=16, n_nu=8, max_orders=4,
                                          ray_samples=8, density_theta=12, density_phi=8))
    assert type(m).capabilities.aerial_perspective
    sun = _dir(25.0, 180.0)
    v = np.array([_dir(e, a) for e in (1.0, 15.0, 80.0) for a in (0.0, 170.0)])
    T, S, S1 = m.aerial(v, [500.0, 1.0e7], sun, 0.0, WL)
    L = m.radiance(v, sun, 0.0, WL, ground=False)
    np.testing.assert_allclose(S[:, 1], L, rtol=5e-3)
    assert np.all(S1 <= S) and np.all(S[:, 0] < S[:, 1])


@pytest.mark.parametrize("preset", ["earth", "earth-hazy", "mars"])
def test_transmittance_against_the_density_quadrature(preset):
    """T against ``column_along`` (graded Gauss-Legendre cut at the profiles' kinks),
    rays from 1 km up at -1..90 deg to 300 km or the top: within 0.01 %."""
    from skybake.core.geometry import distance_to_top
    from skybake.core.medium.transmittance import column_along
    m = models.get("bruneton08", presets.load(preset), **SMALL)
    atm = m.atmosphere
    ext = atm.coefficients(WL).extinction
    r0 = atm.bottom_radius_m + 1000.0
    for el in (-1.0, 0.0, 0.5, 2.0, 5.0, 40.0, 90.0):
        v = _dir(el, 0.0)
        D = np.minimum([100.0, 3000.0, 3.0e4, 1.0e5, 3.0e5],
                       0.999999 * distance_to_top(r0, v[2], atm.top_radius_m))
        T, _, _ = m.aerial(v[None], D, _dir(30.0, 180.0), 1000.0, WL)
        col = column_along(atm, np.full(D.shape, r0), np.full(D.shape, v[2]), D, n=24,
                           segments=6)
        np.testing.assert_allclose(T[0], np.exp(-(col.T @ ext)), rtol=1e-4)
