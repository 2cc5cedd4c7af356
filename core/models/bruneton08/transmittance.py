"""Transmittance: the optical-depth table and the transmittances read from it.

[Bruneton17] (2017, functions.glsl, "Transmittance"):
``ComputeTransmittanceToTopAtmosphereBoundaryTexture``,
``GetTransmittanceToTopAtmosphereBoundary``, ``GetTransmittance`` (to the
ground) and ``GetTransmittanceToSun``; [Bruneton08], eq. 5 and Algorithm 4.1
line 1. The table stores the optical depth tau rather than exp(-tau), so
that huge optical depths neither underflow nor divide 0 by 0. Lengths in m.
"""
from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ...medium.quadrature import gauss_legendre
from ...medium.transmittance import column_along
from .mappings import lerp_index, transmittance_r_mu, transmittance_unit

if TYPE_CHECKING:
    from ...medium.atmosphere import Atmosphere


class OpticalDepthTable:
    """Optical depth tau(r, mu) (W per node) from (r, mu) to the top of the atmosphere.

    2017 transmittance parameterisation (``mappings.transmittance_r_mu``),
    rays that reach the top without touching the ground only; columns by
    Gauss-Legendre quadrature of the density profiles.
    """

    def __init__(self, atm: Atmosphere, extinction: np.ndarray, n_r: int = 64,
                 n_mu: int = 256) -> None:
        self._set_shape(atm, n_r, n_mu)
        r, mu, d = transmittance_r_mu(np.linspace(0, 1, n_r), np.linspace(0, 1, n_mu),
                                      self.bottom, self.top)
        # 8 nodes per graded piece: within 1e-12 of 32 nodes (measured, earth)
        col = column_along(atm, np.broadcast_to(r, mu.shape), mu, d, n=8)    # (C, n_r, n_mu)
        self.tau = np.einsum("crm,cw->rmw", col, extinction)
        self.set_columns(np.moveaxis(col, 0, -1), extinction)

    def _set_shape(self, atm, n_r, n_mu):
        self.bottom, self.top = atm.bottom_radius_m, atm.top_radius_m
        self.H = np.sqrt(self.top ** 2 - self.bottom ** 2)
        self.n_r, self.n_mu = n_r, n_mu

    @classmethod
    def from_arrays(cls, atm: Atmosphere, tau: np.ndarray, columns: np.ndarray | None = None,
                    extinction: np.ndarray | None = None) -> OpticalDepthTable:
        """The table of ``atm`` from stored arrays (``tau`` (n_r, n_mu, W), see ``set_columns``)."""
        self = cls.__new__(cls)
        self._set_shape(atm, *tau.shape[:2])
        self.tau = tau
        self.set_columns(columns, extinction)
        return self

    def at_wavelengths(self, index: np.ndarray) -> OpticalDepthTable:
        """The same table for the wavelengths ``index`` (into its own wavelength axis)."""
        t = OpticalDepthTable.__new__(OpticalDepthTable)
        t.bottom, t.top, t.H, t.n_r, t.n_mu = self.bottom, self.top, self.H, self.n_r, self.n_mu
        t.tau = np.ascontiguousarray(self.tau[..., index])
        t.set_columns(self.columns, None if self.extinction is None else self.extinction[:, index])
        return t

    def set_columns(self, columns: np.ndarray | None, extinction: np.ndarray | None) -> None:
        """Keep the constituent columns (n_r, n_mu, C) when there are fewer
        constituents than wavelengths: lookups then interpolate C numbers and
        multiply by the (C, W) extinction (the same result, linear)."""
        self.columns, self.extinction = None, None
        if columns is not None and columns.shape[-1] < self.tau.shape[-1]:
            self.columns = np.ascontiguousarray(columns, dtype=np.float64)
            self.extinction = np.asarray(extinction, dtype=np.float64)

    def lookup(self, r: np.ndarray | float, mu: np.ndarray | float) -> np.ndarray:
        """tau (..., W) by bilinear interpolation; mu below the horizon is clamped to it."""
        r = np.asarray(r, dtype=np.float64)
        mu = np.asarray(mu, dtype=np.float64)
        x_r, x_mu = transmittance_unit(r, mu, self.bottom, self.top)
        i, fi = lerp_index(np.clip(x_r, 0, 1) * (self.n_r - 1), self.n_r)
        j, fj = lerp_index(np.clip(x_mu, 0, 1) * (self.n_mu - 1), self.n_mu)
        cols = self.columns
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


class SunPaths:
    """T(y, sun) (..., W) for many points y at fixed radii ``r`` and changing sun
    zenith cosines: the lookup of ``OpticalDepthTable.lookup`` with everything
    that depends on r alone (its table row and weight, the disc's horizon) done
    once, the visible fraction of the solar disc (``sun_visibility``) applied,
    and the exponential taken in float32 (the table's own precision).
    """

    def __init__(self, depth: OpticalDepthTable, r: np.ndarray, sun_angular_radius: float,
                 disc: DiscTransmittance | None = None) -> None:
        self.depth = depth
        r = np.asarray(r, dtype=np.float64)
        self.r = r
        # with ``disc``: the mean over the disc instead of its centre times a smoothstep
        self.disc = disc
        self.disc_rows = disc.rows(r) if disc is not None else None
        H = depth.H
        x_r = np.sqrt(np.maximum(r * r - depth.bottom ** 2, 0.0)) / H
        self.i, self.fi = lerp_index(np.clip(x_r, 0, 1) * (depth.n_r - 1), depth.n_r)
        self.d_min = depth.top - r
        self.d_span = np.maximum(x_r * H + H - self.d_min, 1e-9)
        self.num = np.maximum((depth.top - r) * (depth.top + r), 0.0)
        sin_h = depth.bottom / r
        self.cos_h = -np.sqrt(np.maximum(1.0 - sin_h * sin_h, 0.0))
        self.w = sin_h * sun_angular_radius
        cols, ext = depth.columns, depth.extinction
        t = cols if cols is not None else depth.tau
        self.flat = t.reshape(-1, t.shape[-1]).astype(np.float32)
        self.ext = ext.astype(np.float32) if cols is not None and ext is not None else None

    def transmittance(self, mu_s: np.ndarray) -> np.ndarray:
        """T(y, sun) (*mu_s.shape, W), float32; ``mu_s`` broadcasts against ``r``."""
        dp = self.depth
        mu_s = np.asarray(mu_s, dtype=np.float64)
        if self.disc is not None and self.disc_rows is not None:
            shape = np.broadcast_shapes(self.r.shape, mu_s.shape)
            rows = {k: np.broadcast_to(v, shape).reshape(-1) for k, v in self.disc_rows.items()}
            T = self.disc.transmittance(rows, np.broadcast_to(mu_s, shape).reshape(-1))
            return T.reshape(shape + (T.shape[-1],))
        rmu = self.r * mu_s
        sq = np.sqrt(np.maximum(rmu * rmu + self.num, 0.0))
        with np.errstate(divide="ignore", invalid="ignore"):     # upward: no cancellation
            d = np.where(rmu > 0, self.num / np.where(rmu > 0, sq + rmu, 1.0), sq - rmu)
        x_mu = (d - self.d_min) / self.d_span
        j, fj = lerp_index(np.clip(x_mu, 0, 1) * (dp.n_mu - 1), dp.n_mu)
        i, fi = np.broadcast_arrays(self.i, self.fi, j)[:2]
        base = (i * dp.n_mu + j).reshape(-1)
        fi = fi.reshape(-1, 1).astype(np.float32)
        fj = fj.reshape(-1, 1).astype(np.float32)
        gi, gj = 1 - fi, 1 - fj
        flat = self.flat
        v = np.take(flat, base, axis=0) * (gi * gj)
        v += np.take(flat, base + 1, axis=0) * (gi * fj)
        v += np.take(flat, base + dp.n_mu, axis=0) * (fi * gj)
        v += np.take(flat, base + dp.n_mu + 1, axis=0) * (fi * fj)
        tau = v if self.ext is None else v @ self.ext
        np.negative(tau, out=tau)
        T = np.exp(tau, out=tau).reshape(mu_s.shape + (tau.shape[-1],))
        # the disc above the horizon (``sun_visibility``), where it is not all of it
        t = (mu_s - self.cos_h + self.w) / (2.0 * self.w)
        part = np.flatnonzero(t < 1.0)
        if part.size:
            tc = np.clip(t.reshape(-1)[part], 0.0, 1.0)
            flatT = T.reshape(-1, T.shape[-1])
            flatT[part] *= (tc * tc * (3.0 - 2.0 * tc)).astype(np.float32)[:, None]
        return T


def transmittance_to_ground(depth: OpticalDepthTable, r: np.ndarray | float, mu: np.ndarray | float,
                            d: np.ndarray | float) -> np.ndarray:
    """T (..., W) from radius r along mu to the ground, d (m) away (2017
    ``GetTransmittance`` for a ray that hits the ground):
    exp(-(tau(ground, -mu_g) - tau(r, -mu))), mu_g the ray's zenith cosine there."""
    bottom = depth.bottom
    mu_g = np.clip((r * mu + d) / bottom, -1, 1)
    tau = depth.lookup(np.full_like(r, bottom), -mu_g) - depth.lookup(r, -mu)
    return np.exp(-np.maximum(tau, 0.0))


def sun_visibility(r: np.ndarray | float, mu_s: np.ndarray | float, bottom: float,
                   sun_angular_radius: float) -> np.ndarray:
    """Fraction of the solar disc above the planet's horizon seen from radius r.

    2017 ``GetTransmittanceToSun``: a smoothstep of width one disc diameter
    around the geometric horizon cos(theta_h) = -sqrt(1 - (R/r)^2).
    """
    sin_h = bottom / np.asarray(r, dtype=np.float64)
    cos_h = -np.sqrt(np.maximum(1.0 - sin_h * sin_h, 0.0))
    w = sin_h * sun_angular_radius
    t = np.clip((mu_s - cos_h + w) / (2.0 * w), 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


#: Sun-zenith axis of ``DiscTransmittance``: y = mu_s - cos(horizon + disc radius),
#: nodes at y_max (j / (n - 1))^Y_POWER (dense where the disc sets).
Y_POWER = 2.0


def disc_visible_fraction(u: np.ndarray, alpha: float) -> np.ndarray:
    """Area fraction of a uniform disc of angular radius ``alpha`` above a horizon
    ``u`` (rad) above its centre: (phi + pi/2 + sin(phi) cos(phi)) / pi, sin(phi) = -u / alpha."""
    if alpha <= 0.0:
        return (u < 0.0).astype(np.float64)
    p = np.arcsin(np.clip(-u / alpha, -1.0, 1.0))
    return (p + 0.5 * np.pi + np.sin(p) * np.cos(p)) / np.pi


def disc_chord(theta: np.ndarray, u: np.ndarray, alpha: float,
               n: int) -> tuple[np.ndarray, np.ndarray]:
    """Zenith angles (..., n) and weights of an ``n``-point Gauss-Legendre rule over
    the visible vertical chord of a uniform disc of angular radius ``alpha`` (rad)
    centred at zenith angle ``theta``, ``u`` rad below the horizon: theta + alpha
    sin(phi), phi over [-pi/2, asin(-u / alpha)], weight cos^2 phi (the disc's
    projection on the vertical, the semicircle law)."""
    x, w = gauss_legendre(n)
    p_max = (np.arcsin(np.clip(-u / alpha, -1.0, 1.0)) if alpha > 0
             else np.full_like(u, 0.5 * np.pi))
    half = 0.5 * (p_max + 0.5 * np.pi)
    phi = -0.5 * np.pi + half[..., None] * (x + 1.0)
    return theta[..., None] + alpha * np.sin(phi), w * np.cos(phi) ** 2


class DiscTransmittance:
    """T(y, sun) averaged over the solar disc: V(u) exp(-tau_q(r, mu_s)) (W per point).

    The disc's points seen from radius r have zenith angles theta + delta,
    delta distributed by the semicircle law over [-alpha, alpha] (the
    projection of a uniform disc). With u = theta - theta_h(r) the angle of
    the disc's centre below the horizon, the visible part is delta < -u: V(u)
    is its share of the disc (``disc_visible_fraction``) and tau_q the optical
    depth of its mean transmittance, tabulated on (r, y) nodes (rho uniform;
    y = mu_s - cos(theta_h + alpha) graded towards 0, ``Y_POWER``) from the
    optical-depth table by ``n_disc``-point Gauss-Legendre over the visible
    chord (delta = alpha sin(phi), weight cos^2 phi). tau_q is smooth, so its
    bilinear interpolation holds where exp(-tau) falls by orders of magnitude.
    """

    def __init__(self, depth: OpticalDepthTable, sun_angular_radius: float, n_r: int = 96,
                 n_y: int = 256, n_disc: int = 6) -> None:
        self.bottom, self.top, self.H = depth.bottom, depth.top, depth.H
        self.alpha = a = float(sun_angular_radius)
        self.n_r, self.n_y = n_r, n_y
        r = np.sqrt(np.linspace(0.0, self.H, n_r) ** 2 + self.bottom ** 2)[:, None]
        c_edge, y_max = self._edge(r)
        y = y_max * (np.arange(n_y) / (n_y - 1)) ** Y_POWER                      # (n_r, n_y)
        theta = np.arccos(np.clip(c_edge + y, -1.0, 1.0))
        th_h = np.pi - np.arcsin(np.minimum(self.bottom / r, 1.0))
        u = theta - th_h
        zen, wk = disc_chord(theta, u, a, n_disc)                                  # (.., n)
        mu = np.cos(np.clip(zen, 0.0, np.pi))
        rr = np.broadcast_to(r[..., None], mu.shape)
        tau = depth.lookup(rr, mu)                                                 # (.., n, W)
        # the mean of exp(-tau) over the chord, as an optical depth (log-sum-exp)
        t0 = tau.min(axis=-2, keepdims=True)
        m = np.einsum("...k,...kw->...w", wk, np.exp(-(tau - t0))) / wk.sum(-1)[..., None]
        self.tau_q = np.ascontiguousarray(t0[..., 0, :] - np.log(m), dtype=np.float32)
        self.flat = self.tau_q.reshape(-1, self.tau_q.shape[-1])

    def _edge(self, r):
        """(cos of the zenith angle where the disc is gone, y range) at radii r."""
        th_h = np.pi - np.arcsin(np.minimum(self.bottom / r, 1.0))
        c_edge = np.cos(np.minimum(th_h + self.alpha, np.pi))
        return c_edge, 1.0 - c_edge

    def rows(self, r: np.ndarray) -> dict:
        """Everything of a lookup that depends on the radii ``r`` alone."""
        r = np.asarray(r, dtype=np.float64)
        x_r = np.sqrt(np.maximum(r * r - self.bottom ** 2, 0.0)) / self.H * (self.n_r - 1)
        i = np.clip(np.floor(x_r).astype(np.int64), 0, self.n_r - 2)
        c_edge, y_max = self._edge(r)
        sin_h = np.minimum(self.bottom / r, 1.0)
        return {"base": i * self.n_y, "fr": np.clip(x_r - i, 0.0, 1.0).astype(np.float32),
                "c_edge": c_edge, "y_scale": 1.0 / y_max, "cos_h": -np.sqrt(1 - sin_h ** 2),
                "sin_h": sin_h}

    def transmittance(self, rows: dict, mu_s: np.ndarray) -> np.ndarray:
        """Mean T over the disc (n, W), float32, at points of radii ``rows`` (each
        entry (n,), from ``rows`` of their radii) and sun zenith cosines ``mu_s`` (n,)."""
        n_y = self.n_y
        y = mu_s - rows["c_edge"]
        xy = np.sqrt(np.clip(y * rows["y_scale"], 0.0, 1.0)) * (n_y - 1)
        j = np.minimum(xy.astype(np.int64), n_y - 2)
        fy = (xy - j).astype(np.float32)[:, None]
        base = rows["base"] + j
        fr = rows["fr"][:, None]
        flat = self.flat
        v = np.take(flat, base, axis=0)
        v += (np.take(flat, base + 1, axis=0) - v) * fy
        w = np.take(flat, base + n_y, axis=0)
        w += (np.take(flat, base + n_y + 1, axis=0) - w) * fy
        w -= v
        w *= fr
        v += w
        np.negative(v, out=v)
        T = np.exp(v, out=v)
        # the part of the disc above the horizon, where it is not all of it:
        # u ~ (cos_h - mu_s) / sin(theta_h) within a disc radius of the horizon
        u = (rows["cos_h"] - mu_s) / np.maximum(rows["sin_h"], 1e-6)
        part = np.flatnonzero(u > -self.alpha)
        if part.size:
            vis = np.maximum(disc_visible_fraction(u[part], self.alpha), 0.0)
            T[part] *= vis.astype(np.float32)[:, None]
        return T
