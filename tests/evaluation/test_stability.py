"""Property-based stability suite (hypothesis) for every sky model.

Domain: sun elevation -20..90 deg, observer altitude 0..200 km, all
densities scaled 0..100x (``atm.with_scaled``), aerosol phase replaced by
Henyey-Greenstein(g), g in 0..0.999, wavelengths 360..830 nm, view
directions anywhere, exactly the horizon (elevation 0 and the geometric
horizon of the observer), the zenith and the nadir included.

Properties:

* every model: radiance finite and >= 0, solar transmittance in [0, 1]
  (or a declared refusal, ``UnsupportedCase``);
* ``core.medium.transmittance``: transmittance in [0, 1], optical depth
  non-decreasing with path length, transmittance to the top non-increasing
  as the ray tilts towards the horizon (longer path); the same for every
  model's ``transmittance`` as the sun sinks;
* Bruneton 08 on both sides of the horizon close to the reference (both
  with the same orders >= 2 table, so the difference is Bruneton's
  single-scattering table and its no-interpolation-across-the-horizon rule),
  and no seam: the ratio to the reference does not change as the view
  closes on the horizon. Two known departures are pinned as strict
  expected failures: a dark band below the horizon for observers 1-200 m
  up, and a too-bright low sky towards a setting sun for raised observers;
* float32 tables within 2^-23 (relative) of float64: the tables are
  computed in float64 and only stored in float32 (rounding 2^-24 per
  texel), and interpolation with non-negative weights of non-negative
  texels keeps that relative bound;
* convergence: more table resolution brings Bruneton 08 closer to the
  reference; every extra scattering order adds light, and less than the
  order before.

Profiles: ``ci`` (default: few examples, no shrinking, deterministic) and
``thorough`` (``SKYBAKE_HYPOTHESIS=thorough``). Tests marked ``slow`` run
only with ``-m slow`` or ``SKYBAKE_SLOW=1``. Precomputed models use the
small tables of ``skybake.evaluation.runner.FAST_OPTIONS`` and never the disk cache.

"Seed paper": [Lopes] in docs/references.md, the survey whose models
Skybake implements; its equations are cited as "seed eq. N".
"""
import itertools
import math
import os
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st

from skybake.core import models
from skybake.core.geometry import distance_to_bottom, distance_to_top, horizon_mu, intersects_ground
from skybake.core.medium import phase, presets
from skybake.core.medium.transmittance import optical_depth, transmittance_to_top
from skybake.core.models import UnsupportedCase
from skybake.core.models.bruneton08 import TableSettings
from skybake.evaluation import runner, scenes, stability

_HEALTH = [HealthCheck.too_slow, HealthCheck.function_scoped_fixture,
           HealthCheck.filter_too_much, HealthCheck.data_too_large]
settings.register_profile("ci", max_examples=6, deadline=None, derandomize=True, database=None,
                          phases=(Phase.explicit, Phase.generate),
                          suppress_health_check=_HEALTH)
settings.register_profile("thorough", max_examples=150, deadline=None,
                          suppress_health_check=_HEALTH)
_PROFILE_NAME = os.environ.get("SKYBAKE_HYPOTHESIS", "ci")
if _PROFILE_NAME not in ("ci", "thorough"):
    raise ValueError(f"SKYBAKE_HYPOTHESIS={_PROFILE_NAME!r}: allowed values are 'ci', 'thorough'")
PROFILE = settings.get_profile(_PROFILE_NAME)
THOROUGH = _PROFILE_NAME == "thorough"


def profile(n_ci):
    """The active profile, with ``n_ci`` examples in the ci profile."""
    return settings(PROFILE, max_examples=PROFILE.max_examples if THOROUGH else n_ci)


@pytest.fixture(autouse=True)
def _slow_gate(request):
    if request.node.get_closest_marker("slow") is None:
        return
    expr = request.config.getoption("markexpr", "") or ""
    if "slow" not in expr.replace("not slow", "") and not os.environ.get("SKYBAKE_SLOW"):
        pytest.skip("slow: run with -m slow or SKYBAKE_SLOW=1")


WL3 = (440.0, 550.0, 680.0)
EARTH = presets.load("earth").with_turbidity(2.0)
R_BOTTOM = EARTH.bottom_radius_m
ALL_MODELS = models.names()


def _dir(el_deg, az_deg=0.0):
    e, a = np.radians(el_deg), np.radians(az_deg)
    return np.array([np.cos(e) * np.sin(a), np.cos(e) * np.cos(a), np.sin(e)])


def atmosphere(scale=1.0, g=None, base=EARTH):
    atm = base
    if g is not None:
        atm = stability.with_aerosol_phase(atm, phase.HenyeyGreenstein(g))
    if scale != 1.0:
        atm = atm.with_scaled(scale)
    return atm


def special_views(altitude_m, sun):
    """Zenith, nadir, elevation 0, the geometric horizon, the sun, the antisun."""
    mu_h = float(horizon_mu(R_BOTTOM + altitude_m, R_BOTTOM))
    h = np.sqrt(1.0 - mu_h * mu_h)
    return np.array([[0.0, 0.0, 1.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0], [0.0, -1.0, 0.0],
                     [h, 0.0, mu_h], [-h, 0.0, mu_h], sun, -sun])


# -- strategies --------------------------------------------------------------------

sun_elevations = st.one_of(st.sampled_from([-20.0, 0.0, 90.0]), st.floats(-20.0, 90.0))
altitudes = st.one_of(st.sampled_from([0.0, 60_000.0, 200_000.0]), st.floats(0.0, 200_000.0))
scales = st.one_of(st.sampled_from([0.0, 1.0, 100.0]), st.floats(0.0, 100.0))
gs = st.one_of(st.sampled_from([0.0, 0.99, 0.999]), st.floats(0.0, 0.999))
wavelengths = st.one_of(
    st.sampled_from([(360.0,), (830.0,), (360.0, 830.0)]),
    st.lists(st.floats(360.0, 830.0), min_size=1, max_size=3, unique=True).map(
        lambda w: tuple(sorted(w))).filter(lambda w: len(w) < 2 or min(np.diff(w)) > 1e-6))
unit_vectors = st.tuples(st.floats(-1, 1), st.floats(-1, 1), st.floats(-1, 1)).filter(
    lambda v: 1e-3 < math.sqrt(v[0] ** 2 + v[1] ** 2 + v[2] ** 2)).map(
    lambda v: np.asarray(v) / np.linalg.norm(v))


# -- 1. every model: finite, non-negative, transmittance in [0, 1] ---------------

#: Analytic fits driven by the turbidity alone (not by the densities).
FITTED_TO_TURBIDITY = ("preetham99", "hosek12")
#: Daylight skies given by photometry (a standard, measured irradiances), not by the densities.
PHOTOMETRIC = ("cie2003", "perez93")


_MODELS = {}


def fast_model(name, scale=1.0, g=None):
    """Model ``name`` (FAST_OPTIONS) for atmosphere(scale, g), kept for reuse (tables in memory)."""
    key = (name, scale, g)
    if key not in _MODELS:
        if len(_MODELS) > 24:
            _MODELS.clear()
        _MODELS[key] = models.get(name, atmosphere(scale, g), **runner.fast_options(name))
    return _MODELS[key]


def _refusal(name, scale, exc):
    """A declared refusal, or the known vacuum ValueError of the turbidity fits (pinned in
    test_turbidity_models_reject_vacuum: no molecules, no turbidity)."""
    return isinstance(exc, UnsupportedCase) or (
        scale == 0.0 and name in FITTED_TO_TURBIDITY and "turbidity" in str(exc))


def _check_model(name, sun_el, alt, scale, g, wl, extra_view):
    sun = _dir(sun_el, 30.0)
    views = np.concatenate([special_views(alt, sun), extra_view[None, :]])
    try:
        m = fast_model(name, scale, g)
        L = m.radiance(views, sun, alt, wl)
    except ValueError as e:
        if _refusal(name, scale, e):
            return None
        raise
    assert L.shape == (views.shape[0], len(wl))
    assert np.all(np.isfinite(L)), (name, L)
    assert np.all(L >= 0.0), (name, L.min())
    if scale == 0.0 and name not in FITTED_TO_TURBIDITY + PHOTOMETRIC:
        # no atmosphere: nothing scatters; only the ground (lit by the bare sun) is seen
        up = views[:, 2] > 1e-9
        assert np.all(L[up] == 0.0), (name, L[up])
    try:
        T = m.transmittance(sun, alt, wl)
    except UnsupportedCase:
        return L
    assert T.shape == (len(wl),)
    assert np.all(np.isfinite(T)) and np.all(T >= 0.0) and np.all(T <= 1.0 + 1e-12), (name, T)
    return L


@pytest.mark.parametrize("name", ALL_MODELS)
@profile(5)
@given(sun_el=sun_elevations, alt=altitudes, scale=scales, g=gs, wl=wavelengths,
       extra_view=unit_vectors)
def test_radiance_finite_and_non_negative(name, sun_el, alt, scale, g, wl, extra_view):
    _check_model(name, sun_el, alt, scale, g, wl, extra_view)


@pytest.mark.parametrize("name", [n for n in ("preetham99",) if n in ALL_MODELS])
def test_turbidity_models_reject_vacuum(name):
    """Found by hypothesis: with every density x 0 the turbidity (tau_m + tau_a) / tau_m is
    0/0; the turbidity-driven fits raise a ValueError naming it (not UnsupportedCase)."""
    with pytest.raises(ValueError, match="turbidity"):
        fast_model(name, 0.0).radiance(np.array([[0.0, 0.0, 1.0]]), _dir(30.0), 0.0, WL3)


# Corners of the domain, pinned as regular tests (every model).
CORNERS = [
    # sun_el, alt, scale, g (None: the preset's Cornette-Shanks), wl
    (90.0, 0.0, 1.0, None, WL3),          # sun at the zenith
    (0.0, 0.0, 1.0, None, WL3),           # sun on the horizon
    (-20.0, 0.0, 1.0, None, WL3),         # night
    (30.0, 200_000.0, 1.0, None, WL3),    # observer in space
    (30.0, 60_000.0, 1.0, None, WL3),     # observer exactly at the top
    (30.0, 0.0, 0.0, None, WL3),          # vacuum
    (30.0, 0.0, 100.0, None, WL3),        # 100x denser
    (30.0, 0.0, 1.0, 0.999, WL3),         # HG g = 0.999
    (5.0, 0.0, 100.0, 0.999, (360.0, 830.0)),
]


@pytest.mark.parametrize("name", ALL_MODELS)
@pytest.mark.parametrize("case", CORNERS, ids=["zenith-sun", "horizon-sun", "night", "space",
                                               "top", "vacuum", "dense", "g0.999", "stiff-mix"])
def test_domain_corners(name, case):
    _check_model(name, *case, extra_view=_dir(-0.0, 200.0))


# -- 2. transmittance -------------------------------------------------------------

@profile(30)
@given(alt=altitudes, mu=st.floats(-1.0, 1.0), scale=scales, d1=st.floats(0.0, 1.0),
       d2=st.floats(0.0, 1.0))
def test_optical_depth_grows_with_path_length(alt, mu, scale, d1, d2):
    atm = atmosphere(scale)
    r = R_BOTTOM + alt
    d1, d2 = sorted((d1, d2))
    # the ray's whole length in the atmosphere (to the ground or out of the top)
    D = float(distance_to_bottom(r, mu, R_BOTTOM)) if intersects_ground(r, mu, R_BOTTOM) \
        else float(distance_to_top(r, mu, atm.top_radius_m))
    D = D if np.isfinite(D) else 0.0
    t1 = optical_depth(atm, r, mu, d1 * D, WL3)
    t2 = optical_depth(atm, r, mu, d2 * D, WL3)
    assert np.all(np.isfinite(t1)) and np.all(t1 >= 0.0)
    assert np.all(t2 >= t1 * (1 - 1e-9) - 1e-12)
    T1, T2 = np.exp(-t1), np.exp(-t2)
    assert np.all((0.0 <= T2) & (T2 <= T1) & (T1 <= 1.0))


@profile(30)
@given(alt=altitudes, mu1=st.floats(-1.0, 1.0), mu2=st.floats(-1.0, 1.0), scale=scales)
def test_transmittance_to_top_non_increasing_towards_horizon(alt, mu1, mu2, scale):
    atm = atmosphere(scale)
    r = R_BOTTOM + alt
    lo, hi = sorted((mu1, mu2))
    T_lo = transmittance_to_top(atm, r, lo, WL3)
    T_hi = transmittance_to_top(atm, r, hi, WL3)
    for T in (T_lo, T_hi):
        assert np.all(np.isfinite(T)) and np.all(T >= 0.0) and np.all(T <= 1.0)
    # a more horizontal ray crosses at least as much of every spherical shell
    assert np.all(T_lo <= T_hi * (1 + 1e-9) + 1e-15)


@pytest.mark.parametrize("name", ALL_MODELS)
@profile(4)
@given(alt=st.one_of(st.just(0.0), st.floats(0.0, 200_000.0)), e1=st.floats(-20.0, 90.0),
       e2=st.floats(-20.0, 90.0), scale=st.one_of(st.just(1.0), scales))
def test_model_transmittance_non_increasing_as_sun_sinks(name, alt, e1, e2, scale):
    lo, hi = sorted((e1, e2))
    try:
        m = fast_model(name, scale)
        T_lo = m.transmittance(_dir(lo), alt, WL3)
        T_hi = m.transmittance(_dir(hi), alt, WL3)
    except ValueError as e:
        if _refusal(name, scale, e):
            return
        raise
    for T in (T_lo, T_hi):
        assert np.all(np.isfinite(T)) and np.all((T >= 0.0) & (T <= 1.0 + 1e-12)), (name, T)
    assert np.all(T_lo <= T_hi * (1 + 1e-9) + 1e-15), (name, lo, hi, T_lo, T_hi)


def test_transmittance_closed_form_constant_density():
    """Vertical ray through a constant layer: T = exp(-sigma H) exactly (seed eq. 1)."""
    from skybake.core.medium import spectra
    from skybake.core.medium.atmosphere import constant_profile, make_constituent
    H = 8000.0
    c = make_constituent("slab", "molecules", constant_profile(H),
                         scattering=spectra.Constant(1e-5), phase=phase.Rayleigh())
    atm = replace(EARTH, constituents=(c,), _hash=[])
    T = transmittance_to_top(atm, R_BOTTOM, 1.0, WL3)
    assert np.allclose(T, np.exp(-1e-5 * H), rtol=1e-9)


# -- 3. horizon: Bruneton 08 against the reference on both sides --------------------

#: Orders >= 2 shared by both models (identical tables), so only single scattering differs.
MATCHED_MS = TableSettings(n_r=8, n_mu=16, n_mu_s=8, n_nu=4, ray_samples=8, density_theta=8,
                           density_phi=4, max_orders=3, dtype="float64")
COARSE = replace(MATCHED_MS, ray_samples=32)
MEDIUM = TableSettings(n_r=16, n_mu=64, n_mu_s=32, n_nu=8, max_orders=3, dtype="float64")
#: Bound of |L_bruneton - L_ref| / L_ref within 1e-6 (in mu) of the horizon with the MEDIUM
#: tables, observer 0-20 km, sun from SUN_MIN_DEG to 60 deg (largest seen in 300 random
#: cases: 0.8 %, at 13 km with the sun at -3 deg).
HORIZON_TOL = 0.03
SUN_MIN_DEG = -6.0
LOW_OBSERVER_M = 0.0


@pytest.fixture(scope="module")
def matched():
    if not {"bruneton08", "reference"} <= set(ALL_MODELS):
        pytest.skip("needs bruneton08 and reference")
    ref = models.get("reference", EARTH, ray_samples=64, multiple_settings=MATCHED_MS,
                     use_cache=False)
    coarse = models.get("bruneton08", EARTH, settings=COARSE, multiple_settings=MATCHED_MS,
                        use_cache=False)
    medium = models.get("bruneton08", EARTH, settings=MEDIUM, multiple_settings=MATCHED_MS,
                        use_cache=False)
    for m in (ref, coarse, medium):
        m.tables(WL3)
    return ref, coarse, medium


def _horizon_views(alt, az_deg, dmu):
    mu_h = float(horizon_mu(R_BOTTOM + alt, R_BOTTOM))
    out = []
    for d in (dmu, -dmu):
        mu = mu_h + d
        s = math.sqrt(1 - mu * mu)
        a = math.radians(az_deg)
        out.append([s * math.sin(a), s * math.cos(a), mu])
    return np.array(out)


def _horizon_check(matched, alt, sun_el, az):
    ref, _, medium = matched
    sun = _dir(sun_el, 0.0)
    v = _horizon_views(alt, az, 1e-6)
    Lr = ref.radiance(v, sun, alt, WL3)
    Lb = medium.radiance(v, sun, alt, WL3)
    assert np.all(Lr > 0)
    rel = np.abs(Lb - Lr) / Lr
    assert np.all(rel < HORIZON_TOL), (alt, sun_el, az, rel)
    return rel


@profile(6)
@given(alt=st.one_of(st.just(0.0), st.floats(0.0, 300.0), st.floats(LOW_OBSERVER_M, 20_000.0)),
       sun_el=st.floats(SUN_MIN_DEG, 60.0), az=st.floats(0.0, 180.0))
def test_bruneton_horizon_close_to_reference(matched, alt, sun_el, az):
    _horizon_check(matched, alt, sun_el, az)


@pytest.mark.parametrize("alt,sun_el,az", [(0.0, 0.0, 0.0), (0.0, 3.0, 57.0), (0.0, -3.0, 0.0),
                                           (10_000.0, -3.0, 57.0), (2_000.0, 0.0, 180.0),
                                           (12_739.0, -2.34, 3.0), (LOW_OBSERVER_M, 10.0, 0.0)])
def test_bruneton_horizon_pinned(matched, alt, sun_el, az):
    _horizon_check(matched, alt, sun_el, az)


@pytest.mark.parametrize("alt,sun_el,az", [(1.0, 10.0, 0.0), (10.0, 30.0, 90.0),
                                           (55.0, 50.73, 6.0), (3_000.0, 1.0, 0.0)])
def test_bruneton_low_observer_and_setting_sun(matched, alt, sun_el, az):
    """Once found by hypothesis: from 1-200 m up the sky just above the horizon was
    20-75 % too dark (the sky half's horizon node was classed as a ground ray), and
    towards a setting sun from 0.5-3 km up 15-60 % too bright (mu_s interpolation);
    both fixed, now as close as elsewhere."""
    _horizon_check(matched, alt, sun_el, az)


@pytest.mark.parametrize("alt", [500.0, 1_000.0])
def test_bruneton_setting_sun_from_above_the_ground_matches_the_exact_single_integral(alt):
    """Towards a sun on the horizon from 0.5-1 km up, looking 1e-6 above the
    horizon. Below 8 deg of sun elevation the engine integrates single scattering
    for the bake's own sun and disc (core/models/bruneton08/camera.py). The
    yardstick is the disc-sun quadrature of evaluation.montecarlo_single, which
    reads none of the tables (engine, these settings: 0.7-3.1 % from it); the
    reference solver's disc mean (core/models/reference.py) is tested against
    the same quadrature in tests/core/models/test_reference_disc.py."""
    from skybake.evaluation.montecarlo_optics import Medium
    from skybake.evaluation.montecarlo_single import disc_quadrature, single_and_ground
    v = _horizon_views(alt, 0.0, 1e-6)[:1]
    sun = _dir(0.0, 0.0)
    med = Medium.from_atmosphere(EARTH, WL3)
    x0 = np.tile([0.0, 0.0, EARTH.bottom_radius_m + alt], (v.shape[0], 1))
    suns, w = disc_quadrature(sun, EARTH.sun_angular_radius_rad, 2, 4)
    exact = single_and_ground(med, x0, v, suns, w, nodes=8, ground=False)[0] * med.solar
    single = models.get("bruneton08", EARTH, settings=replace(MEDIUM, max_orders=1),
                        multiple_settings=replace(MATCHED_MS, max_orders=1), use_cache=False)
    L = single.radiance(v, sun, alt, WL3, ground=False)
    assert np.all(exact > 0)
    assert np.all(np.abs(L / exact - 1) < 0.04), L / exact


def test_bruneton_horizon_no_seam(matched):
    """Sweeping mu through the horizon, Bruneton follows the reference's own jump."""
    ref, _, medium = matched
    alt, sun = 10_000.0, _dir(10.0)
    v = np.concatenate([_horizon_views(alt, 40.0, d) for d in (1e-3, 1e-4, 1e-5, 1e-6)])
    Lr, Lb = ref.radiance(v, sun, alt, WL3), medium.radiance(v, sun, alt, WL3)
    ratio = Lb / Lr
    assert np.all(np.abs(ratio - 1) < HORIZON_TOL)
    # no bright or dark line: the ratio barely changes as the ray closes on the horizon
    assert np.ptp(ratio[0::2, 1]) < 0.02 and np.ptp(ratio[1::2, 1]) < 0.02


# -- 4. float32 vs float64 tables ---------------------------------------------------

F32_BOUND = 2.0 ** -23


@pytest.fixture(scope="module")
def dtype_pair():
    if "bruneton08" not in ALL_MODELS:
        pytest.skip("needs bruneton08")
    fo = runner.FAST_OPTIONS["bruneton08"]
    out = []
    for dt in ("float32", "float64"):
        out.append(models.get("bruneton08", EARTH, settings=dict(fo["settings"], dtype=dt),
                              multiple_settings=dict(fo["multiple_settings"], dtype=dt),
                              use_cache=False))
    for m in out:
        m.tables(WL3)
    return out


@profile(10)
@given(sun_el=sun_elevations, alt=altitudes, view=unit_vectors)
def test_float32_tables_within_bound_of_float64(dtype_pair, sun_el, alt, view):
    b32, b64 = dtype_pair
    sun = _dir(sun_el, 75.0)
    v = np.concatenate([special_views(alt, sun), view[None, :]])
    a = b32.radiance(v, sun, alt, WL3)
    b = b64.radiance(v, sun, alt, WL3)
    assert np.all(np.abs(a - b) <= F32_BOUND * np.abs(b) + 1e-300), np.max(np.abs(a - b) / b)


def test_float32_tables_are_float32(dtype_pair):
    b32, b64 = dtype_pair
    t32, t64 = b32.tables(WL3), b64.tables(WL3)
    assert t32.single.dtype == np.float32 and t64.single.dtype == np.float64
    assert np.all(t64.single >= 0) and np.all(t64.multiple >= 0)     # premise of the bound


# -- 5. convergence -----------------------------------------------------------------

def _conv_views():
    return scenes.direction_set(40, (-1.0, 0.5, 3.0), 8)


def _rel_rms(L, R):
    return float(np.sqrt(np.sum((L - R) ** 2) / np.sum(R * R)))


def test_table_refinement_approaches_reference(matched):
    ref, coarse, medium = matched
    v = _conv_views()
    for alt, el in ((0.0, 30.0), (5_000.0, 5.0)):
        sun = _dir(el)
        Lr = ref.radiance(v, sun, alt, WL3)
        e_c = _rel_rms(coarse.radiance(v, sun, alt, WL3), Lr)
        e_m = _rel_rms(medium.radiance(v, sun, alt, WL3), Lr)
        assert e_m < e_c, (alt, el, e_c, e_m)
        assert e_m < 0.05


def _orders_model(n, scale=1.0, tail=False):
    s = replace(MATCHED_MS, max_orders=n, extrapolate_tail=tail)
    return models.get("bruneton08", atmosphere(scale), settings=s, multiple_settings=s,
                      use_cache=False)


@pytest.fixture(scope="module")
def order_series():
    if "bruneton08" not in ALL_MODELS:
        pytest.skip("needs bruneton08")
    v = _conv_views()
    sun = _dir(20.0)
    return [_orders_model(n).radiance(v, sun, 0.0, WL3) for n in (1, 2, 3, 4)]


def test_each_order_adds_light(order_series):
    for a, b in itertools.pairwise(order_series):
        assert np.all(b >= a * (1 - 1e-12))


def test_orders_contribute_less_and_less(order_series):
    inc = [float(np.sum(b - a)) for a, b in itertools.pairwise(order_series)]
    assert all(x > 0 for x in inc)
    assert inc[1] < inc[0] and inc[2] < inc[1], inc


@pytest.mark.slow
def test_tail_extrapolation_approaches_many_orders():
    v, sun = _conv_views(), _dir(20.0)
    many = _orders_model(10).radiance(v, sun, 0.0, WL3)
    plain = _orders_model(3).radiance(v, sun, 0.0, WL3)
    tail = _orders_model(3, tail=True).radiance(v, sun, 0.0, WL3)
    assert _rel_rms(tail, many) < _rel_rms(plain, many)


@pytest.mark.slow
def test_dense_atmosphere_needs_more_orders():
    used = []
    for scale in (1.0, 10.0):
        s = replace(MATCHED_MS, max_orders=30, order_tolerance=1e-3, extrapolate_tail=False)
        m = models.get("bruneton08", atmosphere(scale), settings=s, multiple_settings=s,
                       use_cache=False)
        used.append(m.tables(WL3).orders_used)
    assert used[1] > used[0], used


@pytest.mark.slow
@pytest.mark.parametrize("alt,el", [(0.0, 60.0), (0.0, 3.0), (10_000.0, -4.0)])
def test_refinement_sequence_exhaustive(alt, el):
    """Three single-table resolutions, each closer to the reference than the last."""
    ref = models.get("reference", EARTH, ray_samples=96, multiple_settings=MATCHED_MS,
                     use_cache=False)
    v, sun = _conv_views(), _dir(el)
    Lr = ref.radiance(v, sun, alt, WL3)
    errs = []
    for n in (1, 2, 4):
        s = TableSettings(n_r=8 * n, n_mu=16 * n, n_mu_s=8 * n, n_nu=4 * n, max_orders=3,
                          dtype="float64")
        b = models.get("bruneton08", EARTH, settings=s, multiple_settings=MATCHED_MS,
                       use_cache=False)
        errs.append(_rel_rms(b.radiance(v, sun, alt, WL3), Lr))
    assert errs[0] > errs[1] > errs[2], errs
