"""The Monte Carlo reference solver (skybake.evaluation.montecarlo): closed forms,
energy conservation, a published discrete-ordinates solver, convergence, seeds."""
import numpy as np
import pytest

from skybake.core.geometry import distance_to_top
from skybake.core.medium import atmosphere as A
from skybake.core.medium import phase, spectra
from skybake.evaluation.montecarlo import CATEGORIES, MonteCarloSolver
from skybake.evaluation.montecarlo_optics import Medium, PhaseSampler, sun_optical_depth

PLANE = 1e9          # planet radius (m) that makes the spherical code plane-parallel


def layer(sca, absorb=0.0, top=8000.0, radius=PLANE, albedo=0.0, profile=None, ph=None):
    """One constituent (Rayleigh unless ``ph``) over a Lambertian ground, unit solar spectrum."""
    c = A.Constituent("gas", "molecules", profile or A.constant_profile(top + 1.0),
                      spectra.Constant(sca), spectra.Constant(absorb), ph or phase.Rayleigh())
    return A.Atmosphere("test", radius, radius + top, (c,), spectra.Constant(albedo),
                        spectra.Constant(1.0))


def dirs(mu, az):
    mu, az = np.broadcast_arrays(np.asarray(mu, float), np.asarray(az, float))
    s = np.sqrt(1.0 - mu * mu)
    return np.stack([s * np.cos(az), s * np.sin(az), mu], axis=-1)


# -- single scattering and optical depth: closed forms ---------------------------------------

def test_single_scattering_of_a_homogeneous_slab_is_the_closed_form():
    # Plane-parallel slab of optical thickness tau, seen from below at mu, sun at mu0:
    # L = E p(nu) mu0 / (mu0 - mu) (exp(-tau / mu0) - exp(-tau / mu)).
    tau, Z, mu0 = 0.5, 8000.0, 0.6
    mc = MonteCarloSolver(layer(tau / Z, top=Z), [550.0], sun="point")
    mus = np.array([0.2, 0.5, 0.9, 0.99])
    v = dirs(mus, [0.0, 1.0, 2.5, 3.0])
    s = dirs(mu0, 0.0)
    L1, Lg = mc.deterministic(v, s)
    want = phase.Rayleigh()(v @ s) * mu0 / (mu0 - mus) * (np.exp(-tau / mu0) - np.exp(-tau / mus))
    np.testing.assert_allclose(L1[:, 0], want, rtol=3e-5)     # 1e9 m planet: curvature ~1e-5
    assert np.all(Lg == 0)


def test_single_scattering_with_sun_and_view_at_the_zenith_of_a_sphere():
    # Radial rays: every point sees the whole column, L = E sigma_s p(1) X exp(-sigma_t X),
    # X = H (1 - exp(-top / H)) the vertical column of an exponential profile.
    H, top = 8000.0, 60000.0
    atm = layer(1e-5, absorb=2e-6, top=top, radius=6.36e6, profile=A.exponential_profile(H))
    L1, _ = MonteCarloSolver(atm, [550.0], sun="point").deterministic(
        np.array([[0.0, 0.0, 1.0]]), np.array([0.0, 0.0, 1.0]))
    X = H * (1.0 - np.exp(-top / H))
    assert L1[0, 0] == pytest.approx(phase.Rayleigh()(1.0) * 1e-5 * X * np.exp(-1.2e-5 * X),
                                     rel=1e-9)


def test_optically_thin_single_scattering_is_the_sunlit_length_of_the_ray():
    # sigma -> 0: L = E sigma p(nu) x (length of the view ray outside the Earth's shadow),
    # the shadow being the cylinder of the planet's radius behind it (sun 6 deg down).
    R, top, sig = 6.36e6, 60000.0, 1e-13
    mc = MonteCarloSolver(layer(sig, top=top, radius=R), [550.0], sun="point")
    s = np.array([np.cos(np.radians(-6.0)), 0.0, np.sin(np.radians(-6.0))])
    th = np.radians([10.0, 45.0, 80.0, 88.0])
    v = np.concatenate([dirs(np.cos(th), 0.0), dirs(np.cos(th), np.pi)])
    L1, _ = mc.deterministic(v, s)
    for i, vi in enumerate(v):
        D = float(distance_to_top(R, vi[2], R + top))
        t = (np.arange(200_000) + 0.5) / 200_000 * D
        x = np.array([0.0, 0.0, R]) + t[:, None] * vi
        xs = x @ s
        lit = ~((xs < 0) & (np.linalg.norm(x - xs[:, None] * s, axis=1) < R))
        want = sig * phase.Rayleigh()(vi @ s) * D * lit.mean()
        assert L1[i, 0] == pytest.approx(want, rel=2e-5, abs=1e-6 * sig * D)
    assert np.any(L1[:, 0] == 0) and np.any(L1[:, 0] > 0)       # both lit and dark rays


def test_shadow_ray_optical_depth_matches_closed_forms_and_adaptive_quadrature():
    from scipy.integrate import quad
    R, top = 6.36e6, 60000.0
    ozone = A.Constituent("o3", "absorber", A.tent_profile(10e3, 25e3, 40e3), spectra.Constant(0),
                          spectra.Constant(1e-6), None)
    mie = A.Constituent("mie", "aerosol", A.exponential_profile(1200.0), spectra.Constant(2e-5),
                        spectra.Constant(2e-6), phase.CornetteShanks(0.8))
    atm = A.Atmosphere("t", R, R + top, (mie, ozone), spectra.Constant(0), spectra.Constant(1))
    med = Medium.from_atmosphere(atm, [550.0])
    up = np.array([[0.0, 0.0, R]])
    tau, blocked = sun_optical_depth(med, up, np.array([[0.0, 0.0, 1.0]]))
    want = 2.2e-5 * 1200.0 * (1 - np.exp(-top / 1200.0)) + 1e-6 * 15e3   # tent area 15 km
    assert not blocked[0] and tau[0, 0] == pytest.approx(want, rel=1e-6)
    # a grazing ray from 2 km up, 1 deg below the horizontal (perigee inside the atmosphere)
    x = np.array([[0.0, 0.0, R + 2000.0]])
    s = np.array([[np.cos(np.radians(-1.0)), 0.0, np.sin(np.radians(-1.0))]])
    tau, blocked = sun_optical_depth(med, x, s)
    r0, mu0 = R + 2000.0, s[0, 2]
    D = float(distance_to_top(r0, mu0, R + top))
    peri = -r0 * mu0

    def f(t):
        return float(atm.extinction(np.sqrt(r0 * r0 + 2 * r0 * mu0 * t + t * t) - R, [550.0])[0])

    pts = sorted(p for p in [peri] if 0 < p < D)
    ref = sum(quad(f, a, b, epsabs=0, epsrel=1e-12, limit=400)[0]
              for a, b in zip([0.0] + pts, pts + [D], strict=False))
    assert not blocked[0] and tau[0, 0] == pytest.approx(ref, rel=1e-7)


@pytest.mark.parametrize("ph, mean_cos, mean_cos2", [
    (phase.Rayleigh(), 0.0, 0.4),
    (phase.HenyeyGreenstein(0.8), 0.8, None),
    (phase.CornetteShanks(0.8), None, None),
])
def test_phase_sampling_draws_its_stated_density(ph, mean_cos, mean_cos2):
    rng = np.random.default_rng(7)
    smp = PhaseSampler(ph)
    mu = smp.sample(rng.random(400_000))
    # importance weights p / q average to 1 and give the true moments
    w = ph(mu) / smp.pdf(mu)
    assert np.mean(w) == pytest.approx(1.0, abs=4 * np.std(w) / np.sqrt(w.size))
    m1 = mean_cos if mean_cos is not None else ph.asymmetry
    est = np.mean(w * mu)
    assert est == pytest.approx(m1, abs=4 * np.std(w * mu) / np.sqrt(w.size) + 1e-12)
    if mean_cos2 is not None:
        assert np.mean(mu ** 2) == pytest.approx(mean_cos2, abs=4 * np.std(mu ** 2) / 632)
    # the density integrates to 1 over the sphere
    x, wx = np.polynomial.legendre.leggauss(400)
    assert 2 * np.pi * np.sum(wx * smp.pdf(x)) == pytest.approx(1.0, rel=2e-3)


def test_tabulated_phase_sampler_for_other_phase_functions():
    class Cardioid:
        def __call__(self, c):
            return (1.0 + np.asarray(c)) / (4.0 * np.pi)
    smp = PhaseSampler(Cardioid())
    assert smp.kind == "table"
    mu = smp.sample(np.random.default_rng(3).random(200_000))
    w = Cardioid()(mu) / smp.pdf(mu)
    assert np.mean(w * mu) == pytest.approx(1.0 / 3.0, abs=4 * np.std(w * mu) / 447)


# -- the whole transport -------------------------------------------------------------------

def upward_flux(mc, altitude_m, sun, n_mu=10, n_phi=10, paths=256, seed=3):
    """Upwelling flux (per unit solar irradiance) and its standard error, at altitude_m:
    Gauss-Legendre in mu times uniform azimuths over the downward view directions."""
    x, wx = np.polynomial.legendre.leggauss(n_mu)
    mu, wm = 0.5 * (x + 1.0), 0.5 * wx
    phi = (np.arange(n_phi) + 0.5) * 2 * np.pi / n_phi
    M, PH = np.meshgrid(mu, phi, indexing="ij")
    W = (wm[:, None] * mu[:, None] * np.full(n_phi, 2 * np.pi / n_phi)).ravel()
    res = mc.radiance(dirs(-M.ravel(), PH.ravel()), sun, altitude_m, paths=paths, seed=seed)
    return W @ res.radiance[:, 0], np.sqrt((W ** 2) @ res.stderr[:, 0] ** 2)


def test_conservative_atmosphere_over_a_white_ground_reflects_all_the_sunlight():
    # No absorption, albedo 1, plane-parallel: the upwelling flux at the top is mu0 E.
    mu0, Z = 0.6, 8000.0
    atm = layer(0.5 / 953.0, top=Z, albedo=1.0, profile=A.exponential_profile(1000.0))
    F, se = upward_flux(MonteCarloSolver(atm, [550.0], sun="point"), Z, dirs(mu0, 0.0),
                        paths=1024)
    assert se < 0.006 * mu0
    assert F == pytest.approx(mu0, abs=4 * se)


def disort_rayleigh(tau, omega, albedo, mu0, phis, nquad=16):
    """PythonicDISORT 1.8 (Ho, JOSS 2024) diffuse intensities of a Rayleigh layer."""
    pd = pytest.importorskip("PythonicDISORT")
    leg = np.zeros(nquad)
    leg[0], leg[2] = 1.0, 0.1            # Rayleigh: P(cos) = 1 + P_2(cos) / 2
    mu_arr, _, _, _, u = pd.pydisort(np.array([tau]), np.array([omega]), nquad, leg[None, :],
                                     mu0, 1.0, 0.0, BDRF_Fourier_modes=[albedo])
    return mu_arr, u(0.0, phis), u(tau, phis)


def disort_comparison(paths, n_mu=8, phis=(0.0, np.pi / 2, np.pi), seed=1):
    tau, Z, albedo, mu0, omega = 0.5, 8000.0, 0.3, 0.6, 1.0 - 1e-6
    col = 2000.0 * (1.0 - np.exp(-Z / 2000.0))
    atm = layer(tau / col * omega, absorb=tau / col * (1 - omega), top=Z, albedo=albedo,
                profile=A.exponential_profile(2000.0))
    phis = np.asarray(phis)
    mu_arr, I_top, I_bot = disort_rayleigh(tau, omega, albedo, mu0, phis)
    n2 = mu_arr.size // 2
    up = mu_arr[:n2][-n_mu:]
    mc = MonteCarloSolver(atm, [550.0], sun="point")
    s = dirs(mu0, 0.0)
    z = []
    for alt, sign, I_ref in ((0.0, 1.0, I_bot[n2:][-n_mu:]), (Z, -1.0, I_top[:n2][-n_mu:])):
        v = dirs(sign * np.repeat(up, phis.size), np.tile(phis, up.size))
        res = mc.radiance(v, s, alt, paths=paths, seed=seed)
        z.append((res.radiance[:, 0] - I_ref.ravel()) / res.stderr[:, 0])
        assert np.median(res.stderr[:, 0] / I_ref.ravel()) < 40.0 / np.sqrt(paths)
    return np.concatenate(z)


def test_plane_parallel_limit_agrees_with_discrete_ordinates():
    z = disort_comparison(paths=256, n_mu=4)
    assert np.max(np.abs(z)) < 4.5 and abs(np.mean(z)) < 4.0 / np.sqrt(z.size)


def disort_aerosol(paths, every=8, seed=1, nq=48):
    """Rayleigh (tau 0.1) and Cornette-Shanks g = 0.8 aerosol (tau 0.2, albedo 0.9) mixed
    in one exponential profile over a ground of albedo 0.1, seen from below, against
    PythonicDISORT with ``nq`` streams and as many Legendre moments (0.8^48 = 2e-5)."""
    pd = pytest.importorskip("PythonicDISORT")
    from numpy.polynomial.legendre import legval
    tR, tM, wM, Z, albedo, mu0 = 0.1, 0.2, 0.9, 8000.0, 0.1, 0.5
    col = 2000.0 * (1.0 - np.exp(-Z / 2000.0))
    prof = A.exponential_profile(2000.0)
    cs = phase.CornetteShanks(0.8)
    gas = A.Constituent("r", "molecules", prof, spectra.Constant(tR / col), spectra.Constant(0.0),
                        phase.Rayleigh())
    aer = A.Constituent("m", "aerosol", prof, spectra.Constant(tM * wM / col),
                        spectra.Constant(tM * (1 - wM) / col), cs)
    atm = A.Atmosphere("pp", PLANE, PLANE + Z, (gas, aer), spectra.Constant(albedo),
                       spectra.Constant(1.0))
    x, w = np.polynomial.legendre.leggauss(1000)
    P = np.array([legval(x, np.eye(nq)[n]) for n in range(nq)])
    chi = (P * w * (tR * phase.Rayleigh()(x) + tM * wM * cs(x))).sum(1)
    chi /= chi[0]                                      # Legendre moments, chi_0 = 1
    mu_arr, _, _, _, u = pd.pydisort(np.array([tR + tM]), np.array([(tR + tM * wM) / (tR + tM)]),
                                     nq, chi[None, :], mu0, 1.0, 0.0, BDRF_Fourier_modes=[albedo])
    phis = np.radians([0.0, 10.0, 90.0, 180.0])
    sel = np.arange(nq // 2)[4::every]                 # mu >= 0.05: plane-parallel holds
    I_ref = u(tR + tM, phis)[nq // 2:][sel].ravel()
    v = dirs(np.repeat(mu_arr[:nq // 2][sel], phis.size), np.tile(phis, sel.size))
    res = MonteCarloSolver(atm, [550.0], sun="point").radiance(v, dirs(mu0, 0.0), 0.0,
                                                               paths=paths, seed=seed)
    return (res.radiance[:, 0] - I_ref) / res.stderr[:, 0], res.radiance[:, 0] / I_ref - 1.0


def test_forward_peaked_aerosol_agrees_with_discrete_ordinates():
    z, rel = disort_aerosol(paths=1024)
    assert np.max(np.abs(z)) < 4.5 and abs(np.mean(z)) < 4.0 / np.sqrt(z.size)
    assert np.max(np.abs(rel)) < 0.1


def test_twilight_sampling_mixtures_do_not_change_the_expectation(monkeypatch):
    # The sunlit-piece, first-vertex source and twilight-glow mixtures and the
    # twilight roulette only move samples: with and without them the same
    # twilight sky (sun 3 deg down) within errors.
    from skybake.evaluation import montecarlo as M
    atm = layer(1.2e-5, top=60000.0, radius=6.36e6, albedo=0.3,
                profile=A.exponential_profile(8000.0))
    v = dirs([0.95, 0.5, 0.1], [0.0, 2.0, 0.5])
    s = np.array([np.cos(np.radians(-3.0)), 0.0, np.sin(np.radians(-3.0))])
    a = MonteCarloSolver(atm, [550.0]).radiance(v, s, paths=4096, seed=1)
    monkeypatch.setattr(M, "SUNLIT_SHARE", 0.0)
    monkeypatch.setattr(M, "GUIDE_SHARE", 0.0)
    monkeypatch.setattr(M, "TWILIGHT_ROULETTE_WEIGHT", 1.0)
    monkeypatch.setattr(M.GlowGuide, "source", lambda self, r, mu_s: np.zeros_like(r))
    b = MonteCarloSolver(atm, [550.0]).radiance(v, s, paths=4096, seed=2)
    assert np.all(np.abs(a.radiance - b.radiance) < 4.5 * np.hypot(a.stderr, b.stderr))
    assert np.all(a.stderr < 0.1 * a.radiance)


def test_standard_error_falls_as_one_over_root_n_and_4x_agrees():
    atm = layer(0.3 / 8000.0, top=8000.0, radius=6.36e6, albedo=0.2)
    mc = MonteCarloSolver(atm, [440.0, 680.0])
    v = dirs([0.9, 0.5, 0.1], [0.0, 2.0, 3.0])
    s = dirs(0.5, 0.0)
    a = mc.radiance(v, s, paths=256, seed=11)
    b = mc.radiance(v, s, paths=1024, seed=12)
    ratio = a.stderr / b.stderr
    assert 1.6 < np.mean(ratio) < 2.5
    assert np.all(np.abs(a.radiance - b.radiance) < 4.0 * np.hypot(a.stderr, b.stderr))


def test_seed_reproducibility_and_worker_independence():
    atm = layer(0.3 / 8000.0, top=8000.0, radius=6.36e6, albedo=0.2)
    v = dirs([0.9, 0.3], [0.0, 2.0])
    s = dirs(0.2, 0.0)
    one = MonteCarloSolver(atm, [550.0], chunk=64)
    a = one.radiance(v, s, paths=192, seed=5)
    b = one.radiance(v, s, paths=192, seed=5)
    c = one.radiance(v, s, paths=192, seed=6)
    two = MonteCarloSolver(atm, [550.0], chunk=64, workers=2).radiance(v, s, paths=192, seed=5)
    np.testing.assert_array_equal(a.radiance, b.radiance)
    np.testing.assert_array_equal(a.stderr, b.stderr)
    np.testing.assert_array_equal(a.radiance, two.radiance)
    assert not np.array_equal(a.radiance, c.radiance)
    assert np.all(np.abs(a.radiance - c.radiance) < 5.0 * np.hypot(a.stderr, c.stderr))


def test_parts_add_up_and_max_order_one_is_the_deterministic_part():
    atm = layer(0.3 / 8000.0, top=8000.0, radius=6.36e6, albedo=0.3)
    v = dirs([0.8, -0.5], [0.0, 1.0])                 # a sky ray and a ground ray
    s = dirs(0.5, 0.0)
    res = MonteCarloSolver(atm, [550.0]).radiance(v, s, 100.0, paths=128)
    parts = res.components["single"] + res.components["ground_direct"] + sum(
        res.components[c] for c in CATEGORIES)
    np.testing.assert_allclose(parts, res.radiance, rtol=1e-12)
    assert res.components["ground"][1, 0] > 0 and res.components["ground_direct"][0, 0] == 0
    det = MonteCarloSolver(atm, [550.0], max_order=1).radiance(v, s, 100.0, paths=16)
    np.testing.assert_allclose(det.radiance, res.components["single"] +
                               res.components["ground_direct"], rtol=1e-12)
    assert np.all(det.stderr == 0)
    no_ground = MonteCarloSolver(atm, [550.0]).radiance(v, s, 100.0, paths=128, ground=False)
    assert no_ground.components["ground"][1, 0] == 0 and no_ground.radiance[1, 0] > 0


def test_bad_settings_are_named():
    atm = layer(1e-5)
    with pytest.raises(ValueError, match="sun = 'moon'"):
        MonteCarloSolver(atm, sun="moon")
    with pytest.raises(ValueError, match="max_order = 0"):
        MonteCarloSolver(atm, max_order=0)
    with pytest.raises(ValueError, match="paths = 1"):
        MonteCarloSolver(atm).radiance(dirs([1.0], [0.0]), dirs(1.0, 0.0), paths=1)
    with pytest.raises(ValueError, match="altitude_m = -1"):
        MonteCarloSolver(atm).radiance(dirs([1.0], [0.0]), dirs(1.0, 0.0), -1.0)


# -- exhaustive versions -------------------------------------------------------------------

@pytest.mark.slow
def test_plane_parallel_limit_agrees_with_discrete_ordinates_exhaustive():
    z = disort_comparison(paths=4096, n_mu=8)
    assert np.max(np.abs(z)) < 4.5 and abs(np.mean(z)) < 4.0 / np.sqrt(z.size)


@pytest.mark.slow
def test_forward_peaked_aerosol_agrees_with_discrete_ordinates_exhaustive():
    z, rel = disort_aerosol(paths=16384, every=4, nq=64)
    assert np.max(np.abs(z)) < 4.5 and abs(np.mean(z)) < 4.0 / np.sqrt(z.size)
    assert abs(np.mean(rel)) < 0.004


@pytest.mark.slow
def test_conservative_atmosphere_reflects_all_the_sunlight_exhaustive():
    mu0, Z = 0.5, 8000.0
    atm = layer(1.0 / 953.0, top=Z, albedo=1.0, profile=A.exponential_profile(1000.0))
    F, se = upward_flux(MonteCarloSolver(atm, [550.0], sun="point", workers=2), Z,
                        dirs(mu0, 0.0), n_mu=12, n_phi=12, paths=4096)
    assert se < 0.01 * mu0
    assert F == pytest.approx(mu0, abs=4 * se)


@pytest.mark.slow
def test_earth_preset_in_the_plane_parallel_limit_agrees_with_layered_discrete_ordinates():
    # The earth preset's constituents (Rayleigh 8 km, Cornette-Shanks aerosol 1.2 km,
    # ozone tent) on a 1e9 m planet against PythonicDISORT on 24 homogeneous layers
    # graded towards the ground (sun at mu0 = 0.9, seen from below, 550 nm).
    pd = pytest.importorskip("PythonicDISORT")
    from dataclasses import replace

    from numpy.polynomial.legendre import legval

    from skybake.core.medium import presets
    earth = presets.load("earth")
    atm = replace(earth, bottom_radius_m=PLANE, top_radius_m=PLANE + earth.thickness_m, _hash=[])
    co = atm.coefficients([550.0])
    nq, nl, mu0 = 40, 24, 0.9
    x, w = np.polynomial.legendre.leggauss(800)
    P = np.array([legval(x, np.eye(nq)[n]) for n in range(nq)])
    mom = [None if c.phase is None else (P * w * c.phase(x)).sum(1) / (w * c.phase(x)).sum()
           for c in atm.constituents]
    z = atm.thickness_m * np.linspace(0.0, 1.0, nl + 1) ** 2
    xs, ws = np.polynomial.legendre.leggauss(16)
    tau, omega, chi = [], [], []
    for a, b in zip(z[::-1][1:], z[::-1][:-1], strict=False):                # top to bottom
        col = (atm.densities(0.5 * (a + b) + 0.5 * (b - a) * xs) * ws).sum(1) * 0.5 * (b - a)
        sca = col @ co.scattering[:, 0]
        tau.append(col @ co.extinction[:, 0])
        omega.append(min(sca / tau[-1], 1 - 1e-9))
        chi.append(sum(col[i] * co.scattering[i, 0] * m for i, m in enumerate(mom)
                       if m is not None) / sca)
    E = float(co.solar_irradiance[0])
    mu_arr, _, _, _, u = pd.pydisort(np.cumsum(tau), np.array(omega), nq, np.array(chi), mu0, E,
                                     0.0, BDRF_Fourier_modes=[float(co.ground_albedo[0])])
    phis = np.radians([0.0, 90.0, 180.0])
    sel = np.arange(nq // 2)[3::2]
    I_ref = u(np.cumsum(tau)[-1], phis)[nq // 2:][sel].ravel()
    v = dirs(np.repeat(mu_arr[:nq // 2][sel], phis.size), np.tile(phis, sel.size))
    res = MonteCarloSolver(atm, [550.0], sun="point", workers=2).radiance(
        v, dirs(mu0, 0.0), 0.0, paths=4096, seed=4)
    zs = (res.radiance[:, 0] - I_ref) / res.stderr[:, 0]
    assert np.max(np.abs(zs)) < 4.5
    assert abs(np.mean(res.radiance[:, 0] / I_ref - 1.0)) < 0.003


def test_diagnosis_directions_bands_and_error_measures():
    from skybake.evaluation import montecarlo_diagnosis as D
    v = D.view_dirs()
    assert v.shape == (len(D.ZENITHS_DEG) * len(D.AZIMUTHS_DEG), 3)
    np.testing.assert_allclose(np.linalg.norm(v, axis=1), 1.0)
    masks = D.band_masks()
    assert np.all(np.sum(masks, axis=0) == 1)          # every direction in exactly one band
    ref = np.random.default_rng(0).uniform(1.0, 2.0, (v.shape[0], 3))
    st = D.error_stats(ref * 1.01, ref, 0.001 * ref)
    np.testing.assert_allclose(st["mean_wl"], 1.0)
    np.testing.assert_allclose(st["mean_band"], 1.0)
    assert st["rms"] == pytest.approx(1.0)
    assert st["se_mean"] == pytest.approx(0.1 / np.sqrt(ref.size))
    assert st["rms_noise"] == pytest.approx(0.1)       # 0.1 % standard error everywhere
    assert st["rms_beyond_noise"] == pytest.approx(np.sqrt(1.0 - 0.01))
    pure_noise = D.error_stats(ref * 1.001, ref, 0.002 * ref)   # within the noise
    assert pure_noise["rms_beyond_noise"] == 0.0
    with pytest.raises(ValueError, match="study 'nope'"):
        D.run_study("nope", ["earth"])
