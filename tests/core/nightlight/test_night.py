"""The night in a bake: moonlight, the moonlit sky against Krisciunas & Schaefer,
the planner's choices, the request and command line, and a 24-hour time-lapse.

Independent oracle: K. Krisciunas and B. E. Schaefer, "A model of the
brightness of moonlight", Publ. Astron. Soc. Pac. 103, 1033-1039 (1991),
implemented here from the paper (eq. 3, 8, 9, 15, 21) in nanolamberts:
the moonlit sky brightness
``B_moon = f(rho) I* 10^(-0.4 k X(Z_m)) [1 - 10^(-0.4 k X(Z))]`` with the
scattering function ``f(rho) = 10^5.36 (1.06 + cos^2 rho) + 10^(6.15 - rho /
40)`` (rho the Moon-sky angle in degrees), the Moon's illuminance outside
the atmosphere ``I* = 10^(-0.4 (m + 16.57))`` foot-candles, its V
magnitude ``m = -12.73 + 0.026 |a| + 4e-9 a^4`` (a the phase angle) and the
air mass ``X(Z) = (1 - 0.96 sin^2 Z)^-1/2``; 1 nL = 1e-5 / pi cd m^-2.
They quote 8-23 % RMS against observed skies.

Reached (earth preset, clear air, 6 wavelengths): the moonlit zenith sky is
0.75-0.81 of Krisciunas & Schaefer's with the Moon 37-45 deg up, and
0.96-0.99 of their Rayleigh term alone; with the Moon higher, nearer the
zenith, K&S's aerosol term dominates and the clean preset gives less
(0.53 of K&S with the Moon at 77 deg).
"""

import datetime as dt
import json
import math
import os

import numpy as np
import pytest
from continuity import continuity_violations, worst_excess

from skybake.core.cli import commands as cli
from skybake.core.colour import convert as colour
from skybake.core.medium import presets
from skybake.core.models.base import UnsupportedCase
from skybake.core.nightlight import moonlight
from skybake.core.pipeline import bake as bk
from skybake.core.pipeline import night
from skybake.core.pipeline import plan as plan_mod
from skybake.core.pipeline.request import RequestError

UTC = dt.UTC
SPACE = "Linear Rec.709"
#: Tables coarse enough for tests, fine enough for deep twilight (within ~20 % of
#: the default tables' zenith luminance down to the sun at -30 deg).
MODEL_OPTIONS = {
    "settings": dict(n_r=4, n_mu=64, n_mu_s=32, n_nu=8, transmittance_r=32,
                     transmittance_mu=128, ray_samples=16, max_orders=6, order_tolerance=1e-3),
    "multiple_settings": dict(n_r=6, n_mu=32, n_mu_s=24, n_nu=8, ray_samples=12,
                              density_theta=16, density_phi=8, mu_map="angle", nu_map="angle",
                              mu_s_map="angle"),
}
#: A full Moon (phase angle 6-9 deg) over latitude 40 N, the sun below -30 deg.
FULL_MOON_NIGHT = dt.datetime(2026, 1, 2, 20, 0, tzinfo=UTC)
NOON_WITH_MOON = dt.datetime(2026, 1, 26, 12, 0, tzinfo=UTC)      # Moon up at noon


@pytest.fixture(scope="module")
def cache_dir(tmp_path_factory):
    return str(tmp_path_factory.mktemp("night_cache"))


def request(cache_dir, **kw):
    base = dict(latitude_deg=40.0, longitude_deg=0.0, width=64, height=32, wavelengths_nm=6,
                cache_dir=cache_dir, model_options=MODEL_OPTIONS)
    base.update(kw)
    return bk.BakeRequest(**base)


def luminance_cd_m2(image):
    return colour.rgb_luminance(np.asarray(image[..., :3], dtype=np.float64), SPACE) \
        * colour.K_M_LM_PER_W


# --------------------------------------------------------------------------
# Krisciunas & Schaefer (1991), from the paper
# --------------------------------------------------------------------------

def ks_moon_magnitude(phase_angle_deg, distance_km=384400.0, sun_distance_au=1.0):
    """K&S eq. 9 at the given distances (inverse squares)."""
    a = abs(phase_angle_deg)
    return (-12.73 + 0.026 * a + 4e-9 * a ** 4 + 5.0 * math.log10(distance_km / 384400.0)
            + 5.0 * math.log10(sun_distance_au))


def ks_illuminance_lx(m):
    """K&S eq. 8, I* in foot-candles, as lux (1 fc = 10.7639 lx)."""
    return 10.0 ** (-0.4 * (m + 16.57)) * 10.7639


def ks_airmass(zenith_deg):
    return (1.0 - 0.96 * math.sin(math.radians(zenith_deg)) ** 2) ** -0.5


def ks_moonlit_sky_cd_m2(m, k, moon_zenith_deg, sky_zenith_deg, rho_deg):
    """K&S eq. 15 with eq. 21's f(rho); (total, Rayleigh term) in cd m^-2."""
    f_r = 10.0 ** 5.36 * (1.06 + math.cos(math.radians(rho_deg)) ** 2)
    f_m = 10.0 ** (6.15 - rho_deg / 40.0) if rho_deg > 10.0 else 6.2e7 / rho_deg ** 2
    i_star = 10.0 ** (-0.4 * (m + 16.57))
    c = i_star * 10.0 ** (-0.4 * k * ks_airmass(moon_zenith_deg)) * \
        (1.0 - 10.0 ** (-0.4 * k * ks_airmass(sky_zenith_deg)))
    nl = 1e-5 / math.pi          # cd m^-2 per nanolambert
    return (f_r + f_m) * c * nl, f_r * c * nl


def v_extinction_coefficient(atm):
    """k (mag per air mass) of an atmosphere at 550 nm."""
    return 2.5 * math.log10(math.e) * float(atm.vertical_optical_depth([550.0])[0])


# --------------------------------------------------------------------------
# Moonlight
# --------------------------------------------------------------------------

def test_full_moon_illuminance_outside_the_atmosphere():
    """A full Moon at the zenith, mean distance: 0.25-0.32 lx on a horizontal
    surface outside the atmosphere, and K&S's I* to 7 %: their eq. 8 turns V
    into foot-candles with one constant (that of an A0 star); the photopic
    illuminance of the Moon's reddened solar spectrum is 5-6 % above it."""
    wl = np.linspace(390.0, 710.0, 12)          # the planner's default grid
    sun = presets.load("earth").solar_irradiance
    for a in (2.0, 4.0, 6.0):
        e = moonlight.spectral_irradiance(a, wl, sun)
        _, strength = colour.irradiance_spectrum_to_rgb(e, wl, SPACE)
        lux = float(strength) * colour.K_M_LM_PER_W
        assert 0.25 <= lux <= 0.32, (a, lux)
        assert lux == pytest.approx(ks_illuminance_lx(ks_moon_magnitude(a)), rel=0.07)


def test_moon_lamp_is_the_moonlight_after_extinction(cache_dir):
    """The bake's Moon lamp: K&S's I* at the instant's distances times their
    extinction 10^(-0.4 k X), to 8 % (their eq. 8's V-to-lux constant, as
    above); angle = the Moon's apparent diameter."""
    r = bk.bake(request(cache_dir, when=FULL_MOON_NIGHT, night="off", stars="off"))
    m, lamp = r.plan.night.moon, r.moon
    assert lamp is not None and not lamp.in_texture
    k = v_extinction_coefficient(r.plan.atmosphere)
    expect = ks_illuminance_lx(ks_moon_magnitude(m.phase_angle_deg, m.topocentric_distance_km,
                                                 m.earth_sun_distance_au)) \
        * 10.0 ** (-0.4 * k * ks_airmass(90.0 - m.elevation_deg))
    assert lamp.irradiance_w_m2 * colour.K_M_LM_PER_W == pytest.approx(expect, rel=0.08)
    assert colour.rgb_luminance(np.array(lamp.color), SPACE) == pytest.approx(1.0, abs=1e-9)
    assert lamp.angle_rad == pytest.approx(2.0 * math.radians(m.semi_diameter_deg), rel=1e-12)
    assert 0.0085 < lamp.angle_rad < 0.0099          # 0.49-0.57 deg
    assert lamp.color[0] > lamp.color[2]              # moonlight is reddened sunlight
    meta = r.metadata
    assert meta["skybake.moon_lamp_strength_w_m2"] == pytest.approx(lamp.irradiance_w_m2)
    assert meta["skybake.moon_direction"] == pytest.approx(list(lamp.direction))


def test_moonlit_zenith_sky_against_krisciunas_schaefer(cache_dir):
    """The model's zenith sky under a full Moon 37-45 deg up, against K&S eq. 15."""
    for when in (FULL_MOON_NIGHT, dt.datetime(2026, 1, 3, 4, 0, tzinfo=UTC)):
        r = bk.bake(request(cache_dir, when=when, night="off", stars="off"))
        m = r.plan.night.moon
        assert r.plan.night.moonlit_sky.included and not r.plan.night.sun_sky.included
        assert 35.0 < m.elevation_deg < 47.0 and m.phase_angle_deg < 10.0
        zenith = float(luminance_cd_m2(r.image)[0].mean())
        k = v_extinction_coefficient(r.plan.atmosphere)
        mag = ks_moon_magnitude(m.phase_angle_deg, m.topocentric_distance_km,
                                m.earth_sun_distance_au)
        total, rayleigh = ks_moonlit_sky_cd_m2(mag, k, 90.0 - m.elevation_deg, 0.0,
                                               90.0 - m.elevation_deg)
        assert 0.7 <= zenith / total <= 1.15, (zenith, total)
        assert 0.9 <= zenith / rayleigh <= 1.1, (zenith, rayleigh)


def test_moonlit_sky_is_the_sunlit_sky_scaled_by_the_moons_spectrum(cache_dir):
    """Linearity: the moonlit texture equals the sunlit one for a sun placed
    where the Moon is, times E_moon/E_sun, up to the lamp-free sky's colour
    (checked per channel with a grey ratio: one wavelength grid, one scale)."""
    r = bk.bake(request(cache_dir, when=FULL_MOON_NIGHT, night="off", stars="off",
                        wavelengths_nm=[540.0, 550.0, 560.0]))
    m = r.plan.night.moon
    day = bk.bake(request(cache_dir, sun_elevation_deg=m.elevation_deg,
                          sun_azimuth_deg=m.azimuth_deg, wavelengths_nm=[540.0, 550.0, 560.0],
                          night="off"))
    wl = np.array([540.0, 550.0, 560.0])
    ratio = moonlight.spectral_irradiance_for(m, wl, r.plan.atmosphere.solar_irradiance) / \
        r.plan.atmosphere.solar_irradiance(wl)
    y_night, y_day = luminance_cd_m2(r.image), luminance_cd_m2(day.image)
    up = slice(0, 16)
    np.testing.assert_allclose(y_night[up], y_day[up] * ratio.mean(), rtol=0.02)


# --------------------------------------------------------------------------
# Planner, request, command line
# --------------------------------------------------------------------------

def test_planner_leaves_the_night_out_at_noon(cache_dir):
    req = request(cache_dir, when=NOON_WITH_MOON)
    p = plan_mod.plan(req)
    n = p.night
    assert p.sun.elevation_deg > 20.0 and n.moon is not None and n.moon.is_up
    assert n.sun_sky.included and n.moon_lamp.included
    assert not (n.dark_sky.included or n.stars.included or n.moonlit_sky.included)
    assert not n.moon_disc.included
    d = p.to_dict()["night"]
    assert d["dark_sky"] == {"included": False, "why": "auto: sun above -3 deg"}
    assert d["stars"]["why"].startswith("auto: sun above 0")
    assert d["moon_lamp"]["included"] and d["moon"]["elevation_deg"] > 0.0
    json.dumps(d)
    text = str(p)
    assert "dark sky     no   auto: sun above -3 deg" in text
    assert "moonlit sky  no " in text
    # Nothing of the night is computed: the texture is the night="off" one, bit for bit.
    with_auto = bk.bake(req)
    without = bk.bake(request(cache_dir, when=NOON_WITH_MOON, night="off", stars="off",
                              moon="off"))
    np.testing.assert_array_equal(with_auto.image, without.image)
    assert with_auto.moon is not None and without.moon is None
    assert "stars_painted" not in with_auto.stats


def test_planner_at_midnight_and_when_the_sun_is_given_by_angles(cache_dir):
    n = plan_mod.plan(request(cache_dir, when=FULL_MOON_NIGHT)).night
    assert not n.sun_sky.included and "below -18 deg" in n.sun_sky.why
    assert n.dark_sky.included and n.stars.included and n.moonlit_sky.included
    off = plan_mod.plan(request(cache_dir, when=FULL_MOON_NIGHT, night="off", stars="on",
                                moon="off")).night
    assert not off.dark_sky.included and off.stars.why == "on (requested)"
    assert not off.moon_lamp.included and off.moon is None
    angles = plan_mod.plan(request(cache_dir, sun_elevation_deg=-40.0, sun_azimuth_deg=0.0))
    assert angles.night.dark_sky.included and not angles.night.stars.included
    assert "no date" in angles.night.stars.why


def test_sun_below_the_models_range():
    """Twilight between the range and -18 deg is refused as before; deeper, the
    night sky replaces the sun's unless every night term is off."""
    with pytest.raises(UnsupportedCase, match="sun elevations >= 0"):
        plan_mod.plan(bk.BakeRequest(model="preetham99", sun_elevation_deg=-5.0,
                                     sun_azimuth_deg=0.0, turbidity=3.0))
    p = plan_mod.plan(bk.BakeRequest(model="preetham99", sun_elevation_deg=-40.0,
                                     sun_azimuth_deg=0.0, turbidity=3.0))
    assert not p.night.sun_sky.included and p.night.dark_sky.included
    with pytest.raises(UnsupportedCase, match=r"-40\.000 deg"):
        plan_mod.plan(bk.BakeRequest(model="preetham99", sun_elevation_deg=-40.0,
                                     sun_azimuth_deg=0.0, turbidity=3.0, night="off",
                                     moon="off", stars="off"))


def test_moonlit_sky_left_out_where_the_model_cannot_place_the_moon():
    """Preetham 99 (sun >= 0 deg) with the Moon just below the horizon: its
    moonlit sky is left out with a note, and its lamp has strength 0."""
    when = dt.datetime(2026, 1, 12, 1, 30, tzinfo=UTC)
    p = plan_mod.plan(bk.BakeRequest(model="preetham99", when=when, moon="on", turbidity=3.0))
    m = p.night.moon
    assert -10.0 < m.elevation_deg < 0.0, m.elevation_deg
    assert not p.night.moonlit_sky.included
    assert "below the model's range" in p.night.moonlit_sky.why


@pytest.mark.parametrize("field,value,words", [
    ("night", "sometimes", ["night", "'sometimes'", "auto, on, off"]),
    ("stars", True, ["stars", "True", "auto, on, off"]),
    ("moon", "yes", ["moon", "'yes'", "auto, on, off"]),
    ("moon_disc", "yes", ["moon_disc", "True or False", "'yes'"]),
])
def test_request_night_fields_are_validated(field, value, words):
    with pytest.raises(RequestError) as e:
        bk.BakeRequest(**{field: value})
    for w in words:
        assert w in str(e.value)


def test_request_refuses_a_moon_it_cannot_have():
    with pytest.raises(RequestError, match="moon_disc = True needs moon"):
        bk.BakeRequest(moon_disc=True, moon="off")
    for field in ("stars", "moon"):
        with pytest.raises(RequestError, match=f"{field} = 'on' needs a date"):
            bk.BakeRequest(sun_elevation_deg=-20.0, sun_azimuth_deg=0.0, **{field: "on"})


def test_cli_night_flags(capsys, tmp_path):
    rc = cli.main(["bake", "--dry-run", "--json", "--time", "2026-01-02T20:00+00:00",
                   "--night", "off", "--stars", "on", "--moon-disc", "--width", "64"])
    assert rc == 0
    d = json.loads(capsys.readouterr().out)["night"]
    assert d["modes"] == {"night": "off", "stars": "on", "moon": "auto"}
    assert not d["dark_sky"]["included"] and d["stars"]["included"]
    assert d["moon_disc"]["included"]
    assert cli.main(["bake", "--dry-run", "--night", "bright"]) == 2
    assert "invalid choice: 'bright'" in capsys.readouterr().err
    rc = cli.main(["bake", "--dry-run", "--time", "2026-01-02T20:00+00:00", "--moon", "off",
                   "--moon-disc"])
    assert rc == 2 and "moon_disc = True needs moon" in capsys.readouterr().err


def test_batch_plans_take_the_night_fields(tmp_path):
    plan = tmp_path / "plan.toml"
    plan.write_text('[[bake]]\noutput = "a.exr"\ntime = 2026-01-02T20:00:00Z\n'
                    'night = "off"\nstars = "on"\nmoon_disc = true\n', encoding="utf-8")
    unit, = cli.load_batch(str(plan)).units
    req = unit.request
    assert (req.night, req.stars, req.moon, req.moon_disc) == ("off", "on", "auto", True)
    plan.write_text('[[bake]]\noutput = "a.exr"\nmoon = "full"\n', encoding="utf-8")
    with pytest.raises(ValueError, match="moon = 'full'; allowed: auto, on, off"):
        cli.load_batch(str(plan))


def test_cli_prints_the_moon_lamp(capsys, tmp_path, cache_dir):
    out = str(tmp_path / "n.exr")
    rc = cli.main(["bake", "-q", "--time", "2026-01-02T20:00+00:00", "--width", "32",
                   "--wavelengths", "6", "--cache-dir", cache_dir, "--model-option",
                   "settings=" + json.dumps(MODEL_OPTIONS["settings"]), "--model-option",
                   "multiple_settings=" + json.dumps(MODEL_OPTIONS["multiple_settings"]),
                   "-o", out])
    assert rc == 0 and os.path.isfile(out)
    text = capsys.readouterr().out
    assert "moon lamp: strength" in text and "% lit" in text


# --------------------------------------------------------------------------
# A day and a night
# --------------------------------------------------------------------------

def test_24_hour_timelapse_is_never_black_and_has_no_seam(cache_dir, tmp_path):
    """Noon to noon at 40 N in January, 10-minute steps: the sun sets through
    twilight past -30 deg (the model's range), a half Moon rises at midnight;
    every frame lit, the zenith, horizon and hemisphere luminance without a
    jump beyond the sky's own change."""
    from skybake.core import equirect
    from skybake.core.images import exr
    t0 = dt.datetime(2026, 1, 8, 12, 0, tzinfo=UTC)
    times = [t0 + dt.timedelta(minutes=10 * i) for i in range(145)]
    req = request(cache_dir, when=times[0], width=32, height=16,
                  output_exr=str(tmp_path / "f.exr"))
    results = bk.bake_timelapse(req, times, "f_{:03d}.exr")
    sa = equirect.solid_angles(32, 16)
    zen, hor, hemi, sun_el, omitted = [], [], [], [], 0
    for r in results:
        y = luminance_cd_m2(exr.read_exr(r.exr_path)[0])
        assert np.all(np.isfinite(y)) and np.all(y[:8] > 0.0)
        zen.append(y[0].mean())
        hor.append(y[7].mean())
        hemi.append(float((y[:8] * sa[:8]).sum() / sa[:8].sum()))
        sun_el.append(r.plan.sun.elevation_deg)
        omitted += not r.plan.night.sun_sky.included
    assert min(sun_el) < -60.0 and omitted > 20          # deep night, past the model's range
    assert any(r.moon is not None for r in results)
    assert min(hemi) > 1e-4                               # the dark sky's floor, ~2e-4 cd/m^2
    for name, s in (("zenith", zen), ("horizon", hor), ("hemisphere", hemi)):
        assert not continuity_violations(s), (name, continuity_violations(s))


def test_continuity_check_catches_a_seam():
    """The check itself: a smooth night plateau with a 5 % step fails, a smooth
    twilight plunge passes."""
    flat = np.full(20, 2e-4)
    flat[10:] *= 1.05
    assert continuity_violations(flat)
    plunge = 100.0 * np.exp(-0.5 * np.arange(20) ** 1.3)
    assert not continuity_violations(plunge)
    # the margin the benchmark prints: over the limit at the seam, under it on the plunge
    assert worst_excess(flat)[0] in (8, 9, 10) and worst_excess(flat)[1] > 0.0
    assert worst_excess(plunge)[1] < 0.0
    assert night.NIGHT_SUN_ELEVATION_DEG == -3.0
