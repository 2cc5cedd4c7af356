"""Precomputed multiple scattering: the table engine behind ``bruneton08``.

Bruneton & Neyret 2008, "Precomputed Atmospheric Scattering" (Comput. Graph.
Forum 27(4)), sections 4-5, with the parameterisation and the algorithm
structure of Bruneton's 2017 reference implementation ("a new
implementation", functions.glsl):

* transmittance T(r, mu): here stored as optical depth so that huge optical
  depths neither underflow nor divide 0 by 0 (2017 stores exp(-tau));
* single scattering S1(r, mu, mu_s, nu) per phase group, without the phase
  function (2008 eq. 7 / 2017 ``ComputeSingleScattering``);
* scattering density J_n (2017 ``ComputeScatteringDensity``, 2008 eq. 9) --
  computed here as one matrix product per sun angle on a sun-centred
  direction quadrature (see ``_DensityOperator``), instead of per-texel
  sampling, which turns the costliest step into BLAS work;
* multiple scattering S_n (2017 ``ComputeMultipleScattering``, 2008 eq. 10)
  by integrating J_n along each texel's ray, with nu exactly on its nodes
  (nu is constant along a ray) so the 4-D lookup reduces to 3-D;
* ground irradiance E_n (2017 ``ComputeIndirectIrradiance``).

The 4-D tables are indexed ``[r, mu, mu_s, nu, wavelength]``. The mu axis has
two halves, rays that hit the ground (first half) and rays that do not, and
lookups never interpolate across the horizon: this is what removes the
horizon seam of the texture-based original.

Units: lengths in m, radiance in W m^-2 sr^-1 nm^-1 per unit solar spectral
irradiance (tables store radiance for E_sun = 1; models multiply by the
solar spectrum).
"""
from __future__ import annotations

import functools
import time
from dataclasses import dataclass, field

import numpy as np

from . import phase as phase_mod
from .geometry import distance_to_top, horizon_mu
from .transmittance import column_along

#: Part of every table cache key: bump when a change alters table values.
ENGINE_VERSION = 5

DEFAULT_MU_S_MIN = -0.5   # cos(120 deg): twilight to 30 deg below the horizon (2017's float choice)


#: View-zenith mappings of ``Grid`` (see ``Grid.mu_nodes``).
MU_MAPS = ("2017", "angle")
#: View-sun angle mappings of ``Grid`` (see ``Grid.nu_nodes``).
NU_MAPS = ("2017", "angle")
#: Sun-zenith mappings of ``Grid`` (see ``Grid.mu_s_nodes``).
MU_S_MAPS = ("2017", "angle")


#: Linear share of the "angle" mu_s mapping (``Grid.mu_s_nodes``).
MU_S_ANGLE_C = 0.2


def _mus_y_of(e_deg):
    """Inverse of e = 90 (c y + (1 - c) y |y|) (deg) for the "angle" mu_s map."""
    c = MU_S_ANGLE_C
    t = np.abs(np.asarray(e_deg, dtype=np.float64)) / 90.0
    y = (-c + np.sqrt(c * c + 4.0 * (1.0 - c) * t)) / (2.0 * (1.0 - c))
    return np.sign(e_deg) * y


def _unit_to_index(x, n):
    """Continuous texel index (0..n-1) of a unit-range coordinate."""
    return np.clip(x, 0.0, 1.0) * (n - 1)


def _lerp_index(idx, n):
    i0 = np.clip(np.floor(idx).astype(np.int64), 0, max(n - 2, 0))
    f = idx - i0
    if n == 1:
        return i0 * 0, np.zeros_like(idx)
    return i0, np.clip(f, 0.0, 1.0)


@dataclass
class Grid:
    """Bruneton 2017 (r, mu, mu_s, nu) parameterisation on a node grid.

    ``r_nodes`` may be a subset (a single camera altitude); the mapping of r
    is then the identity on that list.
    """
    bottom: float
    top: float
    n_r: int
    n_mu: int
    n_mu_s: int
    n_nu: int
    mu_s_min: float = DEFAULT_MU_S_MIN
    mu_map: str = "2017"
    nu_map: str = "2017"
    mu_s_map: str = "2017"

    def __post_init__(self):
        if self.mu_s_map not in MU_S_MAPS:
            raise ValueError(f"mu_s mapping {self.mu_s_map!r} is not one of {sorted(MU_S_MAPS)}")
        if self.mu_map not in MU_MAPS:
            raise ValueError(f"mu mapping {self.mu_map!r} is not one of {sorted(MU_MAPS)}")
        if self.nu_map not in NU_MAPS:
            raise ValueError(f"nu mapping {self.nu_map!r} is not one of {sorted(NU_MAPS)}")
        if self.n_mu % 2 or self.n_mu < 4:
            raise ValueError(f"mu resolution {self.n_mu} must be even and >= 4")
        for nm, v in (("r", self.n_r), ("mu_s", self.n_mu_s), ("nu", self.n_nu)):
            if v < 2:
                raise ValueError(f"{nm} resolution {v} must be >= 2")
        self.H = np.sqrt(self.top ** 2 - self.bottom ** 2)
        self.half = self.n_mu // 2

    # -- r ----------------------------------------------------------------------
    def r_nodes(self):
        x = np.linspace(0.0, 1.0, self.n_r)
        rho = x * self.H
        return np.sqrt(rho ** 2 + self.bottom ** 2)

    def r_index(self, r):
        rho = np.sqrt(np.maximum(r * r - self.bottom ** 2, 0.0))
        return _unit_to_index(rho / self.H, self.n_r)

    @classmethod
    def from_settings(cls, atm, st):
        """The grid of a ``TableSettings`` for this atmosphere."""
        return cls(atm.bottom_radius_m, atm.top_radius_m, st.n_r, st.n_mu, st.n_mu_s, st.n_nu,
                   st.mu_s_min, st.mu_map, st.nu_map, st.mu_s_map)

    # -- mu ---------------------------------------------------------------------
    # Two mappings of each half of the mu axis to x in [0, 1] (x = 1 on the horizon):
    # "2017": x linear in the distance to the ground or to the top (2017
    #   ``GetScatteringTextureUvwzFromRMuMuSNu``). Seen from the ground it puts
    #   few nodes overhead: with a 60 km atmosphere the first sky cell spans
    #   zenith angles 0-39 deg at 48 nodes per half.
    # "angle": the angle from the horizon direction, a = A (1 - x)^2, with A the
    #   half's angular range at r: the cell at the horizon spans A / (n - 1)^2,
    #   the one at the zenith (or nadir) about 2 A / (n - 1), for n nodes per half.
    def _horizon_angle(self, r):
        """Zenith angle of the horizon direction at radius r (rad), pi/2 on the ground."""
        return np.pi - np.arcsin(np.clip(self.bottom / np.maximum(r, self.bottom), -1.0, 1.0))

    def mu_nodes(self, r):
        """(n_r, n_mu) view zenith cosines; first half ground rays, second sky."""
        if self.mu_map == "angle":
            return self._mu_nodes_angle(r)
        r = np.asarray(r, dtype=np.float64)[:, None]
        rho = np.sqrt(np.maximum(r * r - self.bottom ** 2, 0.0))
        h = self.half
        xg = (h - 1 - np.arange(h)) / (h - 1)            # ground half: j=0 horizon .. h-1 nadir (2017 order)
        xs = np.arange(h) / (h - 1)                      # sky half: zenith .. horizon
        dmin, dmax = r - self.bottom, rho
        d = dmin + xg[None, :] * (dmax - dmin)
        with np.errstate(divide="ignore", invalid="ignore"):
            mug = np.where(d > 0, -(rho ** 2 + d ** 2) / (2 * r * d), -1.0)
        dmin, dmax = self.top - r, rho + self.H
        d = dmin + xs[None, :] * (dmax - dmin)
        with np.errstate(divide="ignore", invalid="ignore"):
            mus = np.where(d > 0, (self.H ** 2 - rho ** 2 - d ** 2) / (2 * r * d), 1.0)
        # The nodes at x = 1 (j = 0 and j = n_mu - 1) sit exactly on the horizon,
        # where a ray is tangent to the ground; nudge every node to its own side
        # (a sky node classified as a ground ray would lose its whole path).
        return self._nudge(r[:, 0], np.clip(np.concatenate([mug, mus], axis=1), -1.0, 1.0))

    def _nudge(self, r, mu):
        """Move each half's nodes 1e-9 off the horizon onto their own side."""
        h = self.half
        hz = horizon_mu(r, self.bottom)
        eps = 1e-9
        mu[:, :h] = np.minimum(mu[:, :h], (hz - eps)[:, None])
        mu[:, h:] = np.maximum(mu[:, h:], (hz + eps)[:, None])
        return np.clip(mu, -1.0, 1.0)

    def _mu_nodes_angle(self, r):
        r = np.asarray(r, dtype=np.float64)
        th = self._horizon_angle(r)[:, None]
        h = self.half
        xg = (h - 1 - np.arange(h)) / (h - 1)            # ground half: j=0 horizon .. h-1 nadir
        xs = np.arange(h) / (h - 1)                      # sky half: zenith .. horizon
        mug = np.cos(th + (np.pi - th) * (1.0 - xg[None, :]) ** 2)
        mus = np.cos(th - th * (1.0 - xs[None, :]) ** 2)
        return self._nudge(r, np.concatenate([mug, mus], axis=1))

    def _mu_index_angle(self, r, mu, ground):
        th = self._horizon_angle(r)
        theta = np.arccos(np.clip(mu, -1.0, 1.0))
        h = self.half
        with np.errstate(divide="ignore", invalid="ignore"):
            ag = np.clip((theta - th) / (np.pi - th), 0.0, 1.0)
            as_ = np.clip((th - theta) / th, 0.0, 1.0)
        ig = (h - 1) * np.sqrt(ag)                       # 1 - x = sqrt(a / A)
        isk = h + (h - 1) * (1.0 - np.sqrt(as_))
        return np.where(ground, ig, isk)

    def mu_index(self, r, mu, ground):
        """Continuous index along the full mu axis, staying within the ray's half."""
        if self.mu_map == "angle":
            return self._mu_index_angle(r, mu, ground)
        rho = np.sqrt(np.maximum(r * r - self.bottom ** 2, 0.0))
        rmu = r * mu
        disc = rmu * rmu - r * r + self.bottom ** 2
        h = self.half
        # ground rays
        dg = -rmu - np.sqrt(np.maximum(disc, 0.0))
        dmin, dmax = r - self.bottom, rho
        with np.errstate(divide="ignore", invalid="ignore"):
            xg = np.where(dmax > dmin, (dg - dmin) / np.where(dmax > dmin, dmax - dmin, 1.0), 0.0)
        ig = (h - 1) * (1.0 - np.clip(xg, 0.0, 1.0))
        # sky rays
        ds = -rmu + np.sqrt(np.maximum(disc + self.H ** 2, 0.0))
        dmin, dmax = self.top - r, rho + self.H
        xs = (ds - dmin) / (dmax - dmin)
        isk = h + (h - 1) * np.clip(xs, 0.0, 1.0)
        return np.where(ground, ig, isk)

    def mu_cell(self, r, mu, ground=None):
        """(ground, lower mu node, fraction): the interpolation cell along the mu
        axis, kept inside the ray's half (never across the horizon)."""
        if ground is None:
            ground = (mu < 0.0) & (r * r * (mu * mu - 1.0) + self.bottom ** 2 >= 0.0)
        im = self.mu_index(r, mu, ground)
        h = self.half
        lo = np.where(ground, 0, h)
        hi = np.where(ground, h - 1, self.n_mu - 1)
        i_m = np.clip(np.floor(im), lo, hi - 1).astype(np.int64)
        return ground, i_m, np.clip(im - i_m, 0.0, 1.0)

    # -- mu_s -------------------------------------------------------------------
    def _mus_A(self):
        dmin, dmax = self.top - self.bottom, self.H
        D = distance_to_top(self.bottom, self.mu_s_min, self.top)
        return (D - dmin) / (dmax - dmin), dmin, dmax

    # "2017": 2017 ``GetScatteringTextureUvwzFromRMuMuSNu``, dense around the
    #   horizon, but with 24 nodes a single cell spans sun elevations 40-90 deg.
    # "angle": sun elevation e = 90 deg (c y + (1 - c) y |y|), c = MU_S_ANGLE_C,
    #   y linear in x from y(e_min) to 1: cells grow from ~1.5 deg at the
    #   horizon to ~10 deg overhead (24 nodes, e_min = -30 deg).
    def _mus_y(self):
        return float(_mus_y_of(np.degrees(np.arcsin(np.clip(self.mu_s_min, -1.0, 1.0)))))

    def mu_s_nodes(self):
        if self.mu_s_map == "angle":
            y = np.linspace(self._mus_y(), 1.0, self.n_mu_s)
            c = MU_S_ANGLE_C
            e = np.radians(90.0 * (c * y + (1.0 - c) * y * np.abs(y)))
            nodes = np.sin(e)
            nodes[-1] = 1.0
            return nodes
        x = np.linspace(0.0, 1.0, self.n_mu_s)
        A, dmin, dmax = self._mus_A()
        a = (A - x * A) / (1.0 + x * A)
        d = dmin + np.minimum(a, A) * (dmax - dmin)
        with np.errstate(divide="ignore", invalid="ignore"):
            mus = np.where(d > 0, (self.H ** 2 - d ** 2) / (2 * self.bottom * d), 1.0)
        return np.clip(mus, -1.0, 1.0)

    def mu_s_index(self, mu_s):
        if self.mu_s_map == "angle":
            y = _mus_y_of(np.degrees(np.arcsin(np.clip(mu_s, -1.0, 1.0))))
            y0 = self._mus_y()
            return _unit_to_index((y - y0) / (1.0 - y0), self.n_mu_s)
        A, dmin, dmax = self._mus_A()
        d = distance_to_top(self.bottom, np.clip(mu_s, -1, 1), self.top)
        a = (d - dmin) / (dmax - dmin)
        x = np.maximum(1.0 - a / A, 0.0) / (1.0 + a)
        return _unit_to_index(x, self.n_mu_s)

    # -- nu ---------------------------------------------------------------------
    # "2017": uniform in nu. "angle": view-sun angle gamma = 180 deg (1 - x)^2,
    # dense around the sun, where the aerosols' forward lobe makes the sky vary
    # fastest: at 16 nodes the cells span 0.8, 2.4, 4 ... deg from the sun and
    # 23 deg at the antisun (uniform nu: the first cell spans 0-30 deg).
    def nu_nodes(self):
        if self.nu_map == "angle":
            nodes = np.cos(np.pi * (1.0 - np.linspace(0.0, 1.0, self.n_nu)) ** 2)
            nodes[0], nodes[-1] = -1.0, 1.0
            return nodes
        return np.linspace(-1.0, 1.0, self.n_nu)

    def nu_index(self, nu):
        if self.nu_map == "angle":
            return _unit_to_index(1.0 - np.sqrt(np.arccos(np.clip(nu, -1.0, 1.0)) / np.pi), self.n_nu)
        return _unit_to_index((np.asarray(nu) + 1.0) * 0.5, self.n_nu)


class OpticalDepthTable:
    """Optical depth tau(r, mu) (W per node) from (r, mu) to the top of the atmosphere.

    2017 ``ComputeTransmittanceToTopAtmosphereBoundary`` parameterisation
    (x_r = rho / H, x_mu = (d - d_min) / (d_max - d_min)), rays that reach the
    top without touching the ground only; columns by Gauss-Legendre.
    """

    def __init__(self, atm, extinction, n_r=64, n_mu=256):
        self.bottom, self.top = atm.bottom_radius_m, atm.top_radius_m
        self.H = np.sqrt(self.top ** 2 - self.bottom ** 2)
        self.n_r, self.n_mu = n_r, n_mu
        xr = np.linspace(0, 1, n_r)
        xm = np.linspace(0, 1, n_mu)
        rho = xr * self.H
        r = np.sqrt(rho ** 2 + self.bottom ** 2)[:, None]
        dmin = self.top - r
        dmax = rho[:, None] + self.H
        d = dmin + xm[None, :] * (dmax - dmin)
        with np.errstate(divide="ignore", invalid="ignore"):
            mu = np.where(d > 0, (self.H ** 2 - rho[:, None] ** 2 - d ** 2) / (2 * r * d), 1.0)
        mu = np.clip(mu, -1, 1)
        # 8 nodes per graded piece: within 1e-12 of 32 nodes (measured, earth)
        col = column_along(atm, np.broadcast_to(r, mu.shape), mu, d, n=8)    # (C, n_r, n_mu)
        self.tau = np.einsum("crm,cw->rmw", col, extinction)
        self.set_columns(np.moveaxis(col, 0, -1), extinction)

    def set_columns(self, columns, extinction):
        """Keep the constituent columns (n_r, n_mu, C) when there are fewer
        constituents than wavelengths: lookups then interpolate C numbers and
        multiply by the (C, W) extinction (the same result, linear)."""
        self.columns, self.extinction = None, None
        if columns is not None and columns.shape[-1] < self.tau.shape[-1]:
            self.columns = np.ascontiguousarray(columns, dtype=np.float64)
            self.extinction = np.asarray(extinction, dtype=np.float64)

    def lookup(self, r, mu):
        """tau (..., W) by bilinear interpolation; mu below the horizon is clamped to it."""
        r = np.asarray(r, dtype=np.float64)
        mu = np.asarray(mu, dtype=np.float64)
        rho = np.sqrt(np.maximum(r * r - self.bottom ** 2, 0.0))
        d = distance_to_top(r, mu, self.top)
        dmin = self.top - r
        dmax = rho + self.H
        xm = np.clip((d - dmin) / np.maximum(dmax - dmin, 1e-9), 0, 1)
        xr = np.clip(rho / self.H, 0, 1)
        i, fi = _lerp_index(xr * (self.n_r - 1), self.n_r)
        j, fj = _lerp_index(xm * (self.n_mu - 1), self.n_mu)
        cols = getattr(self, "columns", None)
        t = self.tau if cols is None else cols
        C = t.shape[-1]
        flat = t.reshape(-1, C)
        base = (i * self.n_mu + j).reshape(-1)          # flat takes: far faster than t[i, j]
        fi = fi.reshape(-1, 1)
        fj = fj.reshape(-1, 1)
        v = (np.take(flat, base, axis=0) * ((1 - fi) * (1 - fj)) +
             np.take(flat, base + 1, axis=0) * ((1 - fi) * fj) +
             np.take(flat, base + self.n_mu, axis=0) * (fi * (1 - fj)) +
             np.take(flat, base + self.n_mu + 1, axis=0) * (fi * fj))
        v = v.reshape(np.shape(i) + (C,))
        return v if cols is None else v @ self.extinction


def sun_visibility(r, mu_s, bottom, sun_angular_radius):
    """Fraction of the solar disc above the planet's horizon seen from radius r.

    2017 ``GetTransmittanceToSun``: a smoothstep of width one disc diameter
    around the geometric horizon cos(theta_h) = -sqrt(1 - (R/r)^2).
    """
    sin_h = bottom / np.asarray(r, dtype=np.float64)
    cos_h = -np.sqrt(np.maximum(1.0 - sin_h * sin_h, 0.0))
    w = sin_h * sun_angular_radius
    t = np.clip((mu_s - cos_h + w) / (2.0 * w), 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


_POOL = None


def _workers():
    """Threads for the precompute's independent slices (numpy releases the GIL
    in its loops); SKYBAKE_THREADS overrides, 1 turns threading off."""
    import os
    v = os.environ.get("SKYBAKE_THREADS")
    if v:
        try:
            return max(1, int(v))
        except ValueError:
            raise ValueError(f"SKYBAKE_THREADS = {v!r}: must be a whole number >= 1") from None
    return max(1, min(4, os.cpu_count() or 1))


def _for_each(fn, items):
    """fn(item) for every item, on a small thread pool; results in order."""
    global _POOL
    items = list(items)
    n = _workers()
    if n == 1 or len(items) < 2:
        return [fn(i) for i in items]
    if _POOL is None or _POOL[0] != n:
        from concurrent.futures import ThreadPoolExecutor
        _POOL = (n, ThreadPoolExecutor(max_workers=n, thread_name_prefix="skybake"))
    return list(_POOL[1].map(fn, items))


@functools.lru_cache(maxsize=64)
def _gl(n):
    x, w = np.polynomial.legendre.leggauss(n)
    x.setflags(write=False)
    w.setflags(write=False)
    return x, w


@dataclass
class TableSettings:
    """Resolutions and sample counts of the precompute (defaults: Bruneton 2017)."""
    n_r: int = 32
    n_mu: int = 128
    n_mu_s: int = 32
    n_nu: int = 8
    transmittance_r: int = 64
    transmittance_mu: int = 256
    ray_samples: int = 32          # Gauss-Legendre nodes along each texel's ray
    density_theta: int = 24        # sun-centred quadrature for J: polar nodes
    density_phi: int = 12          # ... azimuth nodes over [0, pi] (mirror-symmetric)
    max_orders: int = 4            # orders of scattering, single included
    order_tolerance: float = 0.0   # stop when an order adds < tol of the running total (0: never)
    extrapolate_tail: bool = True  # add the geometric tail of the orders not computed
    mu_s_min: float = DEFAULT_MU_S_MIN
    mu_map: str = "2017"           # view-zenith mapping of the grid (``Grid.mu_nodes``)
    nu_map: str = "2017"           # view-sun angle mapping (``Grid.nu_nodes``)
    mu_s_map: str = "2017"         # sun-zenith mapping (``Grid.mu_s_nodes``)
    dtype: str = "float32"

    def key(self):
        return dict(self.__dict__)


@dataclass
class Tables:
    """The precomputed tables and what is needed to look them up."""
    grid: Grid
    wavelengths_nm: np.ndarray
    depth: OpticalDepthTable
    phase_groups: list                   # phase functions of the single-scattering groups
    single: np.ndarray                   # (G, R, MU, MUS, NU, W), no phase, E_sun = 1
    multiple: np.ndarray | None          # (R, MU, MUS, NU, W) orders >= 2, phase included
    irradiance: np.ndarray               # (R, MUS, W) indirect irradiance (orders >= 1 of sky light)
    orders_used: int = 1
    order_energy: list = field(default_factory=list)
    timings: dict = field(default_factory=dict)
    r_values: np.ndarray | None = None   # radii of the single-table slices
    mgrid: Grid | None = None            # grid of ``multiple`` and ``irradiance``

    # -- lookup -----------------------------------------------------------------
    def _corners(self, r, mu, mu_s, nu, r_values=None, grid=None):
        g = grid or self.grid
        ground, i_mu, f_mu = g.mu_cell(r, mu)
        if r_values is None:
            ir = g.r_index(r)
            n_r = g.n_r
        else:
            ir = np.interp(r, r_values, np.arange(len(r_values))) if len(r_values) > 1 \
                else np.zeros_like(r)
            n_r = len(r_values)
        i_r, f_r = _lerp_index(ir, n_r)
        i_s, f_s = _lerp_index(g.mu_s_index(mu_s), g.n_mu_s)
        nu_lo = mu * mu_s - np.sqrt(np.maximum((1 - mu * mu) * (1 - mu_s * mu_s), 0.0))
        nu_hi = mu * mu_s + np.sqrt(np.maximum((1 - mu * mu) * (1 - mu_s * mu_s), 0.0))
        i_n, f_n = _lerp_index(g.nu_index(np.clip(nu, nu_lo, nu_hi)), g.n_nu)
        return (i_r, f_r), (i_mu, f_mu), (i_s, f_s), (i_n, f_n), ground

    @staticmethod
    def _quadlinear(table, c):
        (i_r, f_r), (i_m, f_m), (i_s, f_s), (i_n, f_n), _ = c
        out = 0.0
        r_steps = ((0, 1 - f_r), (1, f_r)) if table.shape[0] > 1 else ((0, 1.0 + 0 * f_r),)
        for dr, wr in r_steps:
            for dm, wm in ((0, 1 - f_m), (1, f_m)):
                for ds, ws in ((0, 1 - f_s), (1, f_s)):
                    w3 = wr * wm * ws
                    for dn, wn in ((0, 1 - f_n), (1, f_n)):
                        out = out + (w3 * wn)[..., None] * table[i_r + dr, i_m + dm, i_s + ds, i_n + dn]
        return out

    def scattering(self, r, mu, mu_s, nu):
        """In-scattered radiance (..., W) per unit solar irradiance, all orders."""
        r, mu, mu_s, nu = np.broadcast_arrays(*(np.asarray(a, dtype=np.float64) for a in (r, mu, mu_s, nu)))
        return self.single_scattering(r, mu, mu_s, nu) + self.multiple_scattering(r, mu, mu_s, nu)

    def single_scattering(self, r, mu, mu_s, nu):
        """Single-scattering part (..., W), phase functions applied."""
        if self.r_values is not None:
            lo, hi = self.r_values[0], self.r_values[-1]
            if np.any(r < lo - 1.0) or np.any(r > hi + 1.0):
                raise ValueError(f"these tables hold altitudes {lo - self.grid.bottom:g}-"
                                 f"{hi - self.grid.bottom:g} m only; got "
                                 f"{np.min(r) - self.grid.bottom:g}-{np.max(r) - self.grid.bottom:g} m")
        c = self._corners(r, mu, mu_s, nu, self.r_values)
        out = np.zeros(np.shape(r) + (self.single.shape[-1],))
        for gi, ph in enumerate(self.phase_groups):
            out += ph(nu)[..., None] * self._quadlinear(self.single[gi], c)
        return out

    def multiple_scattering(self, r, mu, mu_s, nu):
        """Orders >= 2 (..., W), phase included; zero without multiple scattering.

        Interpolated linearly in r, geometrically in mu_s (``blend_mu_s``: below
        the horizon the sky falls by an order of magnitude every few degrees of
        sun elevation), then linearly in mu and nu: the order in which a camera
        slice (``bruneton08.render_sliced``) gives the same numbers.
        """
        if self.multiple is None:
            return np.zeros(np.shape(r) + (self.single.shape[-1],))
        c = self._corners(r, mu, mu_s, nu, grid=self.mgrid)
        return _multiple_lookup(self.multiple, c)

    def ground_irradiance(self, mu_s):
        """Indirect (sky) irradiance on the ground (..., W) per unit solar irradiance."""
        g = self.mgrid
        i_s, f_s = _lerp_index(g.mu_s_index(np.asarray(mu_s, float)), g.n_mu_s)
        E = self.irradiance[0]
        return (1 - f_s)[..., None] * E[i_s] + f_s[..., None] * E[i_s + 1]

    def irradiance_at(self, r, mu_s):
        """Indirect irradiance (..., W) on a horizontal plane at radius r, per unit E_sun."""
        g = self.mgrid
        i_r, f_r = _lerp_index(g.r_index(np.asarray(r, float)), g.n_r)
        i_s, f_s = _lerp_index(g.mu_s_index(np.asarray(mu_s, float)), g.n_mu_s)
        E = self.irradiance
        fr, fs = f_r[..., None], f_s[..., None]
        return ((1 - fr) * ((1 - fs) * E[i_r, i_s] + fs * E[i_r, i_s + 1]) +
                fr * ((1 - fs) * E[i_r + 1, i_s] + fs * E[i_r + 1, i_s + 1]))


def _multiple_lookup(table, c):
    """Orders >= 2 (..., W) from corners ``c`` of ``Tables._corners``: per (mu, nu)
    corner, linear in r, then ``blend_mu_s`` between the two mu_s nodes."""
    (i_r, f_r), (i_m, f_m), (i_s, f_s), (i_n, f_n), _ = c
    r_steps = ((0, 1 - f_r), (1, f_r)) if table.shape[0] > 1 else ((0, 1.0 + 0 * f_r),)
    fs = f_s[..., None]
    out = 0.0
    for dm, wm in ((0, 1 - f_m), (1, f_m)):
        for dn, wn in ((0, 1 - f_n), (1, f_n)):
            at = []
            for ds in (0, 1):
                v = 0.0
                for dr, wr in r_steps:
                    v = v + wr[..., None] * np.asarray(table[i_r + dr, i_m + dm, i_s + ds, i_n + dn],
                                                       dtype=np.float64)
                at.append(v)
            out = out + (wm * wn)[..., None] * blend_mu_s(at[0], at[1], fs)
    return out


def blend_mu_s(lo, hi, f):
    """Interpolate multiple scattering between two mu_s nodes: lo^(1-f) hi^f where
    both are positive (exact for a sky that falls exponentially with the sun's
    elevation, as in twilight), linear elsewhere (docs/bruneton_accuracy.md)."""
    lo = np.asarray(lo)
    hi = np.asarray(hi)
    f = np.asarray(f, dtype=lo.dtype if lo.dtype.kind == "f" else np.float64)
    pos = (lo > 0) & (hi > 0)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        geo = np.exp((1 - f) * np.log(np.where(pos, lo, 1)) + f * np.log(np.where(pos, hi, 1)))
    return np.where(pos, geo, (1 - f) * lo + f * hi)


def phase_groups(atm):
    """Group scattering constituents by phase function: [(phase, [indices])]."""
    groups = []
    for i, c in enumerate(atm.constituents):
        if c.phase is None:
            continue
        for ph, idx in groups:
            if ph == c.phase:
                idx.append(i)
                break
        else:
            groups.append((c.phase, [i]))
    return groups


class _DensityOperator:
    """J(target directions) = sum_g sigma_g(r) * K_g @ L(source directions).

    For one sun zenith cosine mu_s, source directions form a sun-centred
    product quadrature: cos(gamma) (angle to the sun) on Gauss-Legendre nodes
    graded towards the sun (``phase.gauss_legendre_peaked``) and azimuth
    around the sun on [0, pi] (the field is mirror-symmetric about the
    vertical plane through the sun). Targets are (mu, nu) nodes. Each row of
    K_g is normalised so that the discrete phase function integrates to
    exactly 1 (energy conserving). 2017 ``ComputeScatteringDensity``
    integrates the same quantity with 16 x 32 uniform samples per texel.
    """

    def __init__(self, mu_t, nu_t, mu_s, phases, n_theta, n_phi, peak_g):
        ct, wt = phase_mod.gauss_legendre_peaked(peak_g, n_theta)
        st = np.sqrt(np.maximum(1 - ct * ct, 0))
        ph = (np.arange(n_phi) + 0.5) * np.pi / n_phi
        sin_s = np.sqrt(max(1 - mu_s * mu_s, 0.0))
        sun = np.array([sin_s, 0.0, mu_s])
        e1 = np.array([mu_s, 0.0, -sin_s])
        e2 = np.array([0.0, 1.0, 0.0])
        dirs = (ct[:, None, None] * sun + (st[:, None] * np.cos(ph)[None, :])[..., None] * e1 +
                (st[:, None] * np.sin(ph)[None, :])[..., None] * e2).reshape(-1, 3)
        self.src_mu = np.clip(dirs[:, 2], -1, 1)
        self.src_nu = np.clip(dirs @ sun, -1, 1)
        self.src_w = (wt[:, None] * (2.0 * np.pi / n_phi) * np.ones(n_phi)[None, :]).reshape(-1)
        mu_t = np.asarray(mu_t, float)
        nu_t = np.asarray(nu_t, float)
        sin_t = np.sqrt(np.maximum(1 - mu_t ** 2, 0))
        den = sin_t * sin_s
        with np.errstate(divide="ignore", invalid="ignore"):
            cphi = np.where(den > 1e-12, (nu_t - mu_t * mu_s) / np.where(den > 1e-12, den, 1), 1.0)
        cphi = np.clip(cphi, -1, 1)
        tgt = np.stack([sin_t * cphi, sin_t * np.sqrt(1 - cphi ** 2), mu_t], axis=-1)
        c1 = np.clip(tgt @ dirs.T, -1, 1)
        c2 = np.clip(tgt @ (dirs * np.array([1.0, -1.0, 1.0])).T, -1, 1)
        half_w = 0.5 * self.src_w
        self.K = []
        self.raw_row_sums = []      # quadrature of the phase integral before normalising (ideal: 1)
        for ph_fn in phases:
            k = (ph_fn(c1) + ph_fn(c2)) * half_w[None, :]
            rs = k.sum(axis=1, keepdims=True)
            self.raw_row_sums.append(rs[:, 0].copy())
            k /= np.maximum(rs, 1e-300)
            self.K.append(k)
        self.up_w = np.where(self.src_mu > 0, self.src_mu, 0.0) * self.src_w


def _graded_piece(lo, hi, m, toward_hi):
    """m Gauss-Legendre nodes and weights on [lo, hi], dense at hi or at lo:
    s = hi - L (1 - u)^2 or s = lo + L u^2 (ds/du = 0 at the dense end)."""
    x, w = _gl(m)
    u = 0.5 * (x + 1.0)                            # 0..1, ascending
    lo, hi = np.asarray(lo, dtype=np.float64), np.asarray(hi, dtype=np.float64)
    L = (hi - lo)[..., None]
    if toward_hi:
        return hi[..., None] - L * (1.0 - u) ** 2, 2.0 * L * (1.0 - u) * 0.5 * w
    return lo[..., None] + L * u ** 2, 2.0 * L * u * 0.5 * w


def _graded_nodes(d, s_p, n):
    """Quadrature nodes and weights (..., n) on [0, d], dense at the perigee s_p.

    The ray is split at its lowest point s_p (where the air is densest), and
    each piece gets half the nodes, graded towards the perigee; a ray whose
    perigee is one of its ends (an upward ray: its start; a ray down to the
    ground: its end) gets all n nodes on its one piece. A grazing ray 900 km
    long then has nodes where its first hundred km are, which uniform nodes
    missed: the horizon seen from 1 m up came out 55 % too dark. Upward rays
    used to spend half their nodes on the empty piece before the start
    (docs/bruneton_accuracy.md, fix 5).
    """
    d = np.asarray(d, dtype=np.float64)
    s_p = np.broadcast_to(np.asarray(s_p, dtype=np.float64), d.shape)
    n1 = n // 2
    zero = np.zeros_like(d)
    a_s, a_w = _graded_piece(zero, s_p, n1, True)
    b_s, b_w = _graded_piece(s_p, d, n - n1, False)
    s_split = np.concatenate([a_s, b_s], axis=-1)
    w_split = np.concatenate([a_w, b_w], axis=-1)
    up_s, up_w = _graded_piece(zero, d, n, False)          # perigee at the start
    dn_s, dn_w = _graded_piece(zero, d, n, True)           # perigee at the end
    at_start = (s_p <= 0.0)[..., None]
    at_end = ((s_p >= d) & (d > 0.0))[..., None]
    s = np.where(at_start, up_s, np.where(at_end, dn_s, s_split))
    w = np.where(at_start, up_w, np.where(at_end, dn_w, w_split))
    return s, w


def _ray_samples(grid, r_nodes, mu_nodes, n):
    """Gauss-Legendre sample points along each (r, mu) texel ray (to ground or top)."""
    from .geometry import distance_to_bottom, intersects_ground
    r = r_nodes[:, None]
    mu = mu_nodes
    hit = intersects_ground(r, mu, grid.bottom)
    d = np.where(hit, distance_to_bottom(r, mu, grid.bottom), distance_to_top(r, mu, grid.top))
    d = np.where(np.isfinite(d), d, 0.0)
    s, ws = _graded_nodes(d, np.clip(-r * mu, 0.0, d), n)         # (R, MU, S)
    r3 = r[..., None]
    ri = np.sqrt(np.maximum(s * s + 2 * r3 * mu[..., None] * s + r3 ** 2, 0))
    with np.errstate(divide="ignore", invalid="ignore"):
        mui = np.clip((r3 * mu[..., None] + s) / ri, -1, 1)
    return s, ws, ri, mui, hit, d


def _view_optical_depth(atm, ext, r, mu, s, n_sub=6):
    """Optical depth (R, MU, S, W) from the texel origin to each sample, by nested quadrature."""
    R_, M_, S_ = s.shape
    edges = np.concatenate([np.zeros((R_, M_, 1)), s], axis=-1)
    x, w = _gl(n_sub)
    lo, hi = edges[..., :-1], edges[..., 1:]
    hm, hr = 0.5 * (lo + hi), 0.5 * (hi - lo)
    pts = hm[..., None] + hr[..., None] * x                      # (R, MU, S, n)
    r4 = r[:, None, None, None]
    rr = np.sqrt(np.maximum(pts ** 2 + 2 * r4 * mu[..., None, None] * pts + r4 ** 2, 0))
    rho = atm.densities(rr - atm.bottom_radius_m)                # (C, R, MU, S, n)
    seg = np.einsum("crmsn,n->crms", rho, w) * hr[None]
    cum = np.cumsum(seg, axis=-1)
    return np.einsum("crms,cw->rmsw", cum, ext)


def _single_table(atm, grid, r_nodes, depth, ext, sca, group_idx, n_samples, dt, mu_s_values=None):
    """Single scattering per phase group, (G, R, MU, MUS, NU, W), E_sun = 1.

    2017 ``ComputeSingleScatteringIntegrand``: density x T(x, y) x T(y, sun),
    here with the view transmittance by nested quadrature along the ray and
    the sun transmittance from the optical-depth table.
    """
    W = ext.shape[1]
    mu_n = grid.mu_nodes(r_nodes)
    mus_n = grid.mu_s_nodes() if mu_s_values is None else np.asarray(mu_s_values, float).ravel()
    nu_n = grid.nu_nodes()
    s, ws, ri, mui, hit, _ = _ray_samples(grid, r_nodes, mu_n, n_samples)
    tau_v = _view_optical_depth(atm, ext, r_nodes, mu_n, s)            # (R, MU, S, W)
    rho = atm.densities(ri - atm.bottom_radius_m)                       # (C, R, MU, S)
    G = len(group_idx)
    out = np.zeros((G, len(r_nodes), grid.n_mu, len(mus_n), grid.n_nu, W), dtype=dt)
    if G == 0:
        return out, (s, ws, ri, mui, hit, tau_v)
    sig = np.stack([np.einsum("crms,cw->rmsw", rho[idx], sca[idx]) for idx in group_idx])
    base = sig * (np.exp(-tau_v) * ws[..., None])[None]               # (G, R, MU, S, W)
    r0 = r_nodes[:, None, None, None]

    def one(k):
        mu_s = mus_n[k]
        sq = np.sqrt(np.maximum((1 - mu_n ** 2) * (1 - mu_s ** 2), 0))    # (R, MU)
        nu = np.clip(nu_n[None, None, :], (mu_n * mu_s - sq)[..., None], (mu_n * mu_s + sq)[..., None])
        mus_i = np.clip((r0 * mu_s + s[:, :, None, :] * nu[..., None]) / ri[:, :, None, :], -1, 1)
        rr = np.broadcast_to(ri[:, :, None, :], mus_i.shape)
        tsun = np.exp(-depth.lookup(rr, mus_i)) * \
            sun_visibility(rr, mus_i, atm.bottom_radius_m, atm.sun_angular_radius_rad)[..., None]
        out[:, :, :, k, :, :] = np.einsum("grmsw,rmnsw->grmnw", base, tsun)

    _for_each(one, range(len(mus_n)))
    return out, (s, ws, ri, mui, hit, tau_v)


def _field_at(table, phases, grid, r_nodes, k, src_mu, src_nu):
    """Radiance of a scattering table at every r node, mu_s node k, source directions.

    ``table`` is (G, R, MU, MUS, NU, W) single scattering (phase applied here)
    or (R, MU, MUS, NU, W) multiple scattering. Returns (R, S, W).
    """
    R_ = len(r_nodes)
    r = r_nodes[:, None] * np.ones_like(src_mu)[None, :]
    mu = np.broadcast_to(src_mu[None, :], r.shape)
    _, i_m, f_m = grid.mu_cell(r, mu)
    f_m = f_m[..., None]
    mu_s = grid.mu_s_nodes()[k]
    sq = np.sqrt(np.maximum((1 - mu ** 2) * (1 - mu_s ** 2), 0))
    nu = np.clip(np.broadcast_to(src_nu[None, :], r.shape), mu * mu_s - sq, mu * mu_s + sq)
    i_n, f_n = _lerp_index(grid.nu_index(nu), grid.n_nu)
    f_n = f_n[..., None]
    ir = np.broadcast_to(np.arange(R_)[:, None], r.shape)

    def interp(t):   # t: (R, MU, MUS, NU, W)
        tk = t[:, :, k]
        return ((1 - f_m) * ((1 - f_n) * tk[ir, i_m, i_n] + f_n * tk[ir, i_m, i_n + 1]) +
                f_m * ((1 - f_n) * tk[ir, i_m + 1, i_n] + f_n * tk[ir, i_m + 1, i_n + 1]))

    if table.ndim == 6:
        out = 0.0
        for g, ph in enumerate(phases):
            out = out + ph(src_nu)[None, :, None] * interp(table[g])
        return out
    return interp(table)


def _ground_source(atm, depth, albedo, r_nodes, src_mu, src_nu, mu_s, E_ground, grid):
    """Light reflected by the Lambertian ground towards the source directions that hit it.

    Radiance (R, S, W) = T(x, ground) * albedo / pi * E(ground point), with E
    the ground irradiance of the previous order (``E_ground(mu_s_ground)``).
    """
    from .geometry import distance_to_bottom, intersects_ground
    r = r_nodes[:, None] * np.ones_like(src_mu)[None, :]
    mu = np.broadcast_to(src_mu[None, :], r.shape)
    hit = intersects_ground(r, mu, grid.bottom)
    d = np.where(hit, distance_to_bottom(r, mu, grid.bottom), 0.0)
    d = np.where(np.isfinite(d), d, 0.0)
    rg = grid.bottom
    mu_g = np.clip((r * mu + d) / rg, -1, 1)
    # optical depth to the ground = tau(ground, -mu_g) - tau(r, -mu)
    tau = depth.lookup(np.full_like(r, rg), -mu_g) - depth.lookup(r, -mu)
    tau = np.maximum(tau, 0.0)
    mus_g = np.clip((r * mu_s + d * src_nu[None, :]) / rg, -1, 1)
    E = E_ground(mus_g)                                   # (R, S, W)
    L = np.exp(-tau) * albedo[None, None, :] / np.pi * E
    return np.where(hit[..., None], L, 0.0)


class _GatherPlan:
    """Interpolation indices and weights of ``_gather``, shared by every order.

    Per r slice: rows of J (flattened over (r, mu_j)) at the 4 (r, mu_j)
    corners of each ray sample with their weights, and the flat index of the
    lower mu_s neighbour in the (MU, S, MUS, NU) slab with its weight. Kept
    only while small (``max_bytes``); recomputed per order otherwise.
    """

    def __init__(self, mu_j, grid_m, r_nodes, geo, n_mus, n_nu, max_bytes=320 << 20):
        self.mu_j, self.grid_m, self.r_nodes, self.geo = mu_j, grid_m, r_nodes, geo
        self.n_mus, self.n_nu = n_mus, n_nu
        s = geo[0]
        R_, MU_, S_ = s.shape
        per_slice = MU_ * S_ * (4 * 8 + n_mus * n_nu * 8)        # int32 + float32
        self.keep = per_slice * R_ <= max_bytes
        self._cache = {}

    def slice(self, a):
        if a in self._cache:
            return self._cache[a]
        s, ws, ri, mui, hit, _ = self.geo
        grid_m, r_nodes, MUS_, NU_ = self.grid_m, self.r_nodes, self.n_mus, self.n_nu
        MUJ = len(self.mu_j)
        _, MU_, S_ = s.shape
        i_r, f_r = _lerp_index(grid_m.r_index(ri[a]), grid_m.n_r)           # (MU, S)
        i_m, f_m = _lerp_index((mui[a] + 1.0) * 0.5 * (MUJ - 1), MUJ)
        rows = np.stack([(i_r + dr) * MUJ + (i_m + dm) for dr in (0, 1) for dm in (0, 1)])
        wts = np.stack([wr * wm for wr in (1 - f_r, f_r) for wm in (1 - f_m, f_m)])
        mus_n = grid_m.mu_s_nodes()
        nu_n = grid_m.nu_nodes()
        mu_t = grid_m.mu_nodes(r_nodes[a:a + 1])[0]                          # (MU,)
        sq = np.sqrt(np.maximum((1 - mu_t[:, None] ** 2) * (1 - mus_n[None, :] ** 2), 0))
        nu = np.clip(nu_n[None, None, :], (mu_t[:, None] * mus_n[None, :] - sq)[..., None],
                     (mu_t[:, None] * mus_n[None, :] + sq)[..., None])     # (MU, MUS, NU)
        mus_i = np.clip((r_nodes[a] * mus_n[None, None, :, None] +
                         s[a][:, :, None, None] * nu[:, None, :, :]) / ri[a][:, :, None, None],
                        -1, 1)                                             # (MU, S, MUS, NU)
        i_s, f_s = _lerp_index(grid_m.mu_s_index(mus_i), MUS_)
        ms = (np.arange(MU_)[:, None] * S_ + np.arange(S_)[None, :])[:, :, None, None]
        flat = ((ms * MUS_ + i_s) * NU_ + np.arange(NU_)).reshape(-1)
        out = (rows.reshape(4, -1).astype(np.int32), wts.reshape(4, -1).astype(np.float32),
               flat.astype(np.int32 if flat.max() < 2 ** 31 - 1 else np.int64),
               f_s.reshape(-1).astype(np.float32))
        if self.keep:
            self._cache[a] = out
        return out


def _gather(J, plan: _GatherPlan, tview, dt, groups=1):
    """S_n(r, mu, mu_s, nu) = sum_k T(x, y_k) J(y_k, ...) w_k (2017 ComputeMultipleScattering).

    J is stored on (r node, mu_j uniform in [-1, 1], mu_s node, nu node) and,
    with ``groups`` > 1, per phase group along its last axis (G * W) without
    the group's scattering coefficient, which ``tview`` (..., G * W) carries at
    each sample's own altitude; the groups are summed here.
    nu is constant along a ray, so only (r, mu, mu_s) are interpolated.
    """
    s = plan.geo[0]
    R_, MU_, S_ = s.shape
    MUS_, NU_, W = J.shape[2], J.shape[3], J.shape[4]
    Jrows = J.reshape(-1, MUS_ * NU_ * W)
    out = np.zeros((R_, MU_, MUS_, NU_, W // groups), dtype=dt)

    def one(a):
        rows, wts, flat, f_s = plan.slice(a)
        slab = np.take(Jrows, rows[0], axis=0) * wts[0].astype(J.dtype)[:, None]
        for c in range(1, 4):
            slab += np.take(Jrows, rows[c], axis=0) * wts[c].astype(J.dtype)[:, None]
        slab = slab.reshape(-1, W)                       # rows: (MU, S, MUS, NU)
        f = f_s.astype(J.dtype)[:, None]
        v = np.take(slab, flat, axis=0) * (1 - f)
        v += np.take(slab, flat + NU_, axis=0) * f
        res = np.einsum("msknw,msw->mknw", v.reshape(MU_, S_, MUS_, NU_, W), tview[a])
        out[a] = res.reshape(MU_, MUS_, NU_, groups, W // groups).sum(axis=3) if groups > 1 else res

    _for_each(one, range(R_))
    return out


def precompute(atm, wavelengths_nm, settings: TableSettings | None = None,
               altitudes_m=None, multiple_settings: TableSettings | None = None,
               progress=None) -> Tables:
    """Compute all tables for ``atm`` on ``wavelengths_nm`` (E_sun = 1).

    ``settings`` sets the single-scattering table (the one that needs full
    resolution); ``multiple_settings`` (default: the same) sets the grid on
    which orders >= 2 are computed -- they are smooth, so a coarser grid is
    enough. ``altitudes_m``: compute the single-scattering table only at
    these camera altitudes (orders >= 2 still need every altitude).
    ``progress(fraction, message)`` is called between steps.
    """
    st = settings or TableSettings()
    mst = multiple_settings or st
    say = progress or (lambda f, m: None)
    t_all = time.perf_counter()
    timings = {}
    co = atm.coefficients(wavelengths_nm)
    ext, sca, albedo = co.extinction, co.scattering, co.ground_albedo
    W = co.wavelengths_nm.size
    dt = np.dtype(st.dtype)
    groups = phase_groups(atm)
    phases = [g[0] for g in groups]
    group_idx = [g[1] for g in groups]
    peak_g = max([getattr(p, "g", 0.0) for p in phases] + [0.0])

    t0 = time.perf_counter()
    depth = OpticalDepthTable(atm, ext, st.transmittance_r, st.transmittance_mu)
    timings["transmittance_s"] = time.perf_counter() - t0
    say(0.05, "transmittance")

    mgrid = Grid.from_settings(atm, mst)
    m_r = mgrid.r_nodes()
    fgrid = Grid.from_settings(atm, st)
    need_multiple = st.max_orders >= 2 and bool(groups)
    same = (mst is st) and altitudes_m is None
    r_values = None
    t0 = time.perf_counter()
    if need_multiple or same:
        single_m, geo = _single_table(atm, mgrid, m_r, depth, ext, sca, group_idx,
                                      mst.ray_samples, np.float64)
    timings["single_s"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    if altitudes_m is not None:
        r_values = np.unique(atm.bottom_radius_m + np.asarray(altitudes_m, float))
        single_f, _ = _single_table(atm, fgrid, r_values, depth, ext, sca, group_idx,
                                    st.ray_samples, dt)
    elif not same:
        single_f, _ = _single_table(atm, fgrid, fgrid.r_nodes(), depth, ext, sca, group_idx,
                                    st.ray_samples, dt)
    else:
        single_f = single_m.astype(dt)
    timings["single_final_s"] = time.perf_counter() - t0
    say(0.3, "single scattering")

    R_, MUS_, NU_ = mgrid.n_r, mgrid.n_mu_s, mgrid.n_nu
    mus_n = mgrid.mu_s_nodes()
    nu_n = mgrid.nu_nodes()
    a_sun = atm.sun_angular_radius_rad

    def direct_ground(mus):
        """Direct solar irradiance on the ground per unit E_sun (2017 ComputeDirectIrradiance)."""
        avg = np.where(mus < -a_sun, 0.0, np.where(mus > a_sun, mus, (mus + a_sun) ** 2 / (4 * a_sun)))
        return np.exp(-depth.lookup(np.full_like(mus, atm.bottom_radius_m), mus)) * avg[..., None]

    irradiance = np.zeros((R_, MUS_, W))
    multiple = None
    order_energy = []
    orders_used = 1
    timings.update(operator_s=0.0, density_s=0.0, gather_s=0.0)
    if need_multiple:
        n_muj = max(mst.n_mu // 2, 16)
        mu_j = np.linspace(-1.0, 1.0, n_muj)
        t0 = time.perf_counter()
        mt = np.repeat(mu_j, NU_)
        ops = []
        for mu_s in mus_n:
            sq = np.sqrt(np.maximum((1 - mt ** 2) * (1 - mu_s ** 2), 0))
            nt = np.clip(np.tile(nu_n, n_muj), mt * mu_s - sq, mt * mu_s + sq)
            ops.append(_DensityOperator(mt, nt, mu_s, phases, mst.density_theta, mst.density_phi,
                                        peak_g))
        timings["operator_s"] = time.perf_counter() - t0
        s, ws, ri, mui, hit, tau_v = geo
        G_ = len(phases)
        # J is kept per phase group without its scattering coefficient sigma_g(r)
        # (smooth in r), and sigma_g is applied at each ray sample's own altitude:
        # interpolating J itself in r smeared the 1.2 km aerosol layer over the
        # r cells (docs/bruneton_accuracy.md, fix 4).
        tview = np.exp(-tau_v) * ws[..., None]                                # (R, MU, S, W)
        rho_s = atm.densities(ri - atm.bottom_radius_m)                       # (C, R, MU, S)
        tview32 = np.concatenate([tview * np.einsum("crms,cw->rmsw", rho_s[idx], sca[idx])
                                  for idx in group_idx], axis=-1).astype(np.float32)
        del rho_s
        gplan = _GatherPlan(mu_j, mgrid, m_r, geo, MUS_, NU_)
        prev = single_m
        E_ground = direct_ground
        total = float(np.sum(single_m))
        for order in range(2, st.max_orders + 1):
            t0 = time.perf_counter()
            J = np.zeros((R_, n_muj, MUS_, NU_, G_ * W), dtype=np.float32)
            E_new = np.zeros((R_, MUS_, W))

            def density(k, prev=prev, E_ground=E_ground, J=J, E_new=E_new):
                op, mu_s = ops[k], mus_n[k]
                Lsky = _field_at(prev, phases, mgrid, m_r, k, op.src_mu, op.src_nu)   # (R, S, W)
                Ls = Lsky + _ground_source(atm, depth, albedo, m_r, op.src_mu, op.src_nu, mu_s,
                                           E_ground, mgrid)
                S_ = Ls.shape[1]
                Lm = np.ascontiguousarray(Ls.transpose(1, 0, 2)).reshape(S_, R_ * W)
                for g in range(G_):
                    Jg = (op.K[g] @ Lm).reshape(n_muj * NU_, R_, W).transpose(1, 0, 2)
                    J[:, :, k, :, g * W:(g + 1) * W] = Jg.reshape(R_, n_muj, NU_, W)
                # sky irradiance from the previous order's light (upper hemisphere only)
                E_new[:, k] = np.einsum("s,rsw->rw", op.up_w, Lsky)

            _for_each(density, range(MUS_))
            timings["density_s"] += time.perf_counter() - t0
            irradiance += E_new
            E_tab = E_new[0].copy()

            def E_ground(mus, E_tab=E_tab):
                i_s, f_s = _lerp_index(mgrid.mu_s_index(mus), MUS_)
                return (1 - f_s)[..., None] * E_tab[i_s] + f_s[..., None] * E_tab[i_s + 1]

            t0 = time.perf_counter()
            # float32 halves the memory traffic of the gather (its cost); the
            # orders are summed in float64.
            Sn = _gather(J, gplan, tview32, np.float32, groups=G_).astype(np.float64)
            timings["gather_s"] += time.perf_counter() - t0
            e = float(np.sum(Sn))
            prev_sum = np.sum(prev, axis=tuple(range(prev.ndim - 1)))
            order_energy.append(e / max(total, 1e-300))
            total += e
            multiple = Sn if multiple is None else multiple + Sn
            last_ratio = np.sum(Sn, axis=(0, 1, 2, 3)) / np.maximum(prev_sum, 1e-300) if order > 2 \
                else None
            prev = Sn
            orders_used = order
            say(0.3 + 0.65 * (order - 1) / max(st.max_orders - 1, 1), f"scattering order {order}")
            if st.order_tolerance > 0 and order_energy[-1] < st.order_tolerance:
                break
        # irradiance due to the last order's light
        E_last = np.zeros_like(irradiance)
        for k in range(MUS_):
            op = ops[k]
            E_last[:, k] = np.einsum("s,rsw->rw", op.up_w,
                                     _field_at(prev, phases, mgrid, m_r, k, op.src_mu, op.src_nu))
        irradiance += E_last
        # Orders beyond the last one decay geometrically, each one q times the previous
        # (q -> the spectral radius of the scattering operator): add their sum
        # S_n q / (1 - q) per wavelength. Exact for the dominant mode; it turns the
        # truncation error of a 4-order precompute into a small shape error.
        if st.extrapolate_tail and last_ratio is not None:
            q = np.clip(last_ratio, 0.0, 0.95)
            tail = q / (1.0 - q)
            multiple = multiple + prev * tail
            irradiance = irradiance + E_last * tail
            timings["tail_ratio"] = q.tolist()
    elif groups:
        pass
    timings["total_s"] = time.perf_counter() - t_all
    say(1.0, "done")
    t = Tables(grid=fgrid, wavelengths_nm=co.wavelengths_nm, depth=depth, phase_groups=phases,
               single=single_f, multiple=None if multiple is None else multiple.astype(dt),
               irradiance=irradiance, orders_used=orders_used, order_energy=order_energy,
               timings=timings, r_values=r_values, mgrid=mgrid)
    return t
