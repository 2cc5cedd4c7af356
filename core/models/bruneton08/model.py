"""The Bruneton 08 sky model: tables cached on disk, rendered per camera.

[Bruneton08], as laid out by [Bruneton17] (2017); the package docstring
lists what differs from 2017. ``Bruneton08`` chooses the grids, keeps one
table set in memory and the rest in the disk cache (:mod:`core.cache`),
and renders with :mod:`.render`.
"""
from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import replace
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from ...cache import store as cache_mod
from ..base import Capabilities, Option, Precompute, SkyModel, UnsupportedCase, cache_options
from . import atlas as atlas_mod
from .aerial import aerial_blocks, density_sources
from .camera import ExactSingle
from .precompute import precompute
from .render import render, render_sliced
from .single import phase_groups, single_scattering_geometry, single_scattering_table
from .tables import ENGINE_VERSION, Tables, TableSettings, tables_from_arrays, tables_to_arrays

if TYPE_CHECKING:
    from ...medium.atmosphere import Atmosphere

DEFAULT_OPTIONS: dict[str, Any] = {
    # 32 x 128 x 32 x 8 (2017). Orders are added until one adds < 0.1 % of the
    # table's energy, then the geometric tail: within 0.1 % RMS of 16 orders
    # for earth (5 orders) and earth-hazy (8 orders) with the sun above the
    # horizon; 4 fixed orders left earth-hazy 1-3 % low.
    "settings": TableSettings(max_orders=16, order_tolerance=1e-3),
    # Orders >= 2 on a coarser grid than single scattering, on the "angle"
    # mappings of mu and nu (mappings.Grid), which resolve high view elevations
    # and the sun's surroundings, and the "twilight" mapping of mu_s (1.4 deg
    # cells from -12 to 3 deg, growing above and below), where the sky falls by
    # orders of magnitude as the sun sets; 32 polar nodes in the
    # scattering-density quadrature, split where the horizon crosses it
    # (multiple.horizon_split_polar / _azimuths); against the Monte Carlo
    # reference within 0.1 % mean with the sun at 2-90 deg (docs/reference.md).
    # Orders >= 2 at 7 of the wavelengths, the rest fitted (``spectral``): 1.9x
    # faster for earth at 12 wavelengths, the full radiance within 0.03-0.13 %
    # (earth) and 0.001-0.4 % (earth-hazy) of all 12 computed, sun 90 to -8 deg.
    "multiple_settings": TableSettings(n_r=16, n_mu=64, n_mu_s=32, n_nu=8, max_orders=16,
                                       order_tolerance=1e-3, ray_samples=16, density_theta=32,
                                       density_phi=12, mu_map="angle", nu_map="angle",
                                       mu_s_map="twilight", multiple_wavelengths=7),
    # Haze (turbidity >= HAZE_TURBIDITY) puts half the sky into orders >= 2, and
    # their aerosol lobe around the sun needs more mu, mu_s and nu nodes
    # (docs/bruneton_accuracy.md has the grid study).
    "haze_multiple_settings": TableSettings(n_r=16, n_mu=96, n_mu_s=40, n_nu=24, max_orders=16,
                                            order_tolerance=1e-3, ray_samples=16, density_theta=32,
                                            density_phi=12, mu_map="angle", nu_map="angle",
                                            mu_s_map="twilight", multiple_wavelengths=7),
    "altitude_slice": False,
    "use_cache": True,
    "cache_dir": None,
}


#: Turbidity from which the default orders >= 2 grid is the haze grid.
HAZE_TURBIDITY = 2.5


def default_multiple_settings(atmosphere: Atmosphere,
                              max_orders: int | None = None) -> TableSettings:
    """The default grid of orders >= 2 for this atmosphere (finer in haze)."""
    try:
        hazy = atmosphere.turbidity() >= HAZE_TURBIDITY
    except ValueError:                      # no molecules: turbidity undefined
        hazy = False
    ms = DEFAULT_OPTIONS["haze_multiple_settings" if hazy else "multiple_settings"]
    return ms if max_orders is None else replace(ms, max_orders=max_orders)


def _coerce_settings(s, base=None):
    if s is None or isinstance(s, TableSettings):
        return s
    if isinstance(s, dict):
        return replace(base or TableSettings(), **s)
    raise ValueError(f"settings must be a TableSettings or a dict, got {type(s).__name__}")


def _settings_option(v):
    """A TableSettings, or a table of TableSettings fields (checked by TableSettings)."""
    if isinstance(v, TableSettings):
        return v
    if not isinstance(v, dict):
        raise TypeError(f"expected a table of TableSettings fields, got {type(v).__name__}")
    replace(TableSettings(), **v)          # unknown fields and bad values raise here
    return dict(v)


def _multiple_settings_option(v):
    return v if v == "same" else _settings_option(v)


class Bruneton08(SkyModel):
    """Precomputed single + multiple scattering (Bruneton & Neyret 2008 / 2017).

    Options: ``settings`` (TableSettings or dict) for the single-scattering
    table; ``multiple_settings`` for orders >= 2 (``"same"`` for the full
    4-D grid at every order, as in 2017; default: a 16 x 64 x 32 x 8 grid, or
    16 x 96 x 40 x 24 from turbidity ``HAZE_TURBIDITY`` up, on the "angle"
    mappings of mu and nu and the "twilight" mapping of mu_s);
    ``altitude_slice`` (precompute the single-scattering table only at the
    altitudes asked for); ``use_cache``, ``cache_dir``; ``exact_camera_slice``
    (default True: with full tables, compute the single-scattering slice at the
    camera's exact altitude rather than interpolating between r nodes, see
    ``camera_single``).
    """
    name = "bruneton08"
    label = 'Bruneton 2008'
    citation = ("Bruneton & Neyret 2008, Comput. Graph. Forum 27(4); "
                "Bruneton 2017 reference implementation")
    capabilities = Capabilities(min_sun_elevation_deg=-30.0, max_altitude_m=1e8,
                                multiple_scattering=True, aerial_perspective=True,
                                notes="sun below -30 deg: tables clamp to -30 deg (night)")
    summary = "precomputed single + multiple scattering tables (Bruneton 2017 layout)"
    options_spec = (
        Option("settings", "object", None, "single-scattering table settings (null: "
               "32 x 128 x 32 x 8, up to 16 orders)", nullable=True, convert=_settings_option,
               allowed="a table of TableSettings fields"),
        Option("multiple_settings", "object", None, "orders >= 2 grid settings ('same': the "
               "single-scattering grid, as 2017; null: the default for this atmosphere)",
               nullable=True, convert=_multiple_settings_option,
               allowed="'same' or a table of TableSettings fields"),
        Option("exact_camera_slice", "bool", True, "single scattering computed at the "
               "camera's exact altitude and sun rather than interpolated between nodes"),
        Option("atlas", "bool", True, "a ground camera's orders >= 2 read from the preset's "
               "turbidity atlas where it holds them (atlas.py), else computed"),
    ) + cache_options(altitude_slice=True)
    precompute = Precompute(tables=True, disk_cache=True, altitude_slice=True)
    projection = "tables"

    def __init__(self, atmosphere: Atmosphere, **options: Any) -> None:
        super().__init__(atmosphere, **options)
        o = self.options
        settings, multiple_settings = o["settings"], o["multiple_settings"]
        self.exact_camera_slice = o["exact_camera_slice"]
        self.use_atlas = o["atlas"]
        self.settings = _coerce_settings(settings) or DEFAULT_OPTIONS["settings"]
        if multiple_settings == "same":
            self.multiple_settings = None
        else:
            base = default_multiple_settings(atmosphere)
            ms = _coerce_settings(multiple_settings, base)
            self.multiple_settings = ms or replace(base, max_orders=self.settings.max_orders)
        self.altitude_slice = o["altitude_slice"]
        self.use_cache = o["use_cache"]
        self.cache_dir = o["cache_dir"]
        self._tables: dict[str, Tables] = {}
        self._atlas_hits: dict[tuple, atlas_mod.Hit | None] = {}
        self.last_cache_hit: str | None = None

    # -- precompute ------------------------------------------------------------
    def _altitudes(self, altitude_m):
        """The altitudes the tables hold: the camera's (altitude slice) or all (None).

        With ``altitude_slice`` only a camera on the ground gets a slice of its
        own (the turbidity atlas holds the ground's; a ground camera rarely
        moves). A camera above the ground gets tables at every altitude: orders
        >= 2 are computed at every altitude either way and its single
        scattering is a slice at the camera's own altitude either way
        (``camera_single``), so they cost about as much as its slice (3-9 %
        more: the last order and the spectral fit at every r node), agree with
        it to the geometric tail's ratio (0.1-0.6 %), and serve every other
        camera altitude (a slider, an animated camera, a sweep) and the aerial
        perspective from one precompute. Without ``exact_camera_slice`` the
        render would read the 4-D single table, so the slice stays."""
        if not self.altitude_slice:
            return None
        alt = float(min(altitude_m, self.atmosphere.thickness_m))
        if alt > 0.0 and self.exact_camera_slice:
            return None
        return [alt]

    def table_altitudes(self, altitude_m: float = 0.0) -> list[float] | None:
        return self._altitudes(altitude_m)

    def cache_key(self, wavelengths_nm: npt.ArrayLike, altitude_m: float = 0.0) -> str:
        k = self._key(wavelengths_nm, self._altitudes(altitude_m))
        return k + "-atlas" if self._atlas_holds(wavelengths_nm, altitude_m) else k

    def _atlas_holds(self, wavelengths_nm, altitude_m) -> bool:
        return self._atlas_hit(wavelengths_nm, altitude_m) is not None

    def _atlas_hit(self, wavelengths_nm, altitude_m) -> atlas_mod.Hit | None:
        """``atlas.find`` for this grid and altitude, looked up once (the cache key
        asks for it several times a bake)."""
        if not self.use_atlas:
            return None
        key = (tuple(float(w) for w in np.asarray(wavelengths_nm, float)), float(altitude_m))
        if key not in self._atlas_hits:
            self._atlas_hits[key] = atlas_mod.find(
                self.atmosphere, wavelengths_nm, self.settings, self.multiple_settings,
                self._altitudes(altitude_m))
        return self._atlas_hits[key]

    def prepare(self, wavelengths_nm: npt.ArrayLike, altitude_m: float = 0.0,
                progress: Callable[[float, str], None] | None = None) -> str:
        self.tables(wavelengths_nm, altitude_m, progress)
        return self.last_cache_hit or "computed"

    def scattering_orders(self) -> str:
        st = self.settings
        return (str(st.max_orders) if not st.order_tolerance else
                f"up to {st.max_orders} (stop below {st.order_tolerance:g} of the total)")

    def _key(self, wavelengths_nm, altitudes_m=None):
        ms = self.multiple_settings.key() if self.multiple_settings else "same"
        alts = None if altitudes_m is None else [float(a) for a in altitudes_m]
        return "bruneton08-" + cache_mod.key(ENGINE_VERSION, self.atmosphere.content_hash(),
                                             [float(w) for w in wavelengths_nm],
                                             self.settings.key(), ms, alts)

    def cache_status(self, wavelengths_nm: npt.ArrayLike, altitude_m: float = 0.0) -> str:
        k = self.cache_key(wavelengths_nm, altitude_m)
        if k in self._tables:
            return "memory"
        if k.endswith("-atlas"):
            return "atlas"
        return "disk" if cache_mod.exists(k, self.cache_dir) else "miss"

    def _cache_record(self, wavelengths_nm, altitudes_m):
        """What a cache entry of these tables holds, for ``skybake cache info``."""
        atm, st, ms = self.atmosphere, self.settings, self.multiple_settings or self.settings
        try:
            turbidity: float | None = atm.turbidity()
        except ValueError:
            turbidity = None
        grid = "x".join(str(n) for n in (st.n_r, st.n_mu, st.n_mu_s, st.n_nu))
        mgrid = "x".join(str(n) for n in (ms.n_r, ms.n_mu, ms.n_mu_s, ms.n_nu))
        where = ("all altitudes" if altitudes_m is None else
                 "altitude " + ", ".join(f"{a:g}" for a in altitudes_m) + " m")
        return {"model": self.name, "atmosphere": atm.name, "atmosphere_hash": atm.content_hash(),
                "turbidity": turbidity, "wavelengths_nm": [float(w) for w in wavelengths_nm],
                "altitudes_m": altitudes_m, "engine_version": ENGINE_VERSION,
                "settings": f"single {grid} ({where}), orders >= 2 {mgrid}, "
                            f"orders {self.scattering_orders()}"}

    def tables(self, wavelengths_nm: npt.ArrayLike, altitude_m: float = 0.0,
               progress: Callable[[float, str], None] | None = None) -> Tables:
        """The tables for this wavelength grid: from memory, else from the disk
        cache, else computed (once, when several processes want them at once)
        and stored."""
        wl = np.asarray(wavelengths_nm, float)
        alts = self._altitudes(altitude_m)
        k = self.cache_key(wl, altitude_m)
        if k in self._tables:
            self.last_cache_hit = "memory"
            return self._tables[k]
        t0 = time.perf_counter()
        if k.endswith("-atlas"):
            tab_a = atlas_mod.tables(self.atmosphere, wl, self.settings, self.multiple_settings,
                                     alts, self._atlas_hit(wl, altitude_m))
            if tab_a is not None:                 # never written to the disk cache
                self.last_cache_hit = "atlas"
                self.timings["precompute_s"] = time.perf_counter() - t0
                self._precompute_this_call += self.timings["precompute_s"]
                self._tables = {k: tab_a}
                return tab_a

        def compute() -> tuple[Tables, dict]:
            tab = precompute(self.atmosphere, wl, self.settings, altitudes_m=alts,
                             multiple_settings=self.multiple_settings, progress=progress)
            return tab, tables_to_arrays(tab)

        if self.use_cache:
            tab, from_disk = cache_mod.load_or_compute(
                k, self.cache_dir,
                lambda a: tables_from_arrays(a, self.atmosphere, wl, self.settings,
                                             self.multiple_settings),
                compute, self._cache_record(wl, alts), progress)
        else:
            tab, from_disk = compute()[0], False
        self.last_cache_hit = "disk" if from_disk else None
        self.timings["precompute_s"] = time.perf_counter() - t0
        self._precompute_this_call += self.timings["precompute_s"]
        self._tables = {k: tab}          # keep one table set in memory
        return tab

    # -- rendering ---------------------------------------------------------------
    def camera_single(self, tab: Tables, altitude_m: float, mu_s: float) -> np.ndarray | None:
        """Single-scattering table (G, 1, MU, 1, NU, W) at exactly this camera
        altitude and sun zenith cosine (or None with ``exact_camera_slice`` off).

        Interpolating the table in r and mu_s between nodes fails where single
        scattering is far from linear in them: for rays that graze the ground
        (an observer 1-200 m up: at the ground node every ground ray has
        length 0) and for a sun within a few degrees of the horizon, whose
        transmittance changes by orders of magnitude between two mu_s nodes
        (the low sky towards a setting sun came out 15-60 % too bright from
        0.5-3 km up). A slice at the camera's (r, mu_s) costs a few ms; the
        last few are kept.
        """
        if not self.exact_camera_slice:
            return None
        slices = tab.__dict__.setdefault("_camera_slices", {})
        key = (round(float(altitude_m), 6), float(mu_s))
        hit = slices.get(key)
        if hit is not None:
            return hit
        atm = self.atmosphere
        co = atm.coefficients(tab.wavelengths_nm)
        r0 = np.array([atm.bottom_radius_m + float(altitude_m)])
        args = (atm, tab.grid, r0, tab.depth, co.extinction, co.scattering,
                [g[1] for g in phase_groups(atm)], self.settings.ray_samples)
        # the rays and their sun paths do not depend on the sun: once per altitude
        geometries = tab.__dict__.setdefault("_camera_geometry", {})
        geo = geometries.get(key[0])
        if geo is None:
            geo = geometries[key[0]] = single_scattering_geometry(
                *args, sun_disc=self.settings.sun_disc)
            while len(geometries) > 2:
                geometries.pop(next(iter(geometries)))
        single, _ = single_scattering_table(*args, np.dtype(self.settings.dtype),
                                            mu_s_values=[float(mu_s)], geometry=geo)
        if len(slices) >= 4:
            slices.pop(next(iter(slices)))
        slices[key] = single
        return single

    def exact_single(self, tab: Tables, altitude_m: float, mu_s: float) -> ExactSingle | None:
        """Single scattering integrated for this camera and sun on the rows drawn
        (:mod:`.camera`; None with ``exact_camera_slice`` off): no interpolation
        in r, mu or mu_s, 32 azimuths per row and the solar disc's mean
        transmittance, which twilight needs (the (mu, nu) slice of
        ``camera_single`` came out 1-8 % off with the sun at -2 to -6 deg, up to
        80 % at -10 deg, docs/reference.md)."""
        if not self.exact_camera_slice:
            return None
        return ExactSingle(self.atmosphere, tab, self.atmosphere.bottom_radius_m + altitude_m,
                           mu_s, self.settings.ray_samples)

    def _single_parts(self, tab, altitude_m, mu_s):
        """``render_sliced``'s single-scattering arguments: the exact one where the
        sun is low, the camera slice where it is high, both in the blend band."""
        ex = self.exact_single(tab, altitude_m, mu_s)
        if ex is not None and ex.weight <= 0.0:
            ex = None
        sc = self.camera_single(tab, altitude_m, mu_s) if ex is None or ex.weight < 1.0 else None
        return {"exact_single": ex, "single_camera": sc}

    def _inside(self, altitude_m):
        return altitude_m + self.atmosphere.bottom_radius_m <= self.atmosphere.top_radius_m

    def _radiance(self, view_dirs, sun_dir, altitude_m, wavelengths_nm, ground):
        tab = self.tables(wavelengths_nm, altitude_m)
        if self._inside(altitude_m):
            return render_sliced(self.atmosphere, tab, view_dirs, sun_dir, altitude_m, ground,
                                 **self._single_parts(tab, altitude_m, sun_dir[2]))
        return render(self.atmosphere, tab, view_dirs, sun_dir, altitude_m, ground)

    def _radiance_projected(self, view_dirs, sun_dir, altitude_m, wavelengths_nm, ground,
                            projection):
        tab = self.tables(wavelengths_nm, altitude_m)
        if self._inside(altitude_m):
            return render_sliced(self.atmosphere, tab, view_dirs, sun_dir, altitude_m, ground,
                                 projection=projection,
                                 **self._single_parts(tab, altitude_m, sun_dir[2]))
        return render(self.atmosphere, tab, view_dirs, sun_dir, altitude_m, ground) @ projection

    def _aerial(self, view_dirs, distances_m, sun_dir, altitude_m, wavelengths_nm):
        """:func:`.aerial.aerial_segments` on this model's tables, which must hold
        every altitude (a view ray climbs and descends through them)."""
        if self.altitude_slice:
            raise UnsupportedCase(f"{self.name}: aerial perspective needs tables at every "
                                  "altitude; build the model with altitude_slice=False")
        tab = self.tables(wavelengths_nm, altitude_m)

        def sky(d: np.ndarray, s: np.ndarray, h: float) -> np.ndarray:
            return self._radiance(d, s, h, wavelengths_nm, True)
        return aerial_blocks(self.atmosphere, tab, view_dirs, distances_m, sun_dir,
                             altitude_m, sky,
                             sources=density_sources(self.multiple_settings or self.settings))

    def sky_irradiance(self, sun_dir: npt.ArrayLike, altitude_m: float = 0.0,
                       wavelengths_nm: npt.ArrayLike = (440.0, 550.0, 680.0)) -> np.ndarray:
        """Diffuse sky irradiance on a horizontal plane at the observer (W,), W m^-2 nm^-1."""
        tab = self.tables(wavelengths_nm, altitude_m)
        r = self.atmosphere.bottom_radius_m + altitude_m
        E = tab.irradiance_at(np.array(r), np.array(float(np.asarray(sun_dir)[2])))
        return E * self.atmosphere.solar_irradiance(np.asarray(wavelengths_nm, float))
