"""Converged reference solver: the truth every model's error is measured against.

Radiance along each view ray is the sum of

* single scattering integrated directly along the ray (seed eq. 4-5, no
  table): ``ray_samples`` Gauss-Legendre nodes split at the ray's perigee,
  view and sun optical depths by Gauss-Legendre quadrature of the density
  profiles (:mod:`core.medium.transmittance`), each constituent with its own phase
  function, sun disc visibility over the planet's horizon;
* orders >= 2 from the successive-orders engine of :mod:`core.models.bruneton08`
  on a fine grid, iterated until an order adds less than ``tolerance`` of
  the running total (seed eq. 6), up to ``max_orders``;
* the Lambertian ground lit by the direct sun and the converged sky
  irradiance, attenuated to the camera, plus in-scattering before it.

Its own error is estimated by a refinement study (``refinement_study``):
the same scene at the default and at a coarser resolution, the difference
taken as the error bound of the coarser (documented in docs/reference.md).

"Seed paper": [Lopes] in docs/references.md, the survey whose models
Skybake implements; its equations are cited as "seed eq. N".
"""
from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from ..geometry import distance_to_bottom, distance_to_top, enter_atmosphere, intersects_ground
from ..medium.transmittance import column_along
from .base import Capabilities, Option, Precompute, SkyModel, cache_options
from .bruneton08 import Bruneton08, TableSettings
from .bruneton08.irradiance import sun_disc_average_cosine
from .bruneton08.model import _settings_option
from .bruneton08.transmittance import disc_chord, disc_visible_fraction

if TYPE_CHECKING:
    from ..medium.atmosphere import Atmosphere
    from .bruneton08.tables import Tables

DEFAULT_OPTIONS: dict[str, Any] = {
    "ray_samples": 96,
    # Orders >= 2 on the "angle" mappings of mu and nu (bruneton08.mappings.Grid): the
    # 2017 mappings leave one cell for view zenith angles 0-39 deg and 0-30 deg around
    # the sun; mu_s on the "twilight" mapping (uniform in sun elevation from -12 to 3
    # deg), where the "angle" one left the sky 3-4 % dark at -12 deg; docs/reference.md.
    "multiple_settings": TableSettings(n_r=24, n_mu=96, n_mu_s=64, n_nu=32, ray_samples=24,
                                       density_theta=32, density_phi=16, max_orders=40,
                                       order_tolerance=1e-4, mu_map="angle", nu_map="angle",
                                       mu_s_map="twilight", sun_disc="mean"),
}


class Reference(SkyModel):
    """Direct single scattering + converged multiple scattering (slow, accurate)."""
    name = "reference"
    label = 'Reference Solver'
    citation = "Seed paper eqs. 4-6; Bruneton & Neyret 2008 successive orders, converged"
    capabilities = Capabilities(min_sun_elevation_deg=-30.0, max_altitude_m=1e8,
                                multiple_scattering=True, aerial_perspective=True)
    summary = "direct single scattering + converged successive orders (slow, accurate)"
    options_spec = (
        Option("ray_samples", "int", DEFAULT_OPTIONS["ray_samples"], "Gauss-Legendre nodes "
               "along each view ray (single scattering)", lo=2, hi=4096),
        Option("multiple_settings", "object", None, "orders >= 2 grid settings (null: "
               "24 x 96 x 64 x 32, up to 40 orders)", nullable=True, convert=_settings_option,
               allowed="a table of TableSettings fields"),
    ) + cache_options()
    precompute = Precompute(tables=True, disk_cache=True)

    def __init__(self, atmosphere: Atmosphere, **options: Any) -> None:
        super().__init__(atmosphere, **options)
        o = self.options
        use_cache, cache_dir = o["use_cache"], o["cache_dir"]
        self.ray_samples = o["ray_samples"]
        ms = o["multiple_settings"] or DEFAULT_OPTIONS["multiple_settings"]
        if isinstance(ms, dict):
            from dataclasses import replace
            ms = replace(DEFAULT_OPTIONS["multiple_settings"], **ms)
        # The engine computes orders >= 2 on ``ms``; its own single table is only an input.
        self._engine = Bruneton08(atmosphere, settings=ms, multiple_settings="same",
                                  use_cache=use_cache, cache_dir=cache_dir)
        self.multiple_settings = ms

    def tables(self, wavelengths_nm: npt.ArrayLike, altitude_m: float = 0.0,
               progress: Callable[[float, str], None] | None = None) -> Tables:
        return self._engine.tables(wavelengths_nm, altitude_m, progress)

    # The engine's tables hold every altitude: the camera's does not change them.
    def prepare(self, wavelengths_nm: npt.ArrayLike, altitude_m: float = 0.0,
                progress: Callable[[float, str], None] | None = None) -> str:
        return self._engine.prepare(wavelengths_nm, 0.0, progress)

    def cache_key(self, wavelengths_nm: npt.ArrayLike, altitude_m: float = 0.0) -> str:
        return self._engine.cache_key(wavelengths_nm, 0.0)

    def cache_status(self, wavelengths_nm: npt.ArrayLike, altitude_m: float = 0.0) -> str:
        return self._engine.cache_status(wavelengths_nm, 0.0)

    def scattering_orders(self) -> str:
        return self._engine.scattering_orders()

    def _radiance(self, view_dirs, sun_dir, altitude_m, wavelengths_nm, ground):
        self._engine._precompute_this_call = 0.0
        tab = self.tables(wavelengths_nm)
        self.timings["precompute_s"] = self._engine.timings["precompute_s"]
        self._precompute_this_call = self._engine._precompute_this_call
        atm = self.atmosphere
        wl = np.asarray(wavelengths_nm, float)
        E_sun = atm.solar_irradiance(wl)
        co = atm.coefficients(wl)
        r0 = atm.bottom_radius_m + altitude_m
        s = sun_dir
        N = view_dirs.shape[0]
        out = np.zeros((N, wl.size))
        chunk = max(1, 4096 * 96 // self.ray_samples)
        for a in range(0, N, chunk):
            v = view_dirs[a:a + chunk]
            out[a:a + chunk] = self._ray(v, s, r0, wl, co, E_sun, tab, ground)
        return out

    def _ray(self, v, s, r0, wl, co, E_sun, tab, ground):
        atm = self.atmosphere
        bottom, top = atm.bottom_radius_m, atm.top_radius_m
        mu0 = np.clip(v[:, 2], -1, 1)
        nu = np.clip(v @ s, -1, 1)
        M = v.shape[0]
        # start point: the camera, or where the ray enters the atmosphere
        r, mu, mu_s, valid = enter_atmosphere(r0, mu0, s[2], nu, top)
        hit = intersects_ground(r, mu, bottom)
        d_end = np.where(hit, distance_to_bottom(r, mu, bottom), distance_to_top(r, mu, top))
        d_end = np.where(np.isfinite(d_end) & valid, d_end, 0.0)
        # Gauss-Legendre nodes on [0, d_end], split at the perigee and graded towards it
        n = self.ray_samples
        half = n // 2
        x, w = np.polynomial.legendre.leggauss(half)
        d_p = np.clip(-r * mu, 0.0, d_end)
        segs = []
        for lo, hi in ((np.zeros(M), d_p), (d_p, d_end)):
            hm, hr = 0.5 * (lo + hi), 0.5 * (hi - lo)
            segs.append((hm[:, None] + hr[:, None] * x[None, :], hr[:, None] * w[None, :]))
        t = np.concatenate([segs[0][0], segs[1][0]], axis=1)          # (M, n) sorted
        wt = np.concatenate([segs[0][1], segs[1][1]], axis=1)
        ri = np.sqrt(np.maximum(t * t + 2 * r[:, None] * mu[:, None] * t + r[:, None] ** 2, 0))
        # view optical depth from the start to each node: columns over [0, t_k]
        col_v = column_along(atm, r[:, None], mu[:, None], t, n=8, segments=2)      # (C, M, n)
        tau_v = np.einsum("cmn,cw->mnw", col_v, co.extinction)
        mus_i = np.clip((r[:, None] * mu_s[:, None] + t * nu[:, None]) / ri, -1, 1)
        d_sun = distance_to_top(ri, mus_i, top)
        col_s = column_along(atm, ri, mus_i, d_sun, n=8, segments=2)
        t_sun = np.exp(-np.einsum("cmn,cw->mnw", col_s, co.extinction))
        low, dark = disc_regimes(ri, mus_i, bottom, atm.sun_angular_radius_rad)
        t_sun[dark] = 0.0
        if np.any(low):
            t_sun[low] = disc_mean_transmittance(atm, ri[low], mus_i[low], co.extinction,
                                                 centre=t_sun[low])
        rho = atm.densities(ri - bottom)                                 # (C, M, n)
        L = np.zeros((M, wl.size))
        att = np.exp(-tau_v) * t_sun * wt[..., None]                     # (M, n, W)
        for i, c in enumerate(atm.constituents):
            if c.phase is None:
                continue
            p = c.phase(nu)                                               # (M,)
            L += p[:, None] * np.einsum("mn,mnw->mw", rho[i], att) * co.scattering[i][None, :]
        L *= E_sun[None, :]
        # orders >= 2 from the converged tables
        L += tab.multiple_scattering(r, mu, mu_s, nu) * E_sun[None, :]
        if ground and np.any(hit & valid):
            h = hit & valid
            rh, muh, mush, nuh, dh = r[h], mu[h], mu_s[h], nu[h], d_end[h]
            tau_g = np.einsum("cm,cw->mw", column_along(atm, rh, muh, dh, n=32), co.extinction)
            mus_g = np.clip((rh * mush + dh * nuh) / bottom, -1, 1)
            avg = sun_disc_average_cosine(mus_g, atm.sun_angular_radius_rad)
            col_gs = column_along(atm, np.full_like(mus_g, bottom), mus_g,
                                  distance_to_top(bottom, mus_g, top), n=32)
            direct = np.exp(-np.einsum("cm,cw->mw", col_gs, co.extinction)) * avg[:, None]
            Eg = (direct + tab.ground_irradiance(mus_g)) * E_sun[None, :]
            L[h] += np.exp(-tau_g) * co.ground_albedo[None, :] / np.pi * Eg
        L[~valid] = 0.0
        return L

    def _aerial(self, view_dirs, distances_m, sun_dir, altitude_m, wavelengths_nm):
        """The engine's aerial march (``bruneton08.aerial``) on the engine's tables, its
        scattering density formed from this model's own sky at every sun (direct
        single scattering, converged orders >= 2, the lit ground)."""
        from .bruneton08.aerial import aerial_blocks, density_sources
        tab = self.tables(wavelengths_nm, altitude_m)

        def sky(d: np.ndarray, s: np.ndarray, h: float) -> np.ndarray:
            return self._radiance(d, s, h, wavelengths_nm, True)
        return aerial_blocks(self.atmosphere, tab, view_dirs, distances_m, sun_dir,
                             altitude_m, sky, sky_always=True,
                             sources=density_sources(self.multiple_settings))

    def sky_irradiance(self, sun_dir: npt.ArrayLike, altitude_m: float = 0.0,
                       wavelengths_nm: npt.ArrayLike = (440.0, 550.0, 680.0)) -> np.ndarray:
        return self._engine.sky_irradiance(sun_dir, altitude_m, wavelengths_nm)

    @property
    def order_energy(self) -> list[list[float]]:
        return [t.order_energy for t in self._engine._tables.values()]


#: Sun elevation over a point's own horizon (rad) below which its transmittance is
#: averaged over the solar disc: there the optical depth changes across the disc
#: enough to matter (at 10 deg, about 5e-4 of T on the ground at 440 nm).
DISC_MEAN_BELOW_RAD = float(np.radians(10.0))
#: Gauss-Legendre nodes over the disc's visible vertical chord.
DISC_NODES = 6


def disc_regimes(r: np.ndarray, mu_s: np.ndarray, bottom: float,
                 alpha: float) -> tuple[np.ndarray, np.ndarray]:
    """(low, dark): where the sun, seen from radius r at zenith cosine mu_s, is less
    than ``DISC_MEAN_BELOW_RAD`` above the planet's horizon with part of its disc
    above it, and where all of the disc is below the horizon."""
    theta = np.arccos(np.clip(mu_s, -1.0, 1.0))
    th_h = np.pi - np.arcsin(np.minimum(bottom / np.asarray(r, dtype=np.float64), 1.0))
    dark = theta >= th_h + alpha
    return (theta > th_h - DISC_MEAN_BELOW_RAD) & ~dark, dark


def disc_mean_transmittance(atm: Atmosphere, r: np.ndarray, mu_s: np.ndarray,
                            extinction: np.ndarray, n: int = DISC_NODES,
                            centre: np.ndarray | None = None) -> np.ndarray:
    """T(y, sun) (N, W) averaged over a uniform solar disc, the part below the
    planet's horizon dark: V(u) times the mean of exp(-tau) over the visible
    part, its points' zenith angles theta + alpha sin(phi) with weight cos^2 phi
    (the disc's projection on the vertical), phi over [-pi/2, asin(-u / alpha)],
    u the disc centre's angle below the horizon. Optical depths by quadrature of
    the density profiles (``column_along``), no table.

    Where all of the disc is above the horizon, and ``centre`` (the centre's
    transmittance, (N, W)) is given, the mean is centre x the mean of
    exp(-(tau_k - tau_centre)), the differences from a coarser quadrature of
    the same rays (its error cancels between them): a sky with the sun 2 deg up
    takes 22 s instead of 48 s for 8192 views."""
    alpha = atm.sun_angular_radius_rad
    bottom, top = atm.bottom_radius_m, atm.top_radius_m
    r = np.asarray(r, dtype=np.float64)
    theta = np.arccos(np.clip(mu_s, -1.0, 1.0))
    th_h = np.pi - np.arcsin(np.minimum(bottom / r, 1.0))
    u = theta - th_h
    zen, wk = disc_chord(theta, u, alpha, n)                             # (N, n)
    T = np.empty(zen.shape + (extinction.shape[1],))                     # (N, n, W)

    def tau(rows, angles, nodes, pieces):
        mu = np.cos(np.clip(angles, 0.0, np.pi))
        rr = np.broadcast_to(r[rows].reshape((-1,) + (1,) * (mu.ndim - 1)), mu.shape)
        col = column_along(atm, rr, mu, distance_to_top(rr, mu, top), n=nodes, segments=pieces)
        return np.einsum("c...,cw->...w", col, extinction)

    whole = (u <= -alpha) if centre is not None else np.zeros(u.shape, bool)
    part = ~whole
    if np.any(part):
        T[part] = np.exp(-tau(part, zen[part], 8, 2))
    if np.any(whole):
        d_tau = tau(whole, zen[whole], 4, 1) - tau(whole, theta[whole], 4, 1)[:, None, :]
        T[whole] = np.asarray(centre)[whole][:, None, :] * np.exp(-d_tau)
    mean = np.einsum("mk,mkw->mw", wk, T) / np.maximum(wk.sum(axis=1), 1e-300)[:, None]
    return mean * disc_visible_fraction(u, alpha)[:, None]


def refinement_study(atm: Atmosphere, view_dirs: npt.ArrayLike, sun_dir: npt.ArrayLike,
                     wavelengths_nm: npt.ArrayLike = (440.0, 550.0, 680.0),
                     altitude_m: float = 0.0) -> float:
    """Relative RMS difference between the reference and a twice-coarser one (fraction)."""
    fine = Reference(atm, use_cache=True)
    cs = DEFAULT_OPTIONS["multiple_settings"]
    from dataclasses import replace
    coarse = Reference(atm, ray_samples=fine.ray_samples // 2,
                       multiple_settings=replace(cs, n_r=cs.n_r // 2, n_mu=cs.n_mu // 2,
                                                 n_mu_s=cs.n_mu_s // 2,
                                                 density_theta=cs.density_theta // 2,
                                                 density_phi=cs.density_phi // 2))
    Lf = fine.radiance(view_dirs, sun_dir, altitude_m, wavelengths_nm)
    Lc = coarse.radiance(view_dirs, sun_dir, altitude_m, wavelengths_nm)
    return float(np.sqrt(np.mean((Lc - Lf) ** 2)) / np.sqrt(np.mean(Lf ** 2)))
